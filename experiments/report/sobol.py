"""Variance-based (Sobol') sensitivity indices by the Saltelli sampling scheme.

For a model Y = f(X_1, ..., X_d) with independent inputs, two independent
sample matrices A and B (N x d) and the d matrices AB_i (A with column i from
B) give, with N (d + 2) model runs,

- first-order index  S_i  = mean(f(B) (f(AB_i) - f(A))) / V      (Saltelli et al. 2010, Table 2 (b))
- total-effect index S_Ti = mean((f(A) - f(AB_i))^2) / (2 V)      (Jansen 1999)

with V the variance of f over A and B together. Standard errors come from a
bootstrap over the N rows. The estimator is checked in the tests against the
analytic indices of the Ishigami function.

References
----------
Saltelli, A. et al. (2010). Variance based sensitivity analysis of model output.
Design and estimator for the total sensitivity index. Comput. Phys. Commun. 181, 259-270.
Jansen, M. J. W. (1999). Analysis of variance designs for model output.
Comput. Phys. Commun. 117, 35-43.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from physics.errors import InputError

__all__ = ["SobolResult", "sobol_indices", "ishigami", "ISHIGAMI_INDICES"]


@dataclass(frozen=True)
class SobolResult:
    """First-order and total-effect indices, with bootstrap standard errors.

    Attributes
    ----------
    names : input names, length d.
    first, total : arrays (d,) of S_i and S_Ti.
    first_se, total_se : arrays (d,) of their bootstrap standard errors.
    variance : variance of the output over the sample.
    n_runs : model evaluations, N (d + 2).
    """

    names: tuple[str, ...]
    first: np.ndarray
    total: np.ndarray
    first_se: np.ndarray
    total_se: np.ndarray
    variance: float
    n_runs: int

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame(
            {
                "input": list(self.names),
                "first_order": self.first,
                "first_order_se": self.first_se,
                "total_effect": self.total,
                "total_effect_se": self.total_se,
            }
        )


def _estimates(fa, fb, fab):
    var = np.var(np.concatenate([fa, fb]), ddof=1)
    first = np.mean(fb[:, None] * (fab - fa[:, None]), axis=0) / var
    total = 0.5 * np.mean((fa[:, None] - fab) ** 2, axis=0) / var
    return first, total, var


def sobol_indices(
    model: Callable[[np.ndarray], np.ndarray],
    ppf: Callable[[np.ndarray], np.ndarray],
    names: list[str] | tuple[str, ...],
    n: int,
    *,
    seed: int = 0,
    n_bootstrap: int = 200,
    groups: list[list[int]] | None = None,
) -> SobolResult:
    """Sobol' indices of ``model`` for independent inputs.

    Parameters
    ----------
    model : maps an array (m, d) of inputs to an array (m,) of outputs.
    ppf : maps unit-cube points (m, d) to inputs (m, d) (the inverse CDFs, column-wise).
    names : the names of the factors (one per input, or one per group).
    n : base sample size N (the model runs N (k + 2) times for k factors).
    seed : seed of the scrambled Sobol' sequence (2d columns: A and B) and the bootstrap.
    n_bootstrap : bootstrap resamples of the rows for the standard errors.
    groups : column indices of the inputs of each factor, e.g. ``[[0], [1, 2]]``: a group
        is resampled together (its index is the group's; inputs correlated within a group,
        e.g. through ``ppf``, independent between groups). Default: one input per factor.

    Raises
    ------
    InputError
        If ``n`` < 16, the model returns the wrong shape or non-finite values, or the
        output has zero variance.
    """
    if groups is None:
        groups = [[i] for i in range(len(names))]
    if len(groups) != len(names):
        raise InputError(f"{len(names)} factor names for {len(groups)} groups")
    d = sum(len(g) for g in groups)
    if sorted(i for g in groups for i in g) != list(range(d)):
        raise InputError(f"groups must partition the input columns 0..{d - 1}, got {groups}")
    if int(n) < 16:
        raise InputError(f"Sobol base sample size must be >= 16, got {n}")
    if d < 1:
        raise InputError("Sobol indices need at least one input")
    u = qmc.Sobol(2 * d, scramble=True, seed=seed).random(int(n))
    a, b = ppf(u[:, :d]), ppf(u[:, d:])
    k = len(groups)
    ab = np.repeat(a[None], k, axis=0)
    for i, cols in enumerate(groups):
        ab[i][:, cols] = b[:, cols]
    x = np.concatenate([a, b, ab.reshape(-1, d)])
    y = np.asarray(model(x), float)
    if y.shape != (x.shape[0],):
        raise InputError(f"model returned shape {y.shape}, expected ({x.shape[0]},)")
    if not np.all(np.isfinite(y)):
        raise InputError(f"model returned {int(np.sum(~np.isfinite(y)))} non-finite values")
    nn = int(n)
    fa, fb, fab = y[:nn], y[nn : 2 * nn], y[2 * nn :].reshape(k, nn).T
    if not np.var(np.concatenate([fa, fb])) > 0:
        raise InputError("the model output has zero variance: no sensitivity to estimate")
    first, total, var = _estimates(fa, fb, fab)
    rng = np.random.default_rng(seed)
    boot_f, boot_t = np.empty((n_bootstrap, k)), np.empty((n_bootstrap, k))
    for j in range(n_bootstrap):
        idx = rng.integers(0, nn, nn)
        boot_f[j], boot_t[j], _ = _estimates(fa[idx], fb[idx], fab[idx])
    return SobolResult(
        tuple(names),
        first,
        total,
        boot_f.std(axis=0, ddof=1),
        boot_t.std(axis=0, ddof=1),
        float(var),
        int(y.size),
    )


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi)."""
    x = np.asarray(x, float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def _ishigami_indices(a: float = 7.0, b: float = 0.1) -> dict[str, np.ndarray]:
    """Analytic indices of :func:`ishigami` (Ishigami & Homma 1990; Sobol' & Levitan 1999)."""
    pi = np.pi
    v1 = 0.5 * (1 + b * pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return {
        "first": np.array([v1, v2, 0.0]) / v,
        "total": np.array([v1 + v13, v2, v13]) / v,
    }


#: Analytic first-order and total indices of the Ishigami function (a = 7, b = 0.1).
ISHIGAMI_INDICES = _ishigami_indices()
