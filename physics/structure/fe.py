"""Finite-element matrices of a beam grillage (Hambly, *Bridge Deck Behaviour*, 2nd ed., 1991).

Every node carries three DOFs, all in metres or dimensionless slopes:
``w`` (vertical displacement, up positive), ``w_x = dw/dx`` and ``w_y = dw/dy``.
Longitudinal members (girders, along x) use cubic Hermite bending in (w, w_x)
and linear St Venant torsion in the twist w_y; transverse members (deck strips
between adjacent girders, along y) use Hermite bending in (w, w_y) and torsion
in w_x. Matrices are assembled with :mod:`scipy.sparse`. A single girder is the
same code with the twist DOFs removed (an Euler–Bernoulli beam).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = [
    "GrillageSpec",
    "hermite_stiffness",
    "hermite_mass",
    "hermite",
    "assemble",
    "dof_index",
]


@dataclass(frozen=True)
class GrillageSpec:
    """Geometry and stiffness of a simply supported grillage.

    Attributes
    ----------
    span_m : span length L.
    n_elements : girder elements along the span (equal length).
    girder_y_m : array (n_girders,) lateral positions, increasing.
    ei_nm2, gj_nm2 : arrays (n_girders,) bending and torsional rigidity of each girder.
    mass_kg_m : array (n_girders,) mass per length carried by each girder (steel + deck).
    polar_mass_kgm : array (n_girders,) rotary inertia per length about the girder axis.
    deck_ei_nm : transverse bending rigidity of the deck per unit length of span (N·m²/m).
    deck_gj_nm : torsional rigidity of the deck per unit length (N·m²/m).
    """

    span_m: float
    n_elements: int
    girder_y_m: np.ndarray
    ei_nm2: np.ndarray
    gj_nm2: np.ndarray
    mass_kg_m: np.ndarray
    polar_mass_kgm: np.ndarray
    deck_ei_nm: float = 0.0
    deck_gj_nm: float = 0.0

    @property
    def n_girders(self) -> int:
        return len(self.girder_y_m)

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    @property
    def element_length_m(self) -> float:
        return self.span_m / self.n_elements

    @property
    def n_dof(self) -> int:
        return 3 * self.n_girders * self.n_nodes


def dof_index(spec: GrillageSpec, girder: int, node: int, comp: int) -> int:
    """Global DOF number of component ``comp`` (0 w, 1 w_x, 2 w_y) at a node."""
    return 3 * (girder * spec.n_nodes + node) + comp


def hermite_stiffness(ei: float, length: float) -> np.ndarray:
    """Bending stiffness of a cubic Hermite element, DOFs (w1, w1', w2, w2')."""
    l = length
    return (ei / l**3) * np.array(
        [
            [12.0, 6 * l, -12.0, 6 * l],
            [6 * l, 4 * l * l, -6 * l, 2 * l * l],
            [-12.0, -6 * l, 12.0, -6 * l],
            [6 * l, 2 * l * l, -6 * l, 4 * l * l],
        ]
    )


def hermite_mass(m: float, length: float) -> np.ndarray:
    """Consistent mass of a cubic Hermite element, DOFs (w1, w1', w2, w2')."""
    l = length
    return (m * l / 420.0) * np.array(
        [
            [156.0, 22 * l, 54.0, -13 * l],
            [22 * l, 4 * l * l, 13 * l, -3 * l * l],
            [54.0, 13 * l, 156.0, -22 * l],
            [-13 * l, -3 * l * l, -22 * l, 4 * l * l],
        ]
    )


def hermite(xi: np.ndarray, length: float, derivative: int = 0) -> np.ndarray:
    """Hermite shape functions (or their x-derivatives) at ``xi`` in [0, 1].

    Returns an array of shape ``xi.shape + (4,)`` for DOFs (w1, w1', w2, w2').
    """
    xi = np.asarray(xi, dtype=float)
    l = length
    if derivative == 0:
        h = [
            1 - 3 * xi**2 + 2 * xi**3,
            l * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            l * (-(xi**2) + xi**3),
        ]
    elif derivative == 1:
        h = [
            (-6 * xi + 6 * xi**2) / l,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / l,
            -2 * xi + 3 * xi**2,
        ]
    elif derivative == 2:
        h = [(-6 + 12 * xi) / l**2, (-4 + 6 * xi) / l, (6 - 12 * xi) / l**2, (-2 + 6 * xi) / l]
    else:
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
    return np.stack(h, axis=-1)


def _rod(k: float, length: float) -> np.ndarray:
    return (k / length) * np.array([[1.0, -1.0], [-1.0, 1.0]])


def _rod_mass(m: float, length: float) -> np.ndarray:
    return (m * length / 6.0) * np.array([[2.0, 1.0], [1.0, 2.0]])


#: Row and column positions of an n x n element matrix's entries in row-major order.
_BLOCK_INDEX = {n: (np.repeat(np.arange(n), n), np.tile(np.arange(n), n)) for n in (2, 4)}


def assemble(spec: GrillageSpec) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Global stiffness and mass matrices (all DOFs, no supports applied).

    The element entries are laid out in the order a loop over girders and elements
    (bending, then torsion), then over nodes and girder pairs (the deck) adds them, one
    array per kind (no Python loop over elements): the same COO arrays, entry for entry, as
    that loop built, so the same matrices bit for bit.
    """
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    kv: list[np.ndarray] = []
    mv: list[np.ndarray] = []
    r4, c4 = _BLOCK_INDEX[4]  # row-major pairs: np.repeat(d, n), np.tile(d, n)
    r2, c2 = _BLOCK_INDEX[2]

    def add(d4: np.ndarray, d2: np.ndarray, k4, k2, m4, m2) -> None:
        """Entries of a run of 4-DOF and 2-DOF element pairs ``d4`` (..., 4), ``d2`` (..., 2)
        with matrices ``k4`` (..., 4, 4), ``k2`` (..., 2, 2) (masses alike, None for none),
        in the order of the pairs: each pair's 16 entries, then its 4."""
        n = d4.shape[:-1]

        def values(x4, x2):  # each pair's 16 entries of x4, then its 4 of x2, flat
            x4 = np.broadcast_to(x4, n + (4, 4)).reshape(n + (16,))
            return np.concatenate([x4, np.broadcast_to(x2, n + (2, 2)).reshape(n + (4,))], -1)

        rows.append(np.concatenate([d4[..., r4], d2[..., r2]], axis=-1).ravel())
        cols.append(np.concatenate([d4[..., c4], d2[..., c2]], axis=-1).ravel())
        kv.append(values(k4, k2).ravel())
        mv.append(np.zeros(kv[-1].size) if m4 is None else values(m4, m2).ravel())

    le = spec.element_length_m
    nn = spec.n_nodes
    e = np.arange(spec.n_elements)
    for g in range(spec.n_girders):
        w_i = 3 * (g * nn + e)  # dof_index(spec, g, e, 0); + 1 w_x, + 2 w_y
        w_j = w_i + 3  # node e + 1
        add(
            np.stack([w_i, w_i + 1, w_j, w_j + 1], axis=-1),
            np.stack([w_i + 2, w_j + 2], axis=-1),
            hermite_stiffness(spec.ei_nm2[g], le),
            _rod(spec.gj_nm2[g], le),
            hermite_mass(spec.mass_kg_m[g], le),
            _rod_mass(spec.polar_mass_kgm[g], le),
        )
    if spec.n_girders > 1 and (spec.deck_ei_nm > 0 or spec.deck_gj_nm > 0):
        ng = spec.n_girders - 1
        node = np.arange(nn)[:, None]
        gg = np.arange(ng)[None, :]
        a = 3 * (gg * nn + node)  # (nodes, pairs): girder g at the node ...
        b = 3 * ((gg + 1) * nn + node)  # ... and girder g + 1
        end = np.zeros(nn, bool)
        end[[0, spec.n_elements]] = True
        kb = np.empty((nn, ng, 4, 4))
        kt = np.empty((nn, ng, 2, 2))
        for g in range(ng):
            s = float(spec.girder_y_m[g + 1] - spec.girder_y_m[g])
            for is_end, trib in ((True, le / 2), (False, le)):
                kb[end == is_end, g] = hermite_stiffness(spec.deck_ei_nm * trib, s)
                kt[end == is_end, g] = _rod(spec.deck_gj_nm * trib, s)
        add(np.stack([a, a + 2, b, b + 2], axis=-1), np.stack([a + 1, b + 1], axis=-1), kb, kt,
            None, None)  # fmt: skip
    r, c = np.concatenate(rows), np.concatenate(cols)
    n = spec.n_dof
    k = sp.coo_matrix((np.concatenate(kv), (r, c)), shape=(n, n)).tocsr()
    m = sp.coo_matrix((np.concatenate(mv), (r, c)), shape=(n, n)).tocsr()
    return k, m
