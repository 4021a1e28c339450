"""DOE throughput: runs/s with 1 and 2 local workers and through a Dask LocalCluster.

Default scenario (``experiments/configs/paper.toml``): a Sobol design of
``--points`` points x ``--replicates`` road replicates over speed, ln phi(n0),
corrosion penetration (17 levels) and vehicle type, each run a full coupled
crossing with rainflow and S_re, written to a fresh SQLite store. Each
configuration starts from a fresh store in a fresh process pool / cluster,
so process start-up and modal builds are part of the time (as for a user).

Run: ``.venv/bin/python benchmarks/bench_doe.py [--points 128] [--replicates 2] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import physics
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace
from surrogate.runner import run_doe
from surrogate.store import RunStore
from surrogate.version import physics_model_version

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description="DOE runs/s: 1 and 2 workers, Dask LocalCluster")
    ap.add_argument("--points", type=int, default=128)
    ap.add_argument("--replicates", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=32)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = physics.load_scenario(PAPER)
    doe = DoeConfig.from_scenario(sc, n_points=args.points, replicates=args.replicates)
    space = DesignSpace.from_scenario(sc, doe)
    design = space.design(doe.n_points, doe.replicates, seed=doe.seed)
    version = physics_model_version(sc)
    # warm the numba cache once so that no configuration pays the compilation
    with tempfile.TemporaryDirectory() as d, RunStore(Path(d) / "w.sqlite", version) as st:
        run_doe(sc, design.iloc[:2], st, names=space.names, progress=False)
    results = {"cores": os.cpu_count(), "runs": len(design)}

    def timed(label, **kw):
        with tempfile.TemporaryDirectory() as d, RunStore(Path(d) / "s.sqlite", version) as st:
            t0 = time.perf_counter()
            rep = run_doe(
                sc, design, st, names=space.names, chunk_size=args.chunk, progress=False, **kw
            )
            wall = time.perf_counter() - t0
        assert rep.n_run == len(design) and rep.n_failed == 0
        results[f"{label}_wall_s"] = wall
        results[f"{label}_runs_per_s"] = len(design) / wall

    timed("local_1_worker", workers=1)
    timed("local_2_workers", workers=2)
    from distributed import LocalCluster

    t0 = time.perf_counter()
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        results["dask_cluster_start_s"] = time.perf_counter() - t0
        timed("dask_localcluster_2_workers", scheduler=cluster.scheduler_address)
    results["scaling_2_vs_1_workers"] = (
        results["local_2_workers_runs_per_s"] / results["local_1_worker_runs_per_s"]
    )
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for k, v in results.items():
            print(f"{k:40s} {v:.4g}" if isinstance(v, float) else f"{k:40s} {v}")


if __name__ == "__main__":
    main()
