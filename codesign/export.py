"""The optimised design of a finished study, out to modelling tools
(`codesign export RUN_DIR --format ...`, docs/exports.md).

Data flow: RUN_DIR/result.json (the best plant and controller) + the
scenario as run (RUN_DIR/study.sqlite) + the FMU's model description ->
:class:`Export` (one :class:`Entry` per parameter, the objective, the
provenance) -> optionally scaled by the dynamic-similarity laws of
codesign.similarity -> one writer per format:

- ``ssv``: an SSP 1.0 parameter set of the FMU's parameters with their units
  declared; controller and flow parameters as parameter sets inside
  annotations, the objective and provenance as annotations;
- ``ssp``: a zip with SystemStructure.ssd binding that .ssv to the FMU,
  both under resources/;
- ``json``, ``csv``, ``mat`` (scipy.io.savemat: one struct per kind, for
  Simulink) and ``modelica`` (a modifier of the FMU's model, the
  controller and flow parameters as records).

Start values inside the FMU are never edited: FMI does not allow it, the
parameter set carries the changes.  Plant values are SI, in the FMU's own
units; angles are radians.
"""
from __future__ import annotations

import csv
import datetime
import hashlib
import json
import logging
import math
import os
import pathlib
import re
import zipfile
from dataclasses import asdict, dataclass, field

from . import __version__
from .errors import CodesignError
from .study import file_sha256

__all__ = ["FORMATS", "ExportError", "Entry", "Export", "collect", "write", "export_run", "read_ssv",
           "simulate_ssp", "modelica_unit"]

log = logging.getLogger(__name__)

FORMATS = ("ssv", "ssp", "json", "csv", "mat", "modelica")
EXTENSIONS = {"ssv": ".ssv", "ssp": ".ssp", "json": ".json", "csv": ".csv", "mat": ".mat", "modelica": ".mo"}
KINDS = ("plant", "controller", "flow")

NS = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "cd": "urn:codesign:export:1"}
ANNOTATION = {"controller": "org.codesign.controller", "flow": "org.codesign.flow",
              "objective": "org.codesign.objective", "provenance": "org.codesign.provenance"}
_BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class ExportError(CodesignError, ValueError):
    """A run directory that cannot be exported (the message says why)."""


@dataclass
class Entry:
    """One exported parameter.  ``value`` is SI (for plant parameters: the
    FMU's unit); ``typed_value`` is as a scenario file types it (degrees for
    angles).  ``origin``: optimised (outer loop), adapted (inner loop),
    scenario (set in the scenario file), default (the FMU's start value or
    codesign's default).  With --scale: ``law`` and ``factor`` (value =
    run value * factor)."""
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
    base_unit: dict = field(default_factory=dict, repr=False)  # SI exponents of unit (None: unknown)
    value_type: str = "Real"  # Real, Integer or Boolean (the SSV element)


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

    def of(self, kind) -> list:
        return [e for e in self.entries if e.kind == kind]

    def values(self, kind) -> dict:
        return {e.name: e.value for e in self.of(kind)}


# -- collecting ----------------------------------------------------------------

def _load_run(run_dir: pathlib.Path):
    """(result.json, the scenario as run)."""
    from .scenario import load_scenario
    from .store import Store

    path = run_dir / "result.json"
    if not run_dir.is_dir():
        raise ExportError(f"{run_dir}: no such run directory")
    if not path.is_file():
        raise ExportError(f"{run_dir}: no result.json: the study has not finished (continue it with "
                          f"`codesign resume {run_dir}`)")
    try:
        result = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ExportError(f"{path}: not valid JSON ({exc})") from None
    if not result.get("best"):
        raise ExportError(f"{run_dir}: the study has no best design to export (status {result.get('status')}: "
                          f"{result.get('reason', '')})")
    store = Store(run_dir)
    try:
        text, source = store.meta("scenario_text"), store.meta("scenario_source")
        overrides = store.meta("overrides", {}) or {}
        fmu = store.meta("fmu")
    finally:
        store.close()
    if text is None:
        raise ExportError(f"{run_dir / 'study.sqlite'}: holds no scenario (meta scenario_text)")
    scenario = load_scenario(source, mode=overrides.get("mode"), assignments=overrides.get("assignments", ()),
                             text=text)
    if fmu:
        scenario.fmu = fmu
    return result, scenario


