"""The schema pass of reading a scenario: the TOML's tables, keys, types and
bounds, without the FMU.  :class:`Reader` fills a :class:`Draft` with
typed values and where each came from; the binding pass
(:mod:`codesign.binding`) checks them against the FMU.  Each mistake is
kept and reading goes on, so that one load reports every mistake of the
file (docs/scenarios.md).
"""
from __future__ import annotations

import difflib
import math
import pathlib

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from dataclasses import dataclass, field

from .cases import CASES, case_for_scenario
from .declared import CAUSALITIES, DECLARATION_KEYS, EXTERNAL, Declaration
from .errors import ScenarioError
from .inner import STRATEGIES as INNER_STRATEGIES
from .outer import STRATEGIES as OUTER_STRATEGIES
from .sense import SENSES
from .specs import INTEGRATORS, INTERFACES, OuterSpec
from .units import declared_unit

__all__ = ["Reader", "Draft", "OUTER_FIELDS", "BUNDLED_BAT", "number", "unknown_name"]

BUNDLED_BAT = "bundled:bat"
TOP_LEVEL = ("name", "description", "plant", "objective", "episode", "inner", "design", "outer")
OBJECTIVE_KEYS = ("window_start", "window_end", "expression", "sense")
INNER_KEYS = {"strategy", "eval_seconds", "warmup", "settle", "parameters", "settings", "guard"}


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
    "refine": (bool, None),
}


def number(source, where, value):
    """A finite number of the file, as a float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, where, f"expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(source, where, f"{value} is not finite")
    return value


def unknown_name(source, where, name, known):
    close = difflib.get_close_matches(name, list(known), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return ScenarioError(source, where, f"unknown name {name!r}{hint}")


@dataclass
class Inner:
    """[inner], typed: bounds of a case's parameter are SI once its spec is known."""
    strategy: str
    eval_seconds: float = 60.0
    warmup: float = 20.0
    settle: float = 0.0
    parameters: dict = field(default_factory=dict)  # name -> (lo, hi, x0) SI, or None until the FMU is known
    settings: dict = field(default_factory=dict)
    guard: dict = field(default_factory=dict)       # output -> (where, lower, upper)


@dataclass
class Draft:
    """A scenario after the schema pass: typed values, each with where it
    was given, and the case's own draft."""
    source: str
    case: object
    case_draft: object
    name: str
    fmu: str = BUNDLED_BAT
    fmu_where: str | None = None  # the field that named the FMU (plant.fmu, --fmu)
    external: bool = False        # [plant] external = true: no FMU, the plant is declared (codesign.declared)
    declared: dict = field(default_factory=dict)      # name -> Declaration of [plant.variables]
    broken_declarations: set = field(default_factory=set)  # declared names whose mistakes were reported
    dt: float = 0.025
    dt_where: str | None = None   # the field that set dt (None: the default)
    outer_given: bool = False     # an [outer] table was read, even one with mistakes
    duration: float = 90.0
    window: list = field(default_factory=lambda: [30.0, None])
    window_start_given: bool = False
    trace_every: int = 4
    plant_typed: dict = field(default_factory=dict)   # name -> (where, typed value or flat row-major list)
    plant_shapes: dict = field(default_factory=dict)  # name -> shape of a nested list (a multi-dimensional array)
    interface: str | None = None
    integrator: str | None = None
    tolerance: float | None = None
    plant_map: dict = field(default_factory=dict)     # codesign name -> (where, FMU name, typed unit or None)
    expression: tuple | None = None                   # (where, text) of an expression objective
    sense: str | None = None
    inner: Inner | None = None
    design_typed: dict = field(default_factory=dict)  # name -> (where, lo, hi)
    outer: OuterSpec | None = None


