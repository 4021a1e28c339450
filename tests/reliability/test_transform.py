"""x <-> u transformation against closed forms; Nataf equivalent correlation."""

import math
from statistics import NormalDist

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import special, stats

import reliability as rel
from physics.errors import InputError

U = np.array([-7.0, -3.0, -0.5, 0.0, 0.8, 3.0, 7.0])  # out to P = 1e-12 in both tails
PHI = special.ndtr(U)
PHI_SF = special.ndtr(-U)  # 1 - Phi(u) without cancellation
LN_PHI = np.where(U < 0, np.log(PHI), np.log1p(-PHI_SF))  # ln Phi, precise in both tails
LN_PHI_SF = np.where(U > 0, np.log(PHI_SF), np.log1p(-PHI))  # ln(1 - Phi)


def _marginal_cases():
    """(distribution, closed-form x(u)) with Phi and 1 - Phi written out, not via scipy ppf."""
    lam, zeta = rel.lognormal_parameters(4.0e12, 0.45)
    loc_g, scale_g = (
        10.0 - 0.5772156649015329 * 2.0 * math.sqrt(6) / math.pi,
        2.0 * math.sqrt(6) / math.pi,
    )
    return {
        "lognormal": (rel.lognormal(4.0e12, 0.45), np.exp(lam + zeta * U)),
        "normal": (rel.normal(3.0, 0.5), 3.0 + 0.5 * U),
        # Gumbel max: F = exp(-exp(-(x - loc)/scale)) -> x = loc - scale ln(-ln Phi)
        "gumbel": (rel.gumbel(10.0, 2.0), loc_g - scale_g * np.log(-LN_PHI)),
        # Weibull: F = 1 - exp(-((x - loc)/scale)^k) -> x = loc + scale (-ln(1 - Phi))^(1/k)
        "weibull": (rel.weibull(2.5, 3.0, loc=1.0), 1.0 + 3.0 * (-LN_PHI_SF) ** (1 / 2.5)),
        "uniform": (rel.uniform(-1.0, 3.0), -1.0 + 4.0 * PHI),
    }


@pytest.mark.parametrize("kind", ["lognormal", "normal", "gumbel", "weibull", "uniform"])
def test_to_x_and_to_u_match_closed_forms(kind):
    dist, x_exact = _marginal_cases()[kind]
    joint = rel.JointDistribution({"v": dist})
    x = joint.to_x(U[:, None])[:, 0]
    # measured <= 1.5e-15 relative in x and 4e-13 in u (Weibull, u = -7): the maps are
    # written with log Phi, so both tails (|u| = 7, P = 1e-12) keep full precision
    assert_allclose(x, x_exact, rtol=1e-13)
    if kind == "uniform":  # u = +-7 is below the resolution of 1 - Phi in x near the bound
        keep = np.abs(U) < 6
        assert_allclose(joint.to_u(x_exact[keep, None])[:, 0], U[keep], rtol=0, atol=1e-11)
    else:
        assert_allclose(joint.to_u(x_exact[:, None])[:, 0], U, rtol=0, atol=1e-11)


def test_round_trip_and_shapes_correlated():
    joint = rel.JointDistribution(
        {"a": rel.lognormal(2.0, 0.4), "b": rel.gumbel(1.0, 0.5), "c": rel.weibull(2.0, 1.0)},
        correlation={("a", "b"): 0.5, ("b", "c"): -0.3},
    )
    u = np.random.default_rng(1).standard_normal((50, 3)) * 2.0
    x = joint.to_x(u)
    assert x.shape == (50, 3)
    assert_allclose(joint.to_u(x), u, rtol=1e-9, atol=1e-9)
    assert joint.to_x(u[0]).shape == (3,)
    assert_allclose(joint.to_x(u[0]), x[0], rtol=1e-14)


