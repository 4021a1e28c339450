"""What every study of the report shares: the scenario, the surrogate, the output folder,
and the life curves already computed (a curve used by several studies is computed once)."""

from __future__ import annotations

import hashlib
import json
import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from physics.errors import ExtrapolationWarning

__all__ = ["ReportContext", "LifeRun", "code_digest", "first_below", "BASE_LABEL"]

#: Label of the scenario as given (section loss + strength reduction) in every study.
BASE_LABEL = "section loss + strength reduction"

log = logging.getLogger("bridgelife.report")


def code_digest(*packages: str) -> str:
    """SHA-256 of the Python sources of ``packages`` (a cached result is stale once they change)."""
    from importlib import resources

    h = hashlib.sha256()
    for pkg in packages:
        root = resources.files(pkg)
        for entry in sorted(root.iterdir(), key=lambda p: p.name):
            if entry.name.endswith(".py"):
                h.update(f"{pkg}/{entry.name}".encode() + b"\0" + entry.read_bytes())
    return h.hexdigest()


def first_below(curve, column: str, target_beta: float) -> float | None:
    """First year of ``curve`` with ``curve[column] < target_beta`` (None: not within it;
    a curve without ``column`` falls back to the system's ``beta``)."""
    import numpy as np

    b = curve[column if column in curve else "beta"].to_numpy(float)
    below = np.nonzero(b < target_beta)[0]
    return float(curve["year"].iloc[below[0]]) if below.size else None


@dataclass
class LifeRun:
    """A life curve of one scenario variant.

    Attributes
    ----------
    label : the variant's name in the report.
    curve : DataFrame of :func:`reliability.life.life_curve` (year, beta, beta_fatigue,
        beta_corrosion, ...).
    life_years : the fatigue life: first block end with the fatigue mode's beta below the
        target (None: beyond the horizon).
    horizon_years : the service life the curve covers.
    n_outside_box : limit-state evaluations outside the surrogate's penetration box.
    section_loss_life_years : first block end with the plate-consumption (section-loss)
        mode's beta below the target (None: beyond the horizon or no corrosion).
    system_life_years : the same for the series system of both modes.
    """

    label: str
    curve: object
    life_years: float | None
    horizon_years: float
    n_outside_box: int
    section_loss_life_years: float | None = None
    system_life_years: float | None = None

    def row_at_life(self):
        """The curve's row at the system life (at the last block when beyond the horizon)."""
        c = self.curve
        life = self.system_life_years
        if life is None:
            return c.iloc[-1]
        return c[c["year"] == life].iloc[0]

    def governing_mode(self) -> str:
        """What sets the system life: 'fatigue', 'plate consumption', or 'both' (the two
        modes' lives fall in the same block, or the series system's P_f reaches the target
        before either mode's alone); beyond the horizon: the mode with the smaller beta at
        the end of the service life."""
        f, c, s = self.life_years, self.section_loss_life_years, self.system_life_years
        inf = float("inf")
        fi, ci, si = (inf if v is None else v for v in (f, c, s))
        if s is not None and (fi == ci or si < min(fi, ci)):
            return "both"
        if s is not None:
            return "plate consumption" if ci < fi else "fatigue"
        r = self.curve.iloc[-1]
        if "beta_corrosion" not in r or "beta_fatigue" not in r:
            return "fatigue"
        return "plate consumption" if float(r["beta_corrosion"]) < float(r["beta_fatigue"]) else "fatigue"


