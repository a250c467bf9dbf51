"""Scenario files (TOML) -> validated, typed :class:`Scenario`.

Reading is two passes: the schema pass (:mod:`codesign.schema`: tables,
keys, types and bounds, no FMU) and the binding pass
(:mod:`codesign.binding`: every name the scenario uses against the FMU's
model description -- its interfaces, a binary for this platform, its
variables and units).  Every mistake raises one :class:`ScenarioError`
naming the file, the field and the reason, before anything runs; its
``errors`` lists them all.  The format is documented in docs/scenarios.md
and, for vendor FMUs and the generic controller, docs/vendor_fmus.md.
"""
from __future__ import annotations

import copy
import pathlib
from dataclasses import dataclass, field

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .binding import Binder
from .bundled import scenario_path
from .cases import case_of
from .declared import EXTERNAL
from .errors import ScenarioError
from .schema import BUNDLED_BAT, Reader
from .specs import AdapterSpec, DesignSpace, EpisodeConfig, ObjectiveSpec, OuterSpec, PlantSpec

__all__ = ["ScenarioError", "Scenario", "DesignSpace", "OuterSpec", "load_scenario", "default_scenario"]


@dataclass
class Scenario:
    """A validated scenario; parameter values are SI.

    control is the case's run-time setup (codesign.cases): the BAT's
    FlightSetup, or the generic controller's ControlSpec; objective names
    the index ("expression" for an expression objective)."""
    source: str
    name: str
    fmu: str
    dt: float
    duration: float
    trace_every: int
    window: tuple = (0.0, None)
    objective: str = "expression"
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    plant_units: dict = field(default_factory=dict)  # name -> (typed unit, factor to SI)
    adapter: AdapterSpec | None = None  # the inner loop, or None
    design: DesignSpace | None = None   # the outer loop's design variables, or None
    outer: OuterSpec | None = None
    text: str = ""          # the scenario file as read (stored with a study)
    overrides: dict = field(default_factory=dict)  # --mode and --set of load_scenario (stored with a study)
    plant_spec: PlantSpec | None = None  # interface, integrator, name map, units; None: plain
    control: object = None  # the case's setup (FlightSetup or ControlSpec)
    objective_spec: ObjectiveSpec | None = None  # an expression objective, or None
    controller_specs: dict = field(default_factory=dict)  # name -> ParameterSpec
    declared: object = None  # an external plant's declarations (codesign.declared.DeclaredPlant), or None

    @property
    def sense(self) -> str:
        if self.objective_spec is not None:
            return self.objective_spec.sense
        return self.control.sense if self.control is not None else "min"

    @property
    def mode(self) -> str:
        """The case's name for its setup (a BAT flight mode, or "generic")."""
        return self.control.mode

    def index_label(self) -> str:
        """What J is, for a person ("J (eq 22)", "J = integral(...)")."""
        if self.objective_spec is not None and self.objective_spec.integrand:
            return f"J = {self.objective_spec.text}"
        return case_of(self.control).index_label(self.control)

    def index_description(self) -> str:
        """J with its unit and sense, for a person."""
        better = "lower is better" if self.sense == "min" else "higher is better"
        if self.objective_spec is not None and self.objective_spec.integrand:
            return f"J = {self.objective_spec.text}; {better}"
        return f"{case_of(self.control).index_description(self.control)}; {better}"

    def case_title(self) -> str:
        """The case and its mode, for a person ("stationary flight")."""
        return case_of(self.control).setup_title(self.control)

    def typed_controller(self, values: dict) -> dict:
        """Controller parameter values (SI) as typed (degrees for angles)."""
        return {n: self.controller_specs[n].from_si(v) for n, v in values.items()}

    def controller_unit(self, name: str) -> str:
        return self.controller_specs[name].unit

    @property
    def external(self) -> bool:
        """An external plant (``[plant] external = true``): declared, not an FMU; no episode runs here."""
        return self.fmu == EXTERNAL

    def fmu_path(self) -> pathlib.Path:
        """The FMU's file; for an external plant the ScenarioError that says
        what to use instead (every command that simulates asks this first)."""
        if self.external:
            raise ScenarioError(self.source, "plant.external", "the plant is external, with no FMU to simulate: "
                                "drive its study with `codesign ask` and `codesign tell`, its inner loop with "
                                "`codesign adapt --live` (docs/lab.md)")
        if self.fmu == BUNDLED_BAT:
            from .fmubuild import build_fmu
            return build_fmu("bat")
        return pathlib.Path(self.fmu)

    def episode_config(self) -> EpisodeConfig:
        return EpisodeConfig(controller=dict(self.controller), control=copy.deepcopy(self.control), plant=dict(self.plant),
                             duration=self.duration, dt=self.dt, window=self.window, trace_every=self.trace_every,
                             adapter=self.adapter, plant_spec=self.plant_spec, objective_spec=self.objective_spec)

    def typed(self) -> dict:
        """The parameter values as a user types them (degrees for angles)."""
        out = {"plant": {}, "controller": self.typed_controller(self.controller)}
        for name, value in self.plant.items():
            factor = self.plant_units.get(name, ("", 1.0))[1]
            out["plant"][name] = [v / factor for v in value] if isinstance(value, list) else value / factor
        out.update(case_of(self.control).typed_setup(self.control))
        return out


def load_scenario(path=None, mode=None, assignments=(), text=None, fmu=None) -> Scenario:
    """Reads and validates a scenario file (None: the bundled BAT with
    nominal values), then applies --mode and --set NAME=VALUE overrides.

    ``path`` is a file, or the name of a bundled scenario (``"quick"``;
    ``codesign scenarios`` lists them; an existing file of that name wins).
    ``text`` replaces the file's content (a study resumed from its store
    reads the scenario as it was run); ``path`` still names it and anchors
    relative FMU paths.  ``fmu`` replaces the scenario's FMU (``--fmu``: a
    path relative to the working directory, or "bundled:bat"); everything
    is checked against the replacement.  Every mistake found is reported in
    one :class:`ScenarioError` (its ``errors`` lists them)."""
    if path is not None and text is None:
        path = scenario_path(path)  # a bundled name becomes its file, which anchors its relative FMU path
        try:
            text = path.read_bytes().decode("utf-8")  # TOML is UTF-8, whatever the locale
        except OSError as exc:
            raise ScenarioError(str(path), "", f"cannot be read ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            line = path.read_bytes()[:exc.start].count(b"\n") + 1
            raise ScenarioError(str(path), "", f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} on line "
                                f"{line}): save it as UTF-8") from None
    source = str(path) if path else "(defaults)"
    data = None
    if path is not None or text is not None:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(source, "", f"not valid TOML: {exc}") from None
    reader = Reader(source, data)
    if fmu is not None:
        reader.guard(reader.set_fmu, str(fmu), "--fmu", pathlib.Path.cwd())
    if mode is not None:
        reader.guard(reader.set_mode, "--mode", mode)
    for item in assignments:
        reader.guard(reader.assign, item)
    d = reader.draft
    scenario = Scenario(source, d.name, d.fmu, d.dt, d.duration, d.trace_every)
    Binder(reader).bind(scenario)
    if reader.errors:
        first, *more = reader.errors
        raise ScenarioError(first.source, first.field, first.reason, more)
    scenario.text = text or ""
    scenario.overrides = {"mode": mode, "assignments": list(assignments)}
    return scenario


def default_scenario(mode="stationary") -> Scenario:
    return load_scenario(None, mode=mode)
