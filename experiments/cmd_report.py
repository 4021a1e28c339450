"""``bridgelife report``: the whole pipeline from a scenario file to an HTML/Markdown report."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from .common import add_common, default_config

__all__ = ["add_parser", "cmd_report"]

log = logging.getLogger("bridgelife")


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``report`` subcommand and its options (--config/--seed/--json/-v from add_common)."""
    p = sub.add_parser(
        "report",
        help="the life-prediction report: DOE, surrogate, studies, physics checks",
        description="Run the pipeline for a scenario: physics DOE into a run store (reused), "
        "surrogate training and validation (reused while its metadata matches), beta(t) and "
        "fatigue lives for the studies (speed, road condition, corrosion environment, corrosion "
        "mechanism, Miner vs continuum damage, sensitivity), physics checks at the life, and "
        "report.html / report.md with PNG figures and CSV tables in --out.",
    )
    add_common(p, seed_default=None)  # --seed overrides [report] seed
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default results/<scenario file stem>)",
    )
    p.add_argument(
        "--retrain", action="store_true", help="train the surrogate even if the saved one matches"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_report)
    return p


def cmd_report(args) -> int:
    import json
    import sys

    from .report.pipeline import run_report

    config = args.config or default_config()
    out = args.out or Path("results") / Path(config).stem
    if args.verbose == 0:
        logging.getLogger("bridgelife.report").setLevel(logging.INFO)
    summary = run_report(
        config,
        out,
        retrain=args.retrain,
        progress=False if args.no_progress else None,
        seed=args.seed,
    )
    if args.json:
        print(json.dumps(json.loads((Path(out) / "summary.json").read_text()), indent=2))
    else:
        print(f"report: {summary['files']['html']}")
        print(f"        {summary['files']['markdown']}")
        for label, v in summary["lives"].items():
            f, c, y = (v[k] for k in ("life_years", "section_loss_life_years", "system_life_years"))
            print(
                f"  {label:36s} fatigue life {_years(f):>9s}, section-loss {_years(c):>9s}, "
                f"system {_years(y):>9s} ({v['governing_mode']})"
            )
        print(f"wall time {summary['wall_s']:.1f} s", file=sys.stderr)
    for name, err in summary.get("failed", {}).items():
        print(f"bridgelife: study {name} failed: {err}", file=sys.stderr)
    return 1 if summary.get("failed") else 0


def _years(v) -> str:
    return "> horizon" if v is None else f"{v:g} y"
