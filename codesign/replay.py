"""Replaying a finished (or stopped) study from its run directory: the
outer loop's decisions and the episodes behind the figures.

- :func:`replay_outer` rebuilds the outer strategy by replaying the stored
  episodes as :func:`codesign.study.run_study` does on resume (the same
  :func:`~codesign.study.outer_strategy`, :func:`~codesign.study.tell_results`
  and :func:`~codesign.study.update_strategy` with the study's random
  streams): the response surface and the reduced space after every
  iteration.
- :func:`trace_inner` reruns one adaptive episode of the store (the
  confirmation, or the batch episode whose design the study kept instead;
  deterministic) with a recorder around its adapter (the
  episode's ``wrap_adapter`` hook): the commanded parameters, J_inst, and the
  adapter's mean, variance and reduced mask over time.
- :func:`trace_comparison` reruns the Table 16 episodes
  (:func:`~codesign.study.comparison_cases`) with traces, and
  :func:`confirmation_trace` gives the confirmation episode's trace in the
  same form (every plant input and output against time, any case).
- :func:`replay_noise_model` feeds the recorded observations to an RGP
  adapter with the other noise model (Fig 17).

Each takes a :class:`codesign.rundir.StudyRun`; :mod:`codesign.figures`
draws what they return.  See docs/report.md.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from .cases import case_of
from .episode import run_episode_on
from .errors import CodesignError, FMUError
from .modeldesc import describe_fmu
from .rundir import StudyRun
from .study import best_batch_record, comparison_cases, episode_config, outer_strategy, tell_results, update_strategy
from .units import internal_unit

__all__ = ["ReplayError", "OuterIteration", "InnerTrace", "CaseTrace", "replay_outer", "trace_inner",
           "trace_comparison", "confirmation_trace", "replay_noise_model", "inner_record", "kept_batch_design"]

log = logging.getLogger(__name__)


class ReplayError(CodesignError, RuntimeError):
    """A run that cannot be replayed or rerun (the message says why)."""


# -- outer loop ---------------------------------------------------------------

@dataclass
class OuterIteration:
    """The outer strategy's state after one iteration's update().

    All points are SI, shape (n, d); arrays over the candidate set have
    shape (N,).
    """

    iteration: int           # 1-based, as in the tables
    candidates: object       # the CandidateSet (its mask is the final one: use ``mask``)
    mean: np.ndarray
    var: np.ndarray
    mask: np.ndarray         # the reduced space after this iteration
    best: np.ndarray         # perceived optimum p*
    predicted_J: float
    predicted_sd: float
    reduced_percent: float
    ok_points: np.ndarray    # evaluated in this iteration
    ok_J: np.ndarray
    failed_points: np.ndarray
    earlier_points: np.ndarray
    next_batch: np.ndarray | None  # the batch proposed for the next iteration, if stored
    k_conf: float = 1.96
    feasible: np.ndarray | None = None  # P(success) over the candidates, once an episode has failed


def replay_outer(run: StudyRun) -> list[OuterIteration]:
    """The response surface and reduced space after every stored iteration.

    Replays tell / exclude / update with the study's random streams, as
    :func:`codesign.study.run_study` does on resume, so the surfaces are the
    ones the study decided on.  A replay that reaches a different perceived
    optimum than the stored row is logged (and noted on the run)."""
    scenario = run.scenario
    if scenario is None or scenario.outer is None:
        raise ReplayError("no outer loop to replay (the scenario did not load)")
    space = scenario.design
    strategy = outer_strategy(scenario)
    strategy.fit_memo = dict(run.fits)  # the study's fits, recalled; a reader keeps what it fits to itself
    candidates = strategy.candidates
    k_conf = float(strategy.settings.get("k_conf", strategy.settings.get("z_threshold", 1.96)))
    out = []
    seen = []
    for iteration, row in enumerate(run.rows):
        points = run.batches.get(iteration)
        if points is None:
            break
        by_slot = {r.slot: r for r in run.episodes_of("batch", iteration)}
        results = [by_slot[s] for s in range(len(points)) if s in by_slot]
        ok, failed = tell_results(strategy, scenario, results)
        summary = update_strategy(strategy, scenario, iteration)
        mean, var = strategy.predict(candidates.points)
        feasible = strategy.feasibility(candidates.points)
        best = np.array([summary.best_point[n] for n in space.names])
        stored = np.array([row["best_design"][n] * u[1] for n, u in zip(space.names, space.units)])
        if not np.allclose(best, stored, rtol=1e-9, atol=1e-12):
            msg = (f"iteration {iteration + 1}: the replayed outer loop reaches {space.typed(best)}, the store "
                   f"says {row['best_design']}; the figure shows the replay")
            log.warning(msg)
            run.notes.append(msg)
        nxt = run.batches.get(iteration + 1)
        out.append(OuterIteration(
            iteration=iteration + 1, candidates=candidates, mean=np.asarray(mean), var=np.asarray(var),
            mask=candidates.mask.copy(), best=best, predicted_J=summary.predicted_J,
            predicted_sd=summary.predicted_sd, reduced_percent=summary.reduced_percent,
            ok_points=_points([r.design for r in ok], space), ok_J=np.array([r.J for r in ok], dtype=float),
            failed_points=_points([r.design for r in failed], space), earlier_points=_points(seen, space),
            next_batch=None if nxt is None else _points(nxt, space), k_conf=k_conf,
            feasible=None if feasible is None else np.asarray(feasible)))
        seen.extend(r.design for r in results)
    return out


def _points(points, space):
    return np.array(points, dtype=float).reshape(-1, len(space.names))


# -- inner loop -----------------------------------------------------------------

class _Recorder:
    """Wraps an inner-loop adapter (the episode's ``wrap_adapter``): passes
    every call through and records what the adapter saw and believed (no
    call that draws random numbers)."""

    def __init__(self, adapter, snapshot_every):
        self.adapter = adapter
        self.snapshot_every = float(snapshot_every)

    def __getattr__(self, name):  # basis, mean, ... for the episode's surface report
        return getattr(self.adapter, name)

    def reset(self, p0):
        self.adapter.reset(p0)
        self.t, self.p, self.J = [], [], []
        self.snapshots = []  # (t, mean, var, mask)
        self._next = -math.inf

    def propose(self, t):
        return self.adapter.propose(t)

    def observe(self, t, p_c, J_inst):
        was = self.adapter.converged
        self.adapter.observe(t, p_c, J_inst)
        if was:
            return
        self.t.append(float(t))
        self.p.append(np.array(p_c, dtype=float))
        self.J.append(float(J_inst))
        if t >= self._next or self.adapter.converged:
            self.snapshot(t)
            self._next = t + self.snapshot_every

    def snapshot(self, t):
        a = self.adapter
        if getattr(a, "basis", None) is None or getattr(a, "mean", None) is None:
            return  # extremum seeking keeps no surface
        mean = a.mean
        filt = getattr(a, "filter", None)
        var = np.diag(filt.kf.P).copy() if filt is not None and getattr(filt, "kf", None) is not None else None
        mask = a.reduced_mask
        self.snapshots.append((float(t), np.asarray(mean, dtype=float).copy(), var,
                               None if mask is None else np.asarray(mask).copy()))

    @property
    def converged(self):
        return self.adapter.converged

    def best(self):
        return self.adapter.best()

    def optimum_variance(self):
        return self.adapter.optimum_variance()

    @property
    def reduced_mask(self):
        return self.adapter.reduced_mask


@dataclass
class InnerTrace:
    """One adaptive episode rerun with a recorder (Fig 16, 17, 20, 21, 26, 28).

    Parameter values are as typed (degrees for angles); ``factors`` converts
    them to SI.

    Attributes
    ----------
    kind : str
        The adapter ("rgp", "extremum_seeking", "entropy_doe").
    names, units : tuple of str
    lower, upper : ndarray, shape (d,)
    t, p, J : observation times (s), commanded parameters (n, d) and the
        instantaneous index J_inst the adapter was given, up to t_c.
    snapshots : list of (t, mean (s,), var (s,) or None, mask (s,) or None)
        The adapter's response surface over its basis every snapshot_every s.
    basis : ndarray, shape (s, d) or None
    points_per_dim : ndarray of int or None
    t_c : float or None
        When the parameters were frozen (converged, or forced).
    converged : bool
    best : ndarray, shape (d,)
    trace_names, trace : the episode trace (every trace_every-th sample).
    window : (start, end) of the evaluation window, s
    warmup : s
    J : float
        The rerun's index; ``stored_J`` the store's (equal when reproduced).
    objective : the scenario's index ("quality_of_flight", "power_factor",
        "expression"; "" for data made by hand: the sense tells the BAT's)
    integrand : an expression objective's integrand (what J_inst is), or ""
    inputs, outputs : the plant inputs and outputs among ``trace_names``
    signal_units : name -> unit of their values in the trace ("" for none)
    """

    role: str
    design: dict
    kind: str
    names: tuple
    units: tuple
    factors: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    t: np.ndarray
    p: np.ndarray
    J_inst: np.ndarray
    snapshots: list
    basis: np.ndarray | None
    points_per_dim: np.ndarray | None
    t_c: float | None
    converged: bool
    best: np.ndarray
    trace_names: tuple
    trace: np.ndarray
    window: tuple
    warmup: float
    J: float | None
    stored_J: float | None
    sense: str
    settings: dict
    k_conf: float = 1.96
    objective: str = ""
    integrand: str = ""
    inputs: tuple = ()
    outputs: tuple = ()
    signal_units: dict = field(default_factory=dict)

    @property
    def reproduced(self):
        return (self.J is not None and self.stored_J is not None
                and math.isclose(self.J, self.stored_J, rel_tol=1e-9, abs_tol=1e-12))

    def column(self, name):
        return self.trace[:, self.trace_names.index(name)]


def trace_inner(run: StudyRun, record=None, trace_every=4, snapshot_every=2.0) -> InnerTrace:
    """Reruns an adaptive episode of the store with a recorder.

    Parameters
    ----------
    run : StudyRun
    record : EpisodeRecord, optional
        Default: the confirmation episode, else the best successful batch
        episode.  Its design and seed give the same episode the study ran
        (deterministic: the rerun's J equals the stored one).
    trace_every : int
        Keep every n-th sample of the episode trace.
    snapshot_every : float
        Seconds between snapshots of the adapter's surface.
    """
    scenario = _rerunnable(run)
    if scenario.adapter is None:
        raise ReplayError("the study has no inner loop (its controller is fixed in each episode)")
    record = record or inner_record(run)
    if record is None:
        raise ReplayError("no successful adaptive episode in the store to rerun")
    config = episode_config(scenario, record.design, record.seed)
    config.trace_every = int(trace_every)
    sink = []

    def recording(adapter):
        recorder = _Recorder(adapter, snapshot_every)
        sink.append(recorder)
        return recorder

    result = run_episode_on(str(scenario.fmu_path()), config, wrap_adapter=recording)
    if not sink:
        raise ReplayError("the rerun built no adapter")
    rec = sink[0]
    spec = scenario.adapter
    specs = scenario.controller_specs
    factors = np.array([specs[n].factor for n in spec.names])
    adapter = rec.adapter
    basis = getattr(adapter, "basis", None)
    ppd = getattr(adapter, "points_per_dim", None)
    if rec.snapshots and rec.snapshots[-1][0] < (rec.t[-1] if rec.t else -math.inf):
        rec.snapshot(rec.t[-1])  # the state at t_c
    trace = np.array(result.trace, dtype=float) if result.trace else np.zeros((0, len(result.trace_names)))
    t_c = result.convergence_time
    if t_c is None and rec.t:
        t_c = rec.t[-1]
    if not result.ok:
        window = (math.nan, math.nan)
    else:
        window = _adaptive_window(spec, result, t_c) if t_c is not None else config.window_bounds()
    best = np.array([result.controller.get(n, math.nan) for n in spec.names]) / factors
    inputs, outputs = _signals(result, config)
    objective = scenario.objective_spec
    return InnerTrace(
        role=record.role, design=scenario.design.typed(record.design), kind=spec.kind, names=tuple(spec.names),
        units=tuple(specs[n].unit for n in spec.names), factors=factors,
        lower=np.array(spec.lower) / factors, upper=np.array(spec.upper) / factors,
        t=np.array(rec.t), p=np.array(rec.p).reshape(-1, len(spec.names)) / factors, J_inst=np.array(rec.J),
        snapshots=rec.snapshots, basis=None if basis is None else np.asarray(basis) / factors,
        points_per_dim=None if ppd is None else np.asarray(ppd), t_c=t_c,
        converged=result.convergence_time is not None, best=best, trace_names=tuple(result.trace_names),
        trace=trace, window=window, warmup=spec.warmup, J=result.J, stored_J=record.J, sense=scenario.sense,
        settings=dict(spec.settings), k_conf=float(spec.settings.get("k_conf", 1.96)), objective=scenario.objective,
        integrand=objective.integrand if objective is not None else "", inputs=inputs, outputs=outputs,
        signal_units=_signal_units(scenario, inputs + outputs))


def _adaptive_window(spec, result, t_c=None):
    """The evaluation window of an adaptive episode (eq 51): from t_c (default the convergence time) plus the
    settle time; an episode frozen without converging ends with its window."""
    t_c = result.convergence_time if t_c is None else t_c
    if t_c is None:
        return result.simulated_seconds - spec.eval_seconds, result.simulated_seconds
    settle = float(getattr(spec, "settle", 0.0))  # seconds between t_c and the evaluation window
    return t_c + settle, t_c + settle + spec.eval_seconds


def _signals(result, config):
    """(plant inputs, plant outputs) among an episode's trace names: time, the
    inputs, the outputs, then the adapted parameters."""
    n_inputs = len(case_of(config.control).plant_inputs(config.control))
    n_adapted = len(config.adapter.names) if config.adapter is not None else 0
    names = tuple(result.trace_names[1:len(result.trace_names) - n_adapted])
    return names[:n_inputs], names[n_inputs:]


def _signal_units(scenario, names):
    """name -> unit of the internal values a trace holds ("" where the FMU
    declares none; names the FMU does not resolve are left out)."""
    try:
        desc = describe_fmu(scenario.fmu_path())
    except FMUError:
        return {}
    spec = scenario.plant_spec
    name_map = dict(spec.name_map) if spec is not None else {}
    typed = dict(spec.units) if spec is not None else {}
    units = {}
    for name in names:
        try:
            ref = desc.resolve(name, name_map.get(name), typed.get(name))
        except FMUError:
            continue
        units[name] = internal_unit(ref.unit, desc.units)
    return units


def _rerunnable(run):
    if not run.can_rerun:
        raise ReplayError("episodes of this run cannot be rerun: " + "; ".join(run.notes))
    return run.scenario


def kept_batch_design(run: StudyRun) -> bool:
    """True when the study's answer is its best batch design, not the
    perceived optimum its confirmation flew (result.json's
    ``best["design_source"] == "observed"``)."""
    return ((run.result or {}).get("best") or {}).get("design_source") == "observed"


def inner_record(run: StudyRun):
    """The episode :func:`trace_inner` reruns by default: the successful
    confirmation episode, else (or when the study kept its best batch
    design instead) the best successful batch episode (None)."""
    confirm = [r for r in run.episodes_of("confirm") if r.ok]
    if confirm and not kept_batch_design(run):
        return confirm[0]
    return best_batch_record(run.scenario.sense, run.episodes_of("batch"))


def replay_noise_model(trace: InnerTrace):
    """The same observations through an RGP adapter with the other noise
    model (plain RGP for an RGP-C run and the reverse) that never converges:
    (label, mean over the basis, typed basis).  Fig 17."""
    from .inner import make_adapter

    if trace.kind != "rgp":
        raise ReplayError(f"Fig 17 compares RGP-C with plain RGP; this inner loop is {trace.kind}")
    white = bool(trace.settings.get("white_noise", False))
    settings = {**trace.settings, "white_noise": not white, "min_time": 1e12}
    factors = trace.factors
    adapter = make_adapter("rgp", trace.names, trace.lower * factors, trace.upper * factors, sense=trace.sense,
                           dt=_dt(trace), **settings)
    adapter.reset(list(trace.p[0] * factors) if len(trace.p) else list(trace.lower * factors))
    for t, p, J in zip(trace.t, trace.p, trace.J_inst):
        adapter.observe(t, p * factors, J)
    return ("RGP-C (colored noise)" if white else "plain RGP (white noise)"), np.asarray(adapter.mean)


def _dt(trace):
    return float(np.median(np.diff(trace.t))) if trace.t.size > 1 else 0.025


# -- Table 16 episodes ------------------------------------------------------------

@dataclass
class CaseTrace:
    """An episode rerun with a trace: a fixed-parameter episode of the Table
    16 comparison, or the confirmation episode (:func:`confirmation_trace`).

    plant, controller : the episode's parameters as typed; ``units`` theirs
    names, trace : the trace's columns (time first) and samples
    window : (start, end) of the evaluation window, s
    weights : the BAT's k1-k3 (eq 21), () for other cases
    inputs, outputs : the plant inputs and outputs among ``names``
    signal_units : name -> unit of their values in the trace ("" for none)
    """

    case: str
    plant: dict
    controller: dict
    names: tuple
    trace: np.ndarray
    window: tuple
    weights: tuple
    objective: str
    J: float | None
    stored_J: float | None
    units: dict = field(default_factory=dict)
    inputs: tuple = ()
    outputs: tuple = ()
    signal_units: dict = field(default_factory=dict)

    def column(self, name):
        return self.trace[:, self.names.index(name)]

    @property
    def reproduced(self):
        return (self.J is not None and self.stored_J is not None
                and math.isclose(self.J, self.stored_J, rel_tol=1e-9, abs_tol=1e-12))


def trace_comparison(run: StudyRun, trace_every=2) -> list[CaseTrace]:
    """Reruns the four Table 16 episodes of the store with traces (the
    configurations :func:`codesign.study.run_study` built for them)."""
    scenario = _rerunnable(run)
    table = (run.result or {}).get("table16")
    compare = {r.slot: r for r in run.episodes_of("compare")}
    confirm = [r for r in run.episodes_of("confirm") if r.ok]
    if not table or not compare or not confirm:
        raise ReplayError("the run has no Table 16 comparison")
    # the controllers the study gave each case; the points as stored
    cases = comparison_cases(scenario, confirm[0].design, confirm[0].controller)
    specs = scenario.controller_specs
    out = []
    fmu = str(scenario.fmu_path())
    for slot, row in enumerate(table):
        record = compare.get(slot)
        if record is None:
            continue
        config = episode_config(scenario, record.design, None, cases[slot][2], adaptive=False)
        config.trace_every = int(trace_every)
        result = run_episode_on(fmu, config)
        units = {n: u[0] for n, u in zip(scenario.design.names, scenario.design.units)}
        units.update({n: specs[n].unit for n in row["controller"]})
        out.append(_case_trace(scenario, row["case"], row["plant"], row["controller"], units, config, result,
                               config.window_bounds(), record.J))
    return out


def _case_trace(scenario, case, plant, controller, units, config, result, window, stored_J):
    trace = np.array(result.trace, dtype=float) if result.trace else np.zeros((0, len(result.trace_names)))
    weights = case_of(config.control).objective_details(config.control).get("weights", {})
    inputs, outputs = _signals(result, config)
    return CaseTrace(case, plant, controller, tuple(result.trace_names), trace, window, tuple(weights.values()),
                     scenario.objective, result.J, stored_J, units, inputs, outputs,
                     _signal_units(scenario, inputs + outputs))


def confirmation_trace(run: StudyRun, inner: InnerTrace | None = None, trace_every=4) -> CaseTrace:
    """The confirmation episode with its trace, as a :class:`CaseTrace`.

    From ``inner`` (a :func:`trace_inner` rerun of the confirmation episode:
    no second rerun) when given, else the stored confirmation episode rerun
    (adaptive with its seed when the study has an inner loop)."""
    scenario = _rerunnable(run)
    kept = kept_batch_design(run)
    label = (("batch episode kept" if kept else "confirmation episode")
             + (" (adaptive)" if scenario.adapter is not None else ""))
    design_units = {n: u[0] for n, u in zip(scenario.design.names, scenario.design.units)}
    if inner is not None and inner.role == ("batch" if kept else "confirm"):
        units = {**design_units, **dict(zip(inner.names, inner.units))}
        return CaseTrace(label, dict(inner.design), dict(zip(inner.names, (float(v) for v in inner.best))),
                         inner.trace_names, inner.trace, inner.window, (), inner.objective, inner.J, inner.stored_J,
                         units, inner.inputs, inner.outputs, inner.signal_units)
    record = inner_record(run)
    if record is None or record.role != ("batch" if kept else "confirm"):
        raise ReplayError("no successful confirmation episode in the store to rerun")
    config = episode_config(scenario, record.design, record.seed)
    config.trace_every = int(trace_every)
    result = run_episode_on(str(scenario.fmu_path()), config)
    if not result.ok:
        raise ReplayError(f"the rerun confirmation episode failed: {result.reason}")
    window = config.window_bounds() if config.adapter is None else _adaptive_window(config.adapter, result)
    controller = scenario.typed_controller(result.controller)
    units = {**design_units, **{n: scenario.controller_unit(n) for n in controller}}
    return _case_trace(scenario, label, scenario.design.typed(record.design), controller, units, config, result,
                       window, record.J)
