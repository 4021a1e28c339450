"""Model-driven augmentation of a design: convex optimal allocation (cvxpy) and local points.

Given candidate points, the next ``k`` runs are chosen for a local response
model ``y = f(x)^T theta`` (by default a full quadratic in the continuous
inputs, coordinates scaled to [-1, 1], plus one indicator per extra level of
each categorical input). With the information matrix
``M(w) = M_0 + sum_i w_i f_i f_i^T`` of the runs already made (``M_0``) and
candidate weights ``0 <= w_i <= 1, sum w_i = k``, the D-optimal allocation
maximises ``log det M(w)`` and the A-optimal one minimises ``tr M(w)^-1``; both
are convex problems (Boyd & Vandenberghe, *Convex Optimization*, 7.5). The k
candidates with the largest weights are returned (the usual rounding of the
relaxed design). Points near a location (e.g. the reliability stage's design
point) are drawn uniformly in a box around it in the unit cube.
"""

from __future__ import annotations

from itertools import combinations_with_replacement
from typing import Literal

import numpy as np

from physics.errors import ConvergenceWarning, InputError

__all__ = [
    "quadratic_features",
    "design_criterion",
    "optimal_allocation",
    "augment_design",
    "points_near",
]


def quadratic_features(u: np.ndarray, space=None, df=None) -> np.ndarray:
    """Full quadratic features of unit-cube points (n, d) -> (n, 1 + d + d(d+1)/2).

    With ``space`` (a DesignSpace) and ``df``, categorical inputs enter as level
    indicators instead of polynomial terms.
    """
    u = np.atleast_2d(np.asarray(u, float))
    cont = list(range(u.shape[1]))
    cats = []
    if space is not None:
        cont = [j for j, v in enumerate(space.variables) if not v.categorical]
        cats = [j for j, v in enumerate(space.variables) if v.categorical]
    z = 2.0 * u[:, cont] - 1.0
    cols = [np.ones(len(u))] + [z[:, j] for j in range(z.shape[1])]
    cols += [z[:, a] * z[:, b] for a, b in combinations_with_replacement(range(z.shape[1]), 2)]
    for j in cats:
        v = space.variables[j]
        vals = df[v.name].to_numpy() if df is not None else v.from_unit(u[:, j])
        cols += [(vals == lev).astype(float) for lev in v.levels[1:]]
    return np.column_stack(cols)


def design_criterion(
    features: np.ndarray, criterion: Literal["D", "A"] = "D", prior: np.ndarray | None = None
) -> float:
    """log det M (D, larger is better) or tr M^-1 (A, smaller is better) of a set of runs."""
    m = features.T @ features
    if prior is not None:
        m = m + prior
    if criterion == "D":
        sign, ld = np.linalg.slogdet(m)
        return float(ld) if sign > 0 else -np.inf
    if criterion == "A":
        try:
            return float(np.trace(np.linalg.inv(m)))
        except np.linalg.LinAlgError:
            return np.inf
    raise InputError(f"criterion must be 'D' or 'A', got {criterion!r}")


def optimal_allocation(
    candidates: np.ndarray,
    k: int,
    *,
    criterion: Literal["D", "A"] = "D",
    existing: np.ndarray | None = None,
    ridge: float = 1e-6,
) -> np.ndarray:
    """Indices of the ``k`` candidates (rows of a feature matrix) to run next.

    Parameters
    ----------
    candidates : array (n, p) features of the candidate points.
    k : number of runs to choose (1 <= k <= n).
    criterion : ``"D"`` or ``"A"``.
    existing : array (m, p) features of runs already made (may be empty).
    ridge : added to the information matrix's diagonal to keep it definite.
    """
    import cvxpy as cp

    f = np.asarray(candidates, float)
    n, p = f.shape
    if not 1 <= int(k) <= n:
        raise InputError(f"k must be in [1, {n}], got {k}")
    m0 = ridge * np.eye(p)
    if existing is not None and len(existing):
        e = np.asarray(existing, float)
        if e.shape[1] != p:
            raise InputError(f"existing runs have {e.shape[1]} features, candidates {p}")
        m0 = m0 + e.T @ e
    w = cp.Variable(n)
    info = m0 + f.T @ cp.diag(w) @ f
    info = (info + info.T) / 2
    cons = [w >= 0, w <= 1, cp.sum(w) == k]
    if criterion == "D":
        prob = cp.Problem(cp.Maximize(cp.log_det(info)), cons)
    elif criterion == "A":
        prob = cp.Problem(
            cp.Minimize(sum(cp.matrix_frac(np.eye(p)[:, j], info) for j in range(p))), cons
        )
    else:
        raise InputError(f"criterion must be 'D' or 'A', got {criterion!r}")
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        prob.solve(solver=cp.SCS)
    if prob.status not in ("optimal", "optimal_inaccurate") or w.value is None:
        import warnings

        warnings.warn(
            f"optimal allocation: solver status {prob.status}; falling back to the "
            f"first k candidates",
            ConvergenceWarning,
            stacklevel=2,
        )
        return np.arange(int(k))
    return np.sort(np.argsort(-w.value, kind="stable")[: int(k)])


def points_near(
    space, center: dict, n: int, *, radius: float = 0.1, rng: np.random.Generator | None = None
):
    """``n`` points uniformly in a box of half-width ``radius`` (unit-cube units) around
    ``center`` (physical values), clipped to the bounds; categorical inputs stay fixed."""
    import pandas as pd

    if not 0 < radius <= 0.5:
        raise InputError(f"radius must be in (0, 0.5], got {radius}")
    rng = rng or np.random.default_rng()
    c = space.to_unit(pd.DataFrame([center]))[0]
    u = np.clip(c + rng.uniform(-radius, radius, (int(n), c.size)), 0.0, 1.0)
    for j, v in enumerate(space.variables):
        if v.categorical:
            u[:, j] = c[j]
    return space.from_unit(u)


def augment_design(
    space,
    known,
    k: int,
    *,
    replicates: int,
    seed: int,
    first_point_id: int,
    criterion: Literal["D", "A"] = "D",
    pool_size: int | None = None,
):
    """``k`` new design points chosen optimally from a Sobol pool, given the ``known`` points.

    Returns a design DataFrame (``point_id`` from ``first_point_id``, ``replicates`` rows a
    point, replicate seeds as in :meth:`DesignSpace.design`).
    """
    import pandas as pd

    from .design import replicate_seed

    pool_u = space.unit_sample(pool_size or max(16 * k, 256), method="sobol", seed=seed + 1)
    pool = space.from_unit(pool_u)
    f_pool = quadratic_features(pool_u, space, pool)
    f_known = quadratic_features(space.to_unit(known), space, known)
    idx = optimal_allocation(f_pool, k, criterion=criterion, existing=f_known)
    rows = []
    for r in range(int(replicates)):
        d = space.from_unit(pool_u[idx])
        d.insert(0, "point_id", first_point_id + np.arange(len(idx)))
        d.insert(1, "replicate", r)
        rows.append(d)
    out = pd.concat(rows, ignore_index=True)
    out["seed"] = [
        replicate_seed(space.point_values(row), int(row.replicate), seed)
        for row in out.itertuples(index=False)
    ]
    return out