def _fmu_of(run_dir, result, scenario) -> pathlib.Path:
    """The study's FMU, checked against the sha256 it ran with."""
    want = result.get("fmu_sha256")
    candidates = [pathlib.Path(result["fmu"])] if result.get("fmu") else []
    try:
        candidates.append(pathlib.Path(scenario.fmu_path()))
    except CodesignError as exc:
        log.warning("%s", exc)
    for path in candidates:
        if path.is_file() and (want is None or file_sha256(path) == want):
            return path
    shown = ", ".join(str(p) for p in candidates) or "none recorded"
    raise ExportError(f"{run_dir}: the study's FMU (sha256 {str(want)[:12]}) is not at {shown} any more, or has "
                      "changed since the study ran: its values would not belong to that FMU")


def _unit_base(unit, fmu_units):
    from .similarity import parse_unit

    if not unit:
        return {}
    if unit in fmu_units:
        return dict(fmu_units[unit]["base"])
    try:
        return parse_unit(unit)
    except ValueError:
        return None


_VALUE_TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Boolean": "Boolean",
                **{t: "Integer" for t in ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
                                          "UInt64")}}


def _si_unit(spec):
    return "rad" if spec.unit == "deg" else spec.unit


def collect(run_dir, scale=None, laws="dissertation") -> Export:
    """Everything an export holds, from a finished study's run directory;
    with ``scale`` the dynamic-similarity laws ``laws`` ("dissertation" or
    "froude", codesign.similarity) applied (every FMU parameter is then
    exported, since the lab-scale defaults of the FMU are not those of
    another scale)."""
    from .fmuinfo import read_fmu_info
    from .flight.parameters import DEG, PERTURBATION_PARAMETERS
    from .similarity import TIME_LAW, check_scalable, law_for

    run_dir = pathlib.Path(run_dir)
    result, scenario = _load_run(run_dir)
    best = result["best"]
    fmu_path = _fmu_of(run_dir, result, scenario)
    info = read_fmu_info(fmu_path)
    entries = []

    # plant: the scenario's values, the optimum over them; with --scale every settable parameter
    plant = dict(scenario.plant)
    plant.update(best.get("plant_si", {}))
    optimised = set(best.get("plant_si", {}))
    names = list(plant)
    if scale is not None:
        names += [v.name for v in info.parameters if v.settable and v.name not in plant]
    order = {v.name: i for i, v in enumerate(info.variables)}
    for name in sorted(names, key=lambda n: order.get(n, len(order))):
        var = info.variable(name)
        if var is None or not var.settable or var.is_array:
            why = "not a variable of the FMU" if var is None else (
                "an array" if var.is_array else f"a {var.variability} {var.causality}, not a settable parameter")
            raise ExportError(f"{run_dir}: plant parameter {name}: {why} ({fmu_path})")
        value_type = _VALUE_TYPES.get(var.type)
        if value_type is None:
            log.warning("%s: %s is a %s parameter; left out of the export", fmu_path, name, var.type)
            continue
        if name in plant:
            value = float(plant[name])
            origin = "optimised" if name in optimised else "scenario"
        elif isinstance(var.start, (int, float)):
            value, origin = float(var.start), "default"
        else:
            log.warning("%s: %s has no numeric start value; left out of the export", fmu_path, name)
            continue
        unit = var.unit or ""
        typed_unit, factor = ("deg", DEG) if unit == "rad" else (unit, 1.0)
        entries.append(Entry(name, "plant", value, unit, value / factor, typed_unit, origin, var.description,
                             base_unit=_unit_base(unit, info.units), value_type=value_type))

    # controller: every parameter as run, the optimum (adapted by the inner loop or a design variable) over them
    controller = dict(scenario.controller)
    controller.update(best.get("controller_si", {}))
    adapted = set(scenario.adapter.names) if scenario.adapter else set()
    design_controller = {n for n, k in zip(scenario.design.names, scenario.design.kinds) if k == "controller"} \
        if scenario.design else set()
    for kind, values, specs in (("controller", controller, scenario.controller_specs),
                                ("flow", scenario.perturbation, PERTURBATION_PARAMETERS)):
        for name, value in values.items():
            spec = specs.get(name)
            if name in adapted and kind == "controller":
                origin = "adapted"
            elif name in design_controller and kind == "controller":
                origin = "optimised"
            elif spec is not None and math.isclose(value, spec.to_si(spec.default), rel_tol=1e-12, abs_tol=0.0):
                origin = "default"
            else:
                origin = "scenario"
            unit = _si_unit(spec) if spec else ""
            entries.append(Entry(name, kind, float(value), unit, spec.from_si(value) if spec else float(value),
                                 spec.unit if spec else "", origin, spec.description if spec else "",
                                 base_unit=_unit_base(unit, {})))

    objective = _objective(result, scenario)
    L = None
    if scale is not None:
        L = float(scale)
        check_scalable([(e.kind, e.name) for e in entries] + [("objective", k) for k in objective["weights"]], L,
                       laws)
        for e in entries:
            law = law_for(e.kind, e.name, laws)
            if e.value_type != "Real" and law.exponent != 0:
                raise ExportError(f"{run_dir}: plant parameter {e.name} is {e.value_type}: its law {law.text} "
                                  f"cannot scale it to L = {L:g}")
            e.factor = law.factor(L)
            e.law = f"{law.text} ({law.source})"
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
        var = info.variable(e.name) if e.kind == "plant" else None
        if var is None:
            continue
        lo, hi = (x if isinstance(x, float) else None for x in (var.min, var.max))
        if (lo is not None and e.value < lo) or (hi is not None and e.value > hi):
            warnings.append(f"{e.name} = {e.value:g} {e.unit} is outside the FMU's declared range "
                            f"[{'' if lo is None else f'{lo:g}'}, {'' if hi is None else f'{hi:g}'}]: "
                            "a tool that checks ranges will refuse it")
    text = scenario.text or ""
    provenance = {
        "study": result.get("name", scenario.name), "run_dir": str(run_dir.resolve()),
        "scenario": result.get("scenario", scenario.source),
        "scenario_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "overrides": getattr(scenario, "overrides", None) or None,
        "fmu": str(fmu_path), "fmu_sha256": result.get("fmu_sha256") or file_sha256(fmu_path),
        "model_name": info.model_name, "fmi_version": info.fmi_version, "study_status": result.get("status"),
        "study_finished": result.get("finished"), "study_codesign_version": result.get("codesign_version"),
        "seed": result.get("seed"), "strategy": result.get("strategy"),
        "exported": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "codesign_version": __version__, "scale": L, "laws": laws if L is not None else None,
    }
    return Export(result.get("name", scenario.name), info.model_name or "Model", fmu_path, info, entries, objective,
                  provenance, L, warnings)


