"""``bridgelife train``: fit the surrogate on a run store, validate it, save it.

Validation is part of training: whole design points are held out inside ``fit``; a
validation DOE of fresh points with many replicates (``[surrogate] validation_points``
x ``validation_replicates``) is run into its own store (resumable, never mixed into
the training store) and the model and the two baselines (quadratic response surface,
GP) are scored on it per lane. The metrics go into the model file's metadata.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from .common import add_common, emit, scenario
from .outputs import check_output, check_replaceable, output_dir, output_path, write_atomic

log = logging.getLogger("bridgelife")

__all__ = ["cmd_train", "add_parser"]

_COLS = [
    ("mean_z2", "mean z2", "{:.2f}"),
    ("mean_z2_se", "+- se", "{:.2f}"),  # standard error of mean z2 over the points
    ("r2_noise_corrected", "R2 (nc)", "{:.4f}"),
    ("r2_raw", "R2 raw", "{:.4f}"),
    ("rmse_noise_corrected", "RMSE nc", "{:.4f}"),
    ("damage_mean_rel_error", "E[D] err", "{:+.3f}"),  # 1 - mean(Dbar / Dhat)
    ("nll", "NLL", "{:.3f}"),
    ("coverage_50", "cov50", "{:.3f}"),
    ("coverage_90", "cov90", "{:.3f}"),
]


def add_parser(sub) -> None:
    """Add the ``train`` subcommand to the ``bridgelife`` subparsers."""
    p = sub.add_parser(
        "train",
        help="fit the surrogate of the per-passage damage D_p on a run store",
        description="Fit the torch surrogate of the per-passage damage sum D_p = N_c S_re^m "
        "(and of N_c, S_re) on a run store, hold out whole design points, run a fresh "
        "validation DOE with many replicates, compare with a quadratic response surface "
        "and a GP, print the per-lane metrics and save the model with them. An existing "
        "--out is replaced only if it is a BridgeLife model file; any other file is refused "
        "and left untouched.",
    )
    add_common(p)
    p.set_defaults(seed=None)
    for a in p._actions:  # the shared --seed is the road's; here it seeds the model
        if a.dest == "seed":
            a.help = "random_state of the model: split, initial weights (default [surrogate] seed)"
    p.add_argument("--store", type=Path, required=True, metavar="FILE", help="run store (SQLite)")
    p.add_argument(
        "--out", type=output_path("model"), required=True, metavar="FILE.pt", help="model file"
    )
    p.add_argument(
        "--validation-store",
        type=output_path("store"),
        default=None,
        metavar="FILE",
        help="store of the validation DOE (default: OUT with suffix .validation.sqlite)",
    )
    p.add_argument("--no-validation", action="store_true", help="skip the validation DOE")
    p.add_argument("--no-baselines", action="store_true", help="skip the baselines")
    p.add_argument("--epochs", type=int, default=None, help="override [surrogate] epochs")
    p.add_argument(
        "--plot", type=output_dir("plot"), default=None, metavar="DIR", help="write figures here"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)


def _validation_runs(sc, cfg, path: Path, progress: bool):
    from surrogate.runner import run_validation_doe

    return run_validation_doe(sc, path, config=cfg, progress=progress)


def _training_runs(args, sc):
    """The successful runs of ``--store``, refused unless its physics is the scenario's."""
    from physics import InputError
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    if not args.store.exists():
        raise InputError(f"run store {str(args.store)!r} does not exist")
    with RunStore(args.store, readonly=True) as st:
        _require_version(st, "run store", physics_model_version(sc),
                         ": use the --config the store was made with")  # fmt: skip
        df = st.to_frame()
    if df.empty:
        raise InputError(f"run store {str(args.store)!r} has no successful runs")
    return df


