"""A memo of hyperparameter fits.

A study is rebuilt from its store by replaying it (every ``ask``, ``tell``
and ``resume``, and each step of an ask/tell study in one process), and the
replay reaches the same fits with the same data and random streams again.
The optimiser's result is kept under a digest of everything the optimiser
sees, so a replay takes it instead of fitting again, and gets the same
floats a fit would (the model is then conditioned on them as after a fit).
"""
from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["fit_key", "recall_or_fit"]


def fit_key(kind, *arrays) -> str:
    """Digest of a fit's inputs: its kind and the exact floats (and shapes) of each array."""
    digest = hashlib.sha256(kind.encode())
    for array in arrays:
        array = np.ascontiguousarray(array, dtype=float)
        digest.update(repr(array.shape).encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def recall_or_fit(memo, key, fit) -> list:
    """``memo[key]`` when it holds one, else ``fit()`` (a sequence of floats), kept there.

    ``memo`` is any mapping of str to lists of floats (the study's store
    keeps one), or None to fit every time."""
    if memo is not None:
        known = memo.get(key)
        if known is not None:
            return [float(v) for v in known]
    value = [float(v) for v in fit()]
    if memo is not None:
        memo[key] = value
    return value