def _objective(result, scenario) -> dict:
    best = result["best"]
    integral = scenario.episode_config().make_objective().integral
    episode = best.get("objective_episode")
    if episode is not None:
        how = "fixed-parameter episode at these values (the 'optimal system' row of the Table 16 comparison)"
    elif best.get("objective") is not None:
        how = "the adaptive confirmation episode"
    else:
        how = "none: the study reports no objective at this design"
    return {"kind": scenario.objective, "sense": scenario.sense, "value": best.get("objective"),
            "unit": "s" if integral else "1", "episode": episode, "measured_by": how, "mode": scenario.mode,
            "dt": scenario.dt, "weights": dict(zip(("k1", "k2", "k3"), scenario.weights)),
            "predicted": best.get("predicted_J"), "confirm": best.get("confirm")}


# -- writers -------------------------------------------------------------------

def _num(x) -> str:
    return repr(float(x))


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
    path.parent.mkdir(parents=True, exist_ok=True)
    write(export, fmt, path)
    for w in export.warnings:
        (warn or log.warning)(w)
    return path


def write(export: Export, fmt: str, path) -> pathlib.Path:
    path = pathlib.Path(path)
    {"ssv": write_ssv, "ssp": write_ssp, "json": write_json, "csv": write_csv, "mat": write_mat,
     "modelica": write_modelica}[fmt](export, path)
    log.info("wrote %s", path)
    return path


