"""Gaussian-process regression for the plant response surface (section 3.2.1).

The GP of the outer loop maps unit-cube plant designs to the integral
performance index J.  It uses the ARD squared-exponential covariance of
eq 40, the posterior mean and variance of eqs 42-43, and -- since each
episode reports the variance of its own J (eq 90, which the dissertation
substitutes for sigma_noise^2 in eqs 42-43) -- a per-observation noise
variance on the diagonal of K_x, optionally plus one fitted homoscedastic
floor.  Hyperparameters are fitted by maximum marginal likelihood.
"""
from __future__ import annotations

import logging
import math

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.linalg.lapack import dtrtri
from scipy.optimize import minimize

from ..bounds import positive_interval
from ..kernels import se_kernel
from .fitmemo import fit_key, recall_or_fit

__all__ = ["GaussianProcess", "NOISE_MODES", "robust_cholesky", "negative_log_marginal_likelihood"]

log = logging.getLogger(__name__)

#: Accepted values of GaussianProcess(noise=...).
NOISE_MODES = ("given", "given+fitted", "fitted")

# Jitter ladder, as multiples of the mean diagonal of K_x (BoTorch/GPyTorch practice).
_JITTERS = (0.0,) + tuple(10.0 ** k for k in range(-12, -3))
# The marginal likelihood returned where K_x cannot be factorised: L-BFGS-B backs off.
_FAILED_NLL = 1e25


def robust_cholesky(K: np.ndarray):
    """Lower Cholesky factor of K with escalating jitter.

    Tries K, then K + j mean(diag K) I for j = 1e-12 ... 1e-4.

    Returns
    -------
    L : ndarray
    jitter : float
        The absolute jitter added to the diagonal.

    Raises
    ------
    numpy.linalg.LinAlgError
        When even the largest jitter fails.
    """
    scale = float(np.mean(np.diag(K))) if K.size else 1.0
    if not math.isfinite(scale) or scale <= 0.0:
        scale = 1.0
    eye = np.eye(K.shape[0])
    for j in _JITTERS:
        try:
            return np.linalg.cholesky(K + (j * scale) * eye), j * scale
        except np.linalg.LinAlgError:
            continue
    raise np.linalg.LinAlgError(
        f"K_x is not positive definite even with jitter {_JITTERS[-1]:g} x mean(diag): "
        "increase the noise floor (noise='given+fitted' and a larger lower noise_floor_bound) "
        "or remove duplicated inputs")


def negative_log_marginal_likelihood(theta, diff2, y, noise_var, fit_floor):
    """Negative log marginal likelihood of a zero-mean GP and its analytic gradient.

        nll = 1/2 y^T K^-1 y + 1/2 log det K + n/2 log 2 pi,   K = K_f + diag(noise_var + floor)
        d nll / d theta_j = 1/2 tr((K^-1 - a a^T) dK/dtheta_j),   a = K^-1 y

    Parameters
    ----------
    theta : ndarray
        [log alpha^2, log l_1 .. log l_d] and, with fit_floor, log floor.
    diff2 : ndarray, shape (n, n, d)
        Squared input differences per dimension.
    y : ndarray, shape (n,)
    noise_var : ndarray, shape (n,)
        Given per-point variances (same units as y squared).
    fit_floor : bool

    Returns
    -------
    nll : float
        1e25 where K cannot be factorised (L-BFGS-B then backs off).
    grad : ndarray, like theta
    """
    n, _, d = diff2.shape
    sf2 = math.exp(theta[0])
    inv_l2 = np.exp(-2.0 * theta[1:1 + d])
    floor = math.exp(theta[-1]) if fit_floor else 0.0
    scaled = diff2 * inv_l2
    Kf = sf2 * np.exp(-0.5 * scaled.sum(-1))  # eq 40
    try:
        L, _ = robust_cholesky(Kf + np.diag(noise_var + floor))
    except np.linalg.LinAlgError:
        return _FAILED_NLL, np.zeros_like(theta)
    a = cho_solve((L, True), y)
    nll = 0.5 * y @ a + np.log(np.diag(L)).sum() + 0.5 * n * math.log(2 * math.pi)
    # K^-1 = L^-T L^-1 by LAPACK's triangular inverse (solves against the identity are far
    # slower with a threaded BLAS on busy cores)
    L_inv, info = dtrtri(L, lower=1)
    if info != 0:
        return _FAILED_NLL, np.zeros_like(theta)
    W = L_inv.T @ L_inv - np.outer(a, a)
    grad = np.empty_like(theta, dtype=float)
    grad[0] = 0.5 * np.sum(W * Kf)  # dK/dlog alpha^2 = K_f
    grad[1:1 + d] = 0.5 * np.einsum("ij,ijk->k", W * Kf, scaled)  # dK/dlog l_k = K_f (x_k - x'_k)^2 / l_k^2
    if fit_floor:
        grad[-1] = 0.5 * floor * np.trace(W)
    if not (math.isfinite(nll) and np.all(np.isfinite(grad))):
        return _FAILED_NLL, np.zeros_like(theta)
    return nll, grad


