"""The physics model version that keys every stored run.

A run's result depends on the physics code and data and on the parts of the
scenario that the DOE does not vary (bridge, vehicles, solver, cycle counting,
road band, corroding faces). Their digest is the model version: a run store
made by one version refuses runs of another, so results of different models
never mix.
"""

from __future__ import annotations

import hashlib
from importlib import resources

__all__ = ["physics_model_version"]


def _physics_sources() -> bytes:
    root = resources.files("physics")
    parts = []
    for entry in sorted(root.iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".py"):
            parts.append(entry.name.encode() + b"\0" + entry.read_bytes())
    data = root.joinpath("data")
    for entry in sorted(data.iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            parts.append(entry.name.encode() + b"\0" + entry.read_bytes())
    return b"\0\0".join(parts)


def physics_model_version(scenario) -> str:
    """16-hex-digit digest of the physics code, its data and the fixed parts of ``scenario``."""
    road = scenario.road
    fixed = repr(
        (
            scenario.bridge.values,
            scenario.vehicle,
            scenario.simulation,
            scenario.cycles,
            (road.n_min, road.n_max, road.coherence, road.bump_length_m, road.bump_at),
            None
            if scenario.deterioration.corrosion is None
            else sorted(scenario.deterioration.corrosion.faces.items()),
        )
    )
    h = hashlib.sha256(_physics_sources())
    h.update(fixed.encode())
    return h.hexdigest()[:16]
