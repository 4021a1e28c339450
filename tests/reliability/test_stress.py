"""Stress sources: speed quadrature, mix and lane weights, tables, lognormal and histogram."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate

from physics.errors import InputError
from physics.traffic import SpeedDistribution
from reliability.load import block_loads
from reliability.stress import (
    HistogramStress,
    LognormalStress,
    SurrogateStress,
    speed_quadrature,
)

from ._fakes import AnalyticSurrogate, scenario


@pytest.mark.parametrize(
    "speed",
    [
        SpeedDistribution("uniform", low=12.0, high=28.0),
        SpeedDistribution("normal", mean=20.0, std=3.0, low=10.0, high=30.0),
        SpeedDistribution("lognormal", mean=22.0, std=4.0, low=10.0, high=35.0),
    ],
)
def test_speed_quadrature_integrates_against_the_truncated_density(speed):
    v, w = speed_quadrature(speed, 16)
    fr = speed.frozen()
    base = fr.base if hasattr(fr, "base") else fr
    z = base.cdf(speed.high) - base.cdf(speed.low)

    def f(x):
        return np.exp(0.1 * x) * (1 + 0.01 * (x - 20) ** 2)

    exact = integrate.quad(
        lambda x: f(x) * base.pdf(x) / z, speed.low, speed.high, epsabs=0, epsrel=1e-12
    )[0]
    # 16-node Gauss-Legendre on a smooth integrand over a 2-6 sigma window: ~1e-9
    assert_allclose(w @ f(v), exact, rtol=1e-8)
    assert_allclose(w.sum(), 1.0, rtol=1e-14)


def test_surrogate_table_is_the_mix_lane_speed_average():
    sc = scenario(
        traffic={
            "adtt_per_lane": [1000.0, 500.0],
            "growth_rate": 0.0,
            "mix": {"hs20": 0.7, "two_axle": 0.3},
            "speed": {"kind": "uniform", "low": 12.0, "high": 28.0},
        }
    )
    model = AnalyticSurrogate()
    src = SurrogateStress(model, sc.traffic, speed_nodes=16, penetration_nodes=9)
    loads = block_loads(sc, src)
    phi = loads.phi_n0[2]
    pen = np.array([[0.0, 137.0, 2999.0]])

    # the exact average by adaptive quadrature, independent of the table
    def avg(p):
        tot = 0.0
        for veh, pv in (("hs20", 0.7), ("two_axle", 0.3)):
            for lane, pl in ((0, 2 / 3), (1, 1 / 3)):
                tot += (
                    pv
                    * pl
                    * integrate.quad(
                        lambda v, veh=veh, lane=lane: (
                            AnalyticSurrogate.exact(v, np.log(phi), p, veh, lane) / 16.0
                        ),
                        12.0,
                        28.0,
                    )[0]
                )
        return tot

    d, nc, n_out = loads.table.evaluate(np.repeat(pen, loads.n_blocks, 0).T[:, : loads.n_blocks])
    d = d[:, 2]
    # ln E[D_p] = 3 ln(1 + C/5000) + const: linear interpolation of ln d over steps of
    # h = 375 um errs by at most h^2 max|(ln d)''| / 8 = h^2 3 / 5000^2 / 8 (1.7e-3)
    bound = 375.0**2 * 3 / 5000.0**2 / 8
    assert_allclose(d, [avg(p) for p in pen[0]], rtol=bound)
    assert not np.allclose(d[1], avg(137.0), rtol=1e-6)  # the bound is not slack by 1000x
    assert_allclose(d[0], avg(0.0), rtol=1e-9)  # a grid node: only quadrature error
    assert_allclose(nc[0, 2], 0.7 * 1.8 + 0.3 * 1.1, rtol=1e-12)
    assert n_out == 0


def test_penetration_outside_the_box_is_extrapolated_and_counted():
    sc = scenario()
    src = SurrogateStress(AnalyticSurrogate(pen_high=1000.0), sc.traffic, penetration_nodes=5)
    loads = block_loads(sc, src)
    pen = np.full((4, loads.n_blocks), 500.0)
    pen[0, :3] = 5000.0
    pen[1, 0] = -1.0
    d, _, n_out = loads.table.evaluate(pen)
    assert n_out == 4
    # beyond the box ln d continues linearly with the end slope: continuous at the edge,
    # and increasing like the model's last interval
    edge = loads.table.evaluate(np.full((1, loads.n_blocks), 1000.0))[0][0, 0]
    just = loads.table.evaluate(np.full((1, loads.n_blocks), 1000.001))[0][0, 0]
    assert_allclose(just, edge, rtol=1e-5)  # 1e-3 um past the edge, slope ~5e-4 per um
    g = loads.table.pen_grid_um
    slope = (loads.table.log_d[0, -1] - loads.table.log_d[0, -2]) / (g[-1] - g[-2])
    assert_allclose(np.log(d[0, 0]), np.log(edge) + slope * 4000.0, rtol=1e-12)
    # ln N_c continues linearly with the end slope (positive, unlike a linear N_c)
    _, nc, _ = loads.table.evaluate(pen)
    n_end, step = loads.table.n_cycles[0], g[1] - g[0]
    for row, t, e, s in (
        (0, 4000.0 / step, -1, n_end[-1] - n_end[-2]),
        (1, -1.0 / step, 0, n_end[1] - n_end[0]),
    ):
        assert_allclose(nc[row, 0], n_end[e] * np.exp(s / n_end[e] * t), rtol=1e-12)
    assert np.all(nc > 0)


def test_cycles_are_c1_at_the_grid_ends():
    # a kink in N_c at the grid's end is a kink in the Chaboche limit state (alpha from
    # S_eq = e (d / N_c)^(1/m)): FORM's design point sat on it and alternated for
    # max_iter iterations. One-sided slopes across each end agree to O(h / step).
    import torch

    from reliability.stress import PerTruckTable

    grid = np.linspace(0.0, 1000.0, 5)
    nc = np.vstack([1.5 + grid / 1000.0, 2.5 - (grid / 1000.0) ** 2])  # rising, falling
    tab = PerTruckTable(grid, np.zeros_like(nc), nc, np.zeros(2))
    h = 1e-3  # um
    for edge in (grid[0], grid[-1]):
        c = [tab.evaluate(torch.full((1, 2), edge + d, dtype=torch.float64))[1] for d in (-h, 0, h)]
        left, right = ((c[1] - c[0]) / h).numpy(), ((c[2] - c[1]) / h).numpy()
        assert np.all(np.abs(left) > 1e-4)
        assert_allclose(right, left, rtol=1e-4)
        assert np.all(np.asarray(tab.evaluate(np.full((1, 2), edge + 1e5))[1]) > 0)


def test_lognormal_source_damage_per_truck():
    s = LognormalStress(median_mpa=20.0, cov=0.3, cycles_per_truck=1.5, m=3.0)
    z2 = np.log1p(0.09)
    # E[S^3] of a lognormal: median^3 exp(9 zeta^2 / 2)
    tab = s.table(range(4))
    assert_allclose(np.exp(tab.log_d), 1.5 * 20.0**3 * np.exp(4.5 * z2), rtol=1e-13)
    assert_allclose(s.equivalent_mpa**3, 20.0**3 * np.exp(4.5 * z2), rtol=1e-13)


def test_histogram_source_damage_per_truck():
    h = HistogramStress((10.0, 20.0, 40.0), (5000, 2000, 100), duration_days=7.0, adtt0=1000.0)
    tab = h.table(range(2))
    expect = (5000 * 1e3 + 2000 * 8e3 + 100 * 64e3) / 7000.0
    assert_allclose(np.exp(tab.log_d[:, 0]), expect, rtol=1e-13)
    assert_allclose(tab.n_cycles[:, 0], 7100 / 7000.0, rtol=1e-13)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"ranges_mpa": (10.0, 20.0), "counts": (1.0,)}, "equal-length"),
        ({"ranges_mpa": (-1.0,), "counts": (1.0,)}, "ranges_mpa must be > 0"),
        ({"ranges_mpa": (10.0,), "counts": (0.0,)}, "counts"),
    ],
)
def test_bad_histograms(kw, match):
    with pytest.raises(InputError, match=match):
        HistogramStress(**kw, duration_days=1.0, adtt0=1.0)


def test_surrogate_without_the_scenarios_vehicles_is_refused():
    sc = scenario()
    model = AnalyticSurrogate()
    model.bounds_["vehicle"] = ("hs20",)
    with pytest.raises(InputError, match="two_axle"):
        SurrogateStress(model, sc.traffic)


def test_passage_scatter_uses_the_trained_spread_not_the_calibrated_one():
    # a model with calibrate_spread reports c sigma as log_damage_std (intervals of single
    # runs); the scatter between passages is the trained spread sigma alone
    class Calibrated(AnalyticSurrogate):
        spread_scale_ = 1.5

        def predict_distribution(self, X):
            out = super().predict_distribution(X)
            out["log_damage_std"] *= self.spread_scale_
            return out

    sc = scenario()
    plain = block_loads(sc, SurrogateStress(AnalyticSurrogate(), sc.traffic, speed_nodes=8))
    cal = block_loads(sc, SurrogateStress(Calibrated(), sc.traffic, speed_nodes=8))
    assert_allclose(cal.table.cv_passage, plain.table.cv_passage, rtol=1e-12)
    assert_allclose(cal.table.log_d, plain.table.log_d, rtol=1e-12)
    assert np.all(plain.table.cv_passage > 0.1)
