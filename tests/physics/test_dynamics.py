"""Coupled solver against closed-form and independent high-accuracy references."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import physics

L, EI, MU = 20.0, 1.0e10, 1.0e4


def fryba_midspan(t, speed, load, n_terms=200):
    """Frýba (1972), eq. (1.26): undamped simply supported beam under a moving constant
    force, deflection (down positive) at midspan while the force is on the beam."""
    w = np.zeros_like(t)
    for k in range(1, n_terms + 1):
        omega = (k * np.pi / L) ** 2 * np.sqrt(EI / MU)
        big = k * np.pi * speed / L
        w += (
            2
            * load
            / (MU * L)
            / (omega**2 - big**2)
            * (np.sin(big * t) - big / omega * np.sin(omega * t))
            * np.sin(k * np.pi / 2)
        )
    return w


@pytest.mark.parametrize("speed", [5.0, 60.0])
def test_moving_force_matches_fryba(test_beam, speed):
    load = 300e3
    c = physics.simulate(
        test_beam,
        physics.MovingForce(load),
        physics.RoadProfile.flat(),
        speed,
        approach_m=0.0,
        tail_s=0.0,
        keep_modal=True,
    )
    on = c.front_axle_x <= L
    ref = fryba_midspan(c.time[on], speed, load)
    got = -c.displacement(L / 2, girder=0)[on]
    # 40 Hermite elements, 10 modes + residual-flexibility correction, RK4 at 20 steps per
    # period of mode 10: measured 1.5e-6 (5 m/s) and 2.9e-6 (60 m/s) of the peak against
    # 200 terms of the series; tolerance 2e-5 (without the correction the error is 1e-4)
    err = np.max(np.abs(got - ref)) / np.max(np.abs(ref))
    assert err < 2e-5, err


def mode_acceleration_moment(t, speed, load, n_modes):
    """Midspan bending moment (sagging positive) of the same problem by the mode-acceleration
    method, in closed form: the exact static moment of the force at x = v t plus the dynamic
    part of the first ``n_modes`` terms of Frýba's series (each term minus its static part)."""
    a = speed * t
    m = load * np.where(a <= L / 2, a, L - a) / 2
    for k in range(1, n_modes + 1):
        omega = (k * np.pi / L) ** 2 * np.sqrt(EI / MU)
        big = k * np.pi * speed / L
        dyn = big**2 / omega**2 * np.sin(big * t) - big / omega * np.sin(omega * t)
        amp = EI * (k * np.pi / L) ** 2 * 2 * load / (MU * L) / (omega**2 - big**2)
        m += amp * dyn * np.sin(k * np.pi / 2)
    return m


@pytest.mark.parametrize(("n_modes", "tol"), [(2, 3e-5), (10, 5e-5)])
def test_moving_force_midspan_stress_is_exact_static_plus_kept_modes(n_modes, tol):
    # The detail stress is the midspan moment (section modulus 1 m^3: MPa = MN m). With the
    # kernel's residual-flexibility correction it must equal the exact static moment plus
    # the dynamic part of the kept modes. Measured 4e-6 (2 modes) and 1.3e-5 (10 modes) of
    # the peak, from the FE curvature of the modes with 200 elements; tolerances 3e-5 and
    # 5e-5. Within one element of the detail the Hermite curvature cannot follow the kink
    # of the moment under the load (0.2 % there), so those instants are left out. Without
    # the correction the error is the static part of the truncated modes (> 1 %); the
    # dynamic part of the truncated modes (what the method neglects) is 4.6e-3 with 2 modes
    # and 1.7e-4 with 10 (the full 400-term series is checked against it below).
    beam = physics.Beam(span=L, EI=EI, mass_per_length=MU, n_elements=200, n_modes=n_modes)
    speed, load = 20.0, 300e3
    c = physics.simulate(
        beam,
        physics.MovingForce(load),
        physics.RoadProfile.flat(),
        speed,
        approach_m=0.0,
        tail_s=0.0,
    )
    x = c.front_axle_x
    sel = (x <= L) & (np.abs(x - L / 2) > beam.spec.element_length_m)
    ref = mode_acceleration_moment(c.time[sel], speed, load, n_modes) / 1e6
    err = np.max(np.abs(c.stress[sel, 0] - ref)) / np.max(np.abs(ref))
    assert err < tol, err
    full = mode_acceleration_moment(c.time[sel], speed, load, 400) / 1e6
    trunc = np.max(np.abs(c.stress[sel, 0] - full)) / np.max(np.abs(full))
    assert trunc < {2: 6e-3, 10: 3e-4}[n_modes], trunc


