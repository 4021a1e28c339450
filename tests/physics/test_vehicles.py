"""Vehicle models against hand equilibrium and eigen-solutions assembled here.

The mass, stiffness and damping matrices below are written out in this file from
``physics/data/vehicles.toml`` (kinematic rows of each body, spring and tyre), not
through :mod:`physics.vehicles`; the body positions come from hand statics.
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

import physics

G = 9.81
DATA = tomllib.loads(
    (Path(__file__).resolve().parents[2] / "physics" / "data" / "vehicles.toml").read_text()
)


def _hs20_hand_geometry(d):
    """CG positions (m behind the front axle) from moments, and the axle loads (N)."""
    m_ax = np.array(d["axle_mass"])
    total = G * (m_ax.sum() + d["tractor_mass"] + d["trailer_mass"])
    nominal = np.array(d["nominal_axle_load"])
    p = nominal / nominal.sum() * total  # the HS20 ratio 35.6 : 142.3 : 142.3
    s1, s2 = d["axle_spacing"]
    x3, x5 = s1 + s2, s1 - d["fifth_wheel_ahead_of_drive_axle"]
    on_susp = p - m_ax * G  # what each axle's suspension carries
    w_r, w_t = d["trailer_mass"] * G, d["tractor_mass"] * G
    # trailer: moments about the kingpin; tractor: moments about axle 1
    x_r = x5 + on_susp[2] * (x3 - x5) / w_r
    king = w_r - on_susp[2]
    x_t = (on_susp[1] * s1 - king * x5) / w_t
    return p, [0.0, s1, x3], x5, x_t, x_r


def _hs20_matrices(d):
    """M, K (suspension + tyres), C (suspension + tyres), 11 DOFs in the model's order:
    tractor z, pitch, roll; trailer pitch, roll; axle 1-3 (z, roll)."""
    _, xs, x5, x_t, x_r = _hs20_hand_geometry(d)
    n = 11
    half = d["gauge"] / 2

    def row(**kw):
        r = np.zeros(n)
        for i, v in kw.items():
            r[int(i[1:])] += v
        return r

    def tractor(x, y):  # up displacement of a tractor point; nose-up pitch raises x < x_t
        return row(d0=1.0, d1=-(x - x_t), d2=y)

    def trailer(x, y):  # the trailer hangs on the fifth wheel
        return tractor(x5, 0.0) + row(d3=-(x - x5), d4=y)

    m = np.zeros((n, n))
    for mass, r in [(d["tractor_mass"], tractor(x_t, 0.0)), (d["trailer_mass"], trailer(x_r, 0.0))]:
        m += mass * np.outer(r, r)
    m[1, 1] += d["tractor_pitch_inertia"]
    m[2, 2] += d["tractor_roll_inertia"]
    m[3, 3] += d["trailer_pitch_inertia"]
    m[4, 4] += d["trailer_roll_inertia"]
    k = np.zeros((n, n))
    c = np.zeros((n, n))
    for i in range(3):
        z, ro = 5 + 2 * i, 6 + 2 * i
        m[z, z] += d["axle_mass"][i]
        m[ro, ro] += d["axle_mass"][i] * half**2  # two wheel masses at half the gauge
        body = tractor if i < 2 else trailer
        for y in (-half, half):
            ax = np.zeros(n)
            ax[z], ax[ro] = 1.0, y
            rel = ax - body(xs[i], y)
            k += d["suspension_stiffness"][i] * np.outer(rel, rel)
            c += d["suspension_damping"][i] * np.outer(rel, rel)
            k += d["tyre_stiffness"][i] * np.outer(ax, ax)
            c += d["tyre_damping"][i] * np.outer(ax, ax)
    return m, k, c


def _two_axle_matrices(d):
    """M, K, C of the 7-DOF two-axle truck (body z, pitch, roll; axles z, roll), its body
    CG position and the axle loads."""
    loads = np.array(d["axle_load"])
    body = loads - G * np.array(d["axle_mass"])
    m_b = body.sum() / G
    x_cg = body[1] * d["wheelbase"] / body.sum()  # moments about the front axle
    n, half = 7, d["gauge"] / 2
    m = np.diag(
        [
            m_b,
            m_b * d["pitch_radius_of_gyration"] ** 2,
            m_b * d["roll_radius_of_gyration"] ** 2,
            d["axle_mass"][0],
            d["axle_mass"][0] * half**2,
            d["axle_mass"][1],
            d["axle_mass"][1] * half**2,
        ]
    )
    k = np.zeros((n, n))
    c = np.zeros((n, n))
    for i, x in enumerate([0.0, d["wheelbase"]]):
        for y in (-half, half):
            ax = np.zeros(n)
            ax[3 + 2 * i], ax[4 + 2 * i] = 1.0, y
            rel = ax - np.array([1.0, -(x - x_cg), y, 0, 0, 0, 0])
            k += d["suspension_stiffness"][i] * np.outer(rel, rel)
            c += d["suspension_damping"][i] * np.outer(rel, rel)
            k += d["tyre_stiffness"][i] * np.outer(ax, ax)
            c += d["tyre_damping"][i] * np.outer(ax, ax)
    return m, k, c, loads


def _freqs(k, m):
    return np.sqrt(sla.eigh(k, m, eigvals_only=True)) / (2 * np.pi)


def _axle_loads(v):
    """Static load per axle (wheels at the same x summed), front to rear."""
    xs = np.unique(v.wheel_x_m)
    return np.array([v.static_load[v.wheel_x_m == x].sum() for x in xs])


def test_hs20_static_axle_loads_follow_hand_equilibrium(hs20):
    d = DATA["hs20"]
    p, xs, *_ = _hs20_hand_geometry(d)
    # the model's loads come from solving its springs under gravity; equilibrium and the
    # nominal ratio are met to round-off (1e-9 relative)
    assert_allclose(_axle_loads(hs20), p, rtol=1e-9)
    assert_allclose(_axle_loads(hs20) / p.sum(), [35.6 / 320.2, 142.3 / 320.2, 142.3 / 320.2])
    assert_allclose(np.unique(hs20.wheel_x_m), xs, rtol=0, atol=1e-12)
    # left and right wheels of each axle carry the same load (the truck is symmetric)
    for x in xs:
        lr = hs20.static_load[hs20.wheel_x_m == x]
        assert_allclose(lr, lr.mean(), rtol=1e-9)


def test_hs20_matrices_and_frequencies_match_an_independent_assembly(hs20):
    m, k, c = _hs20_matrices(DATA["hs20"])
    # same matrices to round-off, so the same eigen-solution
    assert_allclose(hs20.mass, m, rtol=1e-10, atol=1e-8 * np.abs(m).max())
    assert_allclose(hs20.rigid_ground_stiffness(), k, rtol=1e-10, atol=1e-8 * np.abs(k).max())
    assert_allclose(hs20.rigid_ground_damping(), c, rtol=1e-10, atol=1e-8 * np.abs(c).max())
    assert_allclose(hs20.frequencies_hz(), _freqs(k, m), rtol=1e-8)


def test_two_axle_static_loads_and_frequencies():
    v = physics.TwoAxleTruck()
    m, k, c, loads = _two_axle_matrices(DATA["two_axle"])
    assert_allclose(_axle_loads(v), loads, rtol=1e-9)
    assert_allclose(v.mass, m, rtol=1e-10, atol=1e-8 * np.abs(m).max())
    assert_allclose(v.rigid_ground_stiffness(), k, rtol=1e-10, atol=1e-8 * np.abs(k).max())
    assert_allclose(v.rigid_ground_damping(), c, rtol=1e-10, atol=1e-8 * np.abs(c).max())
    assert_allclose(v.frequencies_hz(), _freqs(k, m), rtol=1e-8)


def test_quarter_car_branch_by_hand():
    mb, ma, ks, cs, kt, ct = 4000.0, 500.0, 4.0e5, 1.0e4, 1.75e6, 3.0e3
    v = physics.SprungMass(mb, ks, cs, axle_mass=ma, tyre_stiffness=kt, tyre_damping=ct)
    assert v.name == "quarter_car" and v.n_dof == 2 and v.n_wheels == 1
    assert_allclose(v.static_load, [(mb + ma) * G], rtol=1e-12)
    # omega^2 are the roots of mb ma w^4 - (ks ma + (ks + kt) mb) w^2 + ks kt = 0
    b = ks * ma + (ks + kt) * mb
    disc = np.sqrt(b**2 - 4 * mb * ma * ks * kt)
    w2 = np.array([(b - disc), (b + disc)]) / (2 * mb * ma)
    assert_allclose(v.frequencies_hz(), np.sqrt(w2) / (2 * np.pi), rtol=1e-12)
    assert_allclose(v.rigid_ground_damping(), [[cs, -cs], [-cs, cs + ct]], rtol=1e-12)
    # the tyre acts on the axle, the suspension between body and axle
    assert_allclose(v.wheel_map, [[0.0, 1.0]])
    # equilibrium on a raised road: both masses rise by the elevation
    assert_allclose(v.equilibrium_on(np.array([0.01])), [0.01, 0.01], rtol=1e-12)
    one = physics.SprungMass(mb, ks, cs)
    assert_allclose(one.frequencies_hz(), [np.sqrt(ks / mb) / (2 * np.pi)], rtol=1e-12)
    assert_allclose(one.static_load, [mb * G], rtol=1e-12)
    with pytest.raises(physics.InputError, match="tyre_stiffness"):
        physics.SprungMass(mb, ks, axle_mass=ma)


@pytest.mark.parametrize("track, match", [([0, 1, 0, 1, 0, 5], "wheel_track 5 must be"),
                                          ([0, 1, 0, 1, 0, -1], "wheel_track -1 must be"),
                                          ([0, 1], "shape \\(2,\\)")])  # fmt: skip
def test_a_wheel_track_other_than_left_or_right_is_refused(track, match):
    """The solver indexes the road grids by track without bounds checks: a track of 5 read
    another crossing's road (or beyond the array)."""
    import dataclasses

    with pytest.raises(physics.InputError, match=match):
        dataclasses.replace(physics.HS20Truck(), wheel_track=np.array(track))
