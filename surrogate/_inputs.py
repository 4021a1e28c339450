"""Checking and encoding the surrogate's inputs: DataFrame, dict of arrays or tensor.

Categorical inputs (vehicle, lane) become level indices; continuous inputs stay in
physical units (the network scales them itself). Bad input is refused with one line
naming the problem; inputs outside the training box raise an ``ExtrapolationWarning``
with the count of rows outside it.
"""

from __future__ import annotations

import warnings

import numpy as np

from physics.errors import ExtrapolationWarning, InputError

__all__ = ["encode_inputs", "check_tensor", "check_box"]


#: Up to this many levels, a categorical column is indexed by one comparison per level;
#: beyond, by hashing (pandas.factorize).
_COMPARE_LEVELS = 8


def _has_bools(values, dtype) -> bool:
    """Booleans in a column: a NumPy or pandas (nullable) bool dtype, or bool objects."""
    import pandas as pd

    if dtype is not None and pd.api.types.is_bool_dtype(dtype):
        return True
    if dtype is None or (isinstance(dtype, np.dtype) and dtype.kind == "O"):
        return any(isinstance(v, (bool, np.bool_)) for v in np.asarray(values, dtype=object).ravel())
    return False


def _level_index(name: str, values, levels: tuple, out: np.ndarray) -> None:
    """Write the level index of each value into ``out`` (float32); numbers compare by
    value (lane 1 == 1.0), strings as strings. ``values``: a pandas Series or an array."""
    import pandas as pd

    numeric_levels = not all(isinstance(v, str) for v in levels)
    dtype = getattr(values, "dtype", None)
    if isinstance(dtype, pd.CategoricalDtype):  # the categories in use, then the codes
        codes = values.cat.codes.to_numpy()
        if (codes < 0).any():
            raise InputError(f"input {name!r} has {int((codes < 0).sum())} NaN value(s)")
        cats = values.cat.categories.to_numpy()
        used = np.flatnonzero(np.bincount(codes, minlength=len(cats)))
        idx = np.full(len(cats), -1.0, np.float32)
        sub = np.empty(len(used), np.float32)
        _level_index(name, cats[used], levels, sub)
        idx[used] = sub
        np.take(idx, codes, out=out)
        return
    if numeric_levels:
        if _has_bools(values, dtype):  # True is not lane 1
            raise InputError(f"input {name!r} must hold levels {list(levels)}, got booleans")
        try:
            keys = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"input {name!r} must hold levels {list(levels)}, "
                f"got {np.asarray(values[:3]).tolist()}"
            ) from None
        if np.isnan(keys).any():
            raise InputError(f"input {name!r} has {int(np.isnan(keys).sum())} NaN value(s)")
        table = [float(v) for v in levels]
    else:
        keys, table = values, list(levels)
    object_array = isinstance(dtype, np.dtype) and dtype.kind == "O"  # compares are slow
    if len(table) <= _COMPARE_LEVELS and (numeric_levels or not object_array):
        matched = np.zeros(len(out), bool)
        code = np.zeros(len(out), np.float32)  # contiguous: one strided copy into out
        for i, lv in enumerate(table):
            hit = keys == lv  # a pandas string column's BooleanArray: NA is no match
            hit = (
                hit.to_numpy(bool, na_value=False)
                if hasattr(hit, "to_numpy")
                else np.asarray(hit, bool)
            )
            if i:
                np.add(code, np.float32(i), out=code, where=hit)
            matched |= hit
        if not matched.all():
            _refuse(name, np.asarray(keys)[~matched], levels)
        out[:] = code
        return
    inv, uniq = pd.factorize(keys, use_na_sentinel=False)
    pos = {v: i for i, v in enumerate(table)}
    codes = np.array([pos.get(u, -1) for u in uniq.tolist()], dtype=np.float32)
    if (codes < 0).any():
        _refuse(name, np.asarray(keys, dtype=object)[codes[inv] < 0], levels)
    np.take(codes, inv, out=out)


def _refuse(name: str, bad: np.ndarray, levels: tuple) -> None:
    """Raise InputError for the values ``bad`` (not levels): NaN/None or unknown levels."""
    import pandas as pd

    na = pd.isna(bad)
    if na.any():
        raise InputError(f"input {name!r} has {int(na.sum())} NaN/missing value(s)")
    raise InputError(
        f"unknown {name} level(s) {pd.unique(bad).tolist()[:5]}; "
        f"the model was trained on {list(levels)}"
    )


