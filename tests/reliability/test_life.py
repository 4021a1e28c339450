"""beta(t) and the fatigue life: closed form, sampling, monotonicity, sensitivities, errors."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from physics.errors import ConfigError, InputError
from reliability.config import reliability_config
from reliability.life import fatigue_life, life_curve
from reliability.stress import SurrogateStress

from ._fakes import AnalyticSurrogate, scenario

LOGNORMAL = {"source": "lognormal", "median_mpa": 20.0, "cov": 0.3, "cycles_per_truck": 1.5}


def _closed_form(years, *, adtt0=2000.0, r=0.02, nc=1.5, median=20.0, cov=0.3, a_design=1.44e12):
    """REFERENCE_DATA.md: beta = (lD + lA - m le - m ln S - ln N) / sqrt(zD^2 + zA^2 + m^2 ze^2)."""
    m = 3.0
    z_d = np.sqrt(np.log1p(0.3**2))
    z_a = np.sqrt(np.log1p(0.45**2))
    z_e = np.sqrt(np.log1p(0.1**2))
    lam_d, lam_e = -(z_d**2) / 2, -(z_e**2) / 2
    lam_a = np.log(a_design) + 2.0 * z_a  # median two log-std above the design curve
    s_eq = median * np.exp(m * np.log1p(cov**2) / 2)  # (E[S^m])^(1/m) of the lognormal S_re
    n = 365 * adtt0 * nc * ((1 + r) ** years - 1) / np.log(1 + r)
    return (lam_d + lam_a - m * lam_e - m * np.log(s_eq) - np.log(n)) / np.sqrt(
        z_d**2 + z_a**2 + m**2 * z_e**2
    )


def _closed_form_scenario(**rel):
    return scenario(
        det_corrosion={"enabled": False},
        det_strength={"model": "none"},
        det_service_life_years=60.0,
        det_block_years=1.0,
        reliability={"stress": LOGNORMAL, **rel},
    )


@pytest.fixture(scope="module")
def closed_form_curve():
    return life_curve(_closed_form_scenario())


def test_all_lognormal_miner_form_equals_the_closed_form(closed_form_curve):
    df = closed_form_curve
    exact = _closed_form(df["year"].to_numpy())
    # the failure surface is a hyperplane in u: FORM is exact; its tolerance is 1e-6
    assert_allclose(df["beta"], exact, rtol=0, atol=1e-6)
    assert df["converged"].all()
    assert np.all(np.diff(df["beta"]) < 0)
    life = df.attrs["life_years"]
    assert life == fatigue_life(df, 3.5)
    k = int(np.argmax(exact < 3.5))
    assert life == df["year"].iloc[k]


def test_importance_sampling_at_the_life_within_three_standard_errors(closed_form_curve):
    is_ = closed_form_curve.attrs["importance_sampling"]
    exact = stats.norm.cdf(-_closed_form(np.array(is_["year"])))
    assert is_["converged"]
    assert abs(is_["pf"] - exact) <= 3 * is_["cov"] * is_["pf"]


def test_monte_carlo_curve_within_three_standard_errors():
    sc = _closed_form_scenario(target_cov=0.05, max_samples=200_000, seed=3)
    df = life_curve(sc, method="mc")
    n = int(df["n_calls"].iloc[0])
    for year in (20.0, 40.0, 60.0):
        row = df[df["year"] == year].iloc[0]
        p = stats.norm.cdf(-_closed_form(np.array(year)))
        # binomial standard error at the exact pf; all blocks share one sample set
        assert abs(row["pf"] - p) <= 3 * np.sqrt(p * (1 - p) / n), (year, row["pf"], p, n)
    assert df["converged"].iloc[-1]


def test_chaboche_with_a_constant_stress_equals_miner(closed_form_curve):
    # every block has the same S_re, so the same alpha: the transfer rule is Miner's sum
    df = life_curve(_closed_form_scenario(damage="chaboche"))
    assert_allclose(df["beta"], closed_form_curve["beta"], atol=1e-6)


def _surrogate_scenario(*, env="urban", iri=1.0, adtt=1000.0, life=50.0, **rel):
    return scenario(
        traffic={
            "adtt_per_lane": [adtt, adtt],
            "growth_rate": 0.02,
            "mix": {"hs20": 0.8, "two_axle": 0.2},
            "speed": {"kind": "normal", "mean": 20.0, "std": 3.0, "low": 10.0, "high": 30.0},
        },
        det_service_life_years=life,
        det_block_years=1.0,
        det_corrosion={"steel": "carbon", "environment": env},
        det_strength={"model": "continuous", "calibration": "weathering_stiffener"},
        det_road={"initial_iri_m_km": iri},
        reliability={"stress": {"source": "surrogate"}, **rel},
    )


def _life(sc, model=None):
    df = life_curve(sc, model or AnalyticSurrogate())
    return df, df.attrs["life_years"]


def test_surrogate_curve_decreases_and_form_is_cheap():
    df, life = _life(_surrogate_scenario())
    assert np.all(np.diff(df["beta"]) < 0)
    assert life is not None and 1 < life < 50
    assert df["converged"].all()
    # warm-started improved HL-RF with autograd: a few iterations a block (the odd block
    # needs more where the design point's corrosion leaves the surrogate's box)
    assert df["n_iter"].iloc[1:].median() <= 10 and df["n_calls"].iloc[1:].median() <= 30
    assert {"x_corrosion_a", "x_corrosion_b"} <= set(df.columns)
    assert (df["scatter_cov"] < 1e-2).all()  # passage scatter averages out (module docstring)


@pytest.mark.parametrize(
    "faster",
    [{"env": "marine"}, {"iri": 2.0}, {"adtt": 2000.0}],
    ids=["faster-corrosion", "rougher-road", "heavier-traffic"],
)
def test_worse_conditions_shorten_the_fatigue_life(faster):
    # corrosion at its mean (random corrosion off): the fatigue mode sets the life; with
    # Kayser & Nowak's COV(B) ~ 0.4 the plate-consumption mode would set it for all three
    rel = {"random": {"corrosion": False}}
    base, base_life = _life(_surrogate_scenario(**rel))
    worse, worse_life = _life(_surrogate_scenario(**faster, **rel))
    assert worse_life < base_life
    # from the base life on the worse scenario is below (marine steel corrodes less than
    # urban in the first years: A is smaller, B larger, so not at every year)
    late = base["year"] >= base_life
    assert np.all(worse["beta"][late] < base["beta"][late])


def test_random_corrosion_adds_the_plate_consumption_mode():
    df, life = _life(_surrogate_scenario())
    assert np.isfinite(df["beta_corrosion"].iloc[-1])
    assert np.all(df["beta"] <= df["beta_fatigue"] + 1e-12)
    assert np.all(df["beta"] <= df["beta_corrosion"] + 1e-12)


def test_plate_consumption_beta_against_monte_carlo_of_the_corrosion_table():
    # independent check of the corrosion mode: P(C(t) > allowed loss) with A, B drawn by
    # physics.deterioration.corrosion (its own correlated-lognormal sampler), 4e5 samples
    from physics.deterioration.corrosion import CorrosionModel

    sc = _surrogate_scenario(life=20.0)
    df, _ = _life(sc)
    cm = CorrosionModel("carbon", "urban")
    a, b = cm.sample_ab(400_000, np.random.default_rng(11))
    allow = (0.012 - 0.001) / 2 * 1e6  # web: 12 mm, both faces, 1 mm minimum
    for year in (10.0, 20.0):
        pf_mc = np.mean(a * year**b > allow)
        beta_mc = -stats.norm.ppf(pf_mc)
        beta_form = df.loc[df["year"] == year, "beta_corrosion"].iloc[0]
        # FORM on ln C = ln A + B ln t (B lognormal: mildly curved); MC s.e. in beta < 0.01
        assert abs(beta_form - beta_mc) < 0.15, (year, beta_form, beta_mc)


def test_penetration_outside_the_box_is_counted():
    df, _ = _life(_surrogate_scenario(), AnalyticSurrogate(pen_high=200.0))
    assert df["n_outside_box"].iloc[-1] > 0
    assert df["n_outside_box"].iloc[0] == 0


def test_a_consumed_plate_is_a_failure_not_an_error():
    # 3 mm web, carbon-marine corrosion (C(60) ~ 1.8 mm per face, both faces): the mean web
    # is consumed within the life; beta must fall through it without an exception
    sc = scenario(
        bridge={
            **__import__("tests.reliability._fakes", fromlist=["quick_mapping"]).quick_mapping()[
                "bridge"
            ],
            "girder": {"web": {"width_m": 1.2, "thickness_m": 0.003}},
        },
        det_service_life_years=60.0,
        det_corrosion={"steel": "carbon", "environment": "marine"},
        reliability={"stress": LOGNORMAL},
    )
    df = life_curve(sc)
    assert df["beta"].iloc[-1] < 0  # the web is gone at the mean by year 60
    assert np.all(np.diff(df["pf"]) >= -1e-12)


@pytest.mark.parametrize(
    "table, match",
    [
        ({"target_beta": 0.0}, "target_beta must be > 0"),
        ({"target_beta": -1.0}, "target_beta must be > 0"),
        ({"stress": {"source": "rainflow"}}, "source must be"),
        ({"bogus": 1}, r"\[reliability\] unknown key"),
        ({"method": "exact"}, "method must be one of"),
        ({"stress": {"source": "lognormal"}}, "needs \\['median_mpa'\\]"),
        ({"stress": {"source": "lognormal", "median_mpa": 20.0, "model": "m.pt"}}, "do not apply"),
        ({"random": {"delta_cov": -0.1}}, r"\[reliability.random\] delta_cov"),
        ({"check": {"replicates": 1}}, r"\[reliability.check\] replicates"),
        ({"stress": "surrogate"}, "must be dict"),
    ],
)
def test_bad_reliability_sections_are_one_line_errors(table, match):
    sc = scenario(reliability=table)
    with pytest.raises(ConfigError, match=match) as e:
        reliability_config(sc)
    assert "\n" not in str(e.value)


def test_surrogate_source_without_a_model_is_an_error():
    sc = _surrogate_scenario()
    with pytest.raises(ConfigError, match="needs a trained model"):
        life_curve(sc)
    with pytest.raises(InputError, match="does not exist"):
        life_curve(sc, "no-such-model.pt")
    with pytest.raises(InputError, match="method must be"):
        life_curve(sc, AnalyticSurrogate(), method="exact")
    with pytest.raises(InputError, match="target_beta"):
        fatigue_life(life_curve(_closed_form_scenario()), 0.0)


def test_surrogate_source_object_is_accepted():
    sc = _surrogate_scenario(life=5.0)
    src = SurrogateStress(AnalyticSurrogate(), sc.traffic)
    a = life_curve(sc, src)
    b = life_curve(sc, AnalyticSurrogate())
    assert_allclose(a["beta"], b["beta"], rtol=1e-12)


def test_chaboche_far_out_point_is_a_failure_not_an_error():
    # FORM visits points where the maximum stress passes sigma_u (static fracture):
    # the limit state must call them failed (g < 0, finite), not raise
    import torch

    from reliability.life import life_limit_state

    ls = life_limit_state(_closed_form_scenario(damage="chaboche"))
    names = list(ls.names)
    x = torch.tensor(ls.joint().to_x(np.zeros((2, len(names)))), dtype=torch.float64)
    x[1, names.index("stress_error")] = 1e6  # S_eq ~ 2e7 MPa >> sigma_u
    g = ls.g_fatigue(x, 10)
    assert torch.isfinite(g).all()
    assert g[0] > 0 > g[1]


class _KinkedBlocks:
    """Two 'blocks': 0 smooth (g = 3 - u1), 1 with its design point on a kink
    (g = 3 - u1 + 0.5 |u2 - 0.1|, where FORM cannot meet the parallelism criterion)."""

    @staticmethod
    def _g(x, problems):
        import torch

        kink = 0.5 * torch.abs(x[:, 1] - 0.1)
        return 3.0 - x[:, 0] + torch.where(torch.as_tensor(problems) == 1, kink, 0.0 * kink)

    def for_blocks(self, blocks, mode):
        from reliability.evaluation import TorchLimitState

        return TorchLimitState(lambda x, problems: self._g(x, np.asarray(blocks)[problems]))

    def for_block(self, k, mode="fatigue"):
        from reliability.evaluation import TorchLimitState

        return TorchLimitState(lambda x: self._g(x, np.full(x.shape[0], k)))


def test_an_unconverged_block_is_not_solved_again_from_the_origin(monkeypatch):
    # the batch already ran every block from the origin; solving a block that failed
    # there once more from the origin repeated that iteration exactly (the Chaboche life
    # study: 100 iterations x ~22 line-search trials per unconverged block, twice)
    import reliability as rel
    from physics.errors import ConvergenceWarning
    from reliability import life

    starts = []

    def counting_form(g, joint, **kw):
        starts.append(kw.get("u0"))
        return rel.form(g, joint, **kw)

    monkeypatch.setattr(life, "form", counting_form)
    joint = rel.JointDistribution({"x1": rel.normal(0.0, 1.0), "x2": rel.normal(0.0, 1.0)})
    with pytest.warns(ConvergenceWarning, match=r"at block 1 in 100 iterations .*alpha\|=") as w:
        res = life._form_all(_KinkedBlocks(), joint, np.array([0, 1]), "fatigue")
    assert res[0].converged and res[0].beta == pytest.approx(3.0, abs=1e-9)
    assert not res[1].converged
    assert len(starts) == 1 and starts[0] is not None  # the warm start only
    assert_allclose(starts[0], res[0].design_point_u)
    assert sum("did not converge" in str(x.message) for x in w) == 1
