"""One experiment: the plant FMU under closed-loop control for a given
duration, with fixed controller parameters or an inner-loop adapter moving
them.  The only place that steps the plant in a loop.

One loop, :func:`_closed_loop`, serves two episodes: :func:`run_episode`
flies the BAT with its flight controller, flow perturbation and index
(eqs 14-28); :func:`run_generic_episode` drives any FMU with the generic
controller of :mod:`codesign.generic` and an expression objective.
:func:`run_episode_on` picks the one a configuration asks for.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import SimulationError
from .flight import FlightController, FlowPerturbation, PowerFactor, QualityOfFlight

__all__ = ["AdapterSpec", "EpisodeConfig", "EpisodeResult", "episode_outcome", "run_episode", "run_episode_on",
           "run_generic_episode", "plant_outputs", "generic_outputs", "guard_outputs", "BAT_INPUTS", "TRACE_OUTPUTS"]

log = logging.getLogger(__name__)

BAT_INPUTS = ("u_center", "u_stbd", "u_port", "rudder", "v_wind_x", "v_wind_y", "v_wind_z")
TRACE_OUTPUTS = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "Theta", "Phi", "Psi", "L_t",
                 "theta_p", "phi_p", "alpha", "beta", "v_app", "power_factor", "tension")


@dataclass
class AdapterSpec:
    """A picklable description of an inner-loop adapter (codesign.inner).

    names : controller parameters it adapts (FlightController.ADAPTABLE)
    lower, upper, initial : their bounds and starting values, SI
    settings : keyword settings of the adapter class
    eval_seconds : length of the evaluation window after convergence (eqs 22, 24, 51), s
    settle : seconds between the convergence time t_c and the evaluation
        window, for the transient of the switch to the optimum to die out
        (eq 51 starts the window at t_c: settle = 0)
    warmup : seconds of flight at the initial values before the adapter sees
        the index (the start-up transient is no information about p_c)
    guard : (output, lower, upper) triples: while adapting, a sample of a
        plant output outside its bounds makes the adapter avoid() the
        commanded parameters (a safety margin short of the plant's own
        failure, such as a slack tether)
    """
    kind: str
    names: tuple
    lower: tuple
    upper: tuple
    initial: tuple
    settings: dict = field(default_factory=dict)
    eval_seconds: float = 60.0
    warmup: float = 20.0
    settle: float = 0.0
    guard: tuple = ()

    def build(self, sense: str, dt: float):
        from .inner import make_adapter

        return make_adapter(self.kind, self.names, self.lower, self.upper, sense=sense, dt=dt, **self.settings)


@dataclass
class EpisodeConfig:
    """Everything one episode needs, in SI units.

    window : (start, end) of the evaluation window of eqs 22/24, s; end
        defaults to the duration.  With an adapter the window starts at the
        convergence time t_c and lasts adapter.eval_seconds (eq 51); the
        duration is then the longest the episode may run.
    trace_every : keep every n-th sample in the trace (0: no trace).
    plant_spec : how to open the FMU (codesign.plant.PlantSpec: interface,
        integrator, tolerance, name map, typed units); None: co-simulation,
        FMU names, SI.
    control : the generic controller (codesign.generic.ControlSpec); None
        for the BAT flight controller of ``mode``.
    objective_spec : an expression objective (codesign.generic.ObjectiveSpec),
        with ``objective = "expression"``.
    """
    mode: str
    controller: dict
    perturbation: dict
    objective: str = "quality_of_flight"
    weights: tuple = (1.0, 1.0, 1.0)
    plant: dict = field(default_factory=dict)
    duration: float = 90.0
    dt: float = 0.025
    window: tuple = (30.0, None)
    trace_every: int = 0
    adapter: AdapterSpec | None = None
    plant_spec: object = None
    control: object = None
    objective_spec: object = None

    def window_bounds(self):
        start, end = self.window
        end = self.duration if end is None else end
        if not 0 <= start < end <= self.duration + 1e-9:
            raise ValueError(f"evaluation window [{start}, {end}] s must lie inside the episode [0, {self.duration}] s")
        return start, end

    def make_objective(self):
        if self.objective == "quality_of_flight":
            return QualityOfFlight(*self.weights)
        if self.objective == "power_factor":
            return PowerFactor()
        if self.objective == "expression" and self.objective_spec is not None:
            from .generic import ExpressionObjective

            return ExpressionObjective(self.objective_spec)
        raise ValueError(f"unknown objective {self.objective!r}: expected quality_of_flight, power_factor or "
                         "expression (with an objective_spec)")


@dataclass
class EpisodeResult:
    """Outcome of one episode.  J is None when the episode failed.

    With an adapter: controller holds the converged parameters p_c* (SI),
    convergence_time t_c (None if convergence had to be forced at the
    latest time that still leaves the evaluation window) and
    optimum_variance the adapter's variance of the optimum (eq 90).
    """
    status: str
    J: float | None
    power_factor_mean: float | None
    simulated_seconds: float
    wall_seconds: float
    reason: str = ""
    failure_time: float | None = None
    trace_names: tuple = ()
    trace: list = field(default_factory=list)
    controller: dict = field(default_factory=dict)
    convergence_time: float | None = None
    optimum_variance: float | None = None
    reduced_fraction: float | None = None
    adapter_report: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.status == "ok"

    def summary(self) -> dict:
        return {"status": self.status, "J": self.J, "power_factor_mean": self.power_factor_mean,
                "simulated_seconds": self.simulated_seconds, "wall_seconds": self.wall_seconds,
                "reason": self.reason, "failure_time": self.failure_time,
                "convergence_time": self.convergence_time, "optimum_variance": self.optimum_variance,
                "reduced_fraction": self.reduced_fraction, **self.adapter_report}


def episode_outcome(outcome) -> EpisodeResult:
    """An executor's result as an EpisodeResult: a TaskFailure (the episode
    raised, or its worker process died) becomes a result with status
    "error" or "crashed" and the failure's message as its reason."""
    if isinstance(outcome, EpisodeResult):
        return outcome
    log.warning("episode %s: %s", outcome.kind, outcome.message)
    return EpisodeResult(status=outcome.kind, J=None, power_factor_mean=None, simulated_seconds=0.0,
                         wall_seconds=0.0, reason=outcome.message)


