"""The generic case: SISO PID or lead loops from FMU outputs to FMU inputs
and inputs driven by expressions of time (:mod:`codesign.generic`), scored
by an expression objective, over any FMU (docs/vendor_fmus.md).

Scenario tables: [control] (dt, [[control.loop]], inputs).  It is the case
of a scenario with a [control] table.
"""
from __future__ import annotations

import re

from ..errors import FMUError, ScenarioError
from ..expression import ExpressionError, ExpressionObjective, compile_expression
from ..generic import GenericController
from ..specs import LOOP_FIELDS, LOOP_KINDS, REFERENCES, ControlSpec, LoopSpec
from ..units import internal_unit
from .base import Case, LoopParts

__all__ = ["GenericCase"]


class _GenericDraft:
    def __init__(self):
        self.loops = []
        self.drives = []         # (where, input name, expression text)
        self.names = {}          # full parameter name -> (loop, short name)
        self.typed = {}          # full parameter name -> (where, typed value)
        self.inner_typed = {}    # adapted name -> (where, lo, hi, x0), typed


class GenericCase(Case):
    name = "generic"
    title = "the generic controller"
    tables = ("control",)
    objective_keys = ()
    foreign_hint = ("with a generic [control] give the controller's parameters in its [[control.loop]] tables "
                    "(docs/vendor_fmus.md)")
    foreign_objective_hint = "a generic controller's objective is an expression"

    def claims(self, data):
        return "control" in data

    def draft(self, reader):
        return _GenericDraft()

    # -- schema --------------------------------------------------------------

    def read(self, draft, data, reader):
        reader.guard(self.read_control, draft, reader, data["control"])

    def read_control(self, draft, reader, control):
        source = reader.source
        if not isinstance(control, dict):
            raise ScenarioError(source, "control", "expected a table")
        for key in control:
            if key not in ("dt", "loop", "inputs"):
                reader.errors.append(reader.unknown(f"control.{key}", key, ("dt", "loop", "inputs")))
        if "dt" in control:
            reader.guard(reader.set_timing, "control.dt", "dt", control["dt"])
        loops = control.get("loop", [])
        if isinstance(loops, dict):
            loops = [loops]
        if not isinstance(loops, list) or not all(isinstance(lp, dict) for lp in loops):
            raise ScenarioError(source, "control.loop", "expected [[control.loop]] tables")
        inputs = control.get("inputs", {})  # no loops and no inputs: a plant-only design
        for i, table in enumerate(loops, 1):
            loop = reader.guard(self.read_loop, draft, reader, f"control.loop[{i}]", table)
            if loop is not None:
                draft.loops.append(loop)
        if not isinstance(inputs, dict):
            raise ScenarioError(source, "control.inputs", "expected a table: input name = number or expression")
        for name, value in inputs.items():
            where = f"control.inputs.{name}"
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                reader.errors.append(ScenarioError(source, where, "expected a number or an expression of t "
                                                   "and the controller parameters"))
                continue
            draft.drives.append((where, name, str(float(value)) if not isinstance(value, str) else value))
        known = {*draft.names, "t"}
        for where, name, text in draft.drives:
            try:
                compile_expression(text, lambda n: n if n in known else None)
            except ExpressionError as exc:
                reader.errors.append(ScenarioError(source, where, f"{exc} (an input's expression may use t and "
                                                   "the controller parameters)"))

    def read_loop(self, draft, reader, where, table):
        source = reader.source
        fixed = ("name", "kind", "measure", "actuate", "reference")
        kind = table.get("kind", "pid")
        if kind not in LOOP_KINDS:
            raise ScenarioError(source, f"{where}.kind", f"{kind!r} is not one of {', '.join(LOOP_KINDS)}")
        reference = table.get("reference", "constant")
        if reference not in REFERENCES:
            raise ScenarioError(source, f"{where}.reference", f"{reference!r} is not one of {', '.join(REFERENCES)}")
        for key in ("measure", "actuate"):
            if not isinstance(table.get(key), str) or not table[key]:
                raise ScenarioError(source, f"{where}.{key}",
                                    f"name the plant {'output it measures' if key == 'measure' else 'input it drives'}")
        name = table.get("name", table["measure"])
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            raise ScenarioError(source, f"{where}.name", f"{name!r}: a loop name is a plain identifier "
                                "(it names the loop's parameters, kp_<name>, <name>_sp, ...)")
        loop = LoopSpec(name, kind, table["measure"], table["actuate"], reference)
        if any(lp.name == name for lp in draft.loops):
            raise ScenarioError(source, f"{where}.name", f"two loops are named {name!r}")
        fields = loop.fields()
        for key, value in table.items():
            if key in fixed:
                continue
            if key not in LOOP_FIELDS:
                reader.errors.append(reader.unknown(f"{where}.{key}", key, [*fixed, *fields]))
            elif key not in fields:
                why = "a lead loop has no integral gain" if key == "ki" else "only square and sine references have it"
                reader.errors.append(ScenarioError(source, f"{where}.{key}", why))
            else:
                number = reader.guard(reader.number, f"{where}.{key}", value)
                if number is not None:
                    draft.typed[loop.parameter(key)] = (f"{where}.{key}", number)
        for short in fields:
            draft.names[loop.parameter(short)] = (loop, short)
        return loop

    def read_objective_key(self, draft, reader, where, name, value):
        raise AssertionError("the generic case reads no [objective] keys of its own")

    def check_objective(self, draft, reader, objective):
        pass  # an expression objective is required; the binding pass says so

    def set_controller(self, draft, reader, where, name, value):
        if name not in draft.names:
            raise reader.unknown(where, name, draft.names)
        draft.typed[name] = (where, reader.number(where, value))

    def set_value(self, draft, reader, where, name, value):
        if name in draft.names:
            self.set_controller(draft, reader, where, name, value)
            return True
        return False

    def known_names(self, draft):
        return list(draft.names)

    def set_mode(self, draft, reader, where, mode):
        raise ScenarioError(reader.source, where, "flight modes are the BAT's; this scenario has a generic [control]")

    def adaptable(self, draft, reader, where, name):
        if name not in draft.names:
            raise reader.unknown(where, name, draft.names)
        loop, short = draft.names[name]
        if not LOOP_FIELDS[short][6]:
            raise ScenarioError(reader.source, where, f"{name} is a filter time constant, fixed during an episode "
                                "(make it a [design] variable instead)")
        return None  # converted once the FMU's units are known

    def keep_adapted(self, draft, where, name, lo, hi, x0):
        draft.inner_typed[name] = (where, lo, hi, x0)

    def is_controller_parameter(self, draft, name):
        return True  # every name but the FMU's: the plant map decides the rest

    def default_window_start(self, draft, window_end):
        return 0.0

    def objective_label(self, draft, reader, has_expression):
        if not has_expression:
            reader.errors.append(ScenarioError(reader.source, "objective.expression",
                                               "a generic controller's objective is an expression, e.g. "
                                               "expression = \"integral((x - x_ref)**2)\" with sense = \"min\""))
        return "expression"

    # -- binding -------------------------------------------------------------

    def bind(self, draft, binder, desc):
        """The loops' signals against the FMU: their units type the
        set-points and label the gains."""
        if desc is None:
            return None
        units, inputs = {}, []
        for i, loop in enumerate(draft.loops, 1):
            where = f"control.loop[{i}]"
            for key, name, role in (("measure", loop.measure, "output"), ("actuate", loop.actuate, "input")):
                if name in binder.broken_map:
                    continue
                ref = binder.guard(binder.plant_ref, desc, f"{where}.{key}", name, role)
                if ref is None:
                    binder.bad_names.add(name)
                else:
                    units[name] = (ref.unit.name, ref.unit.factor)
                    units[name + "#internal"] = internal_unit(ref.unit, desc.units)
            if loop.actuate in inputs:
                binder.errors.append(ScenarioError(binder.source, f"{where}.actuate",
                                                   f"{loop.actuate} is driven by another loop already"))
            inputs.append(loop.actuate)
        for where, name, _ in draft.drives:
            if name in inputs:
                binder.errors.append(ScenarioError(binder.source, where, f"{name} is driven by a loop already"))
            elif name not in binder.broken_map:
                binder.guard(binder.plant_ref, desc, where, name, "input")
            inputs.append(name)
        spec = ControlSpec(tuple(draft.loops), tuple((n, text) for _, n, text in draft.drives))
        specs = spec.parameter_specs(units)
        values = {n: s.to_si(s.default) for n, s in specs.items()}
        for name, (where, value) in draft.typed.items():
            converted = binder.guard(binder.check_spec, where, specs[name], value)
            if converted is not None:
                values[name] = converted
        for name, (where, lo, hi, x0) in draft.inner_typed.items():
            bounds = [binder.guard(binder.check_spec, where, specs[name], v) for v in (lo, hi)]
            if None not in bounds:
                binder.adapted[name] = (bounds[0], bounds[1], specs[name].to_si(x0))
        return spec, specs, values

    def expression_scope(self, setup, controller):
        return ({"t", *controller, *setup.signals, *setup.plant_inputs},
                "plant outputs, the controller's parameters, the loops' references (<loop>_ref), its inputs and t")

    def check_interface(self, scenario, binder, desc):
        pass  # bind() checked every loop's signals

    # -- episodes --------------------------------------------------------------

    def plant_inputs(self, setup):
        return setup.plant_inputs

    def plant_outputs(self, config, available):
        """The measured outputs, then the plant outputs the objective and the guard use."""
        c = config.control
        internal = {"t", *config.controller, *c.signals, *c.plant_inputs}
        names = list(c.measured)
        for n in config.objective_spec.names if config.objective_spec is not None else ():
            if n not in names and n not in internal:
                names.append(n)
        for n in (g[0] for g in config.adapter.guard) if config.adapter is not None else ():
            if n not in names:
                names.append(n)
        return tuple(names)

    def objective(self, config):
        return ExpressionObjective(config.objective_spec)

    def loop(self, plant, config):
        """The generic controller; the objective reads from env = outputs +
        inputs + references + [t] + its parameters."""
        names = plant.output_names
        controller = GenericController(config.control, config.controller, config.dt, names)
        objective = self.objective(config)
        inputs = tuple(plant.input_names)
        signals = config.control.signals
        params_used = [n for n in objective.MEASURED if n in controller.params and n not in names and n not in inputs]
        position = {}
        for i, n in enumerate((*names, *inputs, *signals, "t", *params_used)):
            position.setdefault(n, i)
        io = [position[n] for n in objective.MEASURED]
        params = controller.params

        def index_of(y, u, t_end):
            env = y + u + controller.refs + [t_end] + [params[n] for n in params_used]
            return objective(*[env[i] for i in io])

        return LoopParts(controller, controller, objective, index_of, inputs, {n: i for i, n in enumerate(names)},
                         expression_errors=True)

    def si_units(self, setup, desc, plant_spec):
        """Parameters typed in a measurement's unit that converts (a
        set-point typed in mm): name -> the unit of its SI value."""
        name_map = dict(plant_spec.name_map) if plant_spec is not None else {}
        typed_units = dict(plant_spec.units) if plant_spec is not None else {}
        out = {}
        for lp in setup.loops:
            try:
                ref = desc.resolve(lp.measure, name_map.get(lp.measure), typed_units.get(lp.measure))
            except FMUError:
                continue
            for short in lp.fields():
                if LOOP_FIELDS[short][4] == "y":
                    out[lp.parameter(short)] = internal_unit(ref.unit, desc.units)
        return out

    def exported_tables(self, setup):
        return []  # every parameter of the generic controller is a controller parameter

    def objective_details(self, setup):
        return {}

    def index_description(self, setup):
        return "J"  # never asked: a generic scenario's index is an expression

    def index_label(self, setup):
        return "J"

    def setup_title(self, setup):
        if not setup.loops and not setup.drives:
            return "plant only (no controller)"
        loops = ", ".join(f"{lp.kind} {lp.measure} -> {lp.actuate}" for lp in setup.loops)
        return f"generic controller ({loops or 'driven inputs only'})"

    def typed_setup(self, setup):
        return {}
