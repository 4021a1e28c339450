"""Surrogate benchmark: training time, prediction throughput, and the accuracy targets.

Quick preset (``experiments/configs/quick.toml``, its ``[surrogate]`` settings):

1. **Training time** on 2,000 runs (500 Sobol points x 4 road-phase replicates; target
   < 60 s on this machine), median of ``--repeat`` fits.
2. **Throughput** of ``predict`` (E[D_p]) on 1,000,000 rows in batch on the CPU, from a
   DataFrame (with the level checks and the box check) and from a tensor (target
   >= 1,000,000 per s), and of ``predict_distribution`` (every column) from the
   DataFrame; medians of ``--repeat`` alternating timings per ``--threads`` count.
3. **Accuracy** of a model trained on ``--train-store`` (or given by ``--model``):
   on a validation DOE of ``--val-points`` fresh points x ``--val-replicates``
   replicates, per lane: mean z^2 <= 2 and noise-corrected R^2 >= 0.98 of mean ln D_p,
   coverage of the 50 / 90 % single-run intervals within 5 points of nominal.
4. **What the reliability stage uses**: at fixed states (roughness class, corrosion
   penetration, lane, vehicle) spanning the design, the mean of E[D_p] over
   ``--speeds`` speeds drawn from the scenario's traffic speed distribution against
   the physics mean over the same speeds with ``--reps`` replicates each (twice as many
   on the roughest roads): within max(3 %, 2.5 SE), SE the standard error of the
   physics mean from the road-phase scatter at each speed (the speeds are shared).
   Each state also says where a miss comes from
   (:func:`surrogate.validation.damage_error_sources`): the mean of ln D_p, its spread
   (E[D_p] = exp(mu + sigma^2 / 2)), or the shape of the law (the lognormal mean from
   the physics replicates' own log moments against their mean of D_p).

Run: ``.venv/bin/python benchmarks/bench_surrogate.py --train-store runs.sqlite`` (JSON on stdout).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch  # before any physics kernel runs here (see surrogate.load_torch)

import physics
from surrogate import StressSurrogate
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace, replicate_seed
from surrogate.runner import evaluate_runs, run_doe
from surrogate.store import RunStore
from surrogate.surrogate_config import SurrogateConfig
from surrogate.validation import damage_error_sources, evaluate
from surrogate.version import physics_model_version

QUICK = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "quick.toml"


def _doe(sc, path: Path, n: int, reps: int, seed: int) -> pd.DataFrame:
    doe = DoeConfig.from_scenario(sc)
    space = DesignSpace.from_scenario(sc, doe)
    with RunStore(path, physics_model_version(sc)) as st:
        run_doe(sc, space.design(n, reps, seed=seed), st, names=space.names, progress=False)
        return st.to_frame()


def training_time(sc, cfg, tmp: Path, repeat: int) -> dict:
    df = _doe(sc, tmp / "t2000.sqlite", 500, 4, seed=4242)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        StressSurrogate(**cfg.estimator_params(sc.cycles.m)).fit(df)
        times.append(time.perf_counter() - t0)
    return {"train_runs": len(df), "train_s_median": statistics.median(times), "target_s": 60}


def _inputs(model, n: int) -> tuple[pd.DataFrame, torch.Tensor]:
    """``n`` rows drawn uniformly in the training box, as a DataFrame (levels as their
    values: vehicle a string column, lane an int one) and as the equivalent tensor."""
    rng = np.random.default_rng(0)
    cols = {}
    for c in model.input_names_:
        if c in model.levels_:
            lv = np.array(model.levels_[c], dtype=object)
            cols[c] = lv[rng.integers(0, len(lv), n)]
        else:
            lo, hi = model.bounds_[c]
            cols[c] = rng.uniform(lo, hi, n)
    X = pd.DataFrame(cols)
    X["lane"] = X["lane"].astype(int)
    t = torch.tensor(
        np.column_stack(
            [
                cols[c]
                if c not in model.levels_
                else pd.Categorical(cols[c], categories=list(model.levels_[c])).codes
                for c in model.input_names_
            ]
        ),
        dtype=torch.float32,
    )
    return X, t


def throughput(model, repeat: int, threads: list[int | None], n: int = 1_000_000) -> list:
    """Rows per second of ``predict`` (E[D_p]) on ``n`` rows from a DataFrame (encoding,
    level and box checks included) and from a tensor (under ``torch.no_grad()``, checks
    included), and of ``predict_distribution`` from the DataFrame (every column), for each
    torch thread count in ``threads``; medians (and the range) of ``repeat`` timings, the
    repetitions of all cases alternating so that a change of load hits them alike; the
    load average (1 min) before and after."""
    X, t = _inputs(model, n)

    def tensor():
        with torch.no_grad():
            return model.predict(t)

    cases = {
        "dataframe": lambda: model.predict(X),
        "tensor": tensor,
        "distribution": lambda: model.predict_distribution(X),
    }
    own = torch.get_num_threads()
    out = []
    for nt in threads:
        torch.set_num_threads(nt or own)
        load0 = os.getloadavg()[0]
        for fn in cases.values():
            fn()  # warm-up (compiles the batch path's loops on a first run)
        ts: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(repeat):
            for k, fn in cases.items():
                t0 = time.perf_counter()
                fn()
                ts[k].append(time.perf_counter() - t0)
        r = {"rows": n, "threads": torch.get_num_threads(), "load_1min": [load0]}
        for k, v in ts.items():
            r[f"{k}_per_s"] = n / statistics.median(v)
            r[f"{k}_per_s_range"] = [n / max(v), n / min(v)]
        r["load_1min"].append(os.getloadavg()[0])
        r["target_per_s"] = 1_000_000
        out.append(r)
    torch.set_num_threads(own)
    return out


def accuracy(model, sc, tmp: Path, points: int, reps: int) -> dict:
    cfg = SurrogateConfig.from_scenario(sc)
    val = _doe(sc, tmp / "val.sqlite", points, reps, seed=cfg.validation_seed + 1)
    res = evaluate(model, val)
    for v in res.values():
        v["ok_z2"] = v["mean_z2"] <= 2.0
        v["ok_r2"] = v["r2_noise_corrected"] >= 0.98
        v["ok_coverage"] = (
            abs(v["coverage_50"] - 0.5) <= 0.05 and abs(v["coverage_90"] - 0.9) <= 0.05
        )
    return res


def _states(model) -> list[dict]:
    lo_p, hi_p = model.bounds_["penetration_um"]
    # class centres (geometric) of phi(n0): good 4e-6, average 16e-6, poor 64e-6 m^3/cycle
    good, average, poor = np.log(4e-6), np.log(16e-6), np.log(64e-6)
    lv = model.levels_
    return [
        {"log_phi_n0": good, "penetration_um": lo_p, "lane": 0, "vehicle": "hs20"},
        {"log_phi_n0": average, "penetration_um": hi_p, "lane": 0, "vehicle": "hs20"},
        {"log_phi_n0": poor, "penetration_um": 0.5 * (lo_p + hi_p), "lane": 0, "vehicle": "hs20"},
        {"log_phi_n0": good, "penetration_um": hi_p, "lane": 1, "vehicle": "hs20"},
        {"log_phi_n0": poor, "penetration_um": lo_p, "lane": 1, "vehicle": lv["vehicle"][-1]},
        {"log_phi_n0": average, "penetration_um": lo_p, "lane": 0, "vehicle": lv["vehicle"][-1]},
        {"log_phi_n0": good, "penetration_um": hi_p, "lane": 0, "vehicle": lv["vehicle"][-1]},
        {"log_phi_n0": average, "penetration_um": hi_p, "lane": 1, "vehicle": "hs20"},
    ]


def speed_averaged(model, sc, n_speeds: int, reps: int, seed: int = 7) -> list[dict]:
    """Speed-averaged E[D_p]: surrogate vs physics at fixed states, same speeds."""
    rng = np.random.default_rng(seed)
    sp = sc.traffic.speed
    out = []
    for k, st in enumerate(_states(model)):
        speeds = sp.sample(n_speeds, rng)
        r = 2 * reps if st["log_phi_n0"] >= np.log(64e-6) - 1e-9 else reps
        runs = []
        for s in speeds:
            inp = {"speed_mps": float(s), **{c: st[c] for c in st}}
            inp["log_phi_n0"] = float(inp["log_phi_n0"])
            inp["penetration_um"] = float(inp["penetration_um"])
            for j in range(r):
                runs.append({"inputs": inp, "seed": replicate_seed(inp, j, 1000 + k)})
        res = evaluate_runs(sc, runs)
        d = np.array(
            [x["outputs"]["n_cycles"] * x["outputs"]["s_re_mpa"] ** sc.cycles.m for x in res]
        ).reshape(n_speeds, r)
        phys = float(d.mean())
        se = float(np.sqrt(np.mean(d.var(axis=1, ddof=1) / r) / n_speeds))
        X = pd.DataFrame([{**st, "speed_mps": float(s)} for s in speeds])[model.input_names_]
        pred = model.predict_distribution(X)
        sur = float(pred.damage_mean.mean())
        tol = max(0.03, 2.5 * se / phys)
        mu, sd = pred.log_damage_mean.to_numpy(), pred.log_damage_std.to_numpy()
        src = damage_error_sources(d, mu, sd)
        out.append(
            {
                **{c: (float(v) if not isinstance(v, str) else v) for c, v in st.items()},
                "replicates": r,
                "physics": phys,
                "physics_se_rel": se / phys,
                "surrogate": sur,
                "rel_error": sur / phys - 1,
                "tolerance": tol,
                "ok": abs(sur / phys - 1) <= tol,
                **src,
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="surrogate: training time, throughput, accuracy")
    ap.add_argument("--config", type=Path, default=QUICK)
    ap.add_argument("--train-store", type=Path, default=None, help="store of the accuracy model")
    ap.add_argument("--model", type=Path, default=None, help="or a trained model file")
    ap.add_argument("--val-points", type=int, default=64)
    ap.add_argument("--val-replicates", type=int, default=32)
    ap.add_argument("--speeds", type=int, default=64)
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--threads",
        default=None,
        help="torch threads of the prediction timing, a comma list (e.g. 1,2; default: torch's)",
    )
    ap.add_argument("--skip", default="", help="comma list of: train,throughput,accuracy,speed")
    args = ap.parse_args()
    sc = physics.load_scenario(args.config)
    cfg = SurrogateConfig.from_scenario(sc)
    skip = set(filter(None, args.skip.split(",")))
    res = {"cores": os.cpu_count()}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if "train" not in skip:
            res["training"] = training_time(sc, cfg, tmp, args.repeat)
        if args.model is not None:
            # the physics version must match the scenario where physics runs are compared
            needs_version = not {"accuracy", "speed"} <= skip
            model = StressSurrogate.load(args.model, scenario=sc if needs_version else None)
        elif args.train_store is not None:
            with RunStore(args.train_store, readonly=True) as st:
                df = st.to_frame()
        else:  # the training benchmark's 2,000 runs (run here when it was skipped)
            df = _doe(sc, tmp / "t2000.sqlite", 500, 4, seed=4242)
        if args.model is None:
            t0 = time.perf_counter()
            model = StressSurrogate(**cfg.estimator_params(sc.cycles.m)).fit(df)
            res["accuracy_model_fit_s"] = time.perf_counter() - t0
        res["model"] = {
            "form": model.form,
            "hidden": list(model.hidden),
            "speed_harmonics": model.speed_harmonics,
            "train_runs": model.n_train_runs_,
        }
        if "throughput" not in skip:
            threads = [int(v) for v in args.threads.split(",")] if args.threads else [None]
            res["throughput"] = throughput(model, args.repeat, threads)
        if "accuracy" not in skip:
            res["accuracy"] = accuracy(model, sc, tmp, args.val_points, args.val_replicates)
        if "speed" not in skip:
            res["speed_averaged"] = speed_averaged(model, sc, args.speeds, args.reps)
    print(json.dumps(res, indent=2, default=float))


if __name__ == "__main__":
    main()
