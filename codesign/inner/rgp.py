"""Recursive-Gaussian-process adaptation with colored noise, RGP-C (section 4.4).

Pieces and the equations they implement:

- :class:`~codesign.inner.rgpc_filter.RGPCFilter` - the recursive GP over
  s basis vectors X (Huber) with the squared-exponential kernel of
  :func:`codesign.kernels.se_kernel`: inference eqs 63-65, the
  colored-noise update by measurement differencing eqs 69-79
  (``white_noise=True``: Huber's plain RGP, eqs 66-68).
- :class:`RGPAdapter` - the adaptation law: exploration by eq 80 (rate
  limited), design-space reduction by eqs 81-83, convergence by eqs 84-86,
  and the expectation/variance of the optimum by eqs 87-90.
- :func:`optimum_moments_mc` and :func:`optimum_moments_independent` - eqs
  89-90 from the full posterior (Monte Carlo) or from independent marginals
  (the numerical CDF product of eq 88).
- :func:`fit_hyperparameters` - optional marginal-likelihood fit of the
  kernel from an initial window of data.

Noise model.  The measured index is y_k = f(p_k) + n_k with AR(1) noise
n_k = psi n_(k-1) + w_k, psi = exp(-h / tau) for the time h between samples
(eq 72 discretising eq 69).  ``noise_var`` is the *stationary* variance of
n_k (what J_inst scatters by at a fixed p_c); the white driving noise then
has variance sigma_w^2 = noise_var (1 - psi^2), the sigma^2 of eq 77.  The
plain RGP treats n_k as white with variance noise_var.

Lap means.  When the scatter of J_inst is periodic (a crosswind lap), an
AR(1) model of it grossly overstates the noise left in a long average: its
low-frequency density 2 tau noise_var stays finite while that of a periodic
term is zero.  ``average_window`` (RGPAdapter) then feeds the filter one
observation per block of whole laps, the block's mean J_inst at its mean
parameters, and noise_var and tau describe the scatter of those means.
"""
from __future__ import annotations

import logging
import math
import operator

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.special

from ..kernels import se_kernel
from ..sense import check_sense
from .base import DEFAULT_GUARD_CONE, DEFAULT_MEMORY_LIMIT, GridAdapter, check_length_scales, check_positive
from .rgpc_filter import RGPCFilter, check_kalman_update, check_outlier_z

__all__ = ["RGPAdapter", "optimum_moments_mc", "optimum_moments_independent", "fit_hyperparameters"]

log = logging.getLogger(__name__)

#: The most moves RGPAdapter plans ahead (the plan also ends where an eq-80 selection is due)
PLAN_STEPS = 200


# -- eqs 87-90 -------------------------------------------------------------

