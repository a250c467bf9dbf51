"""What an FMU declares, read from its archive without extracting or
loading the binary: one :class:`VariableInfo` per variable, the names they
resolve (FMI 3.0 array elements included) and, in :class:`FMUDescription`,
the interfaces, the binary for this platform and the unit definitions.

modelDescription.xml is read by fmpy's reader
(:func:`fmpy.model_description.read_model_description`, which also checks
it against the FMI schema for ``codesign inspect``); lxml parses the file
itself only to say why fmpy could not read it.  The plant
(:mod:`codesign.plant`), the scenario checks, the exports and ``codesign
inspect`` (:mod:`codesign.fmuinfo`) all read an FMU through this module,
so a broken file is the same :class:`~codesign.errors.FMUError` everywhere.
"""
from __future__ import annotations

import pathlib
import re
import zipfile
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .errors import FMUError
from .specs import INTEGRATORS, INTERFACES
from .units import TypedUnit, typed_unit, unit_table

__all__ = ["VariableInfo", "VariableRef", "ModelFile", "FMUDescription", "open_model_description",
           "read_variables", "describe_fmu", "resolve_name", "FLOAT64_TYPES", "FLOAT_TYPES", "INTEGER_TYPES",
           "SCHEDULED_EXECUTION_ONLY"]

# Variable types a float64 buffer holds (FMI 2.0 Real, FMI 3.0 Float64) and
# the ones that can be set and read by name (also FMI 3.0 Float32).
FLOAT64_TYPES = ("Real", "Float64")
FLOAT_TYPES = FLOAT64_TYPES + ("Float32",)
# Integer variable types (FMI 2.0 Integer, FMI 3.0 Int8 ... UInt64)
INTEGER_TYPES = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
# Variable types whose start, min and max are numbers (FMI 2.0 and 3.0)
_NUMERIC_TYPES = frozenset(FLOAT_TYPES + INTEGER_TYPES)
# An FMI 3.0 FMU whose one interface is ScheduledExecution (inspect and the plant say it alike)
SCHEDULED_EXECUTION_ONLY = ("declares only scheduled execution (FMI 3.0), which codesign cannot run "
                            "(it runs co-simulation and model exchange)")
_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>\s*\d+\s*(?:,\s*\d+\s*)*)\]$")


@dataclass(frozen=True)
class VariableInfo:
    """One FMU variable as declared in modelDescription.xml.

    ``shape`` is () for a scalar; an FMI 3.0 array has its dimensions there,
    ``start`` None and its start values (row-major) in ``start_values``.
    ``dimensions`` are the array's dimensions as declared: an int for a
    fixed size, the name of the structural parameter that holds it
    otherwise.  ``start``, ``min`` and ``max`` are numbers for a numeric
    scalar (a Boolean's start is True for "true" or "1", else False), None
    where none is declared or the text is no number; ``declared_start``,
    ``declared_min`` and ``declared_max`` are the attributes as written.
    Min, max, unit and display unit come from the declared type
    (TypeDefinitions) where the variable gives none.
    """
    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None
    start: float | bool | None
    min: float | None
    max: float | None
    unit: str | None
    description: str
    shape: tuple = ()
    start_values: tuple | None = None
    display_unit: str | None = None
    dimensions: tuple = ()
    declared_start: str | None = None
    declared_min: str | None = None
    declared_max: str | None = None

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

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
    def settable_before_init(self) -> bool:
        """Parameters and inputs that FMI 2.0 and 3.0 let the master set before exitInitializationMode
        (what :class:`~codesign.plant.FMUPlant` sets on reset)."""
        if self.variability == "constant":
            return False
        if self.causality == "parameter":
            return self.variability in ("fixed", "tunable")
        return self.causality == "input" or (self.initial == "exact" and self.causality != "calculatedParameter")

    @property
    def settable(self) -> bool:
        """A parameter (or FMI 3.0 structural parameter) an importer may set before
        initialisation: the parameters ``codesign inspect`` and the exports count as settable."""
        return (self.causality in ("parameter", "structuralParameter") and self.variability in ("fixed", "tunable")
                and self.initial in (None, "exact", "approx"))


