"""Probability that corrosion consumes a plate: exact for the Nataf model, by 1-D quadrature.

The plate-consumption mode of :class:`reliability.limit_state.LifeLimitState` fails at
block end t when the penetration per face ``C = A t_e^B`` reaches the allowance ``c_a``
of the thinnest plate (:meth:`~reliability.limit_state.LifeLimitState.plate_allowance_um`).
Only A and B enter, joined by the Nataf model (a Gaussian copula with equivalent normal
correlation ``r``, :class:`reliability.joint.JointDistribution`). Conditioning on B::

    P_c(t) = integral phi(z_B) Phi((r z_B - z_A*(z_B)) / sqrt(1 - r^2)) dz_B,
    z_A*(z_B) = Phi^-1(F_A(c_a / t_e^b)),   b = F_B^-1(Phi(z_B)),

one smooth integral over a standard normal, evaluated in logs (``log Phi``) with the
trapezoidal rule on ``z_B`` in [-12, 12] (4001 nodes: spectrally accurate for a smooth
integrand under a Gaussian weight; mass beyond 12 is below 1e-32), so probabilities down
to 1e-300 and below keep their digits. This replaces FORM on this mode: with B truncated
(``corrosion_b_max``) the margin flattens in u_B near the bound and FORM stalls for
hundreds of calls per block at a beta far above any target; the integral is exact at
every beta and costs no limit-state calls. Checked against Monte Carlo and a 2-D
quadrature in ``tests/reliability/test_plate.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from .transform import MarginalMap

__all__ = ["PlateResult", "plate_consumption"]

_Z = np.linspace(-12.0, 12.0, 4001)
_LOG_W = -0.5 * _Z**2 - 0.5 * math.log(2.0 * math.pi) + math.log(_Z[1] - _Z[0])


@dataclass(frozen=True)
class PlateResult:
    """The plate-consumption mode at one block end (the fields the life curve reads)."""

    pf: float
    beta: float
    n_calls: int = 0
    converged: bool = True
    design_point_u: None = None
    method: str = "quadrature"


def _beta(log_pf: float) -> float:
    if log_pf == -math.inf:
        return math.inf
    return float(-special.ndtri_exp(min(log_pf, 0.0)))


def plate_consumption(ls, joint, t_end) -> list[PlateResult] | None:
    """P_c and beta_c of plate consumption at block ends ``t_end`` (years, (k,)).

    Parameters
    ----------
    ls : :class:`~reliability.limit_state.LifeLimitState` with random A and B
        (``ls.has_corrosion_mode``).
    joint : its :class:`~reliability.joint.JointDistribution`.
    t_end : block end times in years of service.

    Returns
    -------
    list of :class:`PlateResult`, one per time; None when the quadrature does not apply
    (|r| > 0.999: the conditional is a step; the caller falls back to FORM).
    """
    names = list(joint.names)
    ia, ib = names.index("corrosion_a"), names.index("corrosion_b")
    r = float(joint.normal_correlation[ia, ib])
    if abs(r) > 0.999:
        return None
    map_a, map_b = MarginalMap(joint.marginals[ia]), MarginalMap(joint.marginals[ib])
    b = map_b.to_x(_Z)[0]  # (n_z,)
    allow = float(ls.plate_allowance_um())
    te = np.asarray(ls.loads.exposure_years(np.atleast_1d(t_end)), float)
    out = []
    for t in te:
        if allow <= 0:
            out.append(PlateResult(1.0, -math.inf))
            continue
        if t <= 0:
            out.append(PlateResult(0.0, math.inf))
            continue
        a_thr = np.exp(math.log(allow) - b * math.log(t))
        za = map_a.to_z(a_thr)
        arg = (r * _Z - za) / math.sqrt(1.0 - r * r)
        log_pf = float(special.logsumexp(_LOG_W + special.log_ndtr(arg)))
        pf = math.exp(min(log_pf, 0.0))
        out.append(PlateResult(pf, _beta(log_pf)))
    return out
