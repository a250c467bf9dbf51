"""What an FMU declares, read without extracting or loading it
(`codesign inspect FMU`): FMI version, kinds (co-simulation, model
exchange, scheduled execution), platforms with binaries in the archive,
capability flags, generation tool, and the parameters, inputs and outputs
with start, min, max, unit, variability and causality.  FMI 3.0 array
variables carry their dimensions.

The FMU is opened and its variables read by :mod:`codesign.modeldesc`
(:func:`~codesign.modeldesc.open_model_description`, one
:class:`~codesign.modeldesc.VariableInfo` per variable), the one reader the
plant and the scenario checks use too; the schema is checked and its
problems listed as warnings.  The capability flags are taken from the
interface elements of that modelDescription.xml as written, because fmpy
keeps only the FMI 2.0 spelling of some of them.  A broken file raises
:class:`~codesign.errors.FMUError` naming the file and the reason.
"""
from __future__ import annotations

import json
import logging
import math
import pathlib
from dataclasses import asdict, dataclass, field

from .modeldesc import VariableInfo, open_model_description
from .units import BASE, unit_table

__all__ = ["FMUInfo", "read_fmu_info", "format_fmu_info", "variable_entry", "PARAMETER_CAUSALITIES"]

log = logging.getLogger(__name__)

PARAMETER_CAUSALITIES = ("parameter", "calculatedParameter", "structuralParameter")

