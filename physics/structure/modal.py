"""Modal reduction of a grillage, modal stress shapes and the static (mode-acceleration) correction.

The bridge is reduced to its mass-normalised modes below a cut-off frequency
(Clough & Penzien, *Dynamics of Structures*, ch. 12). Bending stress at a
fatigue detail is ``sigma = E B d_b`` (Eq. 2 of Zhang & Yuan 2014) through
precomputed modal stress shapes. Because stress converges slowly with the
number of modes (the midspan moment of a simply supported beam misses ~19 %
with one mode), the truncated modes' quasi-static contribution is restored
with the residual-flexibility (mode-acceleration) correction of Cornwell,
Craig & Johnson (1983): ``sigma = S q - sum_i P_i R(x_i)`` where
``R = K^-1 s^T - sum_kept phi_k (s phi_k) / omega_k^2``. A static load case
is then reproduced exactly by the FE model whatever the number of modes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from ..errors import InputError
from .fe import GrillageSpec, assemble, hermite

__all__ = [
    "Detail",
    "ModalModel",
    "build_modal_model",
    "static_stress_influence",
    "line_arrays",
    "eval_line",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Detail:
    """A fatigue detail: bending stress at one fibre of one girder at ``x_m``.

    ``stress_per_curvature_pa_m`` converts the girder curvature w'' (1/m, w up
    positive) into stress (Pa, tension positive): ``-E (z - z_na)`` for a fibre
    at height z.
    """

    name: str
    girder: int
    x_m: float
    stress_per_curvature_pa_m: float
    category: str = "C"


@dataclass
class ModalModel:
    """Mass-normalised modes of a grillage and everything the solver samples from them.

    Attributes
    ----------
    spec : the grillage.
    omega : array (n_modes,) circular frequencies, rad/s.
    zeta : array (n_modes,) modal damping ratios.
    phi : array (n_girders, n_nodes, 3, n_modes) nodal (w, w_x, w_y) of each mode.
    details : the fatigue details.
    stress_modal_mpa : array (n_details, n_modes) stress per unit modal coordinate.
    stress_static : array (n_girders, n_nodes, 3, n_details) ``K^-1 s^T`` (full static influence).
    stress_residual : same shape, the part of it the kept modes miss.
    """

    spec: GrillageSpec
    omega: np.ndarray
    zeta: np.ndarray
    phi: np.ndarray
    details: tuple[Detail, ...]
    stress_modal_mpa: np.ndarray
    stress_static: np.ndarray
    stress_residual: np.ndarray
    _free: np.ndarray = field(repr=False, default=None)
    _lu: object = field(repr=False, default=None)

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def static_displacement(self, nodal_force: np.ndarray) -> np.ndarray:
        """Static displacement (n_girders, n_nodes, 3) for a full-DOF force vector."""
        u = np.zeros(self.spec.n_dof)
        u[self._free] = self._lu.solve(np.asarray(nodal_force, float)[self._free])
        return u.reshape(self.spec.n_girders, self.spec.n_nodes, 3)

    def displacement_row(self, girder: int, x_m: float) -> np.ndarray:
        """Full-DOF row vector N with w(girder, x) = N . d."""
        return _point_row(self.spec, girder, x_m, derivative=0)

    def point_fields(self, girder: int, x_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Modal displacement (n_modes,) at a point and its residual-flexibility field."""
        row = self.displacement_row(girder, x_m)
        modal = row @ self.phi.reshape(-1, self.n_modes)
        static = self.static_displacement(row)
        resid = static - np.einsum("gncm,m->gnc", self.phi, modal / self.omega**2)
        return modal, resid