def test_jacobian_matches_finite_difference():
    joint = rel.JointDistribution(
        {"a": rel.lognormal(2.0, 0.4), "b": rel.gumbel(1.0, 0.5)},
        correlation=np.array([[1, 0.6], [0.6, 1]]),
    )
    u = np.array([0.7, -1.3])
    x, dxdz = joint.to_x_with_jacobian(u)
    jac = dxdz[:, None] * joint.cholesky
    h = 1e-6
    fd = np.column_stack(
        [(joint.to_x(u + h * e) - joint.to_x(u - h * e)) / (2 * h) for e in np.eye(2)]
    )
    assert_allclose(jac, fd, rtol=1e-7)  # central difference truncation ~ h^2, rounding ~ eps/h


def _lognormal_rho0(rho, d1, d2):
    return math.log(1 + rho * d1 * d2) / math.sqrt(math.log(1 + d1**2) * math.log(1 + d2**2))


@pytest.mark.parametrize(
    ("d1", "d2", "rho", "exact"),
    [
        # Liu & Der Kiureghian (1986) closed forms
        (rel.lognormal(1.0, 0.3), rel.lognormal(4e12, 0.45), 0.6, _lognormal_rho0(0.6, 0.3, 0.45)),
        (
            rel.lognormal(80.2, 0.42),
            rel.lognormal(0.593, 0.40),
            0.68,
            _lognormal_rho0(0.68, 0.42, 0.40),
        ),
        (
            rel.lognormal(70.6, 0.66),
            rel.lognormal(0.789, 0.49),
            -0.31,
            _lognormal_rho0(-0.31, 0.66, 0.49),
        ),
        (rel.normal(0.0, 1.0), rel.lognormal(1.0, 0.5), 0.5, 0.5 * 0.5 / math.sqrt(math.log(1.25))),
        # uniform-uniform: rho = (6/pi) arcsin(rho0/2); normal-uniform: rho0 = rho sqrt(pi/3)
        (rel.uniform(0.0, 1.0), rel.uniform(-2.0, 5.0), 0.7, 2.0 * math.sin(math.pi * 0.7 / 6.0)),
        (rel.normal(1.0, 2.0), rel.uniform(0.0, 1.0), -0.4, -0.4 * math.sqrt(math.pi / 3.0)),
    ],
)
def test_nataf_quadrature_against_closed_forms(d1, d2, rho, exact):
    # 48x48 Gauss-Hermite on these smooth (entire) integrands converges exponentially:
    # measured errors <= 1.3e-15; 1e-10 leaves room for Brent's xtol (1e-13) and platforms
    tol = 1e-10
    assert_allclose(rel.nataf_correlation(d1, d2, rho, method="quadrature"), exact, rtol=tol)
    assert_allclose(rel.nataf_correlation(d1, d2, rho), exact, rtol=tol)


def test_nataf_against_gauss_legendre_double_integral():
    """No closed form (lognormal-Weibull): Pearson correlation of the Nataf model by a
    200 x 200 Gauss-Legendre rule on [-9, 9]^2 (a different rule from the solver's
    Gauss-Hermite; the truncated mass beyond |z| = 9 is 1e-19)."""
    d1, d2, rho = rel.lognormal(250.0, 0.10), rel.weibull(12.0, 5.0e5), 0.3
    r0 = rel.nataf_correlation(d1, d2, rho)
    t, w = np.polynomial.legendre.leggauss(200)
    z, w = 9.0 * t, 9.0 * w
    # x = F^-1(Phi(z)), through the survival functions above the median (Phi(9) == 1.0)
    y1 = (
        np.where(z < 0, d1.ppf(stats.norm.cdf(z)), d1.isf(stats.norm.sf(z))) - d1.mean()
    ) / d1.std()
    y2 = (
        np.where(z < 0, d2.ppf(stats.norm.cdf(z)), d2.isf(stats.norm.sf(z))) - d2.mean()
    ) / d2.std()
    c = 1.0 - r0 * r0
    dens = np.exp(-(z[:, None] ** 2 - 2 * r0 * np.outer(z, z) + z[None, :] ** 2) / (2 * c))
    value = w @ (np.outer(y1, y2) * dens / (2 * np.pi * np.sqrt(c))) @ w
    assert abs(value - rho) < 1e-9  # measured 3e-15 (an adaptive dblquad agrees to 5e-14)


