"""Design-space reduction with confidence (section 3.2.3, eqs 47-49).

The response surface gives a mean J_hat and a predictive variance at every
candidate.  With the perceived optimum p* (the best mean over the current
reduced space P), a candidate i is rejected in a minimisation when

    J_hat(p_i) - k_conf sigma(p_i)  >=  J_hat(p*) + k_conf sigma(p*)     (47-49)

(lower bound at i at or above the upper bound at the optimum); for
maximisation the rule is mirrored.  The reduced space only shrinks: the new
mask is the old one with the rejected candidates removed.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..sense import check_sense

__all__ = ["perceived_optimum", "confidence_mask", "flatness_percent", "tie_tolerance", "check_mask"]

log = logging.getLogger(__name__)


def check_mask(mask, n, label="mask"):
    """mask as an array when it is a bool array of shape (n,), else a ValueError naming label."""
    mask = np.asarray(mask)
    if mask.shape != (n,) or mask.dtype != bool:
        raise ValueError(f"{label}: expected a bool array of shape ({n},), got {mask.dtype} {mask.shape}")
    return mask


def tie_tolerance(mean, mask) -> float:
    """Differences of the mean below this are rounding, not evidence: 1000 machine epsilons
    of the largest |mean| over the mask (a constant J averaged or regressed is constant
    only to rounding)."""
    values = np.abs(np.asarray(mean, dtype=float)[mask])
    return 1e3 * np.finfo(float).eps * float(values.max()) if values.size else 0.0


def perceived_optimum(mean, mask, sense) -> int:
    """Index of the best mean among the candidates in mask (p* of eqs 35 and 49).

    Parameters
    ----------
    mean : array_like, shape (N,)
    mask : ndarray of bool, shape (N,)
    sense : {"min", "max"}

    Returns
    -------
    int
        Ties go to the lowest index.

    Raises
    ------
    ValueError
        When the mask is empty.
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float)
    mask = check_mask(mask, mean.size)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        raise ValueError("mask: the reduced space is empty, there is no perceived optimum")
    values = mean[idx]
    k = np.argmin(values) if sense == "min" else np.argmax(values)  # first extremum: lowest index
    return int(idx[k])


def confidence_mask(mean, var, mask, sense, k_conf=1.96, optimum=None) -> np.ndarray:
    """The reduced space after the confidence-bound test of eqs 47-49.

    Parameters
    ----------
    mean, var : array_like, shape (N,)
        Response-surface mean J_hat and predictive variance sigma_pred^2.
    mask : ndarray of bool, shape (N,)
        The current reduced space P.
    sense : {"min", "max"}
    k_conf : float
        Confidence multiplier (1.96: 95 %).
    optimum : int, optional
        Index of the perceived optimum; default :func:`perceived_optimum`
        over mask.  (The strategies pass the optimum over P minus failed
        designs.)

    Returns
    -------
    ndarray of bool, shape (N,)
        mask with the rejected candidates set False.  The perceived optimum,
        and any candidate whose mean ties with it (to :func:`tie_tolerance`),
        is never rejected.
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    mask = check_mask(mask, mean.size)
    if var.shape != mean.shape:
        raise ValueError(f"var: expected shape {mean.shape}, got {var.shape}")
    if not (math.isfinite(k_conf) and k_conf >= 0):
        raise ValueError(f"k_conf: expected a finite number >= 0, got {k_conf!r}")
    if optimum is None:
        optimum = perceived_optimum(mean, mask, sense)
    sd = np.sqrt(np.maximum(var, 0.0))
    tol = tie_tolerance(mean, mask)
    if sense == "min":
        lower = mean - k_conf * sd  # eq 48
        upper_star = mean[optimum] + k_conf * sd[optimum]  # eq 47 at p*
        reject = (lower >= upper_star) & (mean > mean[optimum] + tol)  # eq 49
    else:
        upper = mean + k_conf * sd
        lower_star = mean[optimum] - k_conf * sd[optimum]
        reject = (upper <= lower_star) & (mean < mean[optimum] - tol)
    new = mask & ~reject
    log.debug("confidence reduction: %d -> %d candidates", int(mask.sum()), int(new.sum()))
    return new


def flatness_percent(mean, mask, sense="min") -> float:
    """Percent spread of the mean over the reduced space, 100 (max - min) / |best|.

    Parameters
    ----------
    mean : array_like, shape (N,)
    mask : ndarray of bool, shape (N,)
    sense : {"min", "max"}
        Which extreme is the best (the denominator).

    Returns
    -------
    float
        0 for a flat mean, inf when the best is 0 and the spread is not, nan
        for an empty mask.
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float)
    mask = check_mask(mask, mean.size)
    values = mean[mask]
    if values.size == 0:
        return math.nan
    hi, lo = float(values.max()), float(values.min())
    best = lo if sense == "min" else hi
    spread = hi - lo
    if spread == 0.0:
        return 0.0
    return 100.0 * spread / abs(best) if best != 0.0 else math.inf