def plant_outputs(extra=()):
    """The outputs an episode reads from the plant, controller's first."""
    names = list(FlightController.MEASURED)
    for n in (*QualityOfFlight.MEASURED, *PowerFactor.MEASURED, *extra):
        if n not in names:
            names.append(n)
    return tuple(names)


def run_episode(plant, config: EpisodeConfig) -> EpisodeResult:
    """Runs one closed-loop episode on ``plant`` (an FMUPlant built with
    inputs BAT_INPUTS and outputs containing plant_outputs()).

    Without an adapter the controller parameters stay fixed and the index is
    taken over config.window.  With one, the adapter moves its parameters
    every step from the instantaneous index until it converges at t_c; they
    are then frozen at its optimum and the index is taken over
    [t_c, t_c + eval_seconds] (eq 51).

    A failure of the plant (discard, error, non-finite outputs) ends the
    episode with status "failed" and its reason; nothing is raised.
    """
    names = plant.output_names
    index = {n: names.index(n) for n in names}
    controller = FlightController(config.mode, config.controller, config.dt)
    perturbation = FlowPerturbation(config.perturbation)
    objective = config.make_objective()
    ic = [index[n] for n in FlightController.MEASURED]
    io = [index[n] for n in objective.MEASURED]

    def control(y, t):
        return controller(*[y[i] for i in ic]) + perturbation(t)

    def index_of(y, u, t_end):
        return objective(*[y[i] for i in io])

    return _closed_loop(plant, config, controller, objective, control, index_of, BAT_INPUTS, index,
                        i_pf=index["power_factor"])


