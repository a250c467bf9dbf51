"""The run-time specifications: the contract between a scenario and
everything that runs it.  A :class:`~codesign.scenario.Scenario` is read
into these picklable values; the episode loop, the plant, the controllers
and the study take them and nothing else of the scenario file.

* :class:`ParameterSpec` -- one typed parameter (unit, bounds, factor to SI)
* :class:`PlantSpec` -- how an FMU is opened (interface, integrator, names, units)
* :class:`LoopSpec`, :class:`ControlSpec` -- the generic controller's loops and driven inputs
* :class:`ObjectiveSpec` -- an expression objective
* :class:`AdapterSpec` -- an inner-loop adapter and its window
* :class:`EpisodeConfig` -- everything one episode needs
* :class:`DesignSpace`, :class:`OuterSpec` -- the outer loop's design variables and strategy
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from .errors import ScenarioError
from .units import unit_product, unit_ratio

__all__ = ["ParameterSpec", "PlantSpec", "INTERFACES", "INTEGRATORS", "LoopSpec", "ControlSpec", "LOOP_KINDS",
           "REFERENCES", "LOOP_FIELDS", "ObjectiveSpec", "AdapterSpec", "ControlSetup", "EpisodeConfig", "DesignSpace",
           "admissible_nearest", "OuterSpec", "value_text", "values_text"]


def value_text(value, digits=4) -> str:
    """A design or controller value as text: a bool as true or false, a number to ``digits`` significant digits."""
    return ("true" if value else "false") if isinstance(value, bool) else f"{value:.{digits}g}"


def values_text(values: dict, digits=4) -> str:
    """``name = value, ...`` of :func:`value_text`."""
    return ", ".join(f"{n} = {value_text(v, digits)}" for n, v in values.items())

@dataclass(frozen=True)
class ParameterSpec:
    """One typed parameter: ``value_si = value * factor``."""
    name: str
    default: float
    min: float
    max: float
    unit: str          # the unit users type
    description: str
    factor: float = 1.0

    def to_si(self, value: float) -> float:
        return float(value) * self.factor

    def from_si(self, value: float) -> float:
        return float(value) / self.factor

    def checked_si(self, source, where, value: float) -> float:
        """A typed value of a scenario inside [min, max], as SI; else a
        ScenarioError naming the file and the field."""
        if not self.min <= value <= self.max:
            raise ScenarioError(source, where, f"{value:g} {self.unit} is outside [{self.min:g}, {self.max:g}] "
                                f"{self.unit}")
        return self.to_si(value)


INTERFACES = ("co_simulation", "model_exchange")
INTEGRATORS = ("cvode",)


@dataclass(frozen=True)
class PlantSpec:
    """How an episode opens its FMU (picklable, hashable): the interface and
    integrator, the tolerance, and the scenario's name map and typed units
    as (name, value) pairs.  The default is the plain co-simulation FMU with
    its own names in SI."""
    interface: str | None = None
    integrator: str | None = None
    tolerance: float | None = None
    name_map: tuple = ()
    units: tuple = ()

    def kwargs(self) -> dict:
        """FMUPlant keyword arguments."""
        return {"interface": self.interface, "integrator": self.integrator, "tolerance": self.tolerance,
                "name_map": dict(self.name_map), "units": dict(self.units)}


LOOP_KINDS = ("pid", "lead")
REFERENCES = ("constant", "square", "sine")
INF = math.inf

#: short name in a loop table -> (full name pattern, default, min, max, unit kind, description, adaptable)
#: unit kind: "y" the measured signal's unit, "gain" (u per y), "gain_i" (u per y s), "gain_d" (u s per y),
#: "s" seconds, "u" the actuated input's unit
LOOP_FIELDS = {
    "sp": ("{}_sp", 0.0, -INF, INF, "y", "Set-point (the reference's mean)", True),
    "amp": ("{}_amp", 0.0, -INF, INF, "y", "Reference amplitude (square and sine references)", True),
    "period": ("{}_period", 10.0, 1e-6, INF, "s", "Reference period (square and sine references)", True),
    "kp": ("kp_{}", 1.0, -INF, INF, "gain", "Proportional gain", True),
    "ki": ("ki_{}", 0.0, -INF, INF, "gain_i", "Integral gain (PID)", True),
    "kd": ("kd_{}", 0.0, -INF, INF, "gain_d", "Derivative gain", True),
    "tau": ("tau_{}", 0.1, 1e-6, INF, "s", "Derivative / lead filter time constant (fixed during an episode)",
            False),
    "u0": ("u0_{}", 0.0, -INF, INF, "u", "Output bias", True),
    "u_min": ("u_min_{}", -INF, -INF, INF, "u", "Output lower limit", True),
    "u_max": ("u_max_{}", INF, -INF, INF, "u", "Output upper limit", True),
}


@dataclass(frozen=True)
class LoopSpec:
    """One SISO loop: the plant output it measures, the plant input it drives."""
    name: str
    kind: str
    measure: str
    actuate: str
    reference: str = "constant"

    def fields(self):
        """The short parameter names this loop has."""
        names = ["sp"]
        if self.reference != "constant":
            names += ["amp", "period"]
        names += ["kp", "ki", "kd", "tau"] if self.kind == "pid" else ["kp", "kd", "tau"]
        return names + ["u0", "u_min", "u_max"]

    def parameter(self, short: str) -> str:
        return LOOP_FIELDS[short][0].format(self.name)

    @property
    def signal(self) -> str:
        return f"{self.name}_ref"


@dataclass(frozen=True)
class ControlSpec:
    """The generic controller of a scenario (picklable).

    loops : the SISO loops, in order
    drives : (plant input, expression text) pairs: inputs set from
        expressions of ``t`` and the controller parameters
    """
    loops: tuple
    drives: tuple = ()
    case = "generic"   # the case that runs it (codesign.cases)
    mode = "generic"
    sense = "min"      # of no index of its own: an expression objective gives the sense

    @property
    def plant_inputs(self) -> tuple:
        return tuple(lp.actuate for lp in self.loops) + tuple(name for name, _ in self.drives)

    @property
    def measured(self) -> tuple:
        out = []
        for lp in self.loops:
            if lp.measure not in out:
                out.append(lp.measure)
        return tuple(out)

    @property
    def signals(self) -> tuple:
        return tuple(lp.signal for lp in self.loops)

    def parameter_specs(self, units=None) -> dict:
        """name -> ParameterSpec.  ``units``: plant name -> (typed unit,
        factor) of the measured and actuated signals, for the set-points'
        typed units (their factor) and the gains' unit labels."""
        units = units or {}
        specs = {}
        for lp in self.loops:
            y_unit, y_factor = units.get(lp.measure, ("", 1.0))
            u_unit, _ = units.get(lp.actuate, ("", 1.0))
            y_si = units.get(lp.measure + "#internal", y_unit)
            u_si = units.get(lp.actuate + "#internal", u_unit)
            for short in lp.fields():
                pattern, default, lo, hi, kind, text, _ = LOOP_FIELDS[short]
                unit, factor = {"y": (y_unit, y_factor), "s": ("s", 1.0), "u": (u_unit, 1.0),
                                "gain": (unit_ratio(u_si, y_si), 1.0),
                                "gain_i": (unit_ratio(u_si, unit_product(y_si, "s")), 1.0),
                                "gain_d": (unit_ratio(unit_product(u_si, "s"), y_si), 1.0)}[kind]
                name = pattern.format(lp.name)
                specs[name] = ParameterSpec(name, default, lo, hi, unit,
                                            f"{text} of loop {lp.name} ({lp.measure} -> {lp.actuate})", factor)
        return specs

    def adaptable(self) -> tuple:
        return tuple(lp.parameter(s) for lp in self.loops for s in lp.fields() if LOOP_FIELDS[s][6])


