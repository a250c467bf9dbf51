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

__all__ = ["ScenarioError", "Scenario", "load_scenario", "default_scenario", "OBJECTIVES"]

OBJECTIVES = ("quality_of_flight", "power_factor")
BUNDLED_BAT = "bundled:bat"
DEFAULT_OBJECTIVE = {"stationary": "quality_of_flight", "squarewave": "power_factor", "crosswind": "power_factor"}


class ScenarioError(CodesignError, ValueError):
    """A scenario (or --set) mistake: ``file: field: reason``."""

    def __init__(self, source, field_name, reason):
        self.source, self.field, self.reason = str(source), field_name, reason
        super().__init__(f"{source}: {field_name}: {reason}" if field_name else f"{source}: {reason}")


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
                   "inner"}
        for key in data:
            if key not in allowed:
                raise _unknown(self.source, key, key, allowed)
        if "name" in data:
            if not isinstance(data["name"], str):
                raise ScenarioError(self.source, "name", "expected a string")
            self.name = data["name"]
        plant = self._section(data, "plant", {"fmu", "parameters"})
        if "fmu" in plant:
            if not isinstance(plant["fmu"], str):
                raise ScenarioError(self.source, "plant.fmu", "expected a path or 'bundled:bat'")
            fmu = plant["fmu"]
            if fmu != BUNDLED_BAT:
                path = pathlib.Path(fmu)
                if not path.is_absolute():
                    path = pathlib.Path(str(self.source)).parent / path
                fmu = str(path)
            self.fmu = fmu
        for name, value in self._section(plant, "parameters", None, "plant.parameters").items():
            self.plant_typed[name] = (f"plant.parameters.{name}", _number(self.source, f"plant.parameters.{name}", value))
        flight = self._section(data, "flight", {"mode", "dt"})
        if "mode" in flight:
            self.set_mode("flight.mode", flight["mode"])
        if "dt" in flight:
            self.set_timing("flight.dt", "dt", flight["dt"])
        for name, value in self._section(data, "controller", None).items():
            self.set_controller(f"controller.{name}", name, value)
        for name, value in self._section(data, "perturbation", None).items():
            self.set_perturbation(f"perturbation.{name}", name, value)
        objective = self._section(data, "objective", {"kind", "k1", "k2", "k3", "window_start", "window_end"})
        for name, value in objective.items():
            where = f"objective.{name}"
            if name == "kind":
                if value not in OBJECTIVES:
                    raise ScenarioError(self.source, where, f"{value!r} is not one of {', '.join(OBJECTIVES)}")
                self.objective = value
            elif name in OBJECTIVE_PARAMETERS:
                self.set_weight(where, name, value)
            else:
                self.set_timing(where, name, value)
        inner = self._section(data, "inner", {"strategy", "eval_seconds", "warmup", "parameters", "settings"})
        if inner:
            self.read_inner(inner)
        episode = self._section(data, "episode", {"duration", "trace_every"})
        if "duration" in episode:
            self.set_timing("episode.duration", "duration", episode["duration"])
        if "trace_every" in episode:
            every = episode["trace_every"]
            if isinstance(every, bool) or not isinstance(every, int) or every < 0:
                raise ScenarioError(self.source, "episode.trace_every", "expected a whole number >= 0")
            self.trace_every = every

    def read_inner(self, inner):
        from .flight import FlightController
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
        self.inner_settings = dict(self._section(inner, "settings", None, "inner.settings"))

    def set_mode(self, where, mode):
        if mode not in FLIGHT_MODES:
            raise ScenarioError(self.source, where, f"{mode!r} is not one of {', '.join(FLIGHT_MODES)}")
        self.mode = mode

    def _section(self, data, key, allowed, where=None):
        where = where or key
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise ScenarioError(self.source, where, "expected a table")
        if allowed is not None:
            for k in value:
                if k not in allowed:
                    raise _unknown(self.source, f"{where}.{k}", k, allowed)
        return value

    def build(self) -> Scenario:
        from .plant import read_variables

        objective = self.objective or DEFAULT_OBJECTIVE[self.mode]
        start, end = self.window[0], self.window[1] if self.window[1] is not None else self.duration
        if not 0 <= start < end <= self.duration:
            raise ScenarioError(self.source, "objective.window_start",
                                f"evaluation window [{start:g}, {end:g}] s must lie inside the episode [0, {self.duration:g}] s")
        scenario = Scenario(self.source, self.name, self.fmu, self.mode, self.dt, self.duration, (start, end), objective,
                            (self.weights["k1"], self.weights["k2"], self.weights["k3"]), self.trace_every,
                            controller=self.controller, perturbation=self.perturbation)
        if self.inner_strategy:
            from .episode import AdapterSpec

            names = tuple(self.inner_parameters)
            lo, hi, x0 = (tuple(v[i] for v in self.inner_parameters.values()) for i in range(3))
            scenario.adapter = AdapterSpec(self.inner_strategy, names, lo, hi, x0, self.inner_settings, self.inner_eval,
                                           self.inner_warmup)
            if scenario.adapter.eval_seconds + scenario.adapter.warmup >= self.duration:
                raise ScenarioError(self.source, "inner.eval_seconds",
                                    f"{self.inner_eval:g} s leaves no time to adapt in a {self.duration:g} s episode")
            sense = "min" if objective == "quality_of_flight" else "max"
            try:
                scenario.adapter.build(sense, self.dt)  # checks the settings now, before anything runs
            except (TypeError, ValueError) as exc:
                raise ScenarioError(self.source, "inner.settings", str(exc)) from None
        try:
            variables = read_variables(scenario.fmu_path())
        except CodesignError as exc:
            raise ScenarioError(self.source, "plant.fmu", str(exc)) from None
        for name, (where, value) in self.plant_typed.items():
            info = variables.get(name)
            if info is None:
                known = [n for n, v in variables.items() if v.causality == "parameter"]
                if where.startswith("--set"):
                    known += [*CONTROLLER_PARAMETERS, *PERTURBATION_PARAMETERS, *OBJECTIVE_PARAMETERS]
                raise _unknown(self.source, where, name, known)
            if info.causality != "parameter" or info.variability not in ("fixed", "tunable"):
                raise ScenarioError(self.source, where, f"{name} is a {info.variability} {info.causality}, not a settable parameter")
            unit, factor = ("deg", DEG) if info.unit == "rad" else (info.unit or "", 1.0)
            si = value * factor
            if (info.min is not None and si < info.min) or (info.max is not None and si > info.max):
                raise ScenarioError(self.source, where, f"{value:g} {unit} is outside the FMU's declared range "
                                    f"[{info.min / factor:g}, {info.max / factor:g}] {unit}")
            scenario.plant[name] = si
            scenario.plant_units[name] = (unit, factor)
        return scenario


def load_scenario(path=None, mode=None, assignments=()) -> Scenario:
    """Reads and validates a scenario file (None: the bundled BAT with
    nominal values), then applies --mode and --set NAME=VALUE overrides."""
    source = str(path) if path else "(defaults)"
    builder = _Builder(source)
    if path is not None:
        p = pathlib.Path(path)
        if not p.is_file():
            raise ScenarioError(source, "", "file not found")
        try:
            data = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(source, "", f"not valid TOML: {exc}") from None
        builder.read_table(data)
    if mode is not None:
        builder.set_mode("--mode", mode)
    for item in assignments:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ScenarioError(source, f"--set {item}", "expected NAME=VALUE")
        try:
            value = float(text)
        except ValueError:
            raise ScenarioError(source, f"--set {name}", f"{text!r} is not a number") from None
        builder.set_any(f"--set {name}", name, value)
    return builder.build()


def default_scenario(mode="stationary") -> Scenario:
    return load_scenario(None, mode=mode)
