"""Batch Bayesian optimisation by local penalisation (section 3.2.2, eqs 44-46).

Gonzalez et al. (2016) build a batch greedily: each next point maximises the
acquisition times one local penaliser per point already in the batch,

    p_j = argmax_p [ g(alpha(p)) prod_a phi(p; p_a) ]                      (44)
    phi(p; p_a) = 0.5 erfc(-z)                                            (45)
    z = (L ||p_a - p|| - M + mu(p_a)) / sqrt(2 sigma^2(p_a))              (46)

for maximisation, with M the best value observed and L a Lipschitz constant
of the objective.  For minimisation the objective is mirrored (f -> -f), which
gives z = (L ||p_a - p|| + M - mu(p_a)) / sqrt(2 sigma^2(p_a)) with M the
lowest value observed.  The product is taken in log space (a sum of
log_ndtr terms), over a finite candidate set, and a candidate is never
chosen twice nor closer than ``min_distance`` to a batch point -- the
duplicate-near-the-boundary failure of peer implementations.
"""
from __future__ import annotations

import logging
import math

import numpy as np
from scipy.optimize import minimize
from scipy.special import log_ndtr, ndtr

from ..sense import check_sense

__all__ = ["ACQUISITIONS", "lipschitz_constant", "penaliser", "log_penaliser", "acquisition_log_values",
           "local_penalisation_batch", "maximin_batch", "maximin_latin_hypercube", "smallest_distance"]

log = logging.getLogger(__name__)

#: Acquisition functions accepted by local_penalisation_batch.
ACQUISITIONS = ("variance", "ei", "ucb")

# Lipschitz estimate below this (in standardised output units) means a flat mean: use the fallback
_FLAT_GRADIENT = 1e-7
_FALLBACK_LIPSCHITZ = 10.0  # GPyOpt / Emukit rule, standardised output units
_LIPSCHITZ_RANDOM_POINTS = 500


def lipschitz_constant(gp, X_unit_candidates, rng, n_random: int = _LIPSCHITZ_RANDOM_POINTS) -> float:
    """Lipschitz constant L of eq 46: the largest norm of the posterior-mean gradient.

    The gradient norm (analytic, :meth:`GaussianProcess.mean_gradient`) is
    evaluated at the candidates, at ``n_random`` uniform points of their
    bounding box and at the training inputs inside it; the best of these is
    polished by L-BFGS-B within the box (the GPyOpt / Emukit rule).  An
    estimate below 1e-7 (standardised output units) means a flat mean and is
    replaced by 10, in the same units.

    Parameters
    ----------
    gp : GaussianProcess
        A fitted GP.
    X_unit_candidates : array_like, shape (N, d)
        The domain: candidate designs in unit-cube coordinates.
    rng : numpy.random.Generator
    n_random : int

    Returns
    -------
    float
        L in y units per unit-cube length.
    """
    C = np.atleast_2d(np.asarray(X_unit_candidates, dtype=float))
    if C.shape[0] == 0:
        raise ValueError("X_unit_candidates: no candidates")
    lo, hi = C.min(axis=0), C.max(axis=0)
    data = gp.X_train_[np.all((gp.X_train_ >= lo) & (gp.X_train_ <= hi), axis=1)]
    samples = np.vstack([C, rng.uniform(lo, hi, size=(int(n_random), C.shape[1])), data])
    norms = np.linalg.norm(gp.mean_gradient(samples), axis=1)
    k = int(np.argmax(norms))
    best = float(norms[k])

    def negative_norm(x):
        return -float(np.linalg.norm(gp.mean_gradient(x[None, :])[0]))

    if np.any(hi > lo):
        res = minimize(negative_norm, samples[k], method="L-BFGS-B", bounds=list(zip(lo, hi)))
        if np.isfinite(res.fun):
            best = max(best, -float(res.fun))
    scale = gp.output_scale
    if best < _FLAT_GRADIENT * scale:
        return _FALLBACK_LIPSCHITZ * scale
    return best


