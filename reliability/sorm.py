"""Second-order reliability method: curvature-fitted SORM at the FORM design point.

The Hessian H of g in u at the design point u* (finite differences: of values, or of
autograd gradients for a torch limit state) is rotated into a basis whose last axis is
alpha = u*/beta (Gram-Schmidt), ``A = R H R^T / |grad g|``; the principal curvatures
kappa_i are the eigenvalues of A's leading (d-1) x (d-1) block (positive: the failure
surface curves away from the origin, P_f below Phi(-beta)).

Three asymptotic formulas are returned (all in ``extra``):

* Breitung (1984): ``P_f = Phi(-beta) prod (1 + beta kappa_i)^-1/2``;
* Hohenbichler & Rackwitz (1988): beta replaced by ``psi = phi(beta)/Phi(-beta)``;
* Tvedt (1990), three-term: ``A1 + A2 + A3`` with
  ``A2 = (beta Phi(-beta) - phi(beta)) [prod(1+beta k)^-1/2 - prod(1+(beta+1) k)^-1/2]``,
  ``A3 = (beta+1)(beta Phi(-beta) - phi(beta)) [prod(1+beta k)^-1/2 - Re prod(1+(beta+i) k)^-1/2]``.

The headline ``pf`` is Tvedt's (the most accurate of the three in Tvedt's and later
comparisons), falling back to Hohenbichler-Rackwitz and then Breitung when a formula is
undefined (``1 + beta kappa <= 0``: a strongly concave surface), see ``rule``.

References
----------
Breitung, K. (1984). Asymptotic approximations for multinormal integrals. J. Eng. Mech.
110(3), 357-366.
Hohenbichler, M., Gollwitzer, S., Kruse, W., Rackwitz, R. (1987). New light on first- and
second-order reliability methods. Structural Safety 4, 267-284.
Tvedt, L. (1990). Distribution of quadratic forms in normal space - application to
structural reliability. J. Eng. Mech. 116(6), 1183-1197.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from scipy import stats

from physics.errors import InputError

from .evaluation import GradientMode, LimitStateEvaluator
from .form import form
from .joint import JointDistribution
from .result import ReliabilityResult, design_point_u

__all__ = ["sorm", "rotation_to_alpha", "sorm_probabilities"]


def rotation_to_alpha(alpha: np.ndarray) -> np.ndarray:
    """Orthogonal R (d, d) whose last row is the unit vector ``alpha`` (Gram-Schmidt)."""
    alpha = np.asarray(alpha, dtype=float)
    d = alpha.size
    drop = int(np.argmax(np.abs(alpha)))
    m = np.column_stack([alpha] + [np.eye(d)[i] for i in range(d) if i != drop])
    q, _ = np.linalg.qr(m)
    q[:, 0] *= np.sign(q[:, 0] @ alpha)
    return np.vstack([q[:, 1:].T, q[:, 0]])


def _prod_pow(z: np.ndarray) -> complex | float:
    return np.prod(z**-0.5) if z.size else 1.0


def sorm_probabilities(beta: float, kappa: np.ndarray) -> dict[str, float | None]:
    """Breitung, Hohenbichler-Rackwitz and Tvedt P_f for curvatures ``kappa``.

    None where a formula is undefined (``1 + c kappa_i <= 0``) or gives no probability
    (outside [0, 1], as it does just inside ``1 + beta kappa = 0``).
    """
    kappa = np.asarray(kappa, dtype=float)
    p1 = float(stats.norm.cdf(-beta))
    phi = float(stats.norm.pdf(beta))
    out: dict[str, float | None] = {}
    out["breitung"] = (
        p1 * float(_prod_pow(1 + beta * kappa)) if np.all(1 + beta * kappa > 0) else None
    )
    psi = phi / p1
    out["hohenbichler"] = (
        p1 * float(_prod_pow(1 + psi * kappa)) if np.all(1 + psi * kappa > 0) else None
    )
    if np.all(1 + (beta + 1) * kappa > 0) and out["breitung"] is not None:
        q = beta * p1 - phi
        a1 = out["breitung"]
        b0 = float(_prod_pow(1 + beta * kappa))
        a2 = q * (b0 - float(_prod_pow(1 + (beta + 1) * kappa)))
        a3 = (
            (beta + 1)
            * q
            * (b0 - float(np.real(_prod_pow((1 + (beta + 1j) * kappa).astype(complex)))))
        )
        out["tvedt"] = a1 + a2 + a3
    else:
        out["tvedt"] = None
    # near 1 + beta kappa = 0 the formulas blow up (P_f of hundreds): no probability
    return {k: v if v is not None and 0.0 <= v <= 1.0 else None for k, v in out.items()}


def sorm(
    limit_state: Callable,
    joint: JointDistribution,
    *,
    form_result: ReliabilityResult | None = None,
    rule: Literal["tvedt", "hohenbichler", "breitung"] = "tvedt",
    hessian_step: float | None = None,
    gradient: GradientMode = "auto",
    **form_options,
) -> ReliabilityResult:
    """Curvature-fitted SORM at the FORM design point.

    Parameters
    ----------
    limit_state, joint
        As for :func:`~reliability.form`.
    form_result : ReliabilityResult, optional
        A FORM result for this limit state and joint; computed (with ``form_options``)
        when omitted.
    rule : {"tvedt", "hohenbichler", "breitung"}
        Formula for the headline ``pf``; when it is undefined the next in this order is used.
    hessian_step : float, optional
        Finite-difference step in u for the Hessian (default 1e-3 for value differences,
        1e-4 for autograd-gradient differences).
    gradient : {"auto", "autograd", "fd"}
    **form_options
        Passed to :func:`~reliability.form` when ``form_result`` is None.

    Returns
    -------
    ReliabilityResult
        ``method`` "sorm-<rule used>", beta = -Phi^-1(pf), the FORM design point and
        importance factors; ``n_calls`` the Hessian's calls plus FORM's when it was run
        here. ``extra``: ``curvatures``, ``pf_breitung``, ``pf_hohenbichler``,
        ``pf_tvedt`` (None where undefined), ``beta_form``, ``pf_form``, ``hessian_u``.
    """
    t0 = time.perf_counter()
    if rule not in ("tvedt", "hohenbichler", "breitung"):
        raise InputError(f"rule must be 'tvedt', 'hohenbichler' or 'breitung', got {rule=!r}")
    n_form = 0
    if form_result is None:
        form_result = form(limit_state, joint, gradient=gradient, **form_options)
        n_form = form_result.n_calls
    elif form_options:
        raise InputError(f"form options {sorted(form_options)} given with a form_result")
    ev = LimitStateEvaluator(limit_state, joint, gradient=gradient)
    step = hessian_step if hessian_step is not None else (1e-4 if ev.autograd else 1e-3)
    if not (math.isfinite(step) and 0 < step < 1):
        raise InputError(f"hessian_step must be in (0, 1), got {hessian_step=}")
    u = design_point_u(form_result, joint.dim, "sorm")
    g, grad = ev.value_and_grad(u)
    gn = float(np.linalg.norm(grad))
    alpha = -grad / gn
    hess = ev.hessian(u, g, step)
    r = rotation_to_alpha(alpha)
    a = r @ hess @ r.T / gn
    kappa = np.linalg.eigvalsh(a[:-1, :-1]) if joint.dim > 1 else np.zeros(0)
    beta_f = form_result.beta
    probs = sorm_probabilities(beta_f, kappa)
    order = ["tvedt", "hohenbichler", "breitung"]
    used = next((k for k in order[order.index(rule) :] if probs[k] is not None), None)
    if used is None:
        raise InputError(
            f"no SORM formula is defined for curvatures {kappa.tolist()} at beta={beta_f:.4g} "
            "(surface too concave); use importance_sampling"
        )
    pf = float(probs[used])
    return ReliabilityResult(
        beta=float(-stats.norm.ppf(pf)),
        pf=pf,
        design_point_u=u.copy(),
        design_point_x=dict(form_result.design_point_x),
        importance_factors=form_result.importance_factors,
        n_calls=n_form + ev.n_calls,
        n_iter=form_result.n_iter,
        converged=form_result.converged,
        cov=None,
        method=f"sorm-{used}",
        wall_time_s=time.perf_counter() - t0,
        extra={
            "curvatures": kappa,
            "pf_breitung": probs["breitung"],
            "pf_hohenbichler": probs["hohenbichler"],
            "pf_tvedt": probs["tvedt"],
            "beta_form": beta_f,
            "pf_form": form_result.pf,
            "hessian_u": hess,
        },
    )
