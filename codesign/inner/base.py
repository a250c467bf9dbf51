"""The inner-loop adapter interface and the pieces the three laws share.

An adapter moves controller parameters during one experiment (chapter 4 of
the dissertation): the caller asks it for the parameters to apply now
(:meth:`Adapter.propose`), applies them, measures the instantaneous
performance index and hands it back (:meth:`Adapter.observe`).  Nothing here
needs an FMU: the same object runs inside :func:`codesign.episode.run_episode`
or against a real rig.

All adapters work internally in *scaled* coordinates: each parameter mapped
linearly from [lower, upper] (SI) onto [0, 1], or linearly in its logarithm
for the parameters named in the ``log_scale`` setting.  Distances, length scales and
rates in the settings are in these scaled units unless a docstring says
otherwise.
"""
from __future__ import annotations

import logging
import math
from typing import Protocol, runtime_checkable

import numpy as np

from ..bounds import checked_box
from ..sense import check_sense

__all__ = ["Adapter", "AdapterBase", "GridAdapter", "ParameterSpace", "DEFAULT_MEMORY_LIMIT", "check_positive",
           "check_memory", "check_points_per_dim", "check_length_scales", "check_observation", "regular_grid",
           "flatness"]

log = logging.getLogger(__name__)

DEFAULT_MEMORY_LIMIT = 2 * 1024 ** 3  # bytes (2 GiB)
DEFAULT_GUARD_CONE = 45.0  # deg: the grid points a guard's avoid() leaves out beyond the commanded point


@runtime_checkable
class Adapter(Protocol):
    """One-method-per-step interface of every inner-loop adaptation law.

    Attributes
    ----------
    names : tuple of str
        Controller parameter names it adapts, in the order of every array.
    converged : bool
        True once convergence is detected; from then on :meth:`propose`
        returns :meth:`best` and stays there.
    reduced_mask : ndarray of bool or None
        Mask over the candidate grid / basis vectors of what is still in the
        reduced design space C(k); None for extremum seeking.

    The grid-based laws also have ``avoid(t)``, which an episode with a
    guard (``[inner.guard]``) calls when a plant output leaves its bounds:
    the commanded parameters leave the design space and the adapter
    retreats to its perceived optimum.
    """

    names: tuple

    def reset(self, p0) -> None:
        """Start at p0 (array, SI units) and clear all learned state."""

    def propose(self, t: float) -> np.ndarray:
        """Controller parameters to apply now (SI, inside the bounds)."""

    def observe(self, t: float, p_c, J_inst: float) -> None:
        """The instantaneous index J_inst measured at time t with parameters p_c (SI)."""

    converged: bool

    def best(self) -> np.ndarray:
        """The perceived optimum p_c* (SI)."""

    def optimum_variance(self) -> float:
        """Variance of the index at the perceived optimum."""

    @property
    def reduced_mask(self):
        ...