def log_penaliser(x_unit, centre_unit, L, M, mean_c, var_c, sense):
    """log phi of eqs 45-46 (see :func:`penaliser`), computed as log_ndtr(sqrt(2) z)."""
    check_sense(sense)
    x = np.atleast_2d(np.asarray(x_unit, dtype=float))
    r = np.linalg.norm(x - np.asarray(centre_unit, dtype=float), axis=1)
    # eq 46 for maximisation; minimisation mirrors f -> -f (M -> -M, mu -> -mu)
    num = L * r - M + mean_c if sense == "max" else L * r + M - mean_c
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(num == 0.0, 0.0, num / math.sqrt(2.0 * max(float(var_c), 0.0)))
    # 0.5 erfc(-z) = Phi(sqrt(2) z), eq 45
    return log_ndtr(math.sqrt(2.0) * z)


def penaliser(x_unit, centre_unit, L, M, mean_c, var_c, sense):
    """Local penaliser phi(x; x_c) of eqs 45-46.

    Parameters
    ----------
    x_unit : array_like, shape (m, d) or (d,)
        Points where the penaliser is evaluated (unit cube).
    centre_unit : array_like, shape (d,)
        The batch point x_c it is centred on.
    L : float
        Lipschitz constant (y units per unit-cube length).
    M : float
        Best value observed: the maximum for sense "max", the minimum for "min".
    mean_c, var_c : float
        Posterior mean mu(x_c) and variance sigma^2(x_c) at the centre.
    sense : {"min", "max"}

    Returns
    -------
    ndarray, shape (m,)
        phi = 0.5 erfc(-z), z = (L ||x_c - x|| - M + mu(x_c)) / sqrt(2 sigma^2(x_c))
        for "max"; z = (L ||x_c - x|| + M - mu(x_c)) / sqrt(2 sigma^2(x_c)) for "min".
    """
    return np.exp(log_penaliser(x_unit, centre_unit, L, M, mean_c, var_c, sense))


def _log_softplus(a):
    # log(log(1 + e^a)); for a << 0 softplus(a) ~ e^a, so the log is a itself
    a = np.asarray(a, dtype=float)
    out = np.empty_like(a)
    small = a < -30.0
    out[small] = a[small]
    out[~small] = np.log(np.logaddexp(0.0, a[~small]))
    return out


