"""Benchmark: the 100-year beta(t) on a trained surrogate, and FORM's cost per block.

Setup (not timed): a small StressSurrogate trained on a 48-point x 4-replicate DOE of
the quick preset; the scenario is quick.toml with a 100-year life in yearly blocks, the
random variables of quick.toml (critical damage, S-N constant, stress model error, corrosion A
and B) and the surrogate stress source. Timed: ``life_curve`` (schedule, stress table,
FORM on the fatigue mode and on the plate-consumption mode of every block, all blocks in
lock step from the origin, and importance sampling at the life), median of ``--repeats``
runs in one process. Reported: wall time against the 1 s target, FORM iterations and
limit-state calls per block on the fatigue mode (targets <= 10 and <= 30), the life and
IS's beta at it. ``--model FILE.pt`` reuses a saved surrogate (trained and saved if absent).

    python benchmarks/bench_life.py [--repeats 3] [--model FILE.pt] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
import tomllib
import warnings
from importlib import resources
from pathlib import Path

import numpy as np


def _scenario():
    from physics import scenario_from_mapping

    d = tomllib.loads(resources.files("experiments").joinpath("configs/quick.toml").read_text())
    d["deterioration"].update(service_life_years=100.0, block_years=1.0)
    d["reliability"] = {
        "stress": {"source": "surrogate"},
        "importance_at_life": True,
        "random": d["reliability"].get("random", {}),  # quick.toml's: B truncated at 1
    }
    return scenario_from_mapping(d)


def _model(sc):
    from surrogate import StressSurrogate
    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace
    from surrogate.runner import run_doe
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    doe = DoeConfig.from_scenario(sc, n_points=48, replicates=4, seed=5)
    space = DesignSpace.from_scenario(sc, doe)
    with (
        tempfile.TemporaryDirectory() as tmp,
        RunStore(Path(tmp) / "runs.sqlite", physics_model_version(sc)) as st,
    ):
        run_doe(sc, space.design(48, 4, seed=5), st, names=space.names, progress=False)
        return StressSurrogate(hidden=(16,), epochs=60, random_state=3).fit(st.to_frame())


def main() -> None:
    from reliability.form import form_batch
    from reliability.life import life_curve, life_limit_state
    from surrogate import StressSurrogate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--model", default=None, help="saved surrogate (trained and saved if absent)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    sc = _scenario()
    if args.model and Path(args.model).exists():
        model = StressSurrogate.load(args.model)
    else:
        model = _model(sc)
        if args.model:
            Path(args.model).parent.mkdir(parents=True, exist_ok=True)
            model.save(args.model)
    life_curve(sc, model)  # warm-up: imports, torch, bridge cache
    times, curve = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        curve = life_curve(sc, model)
        times.append(time.perf_counter() - t0)
    # FORM on the fatigue mode alone, all blocks in lock step as in life_curve
    ls = life_limit_state(sc, model)
    blocks = np.arange(ls.loads.n_blocks)
    res = form_batch(ls.for_blocks(blocks), ls.joint(), blocks.size)
    iters = np.array([r.n_iter for r in res])
    calls = np.array([r.n_calls for r in res])
    is_ = curve.attrs["importance_sampling"] or {}
    out = {
        "blocks": int(len(curve)),
        "life_curve_median_s": statistics.median(times),
        "life_curve_times_s": times,
        "target_s": 1.0,
        "life_years": curve.attrs["life_years"],
        "beta_is_at_life": is_.get("beta"),
        "beta_form_at_life": is_.get("beta_form"),
        "is_cov": is_.get("cov"),
        "fatigue_form_iterations": {
            "median": float(np.median(iters)),
            "max": int(iters.max()),
            "first_block": int(iters[0]),
            "share_le_10": float(np.mean(iters <= 10)),
        },
        "fatigue_form_calls": {
            "median": float(np.median(calls)),
            "max": int(calls.max()),
            "share_le_30": float(np.mean(calls <= 30)),
        },
        "n_outside_box_last_block": int(curve["n_outside_box"].iloc[-1]),
    }
    print(
        json.dumps(out, indent=2)
        if args.json
        else "\n".join(f"{k:28s} {v}" for k, v in out.items())
    )


if __name__ == "__main__":
    main()
