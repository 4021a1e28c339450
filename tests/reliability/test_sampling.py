"""Importance sampling and Monte Carlo against exact probabilities; their stopping rules."""

import json
import warnings

import numpy as np
import pytest
from scipy import stats

import reliability as rel
from physics.errors import ConvergenceWarning, InputError

from .problems import MinerLognormal, four_branch, four_branch_pf, std_normal_2d


@pytest.mark.parametrize("n_cycles", [3e6, 1e7, 3e7])  # P_f 5.9e-7, 2.2e-3, 0.15
def test_importance_sampling_miner(n_cycles):
    case = MinerLognormal(n_cycles)
    res = rel.importance_sampling(case, case.joint, rng=11)
    assert res.converged and res.cov <= 0.05 and res.method == "importance_sampling"
    # within 3 standard errors of the closed-form P_f (a 0.3 % chance of a false alarm)
    assert abs(res.pf - case.pf) <= 3.0 * res.extra["std_error"]
    assert res.extra["beta_form"] == pytest.approx(case.beta, abs=1e-6)
    assert res.n_calls == res.extra["n_samples"] + rel.form(case, case.joint).n_calls


@pytest.mark.parametrize("n_cycles", [1e7, 3e7])
def test_monte_carlo_miner(n_cycles):
    case = MinerLognormal(n_cycles)
    res = rel.monte_carlo(case, case.joint, rng=5, batch=50_000)
    assert res.converged and res.cov <= 0.05
    assert abs(res.pf - case.pf) <= 3.0 * res.extra["std_error"]
    assert res.n_calls == res.extra["n_samples"]
    # c.o.v. of a binomial proportion
    k, n = res.extra["n_failures"], res.extra["n_samples"]
    assert res.cov == pytest.approx(np.sqrt((1 - k / n) / k), rel=1e-12)
    # the most probable failed sample lies near the FORM design point (beta 2.85 / 1.02)
    assert np.linalg.norm(res.design_point_u - case.design_point_u) < 0.5


def test_four_branch_series_system():
    """Several design points: MC is right; FORM and IS centred at one point are not."""
    joint, exact = std_normal_2d(), four_branch_pf()  # exact 4.457e-3 by 1-D quadrature
    mc = rel.monte_carlo(four_branch, joint, rng=2, batch=20_000)
    assert mc.converged and abs(mc.pf - exact) <= 3.0 * mc.extra["std_error"]
    form = rel.form(four_branch, joint, u0=[0.1, 0.0])  # origin: a kink, zero gradient
    assert form.converged and form.beta == pytest.approx(3.0, abs=1e-6)
    assert form.pf / exact < 0.35  # Phi(-3) = 1.35e-3: one branch of four
    # IS at that one point never sees the opposite branch (v < -3) and only rarely the two
    # side branches, with huge weights: no seed gives a converged estimate within 3 SE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        runs = [
            rel.importance_sampling(
                four_branch, joint, form_result=form, rng=s, max_samples=200_000, batch=20_000
            )
            for s in range(8)
        ]
    assert not any(r.converged and abs(r.pf - exact) <= 3 * r.extra["std_error"] for r in runs)
    # and its c.o.v. can look converged while the estimate is far off (seed 7, default
    # batches: stops at 0.2 x exact with c.o.v. < 0.05) -- use Monte Carlo for systems
    bad = rel.importance_sampling(four_branch, joint, form_result=form, rng=7)
    assert bad.converged and bad.pf < 0.5 * exact


def test_reproducible_from_seed():
    case = MinerLognormal(1e7)
    a = rel.importance_sampling(case, case.joint, rng=3)
    b = rel.importance_sampling(case, case.joint, rng=np.random.default_rng(3))
    assert a.pf == b.pf and a.n_calls == b.n_calls


def test_unconverged_is_reported():
    case = MinerLognormal(3e6)  # P_f 5.9e-7: 1e4 crude samples see nothing
    with pytest.warns(ConvergenceWarning, match="no failure"):
        res = rel.monte_carlo(case, case.joint, rng=1, max_samples=10_000, batch=5_000)
    assert not res.converged and res.pf == 0.0 and res.cov is None
    assert res.beta == np.inf and res.design_point_u is None and res.n_iter == 2
    assert json.loads(json.dumps(res.to_dict(), allow_nan=False))["beta"] is None
    with pytest.warns(ConvergenceWarning, match="converged=False"):
        res = rel.importance_sampling(case, case.joint, rng=1, max_samples=200, batch=100)
    assert not res.converged and res.n_iter == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"target_cov": 0.0}, "target_cov must be > 0"),
        ({"target_cov": -0.1}, "target_cov must be > 0"),
        ({"max_samples": 0}, "max_samples"),
        ({"batch": 1}, "batch"),
    ],
)
@pytest.mark.parametrize("method", [rel.monte_carlo, rel.importance_sampling])
def test_bad_input(method, kwargs, match):
    case = MinerLognormal(1e7)
    with pytest.raises(InputError, match=match):
        method(case, case.joint, **kwargs)


@pytest.mark.parametrize("method", [rel.monte_carlo, rel.importance_sampling])
def test_non_finite_values_raise_inside_sampling(method):
    case = MinerLognormal(1e7)
    form = rel.form(case, case.joint)

    def g(x):
        out = case(x)
        out[x[:, 0] > 1.5] = np.nan  # a hole in the model, e.g. a NaN from a surrogate
        return out

    kw = {"form_result": form} if method is rel.importance_sampling else {}
    with pytest.raises(InputError, match="non-finite value"):
        method(g, case.joint, rng=0, **kw)


def test_importance_sampling_needs_a_design_point():
    # a Monte Carlo result that saw no failure has no design point to centre on
    case = MinerLognormal(1e7)
    with pytest.warns(ConvergenceWarning):
        mc = rel.monte_carlo(lambda x: np.ones(len(x)), case.joint, rng=1, max_samples=100, batch=50)
    with pytest.raises(InputError, match="design point"):
        rel.importance_sampling(case, case.joint, form_result=mc)


@pytest.mark.parametrize("beta", [-3.0, -1.0])
def test_importance_sampling_with_the_origin_failed_samples_the_safe_set(beta):
    # g = beta - u1 (origin failed, beta < 0): P_f = Phi(-beta) near 1. Sampling failures
    # around u* weights them by exp(-|u*|^2/2)-ish, so the failure mass near the origin is
    # missed (was pf 0.966 "converged" for beta -3, exact 0.99865); the safe set's small
    # probability Phi(beta) is what IS at u* estimates well.
    j = rel.JointDistribution({"x1": rel.normal(0.0, 1.0), "x2": rel.normal(0.0, 1.0)})

    def g(x):
        return beta - x[:, 0] + 0.0 * x[:, 1]

    form = rel.form(g, j)
    res = rel.importance_sampling(g, j, form_result=form, rng=4, target_cov=0.02)
    q_exact = stats.norm.cdf(beta)  # the safe set
    se = res.extra["std_error"]
    assert res.converged and res.extra["complement"]
    assert abs(res.pf - (1.0 - q_exact)) <= 3.0 * se
    assert se <= 0.021 * q_exact  # the c.o.v. target applies to the small probability
    assert res.beta == pytest.approx(beta, abs=0.05)
    assert res.cov == pytest.approx(se / res.pf)
