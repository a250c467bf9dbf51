"""The binding pass of reading a scenario: the schema pass's
:class:`~codesign.schema.Draft` against the FMU's model description --
every name (mapped or the FMU's own), its causality and type, its unit and
declared range -- then the case's controller, the expression objective,
the inner loop, the design space and the outer strategy.  Every mistake is
kept, so that one load reports them all.
"""
from __future__ import annotations

import difflib
import math

from .declared import describe_declared
from .errors import CodesignError, FMUError, ScenarioError
from .expression import ExpressionError, compile_expression, parse_objective
from .inner import STRATEGIES as INNER_STRATEGIES
from .inner import build_adapter
from .modeldesc import FLOAT_TYPES, INTEGER_TYPES, describe_fmu
from .outer import STRATEGIES as OUTER_STRATEGIES
from .outer import CandidateSet, make_strategy
from .specs import AdapterSpec, DesignSpace, ObjectiveSpec, PlantSpec

__all__ = ["Binder"]


def _hint(name, variables):
    close = difflib.get_close_matches(name, list(variables), n=3)
    return f"; did you mean {', '.join(close)}?" if close else ""


class Binder:
    """Binds the draft of a schema pass's :class:`~codesign.schema.Reader` to
    its FMU (``bind(scenario)``); mistakes collect in the reader's
    ``errors``, so that they keep the file's order."""

    def __init__(self, reader):
        self.draft = draft = reader.draft
        self.errors, self.guard, self.unknown = reader.errors, reader.guard, reader.unknown
        self.source = draft.source
        self.case = draft.case
        self.broken_map = set(draft.broken_declarations)  # map entries (and declarations) already reported
        self.bad_names = set()    # names whose FMU variable was reported unfit (not reported again)
        self.fmu_parameters = {}  # ((base type, value reference), element) -> (the name that sets it, where)
        self.adapted = {}         # adapted name -> (lo, hi, x0) SI, from the case once units are known
        self.has_expression = draft.expression is not None

    def check_spec(self, where, spec, value):
        return spec.checked_si(self.source, where, value)

    # -- the scenario ----------------------------------------------------------

    def bind(self, scenario):
        """Fills ``scenario`` (a codesign.scenario.Scenario of the draft's
        source, name, FMU and timing) from the draft."""
        d, case = self.draft, self.case
        label = case.objective_label(d.case_draft, self, self.has_expression)
        end = d.window[1] if d.window[1] is not None else d.duration
        if not d.window_start_given:
            d.window[0] = case.default_window_start(d.case_draft, min(end, d.duration))
        start = d.window[0]
        if not 0 <= start < end <= d.duration:
            needed = max(end if d.window[1] is not None else start + d.dt, start + d.dt)
            hint = (f": the window set in the scenario needs a duration of at least {needed:g} s"
                    if 0 <= start < end and d.duration < needed else "")
            self.errors.append(ScenarioError(
                self.source, "objective.window_start",
                f"evaluation window [{start:g}, {end:g}] s must lie inside the episode [0, {d.duration:g}] s{hint}"))
        scenario.window, scenario.objective = (start, end), label
        desc = self.guard(self.describe, scenario)
        if d.external:
            scenario.declared = desc
            self.declared_nominal(scenario, desc)
        elif desc is not None:
            self.guard(self.check_interface, scenario, desc)
            for name, (where, target, unit) in d.plant_map.items():
                if self.guard(self.plant_ref, desc, where, name, None) is None:
                    self.broken_map.add(name)
        bound = self.guard(case.bind, d.case_draft, self, desc)
        if bound is not None:
            scenario.control, scenario.controller_specs, scenario.controller = bound
        if desc is not None:
            if d.expression is not None and scenario.control is not None and not d.external:
                self.guard(self.build_objective, scenario, desc)
            if scenario.control is not None:
                self.guard(case.check_interface, scenario, self, desc)
        elif d.expression is not None and d.sense is not None:  # the sense still matters for the adapter
            scenario.objective_spec = ObjectiveSpec(d.expression[1], "integral", "", d.sense)
        if d.inner is not None and scenario.control is not None:
            self.guard(self.build_adapter, scenario)
            for name, (where, lo, hi) in d.inner.guard.items():
                self.guard(self.check_guard, scenario, desc, where, name)
        if desc is not None:
            for name, (where, value) in d.plant_typed.items():
                self.guard(self.set_plant, scenario, desc, where, name, value)
            if d.design_typed:
                self.guard(self.build_design, scenario, desc)
        if d.outer is not None:
            if not d.design_typed:
                self.errors.append(ScenarioError(self.source, "design",
                                                 "an [outer] loop needs design variables: add a [design] table"))
            else:
                self.guard(self.check_outer_settings, scenario)
        elif d.design_typed and not d.outer_given:
            self.errors.append(ScenarioError(self.source, "outer", "a [design] table needs an [outer] loop "
                                             f"(strategy = {' or '.join(repr(k) for k in OUTER_STRATEGIES)})"))
    def describe(self, scenario):
        if self.draft.external:  # no FMU: the scenario's own declarations (codesign.declared)
            return describe_declared(self.source, self.draft.declared)
        try:
            return describe_fmu(scenario.fmu_path())
        except CodesignError as exc:
            raise ScenarioError(self.source, "plant.fmu", str(exc)) from None

    def declared_nominal(self, scenario, desc):
        """An external plant's nominal design: every declared parameter at its start."""
        for name, info in desc.variables.items():
            if info.causality == "parameter":
                ref = desc.resolve(name)
                scenario.plant[name] = info.start
                scenario.plant_units[name] = (ref.unit.name, ref.unit.factor)

    def check_interface(self, scenario, desc):
        d = self.draft
        try:
            interface = desc.interface_for(d.interface, d.integrator)
        except FMUError as exc:
            where = ("plant.interface" if d.interface else "plant.integrator") if (
                d.interface or d.integrator) and "no binary" not in str(exc) else "plant.fmu"
            raise ScenarioError(self.source, where, str(exc)) from None
        if interface == "co_simulation":
            self.check_fixed_step(desc.model_description)
        mapping = tuple((n, t) for n, (_, t, _) in d.plant_map.items() if t != n)
        units = tuple((n, u) for n, (_, _, u) in d.plant_map.items() if u is not None)
        if d.interface or d.integrator or d.tolerance is not None or mapping or units:
            scenario.plant_spec = PlantSpec(d.interface, d.integrator, d.tolerance, mapping, units)

    def check_fixed_step(self, md):
        """A co-simulation FMU that cannot vary its communication step (FMI
        2.0 default; Simulink-style fixed-step exports) is stepped at a
        multiple of its declared step, or the first doStep fails."""
        if getattr(md.coSimulation, "canHandleVariableCommunicationStepSize", True):
            return
        try:
            step = float(getattr(md.defaultExperiment, "stepSize", None) or "nan")
        except ValueError:
            return
        if not step > 0:
            return
        d = self.draft
        ratio = d.dt / step
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ScenarioError(self.source, d.dt_where or "control.dt",
                                f"{d.dt:g} s: the FMU cannot vary its communication step "
                                f"(canHandleVariableCommunicationStepSize = false) and declares a step of {step:g} s "
                                f"(DefaultExperiment stepSize): use {step:g} s or a whole multiple of it")

    # -- names against the FMU -------------------------------------------------

    def plant_ref(self, desc, where, name, role, known=()):
        """The FMU variable a (codesign or FMU) name stands for, checked for a
        role: "parameter" (fixed or tunable), "input", "output" or None."""
        entry = self.draft.plant_map.get(name)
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
            raise self.unknown(where, name, [*names, *self.draft.plant_map, *known]) from None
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
        if role == "parameter" and info.type not in (*FLOAT_TYPES, *INTEGER_TYPES, "Boolean", "Enumeration"):
            raise ScenarioError(self.source, where, f"{label} is of type {info.type}; codesign sets "
                                "floating-point, integer, boolean and enumeration parameters")
        if role in ("input", "output") and info.type not in FLOAT_TYPES:
            raise ScenarioError(self.source, where, f"{label} is of type {info.type}; codesign sets and reads "
                                "floating-point inputs and outputs")
        if role in ("input", "output") and not ref.scalar:
            raise ScenarioError(self.source, where, f"{label} is an array of shape "
                                f"{'x'.join(map(str, info.shape))}; name one element, e.g. {info.name}[1"
                                f"{',1' * (len(info.shape) - 1)}]")
        return ref

    def require_numbers(self, where, what, value):
        """Refuses true/false and item names where the variable takes numbers."""
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, (bool, str)):
                raise ScenarioError(self.source, where, f"{what}: expected a number, got {v!r}")

    def check_fmu_range(self, ref, where, value):
        """A typed value (or list of them for a whole array) -> internal, inside the declared range."""
        info = ref.info
        if isinstance(value, list):
            if ref.scalar or len(value) != info.size:
                raise ScenarioError(self.source, where, f"{ref.name} takes {1 if ref.scalar else info.size} "
                                    f"value{'s' if not ref.scalar else ''}, got {len(value)}")
            return [self.in_range(ref, f"{where}[{i + 1}]", v) for i, v in enumerate(value)]
        if not ref.scalar:
            raise ScenarioError(self.source, where, f"{ref.name} is an array of {info.size} values: give a list "
                                f"or one element ({info.name}[1{',1' * (len(info.shape) - 1)}])")
        return self.in_range(ref, where, value)

    def in_range(self, ref, where, value):
        info, unit = ref.info, ref.unit
        q = unit.to_internal(value)
        f = unit.to_fmu(q)
        if (info.min is not None and f < info.min) or (info.max is not None and f > info.max):
            lo = "-inf" if info.min is None else f"{unit.from_internal(unit.from_fmu(info.min)):g}"
            hi = "inf" if info.max is None else f"{unit.from_internal(unit.from_fmu(info.max)):g}"
            shown = "" if unit.name in ("", "1") else f" {unit.name}"  # dimensionless: no unit
            owner = "the declared range" if self.draft.external else "the FMU's declared range"
            raise ScenarioError(self.source, where, f"{value:g}{shown} is outside {owner} "
                                f"[{lo}, {hi}]{shown}")
        return q

    def set_plant(self, scenario, desc, where, name, value):
        if name in self.broken_map:
            return
        d = self.draft
        known = d.case.hint_names(d.case_draft, where.startswith("--set"))
        ref = self.plant_ref(desc, where, name, "parameter", known)
        self.claim(ref, name, where)
        shape = d.plant_shapes.get(name)
        if shape is not None and not ref.scalar and shape != tuple(ref.info.shape):
            raise ScenarioError(self.source, where, f"{ref.name} is an array of shape "
                                f"{'x'.join(map(str, ref.info.shape))}; the list is {'x'.join(map(str, shape))}")
        if ref.info.type in FLOAT_TYPES:
            self.require_numbers(where, f"{ref.name} is a {ref.info.type} parameter", value)
            scenario.plant[name] = self.check_fmu_range(ref, where, value)
        elif isinstance(value, list):
            raise ScenarioError(self.source, where, f"{ref.name} is an {ref.info.type} parameter: give its "
                                "elements one by one")
        else:
            (low, _), admissible = self.discrete(ref, desc, where, value, value)
            scenario.plant[name] = bool(low) if ref.info.type == "Boolean" else int(round(low))
        scenario.plant_units[name] = (ref.unit.name, ref.unit.factor)

    def claim(self, ref, name, where):
        """Records that ``name`` (given at ``where``) sets the FMU variable
        (or array element) of ``ref``: another name for the same one, or a
        whole array and one of its elements, is a mistake naming both."""
        base = "Integer" if ref.info.type == "Enumeration" else ref.info.type  # FMI 2.0 numbers each base type
        vr, index = (base, ref.info.value_reference), ref.index
        for (other_vr, other_index), (other, other_where) in self.fmu_parameters.items():
            if other_vr != vr or other == name:
                continue
            if other_index == index:
                raise ScenarioError(self.source, where, f"{name} sets the same FMU variable as {other} "
                                    f"({ref.fmu_name}, {other_where}); give it once")
            if other_index is None or index is None:
                whole, element = (other_where, where) if other_index is None else (where, other_where)
                raise ScenarioError(self.source, where, f"{whole} sets the whole array {ref.info.name} and "
                                    f"{element} one of its elements; set the whole array or its elements, "
                                    "not both")
        self.fmu_parameters[(vr, index)] = (name, where)

    # -- the expression objective, the inner and outer loops -------------------

    def build_objective(self, scenario, desc):
        d = self.draft
        where, text = d.expression
        try:
            aggregate, integrand = parse_objective(text)
        except ExpressionError as exc:
            raise ScenarioError(self.source, where, str(exc)) from None
        internal, scope = self.case.expression_scope(scenario.control, scenario.controller)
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
                n, [*outputs, *d.plant_map, *internal], n=3)})
            raise ScenarioError(self.source, where, f"unknown name{'s' if len(unknown) > 1 else ''} {names}: an "
                                f"objective may use {scope}" + (f"; did you mean {', '.join(close)}?" if close else ""))
        if problems:
            raise ScenarioError(self.source, where, "; ".join(reason for _, reason in problems))
        if d.sense is None:
            raise ScenarioError(self.source, "objective.sense", "an expression objective needs sense = \"min\" or "
                                "\"max\"")
        scenario.objective_spec = ObjectiveSpec(text, aggregate, integrand, d.sense, expr.names)

    def build_adapter(self, scenario):
        inner = self.draft.inner
        parameters = {n: self.adapted.get(n) if v is None else v for n, v in inner.parameters.items()}
        if any(v is None for v in parameters.values()):
            return  # a parameter that could not be converted: reported already
        lo, hi, x0 = (tuple(v[i] for v in parameters.values()) for i in range(3))
        guard = tuple((name, g_lo, g_hi) for name, (_, g_lo, g_hi) in inner.guard.items())
        scenario.adapter = AdapterSpec(inner.strategy, tuple(parameters), lo, hi, x0, inner.settings,
                                       inner.eval_seconds, inner.warmup, inner.settle, guard)
        if inner.eval_seconds + inner.warmup + inner.settle >= self.draft.duration:
            raise ScenarioError(self.source, "inner.eval_seconds", f"{inner.eval_seconds:g} s leaves no time to "
                                f"adapt in a {self.draft.duration:g} s episode")
        try:
            build_adapter(scenario.adapter, scenario.sense, self.draft.dt)  # checks the settings now
        except (TypeError, ValueError) as exc:
            raise ScenarioError(self.source, "inner.settings", str(exc)) from None

    def check_guard(self, scenario, desc, where, name):
        if scenario.adapter is not None and not hasattr(INNER_STRATEGIES[scenario.adapter.kind], "avoid"):
            raise ScenarioError(self.source, where, f"{scenario.adapter.kind} has no design space to leave a point "
                                "out of; a guard needs rgp or entropy_doe")
        if desc is not None and name not in self.broken_map:
            self.plant_ref(desc, where, name, "output")

    def build_design(self, scenario, desc):
        d = self.draft
        names, kinds, lower, upper, units, types, values = [], [], [], [], [], [], []
        adapted = scenario.adapter.names if scenario.adapter else tuple(d.inner.parameters if d.inner else ())
        specs = scenario.controller_specs

        def discrete_start(ref):
            """The declared start of an integer, boolean or enumeration scalar or element, as its type."""
            text = (ref.info.declared_start or "").split()
            if not text:
                return None
            value = text[ref.index or 0] if len(text) > 1 else text[0]
            return value in ("true", "1") if ref.info.type == "Boolean" else int(float(value))

        for name, (where, lo, hi) in d.design_typed.items():
            spec = specs.get(name) if d.case.is_controller_parameter(d.case_draft, name) else None
            admissible, fmi_type = None, "Real"
            try:
                if spec is not None:
                    if name in adapted:
                        raise ScenarioError(self.source, where, f"{name} is adapted by the inner loop "
                                            "([inner.parameters]); a design variable is held fixed in each episode")
                    self.require_numbers(where, f"{name} is a controller parameter", [lo, hi])
                    bounds = [spec.checked_si(self.source, where, v) for v in (lo, hi)]
                    unit = (spec.unit, spec.factor)
                    kinds.append("controller")
                else:
                    if name in self.broken_map:
                        continue
                    ref = self.plant_ref(desc, where, name, "parameter", list(specs))
                    self.claim(ref, name, where)
                    fmi_type = ref.info.type
                    if fmi_type in FLOAT_TYPES:
                        self.require_numbers(where, f"{ref.name} is a {fmi_type} parameter", [lo, hi])
                        bounds = [self.check_fmu_range(ref, where, v) for v in (lo, hi)]
                    else:
                        bounds, admissible = self.discrete(ref, desc, where, lo, hi)
                        if not bounds[0] < bounds[1]:
                            raise ScenarioError(self.source, where, f"the lower bound {lo!r} must come before the "
                                                f"upper bound {hi!r} (their values are {bounds[0]:g} and {bounds[1]:g})")
                    unit = (ref.unit.name, ref.unit.factor)
                    kinds.append("plant")
                    if name not in scenario.plant and (ref.info.name != name or ref.index is not None
                                                       or not ref.unit.identity or admissible is not None):
                        # the nominal design in codesign's units (the FMU's start is in its own)
                        start = ref.start() if admissible is None else discrete_start(ref)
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
            types.append(fmi_type)
            values.append(admissible)
        if len(names) == len(d.design_typed):
            scenario.design = DesignSpace(tuple(names), tuple(kinds), tuple(lower), tuple(upper), tuple(units),
                                          tuple(types), tuple(values))

    def discrete(self, ref, desc, where, lo, hi):
        """(bounds, admissible values) of an integer, boolean or enumeration
        plant parameter between typed ``lo`` and ``hi`` (equal for one value)."""
        info, kind = ref.info, ref.info.type
        for v in (lo, hi):
            if (isinstance(v, str) and kind != "Enumeration") or (isinstance(v, bool) and kind != "Boolean"):
                expected = {"Boolean": "true or false (or 1 or 0)", "Enumeration": "an item's name or value"}
                raise ScenarioError(self.source, where, f"{ref.name} is an {kind} parameter: expected "
                                    f"{expected.get(kind, 'a whole number')}, got {v!r}")
        if not ref.unit.identity:
            raise ScenarioError(self.source, where, f"{ref.name} is an {kind} parameter: it takes no unit "
                                "conversion")
        if kind == "Enumeration":  # its declared items, inside the declared min/max; an item by value or name
            var = next(v for v in desc.model_description.modelVariables if v.name == info.name)
            enumeration = var.declaredType
            low, high = (math.inf * sign if text is None else float(text)
                         for sign, text in ((-1, info.declared_min), (1, info.declared_max)))
            items = sorted((int(it.value), it.name) for it in getattr(enumeration, "items", ())
                           if low <= int(it.value) <= high)
            named = {n: v for v, n in items}
            for v in (lo, hi):
                if (named.get(v) if isinstance(v, str) else v) not in named.values():
                    listed = ", ".join(f"{n} = {v}" for v, n in items)
                    shown = repr(v) if isinstance(v, str) else f"{v:g}"
                    raise ScenarioError(self.source, where, f"{shown} is not an item of {ref.name}'s enumeration "
                                        f"{getattr(enumeration, 'name', '')}: its items are {listed}")
            lo, hi = (float(named[v]) if isinstance(v, str) else v for v in (lo, hi))
        elif kind == "Boolean":
            if not ({float(lo), float(hi)} <= {0.0, 1.0} and (lo == hi or {float(lo), float(hi)} == {0.0, 1.0})):
                raise ScenarioError(self.source, where, f"{ref.name} is a Boolean parameter: its bounds are "
                                    f"false and true (or 0 and 1), got [{lo:g}, {hi:g}]")
        elif not all(float(v).is_integer() for v in (lo, hi)):
            raise ScenarioError(self.source, where, f"{ref.name} is an {kind} parameter: its bounds must be "
                                f"whole numbers, got [{lo:g}, {hi:g}]")
        bounds = [self.check_fmu_range(ref, where, float(v)) for v in (lo, hi)]
        if kind == "Boolean":
            return bounds, (False, True)
        if kind == "Enumeration":
            return bounds, tuple(v for v, _ in items if lo <= v <= hi)
        return bounds, range(int(lo), int(hi) + 1)

    def check_outer_settings(self, scenario):
        outer = scenario.outer = self.draft.outer
        if scenario.design is None:
            return
        space = scenario.design
        try:
            candidates = CandidateSet(space.names, space.lower, space.upper, outer.points_per_axis, space.values)
        except ValueError as exc:
            raise ScenarioError(self.source, "outer.points_per_axis", str(exc)) from None
        if outer.batch_size > len(candidates.points):
            raise ScenarioError(self.source, "outer.batch_size", f"{outer.batch_size} exceeds the "
                                f"{len(candidates.points)} candidate designs; raise outer.points_per_axis")
        try:
            make_strategy(outer.strategy, candidates, scenario.sense, **outer.settings)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(self.source, "outer.settings", str(exc)) from None
        if outer.refine:
            if scenario.adapter is None or not hasattr(INNER_STRATEGIES[scenario.adapter.kind], "grid_neighbours"):
                law = "" if scenario.adapter is None else f", not {scenario.adapter.kind}"
                raise ScenarioError(self.source, "outer.refine", "needs an inner loop with a grid law (rgp or "
                                    f"entropy_doe{law}): it flies the adapted controller's neighbours on that grid")
            if not outer.confirm:
                raise ScenarioError(self.source, "outer.refine", "refines the confirmed controller: it needs "
                                    "outer.confirm = true")
