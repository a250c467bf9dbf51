"""The squared-exponential covariance shared by the inner loop's recursive
GP (section 4.4) and the outer loop's response surface (eq 40).

One function for both: the hyperparameters are keyword-only, so that a
length scale and a signal variance cannot trade places unnoticed.
"""
from __future__ import annotations

import numpy as np

__all__ = ["se_kernel"]


def se_kernel(A, B, *, length_scale, signal_var) -> np.ndarray:
    """ARD squared-exponential covariance of eq 40,
    k(a, b) = signal_var exp(-1/2 sum_i ((a_i - b_i) / l_i)^2).

    Parameters
    ----------
    A : ndarray, shape (n, d)
    B : ndarray, shape (m, d)
    length_scale : float or ndarray, shape (d,)
        Length scales l_i in the units of A and B (scaled or unit-cube units).
    signal_var : float
        Signal variance alpha^2, units of J squared.

    Returns
    -------
    ndarray, shape (n, m)
    """
    A = np.atleast_2d(A) / length_scale
    B = np.atleast_2d(B) / length_scale
    d2 = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
    np.maximum(d2, 0.0, out=d2)  # rounding can take a squared distance below zero
    return signal_var * np.exp(-0.5 * d2)
