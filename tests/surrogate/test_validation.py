"""Noise-aware metrics against synthetic replicated data whose truth is known."""

import numpy as np
import pytest
from scipy.stats import norm

from physics.config import scenario_from_mapping
from physics.errors import ConfigError, InputError
from surrogate.surrogate_config import SurrogateConfig
from surrogate.validation import point_metrics


def _synthetic(n_points=400, reps=32, sd=0.3, err_sd=0.0, seed=0):
    rng = np.random.default_rng(seed)
    mu = rng.normal(8.0, 0.6, n_points)
    groups = np.repeat(np.arange(n_points), reps)
    y = mu[groups] + sd * rng.standard_normal(groups.size)
    mu_hat = (mu + err_sd * rng.standard_normal(n_points))[groups]
    return y, groups, mu, mu_hat, sd


def test_exact_mean_gives_t_distributed_z():
    y, g, _, mu_hat, sd = _synthetic()
    m = point_metrics(
        y,
        g,
        mu_hat,
        norm.logpdf(y, mu_hat, sd),
        norm.cdf(y, mu_hat, sd),
        np.exp(mu_hat + sd**2 / 2),
    )
    # z = error / (s / sqrt(n)) with the true mean is Student t with 31 dof: E z^2 = 31/29;
    # the sd of the mean of 400 such z^2 is about 0.08, tolerance 4 sd
    assert m["mean_z2"] == pytest.approx(31 / 29, abs=0.32)
    # noise-corrected R^2 of the exact mean is 1 up to the noise of the correction (~0.003)
    assert m["r2_noise_corrected"] == pytest.approx(1.0, abs=0.01)
    assert m["r2_raw"] < m["r2_noise_corrected"]
    # coverage of 12,800 runs from the true predictive: SE 0.0044 (50 %), 0.0027 (90 %)
    assert m["coverage_50"] == pytest.approx(0.5, abs=0.018)
    assert m["coverage_90"] == pytest.approx(0.9, abs=0.011)
    # the NLL of a Gaussian with known sd: 0.5 ln(2 pi sd^2) + 0.5
    assert m["nll"] == pytest.approx(0.5 * np.log(2 * np.pi * sd**2) + 0.5, abs=0.03)
    # E[D] from the lognormal mean against the replicate mean of exp(y): SE ~ 0.3/sqrt(32)
    assert abs(m["damage_mean_rel_error"]) < 4 * 0.31 / np.sqrt(32 * 400)
    assert m["within_point_var"] == pytest.approx(sd**2, rel=0.05)


def test_known_model_error_is_recovered():
    """A model error of sd 0.05 on top of replicate-mean noise of sd 0.3/sqrt(32) = 0.053."""
    y, g, mu, mu_hat, sd = _synthetic(err_sd=0.05, seed=1)
    m = point_metrics(
        y, g, mu_hat, norm.logpdf(y, mu_hat, sd), norm.cdf(y, mu_hat, sd), np.exp(mu_hat)
    )
    # E z^2 = 31/29 + 0.05^2 / (0.3^2/32) = 1.07 + 0.89
    assert m["mean_z2"] == pytest.approx(31 / 29 + 0.05**2 / (sd**2 / 32), abs=0.35)
    assert m["rmse_noise_corrected"] == pytest.approx(0.05, abs=0.012)
    r2_true = 1 - 0.05**2 / np.var(mu, ddof=1)
    assert m["r2_noise_corrected"] == pytest.approx(r2_true, abs=0.004)
    assert m["r2_raw"] < r2_true - 0.004


