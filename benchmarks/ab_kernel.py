"""Two versions of the RK4 kernel source on the same batch, alternating, in one process.

Run: ``.venv/bin/python benchmarks/ab_kernel.py OLD.py [NEW.py] [--repeats N] [--json]``,
e.g. with ``git show 4c806a1:physics/dynamics/_kernel.py > /tmp/old_kernel.py``; ``NEW``
defaults to the installed ``physics/dynamics/_kernel.py``.

Both sources are compiled fresh (``cache=True`` replaced by ``cache=False`` in temporary
copies): numba's cached object code names its functions by the module that wrote the cache,
so two cached copies of one module in one process would link to the same functions and the
comparison would time one kernel twice. The batch is ``bench_crossing.py``'s: 256 default
HS20 crossings, independent good roads, speeds 10–30 m/s, through ``simulate_summaries``
(histories not kept). Each repeat runs both, in alternating order; printed are the medians of the whole
batch and of the compiled integration alone (crossings per second), the median ratios of the
paired repeats, and the largest relative difference of each summary column (round-off only,
if the change is meant to keep the numbers).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import physics
from physics.dynamics import solver

ROOT = Path(__file__).resolve().parents[1]


def _fresh_module(path: Path, name: str, tmp: Path):
    src = path.read_text().replace("cache=True", "cache=False")
    copy = tmp / f"{name}.py"
    copy.write_text(src)
    spec = importlib.util.spec_from_file_location(f"physics.dynamics.{name}", copy)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="kernel source to compare against")
    ap.add_argument("new", type=Path, nargs="?", default=ROOT / "physics/dynamics/_kernel.py")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    for p in (args.old, args.new):
        if not p.is_file():
            ap.error(f"no such kernel source: {p}")
    with tempfile.TemporaryDirectory() as tmp:
        mods = [_fresh_module(p, f"_ab{i}", Path(tmp)) for i, p in enumerate((args.old, args.new))]
        bridge, truck = physics.GirderBridge(), physics.HS20Truck()
        rng = np.random.default_rng(0)
        speeds = rng.uniform(10, 30, args.batch)
        seeds = rng.integers(0, 2**31, args.batch)
        roads = [physics.RoadProfile.from_class("good", seed=int(s)) for s in seeds]
        integ: list[list[float]] = [[], []]
        wall: list[list[float]] = [[], []]
        res = [None, None]

        def timed(i):
            def run(*a):
                t = time.perf_counter()
                mods[i].integrate(*a)
                integ[i].append(time.perf_counter() - t)

            return run

        orig = solver._integrator
        try:
            for r in range(args.repeats + 1):  # the first round compiles
                for i in (0, 1) if r % 2 else (1, 0):  # old-new, new-old: no order bias
                    solver._integrator = lambda opts, i=i: timed(i)
                    t = time.perf_counter()
                    res[i] = physics.simulate_summaries(
                        bridge, truck, roads, speeds, chunk_size=args.batch
                    )
                    wall[i].append(time.perf_counter() - t)
                    if r == 0:
                        integ[i].clear()
                        wall[i].clear()
        finally:
            solver._integrator = orig
    n = args.batch
    w, g = np.array(wall), np.array(integ)
    out = {
        "old_crossings_per_s": float(np.median(n / w[0])),
        "new_crossings_per_s": float(np.median(n / w[1])),
        "old_integration_per_s": float(np.median(n / g[0])),
        "new_integration_per_s": float(np.median(n / g[1])),
        "ratio_whole_batch": float(np.median(w[0] / w[1])),
        "ratio_integration": float(np.median(g[0] / g[1])),
    }
    for c in res[0].columns:
        if res[0][c].dtype.kind == "f":
            a, b = res[0][c].to_numpy(), res[1][c].to_numpy()
            scale = np.maximum(np.abs(a), np.finfo(float).tiny)
            out[f"max_rel_diff_{c}"] = float(np.nanmax(np.abs(a - b) / scale))
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for k, v in out.items():
            print(f"{k:40s} {v:.4g}")


if __name__ == "__main__":
    main()
