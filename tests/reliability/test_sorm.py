"""SORM: curvatures and the three asymptotic formulas against exact probabilities."""

import math

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose
from scipy import stats

import reliability as rel
from physics.errors import InputError
from reliability.sorm import rotation_to_alpha, sorm_probabilities

from .problems import MinerLognormal, parabola, parabola_pf, std_normal_2d

BETA, KAPPA = 2.5, 0.4


def _formulas_by_hand(beta, k):
    """Breitung, Hohenbichler-Rackwitz and Tvedt for one curvature, written out."""
    p1, phi = stats.norm.cdf(-beta), stats.norm.pdf(beta)
    breitung = p1 / math.sqrt(1 + beta * k)
    hr = p1 / math.sqrt(1 + k * phi / p1)
    q = beta * p1 - phi
    a2 = q * (1 / math.sqrt(1 + beta * k) - 1 / math.sqrt(1 + (beta + 1) * k))
    a3 = (beta + 1) * q * (1 / math.sqrt(1 + beta * k) - (1 / np.sqrt(1 + (beta + 1j) * k)).real)
    return breitung, hr, breitung + a2 + a3


@pytest.mark.parametrize("gradient", ["fd", "autograd"])
def test_parabola_against_exact(gradient):
    g = parabola
    if gradient == "autograd":
        g = rel.TorchLimitState(
            lambda x: 2.5 - (x[:, 0] + x[:, 1]) / math.sqrt(2) + 0.1 * (x[:, 0] - x[:, 1]) ** 2
        )
    res = rel.sorm(g, std_normal_2d())
    # g is quadratic: second differences are exact up to rounding (eps/h^2 ~ 1e-10)
    assert_allclose(res.extra["curvatures"], [KAPPA], atol=1e-6)
    assert res.extra["beta_form"] == pytest.approx(BETA, abs=1e-6)
    b, hr, tv = _formulas_by_hand(BETA, KAPPA)
    assert_allclose(
        [res.extra["pf_breitung"], res.extra["pf_hohenbichler"], res.extra["pf_tvedt"]],
        [b, hr, tv],
        rtol=1e-5,
    )  # curvature error 1e-6 -> pf error < 1e-5
    exact = parabola_pf()
    # the formulas' own (asymptotic) errors at beta = 2.5, kappa = 0.4, measured:
    # Breitung +4.4 %, Hohenbichler-Rackwitz +1.2 %, Tvedt -0.29 %; bounds just above them
    assert abs(res.extra["pf_breitung"] / exact - 1) < 0.05
    assert abs(res.extra["pf_hohenbichler"] / exact - 1) < 0.015
    assert abs(res.extra["pf_tvedt"] / exact - 1) < 0.004
    assert res.method == "sorm-tvedt" and res.pf == res.extra["pf_tvedt"]
    assert res.beta == pytest.approx(-stats.norm.ppf(res.pf), rel=1e-12)
    assert res.pf < res.extra["pf_form"]  # convex failure domain: FORM is conservative


def test_curvatures_of_a_rotated_paraboloid():
    # g = beta - v_d + 1/2 sum k_i v_i^2 in coordinates v = Q u, Q a random rotation
    kappa = np.array([-0.15, 0.2, 0.5])
    beta = 3.0
    q, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((4, 4)))

    def g(x):
        v = x @ q.T
        return beta - v[:, -1] + 0.5 * (v[:, :-1] ** 2) @ kappa

    joint = rel.JointDistribution({f"x{i}": rel.normal(0.0, 1.0) for i in range(4)})
    res = rel.sorm(g, joint)
    assert_allclose(np.sort(res.extra["curvatures"]), kappa, atol=1e-5)
    assert_allclose(
        res.extra["pf_breitung"],
        stats.norm.cdf(-beta) * np.prod(1 + beta * kappa) ** -0.5,
        rtol=1e-5,
    )


def test_rotation_is_orthogonal_with_alpha_last():
    alpha = np.array([0.3, -0.8, 0.1, 0.5])
    alpha /= np.linalg.norm(alpha)
    r = rotation_to_alpha(alpha)
    assert_allclose(r @ r.T, np.eye(4), atol=1e-14)
    assert_allclose(r[-1], alpha, atol=1e-14)


