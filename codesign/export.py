"""The optimised design of a finished study, out to modelling tools
(`codesign export RUN_DIR --format ...`, docs/exports.md).

Data flow: RUN_DIR/result.json (the best plant and controller) + the
scenario as run (RUN_DIR/study.sqlite) + the FMU's model description ->
:class:`Export` (one :class:`Entry` per parameter, the objective, the
provenance) -> optionally scaled by the dynamic-similarity laws of
codesign.similarity -> one writer per format:

- ``ssv``: an SSP 1.0 parameter set of the FMU's parameters with their units
  declared; controller (and the case's own, the BAT's flow) parameters as parameter sets inside
  annotations, the objective and provenance as annotations;
- ``ssp``: a zip with SystemStructure.ssd binding that .ssv to the FMU,
  both under resources/;
- ``json``, ``csv``, ``mat`` (scipy.io.savemat: one struct per kind, for
  Simulink) and ``modelica`` (a modifier of the FMU's model, the
  controller (and flow) parameters as records).

Start values inside the FMU are never edited: FMI does not allow it, the
parameter set carries the changes.  Plant parameters are exported by the
FMU's own variable names with values in the FMU's declared units (a
scenario's ``[plant.map]`` names and typed units are translated back: the
FMU receives exactly these values), each with the scenario's name beside
it; FMI 3.0 array elements (``A[2,1]``) are kept as elements where the
format can hold them (JSON, CSV), assembled into whole arrays where it sets
whole variables (MAT, Modelica) and refused by SSP 1.0, which binds scalar
variables only.  Controller and flow parameters are SI (angles in radians).
"""
from __future__ import annotations

import csv
import datetime
import hashlib
import io
import json
import logging
import math
import os
import pathlib
import re
import zipfile
from dataclasses import asdict, dataclass, field

from . import __version__
from .cases import case_of
from .declared import EXTERNAL, declared_info
from .episode import make_objective
from .errors import CodesignError
from .rundir import RESULT_NAME, file_sha256, load_run
from .store import Store
from .units import BASE, parse_unit

__all__ = ["FORMATS", "ExportError", "Entry", "Export", "collect", "write", "export_run", "check_format",
           "read_ssv", "simulate_ssp", "modelica_unit"]

log = logging.getLogger(__name__)

FORMATS = ("ssv", "ssp", "json", "csv", "mat", "modelica")
EXTENSIONS = {"ssv": ".ssv", "ssp": ".ssp", "json": ".json", "csv": ".csv", "mat": ".mat", "modelica": ".mo"}
#: the formats that need an FMU's variables, and why
FMU_FORMATS = {"ssv": "an SSP parameter set binds the FMU's variables by name",
               "ssp": "an SSP archive holds the FMU itself",
               "modelica": "a Modelica modifier modifies the FMU's model"}
KINDS = ("plant", "controller")  # and the case's own (codesign.cases: the BAT's "flow")

NS = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "cd": "urn:codesign:export:1"}
ANNOTATION_PREFIX = "org.codesign."  # + a kind, "objective" or "provenance": an ssc:Annotation's type


class ExportError(CodesignError, ValueError):
    """A run directory that cannot be exported (the message says why)."""


@dataclass
class Entry:
    """One exported parameter.  ``name`` is, for a plant parameter, the
    FMU's variable (or FMI 3.0 array element, ``A[2,1]``) and ``value`` is
    in the FMU's declared ``unit``, the value the FMU receives; controller
    and flow values are SI.  ``typed_value`` is as the scenario types it, in
    ``typed_unit`` (a ``[plant.map]`` unit; degrees for angles).
    ``codesign_name``: the scenario's name (a ``[plant.map]`` key, or the
    FMU's name when unmapped).  ``array`` and ``index``: the array and the
    1-based indices of an element.  ``origin``: optimised (outer loop),
    adapted (inner loop), refined (adapted, then a grid neighbour that flew
    better: outer.refine), scenario (set in the scenario file), default (the
    FMU's start value or codesign's default).  With --scale: ``law`` and
    ``factor`` (value = run value * factor)."""
    name: str
    kind: str
    value: float
    unit: str
    typed_value: float
    typed_unit: str
    origin: str
    description: str = ""
    law: str | None = None
    factor: float | None = None
    codesign_name: str = ""
    array: str | None = None
    index: list | None = None
    base_unit: dict = field(default_factory=dict, repr=False)  # SI exponents of unit (None: unknown)
    value_type: str = "Real"  # Real, Integer, Boolean or Enumeration (the SSV element); value an int or a bool
    unit_factor: float = field(default=1.0, repr=False)  # SI = unit_factor * value + unit_offset
    unit_offset: float = field(default=0.0, repr=False)
    enumeration: tuple | None = field(default=None, repr=False)  # (declared type, item name) of an Enumeration


_HIDDEN = ("base_unit", "unit_factor", "unit_offset", "enumeration")  # not written to JSON


@dataclass
class Export:
    name: str
    model_name: str
    fmu_path: pathlib.Path
    fmu_info: object
    entries: list
    objective: dict
    provenance: dict
    scale: float | None = None
    warnings: list = field(default_factory=list)
    arrays: dict = field(default_factory=dict)  # FMI 3.0 array -> {"shape", "start" (FMU units) or None}
    kinds: tuple = KINDS  # the kinds of parameter exported: plant, controller and the case's own
    external: bool = False  # an external plant's (declared, no FMU): the formats that bind an FMU are refused

    @property
    def parameter_sets(self) -> tuple:
        """The kinds written as parameter sets of their own (all but the plant's)."""
        return self.kinds[1:]

    def of(self, kind) -> list:
        return [e for e in self.entries if e.kind == kind]

    def values(self, kind) -> dict:
        return {e.name: e.value for e in self.of(kind)}


# -- collecting ----------------------------------------------------------------

def _load_run(run_dir: pathlib.Path):
    """(result.json, the scenario as run, the study's FMU) of a finished
    study; the FMU (the study's own, a --fmu replacement, or the bundled BAT
    where result.json or a build now has it) is checked against the sha256
    it ran with (codesign.rundir)."""
    if not run_dir.is_dir():
        raise ExportError(f"{run_dir}: no such run directory")
    if not (run_dir / RESULT_NAME).is_file():
        Store(run_dir).close()  # no study, or not a store: say that rather than "not finished"
        raise ExportError(f"{run_dir}: no {RESULT_NAME}: the study has not finished (continue it with "
                          f"`codesign resume {run_dir}`)")
    with load_run(run_dir) as run:
        result = run.result
        if not result.get("best"):
            raise ExportError(f"{run_dir}: the study has no best design to export (status {result.get('status')}: "
                              f"{result.get('reason', '')})")
        if run.scenario is None:
            raise run.scenario_error
        if run.fmu_path is None and not run.scenario.external:
            raise ExportError(f"{run_dir}: {run.fmu_problem}: its values would not belong to that FMU")
    return result, run.scenario, run.fmu_path


