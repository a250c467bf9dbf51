"""Multiparameter extremum seeking (section 4.2, Fig 12, Table 2, eq 50).

Per parameter i (Ariyur and Krstic; Fig 12 of the dissertation)::

    p_i      = p_hat_i + a_i sin(w_i t)                 dither
    eta      = s / (s + w_h) [J_inst]                    high-pass
    xi_i     = (2 / a_i) sin(w_i t + phase_i) eta        demodulation
    zeta_i   = w_l,i / (s + w_l,i) [xi_i]                low-pass
    p_hat_i' = -k_i zeta_i  (minimise),  +k_i zeta_i  (maximise)

zeta_i estimates dJ/dp_i.  Discretisation: each first-order filter is
discretised exactly for an input held constant over the step (zero-order
hold: x <- e^(-w h) x + (1 - e^(-w h)) u, with h the time elapsed since the
previous observation, dt for the first); the integrator is forward Euler,
its exact zero-order-hold form.  Bounds: p_hat is projected onto
[lower, upper] after every step and the proposed p is clipped to the bounds.

Convergence (eq 50): a first-order filtered derivative of p_hat, scaled by
the range of each parameter, has a Euclidean norm <= eps_es for a whole
window Delta t.  The dither then stops and propose() returns p_hat (eq 51's
evaluation happens at that point).
"""
from __future__ import annotations

import logging
import math
from collections import deque

import numpy as np

from .base import DEFAULT_MEMORY_LIMIT, AdapterBase, check_observation, check_positive

__all__ = ["ExtremumSeeking", "check_frequencies", "default_frequencies"]

log = logging.getLogger(__name__)


def _resonances(omega, tol):
    """Pairs/triples of frequencies that (nearly) coincide: w_i = w_j,
    2 w_i = w_j, w_i + w_j = w_k, within a relative tolerance tol."""
    w = np.asarray(omega, dtype=float)
    n = w.size
    close = lambda a, b: abs(a - b) <= tol * max(abs(a), abs(b))  # noqa: E731
    found = []
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            if i < j and close(w[i], w[j]):
                found.append(f"w_{i + 1} = w_{j + 1} ({w[i]:g} ~ {w[j]:g} rad/s)")
            if close(2 * w[i], w[j]):
                found.append(f"2 w_{i + 1} = w_{j + 1} (2 x {w[i]:g} ~ {w[j]:g} rad/s)")
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(n):
                if k not in (i, j) and close(w[i] + w[j], w[k]):
                    found.append(f"w_{i + 1} + w_{j + 1} = w_{k + 1} ({w[i]:g} + {w[j]:g} ~ {w[k]:g} rad/s)")
    return found