def test_linear_limit_state_gives_form():
    case = MinerLognormal(1e7)  # linear in u after a log, but g itself is curved in u
    form = rel.form(case, case.joint)
    res = rel.sorm(case, case.joint, form_result=form)
    # curvatures of the surface g = 0 are zero (the surface is a hyperplane in u); the
    # Hessian of this g is not, so this checks the division by |grad g| and the rotation
    assert_allclose(res.extra["curvatures"], 0.0, atol=1e-4)
    assert res.pf == pytest.approx(case.pf, rel=1e-3)
    assert res.n_calls == 1 + 2 * 3 + 2 * 3**2  # point, gradient, Hessian; FORM not rerun


def test_fallback_when_a_formula_is_undefined():
    # kappa = -0.38 at beta 2.5: 1 + beta k > 0 but 1 + (beta+1) k < 0 and 1 + psi k < 0
    probs = sorm_probabilities(2.5, np.array([-0.38]))
    assert probs["tvedt"] is None and probs["hohenbichler"] is None
    assert probs["breitung"] == pytest.approx(stats.norm.cdf(-2.5) / math.sqrt(1 - 2.5 * 0.38))

    def g(x):
        return 2.5 - x[:, 1] - 0.19 * x[:, 0] ** 2

    res = rel.sorm(g, std_normal_2d())
    assert res.method == "sorm-breitung" and res.extra["pf_tvedt"] is None
    with pytest.raises(InputError, match="no SORM formula"):
        rel.sorm(lambda x: 2.5 - x[:, 1] - 0.3 * x[:, 0] ** 2, std_normal_2d())


def test_bad_rule():
    with pytest.raises(InputError, match="rule must be"):
        rel.sorm(parabola, std_normal_2d(), rule="laplace")


def test_autograd_hessian_is_cheaper():
    tg = rel.TorchLimitState(
        lambda x: 2.5 - (x[:, 0] + x[:, 1]) / math.sqrt(2) + 0.1 * (x[:, 0] - x[:, 1]) ** 2
    )
    assert isinstance(tg(np.zeros((1, 2))), np.ndarray)
    res_fd = rel.sorm(parabola, std_normal_2d())
    res_ad = rel.sorm(tg, std_normal_2d())
    assert res_ad.n_calls < res_fd.n_calls
    assert res_ad.pf == pytest.approx(res_fd.pf, rel=1e-6)
    assert torch.is_tensor(tg.fn(torch.zeros(1, 2)))


def test_a_formula_outside_zero_one_is_undefined_not_a_nan_beta():
    # g = 3 - x2 - x1^2/6: kappa = -1/3 = -1/beta, where Breitung's (1 + beta k)^-1/2 blows
    # up (finite differences put 1 + beta k at ~1e-10 and P_f at ~650); HR and Tvedt are
    # undefined there. A P_f outside [0, 1] is no probability: same error as no formula.
    probs = sorm_probabilities(3.0, np.array([-1.0 / 3.0 + 1e-11]))
    assert probs["breitung"] is None and probs["tvedt"] is None
    with pytest.raises(InputError, match="no SORM formula"):
        rel.sorm(lambda x: 3.0 - x[:, 1] - x[:, 0] ** 2 / 6.0, std_normal_2d())
    # a milder concave surface keeps a finite beta and a probability
    res = rel.sorm(lambda x: 3.0 - x[:, 1] - x[:, 0] ** 2 / 8.0, std_normal_2d())
    assert 0.0 < res.pf < 1.0 and math.isfinite(res.beta)


def test_a_result_without_a_design_point_is_bad_input():
    # e.g. a Monte Carlo result that saw no failure (design_point_u None)
    j = std_normal_2d()
    with pytest.warns(Warning):
        mc = rel.monte_carlo(lambda x: np.ones(len(x)), j, rng=1, max_samples=100, batch=50)
    with pytest.raises(InputError, match="design point"):
        rel.sorm(parabola, j, form_result=mc)
