"""G-optimal design of experiments and distance-weighted regression (section 3.1).

- :func:`quadratic_regressors` -- the regressor vector z(p) of eq 30 for a
  full quadratic model; stacked they form Z of eq 31.
- :func:`g_optimal_batch` -- a Fedorov exchange over the candidate set that
  minimises the G criterion max_c z_c^T (Z^T Z)^-1 z_c (the prediction
  variance of section 3.1.1), optionally augmenting points already run.
- :func:`g_efficiency` -- p / (n max_c z_c^T (Z^T Z)^-1 z_c), 1 for a
  G-optimal approximate design.
- :class:`DistanceWeightedRegression` -- the response surface of eqs 32-33
  with K_r chosen by golden-section search on the validation RMS S of eq 34.
- :func:`z_test_mask` -- the design-space reduction of eq 35.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..bounds import positive_interval
from ..sense import check_sense
from .reduction import check_mask, perceived_optimum, tie_tolerance

__all__ = ["quadratic_regressors", "g_criterion", "g_optimal_batch", "g_efficiency",
           "DistanceWeightedRegression", "z_test_mask"]

log = logging.getLogger(__name__)

# Ridge on Z^T Z: keeps the exchange defined while the batch has fewer points than regressors
# (Z entries lie in [-1, 1], so 1e-6 is negligible once Z^T Z is full rank).
_RIDGE = 1e-6
_EXCHANGE_POOL = 128  # candidates considered for each exchange: those of largest prediction variance
_ACTIVE_SET = 1024  # candidates on which swaps are screened, also by largest prediction variance
_MAX_SWEEPS = 50
_MAX_D_EXCHANGES = 500
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def quadratic_regressors(X_unit) -> np.ndarray:
    """Full quadratic regressor matrix Z (eqs 30-31): rows [1, v_i, v_i v_j (i <= j)].

    The inputs are centred, v = 2 u - 1 in [-1, 1]^d, for conditioning; this
    is an affine change of variables, so the model space and every G
    criterion value are those of the raw u.

    Parameters
    ----------
    X_unit : array_like, shape (n, d)

    Returns
    -------
    ndarray, shape (n, 1 + d + d (d + 1) / 2)
    """
    V = 2.0 * np.atleast_2d(np.asarray(X_unit, dtype=float)) - 1.0
    d = V.shape[1]
    cols = [np.ones(V.shape[0])] + [V[:, i] for i in range(d)]
    cols += [V[:, i] * V[:, j] for i in range(d) for j in range(i, d)]
    return np.stack(cols, axis=1)


def _prediction_variance(Z_candidates, info_inverse):
    # diag(Z A Z^T) without forming the N x N matrix
    return np.einsum("ij,ij->i", Z_candidates @ info_inverse, Z_candidates)


def g_criterion(Z_design, Z_candidates, ridge=0.0) -> float:
    """max_c z_c^T (Z^T Z + ridge I)^-1 z_c; inf when Z^T Z is singular and ridge = 0."""
    Z_design = np.atleast_2d(Z_design)
    p = Z_candidates.shape[1]
    M = Z_design.T @ Z_design + ridge * np.eye(p)
    if ridge == 0.0 and np.linalg.matrix_rank(M) < p:
        return math.inf
    return float(_prediction_variance(Z_candidates, np.linalg.inv(M)).max())


def g_efficiency(Z_batch, Z_candidates) -> float:
    """G-efficiency p / (n max_c z_c^T (Z^T Z)^-1 z_c) of a design.

    Parameters
    ----------
    Z_batch : ndarray, shape (n, p)
        Regressors of the design (batch plus any points already run).
    Z_candidates : ndarray, shape (N, p)
        Regressors of the design region; it should contain the design's own
        rows, which makes the value lie in (0, 1].

    Returns
    -------
    float
        0 when Z^T Z is singular (fewer distinct points than regressors).
    """
    Z_batch = np.atleast_2d(np.asarray(Z_batch, dtype=float))
    Z_candidates = np.atleast_2d(np.asarray(Z_candidates, dtype=float))
    n, p = Z_batch.shape
    G = g_criterion(Z_batch, Z_candidates)
    return 0.0 if not math.isfinite(G) else p / (n * G)


def _d_exchange(Z, design, M0, max_iterations):
    """Fedorov's exchange on the D criterion, the start of the G exchange.

    The swap of design row z_i for candidate z_j multiplies det(Z^T Z) by
    (1 + d_jj)(1 - d_ii) + d_ij^2, d_ab = z_a^T (Z^T Z)^-1 z_b; the best
    swap is taken while it raises the determinant.  D-optimal designs have
    high G-efficiency (Kiefer-Wolfowitz equivalence for approximate
    designs), and the D landscape is smoother than G's, so this escapes
    most of the local optima a G exchange alone stalls in.
    """
    design = list(design)
    for _ in range(max_iterations):
        A = np.linalg.inv(M0 + Z[design].T @ Z[design])
        W = Z @ A
        dvar = np.einsum("ij,ij->i", W, Z)
        cross = W[design] @ Z.T  # d_ij, (n, N)
        ratio = (1.0 + dvar[None, :]) * (1.0 - dvar[design][:, None]) + cross ** 2
        ratio[:, design] = -np.inf  # no repeated points
        pos, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)  # first maximum: stable
        if not ratio[pos, j] > 1.0 + 1e-9:
            break
        design[pos] = int(j)
    return design


def _exchange(Z, design, M0, pool_size, active_size, max_sweeps):
    """Fedorov exchange of design rows for candidates on the G criterion.

    Each sweep tries, for every design point in turn, its swap for each of
    the ``pool_size`` candidates of largest prediction variance; the swap
    that most lowers G is taken when it lowers G.  The prediction variance
    after a swap (remove z_i, add z_j: M' = M + U C U^T, U = [z_j, z_i],
    C = diag(1, -1)) comes from Woodbury:

        d'(c) = d(c) - g_c^T T^-1 g_c,   g_c = U^T A z_c,   T = C + U^T A U.

    The swaps are screened on the ``active_size`` candidates of largest
    prediction variance (where the maximum lives) and the chosen swap is
    accepted only when G over all candidates, recomputed from scratch,
    is lower.
    """
    design = list(design)
    N = Z.shape[0]

    def state(des):
        A = np.linalg.inv(M0 + Z[des].T @ Z[des])
        W = Z @ A
        return W, np.einsum("ij,ij->i", W, Z)

    W, dvar = state(design)
    G = float(dvar.max())
    for _ in range(max_sweeps):
        improved = False
        for pos in range(len(design)):
            i = design[pos]
            in_design = np.zeros(N, dtype=bool)
            in_design[design] = True
            order = np.argsort(-dvar, kind="stable")
            pool = order[~in_design[order]][:pool_size]
            if pool.size == 0:
                return design, G
            active = order[:active_size]
            Wa = W[active]
            g_i = Wa @ Z[i]  # z_c^T A z_i
            G_J = Wa @ Z[pool].T  # z_c^T A z_j, (n_active, K)
            d_ii = dvar[i]
            d_jj = dvar[pool]
            d_ij = W[i] @ Z[pool].T
            det = (1.0 + d_jj) * (d_ii - 1.0) - d_ij ** 2
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                # g_c^T T^-1 g_c = u (a u + b v) + c v^2 with u = G_J, v = g_i, written in place
                a, b, c = (d_ii - 1.0) / det, -2.0 * d_ij / det, (1.0 + d_jj) / det
                quad = G_J * a
                quad += g_i[:, None] * b
                quad *= G_J
                quad += (g_i ** 2)[:, None] * c
                np.subtract(dvar[active][:, None], quad, out=quad)
                G_new = quad.max(axis=0)
            G_new[~np.isfinite(G_new)] = np.inf
            k = int(np.argmin(G_new))
            if not G_new[k] < G * (1.0 - 1e-9):
                continue
            trial = design.copy()
            trial[pos] = int(pool[k])
            W_t, dvar_t = state(trial)
            G_t = float(dvar_t.max())  # from scratch: rounding in the screening never accumulates
            if G_t < G * (1.0 - 1e-9):
                design, W, dvar, G = trial, W_t, dvar_t, G_t
                improved = True
        if not improved:
            break
    return design, G


def g_optimal_batch(candidates_unit, n, rng, existing_unit=None, starts=3) -> np.ndarray:
    """A batch of n distinct candidates minimising the G criterion of a quadratic model.

    Parameters
    ----------
    candidates_unit : array_like, shape (N, d)
        Candidates allowed (unit cube); the G criterion is the maximum
        prediction variance over them.
    n : int
        Batch size; min(n, N) indices are returned.
    rng : numpy.random.Generator
        Draws the random starting designs.
    existing_unit : array_like, shape (m, d), optional
        Points already run that the batch augments: they enter Z^T Z but
        are not exchanged.
    starts : int
        Exchange runs: the first from the greedy (sequential maximum
        prediction variance) design, the others from random subsets; the
        lowest G wins, ties to the earlier start.

    Returns
    -------
    ndarray of int, shape (min(n, N),)
        Sorted indices into candidates_unit.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise ValueError(f"starts: expected an integer >= 1, got {starts!r}")
    C = np.atleast_2d(np.asarray(candidates_unit, dtype=float))
    N = C.shape[0]
    if N == 0:
        return np.zeros(0, dtype=int)
    n = min(int(n), N)
    if n == N:
        return np.arange(N)
    Z = quadratic_regressors(C)
    p = Z.shape[1]
    M0 = _RIDGE * np.eye(p)
    if existing_unit is not None and np.size(existing_unit):
        Ze = quadratic_regressors(existing_unit)
        M0 = M0 + Ze.T @ Ze

    # greedy start: add the candidate of largest prediction variance, n times
    greedy = []
    M = M0.copy()
    for _ in range(n):
        dvar = _prediction_variance(Z, np.linalg.inv(M))
        dvar[greedy] = -np.inf
        j = int(np.argmax(dvar))
        greedy.append(j)
        M += np.outer(Z[j], Z[j])
    initial = [greedy] + [list(rng.choice(N, size=n, replace=False)) for _ in range(int(starts) - 1)]

    best_design, best_G = None, math.inf
    for start in initial:
        # the G exchange from the start itself and from its D-exchanged version
        for design in (start, _d_exchange(Z, start, M0, _MAX_D_EXCHANGES)):
            design, G = _exchange(Z, design, M0, _EXCHANGE_POOL, _ACTIVE_SET, _MAX_SWEEPS)
            if best_design is None or G < best_G:
                best_design, best_G = design, G
    log.debug("G-optimal batch of %d from %d candidates: G = %.4g", n, N, best_G)
    return np.sort(np.asarray(best_design, dtype=int), kind="stable")