def check_positive(name: str, value, allow_zero: bool = False, allow_inf: bool = False) -> float:
    """A finite positive float or a ValueError naming the setting."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name}: must be {'>= 0' if allow_zero else 'positive'}, got {v:g}")
    return v


def check_memory(s: int, memory_limit: float, setting: str) -> None:
    """Refuse a basis of s points whose s x s float64 covariance exceeds memory_limit bytes."""
    need = 8.0 * s * s
    if need > memory_limit:
        raise ValueError(f"{setting}: {s} basis points need an s x s float64 covariance of "
                         f"{need / 2 ** 30:.3g} GiB ({need:.4g} bytes), above memory_limit = "
                         f"{memory_limit / 2 ** 30:.3g} GiB; use fewer points per dimension "
                         f"(the grid grows as n^d) or raise memory_limit")


def regular_grid(points_per_dim, d: int) -> np.ndarray:
    """A regular grid over the unit cube [0, 1]^d, shape (prod(n_i), d), last
    coordinate varying fastest."""
    n = np.broadcast_to(np.asarray(points_per_dim, dtype=int), (d,))
    axes = [np.linspace(0.0, 1.0, int(k)) if k > 1 else np.array([0.5]) for k in n]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def check_points_per_dim(points_per_dim, d: int, memory_limit: float, setting: str = "points_per_dim") -> np.ndarray:
    """Validate a points-per-dimension setting (int or one int per parameter)."""
    arr = np.atleast_1d(np.asarray(points_per_dim))
    if arr.ndim != 1 or arr.size not in (1, d):
        raise ValueError(f"{setting}: expected an integer or {d} integers, got {points_per_dim!r}")
    if not np.all(np.equal(np.mod(arr, 1), 0)) or np.any(arr < 2):
        raise ValueError(f"{setting}: expected integers >= 2, got {points_per_dim!r}")
    n = np.broadcast_to(arr.astype(int), (d,)).copy()
    s = int(np.prod(n.astype(float)))
    check_memory(s, memory_limit, setting)
    return n


def check_length_scales(value, d: int, name: str = "length_scale") -> np.ndarray:
    """One positive length scale, or one per parameter, as an array of d."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size not in (1, d):
        raise ValueError(f"{name}: expected a number or {d} numbers, got {np.asarray(value).tolist()}")
    for v in arr:
        check_positive(name, v)
    return np.broadcast_to(arr, (d,)).copy()


