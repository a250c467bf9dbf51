"""Entropy-based continuous-time design of experiments (section 4.3, Table 3).

Pieces and the equations they implement, over a regular candidate grid C of
``points_per_dim`` points per parameter in the scaled (unit-cube) space:

- normalised information entropy H at every grid point, initialised to 1
  and integrated by forward Euler at the observation interval h (eq 55)::

      dH/dt (p_bar) = K H(p_bar) (exp(-K_ent / (d(p_c, p_bar) + eps)) - 1)

- the selection law of eq 56 over the reduced grid, with
  p_c,prev = p_c(t - T_d) from a history of the commanded parameters::

      p_c' = argmax H(p_bar) exp(-K_sel (d(p_c, p_bar) d(p_c, p_c,prev))^2)

- a first-order filter (time constant tau_f, exact for a held input) from
  p_c' to the commanded p_c (Fig 13);
- a recursive-least-squares response surface J_hat = X(p_c)^T beta
  (eqs 57-61) with configurable regressors (default the full quadratic in
  v = 2 u - 1, u the scaled parameters);
- rejection of candidates by eq 62 (minimisation; mirrored for
  maximisation), never the perceived optimum::

      reject p_bar if J_hat(p_hat*) < J_hat(p_bar) - K_rej H(p_bar)

- convergence when the flatness of J_hat over the reduced grid (as eq 84)
  is <= eps_R, or at most ``min_fraction`` of the grid remains, after
  ``min_time``.

Distances d are Euclidean in scaled units.  Eq 62 is applied per candidate
with that candidate's entropy (the "vectorised quality of fit" of 4.3.3).
"""
from __future__ import annotations

import logging
import math
from collections import deque

import numpy as np

from .base import DEFAULT_GUARD_CONE, DEFAULT_MEMORY_LIMIT, GridAdapter, check_positive

__all__ = ["EntropyDoE", "quadratic_regressors", "linear_regressors"]

log = logging.getLogger(__name__)


def linear_regressors(U: np.ndarray) -> np.ndarray:
    """[1, v_1, ..., v_d] with v = 2 u - 1 for scaled points U, shape (n, d) -> (n, 1 + d)."""
    V = 2.0 * np.atleast_2d(U) - 1.0
    return np.hstack([np.ones((V.shape[0], 1)), V])


def quadratic_regressors(U: np.ndarray) -> np.ndarray:
    """Full quadratic [1, v_i, v_i v_j (i <= j)] with v = 2 u - 1, shape
    (n, d) -> (n, 1 + d + d (d + 1) / 2)."""
    V = 2.0 * np.atleast_2d(U) - 1.0
    d = V.shape[1]
    cols = [np.ones(V.shape[0])] + [V[:, i] for i in range(d)]
    cols += [V[:, i] * V[:, j] for i in range(d) for j in range(i, d)]
    return np.stack(cols, axis=1)


_REGRESSORS = {"quadratic": quadratic_regressors, "linear": linear_regressors}


