"""Pieces the commands share: common options, the scenario, plain/JSON output."""

from __future__ import annotations

import argparse
import json
import math
from importlib import resources
from pathlib import Path

__all__ = [
    "default_config",
    "add_common",
    "seed_arg",
    "scenario",
    "emit",
    "to_json",
    "json_safe",
    "frame_to_json",
]


def default_config() -> Path:
    return Path(str(resources.files("experiments").joinpath("configs/paper.toml")))


def seed_arg(text: str) -> int:
    """argparse ``type`` of a seed: an integer in [0, 2**63 - 1]."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be an integer, got {text!r}") from None
    if not 0 <= v <= 2**63 - 1:
        raise argparse.ArgumentTypeError(f"seed must lie in [0, 2**63 - 1], got {text}")
    return v


def add_common(p: argparse.ArgumentParser, *, seed_default: int | None = 1) -> None:
    """``--config``, ``--seed``, ``--json`` and ``-v``, shared by every command."""
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario TOML file (default: the packaged paper.toml)",
    )
    p.add_argument(
        "--seed",
        type=seed_arg,
        default=seed_default,
        help="seed, an integer in [0, 2**63 - 1] (default "
        + ("the scenario's" if seed_default is None else str(seed_default))
        + ")",
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON on stdout")
    p.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)"
    )


def scenario(args):
    """The scenario of ``--config`` (default: the packaged paper.toml), every table checked."""
    from physics import load_scenario

    sc = load_scenario(args.config or default_config())
    check_sections(sc)
    return sc


def check_sections(sc) -> None:
    """Parse the scenario's ``[doe]``, ``[surrogate]`` (its keys and types), ``[reliability]``
    and ``[report]`` tables strictly, whatever the command reads: a misspelt or misplaced
    key (say ``antithetic_below_phi_n0`` under ``[surrogate]``) is refused in one line by
    every command, before any work, instead of being ignored by those that do not read
    its table."""
    from reliability.config import reliability_config
    from surrogate.config import DoeConfig
    from surrogate.surrogate_config import SurrogateConfig

    from .report.config import ReportConfig

    DoeConfig.from_scenario(sc)
    SurrogateConfig.check_keys(sc)
    reliability_config(sc)
    table = sc.extra.get("report", {})
    if table is not None:
        ReportConfig.from_table(table)


def json_safe(obj):
    """``obj`` with every non-finite float (inf, NaN) replaced by ``None`` (JSON null)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item") and getattr(obj, "ndim", None) == 0:  # numpy scalar
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def to_json(obj) -> str:
    """Strict JSON (never Infinity or NaN: those become null)."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False)


def frame_to_json(df) -> str:
    """A DataFrame as a strict-JSON list of records (non-finite values as null)."""
    return to_json(json.loads(df.to_json(orient="records", double_precision=15)))


def emit(out: dict, as_json: bool) -> None:
    if as_json:
        print(to_json(out))
    else:
        for k, v in out.items():
            print(f"{k:16s} {v:.4g}" if isinstance(v, float) else f"{k:16s} {v}")
