"""Scenario files (TOML) -> validated, typed :class:`Scenario`.

Every mistake raises :class:`ScenarioError` naming the file, the field and
the reason, before anything runs.  The format is documented in
docs/scenarios.md.
"""
from __future__ import annotations

import difflib
import math
import pathlib
from dataclasses import dataclass, field

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .errors import CodesignError
from .flight.parameters import (CONTROLLER_PARAMETERS, DEG, FLIGHT_MODES, OBJECTIVE_PARAMETERS,
                                PERTURBATION_PARAMETERS, defaults_si)

__all__ = ["ScenarioError", "Scenario", "DesignSpace", "OuterSpec", "load_scenario", "default_scenario", "OBJECTIVES"]

OBJECTIVES = ("quality_of_flight", "power_factor")
BUNDLED_BAT = "bundled:bat"
DEFAULT_OBJECTIVE = {"stationary": "quality_of_flight", "squarewave": "power_factor", "crosswind": "power_factor"}


class ScenarioError(CodesignError, ValueError):
    """A scenario (or --set) mistake: ``file: field: reason``.

    When a file has several mistakes, the first is raised and ``errors``
    lists them all (the message has one line per mistake)."""

    def __init__(self, source, field_name, reason, more=()):
        self.source, self.field, self.reason = str(source), field_name, reason
        self.errors = [self, *more]
        lines = [f"{e.source}: {e.field}: {e.reason}" if e.field else f"{e.source}: {e.reason}" for e in self.errors]
        super().__init__("\n".join(lines))


@dataclass
class Scenario:
    """A validated scenario; parameter values are SI."""
    source: str
    name: str
    fmu: str
    mode: str
    dt: float
    duration: float
    window: tuple
    objective: str
    weights: tuple
    trace_every: int
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    perturbation: dict = field(default_factory=dict)
    plant_units: dict = field(default_factory=dict)  # name -> (typed unit, factor to SI)
    adapter: object = None  # episode.AdapterSpec of the inner loop, or None
    design: object = None   # DesignSpace of the outer loop, or None
    outer: object = None    # OuterSpec, or None
    text: str = ""          # the scenario file as read (stored with a study)
    overrides: dict = field(default_factory=dict)  # --mode and --set of load_scenario (stored with a study)

    @property
    def sense(self) -> str:
        return "min" if self.objective == "quality_of_flight" else "max"

    def fmu_path(self) -> pathlib.Path:
        if self.fmu == BUNDLED_BAT:
            from .fmubuild import build_fmu
            return build_fmu("bat")
        return pathlib.Path(self.fmu)

    def episode_config(self):
        from .episode import EpisodeConfig

        return EpisodeConfig(mode=self.mode, controller=dict(self.controller), perturbation=dict(self.perturbation),
                             objective=self.objective, weights=self.weights, plant=dict(self.plant),
                             duration=self.duration, dt=self.dt, window=self.window,
                             trace_every=self.trace_every, adapter=self.adapter)

    def typed(self) -> dict:
        """The parameter values as a user types them (degrees for angles)."""
        out = {"plant": {}, "controller": {}, "perturbation": {}}
        for name, value in self.plant.items():
            out["plant"][name] = value / self.plant_units.get(name, ("", 1.0))[1]
        for name, value in self.controller.items():
            out["controller"][name] = CONTROLLER_PARAMETERS[name].from_si(value)
        for name, value in self.perturbation.items():
            out["perturbation"][name] = PERTURBATION_PARAMETERS[name].from_si(value)
        return out


@dataclass
class DesignSpace:
    """The outer loop's design variables: plant parameters of the FMU and,
    for a simultaneous baseline, controller parameters held fixed during each
    episode.  Bounds are SI; ``units`` gives (typed unit, factor to SI)."""
    names: tuple
    kinds: tuple      # "plant" or "controller" per name
    lower: tuple
    upper: tuple
    units: tuple

    def typed(self, point) -> dict:
        """SI values -> the values as typed (degrees for angles)."""
        return {n: float(v) / u[1] for n, v, u in zip(self.names, point, self.units)}

    def split(self, point):
        """SI values -> (plant parameter dict, controller parameter dict)."""
        plant, controller = {}, {}
        for name, kind, value in zip(self.names, self.kinds, point):
            (plant if kind == "plant" else controller)[name] = float(value)
        return plant, controller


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
    settings: dict = field(default_factory=dict)


