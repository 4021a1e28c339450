"""The physics of DOE runs: what a run's result depends on, and the runs of a chunk.

A run is a crossing given by its inputs (speed, ln phi(n0), corrosion penetration,
vehicle, lane, optional bump height and lateral offset) and its road seed. What
its result depends on besides those is gathered in one place,
:class:`RunSettings` (bridge, vehicle overrides, solver with the backend
resolved, cycle counting, road band, bump geometry, corroding faces); the
physics model version (:mod:`surrogate.version`) hashes exactly that and the
sources of this module, so every input that changes a result is either in the
run's key or in the store's model version. :func:`evaluate_runs` is what a
worker runs: one batched physics call per corrosion state of a chunk.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass

import numpy as np

from physics.errors import InputError

__all__ = ["RunSettings", "run_settings", "evaluate_runs", "RUN_INPUTS", "frequency_ratio_fit"]

#: Inputs a run may carry (the DOE's design variables); ``lane`` is always in a run's inputs.
RUN_INPUTS = (
    "speed_mps",
    "log_phi_n0",
    "penetration_um",
    "vehicle",
    "lane",
    "bump_height_m",
    "lateral_offset_m",
)

_BRIDGES: dict = {}


@dataclass(frozen=True)
class RunSettings:
    """Everything besides a run's inputs and seed that its result depends on.

    Attributes
    ----------
    bridge : the ``[bridge]`` configuration (geometry, materials, damping, modes, details).
    vehicle : the per-vehicle parameter overrides of ``[vehicle]``.
    solver : solver options with the backend resolved (``"auto"`` -> ``"numba"`` or
        ``"torch"``); the torch device is not part of the result (float64 on both).
    cycles : cycle-counting options.
    road_band : ``(n_min, n_max, coherence)`` of the road spectrum (cycles/m, -).
    bump : ``(height_m, length_m, at)``; the height applies when the design does not vary it.
    lateral_offset_m : offset in the lane (m) when the design does not vary it.
    corrosion_faces : corroding faces per plate, or None (no corrosion).
    min_thickness_m : the thinnest a corroded plate may become (m).
    """

    bridge: object
    vehicle: object
    solver: object
    cycles: object
    road_band: tuple[float, float, float]
    bump: tuple[float, float, str]
    lateral_offset_m: float
    corrosion_faces: tuple | None
    min_thickness_m: float

    def fingerprint(self) -> str:
        """A canonical text of the settings (dicts sorted), for the model version."""
        b = self.bridge.values
        v = self.vehicle.overrides
        return repr(
            (
                sorted((k, repr(b[k])) for k in b),
                sorted((k, sorted(v[k].items())) for k in v),
                dataclasses.replace(self.solver, device=None),
                self.cycles,
                self.road_band,
                self.bump,
                self.lateral_offset_m,
                self.corrosion_faces,
                self.min_thickness_m,
            )
        )


def _resolve_backend(opts):
    """``backend="auto"`` made explicit, by the rule of :class:`physics.SolverOptions`."""
    if opts.backend != "auto":
        return opts
    backend = "numba"
    if os.path.exists("/dev/nvidiactl"):  # only then is importing torch worth it
        import torch

        if torch.cuda.is_available():
            backend = "torch"
    return dataclasses.replace(opts, backend=backend)


def run_settings(scenario) -> RunSettings:
    """The parts of ``scenario`` that every DOE run uses (see :class:`RunSettings`)."""
    road, det = scenario.road, scenario.deterioration
    return RunSettings(
        bridge=scenario.bridge,
        vehicle=dataclasses.replace(scenario.vehicle, default="hs20"),
        solver=_resolve_backend(scenario.simulation.solver),
        cycles=scenario.cycles,
        road_band=(float(road.n_min), float(road.n_max), float(road.coherence)),
        bump=(float(road.bump_height_m), float(road.bump_length_m), str(road.bump_at)),
        lateral_offset_m=float(scenario.simulation.lateral_offset_m),
        corrosion_faces=None
        if det.corrosion is None
        else tuple(sorted(det.corrosion.faces.items())),
        min_thickness_m=float(det.min_thickness_m),
    )


def _base_bridge(settings: RunSettings):
    key = repr(settings.bridge.values)
    if key not in _BRIDGES:
        _BRIDGES.clear()
        _BRIDGES[key] = settings.bridge.build()
    return _BRIDGES[key]


_RATIOS: dict = {}


def frequency_ratio_fit(
    scenario, penetration_range_um: tuple[float, float], degree: int = 2, n: int = 6
) -> tuple[float, ...]:
    """Coefficients ``(b_1, ..., b_degree)`` of r(C) = f1(C) / f1(0) = 1 + sum b_i C^i.

    f1 is the first natural frequency of the scenario's bridge with every corroding plate
    face thinned by C (mm), from the modal model the physics runs use, at ``n``
    penetrations evenly over ``penetration_range_um`` (its upper end cut back to where a
    plate is consumed: the physics runs fail beyond, so no training run lies there);
    least squares with r(0) = 1 held.
    What the surrogate's crossing-phase features need (``[surrogate] frequency_ratio =
    "auto"``); cached per settings and range (each point is a modal build).
    """
    from physics.deterioration.schedule import corroded_bridge

    s = run_settings(scenario)
    key = (s.fingerprint(), tuple(penetration_range_um), int(degree), int(n))
    if key in _RATIOS:
        return _RATIOS[key]
    base = _base_bridge(s)
    f0 = float(base.modal.frequencies_hz[0])
    lo, hi = (float(v) * 1e-3 for v in penetration_range_um)
    faces = dict(s.corrosion_faces or {})
    if faces:
        hi = _buildable_up_to(base, faces, lo, hi, s.min_thickness_m)
    c = np.linspace(lo, hi, int(n))  # mm per face
    r = np.ones_like(c)
    if faces:
        for k, cm in enumerate(c):
            if cm > 0:
                losses = {p: cm * 1e-3 * nf for p, nf in faces.items()}
                b = corroded_bridge(base, losses, min_thickness_m=s.min_thickness_m)
                r[k] = float(b.modal.frequencies_hz[0]) / f0
    a = np.column_stack([c**i for i in range(1, int(degree) + 1)])
    coef = tuple(float(v) for v in np.linalg.lstsq(a, r - 1.0, rcond=None)[0])
    _RATIOS[key] = coef
    return coef


def _buildable_up_to(base, faces: dict, lo: float, hi: float, min_thickness_m: float) -> float:
    """The largest penetration in [lo, hi] (mm per face) at which no plate is consumed
    below ``min_thickness_m``: beyond it the physics runs fail (and the surrogate is not
    trained there), so the frequency ratio is fitted up to it (bisection on the plate
    check, no modal build)."""

    def ok(cm: float) -> bool:
        try:
            base.girder.thinned(
                {p: cm * 1e-3 * nf for p, nf in faces.items()}, min_thickness_m=min_thickness_m
            )
        except InputError:
            return False
        return True

    if ok(hi):
        return hi
    if not ok(lo):
        raise InputError(
            f'frequency_ratio "auto": the plates are consumed already at the lower end of '
            f"the penetration range ({lo * 1e3:g} µm): no physics run succeeds there"
        )
    a, b = lo, hi
    for _ in range(60):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if ok(mid) else (a, mid)
    return a


def evaluate_runs(scenario, runs: list[dict], lane: int = 0) -> list[dict]:
    """Physics of a chunk of runs (in a worker): one result dict per run, in order.

    Each run's ``inputs`` hold ``speed_mps, log_phi_n0, penetration_um, vehicle, lane`` and
    optionally ``bump_height_m, lateral_offset_m`` (else the scenario's, see
    :class:`RunSettings`) and ``antithetic`` (1: the antithetic road of its seed, the
    negated random profile; not a design variable); ``seed`` seeds its road phases. ``lane`` is the lane of runs
    whose inputs do not name one. ``scenario`` may also be its :class:`RunSettings`.
    A batch that fails is retried run by run, so one bad run fails alone.
    """
    from physics import corroded_bridge

    settings = scenario if isinstance(scenario, RunSettings) else run_settings(scenario)
    base = _base_bridge(settings)
    faces = dict(settings.corrosion_faces or {"top_flange": 0, "web": 0, "bottom_flange": 0})
    by_state: dict[float, list[int]] = {}
    for j, r in enumerate(runs):
        by_state.setdefault(float(r["inputs"]["penetration_um"]), []).append(j)
    results: list[dict | None] = [None] * len(runs)
    for pen, idx in by_state.items():
        try:
            losses = {p: pen * 1e-6 * n for p, n in faces.items()}
            bridge = corroded_bridge(base, losses, min_thickness_m=settings.min_thickness_m)
        except InputError as e:
            for j in idx:
                results[j] = _failed(e)
            continue
        groups = [idx]
        while groups:
            g = groups.pop()
            t0 = time.perf_counter()
            try:
                outs = _simulate(settings, bridge, [runs[j] for j in g], lane)
            except InputError as e:
                if len(g) > 1:
                    groups.extend([j] for j in g)
                else:
                    results[g[0]] = _failed(e)
                continue
            wall = (time.perf_counter() - t0) / len(g)
            for j, o in zip(g, outs, strict=True):
                results[j] = {"status": "ok", "error": None, "wall_time_s": wall, "outputs": o}
    return results  # type: ignore[return-value]


def _failed(e: Exception) -> dict:
    return {"status": "failed", "error": str(e), "outputs": None, "wall_time_s": None}


def _simulate(settings: RunSettings, bridge, runs: list[dict], lane: int) -> list[dict]:
    from physics import SUMMARY_COLUMNS, RoadConfig, simulate_summaries

    n_min, n_max, coherence = settings.road_band
    height, length, at = settings.bump
    road_cfg = RoadConfig(
        n_min=n_min,
        n_max=n_max,
        coherence=coherence,
        bump_height_m=height,
        bump_length_m=length,
        bump_at=at,
    )
    vehicles: dict = {}
    roads, vehs, speeds, offsets, lanes = [], [], [], [], []
    for r in runs:
        inp = r["inputs"]
        roads.append(
            road_cfg.profile(
                span_m=bridge.span_m,
                phi_n0=float(np.exp(inp["log_phi_n0"])),
                bump_height_m=float(inp.get("bump_height_m", height)),
                seed=r["seed"],
                antithetic=bool(inp.get("antithetic", 0)),
            )
        )
        name = inp["vehicle"]
        if name not in vehicles:
            vehicles[name] = settings.vehicle.build(name)
        vehs.append(vehicles[name])
        speeds.append(float(inp["speed_mps"]))
        offsets.append(float(inp.get("lateral_offset_m", settings.lateral_offset_m)))
        lanes.append(int(inp.get("lane", lane)))
    df = simulate_summaries(
        bridge,
        vehs,
        roads,
        np.array(speeds),
        lane=lanes,
        lateral_offset_m=offsets,
        options=settings.solver,
        cycle_options=settings.cycles,
        chunk_size=len(runs),
    )
    return [{c: float(df[c].iloc[k]) for c in SUMMARY_COLUMNS} for k in range(len(runs))]
