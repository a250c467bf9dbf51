"""The recursive Gaussian process with colored noise of RGP-C (section 4.4,
eqs 63-79), over a fixed set of basis vectors X (Huber).

:class:`RGPCFilter` keeps its state in a filterpy ``KalmanFilter``
(``kf.x`` the posterior mean of the latent function at X, ``kf.P`` its
covariance).  Inference eqs 63-65; the colored-noise update by measurement
differencing eqs 69-79 (Bryson and Henrikson); ``white_noise=True`` is
Huber's plain RGP, eqs 66-68.  Two forms of the same update
(``kalman_update``): "rank_one" (default), a rank-one O(s^2) correction
for the scalar measurement, and "filterpy", filterpy's own
``predict``/``update`` (Joseph form, O(s^3)), the reference the tests hold
the rank-one form to.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.linalg.lapack

from ..kernels import se_kernel
from .base import DEFAULT_MEMORY_LIMIT, check_length_scales, check_memory, check_positive

__all__ = ["RGPCFilter", "KALMAN_UPDATES", "check_kalman_update", "check_outlier_z"]

_dpotrs = scipy.linalg.lapack.dpotrs  # Cholesky solve
_dger = scipy.linalg.blas.dger        # in-place rank-one update A += alpha x y^T

#: The forms of the Kalman update of :class:`RGPCFilter` (its ``kalman_update`` setting).
KALMAN_UPDATES = ("rank_one", "filterpy")


def check_outlier_z(value):
    """The outlier_z setting: a z-score > 0, or None for off (None or 0)."""
    return None if value is None else (check_positive("outlier_z", value, allow_zero=True) or None)


def check_kalman_update(value) -> str:
    """value when it is one of :data:`KALMAN_UPDATES`, else a ValueError naming the setting."""
    if value not in KALMAN_UPDATES:
        raise ValueError(f"kalman_update: expected one of {', '.join(map(repr, KALMAN_UPDATES))}, got {value!r}")
    return value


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


#: The priors of the configurations this process used last: (basis, length scales, signal variance,
#: jitter) -> (K(X,X) made exactly symmetric; the Cholesky factor of K(X,X) + jitter, both read-only; the
#: jitter used).  Every adaptive episode builds a new filter over the same basis, and these cost tens of
#: milliseconds for 625 basis vectors.
_PRIORS = {}
PRIORS_KEPT = 2


def _prior(X, length_scale, signal_var, jitter):
    key = (X.shape, X.tobytes(), tuple(length_scale.tolist()), signal_var, jitter)
    prior = _PRIORS.get(key)
    if prior is None:
        K = se_kernel(X, X, length_scale=length_scale, signal_var=signal_var)
        L, jitter_used = _cholesky(K, jitter)
        K += K.T  # exactly symmetric prior covariance
        K *= 0.5
        K.flags.writeable = L.flags.writeable = False  # shared by the filters of these settings
        while len(_PRIORS) >= PRIORS_KEPT:
            del _PRIORS[next(iter(_PRIORS))]  # the oldest
        prior = _PRIORS[key] = (K, L, jitter_used)
    return prior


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
        With the rank-one update, replace P by (P + P^T) / 2 every this many
        updates (default 100; 0 never).  The rank-one correction is
        symmetric up to the BLAS's rounding (exactly, where it computes
        every element alike; OpenBLAS 0.3.30 on x86-64 leaves a rounding
        asymmetry for most s), and a P set from outside may not be; the
        prior is symmetrised at reset().
    kalman_update : {"rank_one", "filterpy"}
        The form of each update (default "rank_one"): the rank-one O(s^2)
        correction of :meth:`update_scalar`, or filterpy's own
        ``KalmanFilter.predict`` and ``update`` (Joseph form, O(s^3), with
        filterpy's copies of the prior and posterior), the reference form.
    response_lag : float
        Time constant T of the plant's response of the index to a parameter
        change, s (default 0: immediate).  With T > 0 a measurement is
        attributed to the recent path of the parameters, not to the present
        point: y_k = g_k x + n_k with g_k the first-order low-pass of the
        rows J of eq 63 along the path, g_k = a g_(k-1) + (1 - a) J_k,
        a = exp(-h / T) (and B likewise), in place of J_k in eqs 66 and
        73-79.  Exact for an index that follows f(p) through a first-order
        lag (a static map, then the lag); after a dwell of several T at one
        point, g_k is that point's row again.
    outlier_z : float or None
        Robust update (default None or 0: off).  A measurement whose
        residual from the posterior, r = y_k - mu_p(u_k) (eq 64), lies more
        than outlier_z predictive standard deviations from it,
        z = |r| / sqrt(C_p + noise_var) > outlier_z (eq 65 plus the noise),
        has its R inflated by (z / outlier_z)^2, so its pull on the
        posterior falls as 1 / z: a plant disturbed away from what p_c
        gives (a transient set off elsewhere) does not rewrite f where the
        filter already knows it.  For RGP-C the larger z of y_k and
        y_(k-1) counts, as both enter the differenced measurement.  Where
        the filter knows little (C_p near signal_var), real structure of f
        gives small z and is taken in full.  It mutes a real danger signal
        as much: a plant that degrades steadily as the parameters approach
        a failure boundary looks like a disturbance too (docs/inner.md).

    Attributes
    ----------
    kf : filterpy.kalman.KalmanFilter
        State: ``kf.x`` (s, 1) posterior mean of f at X, ``kf.P`` (s, s)
        its covariance; after each update also ``kf.H`` (the h used),
        ``kf.R``, ``kf.z``, ``kf.y`` (innovation), ``kf.S``, ``kf.SI``,
        ``kf.K`` (gain), with either update form.  F = 1 and Q = 0, as
        scalars filterpy's predict() broadcasts: the latent function is
        static (eq 69).  kf.x_prior, kf.P_prior, kf.x_post and kf.P_post,
        and filterpy's kf.log_likelihood, kf.likelihood and kf.mahalanobis,
        are filterpy's own update's: kept with kalman_update = "filterpy"
        only (None, or filterpy's initial values, with "rank_one").
    psi : float
        The AR(1) coefficient used in the last update.
    n_updates : int
    """

    def __init__(self, X, length_scale=0.2, signal_var=1.0, noise_var=0.01, tau=1.0, dt=0.025,
                 prior_mean=0.0, white_noise=False, jitter=1e-8, memory_limit=DEFAULT_MEMORY_LIMIT,
                 symmetrize_every=100, kalman_update="rank_one", response_lag=0.0, outlier_z=None):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2 or X.shape[0] < 1 or not np.all(np.isfinite(X)):
            raise ValueError(f"X: expected a finite (s, d) array of basis vectors, got shape {X.shape}")
        self.memory_limit = check_positive("memory_limit", memory_limit)
        check_memory(X.shape[0], self.memory_limit, "X")
        self.X = X
        self.length_scale = check_length_scales(length_scale, X.shape[1])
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
        self.kalman_update = check_kalman_update(kalman_update)
        self.response_lag = check_positive("response_lag", response_lag, allow_zero=True)
        self.outlier_z = check_outlier_z(outlier_z)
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
        K, L, jitter_used = _prior(self.X, self.length_scale, self.signal_var, self.jitter)
        if self.L is None:  # depends on the configuration only: factorise once
            self.L, self.jitter_used = L, jitter_used
        from filterpy.kalman import KalmanFilter  # imported on first use: it costs seconds at start-up

        kf = KalmanFilter(dim_x=s, dim_z=1)
        kf.x = np.full((s, 1), self.prior_mean)
        kf.P = K.copy()
        # static latent function (eq 69): F = I, Q = 0, as scalars that filterpy's predict() broadcasts
        # (x = 1 x, P = 1 P 1 + 0): two s x s arrays fewer
        kf.F = np.float64(1.0)  # a numpy scalar: predict() takes F.T
        kf.Q = 0.0
        kf.P_prior = kf.P_post = None  # filterpy's copies: made by its own update only (two s x s arrays fewer)
        kf.x_prior = kf.x_post = None
        self.kf = kf
        self.n_updates = 0
        self.psi = 0.0
        self.z_score = 0.0  # |residual| / predictive sd of the last measurement (with outlier_z)
        self.R_inflation = 1.0  # the factor its R was multiplied by
        self.n_inflated = 0  # measurements whose R was inflated since reset()
        self._prev = None  # (t, y, J, B) of the previous measurement (J, B low-passed with response_lag)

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
        kx = se_kernel(self.X, u, length_scale=self.length_scale, signal_var=self.signal_var)[:, 0]
        J, info = _dpotrs(self.L, kx, lower=1)  # K^-1 k(X, u) from the Cholesky factor
        B = self.signal_var - float(J @ kx)
        return J, max(B, 0.0)

    def predict(self, u):
        """Posterior mean and variance of f(u): eqs 64 and 65,
        mu_p = m + J (mu - m), C_p = B + J C J^T."""
        self._require_reset()
        return self._posterior(*self.interpolate(u))

    def _posterior(self, J, B):
        """(mu_p, C_p) for the row J and its B (eqs 64, 65)."""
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

    def _measurement_row(self, h) -> np.ndarray:
        """h of a scalar measurement z = h x + v as a float vector of the basis size."""
        self._require_reset()
        h = np.asarray(h, dtype=float).ravel()
        if h.shape != (self.s,):
            raise ValueError(f"h: expected {self.s} values, got shape {h.shape}")
        return h

    @staticmethod
    def _check_innovation(S: float) -> None:
        if not S > 0:
            raise FloatingPointError(f"innovation variance S = {S:g} is not positive; check noise_var and jitter")

    # -- update -------------------------------------------------------------
    def update_scalar(self, z: float, h, R: float) -> None:
        """Kalman update of (kf.x, kf.P) by one scalar measurement z = h x + v,
        var v = R, as a rank-one O(s^2) correction.

        Same result as ``KalmanFilter.update(z, R=R, H=h[None, :])``
        (eqs 77-79, or 66-68 with h = J_k), whose Joseph form costs O(s^3).
        """
        h = self._measurement_row(h)
        kf = self.kf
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
        self._check_innovation(S)
        # G = P h^T / S
        G = PhT / S
        # y = z - h x
        innovation = float(z) - float(h @ x[:, 0])
        # x = x + G y
        x[:, 0] += G * innovation
        # P = P - G (h P) = P - w w^T with w = P h^T / sqrt(S)   (h P = (P h^T)^T, P symmetric):
        # one in-place BLAS rank-one update; -w_i w_j == -w_j w_i, so a symmetric P stays symmetric
        # (bit for bit where the BLAS rounds every element alike)
        w = PhT / math.sqrt(S)
        _dger(-1.0, w, w, a=P.T, overwrite_a=True)  # P.T is P's Fortran-ordered view: updated in place
        self.n_updates += 1
        # symmetrise (against rounding asymmetry, and a P set from outside that is not symmetric)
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

    def update_filterpy(self, z: float, h, R: float) -> None:
        """The same Kalman step as :meth:`update_scalar`, by filterpy's own
        ``KalmanFilter.predict`` (F = I, Q = 0: x and P unchanged) and
        ``update`` with the measurement model H = h, R (Joseph form, O(s^3))."""
        h = self._measurement_row(h)
        kf = self.kf
        kf.H = h[None, :]
        kf.R = np.array([[float(R)]])
        kf.predict()
        self._check_innovation(float(h @ kf.P @ h) + float(R))
        kf.update(np.array([[float(z)]]))
        self.n_updates += 1

    def measurement(self, t, u, y):
        """The (z, h, R) of the update for the measurement y at u and time t,
        without applying it.

        With ``response_lag`` T > 0, J and B below are the low-passed
        g_k = a g_(k-1) + (1 - a) J_k, a = exp(-(t_k - t_(k-1)) / T)
        (the first measurement after reset() takes J_k itself).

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
        if self._prev is None:
            return y - m + m * J.sum(), J, self.noise_var + B, 0.0, J, B
        t_prev, y_prev, J_prev, B_prev = self._prev
        h_t = (t - t_prev) if t is not None else self.dt
        if not h_t > 0:
            raise ValueError(f"t: measurements must move forward in time, got {t!r} after {t_prev:g}")
        if self.response_lag > 0:  # the index still answers the recent path: low-pass the rows along it
            a = math.exp(-h_t / self.response_lag)
            J = a * J_prev + (1.0 - a) * J
            B = a * B_prev + (1.0 - a) * B
        if self.white_noise:
            return y - m + m * J.sum(), J, self.noise_var + B, 0.0, J, B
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
        if self.outlier_z is not None:
            mean, var = self._posterior(J, B)
            z_score = abs(y - mean) / math.sqrt(var + self.noise_var)
            # the differenced measurement holds y_(k-1) too: the larger of the two z counts
            worst = z_score if self.white_noise else max(z_score, self.z_score)
            self.R_inflation = (worst / self.outlier_z) ** 2 if worst > self.outlier_z else 1.0
            if self.R_inflation > 1.0:
                R *= self.R_inflation
                self.n_inflated += 1
            self.z_score = z_score
        if self.kalman_update == "rank_one":
            self.update_scalar(z, h, R)
        else:
            self.update_filterpy(z, h, R)
        self.psi = psi
        self._prev = (float(t), y, J, B)
