"""Small validators that raise :class:`~physics.errors.InputError` naming the value."""

from __future__ import annotations

import math

from .errors import InputError

__all__ = ["positive", "non_negative", "finite", "fraction"]


def finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {name}={v!r}")
    return v


def positive(name: str, value: float, unit: str = "") -> float:
    v = finite(name, value)
    if v <= 0.0:
        raise InputError(f"{name} must be > 0{(' ' + unit) if unit else ''}, got {name}={v!r}")
    return v


def non_negative(name: str, value: float, unit: str = "") -> float:
    v = finite(name, value)
    if v < 0.0:
        raise InputError(f"{name} must be >= 0{(' ' + unit) if unit else ''}, got {name}={v!r}")
    return v


def fraction(name: str, value: float) -> float:
    v = finite(name, value)
    if not 0.0 <= v <= 1.0:
        raise InputError(f"{name} must lie in [0, 1], got {name}={v!r}")
    return v