def _document(export) -> dict:
    return {"format": "codesign.export", "format_version": 1, "model": export.model_name,
            "parameters": [{k: v for k, v in asdict(e).items() if k != "base_unit"} for e in export.entries],
            "values": {kind: export.values(kind) for kind in KINDS},
            "objective": export.objective, "provenance": export.provenance}


def write_json(export, path):
    pathlib.Path(path).write_text(json.dumps(_document(export), indent=2, allow_nan=False) + "\n")


CSV_COLUMNS = ("name", "kind", "value", "unit", "typed_value", "typed_unit", "origin", "law", "description")


def write_csv(export, path):
    """One row per parameter (kind plant, controller or flow), one row of kind
    objective (name J), then one row of kind provenance per field (its text in
    the value column)."""
    obj = export.objective
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for e in export.entries:
            w.writerow([e.name, e.kind, _num(e.value), e.unit, _num(e.typed_value), e.typed_unit, e.origin,
                        e.law or "", e.description])
        w.writerow(["J", "objective", "" if obj["value"] is None else _num(obj["value"]), obj["unit"],
                    "" if obj["value"] is None else _num(obj["value"]), obj["unit"], "", "", _objective_text(obj)])
        if obj.get("expected_value") is not None:
            w.writerow(["J_expected", "objective", _num(obj["expected_value"]), obj["unit"],
                        _num(obj["expected_value"]), obj["unit"], "", "", obj["scale_note"]])
        for key, value in export.provenance.items():
            w.writerow([key, "provenance", "" if value is None else (value if isinstance(value, str)
                                                                     else json.dumps(value)),
                        "", "", "", "", "", ""])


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
    """A MATLAB file (scipy.io.savemat, format 5): structs ``plant``,
    ``controller``, ``flow`` (field = parameter, SI value), ``units`` and
    ``names`` (the original names, where a field name had to differ) per
    kind, ``objective`` and ``provenance``."""
    import numpy as np
    from scipy.io import savemat

    data = {}
    for kind in KINDS:
        entries = export.of(kind)
        data[kind] = {_mat_name(e.name): float(e.value) for e in entries}
        data.setdefault("units", {})[kind] = {_mat_name(e.name): e.unit for e in entries}
        data.setdefault("names", {})[kind] = np.array([e.name for e in entries], dtype=object)
    obj = export.objective
    data["objective"] = {"kind": obj["kind"], "sense": obj["sense"],
                         "value": np.nan if obj["value"] is None else float(obj["value"]), "unit": obj["unit"],
                         "measured_by": obj["measured_by"], "mode": obj["mode"], "dt": obj["dt"],
                         "weights": obj["weights"]}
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

    items = [(u, base[u]) for u in _BASE_ORDER if base.get(u)]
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


def _mo_value(e):
    if e.value_type == "Integer":
        return str(int(e.value))
    if e.value_type == "Boolean":
        return "true" if e.value else "false"
    return _num(e.value)


def _mo_string(text):
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_modelica(export, path):
    """Modelica text: a modifier of the FMU's model with the plant
    parameters (``BAT(x_cm = 0.432, K_A = 0.64)``), then the controller and
    flow parameters as records, the objective and provenance as comments."""
    p, obj = export.provenance, export.objective
    model = export.model_name
    short = _mat_name(model.split(".")[-1])
    lines = [f"// codesign export of study {p['study']!r}: the plant parameters as a modifier of {model},",
             "// the controller and flow parameters as records.  SI values (the FMU's units; angles in rad).",
             f"// objective: J = {obj['value']!r} {obj['unit']}, {_objective_text(obj)}"]
    for key in ("scenario", "fmu", "fmu_sha256", "study_finished", "exported", "codesign_version", "scale", "laws"):
        if p[key] is not None:
            lines.append(f"// {key}: {p[key]}")
    plant = export.of("plant")
    mods = [f"{_mo_name(e.name)} = {_mo_value(e)}" for e in plant]
    if len(mods) <= 4:
        lines.append(f"{model}({', '.join(mods)})")
    else:
        lines.append(f"{model}(\n  " + ",\n  ".join(mods) + ")")
    for kind, record in (("controller", f"{short}Controller"), ("flow", f"{short}Flow")):
        entries = export.of(kind)
        if not entries:
            continue
        title = _mo_string(f"{kind} parameters of codesign study {p['study']}")
        lines += ["", f"record {record} {title}"]
        for e in entries:
            unit = f'(unit = "{modelica_unit(e.base_unit)}")' if e.base_unit is not None else ""
            comment = _mo_string((e.description + " " if e.description else "") + f"[{e.origin}]")
            lines.append(f"  parameter Real {_mo_name(e.name)}{unit} = {_num(e.value)} {comment};")
        lines.append(f"end {record};")
    pathlib.Path(path).write_text("\n".join(lines) + "\n")


