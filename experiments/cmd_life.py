"""``bridgelife life``: beta(t) and the fatigue life of a scenario."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

from .common import add_common, scenario
from .outputs import output_path, write_atomic

log = logging.getLogger("bridgelife")

__all__ = ["add_parser", "cmd_life"]


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``life`` subcommand and its options (--config/--seed/--json from add_common)."""
    p = sub.add_parser(
        "life",
        help="reliability index beta(t) and the fatigue life",
        description="Compute the reliability index beta(t) of the scenario's fatigue detail at "
        "the end of every stress block (Miner or Chaboche damage, corrosion, road "
        "deterioration, growing traffic) and the fatigue life: the first year with beta below "
        "the target ([reliability] target_beta, default 3.5). The stress comes from "
        "[reliability.stress]: a trained surrogate (--model), a lognormal S_re, or a measured "
        "histogram.",
    )
    add_common(p)
    p.set_defaults(seed=None)
    p.add_argument(
        "--model",
        type=Path,
        default=None,
        metavar="FILE",
        help="trained surrogate (bridgelife train) for source 'surrogate'; default "
        "[reliability.stress] model",
    )
    p.add_argument(
        "--method",
        choices=["form", "sorm", "is", "mc"],
        default=None,
        help="reliability method per block (default [reliability] method)",
    )
    p.add_argument(
        "--plot",
        type=output_path("plot"),
        default=None,
        metavar="FILE.png",
        help="save a figure of beta(t) (an existing file is replaced)",
    )
    p.add_argument(
        "--csv",
        type=output_path("csv"),
        default=None,
        metavar="FILE.csv",
        help="write the curve (an existing file is replaced)",
    )
    p.set_defaults(func=cmd_life)
    return p


def _num(v):
    return None if v is None or not math.isfinite(float(v)) else float(v)


def cmd_life(args) -> int:
    from reliability.config import reliability_config
    from reliability.life import life_curve

    sc = scenario(args)
    cfg = reliability_config(sc, **({"seed": args.seed} if args.seed is not None else {}))
    if cfg.stress.source == "surrogate":
        from surrogate import load_torch

        load_torch()  # before the physics checks' kernels (see load_torch)
    if args.model is not None and cfg.stress.source != "surrogate":
        from physics.errors import InputError

        raise InputError(
            f"--model is for [reliability.stress] source 'surrogate', the scenario "
            f"uses {cfg.stress.source!r}"
        )
    if cfg.stress.source == "surrogate" and args.model is not None and not args.model.exists():
        from physics.errors import InputError

        raise InputError(f"model file {str(args.model)!r} does not exist")
    curve = life_curve(sc, args.model, method=args.method, config=cfg, progress=True)
    if args.csv:
        write_atomic(args.csv, lambda p: curve.to_csv(p, index=False))
    if args.plot:
        _plot(curve, args.plot)
    a = curve.attrs
    out = {
        "life_years": _num(a["life_years"]),
        "section_loss_life_years": _num(a.get("section_loss_life_years")),
        "system_life_years": _num(a.get("system_life_years")),
        "governing": a.get("governing"),
        "n_outside_box": int(a.get("n_outside_box", 0)),
        "target_beta": float(a["target_beta"]),
        "method": str(curve["method"].iloc[0]),
        "service_life_years": float(curve["year"].iloc[-1]),
        "wall_time_s": float(a["wall_time_s"]),
    }
    if a.get("importance_sampling"):
        out["importance_sampling"] = {
            k: (_num(v) if not isinstance(v, bool) else v)
            for k, v in a["importance_sampling"].items()
        }
    if args.json:
        import json

        out["curve"] = [
            {
                "year": float(r.year),
                "beta": _num(r.beta),
                "pf": _num(r.pf),
                "beta_fatigue": _num(r.beta_fatigue),
                "beta_corrosion": _num(r.beta_corrosion),
                "converged": bool(r.converged),
                "n_outside_box": int(r.n_outside_box),
            }
            for r in curve.itertuples(index=False)
        ]
        print(json.dumps(out, indent=2))
    else:
        life = out["life_years"]
        print(
            f"fatigue life     {life:g} years (beta < {out['target_beta']:g})"
            if life is not None
            else f"fatigue life     beyond {out['service_life_years']:g} years"
        )
        for key, label in (
            ("section_loss_life_years", "section-loss life"),
            ("system_life_years", "system life"),
        ):
            v = out[key]
            print(f"{label:<18}{v:g} years" if v is not None else f"{label:<18}beyond")
        gov = {
            "fatigue": "fatigue governs",
            "section_loss": "section loss (plate at the minimum thickness) governs",
        }.get(out["governing"], "no mode reaches the target")
        print(f"governing         {gov}")
        cols = ["year", "beta", "beta_fatigue", "beta_corrosion", "mean_damage", "n_calls"]
        step = max(1, len(curve) // 15)
        print(curve[cols].iloc[::step].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def _plot(curve, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(curve["year"], curve["beta"], "-", label="beta(t)")
    t = curve.attrs["target_beta"]
    ax.axhline(t, color="r", ls="--", lw=1, label=f"target {t:g}")
    if curve.attrs.get("life_years") is not None:
        ax.axvline(
            curve.attrs["life_years"],
            color="k",
            ls=":",
            lw=1,
            label=f"life {curve.attrs['life_years']:g} years",
        )
    ax.set_xlabel("years")
    ax.set_ylabel("reliability index beta")
    ax.legend()
    fig.tight_layout()
    try:
        write_atomic(path, lambda p: fig.savefig(p, dpi=120))
    finally:
        plt.close(fig)