def test_nataf_reproduces_sample_correlation():
    rho = 0.5
    joint = rel.JointDistribution(
        {"w": rel.weibull(1.5, 2.0), "g": rel.gumbel(5.0, 1.5)}, correlation={("w", "g"): rho}
    )
    assert joint.normal_correlation[0, 1] != pytest.approx(rho, abs=1e-3)  # a real correction
    x = joint.sample(400_000, np.random.default_rng(7))
    r = np.corrcoef(x.T)[0, 1]
    # standard error of a sample correlation ~ (1 - rho^2)/sqrt(n) = 1.2e-3 for normals;
    # skewed marginals raise it, so 4e-3 (about 3 SE allowing for that)
    assert abs(r - rho) < 4e-3


def test_independent_to_u_is_marginal():
    joint = rel.JointDistribution({"a": rel.normal(1.0, 2.0), "b": rel.lognormal(1.0, 0.2)})
    assert joint.is_independent and joint.names == ("a", "b") and joint.dim == 2
    u = joint.to_u(np.array([3.0, 1.0]))
    lam, zeta = rel.lognormal_parameters(1.0, 0.2)
    assert_allclose(u, [1.0, -lam / zeta], rtol=1e-12)
    assert NormalDist().cdf(u[0]) == pytest.approx(stats.norm.cdf(1.0), rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"marginals": {}}, "no random variables"),
        ({"marginals": {"a": "lognormal"}}, "must be a scipy.stats frozen continuous"),
        ({"marginals": {"a": stats.poisson(3.0)}}, "must be a scipy.stats frozen continuous"),
        (
            {
                "marginals": {"a": stats.norm(), "b": stats.norm(), "c": stats.norm()},
                "correlation": np.array([[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]]),
            },
            "not positive definite",
        ),
        ({"marginals": {"a": stats.norm(), "b": stats.norm()}, "correlation": np.eye(3)}, "shape"),
        (
            {"marginals": {"a": stats.norm(), "b": stats.norm()}, "correlation": {("a", "z"): 0.3}},
            "pair of variable names",
        ),
        (
            {
                "marginals": {"a": stats.norm(), "b": stats.norm()},
                "correlation": np.array([[1, 0.3], [0.2, 1]]),
            },
            "not symmetric",
        ),
        # lognormals with large COV cannot reach a strong negative correlation
        (
            {
                "marginals": {"a": rel.lognormal(1, 2.0), "b": rel.lognormal(1, 2.0)},
                "correlation": {("a", "b"): -0.9},
            },
            "not reachable",
        ),
        ({"marginals": {"a": stats.cauchy()}}, "finite mean"),
    ],
)
def test_bad_joint_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        rel.JointDistribution(**kwargs)


@pytest.mark.parametrize(
    "dist",
    [rel.lognormal(1.0, 0.3), rel.weibull(2.0, 1.0), rel.uniform(0.0, 1.0), rel.gumbel(0.0, 1.0)],
)
def test_point_outside_support(dist):
    joint = rel.JointDistribution({"a": dist})
    x = -1.0 if np.isfinite(dist.support()[0]) else np.nan
    with pytest.raises(InputError, match="outside the support"):
        joint.to_u(np.array([[x]]))


@pytest.mark.parametrize(
    "dist",
    [
        rel.truncated(rel.lognormal(1.0, 0.5), 0.3, 4.0),
        rel.truncated(rel.normal(1.0, 2.0), 0.0, np.inf),
        rel.gumbel(3.0, 1.0, kind="min"),
        stats.gamma(2.5, scale=1.5),  # any scipy frozen continuous distribution
    ],
)
def test_generic_and_truncated_marginals(dist):
    joint = rel.JointDistribution({"a": dist})
    u = np.linspace(-5.0, 5.0, 11)[:, None]
    x = joint.to_x(u)
    # F(x) = Phi(u), on the side that keeps precision; measured <= 2.3e-10 (truncations:
    # the rounding of F(low) + q mass, see test_variables), 1e-14 for the others
    assert_allclose(np.where(u < 0, dist.cdf(x), dist.sf(x)), special.ndtr(-np.abs(u)), rtol=1e-9)
    assert_allclose(joint.to_u(x), u, atol=1e-9)
    lo, hi = dist.support()
    assert np.all((x >= lo) & (x <= hi))


