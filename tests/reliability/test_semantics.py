"""Hand computations that pin the limit state's semantics: which penetration a block sees,
how the two failure modes combine, the Chaboche amplitude, and the batched FORM.

Each test kills a mutant of tools/mutants.py (named in the test's comment).
"""

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose
from scipy import stats

import reliability as rel
from physics.errors import InputError
from reliability.damage import ChabocheParameters, chaboche_alpha
from reliability.life import life_curve, life_limit_state

from ._fakes import AnalyticSurrogate, scenario

COATING = 4.0  # years before corrosion starts


def _corroding(life=12.0, adtt=1000.0, **rel_):
    return scenario(
        traffic={
            "adtt_per_lane": [adtt, adtt],
            "growth_rate": 0.02,
            "mix": {"hs20": 0.8, "two_axle": 0.2},
            "speed": {"kind": "normal", "mean": 20.0, "std": 3.0, "low": 10.0, "high": 30.0},
        },
        det_service_life_years=life,
        det_block_years=1.0,
        det_corrosion={"steel": "carbon", "environment": "urban", "coating_life_years": COATING},
        det_strength={"model": "none"},
        reliability={"stress": {"source": "surrogate"}, **rel_},
    )


def test_a_block_sees_the_penetration_at_its_start():
    # mutant rel-penetration-block-end. Block k spans [k, k + 1) years; its stress is that
    # of the section at the block's START, C = A (k - coating)^B (0 before the coating
    # fails), as the deterioration schedule keeps the state in force during a block.
    ls = life_limit_state(_corroding(), AnalyticSurrogate())
    lo = ls.loads
    names = list(ls.names)
    x = ls.joint().to_x(np.zeros((1, len(names))))
    a, b = 300.0, 0.9  # a fast-corroding point, so that successive years differ clearly
    x[0, names.index("corrosion_a")], x[0, names.index("corrosion_b")] = a, b
    e, sn = x[0, names.index("stress_error")], x[0, names.index("sn_factor")]
    assert_allclose(lo.t_start, np.arange(12.0))
    c_start = a * np.clip(np.arange(12.0) - COATING, 0.0, None) ** b  # by hand, µm
    assert c_start[4] == 0.0 and c_start[5] == pytest.approx(300.0)
    d_per_truck, _, _ = lo.table.evaluate(c_start[None, :])
    d_hand = np.cumsum(lo.trucks * d_per_truck[0] * e**3 / (sn * lo.sn_a_mpa3))
    got = ls.damage(torch.as_tensor(x)).numpy()[0]
    assert_allclose(got, d_hand, rtol=1e-12)
    # the same with the block END's penetration is measurably different (the test bites)
    c_end = a * np.clip(np.arange(1.0, 13.0) - COATING, 0.0, None) ** b
    d_end = np.cumsum(lo.trucks * lo.table.evaluate(c_end[None, :])[0][0] * e**3 / (
        sn * lo.sn_a_mpa3))
    assert np.all(np.abs(d_end[5:] / d_hand[5:] - 1.0) > 1e-3)
    # the plate-consumption mode, a strength check, is at the block's end: ln(allow / C)
    allow = (0.012 - 0.001) / 2 * 1e6  # web: 12 mm, both faces, 1 mm minimum
    gc = ls.thickness_margin(torch.as_tensor(x), lo.t_end).numpy()[0]
    assert_allclose(gc[5:], np.log(allow / c_end[5:]), rtol=1e-12)


@pytest.fixture(scope="module")
def mc_curve():
    # one batch of 20 000 samples (max_samples), so the test can redraw the very samples;
    # 30 years of heavy traffic: at the end about 2 % fail both modes, 1.5 % only one
    sc = _corroding(30.0, 3000.0, method="mc", max_samples=20_000, seed=7)
    return sc, life_curve(sc, AnalyticSurrogate())


def test_series_system_is_the_minimum_of_the_two_modes(mc_curve):
    # mutants rel-system-g-max, rel-mc-system-max, rel-mc-system-sum: the system fails when
    # either mode has failed by then, g = min(g_f, g_c); not when both have (max), and not
    # pf_f + pf_c (that double-counts the samples where both fail)
    sc, df = mc_curve
    ls = life_limit_state(sc, AnalyticSurrogate())
    x = ls.joint().sample(20_000, np.random.default_rng(7))
    gf, gc = ls.g_modes(x)
    first_f = np.minimum.accumulate(gf, axis=1) <= 0  # first passage: failed by year t
    first_c = np.minimum.accumulate(gc, axis=1) <= 0
    system = first_f | first_c
    assert_allclose(df["pf_fatigue"], first_f.mean(axis=0), rtol=0, atol=0)
    # the plate mode's column is the exact quadrature, within 3 SE of these samples
    p_c, n, p = first_c.mean(axis=0), first_c.shape[0], df["pf_corrosion"].to_numpy()
    assert np.all(np.abs(p - p_c) <= 3 * np.sqrt(p * (1 - p) / n) + 1e-12)  # binomial SE at p
    assert_allclose(df["pf"], system.mean(axis=0), rtol=0, atol=0)
    # the check bites: at the last year some samples fail one mode only, some both
    both = (first_f & first_c)[:, -1].mean()
    only = (first_f ^ first_c)[:, -1].mean()
    assert both > 0.005 and only > 0.005, (both, only)
    xt = torch.as_tensor(x[:500])
    g_sys = ls.g_block(xt, 29).numpy()
    assert_allclose(g_sys, np.minimum(gf[:500, 29], gc[:500, 29]), rtol=1e-12)
    assert_allclose(ls.g_all(x[:500])[:, 29], g_sys, rtol=1e-12)


