"""Many crossings summarised without keeping their histories (for DOEs and batches).

Crossings are integrated a chunk at a time through the same path as
:func:`physics.simulate_batch`; rainflow counting and S_re then run compiled
over each chunk (:mod:`physics.fatigue._rainflow`), so only one chunk's stress
histories exist at once and the numbers equal those of full crossings.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..fatigue.cycles import CycleOptions
from ..road import RoadProfile
from ..vehicles import VehicleModel
from .solver import SolverOptions, check_history_memory, prepare_batch, run_group

__all__ = ["simulate_summaries", "DETAIL_COLUMNS", "SUMMARY_COLUMNS"]

#: Columns given for every fatigue detail (the first detail's carry no suffix).
DETAIL_COLUMNS = (
    "s_re_mpa",
    "n_cycles",
    "peak_stress_mpa",
    "static_peak_stress_mpa",
    "daf",
    "max_range_mpa",
)
#: The result columns of a crossing (first detail), as stored for every DOE run.
SUMMARY_COLUMNS = (*DETAIL_COLUMNS, "min_tyre_force_kn")


def simulate_summaries(
    bridge,
    vehicles: VehicleModel | Sequence[VehicleModel],
    roads: RoadProfile | Sequence[RoadProfile],
    speeds: float | Sequence[float] | np.ndarray,
    *,
    lane: int | Sequence[int] = 0,
    lateral_offset_m: float | Sequence[float] = 0.0,
    rng: np.random.Generator | Sequence[np.random.Generator] | None = None,
    options: SolverOptions | None = None,
    cycle_options: CycleOptions | None = None,
    chunk_size: int = 256,
    progress: bool = False,
    **option_overrides,
):
    """Many crossings, summarised without keeping their histories.

    Crossings are integrated ``chunk_size`` at a time; rainflow counting and S_re
    run compiled over each chunk, and only one chunk's stress histories exist
    at once. Results equal :func:`simulate_batch` (same seeds, same numbers).

    Returns
    -------
    pandas.DataFrame, one row per crossing in input order: ``vehicle, speed_mps,
    phi_n0, lane, lateral_y_m, s_re_mpa, n_cycles, peak_stress_mpa,
    static_peak_stress_mpa, daf, max_range_mpa, min_tyre_force_kn`` (for the first detail; with
    several details, columns for the others are suffixed ``:<detail name>``).
    """
    import pandas as pd

    from ..fatigue._rainflow import batch_sre

    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or int(chunk_size) < 1
    ):
        raise InputError(f"chunk_size must be an integer >= 1, got chunk_size={chunk_size!r}")
    cyc = cycle_options or CycleOptions()
    half_w = {"half": 0.5, "full": 1.0, "ignore": 0.0}[cyc.half_cycles]
    prep = prepare_batch(
        bridge, vehicles, roads, speeds, lane, lateral_offset_m, rng, options, option_overrides
    )
    mm = bridge.modal
    check_history_memory(prep, bridge, int(chunk_size), len(mm.details) + 2)
    names = [d.name for d in mm.details]
    cols: dict[str, np.ndarray] = {}
    per_detail = DETAIL_COLUMNS
    for d, name in enumerate(names):
        for c in per_detail:
            cols[c if d == 0 else f"{c}:{name}"] = np.zeros(prep.n)
    min_force = np.zeros(prep.n)
    lat_all = np.zeros(prep.n)
    chunks = [
        g[j : j + int(chunk_size)] for g in prep.groups() for j in range(0, len(g), int(chunk_size))
    ]
    it = chunks
    if progress:
        from tqdm import tqdm

        it = tqdm(chunks, unit="chunk", desc=f"{prep.n} crossings")
    for idx in it:
        g = run_group(bridge, prep, idx, keep_modal=False, keep_forces=False)
        lengths = g.lengths()
        for d, name in enumerate(names):
            sfx = "" if d == 0 else f":{name}"
            hist = np.ascontiguousarray(g.stress[:, :, d])
            s_re, n_c = batch_sre(
                hist,
                lengths,
                float(cyc.m),
                float(cyc.cutoff_mpa),
                float(cyc.cutoff_fraction),
                half_w,
            )
            peak = np.array([hist[k, : lengths[k]].max() for k in range(len(idx))])
            cols["s_re_mpa" + sfx][idx] = s_re
            cols["n_cycles" + sfx][idx] = n_c
            cols["peak_stress_mpa" + sfx][idx] = peak
            cols["static_peak_stress_mpa" + sfx][idx] = g.static_peak[:, d]
            st = g.static_peak[:, d]
            cols["daf" + sfx][idx] = np.where(
                st > 1e-6, peak / np.where(st > 1e-6, st, 1.0), np.nan
            )
            # the largest rainflow range is the history's max - min
            cols["max_range_mpa" + sfx][idx] = peak - np.array(
                [hist[k, : lengths[k]].min() for k in range(len(idx))]
            )
        min_force[idx] = g.min_force
        lat_all[idx] = g.lateral_y
    return pd.DataFrame(
        {
            "vehicle": [v.name for v in prep.vehicles],
            "speed_mps": prep.speeds,
            "phi_n0": [float(r.phi_n0) for r in prep.roads],
            "lane": [int(x) for x in prep.lanes],
            "lateral_y_m": lat_all,
            **cols,
            "min_tyre_force_kn": min_force / 1e3,
        }
    )
