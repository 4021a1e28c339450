"""Saltelli/Jansen Sobol' indices against the analytic indices of the Ishigami function."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from experiments.report.sobol import ISHIGAMI_INDICES, ishigami, sobol_indices
from physics.errors import InputError


def _ppf(u):
    return -np.pi + 2 * np.pi * u


def test_ishigami_analytic_values():
    # Literature values (Sobol' & Levitan 1999; Saltelli et al. 2008, a = 7, b = 0.1).
    assert_allclose(ISHIGAMI_INDICES["first"], [0.3139, 0.4424, 0.0], atol=1e-4)
    assert_allclose(ISHIGAMI_INDICES["total"], [0.5576, 0.4424, 0.2437], atol=1e-4)


def test_ishigami_indices_within_bootstrap_error():
    res = sobol_indices(ishigami, _ppf, ["x1", "x2", "x3"], 2**13, seed=3)
    assert res.n_runs == 2**13 * 5
    # Each estimate within 4 bootstrap standard errors (and 0.03 absolute) of the truth:
    # the error of the estimator at N = 8192 is ~0.01, so a wrong formula (e.g. the
    # first-order index from Sobol's 1993 estimator without centring, or S_Ti = 1 - S_~i
    # with a swapped matrix) misses by far more.
    for est, se, truth in (
        (res.first, res.first_se, ISHIGAMI_INDICES["first"]),
        (res.total, res.total_se, ISHIGAMI_INDICES["total"]),
    ):
        err = np.abs(est - truth)
        assert np.all(err < np.maximum(4 * se, 1e-3)), (est, se, truth)
        assert np.all(err < 0.03)
    assert np.all(res.first_se < 0.03) and np.all(res.first_se > 0)


def test_additive_model_exact_split():
    # Y = 2 X1 + X2 with X ~ U(0, 1): S1 = 4/5, S2 = 1/5, no interactions.
    res = sobol_indices(lambda x: 2 * x[:, 0] + x[:, 1], lambda u: u, ["a", "b"], 4096, seed=1)
    assert_allclose(res.first, [0.8, 0.2], atol=0.02)
    assert_allclose(res.total, [0.8, 0.2], atol=0.02)


def test_bad_inputs():
    with pytest.raises(InputError, match="zero variance"):
        sobol_indices(lambda x: np.ones(len(x)), lambda u: u, ["a"], 64)
    with pytest.raises(InputError, match="non-finite"):
        sobol_indices(lambda x: np.where(x[:, 0] > 0.5, np.inf, x[:, 0]), lambda u: u, ["a"], 64)
    with pytest.raises(InputError, match=">= 16"):
        sobol_indices(ishigami, _ppf, ["x1", "x2", "x3"], 8)


def test_groups_sum_of_members_without_interaction():
    # Y = X1 + X2 + 2 X3, U(0, 1): the group {X1, X2} has index 2/6, X3 4/6.
    res = sobol_indices(
        lambda x: x[:, 0] + x[:, 1] + 2 * x[:, 2],
        lambda u: u,
        ["g12", "x3"],
        4096,
        seed=2,
        groups=[[0, 1], [2]],
    )
    assert res.n_runs == 4096 * 4
    assert_allclose(res.first, [1 / 3, 2 / 3], atol=0.02)
    assert_allclose(res.total, [1 / 3, 2 / 3], atol=0.02)
    with pytest.raises(InputError, match="partition"):
        sobol_indices(ishigami, _ppf, ["a", "b"], 64, groups=[[0], [0, 2]])