@dataclass(frozen=True)
class VariableRef:
    """A name resolved against the FMU: the variable, the flat (row-major)
    element index for an array element (None for a scalar or a whole
    array), and the unit conversion."""
    name: str
    info: VariableInfo
    index: int | None
    unit: TypedUnit

    @property
    def fmu_name(self) -> str:
        if self.index is None:
            return self.info.name
        idx = np.unravel_index(self.index, self.info.shape)
        return f"{self.info.name}[{','.join(str(i + 1) for i in idx)}]"

    @property
    def scalar(self) -> bool:
        return self.index is not None or not self.info.shape

    def fmu_value(self, q):
        """An internal value (or sequence of them) in the FMU's unit."""
        if self.unit.identity:
            return q
        if isinstance(q, (list, tuple, np.ndarray)):
            return [self.unit.to_fmu(float(v)) for v in q]
        return self.unit.to_fmu(q)

    def start(self):
        """The declared start value of this scalar or element, in internal units (None if none)."""
        info = self.info
        if self.index is not None:
            value = None if info.start_values is None else info.start_values[self.index]
        else:
            value = info.start
        return None if value is None else self.unit.from_fmu(value)


@dataclass(frozen=True)
class ModelFile:
    """An FMU's model description as fmpy reads it (``md``), with the names
    in the archive and, for ``codesign inspect``, the bytes of
    modelDescription.xml and the problems the FMI schema finds in it."""
    path: pathlib.Path
    md: object
    names: list
    xml: bytes | None = None
    warnings: tuple = ()
    unsigned_bounds: Mapping | None = None  # value reference -> (min, max) of FMI 3.0 UInt* variables, as written

    @property
    def binary_folders(self) -> list:
        """The binaries/ folders of the archive that hold files (win64, x86_64-linux, ...)."""
        return sorted({n.split("/")[1] for n in self.names if n.startswith("binaries/") and n.count("/") >= 2
                       and not n.endswith("/")})

    def variables(self, strict: bool = True) -> list:
        """VariableInfo of every variable fmpy read, in declaration order.

        A start, min or max that is not a number raises FMUError, unless not
        ``strict`` (``codesign inspect`` shows the text as written)."""
        out = []
        for v in self.md.modelVariables:
            try:
                out.append(_variable_info(self.md, v, strict, (self.unsigned_bounds or {}).get(v.valueReference)))
            except ValueError as exc:
                raise FMUError(f"{self.path}: {v.name}: {exc}") from None
        return out


def open_model_description(path, inspect: bool = False) -> ModelFile:
    """Opens the FMU once and has fmpy read its modelDescription.xml.

    FMUError naming the file and the reason for a missing file, a folder, a
    file that is not a zip archive or a damaged one, no modelDescription.xml
    at the root, malformed XML, a foreign root element, an unknown FMI
    version or anything else fmpy cannot read.  With ``inspect`` the
    description is also checked against the FMI schema (its problems become
    ``warnings``) and the bytes of modelDescription.xml are kept.
    """
    from fmpy.model_description import ValidationError, read_model_description

    path = pathlib.Path(path)
    if not path.exists():
        raise FMUError(f"{path}: FMU not found (file not found)")
    if path.is_dir():
        raise FMUError(f"{path}: is a folder, not an FMU file (an FMU is a zip archive ending in .fmu)")
    warnings, md, xml = [], None, None
    with open(path, "rb") as f:
        if not zipfile.is_zipfile(f):
            raise FMUError(f"{path}: not an FMU: not a zip archive (an FMU is a zip file with modelDescription.xml "
                           "at its root)")
        try:
            with zipfile.ZipFile(f) as zf:
                names = zf.namelist()
                if "modelDescription.xml" not in names:
                    nested = [n for n in names if n.endswith("/modelDescription.xml")]
                    hint = f"; found {nested[0]}: the folder was zipped instead of its content" if nested else ""
                    raise FMUError(f"{path}: not a readable FMU: no modelDescription.xml at the root of the "
                                   f"archive{hint}")
                if inspect:
                    try:
                        md = read_model_description(f, validate=True)
                    except ValidationError as exc:
                        warnings += [f"modelDescription.xml does not validate against the FMI schema: {p}"
                                     for p in exc.problems]
                    except Exception as exc:  # fmpy raises bare Exceptions (e.g. a missing buildDescription.xml)
                        warnings.append(f"fmpy: {exc}")
                if md is None:
                    try:
                        md = read_model_description(f, validate=False)
                    except Exception as exc:  # fmpy raises bare Exceptions for foreign archives
                        raise _unreadable(path, zf, exc) from None
                if inspect:
                    xml = zf.read("modelDescription.xml")
                unsigned = _unsigned_bounds(zf, md)
        except zipfile.BadZipFile as exc:
            raise FMUError(f"{path}: not an FMU: damaged zip archive ({exc})") from None
    return ModelFile(path, md, names, xml, tuple(warnings), unsigned)


