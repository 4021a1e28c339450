"""FORM against the all-lognormal Miner closed form; algorithms, gradients, bad input."""

import json
import math
import re
import warnings

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose
from scipy import optimize

import reliability as rel
from physics.errors import ConvergenceWarning, InputError

from .problems import MinerLognormal

N_CYCLES = [1e6, 3e6, 1e7, 3e7, 1e8]  # beta from about 6.7 down to -1 (origin in failure)


@pytest.mark.parametrize("n_cycles", N_CYCLES)
@pytest.mark.parametrize("algorithm", ["ihlrf", "hlrf"])
@pytest.mark.parametrize("gradient", ["fd", "autograd"])
def test_miner_closed_form(n_cycles, algorithm, gradient):
    case = MinerLognormal(n_cycles)
    g = case.torch() if gradient == "autograd" else case
    res = rel.form(g, case.joint, algorithm=algorithm)
    assert res.converged and res.method == f"form-{algorithm}"
    assert res.extra["gradient"] == gradient
    # the limit state is linear in u after a log, so FORM is exact: 1e-6 is the issue's
    # requirement; measured errors are ~1e-13 (the iteration overshoots tol=1e-6)
    assert abs(res.beta - case.beta) < 1e-6
    assert_allclose(res.design_point_u, case.design_point_u, atol=1e-6)
    assert_allclose(res.pf, case.pf, rtol=1e-5)
    # alpha_i^2 = zeta_i^2 / sum zeta^2 exactly for this limit state
    z2 = case.zetas**2 / np.sum(case.zetas**2)
    assert_allclose(list(res.importance_factors.values()), z2, atol=1e-8)
    assert math.isclose(sum(res.importance_factors.values()), 1.0, rel_tol=1e-12)
    x_star = case.joint.to_x(case.design_point_u)
    assert_allclose(list(res.design_point_x.values()), x_star, rtol=1e-6)


def test_importance_factors_correlated_linear_normal():
    # g = b - a.x with x normal, correlated: alpha = L^T D a / |.|, and Der Kiureghian's
    # gamma_i is proportional to a_i sigma_i (sensitivity times standard deviation)
    a, sigma = np.array([1.0, 2.0, -0.5]), np.array([1.0, 0.5, 2.0])
    corr = np.array([[1.0, 0.5, 0.2], [0.5, 1.0, -0.3], [0.2, -0.3, 1.0]])
    joint = rel.JointDistribution(
        {f"x{i}": rel.normal(0.0, s) for i, s in enumerate(sigma)}, correlation=corr
    )
    res = rel.form(lambda x: 6.0 - x @ a, joint)
    gamma2 = (a * sigma) ** 2 / np.sum((a * sigma) ** 2)
    assert_allclose(list(res.importance_factors.values()), gamma2, atol=1e-10)
    cov = corr * np.outer(sigma, sigma)
    assert res.beta == pytest.approx(6.0 / np.sqrt(a @ cov @ a), abs=1e-9)


def test_every_call_is_counted():
    case = MinerLognormal(1e7)
    seen = []

    def g(x):
        seen.append(x.shape[0])
        return case(x)

    res = rel.form(g, case.joint)
    assert res.n_calls == sum(seen) and res.extra["n_batches"] == len(seen)
    d = case.joint.dim
    # 2d+1 points at the start, one per step length tried, 2d gradient points per iteration
    assert res.n_calls == (2 * d + 1) + res.extra["line_search_trials"] + res.n_iter * 2 * d

    tg = case.torch()
    calls = []
    wrapped = rel.TorchLimitState(lambda x: (calls.append(x.shape[0]), tg.fn(x))[1])
    res_t = rel.form(wrapped, case.joint)
    # autograd: one call per point, value and gradient together
    assert res_t.n_calls == sum(calls) == 1 + res_t.extra["line_search_trials"]


def _correlated_joint():
    return rel.JointDistribution(
        {"a": rel.lognormal(4e12, 0.45), "b": rel.gumbel(2.0, 0.4), "c": rel.weibull(2.0, 1.5)},
        correlation={("a", "b"): 0.4, ("b", "c"): -0.3},
    )


def _g_torch(x):
    return 3.0 - x[:, 1] * x[:, 2] ** 2 / (x[:, 0] / 4e12) + torch.sin(x[:, 1])


def test_autograd_gradient_matches_finite_differences():
    joint = _correlated_joint()
    u = np.array([0.4, 1.1, -0.7])
    ev_ad = rel.LimitStateEvaluator(rel.TorchLimitState(_g_torch), joint)
    ev_fd = rel.LimitStateEvaluator(rel.TorchLimitState(_g_torch), joint, gradient="fd")
    g_ad, grad_ad = ev_ad.value_and_grad(u)
    g_fd, grad_fd = ev_fd.value_and_grad(u)
    assert ev_ad.autograd and not ev_fd.autograd
    assert g_ad == pytest.approx(g_fd, rel=1e-14)
    # central differences with h = 1e-4 in u: truncation ~ h^2 g''' ~ 1e-8 relative
    assert_allclose(grad_fd, grad_ad, rtol=1e-7)
    assert ev_ad.n_calls == 1 and ev_fd.n_calls == 2 * joint.dim + 1


def test_autograd_keyword_wraps_plain_torch_callable():
    joint = _correlated_joint()
    r_kw = rel.form(_g_torch, joint, gradient="autograd")
    r_fd = rel.form(lambda x: _g_torch(torch.as_tensor(x)).numpy(), joint)
    assert r_kw.extra["gradient"] == "autograd" and r_fd.extra["gradient"] == "fd"
    assert r_kw.beta == pytest.approx(r_fd.beta, abs=1e-6)  # same problem, both to tol 1e-6


