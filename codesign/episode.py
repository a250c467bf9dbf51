"""One experiment: the plant FMU under closed-loop control for a given
duration, with fixed controller parameters or an inner-loop adapter moving
them.  The only place that steps the plant in a loop.

The loop knows no particular plant or controller: the case of the
configuration's setup (:mod:`codesign.cases`: the BAT's flight, the generic
controller) gives the controller, the index and the outputs to average
(:class:`codesign.cases.LoopParts`); :func:`run_episode_on` opens the
plant the case asks for and runs :func:`run_episode`.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .cases import case_of
from .errors import FMUError, SimulationError
from .inner import build_adapter, flatness
from .modeldesc import describe_fmu
from .plant import FMUPlant
from .specs import EpisodeConfig

__all__ = ["EpisodeResult", "Adaptation", "make_objective", "episode_outcome", "run_episode", "run_episode_on",
           "surface_report", "available_outputs"]

log = logging.getLogger(__name__)

#: trace rows kept in memory; past it the trace keeps every other row (its interval doubles), whatever the duration
MAX_TRACE_ROWS = 50_000


@dataclass
class EpisodeResult:
    """Outcome of one episode.  J is None when the episode failed.

    means holds the window means the case reports beside J (the BAT's
    power_factor_mean).  With an adapter: controller holds the converged
    parameters p_c* (SI), convergence_time t_c (None if convergence had to
    be forced at the latest time that still leaves the evaluation window)
    and optimum_variance the adapter's variance of the optimum (eq 90).
    """
    status: str
    J: float | None
    simulated_seconds: float
    wall_seconds: float
    reason: str = ""
    failure_time: float | None = None
    means: dict = field(default_factory=dict)
    trace_names: tuple = ()
    trace: list = field(default_factory=list)
    controller: dict = field(default_factory=dict)
    convergence_time: float | None = None
    optimum_variance: float | None = None
    reduced_fraction: float | None = None
    adapter_report: dict = field(default_factory=dict)

    @classmethod
    def succeeded(cls, J, simulated_seconds, wall_seconds, **details) -> "EpisodeResult":
        return cls("ok", J, simulated_seconds, wall_seconds, **details)

    @classmethod
    def failed(cls, reason, simulated_seconds=0.0, wall_seconds=0.0, status="failed", **details) -> "EpisodeResult":
        """A failed episode: ``status`` "failed" (the plant or the index),
        "error" (the episode raised) or "crashed" (its worker died)."""
        return cls(status, None, simulated_seconds, wall_seconds, reason, **details)

    @property
    def ok(self):
        return self.status == "ok"

    def summary(self) -> dict:
        return {"status": self.status, "J": self.J, **self.means,
                "simulated_seconds": self.simulated_seconds, "wall_seconds": self.wall_seconds,
                "reason": self.reason, "failure_time": self.failure_time,
                "convergence_time": self.convergence_time, "optimum_variance": self.optimum_variance,
                "reduced_fraction": self.reduced_fraction, **self.adapter_report}


def make_objective(config: EpisodeConfig):
    """The index of an episode (its ``sense`` and ``integral``), from its case."""
    return case_of(config.control).objective(config)


def episode_outcome(outcome) -> EpisodeResult:
    """An executor's result as an EpisodeResult: a TaskFailure (the episode
    raised, or its worker process died) becomes a result with status
    "error" or "crashed" and the failure's message as its reason."""
    if isinstance(outcome, EpisodeResult):
        return outcome
    log.warning("episode %s: %s", outcome.kind, outcome.message)
    return EpisodeResult.failed(outcome.message, status=outcome.kind)


def run_episode_on(fmu_path, config: EpisodeConfig, wrap_adapter=None) -> EpisodeResult:
    """run_episode on this process's cached plant for the case's inputs and
    outputs (picklable entry point for worker processes).  ``wrap_adapter``:
    adapter -> adapter, to watch the inner loop (figures record it)."""
    case = case_of(config.control)
    spec = config.plant_spec
    outputs = case.plant_outputs(config, lambda names: available_outputs(fmu_path, names, spec))
    try:
        plant = _plant_for(fmu_path, outputs, case.plant_inputs(config.control), spec)
    except (SimulationError, FMUError) as exc:  # the FMU cannot be loaded or instantiated here: the plant's failure
        return EpisodeResult.failed(f"the plant could not be started: {exc}", failure_time=0.0)
    return run_episode(plant, config, wrap_adapter)


