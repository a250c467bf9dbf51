"""The two outer-loop strategies of chapter 3, and a model-free baseline, as ask/tell objects.

- :class:`GPBatchBO` (section 3.2, Fig 11): a GP response surface (eqs 40-43,
  per-episode noise variance of eq 90), a batch by local penalisation
  (eqs 44-46), reduction by confidence bounds (eqs 47-49).
- :class:`GOptimalDoE` (section 3.1, Fig 10): a G-optimal batch for a
  quadratic model (eqs 30-31), a distance-weighted response surface fitted on
  training points with K_r tuned on validation points (eqs 32-34), reduction
  by a z-test (eq 35).
- :class:`LatinHypercubeSearch`: no model, no reduction; every batch a
  fresh random Latin hypercube over the whole space, the perceived optimum
  the best design observed.  Not in the dissertation: the baseline a
  model-based strategy has to beat (bench/bench_study.py).

All share one cycle, driven by the study::

    X = strategy.propose(n, rng)          # pure: no state changes
    ... run the episodes ...
    strategy.tell(X_ok, J_ok, var_ok)     # successful episodes (any order, any number of calls)
    strategy.exclude(X_failed)            # failed designs: never proposed again, no made-up J
    summary = strategy.update(rng)        # refit, shrink candidates.mask, perceived optimum

Decisions depend only on the calls made and the generators passed, so a study
resumed by replaying tell / exclude / update with
``rng = np.random.default_rng([seed, iteration])`` reaches bit-identical
decisions.  The data are put in a canonical order (sorted by design, then
value) before every fit, so the order in which results arrive does not
matter either.
"""
from __future__ import annotations

import abc
import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..bounds import positive_interval
from .batch_bo import ACQUISITIONS, local_penalisation_batch, maximin_batch, maximin_latin_hypercube
from .feasibility import FeasibilityClassifier
from .gdoe import DistanceWeightedRegression, g_optimal_batch, z_test_mask
from .gp import NOISE_MODES, GaussianProcess
from .reduction import confidence_mask, flatness_percent, perceived_optimum
from .space import CandidateSet
from ..sense import check_sense

__all__ = ["IterationSummary", "GPBatchBO", "GOptimalDoE", "LatinHypercubeSearch", "STRATEGIES", "make_strategy", "INITIAL_DESIGNS",
           "LIKELY_FEASIBLE"]

log = logging.getLogger(__name__)

# Told points may sit this far outside the bounds (unit-cube units) from rounding in a round trip.
_BOUND_TOL = 1e-9

#: First batches of GPBatchBO (setting initial_design).
INITIAL_DESIGNS = ("maximin_lhs", "maximin")
#: The perceived optimum is taken among candidates at least this likely to succeed (when any is).
LIKELY_FEASIBLE = 0.5


@dataclass
class IterationSummary:
    """What one update() decided, for the store and the reports.

    Attributes
    ----------
    best_point : dict
        Perceived optimum p*, {name: SI value}.
    best_index : int
        Its index in the candidate set.
    predicted_J : float
        Response-surface mean at p*.
    predicted_sd : float
        Its standard deviation: the GP posterior sd (sqrt of eq 43), or S
        (eq 34) for the G-optimal strategy.
    reduced_percent : float
        Percent of the candidates rejected so far (cumulative).
    flatness_percent : float
        100 (max - min) / |best| of the mean over the reduced space.
    model : dict
        The fitted model for the record (GP hyperparameters, or K_r and S).
    iteration : int
        0 for the first update.
    n_successful : int
        Successful episodes the model was fitted on.
    n_remaining : int
        Candidates still in the reduced space.
    """

    best_point: dict
    best_index: int
    predicted_J: float
    predicted_sd: float
    reduced_percent: float
    flatness_percent: float
    model: dict = field(default_factory=dict)
    iteration: int = 0
    n_successful: int = 0
    n_remaining: int = 0

    def to_dict(self) -> dict:
        """A JSON-ready copy."""
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------- setting checks
def _number(name, value, minimum=0.0, strict=False, maximum=None):
    if isinstance(value, bool):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < minimum or (strict and v == minimum) or (maximum is not None and v >= maximum):
        rel = ">" if strict else ">="
        upper = f" and < {maximum:g}" if maximum is not None else ""
        raise ValueError(f"{name}: expected a finite number {rel} {minimum:g}{upper}, got {value!r}")
    return v


