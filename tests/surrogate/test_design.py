"""Design space, space-filling designs and replicate seeds."""

import numpy as np
import pytest

import physics
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace, Variable, replicate_seed


def test_bounds_come_from_the_scenario(quick):
    # without [doe] ranges: the traffic's speed support and twice the end-of-life penetration
    space = DesignSpace.from_scenario(quick, DoeConfig())
    sp = space.variable("speed_mps")
    assert (sp.low, sp.high) == (quick.traffic.speed.low, quick.traffic.speed.high)
    pen = space.variable("penetration_um")
    c_end = quick.deterioration.corrosion.penetration_um(quick.deterioration.service_life_years)
    assert pen.low == 0.0 and np.isclose(pen.high, 2 * c_end)
    assert space.variable("vehicle").levels == ("hs20", "two_axle")


def test_doe_ranges_override_the_scenario(quick, quick_space):
    doe = DoeConfig.from_scenario(quick)
    assert doe.speed_range_mps is not None and doe.penetration_range_um is not None
    sp, pen = quick_space.variable("speed_mps"), quick_space.variable("penetration_um")
    assert (sp.low, sp.high) == tuple(doe.speed_range_mps)
    assert (pen.low, pen.high) == tuple(doe.penetration_range_um)


@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_design_is_deterministic_and_inside_bounds(quick_space, method):
    a = quick_space.design(32, 3, method=method, seed=5)
    b = quick_space.design(32, 3, method=method, seed=5)
    c = quick_space.design(32, 3, method=method, seed=6)
    assert a.equals(b) and not a.equals(c)
    assert len(a) == 96 and a.groupby("point_id").size().eq(3).all()
    for v in quick_space.variables:
        if not v.categorical:
            assert a[v.name].between(v.low, v.high).all()
    # each replicate of a point has its own seed; seeds depend on the values, not the row
    assert a.seed.nunique() == 96
    row = a.iloc[4]
    assert row.seed == replicate_seed(quick_space.point_values(row), int(row.replicate), 5)
    # space filling: Sobol points cover every eighth of the speed range
    hist = np.histogram(
        a.drop_duplicates("point_id").speed_mps,
        bins=8,
        range=(quick_space.variable("speed_mps").low, quick_space.variable("speed_mps").high),
    )[0]
    assert hist.min() >= 2


def test_corrosion_levels_snap(quick_space):
    d = quick_space.design(64, 1, seed=1)
    pen = quick_space.variable("penetration_um")
    assert d.penetration_um.nunique() <= pen.n_steps
    grid = np.linspace(pen.low, pen.high, pen.n_steps)
    assert np.all(np.min(np.abs(d.penetration_um.to_numpy()[:, None] - grid), axis=1) < 1e-9)


def test_unit_round_trip(quick_space):
    d = quick_space.design(16, 1, seed=2)
    u = quick_space.to_unit(d)
    back = quick_space.from_unit(u)
    np.testing.assert_allclose(back.speed_mps, d.speed_mps, rtol=1e-12)
    assert list(back.vehicle) == list(d.vehicle)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(speed_range_mps=(30.0, 10.0)), "min > max"),
        (dict(phi_n0_range=(0.0, 1e-4)), "phi_n0_range must be > 0"),
        (dict(n_points=0), "n_points"),
        (dict(method="grid"), "method"),
    ],
)
def test_bad_doe_config(kw, match):
    with pytest.raises(physics.InputError, match=match):
        DoeConfig(**kw)


def test_bad_variables(quick_space):
    with pytest.raises(physics.InputError, match="min > max"):
        Variable("speed_mps", 30.0, 10.0)
    with pytest.raises(physics.InputError, match="unknown design variable 'colour'"):
        quick_space.variable("colour")
    with pytest.raises(physics.InputError, match="duplicate"):
        DesignSpace((Variable("a"), Variable("a")))


def test_doe_section_is_strict(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[doe]\nn_points = 8\nspeeds = [1, 2]\n")
    sc = physics.load_scenario(f)
    with pytest.raises(physics.ConfigError, match=r"\[doe\] unknown key\(s\) \['speeds'\]"):
        DoeConfig.from_scenario(sc)
    f.write_text("[doe]\nspeed_range_mps = [30.0, 10.0]\n")
    with pytest.raises(physics.ConfigError, match="min > max"):
        DoeConfig.from_scenario(physics.load_scenario(f))
