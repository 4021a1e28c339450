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
    """Global stiffness and mass matrices (all DOFs, no supports applied)."""
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    kv: list[np.ndarray] = []
    mv: list[np.ndarray] = []

    def add(dofs: list[int], ke: np.ndarray, me: np.ndarray | None) -> None:
        d = np.asarray(dofs)
        r, c = _BLOCK_INDEX[len(d)]  # row-major pairs: np.repeat(d, n), np.tile(d, n)
        rows.append(d[r])
        cols.append(d[c])
        kv.append(ke.ravel())
        mv.append(np.zeros(ke.size) if me is None else me.ravel())

    le = spec.element_length_m
    for g in range(spec.n_girders):
        kb = hermite_stiffness(spec.ei_nm2[g], le)
        mb = hermite_mass(spec.mass_kg_m[g], le)
        kt = _rod(spec.gj_nm2[g], le)
        mt = _rod_mass(spec.polar_mass_kgm[g], le)
        for e in range(spec.n_elements):
            i, j = e, e + 1
            add(
                [
                    dof_index(spec, g, i, 0),
                    dof_index(spec, g, i, 1),
                    dof_index(spec, g, j, 0),
                    dof_index(spec, g, j, 1),
                ],
                kb,
                mb,
            )
            add([dof_index(spec, g, i, 2), dof_index(spec, g, j, 2)], kt, mt)
    if spec.n_girders > 1 and (spec.deck_ei_nm > 0 or spec.deck_gj_nm > 0):
        for node in range(spec.n_nodes):
            trib = le / 2 if node in (0, spec.n_elements) else le
            for g in range(spec.n_girders - 1):
                s = float(spec.girder_y_m[g + 1] - spec.girder_y_m[g])
                kb = hermite_stiffness(spec.deck_ei_nm * trib, s)
                add(
                    [
                        dof_index(spec, g, node, 0),
                        dof_index(spec, g, node, 2),
                        dof_index(spec, g + 1, node, 0),
                        dof_index(spec, g + 1, node, 2),
                    ],
                    kb,
                    None,
                )
                kt = _rod(spec.deck_gj_nm * trib, s)
                add([dof_index(spec, g, node, 1), dof_index(spec, g + 1, node, 1)], kt, None)
    r, c = np.concatenate(rows), np.concatenate(cols)
    n = spec.n_dof
    k = sp.coo_matrix((np.concatenate(kv), (r, c)), shape=(n, n)).tocsr()
    m = sp.coo_matrix((np.concatenate(mv), (r, c)), shape=(n, n)).tocsr()
    return k, m
