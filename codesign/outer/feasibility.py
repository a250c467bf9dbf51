"""The probability that a plant design fails, learned from the episodes.

A failed episode (the tether slackened, the state left its envelope, the
solver gave up) has no J to tell the response surface, but it says where
the plant cannot fly.  :class:`FeasibilityClassifier` is binary GP
classification (Rasmussen and Williams 2006, ch. 3) over the same unit-cube
designs as the response surface: a latent f with a GP prior, the ARD
squared-exponential covariance of eq 40 and a constant prior mean, and the
probit likelihood P(success | f) = Phi(f).  The posterior of f is
approximated by expectation propagation (R&W Algorithm 3.5), the
hyperparameters maximise the EP marginal likelihood (its analytic
gradient, R&W eq 5.27, by L-BFGS-B), and the predictive probability
averages the probit over the latent posterior,

    P(success at x) = Phi( mu(x) / sqrt(1 + s^2(x)) )          (R&W eq 3.82)

so a design far from every episode gets the prior's probability, not a
confident guess.

Why EP and not Laplace's method: a simulated episode fails or not, the
same every time, so the data are separable and the fit drives the latent
scale up (a step-like likelihood).  Laplace's Gaussian sits at the mode
with the curvature there, which vanishes for a confidently classified
point: the posterior variance stays at the prior's and P at a cluster of
failed designs stays near 0.15.  EP matches the moments of the truncated
posterior instead and gives the small probabilities that make a
failure region rejectable (R&W section 3.7 compares the two).

The prior mean is Phi^-1 of the success rate by Laplace's
rule of succession, (successes + 1) / (episodes + 2): away from the data a
design is as likely to fail as the episodes so far.
"""
from __future__ import annotations

import logging
import math

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.optimize import minimize
from scipy.special import log_ndtr, ndtr, ndtri

from ..bounds import positive_interval
from .fitmemo import fit_key, recall_or_fit
from ..kernels import se_kernel

__all__ = ["FeasibilityClassifier"]

log = logging.getLogger(__name__)

_EP_SWEEPS = 500
_EP_DAMPING = 0.7  # share of the new site parameters taken per parallel sweep, at first
_EP_BACKOFF = 0.5  # the damping's factor when log Z swings back and forth
_EP_TOL = 1e-9  # change of log Z_EP (nats) between sweeps that ends EP
_LOG_2PI = math.log(2.0 * math.pi)


