"""The BAT's flight case: the flight controller of a flight mode (eqs 14-20,
Fig 9, eq 91), the flow perturbation (eqs 25-28) and the performance
indices (eqs 21-24) over the bundled BAT FMU or a vendor FMU that maps its
names to the BAT's.

Scenario tables: [flight] (mode, dt), [controller], [perturbation] and, in
[objective], kind and the weights k1-k3 (docs/scenarios.md).  It is the
case of a scenario without a [control] table.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ScenarioError
from ..expression import ExpressionObjective
from ..flight import FlightController, FlowPerturbation, PowerFactor, QualityOfFlight
from ..flight.parameters import (CONTROLLER_PARAMETERS, FLIGHT_MODES, OBJECTIVE_PARAMETERS, PERTURBATION_PARAMETERS,
                                 defaults_si)
from .base import Case, LoopParts

__all__ = ["FlightSetup", "BatFlight", "BAT_INPUTS", "TRACE_OUTPUTS", "OBJECTIVES", "DEFAULT_OBJECTIVE",
           "plant_outputs"]

BAT_INPUTS = ("u_center", "u_stbd", "u_port", "rudder", "v_wind_x", "v_wind_y", "v_wind_z")
TRACE_OUTPUTS = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "Theta", "Phi", "Psi", "L_t",
                 "theta_p", "phi_p", "alpha", "beta", "v_app", "power_factor", "tension", "tension_min")
OBJECTIVES = ("quality_of_flight", "power_factor")
START_TRANSIENT = 30.0  # s of the start-up left out of the index when the scenario sets no window
DEFAULT_OBJECTIVE = {"stationary": "quality_of_flight", "squarewave": "power_factor", "crosswind": "power_factor"}


@dataclass
class FlightSetup:
    """The run-time setup of a BAT flight episode (picklable), SI.

    mode : the flight mode (FLIGHT_MODES)
    perturbation : the flow perturbation's parameters (eqs 25-28)
    objective : "quality_of_flight" (eq 22), "power_factor" (eq 24) or
        "expression" (the scenario's expression objective)
    weights : k1, k2, k3 of eq 21
    """
    mode: str
    perturbation: dict = field(default_factory=dict)
    objective: str = "quality_of_flight"
    weights: tuple = (1.0, 1.0, 1.0)
    case = "bat_flight"

    @property
    def sense(self) -> str:
        return "min" if self.objective == "quality_of_flight" else "max"


def plant_outputs(extra=()):
    """The outputs a flight episode reads from the plant, controller's first."""
    names = list(FlightController.MEASURED)
    for n in (*QualityOfFlight.MEASURED, *PowerFactor.MEASURED, *extra):
        if n not in names:
            names.append(n)
    return tuple(names)


@dataclass
class _FlightDraft:
    mode: str = "stationary"
    objective: str | None = None
    weights: dict = field(default_factory=lambda: {k: s.default for k, s in OBJECTIVE_PARAMETERS.items()})
    controller: dict = field(default_factory=lambda: defaults_si(CONTROLLER_PARAMETERS))
    perturbation: dict = field(default_factory=lambda: defaults_si(PERTURBATION_PARAMETERS))


class BatFlight(Case):
    name = "bat_flight"
    title = "the BAT flight controller"
    tables = ("flight", "controller", "perturbation")
    objective_keys = ("kind", "k1", "k2", "k3")
    objective_title = "the BAT's indices (eqs 21-24)"
    foreign_hint = "the BAT flight controller reads [flight], [controller] and [perturbation]"
    foreign_objective_hint = "the BAT's objective is kind = quality_of_flight or power_factor, or an expression"

    def claims(self, data):
        return "control" not in data

    def draft(self, reader):
        return _FlightDraft()

    # -- schema --------------------------------------------------------------

    def read(self, draft, data, reader):
        flight = reader.guard(reader.section, data, "flight", {"mode", "dt"}) or {}
        if "mode" in flight:
            reader.guard(self.set_mode, draft, reader, "flight.mode", flight["mode"])
        if "dt" in flight:
            reader.guard(reader.set_timing, "flight.dt", "dt", flight["dt"])
        for name, value in (reader.guard(reader.section, data, "controller", None) or {}).items():
            reader.guard(self.set_controller, draft, reader, f"controller.{name}", name, value)
        for name, value in (reader.guard(reader.section, data, "perturbation", None) or {}).items():
            reader.guard(self.set_perturbation, draft, reader, f"perturbation.{name}", name, value)

    def read_objective_key(self, draft, reader, where, name, value):
        if name == "kind":
            if value in OBJECTIVES:
                draft.objective = value
            else:
                reader.errors.append(ScenarioError(reader.source, where,
                                                   f"{value!r} is not one of {', '.join(OBJECTIVES)}"))
        else:
            reader.guard(self.set_weight, draft, reader, where, name, value)

    def check_objective(self, draft, reader, objective: dict):
        if "kind" in objective and "expression" in objective:
            reader.errors.append(ScenarioError(reader.source, "objective.expression",
                                               "give either kind or expression, not both"))

    def set_controller(self, draft, reader, where, name, value):
        spec = CONTROLLER_PARAMETERS.get(name)
        if spec is None:
            raise reader.unknown(where, name, CONTROLLER_PARAMETERS)
        draft.controller[name] = spec.checked_si(reader.source, where, reader.number(where, value))

    def set_perturbation(self, draft, reader, where, name, value):
        spec = PERTURBATION_PARAMETERS.get(name)
        if spec is None:
            raise reader.unknown(where, name, PERTURBATION_PARAMETERS)
        draft.perturbation[name] = spec.checked_si(reader.source, where, reader.number(where, value))

    def set_weight(self, draft, reader, where, name, value):
        OBJECTIVE_PARAMETERS[name].checked_si(reader.source, where, reader.number(where, value))
        draft.weights[name] = float(value)

    def set_value(self, draft, reader, where, name, value):
        for table, setter in ((CONTROLLER_PARAMETERS, self.set_controller),
                              (PERTURBATION_PARAMETERS, self.set_perturbation),
                              (OBJECTIVE_PARAMETERS, self.set_weight)):
            if name in table:
                setter(draft, reader, where, name, value)
                return True
        return False

    def known_names(self, draft):
        return [*CONTROLLER_PARAMETERS, *PERTURBATION_PARAMETERS, *OBJECTIVE_PARAMETERS]

    def hint_names(self, draft, command_line):
        return self.known_names(draft) if command_line else []

    def set_mode(self, draft, reader, where, mode):
        if mode not in FLIGHT_MODES:
            raise ScenarioError(reader.source, where, f"{mode!r} is not one of {', '.join(FLIGHT_MODES)}")
        draft.mode = mode

    def adaptable(self, draft, reader, where, name):
        spec = CONTROLLER_PARAMETERS.get(name)
        if spec is None:
            raise reader.unknown(where, name, CONTROLLER_PARAMETERS)
        if name not in FlightController.ADAPTABLE:
            raise ScenarioError(reader.source, where, f"cannot change during a run; adaptable: "
                                f"{', '.join(FlightController.ADAPTABLE)}")
        return spec

    def is_controller_parameter(self, draft, name):
        return name in CONTROLLER_PARAMETERS

    def default_window_start(self, draft, window_end):
        # the BAT's start-up transient (30 s) is left out of the index; a short
        # episode (``codesign episode --duration 20``) leaves out its first third
        return min(START_TRANSIENT, window_end / 3.0)

    def objective_label(self, draft, reader, has_expression):
        if has_expression:
            return "expression"
        return draft.objective or DEFAULT_OBJECTIVE[draft.mode]

    # -- binding -------------------------------------------------------------

    def bind(self, draft, binder, desc):
        label = self.objective_label(draft, binder, binder.has_expression)
        w = draft.weights
        setup = FlightSetup(draft.mode, dict(draft.perturbation), label, (w["k1"], w["k2"], w["k3"]))
        return setup, dict(CONTROLLER_PARAMETERS), dict(draft.controller)

    def expression_scope(self, setup, controller):
        return set(), "plant outputs (with the BAT flight controller)"

    def check_interface(self, scenario, binder, desc):
        """The flight controller needs BAT_INPUTS and the outputs it and the
        index read (a vendor BAT maps its own names to them)."""
        extra = scenario.objective_spec.names if scenario.objective_spec is not None else ()
        problems = []
        for role, names in (("input", BAT_INPUTS), ("output", plant_outputs(extra))):
            for name in names:
                if name in binder.broken_map:
                    continue
                try:
                    binder.plant_ref(desc, "plant.fmu", name, role)
                except ScenarioError as exc:
                    problems.append(f"{role} {name}" + ("" if "unknown name" in exc.reason or "mapped to" in
                                                         exc.reason else f" ({exc.reason})"))
        if problems:
            raise ScenarioError(binder.source, "plant.fmu", f"{desc.path}: the BAT flight controller needs "
                                f"{', '.join(problems)}, which this FMU lacks; map the FMU's names to them in "
                                "[plant.map], or drive it with a generic [control] (docs/vendor_fmus.md)")

    # -- episodes --------------------------------------------------------------

    def plant_inputs(self, setup):
        return BAT_INPUTS

    def plant_outputs(self, config, available):
        extra = ()
        if config.trace_every:
            extra = TRACE_OUTPUTS if config.plant_spec is None else available(TRACE_OUTPUTS)
        if config.objective_spec is not None:
            extra = (*extra, *config.objective_spec.names)
        guard = tuple(g[0] for g in config.adapter.guard) if config.adapter is not None else ()
        return plant_outputs((*extra, *guard))

    def objective(self, config):
        setup = config.control
        if setup.objective == "quality_of_flight":
            return QualityOfFlight(*setup.weights)
        if setup.objective == "power_factor":
            return PowerFactor()
        if setup.objective == "expression" and config.objective_spec is not None:
            return ExpressionObjective(config.objective_spec)
        raise ValueError(f"unknown objective {setup.objective!r}: expected quality_of_flight, power_factor or "
                         "expression (with an objective_spec)")

    def loop(self, plant, config):
        names = plant.output_names
        index = {n: names.index(n) for n in names}
        controller = FlightController(config.control.mode, config.controller, config.dt)
        perturbation = FlowPerturbation(config.control.perturbation)
        objective = self.objective(config)
        ic = [index[n] for n in FlightController.MEASURED]
        io = [index[n] for n in objective.MEASURED]

        def control(y, t):
            return controller(*[y[i] for i in ic]) + perturbation(t)

        def index_of(y, u, t_end):
            return objective(*[y[i] for i in io])

        # a scenario's expression may divide by zero or overflow: a failed episode with its reason
        # the flow of eqs 26-28 is smooth in time: a plant that interpolates it sees no jump at each step
        return LoopParts(controller, control, objective, index_of, BAT_INPUTS, index,
                         means={"power_factor_mean": index["power_factor"]},
                         expression_errors=isinstance(objective, ExpressionObjective),
                         smooth_inputs=BAT_INPUTS[4:], input_derivatives=perturbation.derivatives)

    def si_units(self, setup, desc, plant_spec):
        return {}  # the flight controller's parameters are typed in fixed units (CONTROLLER_PARAMETERS)

    def exported_tables(self, setup):
        """(export kind, values SI, their specs) of the setup's own parameters."""
        return [("flow", setup.perturbation, PERTURBATION_PARAMETERS)]

    def objective_details(self, setup):
        return {"weights": dict(zip(("k1", "k2", "k3"), setup.weights))}

    def index_description(self, setup):
        return {"quality_of_flight": "J = quality of flight (eq 22) in s",
                "power_factor": "J = mean power factor (eq 24), dimensionless"}[setup.objective]

    def index_label(self, setup):
        return "J (eq 22)" if setup.objective == "quality_of_flight" else "mean power factor (eq 24)"

    def setup_title(self, setup):
        return f"{setup.mode} flight"

    def typed_setup(self, setup):
        return {"perturbation": {n: PERTURBATION_PARAMETERS[n].from_si(v) for n, v in setup.perturbation.items()}}
