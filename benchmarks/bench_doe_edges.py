"""Which training DOE makes the surrogate most accurate: edge densities, antithetic partners?

Default scenario (``experiments/configs/paper.toml``, its ``[doe]`` and ``[surrogate]``).
For each ``--setting`` (a name and overrides of ``[doe]``: ``edge_weight`` pairs, ranges,
``n_points``, ``antithetic_below_phi_n0``) and each ``--seeds`` design seed: the scenario's
DOE with that setting, the surrogate trained on it, and scored on

1. the report's validation DOE ("R": ``[surrogate] validation_points`` x
   ``validation_replicates`` fresh Sobol' points at ``validation_seed``, uniform over the
   box whatever the setting, as ``bridgelife train`` and the report run it), and on one
   more such DOE per ``--validation-seeds`` entry: mean z^2 of the
   mean ln D_p, noise-corrected R^2, single-run coverage, per lane; and (on R) mean z^2 by
   quartile of the speed, the penetration and ln phi(n0), where the edge error shows;
2. the speed-averaged E[D_p] at the 8 fixed states of ``bench_surrogate.py``
   (``speed_averaged``: 64 speeds from the traffic's speed law, rng seed 7) against a
   32-replicate physics reference (the first 4 / 8 replicates are the ones
   ``bench_surrogate.py`` runs): relative error, within max(3 %, 2.5 SE)?

The seed scatter of mean z^2 at 8,192 runs is large (2.3-4.4 per lane between design
seeds on R): compare settings over several seeds, not one. Stores and models are kept in
``--work`` (runs already stored are not rerun; a model file is reused), so a second call
only scores.

Run: ``.venv/bin/python benchmarks/bench_doe_edges.py --work /tmp/edges --seeds 2014 1
--setting uniform --setting "edges=speed_mps:0.5,penetration_um:0.5"`` (JSON on stdout;
one line per model on stderr as it finishes). The antithetic study of the paper preset
(``surrogate/model.py``; its figures are from R and two more validation DOEs at other
Sobol' seeds, e.g. ``--validation-seeds 4101 4102``): ``--seeds 6001 6002 --setting
preset --setting "independent=antithetic_below_phi_n0:none" --setting
"everywhere=antithetic_below_phi_n0:1;n_points:8192"`` (1 m^3/cycle is above
every road: a partner for every point).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import torch  # before any physics kernel runs here (see surrogate.load_torch)

import physics
from surrogate import StressSurrogate
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace, replicate_seed
from surrogate.runner import evaluate_runs, run_doe, run_validation_doe
from surrogate.store import RunStore
from surrogate.surrogate_config import SurrogateConfig
from surrogate.validation import evaluate
from surrogate.version import physics_model_version

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_surrogate import _states  # noqa: E402

PAPER = Path(__file__).resolve().parents[1] / "experiments" / "configs" / "paper.toml"
REF_REPLICATES = 32


def parse_setting(text: str) -> tuple[str, dict]:
    """``name`` or ``name=input:w,...[;edge_shape:a][;speed_range_mps:lo:hi][;n_points:n]
    [;antithetic_below_phi_n0:x|none]`` -> overrides."""
    name, _, spec = text.partition("=")
    over: dict = {}
    for part in filter(None, spec.split(";")):
        key = part.split(":")[0]
        if key == "n_points":
            over["n_points"] = int(part.split(":")[1])
        elif key == "antithetic_below_phi_n0":
            v = part.split(":")[1]
            over[key] = None if v.lower() == "none" else float(v)
        elif key == "edge_shape":
            over["edge_shape"] = float(part.split(":")[1])
        elif "_range" in key:  # speed_range_mps:lo:hi, phi_n0_range:lo:hi, ...
            k, lo, hi = part.split(":")
            over[k] = (float(lo), float(hi))
        else:
            over["edge_weight"] = tuple(
                (k, float(w)) for k, w in (x.split(":") for x in part.split(","))
            )
    return name, over


def reference_states(sc, work: Path, bounds_pen: tuple[float, float]) -> pd.DataFrame:
    """Physics D_p at the benchmark's 8 states x 64 speeds x 32 replicates (cached)."""
    path = work / f"states_R{REF_REPLICATES}.parquet"
    if path.exists():
        return pd.read_parquet(path)

    class _Box:  # the states need only the model's penetration bounds and levels
        bounds_ = {"penetration_um": bounds_pen}
        levels_ = {"vehicle": tuple(sorted(sc.traffic.mix))}

    rng = np.random.default_rng(7)
    rows = []
    for k, st in enumerate(_states(_Box())):
        speeds = sc.traffic.speed.sample(64, rng)
        runs, meta = [], []
        for i, s in enumerate(speeds):
            inp = {"speed_mps": float(s), **st}
            inp["log_phi_n0"] = float(inp["log_phi_n0"])
            inp["penetration_um"] = float(inp["penetration_um"])
            for j in range(REF_REPLICATES):
                runs.append({"inputs": inp, "seed": replicate_seed(inp, j, 1000 + k)})
                meta.append({"state": k, "speed_idx": i, "rep": j, **inp})
        for m, x in zip(meta, evaluate_runs(sc, runs), strict=True):
            m["d_p"] = x["outputs"]["n_cycles"] * x["outputs"]["s_re_mpa"] ** sc.cycles.m
        rows += meta
    df = pd.DataFrame(rows)
    df.to_parquet(path)
    return df


