"""Nataf transformation: marginal maps to standard normal and the equivalent correlation.

A random vector X with marginals F_i and Pearson correlation R is modelled by the Nataf
distribution (a Gaussian copula): ``z_i = Phi^-1(F_i(x_i))`` are jointly normal with a
correlation R0 chosen so that X has correlation R, and ``u = L^-1 z`` with ``R0 = L L^T``
(lower Cholesky factor) are independent standard normals.

Each entry of R0 solves

    rho_ij = E[(x_i - mu_i)(x_j - mu_j)] / (sigma_i sigma_j),   (z_i, z_j) ~ N(0, [[1, rho0], [rho0, 1]])

(Liu & Der Kiureghian 1986). Closed forms are used where they exist (normal-normal,
normal-lognormal, lognormal-lognormal); otherwise the double integral is evaluated by
tensor Gauss-Hermite quadrature and solved for rho0 with Brent's method.

The marginal maps (:class:`MarginalMap`) use closed forms for normal, lognormal, Gumbel
and Weibull marginals, written with ``log Phi`` so that both tails keep full precision
(z = +-7 exactly), and scipy's ppf/isf for any other scipy frozen distribution.

References
----------
Liu, P.-L., Der Kiureghian, A. (1986). Multivariate distribution models with prescribed
marginals and covariances. Probabilistic Engineering Mechanics 1(2), 105-112.
Lebrun, R., Dutfoy, A. (2009). An innovating analysis of the Nataf transformation from the
copula viewpoint. Probabilistic Engineering Mechanics 24(3), 312-320.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.polynomial.hermite_e import hermegauss
from scipy import optimize, special
from scipy.stats._distn_infrastructure import rv_continuous_frozen

from physics.errors import InputError

__all__ = [
    "marginal_to_normal",
    "normal_to_marginal",
    "MarginalMap",
    "nataf_correlation",
    "nataf_correlation_matrix",
]

_N_HERMITE = 48  # nodes per axis; |z| up to ~9.5, see tests for the accuracy reached


_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _params(dist: rv_continuous_frozen) -> tuple[tuple, float, float]:
    shapes, loc, scale = dist.dist._parse_args(*dist.args, **dist.kwds)
    return tuple(float(v) for v in shapes), float(loc), float(scale)


def _closed_form_maps(dist: rv_continuous_frozen):
    """(to_z(y), to_y(z), log_f(y)) in reduced y = (x - loc)/scale for families with closed
    forms, written with log Phi (``log_ndtr``) and ``ndtri_exp`` so that both tails keep
    full precision; None for other families (scipy's ppf/isf are used)."""
    name = dist.dist.name
    shapes, _, _ = _params(dist)
    if name == "norm":
        return (lambda y: y, lambda z: z, lambda y: -0.5 * y * y - _LOG_SQRT_2PI)
    if name == "lognorm":
        (s,) = shapes
        return (
            lambda y: np.log(y) / s,
            lambda z: np.exp(s * z),
            lambda y: -0.5 * (np.log(y) / s) ** 2 - np.log(s * y) - _LOG_SQRT_2PI,
        )
    if name == "gumbel_r":  # F = exp(-exp(-y))
        return (
            lambda y: special.ndtri_exp(-np.exp(-y)),
            lambda z: -np.log(-special.log_ndtr(z)),
            lambda y: -y - np.exp(-y),
        )
    if name == "gumbel_l":  # 1 - F = exp(-exp(y))
        return (
            lambda y: -special.ndtri_exp(-np.exp(y)),
            lambda z: np.log(-special.log_ndtr(-z)),
            lambda y: y - np.exp(y),
        )
    if name == "weibull_min":  # 1 - F = exp(-y^c)
        (c,) = shapes
        return (
            lambda y: -special.ndtri_exp(-(y**c)),
            lambda z: (-special.log_ndtr(-z)) ** (1.0 / c),
            lambda y: math.log(c) + (c - 1.0) * np.log(y) - y**c,
        )
    return None


def _between(z1, z2):
    """Phi(z2) - Phi(z1) (z1 <= z2), through the survival side when both are above 0,
    so that a probability between two points of the upper tail keeps its digits."""
    z1, z2 = np.asarray(z1, dtype=float), np.asarray(z2, dtype=float)
    upper = np.minimum(z1, z2) > 0.0
    return np.where(
        upper,
        special.ndtr(-z1) - special.ndtr(-z2),
        special.ndtr(z2) - special.ndtr(z1),
    )


class MarginalMap:
    """Precomputed maps between one marginal and a standard normal (see module docstring).

    Closed forms for normal, lognormal, Gumbel and Weibull, written with log Phi and
    ``ndtri_exp`` so that both tails keep full precision; other families go through
    scipy's cdf/sf/ppf/isf, using the survival side above the median so that z = 7
    (F = 1 - 1e-12) is not lost to rounding 1 - 1e-12 in double precision.
    """

    def __init__(self, dist: rv_continuous_frozen) -> None:
        self.dist = dist
        _, self.loc, self.scale = _params(dist)
        self.maps = _closed_form_maps(dist)
        self.parent = None
        trunc = getattr(dist, "_truncation", None)  # set by reliability.variables.truncated
        if trunc is not None:
            parent = MarginalMap(trunc[0])
            if parent.maps is not None:
                # through the parent's closed form: z_p = Phi^-1(F_p(low) + Phi(z) mass)
                # (upper half through the survival side), no generic scipy ppf/isf
                self.parent = parent
                self.low, self.high = trunc[1], trunc[2]
                with np.errstate(divide="ignore"):
                    self.z_lo, self.z_hi = (float(parent.to_z(v)) for v in trunc[1:])
                self.mass = float(_between(self.z_lo, self.z_hi))

    def _trunc_to_z(self, x: np.ndarray) -> np.ndarray:
        zp = self.parent.to_z(x)
        q = _between(self.z_lo, zp) / self.mass  # P(X <= x), each side in its small tail
        q_up = _between(zp, self.z_hi) / self.mass
        return np.where(q < 0.5, special.ndtri(q), -special.ndtri(q_up))

    def _trunc_to_x(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # z <= 0: P_p(low < X <= x) = Phi(z) mass, from the bound's own small tail: F_p(low)
        # + . where F_p(low) < 1/2, else through the survival side, S_p(low) - . (adding
        # Phi(z) mass to F_p(low) ~ 1 would round it away); z > 0 mirrors it at the top
        q_lo = special.ndtr(np.minimum(z, 0.0)) * self.mass
        q_hi = special.ndtr(-np.maximum(z, 0.0)) * self.mass
        if self.z_lo <= 0.0:
            zp_lo = special.ndtri(special.ndtr(self.z_lo) + q_lo)
        else:
            zp_lo = -special.ndtri(special.ndtr(-self.z_lo) - q_lo)
        if self.z_hi >= 0.0:
            zp_hi = -special.ndtri(special.ndtr(-self.z_hi) + q_hi)
        else:
            zp_hi = special.ndtri(special.ndtr(self.z_hi) - q_hi)
        zp = np.where(z <= 0.0, zp_lo, zp_hi)
        x, dxdzp = self.parent.to_x(zp)
        x = np.clip(x, self.low, self.high)
        # dx/dz = phi(z) mass / f_p(x) with f_p(x) = phi(z_p) / (dx/dz_p)
        return x, dxdzp * self.mass * np.exp(-0.5 * (z * z - zp * zp))

    def to_z(self, x: np.ndarray) -> np.ndarray:
        """z = Phi^-1(F(x)); non-finite outside the support."""
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.parent is not None:
                return self._trunc_to_z(x)
            if self.maps is not None:
                return self.maps[0]((x - self.loc) / self.scale)
            cdf, sf = self.dist.cdf(x), self.dist.sf(x)
            return np.where(cdf < 0.5, special.ndtri(cdf), -special.ndtri(sf))

    def to_x(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x = F^-1(Phi(z)) and dx/dz = phi(z) / f(x)."""
        z = np.asarray(z, dtype=float)
        log_phi = -0.5 * z * z - _LOG_SQRT_2PI
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.parent is not None:
                return self._trunc_to_x(z)
            if self.maps is not None:
                y = self.maps[1](z)
                return self.loc + self.scale * y, self.scale * np.exp(log_phi - self.maps[2](y))
            lower = self.dist.ppf(special.ndtr(np.minimum(z, 0.0)))
            upper = self.dist.isf(special.ndtr(-np.maximum(z, 0.0)))
            x = np.where(z <= 0.0, lower, upper)
            return x, np.exp(log_phi - self.dist.logpdf(x))


def marginal_to_normal(dist: rv_continuous_frozen, x: np.ndarray) -> np.ndarray:
    """z = Phi^-1(F(x)), precise in both tails (see :class:`MarginalMap`)."""
    return MarginalMap(dist).to_z(x)


def normal_to_marginal(dist: rv_continuous_frozen, z: np.ndarray) -> np.ndarray:
    """x = F^-1(Phi(z)), precise in both tails (see :class:`MarginalMap`)."""
    return MarginalMap(dist).to_x(z)[0]


def _lognormal_cov(dist: rv_continuous_frozen) -> float | None:
    """Coefficient of variation of the unshifted lognormal, or None if ``dist`` is not one."""
    if dist.dist.name != "lognorm":
        return None
    (s,), _, _ = _params(dist)
    return math.sqrt(math.expm1(s * s))


def _closed_form(d1: rv_continuous_frozen, d2: rv_continuous_frozen, rho: float) -> float | None:
    n1, n2 = d1.dist.name == "norm", d2.dist.name == "norm"
    c1, c2 = _lognormal_cov(d1), _lognormal_cov(d2)
    if n1 and n2:
        return rho
    if n1 and c2 is not None:
        return rho * c2 / math.sqrt(math.log1p(c2 * c2))
    if c1 is not None and n2:
        return rho * c1 / math.sqrt(math.log1p(c1 * c1))
    if c1 is not None and c2 is not None:
        arg = 1.0 + rho * c1 * c2
        if arg <= 0.0:
            return math.nan
        return math.log(arg) / math.sqrt(math.log1p(c1 * c1) * math.log1p(c2 * c2))
    return None


def _quadrature_correlation(d1, d2, n: int = _N_HERMITE):
    """rho(rho0) by tensor Gauss-Hermite quadrature (probabilists' weights)."""
    t, w = hermegauss(n)
    w = w / w.sum()
    y1 = (normal_to_marginal(d1, t) - d1.mean()) / d1.std()

    def rho_of(rho0: float) -> float:
        z2 = rho0 * t[:, None] + math.sqrt(max(1.0 - rho0 * rho0, 0.0)) * t[None, :]
        y2 = (normal_to_marginal(d2, z2) - d2.mean()) / d2.std()
        return float(w @ (y1[:, None] * y2) @ w)

    return rho_of


def nataf_correlation(
    d1: rv_continuous_frozen,
    d2: rv_continuous_frozen,
    rho: float,
    *,
    method: Literal["auto", "quadrature"] = "auto",
) -> float:
    """Equivalent normal correlation rho0 giving Pearson correlation ``rho`` between d1, d2.

    Parameters
    ----------
    d1, d2 : scipy.stats frozen continuous distributions
        Marginals (finite variance).
    rho : float
        Target correlation of the physical variables, in (-1, 1).
    method : {"auto", "quadrature"}
        "auto" uses a closed form where one is known, "quadrature" always solves the
        Gauss-Hermite integral (used by the tests to check one against the other).

    Returns
    -------
    float
        rho0 in (-1, 1).

    Raises
    ------
    InputError
        ``rho`` is outside the range these two marginals can reach.
    """
    if method not in ("auto", "quadrature"):
        raise InputError(f"method must be 'auto' or 'quadrature', got {method=!r}")
    if not -1.0 < rho < 1.0:
        raise InputError(f"correlation must be in (-1, 1), got {rho=}")
    if rho == 0.0:
        return 0.0
    rho0 = _closed_form(d1, d2, rho) if method == "auto" else None
    if rho0 is None:
        rho_of = _quadrature_correlation(d1, d2)
        lo, hi = rho_of(-0.999999), rho_of(0.999999)
        if not lo < rho < hi:
            raise InputError(
                f"correlation {rho} is not reachable for marginals {d1.dist.name} and "
                f"{d2.dist.name} (Nataf range [{lo:.4f}, {hi:.4f}])"
            )
        rho0 = optimize.brentq(lambda r: rho_of(r) - rho, -0.999999, 0.999999, xtol=1e-13)
    if not -1.0 < rho0 < 1.0:
        raise InputError(
            f"correlation {rho} is not reachable for marginals {d1.dist.name} and {d2.dist.name} "
            f"(equivalent normal correlation {rho0})"
        )
    return float(rho0)


def nataf_correlation_matrix(marginals: list[rv_continuous_frozen], corr: np.ndarray) -> np.ndarray:
    """Equivalent normal correlation matrix R0 for physical correlation ``corr`` (d, d)."""
    d = len(marginals)
    r0 = np.eye(d)
    for i in range(d):
        for j in range(i):
            if corr[i, j] != 0.0:
                r0[i, j] = r0[j, i] = nataf_correlation(marginals[i], marginals[j], corr[i, j])
    return r0