def test_standard_error_of_mean_z2_matches_its_scatter_between_validation_does():
    """200 independent validation DOEs of 32 points x 32 replicates, exact mean: the reported
    mean_z2_se equals the scatter of mean_z2 from DOE to DOE. For t with 31 dof,
    var z^2 = E t^4 - (E t^2)^2 = 3 31^2 / (29 27) - (31/29)^2 = 2.54, so the SE of a
    32-point mean is 0.282."""
    z2, se = [], []
    for k in range(200):
        y, g, _, mu_hat, sd = _synthetic(n_points=32, seed=100 + k)
        m = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), np.exp(mu_hat))
        z2.append(m["mean_z2"])
        se.append(m["mean_z2_se"])
    # the mean of 200 se (each itself noisy: z^2 has a heavy tail) and the sd of 200 means,
    # each within about 3 of its own standard errors (about 0.01 and 0.02)
    assert np.mean(se) == pytest.approx(0.282, abs=0.035)
    assert np.std(z2, ddof=1) == pytest.approx(0.282, abs=0.06)
    # the interval mean_z2 +- 2 se covers E z^2 in about 90 % of the DOEs, not 95 %: z^2 is
    # heavy-tailed and the se of 32 points is low by about 5 % (over 6,000 DOEs); SE 2 %
    cover = np.mean(np.abs(np.array(z2) - 31 / 29) <= 2 * np.array(se))
    assert 0.83 <= cover <= 0.97
    y, g, _, mu_hat, _ = _synthetic(n_points=1, seed=3)
    one = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), np.exp(mu_hat))
    assert one["mean_z2"] is not None and one["mean_z2_se"] is None  # one point: no SE


def test_few_replicates_use_pooled_variance():
    y, g, _, mu_hat, sd = _synthetic(reps=2, seed=2)
    m = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), np.exp(mu_hat))
    # with own 2-replicate variances z^2 would be F(1,1)-like (mean infinite); pooled: ~1
    assert m["mean_z2"] == pytest.approx(1.0, abs=0.25)


def test_one_replicate_per_point_leaves_the_noise_metrics_undefined():
    """One run per point: no within-point variance, so z and the noise correction are
    undefined (None), not computed with zero noise; the raw metrics stay."""
    y, g, _, mu_hat, _ = _synthetic(reps=1, seed=3)
    m = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), np.exp(mu_hat))
    for k in ("mean_z2", "r2_noise_corrected", "rmse_noise_corrected", "within_point_var"):
        assert m[k] is None, k
    assert m["r2_raw"] is not None and m["rmse"] > 0


def _scenario(surrogate):
    import tomllib
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"
    data = tomllib.loads(path.read_text())
    data["surrogate"] = surrogate
    return scenario_from_mapping(data)


def test_config_defaults_and_estimator_params(quick):
    cfg = SurrogateConfig.from_scenario(quick)
    assert cfg.hidden == tuple(quick.extra["surrogate"]["hidden"])
    p = cfg.estimator_params(quick.cycles.m)
    assert p["m"] == 3.0 and p["random_state"] == cfg.seed and "validation_points" not in p
    assert p["patience"] == cfg.patience > 0
    assert SurrogateConfig(patience=0).estimator_params(3.0)["patience"] is None  # 0: off
    cfg = SurrogateConfig.from_scenario(
        _scenario({"speed_harmonics": 6, "frequency_ratio": [-0.03, -0.004]})
    )
    p = cfg.estimator_params(3.0)
    assert p["speed_harmonics"] == 6 and p["frequency_ratio"] == (-0.03, -0.004)


def test_auto_frequency_ratio_is_the_modal_fit():
    """ "auto": r(C) = f1(C) / f1(0) fitted to the bridge's modal model over the DOE range;
    section loss lowers the first frequency, so b1 < 0 (the paper preset's fit is checked
    against its modal model in tests/experiments/test_report_units.py)."""
    from surrogate.config import DoeConfig
    from surrogate.evaluate import frequency_ratio_fit

    sc = _scenario({"speed_harmonics": 4, "frequency_ratio": "auto"})
    b = SurrogateConfig.from_scenario(sc).frequency_ratio
    assert len(b) == 2 and b[0] < 0
    pen = DoeConfig.from_scenario(sc).penetration_range_um
    assert b == frequency_ratio_fit(sc, pen)