def acquisition_log_values(mean, var, sense, best_observed, acquisition="variance", beta=2.0, scale=1.0):
    """log g(alpha(p)) of eq 44 at each candidate.

    Parameters
    ----------
    mean, var : ndarray, shape (N,)
        Posterior mean and variance (y units).
    sense : {"min", "max"}
    best_observed : float
        M, the best value observed.
    acquisition : {"variance", "ei", "ucb"}
        "variance": alpha = sigma^2, g = identity (the dissertation).
        "ei": expected improvement over M; "ucb": mu + beta sigma (max) or
        -mu + beta sigma (min); both in standardised units and passed through
        g = softplus.
    beta : float
        Standard-deviation multiplier of "ucb".
    scale : float
        Output scale (std of y) that standardises "ei" and "ucb".
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    if acquisition == "variance":
        return np.log(np.maximum(var, np.finfo(float).tiny))
    sd = np.sqrt(np.maximum(var, 0.0)) / scale
    sign = 1.0 if sense == "max" else -1.0
    if acquisition == "ei":
        improvement = sign * (mean - best_observed) / scale
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(sd > 0, improvement / sd, 0.0)
        pdf = np.exp(-0.5 * u ** 2) / math.sqrt(2 * math.pi)
        ei = np.where(sd > 0, improvement * ndtr(u) + sd * pdf, np.maximum(improvement, 0.0))
        return _log_softplus(ei)
    if acquisition == "ucb":
        return _log_softplus(sign * (mean - best_observed) / scale + beta * sd)
    raise ValueError(f"acquisition: expected one of {', '.join(ACQUISITIONS)}, got {acquisition!r}")


def local_penalisation_batch(gp, candidates_unit, n, sense, best_observed, acquisition="variance", beta=2.0,
                             rng=None, min_distance=1e-9, log_weight=None) -> np.ndarray:
    """A batch of n candidates by local penalisation (eqs 44-46), in log space.

    Parameters
    ----------
    gp : GaussianProcess
        Fitted on the successful episodes.
    candidates_unit : array_like, shape (N, d)
        The candidates allowed (reduced space minus failed points), unit cube.
    n : int
        Batch size.
    sense : {"min", "max"}
    best_observed : float
        M of eq 46: the best J observed (lowest for "min", highest for "max").
    acquisition : {"variance", "ei", "ucb"}
        See :func:`acquisition_log_values`.
    beta : float
        UCB multiplier.
    rng : numpy.random.Generator, optional
        For the Lipschitz estimate; default np.random.default_rng(0).
    min_distance : float
        No two batch points closer than this (unit-cube Euclidean distance).
    log_weight : array_like, shape (N,), optional
        Added to log g(alpha) at every candidate: the log probability that a
        design succeeds (constrained BO, acquisition x P(feasible)); None
        weights nothing.

    Returns
    -------
    ndarray of int, shape (k,)
        Indices into candidates_unit, in the order chosen; k = n unless
        fewer candidates are far enough apart.  Ties go to the lowest index.
    """
    check_sense(sense)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    if acquisition not in ACQUISITIONS:
        raise ValueError(f"acquisition: expected one of {', '.join(ACQUISITIONS)}, got {acquisition!r}")
    if not (math.isfinite(beta) and beta >= 0):
        raise ValueError(f"beta: expected a finite number >= 0, got {beta!r}")
    if not (math.isfinite(min_distance) and min_distance >= 0):
        raise ValueError(f"min_distance: expected a finite number >= 0, got {min_distance!r}")
    C = np.atleast_2d(np.asarray(candidates_unit, dtype=float))
    if C.shape[0] == 0:
        return np.zeros(0, dtype=int)
    if rng is None:
        rng = np.random.default_rng(0)
    mean, var = gp.predict(C)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))):
        raise FloatingPointError("local_penalisation_batch: the GP posterior is not finite at the candidates")
    scale = gp.output_scale
    score = acquisition_log_values(mean, var, sense, best_observed, acquisition, beta, scale)
    if log_weight is not None:
        log_weight = np.asarray(log_weight, dtype=float)
        if log_weight.shape != score.shape or np.any(np.isnan(log_weight)):
            raise ValueError(f"log_weight: expected {score.size} log probabilities, got shape {log_weight.shape}")
        score = score + log_weight
    L = lipschitz_constant(gp, C, rng)
    var_floor = (1e-12 * scale) ** 2  # keeps z finite at noise-free data points
    available = np.ones(C.shape[0], dtype=bool)
    chosen = []
    for _ in range(int(n)):
        idx = np.flatnonzero(available)
        if idx.size == 0:
            break
        j = int(idx[np.argmax(score[idx])])  # argmax returns the first maximum: lowest index wins ties
        chosen.append(j)
        dist = np.linalg.norm(C - C[j], axis=1)
        available &= dist >= min_distance
        available[j] = False
        score = score + log_penaliser(C, C[j], L, best_observed, mean[j], max(var[j], var_floor), sense)
    log.debug("local penalisation: L = %.4g, batch %s", L, chosen)
    return np.asarray(chosen, dtype=int)


def maximin_batch(candidates_unit, n, existing_unit=None) -> np.ndarray:
    """A space-filling batch by greedy maximin distance (the start of :class:`GPBatchBO`).

    Without existing points the first pick is the candidate nearest the
    centroid of the candidates; every next pick is the candidate farthest
    (unit-cube Euclidean distance) from all points picked or existing.  No
    randomness; ties go to the lowest index.

    Parameters
    ----------
    candidates_unit : array_like, shape (N, d)
    n : int
    existing_unit : array_like, shape (m, d), optional
        Points already run, which the batch keeps away from.

    Returns
    -------
    ndarray of int, shape (min(n, N),)
        Indices into candidates_unit, in the order picked.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    C = np.atleast_2d(np.asarray(candidates_unit, dtype=float))
    N = C.shape[0]
    if N == 0:
        return np.zeros(0, dtype=int)
    nearest = np.full(N, np.inf)
    if existing_unit is not None and np.size(existing_unit):
        E = np.atleast_2d(np.asarray(existing_unit, dtype=float))
        nearest = np.sqrt(((C[:, None, :] - E[None, :, :]) ** 2).sum(-1)).min(axis=1)
    chosen = []
    for _ in range(min(int(n), N)):
        if np.all(np.isinf(nearest)):
            j = int(np.argmin(np.linalg.norm(C - C.mean(axis=0), axis=1)))
        else:
            score = nearest.copy()
            score[chosen] = -np.inf
            j = int(np.argmax(score))
        chosen.append(j)
        nearest = np.minimum(nearest, np.linalg.norm(C - C[j], axis=1))
    return np.asarray(chosen, dtype=int)