@dataclass(frozen=True)
class ObjectiveSpec:
    """An expression objective (picklable): ``aggregate(integrand)`` over the
    evaluation window, to be minimised or maximised."""
    text: str
    aggregate: str
    integrand: str
    sense: str
    names: tuple = field(default=())   # canonical names the integrand reads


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


class ControlSetup(Protocol):
    """A case's run-time setup (picklable): ``case`` names the case that
    runs it (codesign.cases.CASES), ``mode`` is its name for the setup and
    ``sense`` the sense of its own index."""
    case: str
    mode: str
    sense: str


@dataclass
class EpisodeConfig:
    """Everything one episode needs, in SI units.

    controller : the controller's parameters, SI
    control : the case's run-time setup (a :class:`ControlSetup`: the BAT's
        codesign.cases.bat.FlightSetup, or a :class:`ControlSpec`)
    plant : the plant parameters to set, internal units
    window : (start, end) of the evaluation window of eqs 22/24, s; end
        defaults to the duration.  With an adapter the window starts at the
        convergence time t_c and lasts adapter.eval_seconds (eq 51); the
        duration is then the longest the episode may run.
    trace_every : keep every n-th sample in the trace (0: no trace).
    plant_spec : how to open the FMU (interface, integrator, tolerance, name
        map, typed units); None: co-simulation, FMU names, SI.
    objective_spec : an expression objective, or None for the case's own index.
    """
    controller: dict
    control: ControlSetup
    plant: dict = field(default_factory=dict)
    duration: float = 90.0
    dt: float = 0.025
    window: tuple = (30.0, None)
    trace_every: int = 0
    adapter: AdapterSpec | None = None
    plant_spec: PlantSpec | None = None
    objective_spec: ObjectiveSpec | None = None

    def window_bounds(self):
        start, end = self.window
        end = self.duration if end is None else end
        if not 0 <= start < end <= self.duration + 1e-9:
            raise ValueError(f"evaluation window [{start}, {end}] s must lie inside the episode [0, {self.duration}] s")
        return start, end