def encode_inputs(X, names: list[str], levels: dict[str, tuple], *, strict: bool = True):
    """Inputs -> (float32 ndarray (n, d) of values / level indices, n).

    Parameters
    ----------
    X : DataFrame or mapping of 1-D arrays, one entry per input name.
    names : the model's input names, in order.
    levels : categorical input name -> its levels.
    strict : refuse columns that are not inputs (predict); False ignores them (score, fit
        on a run-store export).
    """
    cols, get = _columns(X)
    missing = [k for k in names if k not in cols]
    if missing:
        raise InputError(
            f"inputs lack column(s) {missing}; expected {names}, got {[str(c) for c in cols]}"
        )
    extra = [k for k in cols if k not in names]
    if strict and extra:
        raise InputError(f"unexpected input column(s) {extra}; expected exactly {names}")
    values = {}
    n = None
    for k in names:
        v = get(k)
        if np.ndim(v) != 1:
            raise InputError(f"input {k!r} must be 1-D, got shape {np.shape(v)}")
        if n is not None and len(v) != n:
            raise InputError(f"input {k!r} has {len(v)} values, others have {n}")
        n = len(v)
        values[k] = v
    if not n:
        raise InputError("no input rows")
    out = np.empty((n, len(names)), np.float32)
    for j, k in enumerate(names):
        _encode_column(k, values[k], levels.get(k), out[:, j])
    return out, n


def _columns(X):
    """(column names, getter of a column as a Series or an array) of a DataFrame or dict."""
    if hasattr(X, "columns"):
        return list(X.columns), lambda k: X[k]
    if isinstance(X, dict):
        return list(X), lambda k: np.asarray(X[k])
    raise InputError(
        f"X must be a DataFrame, a dict of arrays or a torch tensor, got {type(X).__name__}"
    )


def _encode_column(k: str, v, levels: tuple | None, out: np.ndarray) -> None:
    """One input column -> float32 values (continuous) or level indices (categorical),
    written into ``out`` (n,)."""
    if levels is not None:
        _level_index(k, v, levels, out)
        return
    try:
        f = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"input {k!r} must be numeric, got {np.asarray(v[:3]).tolist()}") from None
    bad = ~np.isfinite(f)
    if bad.any():
        raise InputError(f"input {k!r} has {int(bad.sum())} NaN/infinite value(s)")
    with np.errstate(over="ignore"):  # checked next
        out[:] = f
    if not np.isfinite(out).all():  # finite in float64, beyond float32 (the network's)
        big = f[~np.isfinite(out)]
        raise InputError(
            f"input {k!r} has {big.size} value(s) beyond float32's range (e.g. {big[0]:g})"
        )


def check_tensor(x, names: list[str], levels: dict[str, tuple]) -> None:
    """Shape, finiteness and level-index checks of a tensor input (n, d), on a NumPy view
    of it (no copy for a float CPU tensor)."""
    import torch

    if x.ndim != 2 or x.shape[1] != len(names):
        raise InputError(
            f"tensor X must have shape (n, {len(names)}) with columns {names}, got {tuple(x.shape)}"
        )
    xd = x.detach()
    if xd.dtype == torch.bool or xd.dtype.is_complex:
        raise InputError(
            f"tensor X must hold real numbers (a float or integer dtype), got {xd.dtype}"
        )
    if xd.dtype not in (torch.float32, torch.float64):
        xd = xd.to(torch.float64)
    xn = xd.cpu().numpy()
    if not np.isfinite(xn).all():
        raise InputError(f"tensor X has {int((~np.isfinite(xn)).sum())} NaN/infinite value(s)")
    big = np.abs(xn) > np.finfo(np.float32).max  # finite, but infinite in the network's float32
    if big.any():
        raise InputError(
            f"tensor X has {int(big.sum())} value(s) beyond float32's range "
            f"(e.g. {float(xn[big][0]):g})"
        )
    if xn.shape[0] == 0:
        return
    for j, k in enumerate(names):
        if k in levels:
            c = xn[:, j]
            top = len(levels[k]) - 1
            if c.min() < 0 or c.max() > top or (np.rint(c) != c).any():
                raise InputError(f"tensor column {j} ({k}) must hold level indices 0..{top}")


def check_box(
    x: np.ndarray, names: list[str], bounds: dict, levels: dict, *, stacklevel: int = 3
) -> int:
    """Warn (ExtrapolationWarning) about rows outside the training box; return their count.

    A row counts once however many of its inputs lie outside. The box edges (float64)
    are widened by a relative 1e-6 (of max(1, |edge|)): float32 inputs at the edge are
    off by up to 6e-8 relative and are not outside. The warning instance carries the
    count as ``n_outside`` (and the row count as ``n_rows``).
    """
    outside = np.zeros(x.shape[0], bool)
    which = []
    for j, k in enumerate(names):
        if k not in levels:
            lo, hi = bounds[k]
            tol = 1e-6 * max(1.0, abs(lo), abs(hi))
            v = x[:, j]
            if v.shape[0] == 0 or (float(v.min()) >= lo - tol and float(v.max()) <= hi + tol):
                continue  # (compared as float64) no row outside: no mask to build
            v = v.astype(np.float64)
            o = (v < lo - tol) | (v > hi + tol)
            if o.any():
                which.append(k)
            outside |= o
    n = int(outside.sum())
    if n:
        w = ExtrapolationWarning(
            f"{n} of {x.shape[0]} input row(s) lie outside the training box (in {which}); "
            f"the surrogate extrapolates there"
        )
        w.n_outside, w.n_rows = n, int(x.shape[0])
        warnings.warn(w, stacklevel=stacklevel)
    return n
