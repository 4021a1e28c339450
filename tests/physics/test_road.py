"""Road profiles: PSD of Eq. (4), classes, bumps, coherence."""

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import welch

import physics
from physics.road import realise_batch


def test_welch_psd_matches_phi_over_the_band():
    # 40 independent 600 m profiles; the band-integrated Welch PSD (= variance in the band)
    # is compared with the integral of phi(n) in octave bands. The tolerance is 3 standard
    # errors of the mean over the seeds, so it tightens with more seeds and cannot be loose.
    p = physics.RoadProfile(phi_n0=32e-6)
    dx = 0.05
    edges = np.array([0.04, 0.08, 0.16, 0.32, 0.64, 1.28, 2.5])
    per_seed = []
    truth = None
    for seed in range(40):
        rr = p.realise(0.0, 600.0, dx_m=dx, rng=np.random.default_rng(seed))
        f, pxx = welch(rr.r[0], fs=1 / dx, nperseg=4096, window="hann")
        band = [
            np.trapezoid(pxx[(f >= a) & (f < b)], f[(f >= a) & (f < b)])
            for a, b in zip(edges[:-1], edges[1:], strict=True)
        ]
        per_seed.append(band)
        if truth is None:  # Eq. (4), phi(n) = phi(n0) (n / n0)^-2, under the same quadrature
            phi = 32e-6 * (np.maximum(f, 1e-9) * 2 * np.pi) ** -2.0
            truth = np.array(
                [
                    np.trapezoid(phi[(f >= a) & (f < b)], f[(f >= a) & (f < b)])
                    for a, b in zip(edges[:-1], edges[1:], strict=True)
                ]
            )
    per_seed = np.array(per_seed)
    mean, sem = per_seed.mean(0), per_seed.std(0, ddof=1) / np.sqrt(len(per_seed))
    # 3 standard errors, plus 2 % for the Hann window's leakage on a steep spectrum
    assert np.all(np.abs(mean - truth) < 3 * sem + 0.02 * truth), (mean / truth, sem / truth)


def test_variance_equals_sum_of_harmonic_powers():
    rr = physics.RoadProfile(phi_n0=8e-6).realise(0.0, 500.0, rng=np.random.default_rng(1))
    # each harmonic a cos(.) contributes a^2 / 2 over the profile period; the grid covers
    # 2/3 of it, so the sample variance scatters: 10 % is ~4 sigma for ~900 harmonics
    assert_allclose(rr.r[0].var(), np.sum(rr.amplitudes**2) / 2, rtol=0.1)


def test_psd_is_eq_4():
    # phi(n) = phi(n0) (n / n0)^-2 with n0 = 1 / (2 pi) cycle/m
    p = physics.RoadProfile(phi_n0=8e-6)
    n = np.array([1 / (2 * np.pi), 1 / np.pi, 0.01, 3.0])
    assert_allclose(p.psd(n), 8e-6 / (2 * np.pi * n) ** 2, rtol=1e-14)


def test_classes_and_lookup():
    assert physics.phi_n0_of_class("good") == 4e-6
    assert physics.road_class_of(4e-6) == "good"
    assert physics.road_class_of(1e-3) == "very poor"
    assert physics.RoadProfile.from_class("Very_Good").phi_n0 == 1e-6
    with pytest.raises(physics.InputError, match="unknown road class 'bumpy'"):
        physics.RoadProfile.from_class("bumpy")
    with pytest.raises(physics.InputError, match="phi_n0"):
        physics.RoadProfile(phi_n0=-1e-6)


def test_tracks_identical_or_partially_coherent():
    same = physics.RoadProfile(phi_n0=8e-6, coherence=1.0).realise(
        0, 300, rng=np.random.default_rng(2)
    )
    assert_allclose(same.r[0], same.r[1], rtol=0, atol=0)
    # with the same phases, coherence c mixes the left track with the independent draw
    # (coherence 0) exactly: r_R(c) = c r_L + sqrt(1 - c^2) r_R(0), to round-off
    c = 0.5
    part, indep = (
        physics.RoadProfile(phi_n0=8e-6, coherence=cc).realise(0, 300, rng=np.random.default_rng(2))
        for cc in (c, 0.0)
    )
    assert_allclose(part.r[0], indep.r[0], rtol=0, atol=0)
    scale = np.abs(part.r).max()
    assert_allclose(part.r[1], c * part.r[0] + np.sqrt(1 - c * c) * indep.r[1], atol=1e-12 * scale)
    assert_allclose(
        part.dr[1],
        c * part.dr[0] + np.sqrt(1 - c * c) * indep.dr[1],
        atol=1e-12 * np.abs(part.dr).max(),
    )
    # and the direct sum mixes the same way
    r, _ = part.elevation(part.x_m[::50])
    assert_allclose(r, part.r[:, ::50], atol=1e-10 * scale)
    # the mixed track keeps the PSD and the correlation is c: over 20 seeds (measured mean
    # rho 0.501, variance ratio 1.010) within 3 standard errors of the mean (0.04 and 0.075);
    # c^2 = 0.25 would be far outside
    rho, ratio = [], []
    for seed in range(20):
        rr = physics.RoadProfile(phi_n0=8e-6, coherence=c).realise(
            0, 2000, dx_m=0.05, rng=np.random.default_rng(seed)
        )
        rho.append(np.corrcoef(rr.r[0], rr.r[1])[0, 1])
        ratio.append(rr.r[1].var() / rr.r[0].var())
    assert abs(np.mean(rho) - c) < 0.04, np.mean(rho)
    assert abs(np.mean(ratio) - 1.0) < 0.075, np.mean(ratio)


