"""Compiled RK4 kernel of the coupled vehicle–bridge equations (Eq. 1 of Zhang & Yuan 2014).

One call integrates a batch of crossings. The crossings are sorted by their
number of steps and taken ``LANES`` at a time: the state of a lane group is
held as structure-of-arrays (``y[dof, lane]``) and every state-dependent
operation is a loop over the lanes, which LLVM turns into SIMD instructions
(eight float64 lanes: two AVX2 registers per value, two independent streams);
``numba.prange`` spreads the groups over the cores (dealt to them beforehand by
their lengths, see below). Each lane keeps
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
Where every lane of a group holds the same vehicle (a batch of one truck type; a
padding lane takes the coefficients, step and start state of the group's last
crossing, but no road or span, and never records) those coefficients are scalars
broadcast to the lanes: ``fma(-s, x, z)`` is each lane's ``fma(-v, x, z)`` with
``v = s``, the same bits from one load instead of a row of them; a group of mixed vehicles
takes a coefficient per lane. While the bridge is at rest and no wheel has
reached the span in any lane of a group (the approach, about half the steps),
its rows of the stages and the update are skipped: they would stay exact zeros.
The stage states are kept side by side with the state (``y`` holds four blocks:
the state, read as stage 1's, then stages 2 to 4), so a displacement's
derivative, its stage's velocity, is read where it is instead of being copied
into the derivatives at every stage (a saving of stores, which one 128-bit port
makes the scarce resource on this machine's CPU).

Every LANES-wide array is flat (row ``r``, lane ``l`` at ``r * LANES + l``) and
indexed with unsigned integers (:func:`_ld`, :func:`_lx`): numba indexes with a
signed integer through a negative-index wrap and a 2-D array through its run-time
row length, integer work that outnumbered the arithmetic in the inner loops (the
vehicle's row sums took about 40 instructions for 4 fused multiply-adds; 14 now).
The lane groups are dealt to the threads before the parallel loop, longest first,
each to the thread with the least work so far (the longest-processing-time rule;
a group's work is its longest crossing's step count): the snake order this
replaced left one of two threads idle some 8 % of a batch of 256.
The flat unsigned indexing, the scalar coefficients, the stage blocks and the
dealing give the same bits as the kernel before them (issue 12:
``benchmarks/ab_kernel.py``, every summary equal; 1.4x its integration speed).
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
from numba import get_num_threads, njit, prange, types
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
    """Road elevation and slope of the flat grid row starting at ``row`` (weights from
    :func:`_road_weights`)."""
    j, a0, a1, a2, a3, c0, c1, c2, c3 = wts
    o = row + _u(j)
    r0, r1 = rflat[o], rflat[o + _U1]
    d0, d1 = dflat[o], dflat[o + _U1]
    r = _fma1(a3, d1, _fma1(a2, r1, _fma1(a1, d0, a0 * r0)))
    dr = _fma1(c1, r1, c0 * r0) + _fma1(c3, d1, c2 * d0)
    return r, dr


# -- LANES-wide values: a crossing per lane, held as tuples so that they live in registers
# (numba's arrays may alias one another, which keeps LLVM from vectorising loops over lanes
# and from holding accumulators in registers; tuples are plain SSA values). Their arrays are
# flat, row r's lanes at r * LANES ...: numba indexes with a signed integer through a
# negative-index wrap (a compare and a select per index) and a 2-D array through its
# run-time row length (a multiply); an unsigned index (``_u``) into a flat array with the
# constant row length takes neither. Same arithmetic, same bits: 1.18x the step loop's speed.

_u = np.uint64
_U1, _U2, _U3, _U4, _U5, _U6, _U7 = (np.uint64(i) for i in range(1, 8))
_UL = np.uint64(LANES)


@njit(cache=True, inline="always")
def _lx(r, ln):
    """Flat index of row ``r``, lane ``ln`` (unsigned: no wrap)."""
    return _u(r) * _UL + _u(ln)


@njit(cache=True, inline="always")
def _ldo(a, o):
    """The LANES values of a flat array from unsigned offset ``o`` (a row times LANES)."""
    return (a[o], a[o + _U1], a[o + _U2], a[o + _U3], a[o + _U4], a[o + _U5], a[o + _U6],
            a[o + _U7])  # fmt: skip


@njit(cache=True, inline="always")
def _ld(a, r):
    """Row ``r`` of a flat LANES-wide array."""
    return _ldo(a, _u(r) * _UL)


@njit(cache=True, inline="always")
def _st(a, r, x):
    """Store ``x`` in row ``r`` of a flat LANES-wide array."""
    o = _u(r) * _UL
    a[o] = x[0]
    a[o + _U1] = x[1]
    a[o + _U2] = x[2]
    a[o + _U3] = x[3]
    a[o + _U4] = x[4]
    a[o + _U5] = x[5]
    a[o + _U6] = x[6]
    a[o + _U7] = x[7]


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
def _k14(a, r, stride):
    """RK4's ``k1 + 2 k2 + 2 k3 + k4`` from rows ``r + s * stride`` (s = 0 .. 3) of ``a``."""
    return _add(
        _sfma(2.0, _ld(a, r + 2 * stride), _sfma(2.0, _ld(a, r + stride), _ld(a, r))),
        _ld(a, r + 3 * stride),
    )


