"""The batched RK4 integrator in torch: the same equations as :mod:`physics.dynamics._kernel`,
vectorised over the crossings of a batch, so that it runs on a CUDA device when
torch sees one (and on the CPU otherwise, which the tests use to check it
against the compiled kernel).

Each crossing has its own step and step count; the batch advances to the
longest, and a crossing that has finished stops changing. Arguments and
outputs are those of :func:`physics.dynamics._kernel.integrate` (NumPy arrays); the work
happens on ``device`` in float64. ``abort`` is accepted and not read: this loop runs
in Python, where Ctrl-C arrives between steps by itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["integrate_torch"]


def integrate_torch(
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
    abort=None,
    *,
    device=None,
) -> None:
    import torch

    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))

    def t(a, dtype=torch.float64):
        return torch.as_tensor(np.ascontiguousarray(a), dtype=dtype, device=dev)

    nb = dts.shape[0]
    n_lines, n_el, _, n_cols = blocks.shape
    nw = line_of.shape[1]
    nm = omega.shape[0]
    nd = smodal.shape[0]
    nv = minv_k.shape[1]
    dts_t, v, x0_t, gx0_t = t(dts), t(speed), t(x0), t(gx0)
    om, ze, sm = t(omega), t(zeta), t(smodal)
    blk_all = t(blocks).reshape(n_lines * n_el, 6, n_cols)
    line_t = t(line_of, torch.int64)
    mk, mc, mtt, tm = t(minv_k), t(minv_c), t(minv_tt), t(tmap)
    kt_t, ct_t, ps_t, wx_t = t(kt), t(ct), t(ps), t(wx)
    n_grid = rg.shape[2]
    rg_f, drg_f = t(rg).reshape(nb, 2 * n_grid), t(drg).reshape(nb, 2 * n_grid)
    trk = t(track, torch.int64) * n_grid
    y = t(y0).clone()
    steps = t(n_steps, torch.int64)
    keep_f, keep_q = out_force.shape[0] > 0, out_q.shape[0] > 0
    n_rec = out_stress.shape[1]
    rec_s = torch.zeros((nb, n_rec, nd), dtype=torch.float64, device=dev)
    rec_f = torch.zeros((nb, n_rec, nw), dtype=torch.float64, device=dev) if keep_f else None
    rec_q = torch.zeros((nb, n_rec, nm), dtype=torch.float64, device=dev) if keep_q else None
    pmin = torch.full((nb,), float("inf"), dtype=torch.float64, device=dev)

    def deriv(ts, yt, want_stress):
        q, qd = yt[:, :nm], yt[:, nm : 2 * nm]
        xv, xvd = yt[:, 2 * nm : 2 * nm + nv], yt[:, 2 * nm + nv :]
        xw = x0_t[:, None] + v[:, None] * ts[:, None] - wx_t  # (B, W)
        # road: cubic Hermite on the grid with exact slopes, level beyond its ends
        g = (xw - gx0_t[:, None]) / gdx
        j = torch.clamp(torch.floor(g).to(torch.int64), 0, n_grid - 2)
        s = torch.clamp(g - j, 0.0, 1.0)
        i0, i1 = trk + j, trk + j + 1
        r0, r1 = torch.gather(rg_f, 1, i0), torch.gather(rg_f, 1, i1)
        d0, d1 = torch.gather(drg_f, 1, i0), torch.gather(drg_f, 1, i1)
        s2, s3 = s * s, s * s * s
        r = (
            (2 * s3 - 3 * s2 + 1) * r0
            + (s3 - 2 * s2 + s) * gdx * d0
            + (-2 * s3 + 3 * s2) * r1
            + (s3 - s2) * gdx * d1
        )
        dr = ((6 * s2 - 6 * s) * r0 + (-6 * s2 + 6 * s) * r1) / gdx + (
            (3 * s2 - 4 * s + 1) * d0 + (3 * s2 - 2 * s) * d1
        )
        # deck: Hermite line functions of the element under each wheel
        on = (xw >= 0.0) & (xw <= span)
        e = torch.clamp((xw / le).to(torch.int64), 0, n_el - 1)
        xi = torch.where(on, xw / le - e, torch.zeros_like(xw))
        x2, x3 = xi * xi, xi * xi * xi
        h = torch.stack(
            [
                1 - 3 * x2 + 2 * x3,
                le * (xi - 2 * x2 + x3),
                3 * x2 - 2 * x3,
                le * (-x2 + x3),
                1.0 - xi,
                xi,
            ],
            dim=-1,
        )  # (B, W, 6)
        gd = torch.stack(
            [
                (-6 * xi + 6 * x2) / le,
                1 - 4 * xi + 3 * x2,
                (6 * xi - 6 * x2) / le,
                -2 * xi + 3 * x2,
                -torch.ones_like(xi) / le,
                torch.ones_like(xi) / le,
            ],
            dim=-1,
        )
        flat = line_t * n_el + e
        blk = blk_all[flat]  # (B, W, 6, n_cols)
        onf = on.to(torch.float64)
        psi = torch.einsum("bwc,bwck->bwk", h, blk[..., :nm]) * onf[..., None]
        dpsi = torch.einsum("bwc,bwck->bwk", gd, blk[..., :nm]) * onf[..., None]
        wb = torch.einsum("bwk,bk->bw", psi, q)
        wbd = torch.einsum("bwk,bk->bw", psi, qd) + v[:, None] * torch.einsum("bwk,bk->bw", dpsi, q)
        u = torch.einsum("bwv,bv->bw", tm, xv)
        ud = torch.einsum("bwv,bv->bw", tm, xvd)
        p = torch.clamp(ps_t + kt_t * (wb + r - u) + ct_t * (wbd + v[:, None] * dr - ud), min=0.0)
        qdd = -2.0 * ze * om * qd - om * om * q - torch.einsum("bwk,bw->bk", psi, p)
        xvdd = (
            -torch.einsum("bjm,bm->bj", mk, xv)
            - torch.einsum("bjm,bm->bj", mc, xvd)
            + torch.einsum("bjw,bw->bj", mtt, p - ps_t)
        )
        dy = torch.cat([qd, qdd, xvd, xvdd], dim=1)
        sig = None
        if want_stress:
            res = torch.einsum("bwc,bwck->bwk", h, blk[..., nm:]) * onf[..., None]
            sig = q @ sm.T - torch.einsum("bw,bwd->bd", p, res)
        return dy, p, sig

    n_max = int(n_steps.max())
    for n in range(n_max + 1):
        active = steps >= n  # crossings still running at step n
        tn = n * dts_t
        rec = (n % record_every) == 0
        k1, p, sig = deriv(tn, y, rec)
        pmin = torch.where(active, torch.minimum(pmin, p.min(dim=1).values), pmin)
        if rec:
            rr = n // record_every
            rec_s[:, rr] = sig
            if keep_f:
                rec_f[:, rr] = p
            if keep_q:
                rec_q[:, rr] = y[:, :nm]
        if n == n_max:
            break
        step = active & (steps > n)
        dt = dts_t[:, None]
        k2, _, _ = deriv(tn + 0.5 * dts_t, y + 0.5 * dt * k1, False)
        k3, _, _ = deriv(tn + 0.5 * dts_t, y + 0.5 * dt * k2, False)
        k4, _, _ = deriv(tn + dts_t, y + dt * k3, False)
        y = torch.where(step[:, None], y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), y)
    out_stress[...] = rec_s.cpu().numpy()
    if keep_f:
        out_force[...] = rec_f.cpu().numpy()
    if keep_q:
        out_q[...] = rec_q.cpu().numpy()
    out_min_force[...] = pmin.cpu().numpy()