def _point_row(spec: GrillageSpec, girder: int, x_m: float, derivative: int) -> np.ndarray:
    if not 0 <= girder < spec.n_girders:
        raise InputError(f"girder index must be in [0, {spec.n_girders - 1}], got {girder}")
    if not 0.0 <= x_m <= spec.span_m:
        raise InputError(f"x_m must lie on the span [0, {spec.span_m}] m, got {x_m}")
    le = spec.element_length_m
    row = np.zeros(spec.n_dof)
    # at an interior node the curvature is averaged over the two elements meeting there
    e_float = x_m / le
    e_near = round(e_float)
    if derivative == 2 and abs(e_float - e_near) < 1e-9 and 0 < e_near < spec.n_elements:
        cands = [(e_near - 1, 1.0), (e_near, 0.0)]
    else:
        e = min(int(e_float), spec.n_elements - 1)
        cands = [(e, x_m / le - e)]
    for e, xi in cands:
        h = hermite(np.array(xi), le, derivative)
        base = 3 * (girder * spec.n_nodes + e)
        idx = [base, base + 1, base + 3, base + 4]
        row[idx] += h / len(cands)
    return row


_BLAS: list = []


def _one_blas_thread():
    """Context: the BLAS libraries loaded now limited to one thread (eigenvectors then do
    not depend on the thread count, so modal models are bitwise equal across processes).
    The libraries are found once per process (threadpoolctl's scan costs ~2 ms a call)."""
    from threadpoolctl import ThreadpoolController

    if not _BLAS:
        import scipy.linalg  # noqa: F401 - its BLAS is what the modal build uses

        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def build_modal_model(spec: GrillageSpec, details: tuple[Detail, ...] = (), **kw) -> ModalModel:
    """Assemble, constrain (simple supports), solve the eigenproblem and precompute stress shapes.

    The linear algebra runs on one BLAS thread, so that a modal model (and every
    result built on it) is bitwise the same whatever the thread settings of the
    process: a DOE run on a Dask worker (one thread) equals the same run here.
    Keyword arguments are those of :func:`_build_modal_model`.
    """
    with _one_blas_thread():
        return _build_modal_model(spec, details, **kw)