def _sprung_mass_reference(speed, mv, kv, cv, n_modes=40, g=9.81):
    """Independent model: analytic sine modes of the beam and the oscillator, solve_ivp."""
    k = np.arange(1, n_modes + 1)
    om = (k * np.pi / L) ** 2 * np.sqrt(EI / MU)
    mk = MU * L / 2

    def rhs(t, y):
        q, qd, z, zd = y[:n_modes], y[n_modes : 2 * n_modes], y[-2], y[-1]
        x = speed * t
        phi = np.sin(k * np.pi * x / L)
        dphi = k * np.pi / L * np.cos(k * np.pi * x / L)
        w, wd = phi @ q, phi @ qd + speed * (dphi @ q)
        p = mv * g + kv * (w - z) + cv * (wd - zd)
        return np.concatenate([qd, -(om**2) * q - phi * p / mk, [zd, (p - mv * g) / mv]])

    t_end = L / speed
    sol = solve_ivp(
        rhs,
        (0, t_end),
        np.zeros(2 * n_modes + 2),
        method="DOP853",
        rtol=1e-10,
        atol=1e-13,
        dense_output=True,
    )

    def midspan(t):
        y = sol.sol(t)
        return np.sin(k * np.pi / 2) @ y[:n_modes]

    def force(t):
        y = sol.sol(t)
        x = speed * t
        phi = np.sin(np.outer(k, x) * np.pi / L)
        dphi = (k * np.pi / L)[:, None] * np.cos(np.outer(k, x) * np.pi / L)
        w = np.sum(phi * y[:n_modes], axis=0)
        wd = np.sum(phi * y[n_modes : 2 * n_modes], axis=0) + speed * np.sum(
            dphi * y[:n_modes], axis=0
        )
        return mv * g + kv * (w - y[-2]) + cv * (wd - y[-1])

    return midspan, force


def test_moving_sprung_mass_matches_independent_reference(test_beam):
    mv = 0.1 * MU * L
    f1 = np.pi / (2 * L**2) * np.sqrt(EI / MU)
    kv = mv * (2 * np.pi * f1) ** 2
    cv = 2 * 0.05 * np.sqrt(kv * mv)
    speed = 25.0
    c = physics.simulate(
        test_beam,
        physics.SprungMass(mv, kv, cv),
        physics.RoadProfile.flat(),
        speed,
        approach_m=0.0,
        tail_s=0.0,
        keep_modal=True,
    )
    on = c.front_axle_x <= L
    n_kept = test_beam.modal.n_modes
    assert n_kept == 10
    # like for like (10 analytic modes): only the FE modes and RK4 differ. Measured 1.4e-6
    # of the peak deflection (kept modes) and 3e-6 of the static force; tolerances 1e-5, 2e-5
    midspan, force = _sprung_mass_reference(speed, mv, kv, cv, n_modes=n_kept)
    modal_only = c.modal @ test_beam.modal.point_fields(0, L / 2)[0]
    ref = midspan(c.time[on])
    assert np.max(np.abs(modal_only[on] - ref)) < 1e-5 * np.max(np.abs(ref))
    pref = force(c.time[on])
    assert np.max(np.abs(c.tyre_force[on, 0] - pref)) < 2e-5 * mv * 9.81
    # against 40 analytic modes: the code's dynamics miss the truncated modes' deflection
    # under the wheel (the static correction restores them in the output). Measured 4.7e-5
    # (deflection with the correction) and 4.9e-5 (force); tolerance 2e-4
    midspan, force = _sprung_mass_reference(speed, mv, kv, cv, n_modes=40)
    ref = midspan(c.time[on])
    got = c.displacement(L / 2, girder=0)[on]
    assert np.max(np.abs(got - ref)) < 2e-4 * np.max(np.abs(ref))
    pref = force(c.time[on])
    assert np.max(np.abs(c.tyre_force[on, 0] - pref)) < 2e-4 * mv * 9.81
    # the oscillator is genuinely dynamic here: its force departs from static by > 5 %
    assert np.max(np.abs(pref - mv * 9.81)) > 0.05 * mv * 9.81


