"""Traffic volume, growth and sampling."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate

import physics
from physics.traffic import SpeedDistribution, Traffic, trucks_between


def test_trucks_closed_form_matches_quadrature_and_no_growth_limit():
    exact, _ = integrate.quad(lambda t: 365 * 800 * 1.03**t, 5, 20)
    assert_allclose(trucks_between(800, 0.03, 5, 20), exact, rtol=1e-10)
    assert trucks_between(800, 0.0, 0, 10) == 365 * 800 * 10
    assert_allclose(trucks_between(800, 1e-9, 0, 10), 365 * 800 * 10, rtol=1e-8)


def test_sampling_follows_mix_lanes_and_truncated_speeds(rng):
    t = Traffic(
        adtt_per_lane=(300.0, 100.0),
        mix={"hs20": 0.7, "two_axle": 0.3},
        speed=SpeedDistribution("normal", 20.0, 5.0, 12.0, 26.0),
    )
    d = t.sample_crossings(20000, rng)
    # binomial standard errors: sqrt(p (1 - p) / n) ~ 0.003; 4 sigma
    assert abs(np.mean(d["vehicle"] == "hs20") - 0.7) < 0.013
    assert abs(np.mean(d["lane"] == 0) - 0.75) < 0.013
    assert d["speed_mps"].min() >= 12.0 and d["speed_mps"].max() <= 26.0
    assert_allclose(d["speed_mps"].mean(), t.speed.frozen().mean(), rtol=0.005)


def test_lognormal_speed_truncated():
    s = SpeedDistribution("lognormal", 20.0, 4.0, 10.0, 30.0)
    x = s.sample(5000, np.random.default_rng(0))
    assert x.min() >= 10.0 and x.max() <= 30.0
    assert abs(x.mean() - s.frozen().mean()) < 4 * x.std() / np.sqrt(x.size)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(mix={"hs20": 0.5}), "sum to 1"),
        (dict(mix={"tank": 1.0}), "unknown vehicle 'tank'"),
        (dict(adtt_per_lane=(-1.0, 10.0)), "adtt_per_lane"),
        (dict(growth_rate=-1.5), "growth_rate"),
    ],
)
def test_bad_traffic(kw, match):
    with pytest.raises(physics.InputError, match=match):
        Traffic(**kw)


def test_bad_years():
    with pytest.raises(physics.InputError, match="t1_years must be >= t0_years"):
        trucks_between(100, 0.0, 10, 5)
    with pytest.raises(physics.InputError, match="t0_years"):
        trucks_between(100, 0.0, -1, 5)