def _build_modal_model(
    spec: GrillageSpec,
    details: tuple[Detail, ...] = (),
    *,
    damping_ratio: float = 0.02,
    cutoff_hz: float = 30.0,
    min_modes: int = 10,
    n_modes: int | None = None,
) -> ModalModel:
    """The work of :func:`build_modal_model`.

    Parameters
    ----------
    spec : grillage.
    details : fatigue details whose stress is recovered.
    damping_ratio : modal damping ratio applied to every mode.
    cutoff_hz : keep modes with f <= cutoff_hz ...
    min_modes : ... but at least this many.
    n_modes : if given, keep exactly this many modes (overrides the two above).
    """
    k, m = assemble(spec)
    fixed = _fixed_dofs(spec)
    free = np.array(sorted(set(range(spec.n_dof)) - fixed))
    kf = k[free][:, free].tocsc()
    mf = m[free][:, free].tocsc()
    n_free = len(free)
    want = n_modes if n_modes is not None else None
    if n_free <= 3000:
        kd, md = kf.toarray(), mf.toarray()
        if want is not None:
            lam, vec = sla.eigh(kd, md, subset_by_index=[0, min(want, n_free) - 1])
        else:  # only the modes below the cut-off (then at least min_modes)
            # The solve by value, and by index where it finds fewer than min_modes. Which of
            # the two that is, Sylvester's inertia of K - cut M tells beforehand (an LDL^T
            # factorisation, a fifth of a solve), so one eigen-solve is done, not both; where
            # the count and the solver disagree at the cut-off (round-off) the second follows.
            cut = (2 * np.pi * cutoff_hz) ** 2

            def by_value():
                return sla.eigh(kd, md, subset_by_value=(-np.inf, cut))

            def by_index():
                return sla.eigh(kd, md, subset_by_index=[0, min(min_modes, n_free) - 1])

            if _n_below(kd, md, cut) >= min_modes:
                lam, vec = by_value()
                if lam.size < min_modes:
                    lam, vec = by_index()
            else:
                lam, vec = by_index()
                if lam[-1] <= cut:
                    lam_c, vec_c = by_value()
                    if lam_c.size >= min_modes:
                        lam, vec = lam_c, vec_c
    else:  # shift-invert Lanczos for large models
        n_ask = min(n_free - 2, max(want or 0, 4 * min_modes, 60))
        lam, vec = spla.eigsh(kf, k=n_ask, M=mf, sigma=0.0, which="LM")
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
    lam = np.clip(lam, 0.0, None)
    f = np.sqrt(lam) / (2 * np.pi)
    if want is None:
        keep = max(int(np.sum(f <= cutoff_hz)), min_modes)
    else:
        keep = want
    if keep < 1 or keep > len(lam):
        raise InputError(f"n_modes must be in [1, {len(lam)}], got {keep}")
    lam, vec = lam[:keep], vec[:, :keep]
    if lam[0] <= 0:
        raise InputError("the bridge model has a rigid-body mode; check supports and stiffness")
    full = np.zeros((spec.n_dof, keep))
    full[free] = vec
    phi = full.reshape(spec.n_girders, spec.n_nodes, 3, keep)
    omega = np.sqrt(lam)
    lu = spla.splu(kf)

    n_det = len(details)
    s_rows = np.zeros((n_det, spec.n_dof))
    for d, det in enumerate(details):
        s_rows[d] = det.stress_per_curvature_pa_m * _point_row(spec, det.girder, det.x_m, 2) / 1e6
    stress_modal = s_rows @ full  # MPa per unit modal coordinate
    static = np.zeros((spec.n_dof, n_det))
    if n_det:
        static[free] = lu.solve(s_rows[:, free].T.copy())
    resid = static - full @ (stress_modal.T / lam[:, None])
    shape = (spec.n_girders, spec.n_nodes, 3, n_det)
    log.debug("modal model: %d modes, f = %.2f..%.2f Hz", keep, f[0], f[keep - 1])
    return ModalModel(
        spec=spec,
        omega=omega,
        zeta=np.full(keep, float(damping_ratio)),
        phi=phi,
        details=tuple(details),
        stress_modal_mpa=stress_modal,
        stress_static=static.reshape(shape),
        stress_residual=resid.reshape(shape),
        _free=free,
        _lu=lu,
    )


def _n_below(k: np.ndarray, m: np.ndarray, sigma: float) -> int:
    """Eigenvalues of ``k x = lam m x`` below ``sigma``: the negative eigenvalues of ``D`` in
    ``k - sigma m = L D L^T`` (Sylvester's law of inertia; LAPACK dsytrf, 1x1 and 2x2
    blocks)."""
    from scipy.linalg import lapack

    ld, ipiv, info = lapack.dsytrf(k - sigma * m, lower=1)
    if info < 0:
        raise ValueError(f"dsytrf: argument {-info} is illegal")
    n, count, i = k.shape[0], 0, 0
    while i < n:
        if ipiv[i] > 0 or i == n - 1:  # a 1x1 block
            count += ld[i, i] < 0.0
            i += 1
        else:  # a 2x2 block [[a, b], [b, c]]
            a, b, c = ld[i, i], ld[i + 1, i], ld[i + 1, i + 1]
            det = a * c - b * b
            count += 1 if det < 0.0 else (2 if (det > 0.0 and a + c < 0.0) else 0)
            i += 2
    return int(count)


def static_stress_influence(spec: GrillageSpec, details: tuple[Detail, ...]) -> np.ndarray:
    """``K^-1 s^T`` for each detail, shape (n_girders, n_nodes, 3, n_details); no eigen-solve."""
    with _one_blas_thread():
        return _static_stress_influence(spec, details)


