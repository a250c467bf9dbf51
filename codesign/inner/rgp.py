"""Recursive-Gaussian-process adaptation with colored noise, RGP-C (section 4.4).

Pieces and the equations they implement:

- :func:`se_kernel` - squared-exponential covariance over the scaled
  (unit-cube) controller space.
- :class:`RGPCFilter` - the recursive GP over s basis vectors X (Huber), with
  a filterpy ``KalmanFilter`` as the state container (``kf.x`` the posterior
  mean of the latent function at X, ``kf.P`` its covariance).  Inference eqs
  63-65; the colored-noise update by measurement differencing eqs 69-79
  (Bryson and Henrikson); ``white_noise=True`` is Huber's plain RGP, eqs
  66-68.  Each update is a rank-one O(s^2) correction for a scalar
  measurement instead of filterpy's O(s^3) Joseph-form update.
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

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.linalg.lapack
import scipy.optimize
import scipy.special
from filterpy.kalman import KalmanFilter

from .base import (DEFAULT_MEMORY_LIMIT, check_observation, ParameterSpace, check_memory, check_points_per_dim, check_positive,
                   check_sense, flatness, regular_grid, GuardedGrid)

__all__ = ["se_kernel", "RGPCFilter", "RGPAdapter", "optimum_moments_mc", "optimum_moments_independent",
           "fit_hyperparameters"]

log = logging.getLogger(__name__)

_dpotrs = scipy.linalg.lapack.dpotrs  # Cholesky solve
_dger = scipy.linalg.blas.dger        # in-place rank-one update A += alpha x y^T


def se_kernel(A, B, length_scale, signal_var):
    """Squared-exponential covariance k(a, b) = signal_var exp(-0.5 sum((a_i - b_i) / l_i)^2).

    Parameters
    ----------
    A : ndarray, shape (n, d)
    B : ndarray, shape (m, d)
    length_scale : float or ndarray, shape (d,)
        Length scales l_i in the units of A and B (scaled units here).
    signal_var : float
        Signal variance, units of J squared.

    Returns
    -------
    ndarray, shape (n, m)
    """
    A = np.atleast_2d(A) / length_scale
    B = np.atleast_2d(B) / length_scale
    d2 = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
    np.maximum(d2, 0.0, out=d2)
    return signal_var * np.exp(-0.5 * d2)


def _length_scales(value, d, name="length_scale"):
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size not in (1, d):
        raise ValueError(f"{name}: expected a number or {d} numbers, got {np.asarray(value).tolist()}")
    for v in arr:
        check_positive(name, v)
    return np.broadcast_to(arr, (d,)).copy()


def _cholesky(K, jitter, what="K(X,X)"):
    """Lower Cholesky factor of K + j I with escalating jitter j (x10 up to
    1e-2 of the mean diagonal)."""
    scale = float(np.mean(np.diag(K)))
    j = jitter * scale
    while True:
        try:
            return scipy.linalg.cholesky(K + j * np.eye(K.shape[0]), lower=True), j
        except np.linalg.LinAlgError:
            j *= 10.0
            if j > 1e-2 * scale:
                raise ValueError(f"jitter: {what} is not positive definite even with jitter {j / 10:g}; "
                                 f"increase jitter, or use fewer basis points or shorter length scales") from None


class RGPCFilter:
    """Recursive GP over fixed basis vectors with colored (AR(1)) measurement noise.

    Parameters
    ----------
    X : ndarray, shape (s, d)
        Basis vectors (scaled units).
    length_scale : float or array_like, shape (d,)
        SE length scales, scaled units (default 0.2).
    signal_var : float
        SE signal variance, J^2 (default 1.0).
    noise_var : float
        Stationary variance of the measurement noise n_k, J^2 (default 0.01).
    tau : float
        Colored-noise time constant, s (default 1.0); psi = exp(-h / tau).
    dt : float
        Nominal sample time, s, used when no time is passed to :meth:`update`.
    prior_mean : float
        Constant prior mean m of the latent function, J (default 0.0).  The
        filter works with f - m throughout (eqs 64 and 78 use the residual
        from the prior mean).
    white_noise : bool
        True: Huber's plain RGP (h = J_k, R = noise_var + B_k, y_k taken
        about the prior mean).
        False (default): RGP-C measurement differencing (eqs 73-79).
    jitter : float
        Relative diagonal jitter added to K(X,X) before its Cholesky
        factorisation (default 1e-8 of the mean diagonal; escalated x10 on failure).
    memory_limit : float
        Refuse s whose s x s float64 covariance exceeds this many bytes
        (default 2 GiB).
    symmetrize_every : int
        Replace P by (P + P^T) / 2 every this many updates (default 100; 0
        never).  The rank-one correction itself is exactly symmetric, so
        this only matters for a P set from outside; the prior is
        symmetrised at reset().

    Attributes
    ----------
    kf : filterpy.kalman.KalmanFilter
        State container: ``kf.x`` (s, 1) posterior mean of f at X, ``kf.P``
        (s, s) its covariance; after each update also ``kf.H`` (the h used),
        ``kf.R``, ``kf.z``, ``kf.y`` (innovation), ``kf.S``, ``kf.SI``,
        ``kf.K`` (gain), as filterpy's own update leaves them.  F = I and
        Q = 0 (a scalar): the latent function is static (eq 69).  kf.x_post,
        kf.P_post, kf.x_prior and kf.P_prior are not maintained (None).
    psi : float
        The AR(1) coefficient used in the last update.
    n_updates : int
    """

    def __init__(self, X, length_scale=0.2, signal_var=1.0, noise_var=0.01, tau=1.0, dt=0.025,
                 prior_mean=0.0, white_noise=False, jitter=1e-8, memory_limit=DEFAULT_MEMORY_LIMIT,
                 symmetrize_every=100):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2 or X.shape[0] < 1 or not np.all(np.isfinite(X)):
            raise ValueError(f"X: expected a finite (s, d) array of basis vectors, got shape {X.shape}")
        self.memory_limit = check_positive("memory_limit", memory_limit)
        check_memory(X.shape[0], self.memory_limit, "X")
        self.X = X
        self.length_scale = _length_scales(length_scale, X.shape[1])
        self.signal_var = check_positive("signal_var", signal_var)
        self.noise_var = check_positive("noise_var", noise_var)
        self.tau = check_positive("tau", tau)
        self.dt = check_positive("dt", dt)
        if prior_mean is None or not math.isfinite(float(prior_mean)):
            raise ValueError(f"prior_mean: expected a finite number, got {prior_mean!r}")
        self.prior_mean = float(prior_mean)
        self.white_noise = bool(white_noise)
        self.jitter = check_positive("jitter", jitter)
        if isinstance(symmetrize_every, bool) or int(symmetrize_every) != symmetrize_every or symmetrize_every < 0:
            raise ValueError(f"symmetrize_every: expected an integer >= 0, got {symmetrize_every!r}")
        self.symmetrize_every = int(symmetrize_every)
        self.kf = None
        self.L = None  # Cholesky factor of K(X,X) + jitter I, made at the first reset()

    @property
    def s(self) -> int:
        """Number of basis vectors."""
        return self.X.shape[0]

    def set_prior_mean(self, m: float) -> None:
        """Change the constant prior mean before the first update (kf.x = m)."""
        self._require_reset()
        if self.n_updates:
            raise RuntimeError("prior_mean can only change before the first update")
        if not math.isfinite(float(m)):
            raise ValueError(f"prior_mean: expected a finite number, got {m!r}")
        self.prior_mean = float(m)
        self.kf.x[:] = self.prior_mean

    def reset(self) -> None:
        """Prior: kf.x = m, kf.P = K(X,X); forget the previous measurement."""
        s = self.s
        self.kf = None  # release the previous state before allocating the new one
        K = se_kernel(self.X, self.X, self.length_scale, self.signal_var)
        if self.L is None:  # depends on the configuration only: factorise once
            self.L, self.jitter_used = _cholesky(K, self.jitter)
        kf = KalmanFilter(dim_x=s, dim_z=1)
        kf.x = np.full((s, 1), self.prior_mean)
        K += K.T  # exactly symmetric prior covariance
        K *= 0.5
        kf.P = K
        # static latent function (eq 69): F = I, Q = 0.  F shares filterpy's identity (never written)
        # and Q is a scalar zero that filterpy's predict() broadcasts: two s x s arrays fewer
        kf.F = kf._I
        kf.Q = 0.0
        kf.P_prior = kf.P_post = None  # not maintained by the fast update (two s x s arrays fewer)
        kf.x_prior = kf.x_post = None
        self.kf = kf
        self.n_updates = 0
        self.psi = 0.0
        self._prev = None  # (t, y, J, B) of the previous measurement

    # -- inference (eqs 63-65) -------------------------------------------
    def interpolate(self, u):
        """J = k(u, X) K(X,X)^-1 (eq 63) by a Cholesky solve, and
        B = k(u, u) - J k(X, u), the variance f(u) keeps given f(X).

        Parameters
        ----------
        u : array_like, shape (d,)
            Query point, scaled units.

        Returns
        -------
        J : ndarray, shape (s,)
        B : float (>= 0)
        """
        u = np.asarray(u, dtype=float).reshape(1, -1)
        kx = se_kernel(self.X, u, self.length_scale, self.signal_var)[:, 0]
        J, info = _dpotrs(self.L, kx, lower=1)  # K^-1 k(X, u) from the Cholesky factor
        B = self.signal_var - float(J @ kx)
        return J, max(B, 0.0)

    def predict(self, u):
        """Posterior mean and variance of f(u): eqs 64 and 65,
        mu_p = m + J (mu - m), C_p = B + J C J^T."""
        self._require_reset()
        J, B = self.interpolate(u)
        x = self.kf.x[:, 0]
        mean = self.prior_mean + float(J @ (x - self.prior_mean))          # eq 64
        var = B + float(J @ self.kf.P @ J)                                  # eq 65
        return mean, var

    @property
    def mean(self) -> np.ndarray:
        """Posterior mean at the basis vectors, shape (s,) (a view of kf.x)."""
        self._require_reset()
        return self.kf.x[:, 0]

    @property
    def variance(self) -> np.ndarray:
        """Posterior variance at the basis vectors, shape (s,)."""
        self._require_reset()
        return np.diag(self.kf.P).copy()

    def _require_reset(self):
        if self.kf is None:
            raise RuntimeError("call reset() before using the filter")

    # -- update -------------------------------------------------------------
    def update_scalar(self, z: float, h, R: float) -> None:
        """Kalman update of (kf.x, kf.P) by one scalar measurement z = h x + v,
        var v = R, as a rank-one O(s^2) correction.

        Same result as ``KalmanFilter.update(z, R=R, H=h[None, :])``
        (eqs 77-79, or 66-68 with h = J_k), whose Joseph form costs O(s^3).
        """
        self._require_reset()
        kf = self.kf
        h = np.asarray(h, dtype=float).ravel()
        if h.shape != (self.s,):
            raise ValueError(f"h: expected {self.s} values, got shape {h.shape}")
        if not (kf.P.flags.c_contiguous and kf.P.dtype == np.float64):
            kf.P = np.ascontiguousarray(kf.P, dtype=np.float64)
        if kf.x.shape != (self.s, 1) or kf.x.dtype != np.float64:
            kf.x = np.asarray(kf.x, dtype=np.float64).reshape(self.s, 1).copy()
        P = kf.P
        x = kf.x
        # P h^T
        PhT = P @ h
        # S = h P h^T + R
        S = float(h @ PhT) + float(R)
        if not S > 0:
            raise FloatingPointError(f"innovation variance S = {S:g} is not positive; check noise_var and jitter")
        # G = P h^T / S
        G = PhT / S
        # y = z - h x
        innovation = float(z) - float(h @ x[:, 0])
        # x = x + G y
        x[:, 0] += G * innovation
        # P = P - G (h P) = P - w w^T with w = P h^T / sqrt(S)   (h P = (P h^T)^T, P symmetric):
        # one in-place BLAS rank-one update; -w_i w_j == -w_j w_i exactly, so a symmetric P stays
        # symmetric bit for bit
        w = PhT / math.sqrt(S)
        _dger(-1.0, w, w, a=P.T, overwrite_a=True)  # P.T is P's Fortran-ordered view: updated in place
        self.n_updates += 1
        # symmetrise (guards against a P set from outside that is not exactly symmetric)
        if self.symmetrize_every and self.n_updates % self.symmetrize_every == 0:
            P += P.T
            P *= 0.5
        kf.H = h[None, :]
        kf.R = np.array([[float(R)]])
        kf.z = np.array([[float(z)]])
        kf.y = np.array([[innovation]])
        kf.S = np.array([[S]])
        kf.SI = np.array([[1.0 / S]])
        kf.K = G[:, None]
        kf._log_likelihood = kf._likelihood = kf._mahalanobis = None  # recomputed lazily by filterpy

    def measurement(self, t, u, y):
        """The (z, h, R) of the update for the measurement y at u and time t,
        without applying it.

        RGP (white_noise, or the first measurement of RGP-C)::

            z = y_k - m (1 - J_k 1),       h = J_k,     R = noise_var + B_k

        RGP-C (eqs 73-79), psi = exp(-(t_k - t_(k-1)) / tau)::

            y'  = (y_k - m) - psi (y_(k-1) - m)
            h'  = J_k - psi J_(k-1)
            R'  = sigma_w^2 + B_k + psi^2 B_(k-1),   sigma_w^2 = noise_var (1 - psi^2)
            z   = y' + m h' 1                       (so that z - h' x = y' - h' (x - m))

        Returns
        -------
        z, h, R, psi, J, B
        """
        self._require_reset()
        J, B = self.interpolate(u)
        m = self.prior_mean
        if self.white_noise or self._prev is None:
            return y - m + m * J.sum(), J, self.noise_var + B, 0.0, J, B
        t_prev, y_prev, J_prev, B_prev = self._prev
        h_t = (t - t_prev) if t is not None else self.dt
        if not h_t > 0:
            raise ValueError(f"t: measurements must move forward in time, got {t!r} after {t_prev:g}")
        psi = math.exp(-h_t / self.tau)
        y_diff = (y - m) - psi * (y_prev - m)                  # eq 73 about the prior mean
        h_diff = J - psi * J_prev                              # H'_k = J_k - psi J_(k-1)  (F = I)
        R = self.noise_var * (1.0 - psi * psi) + B + psi * psi * B_prev
        return y_diff + m * h_diff.sum(), h_diff, R, psi, J, B

    def update(self, u, y, t=None) -> None:
        """Fold in the measurement y of f at u (scaled) taken at time t (s;
        None: dt after the previous one)."""
        y = float(y)
        if not math.isfinite(y):
            raise ValueError(f"y: measurement must be finite, got {y!r}")
        if t is None:
            t = 0.0 if self._prev is None else self._prev[0] + self.dt
        z, h, R, psi, J, B = self.measurement(t, u, y)
        self.update_scalar(z, h, R)
        self.psi = psi
        self._prev = (float(t), y, J, B)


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
        K = se_kernel(U, U, ell, sf2) + sn2 * noise_shape + 1e-10 * sf2 * np.eye(n)
        try:
            L = np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            return 1e25
        a = scipy.linalg.cho_solve((L, True), r)
        return 0.5 * float(r @ a) + float(np.log(np.diag(L)).sum()) + 0.5 * n * math.log(2 * math.pi)

    lb = [math.log(bounds_length[0])] * d + [math.log(1e-4 * vy), math.log(1e-6 * vy)]
    ub = [math.log(bounds_length[1])] * d + [math.log(1e3 * vy), math.log(10.0 * vy)]
    x0 = np.r_[np.log(_length_scales(length_scale, d)), math.log(signal_var), math.log(noise_var)]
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

class RGPAdapter(GuardedGrid):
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
    names : sequence of str
    lower, upper : array_like, shape (d,)
        Bounds, SI.
    sense : {"min", "max"}
    dt : float
        Nominal sample time, s.
    points_per_dim : int or sequence of int
        Grid points per parameter (default 21).  s = prod(points) must keep
        one s x s float64 covariance under ``memory_limit``.
    length_scale : float or sequence
        SE length scales, scaled units (default 0.2).
    signal_var : float
        SE signal variance, J^2 (default 1.0).
    noise_var : float
        Stationary variance of the noise on J_inst, J^2 (default 0.01).
    tau : float
        Colored-noise time constant, s (default 1.0); psi = exp(-dt / tau).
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
    guard_hold : float or None
        After :meth:`avoid`, seconds of heading for the perceived optimum
        before eq 80 selects again and before another avoid counts
        (default: select_every).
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
                 guard_hold=None, jitter=1e-8, log_scale=(), memory_limit=DEFAULT_MEMORY_LIMIT):
        self.space = ParameterSpace(names, lower, upper, log_scale)
        self.names = self.space.names
        d = self.space.d
        self.sense = check_sense(sense)
        self.dt = check_positive("dt", dt)
        self.memory_limit = check_positive("memory_limit", memory_limit)
        self.points_per_dim = check_points_per_dim(points_per_dim, d, self.memory_limit)
        self.length_scale = _length_scales(length_scale, d)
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
        self.X = regular_grid(self.points_per_dim, d)
        self.filter = None
        self.hyper = None
        self.converged = False

    # -- helpers ---------------------------------------------------------
    @property
    def s(self) -> int:
        return self.X.shape[0]

    @property
    def basis(self) -> np.ndarray:
        """Basis vectors in SI units, shape (s, d)."""
        return self.space.from_unit(self.X)

    @property
    def reduced_mask(self) -> np.ndarray:
        """Boolean mask over the basis vectors: the reduced space C(k) (None before reset)."""
        return None if self.filter is None else self.mask.copy()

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

    def _require_reset(self):
        if self.filter is None:
            raise RuntimeError("call reset(p0) before using the adapter")

    def _make_filter(self, prior_mean, length_scale=None, signal_var=None, noise_var=None):
        filt = RGPCFilter(self.X, self.length_scale if length_scale is None else length_scale,
                          self.signal_var if signal_var is None else signal_var,
                          self.noise_var if noise_var is None else noise_var,
                          self.tau, self.dt, prior_mean, self.white_noise, self.jitter, self.memory_limit)
        filt.reset()
        return filt

    # -- state -------------------------------------------------------------
    def reset(self, p0) -> None:
        """Start commanding p0 (SI); prior GP, full design space."""
        self.p_c = self.space.check_point(p0)
        self.u_c = self.space.to_unit(self.p_c)
        if self.filter is None or self.hyper is not None:  # the configured filter (its Cholesky factor is reused)
            self.filter = RGPCFilter(self.X, self.length_scale, self.signal_var, self.noise_var, self.tau,
                                     self.dt, 0.0, self.white_noise, self.jitter, self.memory_limit)
        self.filter.prior_mean = 0.0 if self.prior_mean is None else self.prior_mean
        self.filter.reset()
        self.mask = np.ones(self.s, dtype=bool)
        self.target = None
        self.t_select = None
        self.t_propose = None
        self.t_first = None
        self.t_last = None
        self.converged = False
        self.t_converged = None
        self.hyper = None  # fitted hyperparameters, if hyper_window
        self._window = [] if self.hyper_window is not None else None
        self._t_block_end = None
        self._block = None  # [t_start, n, sum of u, sum of J] of the open average_window block
        self.n_observations = 0  # observations the filter has seen (blocks, with average_window)
        self.guard_events = 0
        self.t_avoid = None
        self._moments = None
        self._rng = np.random.default_rng(self.seed)

    def _best_index(self) -> int:
        idx = np.flatnonzero(self.mask)
        mu = self.filter.mean[idx]
        return int(idx[np.argmin(mu) if self.sense == "min" else np.argmax(mu)])

    def _select(self, t) -> None:
        """Eq 80 over the reduced space: argmax sigma^2(p) exp(-K_sel d(p, p_c)^2),
        with p_c the present commanded point."""
        idx = np.flatnonzero(self.mask)
        var = np.diag(self.filter.kf.P)[idx]
        d2 = ((self.X[idx] - self.u_c) ** 2).sum(axis=1)
        score = var * np.exp(-self.K_sel * d2)
        self.target = int(idx[np.argmax(score)])
        self.t_select = t

    # -- adapter interface ------------------------------------------------
    def propose(self, t: float) -> np.ndarray:
        """Move the commanded parameters toward the eq-80 target at most
        max_rate x elapsed time; best() once converged."""
        self._require_reset()
        t = float(t)
        if self.converged:
            self.p_c = self.best()
            self.u_c = self.space.to_unit(self.p_c)
            return self.p_c.copy()
        elapsed = 0.0 if self.t_propose is None else max(t - self.t_propose, 0.0)
        self.t_propose = t
        if not self.retreating(t) and (self.target is None or t - self.t_select >= self.select_every - 1e-12
                                       or not self.mask[self.target]
                                       or float(np.abs(self.u_c - self.X[self.target]).max()) <= 1e-12):
            self._select(t)
        delta = self.X[self.target] - self.u_c
        dist = float(np.linalg.norm(delta))
        step = self.max_rate * elapsed
        self.u_c = self.X[self.target].copy() if dist <= step else self.u_c + delta * (step / dist)
        self.u_c = np.clip(self.u_c, 0.0, 1.0)
        self.p_c = self.space.from_unit(self.u_c)
        return self.p_c.copy()

    def _target_point(self):
        return None if self.target is None else self.X[self.target]

    def _retreat(self, t) -> None:
        self._moments = None
        self.target = self._best_index()
        self.t_select = t

    def observe(self, t: float, p_c, J_inst: float) -> None:
        """RGP-C update with J_inst measured at p_c (SI) at time t, then
        reduction (eqs 81-83) and the convergence test (eqs 84-86)."""
        self._require_reset()
        t, J = check_observation(t, J_inst, self.t_last)
        if self.converged:
            return
        u = self.space.to_unit(self.space.check_point(p_c, "p_c", clip=True))
        if self.t_first is None:
            self.t_first = t
        self.t_last = t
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
            self._block = [start, 0, np.zeros_like(u), 0.0]
        blk = self._block
        blk[1] += 1
        blk[2] += u
        blk[3] += J
        if t - blk[0] < self.average_window - 1e-9 * max(1.0, abs(t)):
            return None, None
        self._block = None
        self._t_block_end = t
        return blk[2] / blk[1], blk[3] / blk[1]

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
        reject[b] = False
        if np.any(reject & self.mask):
            self.mask &= ~reject

    def flatness(self) -> float:
        """Eq 84 over the reduced space (eqs 85, 86)."""
        self._require_reset()
        return flatness(self.filter.mean[self.mask], self.flatness_scale)

    def _check_convergence(self, t) -> None:
        if t - self.t_first < self.min_time:
            return
        if self.flatness() <= self.eps_R:
            self.converged = True
            self.t_converged = t
            log.info("RGP%s converged at t = %.3f s: %s; reduced space %.1f %% of %d basis vectors",
                     "" if self.white_noise else "-C", t,
                     ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.names, self.best())),
                     100.0 * self.mask.mean(), self.s)

    def best(self) -> np.ndarray:
        """Basis vector of the best posterior mean over the reduced space, SI
        (p0 before any observation)."""
        self._require_reset()
        if self.filter.n_updates == 0:
            return self.p_c.copy()
        return self.space.from_unit(self.X[self._best_index()])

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

    def optimum_expectation(self) -> float:
        """E[max (or min) J] over the reduced space, eq 89 (Monte Carlo)."""
        return self.optimum_moments("mc")[0]

    def optimum_variance(self) -> float:
        """var[max (or min) J] over the reduced space, eq 90 (Monte Carlo
        over the full posterior)."""
        return self.optimum_moments("mc")[1]