def _unit_base(unit, fmu_units):
    if not unit:
        return {}
    if unit in fmu_units:
        return dict(fmu_units[unit]["base"])
    try:
        return parse_unit(unit)
    except ValueError:
        return None


def _unit_decl(unit, fmu_units):
    """(SI base-unit exponents or None, factor, offset) of a unit: the FMU's
    definition (SI = factor * value + offset), else the unit string parsed."""
    base = _unit_base(unit, fmu_units)
    d = fmu_units.get(unit) if unit else None
    if d is None:
        return base, 1.0, 0.0
    factor = d.get("factor")
    return base, 1.0 if factor is None else float(factor), float(d.get("offset") or 0.0)


_VALUE_TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Boolean": "Boolean",
                **{t: "Integer" for t in ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
                                          "UInt64")}}
_FLOAT_TYPES = ("Real", "Float64", "Float32")
_SETTABLE_TYPES = (*_VALUE_TYPES, "Enumeration")  # the plant parameters a study sets (codesign.plant)


def _discrete_entry_value(value_type, value):
    """An Integer, Boolean or Enumeration parameter's value as its type (as codesign.plant sets it)."""
    return bool(value) if value_type == "Boolean" else int(round(float(value)))


def _enumeration_item(desc, var, value) -> tuple:
    """(the declared type's name, the item's name) of an Enumeration variable's value."""
    md_var = next(v for v in desc.model_description.modelVariables if v.name == var.name)
    enumeration = md_var.declaredType
    names = [it.name for it in getattr(enumeration, "items", ()) if int(it.value) == value]
    return getattr(enumeration, "name", None), names[0] if names else None


def _si_unit(spec):
    return "rad" if spec.unit == "deg" else spec.unit


def _describe(run_dir, fmu_path):
    from .errors import FMUError
    from .modeldesc import describe_fmu

    try:
        return describe_fmu(fmu_path)
    except FMUError as exc:
        raise ExportError(f"{run_dir}: {exc}") from None


def _element_index(info, flat) -> list:
    import numpy as np

    return [int(i) + 1 for i in np.unravel_index(flat, info.shape)]


def _plant_entries(run_dir, fmu_path, desc, info, scenario, best, scale, arrays) -> list:
    """The plant parameters by the FMU's names, in its units: the
    scenario's values with the optimum over them (codesign names and typed
    units of [plant.map] resolved as plant.FMUPlant resolves them; a whole
    FMI 3.0 array becomes one entry per element, later values overriding
    earlier ones as they do when the plant is set); with ``scale`` every
    other settable parameter too, at the FMU's start value."""
    from .errors import FMUError
    from .modeldesc import VariableRef

    spec = scenario.plant_spec
    name_map = dict(spec.name_map) if spec is not None else {}
    typed_units = dict(spec.units) if spec is not None else {}
    codesign_of = {}
    for key, target in name_map.items():
        codesign_of.setdefault(target, key)
    plant = dict(scenario.plant)
    plant.update(best.get("plant_si", {}))
    optimised = set(best.get("plant_si", {}))
    found = {}  # FMU (element) name -> Entry

    def entry(ref, q, codesign_name, origin, fmu_value=None):
        var = ref.info
        unit = var.unit or ""
        base, factor, offset = _unit_decl(unit, info.units)
        element = ref.index is not None
        if element:
            arrays.setdefault(var.name, {"shape": tuple(var.shape), "start": var.start_values, "unit": unit})
        value = float(ref.unit.to_fmu(q) if fmu_value is None else fmu_value)
        typed, value_type, enumeration = float(ref.unit.from_internal(q)), "Real", None
        if var.type not in _FLOAT_TYPES:  # Integer, Boolean or Enumeration: the value as its type
            value_type = _VALUE_TYPES.get(var.type, var.type)
            value = typed = _discrete_entry_value(value_type, value)
            if value_type == "Enumeration":
                enumeration = _enumeration_item(desc, var, value)
        found[ref.fmu_name] = Entry(
            ref.fmu_name, "plant", value, unit, typed, ref.unit.name,
            origin, var.description, codesign_name=codesign_name, array=var.name if element else None,
            index=_element_index(var, ref.index) if element else None, base_unit=base, value_type=value_type,
            unit_factor=factor, unit_offset=offset, enumeration=enumeration)

    for name, value in plant.items():
        target = name_map.get(name)
        shown = f"{name} (FMU variable {target})" if target and target != name else name
        try:
            ref = desc.resolve(name, target, typed_units.get(name))
        except FMUError as exc:
            reason = str(exc).replace(f"{fmu_path}: ", "")
            raise ExportError(f"{run_dir}: plant parameter {shown}: {reason} ({fmu_path})") from None
        var = ref.info
        if var.causality != "parameter" or var.variability not in ("fixed", "tunable") or \
                var.type not in _SETTABLE_TYPES:
            raise ExportError(f"{run_dir}: plant parameter {shown}: a {var.variability} {var.causality} of type "
                              f"{var.type}, not a settable floating-point, integer, boolean or enumeration "
                              f"parameter ({fmu_path})")
        origin = "optimised" if name in optimised else "scenario"
        if ref.scalar:
            entry(ref, float(value), name, origin)
            continue
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if len(values) != var.size:
            raise ExportError(f"{run_dir}: plant parameter {shown}: the array {var.name} has {var.size} elements, "
                              f"the run gives {len(values)} values ({fmu_path})")
        for i, q in enumerate(values):
            entry(VariableRef(name, var, i, ref.unit), float(q), name, origin)

    if scale is not None:  # every settable parameter, at the FMU's start value where the run did not set it
        for v in info.parameters:
            if not v.settable:
                continue
            var = desc.variables.get(v.name)
            if var is not None and var.shape:
                ref = desc.resolve(v.name)
                if var.start_values is None or var.type not in _FLOAT_TYPES:
                    if not any(e.array == v.name for e in found.values()):
                        log.warning("%s: %s is an array without numeric start values; left out of the export",
                                    fmu_path, v.name)
                    continue
                for i, f in enumerate(var.start_values):
                    el = VariableRef(v.name, var, i, ref.unit)
                    if el.fmu_name not in found:
                        entry(el, el.unit.from_fmu(f), codesign_of.get(el.fmu_name, el.fmu_name), "default", f)
                continue
            if v.name in found:
                continue
            value_type = _VALUE_TYPES.get(v.type)
            if value_type is None:
                log.warning("%s: %s is a %s parameter; left out of the export", fmu_path, v.name, v.type)
                continue
            if not isinstance(v.start, (int, float)):
                log.warning("%s: %s has no numeric start value; left out of the export", fmu_path, v.name)
                continue
            if value_type == "Real" and var is not None:
                ref = desc.resolve(v.name)
                entry(ref, ref.unit.from_fmu(float(v.start)), codesign_of.get(v.name, v.name), "default",
                      float(v.start))
                continue
            unit = v.unit or ""
            base, factor, offset = _unit_decl(unit, info.units)
            found[v.name] = Entry(v.name, "plant", float(v.start), unit, float(v.start), unit, "default",
                                  v.description, codesign_name=codesign_of.get(v.name, v.name), base_unit=base,
                                  value_type=value_type, unit_factor=factor, unit_offset=offset)
    order = {name: i for i, name in enumerate(desc.variables)}
    return sorted(found.values(), key=lambda e: (order.get(e.array or e.name, len(order)), e.index or []))


