"""Fatigue damage accumulation: Miner's rule and the Chaboche–Lesne continuum-damage model.

Miner (Palmgren–Miner): ``D = sum_i n_i / N_i`` with ``N_i = A / S_i^m``.

Chaboche–Lesne nonlinear continuous damage (Chaboche & Lesne, Fatigue Fract.
Eng. Mater. Struct. 11(1), 1988, 1–17; Lemaitre & Chaboche, *Mechanics of
Solid Materials*, 1990, ch. 7)::

    dD = [1 - (1 - D)^(beta + 1)]^alpha [sigma_a / (M (1 - D))]^beta dN
    alpha = 1 - a <sigma_a - sigma_l0 (1 - b sigma_mean)> / (sigma_u - sigma_max)

For constant amplitude it integrates to
``D = 1 - [1 - (n / N_F)^(1 / (1 - alpha))]^(1 / (1 + beta))`` with
``N_F = [(1 + beta)(1 - alpha)]^-1 (sigma_a / M)^-beta``. In the variable
``y = 1 - (1 - D)^(1 + beta)`` a block at level i gives ``y = (n / N_F,i)^(1/(1-alpha_i))``;
between blocks of different amplitude the damage is carried by equivalent
cycles ``n_eq = N_F,i y^(1 - alpha_i)`` (the damage transfer rule); failure is
``y = 1``. Two levels give the closed form ``n2/N2 = 1 - (n1/N1)^p`` with
``p = (1 - alpha_2) / (1 - alpha_1)``: a high-low sequence (``p < 1``) sums
below one, a low-high sequence above one (Marco & Starkey 1954; Chaboche &
Lesne 1988, Fig. 6). Equal alphas give Miner exactly.

Calibration (ours, documented): ``N_F`` of every level is the detail's S-N
curve in force, ``N_F = A / S^m`` (so constant-amplitude life equals the S-N
curve by construction, as in Dattoma et al., Int. J. Fatigue 28, 2006, who
take N_F from the Woehler curve); ``beta = m - 1`` and ``M`` then follow from
``N_F`` (:func:`chaboche_m_constant`). ``a`` cancels from every block
transfer (only ratios of ``1 - alpha`` enter), so it sets no result. The
defaults ``sigma_u = 450 MPa`` (ASTM A709 grade 50 minimum tensile strength
[src]), ``sigma_l0 = 0`` (no amplitude below which cycles do no damage, as
the linear S-N curve Miner uses here) and ``sigma_mean = 0`` (ours) are
configuration values. ``y`` is carried as ``ln y`` so that tiny damage at
small ``1 - alpha`` does not underflow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.errors import InputError
from physics.validation import finite, non_negative, positive

__all__ = [
    "ChabocheParameters",
    "miner_damage",
    "chaboche_alpha",
    "chaboche_damage",
    "chaboche_m_constant",
    "chaboche_blocks",
    "chaboche_log_blocks",
    "two_level_remaining",
]


_LN_INDEX_MAX = 700.0


def _xp(x):
    try:
        import torch

        if isinstance(x, torch.Tensor):
            return torch
    except ImportError:  # pragma: no cover
        pass
    return np


@dataclass(frozen=True)
class ChabocheParameters:
    """Parameters of the Chaboche–Lesne ``alpha`` (stresses in MPa).

    Attributes
    ----------
    a : scale of ``1 - alpha`` (cancels from block transfers when N_F is the S-N curve).
    sigma_u_mpa : ultimate tensile strength.
    sigma_l0_mpa : fatigue limit amplitude at zero mean stress in ``alpha``.
    b : mean-stress sensitivity of the fatigue limit, 1/MPa.
    mean_stress_mpa : mean stress at the detail.
    """

    a: float = 1.0
    sigma_u_mpa: float = 450.0
    sigma_l0_mpa: float = 0.0
    b: float = 0.0
    mean_stress_mpa: float = 0.0

    def __post_init__(self) -> None:
        positive("chaboche a", self.a)
        positive("chaboche sigma_u_mpa", self.sigma_u_mpa, "MPa")
        non_negative("chaboche sigma_l0_mpa", self.sigma_l0_mpa, "MPa")
        finite("chaboche b", self.b)
        finite("chaboche mean_stress_mpa", self.mean_stress_mpa)
        if self.mean_stress_mpa >= self.sigma_u_mpa:
            raise InputError(
                f"chaboche mean_stress_mpa={self.mean_stress_mpa} must be below "
                f"sigma_u_mpa={self.sigma_u_mpa}"
            )


def miner_damage(n_cycles, s_range_mpa, a_mpa3, m: float = 3.0):
    """Miner's sum ``sum n_i S_i^m / A`` over the last axis.

    Parameters
    ----------
    n_cycles, s_range_mpa : arrays (..., k) of cycle counts and stress ranges (MPa).
    a_mpa3 : S-N constant, scalar or broadcastable to (..., k) (MPa^m).
    m : S-N slope.
    """
    if _xp(n_cycles) is np:
        n_cycles, s_range_mpa = np.asarray(n_cycles, float), np.asarray(s_range_mpa, float)
    return (n_cycles * s_range_mpa**m / a_mpa3).sum(-1)


def chaboche_alpha(s_range_mpa, params: ChabocheParameters | None = None):
    """``alpha`` of stress range(s) ``s_range_mpa`` (amplitude ``S/2``), same shape.

    Raises
    ------
    InputError
        If a maximum stress reaches the ultimate strength.
    """
    params = params or ChabocheParameters()
    xp = _xp(s_range_mpa)
    sa = s_range_mpa / 2.0
    smax = params.mean_stress_mpa + sa
    if xp is np:
        sa = np.asarray(sa, float)
        smax = np.asarray(smax, float)
    if bool((smax >= params.sigma_u_mpa).any()):
        raise InputError(
            f"stress range up to {float(np.max(np.asarray(s_range_mpa, float))):.4g} MPa puts the "
            f"maximum stress at or above sigma_u = {params.sigma_u_mpa} MPa"
        )
    sl = params.sigma_l0_mpa * (1.0 - params.b * params.mean_stress_mpa)
    excess = xp.clip(sa - sl, 0.0, None) if xp is np else (sa - sl).clamp(min=0.0)
    return 1.0 - params.a * excess / (params.sigma_u_mpa - smax)


def chaboche_m_constant(sn_a_mpa3: float, s_range_mpa: float, m: float, params: ChabocheParameters):
    """``M`` (MPa) with ``beta = m - 1`` so that Chaboche's N_F equals ``A / S^m`` at ``S``.

    ``N_F = [(1 + beta)(1 - alpha)]^-1 (sigma_a / M)^-beta`` solved for M.
    """
    beta = m - 1.0
    one_minus_alpha = 1.0 - float(chaboche_alpha(np.asarray(s_range_mpa, float), params))
    n_f = sn_a_mpa3 / s_range_mpa**m
    return (s_range_mpa / 2.0) * ((1.0 + beta) * one_minus_alpha * n_f) ** (1.0 / beta)


def chaboche_damage(n, n_f, alpha, beta: float):
    """Constant-amplitude Chaboche damage ``1 - [1 - (n/N_F)^(1/(1-alpha))]^(1/(1+beta))``."""
    xp = _xp(n)
    r = xp.clip(n / n_f, 0.0, 1.0) if xp is np else (n / n_f).clamp(0.0, 1.0)
    return 1.0 - (1.0 - r ** (1.0 / (1.0 - alpha))) ** (1.0 / (1.0 + beta))


def chaboche_blocks(n, n_f, alpha, *, ln_y0=None):
    """Carry Chaboche damage through blocks by the transfer rule.

    Parameters
    ----------
    n, n_f : arrays (..., n_blocks): cycles of each block and the cycles to failure
        ``N_F`` at its level (the S-N curve in force).
    alpha : array broadcastable to (..., n_blocks): each block's ``alpha`` (< 1).
    ln_y0 : optional (...,) ``ln y`` before the first block (default: undamaged).

    Returns
    -------
    (ln_y, index) : arrays (..., n_blocks) after each block: ``ln y`` (failure at 0)
        and the life fraction consumed at the block's level, ``y^(1 - alpha)``
        (= Miner's sum when all alphas are equal; failure at 1; saturates at e^700).
    """
    xp = _xp(n)
    ln_y, ln_idx = chaboche_log_blocks(n, n_f, alpha, ln_y0=ln_y0)
    return ln_y, xp.exp(ln_idx)


def chaboche_log_blocks(n, n_f, alpha, *, ln_y0=None):
    """:func:`chaboche_blocks` in logs.

    Returns
    -------
    (ln_y, ln_index) : as :func:`chaboche_blocks`, with the index in logs (``ln y^(1 -
        alpha)``, capped at 700), which stays finite however small the damage.
    """
    xp = _xp(n)
    one_m = 1.0 - alpha
    if xp is np:
        n, n_f = np.asarray(n, float), np.asarray(n_f, float)
        one_m = np.broadcast_to(np.asarray(one_m, float), n.shape)
    else:
        one_m = one_m.expand(n.shape) if hasattr(one_m, "expand") else one_m + 0 * n
    if (one_m <= 0).any():
        raise InputError("chaboche alpha must be < 1 in every block (1 - alpha > 0)")
    out_ln, out_idx = [], []
    ln_y = ln_y0
    for k in range(n.shape[-1]):
        # equivalent cycles at this level carry the damage: n_eq / N_F = y^(1 - alpha),
        # summed in logs: a block of small 1 - alpha after one of large 1 - alpha (or the
        # reverse) raises y to powers whose exp overflows long after failure
        ln_frac = xp.log(n[..., k] / n_f[..., k])
        if k > 0 or ln_y0 is not None:
            ln_frac = xp.logaddexp(one_m[..., k] * ln_y, ln_frac)
        ln_y = ln_frac / one_m[..., k]
        out_ln.append(ln_y)
        out_idx.append(ln_frac)
    ln_idx = xp.stack(out_idx, -1)
    # the index saturates at e^700 (~1e304, failure long before) so it stays finite
    cap = _LN_INDEX_MAX
    ln_idx = xp.clip(ln_idx, None, cap) if xp is np else ln_idx.clamp(max=cap)
    return xp.stack(out_ln, -1), ln_idx


def two_level_remaining(r1, alpha1, alpha2):
    """Closed-form remaining life fraction ``n2/N2 = 1 - (n1/N1)^p``, ``p = (1-a2)/(1-a1)``."""
    p = (1.0 - np.asarray(alpha2, float)) / (1.0 - np.asarray(alpha1, float))
    return 1.0 - np.asarray(r1, float) ** p