def flatness(values: np.ndarray, scale: float | None = None) -> float:
    """Percent-difference flatness of eq 84 (as a fraction):
    |J_max - J_min| / |0.5 (J_max + J_min)|, or |J_max - J_min| / scale when
    a scale is given (for indices whose mean is near zero)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return math.inf
    hi, lo = float(values.max()), float(values.min())  # eqs 85, 86
    den = abs(scale) if scale is not None else abs(0.5 * (hi + lo))
    return abs(hi - lo) / den if den > 0 else (0.0 if hi == lo else math.inf)


class ParameterSpace:
    """Names and bounds of the adapted controller parameters, with the
    map onto the unit cube (linear, or logarithmic per parameter).

    Parameters
    ----------
    names : sequence of str
    lower, upper : array_like, shape (d,)
        Bounds in SI units; lower < upper element-wise.
    log_scale : sequence of str
        Parameters mapped linearly in log p instead of p (positive lower
        bound): a period or a gain spanning a factor of several, whose
        effect is relative, gets even resolution across its range.
    """

    def __init__(self, names, lower, upper, log_scale=()):
        names, lo, hi = checked_box(names, lower, upper, "controller parameter")
        self.names = names
        self.lower = lo
        self.upper = hi
        self.range = hi - lo
        log = set(log_scale or ())
        unknown = sorted(log - set(names))
        if unknown:
            raise ValueError(f"log_scale: {', '.join(unknown)} is not an adapted parameter "
                             f"({', '.join(names)})")
        self.log = np.array([n in log for n in names], dtype=bool)
        bad = [n for n, on_log, low in zip(names, self.log, lo) if on_log and not low > 0]
        if bad:
            raise ValueError(f"log_scale: {bad[0]} needs a positive lower bound for a logarithmic scale")
        self._origin = np.where(self.log, np.log(np.where(self.log, lo, 1.0)), lo)
        self._span = np.where(self.log, np.log(np.where(self.log, hi, 1.0)) - self._origin, self.range)
        # the same constants as Python floats, per axis, for one point at a time (the adapters' per-step path)
        self._axes = tuple(zip(self.log.tolist(), lo.tolist(), hi.tolist(), self._origin.tolist(),
                               self._span.tolist()))
        self._ahead_si = {}    # map_ahead: scaled point -> SI point
        self._ahead_unit = {}  # map_ahead: SI point -> scaled point, as point_to_unit gives it

    @property
    def d(self) -> int:
        return len(self.names)

    def to_unit(self, p) -> np.ndarray:
        """SI -> scaled [0, 1]^d (linear, or in log p on a log_scale axis)."""
        p = np.asarray(p, dtype=float)
        if self.log.any():
            p = np.where(self.log, np.log(np.where(self.log, np.maximum(p, self.lower), 1.0)), p)
        return (p - self._origin) / self._span

    def from_unit(self, u) -> np.ndarray:
        """Scaled -> SI."""
        v = self._origin + np.asarray(u, dtype=float) * self._span
        return np.where(self.log, np.exp(v), v) if self.log.any() else v

    # One point as floats, for every step of an adapter: the same values as to_unit and from_unit give
    # (numpy's exp and log, not math's: they round differently), without the arrays those cost.
    def point_from_unit(self, u) -> list:
        """from_unit of one point given as d floats, as a list of floats."""
        if self._ahead_si and type(u) is tuple and 0.0 not in u:  # (0.0 == -0.0: such keys are not trusted)
            si = self._ahead_si.get(u)
            if si is not None:
                return list(si)
        return [float(np.exp(origin + x * span)) if on_log else origin + x * span
                for (on_log, _, _, origin, span), x in zip(self._axes, u)]

    def point_to_unit(self, p) -> tuple:
        """to_unit of one point of d finite floats clipped onto the bounds, as a
        tuple of floats: to_unit(check_point(p, clip=True)) without the checks,
        for values known to be valid (those an adapter commanded itself)."""
        if self._ahead_unit and 0.0 not in p:
            unit = self._ahead_unit.get(tuple(p))
            if unit is not None:
                return unit
        unit = []
        for (on_log, lo, hi, origin, span), x in zip(self._axes, p):
            x = lo if x < lo else (hi if x > hi else x)  # min(max(x, lo), hi)
            unit.append(((float(np.log(x)) if on_log else x) - origin) / span)
        return tuple(unit)

    def map_ahead(self, units) -> None:
        """Maps the scaled points (tuples of d floats) an adapter is about to
        command, with one numpy exp and one numpy log per logarithmic axis
        for them all, so that point_from_unit and point_to_unit of those
        points (the last run given) look the values up.  The same values,
        element by element, as one point at a time; but a numpy
        transcendental on this machine's wide vector units, called every
        step between the plant's steps, slowed the plant's step by a
        quarter (bench/bench_study_episode.py), and a run of points pays it
        once."""
        si_axes, unit_axes = [], []
        for i, (on_log, lo, hi, origin, span) in enumerate(self._axes):
            v = [origin + u[i] * span for u in units]
            si = np.exp(np.array(v)).tolist() if on_log else v
            clipped = [lo if x < lo else (hi if x > hi else x) for x in si]
            logged = np.log(np.array(clipped)).tolist() if on_log else clipped
            si_axes.append(si)
            unit_axes.append([(x - origin) / span for x in logged])
        si_points = list(zip(*si_axes))
        self._ahead_si = dict(zip(units, si_points))
        self._ahead_unit = dict(zip(si_points, zip(*unit_axes)))

    def check_point(self, p, label: str = "p0", clip: bool = False) -> np.ndarray:
        """A copy of p as a finite float array of shape (d,) inside the bounds,
        or a ValueError; with clip=True values outside the bounds are
        clipped onto them instead (a measured p_c may sit just outside)."""
        arr = np.atleast_1d(np.array(p, dtype=float))
        if arr.shape != (self.d,):
            raise ValueError(f"{label}: expected {self.d} values ({', '.join(self.names)}), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{label}: values must be finite, got {arr.tolist()}")
        if clip:
            return np.clip(arr, self.lower, self.upper)
        tol = 1e-12 * self.range
        out = np.flatnonzero((arr < self.lower - tol) | (arr > self.upper + tol))
        if out.size:
            i = int(out[0])
            raise ValueError(f"{label}: {self.names[i]} = {arr[i]:g} lies outside "
                             f"[{self.lower[i]:g}, {self.upper[i]:g}]")
        return np.clip(arr, self.lower, self.upper)


def check_observation(t, J_inst, t_last):
    """(t, J) as floats, or ValueError: J_inst must be finite and time must
    move forward from the previous observation at t_last (None: the first)."""
    J = float(J_inst)
    if not math.isfinite(J):
        raise ValueError(f"J_inst: must be finite, got {J_inst!r}")
    t = float(t)
    if t_last is not None and t <= t_last:
        raise ValueError(f"t: observations must move forward in time, got {t:g} after {t_last:g}")
    return t, J


class AdapterBase:
    """What the three laws do alike: the parameter space, sense and sample
    time of their settings, and the clock of their observations."""

    def _configure(self, names, lower, upper, sense, dt, log_scale=()) -> int:
        """Set space, names, sense and dt from the settings; returns d."""
        self.space = ParameterSpace(names, lower, upper, log_scale)
        self.names = self.space.names
        self.sense = check_sense(sense)
        self.dt = check_positive("dt", dt)
        return self.space.d

    def _clock(self, t: float) -> float:
        """Record an observation at t: the time since the previous one (dt for the first)."""
        h = self.dt if self.t_last is None else t - self.t_last
        if self.t_first is None:
            self.t_first = t
        self.t_last = t
        return h


class GridAdapter(AdapterBase):
    """The grid-based laws (RGP-C, entropy DoE): a regular grid X of points
    over the scaled space, the reduced space ``mask`` over it that only
    shrinks, commanded parameters u_c moving toward a target on the grid,
    convergence onto the grid point of the best estimate, and avoid() for a
    guard.

    A law calls :meth:`_configure_grid` in its constructor and
    :meth:`_reset_grid` in reset(), and provides ``flatness_scale``,
    ``guard_hold``, ``surface()`` (its estimate of J at every grid point),
    ``_estimates(idx)`` (the same at the grid points idx),
    ``_has_estimate()``, ``_move(t, elapsed)`` (advance u_c),
    ``_target_point()`` and ``_retreat(t)``.
    """

    def _configure_grid(self, names, lower, upper, sense, dt, points_per_dim, log_scale, memory_limit,
                        guard_cone=DEFAULT_GUARD_CONE) -> int:
        d = self._configure(names, lower, upper, sense, dt, log_scale)
        self.guard_cone = check_positive("guard_cone", guard_cone, allow_zero=True)
        if self.guard_cone >= 90.0:
            raise ValueError(f"guard_cone: a half-angle below 90 degrees, got {guard_cone!r}")
        self.memory_limit = check_positive("memory_limit", memory_limit)
        self.points_per_dim = check_points_per_dim(points_per_dim, d, self.memory_limit)
        self.X = regular_grid(self.points_per_dim, d)
        self._grid_points = [tuple(row) for row in self.X.tolist()]  # X as floats, for the per-step moves
        self.mask = None  # made by reset()
        self.converged = False
        return d

    # The commanded point is kept as floats (_u scaled, _p in SI): each step moves it by a few
    # float operations, where small numpy arrays cost a microsecond or more per operation.
    @property
    def u_c(self) -> np.ndarray:
        """The commanded parameters, scaled, shape (d,) (a new array)."""
        return np.array(self._u)

    @u_c.setter
    def u_c(self, value) -> None:
        self._u = tuple(np.asarray(value, dtype=float).tolist())

    @property
    def p_c(self) -> np.ndarray:
        """The commanded parameters, SI, shape (d,) (a new array)."""
        return np.array(self._p)

    @p_c.setter
    def p_c(self, value) -> None:
        self._p = np.asarray(value, dtype=float).tolist()
        self._p_from = None  # not mapped from _u

    def _reset_grid(self, p0) -> None:
        """Command p0 (SI) over the full grid; clear the clock, convergence and guard."""
        self.p_c = self.space.check_point(p0)
        self.u_c = self.space.to_unit(self.p_c)
        self._observed_point = None  # (p, scaled p) of the last observation at a point this adapter commanded
        self.mask = np.ones(self.s, dtype=bool)
        self.mask_changes = 0  # counts the changes of mask (it only shrinks) since reset
        self.converged = False
        self.t_converged = None
        self.t_first = None
        self.t_last = None
        self.t_propose = None
        self.guard_events = 0
        self.t_avoid = None

    def grid_neighbours(self, p) -> list:
        """p (SI) moved to its nearest grid point, then that point and its
        neighbours one grid step up and down each axis (inside the bounds),
        SI, the point first: where a converged answer on this grid (a grid
        point of a noisy estimate) would be off by one step."""
        u = self.space.to_unit(self.space.check_point(p, clip=True))
        steps = 1.0 / (self.points_per_dim - 1)  # (at least 2 points per axis)
        index = np.rint(u / steps)
        points = [index.copy()]
        for axis, n in enumerate(self.points_per_dim):
            for move in (-1, 1):
                moved = index.copy()
                moved[axis] += move
                if 0 <= moved[axis] <= n - 1:
                    points.append(moved)
        return [self.space.from_unit(k * steps) for k in points]

    def _require_reset(self):
        if self.mask is None:
            raise RuntimeError("call reset(p0) before using the adapter")

    @property
    def s(self) -> int:
        """Number of grid points."""
        return self.X.shape[0]

    @property
    def grid(self) -> np.ndarray:
        """The grid in SI units, shape (s, d)."""
        return self.space.from_unit(self.X)

    @property
    def reduced_mask(self) -> np.ndarray:
        """Boolean mask over the grid: the reduced space (None before reset)."""
        return None if self.mask is None else self.mask.copy()

    def _best_index(self) -> int:
        """Grid index of the best estimate over the reduced space."""
        idx = np.flatnonzero(self.mask)
        values = self._estimates(idx)
        return int(idx[np.argmin(values) if self.sense == "min" else np.argmax(values)])

    def _leave_out(self, reject, best: int) -> None:
        """The rejected grid points leave the reduced space; never the perceived optimum (index best)."""
        reject[best] = False
        self.mask &= ~reject
        self.mask_changes += 1

    def _converge(self, t: float) -> None:
        self.converged = True
        self.t_converged = t

    def _accept(self, t, p_c, J_inst):
        """(t, J, u, h) of an observation: u the scaled p_c (a tuple of
        floats), h the time since the previous one; None once converged (the
        model is frozen)."""
        if self.mask is None:
            self._require_reset()
        t, J = check_observation(t, J_inst, self.t_last)
        if self.converged:
            return None
        return t, J, self._observed_unit(p_c), self._clock(t)

    def _observed_unit(self, p_c) -> tuple:
        """p_c (SI) of an observation, clipped onto the bounds and scaled.  A
        p_c equal to the point this adapter commanded (what an episode hands
        back, often the very list propose_values gave) needs no checks
        again; any other is checked as it comes."""
        p = self._p
        if p_c is p or (type(p_c) is list and p_c == p):
            seen = self._observed_point
            if seen is None or seen[0] is not p:
                seen = self._observed_point = (p, self.space.point_to_unit(p))
            return seen[1]
        return tuple(self.space.to_unit(self.space.check_point(p_c, "p_c", clip=True)).tolist())

    @staticmethod
    def _length(delta) -> float:
        """Euclidean length of d floats, bit for bit as np.linalg.norm gives it:
        the square root of numpy's dot (BLAS, which may fuse the multiply-adds
        that a sum of Python products rounds one by one)."""
        if len(delta) == 1:
            return math.sqrt(delta[0] * delta[0])
        v = np.array(delta)
        return math.sqrt(v.dot(v))

    def propose(self, t: float) -> np.ndarray:
        """The commanded parameters moved on by the law; best() once converged."""
        return np.array(self.propose_values(t))

    def propose_values(self, t: float) -> list:
        """propose() as the adapter's own list of floats, for a caller that
        steps it every sample (an episode): the same list object while the
        commanded point stands still, a new one when it moves.  Read it,
        hand it back to observe(); do not modify it."""
        if self.mask is None:
            self._require_reset()
        t = float(t)
        if self.converged:
            self.p_c = self.best()
            self.u_c = self.space.to_unit(self.p_c)
            return self._p
        elapsed = 0.0 if self.t_propose is None else max(t - self.t_propose, 0.0)
        self.t_propose = t
        self._move(t, elapsed)
        if self._p_from != self._u:  # p_c follows u_c, mapped again only when u_c moved
            self._p = self.space.point_from_unit(self._u)
            self._p_from = self._u
        return self._p

    def best(self) -> np.ndarray:
        """Grid point of the best estimate over the reduced space, SI (p0 before any observation)."""
        self._require_reset()
        if not self._has_estimate():
            return self.p_c
        return self.space.from_unit(self.X[self._best_index()])

    def flatness(self) -> float:
        """Flatness of the estimate over the reduced space, eq 84 (eqs 85, 86)."""
        self._require_reset()
        return flatness(self.surface()[self.mask], self.flatness_scale)

    def avoid(self, t: float) -> None:
        """A guard on the plant's outputs failed at the commanded parameters
        u_c on their way to the present target.  The grid points nearest both
        leave the reduced space (the plant is at its limit at u_c, and the
        way to the target is unsafe; never the last point), and so do those
        beyond u_c as seen from the perceived optimum: within ``guard_cone``
        degrees of the direction from the optimum to u_c, seen from u_c
        (further out than where the plant reached its limit; 0: none).  The
        law then heads for that optimum for ``guard_hold`` seconds, during
        which it neither selects a new target nor counts another avoid.  (A
        safety extension, not part of the dissertation.)"""
        self._require_reset()
        t = float(t)
        if self.converged or (self.t_avoid is not None and t - self.t_avoid < self.guard_hold):
            return
        u_c, target = self.u_c, self._target_point()
        unsafe = np.zeros(self.s, dtype=bool)
        for u in (u_c, target):
            if u is not None:
                unsafe[int(np.argmin(((self.X - u) ** 2).sum(axis=1)))] = True
        if self.guard_cone > 0 and self._has_estimate():  # seen from the optimum the law retreats to
            unsafe |= self._beyond(u_c, u_c - self.X[self._best_index()])
        left_out = np.flatnonzero(unsafe & self.mask)
        if len(left_out) >= self.mask.sum():  # never the last point: keep the one nearest u_c
            keep = np.flatnonzero(self.mask)[np.argmin(((self.X[self.mask] - u_c) ** 2).sum(axis=1))]
            left_out = left_out[left_out != keep]
        self.mask[left_out] = False
        self.mask_changes += len(left_out)
        left_out = left_out.tolist()
        self.guard_events += 1
        self.t_avoid = t
        self._retreat(t)
        log.info("guard at t = %.3f s: %d grid points left out %s; back to the perceived optimum", t, len(left_out),
                 left_out[:8])

    def _beyond(self, apex, direction) -> np.ndarray:
        """The grid points within guard_cone degrees of direction, seen from apex (scaled)."""
        length = float(np.linalg.norm(direction))
        if length == 0.0:
            return np.zeros(self.s, dtype=bool)
        rel = self.X - apex
        distance = np.linalg.norm(rel, axis=1)
        return (distance > 0) & (rel @ direction >= math.cos(math.radians(self.guard_cone)) * distance * length)

    def retreating(self, t: float) -> bool:
        """True for guard_hold seconds after an avoid."""
        return self.t_avoid is not None and t - self.t_avoid < self.guard_hold