def _number(source, where, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, where, f"expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(source, where, f"{value} is not finite")
    return value


def _unknown(source, where, name, known):
    close = difflib.get_close_matches(name, list(known), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return ScenarioError(source, where, f"unknown name {name!r}{hint}")


def _check_spec(source, where, spec, value):
    if not spec.min <= value <= spec.max:
        raise ScenarioError(source, where, f"{value:g} {spec.unit} is outside [{spec.min:g}, {spec.max:g}] {spec.unit}")
    return spec.to_si(value)


class _Builder:
    """Collects and checks values from a TOML table and --set assignments."""

    def __init__(self, source):
        self.source = source
        self.fmu = BUNDLED_BAT
        self.mode = "stationary"
        self.dt = 0.025
        self.duration = 90.0
        self.window = [30.0, None]
        self.objective = None
        self.weights = {k: s.default for k, s in OBJECTIVE_PARAMETERS.items()}
        self.trace_every = 4
        self.name = pathlib.Path(str(source)).stem if source != "(defaults)" else "BAT nominal"
        self.plant_typed = {}
        self.controller = defaults_si(CONTROLLER_PARAMETERS)
        self.perturbation = defaults_si(PERTURBATION_PARAMETERS)
        self.inner_strategy = None
        self.inner_eval = 60.0
        self.inner_warmup = 20.0
        self.inner_parameters = {}
        self.inner_settings = {}
        self.design_typed = {}   # name -> (where, lo, hi)
        self.outer = None
        self.errors = []

    def guard(self, fn, *args):
        """Runs one field's check; a mistake is kept and reading goes on, so
        that one load reports every mistake of the file."""
        try:
            return fn(*args)
        except ScenarioError as exc:
            self.errors.extend(exc.errors)
            return None

    def raise_errors(self):
        if self.errors:
            first, *more = self.errors
            raise ScenarioError(first.source, first.field, first.reason, more)

    def set_controller(self, where, name, value):
        spec = CONTROLLER_PARAMETERS.get(name)
        if spec is None:
            raise _unknown(self.source, where, name, CONTROLLER_PARAMETERS)
        self.controller[name] = _check_spec(self.source, where, spec, _number(self.source, where, value))

    def set_perturbation(self, where, name, value):
        spec = PERTURBATION_PARAMETERS.get(name)
        if spec is None:
            raise _unknown(self.source, where, name, PERTURBATION_PARAMETERS)
        self.perturbation[name] = _check_spec(self.source, where, spec, _number(self.source, where, value))

    def set_weight(self, where, name, value):
        spec = OBJECTIVE_PARAMETERS[name]
        _check_spec(self.source, where, spec, _number(self.source, where, value))
        self.weights[name] = float(value)

    def set_any(self, where, name, value):
        """A --set NAME=VALUE: controller, perturbation, objective or plant name."""
        if name in CONTROLLER_PARAMETERS:
            self.set_controller(where, name, value)
        elif name in PERTURBATION_PARAMETERS:
            self.set_perturbation(where, name, value)
        elif name in OBJECTIVE_PARAMETERS:
            self.set_weight(where, name, value)
        elif name in ("duration", "dt", "window_start", "window_end"):
            self.set_timing(where, name, value)
        else:
            self.plant_typed[name] = (where, _number(self.source, where, value))

    def set_timing(self, where, name, value):
        value = _number(self.source, where, value)
        if name in ("duration", "dt") and not value > 0:
            raise ScenarioError(self.source, where, f"{value:g} s must be positive")
        if name == "duration":
            self.duration = value
        elif name == "dt":
            self.dt = value
        elif name == "window_start":
            self.window[0] = value
        else:
            self.window[1] = value

    def read_table(self, data):
        allowed = {"name", "description", "plant", "flight", "controller", "perturbation", "objective", "episode",
                   "inner", "design", "outer"}
        for key in data:
            if key not in allowed:
                self.errors.append(_unknown(self.source, key, key, allowed))
        if "name" in data:
            if isinstance(data["name"], str):
                self.name = data["name"]
            else:
                self.errors.append(ScenarioError(self.source, "name", "expected a string"))
        plant = self.guard(self._section, data, "plant", {"fmu", "parameters"}) or {}
        if "fmu" in plant:
            self.guard(self.set_fmu, plant["fmu"])
        for name, value in (self.guard(self._section, plant, "parameters", None, "plant.parameters") or {}).items():
            where = f"plant.parameters.{name}"
            number = self.guard(_number, self.source, where, value)
            if number is not None:
                self.plant_typed[name] = (where, number)
        flight = self.guard(self._section, data, "flight", {"mode", "dt"}) or {}
        if "mode" in flight:
            self.guard(self.set_mode, "flight.mode", flight["mode"])
        if "dt" in flight:
            self.guard(self.set_timing, "flight.dt", "dt", flight["dt"])
        for name, value in (self.guard(self._section, data, "controller", None) or {}).items():
            self.guard(self.set_controller, f"controller.{name}", name, value)
        for name, value in (self.guard(self._section, data, "perturbation", None) or {}).items():
            self.guard(self.set_perturbation, f"perturbation.{name}", name, value)
        objective = self.guard(self._section, data, "objective",
                               {"kind", "k1", "k2", "k3", "window_start", "window_end"}) or {}
        for name, value in objective.items():
            where = f"objective.{name}"
            if name == "kind":
                if value in OBJECTIVES:
                    self.objective = value
                else:
                    self.errors.append(ScenarioError(self.source, where,
                                                     f"{value!r} is not one of {', '.join(OBJECTIVES)}"))
            elif name in OBJECTIVE_PARAMETERS:
                self.guard(self.set_weight, where, name, value)
            else:
                self.guard(self.set_timing, where, name, value)
        inner = self.guard(self._section, data, "inner", {"strategy", "eval_seconds", "warmup", "parameters",
                                                          "settings"})
        if inner:
            self.read_inner(inner)
        episode = self.guard(self._section, data, "episode", {"duration", "trace_every"}) or {}
        if "duration" in episode:
            self.guard(self.set_timing, "episode.duration", "duration", episode["duration"])
        if "trace_every" in episode:
            every = episode["trace_every"]
            if isinstance(every, bool) or not isinstance(every, int) or every < 0:
                self.errors.append(ScenarioError(self.source, "episode.trace_every", "expected a whole number >= 0"))
            else:
                self.trace_every = every
        for name, bounds in (self.guard(self._section, data, "design", None) or {}).items():
            self.guard(self.read_design_variable, name, bounds)
        outer = self.guard(self._section, data, "outer", set(OUTER_FIELDS) | {"strategy", "settings"})
        if outer is not None and "outer" in data:
            self.guard(self.read_outer, outer)

    def set_fmu(self, fmu):
        if not isinstance(fmu, str):
            raise ScenarioError(self.source, "plant.fmu", "expected a path or 'bundled:bat'")
        if fmu != BUNDLED_BAT:
            path = pathlib.Path(fmu)
            if not path.is_absolute():
                path = pathlib.Path(str(self.source)).parent / path
            fmu = str(path)
        self.fmu = fmu

    def read_design_variable(self, name, bounds):
        where = f"design.{name}"
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise ScenarioError(self.source, where, "expected [lower, upper]")
        lo, hi = (_number(self.source, where, v) for v in bounds)
        if not lo < hi:
            raise ScenarioError(self.source, where, f"lower bound {lo:g} must be below the upper bound {hi:g}")
        self.design_typed[name] = (where, lo, hi)

    def read_outer(self, outer):
        from .outer import STRATEGIES

        strategy = outer.get("strategy")
        if strategy not in STRATEGIES:
            raise ScenarioError(self.source, "outer.strategy", f"{strategy!r} is not one of {', '.join(STRATEGIES)}")
        spec = OuterSpec(strategy)
        for name, (kind, check) in OUTER_FIELDS.items():
            if name in outer:
                value = self.guard(_outer_value, self.source, f"outer.{name}", outer[name], kind, check)
                if value is not None:
                    setattr(spec, name, value)
        settings = self.guard(self._section, outer, "settings", None, "outer.settings")
        spec.settings = dict(settings or {})
        self.outer = spec

    def read_inner(self, inner):
        from .inner import STRATEGIES

        strategy = inner.get("strategy")
        if strategy not in STRATEGIES:
            raise ScenarioError(self.source, "inner.strategy", f"{strategy!r} is not one of {', '.join(STRATEGIES)}")
        self.inner_strategy = strategy
        if "eval_seconds" in inner:
            self.inner_eval = _number(self.source, "inner.eval_seconds", inner["eval_seconds"])
            if not self.inner_eval > 0:
                raise ScenarioError(self.source, "inner.eval_seconds", "must be positive")
        if "warmup" in inner:
            self.inner_warmup = _number(self.source, "inner.warmup", inner["warmup"])
            if self.inner_warmup < 0:
                raise ScenarioError(self.source, "inner.warmup", "must not be negative")
        params = self._section(inner, "parameters", None, "inner.parameters")
        if not params:
            raise ScenarioError(self.source, "inner.parameters", "name at least one controller parameter to adapt")
        for name, triple in params.items():
            self.guard(self.read_inner_parameter, name, triple)
        self.inner_settings = dict(self._section(inner, "settings", None, "inner.settings"))

    def read_inner_parameter(self, name, triple):
        from .flight import FlightController

        where = f"inner.parameters.{name}"
        spec = CONTROLLER_PARAMETERS.get(name)
        if spec is None:
            raise _unknown(self.source, where, name, CONTROLLER_PARAMETERS)
        if name not in FlightController.ADAPTABLE:
            raise ScenarioError(self.source, where, f"cannot change during a run; adaptable: "
                                f"{', '.join(FlightController.ADAPTABLE)}")
        if not isinstance(triple, list) or len(triple) != 3:
            raise ScenarioError(self.source, where, "expected [lower, upper, initial]")
        lo, hi, x0 = (_number(self.source, where, v) for v in triple)
        if not lo < hi:
            raise ScenarioError(self.source, where, f"lower bound {lo:g} must be below the upper bound {hi:g}")
        if not lo <= x0 <= hi:
            raise ScenarioError(self.source, where, f"initial value {x0:g} lies outside [{lo:g}, {hi:g}]")
        for value in (lo, hi):
            _check_spec(self.source, where, spec, value)
        self.inner_parameters[name] = (spec.to_si(lo), spec.to_si(hi), spec.to_si(x0))

    def set_mode(self, where, mode):
        if mode not in FLIGHT_MODES:
            raise ScenarioError(self.source, where, f"{mode!r} is not one of {', '.join(FLIGHT_MODES)}")
        self.mode = mode

    def _section(self, data, key, allowed, where=None):
        where = where or key
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise ScenarioError(self.source, where, "expected a table")
        if allowed is None:
            return value
        for k in value:
            if k not in allowed:  # kept as a mistake; the known keys are still read
                self.errors.append(_unknown(self.source, f"{where}.{k}", k, allowed))
        return {k: v for k, v in value.items() if k in allowed}

    def build(self) -> Scenario:
        objective = self.objective or DEFAULT_OBJECTIVE[self.mode]
        start, end = self.window[0], self.window[1] if self.window[1] is not None else self.duration
        if not 0 <= start < end <= self.duration:
            self.errors.append(ScenarioError(
                self.source, "objective.window_start",
                f"evaluation window [{start:g}, {end:g}] s must lie inside the episode [0, {self.duration:g}] s"))
        scenario = Scenario(self.source, self.name, self.fmu, self.mode, self.dt, self.duration, (start, end), objective,
                            (self.weights["k1"], self.weights["k2"], self.weights["k3"]), self.trace_every,
                            controller=self.controller, perturbation=self.perturbation)
        if self.inner_strategy:
            self.guard(self.build_adapter, scenario)
        variables = self.guard(self.fmu_variables, scenario)
        if variables is not None:
            for name, (where, value) in self.plant_typed.items():
                self.guard(self.set_plant, scenario, variables, where, name, value)
            if self.design_typed:
                self.guard(self.build_design, scenario, variables)
        if self.outer is not None:
            if not self.design_typed:
                self.errors.append(ScenarioError(self.source, "design",
                                                 "an [outer] loop needs design variables: add a [design] table"))
            else:
                self.guard(self.check_outer_settings, scenario)
        elif self.design_typed:
            self.errors.append(ScenarioError(self.source, "outer", "a [design] table needs an [outer] loop "
                                             "(strategy = 'gp_bo' or 'g_optimal')"))
        self.raise_errors()
        return scenario

    def build_adapter(self, scenario):
        from .episode import AdapterSpec

        names = tuple(self.inner_parameters)
        lo, hi, x0 = (tuple(v[i] for v in self.inner_parameters.values()) for i in range(3))
        scenario.adapter = AdapterSpec(self.inner_strategy, names, lo, hi, x0, self.inner_settings, self.inner_eval,
                                       self.inner_warmup)
        if scenario.adapter.eval_seconds + scenario.adapter.warmup >= self.duration:
            raise ScenarioError(self.source, "inner.eval_seconds",
                                f"{self.inner_eval:g} s leaves no time to adapt in a {self.duration:g} s episode")
        try:
            scenario.adapter.build(scenario.sense, self.dt)  # checks the settings now, before anything runs
        except (TypeError, ValueError) as exc:
            raise ScenarioError(self.source, "inner.settings", str(exc)) from None

    def fmu_variables(self, scenario):
        from .plant import read_variables

        try:
            return read_variables(scenario.fmu_path())
        except CodesignError as exc:
            raise ScenarioError(self.source, "plant.fmu", str(exc)) from None

    def plant_variable(self, variables, where, name):
        """The FMU's settable parameter ``name`` and its typed unit and factor."""
        info = variables.get(name)
        if info is None:
            known = [n for n, v in variables.items() if v.causality == "parameter"]
            if where.startswith("--set"):
                known += [*CONTROLLER_PARAMETERS, *PERTURBATION_PARAMETERS, *OBJECTIVE_PARAMETERS]
            if where.startswith("design"):
                known += list(CONTROLLER_PARAMETERS)
            raise _unknown(self.source, where, name, known)
        if info.causality != "parameter" or info.variability not in ("fixed", "tunable"):
            raise ScenarioError(self.source, where, f"{name} is a {info.variability} {info.causality}, "
                                "not a settable parameter")
        unit, factor = ("deg", DEG) if info.unit == "rad" else (info.unit or "", 1.0)
        return info, unit, factor

    def check_fmu_range(self, info, where, value, unit, factor):
        si = value * factor
        if (info.min is not None and si < info.min) or (info.max is not None and si > info.max):
            raise ScenarioError(self.source, where, f"{value:g} {unit} is outside the FMU's declared range "
                                f"[{info.min / factor:g}, {info.max / factor:g}] {unit}")
        return si

    def set_plant(self, scenario, variables, where, name, value):
        info, unit, factor = self.plant_variable(variables, where, name)
        scenario.plant[name] = self.check_fmu_range(info, where, value, unit, factor)
        scenario.plant_units[name] = (unit, factor)

    def build_design(self, scenario, variables):
        names, kinds, lower, upper, units = [], [], [], [], []
        adapted = scenario.adapter.names if scenario.adapter else ()
        for name, (where, lo, hi) in self.design_typed.items():
            spec = CONTROLLER_PARAMETERS.get(name)
            try:
                if spec is not None:
                    if name in adapted:
                        raise ScenarioError(self.source, where, f"{name} is adapted by the inner loop "
                                            "([inner.parameters]); a design variable is held fixed in each episode")
                    bounds = [_check_spec(self.source, where, spec, v) for v in (lo, hi)]
                    unit = (spec.unit, spec.factor)
                    kinds.append("controller")
                else:
                    info, unit_name, factor = self.plant_variable(variables, where, name)
                    bounds = [self.check_fmu_range(info, where, v, unit_name, factor) for v in (lo, hi)]
                    unit = (unit_name, factor)
                    kinds.append("plant")
            except ScenarioError as exc:
                self.errors.extend(exc.errors)
                continue
            names.append(name)
            lower.append(bounds[0])
            upper.append(bounds[1])
            units.append(unit)
        if len(names) == len(self.design_typed):
            scenario.design = DesignSpace(tuple(names), tuple(kinds), tuple(lower), tuple(upper), tuple(units))

    def check_outer_settings(self, scenario):
        from .outer import CandidateSet, make_strategy

        scenario.outer = self.outer
        if scenario.design is None:
            return
        space = scenario.design
        try:
            candidates = CandidateSet(space.names, space.lower, space.upper, self.outer.points_per_axis)
        except ValueError as exc:
            raise ScenarioError(self.source, "outer.points_per_axis", str(exc)) from None
        if self.outer.batch_size > len(candidates.points):
            raise ScenarioError(self.source, "outer.batch_size", f"{self.outer.batch_size} exceeds the "
                                f"{len(candidates.points)} candidate designs; raise outer.points_per_axis")
        try:
            make_strategy(self.outer.strategy, candidates, scenario.sense, **self.outer.settings)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(self.source, "outer.settings", str(exc)) from None


def _outer_value(source, where, value, kind, check):
    if kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(source, where, "expected true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(source, where, f"expected a whole number, got {value!r}")
    else:
        value = _number(source, where, value)
    reason = check(value)
    if reason:
        raise ScenarioError(source, where, reason)
    return value


#: [outer] fields: name -> (type, check returning a reason when the value is wrong)
OUTER_FIELDS = {
    "batch_size": (int, lambda v: None if v >= 1 else "must be at least 1"),
    "iterations": (int, lambda v: None if v >= 1 else "must be at least 1"),
    "seed": (int, lambda v: None if v >= 0 else "must not be negative"),
    "points_per_axis": (int, lambda v: None if v >= 2 else "must be at least 2"),
    "stop_reduction": (float, lambda v: None if 0 < v <= 100 else "a percentage in (0, 100]"),
    "stop_flatness": (float, lambda v: None if 0 <= v <= 100 else "a percentage in [0, 100]"),
    "max_failed_fraction": (float, lambda v: None if 0 < v <= 1 else "a fraction in (0, 1]"),
    "confirm": (bool, None),
    "compare": (bool, None),
}


def load_scenario(path=None, mode=None, assignments=(), text=None) -> Scenario:
    """Reads and validates a scenario file (None: the bundled BAT with
    nominal values), then applies --mode and --set NAME=VALUE overrides.

    ``text`` replaces the file's content (a study resumed from its store
    reads the scenario as it was run); ``path`` still names it and anchors
    relative FMU paths.  Every mistake found is reported in one
    :class:`ScenarioError` (its ``errors`` lists them)."""
    source = str(path) if path else "(defaults)"
    builder = _Builder(source)
    if path is not None or text is not None:
        if text is None:
            p = pathlib.Path(path)
            if not p.is_file():
                raise ScenarioError(source, "", "file not found")
            text = p.read_text()
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(source, "", f"not valid TOML: {exc}") from None
        builder.read_table(data)
    if mode is not None:
        builder.guard(builder.set_mode, "--mode", mode)
    for item in assignments:
        builder.guard(_assign, builder, source, item)
    scenario = builder.build()
    scenario.text = text or ""
    scenario.overrides = {"mode": mode, "assignments": list(assignments)}
    return scenario


def _assign(builder, source, item):
    name, sep, text = item.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ScenarioError(source, f"--set {item}", "expected NAME=VALUE")
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(source, f"--set {name}", f"{text!r} is not a number") from None
    builder.set_any(f"--set {name}", name, value)


def default_scenario(mode="stationary") -> Scenario:
    return load_scenario(None, mode=mode)