@njit(cache=True, inline="always")
def _bc(s):
    """The scalar ``s`` in every lane."""
    return (s, s, s, s, s, s, s, s)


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
    them, and the values ``va, vc`` (P * LANES,: flat rows), a padding lane (``n_real`` and
    beyond) with the values of ``lanes``' crossing, the group's last.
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
    va = np.zeros(npat * LANES)
    vc = np.zeros(npat * LANES)
    p = 0
    for o in range(n_o):
        for r in range(n_i):
            if mask[o, r]:
                outer[p] = o
                inner[p] = r
                for ln in range(LANES):  # padding lanes: the last real crossing's values
                    b = lanes[ln]
                    va[p * LANES + ln] = a[b, r, o] if transpose else a[b, o, r]
                    if two:
                        vc[p * LANES + ln] = c[b, r, o] if transpose else c[b, o, r]
                p += 1
    return outer, inner, va, vc


@njit(cache=True)
def _lanes_alike(va):
    """(P * LANES,) flat rows -> their first lanes (P,) and whether every lane holds the same
    bits (-0.0 and +0.0 differ; the same bits broadcast give the same bits, NaNs included)."""
    p = va.size // LANES
    bits = va.view(np.int64)
    first = np.empty(p)
    alike = True
    for q in range(p):
        first[q] = va[q * LANES]
        for ln in range(1, LANES):
            if bits[q * LANES + ln] != bits[q * LANES]:
                alike = False
    return first, alike


@njit(cache=True)
def _lane_rows(a, lanes):
    """(B, K) -> (K * LANES,): the rows of the group's crossings (flat); a padding lane
    repeats its crossing (``lanes``), the group's last."""
    out = np.empty(a.shape[1] * LANES)
    for ln in range(LANES):
        for k in range(a.shape[1]):
            out[k * LANES + ln] = a[lanes[ln], k]
    return out


@njit(cache=True)
def _row_offsets(rows, base):
    """Unsigned flat offsets ``(base + rows) * LANES`` of LANES-wide rows (see :func:`_ldo`)."""
    out = np.empty(rows.size, np.uint64)
    for q in range(rows.size):
        out[q] = _u(base + rows[q]) * _UL
    return out


@njit(cache=True)
def _row_starts(outer, n):
    """Start of each of the ``n`` rows in a pattern sorted by row (``outer``); (n + 1,),
    unsigned (loops over a row's range then index without a wrap)."""
    starts = np.zeros(n + 1, np.uint64)
    for p in range(outer.size):
        starts[outer[p] + 1] = p + 1
    for r in range(n):
        if starts[r + 1] < starts[r]:
            starts[r + 1] = starts[r]
    return starts


