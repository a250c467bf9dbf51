"""What an FMU declares, read without extracting or loading it
(`codesign inspect FMU`), at least all that `python -m fmpy info` tells:
FMI version, kinds (co-simulation, model exchange, scheduled execution),
platforms with binaries in the archive, the numbers of continuous states
and event indicators, capability flags, generation tool, and the
parameters, inputs and outputs with start, min, max (as values of their
type), unit, variability and causality.  FMI 3.0 array variables carry
their dimensions and their start values as a list.

The FMU is opened and its variables read by :mod:`codesign.modeldesc`
(:func:`~codesign.modeldesc.open_model_description`, one
:class:`~codesign.modeldesc.VariableInfo` per variable), the one reader the
plant and the scenario checks use too; the schema is checked and its
problems listed as warnings.  The capability flags are taken from the
interface elements of that modelDescription.xml as written, because fmpy
keeps only the FMI 2.0 spelling of some of them and fills in the defaults:
each flag says whether the file declares it or it holds its FMI default.
A broken file raises :class:`~codesign.errors.FMUError` naming the file
and the reason.
"""
from __future__ import annotations

import json
import logging
import math
import pathlib
from dataclasses import asdict, dataclass, field

from .modeldesc import FLOAT_TYPES, INTEGER_TYPES, SCHEDULED_EXECUTION_ONLY, VariableInfo, open_model_description
from .units import BASE, unit_table

__all__ = ["FMUInfo", "read_fmu_info", "format_fmu_info", "variable_entry", "PARAMETER_CAUSALITIES", "RUNNABLE_KINDS"]

log = logging.getLogger(__name__)

PARAMETER_CAUSALITIES = ("parameter", "calculatedParameter", "structuralParameter")
# the kinds codesign runs (FMUPlant); scheduled execution it does not
RUNNABLE_KINDS = ("co-simulation", "model exchange")

# capability flags (and numeric attributes) of each interface element, by FMI major version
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
# the numeric attributes and their FMI defaults; every other flag is a boolean, false unless declared
_NUMERIC = {"maxOutputDerivativeOrder": (int, 0), "recommendedIntermediateInputSmoothness": (int, 0),
            "fixedInternalStepSize": (float, None)}
_KIND_NAMES = {"CoSimulation": "co-simulation", "ModelExchange": "model exchange",
               "ScheduledExecution": "scheduled execution"}
_BOOLEAN_TEXT = {"true": True, "1": True, "false": False, "0": False}  # xs:boolean


@dataclass
class FMUInfo:
    path: str
    fmi_version: str
    model_name: str
    description: str
    guid: str | None
    generation_tool: str | None
    generation_date: str | None
    kinds: dict            # "co-simulation" -> {"model_identifier", "capabilities", "flags", "other_attributes"}
    platforms: list        # fmpy.supported_platforms: "linux64", "win64", "darwin64", "c-code", ...
    binaries: list         # the binaries/ folders of the archive that hold files
    this_platform: str     # fmpy.platform (and fmpy.platform_tuple)
    runs_here: bool        # a binary for this platform is present
    default_experiment: dict
    units: dict            # unit name -> SI base-unit exponents and factor/offset
    variables: list        # of VariableInfo, in declaration order
    continuous_states: int = 0   # scalar states (FMI 2.0 Derivatives, FMI 3.0 ContinuousStateDerivative elements)
    event_indicators: int = 0    # scalar event indicators (FMI 2.0 numberOfEventIndicators, FMI 3.0 EventIndicator)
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

    @property
    def runnable(self) -> bool:
        """Declares a kind codesign runs (co-simulation or model exchange)."""
        return any(kind in RUNNABLE_KINDS for kind in self.kinds)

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


def _typed(text, type_name):
    """One declared value as its FMI type: a float of a Real/Float*, an int
    of an Integer/Int*/UInt*/Enumeration (a float if written as one), True
    or False of a Boolean; ValueError if the text is none of these."""
    text = text.strip()
    if type_name in FLOAT_TYPES:
        return float(text)
    if type_name in INTEGER_TYPES or type_name == "Enumeration":
        try:
            return int(text)
        except ValueError:
            return float(text)
    if type_name == "Boolean":
        if text not in _BOOLEAN_TEXT:
            raise ValueError(text)
        return _BOOLEAN_TEXT[text]
    raise ValueError(type_name)


def _declared_value(text, type_name, array=False):
    """A start, min or max as `codesign inspect` shows it: of its type (a
    list of them for an array's start), the text as written where it is no
    such value (and for strings, binaries and clocks), None if none."""
    if text is None or text == "":
        return None
    if type_name not in FLOAT_TYPES + INTEGER_TYPES + ("Enumeration", "Boolean"):
        return text
    try:
        if array:
            return [_typed(t, type_name) for t in str(text).split()]
        return _typed(str(text), type_name)
    except ValueError:
        return text


def _flag_value(flag, raw):
    """(value, problem) of a capability attribute as declared: its number or boolean, or the text and why not."""
    if flag in _NUMERIC:
        kind = _NUMERIC[flag][0]
        try:
            return kind(raw.strip()), None
        except ValueError:
            return raw, f"{raw!r} is not {'an integer' if kind is int else 'a number'}"
    if raw.strip() in _BOOLEAN_TEXT:
        return _BOOLEAN_TEXT[raw.strip()], None
    return raw, f"{raw!r} is not a boolean (true or false)"


