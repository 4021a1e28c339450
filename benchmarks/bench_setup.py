"""The Python around the RK4 kernel in a batch of crossings: where it goes, and old vs new.

Run: ``.venv/bin/python benchmarks/bench_setup.py [--base REV] [--repeats N] [--json]``.

The batch is benchmarks/bench_crossing.py's: 256 default HS20 crossings, good roads of
their own seeds, speeds 10–30 m/s, through ``simulate_summaries(..., chunk_size=256)``.
Each run's wall time is split into the compiled integration (timed around the kernel
call) and the rest, "set-up and rainflow": inputs checked, roads drawn, wheel lines,
vehicle arrays, start equilibria, static peaks, compiled rainflow / S_re and the table.

With ``--base REV`` the ``physics`` package of git revision REV (e.g. ``main``) is
loaded beside the working tree's as ``physics_base`` and the two run alternately on
the same inputs, each with its own kernel (timed around the call and subtracted, so
only the Python around it is compared; the kernel's layout of the wheel lines changed in
issue 12); medians and the ratio come from that one run, and the S_re of both are
compared (bitwise, and the largest relative difference: the kernels agree to round-off). The breakdown then times the solver's set-up functions one by one (those each
package has; nested ones are inside their callers' times), again alternating.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import physics

ROOT = Path(__file__).resolve().parents[1]

#: Set-up steps timed one by one (module path, function), where the package has them.
STEPS = (
    ("dynamics.solver", "prepare_batch"),
    ("dynamics.solver", "_rngs"),
    ("dynamics.solver", "_check_geometry"),
    ("dynamics.solver", "_wheel_line_blocks"),
    ("dynamics.solver", "_vehicle_block"),
    ("dynamics.solver", "_road_block"),
    ("dynamics.solver", "realise_batch"),
    ("dynamics.solver", "_start_equilibria"),
    ("fatigue._rainflow", "batch_sre"),
)


def load_base(rev: str, where: Path):
    """The ``physics`` package of git revision ``rev``, imported as ``physics_base``."""
    tar = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "physics"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=tar, check=True)
    (where / "physics").rename(where / "physics_base")
    sys.path.insert(0, str(where))
    return importlib.import_module("physics_base")


def batch(pkg, n: int) -> dict:
    rng = np.random.default_rng(0)
    speeds = rng.uniform(10, 30, n)
    roads = [pkg.RoadProfile.from_class("good", seed=int(s)) for s in rng.integers(0, 2**31, n)]
    return {
        "bridge": pkg.GirderBridge(),
        "vehicles": pkg.HS20Truck(),
        "roads": roads,
        "speeds": speeds,
    }


class Timed:
    """A package whose kernel call (its own kernel) is timed, run by run."""

    def __init__(self, pkg, n: int):
        integrate = importlib.import_module(f"{pkg.__name__}.dynamics._kernel").integrate

        self.pkg, self.args, self.kernel, self.steps = pkg, batch(pkg, n), [], {}
        self.n = n

        def timed(*a):
            t = time.perf_counter()
            integrate(*a)
            self.kernel.append(time.perf_counter() - t)

        pkg.dynamics.solver._integrator = lambda opts: timed

    def wrap_steps(self) -> None:
        for mod_name, fn in STEPS:
            mod = importlib.import_module(f"{self.pkg.__name__}.{mod_name}")
            if not hasattr(mod, fn):
                continue
            f = getattr(mod, fn)

            @functools.wraps(f)
            def g(*a, _f=f, _k=fn, **k):
                t = time.perf_counter()
                try:
                    return _f(*a, **k)
                finally:
                    self.steps.setdefault(_k, []).append(time.perf_counter() - t)

            setattr(mod, fn, g)  # summaries imports batch_sre when it runs: found there too
            summ = importlib.import_module(f"{self.pkg.__name__}.dynamics.summaries")
            if getattr(summ, fn, None) is f:  # imported by name there
                setattr(summ, fn, g)

    def run(self) -> tuple[float, float, np.ndarray]:
        a = self.args
        t = time.perf_counter()
        df = self.pkg.simulate_summaries(
            a["bridge"], a["vehicles"], a["roads"], a["speeds"], chunk_size=self.n
        )
        wall = time.perf_counter() - t
        return wall, self.kernel[-1], df["s_re_mpa"].to_numpy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", help="git revision to compare with (e.g. main)")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sides = {"new": Timed(physics, args.batch)}
    with tempfile.TemporaryDirectory() as tmp:
        if args.base:
            sides["base"] = Timed(load_base(args.base, Path(tmp)), args.batch)
        s_re = {k: s.run()[2] for k, s in sides.items()}  # warm up: compile or load caches
        wall: dict[str, list[float]] = {k: [] for k in sides}
        rest: dict[str, list[float]] = {k: [] for k in sides}
        for _ in range(args.repeats):
            for k, s in sides.items():
                w, kern, _ = s.run()
                wall[k].append(w)
                rest[k].append(w - kern)
        for s in sides.values():
            s.wrap_steps()
        for _ in range(args.repeats):
            for s in sides.values():
                s.run()
    out: dict[str, object] = {"batch_size": args.batch, "repeats": args.repeats}
    for k in sides:
        out[f"{k}_wall_ms"] = 1e3 * float(np.median(wall[k]))
        out[f"{k}_set_up_and_rainflow_ms"] = 1e3 * float(np.median(rest[k]))
        out[f"{k}_crossings_per_s"] = float(np.median(args.batch / np.array(wall[k])))
    if "base" in sides:
        out["set_up_ratio_base_to_new"] = float(
            np.median(np.array(rest["base"]) / np.array(rest["new"]))
        )
        out["s_re_bitwise_equal_to_base"] = bool(np.array_equal(s_re["new"], s_re["base"]))
        out["s_re_max_rel_diff_to_base"] = float(
            np.max(np.abs(s_re["new"] - s_re["base"]) / np.abs(s_re["base"]))
        )
    for side, s in sides.items():
        for k, v in s.steps.items():
            per_run = np.array(v).reshape(args.repeats, -1).sum(axis=1)
            out[f"{side}_step_{k}_ms"] = 1e3 * float(np.median(per_run))
    out["load_average_1_5_15_min"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:42s} {v:.4g}" if isinstance(v, float) else f"{k:42s} {v}")


if __name__ == "__main__":
    main()
