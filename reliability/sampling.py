"""Sampling estimates of P_f: crude Monte Carlo and importance sampling at the design point.

Both work in standard normal space u, draw vectorised batches, and stop when the
estimate's coefficient of variation falls to ``target_cov`` (after at least
``MIN_FAILURES`` failures, so that the c.o.v. estimate itself means something) or at
``max_samples``, which returns ``converged=False`` with a ConvergenceWarning.

* Monte Carlo: ``pf = k / n``, ``cov = sqrt((1 - pf) / (n pf))``.
* Importance sampling (Melchers 1989; Der Kiureghian 2005, sec. 14.8): u ~ N(u*, I)
  centred at the FORM design point, weights ``w = phi(u)/phi(u - u*) =
  exp(-u . u* + |u*|^2 / 2)``, ``pf = mean(1[g <= 0] w)`` and its c.o.v. from the sample
  variance of ``1[g <= 0] w``. One design point only: where the failure domain has
  several (a series system), the parts far from u* are undersampled and the estimate
  is biased low with a c.o.v. that does not show it; use Monte Carlo there. When the
  origin has failed (FORM beta < 0, P_f > 1/2) the same density estimates the small
  probability of the safe set instead, ``pf = 1 - mean(1[g > 0] w)``: sampling failures
  there would miss the failure mass around the origin, which the weights make rare.

A non-finite g raises InputError (see :mod:`reliability.evaluation`).

References
----------
Melchers, R.E. (1989). Importance sampling in structural systems. Structural Safety 6,
3-10.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable

import numpy as np
from scipy import stats

from physics.errors import ConvergenceWarning, InputError

from .evaluation import GradientMode, LimitStateEvaluator
from .form import form, importance_factors
from .joint import JointDistribution
from .result import ReliabilityResult, design_point_u

__all__ = ["monte_carlo", "importance_sampling"]

MIN_FAILURES = 20


def _check_sampling(target_cov, max_samples, batch) -> tuple[float, int, int]:
    target_cov = float(target_cov)
    if not (math.isfinite(target_cov) and target_cov > 0.0):
        raise InputError(f"target_cov must be > 0, got {target_cov=}")
    if int(max_samples) != max_samples or max_samples < 1:
        raise InputError(f"max_samples must be an integer >= 1, got {max_samples=}")
    if int(batch) != batch or batch < 2:
        raise InputError(f"batch must be an integer >= 2, got {batch=}")
    return target_cov, int(max_samples), int(batch)


def _beta(pf: float) -> float:
    return float(-stats.norm.ppf(pf)) if pf > 0.0 else math.inf


def _warn_unconverged(method: str, n: int, cov: float | None, target: float) -> None:
    warnings.warn(
        ConvergenceWarning(
            f"{method} stopped at max_samples={n} with c.o.v. "
            f"{'undefined (no failure)' if cov is None else f'{cov:.3g}'} > target {target}; "
            "result has converged=False"
        ),
        stacklevel=3,
    )


def monte_carlo(
    limit_state: Callable,
    joint: JointDistribution,
    *,
    target_cov: float = 0.05,
    max_samples: int = 10_000_000,
    batch: int = 100_000,
    rng: np.random.Generator | int | None = None,
) -> ReliabilityResult:
    """Crude Monte Carlo estimate of P_f = P[g(X) <= 0].

    Parameters
    ----------
    limit_state : callable
        ``g(x)``, x of shape (n, d) -> (n,).
    joint : JointDistribution
    target_cov : float, default 0.05
        Stop when the c.o.v. of the estimate is at most this.
    max_samples : int, default 1e7
    batch : int, default 1e5
        Samples per vectorised call of g.
    rng : numpy Generator or seed

    Returns
    -------
    ReliabilityResult
        ``method`` "monte_carlo"; design point: the failed sample nearest the origin in u
        (None if no failure) with its importance factors; ``n_iter`` the number of
        batches; ``extra``: ``n_samples``, ``n_failures``, ``std_error``.
    """
    t0 = time.perf_counter()
    target_cov, max_samples, batch = _check_sampling(target_cov, max_samples, batch)
    rng = np.random.default_rng(rng)
    ev = LimitStateEvaluator(limit_state, joint, gradient="fd")
    n = k = n_batches = 0
    best_u, best_r2 = None, math.inf
    cov = None
    while n < max_samples:
        m = min(batch, max_samples - n)
        u = rng.standard_normal((m, joint.dim))
        fail = ev.value(u) <= 0.0
        n += m
        n_batches += 1
        k += int(fail.sum())
        if fail.any():
            r2 = np.einsum("ij,ij->i", u[fail], u[fail])
            i = int(np.argmin(r2))
            if r2[i] < best_r2:
                best_r2, best_u = float(r2[i]), u[fail][i].copy()
        cov = math.sqrt((1.0 - k / n) / k) if k else None
        if k >= MIN_FAILURES and cov <= target_cov:
            break
    pf = k / n
    converged = cov is not None and k >= MIN_FAILURES and cov <= target_cov
    if not converged:
        _warn_unconverged("monte_carlo", n, cov, target_cov)
    return ReliabilityResult(
        beta=_beta(pf),
        pf=pf,
        design_point_u=best_u,
        design_point_x=None if best_u is None else joint.to_dict(joint.to_x(best_u)),
        importance_factors=None
        if best_u is None
        else importance_factors(joint, best_u / math.sqrt(best_r2)),
        n_calls=ev.n_calls,
        n_iter=n_batches,
        converged=converged,
        cov=cov,
        method="monte_carlo",
        wall_time_s=time.perf_counter() - t0,
        extra={"n_samples": n, "n_failures": k, "std_error": None if cov is None else cov * pf},
    )


def importance_sampling(
    limit_state: Callable,
    joint: JointDistribution,
    *,
    form_result: ReliabilityResult | None = None,
    target_cov: float = 0.05,
    max_samples: int = 1_000_000,
    batch: int = 2_000,
    rng: np.random.Generator | int | None = None,
    gradient: GradientMode = "auto",
    **form_options,
) -> ReliabilityResult:
    """Importance sampling with a unit normal density centred at the FORM design point.

    Parameters
    ----------
    limit_state, joint
        As for :func:`~reliability.form`.
    form_result : ReliabilityResult, optional
        FORM result giving the centre u*; computed (with ``gradient``, ``form_options``)
        when omitted, and its calls then included in ``n_calls``.
    target_cov : float, default 0.05
    max_samples : int, default 1e6
    batch : int, default 2000
    rng : numpy Generator or seed

    Returns
    -------
    ReliabilityResult
        ``method`` "importance_sampling", the FORM design point and importance factors;
        ``extra``: ``n_samples``, ``n_failures``, ``std_error``, ``beta_form``,
        ``complement`` (True when the safe set was sampled, FORM beta < 0; the stopping
        c.o.v. is then that of 1 - P_f, and ``cov`` the smaller one of P_f).
    """
    t0 = time.perf_counter()
    target_cov, max_samples, batch = _check_sampling(target_cov, max_samples, batch)
    rng = np.random.default_rng(rng)
    n_form = 0
    if form_result is None:
        form_result = form(limit_state, joint, gradient=gradient, **form_options)
        n_form = form_result.n_calls
    elif form_options:
        raise InputError(f"form options {sorted(form_options)} given with a form_result")
    centre = design_point_u(form_result, joint.dim, "importance sampling")
    complement = bool(form_result.beta < 0.0)  # origin failed: estimate the safe set
    ev = LimitStateEvaluator(limit_state, joint, gradient="fd")
    half_b2 = 0.5 * float(centre @ centre)
    n = k = n_batches = 0
    s1 = s2 = 0.0
    cov = None  # of the estimated (small) probability: P_f, or 1 - P_f with complement
    while n < max_samples:
        m = min(batch, max_samples - n)
        u = centre + rng.standard_normal((m, joint.dim))
        hit = (ev.value(u) > 0.0) if complement else (ev.value(u) <= 0.0)
        w = np.exp(half_b2 - u[hit] @ centre)
        n += m
        n_batches += 1
        k += int(hit.sum())
        s1 += float(w.sum())
        s2 += float(w @ w)
        p = s1 / n
        if k >= 2 and p > 0.0:
            var = max(s2 / n - p * p, 0.0) / (n - 1)
            cov = math.sqrt(var) / p
        if k >= MIN_FAILURES and cov is not None and cov <= target_cov:
            break
    p = s1 / n
    converged = cov is not None and k >= MIN_FAILURES and cov <= target_cov
    if not converged:
        _warn_unconverged("importance_sampling", n, cov, target_cov)
    std_error = None if cov is None else cov * p
    pf = min(max(1.0 - p, 0.0), 1.0) if complement else p
    if complement:
        cov = None if std_error is None or pf == 0.0 else std_error / pf
    return ReliabilityResult(
        beta=_beta(pf),
        pf=pf,
        design_point_u=centre.copy(),
        design_point_x=dict(form_result.design_point_x),
        importance_factors=form_result.importance_factors,
        n_calls=n_form + ev.n_calls,
        n_iter=n_batches,
        converged=converged,
        cov=cov,
        method="importance_sampling",
        wall_time_s=time.perf_counter() - t0,
        extra={
            "n_samples": n,
            "n_failures": n - k if complement else k,
            "std_error": std_error,
            "beta_form": form_result.beta,
            "complement": complement,
        },
    )
