"""Compiled RK4 kernel of the coupled vehicle–bridge equations (Eq. 1 of Zhang & Yuan 2014).

One call integrates a batch of crossings. The crossings are sorted by their
number of steps and taken ``LANES`` at a time: the state of a lane group is
held as structure-of-arrays (``y[dof, lane]``) and every state-dependent
operation is a loop over the lanes, which LLVM turns into SIMD instructions
(eight float64 lanes: two AVX2 registers per value, two independent streams);
``numba.prange`` spreads the groups over the cores, in a snake order of their
lengths so that each core gets short and long crossings alike. Each lane keeps
its own step and step count (a lane that has finished stops recording; sorting
keeps the groups' step counts close), so a crossing alone and the same crossing
in any batch give the same numbers: no operation mixes lanes, and the only
terms a group adds to a lane are exact zeros.

The wheel positions of a fixed-step crossing are known in advance
(``x = x0 + v t - x_wheel``), so the bridge line functions and the road grid
(cubic Hermite with exact slopes) are sampled once per step at the two
positions RK4 visits (``t + dt/2`` for stages 2 and 3, ``t + dt`` for stage
4, reused as stage 1 of the next step) instead of at every stage; a wheel
off the span in every lane of a group is skipped. The line functions (Hermite
in x, one table per distinct wheel line of the batch, shared by its crossings)
are evaluated by Horner's scheme from per-element cubics in the local
coordinate (:func:`element_polynomials`). Per stage the kernel forms the tyre
forces from the relative displacement and velocity, clips them at zero
(lift-off), and accumulates modal and vehicle forces; the vehicle matrices
``M^-1 K``, ``M^-1 C``, ``M^-1 T^T`` and ``T`` are applied through their
non-zero pattern (the union over the group's lanes), a row at a time with the
row's sum held in registers, its terms in the order of the dense sweeps.
While the bridge is at rest and no wheel has reached the span in any lane of a
group (the approach, about half the steps), its rows of the stages and the update
are skipped: they would stay exact zeros.
Results agree with the one-crossing-per-iteration kernel this replaced (issue
12; ``benchmarks/_baseline_kernel.py``) to round-off: the Horner form,
stage 4's time ``(n + 1) dt`` instead of ``n dt + dt`` and fused multiply-adds
change the last bits. The products and sums of the step loop are fused
multiply-adds written out (:func:`_fma1`, LLVM's ``llvm.fma``: one rounding
instead of two, one instruction where the CPU has FMA, a correctly rounded
library call, much slower, where it has not: the same bits on every CPU). There are no
fast-math flags: LLVM neither fuses nor reorders anything else, every sum keeps
its order, and a lane computes what the crossing alone would (numba's
``fastmath={"contract"}`` instead fused some lanes' operations and not others':
a crossing in a batch then differed from itself alone in the last bit). All
arrays are float64; shapes are documented in :func:`integrate`.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

__all__ = ["integrate", "element_blocks", "element_polynomials", "LANES", "ABORT_EVERY", "N_ROWS"]

#: Crossings integrated together in one SIMD lane group (eight float64: two AVX2 registers;
#: 1.13x the throughput of four on this machine's batch of 256, bitwise the same results).
LANES = 8
#: Rows of a wheel line's per-element polynomial table (:func:`element_polynomials`).
N_ROWS = 7
#: Steps between two reads of :func:`integrate`'s ``abort`` flag, which another thread may
#: set while the kernel runs without the GIL (how Ctrl-C reaches it: see
#: ``physics.dynamics.solver.interrupt_kernels``); a load and a compare, free beside a step.
ABORT_EVERY = 64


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


@njit(cache=True)
def element_polynomials(blocks, le):
    """(NL, n_el, 6, K) element blocks -> (NL, n_el, N_ROWS, K) cubics in the local coordinate.

    On element ``e`` with ``xi = x / le - e`` in [0, 1] a line function is
    ``h0 A_e + h1 B_e + h2 A_e+1 + h3 B_e+1 + (1 - xi) C_e + xi C_e+1`` (cubic Hermite values
    ``A`` and slopes ``B``, linear part ``C``). Collected in powers of ``xi`` it is
    ``c0 + xi (c1 + xi (c2 + xi c3))`` and its x-slope ``d1 + xi (d2 + xi d3)`` with
    ``d = (c1, 2 c2, 3 c3) / le``: rows ``c0, c1, c2, c3, d1, d2, d3``. Horner's scheme takes 6
    flops for a value and 5 for a slope where the Hermite form took 11 and 12.
    """
    nl, n_el, _, nk = blocks.shape
    out = np.empty((nl, n_el, N_ROWS, nk))
    for li in range(nl):
        for e in range(n_el):
            for k in range(nk):
                a0 = blocks[li, e, 0, k]
                b0 = blocks[li, e, 1, k] * le
                a1 = blocks[li, e, 2, k]
                b1 = blocks[li, e, 3, k] * le
                l0 = blocks[li, e, 4, k]
                l1 = blocks[li, e, 5, k]
                c1 = b0 - l0 + l1
                c2 = -3.0 * a0 - 2.0 * b0 + 3.0 * a1 - b1
                c3 = 2.0 * a0 + b0 - 2.0 * a1 + b1
                out[li, e, 0, k] = a0 + l0
                out[li, e, 1, k] = c1
                out[li, e, 2, k] = c2
                out[li, e, 3, k] = c3
                out[li, e, 4, k] = c1 / le
                out[li, e, 5, k] = 2.0 * c2 / le
                out[li, e, 6, k] = 3.0 * c3 / le
    return out


@njit(cache=True, inline="always")
def _road_weights(gx0, gdx, inv_gdx, n, x):
    """Grid cell ``j`` and cubic-Hermite weights of the road grid (``n`` points) at ``x``.

    Returns ``j`` and the weights of ``r[j], gdx dr[j], r[j+1], gdx dr[j+1]`` in the
    elevation, then of ``r[j], r[j+1]`` and ``dr[j], dr[j+1]`` in the slope (``inv_gdx`` is
    ``1 / gdx``: multiplications, not divisions, in the step loop).
    """
    g = (x - gx0) * inv_gdx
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
    return (
        j,
        2 * s3 - 3 * s2 + 1,
        (s3 - 2 * s2 + s) * gdx,
        -2 * s3 + 3 * s2,
        (s3 - s2) * gdx,
        (6 * s2 - 6 * s) * inv_gdx,
        (-6 * s2 + 6 * s) * inv_gdx,
        3 * s2 - 4 * s + 1,
        3 * s2 - 2 * s,
    )


@njit(cache=True, inline="always")
def _road(rflat, dflat, row, wts):
    """Road elevation and slope on grid row ``row`` (weights from :func:`_road_weights`)."""
    j, a0, a1, a2, a3, c0, c1, c2, c3 = wts
    r0, r1 = rflat[row, j], rflat[row, j + 1]
    d0, d1 = dflat[row, j], dflat[row, j + 1]
    r = _fma1(a3, d1, _fma1(a2, r1, _fma1(a1, d0, a0 * r0)))
    dr = _fma1(c1, r1, c0 * r0) + _fma1(c3, d1, c2 * d0)
    return r, dr


# -- LANES-wide values: a crossing per lane, held as tuples so that they live in registers
# (numba's arrays may alias one another, which keeps LLVM from vectorising loops over lanes
# and from holding accumulators in registers; tuples are plain SSA values)


@njit(cache=True, inline="always")
def _ld(a, r):
    return (a[r, 0], a[r, 1], a[r, 2], a[r, 3], a[r, 4], a[r, 5], a[r, 6], a[r, 7])


@njit(cache=True, inline="always")
def _st(a, r, x):
    a[r, 0] = x[0]
    a[r, 1] = x[1]
    a[r, 2] = x[2]
    a[r, 3] = x[3]
    a[r, 4] = x[4]
    a[r, 5] = x[5]
    a[r, 6] = x[6]
    a[r, 7] = x[7]


@njit(cache=True, inline="always")
def _add(x, y):
    return (
        x[0] + y[0],
        x[1] + y[1],
        x[2] + y[2],
        x[3] + y[3],
        x[4] + y[4],
        x[5] + y[5],
        x[6] + y[6],
        x[7] + y[7],
    )


@njit(cache=True, inline="always")
def _sub(x, y):
    return (
        x[0] - y[0],
        x[1] - y[1],
        x[2] - y[2],
        x[3] - y[3],
        x[4] - y[4],
        x[5] - y[5],
        x[6] - y[6],
        x[7] - y[7],
    )


@njit(cache=True, inline="always")
def _smul(s, x):
    return (s * x[0], s * x[1], s * x[2], s * x[3], s * x[4], s * x[5], s * x[6], s * x[7])


@intrinsic
def _fma1(typingctx, a, b, c):
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma``): the same bits in a SIMD lane and
    in scalar code, so every lane of a group computes what the crossing alone would."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        f = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(f, args)

    return sig, codegen


@njit(cache=True, inline="always")
def _fma(x, y, z):
    """``x * y + z`` lane by lane, fused (:func:`_fma1`)."""
    return (
        _fma1(x[0], y[0], z[0]),
        _fma1(x[1], y[1], z[1]),
        _fma1(x[2], y[2], z[2]),
        _fma1(x[3], y[3], z[3]),
        _fma1(x[4], y[4], z[4]),
        _fma1(x[5], y[5], z[5]),
        _fma1(x[6], y[6], z[6]),
        _fma1(x[7], y[7], z[7]),
    )


@njit(cache=True, inline="always")
def _fnma(x, y, z):
    """``z - x * y`` lane by lane, fused (:func:`_fma1` of ``-x``: exact negation)."""
    return (
        _fma1(-x[0], y[0], z[0]),
        _fma1(-x[1], y[1], z[1]),
        _fma1(-x[2], y[2], z[2]),
        _fma1(-x[3], y[3], z[3]),
        _fma1(-x[4], y[4], z[4]),
        _fma1(-x[5], y[5], z[5]),
        _fma1(-x[6], y[6], z[6]),
        _fma1(-x[7], y[7], z[7]),
    )


@njit(cache=True, inline="always")
def _sfma(s, x, z):
    """``s * x + z`` for a scalar ``s``, fused (:func:`_fma1`)."""
    return (
        _fma1(s, x[0], z[0]),
        _fma1(s, x[1], z[1]),
        _fma1(s, x[2], z[2]),
        _fma1(s, x[3], z[3]),
        _fma1(s, x[4], z[4]),
        _fma1(s, x[5], z[5]),
        _fma1(s, x[6], z[6]),
        _fma1(s, x[7], z[7]),
    )


@njit(cache=True, inline="always")
def _clip0(x):
    """Lift-off: a tensile (negative) tyre force is zero; NaN stays NaN."""
    return (
        0.0 if x[0] < 0.0 else x[0],
        0.0 if x[1] < 0.0 else x[1],
        0.0 if x[2] < 0.0 else x[2],
        0.0 if x[3] < 0.0 else x[3],
        0.0 if x[4] < 0.0 else x[4],
        0.0 if x[5] < 0.0 else x[5],
        0.0 if x[6] < 0.0 else x[6],
        0.0 if x[7] < 0.0 else x[7],
    )


@njit(cache=True)
def _pattern(a, c, lanes, n_real, transpose):
    """Non-zero pattern (union over the lanes) of one or two stacked matrices, as sweeps.

    Entry (outer o, inner r) is ``a[lane_b, o, r]`` (``a[lane_b, r, o]`` when ``transpose``);
    ``c`` (same shape as ``a``, or zero-sized) is a second matrix on the same pattern.
    Returns ``outer, inner`` (P,) ordered by outer then inner, as a dense double loop visits
    them, and the values ``va, vc`` (P, LANES), zero in padding lanes.
    """
    n_o = a.shape[2] if transpose else a.shape[1]
    n_i = a.shape[1] if transpose else a.shape[2]
    two = c.shape[0] > 0
    mask = np.zeros((n_o, n_i), np.bool_)
    for ln in range(n_real):
        b = lanes[ln]
        for o in range(n_o):
            for r in range(n_i):
                x = a[b, r, o] if transpose else a[b, o, r]
                y = 0.0
                if two:
                    y = c[b, r, o] if transpose else c[b, o, r]
                if x != 0.0 or y != 0.0:
                    mask[o, r] = True
    npat = 0
    for o in range(n_o):
        for r in range(n_i):
            if mask[o, r]:
                npat += 1
    outer = np.empty(npat, np.int64)
    inner = np.empty(npat, np.int64)
    va = np.zeros((npat, LANES))
    vc = np.zeros((npat, LANES))
    p = 0
    for o in range(n_o):
        for r in range(n_i):
            if mask[o, r]:
                outer[p] = o
                inner[p] = r
                for ln in range(n_real):
                    b = lanes[ln]
                    va[p, ln] = a[b, r, o] if transpose else a[b, o, r]
                    if two:
                        vc[p, ln] = c[b, r, o] if transpose else c[b, o, r]
                p += 1
    return outer, inner, va, vc


@njit(cache=True)
def _lane_rows(a, lanes, n_real):
    """(B, K) -> (K, LANES): the rows of the group's crossings, padding lanes zero."""
    out = np.zeros((a.shape[1], LANES))
    for ln in range(n_real):
        for k in range(a.shape[1]):
            out[k, ln] = a[lanes[ln], k]
    return out


