"""What an external plant declares in its scenario in place of an FMU's
model description (``[plant] external = true``, docs/lab.md).

A rig in a lab, or a simulator that is not an FMU, has no
modelDescription.xml: its scenario declares each variable the study uses
-- name, unit, start (the nominal value), bounds and a description -- in
``[plant.variables]``, and the rig's controller parameters the same way
in ``[rig.controller]`` (codesign.cases.external).  :func:`describe_declared`
turns the plant's declarations into a :class:`DeclaredPlant`, an
:class:`~codesign.modeldesc.FMUDescription` with no archive behind it, so
that the binding pass, the study and the exports read an external plant
exactly as they read an FMU.  Values are typed in the declared unit and
held SI inside.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass, field

from .modeldesc import FMUDescription, VariableInfo
from .specs import ParameterSpec
from .units import BASE, UnitDef, si_name

__all__ = ["EXTERNAL", "Declaration", "DeclaredPlant", "describe_declared", "DECLARATION_KEYS", "CAUSALITIES",
           "declared_info"]

#: Scenario.fmu of an external plant
EXTERNAL = "external"
#: the keys of one declaration
DECLARATION_KEYS = ("unit", "start", "min", "max", "description", "causality")
#: what a plant variable may be: a parameter the study sets, or an output the rig measures
CAUSALITIES = ("parameter", "output")


@dataclass(frozen=True)
class Declaration:
    """One declared variable: typed ``start``, ``min`` and ``max`` (None
    for an output) in ``unit`` (SI = unit.factor * value)."""
    name: str
    where: str
    unit: UnitDef
    start: float | None
    min: float | None
    max: float | None
    description: str = ""
    causality: str = "parameter"

    @property
    def si_unit(self) -> str:
        """The SI unit of the values held inside ("" for none)."""
        return "" if self.unit.name in ("", "1") else si_name(self.unit.exponents)

    def parameter_spec(self) -> ParameterSpec:
        """The declaration as a controller parameter's spec (typed values, factor to SI)."""
        return ParameterSpec(self.name, self.start, self.min, self.max, self.unit.name, self.description,
                             self.unit.factor)


@dataclass
class DeclaredPlant(FMUDescription):
    """The model description an external plant's declarations make: each
    name resolves to its variable, typed in its declared unit."""
    typed_units: dict = field(default_factory=dict)  # name -> the declared unit

    def resolve(self, name, fmu_name=None, unit=None):
        return super().resolve(name, fmu_name, unit or self.typed_units.get(fmu_name or name))


def describe_declared(source, declarations) -> DeclaredPlant:
    """The DeclaredPlant of ``declarations`` (name -> Declaration) of the scenario file ``source``."""
    variables, units, typed = {}, {}, {}
    for i, d in enumerate(declarations.values()):
        si = d.si_unit
        if si:
            units.setdefault(si, UnitDef(si, d.unit.exponents))
            units.setdefault(d.unit.name, d.unit)
        f = d.unit.factor

        def to_si(value):
            return None if value is None else value * f

        output = d.causality == "output"
        variables[d.name] = VariableInfo(
            d.name, i, "Real", d.causality, "continuous" if output else "tunable", None if output else "exact",
            to_si(d.start), to_si(d.min), to_si(d.max), si, d.description,
            declared_start=None if d.start is None else repr(to_si(d.start)),
            declared_min=None if d.min is None else repr(to_si(d.min)),
            declared_max=None if d.max is None else repr(to_si(d.max)))
        typed[d.name] = d.unit.name if si else None
    return DeclaredPlant(pathlib.Path(str(source)), None, 0, variables, units, (), {}, (), typed)


def declared_info(desc: DeclaredPlant, model_name: str):
    """What the declarations give in place of ``codesign inspect``'s
    FMUInfo (the exports read units and variables from it)."""
    from .fmuinfo import FMUInfo

    units = {name: {"base": {k: e for k, e in zip(BASE, u.exponents) if e}, "factor": u.factor, "offset": u.offset,
                    "display_units": []} for name, u in desc.units.items()}
    return FMUInfo(EXTERNAL, "", model_name, "an external plant (declared in its scenario)", None, None, None, {}, [],
                   [], "", False, {}, units, list(desc.variables.values()))
