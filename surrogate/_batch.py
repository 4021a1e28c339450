"""The batch inference path of one Gaussian network: E[D_p] of many rows, no gradients.

:meth:`surrogate._net.MixtureNet.mean_damage` (autograd, one pass) is the reference; this
module computes the same numbers for large batches (``predict`` of a million rows) with
fewer passes over memory and fewer operator calls:

* The first layer's continuous features (the inputs, 1/v, ln t(C), the harmonics of the
  crossing phase) and the row of each input's level combination in the folded first layer's
  table come from one compiled loop over the rows (:func:`_features`), which takes the
  harmonics by the angle-addition recurrence, sin((k+1)a) = sin(ka) cos(a) + cos(ka) sin(a)
  and likewise for cos, from one sine and one cosine per row instead of 2K of them. It
  works in float64 (the recurrence's error grows like k times float64's rounding, 1e-15
  at k = 12) and rounds the features to float32 once: within float32 rounding of their
  float64 values, and within the error of :meth:`MixtureNet._continuous`'s float32
  features, whose angle pi k u is off by float32 rounding of u amplified k times (7e-6
  absolute at K = 12 on the paper preset's model; tests/surrogate/test_batch.py).
* The layers run as ``torch.addmm`` into buffers reused across slices of ``chunk`` rows,
  with in-place SiLU; a slice's activations stay in the CPU caches. Smaller slices fit a
  core's L2 but pay each torch call's fixed cost (about 7 us here) more often: on this
  machine (2-core AMD EPYC), the paper preset's 96 x 96 net ran at 1.28M rows/s on two
  threads with 8,192-row slices against 1.20M with 4,096 and 1.12M with 2,048 (one thread:
  0.68M, 0.66M, 0.65M; medians of 5, alternating).
* The head computes only the two outputs E[D_p] needs (mu and sigma of ln D_p), in a
  compiled loop (:func:`_head`; a GEMM with two output columns is slow), and the output
  transform E[D_p] = exp(mu + sigma^2 / 2) runs once over all rows, vectorised.
* Slices are shared among ``threads`` worker threads, each running its torch operators on
  one thread (torch releases the GIL): a slice is the unit of work, so a worker that the
  operating system parks on a shared machine delays only its own slice, where splitting
  every operator across threads makes each one wait for the slowest thread.
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from numba import njit
from torch import nn

__all__ = ["mean_damage_plain", "features"]


@njit(cache=True, nogil=True, error_model="numpy")  # 1/0 -> inf as in torch, no raise
def _features(
    x, cont, speed_col, pen_col, ratio, thick, phase_lo, phase_hi, n_harm, cat, n_lev, f, ang, codes
):  # pragma: no cover - compiled
    """Fill ``f`` (width, n) float32 with the raw continuous features of ``x`` (n, d) float32
    but the harmonics, ``ang`` (n,) float64 with pi u (u the crossing phase) and ``codes``
    (n,) int64 with the level-combination rows. One simple loop per column, over the rows:
    LLVM vectorises them."""
    n = x.shape[0]
    nc = cont.shape[0]
    for a in range(nc):
        j = cont[a]
        if n_harm > 0 and j == speed_col:
            for i in range(n):
                f[a, i] = np.float32(1.0) / x[i, j]  # as the network has it: float32 1/v
        else:
            for i in range(n):
                f[a, i] = x[i, j]
    if thick.shape[0] == 2:
        t0, faces, ln1e3 = 1e3 * thick[0], thick[1], math.log(1e3)
        for i in range(n):
            f[nc, i] = math.log(t0 - faces * np.float64(x[i, pen_col])) - ln1e3
    if n_harm > 0:
        scale = math.pi / (phase_hi - phase_lo)
        nb = ratio.shape[0]
        for i in range(n):
            theta = 1.0 / np.float64(x[i, speed_col])
            if nb > 0:
                cm = np.float64(x[i, pen_col]) * 1e-3
                r = 0.0
                for b in range(nb - 1, -1, -1):
                    r = (r + ratio[b]) * cm
                theta = theta * (1.0 + r)
            ang[i] = (theta - phase_lo) * scale
    for i in range(n):
        code = 0
        for a in range(cat.shape[0]):
            code = code * n_lev[a] + np.int64(round(x[i, cat[a]]))
        codes[i] = code


@njit(cache=True, nogil=True)
def _harmonics(s1, c1, s, c, f, col):  # pragma: no cover - compiled
    """Rows ``col + k`` and ``col + K + k`` (k = 0..K-1, K = (f.shape[0] - col) / 2) of
    ``f`` (width, n) float32: sin((k+1) a), cos((k+1) a) from s1 = sin a, c1 = cos a
    (n,) float64 by the angle-addition recurrence; ``s``, ``c`` (n,) float64 work space."""
    n = s1.shape[0]
    k_max = (f.shape[0] - col) // 2
    for i in range(n):
        s[i] = s1[i]
        c[i] = c1[i]
    for k in range(k_max):
        for i in range(n):
            f[col + k, i] = s[i]
            f[col + k_max + k, i] = c[i]
        for i in range(n):
            sn = s[i] * c1[i] + c[i] * s1[i]
            c[i] = c[i] * c1[i] - s[i] * s1[i]
            s[i] = sn


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _head(h, w, b, out):  # pragma: no cover - compiled
    """``out[k, i] = h[i] . w[k] + b[k]`` for the head's two rows ``w`` (2, width): a
    product with two output columns is several times slower through a GEMM. The sums are
    reassociated (vectorised), as a GEMM's are."""
    n, m = h.shape
    for i in range(n):
        a0 = np.float32(0.0)
        a1 = np.float32(0.0)
        for j in range(m):
            a0 += h[i, j] * w[0, j]
            a1 += h[i, j] * w[1, j]
        out[0, i] = a0 + b[0]
        out[1, i] = a1 + b[1]