def test_form_system_is_the_first_order_series_bound():
    # mutant rel-form-system-max: FORM's system pf is the simple upper bound pf_f + pf_c
    # (documented in reliability.life), not the larger of the two
    df = life_curve(_corroding(30.0, 3000.0), AnalyticSurrogate())
    bound = np.minimum(1.0, df["pf_fatigue"] + df["pf_corrosion"])
    assert_allclose(df["pf"], bound, rtol=1e-12)
    both = (df["pf_fatigue"] > 1e-3) & (df["pf_corrosion"] > 1e-3)
    assert both.sum() >= 5  # rows where the bound and the larger mode differ clearly
    assert np.all(df["pf"][both] > 1.05 * df[["pf_fatigue", "pf_corrosion"]].max(axis=1)[both])
    assert_allclose(df["beta"], -stats.norm.ppf(bound), rtol=1e-12)


def test_chaboche_alpha_uses_the_amplitude_half_the_range():
    # mutant rel-chaboche-amplitude: alpha = 1 - a <sigma_a - sigma_l0 (1 - b sigma_m)> /
    # (sigma_u - sigma_max), sigma_a = S/2, sigma_max = sigma_m + sigma_a (Chaboche & Lesne
    # 1988). S = 100, sigma_u = 450, sigma_l0 = 30, b = 0.002/MPa, sigma_m = 50, a = 1.5:
    # sigma_a = 50, sigma_l = 30 (1 - 0.1) = 27, sigma_max = 100,
    # alpha = 1 - 1.5 (50 - 27) / (450 - 100) = 1 - 34.5/350
    p = ChabocheParameters(a=1.5, sigma_u_mpa=450.0, sigma_l0_mpa=30.0, b=0.002,
                           mean_stress_mpa=50.0)
    assert_allclose(chaboche_alpha(np.array([100.0]), p), [1.0 - 34.5 / 350.0], rtol=1e-14)
    # below the fatigue limit amplitude (S/2 = 20 < 27) no nonlinearity: alpha = 1
    assert_allclose(chaboche_alpha(np.array([40.0]), p), [1.0], rtol=0)
    # torch gives the same
    t = chaboche_alpha(torch.tensor([100.0], dtype=torch.float64), p)
    assert t.item() == pytest.approx(1.0 - 34.5 / 350.0, rel=1e-14)


def test_form_batch_solves_each_problem_as_form_does():
    # the lock-step FORM of life_curve: each problem its own iteration, same answer as form
    joint = rel.JointDistribution({"r": rel.lognormal(10.0, 0.2), "s": rel.gumbel(4.0, 1.0)})
    scale = np.array([1.0, 1.4, 1.8, 2.2])

    def g_batch(x, problems):
        return x[:, 0] - torch.as_tensor(scale)[problems] * x[:, 1] ** 1.2

    batch = rel.form_batch(rel.TorchLimitState(g_batch), joint, scale.size)
    for i, c in enumerate(scale):
        one = rel.form(rel.TorchLimitState(lambda x, c=c: x[:, 0] - c * x[:, 1] ** 1.2), joint)
        assert batch[i].converged and one.converged
        assert batch[i].beta == pytest.approx(one.beta, abs=1e-9)
        assert batch[i].n_iter == one.n_iter and batch[i].n_calls == one.n_calls
        assert_allclose(batch[i].design_point_u, one.design_point_u, atol=1e-8)
    # finite differences (a plain callable) count their points per problem too
    fd = rel.form_batch(lambda x, p: g_batch(torch.as_tensor(x), p).numpy(), joint, 4)
    assert [r.n_calls for r in fd] == [
        (2 * 2 + 1) + r.extra["line_search_trials"] + r.n_iter * 2 * 2 for r in fd
    ]
    assert_allclose([r.beta for r in fd], [r.beta for r in batch], atol=1e-6)
    with pytest.raises(InputError, match="u0 must be"):
        rel.form_batch(g_batch, joint, 4, u0=np.zeros(2))


def test_chaboche_stress_at_sigma_u_at_the_mean_point_is_bad_input():
    # before any FORM: median 900 MPa, COV 0.3: (E[S^3])^(1/3) = 900 exp(3 ln(1.09) / 2)
    # = 1024 MPa at stress error 1, max stress 512 MPa >= sigma_u = 450 MPa
    from tests.reliability.test_life import _closed_form_scenario

    sc = _closed_form_scenario(
        damage="chaboche",
        stress={"source": "lognormal", "median_mpa": 900.0, "cov": 0.3, "cycles_per_truck": 1.5},
    )
    with pytest.raises(InputError, match=r"range is 1024 MPa .*stress of 512.1 MPa .*= 450 MPa"):
        life_curve(sc)
    # a far-out point of a sound case is still a failure, not an error (limit_state.damage)
    ls = life_limit_state(_closed_form_scenario(damage="chaboche"))
    x = torch.tensor(ls.joint().to_x(np.zeros((1, len(ls.names)))))
    x[0, list(ls.names).index("stress_error")] = 1e6
    assert ls.g_fatigue(x, 5).item() < 0
