"""Antithetic roads: the negated random profile of a seed, and the linear response to it."""

import numpy as np
import pytest

import physics
from physics.road import realise_batch

BUMP = physics.Bump(x_m=2.0, height_m=0.02, length_m=0.5)


def _pair(**kw):
    return (
        physics.RoadProfile(seed=11, **kw),
        physics.RoadProfile(seed=11, antithetic=True, **kw),
    )


@pytest.mark.parametrize("coherence", [1.0, 0.5])
def test_antithetic_realisation_is_the_negated_profile_bit_for_bit(coherence):
    plain, anti = (p.realise(-5.0, 60.0) for p in _pair(phi_n0=16e-6, coherence=coherence))
    assert np.any(plain.r != 0)
    assert np.array_equal(plain.r[0], plain.r[1]) == (coherence == 1.0)  # two draws below 1
    np.testing.assert_array_equal(anti.r, -plain.r)
    np.testing.assert_array_equal(anti.dr, -plain.dr)
    # the stored harmonics are the seed's; the direct sum of the antithetic realisation is
    # the negated one (exact: negation commutes with every step) and matches its grid
    np.testing.assert_array_equal(anti.phases, plain.phases)
    np.testing.assert_array_equal(anti.amplitudes, plain.amplitudes)
    xs = anti.x_m[::97]
    (er, edr), (pr, pdr) = anti.elevation(xs), plain.elevation(xs)
    np.testing.assert_array_equal(er, -pr)
    np.testing.assert_array_equal(edr, -pdr)
    np.testing.assert_allclose(er, anti.r[:, ::97], rtol=0, atol=1e-12)  # FFT = direct sum


@pytest.mark.parametrize("coherence", [1.0, 0.5])
def test_bumps_are_added_unchanged_to_the_negated_profile(coherence):
    plain, anti = (
        p.realise(-5.0, 60.0) for p in _pair(phi_n0=16e-6, coherence=coherence, bumps=(BUMP,))
    )
    base = physics.RoadProfile(phi_n0=16e-6, coherence=coherence, seed=11).realise(-5.0, 60.0)
    rb, db = BUMP.elevation(base.x_m)
    assert rb.max() > 0.019
    # the grid is (random tracks) + bump, in that order: exact against the bump-free road
    np.testing.assert_array_equal(plain.r, base.r + rb)
    np.testing.assert_array_equal(anti.r, -base.r + rb)
    np.testing.assert_array_equal(anti.dr, -base.dr + db)
    # anti - bump == -(plain - bump), to the round-off of adding the bump and taking it off
    np.testing.assert_allclose(anti.r - rb, -(plain.r - rb), rtol=0, atol=1e-17)
    er, _ = anti.elevation(anti.x_m[::53])
    np.testing.assert_allclose(er, anti.r[:, ::53], rtol=0, atol=1e-12)


def test_a_mixed_batch_gives_each_road_what_it_gives_alone(monkeypatch):
    # plain and antithetic roads of several coherences, bands and bumps, interleaved and
    # across FFT blocks (two roads a block): every row is bit for bit the road drawn alone
    import physics.road as road_mod

    monkeypatch.setattr(road_mod, "_FFT_BLOCK", 2)
    base = [
        dict(phi_n0=16e-6, seed=1),
        dict(phi_n0=20e-6, coherence=0.4, seed=2),
        dict(phi_n0=4e-6, bumps=(BUMP,), seed=4),
        dict(phi_n0=4e-6, n_max=2.0, coherence=0.0, seed=5),
        dict(phi_n0=0.0, seed=6),
    ]
    profiles = [physics.RoadProfile(**kw, antithetic=a) for kw in base for a in (True, False)]
    profiles = profiles[1:] + profiles[:1]  # an antithetic road last, a plain one first
    for order in (list(range(len(profiles))), list(range(len(profiles)))[::-1]):
        ps = [profiles[i] for i in order]
        x, r, dr = realise_batch(ps, [None] * len(ps), -4.0, 50.0)
        for m, p in enumerate(ps):
            one = p.realise(-4.0, 50.0)
            np.testing.assert_array_equal(r[m], one.r)
            np.testing.assert_array_equal(dr[m], one.dr)
    # and in the batch, the pair of one seed is the negated pair
    x, r, dr = realise_batch(list(_pair(phi_n0=20e-6, coherence=0.4)), [None, None], 0.0, 30.0)
    np.testing.assert_array_equal(r[1], -r[0])
    np.testing.assert_array_equal(dr[1], -dr[0])


@pytest.mark.parametrize("bad", [1, 0, "yes", None, np.True_, 1.0])
def test_antithetic_must_be_a_bool(bad):
    with pytest.raises(physics.InputError, match=r"^antithetic must be True or False, got ") as e:
        physics.RoadProfile(phi_n0=4e-6, antithetic=bad)
    assert "\n" not in str(e.value) and repr(bad) in str(e.value)


def test_road_config_passes_antithetic_through():
    cfg = physics.RoadConfig(bump_height_m=0.01)
    p = cfg.profile(span_m=20.0, phi_n0=4e-6, seed=3, antithetic=True)
    assert p.antithetic is True and p.seed == 3 and p.bumps
    assert cfg.profile(span_m=20.0, phi_n0=4e-6, seed=3).antithetic is False
    with pytest.raises(physics.ConfigError, match=r"^\[road\] antithetic must be True or False"):
        cfg.profile(span_m=20.0, phi_n0=4e-6, antithetic="no")


def test_linear_response_plain_plus_antithetic_is_twice_the_flat_road(paper_bridge, hs20):
    # With every tyre in contact the coupled vehicle-bridge system is linear: the stress is
    # the response to gravity (the flat road's) plus a part linear in the road profile
    # (the tyres see k r + c v dr/dx). The antithetic road negates that part, so
    # stress(plain) + stress(antithetic) = 2 stress(flat) up to round-off: measured
    # 4.3e-14 MPa (coherence 1) and 3.6e-14 MPa (0.5) on a 22 MPa peak whose road part is
    # 0.8 and 1.8 MPa; tolerance 1e-11 MPa (some 250 times that, 1e-11 of the road part; a
    # road not negated, or negated in elevation only, misses by a good part of an MPa).
    for coherence in (1.0, 0.5):
        plain, anti = _pair(phi_n0=2e-6, coherence=coherence)
        cs = physics.simulate_batch(
            paper_bridge, [hs20] * 3, [plain, anti, physics.RoadProfile.flat()], [20.0] * 3
        )
        assert min(c.min_tyre_force_n for c in cs) > 1e3  # no lift-off: the system is linear
        s_plain, s_anti, s_flat = (c.stress for c in cs)
        assert s_plain.shape == s_anti.shape == s_flat.shape
        assert np.abs(s_plain - s_flat).max() > 0.3  # the road's part is not negligible
        dev = np.abs(s_plain + s_anti - 2.0 * s_flat).max()
        assert dev < 1e-11, (coherence, dev)
        # the single-crossing API agrees
        one = physics.simulate(paper_bridge, hs20, anti, 20.0)
        np.testing.assert_array_equal(one.stress, s_anti)
