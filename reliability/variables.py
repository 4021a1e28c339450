"""Marginal distributions of the random variables, as scipy.stats frozen distributions.

Helpers parameterise the distributions the way reliability engineers state them
(lognormal by mean and coefficient of variation, Gumbel by mean and standard deviation)
and return ordinary ``scipy.stats`` frozen continuous distributions, so any other
scipy frozen continuous distribution can be used beside them.

Parameter relations (e.g. Melchers & Beck, *Structural Reliability Analysis and
Prediction*, 3rd ed., 2018, appendix A):

* lognormal: ``zeta**2 = ln(1 + cov**2)``, ``lambda = ln(mean) - zeta**2 / 2``;
  scipy ``lognorm(s=zeta, scale=exp(lambda))``.
* Gumbel (largest value): ``scale = std * sqrt(6) / pi``, ``loc = mean - gamma * scale``
  with Euler's ``gamma = 0.5772...``; the smallest-value form mirrors it.
* Weibull: scipy ``weibull_min(c=shape, scale=scale, loc=loc)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from scipy import stats
from scipy.stats._distn_infrastructure import rv_continuous_frozen

from physics.errors import InputError

__all__ = [
    "lognormal",
    "normal",
    "weibull",
    "gumbel",
    "uniform",
    "truncated",
    "make_distribution",
    "lognormal_parameters",
    "check_distribution",
    "DISTRIBUTION_KINDS",
]

_EULER_GAMMA = 0.5772156649015329


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be a finite number > 0, got {name}={value!r}")
    return value


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {name}={value!r}")
    return value


def lognormal_parameters(mean: float, cov: float) -> tuple[float, float]:
    """Parameters (lambda, zeta) of ln X for a lognormal X of given mean and c.o.v.

    Parameters
    ----------
    mean : float
        Mean of X (> 0, units of X).
    cov : float
        Coefficient of variation of X (> 0).

    Returns
    -------
    lam, zeta : float
        Mean and standard deviation of ln X.
    """
    mean = _positive("mean", mean)
    cov = _positive("cov", cov)
    zeta = math.sqrt(math.log1p(cov * cov))
    return math.log(mean) - 0.5 * zeta * zeta, zeta


def lognormal(mean: float, cov: float) -> rv_continuous_frozen:
    """Lognormal distribution given its mean and coefficient of variation.

    Parameters
    ----------
    mean : float
        Mean (> 0), in the variable's units (e.g. MPa^3 for an S-N coefficient).
    cov : float
        Coefficient of variation (> 0), e.g. 0.3 for Wirsching's critical damage.

    Returns
    -------
    scipy.stats frozen ``lognorm``.
    """
    lam, zeta = lognormal_parameters(mean, cov)
    return stats.lognorm(s=zeta, scale=math.exp(lam))


def normal(mean: float, std: float) -> rv_continuous_frozen:
    """Normal distribution given its mean and standard deviation (> 0)."""
    return stats.norm(loc=_finite("mean", mean), scale=_positive("std", std))


def weibull(shape: float, scale: float, loc: float = 0.0) -> rv_continuous_frozen:
    """Two- or three-parameter Weibull (smallest value) distribution.

    Parameters
    ----------
    shape : float
        Weibull modulus k (> 0).
    scale : float
        Scale (> 0), units of the variable.
    loc : float, default 0
        Location (lower bound of the support).
    """
    return stats.weibull_min(
        c=_positive("shape", shape), scale=_positive("scale", scale), loc=_finite("loc", loc)
    )


def gumbel(mean: float, std: float, kind: Literal["max", "min"] = "max") -> rv_continuous_frozen:
    """Gumbel (type I extreme value) distribution given its mean and standard deviation.

    Parameters
    ----------
    mean, std : float
        Mean and standard deviation (> 0).
    kind : {"max", "min"}
        Largest-value (``gumbel_r``, e.g. annual maximum loads) or smallest-value form.
    """
    mean = _finite("mean", mean)
    scale = _positive("std", std) * math.sqrt(6.0) / math.pi
    if kind == "max":
        return stats.gumbel_r(loc=mean - _EULER_GAMMA * scale, scale=scale)
    if kind == "min":
        return stats.gumbel_l(loc=mean + _EULER_GAMMA * scale, scale=scale)
    raise InputError(f"gumbel kind must be 'max' or 'min', got {kind=!r}")


def uniform(low: float, high: float) -> rv_continuous_frozen:
    """Uniform distribution on [low, high] (low < high)."""
    low, high = _finite("low", low), _finite("high", high)
    if not high > low:
        raise InputError(f"uniform needs low < high, got {low=}, {high=}")
    return stats.uniform(loc=low, scale=high - low)


def truncated(dist: rv_continuous_frozen, low: float, high: float) -> rv_continuous_frozen:
    """Distribution ``dist`` truncated to [low, high] (either bound may be infinite).

    A normal distribution gives scipy's ``truncnorm``; any other frozen continuous
    distribution gives a frozen distribution with ``cdf = (F(x) - F(low)) / (F(high) -
    F(low))`` on [low, high] and the matching ``pdf`` and ``ppf``.

    Parameters
    ----------
    dist : scipy.stats frozen continuous distribution
        Parent distribution.
    low, high : float
        Truncation bounds (low < high, ``-inf``/``inf`` allowed); the parent must put
        positive probability between them.
    """
    check_distribution("dist", dist)
    low, high = float(low), float(high)
    if math.isnan(low) or math.isnan(high) or not high > low:
        raise InputError(f"truncated needs low < high, got {low=}, {high=}")
    f_lo, f_hi = float(dist.cdf(low)), float(dist.cdf(high))
    mass = f_hi - f_lo
    if not mass > 0.0:
        raise InputError(
            f"truncation [{low}, {high}] holds no probability of the parent distribution"
        )
    if dist.dist.name == "norm":
        mu, sd = dist.mean(), dist.std()
        return stats.truncnorm((low - mu) / sd, (high - mu) / sd, loc=mu, scale=sd)
    sf_lo = float(dist.sf(low))
    lo_s, hi_s = max(low, float(dist.support()[0])), min(high, float(dist.support()[1]))

    def _pdf(self, x):
        return dist.pdf(x) / mass

    def _logpdf(self, x):
        return dist.logpdf(x) - math.log(mass)

    def _cdf(self, x):
        return np.clip((dist.cdf(x) - f_lo) / mass, 0.0, 1.0)

    def _sf(self, x):
        return np.clip((dist.sf(x) - float(dist.sf(high))) / mass, 0.0, 1.0)

    def _ppf(self, q):
        return np.clip(dist.ppf(f_lo + q * mass), lo_s, hi_s)

    def _isf(self, q):
        return np.clip(dist.isf(sf_lo - (1.0 - q) * mass), lo_s, hi_s)

    def _stats(self):
        # the parent's conditional moments by adaptive quadrature (milliseconds), not
        # scipy's generic moments from integrals of ppf (about a second each)
        m1 = dist.expect(lambda x: x, lb=low, ub=high, conditional=True)
        m2 = dist.expect(lambda x: (x - m1) ** 2, lb=low, ub=high, conditional=True)
        return m1, m2, None, None

    name = f"truncated_{dist.dist.name}"
    cls = type(
        name,
        (stats.rv_continuous,),
        {"_pdf": _pdf, "_logpdf": _logpdf, "_cdf": _cdf, "_sf": _sf, "_ppf": _ppf,
         "_isf": _isf, "_stats": _stats},
    )  # fmt: skip
    frozen = cls(a=lo_s, b=hi_s, name=name)()
    frozen._truncation = (dist, low, high)  # lets MarginalMap use the parent's closed form
    return frozen


def check_distribution(name: str, dist: Any) -> rv_continuous_frozen:
    """Return ``dist`` if it is a scipy frozen continuous distribution, else raise InputError."""
    if not isinstance(dist, rv_continuous_frozen):
        raise InputError(
            f"random variable {name!r} must be a scipy.stats frozen continuous distribution "
            f"(e.g. reliability.lognormal(1.0, 0.3)), got {type(dist).__name__} {dist!r}"
        )
    return dist


def _truncated_from_spec(params: Mapping[str, Any]) -> rv_continuous_frozen:
    params = dict(params)
    base = params.pop("base", None)
    if not isinstance(base, Mapping):
        raise InputError("truncated distribution needs 'base', a table with its own 'kind'")
    low = params.pop("low", -math.inf)
    high = params.pop("high", math.inf)
    if params:
        raise InputError(f"unknown parameter(s) for truncated: {sorted(params)}")
    return truncated(make_distribution(**base), low, high)


_FACTORIES = {
    "lognormal": lognormal,
    "normal": normal,
    "weibull": weibull,
    "gumbel": gumbel,
    "uniform": uniform,
}

DISTRIBUTION_KINDS: tuple[str, ...] = (*_FACTORIES, "truncated")


def make_distribution(kind: str, **params: Any) -> rv_continuous_frozen:
    """Distribution from a kind name and keyword parameters (as in a scenario file).

    Parameters
    ----------
    kind : {"lognormal", "normal", "weibull", "gumbel", "uniform", "truncated"}
        Distribution family; the parameters are those of the helper of the same name
        (``truncated`` takes ``base``, a mapping with its own ``kind``, and ``low``/``high``).
    **params
        The helper's keyword arguments, e.g. ``mean=1.0, cov=0.3``.

    Raises
    ------
    InputError
        Unknown kind, unknown or missing parameter, or a bad parameter value.
    """
    if kind == "truncated":
        return _truncated_from_spec(params)
    try:
        factory = _FACTORIES[kind]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown distribution {kind!r}; choose one of {', '.join(DISTRIBUTION_KINDS)}"
        ) from None
    try:
        return factory(**params)
    except TypeError as exc:
        raise InputError(
            f"bad parameters {sorted(params)} for {kind} distribution: {exc}"
        ) from None