def _validation_path(args, cfg) -> Path | None:
    """The validation store's path, checked before any work (None: no validation DOE)."""
    from physics import InputError

    if args.no_validation or cfg.validation_points <= 0:
        return None
    vpath = args.validation_store or check_output(
        args.out.with_suffix(".validation.sqlite"), "store"
    )
    if vpath.resolve() == args.store.resolve():
        raise InputError("--validation-store must differ from --store (fresh points)")
    return vpath


def _check_validation_store(vpath: Path | None, sc) -> None:
    """An existing validation store must be a run store of the scenario's physics: checked
    before training (it was checked only when the validation DOE started, after the fit)."""
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    if vpath is None or not vpath.exists() or (vpath.is_file() and vpath.stat().st_size == 0):
        return  # absent, or an empty file (which the validation DOE makes a store)
    with RunStore(vpath, readonly=True) as st:
        _require_version(st, "validation store", physics_model_version(sc),
                         "; it was left untouched (remove it or give another "
                         "--validation-store)")  # fmt: skip


def _require_version(st, what: str, version: str, hint: str) -> None:
    """Refuse an open run store whose physics model version is not the scenario's."""
    from physics import InputError

    if st.model_version != version:
        raise InputError(
            f"{what} {str(st.path)!r} holds physics model version {st.model_version}, "
            f"the scenario is version {version}{hint}"
        )


def cmd_train(args) -> int:
    """Fit, validate, save; print the metrics table (or JSON)."""
    from physics import InputError
    from surrogate import StressSurrogate, load_torch
    from surrogate.surrogate_config import SurrogateConfig
    from surrogate.validation import validation_report

    load_torch()  # before the validation DOE's physics (see load_torch)
    sc = scenario(args)
    cfg = SurrogateConfig.from_scenario(sc, epochs=args.epochs, seed=args.seed)
    from surrogate.persist import is_model_file

    check_replaceable(args.out, "--out", is_model_file, "a BridgeLife model file")
    vpath = _validation_path(args, cfg)
    _check_validation_store(vpath, sc)
    if args.plot is not None and vpath is None:
        raise InputError(
            "--plot draws the validation DOE: drop --no-validation or set [surrogate] "
            "validation_points > 0"
        )
    df = _training_runs(args, sc)
    progress = not args.no_progress and sys.stderr.isatty()
    model = StressSurrogate(**cfg.estimator_params(sc.cycles.m))
    model.fit(df, progress=progress)
    val = None if vpath is None else _validation_runs(sc, cfg, vpath, progress)
    rep = validation_report(
        model,
        df,
        val,
        baselines=cfg.baselines and not args.no_baselines,
        gp_max_runs=cfg.gp_max_runs,
        random_state=cfg.seed,
    )
    model.metrics_.update(rep)
    write_atomic(args.out, model.save)
    if args.plot is not None and val is not None:
        from surrogate.validation import runs_at_known_levels

        from .plots_surrogate import plot_validation

        args.plot.mkdir(exist_ok=True)
        plot_validation(model, runs_at_known_levels(model, val, warn=False)[0], args.plot)
    out = {
        "model": str(args.out),
        "form": model.form,
        "train_runs": model.n_train_runs_,
        "train_antithetic_runs": _n_antithetic(df),
        "train_points": model.n_train_points_,
        "best_epoch": model.best_epoch_,
        "fit_time_s": model.fit_time_s_,
        "model_version": model.model_version_,
        "metrics": model.metrics_,
        "baseline_wins": baseline_wins(model.metrics_),
    }
    if args.json:
        emit(out, True)
    else:
        _print_table(out)
    return 0


#: Row label of the hold-out metrics, explained under the table.
HOLDOUT_LABEL = "holdout*"
_HOLDOUT_NOTE = (
    "* holdout: held-out design points of the split network, whose epoch they chose "
    "(early stopping, optimistic){refit}; the validation DOE of fresh points is the reference"
)