def _controller_units(desc, scenario) -> dict:
    """Controller parameters typed in a measurement's unit that converts (a
    generic set-point typed in mm): name -> the unit of its SI value."""
    return case_of(scenario.control).si_units(scenario.control, desc, scenario.plant_spec)


def collect(run_dir, scale=None, laws="dissertation") -> Export:
    """Everything an export holds, from a finished study's run directory;
    with ``scale`` the dynamic-similarity laws ``laws`` ("dissertation" or
    "froude", codesign.similarity) applied (every FMU parameter is then
    exported, since the lab-scale defaults of the FMU are not those of
    another scale)."""
    from .fmuinfo import read_fmu_info
    from .similarity import TIME_LAW, SimilarityError, check_scalable, law_for

    run_dir = pathlib.Path(run_dir)
    result, scenario, fmu_path = _load_run(run_dir)
    best = result["best"]
    if scenario.external:  # the declarations stand for the model description
        if scale is not None:
            raise ExportError(f"{run_dir}: --scale: the plant is external (no FMU): the similarity laws of "
                              "dissertation section 2.4 scale the bundled BAT's parameters; export without --scale")
        fmu_path, desc = pathlib.Path(EXTERNAL), scenario.declared
        info = declared_info(desc, scenario.name)
    else:
        info = read_fmu_info(fmu_path)
        desc = _describe(run_dir, fmu_path)
    arrays = {}
    entries = _plant_entries(run_dir, fmu_path, desc, info, scenario, best, scale, arrays)

    # controller: every parameter as run, the optimum (adapted by the inner loop or a design variable) over them
    controller = dict(scenario.controller)
    controller.update(best.get("controller_si", {}))
    # the study kept the nominal controller (it beat the adapted one at the optimal plant): not adapted values
    adapted = set(scenario.adapter.names) if scenario.adapter and best.get("controller_source") != "nominal" else set()
    design_controller = {n for n, k in zip(scenario.design.names, scenario.design.kinds) if k == "controller"} \
        if scenario.design else set()
    si_units = _controller_units(desc, scenario)
    for kind, values, specs in (("controller", controller, scenario.controller_specs),
                                *case_of(scenario.control).exported_tables(scenario.control)):
        for name, value in values.items():
            spec = specs.get(name)
            if name in adapted and kind == "controller":
                origin = "refined" if best.get("controller_source") == "refined" else "adapted"
            elif name in design_controller and kind == "controller":
                origin = "optimised"
            elif spec is not None and math.isclose(value, spec.to_si(spec.default), rel_tol=1e-12, abs_tol=0.0):
                origin = "default"
            else:
                origin = "scenario"
            if spec is None:
                unit = ""
            elif spec.factor != 1.0 and spec.unit != "deg" and name in si_units:
                unit = si_units[name]  # typed in a converted unit (mm): the value is SI (m)
            else:
                unit = _si_unit(spec)
            base, factor, offset = _unit_decl(unit, info.units)
            entries.append(Entry(name, kind, float(value), unit, spec.from_si(value) if spec else float(value),
                                 spec.unit if spec else "", origin, spec.description if spec else "",
                                 codesign_name=name, base_unit=base, unit_factor=factor, unit_offset=offset))

    objective = _objective(result, scenario)
    L = None
    if scale is not None:
        L = float(scale)

        def law_name(e):  # a mapped plant parameter by the scenario's name (a vendor BAT's body.xcm is x_cm)
            if e.kind == "plant" and law_for(e.kind, e.codesign_name, laws) is not None:
                return e.codesign_name
            return e.name

        try:
            check_scalable([(e.kind, law_name(e)) for e in entries] +
                           [("objective", k) for k in objective.get("weights", ())], L, laws)
        except SimilarityError as exc:
            if info.model_name != "BAT" and "no similarity law" in str(exc):
                raise SimilarityError(
                    f"{exc}.  --scale applies the dynamic-similarity laws of dissertation section 2.4, defined "
                    f"for the bundled BAT's parameters only; {fmu_path.name} (model {info.model_name or '?'}) "
                    f"is not the BAT: export without --scale") from None
            raise
        for e in entries:
            law = law_for(e.kind, law_name(e), laws)
            if e.value_type != "Real" and law.exponent != 0:
                raise ExportError(f"{run_dir}: plant parameter {e.name} is {e.value_type}: its law {law.text} "
                                  f"cannot scale it to L = {L:g}")
            if e.unit_offset and law.exponent != 0:
                raise ExportError(f"{run_dir}: plant parameter {e.name} is in {e.unit}, a unit with an offset: "
                                  f"its law {law.text} cannot scale it to L = {L:g}")
            e.factor = law.factor(L)
            e.law = f"{law.text} ({law.source})"
            if e.value_type == "Real":  # the others have exponent 0: they stay as their type
                e.value *= e.factor
                e.typed_value *= e.factor
        f = TIME_LAW.factor(L)
        objective["scaled_times"] = {"dt": objective["dt"] * f, "duration": None, "window": None}
        if objective["episode"]:
            objective["scaled_times"].update(duration=objective["episode"]["duration"] * f,
                                             window=[w * f for w in objective["episode"]["window"]])
        if laws == "froude" and objective["value"] is not None:
            integral = objective["unit"] == "s"
            objective["expected_value"] = objective["value"] * (f if integral else 1.0)
            objective["scale_note"] = (f"value: measured at the run's scale; expected_value: at L = {L:g} under "
                                       "Froude similarity, with dt, the episode and its window scaled by L^(1/2) "
                                       "(scaled_times)")
        else:
            objective["scale_note"] = (f"value: measured at the run's scale.  The dissertation's controller rules 3 "
                                       f"and 4 do not keep this closed loop similar: no objective is predicted at "
                                       f"L = {L:g} (--laws froude does; docs/exports.md)")
    warnings = []
    for e in entries:
        var = desc.variables.get(e.array or e.name) if e.kind == "plant" else None
        if var is None:
            continue
        lo, hi = var.min, var.max
        if (lo is not None and e.value < lo) or (hi is not None and e.value > hi):
            label = e.name if e.codesign_name in ("", e.name) else f"{e.name} ({e.codesign_name})"
            warnings.append(f"{label} = {e.value:g} {e.unit} is outside the FMU's declared range "
                            f"[{'' if lo is None else f'{lo:g}'}, {'' if hi is None else f'{hi:g}'}]: "
                            "a tool that checks ranges will refuse it")
    text = scenario.text or ""
    spec = scenario.plant_spec
    provenance = {
        "study": result.get("name", scenario.name), "run_dir": str(run_dir.resolve()),
        "scenario": result.get("scenario", scenario.source),
        "scenario_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "overrides": getattr(scenario, "overrides", None) or None,
        "fmu": str(fmu_path), "fmu_sha256": result.get("fmu_sha256") or (
            None if scenario.external else file_sha256(fmu_path)),
        "model_name": info.model_name, "fmi_version": info.fmi_version, "study_status": result.get("status"),
        "study_finished": result.get("finished"), "study_codesign_version": result.get("codesign_version"),
        "seed": result.get("seed"), "strategy": result.get("strategy"),
        "name_map": (dict(spec.name_map) or None) if spec is not None else None,
        "typed_units": (dict(spec.units) or None) if spec is not None else None,
        "exported": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "codesign_version": __version__, "scale": L, "laws": laws if L is not None else None,
    }
    kinds = (*KINDS, *(kind for kind, _, _ in case_of(scenario.control).exported_tables(scenario.control)))
    return Export(result.get("name", scenario.name), info.model_name or "Model", fmu_path, info, entries, objective,
                  provenance, L, warnings, arrays, kinds, scenario.external)