def _unsigned_bounds(zf, md) -> dict:
    """min and max as written of the FMI 3.0 UInt8 ... UInt64 variables, by value reference: fmpy's reader
    (0.3.32) leaves them out."""
    if not any(v.type.startswith("UInt") for v in md.modelVariables):
        return {}
    from lxml import etree

    root = etree.fromstring(zf.read("modelDescription.xml"))
    return {int(e.get("valueReference")): (e.get("min"), e.get("max")) for e in root.iterfind("ModelVariables/*")
            if isinstance(e.tag, str) and e.tag.startswith("UInt") and e.get("valueReference") is not None}


def _unreadable(path, zf, exc) -> FMUError:
    """Why fmpy could not read modelDescription.xml: malformed XML, a foreign
    root element, an unknown FMI version, or fmpy's own reason (BadZipFile
    if it is the archive that is damaged)."""
    from lxml import etree

    try:
        root = etree.fromstring(zf.read("modelDescription.xml"))
    except etree.XMLSyntaxError as err:
        return FMUError(f"{path}: modelDescription.xml is not well-formed XML: {err}")
    if root.tag != "fmiModelDescription":
        return FMUError(f"{path}: modelDescription.xml: root element <{root.tag}>, expected <fmiModelDescription>")
    version = root.get("fmiVersion")
    if version not in ("1.0", "2.0") and not (version or "").startswith("3."):
        return FMUError(f"{path}: modelDescription.xml: fmiVersion {version!r} is not supported (1.0, 2.0 or 3.x)")
    return FMUError(f"{path}: not a readable FMU: {exc}")


def read_variables(path) -> dict[str, VariableInfo]:
    """The declared variables of an FMU, by name."""
    return {info.name: info for info in open_model_description(path).variables()}


def _number(text):
    return None if text is None or text == "" else float(text)


def _variable_info(md, v, strict: bool = True, own_bounds=None) -> VariableInfo:
    own_min, own_max = (v.min, v.max) if own_bounds is None else own_bounds
    declared = v.declaredType
    if declared is None:
        unit, display, lo_text, hi_text = v.unit or None, v.displayUnit or None, own_min, own_max
    else:  # the declared type's attributes unless the variable has its own
        unit, display = v.unit or declared.unit, v.displayUnit or declared.displayUnit
        lo_text = getattr(declared, "min", None) if own_min is None else own_min
        hi_text = getattr(declared, "max", None) if own_max is None else own_max
    shape = tuple(v.shape or ())
    dims = () if not v.dimensions else tuple(
        d.start if d.start is not None else d.variable.name if d.variable is not None else f"vr {d.valueReference}"
        for d in v.dimensions)
    start = start_values = lo = hi = None
    if v.type in _NUMERIC_TYPES:
        try:
            if v.start is not None and v.start != "":
                if shape:
                    values = tuple(float(s) for s in str(v.start).split())
                    n = int(np.prod(shape))
                    start_values = values * n if len(values) == 1 else values  # one start value for all elements
                else:
                    start = float(v.start)
            lo, hi = _number(lo_text), _number(hi_text)  # a declared type's bounds hold for its variables
        except ValueError:
            if strict:
                raise
    elif v.type == "Boolean" and not shape and v.start is not None and v.start != "":
        start = v.start in ("true", "1")
    return VariableInfo(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, start, lo, hi,
                        unit, v.description or "", shape, start_values, display, dims, v.start, lo_text, hi_text)


def resolve_name(variables: Mapping[str, VariableInfo], fmu_name: str):
    """(VariableInfo, flat element index or None) for an FMU name or an FMI
    3.0 array element ``A[i,j]`` (1-based, row-major); None if neither."""
    info = variables.get(fmu_name)
    if info is not None:
        return info, None
    m = _ELEMENT.match(fmu_name)
    if not m:
        return None
    info = variables.get(m.group("base").strip())
    if info is None or not info.shape:
        return None
    idx = tuple(int(i) - 1 for i in m.group("index").split(","))
    if len(idx) != len(info.shape) or any(not 0 <= i < n for i, n in zip(idx, info.shape)):
        raise FMUError(f"{fmu_name}: index out of range for {info.name} of shape "
                       f"{'x'.join(map(str, info.shape))} (indices start at 1)")
    return info, int(np.ravel_multi_index(idx, info.shape))


