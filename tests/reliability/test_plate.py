"""Plate-consumption probability by quadrature (reliability.plate) against independent checks."""

import math

import numpy as np
import pytest
from scipy import integrate, special, stats

from reliability.life import life_curve, life_limit_state
from reliability.plate import plate_consumption

from ._fakes import scenario

LOGNORMAL = {"source": "lognormal", "median_mpa": 20.0, "cov": 0.3, "cycles_per_truck": 1.5}


def _setup(env="marine", b_max=None):
    rnd = {"corrosion": True} | ({"corrosion_b_max": b_max} if b_max else {})
    sc = scenario(
        det_corrosion={"steel": "carbon", "environment": env},
        det_service_life_years=60.0,
        det_block_years=1.0,
        reliability={"stress": LOGNORMAL, "random": rnd},
    )
    ls = life_limit_state(sc)
    return ls, ls.joint()


def test_marine_carbon_steel_matches_monte_carlo():
    # rho(A, B) = -0.31 and COVs 0.66 / 0.49: a correlated, strongly non-normal case
    ls, joint = _setup()
    names = list(joint.names)
    x = joint.sample(2_000_000, np.random.default_rng(7))
    a, b = x[:, names.index("corrosion_a")], x[:, names.index("corrosion_b")]
    allow = ls.plate_allowance_um()
    years = np.array([20.0, 40.0, 60.0])
    res = plate_consumption(ls, joint, years)
    for t, r in zip(ls.loads.exposure_years(years), res, strict=True):
        p_mc = float(np.mean(a * t**b >= allow))
        se = math.sqrt(p_mc * (1 - p_mc) / len(a))
        assert p_mc > 1e-3  # enough failures for the check to mean something
        assert abs(r.pf - p_mc) <= 3 * se, (t, r.pf, p_mc, se)
        assert r.beta == pytest.approx(-stats.norm.ppf(r.pf), rel=1e-9)


def test_truncated_b_tiny_probability_matches_a_2d_quadrature():
    ls, joint = _setup(env="urban", b_max=1.0)  # rho(A, B) = +0.68
    names = list(joint.names)
    ia, ib = names.index("corrosion_a"), names.index("corrosion_b")
    da, db = joint.marginals[ia], joint.marginals[ib]
    r = float(joint.normal_correlation[ia, ib])
    allow = ls.plate_allowance_um()
    t = float(ls.loads.exposure_years(np.array([10.0]))[0])
    (res,) = plate_consumption(ls, joint, [10.0])
    assert 1e-30 < res.pf < 1e-4  # far in the tail, where FORM stalled before

    def inner(zb):  # P(A >= allow / t^b | z_B) with A | z_B normal in z_A
        b = db.isf(special.ndtr(-zb)) if zb > 0 else db.ppf(special.ndtr(zb))
        za = -special.ndtri(da.sf(allow / t**b))
        return stats.norm.pdf(zb) * stats.norm.sf((za - r * zb) / math.sqrt(1 - r * r))

    ref, err = integrate.quad(inner, -12, 12, epsabs=0, epsrel=1e-10, limit=400, points=[0, 3, 6])
    assert res.pf == pytest.approx(ref, rel=1e-6)


def test_life_curve_uses_it_and_rural_truncated_b_is_cheap():
    # rural carbon steel, B truncated at 1: plate consumption needs B near the bound; FORM
    # used to stall there for ~440 calls per block. Now beta_corrosion is exact and free.
    sc = scenario(
        det_corrosion={"steel": "carbon", "environment": "rural"},
        det_service_life_years=20.0,
        det_block_years=1.0,
        reliability={"stress": LOGNORMAL, "random": {"corrosion": True, "corrosion_b_max": 1.0}},
    )
    df = life_curve(sc)
    ls = life_limit_state(sc)
    ref = plate_consumption(ls, ls.joint(), df["year"].to_numpy())
    np.testing.assert_allclose(df["pf_corrosion"], [r.pf for r in ref], rtol=1e-12)
    assert df["converged"].all()
    assert np.all(np.diff(df["beta_corrosion"]) < 0) and (df["beta_corrosion"] > 8).all()


def test_truncated_b_positive_correlation_against_an_independent_sampler():
    # urban carbon steel: rho(A, B) = +0.68 (equivalent normal 0.70), B truncated at 1.
    # Samples drawn without reliability's marginal maps: the Gaussian copula by hand and
    # scipy's generic ppf of each marginal (the truncated one through its own _ppf), so a
    # wrong sign of r or a wrong truncated map in the quadrature shows (flipping r moves
    # P_c at 50 years from 0.023 to ~0.002, 100 standard errors here).
    ls, joint = _setup(env="urban", b_max=1.0)
    names = list(joint.names)
    ia, ib = names.index("corrosion_a"), names.index("corrosion_b")
    r0 = float(joint.normal_correlation[ia, ib])
    assert r0 > 0.6
    rng = np.random.default_rng(11)
    n = 1_000_000
    za = rng.standard_normal(n)
    zb = r0 * za + math.sqrt(1.0 - r0 * r0) * rng.standard_normal(n)
    a = joint.marginals[ia].ppf(special.ndtr(za))
    b = joint.marginals[ib].ppf(special.ndtr(zb))
    assert b.max() <= 1.0
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(0.68, abs=0.005)  # the Nataf r0
    allow = ls.plate_allowance_um()
    years = np.array([30.0, 50.0])
    for t, res in zip(ls.loads.exposure_years(years), plate_consumption(ls, joint, years),
                      strict=True):  # fmt: skip
        p_mc = float(np.mean(a * t**b >= allow))
        se = math.sqrt(p_mc * (1 - p_mc) / n)
        assert p_mc > 2e-3
        assert abs(res.pf - p_mc) <= 3 * se, (t, res.pf, p_mc, se)


def test_monte_carlo_curve_takes_the_plate_mode_from_the_quadrature():
    sc = scenario(
        det_corrosion={"steel": "carbon", "environment": "marine"},
        det_service_life_years=30.0,
        det_block_years=5.0,
        reliability={"stress": LOGNORMAL, "random": {"corrosion": True}, "max_samples": 20_000},
    )
    df = life_curve(sc, method="mc")
    ls = life_limit_state(sc)
    ref = plate_consumption(ls, ls.joint(), df["year"].to_numpy())
    np.testing.assert_allclose(df["pf_corrosion"], [r.pf for r in ref], rtol=1e-12)
    assert (df["pf"] >= df["pf_fatigue"]).all()  # the system stays sampled, over both modes
