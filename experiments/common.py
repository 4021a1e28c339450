"""Pieces the commands share: the scenario argument and plain/JSON output."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

__all__ = ["default_config", "scenario", "emit"]


def default_config() -> Path:
    return Path(str(resources.files("experiments").joinpath("configs/paper.toml")))


def scenario(args):
    from physics import load_scenario

    return load_scenario(args.config or default_config())


def emit(out: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:16s} {v:.4g}" if isinstance(v, float) else f"{k:16s} {v}")