@dataclass
class FMUDescription:
    """What is known of an FMU without loading its binary."""
    path: pathlib.Path
    model_description: object
    fmi_version: int
    variables: dict
    units: dict
    interfaces: tuple        # of INTERFACES the FMU declares
    binaries: dict           # interface -> path of this platform's binary inside the zip
    platforms: tuple         # binary folders present (win64, x86_64-linux, ...), "c-code" for sources

    def interface_for(self, interface: str | None = None, integrator: str | None = None) -> str:
        """The interface a plant uses, or FMUError saying why none fits.

        Co-simulation unless model exchange is asked for (``interface =
        "model_exchange"``, or an ``integrator``)."""
        if interface is not None and interface not in INTERFACES:
            raise FMUError(f"{self.path}: interface {interface!r} is not one of {', '.join(INTERFACES)}")
        if integrator is not None and integrator not in INTEGRATORS:
            raise FMUError(f"{self.path}: integrator {integrator!r} is not one of {', '.join(INTEGRATORS)}")
        if interface == "co_simulation" and integrator is not None:
            raise FMUError(f"{self.path}: an integrator ({integrator}) is for model exchange; "
                           "a co-simulation FMU integrates itself")
        chosen = interface or ("model_exchange" if integrator else "co_simulation")
        if chosen not in self.interfaces:
            if chosen == "co_simulation":
                if "model_exchange" in self.interfaces:
                    hint = ("the FMU supports model exchange only: choose an integrator in the scenario "
                            "([plant] interface = \"model_exchange\" and integrator = \"cvode\")")
                elif getattr(self.model_description, "scheduledExecution", None) is not None:
                    hint = f"the FMU {SCHEDULED_EXECUTION_ONLY}"
                else:
                    hint = "the FMU declares neither interface"
                raise FMUError(f"{self.path}: co-simulation required but the FMU has no co-simulation "
                               f"interface; {hint}")
            raise FMUError(f"{self.path}: model exchange requested but the FMU has no model-exchange interface "
                           "(it is co-simulation only: leave out [plant] interface and integrator)")
        if chosen not in self.binaries:
            from fmpy import platform, platform_tuple

            here = platform_tuple if self.fmi_version == 3 else platform
            raise FMUError(f"{self.path}: no binary for this platform ({here}); the FMU has: "
                           f"{', '.join(self.platforms) or 'none'}")
        return chosen

    def typed_unit(self, info: VariableInfo, requested: str | None = None) -> TypedUnit:
        try:
            return typed_unit(self.units, info.unit, requested, info.display_unit)
        except ValueError as exc:
            raise FMUError(f"{info.name}: {exc}") from None

    def resolve(self, name: str, fmu_name: str | None = None, unit: str | None = None) -> VariableRef:
        """A codesign name (mapped to ``fmu_name``, default itself) resolved
        to the FMU's variable, with its typed unit."""
        fmu_name = fmu_name or name
        found = resolve_name(self.variables, fmu_name)
        if found is None:
            raise FMUError(f"{self.path}: no variable named {fmu_name!r}")
        info, index = found
        return VariableRef(name, info, index, self.typed_unit(info, unit))


def describe_fmu(path) -> FMUDescription:
    """Reads an FMU's model description and its zip listing (FMUError if it
    is missing, not a zip or not an FMU)."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    path = pathlib.Path(path)
    model = open_model_description(path)
    md = model.md
    if md.fmiVersion == "2.0":
        version = 2
    elif md.fmiVersion.startswith("3."):
        version = 3
    else:
        raise FMUError(f"{path}: FMI {md.fmiVersion} FMUs are not supported (FMI 2.0 and 3.0 are)")
    names = set(model.names)
    here = platform_tuple if version == 3 else platform
    interfaces, binaries = [], {}
    for kind, element in (("co_simulation", md.coSimulation), ("model_exchange", md.modelExchange)):
        if element is None:
            continue
        interfaces.append(kind)
        binary = f"binaries/{here}/{element.modelIdentifier}{sharedLibraryExtension}"
        if binary in names:
            binaries[kind] = binary
    platforms = model.binary_folders
    if any(n.startswith("sources/") and n.endswith(".c") for n in names):
        platforms.append("c-code (sources only: not compiled by codesign)")
    variables = {info.name: info for info in model.variables()}
    return FMUDescription(path, md, version, variables, unit_table(md), tuple(interfaces), binaries,
                          tuple(platforms))
