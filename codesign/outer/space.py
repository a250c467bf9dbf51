"""The plant design space of the outer loop as a finite candidate set.

The outer loop of chapter 3 works over a discretised plant design space: the
batch is chosen among candidate designs, the response surface is evaluated
on them, and the reduced space P (sections 3.1.2 and 3.2.3) is the subset of
candidates not yet rejected.  :class:`CandidateSet` holds that grid, its map
onto the unit cube (where every model of this package works) and P as a
boolean mask that only ever shrinks.

A discrete axis (an Integer, Boolean or Enumeration plant parameter) takes
its admissible values only; on the unit cube it is the coordinate
(value - lower) / (upper - lower), so the GP and the G-optimal DoE see it as
they see a continuous axis, and every candidate they choose is admissible.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..bounds import checked_box

__all__ = ["CandidateSet", "default_points_per_axis", "discrete_axis", "MAX_DEFAULT_CANDIDATES", "MAX_CANDIDATES",
           "MAX_DEFAULT_POINTS_PER_AXIS", "ALL_VALUES_FACTOR"]

log = logging.getLogger(__name__)

#: Default grids hold at most this many candidates (the models evaluate every one).
MAX_DEFAULT_CANDIDATES = 20000
#: the most candidates a set may hold: the response surface predicts at each (a candidates x observations matrix)
MAX_CANDIDATES = 200_000
#: ... and at most this many points per axis (41 puts a point every 2.5 % of a range).
MAX_DEFAULT_POINTS_PER_AXIS = 41
#: A discrete axis takes all its values while it has at most this many times points_per_axis.
ALL_VALUES_FACTOR = 4


def default_points_per_axis(d: int, budget: float = MAX_DEFAULT_CANDIDATES) -> int:
    """The largest n with n**d <= budget (default 20000), capped at 41 (2D -> 41, 3D -> 27, 4D -> 11)."""
    if d < 1:
        raise ValueError(f"d: expected at least one plant parameter, got {d}")
    n = int(math.floor(budget ** (1.0 / d))) + 1
    while n ** d > budget:  # floating-point roots can overshoot by one
        n -= 1
    return max(2, min(n, MAX_DEFAULT_POINTS_PER_AXIS))


def discrete_axis(values, points_per_axis: int) -> np.ndarray:
    """The candidate values of a discrete axis (its admissible values, increasing).

    Every value while there are at most ALL_VALUES_FACTOR (4) times
    ``points_per_axis`` of them (an enumeration's items, a boolean, a short
    integer range); else ``points_per_axis`` of them evenly spaced by index,
    both ends included (a long integer range: evenly spaced integers)."""
    n = len(values)
    if n <= ALL_VALUES_FACTOR * points_per_axis:
        return np.array([float(values[i]) for i in range(n)])
    picks = np.unique(np.round(np.linspace(0.0, n - 1.0, points_per_axis)).astype(int))
    return np.array([float(values[int(i)]) for i in picks])


class CandidateSet:
    """The plant design space as a finite candidate set (a regular grid), with
    the reduced space P as a mask.

    Parameters
    ----------
    names : sequence of str
        Plant parameter names, in the order of every array's columns.
    lower, upper : array_like, shape (d,)
        Bounds in SI units; lower < upper for every parameter.
    points_per_axis : int or sequence of int, optional
        Grid points per parameter (>= 2), the same for all or one per
        parameter.  Default: the largest n with n**d <= 20000, capped at 41
        (with discrete axes, the continuous ones share what their values leave
        of the 20000).
    values : sequence, optional
        Per parameter, None for a continuous axis or its admissible values
        (increasing, inside [lower, upper]; e.g. a ``range``) for a discrete
        one, whose candidates are :func:`discrete_axis` of them.

    Attributes
    ----------
    names : tuple of str
    lower, upper : ndarray, shape (d,)
        Bounds, SI.
    points_per_axis : ndarray of int, shape (d,)
        The candidates on each axis (a discrete axis: how many of its values).
    axes : tuple of ndarray
        Each axis's candidate values, SI.
    discrete : ndarray of bool, shape (d,)
    points : ndarray, shape (N, d)
        The candidates in SI units; the last parameter varies fastest.
    unit : ndarray, shape (N, d)
        The same candidates mapped linearly onto [0, 1]^d.
    mask : ndarray of bool, shape (N,)
        The reduced space P: True where a candidate has not been rejected.
        Starts all True.  It is read-only; assign a new mask to shrink it
        (``cs.mask = cs.mask & keep`` or :meth:`shrink`): an assignment that
        would re-admit a rejected candidate raises ValueError.
    """

    def __init__(self, names, lower, upper, points_per_axis=None, values=None):
        names, lo, hi = checked_box(names, lower, upper, "plant parameter")
        d = len(names)
        values = self._checked_values(names, lo, hi, values)
        if points_per_axis is None:
            n_axis = np.full(d, default_points_per_axis(d), dtype=int)
        else:
            arr = np.atleast_1d(np.asarray(points_per_axis))
            if arr.ndim != 1 or arr.size not in (1, d) or not np.issubdtype(arr.dtype, np.number):
                raise ValueError(f"points_per_axis: expected an integer or {d} integers, got {points_per_axis!r}")
            if not np.all(np.mod(arr, 1) == 0) or np.any(arr < 2):
                raise ValueError(f"points_per_axis: expected integers >= 2, got {points_per_axis!r}")
            n_axis = np.broadcast_to(arr.astype(int), (d,)).copy()
        self.names = names
        self.lower = lo
        self.upper = hi
        self.discrete = np.array([v is not None for v in values], dtype=bool)
        discrete = {i: discrete_axis(v, int(n_axis[i])) for i, v in enumerate(values) if v is not None}
        if points_per_axis is None and discrete and len(discrete) < d:
            # the continuous axes share what the discrete axes' values leave of the default budget
            budget = MAX_DEFAULT_CANDIDATES / float(np.prod([len(a) for a in discrete.values()]))
            n_axis[~self.discrete] = default_points_per_axis(d - len(discrete), max(budget, 1.0))
        for i, a in discrete.items():
            n_axis[i] = len(a)
        total = math.prod(int(k) for k in n_axis)
        if total > MAX_CANDIDATES:
            most = int(MAX_CANDIDATES ** (1.0 / d))
            raise ValueError(f"{' x '.join(str(int(k)) for k in n_axis)} = {total:.3g} candidate designs, more "
                             f"than the {MAX_CANDIDATES} the response surface is predicted at: at most {most} per "
                             f"axis for {d} axes")
        self.points_per_axis = n_axis
        axes = [np.linspace(0.0, 1.0, int(k)) if i not in discrete else (discrete[i] - lo[i]) / (hi[i] - lo[i])
                for i, k in enumerate(n_axis)]
        mesh = np.meshgrid(*axes, indexing="ij")
        self.unit = np.stack([m.ravel() for m in mesh], axis=1)
        self.unit.flags.writeable = False
        self._unit_axes = tuple(axes)
        self.points = self.from_unit(self.unit)
        if discrete:  # the admissible values exactly, not lower + unit * range rounded
            value_mesh = np.meshgrid(*[discrete.get(i, np.zeros(len(a))) for i, a in enumerate(axes)], indexing="ij")
            for i in discrete:
                self.points[:, i] = value_mesh[i].ravel()
        self.axes = tuple(discrete[i] if i in discrete else lo[i] + axes[i] * (hi[i] - lo[i]) for i in range(d))
        self.points.flags.writeable = False
        self._mask = np.ones(self.unit.shape[0], dtype=bool)
        self._mask.flags.writeable = False
        log.debug("candidate set %s: %d points (%s per axis)", names, self.size, n_axis.tolist())

    @staticmethod
    def _checked_values(names, lo, hi, values):
        """None per axis, or each axis's admissible values (increasing, at least two, inside the bounds)."""
        d = len(names)
        if values is None:
            return (None,) * d
        values = tuple(values)
        if len(values) != d:
            raise ValueError(f"values: expected {d} entries (None or admissible values per name), got {len(values)}")
        for name, a, b, v in zip(names, lo, hi, values):
            if v is None:
                continue
            first, last = float(v[0]) if len(v) else math.nan, float(v[-1]) if len(v) else math.nan
            increasing = isinstance(v, range) and v.step > 0 or all(float(v[i]) < float(v[i + 1])
                                                                    for i in range(len(v) - 1))
            if len(v) < 2 or not increasing or not a <= first or not last <= b:
                raise ValueError(f"values: {name!r} needs at least two increasing admissible values inside "
                                 f"[{a:g}, {b:g}], got {v!r}")
        return values

    # ------------------------------------------------------------------ shape
    @property
    def d(self) -> int:
        """Number of plant parameters."""
        return len(self.names)

    @property
    def size(self) -> int:
        """Number of candidates N."""
        return self.unit.shape[0]

    @property
    def range(self) -> np.ndarray:
        """upper - lower, SI."""
        return self.upper - self.lower

    # ------------------------------------------------------------------ mask
    @property
    def mask(self) -> np.ndarray:
        return self._mask

    @mask.setter
    def mask(self, new_mask) -> None:
        new = np.asarray(new_mask)
        if new.shape != (self.size,) or new.dtype != bool:
            raise ValueError(f"mask: expected a bool array of shape ({self.size},), got {new.dtype} {new.shape}")
        grown = np.flatnonzero(new & ~self._mask)
        if grown.size:
            raise ValueError(f"mask: the reduced space only shrinks, but {grown.size} rejected candidates would "
                             f"return (first index {int(grown[0])})")
        fresh = new.copy()
        fresh.flags.writeable = False
        self._mask = fresh

    def shrink(self, keep) -> np.ndarray:
        """Intersect the reduced space with ``keep`` (bool, shape (N,)); returns the new mask."""
        keep = np.asarray(keep)
        if keep.shape != (self.size,) or keep.dtype != bool:
            raise ValueError(f"keep: expected a bool array of shape ({self.size},), got {keep.dtype} {keep.shape}")
        self.mask = self._mask & keep
        return self._mask

    def reduced_percent(self) -> float:
        """Percent of the candidates rejected so far: 100 (1 - mean(mask))."""
        return 100.0 * (1.0 - float(self._mask.mean()))

    # ------------------------------------------------------------------ maps
    def _check_points(self, X, label: str) -> np.ndarray:
        arr = np.array(X, dtype=float)
        if arr.ndim == 1 and arr.shape == (self.d,):
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.d:
            raise ValueError(f"{label}: expected shape (n, {self.d}) ({', '.join(self.names)}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{label}: values must be finite")
        return arr

    def to_unit(self, X) -> np.ndarray:
        """SI points (n, d) -> unit-cube coordinates (n, d)."""
        return (self._check_points(X, "X") - self.lower) / self.range

    def from_unit(self, U) -> np.ndarray:
        """Unit-cube coordinates (n, d) -> SI points (n, d)."""
        return self.lower + self._check_points(U, "U") * self.range

    def nearest(self, X) -> np.ndarray:
        """Index of the grid candidate nearest to each SI point of X (n, d).

        On a grid the nearest node is found axis by axis (on a discrete axis,
        its nearest value); points outside the bounds map onto the nearest
        boundary node.
        """
        U = self.to_unit(X)
        steps = (self.points_per_axis - 1).astype(float)
        k = np.clip(np.floor(U * steps + 0.5), 0, steps).astype(np.int64)
        for i in np.flatnonzero(self.discrete):  # values need not be evenly spaced
            k[:, i] = np.argmin(np.abs(U[:, i, None] - self._unit_axes[i][None, :]), axis=1)
        # flat index of a C-ordered grid, last axis fastest
        strides = np.array([int(np.prod(self.points_per_axis[i + 1:])) for i in range(self.d)], dtype=np.int64)
        return k @ strides

    def as_dict(self, x) -> dict:
        """One SI point (d,) as {name: float}."""
        x = np.asarray(x, dtype=float).reshape(self.d)
        return {n: float(v) for n, v in zip(self.names, x)}

    def __repr__(self) -> str:
        return (f"CandidateSet(names={self.names!r}, points_per_axis={self.points_per_axis.tolist()}, "
                f"N={self.size}, reduced={self.reduced_percent():.1f}%)")
