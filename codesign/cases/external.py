"""The case of an external plant (``[plant] external = true``): a rig in a
lab, or a simulator that is not an FMU, whose controller runs on the rig.

codesign does not step this plant.  Its outer loop runs by ask and tell
(codesign.asktell), its inner loop on the rig's live signal
(``codesign adapt --live``, codesign.live), the index J measured on the rig
(told per episode; sent as ``j`` with each live sample).  The scenario
declares the rig controller's parameters in ``[rig.controller]``, each
with unit, start, min, max and a description (as the plant's variables
in ``[plant.variables]``, codesign.declared); they may be design variables
or adapted by the inner loop.  ``[rig] dt`` is the rig's sample period
(s; default 0.025).  ``[objective]`` gives ``sense`` and
``aggregate``: how the live adapter makes J of the samples' j over the
evaluation window (``mean``, as eq 24, or ``integral``, as eq 22).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ScenarioError
from .base import Case, LoopParts

__all__ = ["ExternalCase", "RigSetup", "AGGREGATES"]

AGGREGATES = ("mean", "integral")


@dataclass
class RigSetup:
    """The run-time setup of an external plant: the index's sense and
    aggregate, and the outputs the rig measures (SI, as declared)."""
    case = "external"
    mode = "rig"
    sense: str = "min"
    aggregate: str = "mean"
    outputs: tuple = ()


@dataclass
class _RigDraft:
    declared: dict = field(default_factory=dict)   # name -> Declaration of [rig.controller]
    typed: dict = field(default_factory=dict)      # name -> (where, typed value) of --set
    aggregate: str = "mean"


class RigController:
    """The rig controller's parameters as the inner loop sets them (the rig applies them)."""

    def __init__(self, values):
        self.initial = dict(values)
        self.params = dict(values)

    def reset(self):
        self.params = dict(self.initial)

    def set(self, name, value):
        self.params[name] = float(value)


@dataclass(frozen=True)
class MeasuredIndex:
    """J measured on the rig: no formula here; ``integral`` says how the
    samples' j make J over the evaluation window."""
    sense: str
    integral: bool
    MEASURED: tuple = ()


class ExternalCase(Case):
    name = "external"
    title = "an external plant's rig"
    tables = ("rig",)
    objective_keys = ("aggregate",)
    objective_title = "an external plant's measured index"
    foreign_hint = ("an external plant's controller runs on the rig: declare its parameters in [rig.controller] "
                    "(docs/lab.md)")
    foreign_objective_hint = "an external plant's J is measured on the rig: give sense (and aggregate)"

    def claims(self, data):
        plant = data.get("plant")
        return isinstance(plant, dict) and plant.get("external") is True

    def draft(self, reader):
        return _RigDraft()

    # -- schema --------------------------------------------------------------

    def read(self, draft, data, reader):
        rig = reader.guard(reader.section, data, "rig", ("controller", "dt")) or {}
        if "dt" in rig:  # the rig's sample period (the live protocol's step)
            reader.guard(reader.set_timing, "rig.dt", "dt", rig["dt"])
        controller = reader.guard(reader.section, rig, "controller", None, "rig.controller") or {}
        for name, table in controller.items():
            declaration = reader.guard(reader.declaration, f"rig.controller.{name}", name, table)
            if declaration is not None:
                draft.declared[name] = declaration
            else:
                reader.draft.broken_declarations.add(name)

    def read_objective_key(self, draft, reader, where, name, value):
        if value not in AGGREGATES:
            reader.errors.append(ScenarioError(reader.source, where, f"{value!r} is not one of {', '.join(AGGREGATES)}"))
        else:
            draft.aggregate = value

    def check_objective(self, draft, reader, objective):
        if "expression" in objective:
            reader.errors.append(ScenarioError(reader.source, "objective.expression", "an external plant's J is "
                                               "measured on the rig (told, or sent as j): give sense and aggregate "
                                               "instead"))
        if "sense" not in objective:
            reader.errors.append(ScenarioError(reader.source, "objective.sense", "missing: \"min\" or \"max\" (is a "
                                               "lower or a higher measured J better?)"))

    def set_value(self, draft, reader, where, name, value):
        if name not in draft.declared:
            return False
        draft.typed[name] = (where, reader.number(where, value))
        return True

    def known_names(self, draft):
        return list(draft.declared)

    def set_mode(self, draft, reader, where, mode):
        raise ScenarioError(reader.source, where, "flight modes are the BAT's; this scenario's plant is external")

    def adaptable(self, draft, reader, where, name):
        if name not in draft.declared:
            raise reader.unknown(where, name, draft.declared)
        return draft.declared[name].parameter_spec()

    def is_controller_parameter(self, draft, name):
        return name in draft.declared

    def default_window_start(self, draft, window_end):
        return 0.0

    def objective_label(self, draft, reader, has_expression):
        return "measured"

    # -- binding -------------------------------------------------------------

    def bind(self, draft, binder, desc):
        specs = {n: d.parameter_spec() for n, d in draft.declared.items()}
        values = {n: s.to_si(s.default) for n, s in specs.items()}
        for name, (where, value) in draft.typed.items():
            converted = binder.guard(binder.check_spec, where, specs[name], value)
            if converted is not None:
                values[name] = converted
        outputs = tuple(n for n, v in (desc.variables.items() if desc is not None else ()) if v.causality == "output")
        return RigSetup(binder.draft.sense or "min", draft.aggregate, outputs), specs, values

    def expression_scope(self, setup, controller):
        return set(), "nothing: an external plant's J is measured"

    def check_interface(self, scenario, binder, desc):
        pass  # the rig's interface is the live protocol: its declared outputs

    # -- episodes (live only: codesign steps no external plant) ------------------

    def plant_inputs(self, setup):
        return ()

    def plant_outputs(self, config, available):
        return tuple(config.control.outputs)

    def objective(self, config):
        return MeasuredIndex(config.control.sense, config.control.aggregate == "integral")

    def loop(self, plant, config):
        """The live adapter's parts: the parameters it sets; no control law
        and no index here (``index_of`` None: the rig sends j)."""
        controller = RigController(config.controller)
        return LoopParts(controller, lambda y, t: [], self.objective(config), None, (),
                         {n: i for i, n in enumerate(plant.output_names)})

    # -- results and exports ---------------------------------------------------

    def si_units(self, setup, desc, plant_spec):
        return {}

    def exported_tables(self, setup):
        return []

    def objective_details(self, setup):
        return {"aggregate": setup.aggregate}

    def index_description(self, setup):
        return f"J measured on the rig ({setup.aggregate} of j over the evaluation window live)"

    def index_label(self, setup):
        return "J (measured)"

    def setup_title(self, setup):
        return "external plant (a rig: its own controller)"

    def typed_setup(self, setup):
        return {}