def _objective(result, scenario) -> dict:
    best = result["best"]
    integral = make_objective(scenario.episode_config()).integral
    episode = best.get("objective_episode")
    if episode is not None:
        row = ("optimal plant, nominal controller" if best.get("controller_source") == "nominal"  # kept: it won
               else "optimal system")
        how = f"fixed-parameter episode at these values (the '{row}' row of the Table 16 comparison)"
    elif best.get("objective") is not None:
        how = "the adaptive confirmation episode"
    else:
        how = "none: the study reports no objective at this design"
    return {"kind": scenario.objective, "sense": scenario.sense, "value": best.get("objective"),
            "unit": "s" if integral else "1", "episode": episode, "measured_by": how, "mode": scenario.mode,
            "dt": scenario.dt, **case_of(scenario.control).objective_details(scenario.control),
            "predicted": best.get("predicted_J"), "confirm": best.get("confirm")}


# -- writers -------------------------------------------------------------------

def _num(x) -> str:
    return repr(float(x))


def _value_text(x) -> str:
    """A value as text: a float as _num, an int as an integer, a bool as true or false."""
    if isinstance(x, bool):
        return "true" if x else "false"
    return str(x) if isinstance(x, int) else _num(x)


def _xs_double(x) -> str:
    """A float in the XML Schema lexical form (INF, -INF, NaN for the non-finite)."""
    x = float(x)
    if math.isfinite(x):
        return repr(x)
    return "NaN" if math.isnan(x) else ("INF" if x > 0 else "-INF")


