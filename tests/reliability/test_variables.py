"""Distribution helpers: parameters against their defining moments, truncation, specs."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate, stats

import reliability as rel
from physics.errors import InputError


@pytest.mark.parametrize(
    ("dist", "mean", "std"),
    [
        (rel.lognormal(4.0e12, 0.45), 4.0e12, 0.45 * 4.0e12),
        (rel.lognormal(1.0, 0.3), 1.0, 0.3),
        (rel.normal(-2.0, 0.5), -2.0, 0.5),
        (rel.gumbel(10.0, 2.0), 10.0, 2.0),
        (rel.gumbel(10.0, 2.0, kind="min"), 10.0, 2.0),
        (rel.uniform(1.0, 4.0), 2.5, 3.0 / math.sqrt(12.0)),
    ],
)
def test_moments_match_parameters(dist, mean, std):
    # moments are analytic in scipy; 1e-12 is rounding of the parameter conversion
    assert_allclose([dist.mean(), dist.std()], [mean, std], rtol=1e-12)


def test_lognormal_parameters_closed_form():
    lam, zeta = rel.lognormal_parameters(2.0, 0.3)
    assert_allclose(zeta**2, math.log(1.09), rtol=1e-14)
    assert_allclose(lam, math.log(2.0) - 0.5 * math.log(1.09), rtol=1e-14)


def test_weibull_mean_closed_form():
    d = rel.weibull(2.0, 3.0, loc=1.0)
    assert_allclose(d.mean(), 1.0 + 3.0 * math.gamma(1.5), rtol=1e-12)


def test_gumbel_max_is_right_skewed():
    assert stats.skew(rel.gumbel(0.0, 1.0).rvs(20000, random_state=1)) > 0.8  # theory 1.14
    assert stats.skew(rel.gumbel(0.0, 1.0, kind="min").rvs(20000, random_state=1)) < -0.8


def test_truncated_normal_is_truncnorm():
    d = rel.truncated(rel.normal(1.0, 2.0), 0.0, 5.0)
    ref = stats.truncnorm(-0.5, 2.0, loc=1.0, scale=2.0)
    x = np.linspace(0.1, 4.9, 7)
    assert_allclose(d.cdf(x), ref.cdf(x), rtol=1e-14)


def test_truncated_lognormal_against_formula():
    parent = rel.lognormal(1.0, 0.5)
    d = rel.truncated(parent, 0.5, 2.0)
    mass = parent.cdf(2.0) - parent.cdf(0.5)
    x = np.array([0.6, 1.0, 1.9])
    assert_allclose(d.cdf(x), (parent.cdf(x) - parent.cdf(0.5)) / mass, rtol=1e-13)
    assert_allclose(d.pdf(x), parent.pdf(x) / mass, rtol=1e-13)
    q = np.array([1e-9, 0.3, 0.999999])
    # round trip to the rounding of F(low) + q * mass: absolute eps * F(low) ~ 1e-17
    assert_allclose(d.cdf(d.ppf(q)), q, rtol=1e-12, atol=1e-15)
    assert_allclose(integrate.quad(d.pdf, 0.5, 2.0)[0], 1.0, rtol=1e-10)
    assert d.support() == (0.5, 2.0)
    assert d.ppf(0.0) == 0.5 and d.ppf(1.0) == 2.0


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ({"kind": "lognormal", "mean": 1.0, "cov": 0.3}, rel.lognormal(1.0, 0.3)),
        ({"kind": "normal", "mean": 0.0, "std": 2.0}, rel.normal(0.0, 2.0)),
        ({"kind": "weibull", "shape": 2.0, "scale": 3.0}, rel.weibull(2.0, 3.0)),
        ({"kind": "gumbel", "mean": 1.0, "std": 2.0}, rel.gumbel(1.0, 2.0)),
        ({"kind": "uniform", "low": 1.0, "high": 2.0}, rel.uniform(1.0, 2.0)),
        (
            {"kind": "truncated", "base": {"kind": "normal", "mean": 0.0, "std": 1.0}, "low": 0.0},
            stats.truncnorm(0.0, np.inf),
        ),
    ],
)
def test_make_distribution(spec, expected):
    d = rel.make_distribution(**spec)
    x = np.array([0.3, 1.2, 2.5])
    assert_allclose(d.cdf(x), expected.cdf(x), rtol=1e-14)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: rel.make_distribution("beta_prime", a=1.0), "unknown distribution 'beta_prime'"),
        (lambda: rel.make_distribution("lognormal", mean=1.0, sd=0.3), "bad parameters"),
        (lambda: rel.lognormal(-1.0, 0.3), "mean must be a finite number > 0"),
        (lambda: rel.lognormal(1.0, 0.0), "cov must be"),
        (lambda: rel.normal(0.0, float("nan")), "std must be"),
        (lambda: rel.uniform(2.0, 1.0), "low < high"),
        (lambda: rel.truncated(rel.normal(0.0, 1.0), 50.0, 60.0), "holds no probability"),
        (lambda: rel.gumbel(0.0, 1.0, kind="mid"), "gumbel kind"),
    ],
)
def test_bad_distribution_input(call, match):
    with pytest.raises(InputError, match=match):
        call()


def test_truncated_lognormal_moments_by_quadrature_of_its_pdf():
    from scipy import integrate

    from reliability.variables import lognormal, truncated

    d = lognormal(0.593, 0.40)
    tr = truncated(d, 0.0, 1.0)
    mass = d.cdf(1.0)
    m = integrate.quad(lambda x: x * d.pdf(x), 0, 1, epsabs=1e-14)[0] / mass
    v = integrate.quad(lambda x: (x - m) ** 2 * d.pdf(x), 0, 1, epsabs=1e-14)[0] / mass
    assert abs(tr.mean() - m) < 1e-10 and abs(tr.var() - v) < 1e-10
    assert tr.mean() < d.mean()