def test_bump_shape_and_grid_matches_direct_sum():
    bump = physics.Bump(x_m=0.0, height_m=0.03, length_m=0.5)
    p = physics.RoadProfile(phi_n0=4e-6, bumps=(bump,), seed=5)
    rr = p.realise(-10.0, 40.0)
    r, dr = rr.elevation(rr.x_m[::37])
    assert_allclose(r, rr.r[:, ::37], atol=1e-12)
    assert_allclose(dr, rr.dr[:, ::37], atol=1e-10)
    flat = physics.RoadProfile(bumps=(bump,)).realise(-1.0, 2.0, dx_m=0.01)
    assert_allclose(flat.r[0].max(), 0.03, rtol=1e-3)
    assert flat.r[0][flat.x_m < 0].max() == 0.0


def test_grid_too_coarse_for_band_is_refused():
    with pytest.raises(physics.InputError, match="dx_m"):
        physics.RoadProfile(phi_n0=4e-6).realise(0, 10, dx_m=0.2)


def _mixed_profiles():
    bump = physics.Bump(x_m=3.0, height_m=0.02, length_m=0.5)
    return [
        physics.RoadProfile.from_class("good", seed=1),
        physics.RoadProfile(phi_n0=20e-6, coherence=0.4, seed=2),
        physics.RoadProfile.flat(),
        physics.RoadProfile(phi_n0=4e-6, bumps=(bump,), seed=4),
        physics.RoadProfile(phi_n0=4e-6, n_max=2.0, coherence=0.0, seed=5),
        physics.RoadProfile.from_class("good", seed=6),
        physics.RoadProfile(phi_n0=50e-6, coherence=0.9, seed=7),
    ]


def test_a_road_in_a_batch_equals_it_alone(monkeypatch):
    # one seed, one road: each row of the batched inverse FFT is bit for bit the road drawn
    # alone, whatever the other roads (coherence, bumps, band, flat) and its place among
    # them, also across the FFT blocks (two roads a block here)
    import physics.road as road_mod

    monkeypatch.setattr(road_mod, "_FFT_BLOCK", 2)
    profiles = _mixed_profiles()
    for order in (list(range(len(profiles))), list(range(len(profiles)))[::-1]):
        ps = [profiles[i] for i in order]
        rngs = [np.random.default_rng(10 + i) for i in order]
        out = np.full((len(ps), 2, 2600), 7.0)
        x, r, dr = physics.road.realise_batch(ps, rngs, -4.0, 50.0, out_r=out, out_dr=out.copy())
        assert np.shares_memory(r, out) and np.all(out[:, :, x.size :] == 7.0)
        for m, i in enumerate(order):
            one = profiles[i].realise(-4.0, 50.0, rng=np.random.default_rng(10 + i))
            np.testing.assert_array_equal(x, one.x_m)
            np.testing.assert_array_equal(r[m], one.r)
            np.testing.assert_array_equal(dr[m], one.dr)
            # and the grid is the direct sum of Eq. (3) (the FFT is exact, to round-off)
            er, _ = one.elevation(one.x_m[::301])
            assert_allclose(r[m][:, ::301], er, atol=1e-12)


def test_realise_batch_refuses_mismatched_arguments():
    ps = _mixed_profiles()[:2]
    with pytest.raises(physics.InputError, match="2 profiles but 1 generators"):
        physics.road.realise_batch(ps, [np.random.default_rng(0)], 0.0, 10.0)
    with pytest.raises(physics.InputError, match="out_r must have shape"):
        physics.road.realise_batch(
            ps, [np.random.default_rng(0)] * 2, 0.0, 10.0, out_r=np.zeros((2, 2, 10))
        )


@pytest.mark.parametrize(
    "call, what",
    [
        (lambda R, g: realise_batch([], [], 0.0, 10.0), "at least one road"),
        (lambda R, g: realise_batch([R], [5], 0.0, 10.0), "rngs[0] must be a numpy Generator"),
        (lambda R, g: realise_batch([3], [None], 0.0, 10.0), "profiles[0] must be a RoadProfile"),
        (lambda R, g: realise_batch([R], g, 0.0, 10.0), "must be sequences"),
        (
            lambda R, g: realise_batch([R], [g], 0.0, 10.0, out_r=np.zeros((1, 2, 600), int)),
            "out_r must be a C-contiguous float64",
        ),
        (
            lambda R, g: (
                (a := np.zeros((1, 2, 600))) is not None
                and realise_batch([R], [g], 0.0, 10.0, out_r=a, out_dr=a)
            ),
            "must not share memory",
        ),
        (lambda R, g: realise_batch([R], [g], float("nan"), 10.0), "x_start_m must be finite"),
        (lambda R, g: R.realise(0.0, 1e12), "more than"),
        (lambda R, g: R.realise(0.0, 10.0, rng=5), "rng must be a numpy Generator"),
    ],
)
def test_realise_batch_refuses_bad_input_by_name(call, what):
    R = physics.RoadProfile.from_class("good", seed=1)
    with pytest.raises(physics.InputError, match=re.escape(what)):
        call(R, np.random.default_rng(1))