@njit(cache=True)
def _row_starts(outer, n):
    """Start of each of the ``n`` rows in a pattern sorted by row (``outer``); (n + 1,)."""
    starts = np.zeros(n + 1, np.int64)
    for p in range(outer.size):
        starts[outer[p] + 1] = p + 1
    for r in range(n):
        if starts[r + 1] < starts[r]:
            starts[r + 1] = starts[r]
    return starts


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
    abort,
):
    """Integrate ``B`` crossings with fixed-step RK4.

    Shapes: ``dts, speed, x0, gx0`` (B,); ``n_steps`` (B,) int; ``omega, zeta`` (M,);
    ``blocks`` (NL, n_el, 6, M + D) element blocks (:func:`element_blocks`) of the batch's NL
    distinct wheel lines; ``line_of`` (B, W) int, the line of each wheel; ``smodal`` (D, M);
    ``minv_k, minv_c`` (B, V, V); ``minv_tt`` (B, V, W); ``tmap`` (B, W, V);
    ``kt, ct, ps, wx`` (B, W); ``track`` (B, W) int; ``y0`` (B, 2M + 2V);
    ``rg, drg`` (B, 2, G) road grids. Outputs, every ``record_every``-th step:
    ``out_stress`` (B, R, D); ``out_force`` (B, R, W) and ``out_q`` (B, R, M), each
    skipped when given with a zero leading dimension; ``out_min_force`` (B,).
    ``abort`` (1,) int: read every ``ABORT_EVERY`` steps; non-zero stops the call early.
    """
    nb = dts.shape[0]
    blocks = element_polynomials(blocks, le)
    order = np.argsort(n_steps, kind="mergesort")
    n_groups = (nb + LANES - 1) // LANES
    if n_groups == 1:  # one group: in this thread (a prange would wake the thread pool,
        lanes = np.empty(LANES, np.int64)  # ms on a busy machine for a sub-ms crossing)
        for ln in range(LANES):
            lanes[ln] = order[min(ln, nb - 1)]
        _integrate_group(
            lanes, nb, dts, n_steps, record_every, omega, zeta, blocks, line_of, le,
            span, smodal, minv_k, minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0,
            y0, rg, drg, gx0, gdx, out_stress, out_force, out_q, out_min_force, abort,
        )  # fmt: skip
        return
    # prange hands each thread an equal run of consecutive iterations: taken in the order of
    # the groups' lengths, one thread would get all the slow (long) crossings (3/4 efficiency
    # on two threads for speeds 10-30 m/s). A snake order (shortest, longest, second
    # shortest, ...) gives every run short and long groups alike.
    for gg in prange(n_groups):
        g = gg // 2 if gg % 2 == 0 else n_groups - 1 - gg // 2
        lanes = np.empty(LANES, np.int64)
        n_real = min(LANES, nb - g * LANES)
        for ln in range(LANES):
            lanes[ln] = order[g * LANES + min(ln, n_real - 1)]
        _integrate_group(
            lanes, n_real, dts, n_steps, record_every, omega, zeta, blocks, line_of, le,
            span, smodal, minv_k, minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0,
            y0, rg, drg, gx0, gdx, out_stress, out_force, out_q, out_min_force, abort,
        )  # fmt: skip