def run_episode(plant, config: EpisodeConfig, wrap_adapter=None) -> EpisodeResult:
    """Runs one closed-loop episode on ``plant`` (an FMUPlant with the
    inputs and outputs the configuration's case asks for).

    Each step: u = control(y, t), one plant step, the index j_inst of the
    step's end.  Without an adapter the controller parameters stay fixed and
    the index is taken over config.window (eqs 22, 24: integral or mean,
    rectangle rule on the samples at the end of each step).  With one, the
    adapter moves its parameters every step from the instantaneous index
    until it converges at t_c; they are then frozen at its optimum and the
    index is taken over [t_c + settle, t_c + settle + eval_seconds] (eq 51).

    A failure of the plant (discard, error, non-finite outputs) ends the
    episode with status "failed" and its reason, and so does an arithmetic
    or domain error of a scenario's expression; nothing is raised.
    """
    parts = case_of(config.control).loop(plant, config)
    controller, control, objective, index_of = parts.controller, parts.control, parts.objective, parts.index_of
    set_derivatives = parts.derivative_setter(plant)
    dt = config.dt
    n_steps = int(round(config.duration / dt))
    inner = (Adaptation(config, objective.sense, controller, parts.output_index, wrap_adapter)
             if config.adapter else None)
    adapted = inner.names if inner else ()
    win_start, win_end = config.window_bounds() if inner is None else (math.inf, math.inf)
    trace_every = config.trace_every
    trace_names = ("time", *parts.input_names, *plant.output_names, *adapted)
    trace = []
    j_sum = 0.0
    mean_keys, mean_index = tuple(parts.means), tuple(parts.means.values())
    mean_sums = [0.0] * len(mean_index)
    n_window = 0
    p = inner.p if inner else []
    u = []
    handled = (SimulationError, ArithmeticError, ValueError) if parts.expression_errors else SimulationError
    wall = time.perf_counter()
    t = 0.0
    try:
        y = plant.reset(config.plant).tolist()  # plain floats: faster arithmetic per step
        controller.reset()
        for k in range(n_steps):
            t = k * dt
            adapting = inner is not None and inner.adapting(t)
            if adapting:
                p = inner.propose(t)
            u = control(y, t)
            if set_derivatives is not None:
                set_derivatives(t)
            if trace_every and k % trace_every == 0:
                trace.append((t, *u, *y, *p))
                if len(trace) >= MAX_TRACE_ROWS:  # a long episode: every other row, so memory stays flat
                    del trace[1::2]
                    trace_every *= 2
            y = plant.step(dt, u).tolist()
            t_end = t + dt
            j_inst = index_of(y, u, t_end)
            if inner is not None and inner.t_c is None:
                if adapting:
                    win_start, win_end = inner.observe(t_end, y, j_inst)
                    p = inner.p
                continue
            if win_start < t_end <= win_end + 1e-9:
                j_sum += j_inst
                for m, i in enumerate(mean_index):
                    mean_sums[m] += y[i]
                n_window += 1
            if t_end >= win_end - 1e-9:
                break
    except handled as exc:
        wall = time.perf_counter() - wall
        if isinstance(exc, SimulationError):
            log.info("episode failed at t = %.3f s: %s", exc.time, exc.reason)
            return EpisodeResult.failed(exc.reason, float(exc.time), wall, failure_time=float(exc.time),
                                        trace_names=trace_names, trace=trace, controller=dict(zip(adapted, p)))
        reason = f"expression failed at t = {t:.6g} s: {exc}"
        log.info("episode failed: %s", reason)
        return EpisodeResult.failed(reason, t, wall, failure_time=t, trace_names=trace_names, trace=trace,
                                    controller=dict(zip(adapted, p)))
    wall = time.perf_counter() - wall
    t_final = t + dt
    if trace_every:
        trace.append((t_final, *u, *y, *p))
    J = j_sum * dt if objective.integral else j_sum / max(n_window, 1)
    extra = inner.result() if inner is not None else {}
    if not n_window:
        return EpisodeResult.failed("empty evaluation window", t_final, wall, trace_names=trace_names, trace=trace,
                                    **extra)
    if not math.isfinite(J):
        return EpisodeResult.failed(f"the objective is not finite ({J})", t_final, wall, trace_names=trace_names,
                                    trace=trace, **extra)
    means = {key: total / n_window for key, total in zip(mean_keys, mean_sums)}
    return EpisodeResult.succeeded(J, t_final, wall, means=means, trace_names=trace_names, trace=trace, **extra)