@dataclass
class ReportContext:
    """Shared state of one report run (not frozen: it caches life curves)."""

    scenario: object
    raw: dict
    config: object
    model: object
    out_dir: Path
    progress: bool = False
    physics_points: object = None
    point_summary: object = None
    _curves: dict = field(default_factory=dict)
    extrapolation_notes: list = field(default_factory=list)
    sensitivity: dict | None = None
    checks: dict | None = None
    model_digest: str = ""
    n_cached_curves: int = 0
    findings: list = field(default_factory=list)

    @property
    def figures(self) -> Path:
        p = self.out_dir / "figures"
        p.mkdir(parents=True, exist_ok=True)
        return p

    def rel_config(self, scenario=None, **overrides):
        from reliability.config import reliability_config

        return reliability_config(scenario or self.scenario, **overrides)

    @property
    def target_beta(self) -> float:
        return float(self.rel_config().target_beta)

    def all_runs(self) -> list:
        """Every life curve computed so far, in order, one per label (overrides included)."""
        return list(self._curves.values())

    def life(self, label: str, scenario=None, **overrides) -> LifeRun:
        """The life curve of ``scenario`` (default: the base scenario) on the surrogate,
        with ``[reliability]`` overrides (e.g. ``damage="chaboche"``); cached by label."""
        from reliability.life import life_curve

        # importance sampling at the life (expensive) for the scenario as given only
        if label != BASE_LABEL:
            overrides.setdefault("importance_at_life", False)
        key = (label, tuple(sorted(overrides.items())))
        if key in self._curves:
            return self._curves[key]
        sc = scenario or self.scenario
        cfg = self.rel_config(sc, **overrides)
        curve = self._cached(label, sc, cfg)
        if curve is None:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always", ExtrapolationWarning)
                curve = life_curve(sc, self.model, method=self.config.method, config=cfg)
            curve.attrs["extrapolation"] = [
                str(x.message) for x in w if issubclass(x.category, ExtrapolationWarning)
            ]
            self._store(curve)
        self.extrapolation_notes += [f"{label}: {m}" for m in curve.attrs.get("extrapolation", [])]
        n_out = int(curve["n_outside_box"].sum()) if "n_outside_box" in curve else 0
        tb = float(cfg.target_beta)
        run = LifeRun(
            label,
            curve,
            first_below(curve, "beta_fatigue", tb),
            float(sc.deterioration.service_life_years),
            n_out,
            first_below(curve, "beta_corrosion", tb) if "beta_corrosion" in curve else None,
            first_below(curve, "beta", tb),
        )
        log.info(
            "life %-36s fatigue %s (target beta %.2f, %.2f s)",
            label,
            "beyond the horizon" if run.life_years is None else f"{run.life_years:g} years",
            cfg.target_beta,
            curve.attrs.get("wall_time_s", float("nan")),
        )
        self._curves[key] = run
        return run

    # -- cache of life curves -------------------------------------------------------------
    def _key(self, sc, cfg) -> str:
        """Digest of everything a life curve depends on: the surrogate file, the scenario's
        parsed sections, the reliability settings and method, and the code."""
        if not hasattr(self, "_code"):
            self._code = code_digest("physics", "surrogate", "reliability")
        text = repr(
            (
                self.model_digest,
                sc.bridge.values,
                sc.cycles,
                sc.traffic,
                sc.deterioration,
                cfg,
                self.config.method,
                self._code,
            )
        )
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def _cache_path(self, key: str) -> Path:
        p = self.out_dir / "cache" / "life"
        p.mkdir(parents=True, exist_ok=True)
        return p / f"{key}.json"

    def _cached(self, label, sc, cfg):
        import pandas as pd

        self._pending_key = self._key(sc, cfg) if self.model_digest else None
        if self._pending_key is None:
            return None
        path = self._cache_path(self._pending_key)
        if not path.exists():
            return None
        try:
            blob = json.loads(path.read_text())
            curve = _decode_inf(pd.DataFrame(**blob["frame"]))
        except (OSError, ValueError, KeyError, TypeError):
            log.warning("ignoring an unreadable cached life curve %s", path)
            return None
        curve.attrs.update(blob["attrs"])
        self.n_cached_curves += 1
        log.info("life %-36s reused from %s", label, path.name)
        return curve

    def _store(self, curve) -> None:
        from .pipeline import _json_safe

        if getattr(self, "_pending_key", None) is None:
            return
        path = self._cache_path(self._pending_key)
        blob = {
            "frame": _json_safe(_encode_inf(curve).to_dict(orient="split", index=False)),
            "attrs": _json_safe(dict(curve.attrs)),
        }
        write_json(path, blob)


def _encode_inf(df):
    """±inf as the strings "inf" / "-inf" (JSON has no infinity; NaN becomes null)."""
    import numpy as np

    out = df.copy()
    for c in out.columns:
        if out[c].dtype.kind == "f" and np.isinf(out[c]).any():
            out[c] = [("inf" if v > 0 else "-inf") if np.isinf(v) else v for v in out[c]]
    return out


def _decode_inf(df):
    import numpy as np
    import pandas as pd

    for c in df.columns:
        if df[c].dtype == object:
            vals = df[c].map(lambda v: np.inf if v == "inf" else -np.inf if v == "-inf" else v)
            if all(v is None or isinstance(v, int | float) for v in vals):
                df[c] = pd.to_numeric(vals.map(lambda v: np.nan if v is None else v))
            else:
                df[c] = vals
    return df


def write_json(path: Path, blob) -> None:
    """``blob`` as strict JSON (non-finite numbers as null), written atomically: the report's
    caches and summary (:func:`experiments.outputs.write_atomic`)."""
    from ..outputs import write_text_atomic
    from .pipeline import _json_safe

    write_text_atomic(path, json.dumps(_json_safe(blob), indent=2, allow_nan=False))
