"""Compiled RK4 kernel of the coupled vehicle–bridge equations (Eq. 1 of Zhang & Yuan 2014).

One call integrates a batch of crossings; ``numba.prange`` spreads them over
the cores and each crossing runs for its own number of steps, so crossings of
different duration waste no work on padding. Per stage and wheel the kernel
samples the bridge line functions (Hermite in x), the road grid (cubic Hermite
with exact slopes), forms the tyre force from the relative displacement and
velocity, clips it at zero (lift-off), and accumulates modal and vehicle forces.
All arrays are float64; shapes are documented in :func:`integrate`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["integrate"]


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
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    r = h00 * rg[j] + h10 * gdx * drg[j] + h01 * rg[j + 1] + h11 * gdx * drg[j + 1]
    d00 = 6 * s2 - 6 * s
    d10 = 3 * s2 - 4 * s + 1
    d01 = -6 * s2 + 6 * s
    d11 = 3 * s2 - 2 * s
    dr = (d00 * rg[j] + d01 * rg[j + 1]) / gdx + d10 * drg[j] + d11 * drg[j + 1]
    return r, dr


@njit(cache=True)
def _deriv(
    b,
    t,
    y,
    dy,
    record,
    nm,
    nv,
    nw,
    nd,
    omega,
    zeta,
    lines,
    le,
    span,
    n_el,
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
    rg,
    drg,
    gx0,
    gdx,
    psi,
    pw,
    sig_out,
    force_out,
):
    v = speed[b]
    for k in range(nm):
        dy[k] = y[nm + k]
        dy[nm + k] = -2.0 * zeta[k] * omega[k] * y[nm + k] - omega[k] * omega[k] * y[k]
    for d in range(nd):
        sig = 0.0
        for k in range(nm):
            sig += smodal[d, k] * y[k]
        sig_out[d] = sig
    for i in range(nw):
        xw = x0[b] + v * t - wx[b, i]
        r, dr = _road(rg[b, track[b, i]], drg[b, track[b, i]], gx0[b], gdx, xw)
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
            g0 = (-6 * xi + 6 * x2) / le
            g1 = 1 - 4 * xi + 3 * x2
            g2 = (6 * xi - 6 * x2) / le
            g3 = -2 * xi + 3 * x2
            for k in range(nm):
                a0 = lines[b, i, 0, e, k]
                a1 = lines[b, i, 0, e + 1, k]
                b0 = lines[b, i, 1, e, k]
                b1 = lines[b, i, 1, e + 1, k]
                c0 = lines[b, i, 2, e, k]
                c1 = lines[b, i, 2, e + 1, k]
                p = h0 * a0 + h1 * b0 + h2 * a1 + h3 * b1 + (1 - xi) * c0 + xi * c1
                dp = g0 * a0 + g1 * b0 + g2 * a1 + g3 * b1 + (c1 - c0) / le
                psi[i, k] = p
                wb += p * y[k]
                wbd += p * y[nm + k] + v * dp * y[k]
        else:
            for k in range(nm):
                psi[i, k] = 0.0
        u = 0.0
        ud = 0.0
        for j in range(nv):
            u += tmap[b, i, j] * y[2 * nm + j]
            ud += tmap[b, i, j] * y[2 * nm + nv + j]
        p_i = ps[b, i] + kt[b, i] * (wb + r - u) + ct[b, i] * (wbd + v * dr - ud)
        if p_i < 0.0:
            p_i = 0.0
        pw[i] = p_i
        if on:
            for k in range(nm):
                dy[nm + k] -= psi[i, k] * p_i
            if record:
                for d in range(nd):
                    kk = nm + d
                    p = (
                        h0 * lines[b, i, 0, e, kk]
                        + h1 * lines[b, i, 1, e, kk]
                        + h2 * lines[b, i, 0, e + 1, kk]
                        + h3 * lines[b, i, 1, e + 1, kk]
                        + (1 - xi) * lines[b, i, 2, e, kk]
                        + xi * lines[b, i, 2, e + 1, kk]
                    )
                    sig_out[d] -= p * p_i
    if record:
        for i in range(nw):
            force_out[i] = pw[i]
    for j in range(nv):
        acc = 0.0
        for m in range(nv):
            acc -= minv_k[b, j, m] * y[2 * nm + m] + minv_c[b, j, m] * y[2 * nm + nv + m]
        for i in range(nw):
            acc += minv_tt[b, j, i] * (pw[i] - ps[b, i])
        dy[2 * nm + j] = y[2 * nm + nv + j]
        dy[2 * nm + nv + j] = acc


@njit(parallel=True, cache=True)
def integrate(
    dts,
    n_steps,
    record_every,
    omega,
    zeta,
    lines,
    le,
    span,
    n_el,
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
):
    """Integrate ``B`` crossings with fixed-step RK4.

    Shapes: ``dts`` (B,) time steps; ``omega, zeta`` (M,); ``lines`` (B, W, 3, n_nodes, M + D); ``smodal`` (D, M);
    ``minv_k, minv_c`` (B, V, V); ``minv_tt`` (B, V, W); ``tmap`` (B, W, V);
    ``kt, ct, ps, wx`` (B, W); ``track`` (B, W) int; ``speed, x0, gx0`` (B,);
    ``n_steps`` (B,) int; ``y0`` (B, 2M + 2V); ``rg, drg`` (B, 2, G).
    Outputs, written at every ``record_every``-th step: ``out_stress`` (B, R, D),
    ``out_force`` (B, R, W), ``out_q`` (B, R, M) or (0, 0, 0) to skip.
    """
    nb = lines.shape[0]
    nw = lines.shape[1]
    nm = omega.shape[0]
    nd = smodal.shape[0]
    nv = minv_k.shape[1]
    keep_q = out_q.shape[0] > 0
    for b in prange(nb):
        ny = 2 * nm + 2 * nv
        y = y0[b].copy()
        yt = np.empty(ny)
        k1 = np.empty(ny)
        k2 = np.empty(ny)
        k3 = np.empty(ny)
        k4 = np.empty(ny)
        psi = np.zeros((nw, nm))
        pw = np.zeros(nw)
        sig = np.zeros(nd)
        frc = np.zeros(nw)
        ns = n_steps[b]
        dt = dts[b]
        for n in range(ns + 1):
            t = n * dt
            rec = (n % record_every) == 0
            _deriv(
                b,
                t,
                y,
                k1,
                rec,
                nm,
                nv,
                nw,
                nd,
                omega,
                zeta,
                lines,
                le,
                span,
                n_el,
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
                rg,
                drg,
                gx0,
                gdx,
                psi,
                pw,
                sig,
                frc,
            )
            if rec:
                r = n // record_every
                for d in range(nd):
                    out_stress[b, r, d] = sig[d]
                for i in range(nw):
                    out_force[b, r, i] = frc[i]
                if keep_q:
                    for k in range(nm):
                        out_q[b, r, k] = y[k]
            if n == ns:
                break
            for j in range(ny):
                yt[j] = y[j] + 0.5 * dt * k1[j]
            _deriv(
                b,
                t + 0.5 * dt,
                yt,
                k2,
                False,
                nm,
                nv,
                nw,
                nd,
                omega,
                zeta,
                lines,
                le,
                span,
                n_el,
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
                rg,
                drg,
                gx0,
                gdx,
                psi,
                pw,
                sig,
                frc,
            )
            for j in range(ny):
                yt[j] = y[j] + 0.5 * dt * k2[j]
            _deriv(
                b,
                t + 0.5 * dt,
                yt,
                k3,
                False,
                nm,
                nv,
                nw,
                nd,
                omega,
                zeta,
                lines,
                le,
                span,
                n_el,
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
                rg,
                drg,
                gx0,
                gdx,
                psi,
                pw,
                sig,
                frc,
            )
            for j in range(ny):
                yt[j] = y[j] + dt * k3[j]
            _deriv(
                b,
                t + dt,
                yt,
                k4,
                False,
                nm,
                nv,
                nw,
                nd,
                omega,
                zeta,
                lines,
                le,
                span,
                n_el,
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
                rg,
                drg,
                gx0,
                gdx,
                psi,
                pw,
                sig,
                frc,
            )
            for j in range(ny):
                y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