class Adaptation:
    """The inner loop's part of an episode, for both loops: from the end of
    the warm-up the adapter moves the controller's parameters (``propose``,
    then ``observe`` with the step's outputs and index) until it converges
    at t_c, or until the latest start that still leaves the evaluation
    window; the guard makes it avoid() parameters where a plant output left
    its bounds."""

    def __init__(self, config: EpisodeConfig, sense, controller, output_index, wrap_adapter=None):
        spec = self.spec = config.adapter
        self.adapter = build_adapter(spec, sense, config.dt)
        if wrap_adapter is not None:
            self.adapter = wrap_adapter(self.adapter)
        self.names = tuple(spec.names)
        self.controller = controller
        self.guards = [(output_index[n], lo, hi) for n, lo, hi in spec.guard]
        self.latest_start = config.duration - spec.settle - spec.eval_seconds  # converge here at the latest
        self.t_c = None
        self.converged = False
        self.p = _set_adapted(controller, self.names, list(spec.initial))
        self.adapter.reset(list(spec.initial))
        self.warmup = spec.warmup
        # a grid law's own list of floats (the same object while the point stands still), unless the
        # adapter is wrapped: a wrapper watches propose()
        values = getattr(self.adapter, "propose_values", None) if wrap_adapter is None else None
        self._proposed = values if values is not None else (lambda t: self.adapter.propose(t).tolist())

    def adapting(self, t) -> bool:
        return self.t_c is None and t >= self.warmup

    def propose(self, t):
        values = self._proposed(t)
        if values is not self.p:  # the controller holds self.p already
            self.p = _set_adapted(self.controller, self.names, values)
        return self.p

    def observe(self, t_end, y, j_inst):
        """The sample at the end of a step; the evaluation window (start,
        end) once converged, else (inf, inf)."""
        for i, lo, hi in self.guards:
            if not lo <= y[i] <= hi:
                self.adapter.avoid(t_end)
        self.adapter.observe(t_end, self.p, j_inst)
        if not (self.adapter.converged or t_end >= self.latest_start - 1e-9):
            return math.inf, math.inf
        self.t_c, self.converged = t_end, self.adapter.converged
        self.p = _set_adapted(self.controller, self.names, self.adapter.best().tolist())
        start = self.t_c + self.spec.settle  # eq 51, after the switch's transient
        return start, start + self.spec.eval_seconds

    def result(self) -> dict:
        """The EpisodeResult fields of the adaptation."""
        mask = self.adapter.reduced_mask
        return dict(controller=dict(zip(self.names, self.p)),
                    convergence_time=self.t_c if self.converged else None,
                    optimum_variance=float(self.adapter.optimum_variance()),
                    reduced_fraction=None if mask is None else float(mask.mean()),
                    adapter_report=surface_report(self.adapter, self.names))


def _set_adapted(controller, names, values):
    """Sets the adapted controller parameters; returns the values."""
    for name, value in zip(names, values):
        controller.set(name, value)
    return values


def surface_report(adapter, names):
    """Bounds of the reduced space and the flatness (eq 84) of the adapter's
    response surface over it and over the full space, where it has them."""
    report = {"guard_events": adapter.guard_events} if hasattr(adapter, "guard_events") else {}
    basis, mean, mask = (getattr(adapter, a, None) for a in ("basis", "mean", "reduced_mask"))
    if basis is None or mean is None or mask is None:
        return report
    mean, mask = np.asarray(mean), np.asarray(mask)
    return {"reduced_lower": dict(zip(names, basis[mask].min(axis=0).tolist())),
            "reduced_upper": dict(zip(names, basis[mask].max(axis=0).tolist())),
            "flatness_reduced": flatness(mean[mask]), "flatness_full": flatness(mean), **report}


_PLANTS = {}
_PLANT_FAILURES = {}  # key -> why this process could not start that plant


def _plant_for(fmu_path, outputs, inputs, spec=None):
    """This process's FMUPlant for an FMU, its inputs and outputs and how to
    open it, instantiated once and reused with reset() by every later
    episode."""
    key = (str(fmu_path), tuple(inputs), tuple(outputs), spec)
    if key in _PLANT_FAILURES:  # a second try in a half-initialised FMU (an embedded interpreter) would say worse
        raise _PLANT_FAILURES[key]
    plant = _PLANTS.get(key)
    if plant is None:
        kwargs = spec.kwargs() if spec is not None else {}
        try:
            plant = _PLANTS[key] = FMUPlant(fmu_path, inputs, outputs, instance_name="episode", **kwargs)
        except (SimulationError, FMUError) as exc:
            _PLANT_FAILURES[key] = exc
            raise
    return plant


def available_outputs(fmu_path, names, spec):
    """The names the FMU can output (a vendor FMU may lack some optional
    outputs, such as a trace's)."""
    desc = describe_fmu(fmu_path)
    mapping = dict(spec.name_map) if spec is not None else {}
    out = []
    for n in names:
        try:
            desc.resolve(n, mapping.get(n))
        except Exception:
            continue
        out.append(n)
    return tuple(out)