def integrate(
    dts, n_steps, record_every, omega, zeta, blocks, line_of, le, span, smodal, minv_k,
    minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0, y0, rg, drg, gx0, gdx,
    out_stress, out_force, out_q, out_min_force, abort,
):  # fmt: skip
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

    A Python function: it checks what the compiled loop no longer bounds-checks (its indices
    are unsigned, without numba's negative-index wrap) and hands the compiled
    :func:`_integrate` the number of threads numba runs now (a global read inside it would
    be frozen into numba's cache by the process that compiled it).
    """
    if rg.ndim != 3 or rg.shape[2] < 2 or drg.shape != rg.shape:
        raise ValueError(f"road grids must be (B, 2, >= 2) arrays, got {rg.shape}, {drg.shape}")
    if track.size and (track.min() < 0 or track.max() > 1):
        raise ValueError("wheel tracks must be 0 (left) or 1 (right)")
    if line_of.size and (line_of.min() < 0 or line_of.max() >= blocks.shape[0]):
        raise ValueError("a wheel's line index is outside the line blocks")
    _integrate(
        dts, n_steps, record_every, omega, zeta, blocks, line_of, le, span, smodal, minv_k,
        minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0, y0, rg, drg, gx0, gdx,
        out_stress, out_force, out_q, out_min_force, abort, get_num_threads(),
    )  # fmt: skip


@njit(parallel=True, cache=True, nogil=True)
def _integrate(
    dts, n_steps, record_every, omega, zeta, blocks, line_of, le, span, smodal, minv_k,
    minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed, x0, y0, rg, drg, gx0, gdx,
    out_stress, out_force, out_q, out_min_force, abort,
    n_threads,
):  # fmt: skip
    """:func:`integrate`, compiled; ``n_threads`` the lists the lane groups are dealt to."""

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
    # prange hands each thread an equal run of consecutive iterations: the groups are dealt
    # to the n_threads threads beforehand, longest first, each to the thread with the least
    # work so far (a group's work: its longest crossing's steps), one prange iteration per
    # thread (n_threads is numba's thread count at the call).
    sched, n_of = _schedule(n_steps, order, nb, n_groups, n_threads)
    for t in prange(sched.shape[0]):
        for c in range(n_of[t]):
            g = sched[t, c]
            lanes = np.empty(LANES, np.int64)
            n_real = min(LANES, nb - g * LANES)
            for ln in range(LANES):
                lanes[ln] = order[g * LANES + min(ln, n_real - 1)]
            _integrate_group(
                lanes, n_real, dts, n_steps, record_every, omega, zeta, blocks, line_of, le,
                span, smodal, minv_k, minv_c, minv_tt, tmap, kt, ct, ps, wx, track, speed,
                x0, y0, rg, drg, gx0, gdx, out_stress, out_force, out_q, out_min_force, abort,
            )  # fmt: skip


@njit(cache=True)
def _schedule(n_steps, order, nb, n_groups, n_threads):
    """Groups dealt to ``n_threads`` threads, longest first, each to the least loaded one.

    Returns ``sched`` (T, n_groups) group indices, ``n_of`` (T,) groups per thread, with
    ``T = max(1, min(n_threads, n_groups))``; a group's work is its longest crossing's step
    count.
    """
    nt = max(1, min(n_threads, n_groups))
    sched = np.zeros((nt, n_groups), np.int64)
    n_of = np.zeros(nt, np.int64)
    load = np.zeros(nt)
    for gg in range(n_groups):
        g = n_groups - 1 - gg  # sorted by steps: the last group is the longest
        last = order[min(nb, (g + 1) * LANES) - 1]
        t = np.argmin(load)
        sched[t, n_of[t]] = g
        n_of[t] += 1
        load[t] += n_steps[last] + 1.0
    return sched, n_of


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
    # per-lane constants (padding lanes repeat the last real one; they never record); every
    # LANES-wide array is flat (row r, lane l at r * LANES + l: see _ld)
    lane_c = np.empty(3 * LANES)  # dt, dt / 2, dt / 6
    ns = np.empty(LANES, np.int64)
    # the state (rows 0 .. ny) and the states of stages 2, 3 and 4 (rows st * ny ..): a
    # displacement's derivative is the velocity in its stage's state, read there, not copied
    y = np.zeros(4 * ny * LANES)
    for ln in range(LANES):
        b = lanes[ln]
        lane_c[ln] = dts[b]
        lane_c[LANES + ln] = 0.5 * dts[b]
        lane_c[2 * LANES + ln] = dts[b] / 6.0
        ns[ln] = n_steps[b]
        for j in range(ny):
            y[j * LANES + ln] = y0[b, j]
    dt = _ld(lane_c, 0)
    hdt = _ld(lane_c, 1)
    dt6 = _ld(lane_c, 2)
    nmax = ns.max()
    ktl = _lane_rows(kt, lanes)
    ctl = _lane_rows(ct, lanes)
    psl = _lane_rows(ps, lanes)
    # vehicle matrices through their non-zero patterns, row by row (row j's sum in a register,
    # its terms in the order of the dense sweeps: M^-1 K, M^-1 C by DOF m, then M^-1 T^T by
    # wheel i); T by wheel then DOF. The column indices become unsigned offsets into y
    # (k_y: displacement, k_y + vstep: velocity) and dpw.
    none = np.zeros((0, 0, 0))
    k_r, k_m, kv, cv = _pattern(minv_k, minv_c, lanes, n_real, False)
    t_r, t_i, tt_v, _ = _pattern(minv_tt, none, lanes, n_real, False)
    tm_r, tm_c, tm_v, _ = _pattern(tmap, none, lanes, n_real, False)
    k_0 = _row_starts(k_r, nv)
    t_0 = _row_starts(t_r, nv)
    tm_0 = _row_starts(tm_r, nw)  # wheel i's entries of T
    k_y = _row_offsets(k_m, iv)
    t_w = _row_offsets(t_i, 0)
    tm_y = _row_offsets(tm_c, iv)
    vstep = _u(nv) * _UL
    # Where every lane holds the same vehicle (padding lanes copy the last real one), its
    # coefficients are applied as scalars broadcast to the lanes: fma(-s, x, z) is the
    # lane's own fma(-v, x, z) with v = s, bit for bit, from one load instead of a row.
    kv1, uni_k = _lanes_alike(kv)
    cv1, uni_c = _lanes_alike(cv)
    tt1, uni_t = _lanes_alike(tt_v)
    tm1, uni_m = _lanes_alike(tm_v)
    kt1, uni_kt = _lanes_alike(ktl)
    ct1, uni_ct = _lanes_alike(ctl)
    ps1, uni_ps = _lanes_alike(psl)
    uni = uni_k and uni_c and uni_t and uni_m and uni_kt and uni_ct and uni_ps
    # sampled line functions and road: slots 0/1 the whole-step times (alternating), 2 the half
    psi = np.zeros(3 * nw * ncol * LANES)
    vdpsi = np.zeros(3 * nw * nm * LANES)
    road = np.zeros(3 * nw * LANES)
    vdroad = np.zeros(3 * nw * LANES)
    anyon = np.zeros(3 * nw, np.int8)
    was_on = np.zeros(3 * nw * LANES, np.int8)
    ts = np.empty(LANES)
    kk = np.zeros(4 * ny * LANES)
    pw = np.zeros(nw * LANES)
    sig = np.zeros(nd * LANES)
    dpw = np.zeros(nw * LANES)  # P - P_s
    pmin = np.full(LANES, np.inf)
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # per-lane tables of the sampling, and flat views of the blocks and road grids
    n_el = blocks.shape[1]
    bflat = blocks.reshape(blocks.size)
    n_grid = rg.shape[2]
    rflat = rg.reshape(rg.size)
    dflat = drg.reshape(drg.size)
    lane_f = np.zeros(3 * LANES)
    wxl = np.zeros(nw * LANES)
    trkl = np.zeros(nw * LANES, np.uint64)  # start of the wheel's track in rflat
    blk0 = np.zeros(nw * LANES, np.uint64)  # start of the wheel's line in bflat
    for ln in range(n_real):
        b = lanes[ln]
        lane_f[ln] = x0[b]
        lane_f[LANES + ln] = speed[b]
        lane_f[2 * LANES + ln] = gx0[b]
        for i in range(nw):
            wxl[i * LANES + ln] = wx[b, i]
            trkl[i * LANES + ln] = _u(2 * b + track[b, i]) * _u(n_grid)
            blk0[i * LANES + ln] = _u(line_of[b, i] * n_el * N_ROWS * ncol)
    u_ncol = _u(ncol)
    u_el = _u(N_ROWS * ncol)  # one element's table
    # The bridge at rest with no wheel on the span (the approach) stays exactly at rest: its
    # rows of the stages and the update are skipped until a wheel reaches the span in some
    # lane (``live``); they stay the zeros the skipped arithmetic would give (y and the
    # records bit for bit from the solver's +0.0 start; kk up to the sign of a zero, which no
    # sum can see; a -0.0 start would stay -0.0 where the arithmetic makes it +0.0).
    live = False
    for j in range(2 * nm * LANES):
        if y[j] != 0.0:
            live = True
    fc = 0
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
                        ts[ln] = n * lane_c[ln] + lane_c[LANES + ln]
                else:
                    sl, nc = fn, ncol
                    for ln in range(LANES):
                        ts[ln] = (n + 1) * lane_c[ln]
                u_nc = _u(nc)
                for i in range(nw):
                    anyon[sl * nw + i] = 0
                for ln in range(n_real):
                    v = lane_f[LANES + ln]
                    xf = lane_f[ln] + v * ts[ln]
                    gx0_l = lane_f[2 * LANES + ln]
                    x_prev = np.nan
                    wts = _road_weights(gx0_l, gdx, inv_gdx, n_grid, 0.0)
                    for i in range(nw):
                        w = sl * nw + i
                        wl = _lx(w, ln)
                        il = _lx(i, ln)
                        xw = xf - wxl[il]
                        if xw != x_prev:  # the wheels of an axle share their weights
                            wts = _road_weights(gx0_l, gdx, inv_gdx, n_grid, xw)
                            x_prev = xw
                        r, dr = _road(rflat, dflat, trkl[il], wts)
                        road[wl] = r
                        vdroad[wl] = v * dr
                        # phase: shape
                        # psi[(w * ncol + k) * LANES + ln] from p0 + k * LANES
                        p0 = _u(w * ncol) * _UL + _u(ln)
                        q0 = _u(w * nm) * _UL + _u(ln)
                        if (xw >= 0.0) and (xw <= span):
                            anyon[w] = 1
                            was_on[wl] = 1
                            xl = xw * inv_le
                            e = int(xl)
                            if e > n_el - 1:
                                e = n_el - 1
                            xi = xl - e
                            b0 = blk0[il] + _u(e) * u_el  # rows c0 .. d3 from b0, ncol apart
                            b1 = b0 + u_ncol
                            b2 = b1 + u_ncol
                            b3 = b2 + u_ncol
                            b4 = b3 + u_ncol
                            b5 = b4 + u_ncol
                            b6 = b5 + u_ncol
                            for k in range(u_nc):
                                psi[p0 + k * _UL] = _fma1(
                                    xi,
                                    _fma1(xi, _fma1(xi, bflat[b3 + k], bflat[b2 + k]),
                                          bflat[b1 + k]),
                                    bflat[b0 + k],
                                )  # fmt: skip
                            for k in range(_u(nm)):
                                vdpsi[q0 + k * _UL] = v * _fma1(
                                    xi, _fma1(xi, bflat[b6 + k], bflat[b5 + k]), bflat[b4 + k],
                                )  # fmt: skip
                        elif was_on[wl]:  # off the span: zero, once
                            was_on[wl] = 0
                            for k in range(u_ncol):
                                psi[p0 + k * _UL] = 0.0
                            for k in range(_u(nm)):
                                vdpsi[q0 + k * _UL] = 0.0
                        # phase: road
                if not live:
                    for i in range(nw):
                        if anyon[sl * nw + i] != 0:
                            live = True
            # phase: stage
            j0 = 0 if live else 2 * nm  # the bridge's rows, or only the vehicle's
            sb = st * ny  # this stage's state: rows sb .. sb + ny of y (stage 1: the state)
            sbo = _u(sb) * _UL
            if st == 0:
                slot = fc
            else:
                slot = fn if st == 3 else 2
                h = dt if st == 3 else hdt
                pb = sb - ny  # the previous stage's state, its derivatives at kk row pb
                for j in range(j0, nm):  # displacements: + h (previous stage's velocity)
                    _st(y, sb + j, _fma(h, _ld(y, pb + nm + j), _ld(y, j)))
                for j in range(max(j0, nm), 2 * nm):
                    _st(y, sb + j, _fma(h, _ld(kk, pb + j), _ld(y, j)))
                for j in range(iv, ivd):
                    _st(y, sb + j, _fma(h, _ld(y, pb + nv + j), _ld(y, j)))
                for j in range(ivd, ny):
                    _st(y, sb + j, _fma(h, _ld(kk, pb + j), _ld(y, j)))
            o = st * ny  # this stage's rows of kk (the velocities' derivatives)
            srec = rec and st == 0
            # phase: modal
            # bridge: modal damping and stiffness
            for k in range(nm if live else 0):
                q = _ld(y, sb + k)
                qd = _ld(y, sb + nm + k)
                _st(kk, o + nm + k, _sfma(-om2[k], q, _smul(-c2[k], qd)))
            if srec and live:
                for d in range(nd):
                    s = zero
                    for k in range(nm):
                        s = _sfma(smodal[d, k], _ld(y, sb + k), s)
                    _st(sig, d, s)
            # phase: contact
            # wheels: deck, road, tyre force with lift-off
            for i in range(nw):
                w = slot * nw + i
                u = zero
                ud = zero
                for p in range(tm_0[i], tm_0[i + 1]):
                    tv = _bc(tm1[p]) if uni else _ld(tm_v, p)
                    u = _fma(tv, _ldo(y, sbo + tm_y[p]), u)
                    ud = _fma(tv, _ldo(y, sbo + tm_y[p] + vstep), ud)
                wb = zero
                wbd = zero
                on = anyon[w] != 0
                if on:
                    for k in range(nm):
                        ph = _ld(psi, w * ncol + k)
                        q = _ld(y, sb + k)
                        wb = _fma(ph, q, wb)
                        wbd = _fma(_ld(vdpsi, w * nm + k), q, _fma(ph, _ld(y, sb + nm + k), wbd))
                p_i = _fma(
                    _bc(ct1[i]) if uni else _ld(ctl, i),
                    _sub(_add(wbd, _ld(vdroad, w)), ud),
                    _fma(
                        _bc(kt1[i]) if uni else _ld(ktl, i),
                        _sub(_add(wb, _ld(road, w)), u),
                        _bc(ps1[i]) if uni else _ld(psl, i),
                    ),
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
                a = zero
                if uni:  # one vehicle in every lane: its coefficients as scalars
                    for q in range(k_0[j], k_0[j + 1]):
                        ky = k_y[q]
                        x = _ldo(y, sbo + ky)  # displacement, then velocity
                        xd = _ldo(y, sbo + ky + vstep)
                        a = _sfma(-cv1[q], xd, _sfma(-kv1[q], x, a))
                    for q in range(t_0[j], t_0[j + 1]):
                        a = _sfma(tt1[q], _ldo(dpw, t_w[q]), a)
                else:
                    for q in range(k_0[j], k_0[j + 1]):
                        ky = k_y[q]
                        x = _ldo(y, sbo + ky)
                        xd = _ldo(y, sbo + ky + vstep)
                        a = _fnma(_ld(cv, q), xd, _fnma(_ld(kv, q), x, a))
                    for q in range(t_0[j], t_0[j + 1]):
                        a = _fma(_ld(tt_v, q), _ldo(dpw, t_w[q]), a)
                _st(kk, o + ivd + j, a)
            # phase: record
            if st == 0:
                for ln in range(n_real):
                    if n > ns[ln]:
                        continue
                    b = lanes[ln]
                    for i in range(nw):
                        f = pw[_lx(i, ln)]
                        if f < pmin[ln]:
                            pmin[ln] = f
                    if rec:
                        rr = n // record_every
                        for d in range(nd):
                            out_stress[b, rr, d] = sig[_lx(d, ln)]
                        if keep_f:
                            for i in range(nw):
                                out_force[b, rr, i] = pw[_lx(i, ln)]
                        if keep_q:
                            for k in range(nm):
                                out_q[b, rr, k] = y[_lx(k, ln)]
                if n == nmax:
                    break
        if n == nmax:
            break
        # phase: update
        # k1 + 2 k2 + 2 k3 + k4: a displacement's from the stage states' velocities (rows
        # s * ny + nm + j, s * ny + nv + j), updated before the velocities it reads
        j0 = 0 if live else 2 * nm
        for j in range(j0, nm):
            _st(y, j, _fma(dt6, _k14(y, nm + j, ny), _ld(y, j)))
        for j in range(max(j0, nm), 2 * nm):
            _st(y, j, _fma(dt6, _k14(kk, j, ny), _ld(y, j)))
        for j in range(iv, ivd):
            _st(y, j, _fma(dt6, _k14(y, nv + j, ny), _ld(y, j)))
        for j in range(ivd, ny):
            _st(y, j, _fma(dt6, _k14(kk, j, ny), _ld(y, j)))
        fc = fn
    for ln in range(n_real):
        out_min_force[lanes[ln]] = pmin[ln]