def _capabilities(root, version):
    """{kind: {"model_identifier", "capabilities": {flag: value in effect},
    "flags": {flag: {"value", "declared"}}, "other_attributes": {name:
    text}}} of the interface elements as written, and the problems found:
    a flag the element does not declare has its FMI default (false, 0, or
    None for fixedInternalStepSize, which has none)."""
    major = version.split(".")[0]
    kinds, problems = {}, []
    table = _CAPABILITIES.get(major)
    for element in root:
        tag = element.tag if isinstance(element.tag, str) else ""
        if tag not in _KIND_NAMES:
            continue
        flags, names = {}, [] if table is None else table["common"] + table.get(tag, [])
        for flag in names:
            raw = element.get(flag)
            if raw is None:
                flags[flag] = {"value": _NUMERIC[flag][1] if flag in _NUMERIC else False, "declared": False}
                continue
            value, problem = _flag_value(flag, raw)
            if problem:
                problems.append(f"{tag} {flag}: {problem}")
            flags[flag] = {"value": value, "declared": True}
        other = {k: v for k, v in element.attrib.items() if k not in names and k != "modelIdentifier"}
        kinds[_KIND_NAMES[tag]] = {"model_identifier": element.get("modelIdentifier"),
                                   "capabilities": {k: f["value"] for k, f in flags.items()}, "flags": flags,
                                   "other_attributes": other}
    if major == "1":  # FMI 1.0: one kind, told by an Implementation element
        kind = "co-simulation" if root.find("Implementation") is not None else "model exchange"
        kinds[kind] = {"model_identifier": root.get("modelIdentifier"), "capabilities": {}, "flags": {},
                       "other_attributes": {}}
    return kinds, problems


def variable_entry(info: VariableInfo) -> dict:
    """One variable as `codesign inspect` lists it (its entry in --json):
    start, min and max as values of the variable's type (floats of
    Real/Float*, ints of Integer/Int*/UInt*/Enumeration, true or false of a
    Boolean), an FMI 3.0 array's start as the list of its values (row-major,
    as written: one value stands for every element), strings, binaries and
    any text that is no such value as written; ``shape`` the array's size
    at the start values of its dimensions."""
    dims = list(info.dimensions)
    return {"name": info.name, "value_reference": info.value_reference, "type": info.type,
            "causality": info.causality, "variability": info.variability, "initial": info.initial,
            "start": _declared_value(info.declared_start, info.type, array=bool(dims)),
            "min": _declared_value(info.declared_min, info.type), "max": _declared_value(info.declared_max, info.type),
            "unit": info.unit, "display_unit": info.display_unit,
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
    kinds, problems = _capabilities(root, md.fmiVersion)
    info = FMUInfo(str(path), md.fmiVersion, md.modelName or "", md.description or "", md.guid, md.generationTool,
                   md.generationDateAndTime, kinds, platforms, binaries,
                   f"{fmpy.platform} ({fmpy.platform_tuple})", fmpy.platform in platforms, experiment, units,
                   variables, continuous_states=md.numberOfContinuousStates,
                   event_indicators=md.numberOfEventIndicators, warnings=list(model.warnings) + problems)
    if not info.kinds:
        info.warnings.append("declares no CoSimulation, ModelExchange or ScheduledExecution interface")
    elif not info.runnable and "scheduled execution" in info.kinds:
        info.warnings.append(SCHEDULED_EXECUTION_ONLY)
    if not info.runs_here:
        info.warnings.append(f"no binary for this platform ({fmpy.platform}); binaries for: "
                             f"{', '.join(binaries) or 'none'}")
    return info


# -- text ---------------------------------------------------------------------

def _value_text(value) -> str:
    """A value as inspect prints it: true/false, a float in the fewest digits that read back to it, a list
    space-separated as FMI 3.0 writes it."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    if isinstance(value, (list, tuple)):
        return " ".join(_value_text(v) for v in value)
    return str(value)


def _cell(value, width=60):
    text = _value_text(value).replace("|", "\\|").replace("\n", " ")
    return text if len(text) <= width else text[:width - 3] + "..."


def _table(head, rows):
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _capability_lines(kind, spec) -> list:
    """The flags of one kind: declared ones with their value, the others marked as FMI defaults."""
    flags, other = spec["flags"], spec["other_attributes"]
    if not flags and not other:
        return []
    declared = sum(f["declared"] for f in flags.values())
    lines = ["", f"Capabilities ({kind}): {declared} of {len(flags)} declared, the others at their FMI defaults", ""]
    width = max(len(k) for k in list(flags) + list(other))
    for name, flag in flags.items():
        if flag["declared"]:
            lines.append(f"  {name:<{width}}  {_value_text(flag['value'])}")
        else:
            value = _value_text(flag["value"])
            lines.append(f"  {name:<{width}}  {value + '  ' if value else ''}"
                         f"({'FMI default, not declared' if value else 'not declared, no default'})")
    lines += [f"  {name:<{width}}  {text}  (declared, not an FMI capability flag)" for name, text in other.items()]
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
    summary += [("continuous states", str(info.continuous_states)), ("event indicators", str(info.event_indicators))]
    width = max(len(k) for k, _ in summary)
    lines = [info.path] + [f"  {k:<{width}}  {v}" for k, v in summary]
    for kind, spec in info.kinds.items():
        lines += _capability_lines(kind, spec)
    if info.warnings:
        lines += ["", "Warnings", ""] + [f"  {w}" for w in info.warnings]
    groups = [("Parameters", info.parameters, ["name", "type", "start", "min", "max", "unit", "variability",
                                               "causality", "description"]),
              ("Inputs", info.inputs, ["name", "type", "start", "min", "max", "unit", "variability", "description"]),
              ("Outputs", info.outputs, ["name", "type", "unit", "variability", "start", "description"])]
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