def _json_safe(obj):
    """JSON has no infinities: non-finite floats (a generic loop's default
    output limits, -inf and inf) are written as the strings "inf", "-inf",
    "nan" (``float()`` reads them back)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def _slug(name):
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(name)).strip("-") or "export"


def _scale_suffix(export):
    if export.scale is None:
        return ""
    return f"_L{export.scale:g}" + ("_froude" if export.provenance.get("laws") == "froude" else "")


def default_path(export: Export, fmt: str, run_dir) -> pathlib.Path:
    suffix = _scale_suffix(export)
    return pathlib.Path(run_dir) / f"{_slug(export.name)}{suffix}{EXTENSIONS[fmt]}"


def export_run(run_dir, fmt, out=None, scale=None, laws="dissertation", warn=None) -> pathlib.Path:
    """Writes one export of the study in ``run_dir``; returns its path.
    ``out``: a file, or a folder (an existing one, or a path ending in /;
    default: ``run_dir``).  ``warn``: called with each warning (default:
    logged)."""
    if fmt not in FORMATS:
        raise ExportError(f"--format {fmt}: expected one of {', '.join(FORMATS)}")
    export = collect(run_dir, scale=scale, laws=laws)
    if out is None:
        path = default_path(export, fmt, run_dir)
    else:
        path = pathlib.Path(out)
        if path.is_dir() or str(out).endswith(("/", os.sep)):
            path = default_path(export, fmt, path)
    check_format(export, fmt, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write(export, fmt, path)
    for w in dict.fromkeys(export.warnings):  # once each, however many files of the format said it
        (warn or log.warning)(w)
    return path


def check_format(export: Export, fmt: str, path) -> None:
    """Raises ExportError when the format cannot hold the export: an FMI
    3.0 array element in an SSP parameter set (SSP 1.0 binds scalar
    variables by name), a MAT or Modelica file (which set whole arrays) of
    an array whose other elements have no start values; for an external
    plant, the formats that bind an FMU (SSV, SSP, Modelica)."""
    if export.external and fmt in FMU_FORMATS:
        raise ExportError(f"{path}: --format {fmt}: the plant is external (no FMU): {FMU_FORMATS[fmt]}; export it "
                          "with --format json, csv or mat")
    if fmt in ("ssv", "ssp"):
        for e in export.of("plant"):
            if e.array is not None:
                shape = "x".join(map(str, export.arrays[e.array]["shape"]))
                raise ExportError(
                    f"{path}: plant parameter {_label(e)}: an element of the FMI 3.0 array {e.array} ({shape}); "
                    f"an SSP 1.0 parameter set binds scalar FMU variables by name and has no array values, and "
                    f"the FMU has no variable named {e.name}: export it with --format json, csv, mat or modelica")
    elif fmt in ("mat", "modelica"):
        _plant_fields(export, path, fmt)


def _label(e) -> str:
    """A plant parameter named by the FMU and, if it differs, by the scenario."""
    return e.name if e.codesign_name in ("", e.name) else f"{e.name} ({e.codesign_name} in the scenario)"


def _plant_fields(export, path, fmt) -> list:
    """The plant parameters as whole FMU variables, for formats that set
    whole variables: [(FMU name, value (a float, or a numpy array of the
    array's shape), unit, value type, the scenario's names)], FMI 3.0 array
    elements assembled into their arrays with the elements the run did not
    set at the FMU's start values (as the run set them)."""
    import numpy as np

    out, arrays = [], {}
    for e in export.of("plant"):
        if e.array is None:
            out.append([e.name, e.value, e.unit, e.value_type, e.codesign_name])
            continue
        if e.array not in arrays:
            meta = export.arrays[e.array]
            start = meta["start"]
            n = int(np.prod(meta["shape"]))
            arrays[e.array] = {"values": list(start) if start is not None else [None] * n, "shape": meta["shape"],
                               "names": {}, "first": e}
            out.append([e.array, None, e.unit, e.value_type, None])
        a = arrays[e.array]
        a["values"][int(np.ravel_multi_index([i - 1 for i in e.index], a["shape"]))] = e.value
        a["names"][e.name] = e.codesign_name
    for row in out:
        a = arrays.get(row[0]) if row[1] is None else None
        if a is None:
            continue
        if any(v is None for v in a["values"]):
            raise ExportError(f"{path}: plant parameter {_label(a['first'])}: a {fmt} file sets the whole FMI 3.0 "
                              f"array {row[0]}, and the FMU declares no start values for its other elements: "
                              "export it with --format json or csv")
        row[1] = np.array(a["values"], dtype=float).reshape(a["shape"])
        names = set(a["names"].values())
        if len(names) == 1 and len(a["names"]) == row[1].size:
            row[4] = names.pop()  # the whole array under one scenario name
        else:
            row[4] = ", ".join(f"{k}: {v}" for k, v in a["names"].items())
    return [tuple(r) for r in out]


def write(export: Export, fmt: str, path) -> pathlib.Path:
    path = pathlib.Path(path)
    check_format(export, fmt, path)
    {"ssv": write_ssv, "ssp": write_ssp, "json": write_json, "csv": write_csv, "mat": write_mat,
     "modelica": write_modelica}[fmt](export, path)
    log.info("wrote %s", path)
    return path


def _document(export) -> dict:
    return {"format": "codesign.export", "format_version": 1, "model": export.model_name,
            "parameters": [{k: v for k, v in asdict(e).items() if k not in _HIDDEN} for e in export.entries],
            "values": {kind: export.values(kind) for kind in export.kinds},
            "objective": export.objective, "provenance": export.provenance}


def write_json(export, path):
    pathlib.Path(path).write_text(json.dumps(_json_safe(_document(export)), indent=2, allow_nan=False) + "\n")


CSV_COLUMNS = ("name", "kind", "value", "unit", "typed_value", "typed_unit", "origin", "law", "description",
               "codesign_name")


def write_csv(export, path):
    """One row per parameter (kind plant, controller or flow; plant rows by
    the FMU's names and units, FMI 3.0 array elements as ``A[2,1]``, the
    scenario's name in codesign_name), one row of kind objective (name J),
    then one row of kind provenance per field (its text in the value
    column)."""
    obj = export.objective
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for e in export.entries:
            w.writerow([e.name, e.kind, _value_text(e.value), e.unit, _value_text(e.typed_value), e.typed_unit,
                        e.origin, e.law or "", e.description, e.codesign_name])
        w.writerow(["J", "objective", "" if obj["value"] is None else _num(obj["value"]), obj["unit"],
                    "" if obj["value"] is None else _num(obj["value"]), obj["unit"], "", "", _objective_text(obj), ""])
        if obj.get("expected_value") is not None:
            w.writerow(["J_expected", "objective", _num(obj["expected_value"]), obj["unit"],
                        _num(obj["expected_value"]), obj["unit"], "", "", obj["scale_note"], ""])
        for key, value in export.provenance.items():
            w.writerow([key, "provenance", "" if value is None else (value if isinstance(value, str)
                                                                     else json.dumps(value)),
                        "", "", "", "", "", "", ""])


def _objective_text(obj) -> str:
    text = f"{obj['kind']} ({obj['sense']}imised), {obj['measured_by']}"
    ep = obj.get("episode")
    if ep:
        text += f": {ep['duration']:g} s episode, window [{ep['window'][0]:g}, {ep['window'][1]:g}] s"
    return text


def _mat_name(name):
    safe = re.sub(r"\W", "_", name)
    if not re.match(r"[A-Za-z]", safe):
        safe = "p_" + safe
    return safe[:63]


def _mat_value(value):
    if value is None:
        return ""
    if isinstance(value, dict):
        return {_mat_name(str(k)): _mat_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_mat_value(v) for v in value] if value else ""
    return value


def write_mat(export, path):
    """A MATLAB file (scipy.io.savemat, format 5): structs ``plant`` (field
    = FMU variable, its value in the FMU's unit; an FMI 3.0 array whole, in
    its shape), ``controller``, ``flow`` (field = parameter, SI value),
    ``units`` and ``names`` (the original names, where a field name had to
    differ) per kind, ``codesign_names.plant`` (field -> the scenario's
    name), ``objective`` and ``provenance``."""
    import numpy as np
    from scipy.io import savemat

    data = {}
    plant = _plant_fields(export, path, "mat")
    data["plant"] = {_mat_name(n): v if isinstance(v, (np.ndarray, int)) else float(v) for n, v, _, _, _ in plant}
    data["units"] = {"plant": {_mat_name(n): u for n, _, u, _, _ in plant}}
    data["names"] = {"plant": np.array([n for n, _, _, _, _ in plant], dtype=object)}
    data["codesign_names"] = {"plant": {_mat_name(n): c for n, _, _, _, c in plant}}
    for kind in export.parameter_sets:
        entries = export.of(kind)
        data[kind] = {_mat_name(e.name): float(e.value) for e in entries}
        data["units"][kind] = {_mat_name(e.name): e.unit for e in entries}
        data["names"][kind] = np.array([e.name for e in entries], dtype=object)
    obj = export.objective
    data["objective"] = {"kind": obj["kind"], "sense": obj["sense"],
                         "value": np.nan if obj["value"] is None else float(obj["value"]), "unit": obj["unit"],
                         "measured_by": obj["measured_by"], "mode": obj["mode"], "dt": obj["dt"],
                         **({"weights": obj["weights"]} if "weights" in obj else {})}
    if obj.get("episode"):
        data["objective"]["duration"] = float(obj["episode"]["duration"])
        data["objective"]["window"] = np.array(obj["episode"]["window"], dtype=float)
    if obj.get("scaled_times"):
        data["objective"]["scaled_times"] = _mat_value(obj["scaled_times"])
    if obj.get("expected_value") is not None:
        data["objective"]["expected_value"] = float(obj["expected_value"])
    data["provenance"] = _mat_value({k: (json.dumps(v) if isinstance(v, (dict, list)) else v)
                                     for k, v in export.provenance.items()})
    savemat(str(path), data, long_field_names=True, do_compression=True)


def modelica_unit(base) -> str:
    """A Modelica unit string of SI base-unit exponents: {m: 1, s: -1, rad: -1} -> "m/(s.rad)"."""
    def part(items):
        return ".".join(f"{u}{abs(p) if abs(p) != 1 else ''}" for u, p in items)

    items = [(u, base[u]) for u in BASE if base.get(u)]
    num, den = [i for i in items if i[1] > 0], [i for i in items if i[1] < 0]
    text = part(num) or "1"
    if den:
        text += "/" + (part(den) if len(den) == 1 else f"({part(den)})")
    return text


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def _mo_name(name):
    if _IDENT.fullmatch(name):
        return name
    return "'" + name.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _mo_value(value, value_type="Real"):
    if getattr(value, "ndim", 0):
        return "{" + ", ".join(_mo_value(v, value_type) for v in value) + "}"
    if value_type == "Integer":
        return str(int(value))
    if value_type == "Boolean":
        return "true" if value else "false"
    return _mo_num(value)


def _mo_enumeration(e) -> str:
    """An Enumeration parameter's Modelica literal, ``Type.item`` (its value if the FMU names no item)."""
    type_name, item = e.enumeration or (None, None)
    return f"{type_name}.{_mo_name(item)}" if type_name and item else str(int(e.value))


def _mo_num(x) -> str:
    """A Modelica real literal (infinities as Modelica.Constants.inf)."""
    x = float(x)
    if math.isfinite(x):
        return repr(x)
    if math.isnan(x):
        raise ExportError("NaN has no Modelica literal")
    return ("" if x > 0 else "-") + "Modelica.Constants.inf"


def _mo_string(text):
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_modelica(export, path):
    """Modelica text: a modifier of the FMU's model with the plant
    parameters by the FMU's names in its units (``BAT(x_cm = 0.432, K_A =
    0.64)``; an FMI 3.0 array whole, ``A = {{0.0, 1.0}, {-6.0, -0.4}}``; a
    name the scenario maps gets the scenario's name as its description,
    ``c = 3.0 "damping"``), then the controller and flow parameters as
    records, the objective and provenance as comments."""
    p, obj = export.provenance, export.objective
    model = export.model_name
    short = _mat_name(model.split(".")[-1])
    lines = [f"// codesign export of study {p['study']!r}: the plant parameters as a modifier of {model},",
             f"// the {' and '.join(export.parameter_sets)} parameters as records.  Plant values in the FMU's "
             f"declared units,", f"// {' and '.join(export.parameter_sets)} values SI (angles in rad).",
             f"// objective: J = {obj['value']!r} {obj['unit']}, {_objective_text(obj)}"]
    for key in ("scenario", "fmu", "fmu_sha256", "study_finished", "exported", "codesign_version", "scale", "laws",
                "name_map", "typed_units"):
        if p.get(key) is not None:
            lines.append(f"// {key}: {json.dumps(p[key]) if isinstance(p[key], dict) else p[key]}")
    plant = _plant_fields(export, path, "modelica")
    literals = {e.name: _mo_enumeration(e) for e in export.of("plant") if e.value_type == "Enumeration"}
    mods = [f"{_mo_name(n)} = {literals[n] if n in literals else _mo_value(v, t)}"
            + (f" {_mo_string(c)}" if c and c != n else "") for n, v, _, t, c in plant]
    if len(mods) <= 4:
        lines.append(f"{model}({', '.join(mods)})")
    else:
        lines.append(f"{model}(\n  " + ",\n  ".join(mods) + ")")
    for kind in export.parameter_sets:
        record = f"{short}{kind.capitalize()}"
        entries = export.of(kind)
        if not entries:
            continue
        title = _mo_string(f"{kind} parameters of codesign study {p['study']}")
        lines += ["", f"record {record} {title}"]
        for e in entries:
            unit = f'(unit = "{modelica_unit(e.base_unit)}")' if e.base_unit is not None else ""
            comment = _mo_string((e.description + " " if e.description else "") + f"[{e.origin}]")
            lines.append(f"  parameter Real {_mo_name(e.name)}{unit} = {_mo_num(e.value)} {comment};")
        lines.append(f"end {record};")
    pathlib.Path(path).write_text("\n".join(lines) + "\n")


# -- SSP -----------------------------------------------------------------------

def _units_element(tag, entries):
    """An ssv:Units / ssd:Units element declaring each distinct unit of entries."""
    from lxml import etree

    units = {}
    for e in entries:
        if e.unit and e.base_unit is not None:
            units.setdefault(e.unit, (e.base_unit, e.unit_factor, e.unit_offset))
    if not units:
        return None
    el = etree.Element(tag)
    for name, (base, factor, offset) in units.items():
        u = etree.SubElement(el, f"{{{NS['ssc']}}}Unit", name=name)
        attrs = {k: str(base[k]) for k in BASE if base.get(k)}
        if factor != 1.0:
            attrs["factor"] = _num(factor)
        if offset != 0.0:
            attrs["offset"] = _num(offset)
        etree.SubElement(u, f"{{{NS['ssc']}}}BaseUnit", attrs)
    return el


def _parameter_set(name, entries, description, export, top=False):
    from lxml import etree

    nsmap = {"ssv": NS["ssv"], "ssc": NS["ssc"]} if top else None
    root = etree.Element(f"{{{NS['ssv']}}}ParameterSet", nsmap=nsmap, version="1.0", name=name)
    root.set("description", description)
    root.set("generationTool", f"codesign {__version__}")
    root.set("generationDateAndTime", export.provenance["exported"])
    params = etree.SubElement(root, f"{{{NS['ssv']}}}Parameters")
    for e in entries:
        p = etree.SubElement(params, f"{{{NS['ssv']}}}Parameter", name=e.name)
        description = e.description
        if e.kind == "plant" and e.codesign_name not in ("", e.name):
            description = (description + " " if description else "") + f"[codesign name {e.codesign_name}]"
        if description:
            p.set("description", description)
        if e.value_type != "Real":
            if e.value_type == "Enumeration":  # SSP 1.0 names the item
                text = (e.enumeration or (None, None))[1] or str(int(e.value))
            else:
                text = str(int(e.value)) if e.value_type == "Integer" else ("true" if e.value else "false")
            etree.SubElement(p, f"{{{NS['ssv']}}}{e.value_type}", value=text)
            continue
        real = etree.SubElement(p, f"{{{NS['ssv']}}}Real", value=_xs_double(e.value))
        if e.unit and e.base_unit is not None:
            real.set("unit", e.unit)
        elif e.unit:
            export.warnings.append(f"{e.name}: unit {e.unit!r} has no SI definition in the FMU; the value is "
                                   "written without a unit")
    units = _units_element(f"{{{NS['ssv']}}}Units", entries)
    if units is not None:
        root.append(units)
    return root


def _annotation(parent, kind):
    from lxml import etree

    return etree.SubElement(parent, f"{{{NS['ssc']}}}Annotation", type=ANNOTATION_PREFIX + kind)


def _info_element(tag, values):
    from lxml import etree

    el = etree.Element(f"{{{NS['cd']}}}{tag}", nsmap={"cd": NS["cd"]})
    for key, value in values.items():
        if value is None:
            continue
        el.set(re.sub(r"_(\w)", lambda m: m.group(1).upper(), key),
               value if isinstance(value, str) else json.dumps(value))
    return el


def _objective_attrs(obj):
    ep = obj.get("episode") or {}
    window = ep.get("window") or [None, None]
    return {"kind": obj["kind"], "sense": obj["sense"], "value": obj["value"], "unit": obj["unit"],
            "measured_by": obj["measured_by"], "mode": obj["mode"], "dt": obj["dt"], "duration": ep.get("duration"),
            "window_start": window[0], "window_end": window[1], "weights": obj.get("weights"),
            "predicted": obj.get("predicted"), "expected_value": obj.get("expected_value"),
            "scaled_times": obj.get("scaled_times"), "scale_note": obj.get("scale_note")}


def ssv_tree(export):
    """The .ssv: root ssv:ParameterSet of the FMU's parameters; annotations
    org.codesign.controller and org.codesign.flow hold ssv:ParameterSets of
    the controller and flow parameters (no FMU variables, so not bound to
    the FMU), org.codesign.objective and org.codesign.provenance the rest."""
    from lxml import etree

    root = _parameter_set(_slug(export.name), export.of("plant"),
                          f"codesign study {export.name}: plant parameters of {export.model_name}"
                          + (f" scaled to L = {export.scale:g}" if export.scale is not None else ""), export, top=True)
    annotations = etree.SubElement(root, f"{{{NS['ssv']}}}Annotations")
    for kind in export.parameter_sets:
        entries = export.of(kind)
        if entries:
            _annotation(annotations, kind).append(
                _parameter_set(kind, entries, f"{kind} parameters of codesign study {export.name} (SI)", export))
    _annotation(annotations, "objective").append(_info_element("Objective", _objective_attrs(export.objective)))
    _annotation(annotations, "provenance").append(_info_element("Provenance", export.provenance))
    return etree.ElementTree(root)


def _validate(root, schema, what):
    from fmpy.ssp.ssd import validate_tree

    try:
        validate_tree(root, schema)
    except Exception as exc:  # fmpy raises a bare Exception with the schema errors
        raise ExportError(f"{what}: does not validate against the SSP 1.0 schema {schema} (a codesign bug): "
                          f"{exc}") from None


def _ssv_bytes(export) -> bytes:
    tree = ssv_tree(export)
    _validate(tree.getroot(), "SystemStructureParameterValues.xsd", "the parameter set")
    return _xml_bytes(tree)


def _xml_bytes(tree) -> bytes:
    from lxml import etree

    return etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_ssv(export, path):
    pathlib.Path(path).write_bytes(_ssv_bytes(export))


def ssd_tree(export, fmu_name, ssv_name):
    """SystemStructure.ssd: one component (the FMU, its scalar float outputs
    as connectors) with the parameter set bound to it."""
    from lxml import etree

    info = export.fmu_info
    ssd = NS["ssd"]
    root = etree.Element(f"{{{ssd}}}SystemStructureDescription", nsmap={"ssd": ssd, "ssc": NS["ssc"]},
                         version="1.0", name=_slug(export.name))
    root.set("description", f"codesign study {export.name}: {export.model_name} with its optimised parameters")
    root.set("generationTool", f"codesign {__version__}")
    root.set("generationDateAndTime", export.provenance["exported"])
    system = etree.SubElement(root, f"{{{ssd}}}System", name=_slug(export.name))
    elements = etree.SubElement(system, f"{{{ssd}}}Elements")
    kind = "CoSimulation" if "co-simulation" in info.kinds else "ModelExchange"
    component = etree.SubElement(elements, f"{{{ssd}}}Component", name=_component_name(export), source=fmu_name,
                                 type="application/x-fmu-sharedlibrary", implementation=kind)
    outputs = [v for v in info.outputs if v.type in ("Real", "Float64", "Float32") and not v.is_array]
    connector_entries = []
    if outputs:
        connectors = etree.SubElement(component, f"{{{ssd}}}Connectors")
        for v in outputs:
            c = etree.SubElement(connectors, f"{{{ssd}}}Connector", name=v.name, kind="output")
            real = etree.SubElement(c, f"{{{NS['ssc']}}}Real")
            base, factor, offset = _unit_decl(v.unit, info.units)
            if v.unit and base is not None:
                real.set("unit", v.unit)
                connector_entries.append(Entry(v.name, "output", 0.0, v.unit, 0.0, v.unit, "", base_unit=base,
                                               unit_factor=factor, unit_offset=offset))
    bindings = etree.SubElement(component, f"{{{ssd}}}ParameterBindings")
    etree.SubElement(bindings, f"{{{ssd}}}ParameterBinding", type="application/x-ssp-parameter-set",
                     source=ssv_name)
    units = _units_element(f"{{{ssd}}}Units", connector_entries)
    if units is not None:
        root.append(units)
    ep = export.objective.get("episode")
    experiment = etree.SubElement(root, f"{{{ssd}}}DefaultExperiment", startTime="0.0")
    if ep:
        experiment.set("stopTime", _num(ep["duration"]))
    annotations = etree.SubElement(root, f"{{{ssd}}}Annotations")
    _annotation(annotations, "provenance").append(_info_element("Provenance", export.provenance))
    return etree.ElementTree(root)


def _component_name(export):
    return re.sub(r"\W", "_", export.model_name.split(".")[-1]) or "plant"


def write_ssp(export, path):
    """The .ssp archive: SystemStructure.ssd, resources/<FMU>,
    resources/<study>.ssv."""
    fmu_name = f"resources/{export.fmu_path.name}"
    ssv_name = f"resources/{_slug(export.name)}{_scale_suffix(export)}.ssv"
    ssd = ssd_tree(export, fmu_name, ssv_name)
    _validate(ssd.getroot(), "SystemStructureDescription.xsd", "SystemStructure.ssd")
    tmp = pathlib.Path(path).with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", _xml_bytes(ssd))
        zf.writestr(ssv_name, _ssv_bytes(export))
        zf.write(export.fmu_path, fmu_name)
    tmp.replace(path)


# -- reading back ------------------------------------------------------------------

def _ssv_value(tag, text):
    """An ssv:Real, Integer, Boolean or Enumeration value as a float, an int, a bool or the item's name."""
    if tag == "Real":
        return float(text)
    if tag == "Integer":
        return int(text)
    return text in ("true", "1") if tag == "Boolean" else text


def _read_set(element, ns):
    out = {}
    for p in element.findall("ssv:Parameters/ssv:Parameter", ns):
        for child in p:
            out[p.get("name")] = _ssv_value(child.tag.split("}")[1], child.get("value"))
    return out


def read_ssv(path) -> dict:
    """An exported .ssv read back: {"plant": {name: value}, "units":
    {name: unit}, "controller": {...}, "flow": {...}, "objective": {...},
    "provenance": {...}}.  The plant set is read by fmpy's SSP reader
    (fmpy.ssp.ssd.read_ssv, which validates it against the schema)."""
    from fmpy.ssp.ssd import ns, read_ssv as fmpy_read_ssv
    from lxml import etree

    pset = fmpy_read_ssv(str(path))
    out = {"name": pset.name, "plant": {p.name: _ssv_value(p.type, p.value) for p in pset.parameters},
           "units": {p.name: p.unit for p in pset.parameters}}
    root = etree.parse(str(path)).getroot()
    for ann in root.findall("ssv:Annotations/ssc:Annotation", ns):
        kind_type = ann.get("type") or ""
        kind = kind_type[len(ANNOTATION_PREFIX):] if kind_type.startswith(ANNOTATION_PREFIX) else None
        if ann.find("ssv:ParameterSet", ns) is not None:  # controller, or the case's own kind
            out[kind] = _read_set(ann.find("ssv:ParameterSet", ns), ns)
        elif kind in ("objective", "provenance") and len(ann):
            attrs = {}
            for k, v in ann[0].attrib.items():  # camelCase attributes back to the snake_case keys of the export
                key = re.sub(r"([A-Z])", lambda m: "_" + m.group(1).lower(), k)
                try:
                    attrs[key] = json.loads(v)
                except ValueError:
                    attrs[key] = v
            out[kind] = attrs
    return out


def _ssp_value(p, items):
    """An SSV parameter's value as fmpy's SSP simulation sets it: fmpy 0.3 sets a Boolean to
    ``value != 0.0`` (the text "false" would be true) and an Enumeration to ``int(value)`` (not an
    item's name), so these become a bool and the item's value; the others stay as read."""
    if p.type == "Boolean":
        return p.value in ("true", "1")
    if p.type == "Enumeration":
        return items.get(p.name, {}).get(p.value, p.value)
    return p.value


def _enumeration_items(path, source) -> dict:
    """{variable: {item name: value}} of the Enumeration variables of the FMU ``source`` inside an .ssp."""
    from fmpy.model_description import read_model_description

    with zipfile.ZipFile(path) as zf:
        md = read_model_description(io.BytesIO(zf.read(source)), validate=False)
    return {v.name: {it.name: int(it.value) for it in v.declaredType.items} for v in md.modelVariables
            if v.type == "Enumeration" and v.declaredType is not None}


def simulate_ssp(path, stop_time=None, step_size=None):
    """Simulates an exported .ssp with fmpy (fmpy.ssp.simulation.simulate_ssp)
    with the parameter bindings of its SystemStructure.ssd applied.

    fmpy 0.3 reads the bindings (ParameterBinding -> parameterValues) but
    applies only a parameter set passed to simulate_ssp, with names prefixed
    by the component path; this passes the bound sets that way.  Returns
    fmpy's structured array (time and the output connectors,
    "<component>.<output>")."""
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    ssd = read_ssd(str(path))
    parameters = []
    for component in find_components(ssd.system):
        for binding in component.parameterBindings:
            for pset in binding.parameterValues:
                items = _enumeration_items(path, component.source) if any(
                    p.type == "Enumeration" for p in pset.parameters) else {}
                parameters += [Parameter(name=f"{component.name}.{p.name}", type=p.type,
                                         value=_ssp_value(p, items), unit=p.unit) for p in pset.parameters]
    return fmpy_simulate_ssp(str(path), stop_time=stop_time, step_size=step_size,
                             parameter_set=ParameterSet(name="bindings", parameters=parameters))
