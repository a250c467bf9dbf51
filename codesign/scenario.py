"""Scenario files (TOML) -> validated, typed :class:`Scenario`.

Every mistake raises :class:`ScenarioError` naming the file, the field and
the reason, before anything runs: the FMU is read (its interfaces, a binary
for this platform, its variables and units) and every name the scenario
uses is checked against it.  The format is documented in docs/scenarios.md
and, for vendor FMUs and the generic controller, docs/vendor_fmus.md.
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
from .flight.parameters import (CONTROLLER_PARAMETERS, FLIGHT_MODES, OBJECTIVE_PARAMETERS,
                                PERTURBATION_PARAMETERS, defaults_si)
from .generic import LOOP_FIELDS, LOOP_KINDS, REFERENCES, ControlSpec, LoopSpec, ObjectiveSpec

__all__ = ["ScenarioError", "Scenario", "DesignSpace", "OuterSpec", "load_scenario", "default_scenario", "OBJECTIVES"]

OBJECTIVES = ("quality_of_flight", "power_factor")
SENSES = ("min", "max")
GENERIC = "generic"   # Scenario.mode of a scenario with a generic [control]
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
    plant_spec: object = None      # plant.PlantSpec (interface, integrator, name map, units), or None: plain
    control: object = None         # generic.ControlSpec of a generic [control], or None: the BAT's
    objective_spec: object = None  # generic.ObjectiveSpec of an expression objective, or None
    controller_specs: dict = field(default_factory=lambda: dict(CONTROLLER_PARAMETERS))

    @property
    def sense(self) -> str:
        if self.objective_spec is not None:
            return self.objective_spec.sense
        return "min" if self.objective == "quality_of_flight" else "max"

    def typed_controller(self, values: dict) -> dict:
        """Controller parameter values (SI) as typed (degrees for angles)."""
        return {n: self.controller_specs[n].from_si(v) for n, v in values.items()}

    def controller_unit(self, name: str) -> str:
        return self.controller_specs[name].unit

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
                             trace_every=self.trace_every, adapter=self.adapter, plant_spec=self.plant_spec,
                             control=self.control, objective_spec=self.objective_spec)

    def typed(self) -> dict:
        """The parameter values as a user types them (degrees for angles)."""
        out = {"plant": {}, "controller": {}, "perturbation": {}}
        for name, value in self.plant.items():
            factor = self.plant_units.get(name, ("", 1.0))[1]
            out["plant"][name] = [v / factor for v in value] if isinstance(value, list) else value / factor
        out["controller"] = self.typed_controller(self.controller)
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
        self.window_start_given = False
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
        self.inner_settle = 0.0
        self.inner_guard = {}  # output -> (where, lower, upper)
        self.inner_parameters = {}
        self.inner_settings = {}
        self.design_typed = {}   # name -> (where, lo, hi)
        self.outer = None
        self.errors = []
        # vendor FMUs (docs/vendor_fmus.md)
        self.interface = self.integrator = self.tolerance = None
        self.plant_map = {}      # codesign name -> (where, FMU name, typed unit or None)
        self.broken_map = set()  # map entries already reported
        # the generic controller: loops (None: the BAT's flight controller), driven inputs, typed values
        self.loops = None
        self.drives = []         # (where, input name, expression text)
        self.generic_names = {}  # full parameter name -> (loop, short name)
        self.generic_typed = {}  # full parameter name -> (where, typed value)
        self.inner_typed = {}    # generic: name -> (where, lo, hi, x0), typed
        self.expression = None   # (where, text) of an expression objective
        self.sense = None
        self.fmu_parameters = {}  # (value reference, element) -> the name that sets it
        self.bad_names = set()    # names whose FMU variable was reported unfit (not reported again)

    @property
    def generic(self):
        return self.loops is not None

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
        if self.generic:
            if name not in self.generic_names:
                raise _unknown(self.source, where, name, self.generic_names)
            self.generic_typed[name] = (where, _number(self.source, where, value))
            return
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
        if self.generic and name in self.generic_names:
            self.set_controller(where, name, value)
        elif name in ("duration", "dt", "window_start", "window_end"):
            self.set_timing(where, name, value)
        elif self.generic:
            self.plant_typed[name] = (where, _number(self.source, where, value))
        elif name in CONTROLLER_PARAMETERS:
            self.set_controller(where, name, value)
        elif name in PERTURBATION_PARAMETERS:
            self.set_perturbation(where, name, value)
        elif name in OBJECTIVE_PARAMETERS:
            self.set_weight(where, name, value)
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
            self.window_start_given = True
        else:
            self.window[1] = value

    def read_table(self, data):
        allowed = {"name", "description", "plant", "flight", "controller", "perturbation", "objective", "episode",
                   "inner", "design", "outer", "control"}
        for key in data:
            if key not in allowed:
                self.errors.append(_unknown(self.source, key, key, allowed))
        if "name" in data:
            if isinstance(data["name"], str):
                self.name = data["name"]
            else:
                self.errors.append(ScenarioError(self.source, "name", "expected a string"))
        plant = self.guard(self._section, data, "plant", {"fmu", "parameters", "map", "interface", "integrator",
                                                          "tolerance"}) or {}
        if "fmu" in plant:
            self.guard(self.set_fmu, plant["fmu"])
        for key in ("interface", "integrator", "tolerance"):
            if key in plant:
                self.guard(self.set_plant_option, key, plant[key])
        for name, target in (self.guard(self._section, plant, "map", None, "plant.map") or {}).items():
            self.guard(self.read_map_entry, name, target)
        for name, value in (self.guard(self._section, plant, "parameters", None, "plant.parameters") or {}).items():
            where = f"plant.parameters.{name}"
            if isinstance(value, list):
                numbers = [self.guard(_number, self.source, where, v) for v in value]
                if value and None not in numbers:
                    self.plant_typed[name] = (where, numbers)
                elif not value:
                    self.errors.append(ScenarioError(self.source, where, "expected a number or a list of numbers"))
                continue
            number = self.guard(_number, self.source, where, value)
            if number is not None:
                self.plant_typed[name] = (where, number)
        if "control" in data:  # before [controller] and [inner]: they name its parameters
            self.guard(self.read_control, data["control"])
        if self.generic:
            for key in ("flight", "controller", "perturbation"):
                if key in data:
                    self.errors.append(ScenarioError(
                        self.source, key, f"[{key}] is the BAT flight controller's; with a generic [control] "
                        "give the controller's parameters in its [[control.loop]] tables (docs/vendor_fmus.md)"))
        flight = {} if self.generic else self.guard(self._section, data, "flight", {"mode", "dt"}) or {}
        if "mode" in flight:
            self.guard(self.set_mode, "flight.mode", flight["mode"])
        if "dt" in flight:
            self.guard(self.set_timing, "flight.dt", "dt", flight["dt"])
        for name, value in ({} if self.generic else self.guard(self._section, data, "controller", None) or {}).items():
            self.guard(self.set_controller, f"controller.{name}", name, value)
        for name, value in ({} if self.generic else
                            self.guard(self._section, data, "perturbation", None) or {}).items():
            self.guard(self.set_perturbation, f"perturbation.{name}", name, value)
        objective = self.guard(self._section, data, "objective",
                               {"kind", "k1", "k2", "k3", "window_start", "window_end", "expression", "sense"}) or {}
        for name, value in objective.items():
            where = f"objective.{name}"
            if self.generic and name in ("kind", "k1", "k2", "k3"):
                self.errors.append(ScenarioError(self.source, where, f"{name} is for the BAT's indices (eqs 21-24); "
                                                 "a generic controller's objective is an expression"))
            elif name == "kind":
                if value in OBJECTIVES:
                    self.objective = value
                else:
                    self.errors.append(ScenarioError(self.source, where,
                                                     f"{value!r} is not one of {', '.join(OBJECTIVES)}"))
            elif name == "expression":
                if isinstance(value, str) and value.strip():
                    self.expression = (where, value)
                else:
                    self.errors.append(ScenarioError(self.source, where, "expected an expression (a string), e.g. "
                                                     "\"integral((x - x_ref)**2)\""))
            elif name == "sense":
                if value in SENSES:
                    self.sense = value
                else:
                    self.errors.append(ScenarioError(self.source, where, f"{value!r} is not one of min, max"))
            elif name in OBJECTIVE_PARAMETERS:
                self.guard(self.set_weight, where, name, value)
            else:
                self.guard(self.set_timing, where, name, value)
        if "kind" in objective and "expression" in objective and not self.generic:
            self.errors.append(ScenarioError(self.source, "objective.expression",
                                             "give either kind or expression, not both"))
        inner = self.guard(self._section, data, "inner", {"strategy", "eval_seconds", "warmup", "settle",
                                                          "parameters", "settings", "guard"})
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

    def set_fmu(self, fmu, where="plant.fmu", base=None):
        if not isinstance(fmu, str):
            raise ScenarioError(self.source, where, "expected a path or 'bundled:bat'")
        if fmu != BUNDLED_BAT:
            path = pathlib.Path(fmu)
            if not path.is_absolute():
                path = (pathlib.Path(str(self.source)).parent if base is None else pathlib.Path(base)) / path
            fmu = str(path)
        self.fmu = fmu

    def set_plant_option(self, key, value):
        from .plant import INTEGRATORS, INTERFACES

        where = f"plant.{key}"
        if key == "tolerance":
            value = _number(self.source, where, value)
            if not 0 < value < 1:
                raise ScenarioError(self.source, where, f"{value:g} must lie in (0, 1)")
            self.tolerance = value
            return
        choices = INTERFACES if key == "interface" else INTEGRATORS
        if value not in choices:
            raise ScenarioError(self.source, where, f"{value!r} is not one of {', '.join(choices)}")
        setattr(self, key, value)

    def read_map_entry(self, name, target):
        where = f"plant.map.{name}"
        unit = None
        if isinstance(target, dict):
            for key in target:
                if key not in ("fmu", "unit"):
                    self.errors.append(_unknown(self.source, f"{where}.{key}", key, ("fmu", "unit")))
            unit = target.get("unit")
            if unit is not None and not isinstance(unit, str):
                raise ScenarioError(self.source, f"{where}.unit", "expected a unit name (a string)")
            target = target.get("fmu", name)
        if not isinstance(target, str) or not target:
            raise ScenarioError(self.source, where, "expected the FMU's variable name, or a table "
                                "{ fmu = \"...\", unit = \"...\" }")
        self.plant_map[name] = (where, target, unit)

    def read_control(self, control):
        if not isinstance(control, dict):
            raise ScenarioError(self.source, "control", "expected a table")
        for key in control:
            if key not in ("dt", "loop", "inputs"):
                self.errors.append(_unknown(self.source, f"control.{key}", key, ("dt", "loop", "inputs")))
        if "dt" in control:
            self.guard(self.set_timing, "control.dt", "dt", control["dt"])
        loops = control.get("loop", [])
        if isinstance(loops, dict):
            loops = [loops]
        if not isinstance(loops, list) or not all(isinstance(lp, dict) for lp in loops):
            raise ScenarioError(self.source, "control.loop", "expected [[control.loop]] tables")
        inputs = control.get("inputs", {})
        if not loops and not inputs:
            raise ScenarioError(self.source, "control", "the generic controller needs at least one [[control.loop]]")
        self.loops = []
        for i, table in enumerate(loops, 1):
            loop = self.guard(self.read_loop, f"control.loop[{i}]", table)
            if loop is not None:
                self.loops.append(loop)
        if not isinstance(inputs, dict):
            raise ScenarioError(self.source, "control.inputs", "expected a table: input name = number or expression")
        for name, value in inputs.items():
            where = f"control.inputs.{name}"
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                self.errors.append(ScenarioError(self.source, where, "expected a number or an expression of t "
                                                 "and the controller parameters"))
                continue
            self.drives.append((where, name, str(float(value)) if not isinstance(value, str) else value))
        self.guard(self.check_drives)

    def read_loop(self, where, table):
        import re

        fixed = ("name", "kind", "measure", "actuate", "reference")
        kind = table.get("kind", "pid")
        if kind not in LOOP_KINDS:
            raise ScenarioError(self.source, f"{where}.kind", f"{kind!r} is not one of {', '.join(LOOP_KINDS)}")
        reference = table.get("reference", "constant")
        if reference not in REFERENCES:
            raise ScenarioError(self.source, f"{where}.reference",
                                f"{reference!r} is not one of {', '.join(REFERENCES)}")
        for key in ("measure", "actuate"):
            if not isinstance(table.get(key), str) or not table[key]:
                raise ScenarioError(self.source, f"{where}.{key}", f"name the plant {'output it measures' if key == 'measure' else 'input it drives'}")
        name = table.get("name", table["measure"])
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            raise ScenarioError(self.source, f"{where}.name", f"{name!r}: a loop name is a plain identifier "
                                "(it names the loop's parameters, kp_<name>, <name>_sp, ...)")
        loop = LoopSpec(name, kind, table["measure"], table["actuate"], reference)
        if any(lp.name == name for lp in self.loops):
            raise ScenarioError(self.source, f"{where}.name", f"two loops are named {name!r}")
        fields = loop.fields()
        for key, value in table.items():
            if key in fixed:
                continue
            if key not in LOOP_FIELDS:
                self.errors.append(_unknown(self.source, f"{where}.{key}", key, [*fixed, *fields]))
            elif key not in fields:
                why = "a lead loop has no integral gain" if key == "ki" else "only square and sine references have it"
                self.errors.append(ScenarioError(self.source, f"{where}.{key}", why))
            else:
                number = self.guard(_number, self.source, f"{where}.{key}", value)
                if number is not None:
                    self.generic_typed[loop.parameter(key)] = (f"{where}.{key}", number)
        for short in fields:
            self.generic_names[loop.parameter(short)] = (loop, short)
        return loop

    def check_drives(self):
        from .expression import ExpressionError, compile_expression

        known = {*self.generic_names, "t"}
        for where, name, text in self.drives:
            try:
                compile_expression(text, lambda n: n if n in known else None)
            except ExpressionError as exc:
                self.errors.append(ScenarioError(self.source, where, f"{exc} (an input's expression may use t and "
                                                 "the controller parameters)"))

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
        if "settle" in inner:
            self.inner_settle = _number(self.source, "inner.settle", inner["settle"])
            if self.inner_settle < 0:
                raise ScenarioError(self.source, "inner.settle", "must not be negative")
        params = self._section(inner, "parameters", None, "inner.parameters")
        if not params:
            raise ScenarioError(self.source, "inner.parameters", "name at least one controller parameter to adapt")
        for name, triple in params.items():
            self.guard(self.read_inner_parameter, name, triple)
        self.inner_settings = dict(self._section(inner, "settings", None, "inner.settings"))
        for name, bounds in self.guard(self._section, inner, "guard", None, "inner.guard").items():
            self.guard(self.read_guard, name, bounds)

    def read_guard(self, name, bounds):
        where = f"inner.guard.{name}"
        if not isinstance(bounds, dict) or not bounds or set(bounds) - {"min", "max"}:
            raise ScenarioError(self.source, where, "expected a table with min and/or max, e.g. "
                                f"{name} = {{ min = 0.1 }}")
        lo = _number(self.source, f"{where}.min", bounds["min"]) if "min" in bounds else -math.inf
        hi = _number(self.source, f"{where}.max", bounds["max"]) if "max" in bounds else math.inf
        if not lo < hi:
            raise ScenarioError(self.source, where, f"min = {lo:g} must be below max = {hi:g}")
        self.inner_guard[name] = (where, lo, hi)

    def read_inner_parameter(self, name, triple):
        from .flight import FlightController

        where = f"inner.parameters.{name}"
        if self.generic:
            if name not in self.generic_names:
                raise _unknown(self.source, where, name, self.generic_names)
            loop, short = self.generic_names[name]
            if not LOOP_FIELDS[short][6]:
                raise ScenarioError(self.source, where, f"{name} is a filter time constant, fixed during an episode "
                                    "(make it a [design] variable instead)")
        else:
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
        if self.generic:  # converted once the FMU's units are known
            self.inner_typed[name] = (where, lo, hi, x0)
            self.inner_parameters[name] = None
            return
        for value in (lo, hi):
            _check_spec(self.source, where, spec, value)
        self.inner_parameters[name] = (spec.to_si(lo), spec.to_si(hi), spec.to_si(x0))

    def set_mode(self, where, mode):
        if self.generic:
            raise ScenarioError(self.source, where, "flight modes are the BAT's; this scenario has a generic [control]")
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

    # -- build: everything against the FMU -------------------------------------

    def build(self) -> Scenario:
        if self.expression is not None:
            objective = "expression"
        elif self.generic:
            objective = "expression"
            self.errors.append(ScenarioError(self.source, "objective.expression",
                                             "a generic controller's objective is an expression, e.g. "
                                             "expression = \"integral((x - x_ref)**2)\" with sense = \"min\""))
        else:
            objective = self.objective or DEFAULT_OBJECTIVE[self.mode]
        if self.generic and not self.window_start_given:
            self.window[0] = 0.0
        start, end = self.window[0], self.window[1] if self.window[1] is not None else self.duration
        if not 0 <= start < end <= self.duration:
            self.errors.append(ScenarioError(
                self.source, "objective.window_start",
                f"evaluation window [{start:g}, {end:g}] s must lie inside the episode [0, {self.duration:g}] s"))
        scenario = Scenario(self.source, self.name, self.fmu, GENERIC if self.generic else self.mode, self.dt,
                            self.duration, (start, end), objective,
                            (self.weights["k1"], self.weights["k2"], self.weights["k3"]), self.trace_every,
                            controller={} if self.generic else self.controller,
                            perturbation={} if self.generic else self.perturbation)
        desc = self.guard(self.describe, scenario)
        if desc is not None:
            self.guard(self.check_interface, scenario, desc)
            for name, (where, target, unit) in self.plant_map.items():
                if self.guard(self.plant_ref, desc, where, name, None) is None:
                    self.broken_map.add(name)
            if self.generic:
                self.guard(self.build_control, scenario, desc)
            if self.expression is not None:
                self.guard(self.build_objective, scenario, desc)
            if not self.generic:
                self.guard(self.check_bat_interface, scenario, desc)
        elif self.expression is not None and self.sense is not None:  # the sense still matters for the adapter
            scenario.objective_spec = ObjectiveSpec(self.expression[1], "integral", "", self.sense)
        if self.inner_strategy and (not self.generic or scenario.control is not None):
            self.guard(self.build_adapter, scenario)
            for name, (where, lo, hi) in self.inner_guard.items():
                self.guard(self.check_guard, scenario, desc, where, name)
        if desc is not None:
            for name, (where, value) in self.plant_typed.items():
                self.guard(self.set_plant, scenario, desc, where, name, value)
            if self.design_typed:
                self.guard(self.build_design, scenario, desc)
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
        if any(v is None for v in self.inner_parameters.values()):
            return  # a generic parameter that could not be converted: reported already
        lo, hi, x0 = (tuple(v[i] for v in self.inner_parameters.values()) for i in range(3))
        guard = tuple((name, g_lo, g_hi) for name, (_, g_lo, g_hi) in self.inner_guard.items())
        scenario.adapter = AdapterSpec(self.inner_strategy, names, lo, hi, x0, self.inner_settings, self.inner_eval,
                                       self.inner_warmup, self.inner_settle, guard)
        if scenario.adapter.eval_seconds + scenario.adapter.warmup + scenario.adapter.settle >= self.duration:
            raise ScenarioError(self.source, "inner.eval_seconds",
                                f"{self.inner_eval:g} s leaves no time to adapt in a {self.duration:g} s episode")
        try:
            scenario.adapter.build(scenario.sense, self.dt)  # checks the settings now, before anything runs
        except (TypeError, ValueError) as exc:
            raise ScenarioError(self.source, "inner.settings", str(exc)) from None

    def check_guard(self, scenario, desc, where, name):
        from .inner import STRATEGIES

        if scenario.adapter is not None and not hasattr(STRATEGIES[scenario.adapter.kind], "avoid"):
            raise ScenarioError(self.source, where, f"{scenario.adapter.kind} has no design space to leave a point "
                                "out of; a guard needs rgp or entropy_doe")
        if desc is not None and name not in self.broken_map:
            self.plant_ref(desc, where, name, "output")

    def describe(self, scenario):
        from .plant import describe_fmu

        try:
            return describe_fmu(scenario.fmu_path())
        except CodesignError as exc:
            raise ScenarioError(self.source, "plant.fmu", str(exc)) from None

    def check_interface(self, scenario, desc):
        from .errors import FMUError
        from .plant import PlantSpec

        try:
            desc.interface_for(self.interface, self.integrator)
        except FMUError as exc:
            where = ("plant.interface" if self.interface else "plant.integrator") if (
                self.interface or self.integrator) and "no binary" not in str(exc) else "plant.fmu"
            raise ScenarioError(self.source, where, str(exc)) from None
        mapping = tuple((n, t) for n, (_, t, _) in self.plant_map.items() if t != n)
        units = tuple((n, u) for n, (_, _, u) in self.plant_map.items() if u is not None)
        if self.interface or self.integrator or self.tolerance is not None or mapping or units:
            scenario.plant_spec = PlantSpec(self.interface, self.integrator, self.tolerance, mapping, units)

    # -- names against the FMU -------------------------------------------------

    def plant_ref(self, desc, where, name, role, known=()):
        """The FMU variable a (codesign or FMU) name stands for, checked for a
        role: "parameter" (fixed or tunable), "input", "output" or None."""
        from .errors import FMUError

        entry = self.plant_map.get(name)
        target, unit = (entry[1], entry[2]) if entry else (None, None)
        try:
            ref = desc.resolve(name, target, unit)
        except FMUError as exc:
            reason = str(exc).replace(f"{desc.path}: ", "")
            if not reason.startswith("no variable named"):
                raise ScenarioError(self.source, where, reason) from None
            if entry is not None:
                raise ScenarioError(self.source, where, f"{name} is mapped to {target!r}, which the FMU does not "
                                    f"have{_hint(target, desc.variables)}") from None
            wanted = {"parameter": ("parameter",), "input": ("input",), "output": ("output",)}.get(role)
            names = [n for n, v in desc.variables.items() if wanted is None or v.causality in wanted]
            raise _unknown(self.source, where, name, [*names, *self.plant_map, *known]) from None
        info = ref.info
        label = name if info.name == name and ref.index is None else f"{name} (FMU variable {ref.fmu_name})"
        if role == "parameter":
            if info.causality != "parameter" or info.variability not in ("fixed", "tunable"):
                extra = (" (FMI 3.0 structural parameters need configuration mode, which codesign does not use)"
                         if info.causality == "structuralParameter" else "")
                raise ScenarioError(self.source, where, f"{label} is a {info.variability} {info.causality}, "
                                    f"not a settable parameter{extra}")
        elif role == "input" and info.causality != "input":
            raise ScenarioError(self.source, where, f"{label} has causality {info.causality!r}; the controller "
                                "drives inputs (causality 'input')")
        elif role == "output" and info.causality != "output":
            raise ScenarioError(self.source, where, f"{label} has causality {info.causality!r}; a measurement "
                                "must be an output of the FMU (causality 'output')")
        if role is not None and info.type not in ("Real", "Float64", "Float32"):
            raise ScenarioError(self.source, where, f"{label} is of type {info.type}; codesign sets and reads "
                                "floating-point variables")
        if role in ("input", "output") and not ref.scalar:
            raise ScenarioError(self.source, where, f"{label} is an array of shape "
                                f"{'x'.join(map(str, info.shape))}; name one element, e.g. {info.name}[1"
                                f"{',1' * (len(info.shape) - 1)}]")
        return ref

    def check_fmu_range(self, ref, where, value):
        """A typed value (or list of them for a whole array) -> internal, inside the declared range."""
        info = ref.info
        if isinstance(value, list):
            if ref.scalar or len(value) != info.size:
                raise ScenarioError(self.source, where, f"{ref.name} takes {1 if ref.scalar else info.size} "
                                    f"value{'s' if not ref.scalar else ''}, got {len(value)}")
            return [self._in_range(ref, f"{where}[{i + 1}]", v) for i, v in enumerate(value)]
        if not ref.scalar:
            raise ScenarioError(self.source, where, f"{ref.name} is an array of {info.size} values: give a list "
                                f"or one element ({info.name}[1{',1' * (len(info.shape) - 1)}])")
        return self._in_range(ref, where, value)

    def _in_range(self, ref, where, value):
        info, unit = ref.info, ref.unit
        q = unit.to_internal(value)
        f = unit.to_fmu(q)
        if (info.min is not None and f < info.min) or (info.max is not None and f > info.max):
            lo = "-inf" if info.min is None else f"{unit.from_internal(unit.from_fmu(info.min)):g}"
            hi = "inf" if info.max is None else f"{unit.from_internal(unit.from_fmu(info.max)):g}"
            shown = "" if unit.name in ("", "1") else f" {unit.name}"  # dimensionless: no unit
            raise ScenarioError(self.source, where, f"{value:g}{shown} is outside the FMU's declared range "
                                f"[{lo}, {hi}]{shown}")
        return q

    def set_plant(self, scenario, desc, where, name, value):
        if name in self.broken_map:
            return
        known = list(self.generic_names) if self.generic else []
        if where.startswith("--set") and not self.generic:
            known += [*CONTROLLER_PARAMETERS, *PERTURBATION_PARAMETERS, *OBJECTIVE_PARAMETERS]
        ref = self.plant_ref(desc, where, name, "parameter", known)
        key = (ref.info.value_reference, ref.index)
        other = self.fmu_parameters.setdefault(key, name)
        if other != name or (ref.index is None and ref.info.shape and
                             any(k[0] == key[0] and k[1] is not None for k in self.fmu_parameters)):
            raise ScenarioError(self.source, where, f"{name} sets the same FMU variable as {other} "
                                f"({ref.fmu_name}); give it once")
        scenario.plant[name] = self.check_fmu_range(ref, where, value)
        scenario.plant_units[name] = (ref.unit.name, ref.unit.factor)

    def check_bat_interface(self, scenario, desc):
        """The bundled BAT's flight controller needs BAT_INPUTS and the outputs
        it and the index read (a vendor BAT maps its own names to them)."""
        from .episode import BAT_INPUTS, plant_outputs

        extra = scenario.objective_spec.names if scenario.objective_spec is not None else ()
        problems = []
        for role, names in (("input", BAT_INPUTS), ("output", plant_outputs(extra))):
            for name in names:
                if name in self.broken_map:
                    continue
                try:
                    self.plant_ref(desc, "plant.fmu", name, role)
                except ScenarioError as exc:
                    problems.append(f"{role} {name}" + ("" if "unknown name" in exc.reason or "mapped to" in
                                                         exc.reason else f" ({exc.reason})"))
        if problems:
            raise ScenarioError(self.source, "plant.fmu", f"{desc.path}: the BAT flight controller needs "
                                f"{', '.join(problems)}, which this FMU lacks; map the FMU's names to them in "
                                "[plant.map], or drive it with a generic [control] (docs/vendor_fmus.md)")

    # -- the generic controller and expression objectives -----------------------

    def build_control(self, scenario, desc):
        units, inputs = {}, []
        for i, loop in enumerate(self.loops, 1):
            where = f"control.loop[{i}]"
            for key, name, role in (("measure", loop.measure, "output"), ("actuate", loop.actuate, "input")):
                if name in self.broken_map:
                    continue
                ref = self.guard(self.plant_ref, desc, f"{where}.{key}", name, role)
                if ref is None:
                    self.bad_names.add(name)
                else:
                    units[name] = (ref.unit.name, ref.unit.factor)
                    units[name + "#internal"] = _internal_unit(desc, ref)
            if loop.actuate in inputs:
                self.errors.append(ScenarioError(self.source, f"{where}.actuate",
                                                 f"{loop.actuate} is driven by another loop already"))
            inputs.append(loop.actuate)
        for where, name, _ in self.drives:
            if name in inputs:
                self.errors.append(ScenarioError(self.source, where, f"{name} is driven by a loop already"))
            elif name not in self.broken_map:
                self.guard(self.plant_ref, desc, where, name, "input")
            inputs.append(name)
        spec = ControlSpec(tuple(self.loops), tuple((n, text) for _, n, text in self.drives))
        specs = spec.parameter_specs(units)
        values = {n: s.to_si(s.default) for n, s in specs.items()}
        for name, (where, value) in self.generic_typed.items():
            converted = self.guard(_check_spec, self.source, where, specs[name], value)
            if converted is not None:
                values[name] = converted
        for name, (where, lo, hi, x0) in self.inner_typed.items():
            bounds = [self.guard(_check_spec, self.source, where, specs[name], v) for v in (lo, hi)]
            if None not in bounds:
                self.inner_parameters[name] = (bounds[0], bounds[1], specs[name].to_si(x0))
        scenario.control, scenario.controller_specs, scenario.controller = spec, specs, values

    def build_objective(self, scenario, desc):
        from .expression import ExpressionError, compile_expression, parse_objective

        where, text = self.expression
        try:
            aggregate, integrand = parse_objective(text)
        except ExpressionError as exc:
            raise ScenarioError(self.source, where, str(exc)) from None
        control = scenario.control
        internal = ({"t", *scenario.controller, *control.signals, *control.plant_inputs}
                    if control is not None else set())
        unknown, problems = [], []

        def resolve(name):
            if name in internal or name in self.broken_map or name in self.bad_names:
                return name
            try:
                self.plant_ref(desc, where, name, "output")
            except ScenarioError as exc:
                (unknown if "unknown name" in exc.reason else problems).append((name, exc.reason))
            return name

        try:
            expr = compile_expression(integrand, resolve)
        except ExpressionError as exc:
            raise ScenarioError(self.source, where, str(exc)) from None
        if unknown:
            outputs = [n for n, v in desc.variables.items() if v.causality == "output"]
            names = ", ".join(repr(n) for n, _ in unknown)
            close = sorted({c for n, _ in unknown for c in difflib.get_close_matches(
                n, [*outputs, *self.plant_map, *internal], n=3)})
            scope = ("plant outputs, the controller's parameters, the loops' references (<loop>_ref), its inputs "
                     "and t" if control is not None else "plant outputs (with the BAT flight controller)")
            raise ScenarioError(self.source, where, f"unknown name{'s' if len(unknown) > 1 else ''} {names}: an "
                                f"objective may use {scope}" + (f"; did you mean {', '.join(close)}?" if close else ""))
        if problems:
            raise ScenarioError(self.source, where, "; ".join(reason for _, reason in problems))
        if self.sense is None:
            raise ScenarioError(self.source, "objective.sense", "an expression objective needs sense = \"min\" or "
                                "\"max\"")
        scenario.objective_spec = ObjectiveSpec(text, aggregate, integrand, self.sense, expr.names)

    def build_design(self, scenario, desc):
        names, kinds, lower, upper, units = [], [], [], [], []
        adapted = scenario.adapter.names if scenario.adapter else tuple(self.inner_parameters)
        specs = scenario.controller_specs
        for name, (where, lo, hi) in self.design_typed.items():
            spec = specs.get(name) if (self.generic or name in CONTROLLER_PARAMETERS) else None
            try:
                if spec is not None:
                    if name in adapted:
                        raise ScenarioError(self.source, where, f"{name} is adapted by the inner loop "
                                            "([inner.parameters]); a design variable is held fixed in each episode")
                    bounds = [_check_spec(self.source, where, spec, v) for v in (lo, hi)]
                    unit = (spec.unit, spec.factor)
                    kinds.append("controller")
                else:
                    if name in self.broken_map:
                        continue
                    ref = self.plant_ref(desc, where, name, "parameter", list(specs))
                    bounds = [self.check_fmu_range(ref, where, v) for v in (lo, hi)]
                    unit = (ref.unit.name, ref.unit.factor)
                    kinds.append("plant")
                    if name not in scenario.plant and (ref.info.name != name or ref.index is not None
                                                       or not ref.unit.identity):
                        # the nominal design in codesign's units (the FMU's start is in its own)
                        start = ref.start()
                        if start is None:
                            raise ScenarioError(self.source, where, f"{name}: the FMU declares no start value; "
                                                "give the nominal value in [plant.parameters]")
                        scenario.plant[name] = start
                        scenario.plant_units[name] = unit
            except ScenarioError as exc:
                self.errors.extend(exc.errors)
                if len(kinds) > len(names):
                    kinds.pop()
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


def _hint(name, variables):
    close = difflib.get_close_matches(name, list(variables), n=3)
    return f"; did you mean {', '.join(close)}?" if close else ""


def _internal_unit(desc, ref):
    """The unit of a variable's internal value (what gains are per)."""
    from .units import si_name

    u = ref.unit
    if u.factor == 1.0 and u.offset == 0.0:
        return u.name
    fmu = desc.units.get(ref.info.unit)
    return si_name(fmu.exponents) if fmu is not None else (ref.info.unit or "")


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


def load_scenario(path=None, mode=None, assignments=(), text=None, fmu=None) -> Scenario:
    """Reads and validates a scenario file (None: the bundled BAT with
    nominal values), then applies --mode and --set NAME=VALUE overrides.

    ``text`` replaces the file's content (a study resumed from its store
    reads the scenario as it was run); ``path`` still names it and anchors
    relative FMU paths.  ``fmu`` replaces the scenario's FMU (``--fmu``: a
    path relative to the working directory, or "bundled:bat"); everything
    is checked against the replacement.  Every mistake found is reported in
    one :class:`ScenarioError` (its ``errors`` lists them)."""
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
    if fmu is not None:
        builder.guard(builder.set_fmu, str(fmu), "--fmu", pathlib.Path.cwd())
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