def state_errors(model, ref: pd.DataFrame) -> list[dict]:
    out = []
    for _, g in ref.groupby("state"):
        d = g.pivot(index="speed_idx", columns="rep", values="d_p").to_numpy()
        X = g[g.rep == 0].sort_values("speed_idx")[model.input_names_]
        sur = float(model.predict(X).mean())
        phys = float(d.mean())
        se = float(np.sqrt(np.mean(d.var(axis=1, ddof=1) / d.shape[1]) / d.shape[0]))
        tol = max(0.03, 2.5 * se / phys)
        out.append(
            {"rel_error": sur / phys - 1, "tolerance": tol, "ok": abs(sur / phys - 1) <= tol}
        )
    return out


def quartile_z2(model, val: pd.DataFrame, m: float) -> dict:
    """Mean z^2 of the mean ln D_p by quartile of each continuous input, per lane."""
    df = val[val.status == "ok"].copy()
    df["y"] = np.log(df.n_cycles) + m * np.log(df.s_re_mpa)
    g = df.groupby("point_id")
    pts = g.first()[model.input_names_].reset_index(drop=True)
    ybar, se = g.y.mean().to_numpy(), (g.y.std() / np.sqrt(g.y.count())).to_numpy()
    z = (model.predict_distribution(pts)["log_damage_mean"].to_numpy() - ybar) / se
    out = {}
    for c in ("speed_mps", "penetration_um", "log_phi_n0"):
        q = pd.qcut(pts[c], 4, labels=False, duplicates="drop").to_numpy()
        out[c] = {
            f"lane_{lane}": [
                float(np.mean(z[(pts.lane.to_numpy() == lane) & (q == i)] ** 2)) for i in range(4)
            ]
            for lane in (0, 1)
        }
    return out


