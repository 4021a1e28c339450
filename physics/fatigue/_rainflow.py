"""Compiled rainflow counting and S_re for a batch of stress histories.

The same three-point stack algorithm as ASTM E1049-85 section 5.4.4 (and the
``rainflow`` package that :mod:`physics.fatigue.cycles` wraps), run over all histories
of a batch in parallel without a Python loop over cycles. Tested equal to the
library on random histories.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["batch_sre"]


@njit(cache=True)
def _one(x, n, m, cut, half_w):
    # reversals (plateaus collapsed) into a stack, cycles counted as they close
    stack = np.empty(n + 1)
    s_num = 0.0
    s_cnt = 0.0
    last = x[0]
    direction = 0.0
    stack[0] = x[0]
    top = 1
    for j in range(1, n + 1):
        if j < n:
            d = x[j] - last
            if d == 0.0:
                continue  # plateau
            if direction == 0.0 or d * direction > 0.0:
                direction = d  # still rising (or falling): no reversal yet
                last = x[j]
                continue
            point = last  # the direction changed at 'last'
            direction = d
            last = x[j]
        elif direction == 0.0:
            break  # a constant history has no cycles
        else:
            point = last  # the end of the history closes the last excursion
        stack[top] = point
        top += 1
        while top >= 3:
            xr = abs(stack[top - 1] - stack[top - 2])
            yr = abs(stack[top - 2] - stack[top - 3])
            if xr < yr:
                break
            if top == 3:
                if yr >= cut:
                    s_num += half_w * yr**m
                    s_cnt += half_w
                stack[0] = stack[1]
                stack[1] = stack[2]
                top = 2
            else:
                if yr >= cut:
                    s_num += yr**m
                    s_cnt += 1.0
                stack[top - 3] = stack[top - 1]
                top -= 2
    for j in range(top - 1):
        yr = abs(stack[j + 1] - stack[j])
        if yr >= cut:
            s_num += half_w * yr**m
            s_cnt += half_w
    return s_num, s_cnt


@njit(cache=True, nogil=True)
def _row(stress, lengths, b, m, cutoff_mpa, cutoff_fraction, half_weight):
    """(S_re, N_c) of the history ``stress[b, :lengths[b]]``; (0, 0) without cycles."""
    n = lengths[b]
    if n < 2:
        return 0.0, 0.0
    x = stress[b, :n]
    cut = max(cutoff_mpa, cutoff_fraction * (x.max() - x.min()))
    num, cnt = _one(x, n, m, cut, half_weight)
    if cnt > 0.0:
        return (num / cnt) ** (1.0 / m), cnt
    return 0.0, 0.0


@njit(parallel=True, cache=True, nogil=True)
def _rows_parallel(stress, lengths, m, cutoff_mpa, cutoff_fraction, half_weight, s_re, n_c):
    for b in prange(stress.shape[0]):
        s_re[b], n_c[b] = _row(stress, lengths, b, m, cutoff_mpa, cutoff_fraction, half_weight)


@njit(cache=True, nogil=True)
def _rows_serial(stress, lengths, m, cutoff_mpa, cutoff_fraction, half_weight, s_re, n_c):
    for b in range(stress.shape[0]):
        s_re[b], n_c[b] = _row(stress, lengths, b, m, cutoff_mpa, cutoff_fraction, half_weight)


#: Samples (sum of the lengths) from which the histories are counted on numba's threads.
#: Counting runs at ~1.5 ns a sample here (256 default crossings, 1.2e6 samples: 1.8 ms on
#: one thread), while starting a parallel region measured 8–16 ms on this shared 2-core
#: machine (omp layer, other processes running): below ~2e7 samples one thread is faster.
PARALLEL_MIN_SAMPLES = 20_000_000


def batch_sre(stress, lengths, m, cutoff_mpa, cutoff_fraction, half_weight):
    """(S_re, N_c) of each history ``stress[b, :lengths[b]]`` (B, T) -> two arrays (B,).

    ``half_weight`` is the count of a residual half cycle (0.5 ASTM, 1.0, or 0.0). Each
    history is counted alone, so one thread or several give the same numbers.
    """
    nb = stress.shape[0]
    s_re = np.zeros(nb)
    n_c = np.zeros(nb)
    rows = _rows_parallel if int(np.sum(lengths)) >= PARALLEL_MIN_SAMPLES else _rows_serial
    rows(stress, lengths, m, cutoff_mpa, cutoff_fraction, half_weight, s_re, n_c)
    return s_re, n_c
