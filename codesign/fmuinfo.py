"""What an FMU declares, read without extracting or loading it
(`codesign inspect FMU`): FMI version, kinds (co-simulation, model
exchange, scheduled execution), platforms with binaries in the archive,
capability flags, generation tool, and the parameters, inputs and outputs
with start, min, max, unit, variability and causality.  FMI 3.0 array
variables carry their dimensions.

The FMU is opened and its variables read by :mod:`codesign.plant`
(``_open_model_description``, ``VariableInfo``), the one reader the plant
and the scenario checks use too; the schema is checked and its problems
listed as warnings.  The capability flags are taken from the interface
elements of that modelDescription.xml as written, because fmpy keeps only
the FMI 2.0 spelling of some of them.  A broken file raises
:class:`~codesign.errors.FMUError` naming the file and the reason.
"""
from __future__ import annotations

import json
import logging
import math
import pathlib
from dataclasses import asdict, dataclass, field


__all__ = ["FMUInfo", "FMUVariable", "read_fmu_info", "format_fmu_info", "PARAMETER_CAUSALITIES"]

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
class FMUVariable:
    """One declared variable.  ``start``, ``min`` and ``max`` are floats for
    numeric scalars, the declared text otherwise (arrays, strings).
    ``dimensions`` (FMI 3.0 arrays): one entry per dimension, an int for a
    fixed size or the name of the structural parameter that holds it;
    ``shape``: the sizes at the start values."""
    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None
    start: float | str | None
    min: float | str | None
    max: float | str | None
    unit: str | None
    display_unit: str | None
    description: str
    dimensions: list = field(default_factory=list)
    shape: list = field(default_factory=list)   # the array's size at the start values of its dimensions

    @property
    def is_array(self) -> bool:
        return bool(self.dimensions)

    @property
    def display_name(self) -> str:
        """``name``, or ``name[d1,d2]`` for an array."""
        if not self.dimensions:
            return self.name
        return f"{self.name}[{','.join(str(d) for d in self.dimensions)}]"

    @property
    def settable(self) -> bool:
        """A parameter the importer may set before initialisation (FMI 2.0 / 3.0)."""
        return (self.causality in ("parameter", "structuralParameter") and self.variability in ("fixed", "tunable")
                and self.initial in (None, "exact", "approx"))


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
    variables: list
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

    def variable(self, name) -> FMUVariable | None:
        for v in self.variables:
            if v.name == name:
                return v
        return None

    def to_dict(self) -> dict:
        out = asdict(self)
        out.pop("variables")
        for key, group in (("parameters", self.parameters), ("inputs", self.inputs), ("outputs", self.outputs)):
            out[key] = [asdict(v) for v in group]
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


def _number(text):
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


def _variable(info) -> FMUVariable:
    """The plant's record (:class:`codesign.plant.VariableInfo`) of a variable as inspect shows it: numeric scalars
    as numbers, the rest (arrays, strings) as written."""
    dims = list(info.dimensions)
    start, lo, hi = info.declared_start, info.declared_min, info.declared_max
    if not dims and info.type not in ("String", "Binary", "Clock"):
        start, lo, hi = _number(start), _number(lo), _number(hi)
        if info.type == "Boolean" and isinstance(start, str):
            start = start in ("true", "1")
    return FMUVariable(info.name, info.value_reference, info.type, info.causality, info.variability, info.initial,
                       start, lo, hi, info.unit, info.display_unit, info.description, dims,
                       list(info.shape) if dims and info.shape else [])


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

    from .plant import _binary_folders, _open_model_description, _variable_infos

    path = pathlib.Path(path)
    model = _open_model_description(path, inspect=True)
    md = model.md
    binaries = _binary_folders(model.names)
    platforms = fmpy.supported_platforms(str(path))
    variables = [_variable(info) for info in _variable_infos(md, path, strict=False)]
    units = {}
    for u in md.unitDefinitions:
        b = u.baseUnit
        exps = {} if b is None else {k: getattr(b, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                                     if getattr(b, k)}
        units[u.name] = {"base": exps, "factor": 1.0 if b is None else b.factor,
                         "offset": 0.0 if b is None else b.offset,
                         "display_units": [d.name for d in u.displayUnits]}
    ex = md.defaultExperiment
    experiment = {} if ex is None else {k: _number(getattr(ex, k)) for k in ("startTime", "stopTime", "tolerance",
                                                                               "stepSize") if getattr(ex, k)}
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
            cells = {"name": v.display_name, "type": v.type, "start": v.start, "min": v.min, "max": v.max,
                     "unit": v.unit, "variability": v.variability,
                     "causality": v.causality + (f", initial {v.initial}" if v.initial else ""),
                     "description": v.description}
            rows.append([cells[h] for h in head])
        lines += _table(head, rows)
    return "\n".join(lines)