def test_truncated_lognormal_map_through_the_parent_closed_form():
    # x = F_p^-1(F_p(low) + Phi(z) mass) evaluated on the survival side above the median:
    # exact where the generic path cancels (z = 7 with the upper bound at infinity)
    from scipy import special, stats

    from reliability.transform import MarginalMap
    from reliability.variables import lognormal, truncated

    parent = lognormal(1.0, 0.3)
    tr = truncated(parent, 0.5, np.inf)
    m = MarginalMap(tr)
    assert m.parent is not None
    z = np.linspace(-7.0, 7.0, 15)
    x, dxdz = m.to_x(z)
    mass = parent.sf(0.5)
    sf_ref = stats.norm.sf(z) * mass  # P(X > x) = Phi(-z) mass above the lower bound
    np.testing.assert_allclose(parent.sf(x), sf_ref, rtol=1e-9)
    np.testing.assert_allclose(dxdz, stats.norm.pdf(z) * mass / parent.pdf(x), rtol=1e-9)
    np.testing.assert_allclose(m.to_z(x[:12]), z[:12], atol=1e-8)
    both = MarginalMap(truncated(lognormal(0.593, 0.40), 0.0, 1.0))
    xb, _ = both.to_x(z)
    np.testing.assert_allclose(xb, both.dist.ppf(special.ndtr(z)), rtol=1e-12)
    assert xb.max() <= 1.0


@pytest.mark.parametrize(("low", "high"), [(3.0, 4.0), (2.5, np.inf), (0.0, 0.6), (0.2, 0.5)])
def test_truncation_in_the_parents_far_tail_keeps_its_digits(low, high):
    # LN(1, 0.3) cut to [3, 4] (F_p(3) = 1 - 5e-5), to [2.5, inf) (F_p = 1 - 2e-3), to
    # [0, 0.6] or [0.2, 0.5] (F_p(0.6) = 0.05): the lower side of the first two and the
    # upper side of the last two must go through the parent's small tail, not through
    # F_p(low) + Phi(z) mass, where Phi(z) mass is below the rounding of F_p(low) ~ 1.
    # Reference: the probability between the bound and x by quadrature of the parent's
    # pdf (no cancellation), to 1e-12.
    from scipy import integrate

    from reliability.transform import MarginalMap
    from reliability.variables import lognormal, truncated

    parent = lognormal(1.0, 0.3)
    m = MarginalMap(truncated(parent, low, high))
    z = np.linspace(-7.0, 7.0, 29)
    x, dxdz = m.to_x(z)

    def mass_between(a, b):
        return integrate.quad(parent.pdf, a, b, epsabs=0.0, epsrel=1e-13, limit=200)[0]

    mass = mass_between(low, high)
    tail = [
        mass_between(low, xi) if zi < 0 else mass_between(xi, high)
        for xi, zi in zip(x, z, strict=True)
    ]
    # tolerance: 1e-8, plus what a double x can resolve near a bound (x rounded by
    # eps x moves the probability by eps x f(x), ~1e-3 of it at |z| = 7 here)
    resolution = 2.0 * np.finfo(float).eps * x * parent.pdf(x) / mass
    err = np.abs(np.array(tail) / mass - special.ndtr(-np.abs(z)))
    assert np.all(err <= 1e-8 * special.ndtr(-np.abs(z)) + resolution), err
    assert_allclose(dxdz, stats.norm.pdf(z) * mass / parent.pdf(x), rtol=1e-8)
    assert np.all((x >= low) & (x <= high))
    # back to z: exact while x is not pinned at a bound by its own rounding (|z| <= 5)
    inner = np.abs(z) <= 5.0
    assert_allclose(m.to_z(x[inner]), z[inner], atol=1e-6)