@njit(cache=True, nogil=True)
def _integrate_group(
    lanes, n_real, dts, n_steps, record_every, omega, zeta, blocks, line_of, le, span,
    smodal, minv_k, minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0, y0, rg, drg,
    gx0, gdx, out_stress, out_force, out_q, out_min_force, abort,
):  # fmt: skip
    """RK4 of the ``n_real`` crossings ``lanes[:n_real]`` side by side (one SIMD lane each)."""
    nw = line_of.shape[1]
    nm = omega.shape[0]
    nd = smodal.shape[0]
    nv = minv_k.shape[1]
    ncol = nm + nd
    ny = 2 * nm + 2 * nv
    iv, ivd = 2 * nm, 2 * nm + nv  # vehicle displacements, velocities in y
    keep_q = out_q.shape[0] > 0
    keep_f = out_force.shape[0] > 0
    om2 = omega * omega
    c2 = 2.0 * zeta * omega
    # per-lane constants (padding lanes repeat the last real one; they never record)
    lane_c = np.empty((3, LANES))  # dt, dt / 2, dt / 6
    ns = np.empty(LANES, np.int64)
    y = np.empty((ny, LANES))
    for ln in range(LANES):
        b = lanes[ln]
        lane_c[0, ln] = dts[b]
        lane_c[1, ln] = 0.5 * dts[b]
        lane_c[2, ln] = dts[b] / 6.0
        ns[ln] = n_steps[b]
        for j in range(ny):
            y[j, ln] = y0[b, j]
    dt = _ld(lane_c, 0)
    hdt = _ld(lane_c, 1)
    dt6 = _ld(lane_c, 2)
    nmax = ns.max()
    ktl = _lane_rows(kt, lanes, n_real)
    ctl = _lane_rows(ct, lanes, n_real)
    psl = _lane_rows(ps, lanes, n_real)
    # vehicle matrices through their non-zero patterns, row by row (row j's sum in a register,
    # its terms in the order of the dense sweeps: M^-1 K, M^-1 C by DOF m, then M^-1 T^T by
    # wheel i); T by wheel then DOF
    none = np.zeros((0, 0, 0))
    k_r, k_m, kv, cv = _pattern(minv_k, minv_c, lanes, n_real, False)
    t_r, t_i, tt_v, _ = _pattern(minv_tt, none, lanes, n_real, False)
    tm_r, tm_c, tm_v, _ = _pattern(tmap, none, lanes, n_real, False)
    k_0 = _row_starts(k_r, nv)
    t_0 = _row_starts(t_r, nv)
    tm_0 = _row_starts(tm_r, nw)  # wheel i's entries of T
    # sampled line functions and road: slots 0/1 the whole-step times (alternating), 2 the half
    psi = np.zeros((3 * nw * ncol, LANES))
    vdpsi = np.zeros((3 * nw * nm, LANES))
    road = np.zeros((3 * nw, LANES))
    vdroad = np.zeros((3 * nw, LANES))
    anyon = np.zeros(3 * nw, np.int8)
    was_on = np.zeros((3 * nw, LANES), np.int8)
    ts = np.empty(LANES)
    yt = np.zeros((ny, LANES))
    kk = np.zeros((4 * ny, LANES))
    pw = np.zeros((nw, LANES))
    sig = np.zeros((nd, LANES))
    dpw = np.zeros((nw, LANES))  # P - P_s
    pmin = np.full(LANES, np.inf)
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # per-lane tables of the sampling, and flat views of the blocks and road grids
    n_el = blocks.shape[1]
    bflat = blocks.reshape(blocks.shape[0] * n_el * N_ROWS, ncol)
    rflat = rg.reshape(rg.shape[0] * 2, rg.shape[2])
    dflat = drg.reshape(drg.shape[0] * 2, drg.shape[2])
    lane_f = np.zeros((3, LANES))
    wxl = np.zeros((nw, LANES))
    trkl = np.zeros((nw, LANES), np.int64)
    blk0 = np.zeros((nw, LANES), np.int64)
    for ln in range(n_real):
        b = lanes[ln]
        lane_f[0, ln] = x0[b]
        lane_f[1, ln] = speed[b]
        lane_f[2, ln] = gx0[b]
        for i in range(nw):
            wxl[i, ln] = wx[b, i]
            trkl[i, ln] = 2 * b + track[b, i]
            blk0[i, ln] = line_of[b, i] * n_el * N_ROWS
    # The bridge at rest with no wheel on the span (the approach) stays exactly at rest: its
    # rows of the stages and the update are skipped until a wheel reaches the span in some
    # lane (``live``); they stay the zeros the skipped arithmetic would give (y and the
    # records bit for bit from the solver's +0.0 start; kk up to the sign of a zero, which no
    # sum can see; a -0.0 start would stay -0.0 where the arithmetic makes it +0.0).
    live = False
    for j in range(2 * nm):
        for ln in range(LANES):
            if y[j, ln] != 0.0:
                live = True
    fc = 0
    n_grid = rflat.shape[1]
    inv_gdx = 1.0 / gdx
    inv_le = 1.0 / le
    for n in range(nmax + 1):
        if n % ABORT_EVERY == 0 and abort[0] != 0:
            return
        fn = 1 - fc
        rec = (n % record_every) == 0
        for st in range(4):
            # phase: road
            # Line functions and road under the wheels (written here, not called: passing
            # arrays to a function costs reference counts): the first whole-step time
            # before stage 1, then the half-step and next whole-step times before stage 2.
            # Rows w = slot * W + i: psi[w * (M + D) + k] deck line values of the M modes,
            # then the D details; vdpsi[w * M + k] speed times their x-slope; road / vdroad
            # elevation and speed times slope; anyon[w] wheel i on the span in some lane;
            # was_on[w, lane] entries that are non-zero. Padding lanes stay zero.
            n_jobs = (1 if n == 0 else 0) if st == 0 else (2 if st == 1 else 0)
            for job in range(n_jobs):
                if st == 0:
                    sl, nc = fc, ncol
                    for ln in range(LANES):
                        ts[ln] = 0.0
                elif job == 0:
                    sl, nc = 2, nm
                    for ln in range(LANES):
                        ts[ln] = n * lane_c[0, ln] + lane_c[1, ln]
                else:
                    sl, nc = fn, ncol
                    for ln in range(LANES):
                        ts[ln] = (n + 1) * lane_c[0, ln]
                for i in range(nw):
                    anyon[sl * nw + i] = 0
                for ln in range(n_real):
                    v = lane_f[1, ln]
                    xf = lane_f[0, ln] + v * ts[ln]
                    gx0_l = lane_f[2, ln]
                    x_prev = np.nan
                    wts = _road_weights(gx0_l, gdx, inv_gdx, n_grid, 0.0)
                    for i in range(nw):
                        w = sl * nw + i
                        xw = xf - wxl[i, ln]
                        if xw != x_prev:  # the wheels of an axle share their weights
                            wts = _road_weights(gx0_l, gdx, inv_gdx, n_grid, xw)
                            x_prev = xw
                        r, dr = _road(rflat, dflat, trkl[i, ln], wts)
                        road[w, ln] = r
                        vdroad[w, ln] = v * dr
                        # phase: shape
                        if (xw >= 0.0) and (xw <= span):
                            anyon[w] = 1
                            was_on[w, ln] = 1
                            xl = xw * inv_le
                            e = int(xl)
                            if e > n_el - 1:
                                e = n_el - 1
                            xi = xl - e
                            rb = blk0[i, ln] + N_ROWS * e
                            for k in range(nc):
                                psi[w * ncol + k, ln] = _fma1(
                                    xi,
                                    _fma1(xi, _fma1(xi, bflat[rb + 3, k], bflat[rb + 2, k]),
                                          bflat[rb + 1, k]),
                                    bflat[rb, k],
                                )  # fmt: skip
                            for k in range(nm):
                                vdpsi[w * nm + k, ln] = v * _fma1(
                                    xi, _fma1(xi, bflat[rb + 6, k], bflat[rb + 5, k]),
                                    bflat[rb + 4, k],
                                )  # fmt: skip
                        elif was_on[w, ln]:  # off the span: zero, once
                            was_on[w, ln] = 0
                            for k in range(ncol):
                                psi[w * ncol + k, ln] = 0.0
                            for k in range(nm):
                                vdpsi[w * nm + k, ln] = 0.0
                        # phase: road
                if not live:
                    for i in range(nw):
                        if anyon[sl * nw + i] != 0:
                            live = True
            # phase: stage
            j0 = 0 if live else 2 * nm  # the bridge's rows, or only the vehicle's
            if st == 0:
                slot = fc
                for j in range(j0, ny):
                    _st(yt, j, _ld(y, j))
            elif st == 3:
                slot = fn
                for j in range(j0, ny):
                    _st(yt, j, _fma(dt, _ld(kk, 2 * ny + j), _ld(y, j)))
            else:
                slot = 2
                for j in range(j0, ny):
                    _st(yt, j, _fma(hdt, _ld(kk, (st - 1) * ny + j), _ld(y, j)))
            o = st * ny  # this stage's rows of kk
            srec = rec and st == 0
            # phase: modal
            # bridge: modal damping and stiffness
            for k in range(nm if live else 0):
                q = _ld(yt, k)
                qd = _ld(yt, nm + k)
                _st(kk, o + k, qd)
                _st(kk, o + nm + k, _sfma(-om2[k], q, _smul(-c2[k], qd)))
            if srec and live:
                for d in range(nd):
                    s = zero
                    for k in range(nm):
                        s = _sfma(smodal[d, k], _ld(yt, k), s)
                    _st(sig, d, s)
            # phase: contact
            # wheels: deck, road, tyre force with lift-off
            for i in range(nw):
                w = slot * nw + i
                u = zero
                ud = zero
                for p in range(tm_0[i], tm_0[i + 1]):
                    tv = _ld(tm_v, p)
                    u = _fma(tv, _ld(yt, iv + tm_c[p]), u)
                    ud = _fma(tv, _ld(yt, ivd + tm_c[p]), ud)
                wb = zero
                wbd = zero
                on = anyon[w] != 0
                if on:
                    for k in range(nm):
                        ph = _ld(psi, w * ncol + k)
                        q = _ld(yt, k)
                        wb = _fma(ph, q, wb)
                        wbd = _fma(_ld(vdpsi, w * nm + k), q, _fma(ph, _ld(yt, nm + k), wbd))
                p_i = _fma(
                    _ld(ctl, i),
                    _sub(_add(wbd, _ld(vdroad, w)), ud),
                    _fma(_ld(ktl, i), _sub(_add(wb, _ld(road, w)), u), _ld(psl, i)),
                )
                p_i = _clip0(p_i)
                _st(pw, i, p_i)
                # phase: scatter
                if on:
                    for k in range(nm):
                        r = o + nm + k
                        _st(kk, r, _fnma(_ld(psi, w * ncol + k), p_i, _ld(kk, r)))
                    if srec:
                        for d in range(nd):
                            _st(sig, d, _fnma(p_i, _ld(psi, w * ncol + nm + d), _ld(sig, d)))
                # phase: contact
            # phase: vehicle
            # vehicle: M^-1 (-K x - C x' + T^T (P - P_s)), as sparse row sums
            for i in range(nw):
                _st(dpw, i, _sub(_ld(pw, i), _ld(psl, i)))
            for j in range(nv):
                _st(kk, o + iv + j, _ld(yt, ivd + j))
                a = zero
                for q in range(k_0[j], k_0[j + 1]):
                    m = k_m[q]
                    a = _fnma(_ld(cv, q), _ld(yt, ivd + m), _fnma(_ld(kv, q), _ld(yt, iv + m), a))
                for q in range(t_0[j], t_0[j + 1]):
                    a = _fma(_ld(tt_v, q), _ld(dpw, t_i[q]), a)
                _st(kk, o + ivd + j, a)
            # phase: record
            if st == 0:
                for ln in range(n_real):
                    if n > ns[ln]:
                        continue
                    b = lanes[ln]
                    for i in range(nw):
                        if pw[i, ln] < pmin[ln]:
                            pmin[ln] = pw[i, ln]
                    if rec:
                        rr = n // record_every
                        for d in range(nd):
                            out_stress[b, rr, d] = sig[d, ln]
                        if keep_f:
                            for i in range(nw):
                                out_force[b, rr, i] = pw[i, ln]
                        if keep_q:
                            for k in range(nm):
                                out_q[b, rr, k] = y[k, ln]
                if n == nmax:
                    break
        if n == nmax:
            break
        # phase: update
        for j in range(2 * nm if not live else 0, ny):
            k14 = _add(
                _sfma(2.0, _ld(kk, 2 * ny + j), _sfma(2.0, _ld(kk, ny + j), _ld(kk, j))),
                _ld(kk, 3 * ny + j),
            )
            _st(y, j, _fma(dt6, k14, _ld(y, j)))
        fc = fn
    for ln in range(n_real):
        out_min_force[lanes[ln]] = pmin[ln]
