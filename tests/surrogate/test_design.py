"""Design space, space-filling designs and replicate seeds."""

import numpy as np
import pytest
from scipy.special import betaincinv

import physics
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace, EdgeDensity, Variable, replicate_seed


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


# --- edge densities: (1 - w) U(0, 1) + w Beta(a, a) through the inverse CDF -------------


@pytest.mark.parametrize("w", [0.0, 0.3, 1.0])
def test_edge_density_cdf_is_the_arcsine_mixture(w):
    # a = 1/2: the Beta(1/2, 1/2) CDF is (2 / pi) arcsin(sqrt(u)) in closed form
    e = EdgeDensity(w, 0.5)
    u = np.linspace(0.0, 1.0, 101)
    closed = (1 - w) * u + w * (2 / np.pi) * np.arcsin(np.sqrt(u))
    np.testing.assert_allclose(e.cdf(u), closed, rtol=0, atol=1e-14)
    # the density is the CDF's derivative (central differences, O(h^2) ~ 1e-8 inside)
    x, h = np.linspace(0.05, 0.95, 19), 1e-5
    np.testing.assert_allclose(e.pdf(x), (e.cdf(x + h) - e.cdf(x - h)) / (2 * h), rtol=1e-7)


@pytest.mark.parametrize("w, a", [(0.5, 0.5), (0.25, 0.3), (1.0, 0.8)])
def test_edge_density_ppf_inverts_the_cdf(w, a):
    e = EdgeDensity(w, a)
    q = np.concatenate([[0.0, 1e-12, 0.5, 1 - 1e-12, 1.0], np.random.default_rng(3).random(200)])
    u = e.ppf(q)
    assert u[0] == 0.0 and u[-1 - 200] == 1.0 and np.all(np.diff(e.ppf(np.sort(q))) >= 0)
    # F(u) = q up to F's slope times u's float64 spacing (the CDF is steep at the ends)
    err = np.abs(e.cdf(u) - q)
    assert np.all(err <= 4e-16 + 4 * e.pdf(u) * np.maximum(np.spacing(u), 2.0**-100))
    if w == 1.0:  # the pure Beta(a, a): scipy's own inverse
        np.testing.assert_allclose(u, betaincinv(a, a, q), rtol=1e-12, atol=1e-300)
    # symmetric about 1/2, and denser at the ends than the uniform: P(u < 0.1) > 0.1
    np.testing.assert_allclose(e.ppf(1 - q), 1 - u, atol=1e-15)
    assert e.cdf(0.1) > 0.1


def _edge_space(quick, **edge):
    doe = DoeConfig.from_scenario(quick, **edge)
    return DesignSpace.from_scenario(quick, doe), doe


def test_edge_design_stays_stratified_and_in_the_box(quick):
    space, doe = _edge_space(quick, edge_weight=(("speed_mps", 0.5), ("log_phi_n0", 1.0)))
    edges = doe.edges
    n = 256
    a = space.design(n, 2, seed=5, edges=edges)
    b = space.design(n, 2, seed=5, edges=edges)
    c = space.design(n, 2, seed=6, edges=edges)
    assert a.equals(b) and not a.equals(c)  # reproducible from the seed
    u0 = space.design(n, 2, seed=5)  # uniform: the same Sobol' sample, unwarped
    for v in space.variables:
        if not v.categorical:
            assert a[v.name].between(v.low, v.high).all()
    pts, upts = a.drop_duplicates("point_id"), u0.drop_duplicates("point_id")
    for name in ("speed_mps", "log_phi_n0"):
        v = space.variable(name)
        q = edges[name].cdf(v.to_unit(pts[name].to_numpy()))
        # a scrambled Sobol' sample of 2^8 points has one point in each 1/256 of every
        # marginal; the inverse-CDF map keeps it: one in each equal-probability interval
        assert np.array_equal(np.sort(np.floor(q * n).astype(int)), np.arange(n))
        # denser toward the ends: the outer tenths hold more points than the uniform's
        tail = lambda x, v=v: np.mean(np.abs(v.to_unit(x) - 0.5) > 0.4)  # noqa: E731
        assert tail(pts[name].to_numpy()) > tail(upts[name].to_numpy()) + 0.1
    # inputs without an edge density are the uniform design's, value for value
    for name in ("penetration_um", "vehicle", "lane"):
        assert list(pts[name]) == list(upts[name])
    # the seeds follow the (warped) values, as for any design
    row = a.iloc[3]
    assert row.seed == replicate_seed(space.point_values(row), int(row.replicate), 5)