def test_rk4_converges_at_fourth_order():
    # smooth case: sprung mass starting at the support, flat road, compared while on the span
    beam = physics.Beam(span=L, EI=EI, mass_per_length=MU, n_elements=40, n_modes=6)
    mv, kv = 0.1 * MU * L, 2.0e7
    veh = physics.SprungMass(mv, kv, 1e4)
    speed = 20.0
    base = 4e-4  # coarse enough that the error dominates round-off, fine enough to be asymptotic
    runs = {}
    for f in (1, 2, 4, 16):
        c = physics.simulate(
            beam, veh, physics.RoadProfile.flat(), speed, dt=base / f, approach_m=0.0, tail_s=0.0
        )
        runs[f] = c
    n = int(0.9 * L / speed / base)  # common times t = i * base
    ref = runs[16].stress[: 16 * n + 1 : 16, 0]
    err = [np.max(np.abs(runs[f].stress[: f * n + 1 : f, 0] - ref)) for f in (1, 2, 4)]
    rates = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    # theory 4; the observed rate is between 3.6 and 4.4 for both halvings
    print(err, rates)
    assert np.all((rates > 3.6) & (rates < 4.4)), rates


def test_lift_off_over_a_tall_bump(paper_bridge, hs20):
    road = physics.RoadProfile(phi_n0=0.0, bumps=(physics.Bump(0.0, 0.08, 0.4),))
    c = physics.simulate(paper_bridge, hs20, road, 25.0)
    assert c.tyre_force.min() == 0.0  # some tyre leaves the road
    assert np.all(c.tyre_force >= 0.0)  # and no tyre ever pulls on it
    airborne = np.mean(c.tyre_force == 0.0, axis=0)
    assert airborne.max() < 0.1  # briefly: under 10 % of the crossing for any wheel
    # on a smooth road without the bump, no lift-off
    c0 = physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 25.0)
    assert c0.tyre_force.min() > 0.5 * hs20.static_load.min()


def test_flat_road_crawl_reproduces_static_stress(paper_bridge, hs20):
    # at crawl speed on a flat road the dynamic peak approaches the static one: measured
    # 2e-5 at 1 m/s (the quasi-static dynamic effect grows as the speed); tolerance 2e-4
    c = physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 1.0, approach_m=20.0)
    assert_allclose(c.peak_stress[0], c.static_peak_stress[0], rtol=2e-4)


def test_batch_equals_one_at_a_time(paper_bridge, hs20):
    two = physics.TwoAxleTruck()
    roads = [
        physics.RoadProfile.from_class(k, seed=s)
        for k, s in [("good", 1), ("average", 2), ("poor", 3), ("good", 4)]
    ]
    speeds = [12.0, 18.0, 25.0, 30.0]
    vehs = [hs20, two, hs20, hs20]
    batch = physics.simulate_batch(paper_bridge, vehs, roads, speeds, lane=[0, 1, 0, 1])
    for i in range(4):
        one = physics.simulate(paper_bridge, vehs[i], roads[i], speeds[i], lane=[0, 1, 0, 1][i])
        assert_allclose(batch[i].stress, one.stress, rtol=1e-12, atol=1e-12)
        assert batch[i].s_re == one.s_re


def test_summaries_equal_full_crossings_and_compiled_rainflow_equals_library(paper_bridge, hs20):
    rng = np.random.default_rng(3)
    n = 9
    roads = [physics.RoadProfile.from_class("poor", seed=int(s)) for s in rng.integers(0, 999, n)]
    speeds = rng.uniform(8.0, 32.0, n)
    vehs = [hs20 if k % 3 else physics.TwoAxleTruck() for k in range(n)]
    full = physics.simulate_batch(paper_bridge, vehs, roads, speeds)
    for chunk in (1, 4, 256):  # chunking changes nothing
        df = physics.simulate_summaries(paper_bridge, vehs, roads, speeds, chunk_size=chunk)
        assert list(df.vehicle) == [v.name for v in vehs]
        # compiled batch rainflow (physics.fatigue._rainflow) vs the rainflow library via Crossing
        assert_allclose(df.s_re_mpa, [c.s_re for c in full], rtol=1e-12)
        assert_allclose(df.n_cycles, [c.n_cycles for c in full], rtol=0)
        assert_allclose(df.peak_stress_mpa, [c.peak_stress[0] for c in full], rtol=1e-12)
        assert_allclose(df.daf, [c.daf[0] for c in full], rtol=1e-12)
        assert_allclose(df.min_tyre_force_kn * 1e3, [c.tyre_force.min() for c in full], rtol=1e-12)


