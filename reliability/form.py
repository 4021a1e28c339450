"""First-order reliability method: HL-RF and improved HL-RF with an Armijo line search.

The design point u* minimises |u| on g(u) = 0 in standard normal space; beta = alpha . u*
with alpha = -grad g / |grad g| at u*, and P_f ~ Phi(-beta).

HL-RF (Hasofer & Lind 1974; Rackwitz & Fiessler 1978) takes the full step to
``u' = (grad g . u - g) grad g / |grad g|^2``. The improved HL-RF (Zhang & Der Kiureghian
1995) keeps that search direction d = u' - u but chooses the step lambda by Armijo's rule on
the merit function ``m(u) = |u|^2 / 2 + c |g(u)|`` with ``c = 2 max(|u|, |u'|) / |grad g|``
(> |u| / |grad g|, which makes d a descent direction of m), halving lambda from 1 until
``m(u + lambda d) <= m(u) + a lambda m'(u; d)``. Zhang & Der Kiureghian use a = 0.5; we
use a = 0.1, which accepts more full HL-RF steps (on the all-lognormal Miner tests 7-9
iterations instead of 7-11) and still converges where HL-RF oscillates (tests).

Convergence (after Der Kiureghian, in *Engineering Design Reliability Handbook*, 2005,
ch. 14): ``|g(u)| / |grad g(u)| <= tol`` (the first-order distance to the limit state, in
standard deviations; Der Kiureghian's ``|g| <= tol |g(u0)|`` fails when u0 lies on the
surface) and ``|u - (alpha . u) alpha| <= tol`` (u parallel to the normal), so both
criteria bound the error of u, and of beta, by about ``tol``. Hitting ``max_iter`` returns ``converged=False`` with a
:class:`~physics.errors.ConvergenceWarning`, never a silent success.

References
----------
Hasofer, A.M., Lind, N.C. (1974). Exact and invariant second-moment code format. J. Eng.
Mech. Div. ASCE 100, 111-121.
Rackwitz, R., Fiessler, B. (1978). Structural reliability under combined random load
sequences. Computers & Structures 9, 489-494.
Zhang, Y., Der Kiureghian, A. (1995). Two improved algorithms for reliability analysis.
In: Reliability and Optimization of Structural Systems, Springer, 297-304.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable
from typing import Literal

import numpy as np
from scipy import stats

from physics.errors import ConvergenceWarning, InputError

from .evaluation import GradientMode, LimitStateEvaluator
from .joint import JointDistribution
from .result import ReliabilityResult

__all__ = ["form", "form_batch", "importance_factors"]

log = logging.getLogger(__name__)

_ARMIJO_A = 0.1  # sufficient-decrease fraction (see below)
_MAX_HALVINGS = 30


def importance_factors(joint: JointDistribution, alpha: np.ndarray) -> dict[str, float]:
    """Importance factors gamma_i**2 (sum 1) of the physical variables.

    ``gamma = alpha^T L^-1 / |alpha^T L^-1|`` (Der Kiureghian 2005, eq. 14.51 with the
    Nataf Jacobian); equal to alpha for independent variables.

    Parameters
    ----------
    joint : JointDistribution
    alpha : ndarray of shape (d,)
        Unit normal -grad g / |grad g| at the design point, in u.
    """
    gamma = np.linalg.solve(joint.cholesky.T, np.asarray(alpha, dtype=float))
    gamma = gamma / np.linalg.norm(gamma)
    return {n: float(v * v) for n, v in zip(joint.names, gamma, strict=True)}


def _check_options(joint, algorithm, u0, tol, max_iter, n: int = 1) -> np.ndarray:
    """The start points (n, d) after checking the options."""
    if algorithm not in ("ihlrf", "hlrf"):
        raise InputError(f"algorithm must be 'ihlrf' or 'hlrf', got {algorithm=!r}")
    if not (math.isfinite(tol) and 0.0 < tol < 1.0):
        raise InputError(f"tol must be in (0, 1), got {tol=}")
    if int(max_iter) != max_iter or max_iter < 1:
        raise InputError(f"max_iter must be an integer >= 1, got {max_iter=}")
    if u0 is None:
        return np.zeros((n, joint.dim))
    u = np.array(u0, dtype=float)
    shape = (joint.dim,) if n == 1 else (n, joint.dim)
    if u.shape != shape and not (n == 1 and u.size == joint.dim):
        what = f"{joint.dim} finite numbers" if n == 1 else f"of shape {shape}"
        raise InputError(f"u0 must be {what}, got {u0!r}")
    if not np.all(np.isfinite(u)):
        raise InputError(f"u0 must be finite, got {u0!r}")
    return u.reshape(n, joint.dim)


def _rows_dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def _line_search(ev: LimitStateEvaluator, rows, u, g, grad, d, target):
    """Armijo steps on the merit function for the problems ``rows`` (each its own lambda).

    Returns (u, g, grad, n_trials, ok) per row; every trial point of the still-searching
    rows is evaluated in one batch.
    """
    gn = np.linalg.norm(grad, axis=1)
    c = 2.0 * np.maximum(np.linalg.norm(u, axis=1), np.linalg.norm(target, axis=1)) / gn
    merit = 0.5 * _rows_dot(u, u) + c * np.abs(g)
    gd = _rows_dot(grad, d)
    slope = _rows_dot(u, d) + np.where(g != 0.0, c * np.sign(g) * gd, c * np.abs(gd))
    n = rows.size
    lam, n_trials = np.ones(n), np.zeros(n, dtype=int)
    ok, pending = np.zeros(n, dtype=bool), np.ones(n, dtype=bool)
    u_new, g_new = np.empty_like(u), np.empty(n)
    grad_new = np.empty_like(u) if ev.autograd else None
    while pending.any():
        j = np.nonzero(pending)[0]
        u_try = u[j] + lam[j, None] * d[j]
        n_trials[j] += 1
        if ev.autograd:
            g_try, grad_try = ev.values_and_grads(u_try, rows[j])
        else:
            g_try = ev.value(u_try, rows[j])
        # the 1e-14 |m| allowance accepts steps whose decrease is below rounding of m
        # (near the solution slope ~ |d|^2 < 1e-16 m), where halving would never end
        acc = 0.5 * _rows_dot(u_try, u_try) + c[j] * np.abs(g_try) <= (
            merit[j] + _ARMIJO_A * lam[j] * slope[j] + 1e-14 * merit[j]
        )
        done = acc | (n_trials[j] == _MAX_HALVINGS)
        f = j[done]
        u_new[f], g_new[f], ok[f] = u_try[done], g_try[done], acc[done]
        if ev.autograd:
            grad_new[f] = grad_try[done]
        if (~acc[done]).any():
            log.debug("Armijo rule not met after %d trials; taking the last step", _MAX_HALVINGS)
        pending[f] = False
        lam[j[~done]] *= 0.5
    return u_new, g_new, grad_new, n_trials, ok


def _iterate(ev: LimitStateEvaluator, u: np.ndarray, algorithm: str, tol: float, max_iter: int):
    """The HL-RF / iHL-RF iteration from the start points u (p, d) of p problems at once.

    Returns a dict of per-problem arrays (final u, g, |grad g|, alpha, converged, n_iter,
    line-search counters) and ``history`` (per problem, beta after each iteration).
    ``alpha`` is the last well-defined unit normal (the previous one if the gradient
    vanished at the last point, which stops that problem unconverged).
    """
    p = u.shape[0]
    every = np.arange(p)
    u = u.copy()
    g, grad = ev.values_and_grads(u, every)
    st = {
        "converged": np.zeros(p, dtype=bool),
        "n_iter": np.zeros(p, dtype=int),
        "ls_failures": np.zeros(p, dtype=int),
        "n_trials": np.zeros(p, dtype=int),
        "history": [[] for _ in range(p)],
    }
    alpha = np.full_like(u, np.nan)
    gn = np.linalg.norm(grad, axis=1)
    active = np.ones(p, dtype=bool)
    while active.any():
        a = np.nonzero(active)[0]
        gn[a] = np.linalg.norm(grad[a], axis=1)
        flat = gn[a] == 0.0
        if flat.any():
            first = a[flat & np.isnan(alpha[a, 0])]
            if first.size:
                raise InputError(
                    f"limit-state gradient is zero at the start u0={u[first[0]].tolist()}"
                )
            active[a[flat]] = False
            a = a[~flat]
        alpha[a] = -grad[a] / gn[a, None]
        beta = _rows_dot(alpha[a], u[a])
        for i, b in zip(a, beta, strict=True):
            st["history"][i].append(float(b))
        perp = np.linalg.norm(u[a] - beta[:, None] * alpha[a], axis=1)
        conv = (np.abs(g[a]) / gn[a] <= tol) & (perp <= tol)
        st["converged"][a[conv]] = True
        stop = conv | (st["n_iter"][a] >= max_iter)
        active[a[stop]] = False
        a = a[~stop]
        if a.size == 0:
            break
        target = ((_rows_dot(grad[a], u[a]) - g[a]) / gn[a] ** 2)[:, None] * grad[a]
        if algorithm == "hlrf":
            u[a] = target
            g[a], grad[a] = ev.values_and_grads(target, a)
        else:
            ua, ga, gra, trials, ok = _line_search(ev, a, u[a], g[a], grad[a], target - u[a], target)
            if gra is None:
                gra = ev.values_and_grads(ua, a, ga)[1]
            u[a], g[a], grad[a] = ua, ga, gra
            st["ls_failures"][a] += ~ok
            st["n_trials"][a] += trials
        st["n_iter"][a] += 1
    return st | {"u": u, "g": g, "grad_norm": gn, "alpha": alpha}


def _result(ev, joint, it, i, algorithm, wall):
    u, g, gn, alpha = it["u"][i], float(it["g"][i]), float(it["grad_norm"][i]), it["alpha"][i]
    beta = float(alpha @ u)
    return ReliabilityResult(
        beta=beta,
        pf=float(stats.norm.cdf(-beta)),
        design_point_u=u.copy(),
        design_point_x=joint.to_dict(joint.to_x(u)),
        importance_factors=importance_factors(joint, alpha),
        n_calls=int(ev.calls[i]),
        n_iter=int(it["n_iter"][i]),
        converged=bool(it["converged"][i]),
        cov=None,
        method=f"form-{algorithm}",
        wall_time_s=wall,
        extra={
            "alpha": alpha.copy(),
            "g_design": g,
            "grad_norm_u": gn,
            "beta_history": it["history"][i],
            "gradient": "autograd" if ev.autograd else "fd",
            "n_batches": int(ev.batches[i]),
            "line_search_trials": int(it["n_trials"][i]),
            "line_search_failures": int(it["ls_failures"][i]),
        },
    )


def _why(it, i, tol) -> str:
    """Both convergence criteria at the last point (either can be the one not met)."""
    g, gn = float(it["g"][i]), float(it["grad_norm"][i])
    if gn == 0.0:
        return "the gradient vanished (a flat region of g)"
    u, alpha = it["u"][i], it["alpha"][i]
    perp = float(np.linalg.norm(u - (alpha @ u) * alpha))
    return f"|g|/|grad g|={abs(g) / gn:.3g}, |u - (alpha.u) alpha|={perp:.3g}, tol={tol}"


def form(
    limit_state: Callable,
    joint: JointDistribution,
    *,
    algorithm: Literal["ihlrf", "hlrf"] = "ihlrf",
    u0: np.ndarray | None = None,
    tol: float = 1e-6,
    max_iter: int = 100,
    gradient: GradientMode = "auto",
    fd_step: float = 1e-4,
) -> ReliabilityResult:
    """First-order reliability analysis of ``g(x) <= 0``.

    Parameters
    ----------
    limit_state : callable or TorchLimitState
        ``g(x)`` for x of shape (n, d) in ``joint.names`` order, returning shape (n,).
    joint : JointDistribution
    algorithm : {"ihlrf", "hlrf"}
        Improved HL-RF with line search (default, globally convergent) or plain HL-RF.
    u0 : ndarray of shape (d,), optional
        Starting point in u (default: the origin, i.e. the medians).
    tol : float, default 1e-6
        Tolerance of both convergence criteria, in standard deviations (distance to the
        limit state, distance from parallelism of u and the normal).
    max_iter : int, default 100
    gradient : {"auto", "autograd", "fd"}
        See :class:`~reliability.evaluation.LimitStateEvaluator`.
    fd_step : float, default 1e-4
        Finite-difference step in u.

    Returns
    -------
    ReliabilityResult
        ``method`` "form-ihlrf"/"form-hlrf", ``cov`` None; ``extra``: ``alpha`` (u-space
        unit normal), ``g_design``, ``grad_norm_u``, ``beta_history``, ``gradient``
        ("autograd"/"fd"), ``n_batches``, ``line_search_trials`` (step lengths tried, each
        one g evaluation), ``line_search_failures`` (Armijo rule never met).

    Raises
    ------
    InputError
        Bad options, non-finite g, or a vanishing gradient at the start.

    Warns
    -----
    ConvergenceWarning
        ``max_iter`` reached, or the gradient vanished (a flat region of g, e.g. a
        constant value returned for failure), before convergence (``converged=False``).
    """
    t0 = time.perf_counter()
    ev = LimitStateEvaluator(limit_state, joint, gradient=gradient, fd_step=fd_step)
    u = _check_options(joint, algorithm, u0, tol, max_iter)
    it = _iterate(ev, u, algorithm, tol, max_iter)
    if not it["converged"][0]:
        warnings.warn(
            ConvergenceWarning(
                f"FORM ({algorithm}) did not converge in {it['n_iter'][0]} iterations "
                f"({_why(it, 0, tol)}); result has converged=False"
            ),
            stacklevel=2,
        )
    return _result(ev, joint, it, 0, algorithm, time.perf_counter() - t0)


def form_batch(
    limit_state: Callable,
    joint: JointDistribution,
    n_problems: int,
    *,
    algorithm: Literal["ihlrf", "hlrf"] = "ihlrf",
    u0: np.ndarray | None = None,
    tol: float = 1e-6,
    max_iter: int = 100,
    gradient: GradientMode = "auto",
    fd_step: float = 1e-4,
) -> list[ReliabilityResult]:
    """FORM on ``n_problems`` limit states over the same variables, iterated in lock step.

    Each problem runs exactly the iteration of :func:`form` (its own step lengths, its
    own convergence test, its own calls counted); what is shared is the evaluation:
    every iteration evaluates the points of all still-running problems in one call, so a
    torch limit state pays its per-call overhead once per iteration, not once per problem
    (the yearly blocks of :func:`reliability.life_curve`).

    Parameters
    ----------
    limit_state : callable or TorchLimitState
        ``g(x, problems)`` for x of shape (n, d) and ``problems`` an int array (n,) giving
        the problem of each row, returning shape (n,). Rows must not depend on each other.
    joint : JointDistribution
    n_problems : int
    u0 : ndarray of shape (n_problems, d), optional
        Start points in u (default: the origin for all).
    algorithm, tol, max_iter, gradient, fd_step
        As for :func:`form`.

    Returns
    -------
    list of ReliabilityResult
        One per problem, as :func:`form` returns it (``wall_time_s``: the whole batch).

    Warns
    -----
    ConvergenceWarning
        Once, naming the problems that did not converge (``converged=False``).
    """
    t0 = time.perf_counter()
    if int(n_problems) != n_problems or n_problems < 1:
        raise InputError(f"n_problems must be an integer >= 1, got {n_problems=}")
    n_problems = int(n_problems)
    ev = LimitStateEvaluator(
        limit_state, joint, gradient=gradient, fd_step=fd_step, n_problems=n_problems
    )
    u = _check_options(joint, algorithm, u0, tol, max_iter, n_problems)
    it = _iterate(ev, u, algorithm, tol, max_iter)
    bad = np.nonzero(~it["converged"])[0]
    if bad.size:
        warnings.warn(
            ConvergenceWarning(
                f"FORM ({algorithm}) did not converge for {bad.size} of {n_problems} problems "
                f"(first: problem {bad[0]}, {it['n_iter'][bad[0]]} iterations, "
                f"{_why(it, bad[0], tol)}); those results have converged=False"
            ),
            stacklevel=2,
        )
    wall = time.perf_counter() - t0
    return [_result(ev, joint, it, i, algorithm, wall) for i in range(n_problems)]