class DistanceWeightedRegression:
    """Distance-weighted average response surface (eqs 32-33), K_r by
    golden-section search on the validation RMS S (eq 34).

        J_hat(p) = sum_i w_i J_i / sum_i w_i,   w_i = exp(-K_r d(p, p_i)^2)

    Parameters
    ----------
    K_r_bounds : (float, float)
        Search interval of K_r (1 / unit-cube length^2).
    scan_points : int
        A logarithmic scan of this many K_r values brackets the minimum of
        S before the golden-section search refines it, since S(K_r) need
        not be unimodal over the whole interval.
    tol : float
        Final bracket width of the golden-section search, in log K_r.

    Attributes
    ----------
    K_r : float
        The gain chosen.
    S : float
        Its validation RMS (eq 34); the leave-one-out RMS over the training
        points when no validation points are given; inf with a single
        training point and no validation point.
    """

    def __init__(self, K_r_bounds=(1e-2, 1e4), scan_points=25, tol=1e-4):
        lo, hi = positive_interval("K_r_bounds", K_r_bounds)
        if isinstance(scan_points, bool) or not isinstance(scan_points, (int, np.integer)) or scan_points < 3:
            raise ValueError(f"scan_points: expected an integer >= 3, got {scan_points!r}")
        if not (tol > 0):
            raise ValueError(f"tol: expected a positive number, got {tol!r}")
        self.K_r_bounds = (lo, hi)
        self.scan_points = int(scan_points)
        self.tol = float(tol)

    @staticmethod
    def _average(D2, y, K_r):
        # eqs 32-33; weights shifted by the nearest distance so they never all underflow
        w = np.exp(-K_r * (D2 - D2.min(axis=1, keepdims=True)))
        return (w @ y) / w.sum(axis=1)

    @staticmethod
    def _sq_distances(A, B):
        return ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)

    def validation_rms(self, K_r) -> float:
        """S(K_r) of eq 34 on the data given to :meth:`fit`."""
        K_r = float(K_r)
        if self._loo:
            D2 = self._D2.copy()
            np.fill_diagonal(D2, np.inf)  # each training point predicted from the others
            resid = self._y_target - self._average(D2, self.y_train_, K_r)
        else:
            resid = self._y_target - self._average(self._D2, self.y_train_, K_r)
        return float(np.sqrt(np.mean(resid ** 2)))

    def fit(self, X_train, y_train, X_val=None, y_val=None) -> "DistanceWeightedRegression":
        """Choose K_r minimising S (eq 34) and keep the training data.

        Parameters
        ----------
        X_train, y_train : array_like, shapes (n_t, d), (n_t,)
            Training points (unit cube) and their J.
        X_val, y_val : array_like, shapes (n_v, d), (n_v,), optional
            Validation points; without them S is the leave-one-out RMS over
            the training points.

        Returns
        -------
        self
        """
        X = np.atleast_2d(np.asarray(X_train, dtype=float))
        y = np.asarray(y_train, dtype=float).reshape(-1)
        if X.shape[0] != y.size or y.size == 0:
            raise ValueError(f"X_train, y_train: expected shapes (n, d) and (n,) with n >= 1, "
                             f"got {X.shape} and {y.shape}")
        if (X_val is None) != (y_val is None):
            raise ValueError("X_val, y_val: give both or neither")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
            raise ValueError("X_train, y_train: values must be finite")
        self.X_train_, self.y_train_ = X.copy(), y.copy()
        self._loo = X_val is None
        if self._loo:
            if y.size == 1:
                # one point: every K_r gives the same constant surface, and nothing validates it
                self.K_r, self.S = self.K_r_bounds[0], math.inf
                return self
            self._D2, self._y_target = self._sq_distances(X, X), y
        else:
            Xv = np.atleast_2d(np.asarray(X_val, dtype=float))
            yv = np.asarray(y_val, dtype=float).reshape(-1)
            if Xv.shape[0] != yv.size or yv.size == 0 or Xv.shape[1] != X.shape[1]:
                raise ValueError(f"X_val, y_val: expected shapes (n, {X.shape[1]}) and (n,) with n >= 1, "
                                 f"got {Xv.shape} and {yv.shape}")
            if not (np.all(np.isfinite(Xv)) and np.all(np.isfinite(yv))):
                raise ValueError("X_val, y_val: values must be finite")
            self._D2, self._y_target = self._sq_distances(Xv, X), yv

        lo, hi = math.log(self.K_r_bounds[0]), math.log(self.K_r_bounds[1])
        grid = np.linspace(lo, hi, self.scan_points)
        S_grid = np.array([self.validation_rms(math.exp(g)) for g in grid])
        k = int(np.argmin(S_grid))
        best_log, best_S = float(grid[k]), float(S_grid[k])
        a, b = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
        # golden-section search on log K_r inside the bracket
        c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        Sc, Sd = self.validation_rms(math.exp(c)), self.validation_rms(math.exp(d))
        while b - a > self.tol:
            if Sc < Sd:
                b, d, Sd = d, c, Sc
                c = b - _GOLDEN * (b - a)
                Sc = self.validation_rms(math.exp(c))
            else:
                a, c, Sc = c, d, Sd
                d = a + _GOLDEN * (b - a)
                Sd = self.validation_rms(math.exp(d))
        for x, Sx in ((c, Sc), (d, Sd)):
            if Sx < best_S:
                best_log, best_S = x, Sx
        self.K_r, self.S = math.exp(best_log), best_S
        log.debug("distance-weighted regression: K_r = %.4g, S = %.4g", self.K_r, self.S)
        return self

    def predict(self, X) -> np.ndarray:
        """J_hat of eq 32 at X (unit cube, shape (m, d)), shape (m,)."""
        if not hasattr(self, "K_r"):
            raise RuntimeError("DistanceWeightedRegression: call fit() before predict()")
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return self._average(self._sq_distances(X, self.X_train_), self.y_train_, self.K_r)