def _integer(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _choice(name, value, options):
    if value not in options:
        raise ValueError(f"{name}: expected one of {', '.join(options)}, got {value!r}")
    return value


def _flag(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: expected true or false, got {value!r}")
    return bool(value)


class _OuterStrategy(abc.ABC):
    """Data bookkeeping and the propose / tell / exclude / update cycle shared by both strategies."""

    #: name -> (default, description); subclasses fill it.
    SETTINGS: dict = {}
    _CHECKS: dict = {}

    def __init__(self, candidates: CandidateSet, sense: str, **settings):
        if not isinstance(candidates, CandidateSet):
            raise ValueError(f"candidates: expected a CandidateSet, got {type(candidates).__name__}")
        check_sense(sense)
        unknown = [k for k in settings if k not in self.SETTINGS]
        if unknown:
            raise ValueError(f"{unknown[0]}: not a setting of {type(self).__name__}; "
                             f"known settings: {', '.join(self.SETTINGS)}")
        resolved = {name: default for name, (default, _) in self.SETTINGS.items()}
        resolved.update(settings)
        self.settings = {name: self._CHECKS[name](name, value) for name, value in resolved.items()}
        self.candidates = candidates
        self.sense = sense
        d = candidates.d
        self._X = np.zeros((0, d))  # successful designs, unit cube
        self._y = np.zeros(0)
        self._noise = np.zeros(0)  # per-point variance, NaN where none was given
        self._excluded = np.zeros(candidates.size, dtype=bool)
        self._failed = np.zeros((0, d))  # failed designs, unit cube
        self.iteration = 0
        self.history: list[IterationSummary] = []  # append-only, one record per update
        self.fit_memo = None  # codesign.outer.fitmemo mapping for the fits of update (a study's store sets one)

    # ------------------------------------------------------------------ data in
    def _unit_points(self, X, label):
        X = np.asarray(X, dtype=float)
        if X.ndim == 1 and X.size == self.candidates.d:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.candidates.d:
            raise ValueError(f"{label}: expected shape (n, {self.candidates.d}) "
                             f"({', '.join(self.candidates.names)}), got {X.shape}")
        U = self.candidates.to_unit(X) if X.shape[0] else np.zeros((0, self.candidates.d))
        outside = np.flatnonzero(np.any((U < -_BOUND_TOL) | (U > 1 + _BOUND_TOL), axis=1))
        if outside.size:
            raise ValueError(f"{label}: point {X[outside[0]].tolist()} lies outside the bounds "
                             f"{self.candidates.lower.tolist()} .. {self.candidates.upper.tolist()}")
        return np.clip(U, 0.0, 1.0)

    def tell(self, X, y, noise_var=None) -> None:
        """Add successful episodes (cumulative).

        Parameters
        ----------
        X : array_like, shape (n, d)
            Plant designs, SI.
        y : array_like, shape (n,)
            Their performance index J in the natural sense (the one that
            ``sense`` minimises or maximises).
        noise_var : float or array_like, shape (n,), optional
            Variance of each J in y's units squared (eq 90, the inner loop's
            optimum_variance() scaled to J); None when unknown.
        """
        U = self._unit_points(X, "X")
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size != U.shape[0]:
            raise ValueError(f"y: expected {U.shape[0]} values, got {y.size}")
        if not np.all(np.isfinite(y)):
            raise ValueError("y: values must be finite; report a failed episode with exclude(), not tell()")
        if noise_var is None:
            nv = np.full(y.size, np.nan)
        else:
            nv = np.broadcast_to(np.asarray(noise_var, dtype=float), (y.size,)).copy()
            if not np.all(np.isfinite(nv)) or np.any(nv < 0):
                raise ValueError("noise_var: expected finite values >= 0")
        self._X = np.vstack([self._X, U])
        self._y = np.concatenate([self._y, y])
        self._noise = np.concatenate([self._noise, nv])
        self._told(y.size)

    def _told(self, n_new):
        """Hook for subclasses that track the points told since the last update."""

    def exclude(self, X) -> None:
        """Mark failed designs (SI, shape (n, d)): their nearest candidates are never proposed again (and
        GPBatchBO learns from them where designs fail)."""
        U = self._unit_points(X, "X")
        if U.shape[0]:
            self._excluded[self.candidates.nearest(self.candidates.from_unit(U))] = True
            self._failed = np.vstack([self._failed, U])

    @property
    def excluded(self) -> np.ndarray:
        """Bool mask over the candidates of failed designs (a copy)."""
        return self._excluded.copy()

    @property
    def n_successful(self) -> int:
        return int(self._y.size)

    @property
    def n_failed(self) -> int:
        return int(self._failed.shape[0])

    def _canonical(self, rows=None):
        """Indices of the data (or of ``rows``) sorted by design, then value, then variance."""
        rows = np.arange(self._y.size) if rows is None else np.asarray(rows)
        X, y, nv = self._X[rows], self._y[rows], np.nan_to_num(self._noise[rows], nan=-1.0)
        keys = [nv, y] + [X[:, k] for k in reversed(range(X.shape[1]))]
        return rows[np.lexsort(keys)]

    # ------------------------------------------------------------------ ask
    def _evaluated(self) -> np.ndarray:
        """Bool mask over the candidates of the successful designs run so far."""
        run = np.zeros(self.candidates.size, dtype=bool)
        if self._y.size:
            run[self.candidates.nearest(self.candidates.from_unit(self._X))] = True
        return run

    def _available(self) -> np.ndarray:
        return np.flatnonzero(self.candidates.mask & ~self._excluded)

    def propose(self, n, rng) -> np.ndarray:
        """The next batch: n distinct candidates of the reduced space, none excluded.

        Pure: the strategy's state does not change (only ``rng`` advances).

        Parameters
        ----------
        n : int
            Batch size; fewer rows come back only when fewer candidates remain.
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (k, d)
            Plant designs, SI.
        """
        n = _integer("n", n, 1)
        available = self._available()
        if available.size == 0:
            log.warning("propose: no candidate left in the reduced space outside the failed designs")
            return np.zeros((0, self.candidates.d))
        chosen = available[self._propose_indices(available, n, rng)]
        return np.array(self.candidates.points[chosen])

    # ------------------------------------------------------------------ update
    def update(self, rng) -> IterationSummary:
        """Refit the response surface, shrink candidates.mask, find the perceived optimum.

        Raises
        ------
        ValueError
            When no successful episode has been told.
        """
        if self._y.size == 0:
            raise ValueError("update: no successful episodes to fit the response surface on "
                             "(every episode so far failed, or none was told)")
        mean, var, model, keep_rule = self._fit(rng)
        cs = self.candidates
        pool = self._optimum_pool(cs.mask & ~self._excluded)
        optimum = perceived_optimum(mean, pool if pool.any() else cs.mask, self.sense)
        cs.mask = keep_rule(mean, var, cs.mask, optimum)
        summary = IterationSummary(
            best_point=cs.as_dict(cs.points[optimum]),
            best_index=int(optimum),
            predicted_J=float(mean[optimum]),
            predicted_sd=float(math.sqrt(max(var[optimum], 0.0))),
            reduced_percent=cs.reduced_percent(),
            flatness_percent=flatness_percent(mean, cs.mask, self.sense),
            model=model,
            iteration=self.iteration,
            n_successful=self.n_successful,
            n_remaining=int(cs.mask.sum()),
        )
        self.history.append(summary)
        self.iteration += 1
        log.info("outer iteration %d: best %s, J = %.6g +- %.3g, reduced %.1f %%", summary.iteration,
                 summary.best_point, summary.predicted_J, summary.predicted_sd, summary.reduced_percent)
        return summary

    def _optimum_pool(self, pool):
        """The candidates the perceived optimum is chosen among (a subclass may narrow ``pool``)."""
        return pool

    def feasibility(self, X):
        """P(a design succeeds) at SI designs X (n, d) as the last update learned it, or None when no
        model of failure was fitted (no failed episode, or a strategy without one)."""
        return None

    @abc.abstractmethod
    def predict(self, X):
        """Response-surface mean and variance at SI designs X (n, d), for reports and figures."""

    @abc.abstractmethod
    def _propose_indices(self, available, n, rng):
        """Indices into ``available`` (candidate indices) of the batch."""

    @abc.abstractmethod
    def _fit(self, rng):
        """(mean, var over all candidates, model record, keep(mean, var, mask, optimum) -> new mask)."""


class GPBatchBO(_OuterStrategy):
    """GP-based outer loop (section 3.2, Fig 11).

    update(): a :class:`GaussianProcess` on all successful episodes (eqs
    40-43, per-episode variance on the diagonal as in eq 90), then the
    confidence-bound reduction of eqs 47-49.  propose(): local penalisation
    (eqs 44-46) over the reduced space with M the best J observed; before
    the first update, a maximin Latin hypercube drawn from the rng (or the
    deterministic greedy maximin batch, ``initial_design = "maximin"``).

    Once an episode has failed (``feasibility`` on), update() also fits a
    :class:`FeasibilityClassifier` on the succeeded and failed designs: the
    acquisition is multiplied by P(success) (the batch of eq 44 maximises
    g(alpha) P prod phi; with ``batch_above``, over the candidates with P at
    least that), p* is the best mean among candidates with P >= 0.5, and
    the reduction also rejects candidates with P < ``infeasible_below``.
    Without a failed episode nothing of this runs: the decisions are those
    of the strategy without it.

    Parameters
    ----------
    candidates : CandidateSet
        The plant design space; update() shrinks its mask.
    sense : {"min", "max"}
    **settings
        See :attr:`SETTINGS`.
    """

    SETTINGS = {
        "acquisition": ("variance", "acquisition of eq 44: 'variance' (the dissertation, g = identity), "
                                    "'ei' or 'ucb' (g = softplus)"),
        "beta": (2.0, "standard-deviation multiplier of 'ucb'"),
        "k_conf": (1.96, "confidence multiplier of eqs 47-48 (1.96: 95 %)"),
        "noise": ("given+fitted", "GP noise: 'given' (episode variances only), 'given+fitted' "
                                  "(plus a fitted floor), 'fitted' (one homoscedastic variance)"),
        "restarts": (5, "random restarts of the marginal-likelihood fit"),
        "lengthscale_bounds": ((0.02, 10.0), "bounds of each GP length scale, unit-cube units"),
        "min_distance": (1e-9, "no two batch points closer than this, unit-cube units"),
        "repeat_designs": (False, "propose designs already run again (noisy experiments); off, a batch takes "
                                  "only designs not yet run (a simulation repeats itself exactly)"),
        "initial_design": ("maximin_lhs", "first batch: 'maximin_lhs' (the best of initial_starts Latin "
                                          "hypercubes drawn from the seed, by their smallest distance) or "
                                          "'maximin' (greedy maximin from the centre: the seed does not change it)"),
        "initial_starts": (64, "Latin hypercubes drawn for the 'maximin_lhs' first batch"),
        "feasibility": (True, "once an episode has failed, learn P(design succeeds) from the failed and "
                              "successful episodes (GP classification) and weight the batch by it"),
        "infeasible_below": (0.025, "the reduction rejects candidates whose P(success) is below this "
                                    "(0.025 = Phi(-1.96), the confidence of each bound of eqs 47-48)"),
        "batch_above": (0.0, "a batch takes only candidates whose P(success) is at least this (the batch's "
                             "size of them with the highest P where fewer are); 0: any, weighted by P"),
    }
    _CHECKS = {
        "acquisition": lambda n, v: _choice(n, v, ACQUISITIONS),
        "beta": lambda n, v: _number(n, v),
        "k_conf": lambda n, v: _number(n, v),
        "noise": lambda n, v: _choice(n, v, NOISE_MODES),
        "restarts": lambda n, v: _integer(n, v, 0),
        "lengthscale_bounds": positive_interval,
        "min_distance": lambda n, v: _number(n, v),
        "repeat_designs": _flag,
        "initial_design": lambda n, v: _choice(n, v, INITIAL_DESIGNS),
        "initial_starts": lambda n, v: _integer(n, v, 1),
        "feasibility": _flag,
        "infeasible_below": lambda n, v: _number(n, v, 0.0, maximum=0.5),
        "batch_above": lambda n, v: _number(n, v, 0.0, maximum=1.0),
    }

    def __init__(self, candidates: CandidateSet, sense: str, **settings):
        super().__init__(candidates, sense, **settings)
        self.gp_ = None
        self.best_observed_ = None
        self.classifier_ = None  # the FeasibilityClassifier of the last update, None without failures
        self.feasible_log_ = None  # log P(success) at every candidate, from it

    def _propose_indices(self, available, n, rng):
        if self.gp_ is None:
            if self.settings["initial_design"] == "maximin":
                return maximin_batch(self.candidates.unit[available], n, existing_unit=self._X)
            return maximin_latin_hypercube(self.candidates.unit[available], n, rng,
                                           starts=self.settings["initial_starts"], existing_unit=self._X)
        s = self.settings
        pool = np.arange(available.size)
        if not s["repeat_designs"]:
            # a simulation repeats itself exactly: a design already run adds nothing (the batch may come out
            # smaller, or empty once every design of the reduced space has run)
            pool = np.flatnonzero(~self._evaluated()[available])
            if pool.size == 0:
                return pool
        weight = None if self.feasible_log_ is None else self.feasible_log_[available[pool]]
        if weight is not None and s["batch_above"] > 0:
            likely = np.flatnonzero(weight >= math.log(s["batch_above"]))
            if likely.size < min(n, pool.size):  # too few: the most likely to succeed
                likely = np.sort(np.argsort(-weight, kind="stable")[:min(n, pool.size)])
            pool, weight = pool[likely], weight[likely]
        chosen = local_penalisation_batch(self.gp_, self.candidates.unit[available[pool]], n, self.sense,
                                          self.best_observed_, acquisition=s["acquisition"], beta=s["beta"],
                                          rng=rng, min_distance=s["min_distance"], log_weight=weight)
        return pool[chosen]

    def _fit_feasibility(self, rng):
        """The classifier on the succeeded and failed designs (canonical order), or None without a failure."""
        if not self.settings["feasibility"] or self._failed.shape[0] == 0:
            return None
        ok = self._X[self._canonical()]
        failed = self._failed[np.lexsort(self._failed.T[::-1])]  # sorted by design: arrival order does not matter
        return FeasibilityClassifier(memo=self.fit_memo).fit(np.vstack([ok, failed]),
                                           np.r_[np.ones(ok.shape[0], bool), np.zeros(failed.shape[0], bool)], rng)

    def _optimum_pool(self, pool):
        if self.feasible_log_ is None:
            return pool
        likely = pool & (self.feasible_log_ >= math.log(LIKELY_FEASIBLE))
        return likely if likely.any() else pool

    def _fit(self, rng):
        s = self.settings
        order = self._canonical()
        X, y, nv = self._X[order], self._y[order], self._noise[order]
        if s["noise"] == "given":
            if np.any(np.isnan(nv)):
                raise ValueError("noise: 'given' needs noise_var for every successful episode; "
                                 "use 'given+fitted' or 'fitted' when some are unknown")
            noise_var = nv
        elif s["noise"] == "given+fitted":
            noise_var = np.nan_to_num(nv, nan=0.0)
        else:
            noise_var = None
        gp = GaussianProcess(noise=s["noise"], restarts=s["restarts"],
                             lengthscale_bounds=s["lengthscale_bounds"], memo=self.fit_memo).fit(X, y, noise_var, rng)
        self.gp_ = gp
        self.best_observed_ = float(y.min() if self.sense == "min" else y.max())
        mean, var = gp.predict(self.candidates.unit)
        model = dict(gp.hyperparameters, best_observed=self.best_observed_)
        classifier = self._fit_feasibility(rng)  # after the GP: its restarts draw what they drew without failures
        self.classifier_ = classifier
        self.feasible_log_ = None if classifier is None else classifier.log_probability(self.candidates.unit)

        def keep(mean, var, mask, optimum):
            if classifier is None:
                return confidence_mask(mean, var, mask, self.sense, s["k_conf"], optimum=optimum)  # eqs 47-49
            # A p* that may fail is no safe reference for eq 49: the bound is taken at the best candidate
            # known to succeed (run successfully, or P(success) >= 1 - infeasible_below), p* is kept anyway.
            safe = self._evaluated() | (self.feasible_log_ >= math.log1p(-s["infeasible_below"]))
            reference = perceived_optimum(mean, mask & safe, self.sense) if (mask & safe).any() else optimum
            new = confidence_mask(mean, var, mask, self.sense, s["k_conf"], optimum=reference)
            infeasible = (self.feasible_log_ < math.log(s["infeasible_below"]) if s["infeasible_below"] > 0
                          else np.zeros(mask.size, dtype=bool))
            new[optimum] = new[reference] = True  # both were in the mask (perceived_optimum chose them there)
            infeasible[optimum] = False
            infeasible &= ~self._evaluated()  # a design that has run successfully is feasible, whatever P says
            model["feasibility"] = dict(classifier.hyperparameters, infeasible_below=s["infeasible_below"],
                                        probability_at_optimum=float(math.exp(self.feasible_log_[optimum])),
                                        reference_index=int(reference),
                                        rejected_infeasible=int((new & infeasible).sum()))
            return new & ~infeasible

        return mean, var, model, keep

    def feasibility(self, X):
        """P(success) at SI designs X (n, d) from the last update's classifier, or None without one."""
        if self.classifier_ is None:
            return None
        return self.classifier_.probability(self.candidates.to_unit(X))

    def predict(self, X):
        """GP posterior mean and variance of J (eqs 42-43) at SI designs X (n, d)."""
        if self.gp_ is None:
            raise RuntimeError("predict: call update() first")
        return self.gp_.predict(self.candidates.to_unit(X))


class GOptimalDoE(_OuterStrategy):
    """Optimal-DoE outer loop (section 3.1, Fig 10).

    propose(): a G-optimal batch for a full quadratic model over the
    reduced space (eqs 30-31), augmenting the successful points already in
    it.  update(): the episodes told since the last update are split into
    training and validation points (rng, after a canonical sort); the
    distance-weighted surface of eqs 32-33 uses all training points so far,
    K_r minimises the validation RMS S (eq 34, golden section), and the
    z-test of eq 35 shrinks the space once S rests on at least
    ``min_validation`` residuals (validation points, or leave-one-out
    residuals of the training points while no batch of 3 or more has given
    validation points).

    Parameters
    ----------
    candidates : CandidateSet
    sense : {"min", "max"}
    **settings
        See :attr:`SETTINGS`.
    """

    SETTINGS = {
        "validation_fraction": (0.25, "share of each batch held out for S (eq 34); at least one point "
                                      "when the batch has 3 or more successful episodes"),
        "z_threshold": (1.96, "z-test threshold of eq 35 (1.96: 95 %)"),
        "K_r_bounds": ((1e-2, 1e4), "golden-section search interval of K_r (eq 33), 1 / unit-cube length^2"),
        "augment": (True, "choose each batch to complement the successful points already in the reduced space"),
        "exchange_starts": (3, "Fedorov exchange runs (one greedy start, the rest random)"),
        "min_validation": (4, "the z-test rejects nothing until S rests on this many residuals: an RMS of "
                              "fewer points is too uncertain for a 95 % test"),
    }
    _CHECKS = {
        "validation_fraction": lambda n, v: _number(n, v, 0.0, strict=True, maximum=1.0),
        "z_threshold": lambda n, v: _number(n, v),
        "K_r_bounds": positive_interval,
        "augment": _flag,
        "exchange_starts": lambda n, v: _integer(n, v, 1),
        "min_validation": lambda n, v: _integer(n, v, 1),
    }

    _UNASSIGNED, _TRAIN, _VALIDATION = -1, 0, 1

    def __init__(self, candidates: CandidateSet, sense: str, **settings):
        super().__init__(candidates, sense, **settings)
        self._role = np.zeros(0, dtype=int)
        self.dwr_ = None

    def _told(self, n_new):
        self._role = np.concatenate([self._role, np.full(n_new, self._UNASSIGNED)])

    def _propose_indices(self, available, n, rng):
        existing = None
        if self.settings["augment"] and self._y.size:
            cs = self.candidates
            order = self._canonical()
            inside = cs.mask[cs.nearest(cs.from_unit(self._X[order]))]
            existing = self._X[order[inside]]
        # G-optimal designs do not repeat points (section 3.1.1): leave out the designs already run
        # while enough others remain
        if self._y.size:
            fresh = np.flatnonzero(~self._evaluated()[available])
            if fresh.size >= n:
                chosen = g_optimal_batch(self.candidates.unit[available[fresh]], n, rng, existing_unit=existing,
                                         starts=self.settings["exchange_starts"])
                return fresh[chosen]
        return g_optimal_batch(self.candidates.unit[available], n, rng, existing_unit=existing,
                               starts=self.settings["exchange_starts"])

    def _assign_roles(self, rng):
        new = self._canonical(np.flatnonzero(self._role == self._UNASSIGNED))
        if new.size == 0:
            return
        n_val = 0
        if new.size >= 3:
            n_val = min(new.size - 1, max(1, int(round(self.settings["validation_fraction"] * new.size))))
        role = np.full(new.size, self._TRAIN)
        role[rng.permutation(new.size)[:n_val]] = self._VALIDATION
        self._role[new] = role

    def _fit(self, rng):
        self._assign_roles(rng)
        train = self._canonical(np.flatnonzero(self._role == self._TRAIN))
        val = self._canonical(np.flatnonzero(self._role == self._VALIDATION))
        dwr = DistanceWeightedRegression(K_r_bounds=self.settings["K_r_bounds"])
        if val.size:
            dwr.fit(self._X[train], self._y[train], self._X[val], self._y[val])  # eq 34 on validation points
        else:
            dwr.fit(self._X[train], self._y[train])  # leave-one-out S until a batch of 3 or more arrives
        self.dwr_ = dwr
        mean = dwr.predict(self.candidates.unit)
        var = np.full(mean.size, dwr.S ** 2)
        z = self.settings["z_threshold"]
        n_residuals = val.size if val.size else (train.size if train.size > 1 else 0)
        testing = n_residuals >= self.settings["min_validation"]

        def keep(mean, var, mask, optimum):
            if not testing:
                return mask
            return z_test_mask(mean, dwr.S, self.sense, z, mask=mask, optimum=optimum)  # eq 35

        model = {"K_r": float(dwr.K_r), "S": float(dwr.S), "n_train": int(train.size),
                 "n_validation": int(val.size), "S_kind": "validation" if val.size else "leave-one-out",
                 "z_test": bool(testing)}
        return mean, var, model, keep

    def predict(self, X):
        """Distance-weighted mean (eq 32) and S^2 (eq 34, the same everywhere) at SI designs X (n, d)."""
        if self.dwr_ is None:
            raise RuntimeError("predict: call update() first")
        mean = self.dwr_.predict(self.candidates.to_unit(X))
        return mean, np.full(mean.size, self.dwr_.S ** 2)


class LatinHypercubeSearch(_OuterStrategy):
    """Random search by Latin hypercubes: the model-free baseline.

    propose(): n points of a random Latin hypercube over the whole design
    space (every axis cut into n equal strata, one point in each, a random
    permutation per axis, uniform inside its cell; McKay, Beckman and
    Conover 1979), anywhere in the box, not on the candidate grid: a
    continuous optimum is reachable, as it is for a user's own random search.
    A discrete axis takes the admissible candidate value nearest to its
    coordinate.  Each batch is a new hypercube drawn from the rng, so the
    study's seed picks every batch and nothing learnt steers them.  With
    ``on_grid`` the batch is instead snapped onto distinct candidates not yet
    run nor failed (:func:`maximin_latin_hypercube` with one start).

    update(): no response surface and no reduction (the mask stays whole);
    the perceived optimum is the best successful design so far, exactly
    (not its nearest candidate), with its J as the predicted value and sd 0.
    For the figures, :meth:`predict` gives the J of the nearest successful
    design (a nearest-neighbour surface, variance 0): what the search knows.

    Parameters
    ----------
    candidates : CandidateSet
        The design space (its bounds and discrete axes; its grid only with ``on_grid``).
    sense : {"min", "max"}
    **settings
        See :attr:`SETTINGS`.
    """

    SETTINGS = {
        "on_grid": (False, "snap every batch onto distinct candidates of the grid not yet run (off: anywhere "
                           "in the box)"),
    }
    _CHECKS = {"on_grid": _flag}

    def __init__(self, candidates: CandidateSet, sense: str, **settings):
        super().__init__(candidates, sense, **settings)
        self.best_observed_ = None

    def propose(self, n, rng) -> np.ndarray:
        """A random Latin hypercube of n designs (SI); pure, only ``rng`` advances."""
        if self.settings["on_grid"]:
            return super().propose(n, rng)
        n = _integer("n", n, 1)
        cs = self.candidates
        strata = np.stack([rng.permutation(n) for _ in range(cs.d)], axis=1)
        U = (strata + rng.uniform(size=(n, cs.d))) / n
        X = cs.from_unit(U)
        for i in np.flatnonzero(cs.discrete):  # the nearest admissible value
            axis = np.asarray(cs.axes[i], dtype=float)
            X[:, i] = axis[np.abs(X[:, i][:, None] - axis[None, :]).argmin(axis=1)]
        return X

    def _propose_indices(self, available, n, rng):
        pool = np.flatnonzero(~self._evaluated()[available])
        if pool.size == 0:
            return pool
        return pool[maximin_latin_hypercube(self.candidates.unit[available[pool]], n, rng, starts=1)]

    def _best_row(self):
        order = self._canonical()  # ties go to the first in canonical order, whatever order they came in
        y = self._y[order]
        return order[int(np.argmin(y) if self.sense == "min" else np.argmax(y))]

    def _nearest_observed(self, U):
        d2 = ((U[:, None, :] - self._X[None, :, :]) ** 2).sum(-1)
        return self._y[d2.argmin(axis=1)]

    def update(self, rng) -> IterationSummary:
        """The best design observed so far as the perceived optimum (exactly, not its nearest candidate);
        the space is not reduced."""
        if self._y.size == 0:
            raise ValueError("update: no successful episodes to fit the response surface on "
                             "(every episode so far failed, or none was told)")
        cs = self.candidates
        mean, _, model, _ = self._fit(rng)
        best = self._best_row()
        point = cs.from_unit(self._X[best:best + 1])[0]
        summary = IterationSummary(
            best_point=cs.as_dict(point), best_index=int(cs.nearest(point[None, :])[0]),
            predicted_J=self.best_observed_, predicted_sd=0.0, reduced_percent=cs.reduced_percent(),
            flatness_percent=flatness_percent(mean, cs.mask, self.sense), model=model, iteration=self.iteration,
            n_successful=self.n_successful, n_remaining=int(cs.mask.sum()))
        self.history.append(summary)
        self.iteration += 1
        log.info("outer iteration %d (Latin hypercube search): best observed %s, J = %.6g", summary.iteration,
                 summary.best_point, summary.predicted_J)
        return summary

    def _fit(self, rng):
        """The nearest-neighbour surface over the candidates, variance 0, and a rule that keeps the mask."""
        self.best_observed_ = float(self._y[self._best_row()])
        mean = self._nearest_observed(self.candidates.unit)
        model = {"best_observed": self.best_observed_, "n_failed": self.n_failed}
        return mean, np.zeros(mean.size), model, lambda mean, var, mask, optimum: mask

    def predict(self, X):
        """J of the nearest successful design (unit-cube distance) at SI designs X (n, d), variance 0."""
        if self.best_observed_ is None:
            raise RuntimeError("predict: call update() first")
        mean = self._nearest_observed(self.candidates.to_unit(np.atleast_2d(np.asarray(X, dtype=float))))
        return mean, np.zeros(mean.size)


#: Strategy names accepted by :func:`make_strategy`.
STRATEGIES = {"gp_bo": GPBatchBO, "g_optimal": GOptimalDoE, "lhs_search": LatinHypercubeSearch}


def make_strategy(kind, candidates, sense, **settings):
    """Build the outer strategy called ``kind`` (a key of :data:`STRATEGIES`).

    Raises
    ------
    ValueError
        Unknown kind or setting, or a setting out of range (the message
        starts with the name).
    """
    try:
        cls = STRATEGIES[kind]
    except (KeyError, TypeError):
        raise ValueError(f"kind: {kind!r} is not an outer strategy; expected one of {', '.join(STRATEGIES)}") from None
    return cls(candidates, sense, **settings)