def _closed_loop(plant, config, controller, objective, control, index_of, input_names, output_index, i_pf=None,
                 expression_errors=False) -> EpisodeResult:
    """The loop both episodes share: u = control(y, t), one plant step, the
    index j_inst = index_of(y, u, t_end) of the step's end; the adapter
    (_Adaptation) moves the controller until t_c, then the index is taken
    over the evaluation window (config.window without an adapter, eq 51
    with one), and the mean of output i_pf beside it.  A SimulationError,
    and with expression_errors an ArithmeticError or ValueError of an
    expression, ends the episode as "failed" with its reason."""
    dt = config.dt
    n_steps = int(round(config.duration / dt))
    inner = _Adaptation(config, objective.sense, controller, output_index) if config.adapter else None
    adapted = inner.names if inner else ()
    win_start, win_end = config.window_bounds() if inner is None else (math.inf, math.inf)
    trace_every = config.trace_every
    trace_names = ("time", *input_names, *plant.output_names, *adapted)
    trace = []
    j_sum = pf_sum = 0.0
    n_window = 0
    p = inner.p if inner else []
    u = []
    handled = (SimulationError, ArithmeticError, ValueError) if expression_errors else SimulationError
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
            if trace_every and k % trace_every == 0:
                trace.append((t, *u, *y, *p))
            y = plant.step(dt, u).tolist()
            t_end = t + dt
            j_inst = index_of(y, u, t_end)
            if inner is not None and inner.t_c is None:
                if adapting:
                    win_start, win_end = inner.observe(t_end, y, j_inst)
                    p = inner.p
                continue
            if win_start < t_end <= win_end + 1e-9:
                # rectangle rule on the samples at the end of each step
                j_sum += j_inst
                if i_pf is not None:
                    pf_sum += y[i_pf]
                n_window += 1
            if t_end >= win_end - 1e-9:
                break
    except handled as exc:
        wall = time.perf_counter() - wall
        if isinstance(exc, SimulationError):
            log.info("episode failed at t = %.3f s: %s", exc.time, exc.reason)
            return EpisodeResult("failed", None, None, float(exc.time), wall, exc.reason, float(exc.time),
                                 trace_names, trace, dict(zip(adapted, p)))
        reason = f"expression failed at t = {t:.6g} s: {exc}"
        log.info("episode failed: %s", reason)
        return EpisodeResult("failed", None, None, t, wall, reason, t, trace_names, trace, dict(zip(adapted, p)))
    wall = time.perf_counter() - wall
    t_final = t + dt
    if trace_every:
        trace.append((t_final, *u, *y, *p))
    J = j_sum * dt if objective.integral else j_sum / max(n_window, 1)
    extra = inner.result() if inner is not None else {}
    if not n_window:
        return EpisodeResult("failed", None, None, t_final, wall, "empty evaluation window", None,
                             trace_names, trace, **extra)
    if not math.isfinite(J):
        return EpisodeResult("failed", None, None, t_final, wall, f"the objective is not finite ({J})", None,
                             trace_names, trace, **extra)
    pf_mean = pf_sum / n_window if i_pf is not None else None
    return EpisodeResult("ok", J, pf_mean, t_final, wall, "", None, trace_names, trace, **extra)


class _Adaptation:
    """The inner loop's part of an episode, for both loops: from the end of
    the warm-up the adapter moves the controller's parameters (``propose``,
    then ``observe`` with the step's outputs and index) until it converges
    at t_c, or until the latest start that still leaves the evaluation
    window; the guard makes it avoid() parameters where a plant output left
    its bounds."""

    def __init__(self, config: EpisodeConfig, sense, controller, output_index):
        spec = self.spec = config.adapter
        self.adapter = spec.build(sense, config.dt)
        self.names = tuple(spec.names)
        self.controller = controller
        self.guards = [(output_index[n], lo, hi) for n, lo, hi in spec.guard]
        self.latest_start = config.duration - spec.settle - spec.eval_seconds  # converge here at the latest
        self.t_c = None
        self.converged = False
        self.p = _set_adapted(controller, self.names, list(spec.initial))
        self.adapter.reset(list(spec.initial))

    def adapting(self, t) -> bool:
        return self.t_c is None and t >= self.spec.warmup

    def propose(self, t):
        self.p = _set_adapted(self.controller, self.names, self.adapter.propose(t).tolist())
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
                    adapter_report=_surface_report(self.adapter, self.names))


def _set_adapted(controller, names, values):
    """Sets the adapted controller parameters; returns the values."""
    for name, value in zip(names, values):
        controller.set(name, value)
    return values


def _surface_report(adapter, names):
    """Bounds of the reduced space and the flatness (eq 84) of the adapter's
    response surface over it and over the full space, where it has them."""
    report = {"guard_events": adapter.guard_events} if hasattr(adapter, "guard_events") else {}
    basis, mean, mask = (getattr(adapter, a, None) for a in ("basis", "mean", "reduced_mask"))
    if basis is None or mean is None or mask is None:
        return report
    from .inner import flatness

    mean, mask = np.asarray(mean), np.asarray(mask)
    return {"reduced_lower": dict(zip(names, basis[mask].min(axis=0).tolist())),
            "reduced_upper": dict(zip(names, basis[mask].max(axis=0).tolist())),
            "flatness_reduced": flatness(mean[mask]), "flatness_full": flatness(mean), **report}