def z_test_mask(mean, S, sense, z_threshold=1.96, mask=None, optimum=None) -> np.ndarray:
    """The reduced space after the z-test of eq 35.

        z = (J_hat(p) - J_hat(p*)) / (S sqrt 2)     (minimisation; mirrored for "max")

    A candidate is rejected when z > z_threshold.

    Parameters
    ----------
    mean : array_like, shape (N,)
        J_hat at every candidate.
    S : float
        Aggregate quality of fit (eq 34), y units; inf rejects nothing.
    sense : {"min", "max"}
    z_threshold : float
        1.96 for 95 %.
    mask : ndarray of bool, shape (N,), optional
        Current reduced space (default: all candidates); the result is a
        subset of it.
    optimum : int, optional
        Index of the perceived optimum p*; default the best mean over mask.

    Returns
    -------
    ndarray of bool, shape (N,)
        True where a candidate is kept; a mean that ties with the optimum's
        to rounding (:func:`~codesign.outer.reduction.tie_tolerance`) is kept.
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float)
    mask = np.ones(mean.size, dtype=bool) if mask is None else check_mask(mask, mean.size)
    S = float(S)
    if not (S >= 0):
        raise ValueError(f"S: expected a number >= 0, got {S!r}")
    if not (math.isfinite(z_threshold) and z_threshold >= 0):
        raise ValueError(f"z_threshold: expected a finite number >= 0, got {z_threshold!r}")
    if optimum is None:
        optimum = perceived_optimum(mean, mask, sense)
    gap = mean - mean[optimum] if sense == "min" else mean[optimum] - mean
    if math.isinf(S):
        return mask.copy()
    # z > z_thres written without the division, so S = 0 keeps ties (to rounding)
    reject = gap > max(z_threshold * S * math.sqrt(2.0), tie_tolerance(mean, mask))
    return mask & ~reject