class EntropyDoE(GridAdapter):
    """Entropy-based DoE adaptation (Fig 13).

    Parameters
    ----------
    names, lower, upper, sense, dt
        As for every adapter: parameter names, SI bounds, "min" or "max",
        nominal sample time in s (docs/inner.md, "The interface").
    points_per_dim : int or sequence of int
        Candidate grid points per parameter (default 21); the grid has n^d points.
    K : float
        Entropy gain of eq 55, 1/s (default 1.0); K h <= 1 is required for
        the Euler step (h the sample time).
    K_ent : float
        Entropy reduction length scale of eq 55, scaled units (default 0.02).
    eps : float
        Small distance of eq 55 preventing division by zero, scaled units (default 1e-3).
    K_sel : float
        Selection gain of eq 56, 1/scaled^4 (default 100.0).
    T_d : float
        Delay of p_c,prev in eq 56, s (default 1.0).
    tau_f : float
        Time constant of the first-order filter on the commanded parameters, s (default 2.0).
    regressors : {"quadratic", "linear"} or callable
        Regressor vector X(p_c) of eq 57; a callable maps scaled points
        (n, d) to (n, m) (default "quadratic").
    rls_v0 : float
        Initial RLS covariance V(0) = rls_v0 I (default 1e4).
    K_rej : float
        Rejection gain of eq 62, units of J (default 0.1).
    reject_after : float
        No rejection before this time after the first observation, s (default 20.0).
    eps_R : float
        Flatness threshold (eq 84 form) over the reduced grid (default 0.01).
    min_fraction : float
        Also converged when at most this fraction of the grid remains (default 0.05).
    flatness_scale : float or None
        Denominator for the flatness instead of 0.5 (J_max + J_min), J (default None).
    min_time : float
        No convergence before this time after the first observation, s (default 30.0).
    guard_hold : float or None
        After :meth:`avoid`, seconds of heading for the perceived optimum
        before eq 56 selects again and before another avoid counts
        (default: tau_f).
    guard_cone : float
        Half-angle, degrees in the scaled space, of the cone beyond the
        commanded point, as seen from the perceived optimum, whose grid
        points :meth:`avoid` leaves out as well (default 45; 0: only the
        nearest).
    log_scale : sequence of str
        Parameters whose grid is even in log p, not p (default none; see
        :class:`~codesign.inner.base.ParameterSpace`).
    memory_limit : float
        Refuse grids whose s x s float64 matrix would exceed this many bytes
        (default 2 GiB; the law itself keeps only O(s) state, this caps the grid).

    Attributes
    ----------
    X : ndarray, shape (s, d)
        Candidate grid, scaled units (``grid`` in SI).
    H : ndarray, shape (s,)
        Normalised entropy at the grid points.
    beta : ndarray, shape (m,)
        RLS coefficients (eq 61).
    V : ndarray, shape (m, m)
        RLS covariance (eq 58).
    p_c, u_c : ndarray, shape (d,)
        Last commanded parameters (SI, scaled).
    target : ndarray, shape (d,)
        The selected p_c' of eq 56, scaled.
    mask : ndarray of bool, shape (s,)
        Reduced candidate set (also ``reduced_mask``).
    converged : bool
    """

    def __init__(self, names, lower, upper, sense="min", dt=0.025, *, points_per_dim=21, K=1.0, K_ent=0.02,
                 eps=1e-3, K_sel=100.0, T_d=1.0, tau_f=2.0, regressors="quadratic", rls_v0=1e4, K_rej=0.1,
                 reject_after=20.0, eps_R=0.01, min_fraction=0.05, flatness_scale=None, min_time=30.0,
                 guard_hold=None, guard_cone=DEFAULT_GUARD_CONE, log_scale=(), memory_limit=DEFAULT_MEMORY_LIMIT):
        d = self._configure_grid(names, lower, upper, sense, dt, points_per_dim, log_scale, memory_limit,
                                 guard_cone)
        self.K = check_positive("K", K)
        if self.K * self.dt > 1.0:
            raise ValueError(f"K: K dt = {self.K * self.dt:g} exceeds 1, the forward-Euler step of eq 55 would "
                             f"drive H negative; lower K or dt")
        self.K_ent = check_positive("K_ent", K_ent)
        self.eps = check_positive("eps", eps)
        self.K_sel = check_positive("K_sel", K_sel, allow_zero=True)
        self.T_d = check_positive("T_d", T_d)
        self.tau_f = check_positive("tau_f", tau_f)
        if callable(regressors):
            self.regressors = regressors
        elif regressors in _REGRESSORS:
            self.regressors = _REGRESSORS[regressors]
        else:
            raise ValueError(f"regressors: expected one of {', '.join(_REGRESSORS)} or a callable, got {regressors!r}")
        self.rls_v0 = check_positive("rls_v0", rls_v0)
        self.K_rej = check_positive("K_rej", K_rej)
        self.reject_after = check_positive("reject_after", reject_after, allow_zero=True)
        self.eps_R = check_positive("eps_R", eps_R)
        self.min_fraction = check_positive("min_fraction", min_fraction, allow_zero=True)
        if self.min_fraction >= 1.0:
            raise ValueError(f"min_fraction: must be below 1, got {self.min_fraction:g}")
        self.flatness_scale = None if flatness_scale is None else check_positive("flatness_scale", flatness_scale)
        self.min_time = check_positive("min_time", min_time, allow_zero=True)
        self.guard_hold = self.tau_f if guard_hold is None else check_positive("guard_hold", guard_hold, allow_zero=True)
        Phi = np.asarray(self.regressors(self.X), dtype=float)
        if Phi.ndim != 2 or Phi.shape[0] != self.X.shape[0] or not np.all(np.isfinite(Phi)):
            raise ValueError(f"regressors: must map (n, {d}) scaled points to a finite (n, m) array, "
                             f"got shape {Phi.shape}")
        self.Phi = Phi  # regressors at the grid, (s, m)
        self.H = None

    def reset(self, p0) -> None:
        """Start at p0 (SI): H = 1 everywhere, RLS at V = rls_v0 I, beta = 0, full grid."""
        self._reset_grid(p0)
        self.target = self.u_c.copy()
        self.H = np.ones(self.s)
        m = self.Phi.shape[1]
        self.beta = np.zeros(m)
        self.V = self.rls_v0 * np.eye(m)
        self.history = deque()  # (t, u_c) for p_c,prev = p_c(t - T_d)
        self._e2_sum = 0.0
        self._e2_n = 0
        self._n_obs = 0

    # -- pieces ------------------------------------------------------------
    def surface(self) -> np.ndarray:
        """RLS response surface J_hat (eq 57) at every grid point, shape (s,)."""
        self._require_reset()
        return self.Phi @ self.beta

    def _estimates(self, idx) -> np.ndarray:
        return self.Phi[idx] @ self.beta

    def _has_estimate(self) -> bool:
        return self._n_obs > 0

    def _previous(self, t) -> np.ndarray:
        """p_c(t - T_d): the newest recorded commanded point at or before t - T_d
        (the oldest one while the history is shorter than T_d)."""
        while len(self.history) > 1 and self.history[1][0] <= t - self.T_d:
            self.history.popleft()
        return self.history[0][1] if self.history else self.u_c

    def _select(self, t) -> np.ndarray:
        """Eq 56 over the reduced grid."""
        idx = np.flatnonzero(self.mask)
        prev = self._previous(t)
        d_bar = np.sqrt(((self.X[idx] - self.u_c) ** 2).sum(axis=1))
        d_prev = float(np.linalg.norm(self.u_c - prev))
        score = self.H[idx] * np.exp(-self.K_sel * (d_bar * d_prev) ** 2)
        return self.X[idx[int(np.argmax(score))]]

    # -- adapter interface ---------------------------------------------
    def _move(self, t, h) -> None:
        """Select p_c' by eq 56 and move the commanded parameters through the
        first-order filter over the h seconds since the last proposal."""
        if not self.retreating(t):
            self.target = self._select(t)
        self.u_c = self.u_c + (1.0 - math.exp(-h / self.tau_f)) * (self.target - self.u_c)  # first-order filter
        self.history.append((t, self.u_c.copy()))

    def _target_point(self):
        return self.target

    def _retreat(self, t) -> None:
        self.target = self.X[self._best_index()].copy()

    def observe(self, t: float, p_c, J_inst: float) -> None:
        """Entropy update (eq 55), RLS update (eqs 58-61), rejection (eq 62)
        and the convergence test, for J_inst measured at p_c (SI) at time t."""
        accepted = self._accept(t, p_c, J_inst)
        if accepted is None:
            return
        t, J, u, h = accepted
        u = np.array(u)
        # eq 55, forward Euler over h: H <- H + h K H (exp(-K_ent / (d + eps)) - 1)
        d = np.sqrt(((self.X - u) ** 2).sum(axis=1))
        step = min(self.K * h, 1.0)
        self.H *= 1.0 + step * np.expm1(-self.K_ent / (d + self.eps))
        np.clip(self.H, 0.0, 1.0, out=self.H)
        # eqs 57-61, recursive least squares
        x = np.asarray(self.regressors(u[None, :]), dtype=float)[0]
        Vx = self.V @ x
        self.V -= np.outer(Vx, Vx) / (1.0 + float(x @ Vx))   # eq 58
        gamma = self.V @ x                                    # eq 59
        e = J - float(x @ self.beta)                          # eq 60
        self.beta += gamma * e                                # eq 61
        self._n_obs += 1
        if self._n_obs > 2 * x.size:  # residual variance once the surface is determined
            self._e2_sum += e * e
            self._e2_n += 1
        if t - self.t_first >= self.reject_after:
            self._reject()
        if t - self.t_first >= self.min_time:
            flat = self.flatness()
            frac = float(self.mask.mean())
            if flat <= self.eps_R or frac <= self.min_fraction:
                self._converge(t)
                log.info("entropy DoE converged at t = %.3f s (flatness %.4g, %.1f %% of the grid left): %s", t,
                         flat, 100.0 * frac, ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.names, self.best())))

    def _reject(self) -> None:
        """Eq 62 per candidate with its own entropy; the perceived optimum stays."""
        Jhat = self.Phi @ self.beta
        b = self._best_index()
        if self.sense == "min":
            reject = Jhat[b] < Jhat - self.K_rej * self.H
        else:
            reject = Jhat[b] > Jhat + self.K_rej * self.H
        self._leave_out(reject, b)

    def optimum_variance(self) -> float:
        """RLS prediction variance at the perceived optimum,
        sigma_e^2 X(p*)^T V X(p*), with sigma_e^2 the mean squared a-priori
        residual of eq 60 after the first 2 m observations (m regressors).
        Assumes white residuals: with temporally correlated J_inst it is an
        underestimate.  inf before enough data."""
        self._require_reset()
        if self._e2_n < 2:
            return math.inf
        x = self.Phi[self._best_index()]
        return float(self._e2_sum / self._e2_n * (x @ self.V @ x))