def test_auto_frequency_ratio_stops_where_a_plate_is_consumed():
    """A [doe] penetration range past the plate allowance (quick: the web, 12 mm with two
    corroding faces and 1 mm minimum, at 5.5 mm per face): the physics runs beyond it fail
    and no training run lies there, so "auto" fits r(C) up to the allowance (it raised the
    plate's InputError, and train / report could not start)."""
    import tomllib
    from pathlib import Path

    from surrogate.evaluate import frequency_ratio_fit

    path = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"
    data = tomllib.loads(path.read_text())
    data["surrogate"] = {"speed_harmonics": 4, "frequency_ratio": "auto"}
    data["doe"]["penetration_range_um"] = [0.0, 12000.0]
    sc = scenario_from_mapping(data)
    b = SurrogateConfig.from_scenario(sc).frequency_ratio
    ref = frequency_ratio_fit(sc, (0.0, 5500.0))
    assert b == pytest.approx(ref, rel=1e-6)
    assert b != frequency_ratio_fit(sc, (0.0, 4000.0))
    data["doe"]["penetration_range_um"] = [6000.0, 12000.0]
    with pytest.raises(InputError, match="consumed already at the lower end"):
        SurrogateConfig.from_scenario(scenario_from_mapping(data))


@pytest.mark.parametrize(
    "table, match",
    [
        ({"epoch": 3}, "unknown key"),
        ({"epochs": 2.5}, "epochs must be int"),
        ({"epochs": True}, "epochs must be int"),
        ({"hidden": [64, "a"]}, "hidden must be a list of integers"),
        ({"form": "forest"}, "form"),
        ({"validation_fraction": 1.0}, "validation_fraction"),
        ({"validation_replicates": 1}, "validation_replicates"),
        ({"refit": 1}, "refit must be bool"),
        ({"patience": -1}, "patience must be >= 0"),
        ({"patience": 2.0}, "patience must be int"),
        ({"seed": -1}, r"seed must be an integer in \[0, 2\*\*63 - 1\], got -1"),
        ({"validation_seed": 2**63}, r"validation_seed must be an integer in \[0"),
        ({"speed_harmonics": -1}, r"speed_harmonics must be in \[0, 64\]"),
        ({"speed_harmonics": 10**9}, r"speed_harmonics must be in \[0, 64\]"),
        ({"speed_harmonics": 2.0}, "speed_harmonics must be int"),
        ({"frequency_ratio": [-0.03]}, "frequency_ratio needs speed_harmonics"),
        ({"speed_harmonics": 4, "frequency_ratio": [-0.03, "a"]}, "list of numbers"),
        ({"speed_harmonics": 4, "frequency_ratio": -0.03}, "frequency_ratio must be list"),
        ({"speed_harmonics": 4, "frequency_ratio": "fit"}, 'list of numbers or "auto"'),
        ({"speed_harmonics": 4, "frequency_ratio": [float("nan")]}, "must be finite"),
        ({"speed_harmonics": 4, "frequency_ratio": [-0.03, float("inf")]}, "must be finite"),
    ],
)
def test_config_is_strict(table, match):
    with pytest.raises(ConfigError, match=match):
        SurrogateConfig.from_scenario(_scenario(table))


@pytest.mark.parametrize("table", [{"validation_replicates": 10**12},
                                   {"validation_points": 10**13}])  # fmt: skip
def test_a_validation_doe_beyond_memory_is_refused_before_any_work(table):
    """As [doe] is: with a memory estimate naming the settings (before, train trained, then
    built the design in a loop until it ran out of memory)."""
    with pytest.raises(InputError, match=r"\[surrogate\] a validation DOE of validation_points"):
        SurrogateConfig.from_scenario(_scenario(table))

def test_damage_mean_error_is_unbiased_with_few_replicates():
    """Kills: mean(Dhat / Dbar) - 1, biased by about +CV^2 / n (here +0.45)."""
    y, g, mu, mu_hat, sd = _synthetic(n_points=4000, reps=2, sd=0.8, seed=3)
    dhat = np.exp(mu_hat + sd**2 / 2)  # the exact E[D_p] of each point
    m = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), dhat)
    # Dbar/Dhat has mean 1 and variance CV^2 / 2 = (exp(0.64) - 1) / 2 = 0.45 per point;
    # over 4,000 points the SE is 0.011: 4 SE
    cv2 = np.exp(sd**2) - 1
    assert abs(m["damage_mean_rel_error"]) < 4 * np.sqrt(cv2 / 2 / 4000)


