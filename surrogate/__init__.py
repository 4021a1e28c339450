"""Surrogate models of the physics (design of experiments, run store, torch model). Not yet built."""
