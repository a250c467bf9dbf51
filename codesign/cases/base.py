"""The interface of a case: one kind of plant-and-controller setup.

A case owns the scenario tables of its controller (read in the schema
pass, checked against the FMU in the binding pass) and builds the closed
loop of an episode from its run-time setup (a picklable value in
:attr:`codesign.specs.EpisodeConfig.control`).  The core -- scenario
schema and binding, study, episode loop, store, export, report -- calls a
case only through :class:`Case` and :class:`LoopParts`.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Case", "LoopParts"]


@dataclass
class LoopParts:
    """What the episode loop needs from a case for one episode.

    controller : has ``reset()`` and ``set(name, value)`` (the adapted parameters)
    control : (y, t) -> the plant inputs, in ``input_names`` order
    objective : has ``sense`` ("min"/"max") and ``integral`` (eq 22 integrates, eq 24 averages)
    index_of : (y, u, t_end) -> J_inst of the step that ended at t_end
    input_names : the plant inputs, in order
    output_index : plant output name -> its position in y
    means : result key -> position in y of an output whose mean over the
        evaluation window is reported beside J
    expression_errors : an ArithmeticError or ValueError of the control or
        the index ends the episode as "failed" (expressions of a scenario)
    smooth_inputs : inputs that are smooth functions of time (a flow), whose
        derivatives a plant that interpolates its inputs is given every step
    input_derivatives : t -> the first and second time derivatives of the
        smooth inputs at t, input by input
    """
    controller: object
    control: Callable
    objective: object
    index_of: Callable
    input_names: tuple
    output_index: dict
    means: dict = field(default_factory=dict)
    expression_errors: bool = False
    smooth_inputs: tuple = ()
    input_derivatives: Callable | None = None

    def derivative_setter(self, plant):
        """t -> None giving ``plant`` the smooth inputs' derivatives at t, or
        None: no smooth inputs, or a plant that holds its inputs over a step
        (one without ``input_derivatives``, or whose FMU cannot interpolate)."""
        offer = getattr(plant, "input_derivatives", None)
        set_values = offer(self.smooth_inputs, 2) if self.smooth_inputs and offer is not None else None
        if set_values is None:
            return None
        derivatives = self.input_derivatives
        return lambda t: set_values(derivatives(t))


class Case(ABC):
    """One kind of plant-and-controller setup (the BAT's flight, the generic
    controller); docs/architecture.md, "Adding a case".  Cases are
    stateless: what a scenario gives them lives in their draft (schema pass)
    and their setup (binding pass, picklable, ``setup.case == name``)."""

    #: the name its run-time setup carries (``setup.case``)
    name = ""
    #: who owns its tables, for another case's error messages ("the BAT flight controller")
    title = ""
    #: the top-level scenario tables it reads
    tables: tuple = ()
    #: the keys of [objective] it reads besides window_start, window_end, expression and sense
    objective_keys: tuple = ()
    #: whose index its objective keys are, for another case's error messages
    objective_title = ""
    #: how to say a table of another case is not for this one
    foreign_hint = ""
    foreign_objective_hint = ""

    # -- schema pass (no FMU); mistakes go to the reader ---------------------

    @abstractmethod
    def claims(self, data: dict) -> bool:
        """Whether a scenario's TOML table selects this case."""

    @abstractmethod
    def draft(self, reader):
        """A fresh holder of the case's typed values."""

    @abstractmethod
    def read(self, draft, data: dict, reader) -> None:
        """Reads the case's tables from the scenario's TOML table."""

    @abstractmethod
    def read_objective_key(self, draft, reader, where: str, name: str, value) -> None:
        """One of the case's ``objective_keys`` in [objective]."""

    @abstractmethod
    def check_objective(self, draft, reader, objective: dict) -> None:
        """Checks [objective] as a whole once its keys are read."""

    @abstractmethod
    def set_value(self, draft, reader, where: str, name: str, value) -> bool:
        """A --set NAME=VALUE: True if ``name`` is one of the case's."""

    @abstractmethod
    def known_names(self, draft) -> list:
        """The names --set takes for the case."""

    def hint_names(self, draft, command_line: bool) -> list:
        """Names to suggest beside the FMU's for a misspelt plant name (by default the case's --set names)."""
        return self.known_names(draft)

    @abstractmethod
    def set_mode(self, draft, reader, where: str, mode) -> None:
        """--mode."""

    @abstractmethod
    def adaptable(self, draft, reader, where: str, name: str):
        """Checks that [inner.parameters] may adapt ``name``; returns its
        ParameterSpec when the typed bounds convert now, None when they
        convert once the FMU is known (then ``keep_adapted`` keeps them)."""

    def keep_adapted(self, draft, where: str, name: str, lo: float, hi: float, x0: float) -> None:
        """Typed bounds of an adapted parameter, converted in ``bind``."""
        raise TypeError(f"{self.name}: adaptable() converted every parameter")

    @abstractmethod
    def is_controller_parameter(self, draft, name: str) -> bool:
        """Whether a [design] name may be a controller parameter (else the FMU's)."""

    @abstractmethod
    def default_window_start(self, draft, window_end: float) -> float:
        """The evaluation window's start when the scenario gives none, s
        (below ``window_end``: a default that fits any episode)."""

    @abstractmethod
    def objective_label(self, draft, reader, has_expression: bool) -> str:
        """The index's name ("expression" for an expression objective)."""

    # -- binding pass (against the FMU); mistakes go to the binder -----------

    @abstractmethod
    def bind(self, draft, binder, desc):
        """(setup, controller ParameterSpecs by name, controller values SI),
        or None when it needs the FMU description ``desc`` and that could
        not be read.  Converted adapted bounds go to ``binder.adapted``."""

    @abstractmethod
    def expression_scope(self, setup, controller: dict) -> tuple:
        """(names an expression objective may use besides plant outputs,
        the wording of that scope for an error message)."""

    @abstractmethod
    def check_interface(self, scenario, binder, desc) -> None:
        """The inputs and outputs the controller needs, against the FMU."""

    # -- episodes ---------------------------------------------------------------

    @abstractmethod
    def plant_inputs(self, setup) -> tuple:
        """The plant inputs an episode drives, in order."""

    @abstractmethod
    def plant_outputs(self, config, available: Callable) -> tuple:
        """The outputs an episode reads; ``available(names)`` filters the
        ones the FMU has (for optional outputs such as a trace's)."""

    @abstractmethod
    def objective(self, config):
        """The episode's index (``sense``, ``integral``, ``MEASURED``, callable)."""

    @abstractmethod
    def loop(self, plant, config) -> LoopParts:
        """The closed loop of one episode on ``plant``."""

    # -- results and exports ---------------------------------------------------

    @abstractmethod
    def si_units(self, setup, desc, plant_spec) -> dict:
        """Controller parameters whose SI unit comes from the FMU: name -> unit."""

    @abstractmethod
    def exported_tables(self, setup) -> list:
        """(export kind, values SI, their ParameterSpecs) of the setup's own
        parameters besides the controller's (the BAT's flow)."""

    @abstractmethod
    def objective_details(self, setup) -> dict:
        """Facts of the case's index an export records (the BAT's weights)."""

    @abstractmethod
    def index_description(self, setup) -> str:
        """The case's own index with its equation and unit (no sense), for a person."""

    @abstractmethod
    def index_label(self, setup) -> str:
        """What the case's own index is, for a person."""

    @abstractmethod
    def setup_title(self, setup) -> str:
        """The setup for a person ("stationary flight")."""

    @abstractmethod
    def typed_setup(self, setup) -> dict:
        """The setup's own parameters as typed, by table (for summaries)."""