def test_noise_corrected_r2_with_four_replicates():
    """Noise of the replicate means (0.6^2 / 4 = 0.09) comparable to the spread of the
    point means (0.36). Kills: the denominator var(ybar) without the noise correction
    (gives 0.911 instead of 0.889) and no correction at all (0.71)."""
    y, g, mu, mu_hat, sd = _synthetic(n_points=20000, reps=4, sd=0.6, err_sd=0.2, seed=4)
    m = point_metrics(y, g, mu_hat, np.zeros_like(y), np.full_like(y, 0.5), np.exp(mu_hat))
    r2_true = 1 - 0.2**2 / np.var(mu, ddof=1)
    # SE of the estimate about 0.0036 (mse over 20,000 points / 0.36): 3 SE
    assert m["r2_noise_corrected"] == pytest.approx(r2_true, abs=0.011)
    assert m["mean_z2"] == pytest.approx(1 + 0.2**2 / (sd**2 / 4), abs=0.1)


def test_metrics_are_computed_within_each_lane():
    """Two lanes whose point means differ by a constant 5: pooled, the offset would count
    as explained variance (R^2 0.998); within each lane it is 1 - 0.1^2/0.36 = 0.972.
    Kills: metrics pooled across lanes."""
    from surrogate.validation import grouped_metrics

    y0, g0, mu0, h0, sd = _synthetic(n_points=2000, reps=32, err_sd=0.1, seed=5)
    y = np.concatenate([y0, y0 + 5.0])
    g = np.concatenate([g0, g0 + g0.max() + 1])
    h = np.concatenate([h0, h0 + 5.0])
    lane = np.repeat([0, 1], y0.size)
    args = (y, g, h, np.zeros_like(y), np.full_like(y, 0.5), np.exp(h))
    per_lane = grouped_metrics({"lane": lane}, *args)
    r2_true = 1 - 0.1**2 / np.var(mu0, ddof=1)
    for k in ("lane_0", "lane_1"):
        assert per_lane[k]["n_points"] == 2000
        assert per_lane[k]["r2_noise_corrected"] == pytest.approx(r2_true, abs=0.005)
    pooled = point_metrics(*args)
    assert pooled["r2_noise_corrected"] > r2_true + 0.02
    # by (lane, vehicle): two labels, four cells
    veh = np.tile(np.repeat(["a", "b"], y0.size // 2), 2)
    cells = grouped_metrics({"lane": lane, "vehicle": veh}, *args)
    assert set(cells) == {
        "lane_0/vehicle_a",
        "lane_0/vehicle_b",
        "lane_1/vehicle_a",
        "lane_1/vehicle_b",
    }


def test_quadratic_baseline_sigma_dof(runs):
    """Kills: the residual std with ddof = the number of inputs instead of the number of
    polynomial terms (45 for 9 encoded features)."""
    from surrogate.baselines import GPBaseline, QuadraticSurface

    q = QuadraticSurface().fit(runs, 3.0)
    ok = runs[runs.status == "ok"]
    y = np.log(ok.n_cycles) + 3.0 * np.log(ok.s_re_mpa)
    mu, _ = q.predict_log(ok[q.input_names_])
    p = q.model_[0].n_output_features_
    assert q.n_fit_runs_ == len(ok)
    assert q.sigma_ == pytest.approx(np.sqrt(np.sum((y - mu) ** 2) / (len(y) - p)), rel=1e-9)
    gp = GPBaseline(max_runs=40, n_restarts_optimizer=0).fit(runs, 3.0)
    assert gp.n_fit_runs_ <= 40 and gp.n_fit_runs_ % 4 == 0  # whole points of 4 runs


def test_damage_error_sources_separates_mean_spread_and_shape():
    """Synthetic physics at 64 speeds x 64 replicates with a known law of ln D_p.
    Kills: the error put in the spread when it is in the mean (and the reverse), and a
    shape check that cannot see a skewed law."""
    from surrogate.validation import damage_error_sources

    rng = np.random.default_rng(11)
    mu = rng.normal(9.0, 0.5, 64)
    sd = np.full(64, 0.4)
    d = np.exp(mu[:, None] + sd[:, None] * rng.standard_normal((64, 64)))
    exact = damage_error_sources(d, mu, sd)
    # lognormal law and the true mu, sd: every part within its sampling error
    # (log mean: SE 0.4 / 64 = 0.006; variance: SE of s^2 about 0.16 sqrt(2/63) / 8 = 0.004)
    assert abs(exact["log_mean_error"]) < 3 * exact["log_mean_error_se"]
    assert exact["log_mean_error_se"] == pytest.approx(0.4 / 64, rel=0.1)
    assert abs(exact["log_var_error"]) < 0.015
    assert abs(exact["shape_rel"]) < 0.01
    # a mean 0.05 too high: in the mean part only
    off = damage_error_sources(d, mu + 0.05, sd)
    assert off["log_mean_error"] == pytest.approx(exact["log_mean_error"] + 0.05, abs=1e-12)
    assert off["mean_only_rel"] == pytest.approx(np.exp(0.05) - 1, abs=0.015)
    assert abs(off["spread_only_rel"]) < 0.01
    # a spread too wide (0.5 for 0.4): in the spread part only, exp((0.25 - 0.16) / 2) - 1
    wide = damage_error_sources(d, mu, np.full(64, 0.5))
    assert wide["log_var_error"] == pytest.approx(0.09, abs=0.015)
    assert wide["spread_only_rel"] == pytest.approx(np.exp(0.045) - 1, abs=0.01)
    assert abs(wide["mean_only_rel"]) < 0.01
    # ln D_p skewed to the right (Gumbel, sd 0.6): the lognormal mean of its own log
    # moments falls short of the mean of D_p (by about 4 %; sampling error about 0.3 %)
    beta = 0.6 * np.sqrt(6) / np.pi
    g = np.exp(mu[:, None] + rng.gumbel(0.0, beta, (64, 64)))
    skew = damage_error_sources(g, np.log(g).mean(1), np.log(g).std(1, ddof=1))
    assert skew["shape_rel"] < -0.025
    # four replicates of a lognormal law (sd 0.5): no shape error; exp(ybar + s^2 / 2)
    # would read +3.2 % (the sampling error of 4,096 x 4 runs is 0.8 %)
    mu4 = rng.normal(9.0, 0.5, 4096)
    d4 = np.exp(mu4[:, None] + 0.5 * rng.standard_normal((4096, 4)))
    assert abs(damage_error_sources(d4, mu4, np.full(4096, 0.5))["shape_rel"]) < 0.015
    with pytest.raises(InputError, match="r >= 2"):
        damage_error_sources(d[:, :1], mu, sd)
    with pytest.raises(InputError, match="> 0"):
        damage_error_sources(-d, mu, sd)


def test_validation_leaves_out_levels_the_model_was_not_trained_on(runs, caplog):
    """A model of one lane validated on a DOE of both: the other lane's runs are left out
    with a warning, not an error after the validation DOE has run."""
    from surrogate import StressSurrogate
    from surrogate.validation import validation_report

    one = runs[runs["lane"].astype(int) == 0]
    m = StressSurrogate(hidden=(8,), epochs=3, random_state=1).fit(one)
    with caplog.at_level("WARNING", logger="bridgelife"):
        rep = validation_report(m, one, runs, baselines=False)
    assert rep["validation_left_out"] == {"lane": ["1"]}
    assert set(rep["validation"]) == {"lane_0"}
    n1 = int((runs["lane"].astype(int) == 1).sum())
    assert f"{n1} of {len(runs)} runs left out" in caplog.text
    assert rep["validation"]["lane_0"]["n_runs"] == len(one)
    both = validation_report(m, one, one, baselines=False)
    assert "validation_left_out" not in both