class Reader:
    """The schema pass: ``read(data)`` the TOML table, ``assign`` --set
    NAME=VALUE items, then ``draft`` holds the typed scenario and
    ``errors`` every mistake found."""

    def __init__(self, source, data: dict | None):
        self.source = source
        self.errors = []
        case = case_for_scenario(data or {})
        name = pathlib.Path(str(source)).stem if source != "(defaults)" else "BAT nominal"
        self.draft = Draft(source, case, case.draft(self), name)
        if data is not None:
            self.read(data)

    @property
    def case(self):
        return self.draft.case

    # -- helpers the cases use -------------------------------------------------

    def guard(self, fn, *args):
        """Runs one field's check; a mistake is kept and reading goes on."""
        try:
            return fn(*args)
        except ScenarioError as exc:
            self.errors.extend(exc.errors)
            return None

    def number(self, where, value):
        return number(self.source, where, value)

    def unknown(self, where, name, known):
        return unknown_name(self.source, where, name, known)

    def section(self, data, key, allowed, where=None):
        where = where or key
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise ScenarioError(self.source, where, "expected a table")
        if allowed is None:
            return value
        for k in value:
            if k not in allowed:  # kept as a mistake; the known keys are still read
                self.errors.append(self.unknown(f"{where}.{k}", k, allowed))
        return {k: v for k, v in value.items() if k in allowed}

    def set_timing(self, where, name, value):
        d = self.draft
        value = self.number(where, value)
        if name in ("duration", "dt") and not value > 0:
            raise ScenarioError(self.source, where, f"{value:g} s must be positive")
        if name == "duration":
            d.duration = value
        elif name == "dt":
            d.dt, d.dt_where = value, where
        elif name == "window_start":
            d.window[0] = value
            d.window_start_given = True
        else:
            d.window[1] = value

    # -- the file --------------------------------------------------------------

    def read(self, data):
        d, case = self.draft, self.case
        others = [c for c in CASES.values() if c is not case]
        allowed = {*TOP_LEVEL, *(t for c in CASES.values() for t in c.tables)}
        for key in data:
            if key not in allowed:
                self.errors.append(self.unknown(key, key, allowed))
        if "name" in data:
            if isinstance(data["name"], str):
                d.name = data["name"]
            else:
                self.errors.append(ScenarioError(self.source, "name", "expected a string"))
        self.read_plant(self.guard(self.section, data, "plant", {"fmu", "parameters", "map", "interface",
                                                                  "integrator", "tolerance", "external",
                                                                  "variables"}) or {})
        case.read(d.case_draft, data, self)
        for other in others:  # another case's tables
            for key in other.tables:
                if key in data:
                    self.errors.append(ScenarioError(self.source, key, f"[{key}] is {other.title}'s; "
                                                     f"{case.foreign_hint}"))
        foreign_keys = {k: c for c in others for k in c.objective_keys}
        objective = self.guard(self.section, data, "objective",
                               {*OBJECTIVE_KEYS, *(k for c in CASES.values() for k in c.objective_keys)}) or {}
        for name, value in objective.items():
            where = f"objective.{name}"
            if name in foreign_keys:
                self.errors.append(ScenarioError(self.source, where, f"{name} is for "
                                                 f"{foreign_keys[name].objective_title}; {case.foreign_objective_hint}"))
            elif name in case.objective_keys:
                case.read_objective_key(d.case_draft, self, where, name, value)
            elif name == "expression":
                if isinstance(value, str) and value.strip():
                    d.expression = (where, value)
                else:
                    self.errors.append(ScenarioError(self.source, where, "expected an expression (a string), e.g. "
                                                     "\"integral((x - x_ref)**2)\""))
            elif name == "sense":
                if value in SENSES:
                    d.sense = value
                else:
                    self.errors.append(ScenarioError(self.source, where, f"{value!r} is not one of {', '.join(SENSES)}"))
            else:
                self.guard(self.set_timing, where, name, value)
        case.check_objective(d.case_draft, self, objective)
        inner = self.guard(self.section, data, "inner", INNER_KEYS)
        if inner:
            self.read_inner(inner)
        episode = self.guard(self.section, data, "episode", {"duration", "trace_every"}) or {}
        if "duration" in episode:
            self.guard(self.set_timing, "episode.duration", "duration", episode["duration"])
        if "trace_every" in episode:
            every = episode["trace_every"]
            if isinstance(every, bool) or not isinstance(every, int) or every < 0:
                self.errors.append(ScenarioError(self.source, "episode.trace_every", "expected a whole number >= 0"))
            else:
                d.trace_every = every
        for name, bounds in (self.guard(self.section, data, "design", None) or {}).items():
            self.guard(self.read_design_variable, name, bounds)
        outer = self.guard(self.section, data, "outer", set(OUTER_FIELDS) | {"strategy", "settings"})
        if outer is not None and "outer" in data:
            self.guard(self.read_outer, outer)

    def read_plant(self, plant):
        if "external" in plant:
            if isinstance(plant["external"], bool):
                self.draft.external = plant["external"]
            else:
                self.errors.append(ScenarioError(self.source, "plant.external", "expected true or false"))
        if self.draft.external:
            self.draft.fmu = EXTERNAL
            for key in ("fmu", "interface", "integrator", "tolerance", "map"):
                if key in plant:
                    self.errors.append(ScenarioError(self.source, f"plant.{key}", f"an external plant has no FMU "
                                                     f"({key} is an FMU's): leave out {key}, or external = true"))
            plant = {k: v for k, v in plant.items() if k not in ("fmu", "interface", "integrator", "tolerance", "map")}
        variables = self.guard(self.section, plant, "variables", None, "plant.variables") or {}
        if variables and not self.draft.external:
            self.errors.append(ScenarioError(self.source, "plant.variables", "declared variables are an external "
                                             "plant's ([plant] external = true); an FMU declares its own"))
        elif self.draft.external:
            for name, table in variables.items():
                declaration = self.guard(self.declaration, f"plant.variables.{name}", name, table, CAUSALITIES)
                if declaration is not None:
                    self.draft.declared[name] = declaration
                else:
                    self.draft.broken_declarations.add(name)
        if "fmu" in plant:
            self.guard(self.set_fmu, plant["fmu"])
        for key in ("interface", "integrator", "tolerance"):
            if key in plant:
                self.guard(self.set_plant_option, key, plant[key])
        for name, target in (self.guard(self.section, plant, "map", None, "plant.map") or {}).items():
            self.guard(self.read_map_entry, name, target)
        for name, value in (self.guard(self.section, plant, "parameters", None, "plant.parameters") or {}).items():
            self.guard(self.set_plant_value, f"plant.parameters.{name}", name, value)

    def set_plant_value(self, where, name, value):
        """A plant parameter: a number, or a list of numbers for an array
        (nested lists, row-major, for a multi-dimensional one)."""
        d = self.draft
        if not isinstance(value, list):
            d.plant_typed[name] = (where, self.plant_scalar(where, value))
            return
        numbers, shape = self.array(where, value)
        d.plant_typed[name] = (where, numbers)
        if len(shape) > 1:
            d.plant_shapes[name] = shape
        else:
            d.plant_shapes.pop(name, None)

    def plant_scalar(self, where, value):
        """A number, true/false (a Boolean parameter) or a name (an
        enumeration item); the binding pass checks it against the FMU type."""
        if isinstance(value, bool) or (isinstance(value, str) and value.strip()):
            return value.strip() if isinstance(value, str) else value
        if not isinstance(value, (int, float)):
            raise ScenarioError(self.source, where, f"expected a number, true/false or an enumeration item's "
                                f"name, got {type(value).__name__} {value!r}")
        return self.number(where, value)

    def array(self, where, value):
        """(the numbers row-major, the shape) of a possibly nested list."""
        if not value:
            raise ScenarioError(self.source, where, "expected a number or a list of numbers")
        if all(isinstance(v, list) for v in value):
            rows = [self.array(f"{where}[{i + 1}]", v) for i, v in enumerate(value)]
            shapes = {shape for _, shape in rows}
            if len(shapes) != 1:
                raise ScenarioError(self.source, where, "the rows of a nested list must have the same shape "
                                    f"(got {', '.join('x'.join(map(str, s)) for s in sorted(shapes))})")
            return [x for numbers, _ in rows for x in numbers], (len(rows), *shapes.pop())
        numbers = [self.number(f"{where}[{i + 1}]", v) for i, v in enumerate(value)]
        return numbers, (len(numbers),)

    def declaration(self, where, name, table, causalities=("parameter",)):
        """One declared variable of an external plant (codesign.declared):
        a table of unit, start, min and max (an output: unit only) and an
        optional description; every mistake of it is kept."""
        if not isinstance(table, dict):
            raise ScenarioError(self.source, where, "expected a table { unit = \"...\", start = ..., min = ..., "
                                "max = ..., description = \"...\" }")
        allowed = DECLARATION_KEYS if len(causalities) > 1 else tuple(k for k in DECLARATION_KEYS if k != "causality")
        mistakes = [self.unknown(f"{where}.{k}", k, allowed) for k in table if k not in allowed]
        causality = table.get("causality", "parameter")
        if causality not in causalities:
            mistakes.append(ScenarioError(self.source, f"{where}.causality",
                                          f"{causality!r} is not one of {', '.join(causalities)}"))
        unit = None
        if "unit" not in table:
            mistakes.append(ScenarioError(self.source, f"{where}.unit", "missing: the unit its values are typed "
                                          "in (\"1\" for none)"))
        elif not isinstance(table["unit"], str):
            mistakes.append(ScenarioError(self.source, f"{where}.unit", "expected a unit name (a string)"))
        else:
            try:
                unit = declared_unit(table["unit"].strip())
            except ValueError as exc:
                mistakes.append(ScenarioError(self.source, f"{where}.unit", str(exc)))
        description = table.get("description", "")
        if not isinstance(description, str):
            mistakes.append(ScenarioError(self.source, f"{where}.description", "expected a string"))
        values = {}
        keys = ("start", "min", "max") if causality != "output" else ()
        for key in keys:
            if key not in table:
                what = "the nominal value" if key == "start" else f"the {'lower' if key == 'min' else 'upper'} bound"
                mistakes.append(ScenarioError(self.source, f"{where}.{key}", f"missing: {what} of {name}"))
                continue
            try:
                values[key] = self.number(f"{where}.{key}", table[key])
            except ScenarioError as exc:
                mistakes.extend(exc.errors)
        if causality == "output":
            for key in ("start", "min", "max"):
                if key in table:
                    mistakes.append(ScenarioError(self.source, f"{where}.{key}", "an output is measured: it has a "
                                                  "unit and a description only"))
        lo, hi, x0 = values.get("min"), values.get("max"), values.get("start")
        if lo is not None and hi is not None and not lo < hi:
            mistakes.append(ScenarioError(self.source, f"{where}.min", f"lower bound {lo:g} must be below the upper "
                                          f"bound {hi:g}"))
        elif x0 is not None and lo is not None and hi is not None and not lo <= x0 <= hi:
            mistakes.append(ScenarioError(self.source, f"{where}.start", f"nominal value {x0:g} lies outside "
                                          f"[{lo:g}, {hi:g}]"))
        if mistakes:
            first, *more = mistakes
            raise ScenarioError(first.source, first.field, first.reason, more)
        return Declaration(name, where, unit, x0, lo, hi, description, causality)

    def set_fmu(self, fmu, where="plant.fmu", base=None):
        self.draft.fmu_where = where
        if self.draft.external:
            raise ScenarioError(self.source, where, "the plant is external (plant.external = true): it has no FMU")
        if not isinstance(fmu, str):
            raise ScenarioError(self.source, where, "expected a path or 'bundled:bat'")
        if fmu != BUNDLED_BAT:
            path = pathlib.Path(fmu)
            if not path.is_absolute():
                path = (pathlib.Path(str(self.source)).parent if base is None else pathlib.Path(base)) / path
            fmu = str(path)
        self.draft.fmu = fmu

    def set_plant_option(self, key, value):
        where = f"plant.{key}"
        if key == "tolerance":
            value = self.number(where, value)
            if not 0 < value < 1:
                raise ScenarioError(self.source, where, f"{value:g} must lie in (0, 1)")
            self.draft.tolerance = value
            return
        choices = INTERFACES if key == "interface" else INTEGRATORS
        if value not in choices:
            raise ScenarioError(self.source, where, f"{value!r} is not one of {', '.join(choices)}")
        setattr(self.draft, key, value)

    def read_map_entry(self, name, target):
        where = f"plant.map.{name}"
        unit = None
        if isinstance(target, dict):
            for key in target:
                if key not in ("fmu", "unit"):
                    self.errors.append(self.unknown(f"{where}.{key}", key, ("fmu", "unit")))
            unit = target.get("unit")
            if unit is not None and not isinstance(unit, str):
                raise ScenarioError(self.source, f"{where}.unit", "expected a unit name (a string)")
            target = target.get("fmu", name)
        if not isinstance(target, str) or not target:
            raise ScenarioError(self.source, where, "expected the FMU's variable name, or a table "
                                "{ fmu = \"...\", unit = \"...\" }")
        self.draft.plant_map[name] = (where, target, unit)

    def read_design_variable(self, name, bounds):
        where = f"design.{name}"
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise ScenarioError(self.source, where, "expected [lower, upper]")
        lo, hi = (self.plant_scalar(where, v) for v in bounds)
        if not any(isinstance(v, str) for v in (lo, hi)) and not lo < hi:  # item names: ordered when bound
            raise ScenarioError(self.source, where, f"lower bound {lo:g} must be below the upper bound {hi:g}")
        self.draft.design_typed[name] = (where, lo, hi)

    def read_outer(self, outer):
        strategy = outer.get("strategy")
        if strategy not in OUTER_STRATEGIES:
            self.draft.outer_given = True  # the table is there: no "needs an [outer] loop" besides this
            raise ScenarioError(self.source, "outer.strategy",
                                f"missing: choose one of {', '.join(OUTER_STRATEGIES)}" if strategy is None else
                                f"{strategy!r} is not one of {', '.join(OUTER_STRATEGIES)}")
        spec = OuterSpec(strategy)
        for name, (kind, check) in OUTER_FIELDS.items():
            if name in outer:
                value = self.guard(self.outer_value, f"outer.{name}", outer[name], kind, check)
                if value is not None:
                    setattr(spec, name, value)
        settings = self.guard(self.section, outer, "settings", None, "outer.settings")
        spec.settings = dict(settings or {})
        self.draft.outer = spec

    def outer_value(self, where, value, kind, check):
        if kind is bool:
            if not isinstance(value, bool):
                raise ScenarioError(self.source, where, "expected true or false")
            return value
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ScenarioError(self.source, where, f"expected a whole number, got {value!r}")
        else:
            value = self.number(where, value)
        reason = check(value)
        if reason:
            raise ScenarioError(self.source, where, reason)
        return value

    def read_inner(self, table):
        strategy = table.get("strategy")
        if strategy not in INNER_STRATEGIES:
            raise ScenarioError(self.source, "inner.strategy",
                                f"{strategy!r} is not one of {', '.join(INNER_STRATEGIES)}")
        inner = self.draft.inner = Inner(strategy)
        for key, negative_ok in (("eval_seconds", False), ("warmup", True), ("settle", True)):
            if key in table:
                value = self.number(f"inner.{key}", table[key])
                if key == "eval_seconds" and not value > 0:
                    raise ScenarioError(self.source, "inner.eval_seconds", "must be positive")
                if negative_ok and value < 0:
                    raise ScenarioError(self.source, f"inner.{key}", "must not be negative")
                setattr(inner, key, value)
        params = self.section(table, "parameters", None, "inner.parameters")
        if not params:
            raise ScenarioError(self.source, "inner.parameters", "name at least one controller parameter to adapt")
        for name, triple in params.items():
            self.guard(self.read_inner_parameter, name, triple)
        inner.settings = dict(self.section(table, "settings", None, "inner.settings"))
        for name, bounds in self.guard(self.section, table, "guard", None, "inner.guard").items():
            self.guard(self.read_guard, name, bounds)

    def read_guard(self, name, bounds):
        where = f"inner.guard.{name}"
        if not isinstance(bounds, dict) or not bounds or set(bounds) - {"min", "max"}:
            raise ScenarioError(self.source, where, "expected a table with min and/or max, e.g. "
                                f"{name} = {{ min = 0.1 }}")
        lo = self.number(f"{where}.min", bounds["min"]) if "min" in bounds else -math.inf
        hi = self.number(f"{where}.max", bounds["max"]) if "max" in bounds else math.inf
        if not lo < hi:
            raise ScenarioError(self.source, where, f"min = {lo:g} must be below max = {hi:g}")
        self.draft.inner.guard[name] = (where, lo, hi)

    def read_inner_parameter(self, name, triple):
        d = self.draft
        where = f"inner.parameters.{name}"
        spec = d.case.adaptable(d.case_draft, self, where, name)
        if not isinstance(triple, list) or len(triple) != 3:
            raise ScenarioError(self.source, where, "expected [lower, upper, initial]")
        lo, hi, x0 = (self.number(where, v) for v in triple)
        if not lo < hi:
            raise ScenarioError(self.source, where, f"lower bound {lo:g} must be below the upper bound {hi:g}")
        if not lo <= x0 <= hi:
            raise ScenarioError(self.source, where, f"initial value {x0:g} lies outside [{lo:g}, {hi:g}]")
        if spec is None:  # converted once the FMU's units are known
            d.case.keep_adapted(d.case_draft, where, name, lo, hi, x0)
            d.inner.parameters[name] = None
            return
        for value in (lo, hi):
            spec.checked_si(self.source, where, value)
        d.inner.parameters[name] = (spec.to_si(lo), spec.to_si(hi), spec.to_si(x0))

    # -- command-line overrides ----------------------------------------------

    def set_mode(self, where, mode):
        d = self.draft
        d.case.set_mode(d.case_draft, self, where, mode)

    def assign_inner(self, where, name, text):
        """--set inner=off (fixed controller parameters: an ask/tell study's
        Table 16 episodes) or --set inner.settings.KEY=VALUE (a value as in
        TOML: an asked episode's adapter seed)."""
        inner = self.draft.inner
        if name == "inner":
            if text != "off":
                raise ScenarioError(self.source, where, f"{text!r}: expected off (fly the controller as set)")
            self.draft.inner = None
            return
        key = name.removeprefix("inner.settings.")
        if key == name or not key:
            raise ScenarioError(self.source, where, "expected inner=off or inner.settings.NAME=VALUE")
        if inner is None:
            raise ScenarioError(self.source, where, "the scenario has no [inner] loop to set")
        try:
            inner.settings[key] = tomllib.loads(f"value = {text}")["value"]
        except tomllib.TOMLDecodeError:
            raise ScenarioError(self.source, where, f"{text!r} is not a TOML value (a number, true/false or "
                                "a quoted string)") from None

    def assign(self, item):
        """A --set NAME=VALUE: a case, timing or plant name."""
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ScenarioError(self.source, f"--set {item}", "expected NAME=VALUE")
        where = f"--set {name}"
        if name == "inner" or name.startswith("inner."):
            self.assign_inner(where, name, text.strip())
            return
        if text.strip().startswith("["):  # an array: a TOML list, nested for more dimensions
            try:
                value = tomllib.loads(f"value = {text}")["value"]
            except tomllib.TOMLDecodeError:
                raise ScenarioError(self.source, where, f"{text!r} is not a list of numbers, e.g. [0.5, 0, 0] "
                                    "or [[1, 0], [0, 1]]") from None
            self.set_plant_value(where, name, value)
            return
        d = self.draft
        try:
            value = float(text)
        except ValueError:
            if name in d.case.known_names(d.case_draft) or name in ("duration", "dt", "window_start", "window_end"):
                raise ScenarioError(self.source, where, f"{text!r} is not a number") from None
            word = text.strip()  # a Boolean parameter's true/false or an enumeration item's name
            self.set_plant_value(where, name, {"true": True, "false": False}.get(word, word))
            return
        if name in ("duration", "dt", "window_start", "window_end") and name not in d.case.known_names(d.case_draft):
            self.set_timing(where, name, value)
        elif not d.case.set_value(d.case_draft, self, where, name, value):
            self.set_plant_value(where, name, value)