# capability flags (and numeric attributes) of each interface element, by FMI major version; absent = default
_CAPABILITIES = {
    "2": {
        "common": ["needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                   "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative"],
        "CoSimulation": ["canHandleVariableCommunicationStepSize", "canInterpolateInputs", "maxOutputDerivativeOrder",
                         "canRunAsynchronuously"],
        "ModelExchange": ["completedIntegratorStepNotNeeded"],
    },
    "3": {
        "common": ["needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess", "canGetAndSetFMUState",
                   "canSerializeFMUState", "providesDirectionalDerivatives", "providesAdjointDerivatives",
                   "providesPerElementDependencies"],
        "CoSimulation": ["canHandleVariableCommunicationStepSize", "fixedInternalStepSize", "maxOutputDerivativeOrder",
                         "recommendedIntermediateInputSmoothness", "providesIntermediateUpdate",
                         "mightReturnEarlyFromDoStep", "canReturnEarlyAfterIntermediateUpdate", "hasEventMode",
                         "providesEvaluateDiscreteStates"],
        "ModelExchange": ["needsCompletedIntegratorStep", "providesEvaluateDiscreteStates"],
        "ScheduledExecution": [],
    },
}
_NUMERIC = {"maxOutputDerivativeOrder": (int, 0), "recommendedIntermediateInputSmoothness": (int, 0),
            "fixedInternalStepSize": (float, None)}
_KIND_NAMES = {"CoSimulation": "co-simulation", "ModelExchange": "model exchange",
               "ScheduledExecution": "scheduled execution"}


@dataclass
class FMUInfo:
    path: str
    fmi_version: str
    model_name: str
    description: str
    guid: str | None
    generation_tool: str | None
    generation_date: str | None
    kinds: dict            # "co-simulation" -> {"model_identifier": ..., "capabilities": {flag: value}}
    platforms: list        # fmpy.supported_platforms: "linux64", "win64", "darwin64", "c-code", ...
    binaries: list         # the binaries/ folders of the archive that hold files
    this_platform: str     # fmpy.platform (and fmpy.platform_tuple)
    runs_here: bool        # a binary for this platform is present
    default_experiment: dict
    units: dict            # unit name -> SI base-unit exponents and factor/offset
    variables: list        # of VariableInfo, in declaration order
    warnings: list = field(default_factory=list)

    def of(self, *causalities) -> list:
        return [v for v in self.variables if v.causality in causalities]

    @property
    def parameters(self) -> list:
        return self.of(*PARAMETER_CAUSALITIES)

    @property
    def inputs(self) -> list:
        return self.of("input")

    @property
    def outputs(self) -> list:
        return self.of("output")

    def variable(self, name) -> VariableInfo | None:
        for v in self.variables:
            if v.name == name:
                return v
        return None

    def to_dict(self) -> dict:
        out = asdict(self)
        out.pop("variables")
        for key, group in (("parameters", self.parameters), ("inputs", self.inputs), ("outputs", self.outputs)):
            out[key] = [variable_entry(v) for v in group]
        out["counts"] = {"variables": len(self.variables), "parameters": len(self.parameters),
                         "inputs": len(self.inputs), "outputs": len(self.outputs)}
        return out

    def to_json(self) -> str:
        return json.dumps(_json_safe(self.to_dict()), indent=2, allow_nan=False)


def _json_safe(value):
    """inf and NaN (JSON has neither) as the strings "inf", "-inf", "nan"."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _number_or_text(text):
    """A number if the text is one, the text otherwise (None for none)."""
    if text is None or text == "":
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


def _capabilities(root, version):
    major = version.split(".")[0]
    kinds = {}
    table = _CAPABILITIES.get(major)
    for element in root:
        tag = element.tag if isinstance(element.tag, str) else ""
        if tag not in _KIND_NAMES:
            continue
        caps = {}
        if table is not None:
            for flag in table["common"] + table.get(tag, []):
                raw = element.get(flag)
                if flag in _NUMERIC:
                    kind, default = _NUMERIC[flag]
                    try:
                        caps[flag] = default if raw is None else kind(float(raw))
                    except ValueError:
                        caps[flag] = raw
                else:
                    caps[flag] = raw in ("true", "1")
        kinds[_KIND_NAMES[tag]] = {"model_identifier": element.get("modelIdentifier"), "capabilities": caps}
    if major == "1":  # FMI 1.0: one kind, told by an Implementation element
        kind = "co-simulation" if root.find("Implementation") is not None else "model exchange"
        kinds[kind] = {"model_identifier": root.get("modelIdentifier"), "capabilities": {}}
    return kinds


def variable_entry(info: VariableInfo) -> dict:
    """One variable as `codesign inspect` lists it (its entry in --json):
    start, min and max of a scalar as numbers where they are (a Boolean's
    start as true or false), the rest (arrays, strings) as written;
    ``shape`` the array's size at the start values of its dimensions."""
    dims = list(info.dimensions)
    start, lo, hi = info.declared_start, info.declared_min, info.declared_max
    if not dims and info.type not in ("String", "Binary", "Clock"):
        start, lo, hi = _number_or_text(start), _number_or_text(lo), _number_or_text(hi)
        if info.type == "Boolean" and isinstance(start, str):
            start = info.start
    return {"name": info.name, "value_reference": info.value_reference, "type": info.type,
            "causality": info.causality, "variability": info.variability, "initial": info.initial,
            "start": start, "min": lo, "max": hi, "unit": info.unit, "display_unit": info.display_unit,
            "description": info.description, "dimensions": dims,
            "shape": list(info.shape) if dims and info.shape else []}


def read_fmu_info(path) -> FMUInfo:
    """Reads what the FMU at ``path`` declares (nothing is extracted or loaded).

    Raises
    ------
    FMUError
        The file is missing, not a zip archive, has no modelDescription.xml at
        its root, or that file is not well-formed XML or of an unknown FMI
        version.  Schema violations do not raise: they are listed in
        ``warnings``.
    """
    import fmpy
    from lxml import etree

    path = pathlib.Path(path)
    model = open_model_description(path, inspect=True)
    md = model.md
    binaries = model.binary_folders
    platforms = fmpy.supported_platforms(str(path))
    variables = model.variables(strict=False)
    units = {name: {"base": {k: e for k, e in zip(BASE, u.exponents) if e}, "factor": u.factor,
                    "offset": u.offset, "display_units": [d[0] for d in u.display]}
             for name, u in unit_table(md).items()}
    ex = md.defaultExperiment
    experiment = {} if ex is None else {k: _number_or_text(getattr(ex, k))
                                        for k in ("startTime", "stopTime", "tolerance", "stepSize") if getattr(ex, k)}
    root = etree.fromstring(model.xml)  # the interface elements as written (checked well-formed on opening)
    info = FMUInfo(str(path), md.fmiVersion, md.modelName or "", md.description or "", md.guid, md.generationTool,
                   md.generationDateAndTime, _capabilities(root, md.fmiVersion), platforms, binaries,
                   f"{fmpy.platform} ({fmpy.platform_tuple})", fmpy.platform in platforms, experiment, units,
                   variables, list(model.warnings))
    if not info.kinds:
        info.warnings.append("declares no CoSimulation, ModelExchange or ScheduledExecution interface")
    if not info.runs_here:
        info.warnings.append(f"no binary for this platform ({fmpy.platform}); binaries for: "
                             f"{', '.join(binaries) or 'none'}")
    return info


# -- text ---------------------------------------------------------------------

def _cell(value, width=60):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    text = str(value).replace("|", "\\|").replace("\n", " ")
    return text if len(text) <= width else text[:width - 3] + "..."


def _table(head, rows):
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def format_fmu_info(info: FMUInfo) -> str:
    """The report of `codesign inspect`: a summary, the capabilities of each
    kind and Markdown tables of the parameters, inputs and outputs."""
    kinds = ", ".join(f"{k} ({v['model_identifier']})" for k, v in info.kinds.items()) or "none"
    summary = [("model", info.model_name + (f": {info.description}" if info.description else "")),
               ("FMI version", info.fmi_version), ("kinds", kinds),
               ("platforms", f"{', '.join(info.platforms) or 'none'} (binaries/: {', '.join(info.binaries) or 'none'})"),
               ("this platform", f"{info.this_platform}: {'binary present' if info.runs_here else 'NO BINARY'}"),
               ("generation tool", (info.generation_tool or "")
                + (f" ({info.generation_date})" if info.generation_date else ""))]
    if info.guid:
        summary.append(("instantiation token" if info.fmi_version.startswith("3") else "guid", info.guid))
    if info.default_experiment:
        summary.append(("default experiment", ", ".join(f"{k} {_cell(v)}" for k, v in info.default_experiment.items())))
    summary.append(("variables", f"{len(info.variables)}: {len(info.parameters)} parameters, {len(info.inputs)} "
                                 f"inputs, {len(info.outputs)} outputs"))
    width = max(len(k) for k, _ in summary)
    lines = [info.path] + [f"  {k:<{width}}  {v}" for k, v in summary]
    for kind, spec in info.kinds.items():
        if spec["capabilities"]:
            lines += ["", f"Capabilities ({kind})", ""]
            width = max(len(k) for k in spec["capabilities"])
            lines += [f"  {k:<{width}}  {_cell(v)}" for k, v in spec["capabilities"].items()]
    if info.warnings:
        lines += ["", "Warnings", ""] + [f"  {w}" for w in info.warnings]
    groups = [("Parameters", info.parameters, ["name", "type", "start", "min", "max", "unit", "variability",
                                               "causality", "description"]),
              ("Inputs", info.inputs, ["name", "type", "start", "min", "max", "unit", "variability", "description"]),
              ("Outputs", info.outputs, ["name", "type", "unit", "variability", "description"])]
    for title, variables, head in groups:
        lines += ["", f"{title} ({len(variables)})", ""]
        if not variables:
            lines.append("(none)")
            continue
        rows = []
        for v in variables:
            shown = variable_entry(v)
            cells = {"name": v.display_name, "type": v.type, "start": shown["start"], "min": shown["min"],
                     "max": shown["max"], "unit": v.unit, "variability": v.variability,
                     "causality": v.causality + (f", initial {v.initial}" if v.initial else ""),
                     "description": v.description}
            rows.append([cells[h] for h in head])
        lines += _table(head, rows)
    return "\n".join(lines)