@pytest.mark.parametrize("threads", ["one", "parallel"])
def test_compiled_rainflow_equals_library_on_random_histories(threads, monkeypatch):
    from physics.fatigue import _rainflow
    from physics.fatigue._rainflow import batch_sre
    from physics.fatigue.cycles import equivalent_stress_range, rainflow_cycles

    # small batches run on one thread; the parallel driver must count the same
    monkeypatch.setattr(_rainflow, "PARALLEL_MIN_SAMPLES", 0 if threads == "parallel" else 10**12)

    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=(40, 2000)), axis=1)
    x[3, 100:200] = x[3, 100]  # a plateau
    lengths = np.full(40, 2000)
    lengths[5] = 700  # a shorter history in the same batch
    for weight, policy in [(0.5, "half"), (1.0, "full"), (0.0, "ignore")]:
        s, n = batch_sre(x, lengths, 3.0, 1.0, 0.0, weight)
        for b in range(40):
            r, c = rainflow_cycles(x[b, : lengths[b]], half_cycles=policy)
            s_ref, n_ref = equivalent_stress_range(r, c, m=3.0, cutoff_mpa=1.0)
            assert_allclose(s[b], s_ref, rtol=1e-12)
            assert n[b] == n_ref


def test_summary_max_range_is_the_largest_rainflow_range(paper_bridge, hs20):
    road = physics.RoadProfile.from_class("average", seed=4)
    df = physics.simulate_summaries(paper_bridge, hs20, road, [18.0])
    c = physics.simulate(paper_bridge, hs20, road, 18.0)
    r, _ = c.cycles()
    assert_allclose(df.max_range_mpa[0], r.max(), rtol=1e-12)


def test_a_crossing_gives_the_same_numbers_alone_and_anywhere_in_a_mixed_batch(paper_bridge, hs20):
    # one seed, one road, one result: the batched set-up (roads drawn together, shared
    # wheel lines, stacked equilibria) must not let crossings see each other or their order
    two = physics.TwoAxleTruck()
    bump = (physics.Bump(x_m=8.0, height_m=0.015, length_m=0.6),)
    roads = [
        physics.RoadProfile.from_class("good", seed=11),
        physics.RoadProfile.from_class("average", coherence=0.5, seed=12),
        physics.RoadProfile.flat(),
        physics.RoadProfile.from_class("good", bumps=bump, seed=14),
        physics.RoadProfile.from_class("very good", coherence=0.0, seed=15),
    ]
    vehs = [hs20, two, hs20, two, hs20]
    speeds = np.array([12.0, 17.0, 21.0, 26.0, 29.0])
    lanes, offs = [0, 1, 1, 0, 1], [0.0, 0.3, -0.2, 0.0, 0.1]
    batch = physics.simulate_batch(
        paper_bridge, vehs, roads, speeds, lane=lanes, lateral_offset_m=offs
    )
    rev = physics.simulate_batch(
        paper_bridge, vehs[::-1], roads[::-1], speeds[::-1], lane=lanes[::-1],
        lateral_offset_m=offs[::-1],
    )  # fmt: skip
    for i in range(len(roads)):
        one = physics.simulate(
            paper_bridge, vehs[i], roads[i], speeds[i], lane=lanes[i], lateral_offset_m=offs[i]
        )
        for c in (batch[i], rev[-1 - i]):
            np.testing.assert_array_equal(c.stress, one.stress)
            np.testing.assert_array_equal(c.tyre_force, one.tyre_force)
            assert c.min_tyre_force_n == one.min_tyre_force_n


def test_a_generator_shared_by_roads_feeds_them_in_crossing_order(paper_bridge):
    # vehicles of different lengths get roads of different margins; the roads are still
    # drawn in crossing order, so crossing 1 draws second here as in a batch of two
    long_, short = physics.HS20Truck(axle_spacing=[4.27, 24.0]), physics.HS20Truck()
    from physics.dynamics.solver import ROAD_MARGIN_M

    assert long_.length_m + 5.0 > ROAD_MARGIN_M > short.length_m + 5.0  # two margins
    roads = [physics.RoadProfile(phi_n0=16e-6, seed=s) for s in range(4)]
    four = physics.simulate_batch(
        paper_bridge, [long_, short, long_, short], roads, [20.0] * 4,
        rng=[np.random.default_rng(3)] * 4,
    )  # fmt: skip
    g = np.random.default_rng(3)
    two = physics.simulate_batch(paper_bridge, [long_, short], roads[:2], [20.0] * 2, rng=[g] * 2)
    np.testing.assert_array_equal(four[1].stress, two[1].stress)