class GaussianProcess:
    """GP regression with the ARD squared-exponential kernel of eq 40 on
    unit-cube inputs, standardised outputs, per-observation noise variance
    (eq 90 replacing sigma_noise^2 in eqs 42-43), hyperparameters by maximum
    marginal likelihood (L-BFGS-B, analytic gradient, restarts), Cholesky
    with escalating jitter.

    Parameters
    ----------
    noise : {"given+fitted", "given", "fitted"}
        What goes on the diagonal of K_x: "given" only the per-point
        variances passed to :meth:`fit`; "given+fitted" those plus one fitted
        homoscedastic floor; "fitted" only the fitted floor (the plain
        sigma_noise^2 I of eq 43; :meth:`fit` then refuses noise_var).
    restarts : int
        Random L-BFGS-B starts in addition to the first one at the centre of
        the log hyperparameter box.
    lengthscale_bounds : (float, float)
        Bounds of each l_i, unit-cube units.
    signal_var_bounds : (float, float)
        Bounds of alpha^2 relative to the sample variance of y (with
        standardise=True; in y units squared otherwise).
    noise_floor_bounds : (float, float)
        Bounds of the fitted floor, on the same scale as signal_var_bounds.
    standardise : bool
        Subtract the sample mean of y and divide by its standard deviation
        before fitting (a constant prior mean).  False gives the zero-mean
        prior of eq 41 exactly.
    fixed_hyperparameters : dict, optional
        {"signal_var": alpha^2, "lengthscales": l (scalar or d values),
        "noise_floor": floor (default 0)} in y units: used as they are
        instead of the marginal-likelihood fit.
    memo : mapping, optional
        Keeps the marginal-likelihood optimum of each fit under a digest of
        its inputs (:mod:`codesign.outer.fitmemo`); a fit whose inputs were
        seen takes it instead of optimising again.

    Attributes
    ----------
    X_train_, y_train_, noise_var_ : ndarray
        The data of the last fit (noise_var_ the given per-point variance, y units).
    hyperparameters : dict
        Fitted values in y units (see the property).
    """

    def __init__(self, noise="given+fitted", restarts=5, lengthscale_bounds=(0.02, 10.0),
                 signal_var_bounds=(1e-3, 1e3), noise_floor_bounds=(1e-8, 1.0), standardise=True,
                 fixed_hyperparameters=None, memo=None):
        if noise not in NOISE_MODES:
            raise ValueError(f"noise: expected one of {', '.join(NOISE_MODES)}, got {noise!r}")
        if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
            raise ValueError(f"restarts: expected an integer >= 0, got {restarts!r}")
        self.noise = noise
        self.restarts = int(restarts)
        self.lengthscale_bounds = positive_interval("lengthscale_bounds", lengthscale_bounds)
        self.signal_var_bounds = positive_interval("signal_var_bounds", signal_var_bounds)
        self.noise_floor_bounds = positive_interval("noise_floor_bounds", noise_floor_bounds)
        self.standardise = bool(standardise)
        if fixed_hyperparameters is not None:
            fixed = dict(fixed_hyperparameters)
            unknown = set(fixed) - {"signal_var", "lengthscales", "noise_floor"}
            if unknown or not {"signal_var", "lengthscales"} <= set(fixed):
                raise ValueError("fixed_hyperparameters: expected keys signal_var, lengthscales "
                                 f"and optionally noise_floor, got {sorted(fixed)}")
            if not float(fixed["signal_var"]) > 0 or not np.all(np.asarray(fixed["lengthscales"], float) > 0) \
                    or not float(fixed.get("noise_floor", 0.0)) >= 0:
                raise ValueError(f"fixed_hyperparameters: signal_var and lengthscales must be positive and "
                                 f"noise_floor >= 0, got {fixed}")
            fixed_hyperparameters = fixed
        self.fixed_hyperparameters = fixed_hyperparameters
        self.memo = memo  # codesign.outer.fitmemo: a replayed fit recalls its optimum

    # ------------------------------------------------------------------ fit
    def _check_inputs(self, X, label="X_unit") -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2:
            raise ValueError(f"{label}: expected shape (n, d), got {X.shape}")
        if hasattr(self, "X_train_") and X.shape[1] != self.X_train_.shape[1]:
            raise ValueError(f"{label}: expected {self.X_train_.shape[1]} columns, got {X.shape[1]}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{label}: inputs must be finite")
        return X

    def fit(self, X_unit, y, noise_var=None, rng=None) -> "GaussianProcess":
        """Condition on the data and fit the hyperparameters.

        Parameters
        ----------
        X_unit : array_like, shape (n, d)
            Inputs in unit-cube coordinates.
        y : array_like, shape (n,)
            Observations (for example J of each episode).
        noise_var : float or array_like, shape (n,), optional
            Per-point noise variance in y's units squared (the eq 90
            variance of each episode's J).  Required for noise="given",
            refused for noise="fitted".
        rng : numpy.random.Generator, optional
            Draws the restart points; default np.random.default_rng(0), so a
            fit never depends on global random state.

        Returns
        -------
        self
        """
        X = np.atleast_2d(np.asarray(X_unit, dtype=float))
        y = np.asarray(y, dtype=float).reshape(-1)
        if X.ndim != 2 or X.shape[0] != y.size or y.size == 0:
            raise ValueError(f"X_unit, y: expected shapes (n, d) and (n,) with n >= 1, got {X.shape} and {y.shape}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
            raise ValueError("X_unit, y: values must be finite (a failed episode is excluded, not told)")
        n, d = X.shape
        if noise_var is None:
            if self.noise == "given":
                raise ValueError("noise_var: noise='given' needs the per-point noise variance")
            nv = np.zeros(n)
        else:
            if self.noise == "fitted":
                raise ValueError("noise_var: noise='fitted' fits one homoscedastic variance; "
                                 "use noise='given+fitted' to also use per-point variances")
            nv = np.broadcast_to(np.asarray(noise_var, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(nv)) or np.any(nv < 0):
                raise ValueError("noise_var: expected finite values >= 0")
        if rng is None:
            rng = np.random.default_rng(0)

        if self.standardise:
            y_mean = float(np.mean(y))
            sd = float(np.std(y))
            # a constant y has no scale of its own; unit scale keeps it NaN-free
            y_scale = sd if sd > 1e-12 * max(1.0, abs(y_mean)) else 1.0
        else:
            y_mean, y_scale = 0.0, 1.0
        ys = (y - y_mean) / y_scale
        nvs = nv / y_scale ** 2
        fit_floor = self.noise in ("given+fitted", "fitted")
        diff2 = (X[:, None, :] - X[None, :, :]) ** 2  # (n, n, d)

        if self.fixed_hyperparameters is not None:
            fh = self.fixed_hyperparameters
            sf2 = float(fh["signal_var"]) / y_scale ** 2
            ell = np.broadcast_to(np.asarray(fh["lengthscales"], dtype=float), (d,)).copy()
            floor = float(fh.get("noise_floor", 0.0)) / y_scale ** 2
            nll = None
        else:
            sf2, ell, floor, nll = self._optimise(diff2, ys, nvs, fit_floor, rng)

        Kf = sf2 * np.exp(-0.5 * (diff2 / ell ** 2).sum(-1))
        # K_x of eqs 42-43 with the per-point variances of eq 90 on the diagonal
        L, jitter = robust_cholesky(Kf + np.diag(nvs + floor))
        self.X_train_ = X.copy()
        self.y_train_ = y.copy()
        self.noise_var_ = nv
        self.y_mean_ = y_mean
        self.y_scale_ = y_scale
        self.signal_var_ = sf2
        self.lengthscales_ = ell
        self.noise_floor_ = floor
        self.jitter_ = jitter
        self.L_ = L
        self.alpha_ = cho_solve((L, True), ys)  # K_x^-1 Y_D
        if nll is None:
            nll = 0.5 * ys @ self.alpha_ + np.log(np.diag(L)).sum() + 0.5 * n * math.log(2 * math.pi)
        self.log_marginal_likelihood_ = float(-nll - n * math.log(y_scale))
        log.debug("GP fit on %d points: %s", n, self.hyperparameters)
        return self

    def _optimise(self, diff2, ys, nvs, fit_floor, rng):
        n, _, d = diff2.shape
        log_bounds = ([np.log(self.signal_var_bounds)] + [np.log(self.lengthscale_bounds)] * d
                      + ([np.log(self.noise_floor_bounds)] if fit_floor else []))
        log_bounds = np.array(log_bounds)

        def nll_and_grad(theta):
            return negative_log_marginal_likelihood(theta, diff2, ys, nvs, fit_floor)

        starts = [log_bounds.mean(axis=1)]  # the centre of the log box
        starts += [rng.uniform(log_bounds[:, 0], log_bounds[:, 1]) for _ in range(self.restarts)]

        def optimise():
            best = None
            for x0 in starts:
                res = minimize(nll_and_grad, x0, jac=True, method="L-BFGS-B", bounds=log_bounds,
                               options={"maxiter": 200})
                value = float(res.fun)
                if best is None or value < best[0]:  # strict: ties keep the earlier start
                    best = (value, np.clip(res.x, log_bounds[:, 0], log_bounds[:, 1]))
            return [best[0], *best[1]]

        key = fit_key("gp", diff2, ys, nvs, [fit_floor], log_bounds, starts)
        nll, *theta = recall_or_fit(self.memo, key, optimise)
        theta = np.array(theta)
        if nll >= _FAILED_NLL:
            raise np.linalg.LinAlgError("GP hyperparameter fit: K_x could not be factorised at any start; "
                                        "increase noise_floor_bounds or use noise='given+fitted'")
        floor = math.exp(theta[-1]) if fit_floor else 0.0
        return math.exp(theta[0]), np.exp(theta[1:1 + d]), floor, nll

    # ------------------------------------------------------------------ predict
    def _require_fit(self):
        if not hasattr(self, "alpha_"):
            raise RuntimeError("GaussianProcess: call fit() before predict()")

    def _cross_kernel(self, X):
        return se_kernel(X, self.X_train_, length_scale=self.lengthscales_, signal_var=self.signal_var_)

    def predict(self, X_unit):
        """Posterior of the latent f at X_unit (eqs 42, 43).

        Parameters
        ----------
        X_unit : array_like, shape (m, d)

        Returns
        -------
        mean : ndarray, shape (m,)
            mu_f = m + k(x, X_D) K_x^-1 (Y_D - m), y units (m the prior mean).
        var : ndarray, shape (m,)
            sigma_f^2 = k(x, x) - k(x, X_D) K_x^-1 k(X_D, x), y units squared,
            without observation noise, clipped at 0.
        """
        self._require_fit()
        X = self._check_inputs(X_unit)
        Ks = self._cross_kernel(X)
        mean = self.y_mean_ + self.y_scale_ * (Ks @ self.alpha_)  # eq 42
        V = solve_triangular(self.L_, Ks.T, lower=True)
        var = self.signal_var_ - np.einsum("ij,ij->j", V, V)  # eq 43
        return mean, self.y_scale_ ** 2 * np.maximum(var, 0.0)

    def mean_gradient(self, X_unit) -> np.ndarray:
        """Gradient of the posterior mean (eq 42) with respect to unit-cube inputs.

        d mu / dx = sum_i a_i k(x, x_i) (x_i - x) / l^2, a = K_x^-1 Y_D.

        Returns
        -------
        ndarray, shape (m, d), y units per unit-cube length.
        """
        self._require_fit()
        X = self._check_inputs(X_unit)
        w = self._cross_kernel(X) * self.alpha_  # (m, n)
        grad = (w @ self.X_train_ - w.sum(axis=1)[:, None] * X) / self.lengthscales_ ** 2
        return self.y_scale_ * grad

    @property
    def output_scale(self) -> float:
        """The factor that maps standardised outputs to y units (std of y, or 1)."""
        self._require_fit()
        return self.y_scale_

    @property
    def hyperparameters(self) -> dict:
        """Fitted hyperparameters in y units, for the record:
        signal_var (alpha^2), lengthscales (unit cube), noise_floor, y_mean,
        y_scale, jitter (standardised), log_marginal_likelihood, n."""
        self._require_fit()
        s2 = self.y_scale_ ** 2
        return {
            "signal_var": float(self.signal_var_ * s2),
            "lengthscales": [float(v) for v in self.lengthscales_],
            "noise_floor": float(self.noise_floor_ * s2),
            "y_mean": float(self.y_mean_),
            "y_scale": float(self.y_scale_),
            "jitter": float(self.jitter_),
            "log_marginal_likelihood": self.log_marginal_likelihood_,
            "n": int(self.X_train_.shape[0]),
        }