def smallest_distance(points_unit, existing_unit=None) -> float:
    """The smallest unit-cube Euclidean distance between two of the points, or
    between a point and an existing one (inf for a single point and none existing)."""
    P = np.atleast_2d(np.asarray(points_unit, dtype=float))
    D = np.sqrt(((P[:, None, :] - P[None, :, :]) ** 2).sum(-1))
    D[np.diag_indices(P.shape[0])] = np.inf
    smallest = float(D.min()) if D.size else math.inf
    if existing_unit is not None and np.size(existing_unit):
        E = np.atleast_2d(np.asarray(existing_unit, dtype=float))
        smallest = min(smallest, float(np.sqrt(((P[:, None, :] - E[None, :, :]) ** 2).sum(-1)).min()))
    return smallest


def _snap_distinct(C, U):
    """Index of the candidate nearest each point of U, each candidate taken once (in U's order)."""
    taken = np.zeros(C.shape[0], dtype=bool)
    chosen = np.empty(U.shape[0], dtype=int)
    for k, u in enumerate(U):
        d2 = ((C - u) ** 2).sum(1)
        d2[taken] = np.inf
        chosen[k] = j = int(np.argmin(d2))  # first minimum: lowest index wins ties
        taken[j] = True
    return chosen


def maximin_latin_hypercube(candidates_unit, n, rng, starts=64, existing_unit=None) -> np.ndarray:
    """A seeded space-filling batch: the best of ``starts`` random Latin
    hypercubes by the maximin criterion, each snapped onto the candidates.

    Each start draws a Latin hypercube of n points in the unit cube (every
    axis cut into n equal strata, one point per stratum, a random
    permutation per axis, uniform inside each cell) and maps every point to
    the nearest candidate not taken yet.  The start whose smallest pairwise
    distance (to the existing points too) is largest wins; ties go to the
    earlier start.  Every axis is stratified, so the batch sees the whole
    range of each variable, unlike a greedy maximin design, which puts its
    first 2^d points on the corners.

    Parameters
    ----------
    candidates_unit : array_like, shape (N, d)
    n : int
    rng : numpy.random.Generator
        Draws the hypercubes: the seed of the study picks the batch.
    starts : int
        Random Latin hypercubes drawn (>= 1).
    existing_unit : array_like, shape (m, d), optional
        Points already run, which the batch keeps away from.

    Returns
    -------
    ndarray of int, shape (min(n, N),)
        Indices into candidates_unit.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise ValueError(f"starts: expected an integer >= 1, got {starts!r}")
    C = np.atleast_2d(np.asarray(candidates_unit, dtype=float))
    N, d = C.shape
    if N == 0:
        return np.zeros(0, dtype=int)
    k = min(int(n), N)
    if k == N:
        return np.arange(N)
    lo, hi = C.min(axis=0), C.max(axis=0)  # the candidates' bounding box (all of [0, 1] before any reduction)
    best, best_distance = None, -math.inf
    for _ in range(int(starts)):
        strata = np.stack([rng.permutation(k) for _ in range(d)], axis=1)
        U = lo + (strata + rng.uniform(size=(k, d))) / k * (hi - lo)
        chosen = _snap_distinct(C, U)
        distance = smallest_distance(C[chosen], existing_unit) if k > 1 or existing_unit is not None else 0.0
        if distance > best_distance:  # strict: ties keep the earlier start
            best, best_distance = chosen, distance
    return best