@dataclass
class DesignSpace:
    """The outer loop's design variables: plant parameters of the FMU and,
    for a simultaneous baseline, controller parameters held fixed during each
    episode.  Bounds are SI; ``units`` gives (typed unit, factor to SI).

    ``types`` is each variable's FMI type ("Real" for a controller
    parameter) and ``values`` its admissible values: None for a continuous
    axis; for a discrete one (an Integer/Int*/UInt*, Boolean or Enumeration
    plant parameter) the values in [lower, upper] in increasing order, a
    ``range`` of an integer axis, ``(False, True)`` of a boolean and the
    item values (ints) of an enumeration.  Both default to every variable
    floating-point."""
    names: tuple
    kinds: tuple      # "plant" or "controller" per name
    lower: tuple
    upper: tuple
    units: tuple
    types: tuple = ()   # () : "Real" for every name
    values: tuple = ()  # () : None (continuous) for every name

    def __post_init__(self):
        self.types = tuple(self.types) or ("Real",) * len(self.names)
        self.values = tuple(self.values) or (None,) * len(self.names)

    @property
    def discrete(self) -> tuple:
        """True per variable whose axis is discrete."""
        return tuple(v is not None for v in self.values)

    def typed(self, point) -> dict:
        """SI values -> the values as typed (degrees for angles; a discrete
        variable's admissible value, an int or a bool, nearest to its coordinate)."""
        return {n: float(v) / u[1] if a is None else admissible_nearest(a, v)
                for n, v, u, a in zip(self.names, point, self.units, self.values)}

    def split(self, point):
        """SI values -> (plant parameter dict, controller parameter dict); a
        discrete variable's value as its type (:func:`admissible_nearest`)."""
        plant, controller = {}, {}
        for name, kind, value, admissible in zip(self.names, self.kinds, point, self.values):
            typed = float(value) if admissible is None else admissible_nearest(admissible, value)
            (plant if kind == "plant" else controller)[name] = typed
        return plant, controller


def admissible_nearest(values, x):
    """The admissible value of a discrete axis (a ``range`` or a tuple of
    ints or bools, increasing) nearest to the coordinate ``x``, as its type."""
    x = float(x)
    if isinstance(values, range):  # an integer axis: no need to walk a long range
        return min(max(int(round(x)), values[0]), values[-1])
    return min(values, key=lambda a: abs(a - x))


@dataclass
class OuterSpec:
    """The outer loop (docs/scenarios.md, [outer])."""
    strategy: str
    batch_size: int = 8
    iterations: int = 4
    seed: int = 0
    points_per_axis: int | None = None
    stop_reduction: float = 99.0     # percent of the design space rejected
    stop_flatness: float = 0.0       # percent spread of the mean over the reduced space (eq 84 analogue); 0 = off
    max_failed_fraction: float = 0.5
    confirm: bool = True
    compare: bool = True             # the Table 16 comparison after the confirmation
    refine: bool = False             # fly the adapted controller's grid neighbours after the confirmation
    settings: dict = field(default_factory=dict)
