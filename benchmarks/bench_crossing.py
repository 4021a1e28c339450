"""Wall time of one default HS20 crossing (good road, 20 m/s) and where the time goes.

Run: ``.venv/bin/python benchmarks/bench_crossing.py [--repeats N] [--json]``.
Reports medians over repeats of: building the bridge's modal model (once per
bridge or corrosion state), the set-up of a crossing (road realisation, wheel
line functions, vehicle matrices), the compiled RK4 integration, and the
rainflow / S_re post-processing; plus a batch of 256 crossings (random speeds
10–30 m/s, independent good roads) for throughput, through ``simulate_batch``
(histories kept) and ``simulate_summaries`` (compiled rainflow, no histories),
with the peak Python-heap memory (tracemalloc) of each.
The summaries batch is also run with the pre-issue-12 kernel
(``benchmarks/_baseline_kernel.py``: one crossing per thread, shape functions at every
stage, dense vehicle matrices) swapped in, alternating with the current one on the same
inputs, so the ratios (whole batch, and the compiled integration alone) come from one run.
"One crossing" is what a user needs for one S_re: set-up, integration and
rainflow / S_re together; its parts are also given separately (set-up is the
total less the other two). The first call's numba compilation (or cache load) is reported separately.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import numpy as np

import physics
from physics.dynamics import solver


def _times(fn, repeats: int) -> list[float]:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return ts


def _median_time(fn, repeats: int) -> float:
    return float(np.median(_times(fn, repeats)))


def _spread(ts) -> str:
    """Median with the range over the repeats, for the README table."""
    return f"{np.median(ts):.4g} [{np.min(ts):.4g}, {np.max(ts):.4g}]"


@contextlib.contextmanager
def _kernel_swapped(integrate, seconds: list[float]):
    """Run the solver with ``integrate(*args, seconds=...)`` as its kernel; it appends its
    own wall time to ``seconds``."""
    orig = solver._integrator
    solver._integrator = lambda opts: lambda *a: integrate(*a, seconds=seconds)
    try:
        yield
    finally:
        solver._integrator = orig


def compare_kernels(bridge, truck, roads, speeds, repeats: int) -> dict:
    """Summaries of the batch with the current and the baseline kernel, alternating."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import _baseline_kernel

    from physics.dynamics import _kernel

    def new(*a, seconds):
        t = time.perf_counter()
        _kernel.integrate(*a)
        seconds.append(time.perf_counter() - t)

    # the baseline converts the product's shared line blocks to its per-crossing copies
    # (what the old set-up built) before its clock starts: counted in its batch wall time
    # (about 6 ms for 256 crossings, where the old set-up's own copy took about 1 ms less
    # than the new set-up plus the conversion: under 1 % of the whole-batch ratio, in the new
    # kernel's favour; the integration ratio excludes it)
    kernels = {"new": new, "baseline": _baseline_kernel.call}
    wall: dict[str, list[float]] = {k: [] for k in kernels}
    integ: dict[str, list[float]] = {k: [] for k in kernels}
    n = len(speeds)
    res = {}
    for k, f in kernels.items():  # compile or load the caches, and check agreement
        with _kernel_swapped(f, []):
            res[k] = physics.simulate_summaries(bridge, truck, roads, speeds, chunk_size=n)
    s_new, s_old = res["new"]["s_re_mpa"].to_numpy(), res["baseline"]["s_re_mpa"].to_numpy()
    for _ in range(repeats):
        for k, f in kernels.items():
            with _kernel_swapped(f, integ[k]):
                t = time.perf_counter()
                physics.simulate_summaries(bridge, truck, roads, speeds, chunk_size=n)
                wall[k].append(time.perf_counter() - t)
    w = {k: np.array(v) for k, v in wall.items()}
    ig = {k: np.array(v) for k, v in integ.items()}
    return {
        "summaries_new_crossings_per_s median [min, max]": _spread(n / w["new"]),
        "summaries_baseline_crossings_per_s median [min, max]": _spread(n / w["baseline"]),
        "summaries_new_crossings_per_s": float(np.median(n / w["new"])),
        "summaries_ratio_new_to_baseline": float(np.median(w["baseline"] / w["new"])),
        "integration_new_crossings_per_s": float(np.median(n / ig["new"])),
        "integration_baseline_crossings_per_s": float(np.median(n / ig["baseline"])),
        "integration_ratio_new_to_baseline": float(np.median(ig["baseline"] / ig["new"])),
        "set_up_and_rainflow_s (new, per batch)": float(np.median(w["new"] - ig["new"])),
        "s_re_max_rel_diff_new_vs_baseline": float(np.max(np.abs(s_new - s_old) / s_old)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--kernel-repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    t0 = time.perf_counter()
    physics.GirderBridge().modal  # noqa: B018 - warm scipy
    bridge_build = _median_time(lambda: physics.GirderBridge().modal, 5)
    bridge = physics.GirderBridge()
    truck = physics.HS20Truck()
    road = physics.RoadProfile.from_class("good", seed=1)
    t0 = time.perf_counter()
    c = physics.simulate(bridge, truck, road, 20.0)
    first_call = time.perf_counter() - t0

    # split one crossing into its parts by timing the pieces the solver calls
    from physics.dynamics import _kernel

    timings: dict[str, float] = {}
    orig = _kernel.integrate

    def timed_integrate(*a):
        t = time.perf_counter()
        orig(*a)
        timings["integrate"] = time.perf_counter() - t

    # "one crossing" is what a user gets S_re from: set-up, integration and rainflow/S_re
    parts = {"total": [], "integrate": [], "cycles": []}
    _kernel.integrate = timed_integrate
    try:
        for _ in range(args.repeats):
            t = time.perf_counter()
            c = physics.simulate(bridge, truck, road, 20.0)
            t_sim = time.perf_counter() - t
            t = time.perf_counter()
            _ = c.s_re  # rainflow + S_re (a cached property: computed here, once)
            t_cyc = time.perf_counter() - t
            parts["total"].append(t_sim + t_cyc)
            parts["integrate"].append(timings["integrate"])
            parts["cycles"].append(t_cyc)
    finally:
        _kernel.integrate = orig
    med = {k: float(np.median(v)) for k, v in parts.items()}
    med["setup"] = med["total"] - med["integrate"] - med["cycles"]

    rng = np.random.default_rng(0)
    speeds = rng.uniform(10, 30, args.batch)
    roads = [
        physics.RoadProfile.from_class("good", seed=int(s))
        for s in rng.integers(0, 2**31, args.batch)
    ]

    def run_batch():
        cs = solver.simulate_batch(bridge, truck, roads, speeds)
        return [x.s_re for x in cs]

    batch_ts = _times(run_batch, 5)
    batch_t = float(np.median(batch_ts))

    def run_summaries():
        return physics.simulate_summaries(bridge, truck, roads, speeds, chunk_size=args.batch)

    summ_ts = _times(run_summaries, 5)
    summ_t = float(np.median(summ_ts))
    kernels = compare_kernels(bridge, truck, roads, speeds, args.kernel_repeats)
    import tracemalloc

    tracemalloc.start()
    run_batch()
    _, peak_full = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    tracemalloc.start()
    run_summaries()
    _, peak_summ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = {
        "machine_cores": __import__("os").cpu_count(),
        "n_modes": bridge.modal.n_modes,
        "n_steps": int(c.time.size - 1),
        "dt_s": float(c.time[1] - c.time[0]),
        "first_call_s (compile or cache load)": first_call,
        "bridge_modal_build_s": bridge_build,
        "crossing_total_s (set-up + RK4 + rainflow/S_re)": med["total"],
        "crossing_total_ms median [min, max]": _spread(np.array(parts["total"]) * 1e3),
        "crossing_setup_s": med["setup"],
        "crossing_integrate_s": med["integrate"],
        "crossing_rainflow_s_re_s": med["cycles"],
        "batch_size": args.batch,
        "batch_wall_s (incl. rainflow)": batch_t,
        "batch_crossings_per_s": args.batch / batch_t,
        "batch_crossings_per_s median [min, max]": _spread(args.batch / np.array(batch_ts)),
        "summaries_crossings_per_s (no histories kept)": args.batch / summ_t,
        "summaries_crossings_per_s median [min, max]": _spread(args.batch / np.array(summ_ts)),
        "peak_memory_batch_with_histories_mb": peak_full / 2**20,
        "peak_memory_summaries_mb": peak_summ / 2**20,
        "ratio_batch_to_scalar_per_crossing": med["total"] / (batch_t / args.batch),
        "s_re_mpa": c.s_re,
        **kernels,
        "load_average_1_5_15_min": " ".join(f"{x:.2f}" for x in __import__("os").getloadavg()),
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:40s} {v:.4g}" if isinstance(v, float) else f"{k:40s} {v}")
        target = 0.5
        print(
            f"\none crossing: {med['total'] * 1e3:.1f} ms (target < {target * 1e3:.0f} ms): "
            f"{'OK' if med['total'] < target else 'MISSED'}"
        )
        rate, ratio = (
            kernels["summaries_new_crossings_per_s"],
            kernels["integration_ratio_new_to_baseline"],
        )
        print(
            f"batch of {args.batch}, histories not kept: {rate:.0f} crossings/s (target >= 1000): "
            f"{'OK' if rate >= 1000 else 'MISSED'}; integration {ratio:.2f}x the baseline kernel "
            f"(target >= 3): {'OK' if ratio >= 3 else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