class _Spec:
    """What the compiled loops need to know of a :class:`MixtureNet`, and per-thread work
    space for slices of up to ``rows`` rows."""

    def __init__(self, net, rows: int):
        self.cont = np.asarray(net._cont, np.int64)
        self.cat = np.asarray(net._cat, np.int64)
        self.n_lev = np.asarray([net.n_levels[j] for j in net._cat], np.int64)
        self.n_harm = int(net.harmonics)
        self.speed_col = -1 if net.speed_col is None else int(net.speed_col)
        self.pen_col = -1 if net.pen_col is None else int(net.pen_col)
        self.ratio = np.asarray(net.ratio, np.float64)
        self.thick = np.asarray(net.thickness, np.float64)
        lo, hi = net.phase_range.tolist() if self.n_harm else (0.0, 1.0)
        self.phase = (float(lo), float(hi))
        self.col_h = len(net._cont) + bool(net.thickness)
        self.width = self.col_h + 2 * self.n_harm
        self.f = torch.empty(self.width, rows)  # features, one row per feature
        self.codes = torch.empty(rows, dtype=torch.long)
        self.work = torch.empty(5, rows, dtype=torch.float64)  # angle, sin, cos, recurrence

    def fill(self, x: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """(features (width, r) float32, codes (r,)) of ``x`` (r, d) float32, r <= rows:
        views of this spec's work space."""
        r = x.shape[0]
        f, codes = self.f[:, :r], self.codes[:r]
        ang, s1, c1, s, c = self.work[:, :r]
        _features(
            x, self.cont, self.speed_col, self.pen_col, self.ratio, self.thick,
            self.phase[0], self.phase[1], self.n_harm, self.cat, self.n_lev,
            f.numpy(), ang.numpy(), codes.numpy(),
        )  # fmt: skip
        if self.n_harm:
            torch.sin(ang, out=s1)
            torch.cos(ang, out=c1)
            _harmonics(s1.numpy(), c1.numpy(), s.numpy(), c.numpy(), f.numpy(), self.col_h)
        return f, codes


def features(net, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(raw continuous features (n, width) float32, level-combination rows (n,) int64) of
    inputs ``x`` (n, d): what ``net._continuous(x)[0]`` and ``net._codes(x)`` give."""
    xn = np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)
    f, codes = _Spec(net, xn.shape[0]).fill(xn)
    return f.t().clone(), codes.clone()


def _weights(net):
    """Folded first layer (weights of the raw continuous features, level table), the other
    hidden layers as (weight, bias), and the head's two rows E[D_p] needs."""
    _, off, sc = net._continuous(net.x_offset.new_ones(1, len(net.n_levels)))
    wc, table = (t[0].contiguous() for t in net._folded(off, sc))
    layers = [(lay.weight[0].contiguous(), lay.bias[0, 0].contiguous()) for lay in net.hidden[1:]]
    wh = net.head.weight[0][:, [1, 3]].t().contiguous().numpy()  # mu, raw sigma of ln D_p
    bh = net.head.bias[0, 0][[1, 3]].contiguous().numpy()
    return wc, table, layers, wh, bh


_POOL: ThreadPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_LOCK = threading.Lock()


def _forget_pool() -> None:  # in a forked child: the parent's worker threads do not exist there
    global _POOL, _POOL_SIZE, _POOL_LOCK
    _POOL, _POOL_SIZE, _POOL_LOCK = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def _one_thread_pool(n: int) -> ThreadPoolExecutor:
    """A persistent pool of at least ``n`` worker threads whose torch operators run on one
    thread each.

    ``torch.set_num_threads`` writes a process-wide default that any thread starting torch
    meanwhile inherits for good, so it is called once per worker, when the pool is made (all
    workers held at a barrier), and the caller's count is restored right after; calls from
    several Python threads at once share the pool and never touch the setting again.
    (After ``fork`` the child makes its own pool; torch itself is not fork-safe once it has
    run on several threads: use the ``spawn`` or ``forkserver`` start methods.)
    """
    global _POOL, _POOL_SIZE
    with _POOL_LOCK:
        if _POOL is None or _POOL_SIZE < n:  # a larger pool replaces it; the old one is not
            # shut down (a caller may still be submitting to it): its idle workers exit when
            # the last caller lets go of it
            own = torch.get_num_threads()
            ready = threading.Barrier(n + 1)

            def one_thread() -> None:
                torch.get_num_threads()  # torch's per-thread set-up first
                torch.set_num_threads(1)
                ready.wait()

            pool = ThreadPoolExecutor(n, thread_name_prefix="bridgelife-predict")
            futures = [pool.submit(one_thread) for _ in range(n)]  # n distinct threads
            ready.wait()
            torch.set_num_threads(own)
            for f in futures:
                f.result()
            _POOL, _POOL_SIZE = pool, n
        return _POOL


def mean_damage_plain(net, x: torch.Tensor, chunk: int, threads: int | None = None):
    """E[D_p] (MPa^m) of one Gaussian network at inputs ``x`` (n, d), shape (n,) float32,
    without gradients; ``threads``: worker threads (default ``torch.get_num_threads()``)."""
    from ._net import SIGMA_FLOOR

    chunk = max(1, int(chunk))
    own = torch.get_num_threads()
    nt = own if threads is None else max(1, int(threads))
    with torch.inference_mode():
        wc, table, layers, wh, bh = _weights(net)
        ys, yo = float(net.y_scale[0]), float(net.y_offset[0])
    xn = np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)
    n = xn.shape[0]
    head = torch.empty(2, n)  # mu and raw sigma of ln D_p (standardised) of every row
    hn = head.numpy()
    starts = iter(range(0, n, chunk))
    lock = threading.Lock()

    def work() -> None:
        rows = min(chunk, n)
        spec = _Spec(net, rows)
        h0 = torch.empty(rows, table.shape[1])
        hs = [torch.empty(rows, w.shape[1]) for w, _ in layers]
        with torch.inference_mode():
            while True:
                with lock:
                    i = next(starts, None)
                if i is None:
                    return
                r = min(chunk, n - i)
                f, codes = spec.fill(xn[i : i + r])
                h = h0[:r]
                torch.index_select(table, 0, codes, out=h)
                h.addmm_(f.t(), wc)
                nn.functional.silu(h, inplace=True)
                for (w, b), buf in zip(layers, hs, strict=True):
                    h = torch.addmm(b, h, w, out=buf[:r])
                    nn.functional.silu(h, inplace=True)
                _head(h.numpy(), wh, bh, hn[:, i : i + r])

    n_workers = min(nt, -(-n // chunk))
    if n_workers <= 1:
        work()
    else:
        pool = _one_thread_pool(n_workers)
        for fut in [pool.submit(work) for _ in range(n_workers)]:
            fut.result()
    with torch.inference_mode():  # once over all rows: vectorised, on the caller's threads
        sd = nn.functional.softplus(head[1].sub_(1.0)).mul_(ys).add_(SIGMA_FLOOR[0])
        e = head[0].mul_(ys).add_(yo).add_(sd.mul_(sd), alpha=0.5)
        return torch.exp(e, out=head[1])
