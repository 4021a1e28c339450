"""The entry point of the experiment scripts ``experiments/study_*.py``: one study of the
report, with the shared pipeline (DOE, surrogate, physics points, lives, checks)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

__all__ = ["study_main"]


def study_main(study: str, doc: str, argv: list[str] | None = None) -> int:
    """Parse ``--config``/``--out``, run the pipeline for ``study`` only, print the report path.

    Returns the exit code: 0, 1 when the study failed, 2 on bad input (one line on stderr).
    """
    from physics.errors import BridgeLifeError

    from ..common import default_config
    from .pipeline import run_report

    p = argparse.ArgumentParser(description=doc)
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="scenario TOML file (default: the packaged paper.toml)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help=f"output folder (default results/<scenario>-{study})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("bridgelife.report").setLevel(logging.INFO)
    config = args.config or default_config()
    out = args.out or Path("results") / f"{Path(config).stem}-{study}"
    try:
        summary = run_report(config, out, studies=(study,),
                             progress=False if args.no_progress else None)
    except BridgeLifeError as e:
        print(f"{Path(sys.argv[0]).name}: error: {e}", file=sys.stderr)
        return 2
    print(summary["files"]["html"])
    return 1 if summary.get("failed") else 0