def test_ihlrf_converges_where_hlrf_does_not():
    # g = x1^3 + x2^3 - 18, x1 ~ N(10, 5), x2 ~ N(9.9, 5): HL-RF oscillates (a classic
    # failure case, e.g. Yang 2006, Comput. Methods Appl. Mech. Eng. 196, 1011), the
    # line search converges to the true design point (checked against SLSQP here)
    joint = rel.JointDistribution({"x1": rel.normal(10.0, 5.0), "x2": rel.normal(9.9, 5.0)})

    def g(x):
        return x[:, 0] ** 3 + x[:, 1] ** 3 - 18.0

    with pytest.warns(ConvergenceWarning, match="did not converge"):
        bad = rel.form(g, joint, algorithm="hlrf")
    assert not bad.converged and bad.n_iter == 100
    good = rel.form(g, joint)
    ref = optimize.minimize(
        lambda u: u @ u,
        x0=[-1.0, -1.0],
        method="SLSQP",
        tol=1e-14,
        constraints={"type": "eq", "fun": lambda u: g(joint.to_x(u[None]))},
    )
    assert good.converged
    assert good.beta == pytest.approx(math.sqrt(ref.fun), abs=1e-6)
    assert_allclose(good.design_point_u, ref.x, atol=1e-5)


def test_never_reports_false_convergence():
    case = MinerLognormal(1e7)
    with pytest.warns(ConvergenceWarning, match="converged=False"):
        res = rel.form(case, case.joint, max_iter=1)
    assert not res.converged and res.n_iter == 1


def test_flat_failure_region_stops_unconverged():
    # a constant value for "failed" (e.g. a consumed plate) has no gradient: FORM must
    # stop and say so rather than report the plateau point as a design point
    joint = rel.JointDistribution({"x1": rel.normal(0.0, 1.0), "x2": rel.normal(0.0, 1.0)})

    def g(x):
        return np.where(x[:, 0] > 2.0, -1.0, 3.0 - x[:, 0] - 0.1 * x[:, 1] ** 2)

    with pytest.warns(ConvergenceWarning, match="gradient vanished"):
        res = rel.form(g, joint, algorithm="hlrf")
    assert not res.converged and res.importance_factors is not None


def test_result_is_json_safe_and_frozen():
    case = MinerLognormal(1e7)
    res = rel.form(case, case.joint)
    text = json.dumps(res.to_dict(), allow_nan=False)
    assert json.loads(text)["design_point_x"]["A"] == pytest.approx(res.design_point_x["A"])
    with pytest.raises(AttributeError):
        res.beta = 0.0


def test_start_point_is_used():
    case = MinerLognormal(1e7)
    res = rel.form(case, case.joint, u0=case.design_point_u)
    assert res.n_iter <= 1 and abs(res.beta - case.beta) < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "g", "match"),
    [
        ({}, lambda x: np.full(x.shape[0], np.nan), "non-finite value"),
        ({}, lambda x: np.log(x[:, 0] - 1.0), "non-finite value"),
        ({}, lambda x: np.ones((x.shape[0], 2)), "must return shape"),
        ({}, lambda x: np.ones(x.shape[0]), "gradient is zero"),
        ({"algorithm": "newton"}, None, "algorithm must be"),
        ({"tol": 0.0}, None, "tol must be"),
        ({"max_iter": 0}, None, "max_iter"),
        ({"u0": [0.0, 0.0]}, None, "u0 must be 3"),
        ({"gradient": "exact"}, None, "gradient must be"),
        ({"fd_step": -1.0}, None, "fd_step"),
    ],
)
def test_bad_input(kwargs, g, match):
    case = MinerLognormal(1e7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(InputError, match=match):
            rel.form(g or case, case.joint, **kwargs)


def test_not_callable_and_not_joint():
    case = MinerLognormal(1e7)
    with pytest.raises(InputError, match="callable"):
        rel.form(3.0, case.joint)
    with pytest.raises(InputError, match="JointDistribution"):
        rel.form(case, {"a": rel.normal(0, 1)})


def test_unconverged_message_names_the_criterion_not_met():
    # design point on a kink: g = 3 - u1 + 0.5 |u2 - 0.1| has u* = (3, 0.1), where the
    # normal flips between (1, -+0.5) / |.|, so u never becomes parallel to a normal
    # (the Chaboche life blocks whose penetration sat on the stress table's end): the
    # warning must give |u - (alpha.u) alpha| too; it gave only |g|/|grad g|, which can be
    # below tol (1e-11 in the report) and read as a contradiction
    joint = rel.JointDistribution({"x1": rel.normal(0.0, 1.0), "x2": rel.normal(0.0, 1.0)})

    def g(x):  # autograd: one-sided gradients (central differences would straddle the kink)
        return 3.0 - x[:, 0] + 0.5 * torch.abs(x[:, 1] - 0.1)

    with pytest.warns(ConvergenceWarning, match=r"\|u - \(alpha.u\) alpha\|=(\S+), tol") as w:
        res = rel.form(g, joint, u0=[0.0, 0.3], max_iter=30, gradient="autograd")
    assert not res.converged
    perp = float(re.search(r"alpha\|=(\S+), tol", str(w[0].message)).group(1))
    a, u = res.extra["alpha"], res.design_point_u
    assert perp == pytest.approx(np.linalg.norm(u - (a @ u) * a), rel=1e-2) and perp > 1e-6