def baseline_wins(met: dict) -> list[dict]:
    """Where a baseline has a smaller mean z^2 than the surrogate on the validation DOE:
    ``[{"lane", "baseline", "baseline_mean_z2", "surrogate_mean_z2"}]`` (empty if none, or
    without a validation DOE)."""
    out = []
    sur = met.get("validation") or {}
    for name, by_lane in (met.get("baselines") or {}).items():
        for lane, m in by_lane.items():
            a, b = m.get("mean_z2"), (sur.get(lane) or {}).get("mean_z2")
            if a is not None and b is not None and a < b:
                out.append({"lane": lane, "baseline": name, "baseline_mean_z2": a,
                            "surrogate_mean_z2": b})  # fmt: skip
    return out


def _n_antithetic(df) -> int:
    """Successful antithetic partner runs among the training runs."""
    if "antithetic" not in df:
        return 0
    ok = df["status"] == "ok" if "status" in df else slice(None)
    return int(df.loc[ok, "antithetic"].fillna(0).sum())


def _print_table(out: dict) -> None:
    anti = out.get("train_antithetic_runs") or 0
    print(
        f"{out['form']} surrogate on {out['train_runs']} runs"
        + (f" ({anti} of them antithetic partners)" if anti else "")
        + f" ({out['train_points']} points), "
        f"best epoch {out['best_epoch']}, {out['fit_time_s']:.1f} s -> {out['model']}"
    )
    met = out["metrics"]
    rows = [(HOLDOUT_LABEL, "model", met.get("holdout"))]
    if "validation" in met:
        rows.append(("validation", "model", met["validation"]))
        for name, m in met.get("baselines", {}).items():
            rows.append(("validation", name, m))
    _print_rows(rows)
    if met.get("validation_by_lane_vehicle"):
        print("per (lane, vehicle) on the validation DOE:")
        _print_rows([("validation", "model", met["validation_by_lane_vehicle"])])
    info = met.get("holdout_info") or {}
    refit = (
        "; the saved network was then refit on every point"
        if "split" in info.get("network", "")
        else ""
    )
    if info.get("held_out") is False and not info.get("n_points"):
        print("* holdout: no design point was held out (validation_fraction x points < 1, or "
              "too few points); the validation DOE of fresh points is the reference")  # fmt: skip
    else:
        print(_HOLDOUT_NOTE.format(refit=refit))
    if "baseline_fit_runs" in met:
        n = met["baseline_fit_runs"]
        print(
            "baselines fitted on the same store: "
            + ", ".join(f"{k} {v} runs" for k, v in n.items())
            + " (the GP is capped at [surrogate] gp_max_runs)"
        )
    for w in out.get("baseline_wins", []):
        print(
            f"note: on the validation DOE the {w['baseline']} baseline beats the surrogate in "
            f"{w['lane'].replace('_', ' ')} (mean z^2 {w['baseline_mean_z2']:.3g} vs "
            f"{w['surrogate_mean_z2']:.3g})"
        )
    _print_notes(met)


def _print_rows(rows) -> None:
    print(f"{'data':11s}{'model':10s}{'lane':18s}" + "".join(f" {h:>9s}" for _, h, _ in _COLS))
    for data, name, m in rows:
        for lane, v in (m or {}).items():
            cells = "".join(
                f" {'-' if v.get(k) is None else fmt.format(v[k]):>9s}" for k, _, fmt in _COLS
            )
            label = lane.replace("lane_", "").replace("/vehicle_", " ")
            print(f"{data:11s}{name:10s}{label:18s}{cells}")


def _print_notes(met: dict) -> None:
    for lane, rho in met.get("residual_trends", {}).items():
        txt = ", ".join(f"{c} {'-' if r is None else f'{r:+.2f}'}" for c, r in rho.items())
        print(f"residual trend (Spearman) {lane}: {txt}")
    for veh, checks in met["sanity"].items():
        txt = ", ".join(
            f"{k} x{c['ratio']:.3g} {'ok' if c['ok'] else 'FAIL'}" for k, c in checks.items()
        )
        print(f"physics sanity {veh}: {txt}")