_PLANTS = {}


def _plant_for(fmu_path, outputs, inputs=BAT_INPUTS, spec=None):
    """This process's FMUPlant for an FMU, its inputs and outputs and how to
    open it, instantiated once and reused with reset() by every later
    episode."""
    from .plant import FMUPlant

    key = (str(fmu_path), tuple(inputs), tuple(outputs), spec)
    plant = _PLANTS.get(key)
    if plant is None:
        kwargs = spec.kwargs() if spec is not None else {}
        plant = _PLANTS[key] = FMUPlant(fmu_path, inputs, outputs, instance_name="episode", **kwargs)
    return plant


def _available(fmu_path, names, spec):
    """The names the FMU can output (a BAT-like vendor FMU may lack some
    trace outputs)."""
    from .plant import describe_fmu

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


def generic_outputs(config: EpisodeConfig):
    """The outputs a generic episode reads: the measured ones, then the
    plant outputs the objective uses."""
    names = list(config.control.measured)
    for n in config.objective_spec.names if config.objective_spec is not None else ():
        if n not in names and n not in _non_plant_names(config):
            names.append(n)
    for n in guard_outputs(config):
        if n not in names:
            names.append(n)
    return tuple(names)


def guard_outputs(config: EpisodeConfig):
    """The plant outputs the adapter's guard watches."""
    return tuple(g[0] for g in config.adapter.guard) if config.adapter is not None else ()


def _non_plant_names(config):
    c = config.control
    return {"t", *config.controller, *c.signals, *c.plant_inputs}


def run_episode_on(fmu_path, config: EpisodeConfig) -> EpisodeResult:
    """run_episode (or run_generic_episode) on this process's cached plant
    (picklable entry point for worker processes)."""
    spec = config.plant_spec
    if config.control is not None:
        plant = _plant_for(fmu_path, generic_outputs(config), config.control.plant_inputs, spec)
        return run_generic_episode(plant, config)
    extra = ()
    if config.trace_every:
        extra = TRACE_OUTPUTS if spec is None else _available(fmu_path, TRACE_OUTPUTS, spec)
    if config.objective_spec is not None:
        extra = (*extra, *config.objective_spec.names)
    outputs = plant_outputs((*extra, *guard_outputs(config)))
    return run_episode(_plant_for(fmu_path, outputs, BAT_INPUTS, spec), config)


def run_generic_episode(plant, config: EpisodeConfig) -> EpisodeResult:
    """One closed-loop episode of the generic controller (config.control) on
    ``plant`` (an FMUPlant with inputs control.plant_inputs and outputs
    generic_outputs(config)), scored by the expression objective.

    The same rules as run_episode: without an adapter the index is taken
    over config.window; with one, the adapter moves its parameters every
    sample from the instantaneous index (the objective's integrand) until
    it converges at t_c, then they are frozen at its optimum and the index
    is taken over [t_c, t_c + eval_seconds] (eq 51).  A failure of the
    plant or of an expression (division by zero, a domain error) ends the
    episode with status "failed" and its reason; nothing is raised.
    """
    from .generic import GenericController

    names = plant.output_names
    controller = GenericController(config.control, config.controller, config.dt, names)
    objective = config.make_objective()
    inputs = tuple(plant.input_names)
    signals = config.control.signals
    # the objective reads from env = outputs + inputs + references + [t] + its parameters
    params_used = [n for n in objective.MEASURED if n in controller.params and n not in names and n not in inputs]
    position = {}
    for i, n in enumerate((*names, *inputs, *signals, "t", *params_used)):
        position.setdefault(n, i)
    io = [position[n] for n in objective.MEASURED]
    params = controller.params

    def index_of(y, u, t_end):
        env = y + u + controller.refs + [t_end] + [params[n] for n in params_used]
        return objective(*[env[i] for i in io])

    return _closed_loop(plant, config, controller, objective, controller, index_of, inputs,
                        {n: i for i, n in enumerate(names)}, expression_errors=True)