def test_edge_design_snaps_penetration_after_the_warp(quick):
    space, doe = _edge_space(quick, edge_weight=(("penetration_um", 0.5),))
    pen = space.variable("penetration_um")
    d = space.design(512, 1, seed=1, edges=doe.edges)
    grid = np.linspace(pen.low, pen.high, pen.n_steps)
    assert np.all(np.min(np.abs(d.penetration_um.to_numpy()[:, None] - grid), axis=1) < 1e-9)
    counts = d.penetration_um.value_counts()
    uniform = space.design(512, 1, seed=1).penetration_um.value_counts()
    assert counts[pen.high] > 1.5 * uniform[pen.high] and counts[pen.low] > 1.5 * uniform[pen.low]


def test_default_doe_has_no_edge_density(quick, quick_space):
    doe = DoeConfig.from_scenario(quick)
    assert doe.edge_weight == () and doe.edges == {}
    assert quick_space.design(64, 2, seed=3, edges=doe.edges).equals(
        quick_space.design(64, 2, seed=3)
    )
    # weight 0 is uniform too, and a mapping is accepted
    zero = DoeConfig(edge_weight={"speed_mps": 0.0})
    assert zero.edge_weight == (("speed_mps", 0.0),) and zero.edges == {}


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(edge_weight=(("speed_mps", 1.5),)), r"edge weight must be in \[0, 1\], got 1.5"),
        (dict(edge_weight=(("speed_mps", -0.1),)), r"edge weight must be in \[0, 1\]"),
        (dict(edge_weight=(("speed_mps", float("nan")),)), r"edge weight must be in \[0, 1\]"),
        (dict(edge_weight=(("speed_mps", True),)), "edge_weight of speed_mps must be a number"),
        (dict(edge_weight=(("vehicle", 0.5),)), r"\['vehicle'\] are not continuous inputs"),
        (dict(edge_weight=(("speed", 0.5),)), r"\['speed'\] are not continuous inputs"),
        (dict(edge_weight=(("speed_mps", 0.5), ("speed_mps", 0.2))), "names an input twice"),
        (dict(edge_weight=("speed_mps",)), r"must be \(input, weight\) pairs"),
        (dict(edge_shape=1.0), r"edge shape must be in \(0, 1\)"),
        (dict(edge_shape=0.0), r"edge shape must be in \(0, 1\)"),
        (dict(edge_shape="0.5"), "edge_shape must be a number"),
    ],
)
def test_bad_edge_density(kw, match):
    with pytest.raises(physics.InputError, match=match):
        DoeConfig(**kw)


def test_edge_density_of_an_input_the_doe_does_not_vary(quick):
    doe = DoeConfig.from_scenario(quick, edge_weight=(("bump_height_m", 0.5),))
    with pytest.raises(physics.InputError, match=r"names \['bump_height_m'\], which this DOE"):
        DesignSpace.from_scenario(quick, doe)
    space = DesignSpace.from_scenario(quick, DoeConfig.from_scenario(quick))
    with pytest.raises(physics.InputError, match="'vehicle': the input is categorical"):
        space.design(8, 1, edges={"vehicle": EdgeDensity(0.5)})


def test_doe_section_edge_keys_are_strict(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        "[doe]\nedge_weight = { speed_mps = 0.5, penetration_um = 0.25 }\nedge_shape = 0.4\n"
    )
    doe = DoeConfig.from_scenario(physics.load_scenario(f))
    assert doe.edge_weight == (("penetration_um", 0.25), ("speed_mps", 0.5))
    assert doe.edges["speed_mps"] == EdgeDensity(0.5, 0.4)
    for text, match in [
        ("edge_weight = 0.5", r"\[doe\] edge_weight must be dict"),
        ("edge_weight = { speed_mps = true }", r"\[doe\] edge_weight values must be numbers"),
        ("edge_weight = { speed_mps = 2.0 }", r"\[doe\] edge weight must be in \[0, 1\]"),
        ("edge_weight = { lane = 0.5 }", r"\[doe\] edge_weight: \['lane'\] are not continuous"),
        ("edge_shape = 1.5", r"\[doe\] edge shape must be in \(0, 1\)"),
        ("edge_shape = true", r"\[doe\] edge_shape must be int/float"),
    ]:
        f.write_text(f"[doe]\n{text}\n")
        with pytest.raises(physics.ConfigError, match=match):
            DoeConfig.from_scenario(physics.load_scenario(f))


def test_edge_inputs_are_the_models_continuous_inputs():
    from surrogate.config import _EDGE_INPUTS
    from surrogate.model import CONTINUOUS_INPUTS, OPTIONAL_INPUTS

    assert set(_EDGE_INPUTS) == set(CONTINUOUS_INPUTS) | set(OPTIONAL_INPUTS)