def optimum_moments_mc(mean, cov, sense="max", n_draws=4000, rng=None):
    """E and var of max (or min) of a Gaussian vector (eqs 89, 90) by Monte
    Carlo draws from the full N(mean, cov).

    Parameters
    ----------
    mean : ndarray, shape (r,)
    cov : ndarray, shape (r, r)
    sense : {"max", "min"}
    n_draws : int
    rng : numpy.random.Generator or int or None

    Returns
    -------
    (expectation, variance)
    """
    check_sense(sense)
    mean = np.asarray(mean, dtype=float).ravel()
    cov = np.asarray(cov, dtype=float)
    r = mean.size
    rng = np.random.default_rng(rng)
    cov = 0.5 * (cov + cov.T)
    try:
        L = np.linalg.cholesky(cov + 1e-12 * max(float(np.trace(cov)) / r, 1e-300) * np.eye(r))
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(cov)
        L = V * np.sqrt(np.clip(w, 0.0, None))
    n = int(n_draws)
    extreme = np.empty(n)
    chunk = max(1, min(n, int(2 ** 24 // max(r, 1))))  # bound the temporary draws to ~128 MB
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        F = mean + rng.standard_normal((m, r)) @ L.T
        extreme[start:start + m] = F.max(axis=1) if sense == "max" else F.min(axis=1)
    return float(extreme.mean()), float(extreme.var(ddof=1))


def optimum_moments_independent(mean, var, sense="max", n_grid=4001):
    """E and var of max (or min) of *independent* normals, eqs 88-90: the
    joint CDF at a common level a is the product of the marginal CDFs,
    F_max(a) = prod_i Phi((a - mu_i) / sigma_i) (eq 88; for the minimum
    F_min(a) = 1 - prod_i (1 - Phi(...))), f = dF/da numerically, and eqs 89,
    90 by the trapezoidal rule on n_grid levels spanning mu +- 9 sigma."""
    check_sense(sense)
    mu = np.asarray(mean, dtype=float).ravel()
    sd = np.sqrt(np.clip(np.asarray(var, dtype=float).ravel(), 0.0, None))
    floor = 1e-12 * max(float(np.max(np.abs(mu))), float(np.max(sd)), 1e-300)
    sd = np.maximum(sd, floor)
    a = np.linspace(float(np.min(mu - 9 * sd)), float(np.max(mu + 9 * sd)), int(n_grid))
    log_F = np.empty(a.size)
    block = max(1, int(2 ** 22 // max(mu.size, 1)))  # bound the (levels x s) temporary to ~32 MB
    for start in range(0, a.size, block):
        z = (a[start:start + block, None] - mu[None, :]) / sd[None, :]
        # log prod_i P(X_i <= a) for the max, log prod_i P(X_i > a) for the min
        log_F[start:start + block] = scipy.special.log_ndtr(z if sense == "max" else -z).sum(axis=1)
    F = np.exp(log_F) if sense == "max" else -np.expm1(log_F)        # eq 88
    f = np.gradient(F, a)                                            # f_max = dF/da
    trap = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    E = float(trap(a * f, a))                                        # eq 89
    V = float(trap((a - E) ** 2 * f, a))                             # eq 90
    return E, V


# -- hyperparameters -------------------------------------------------------

def fit_hyperparameters(U, y, length_scale=0.2, signal_var=1.0, noise_var=0.01, times=None, tau=None,
                        max_points=300, bounds_length=(0.02, 5.0), restarts=3, rng=0):
    """Maximise the GP log marginal likelihood of (U, y) over the SE length
    scales, signal variance and noise variance (constant mean = mean of y),
    by L-BFGS-B over their logarithms with a few restarts.

    With ``times`` and ``tau`` the noise is the AR(1) process of the RGP-C
    model, cov(n_i, n_j) = noise_var exp(-|t_i - t_j| / tau), so that
    temporally correlated noise is not mistaken for structure of f; without
    them it is white.

    Parameters
    ----------
    U : ndarray, shape (n, d)
        Inputs, scaled units.
    y : ndarray, shape (n,)
    length_scale, signal_var, noise_var : starting values
    times : ndarray, shape (n,), optional
        Sample times, s.
    tau : float, optional
        Colored-noise time constant, s.
    max_points : int
        Evenly subsample to at most this many points (exact GP is O(n^3)).
    bounds_length : (float, float)
        Bounds on each length scale, scaled units.

    Returns
    -------
    dict with length_scale (ndarray), signal_var, noise_var, mean, nll
    """
    U = np.atleast_2d(np.asarray(U, dtype=float))
    y = np.asarray(y, dtype=float).ravel()
    if U.shape[0] != y.size or y.size < 3:
        raise ValueError(f"fit_hyperparameters: need >= 3 matching points, got {U.shape[0]} inputs, {y.size} values")
    if times is not None:
        times = np.asarray(times, dtype=float).ravel()
        if times.size != y.size:
            raise ValueError(f"times: expected {y.size} sample times, got {times.size}")
    if y.size > max_points:
        idx = np.round(np.linspace(0, y.size - 1, max_points)).astype(int)
        U, y = U[idx], y[idx]
        times = None if times is None else times[idx]
    if times is not None and tau is not None:
        noise_shape = np.exp(-np.abs(times[:, None] - times[None, :]) / check_positive("tau", tau))
    else:
        noise_shape = np.eye(y.size)
    d = U.shape[1]
    mean = float(y.mean())
    r = y - mean
    vy = max(float(r.var()), 1e-12)
    n = y.size

    def nll(theta):
        ell = np.exp(theta[:d])
        sf2, sn2 = np.exp(theta[d]), np.exp(theta[d + 1])
        K = se_kernel(U, U, length_scale=ell, signal_var=sf2) + sn2 * noise_shape + 1e-10 * sf2 * np.eye(n)
        try:
            L = np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            return 1e25
        a = scipy.linalg.cho_solve((L, True), r)
        return 0.5 * float(r @ a) + float(np.log(np.diag(L)).sum()) + 0.5 * n * math.log(2 * math.pi)

    lb = [math.log(bounds_length[0])] * d + [math.log(1e-4 * vy), math.log(1e-6 * vy)]
    ub = [math.log(bounds_length[1])] * d + [math.log(1e3 * vy), math.log(10.0 * vy)]
    x0 = np.r_[np.log(check_length_scales(length_scale, d)), math.log(signal_var), math.log(noise_var)]
    x0 = np.clip(x0, lb, ub)
    gen = np.random.default_rng(rng)
    starts = [x0] + [gen.uniform(lb, ub) for _ in range(int(restarts))]
    best = None
    for start in starts:
        res = scipy.optimize.minimize(nll, start, method="L-BFGS-B", bounds=list(zip(lb, ub)))
        if best is None or res.fun < best.fun:
            best = res
    theta = best.x
    return dict(length_scale=np.exp(theta[:d]), signal_var=float(np.exp(theta[d])),
                noise_var=float(np.exp(theta[d + 1])), mean=mean, nll=float(best.fun))


# -- the adaptation law ----------------------------------------------------

class RGPAdapter(GridAdapter):
    """RGP-C based real-time controller adaptation (section 4.4).

    Basis vectors: a regular grid of ``points_per_dim`` points per parameter
    over the scaled controller space (s = n^d of them).  The commanded
    parameters move at most ``max_rate`` (scaled units per second, Euclidean)
    toward the target of eq 80, re-chosen every ``select_every`` seconds (or
    as soon as it is reached or rejected).  After every observation the
    reduced space is pruned by eqs 81-83 and convergence is tested by eqs
    84-86; once converged, propose() returns best() and the model is frozen.

    Parameters
    ----------
    names, lower, upper, sense, dt
        As for every adapter: parameter names, SI bounds, "min" or "max",
        nominal sample time in s (docs/inner.md, "The interface").
    points_per_dim : int or sequence of int
        Grid points per parameter (default 21).  s = prod(points) must keep
        one s x s float64 covariance under ``memory_limit``.
    length_scale, signal_var, noise_var, tau
        The filter's SE length scales (scaled units, one or one per
        parameter; default 0.2) and signal variance (J^2, default 1.0), the
        stationary variance of the noise on J_inst (J^2, default 0.01) and
        its time constant (s, default 1.0; psi = exp(-dt / tau)): see
        :class:`~codesign.inner.rgpc_filter.RGPCFilter`.
    prior_mean : float or None
        Constant prior mean, J; None (default) takes the first measured J_inst.
    white_noise : bool
        True gives Huber's plain RGP instead of RGP-C (default False).
    K_sel : float
        Selection gain of eq 80, 1/scaled^2 (default 5.0).
    max_rate : float
        Largest speed of the commanded parameters, scaled units/s (default 0.05).
    select_every : float
        Time between eq-80 target selections, s (default 1.0).
    k_conf : float
        z-score of the error bars of eqs 81-82 (default 1.96).
    eps_R : float
        Flatness threshold of eq 84, as a fraction (default 0.01 = 1 %).
    flatness_scale : float or None
        Denominator of eq 84 instead of 0.5 (J_max + J_min), J (for indices
        whose mean is near zero; default None).
    min_time : float or None
        No convergence before this time after the first observation, s;
        default None = time to cross the space twice at max_rate, 2 sqrt(d) / max_rate.
    n_draws : int
        Monte Carlo draws for eqs 89-90 (default 4000).
    seed : int or None
        Seed of the Monte Carlo generator (default 0).
    hyper_window : float or None
        If set, fit length_scale, signal_var and noise_var by maximum
        marginal likelihood (:func:`fit_hyperparameters`, with the AR(1)
        noise covariance of time constant tau for RGP-C) to the data of the
        first hyper_window seconds, then rebuild the filter and replay that
        data; reduction and convergence start after the fit.  Default None:
        use the settings as given.
    hyper_max_points : int
        Subsample the window to at most this many points (default 300).
    average_window : float or None
        If set, the filter sees one observation per block of this many
        seconds: the mean of J_inst over the block at the mean commanded
        (scaled) parameters of the block, taken at the block's end.  Set it
        to a whole number of laps of a periodic index (the lap-averaged
        index of section 2.5.2): the within-lap variation then cancels and
        noise_var, tau (and the hyper_window fit) describe the scatter of
        the block means, not of J_inst.  Default None: every sample.
    jitter : float
        Relative jitter on K(X,X) (default 1e-8).
    kalman_update : {"rank_one", "filterpy"}
        Form of the filter's update (default "rank_one", O(s^2));
        "filterpy" runs filterpy's own predict/update (Joseph form, O(s^3)),
        the reference form: the same posterior to rounding, slower.
    response_lag : float
        Time constant of the index's response to a parameter change, s
        (default 0): each J_inst is attributed to the first-order low-pass
        of the path of the commanded parameters, not to the present point
        (see :class:`~codesign.inner.rgpc_filter.RGPCFilter`).  Without it
        the samples a plant gives while it still answers an earlier point
        are charged to the point it has reached, and a moving adaptation
        converges off the optimum (docs/inner.md, "Response lag").
    outlier_z : float or None
        Robust update, off by default (None or 0): a sample more than this
        many predictive standard deviations from the posterior has its
        noise variance inflated by (z / outlier_z)^2 (see
        :class:`~codesign.inner.rgpc_filter.RGPCFilter`).  Against a
        transient the plant goes through after one point (a tether swing
        set off near a failure boundary), which would otherwise be charged
        to the points the parameters travel through meanwhile; it mutes a
        plant degrading towards a failure as much (docs/inner.md, "Robust
        update").
    guard_hold : float or None
        After :meth:`avoid`, seconds of heading for the perceived optimum
        before eq 80 selects again and before another avoid counts
        (default: select_every).
    guard_cone : float
        Half-angle, degrees in the scaled space, of the cone beyond the
        commanded point, as seen from the perceived optimum, whose grid
        points :meth:`avoid` leaves out as well (default 45; 0: only the
        nearest).
    log_scale : sequence of str
        Parameters whose grid is even in log p, not p (default none; see
        :class:`~codesign.inner.base.ParameterSpace`).
    memory_limit : float
        Bytes allowed for one s x s float64 covariance (default 2 GiB).

    Attributes
    ----------
    X : ndarray, shape (s, d)
        Basis vectors, scaled units (``basis`` gives them in SI).
    filter : RGPCFilter
        The recursive GP; ``filter.kf.x`` / ``filter.kf.P`` mean and covariance at X.
    p_c : ndarray, shape (d,)
        Last commanded parameters, SI.
    u_c : ndarray, shape (d,)
        The same, scaled.
    target : int
        Index of the current eq-80 target basis vector.
    mask : ndarray of bool, shape (s,)
        The reduced design space C(k) (also ``reduced_mask``).
    converged : bool
    t_converged : float or None
    """

    def __init__(self, names, lower, upper, sense="min", dt=0.025, *, points_per_dim=21, length_scale=0.2,
                 signal_var=1.0, noise_var=0.01, tau=1.0, prior_mean=None, white_noise=False, K_sel=5.0,
                 max_rate=0.05, select_every=1.0, k_conf=1.96, eps_R=0.01, flatness_scale=None, min_time=None,
                 n_draws=4000, seed=0, hyper_window=None, hyper_max_points=300, average_window=None,
                 guard_hold=None, guard_cone=DEFAULT_GUARD_CONE, jitter=1e-8, kalman_update="rank_one",
                 response_lag=0.0, outlier_z=None,
                 log_scale=(), memory_limit=DEFAULT_MEMORY_LIMIT):
        d = self._configure_grid(names, lower, upper, sense, dt, points_per_dim, log_scale, memory_limit,
                                 guard_cone)
        self.length_scale = check_length_scales(length_scale, d)
        self.signal_var = check_positive("signal_var", signal_var)
        self.noise_var = check_positive("noise_var", noise_var)
        self.tau = check_positive("tau", tau)
        if prior_mean is not None and not math.isfinite(float(prior_mean)):
            raise ValueError(f"prior_mean: expected a finite number or None, got {prior_mean!r}")
        self.prior_mean = None if prior_mean is None else float(prior_mean)
        self.white_noise = bool(white_noise)
        self.K_sel = check_positive("K_sel", K_sel, allow_zero=True)
        self.max_rate = check_positive("max_rate", max_rate)
        self.select_every = check_positive("select_every", select_every)
        self.k_conf = check_positive("k_conf", k_conf)
        self.eps_R = check_positive("eps_R", eps_R)
        self.flatness_scale = None if flatness_scale is None else check_positive("flatness_scale", flatness_scale)
        self.min_time = (2.0 * math.sqrt(d) / self.max_rate if min_time is None
                         else check_positive("min_time", min_time, allow_zero=True))
        if isinstance(n_draws, bool) or int(n_draws) != n_draws or n_draws < 10:
            raise ValueError(f"n_draws: expected an integer >= 10, got {n_draws!r}")
        self.n_draws = int(n_draws)
        if seed is not None and (isinstance(seed, bool) or int(seed) != seed or seed < 0):
            raise ValueError(f"seed: expected a non-negative integer or None, got {seed!r}")
        self.seed = None if seed is None else int(seed)
        self.hyper_window = None if hyper_window is None else check_positive("hyper_window", hyper_window)
        if isinstance(hyper_max_points, bool) or int(hyper_max_points) != hyper_max_points or hyper_max_points < 10:
            raise ValueError(f"hyper_max_points: expected an integer >= 10, got {hyper_max_points!r}")
        self.hyper_max_points = int(hyper_max_points)
        self.average_window = None if average_window is None else check_positive("average_window", average_window)
        self.guard_hold = (self.select_every if guard_hold is None
                           else check_positive("guard_hold", guard_hold, allow_zero=True))
        self.jitter = check_positive("jitter", jitter)
        self.kalman_update = check_kalman_update(kalman_update)
        self.response_lag = check_positive("response_lag", response_lag, allow_zero=True)
        self.outlier_z = check_outlier_z(outlier_z)
        self.filter = None
        self.hyper = None

    # -- helpers ---------------------------------------------------------
    @property
    def basis(self) -> np.ndarray:
        """Basis vectors in SI units, shape (s, d) (the grid)."""
        return self.grid

    @property
    def mean(self) -> np.ndarray:
        """Posterior mean of J at the basis vectors (prior before the first observation)."""
        self._require_reset()
        return self.filter.mean.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Posterior covariance at the basis vectors (a copy of filter.kf.P)."""
        self._require_reset()
        return self.filter.kf.P.copy()

    def _make_filter(self, prior_mean, length_scale=None, signal_var=None, noise_var=None):
        """A new filter over the basis with the settings (or the hyperparameters given); not reset."""
        return RGPCFilter(self.X, self.length_scale if length_scale is None else length_scale,
                          self.signal_var if signal_var is None else signal_var,
                          self.noise_var if noise_var is None else noise_var,
                          self.tau, self.dt, prior_mean, self.white_noise, self.jitter, self.memory_limit,
                          kalman_update=self.kalman_update, response_lag=self.response_lag,
                          outlier_z=self.outlier_z)

    # -- state -------------------------------------------------------------
    def reset(self, p0) -> None:
        """Start commanding p0 (SI); prior GP, full design space."""
        self._reset_grid(p0)
        if self.filter is None or self.hyper is not None:  # the configured filter (its Cholesky factor is reused)
            self.filter = self._make_filter(0.0)
        self.filter.prior_mean = 0.0 if self.prior_mean is None else self.prior_mean
        self.filter.reset()
        self.target = None
        self.t_select = None
        self._selected_for = None  # (u_c, filter updates, mask changes) the target was selected for
        self.hyper = None  # fitted hyperparameters, if hyper_window
        self._window = [] if self.hyper_window is not None else None
        self._t_block_end = None
        self._block = None  # [t_start, n, sum of u, sum of J] of the open average_window block
        self.n_observations = 0  # observations the filter has seen (blocks, with average_window)
        self._moments = None
        self._rng = np.random.default_rng(self.seed)
        self._moves = {}  # (u_c, target, step) -> the u_c it moves to: the run of moves planned ahead
        self._t_moved = None  # the time of the last move

    def surface(self) -> np.ndarray:
        """Posterior mean of J at the basis vectors, shape (s,) (as ``mean``)."""
        return self.mean

    def _estimates(self, idx) -> np.ndarray:
        return self.filter.mean[idx]

    def _has_estimate(self) -> bool:
        return self.filter.n_updates > 0

    def _select(self, t) -> None:
        """Eq 80 over the reduced space: argmax sigma^2(p) exp(-K_sel d(p, p_c)^2),
        with p_c the present commanded point.  The target depends on p_c, the
        reduced space and the posterior variance only: while none of them has
        changed since the last selection (at a reached target, between
        observations) the same target stands."""
        inputs = (self._u, self.filter.n_updates, self.mask_changes)
        if inputs != self._selected_for:
            idx = np.flatnonzero(self.mask)
            var = np.diag(self.filter.kf.P)[idx]
            d2 = ((self.X[idx] - self.u_c) ** 2).sum(axis=1)
            score = var * np.exp(-self.K_sel * d2)
            self.target = int(idx[np.argmax(score)])
            self._selected_for = inputs
        self.t_select = t

    # -- adapter interface ------------------------------------------------
    def _move(self, t, elapsed) -> None:
        """Move the commanded parameters toward the eq-80 target at most
        max_rate x elapsed time (in floats: this runs every step)."""
        u = self._u
        target = self.target
        delta = None if target is None else [a - b for a, b in zip(self._grid_points[target], u)]
        if (not (self.t_avoid is not None and t - self.t_avoid < self.guard_hold)  # not retreating()
                and (delta is None or t - self.t_select >= self.select_every - 1e-12
                     or not self.mask[target] or max(map(abs, delta)) <= 1e-12)):
            self._select(t)
            if self.target != target or delta is None:
                target = self.target
                delta = [a - b for a, b in zip(self._grid_points[target], u)]
        step = self.max_rate * elapsed
        moved = self._moves.get((u, target, step)) if 0.0 not in u else None
        if moved is None:
            moved = self._step_toward(u, target, delta, step)
            self._plan(t, moved, target)
        self._u = moved
        self._t_moved = t

    def _step_toward(self, u, target, delta, step) -> tuple:
        """u moved by step toward the grid point target (delta = target - u), clipped onto the unit cube."""
        dist = self._length(delta)
        if dist <= step:
            return self._grid_points[target]
        f = step / dist
        moved = []
        for a, b in zip(u, delta):  # min(max(a + b f, 0), 1), without the calls
            v = a + b * f
            moved.append(0.0 if v < 0.0 else (1.0 if v > 1.0 else v))
        return tuple(moved)

    def _plan(self, t, u, target) -> None:
        """The moves of the next steps, while no eq-80 selection is due, for a
        caller stepping on the clock k dt (an episode); their points are
        mapped to SI and back in one go (ParameterSpace.map_ahead).  Each
        move is a function of (u_c, target, step) alone, looked up by them:
        the commanded path is the same whether or not it was planned."""
        dt = self.dt
        k = round(t / dt)
        if not (k * dt == t and self._t_moved == (k - 1) * dt):  # not stepping on the clock k dt: no plan
            self._moves = {}
            return
        goal = self._grid_points[target]
        moves, points = {}, [u]
        t_prev = t
        for j in range(1, PLAN_STEPS + 1):
            t_next = (k + j) * dt
            delta = [a - b for a, b in zip(goal, u)]
            if (not (self.t_avoid is not None and t_next - self.t_avoid < self.guard_hold)
                    and (t_next - self.t_select >= self.select_every - 1e-12 or not self.mask[target]
                         or max(map(abs, delta)) <= 1e-12)):
                break  # a selection is due then: the target may change
            step = self.max_rate * max(t_next - t_prev, 0.0)
            moved = self._step_toward(u, target, delta, step)
            if 0.0 not in u:
                moves[(u, target, step)] = moved
            points.append(moved)
            u, t_prev = moved, t_next
        self._moves = moves
        if moves or u != self._u:  # (standing at the target, the point stays mapped)
            self.space.map_ahead(points)

    def _target_point(self):
        return None if self.target is None else self.X[self.target]

    def _retreat(self, t) -> None:
        self._moments = None
        self.target = self._best_index()
        self._selected_for = None  # the target is not eq 80's: the next selection computes it again
        self.t_select = t

    def observe(self, t: float, p_c, J_inst: float) -> None:
        """RGP-C update with J_inst measured at p_c (SI) at time t, then
        reduction (eqs 81-83) and the convergence test (eqs 84-86)."""
        accepted = self._accept(t, p_c, J_inst)
        if accepted is None:
            return
        t, J, u, _ = accepted
        if self.average_window is not None:
            u, J = self._average(t, u, J)
            if u is None:
                return
        if self.n_observations == 0 and self.prior_mean is None:
            self.filter.set_prior_mean(J)
        self.n_observations += 1
        self._moments = None
        self.filter.update(u, J, t)
        if self._window is not None:
            self._window.append((t, u, J))
            if t - self.t_first >= self.hyper_window:
                self._fit_hyperparameters()
        if self._window is None:  # reduce and test convergence only with the final hyperparameters
            self._reduce()
            self._check_convergence(t)

    def _average(self, t, u, J):
        """Add a sample to the open average_window block; (mean u, mean J)
        when the block is complete, else (None, None).  A sample at t stands
        for the interval before it, so a block opens at the end of the
        previous one (the first at t_first - dt) and closes with the first
        sample at or after average_window later: blocks of an index sampled
        every dt hold average_window / dt samples each."""
        if self._block is None:
            start = self.t_first - self.dt if self._t_block_end is None else self._t_block_end
            self._block = [start, 0, (0.0,) * len(u), 0.0]
        blk = self._block
        blk[1] += 1
        blk[2] = tuple(map(operator.add, blk[2], u))
        blk[3] += J
        if t - blk[0] < self.average_window - 1e-9 * max(1.0, abs(t)):
            return None, None
        self._block = None
        self._t_block_end = t
        return np.array(blk[2]) / blk[1], blk[3] / blk[1]

    def _fit_hyperparameters(self):
        ts = np.array([w[0] for w in self._window])
        U = np.array([w[1] for w in self._window])
        y = np.array([w[2] for w in self._window])
        fit = fit_hyperparameters(U, y, self.length_scale, self.signal_var, self.noise_var,
                                  times=None if self.white_noise else ts, tau=self.tau,
                                  max_points=self.hyper_max_points)
        self.hyper = fit
        log.info("RGP hyperparameters from %d points: length_scale = %s, signal_var = %.4g, noise_var = %.4g",
                 y.size, np.array2string(fit["length_scale"], precision=4), fit["signal_var"], fit["noise_var"])
        prior = fit["mean"] if self.prior_mean is None else self.prior_mean
        self.filter = self._make_filter(prior, fit["length_scale"], fit["signal_var"], fit["noise_var"])
        self.filter.reset()
        self._selected_for = None  # a new posterior
        for t, u, J in self._window:
            self.filter.update(u, J, t)
        self._window = None

    def _reduce(self) -> None:
        """Eqs 81-83: reject basis vector i when its error bar lies entirely
        on the wrong side of the perceived optimum's; never the optimum."""
        mu = self.filter.mean
        sd = np.sqrt(np.clip(np.diag(self.filter.kf.P), 0.0, None))
        b = self._best_index()
        upper = mu + self.k_conf * sd   # eq 81
        lower = mu - self.k_conf * sd   # eq 82
        if self.sense == "max":
            reject = upper <= lower[b]   # eq 83
        else:
            reject = lower >= upper[b]
        self._leave_out(reject, b)

    def _check_convergence(self, t) -> None:
        if t - self.t_first < self.min_time:
            return
        if self.flatness() <= self.eps_R:
            self._converge(t)
            log.info("RGP%s converged at t = %.3f s: %s; reduced space %.1f %% of %d basis vectors",
                     "" if self.white_noise else "-C", t,
                     ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.names, self.best())),
                     100.0 * self.mask.mean(), self.s)

    def optimum_moments(self, method: str = "mc"):
        """(E, var) of the optimum of the latent function over the reduced
        space, eqs 89-90.

        method "mc": Monte Carlo over the full posterior N(kf.x, kf.P)
        restricted to the reduced space (n_draws draws, seeded); method
        "independent": the product of the marginal CDFs (eq 88)."""
        self._require_reset()
        if method not in ("mc", "independent"):
            raise ValueError(f"method: expected 'mc' or 'independent', got {method!r}")
        idx = np.flatnonzero(self.mask)
        mu = self.filter.mean[idx]
        if method == "independent":
            return optimum_moments_independent(mu, np.diag(self.filter.kf.P)[idx], self.sense)
        if self._moments is None:
            cov = self.filter.kf.P[np.ix_(idx, idx)]
            self._moments = optimum_moments_mc(mu, cov, self.sense, self.n_draws, self._rng)
        return self._moments

    def optimum_variance(self) -> float:
        """var[max (or min) J] over the reduced space, eq 90 (Monte Carlo
        over the full posterior)."""
        return self.optimum_moments("mc")[1]
