"""Today's (pre-issue-12) RK4 kernel, kept verbatim as the baseline of the benchmarks.

A copy of ``physics/dynamics/_kernel.py`` at commit b1b4284 (one crossing per
``prange`` iteration, shape functions and road at every RK4 stage, dense vehicle
matrices). Not used by the product: ``benchmarks/bench_crossing.py`` times it against
the current kernel on the same inputs in one run, and ``tests/physics/test_kernel.py``
checks that the two agree to round-off. Original docstring:

Compiled RK4 kernel of the coupled vehicle–bridge equations (Eq. 1 of Zhang & Yuan 2014).

One call integrates a batch of crossings; ``numba.prange`` spreads them over
the cores and each crossing runs for its own number of steps with its own
step, so crossings of different duration waste no work on padding. Per stage
and wheel the kernel samples the bridge line functions (Hermite in x, stored
per element as six contiguous coefficient rows), the road grid (cubic Hermite
with exact slopes), forms the tyre force from the relative displacement and
velocity, clips it at zero (lift-off), and accumulates modal and vehicle forces.
All arrays are float64; shapes are documented in :func:`integrate`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["integrate", "element_blocks"]


def element_blocks(lines: np.ndarray) -> np.ndarray:
    """(..., 3, n_nodes, K) line arrays -> (..., n_el, 6, K) per-element coefficient blocks.

    Rows: A_e, B_e, A_e+1, B_e+1, C_e, C_e+1 (Hermite values, Hermite slopes, linear part).
    """
    a, b, c = lines[..., 0, :, :], lines[..., 1, :, :], lines[..., 2, :, :]
    return np.ascontiguousarray(
        np.stack(
            [
                a[..., :-1, :],
                b[..., :-1, :],
                a[..., 1:, :],
                b[..., 1:, :],
                c[..., :-1, :],
                c[..., 1:, :],
            ],
            axis=-2,
        )
    )


@njit(cache=True, inline="always")
def _road(rg, drg, gx0, gdx, x):
    g = (x - gx0) / gdx
    n = rg.shape[0]
    j = int(np.floor(g))
    if j < 0:
        j = 0
    elif j > n - 2:
        j = n - 2
    s = g - j
    if s < 0.0:  # before the grid: level with its first point
        s = 0.0
    elif s > 1.0:  # beyond it: level with its last point
        s = 1.0
    s2 = s * s
    s3 = s2 * s
    r = (
        (2 * s3 - 3 * s2 + 1) * rg[j]
        + (s3 - 2 * s2 + s) * gdx * drg[j]
        + (-2 * s3 + 3 * s2) * rg[j + 1]
        + (s3 - s2) * gdx * drg[j + 1]
    )
    dr = ((6 * s2 - 6 * s) * rg[j] + (-6 * s2 + 6 * s) * rg[j + 1]) / gdx + (
        (3 * s2 - 4 * s + 1) * drg[j] + (3 * s2 - 2 * s) * drg[j + 1]
    )
    return r, dr


@njit(parallel=True, cache=True, nogil=True)
def integrate(
    dts,
    n_steps,
    record_every,
    omega,
    zeta,
    blocks,
    line_of,
    le,
    span,
    smodal,
    minv_k,
    minv_c,
    minv_tt,
    tmap,
    kt,
    ct,
    ps,
    wx,
    track,
    speed,
    x0,
    y0,
    rg,
    drg,
    gx0,
    gdx,
    out_stress,
    out_force,
    out_q,
    out_min_force,
):
    """Integrate ``B`` crossings with fixed-step RK4.

    Shapes: ``dts, speed, x0, gx0`` (B,); ``n_steps`` (B,) int; ``omega, zeta`` (M,);
    ``blocks`` (B, L, n_el, 6, M + D) line coefficients of L distinct wheel lines;
    ``line_of`` (B, W) int, the line of each wheel; ``smodal`` (D, M);
    ``minv_k, minv_c`` (B, V, V); ``minv_tt`` (B, V, W); ``tmap`` (B, W, V);
    ``kt, ct, ps, wx`` (B, W); ``track`` (B, W) int; ``y0`` (B, 2M + 2V);
    ``rg, drg`` (B, 2, G) road grids. Outputs, every ``record_every``-th step:
    ``out_stress`` (B, R, D); ``out_force`` (B, R, W) and ``out_q`` (B, R, M), each
    skipped when given with a zero leading dimension; ``out_min_force`` (B,).
    """
    nb = blocks.shape[0]
    n_el = blocks.shape[2]
    nw = line_of.shape[1]
    nm = omega.shape[0]
    nd = smodal.shape[0]
    nv = minv_k.shape[1]
    keep_q = out_q.shape[0] > 0
    keep_f = out_force.shape[0] > 0
    for b in prange(nb):
        ny = 2 * nm + 2 * nv
        y = y0[b].copy()
        yt = np.empty(ny)
        kk = np.empty((4, ny))
        psi = np.zeros((nw, nm))
        pw = np.zeros(nw)
        sig = np.zeros(nd)
        ns = n_steps[b]
        dt = dts[b]
        v = speed[b]
        pmin = np.inf
        om2 = omega * omega
        c2 = 2.0 * zeta * omega
        inv_le = 1.0 / le
        mkt = np.ascontiguousarray(minv_k[b].T)
        mct = np.ascontiguousarray(minv_c[b].T)
        mttt = np.ascontiguousarray(minv_tt[b].T)
        acc = np.empty(nv)
        dpsi = np.empty(nm)
        for n in range(ns + 1):
            t = n * dt
            for st in range(4):
                # phase: stage
                if st == 0:
                    ts = t
                    for j in range(ny):
                        yt[j] = y[j]
                elif st == 3:
                    ts = t + dt
                    for j in range(ny):
                        yt[j] = y[j] + dt * kk[2, j]
                else:
                    ts = t + 0.5 * dt
                    for j in range(ny):
                        yt[j] = y[j] + 0.5 * dt * kk[st - 1, j]
                rec = st == 0 and (n % record_every) == 0
                dy = kk[st]
                # phase: modal
                # bridge: modal damping and stiffness
                for k in range(nm):
                    dy[k] = yt[nm + k]
                    dy[nm + k] = -c2[k] * yt[nm + k] - om2[k] * yt[k]
                if rec:
                    for d in range(nd):
                        s = 0.0
                        for k in range(nm):
                            s += smodal[d, k] * yt[k]
                        sig[d] = s
                # wheels: road, deck, tyre force with lift-off
                for i in range(nw):
                    # phase: road
                    xw = x0[b] + v * ts - wx[b, i]
                    r, dr = _road(rg[b, track[b, i]], drg[b, track[b, i]], gx0[b], gdx, xw)
                    # phase: shape
                    wb = 0.0
                    wbd = 0.0
                    on = (xw >= 0.0) and (xw <= span)
                    if on:
                        e = int(xw / le)
                        if e > n_el - 1:
                            e = n_el - 1
                        xi = xw / le - e
                        x2 = xi * xi
                        x3 = x2 * xi
                        h0 = 1 - 3 * x2 + 2 * x3
                        h1 = le * (xi - 2 * x2 + x3)
                        h2 = 3 * x2 - 2 * x3
                        h3 = le * (-x2 + x3)
                        l0 = 1.0 - xi
                        g0 = (-6 * xi + 6 * x2) / le
                        g1 = 1 - 4 * xi + 3 * x2
                        g2 = (6 * xi - 6 * x2) / le
                        g3 = -2 * xi + 3 * x2
                        blk = blocks[b, line_of[b, i], e]
                        # shape values per mode (independent: vectorisable), then reductions
                        for k in range(nm):
                            psi[i, k] = (
                                h0 * blk[0, k]
                                + h1 * blk[1, k]
                                + h2 * blk[2, k]
                                + h3 * blk[3, k]
                                + l0 * blk[4, k]
                                + xi * blk[5, k]
                            )
                            dpsi[k] = (
                                g0 * blk[0, k]
                                + g1 * blk[1, k]
                                + g2 * blk[2, k]
                                + g3 * blk[3, k]
                                + (blk[5, k] - blk[4, k]) * inv_le
                            )
                        # phase: contact
                        for k in range(nm):
                            wb += psi[i, k] * yt[k]
                            wbd += psi[i, k] * yt[nm + k] + v * dpsi[k] * yt[k]
                    # phase: contact
                    u = 0.0
                    ud = 0.0
                    for j in range(nv):
                        u += tmap[b, i, j] * yt[2 * nm + j]
                        ud += tmap[b, i, j] * yt[2 * nm + nv + j]
                    p_i = ps[b, i] + kt[b, i] * (wb + r - u) + ct[b, i] * (wbd + v * dr - ud)
                    if p_i < 0.0:
                        p_i = 0.0
                    pw[i] = p_i
                    if on:
                        # phase: scatter
                        for k in range(nm):
                            dy[nm + k] -= psi[i, k] * p_i
                        if rec:
                            for d in range(nd):
                                kd = nm + d
                                sig[d] -= p_i * (
                                    h0 * blk[0, kd]
                                    + h1 * blk[1, kd]
                                    + h2 * blk[2, kd]
                                    + h3 * blk[3, kd]
                                    + l0 * blk[4, kd]
                                    + xi * blk[5, kd]
                                )
                # phase: vehicle
                # vehicle: M^-1 (-K x - C x' + T^T (P - P_s)), as column sweeps (vectorisable)
                for j in range(nv):
                    dy[2 * nm + j] = yt[2 * nm + nv + j]
                    acc[j] = 0.0
                for m in range(nv):
                    xm = yt[2 * nm + m]
                    xdm = yt[2 * nm + nv + m]
                    for j in range(nv):
                        acc[j] -= mkt[m, j] * xm + mct[m, j] * xdm
                for i in range(nw):
                    f = pw[i] - ps[b, i]
                    for j in range(nv):
                        acc[j] += mttt[i, j] * f
                for j in range(nv):
                    dy[2 * nm + nv + j] = acc[j]
                # phase: record
                if st == 0:
                    for i in range(nw):
                        if pw[i] < pmin:
                            pmin = pw[i]
                    if rec:
                        rr = n // record_every
                        for d in range(nd):
                            out_stress[b, rr, d] = sig[d]
                        if keep_f:
                            for i in range(nw):
                                out_force[b, rr, i] = pw[i]
                        if keep_q:
                            for k in range(nm):
                                out_q[b, rr, k] = y[k]
                    if n == ns:
                        break
            if n == ns:
                break
            # phase: update
            for j in range(ny):
                y[j] += dt / 6.0 * (kk[0, j] + 2.0 * kk[1, j] + 2.0 * kk[2, j] + kk[3, j])
        out_min_force[b] = pmin


# -- not part of the verbatim copy: the product kernel's arguments in this kernel's form


def legacy_blocks(blocks: np.ndarray, line_of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The product's shared lines -> this kernel's per-crossing lines.

    ``blocks`` (NL, n_el, 6, K) and ``line_of`` (B, W) indexing into it (the set-up since
    issue 12: the batch's distinct wheel lines once) become ``(B, L, n_el, 6, K)`` blocks and
    per-crossing line indices (each crossing's own distinct lines in the order its wheels
    first meet them), as the set-up of commit b1b4284 built them.
    """
    nb, nw = line_of.shape
    local = np.empty_like(line_of)
    own: list[list[int]] = []
    for b in range(nb):
        seen: list[int] = []
        for w in range(nw):
            g = int(line_of[b, w])
            if g not in seen:
                seen.append(g)
            local[b, w] = seen.index(g)
        own.append(seen)
    out = np.zeros((nb, max(len(s) for s in own)) + blocks.shape[1:])
    for b, seen in enumerate(own):
        out[b, : len(seen)] = blocks[seen]
    return out, local


def call(*args, seconds: list | None = None) -> None:
    """This kernel on the product kernel's arguments (shared lines, trailing abort flag).

    The conversion of the line blocks (:func:`legacy_blocks`, the copy the old set-up made)
    is done before the clock starts; ``seconds`` gets the kernel's own wall time.
    """
    import time

    a = list(args[:-1])  # it predates the trailing abort flag
    a[5], a[6] = legacy_blocks(a[5], a[6])
    t = time.perf_counter()
    integrate(*a)
    if seconds is not None:
        seconds.append(time.perf_counter() - t)
