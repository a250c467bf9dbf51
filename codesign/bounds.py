"""The one check of a box of named parameters (inner-loop controller space,
outer-loop plant design space), and of a positive (low, high) interval
(hyperparameter bounds)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["checked_box", "positive_interval"]


def positive_interval(name, value, upper_limit: float = math.inf):
    """(low, high) as floats with 0 < low < high < upper_limit, both finite; else a ValueError naming it."""
    try:
        lo, hi = (float(b) for b in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected (low, high), got {value!r}") from None
    if not (0.0 < lo < hi < upper_limit) or not math.isfinite(hi):
        raise ValueError(f"{name}: expected 0 < low < high (finite), got {value!r}")
    return lo, hi


def checked_box(names, lower, upper, what="parameter"):
    """(names tuple, lower array, upper array) after checking them.

    Raises
    ------
    ValueError
        No names, empty or duplicated names, a bound of the wrong length or
        not finite, or an empty or inverted interval (the message names it).
    """
    if isinstance(names, str):
        names = (names,)
    names = tuple(names)
    if not names:
        raise ValueError(f"names: at least one {what} is needed")
    if not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"names: expected non-empty strings, got {names!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"names: duplicated names in {names!r}")
    d = len(names)
    lo = np.atleast_1d(np.asarray(lower, dtype=float))
    hi = np.atleast_1d(np.asarray(upper, dtype=float))
    for label, arr in (("lower", lo), ("upper", hi)):
        if arr.shape != (d,):
            raise ValueError(f"{label}: expected {d} values (one per name), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{label}: bounds must be finite, got {arr.tolist()}")
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        i = int(bad[0])
        what = "empty" if lo[i] == hi[i] else "inverted"
        raise ValueError(f"lower/upper: {what} bounds for {names[i]!r}: lower = {lo[i]:g}, upper = {hi[i]:g}")
    return names, lo, hi