def _static_stress_influence(spec: GrillageSpec, details: tuple[Detail, ...]) -> np.ndarray:
    k, _ = assemble(spec)
    free = np.array(sorted(set(range(spec.n_dof)) - _fixed_dofs(spec)))
    lu = spla.splu(k[free][:, free].tocsc())
    rows = np.array(
        [d.stress_per_curvature_pa_m * _point_row(spec, d.girder, d.x_m, 2) / 1e6 for d in details]
    )
    out = np.zeros((spec.n_dof, len(details)))
    out[free] = lu.solve(rows[:, free].T.copy())
    return out.reshape(spec.n_girders, spec.n_nodes, 3, len(details))


def _fixed_dofs(spec: GrillageSpec) -> set[int]:
    """Simple supports (w = 0) with fork restraint (w_y = 0) at both ends of every girder."""
    fixed = set()
    for g in range(spec.n_girders):
        for node in (0, spec.n_elements):
            fixed.add(3 * (g * spec.n_nodes + node) + 0)
            fixed.add(3 * (g * spec.n_nodes + node) + 2)
        if spec.n_girders == 1:
            fixed.update(3 * (g * spec.n_nodes + i) + 2 for i in range(spec.n_nodes))
    return fixed


def line_arrays(spec: GrillageSpec, fields: np.ndarray, y_m: float) -> np.ndarray:
    """Collapse nodal fields onto a longitudinal line at lateral position ``y_m``.

    The deck displacement at (x, y) is interpolated across the girders by the
    transverse members' Hermite functions in (w, w_y) and along the span by the
    girders' Hermite functions in (w, w_x), with w_y varying linearly along an
    element. Outside the exterior girders the deck rotates rigidly (overhang).
    The same interpolation distributes a wheel load to nodes (consistent loads).

    Parameters
    ----------
    fields : array (n_girders, n_nodes, 3, n_cols).

    Returns
    -------
    array (3, n_nodes, n_cols): Hermite values A, Hermite slopes B and the
    linearly interpolated part C of the line function.
    """
    y = np.asarray(spec.girder_y_m, float)
    w, wx, wy = fields[:, :, 0], fields[:, :, 1], fields[:, :, 2]
    if spec.n_girders == 1:
        return np.stack([w[0], wx[0], np.zeros_like(w[0])])
    if y_m <= y[0]:
        return np.stack([w[0], wx[0], (y_m - y[0]) * wy[0]])
    if y_m >= y[-1]:
        return np.stack([w[-1], wx[-1], (y_m - y[-1]) * wy[-1]])
    j = int(np.searchsorted(y, y_m, side="right") - 1)
    s = y[j + 1] - y[j]
    h = hermite(np.array((y_m - y[j]) / s), s, 0)
    a = h[0] * w[j] + h[2] * w[j + 1]
    b = h[0] * wx[j] + h[2] * wx[j + 1]
    c = h[1] * wy[j] + h[3] * wy[j + 1]
    return np.stack([a, b, c])


def eval_line(lines: np.ndarray, spec: GrillageSpec, x_m: np.ndarray, derivative: int = 0):
    """Evaluate line functions (3, n_nodes, n_cols) at positions ``x_m`` (any shape).

    Positions off the span give zero. Returns ``x_m.shape + (n_cols,)``.
    """
    x = np.asarray(x_m, float)
    le = spec.element_length_m
    on = (x >= 0.0) & (x <= spec.span_m)
    e = np.clip((x / le).astype(int), 0, spec.n_elements - 1)
    xi = np.where(on, x / le - e, 0.0)
    h = hermite(xi, le, derivative)
    a, b, c = lines
    if derivative == 0:
        lin0, lin1 = 1.0 - xi, xi
    elif derivative == 1:
        lin0, lin1 = -np.ones_like(xi) / le, np.ones_like(xi) / le
    else:
        lin0 = lin1 = np.zeros_like(xi)
    out = (
        h[..., 0, None] * a[e]
        + h[..., 1, None] * b[e]
        + h[..., 2, None] * a[e + 1]
        + h[..., 3, None] * b[e + 1]
        + lin0[..., None] * c[e]
        + lin1[..., None] * c[e + 1]
    )
    return np.where(on[..., None], out, 0.0)