# -- SSP -----------------------------------------------------------------------

def _units_element(tag, entries):
    """An ssv:Units / ssd:Units element declaring each distinct unit of entries."""
    from lxml import etree

    units = {}
    for e in entries:
        if e.unit and e.base_unit is not None:
            units.setdefault(e.unit, e.base_unit)
    if not units:
        return None
    el = etree.Element(tag)
    for name, base in units.items():
        u = etree.SubElement(el, f"{{{NS['ssc']}}}Unit", name=name)
        etree.SubElement(u, f"{{{NS['ssc']}}}BaseUnit", {k: str(base[k]) for k in _BASE_ORDER if base.get(k)})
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
        if e.description:
            p.set("description", e.description)
        if e.value_type != "Real":
            text = str(int(e.value)) if e.value_type == "Integer" else ("true" if e.value else "false")
            etree.SubElement(p, f"{{{NS['ssv']}}}{e.value_type}", value=text)
            continue
        real = etree.SubElement(p, f"{{{NS['ssv']}}}Real", value=_num(e.value))
        if e.unit and e.base_unit is not None:
            real.set("unit", e.unit)
        elif e.unit:
            log.warning("%s: unit %r has no SI definition; left out of the parameter set", e.name, e.unit)
    units = _units_element(f"{{{NS['ssv']}}}Units", entries)
    if units is not None:
        root.append(units)
    return root


def _annotation(parent, kind):
    from lxml import etree

    return etree.SubElement(parent, f"{{{NS['ssc']}}}Annotation", type=ANNOTATION[kind])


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
            "window_start": window[0], "window_end": window[1], "weights": obj["weights"],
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
    for kind in ("controller", "flow"):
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
            base = _unit_base(v.unit, info.units)
            if v.unit and base is not None:
                real.set("unit", v.unit)
                connector_entries.append(Entry(v.name, "output", 0.0, v.unit, 0.0, v.unit, "", base_unit=base))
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

def _read_set(element, ns):
    out = {}
    for p in element.findall("ssv:Parameters/ssv:Parameter", ns):
        for child in p:
            tag = child.tag.split("}")[1]
            value = child.get("value")
            out[p.get("name")] = float(value) if tag == "Real" else int(value) if tag == "Integer" else value
    return out


def read_ssv(path) -> dict:
    """An exported .ssv read back: {"plant": {name: value}, "units":
    {name: unit}, "controller": {...}, "flow": {...}, "objective": {...},
    "provenance": {...}}.  The plant set is read by fmpy's SSP reader
    (fmpy.ssp.ssd.read_ssv, which validates it against the schema)."""
    from fmpy.ssp.ssd import ns, read_ssv as fmpy_read_ssv
    from lxml import etree

    pset = fmpy_read_ssv(str(path))
    out = {"name": pset.name, "plant": {p.name: float(p.value) if p.type == "Real" else p.value
                                        for p in pset.parameters},
           "units": {p.name: p.unit for p in pset.parameters}}
    root = etree.parse(str(path)).getroot()
    for ann in root.findall("ssv:Annotations/ssc:Annotation", ns):
        kind = {v: k for k, v in ANNOTATION.items()}.get(ann.get("type"))
        if kind in ("controller", "flow"):
            child = ann.find("ssv:ParameterSet", ns)
            out[kind] = _read_set(child, ns) if child is not None else {}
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
                parameters += [Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value, unit=p.unit)
                               for p in pset.parameters]
    return fmpy_simulate_ssp(str(path), stop_time=stop_time, step_size=step_size,
                             parameter_set=ParameterSet(name="bindings", parameters=parameters))