class FeasibilityClassifier:
    """GP classification (probit likelihood, EP) of designs into succeeded and failed.

    Parameters
    ----------
    lengthscale_bounds : (float, float)
        Bounds of each length scale, unit-cube units.  The default lower
        bound 0.05 (a twentieth of a range) keeps one episode from claiming a
        region narrower than the data can resolve.
    signal_var_bounds : (float, float)
        Bounds of the latent signal variance: with 100 the latent f can reach
        about +-10, P about 1e-23, a sharp boundary; with 0.01 the
        probability stays near the prior's.
    restarts : int
        Random starts of the hyperparameter fit besides the centre of the
        log box (drawn from the rng passed to :meth:`fit`).
    memo : mapping, optional
        Keeps the optimum of each fit under a digest of its inputs
        (:mod:`codesign.outer.fitmemo`), as GaussianProcess does.

    Attributes (after fit)
    ----------------------
    X_train_ : ndarray (n, d); y_train_ : ndarray (n,) of +1 (succeeded) / -1 (failed)
    prior_mean_, signal_var_, lengthscales_, log_marginal_likelihood_
    """

    def __init__(self, lengthscale_bounds=(0.05, 10.0), signal_var_bounds=(1e-2, 1e2), restarts=2, memo=None):
        self.lengthscale_bounds = positive_interval("lengthscale_bounds", lengthscale_bounds)
        self.signal_var_bounds = positive_interval("signal_var_bounds", signal_var_bounds)
        if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
            raise ValueError(f"restarts: expected an integer >= 0, got {restarts!r}")
        self.restarts = int(restarts)
        self.memo = memo  # codesign.outer.fitmemo: a replayed fit recalls its optimum

    # ------------------------------------------------------------------ EP
    @staticmethod
    def _ep(K, y, m):
        """Expectation propagation for the probit likelihood (R&W Algorithm 3.5, the sites updated in
        parallel and damped), on g = f - m ~ N(0, K).  A damped parallel sweep can cycle (log Z
        swinging by 4e-4 nats every sweep, in a 240-design study): the damping halves whenever log Z
        has swung back and forth twice running.

        Returns (nu, tau, L, log_Z): the site parameters, the Cholesky factor of B = I + S^1/2 K S^1/2
        and log Z_EP (R&W eq 3.65 rearranged so that no 1/tau appears: a site with tau = 0 is harmless)."""
        n = y.size
        eye = np.eye(n)
        nu, tau = np.zeros(n), np.zeros(n)
        Sigma, mu = K.copy(), np.zeros(n)
        log_Z, change, flips = -math.inf, math.inf, 0
        damping = _EP_DAMPING
        for _ in range(_EP_SWEEPS):
            # all sites at once from their cavities (parallel EP), damped: every sweep costs one Cholesky
            tau_c = 1.0 / np.diag(Sigma) - tau
            nu_c = mu / np.diag(Sigma) - nu
            var_c, mean_c = 1.0 / tau_c, nu_c / tau_c
            z = y * (mean_c + m) / np.sqrt(1.0 + var_c)
            ratio = np.exp(-0.5 * z * z - 0.5 * _LOG_2PI - log_ndtr(z))  # N(z) / Phi(z)
            mean_hat = mean_c + y * var_c * ratio / np.sqrt(1.0 + var_c)
            var_hat = var_c - var_c ** 2 * ratio * (z + ratio) / (1.0 + var_c)
            tau_new = np.maximum(1.0 / var_hat - tau_c, 0.0)  # >= 0 for a log-concave site; rounding aside
            nu_new = mean_hat / var_hat - nu_c
            tau = (1.0 - damping) * tau + damping * tau_new
            nu = (1.0 - damping) * nu + damping * nu_new
            sW = np.sqrt(tau)  # recompute from the sites: no drift from the rank-one updates
            L = np.linalg.cholesky(eye + sW[:, None] * K * sW[None, :])
            V = solve_triangular(L, sW[:, None] * K, lower=True)
            Sigma = K - V.T @ V
            mu = Sigma @ nu
            tau_c = 1.0 / np.diag(Sigma) - tau
            nu_c = mu / np.diag(Sigma) - nu
            z = y * (nu_c / tau_c + m) / np.sqrt(1.0 + 1.0 / tau_c)
            new_log_Z = (float(log_ndtr(z).sum()) + 0.5 * float(np.log1p(tau / tau_c).sum())
                         - float(np.log(np.diag(L)).sum()) + 0.5 * nu @ Sigma @ nu
                         + float(np.sum((nu_c * nu_c / tau_c * tau - 2.0 * nu_c * nu - nu * nu)
                                        / (2.0 * (tau_c + tau)))))
            previous, change = change, new_log_Z - log_Z
            log_Z = new_log_Z
            if abs(change) < _EP_TOL:
                break
            flips = flips + 1 if math.isfinite(previous) and change * previous < 0.0 else 0
            if flips >= 2:  # log Z swings back and forth: the damped parallel sweep cycles, so take smaller steps
                damping, flips = _EP_BACKOFF * damping, 0
        return nu, tau, L, log_Z

    def _negative_log_Z(self, theta, diff2, y, m):
        """-log Z_EP and its gradient (R&W eq 5.27); theta = [log sf2, log l_1..l_d]."""
        d = diff2.shape[2]
        scaled = diff2 * np.exp(-2.0 * theta[1:1 + d])
        K = math.exp(theta[0]) * np.exp(-0.5 * scaled.sum(-1))
        nu, tau, L, log_Z = self._ep(K, y, m)
        sW = np.sqrt(tau)
        R = sW[:, None] * cho_solve((L, True), np.diag(sW))  # S^1/2 B^-1 S^1/2 = (K + S^-1)^-1
        b = nu - R @ (K @ nu)
        W = np.outer(b, b) - R
        grad = np.empty(1 + d)
        grad[0] = 0.5 * float(np.sum(W * K))  # dK/dlog sf2 = K
        grad[1:] = 0.5 * np.einsum("ij,ijk->k", W * K, scaled)  # dK/dlog l_k = K (x_k - x'_k)^2 / l_k^2
        return -log_Z, -grad

    # ------------------------------------------------------------------ fit
    def fit(self, X_unit, succeeded, rng=None) -> "FeasibilityClassifier":
        """Fit on designs (unit cube, (n, d)) and whether each succeeded (bool, (n,)).

        Needs at least one of each; ``rng`` draws the restart points
        (default np.random.default_rng(0))."""
        X = np.atleast_2d(np.asarray(X_unit, dtype=float))
        ok = np.asarray(succeeded).reshape(-1)
        if X.ndim != 2 or X.shape[0] != ok.size or ok.dtype != bool:
            raise ValueError(f"X_unit, succeeded: expected shapes (n, d) and (n,) bool, got {X.shape} and "
                             f"{ok.dtype} {ok.shape}")
        if ok.all() or not ok.any():
            raise ValueError("succeeded: the classifier needs at least one succeeded and one failed design")
        if not np.all(np.isfinite(X)):
            raise ValueError("X_unit: designs must be finite")
        rng = np.random.default_rng(0) if rng is None else rng
        y = np.where(ok, 1.0, -1.0)
        m = float(ndtri((ok.sum() + 1.0) / (ok.size + 2.0)))  # rule of succession
        n, d = X.shape
        diff2 = (X[:, None, :] - X[None, :, :]) ** 2
        box = np.log(np.array([self.signal_var_bounds] + [self.lengthscale_bounds] * d))
        starts = [box.mean(axis=1)] + [rng.uniform(box[:, 0], box[:, 1]) for _ in range(self.restarts)]

        def optimise():
            best = None
            for x0 in starts:
                res = minimize(self._negative_log_Z, x0, args=(diff2, y, m), jac=True, method="L-BFGS-B",
                               bounds=box, options={"maxiter": 200})
                if math.isfinite(res.fun) and (best is None or res.fun < best[0]):  # strict: ties keep the earlier
                    best = (float(res.fun), np.clip(res.x, box[:, 0], box[:, 1]))
            if best is None:
                raise FloatingPointError("feasibility classifier: the EP marginal likelihood is not finite at "
                                         "any start")
            return best[1]

        theta = np.array(recall_or_fit(self.memo, fit_key("feasibility", diff2, y, [m], box, starts), optimise))
        self.prior_mean_ = m
        self.signal_var_ = math.exp(theta[0])
        self.lengthscales_ = np.exp(theta[1:])
        K = self.signal_var_ * np.exp(-0.5 * (diff2 / self.lengthscales_ ** 2).sum(-1))
        nu, tau, L, log_Z = self._ep(K, y, m)
        self.X_train_, self.y_train_ = X.copy(), y
        self.sW_, self.L_ = np.sqrt(tau), L
        self.b_ = nu - self.sW_ * cho_solve((L, True), self.sW_ * (K @ nu))  # (I - S^1/2 B^-1 S^1/2 K) nu
        self.log_marginal_likelihood_ = float(log_Z)
        log.debug("feasibility classifier on %d designs (%d failed): %s", n, int((~ok).sum()), self.hyperparameters)
        return self

    # ------------------------------------------------------------------ predict
    def latent(self, X_unit):
        """Mean and variance of the latent f at unit-cube designs (R&W Algorithm 3.6)."""
        if not hasattr(self, "L_"):
            raise RuntimeError("FeasibilityClassifier: call fit() before predicting")
        X = np.atleast_2d(np.asarray(X_unit, dtype=float))
        if X.ndim != 2 or X.shape[1] != self.X_train_.shape[1]:
            raise ValueError(f"X_unit: expected shape (m, {self.X_train_.shape[1]}), got {X.shape}")
        Ks = se_kernel(X, self.X_train_, length_scale=self.lengthscales_, signal_var=self.signal_var_)
        mean = self.prior_mean_ + Ks @ self.b_
        v = solve_triangular(self.L_, self.sW_[:, None] * Ks.T, lower=True)
        var = np.maximum(self.signal_var_ - np.einsum("ij,ij->j", v, v), 0.0)
        return mean, var

    def probability(self, X_unit) -> np.ndarray:
        """P(the design succeeds) at unit-cube designs (m, d): Phi(mu / sqrt(1 + s^2))."""
        mean, var = self.latent(X_unit)
        return ndtr(mean / np.sqrt(1.0 + var))

    def log_probability(self, X_unit) -> np.ndarray:
        """log P(the design succeeds), accurate where P is tiny."""
        mean, var = self.latent(X_unit)
        return log_ndtr(mean / np.sqrt(1.0 + var))

    @property
    def hyperparameters(self) -> dict:
        """The fit, for the record: prior_mean, signal_var, lengthscales (unit cube),
        log_marginal_likelihood (EP), n and n_failed."""
        return {"prior_mean": float(self.prior_mean_), "signal_var": float(self.signal_var_),
                "lengthscales": [float(v) for v in self.lengthscales_],
                "log_marginal_likelihood": self.log_marginal_likelihood_, "n": int(self.y_train_.size),
                "n_failed": int((self.y_train_ < 0).sum())}
