"""The ``[reliability]`` section of a scenario, parsed strictly.

::

    [reliability]
    target_beta = 3.5          # fatigue life: first year with beta < target [ours; JCSS /
                               # Eurocode 0 Annex B fatigue targets span about 1.5-3.8]
    method = "form"            # form | sorm | is | mc, each block
    damage = "miner"           # miner | chaboche
    speed_nodes = 16           # Gauss-Legendre nodes over the speed distribution
    penetration_nodes = 17     # stress table grid over the surrogate's penetration range
    importance_at_life = true  # also importance sampling at the life (FORM/SORM curves)
    target_cov = 0.05          # IS / MC stopping c.o.v.
    max_samples = 1_000_000    # IS / MC sample cap
    seed = 2014

    [reliability.stress]       # source = surrogate | lognormal | histogram
    source = "surrogate"
    model = "model.pt"         # surrogate: a saved StressSurrogate (the CLI's --model wins)
    # lognormal: median_mpa, cov, cycles_per_truck; histogram: ranges_mpa, counts,
    # duration_days

    [reliability.random]       # see reliability.limit_state.RandomInputs
    [reliability.chaboche]     # see reliability.damage.ChabocheParameters
    [reliability.check]        # see reliability.check.CheckConfig

Any unknown key, wrong type or bad value is a one-line
:class:`~physics.errors.ConfigError` naming ``[reliability...]`` and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from physics.errors import ConfigError, InputError
from physics.validation import check_table, non_negative

from .damage import ChabocheParameters
from .limit_state import RandomInputs

__all__ = ["ReliabilityConfig", "StressConfig", "CheckConfig", "reliability_config"]

_NUM = (int, float)
METHODS = ("form", "sorm", "is", "mc")


def _check(table, section: str, schema: dict) -> dict:
    """A copy of the checked ``[section]`` table (:func:`physics.validation.check_table`)."""
    return dict(check_table(table, section, schema))


def _numbers(section: str, key: str, v) -> tuple:
    if not all(isinstance(x, _NUM) and not isinstance(x, bool) for x in v):
        raise ConfigError(f"[{section}] {key} must be a list of numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _build(section: str, cls, **kw):
    try:
        return cls(**kw)
    except ConfigError:
        raise
    except InputError as e:
        raise ConfigError(f"[{section}] {e}") from None


@dataclass(frozen=True)
class StressConfig:
    """``[reliability.stress]``: which stress source and its data."""

    source: Literal["surrogate", "lognormal", "histogram"] = "surrogate"
    model: str | None = None
    median_mpa: float | None = None
    cov: float = 0.0
    cycles_per_truck: float = 1.0
    ranges_mpa: tuple = ()
    counts: tuple = ()
    duration_days: float | None = None

    _KEYS = {
        "surrogate": {"model"},
        "lognormal": {"median_mpa", "cov", "cycles_per_truck"},
        "histogram": {"ranges_mpa", "counts", "duration_days"},
    }

    @classmethod
    def from_mapping(cls, table: dict) -> StressConfig:
        sec = "reliability.stress"
        t = _check(
            table,
            sec,
            {
                "source": (str,),
                "model": (str,),
                "median_mpa": _NUM,
                "cov": _NUM,
                "cycles_per_truck": _NUM,
                "ranges_mpa": (list,),
                "counts": (list,),
                "duration_days": _NUM,
            },
        )
        src = t.pop("source", "surrogate")
        if src not in cls._KEYS:
            raise ConfigError(
                f"[{sec}] source must be 'surrogate', 'lognormal' or 'histogram', got {src!r}"
            )
        extra = sorted(set(t) - cls._KEYS[src])
        if extra:
            raise ConfigError(f"[{sec}] key(s) {extra} do not apply to source {src!r}")
        need = {"lognormal": ["median_mpa"], "histogram": ["ranges_mpa", "counts", "duration_days"]}
        missing = [k for k in need.get(src, []) if k not in t]
        if missing:
            raise ConfigError(f"[{sec}] source {src!r} needs {missing}")
        for k in ("ranges_mpa", "counts"):
            if k in t:
                t[k] = _numbers(sec, k, t[k])
        for k in ("median_mpa", "cov", "cycles_per_truck", "duration_days"):
            if k in t:
                t[k] = float(t[k])
        return cls(source=src, **t)

    def build(self, scenario, *, model=None, speed_nodes: int = 16, penetration_nodes: int = 17):
        """The stress source object (:mod:`reliability.stress`) for ``scenario``.

        ``model``: a fitted StressSurrogate, or a path (default: this section's ``model``).
        """
        from .stress import HistogramStress, LognormalStress, SurrogateStress

        m = float(scenario.cycles.m)
        sec = "reliability.stress"
        if self.source == "lognormal":
            return _build(
                sec,
                LognormalStress,
                median_mpa=self.median_mpa,
                cov=self.cov,
                cycles_per_truck=self.cycles_per_truck,
                m=m,
            )
        if self.source == "histogram":
            return _build(
                sec,
                HistogramStress,
                ranges_mpa=self.ranges_mpa,
                counts=self.counts,
                duration_days=self.duration_days,
                adtt0=sum(scenario.traffic.adtt_per_lane),
                m=m,
            )
        model = model if model is not None else self.model
        if model is None:
            raise ConfigError(
                f"[{sec}] source 'surrogate' needs a trained model: give --model FILE or "
                f"[{sec}] model"
            )
        if isinstance(model, str | bytes) or hasattr(model, "__fspath__"):
            from pathlib import Path

            from surrogate import StressSurrogate

            p = Path(model)
            if not p.exists():
                raise InputError(f"surrogate model file {str(p)!r} does not exist")
            # refused unless trained on this scenario's physics model version (and m)
            model = StressSurrogate.load(p, scenario=scenario)
        if abs(float(model.m_) - m) > 1e-12:
            raise InputError(
                f"the surrogate's S-N slope m={model.m_} differs from the scenario's [cycles] m={m}"
            )
        return _build(
            sec,
            SurrogateStress,
            model=model,
            traffic=scenario.traffic,
            speed_nodes=speed_nodes,
            penetration_nodes=penetration_nodes,
        )


@dataclass(frozen=True)
class CheckConfig:
    """``[reliability.check]``: the physics check of the surrogate and retraining.

    Attributes
    ----------
    years : years (block ends) checked besides the life.
    at_life : also check at the fatigue life.
    replicates : physics road-phase replicates per quadrature point.
    speed_nodes : Gauss-Legendre nodes of the physics estimate of the per-truck E[D_p].
    rel_tol : relative tolerance on E[D_p] beyond the physics estimate's sampling error.
    z : standard errors of the physics estimate allowed on top of ``rel_tol``.
    beta_tol : stop when no checked beta moves more than this between rounds.
    max_rounds : retraining rounds at most.
    runs_near : extra design points near each flagged location (points_near).
    radius : half-width of that box, unit-cube units.
    seed : seed of the check's road phases and points.
    """

    years: tuple = ()
    at_life: bool = True
    replicates: int = 8
    speed_nodes: int = 5
    rel_tol: float = 0.05
    z: float = 3.0
    beta_tol: float = 0.05
    max_rounds: int = 3
    runs_near: int = 8
    radius: float = 0.1
    seed: int = 7

    def __post_init__(self) -> None:
        for k in ("replicates", "speed_nodes", "max_rounds"):
            if int(getattr(self, k)) < 1:
                raise InputError(f"{k} must be >= 1, got {getattr(self, k)}")
        if self.replicates < 2:
            raise InputError(f"replicates must be >= 2 (a standard error), got {self.replicates}")
        if int(self.runs_near) < 0:
            raise InputError(f"runs_near must be >= 0, got {self.runs_near}")
        for k in ("rel_tol", "z", "beta_tol"):
            non_negative(k, getattr(self, k))
        if not 0 <= int(self.seed) < 2**63:
            raise InputError(f"seed must be in [0, 2**63), got seed={self.seed}")
        if any(y <= 0 for y in self.years):
            raise InputError(f"check years must be > 0, got {list(self.years)}")

    @classmethod
    def from_mapping(cls, table: dict) -> CheckConfig:
        sec = "reliability.check"
        t = _check(
            table,
            sec,
            {
                "years": (list,),
                "at_life": (bool,),
                "replicates": (int,),
                "speed_nodes": (int,),
                "rel_tol": _NUM,
                "z": _NUM,
                "beta_tol": _NUM,
                "max_rounds": (int,),
                "runs_near": (int,),
                "radius": _NUM,
                "seed": (int,),
            },
        )
        if "years" in t:
            t["years"] = _numbers(sec, "years", t["years"])
        return _build(sec, cls, **t)


@dataclass(frozen=True)
class ReliabilityConfig:
    """The whole ``[reliability]`` section (defaults: see the module docstring)."""

    target_beta: float = 3.5
    method: Literal["form", "sorm", "is", "mc"] = "form"
    damage: Literal["miner", "chaboche"] = "miner"
    speed_nodes: int = 16
    penetration_nodes: int = 17
    importance_at_life: bool = True
    target_cov: float = 0.05
    max_samples: int = 1_000_000
    seed: int = 2014
    stress: StressConfig = field(default_factory=StressConfig)
    random: RandomInputs = field(default_factory=RandomInputs)
    chaboche: ChabocheParameters = field(default_factory=ChabocheParameters)
    check: CheckConfig = field(default_factory=CheckConfig)

    def __post_init__(self) -> None:
        import math

        if not (isinstance(self.target_beta, _NUM) and math.isfinite(self.target_beta)):
            raise InputError(f"target_beta must be a finite number, got {self.target_beta!r}")
        if self.target_beta <= 0:
            raise InputError(f"target_beta must be > 0, got target_beta={self.target_beta}")
        if self.method not in METHODS:
            raise InputError(f"method must be one of {list(METHODS)}, got {self.method!r}")
        if self.damage not in ("miner", "chaboche"):
            raise InputError(f"damage must be 'miner' or 'chaboche', got {self.damage!r}")
        if int(self.speed_nodes) < 1:
            raise InputError(f"speed_nodes must be >= 1, got {self.speed_nodes}")
        if int(self.penetration_nodes) < 2:
            raise InputError(f"penetration_nodes must be >= 2, got {self.penetration_nodes}")
        if not 0 < self.target_cov < 1:
            raise InputError(f"target_cov must be in (0, 1), got {self.target_cov}")
        if int(self.max_samples) < 100:
            raise InputError(f"max_samples must be >= 100, got {self.max_samples}")
        if not 0 <= int(self.seed) < 2**63:
            raise InputError(f"seed must be in [0, 2**63), got seed={self.seed}")


def reliability_config(scenario, **overrides) -> ReliabilityConfig:
    """Parse ``scenario.extra['reliability']`` (missing: defaults); ``overrides`` win."""
    sec = "reliability"
    t = _check(
        scenario.extra.get("reliability", {}),
        sec,
        {
            "target_beta": _NUM,
            "method": (str,),
            "damage": (str,),
            "speed_nodes": (int,),
            "penetration_nodes": (int,),
            "importance_at_life": (bool,),
            "target_cov": _NUM,
            "max_samples": (int,),
            "seed": (int,),
            "stress": (dict,),
            "random": (dict,),
            "chaboche": (dict,),
            "check": (dict,),
        },
    )
    if "stress" in t:
        t["stress"] = StressConfig.from_mapping(t["stress"])
    if "random" in t:
        r = _check(
            t["random"],
            "reliability.random",
            {
                "delta_mean": _NUM,
                "delta_cov": _NUM,
                "sn_cov": _NUM,
                "sn_design_sigmas": _NUM,
                "stress_error_mean": _NUM,
                "stress_error_cov": _NUM,
                "corrosion": (bool,),
                "corrosion_b_max": _NUM,
            },
        )
        t["random"] = _build("reliability.random", RandomInputs, **r)
    if "chaboche" in t:
        c = _check(
            t["chaboche"],
            "reliability.chaboche",
            {
                "a": _NUM,
                "sigma_u_mpa": _NUM,
                "sigma_l0_mpa": _NUM,
                "b": _NUM,
                "mean_stress_mpa": _NUM,
            },
        )
        t["chaboche"] = _build("reliability.chaboche", ChabocheParameters, **c)
    if "check" in t:
        t["check"] = CheckConfig.from_mapping(t["check"])
    t.update({k: v for k, v in overrides.items() if v is not None})
    return _build(sec, ReliabilityConfig, **t)