def check_frequencies(omega, tol: float = 0.02) -> np.ndarray:
    """Validate dither frequencies: positive, finite, and free of the
    resonances w_i = w_j, 2 w_i = w_j and w_i + w_j = w_k (relative tolerance
    tol).  Returns them as an array; raises ValueError naming ``omega``."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"omega: dither frequencies must be positive and finite, got {np.asarray(omega).tolist()}")
    bad = _resonances(w, tol)
    if bad:
        raise ValueError(f"omega: dither frequencies resonate within freq_tol = {tol:g}: " + "; ".join(bad))
    return w


def default_frequencies(d: int, omega_base: float = 1.0, tol: float = 0.02) -> np.ndarray:
    """d distinct, non-resonant dither frequencies starting at omega_base
    (rad/s): omega_base sqrt(q/2) for the primes q = 2, 3, 5 (1, 1.22, 1.58
    x omega_base) and, beyond three parameters, a greedy search upwards in
    steps of 1 % keeping a margin of twice the tolerance."""
    picked = [1.0, math.sqrt(1.5), math.sqrt(2.5)][:d]
    r = picked[-1]
    while len(picked) < d:
        r *= 1.01
        if r > 1e3:  # pragma: no cover - not reachable for sensible d
            raise ValueError(f"omega: could not find {d} non-resonant default frequencies")
        if not _resonances(picked + [r], 2 * tol):
            picked.append(r)
    return omega_base * np.array(picked)


def _per_parameter(name, value, d, allow_zero=False):
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size not in (1, d):
        raise ValueError(f"{name}: expected a number or {d} numbers, got {np.asarray(value).tolist()}")
    for v in arr:
        check_positive(name, v, allow_zero=allow_zero)
    return np.broadcast_to(arr, (d,)).astype(float).copy()


class ExtremumSeeking(AdapterBase):
    """Multiparameter sinusoidal extremum seeking with convergence detection (eq 50).

    Parameters
    ----------
    names : sequence of str
        Controller parameter names.
    lower, upper : array_like, shape (d,)
        Bounds, SI units.
    sense : {"min", "max"}
        Minimise (integrator gain -k_i) or maximise (+k_i) J_inst.
    dt : float
        Nominal sample time, s (used for the first step; later steps use the
        time elapsed between observations).
    amplitude : float or array_like, optional
        Dither amplitudes a_i, SI units of each parameter.  Default 5 % of
        each parameter's range.
    omega : array_like, optional
        Dither frequencies w_i, rad/s, one per parameter, non-resonant (see
        :func:`check_frequencies`).  Default :func:`default_frequencies` with
        omega_base.
    omega_base : float
        Lowest default dither frequency, rad/s (default 1.0).
    gain : float or array_like
        Integrator gains k_i > 0 (default 1.0), in (units of p_i)^2 per
        (unit of J x s): p_hat_i moves at k_i times the estimated dJ/dp_i.
    omega_h : float, optional
        High-pass cut-off w_h, rad/s; default 0.2 min(omega).
    omega_l : float or array_like, optional
        Low-pass cut-offs w_l,i, rad/s; default 0.1 min(omega).
    phase : float or array_like
        Demodulation phase lead, rad (default 0): compensates a plant lag at
        the dither frequency.
    eps_es : float
        Threshold on the norm of the range-scaled filtered derivative of
        p_hat, 1/s (default 1e-3, i.e. 0.1 % of the range per second), eq 50.
    window : float
        Delta t of eq 50, s (default 20.0): the derivative must stay below
        eps_es this long.  Also the window of :meth:`optimum_variance`.
    omega_d : float, optional
        Cut-off of the first-order derivative filter, rad/s; default
        0.1 min(omega).
    min_time : float
        No convergence before this time after the first observation, s
        (default 0.0).
    freq_tol : float
        Relative tolerance of the resonance check (default 0.02).
    memory_limit : float
        Accepted for a uniform adapter signature; ES keeps no covariance.

    Attributes
    ----------
    p_hat : ndarray, shape (d,)
        Estimated optimal parameters, SI.
    p_c : ndarray, shape (d,)
        Last proposed parameters, SI.
    eta_state : float
        State of the high-pass filter (the low-passed J).
    zeta : ndarray, shape (d,)
        Low-pass filter outputs (gradient estimate, J per SI unit).
    p_hat_dot : ndarray, shape (d,)
        Filtered derivative of p_hat, SI units per s.
    converged : bool
    t_converged : float or None
    """

    def __init__(self, names, lower, upper, sense="min", dt=0.025, *, amplitude=None, omega=None,
                 omega_base=1.0, gain=1.0, omega_h=None, omega_l=None, phase=0.0, eps_es=1e-3,
                 window=20.0, omega_d=None, min_time=0.0, freq_tol=0.02, memory_limit=DEFAULT_MEMORY_LIMIT):
        d = self._configure(names, lower, upper, sense, dt)
        self.freq_tol = check_positive("freq_tol", freq_tol)
        self.omega_base = check_positive("omega_base", omega_base)
        if omega is None:
            omega = default_frequencies(d, self.omega_base, self.freq_tol)
        w = check_frequencies(omega, self.freq_tol)
        if w.size != d:
            raise ValueError(f"omega: expected {d} frequencies (one per parameter), got {w.size}")
        self.omega = w
        self.amplitude = (0.05 * self.space.range if amplitude is None
                          else _per_parameter("amplitude", amplitude, d))
        big = np.flatnonzero(self.amplitude >= 0.5 * self.space.range)
        if big.size:
            i = int(big[0])
            raise ValueError(f"amplitude: a = {self.amplitude[i]:g} for {self.names[i]!r} is at least half "
                             f"its range {self.space.range[i]:g}")
        self.gain = _per_parameter("gain", gain, d)
        wmin = float(w.min())
        self.omega_h = check_positive("omega_h", 0.2 * wmin if omega_h is None else omega_h)
        self.omega_l = _per_parameter("omega_l", 0.1 * wmin if omega_l is None else omega_l, d)
        self.omega_d = check_positive("omega_d", 0.1 * wmin if omega_d is None else omega_d)
        ph = np.atleast_1d(np.asarray(phase, dtype=float))
        if ph.size not in (1, d) or not np.all(np.isfinite(ph)):
            raise ValueError(f"phase: expected a finite number or {d} numbers, got {np.asarray(phase).tolist()}")
        self.phase = np.broadcast_to(ph, (d,)).copy()
        self.eps_es = check_positive("eps_es", eps_es)
        self.window = check_positive("window", window)
        self.min_time = check_positive("min_time", min_time, allow_zero=True)
        self.memory_limit = check_positive("memory_limit", memory_limit)
        self.p_hat = None
        self.converged = False

    # -- state ---------------------------------------------------------
    def reset(self, p0) -> None:
        """Start the estimate at p0 (SI) and clear all filter states."""
        self.p_hat = self.space.check_point(p0)
        self.p_c = self.p_hat.copy()
        self.eta_state = None
        self.zeta = np.zeros(self.space.d)
        self.p_hat_dot = np.zeros(self.space.d)
        self.dither = np.zeros(self.space.d)
        self.converged = False
        self.t_converged = None
        self.t_first = None
        self.t_last = None
        self.t_below = None
        self.history = deque()  # (t, J_inst) over the last window

    def _require_reset(self):
        if self.p_hat is None:
            raise RuntimeError("call reset(p0) before propose/observe")

    @property
    def reduced_mask(self):
        """Extremum seeking keeps no candidate grid: None."""
        return None

    @property
    def derivative_norm(self) -> float:
        """||p_hat_dot / range||, 1/s, the quantity compared with eps_es in eq 50."""
        self._require_reset()
        return float(np.linalg.norm(self.p_hat_dot / self.space.range))

    # -- adapter interface --------------------------------------------
    def propose(self, t: float) -> np.ndarray:
        """p = p_hat + a sin(w t), clipped to the bounds; p_hat once converged."""
        self._require_reset()
        if self.converged:
            self.p_c = self.p_hat.copy()
            return self.p_c.copy()
        s = np.sin(self.omega * t)
        self.dither = np.sin(self.omega * t + self.phase)
        self.p_c = np.clip(self.p_hat + self.amplitude * s, self.space.lower, self.space.upper)
        return self.p_c.copy()

    def observe(self, t: float, p_c, J_inst: float) -> None:
        """One ES step from the index measured at time t (p_c is not needed by
        the law: the dither of the last propose() is demodulated)."""
        self._require_reset()
        t, J = check_observation(t, J_inst, self.t_last)
        h = self._clock(t)
        self.history.append((t, J))
        while self.history and self.history[0][0] < t - self.window:
            self.history.popleft()
        if self.converged:
            return
        if self.eta_state is None:
            self.eta_state = J  # start the high-pass at rest
        eta = J - self.eta_state                                   # high-pass output s/(s + w_h)
        self.eta_state += (1.0 - math.exp(-self.omega_h * h)) * (J - self.eta_state)
        xi = (2.0 / self.amplitude) * self.dither * eta            # demodulation
        self.zeta += (1.0 - np.exp(-self.omega_l * h)) * (xi - self.zeta)   # low-pass w_l
        sign = -1.0 if self.sense == "min" else 1.0
        previous = self.p_hat.copy()
        self.p_hat = np.clip(self.p_hat + sign * self.gain * self.zeta * h,  # integrator -+k_i
                             self.space.lower, self.space.upper)  # projection onto the bounds
        rate = (self.p_hat - previous) / h
        self.p_hat_dot += (1.0 - math.exp(-self.omega_d * h)) * (rate - self.p_hat_dot)
        # eq 50: ||p_hat_dot^filt|| <= eps_ES for all of [t_c - Delta t, t_c]
        if self.derivative_norm <= self.eps_es:
            if self.t_below is None:
                self.t_below = t
            if t - self.t_below >= self.window and t - self.t_first >= self.min_time:
                self.converged = True
                self.t_converged = t
                log.info("extremum seeking converged at t = %.3f s: %s", t,
                         ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.names, self.p_hat)))
        else:
            self.t_below = None

    def best(self) -> np.ndarray:
        """The perceived optimum p_hat (SI)."""
        self._require_reset()
        return self.p_hat.copy()

    def optimum_variance(self) -> float:
        """Variance of the mean index over the last window: the sample variance
        of J_inst over the last ``window`` seconds divided by an effective
        sample count n_eff = n (1 - r1) / (1 + r1), with r1 the lag-1
        autocorrelation of those samples (an AR(1) approximation), clipped to
        [1, n].  inf with fewer than two samples."""
        self._require_reset()
        J = np.array([j for _, j in self.history])
        n = J.size
        if n < 2:
            return math.inf
        var = float(J.var(ddof=1))
        if var == 0.0:
            return 0.0
        c = J - J.mean()
        r1 = float(np.dot(c[1:], c[:-1]) / np.dot(c, c)) if n > 2 else 0.0
        n_eff = min(max(n * (1.0 - r1) / (1.0 + r1), 1.0), float(n)) if r1 > -1 else float(n)
        return var / n_eff