def one(sc, work: Path, name: str, over: dict, seed: int, vals: dict, ref) -> dict:
    doe = DoeConfig.from_scenario(sc, seed=seed, **over)  # (a None override is dropped)
    if "antithetic_below_phi_n0" in over and over["antithetic_below_phi_n0"] is None:
        doe = dataclasses.replace(doe, antithetic_below_phi_n0=None)  # off
    space = DesignSpace.from_scenario(sc, doe)
    store, mfile = work / f"{name}-{seed}.sqlite", work / f"m_{name}-{seed}.pt"
    t0 = time.perf_counter()
    design = space.design_of(doe)  # doe.seed is seed
    with RunStore(store, physics_model_version(sc)) as st:
        rep = run_doe(sc, design, st, names=space.names, progress=False)
        df = st.to_frame()
    t1 = time.perf_counter()
    if mfile.exists():
        model = StressSurrogate.load(mfile, scenario=sc)
    else:
        cfg = SurrogateConfig.from_scenario(sc)
        model = StressSurrogate(**cfg.estimator_params(sc.cycles.m)).fit(df)
        model.save(mfile)
    t2 = time.perf_counter()
    evs = {k: evaluate(model, v) for k, v in vals.items()}
    ev = evs["R"]
    se = state_errors(model, ref)
    err = np.array([s["rel_error"] for s in se])
    return {
        "setting": name,
        "overrides": {k: v for k, v in over.items()},
        "seed": seed,
        "runs": len(df),
        "runs_run_now": rep.n_run,
        "doe_s": t1 - t0,
        "train_s": t2 - t1,
        "antithetic_runs": int(df["antithetic"].sum()) if "antithetic" in df else 0,
        "validation": {
            lane: {
                k: ev[lane][k]
                for k in ("mean_z2", "r2_noise_corrected", "coverage_50", "coverage_90")
            }  # fmt: skip
            for lane in ("lane_0", "lane_1")
        },
        "mean_z2_by_validation_doe": {
            k: {lane: e[lane]["mean_z2"] for lane in ("lane_0", "lane_1")} for k, e in evs.items()
        },
        "mean_z2_over_validation_does": {
            lane: float(np.mean([e[lane]["mean_z2"] for e in evs.values()]))
            for lane in ("lane_0", "lane_1")
        },
        "z2_by_quartile": quartile_z2(model, vals["R"], sc.cycles.m),
        "states_rel_error": err.tolist(),
        "states_within": int(sum(s["ok"] for s in se)),
        "states_rms_rel_error": float(np.sqrt(np.mean(err**2))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description="surrogate accuracy with edge-dense DOEs")
    ap.add_argument("--config", type=Path, default=PAPER)
    ap.add_argument("--work", type=Path, required=True, help="folder of stores and models")
    ap.add_argument("--seeds", type=int, nargs="+", default=[2014, 1])
    ap.add_argument("--validation-seeds", type=int, nargs="*", default=[],
                    help="design seeds of more validation DOEs like R (same size)")  # fmt: skip
    ap.add_argument("--setting", action="append", default=None,
                    help="NAME or NAME=input:w,...[;edge_shape:a][;speed_range_mps:lo:hi]")  # fmt: skip
    args = ap.parse_args()
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", physics.ExtrapolationWarning)
    sc = physics.load_scenario(args.config)
    args.work.mkdir(parents=True, exist_ok=True)
    settings = [parse_setting(s) for s in (args.setting or ["uniform"])]
    vals = {"R": run_validation_doe(sc, args.work / "validation.sqlite")}
    base = SurrogateConfig.from_scenario(sc)
    for vs in args.validation_seeds:
        cfg = dataclasses.replace(base, validation_seed=vs)
        vals[f"V{vs}"] = run_validation_doe(sc, args.work / f"validation-{vs}.sqlite", config=cfg)
    pen = DesignSpace.from_scenario(sc, DoeConfig.from_scenario(sc)).variable("penetration_um")
    ref = reference_states(sc, args.work, (pen.low, pen.high))
    res = []
    for name, over in settings:
        for seed in args.seeds:
            r = one(sc, args.work, name, over, seed, vals, ref)
            v, a = r["validation"], r["mean_z2_over_validation_does"]
            print(f"{name} seed {seed}: {r['runs']} runs, z2 on R {v['lane_0']['mean_z2']:.2f} / "
                  f"{v['lane_1']['mean_z2']:.2f}, over {len(vals)} validation DOEs "
                  f"{a['lane_0']:.2f} / {a['lane_1']:.2f}, states {r['states_within']}/8 "
                  f"RMS {100 * r['states_rms_rel_error']:.1f} %", file=sys.stderr, flush=True)  # fmt: skip
            res.append(r)
    print(json.dumps({"scenario": str(args.config), "results": res}, indent=2, default=float))


if __name__ == "__main__":
    main()
