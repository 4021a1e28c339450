"""Reliability of fatigue over the service life (FORM, IS, Monte Carlo). Not yet built."""
