"""Bridge FE model against closed forms and independent hand calculations."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import physics
from physics.structure.fe import dof_index
from physics.structure.section import Plate, PlateGirder, composite_section


def test_beam_frequencies_match_closed_form(test_beam):
    # Hermite elements with consistent mass converge as h^4 and from above (Rayleigh-Ritz):
    # with 40 elements the error of mode k is measured at 2.6e-8 k^4 (2.6e-4 for mode 10);
    # tolerance 5e-8 k^4, and never below the exact value
    k = np.arange(1, 11)
    rel = test_beam.modal.frequencies_hz[:10] / test_beam.natural_frequencies_hz(10) - 1
    assert np.all(rel > 0), rel
    assert np.all(rel < 5e-8 * k**4), rel / k**4


def _strip_section(girder, deck_width, deck_t, n_ratio, n_per_part=20000):
    """Independent section properties by midpoint integration over thin strips."""
    bf, w, tf = girder.bottom_flange, girder.web, girder.top_flange
    parts = [
        (0.0, bf.thickness_m, bf.width_m),
        (bf.thickness_m, bf.thickness_m + w.width_m, w.thickness_m),
        (bf.thickness_m + w.width_m, girder.depth_m, tf.width_m),
    ]
    if deck_t > 0:
        parts.append((girder.depth_m, girder.depth_m + deck_t, deck_width / n_ratio))
    z, dz, b = [], [], []
    for lo, hi, width in parts:
        h = (hi - lo) / n_per_part
        z.append(lo + (np.arange(n_per_part) + 0.5) * h)
        dz.append(np.full(n_per_part, h))
        b.append(np.full(n_per_part, width))
    z, dz, b = map(np.concatenate, (z, dz, b))
    area = np.sum(b * dz)
    zc = np.sum(b * z * dz) / area
    inertia = np.sum(b * (z - zc) ** 2 * dz)
    return area, zc, inertia


@pytest.mark.parametrize("deck_t", [0.0, 0.2])
def test_composite_section_matches_strip_integration(deck_t):
    g = PlateGirder(Plate(0.3, 0.02, "tf"), Plate(1.2, 0.012, "w"), Plate(0.4, 0.025, "bf"))
    sec = composite_section(g, deck_width_m=2.4, deck_thickness_m=deck_t, modular_ratio=8.0)
    a, zc, i = _strip_section(g, 2.4, deck_t, 8.0)
    # midpoint rule, 2e4 strips a plate: relative error ~1e-9; 1e-6 leaves margin
    assert_allclose([sec.area_m2, sec.neutral_axis_m, sec.inertia_m4], [a, zc, i], rtol=1e-6)


def test_steel_only_area_by_hand():
    g = physics.GirderBridge().girder
    sec = composite_section(g, deck_width_m=1.0, deck_thickness_m=0.0, modular_ratio=8.0)
    assert_allclose(sec.steel_area_m2, 0.3 * 0.02 + 1.2 * 0.012 + 0.4 * 0.025, rtol=1e-12)


def _midspan_point_loads(bridge, loads):
    spec = bridge.spec
    f = np.zeros(spec.n_dof)
    mid = spec.n_elements // 2
    for g, p in enumerate(loads):
        f[dof_index(spec, g, mid, 0)] = -p
    u = bridge.modal.static_displacement(f)
    return -u[:, mid, 0]  # downward deflection


def test_equal_girders_under_equal_loads_deflect_as_simple_beams():
    # overhang = s/2 makes every effective width equal, so every girder is the same;
    # equal loads then leave the deck members unstrained: delta = P L^3 / (48 EI) exactly
    b = physics.GirderBridge(overhang_m=1.2, n_elements=24)
    p = 100e3
    delta = _midspan_point_loads(b, [p] * 5)
    ei = b.spec.ei_nm2[0]
    assert_allclose(delta, p * 24.0**3 / (48 * ei), rtol=1e-8)
    # and the detail's stress is M c / I with M = P L / 4
    sec = b.sections[b.modal.details[0].girder]
    sigma = b.static_stress_mpa(np.full((1, 5), 12.0), b.girder_y_m[None, :], np.full((1, 5), p))
    assert_allclose(sigma[0, 0], p * 24 / 4 * sec.neutral_axis_m / sec.inertia_m4 / 1e6, rtol=1e-8)


def test_rigid_deck_distributes_by_courbon():
    # Very stiff transverse members and no girder torsion: the section stays straight and
    # girder reactions follow Courbon, R_g = P/n (1 + n e y_g / sum y^2); the residual
    # deck flexibility (factor 1e5) leaves < 0.1 % difference.
    b = physics.GirderBridge(
        overhang_m=1.2, n_elements=24, transverse_stiffness_factor=1e5, torsion_factor=0.0
    )
    p = 100e3
    delta = _midspan_point_loads(b, [p, 0, 0, 0, 0])
    y = b.girder_y_m
    r = p / 5 * (1 + 5 * y[0] * y / np.sum(y**2))
    expect = r * 24.0**3 / (48 * b.spec.ei_nm2[0])
    assert_allclose(delta, expect, rtol=1e-3, atol=1e-3 * expect.max())


def test_default_bridge_modes_and_detail(paper_bridge):
    mm = paper_bridge.modal
    f = mm.frequencies_hz
    assert mm.n_modes >= 10 and np.all(np.diff(f) >= 0)
    # first mode: the composite girders' bending, close to a simple beam of the summed EI and mass
    spec = paper_bridge.spec
    f_beam = np.pi / (2 * 24.0**2) * np.sqrt(spec.ei_nm2.sum() / spec.mass_kg_m.sum())
    assert_allclose(f[0], f_beam, rtol=0.02)
    # a truck in lane 0 (y < 0) loads an interior girder on that side most
    assert mm.details[0].girder == 1


def test_bad_bridge_inputs_name_the_value():
    with pytest.raises(physics.InputError, match="span_m"):
        physics.GirderBridge(span_m=-1.0)
    with pytest.raises(physics.InputError, match="lanes"):
        physics.GirderBridge(n_lanes=4)
    with pytest.raises(physics.InputError, match="bottom_flange corroded"):
        physics.GirderBridge().girder.thinned({"bottom_flange": 0.025})
    with pytest.raises(physics.InputError, match="EI"):
        physics.Beam(span=10.0, EI=float("nan"), mass_per_length=1.0)


def _assemble_by_element_loop(spec):
    """Independent assembly: dense matrices, one element at a time (no index arrays)."""
    from physics.structure.fe import _rod, _rod_mass, hermite_mass, hermite_stiffness

    n = spec.n_dof
    k, m = np.zeros((n, n)), np.zeros((n, n))

    def add(dofs, ke, me=None):
        for a, i in enumerate(dofs):
            for b, j in enumerate(dofs):
                k[i, j] += ke[a, b]
                if me is not None:
                    m[i, j] += me[a, b]

    le = spec.element_length_m
    for g in range(spec.n_girders):
        for e in range(spec.n_elements):
            d = [dof_index(spec, g, e, 0), dof_index(spec, g, e, 1)]
            d += [dof_index(spec, g, e + 1, 0), dof_index(spec, g, e + 1, 1)]
            add(d, hermite_stiffness(spec.ei_nm2[g], le), hermite_mass(spec.mass_kg_m[g], le))
            add(
                [dof_index(spec, g, e, 2), dof_index(spec, g, e + 1, 2)],
                _rod(spec.gj_nm2[g], le), _rod_mass(spec.polar_mass_kgm[g], le),
            )  # fmt: skip
    for node in range(spec.n_nodes):
        trib = le / 2 if node in (0, spec.n_elements) else le
        for g in range(spec.n_girders - 1):
            s = float(spec.girder_y_m[g + 1] - spec.girder_y_m[g])
            d = [dof_index(spec, g, node, 0), dof_index(spec, g, node, 2)]
            d += [dof_index(spec, g + 1, node, 0), dof_index(spec, g + 1, node, 2)]
            add(d, hermite_stiffness(spec.deck_ei_nm * trib, s))
            add([dof_index(spec, g, node, 1), dof_index(spec, g + 1, node, 1)],
                _rod(spec.deck_gj_nm * trib, s))  # fmt: skip
    return k, m


@pytest.mark.parametrize(
    "kw", [{}, {"n_girders": 3, "span_m": 30.0, "n_lanes": 1}, {"n_elements": 7, "span_m": 12.0}]
)
def test_assembly_equals_an_element_by_element_loop(kw):
    from physics.structure.fe import assemble

    spec = physics.GirderBridge(**kw).spec
    k, m = assemble(spec)
    k_ref, m_ref = _assemble_by_element_loop(spec)
    # the same terms summed in the same order: the same bits (a dense loop adds its zeros
    # to entries that are zero, and x + 0.0 is x)
    assert_array_equal(k.toarray(), k_ref)
    assert_array_equal(m.toarray(), m_ref)


@pytest.mark.parametrize(
    "kw, fewer, n_modes",
    [({"cutoff_hz": 15.0}, True, 10), ({}, False, 10), ({"span_m": 60.0}, False, 30)],
)
def test_modal_model_keeps_the_modes_below_the_cut_off_and_at_least_min_modes(
    kw, fewer, n_modes
):
    import scipy.linalg as sla

    from physics.structure.fe import assemble

    b = physics.GirderBridge(**kw)
    mm = b.modal
    k, m = assemble(b.spec)
    free = mm._free
    lam = sla.eigh(k[free][:, free].toarray(), m[free][:, free].toarray(), eigvals_only=True)
    f_all = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    below = int(np.sum(f_all <= b.cutoff_hz))
    assert mm.n_modes == max(below, b.min_modes)
    # a full solve (another LAPACK path) agrees to 8e-9 on the lowest, closely spaced modes
    assert_allclose(mm.frequencies_hz, f_all[: mm.n_modes], rtol=1e-7)
    # 15 Hz: fewer than min_modes below it (modes above it kept); 24 m: 10; 60 m: 30
    assert (below < b.min_modes) == fewer
    assert mm.n_modes == n_modes


def test_inertia_count_of_modes_below_a_frequency_equals_a_full_solve():
    """The modal build picks its one eigen-solve by Sylvester's inertia of K - sigma M."""
    import scipy.linalg as sla

    from physics.structure.fe import assemble
    from physics.structure.modal import _n_below

    b = physics.GirderBridge(n_elements=12)
    k, m = assemble(b.spec)
    free = b.modal._free
    kd, md = k[free][:, free].toarray(), m[free][:, free].toarray()
    lam = sla.eigh(kd, md, eigvals_only=True)
    for sigma in (0.5 * lam[0], *(0.5 * (lam[i] + lam[i + 1]) for i in (0, 3, 9, 40)), 2 * lam[-1]):
        assert _n_below(kd, md, sigma) == int(np.sum(lam < sigma))
    # a zero diagonal makes dsytrf take 2x2 pivots: eigenvalues -2, -1, 1 and 3
    kz = np.array([[0.0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0.5, 2.5], [0, 0, 2.5, 0.5]])
    assert _n_below(kz, np.eye(4), 0.0) == 2
    assert _n_below(kz, np.eye(4), 1.5) == 3
