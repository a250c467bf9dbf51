"""Units of FMU variables: the FMU's unit definitions (FMI 2.0/3.0
``UnitDefinitions``: base-unit exponents, factor and offset, display units)
and the conversion between the value a user types in a scenario and the
value the FMU receives.

Three numbers describe one variable (docs/vendor_fmus.md):

* the typed value ``t``, in the *typed unit* (default: the SI unit of the
  FMU's unit, with angles in degrees; a scenario may name another one);
* the internal value ``q = factor * t`` that codesign computes with (SI,
  except that a typed unit with an offset, such as degC, keeps it:
  ``SI = q + offset``);
* the FMU value ``f = scale * q + shift``, in the FMU's declared unit.

A value in SI is ``factor_U * f + offset_U`` for an FMU unit U
(``BaseUnit`` factor and offset), and a display unit D of U shows
``factor_D * f + offset_D``.  Units the FMU does not define are taken as
declared, with factor 1 (values typed in the FMU's unit), except ``rad``,
typed in degrees as everywhere in codesign.

Plain functions over fmpy's model description objects; nothing here
imports fmpy.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["UnitDef", "TypedUnit", "unit_table", "si_name", "typed_unit", "internal_unit", "parse_unit", "unit_product",
           "unit_ratio", "declared_unit", "SCALED_UNITS", "DEG", "BASE", "DERIVED"]

DEG = math.pi / 180.0
#: The SI base units, in the order of FMI's BaseUnit exponents (and of every exponent tuple here).
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: Derived SI units :func:`parse_unit` knows, as base-unit exponents.
DERIVED = {"N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
           "Pa": {"kg": 1, "m": -1, "s": -2}, "Hz": {"s": -1}}
ANGLE = (0, 0, 0, 0, 0, 0, 0, 1)
#: Units an external plant's declarations may use besides SI expressions: name -> (SI unit, SI per unit)
SCALED_UNITS = {"mm": ("m", 1e-3), "cm": ("m", 1e-2), "km": ("m", 1e3), "g": ("kg", 1e-3), "deg": ("rad", DEG),
                "ms": ("s", 1e-3), "min": ("s", 60.0), "h": ("s", 3600.0), "kN": ("N", 1e3), "kW": ("W", 1e3),
                "kPa": ("Pa", 1e3), "bar": ("Pa", 1e5), "rpm": ("rad/s", 2 * math.pi / 60), "L": ("m3", 1e-3)}


@dataclass(frozen=True)
class UnitDef:
    """One unit of the FMU's UnitDefinitions: ``SI = factor * value + offset``."""
    name: str
    exponents: tuple
    factor: float = 1.0
    offset: float = 0.0
    display: tuple = ()      # (name, factor, offset): shown = factor * value + offset


@dataclass(frozen=True)
class TypedUnit:
    """How a variable's values are typed and converted.

    name : the typed unit; factor: q = factor * t; offset: SI = q + offset;
    scale, shift: FMU value = scale * q + shift; fmu_unit: the FMU's unit.
    """
    name: str
    factor: float = 1.0
    offset: float = 0.0
    scale: float = 1.0
    shift: float = 0.0
    fmu_unit: str = ""

    @property
    def identity(self) -> bool:
        """True when the FMU value equals the internal value."""
        return self.scale == 1.0 and self.shift == 0.0

    def to_fmu(self, q):
        return self.scale * q + self.shift

    def from_fmu(self, f):
        return (f - self.shift) / self.scale

    def to_internal(self, t):
        return self.factor * t

    def from_internal(self, q):
        return q / self.factor


def unit_table(model_description) -> dict:
    """The FMU's unit definitions by name (fmpy ModelDescription in)."""
    table = {}
    for u in getattr(model_description, "unitDefinitions", None) or ():
        b = u.baseUnit
        if b is None:
            exps, factor, offset = (0,) * len(BASE), 1.0, 0.0
        else:
            exps = tuple(int(getattr(b, n, 0) or 0) for n in BASE)
            factor, offset = float(b.factor if b.factor is not None else 1.0), float(b.offset or 0.0)
        display = tuple((d.name, float(d.factor if d.factor is not None else 1.0), float(d.offset or 0.0))
                        for d in u.displayUnits)
        table[u.name] = UnitDef(u.name, exps, factor, offset, display)
    return table


def si_name(exponents) -> str:
    """The SI unit of base-unit exponents, e.g. (1, 1, -2, 0, ...) -> 'kg.m/s2'."""
    def part(name, e):
        return name if e == 1 else f"{name}{e}"

    num = [part(n, e) for n, e in zip(BASE, exponents) if e > 0]
    den = [part(n, -e) for n, e in zip(BASE, exponents) if e < 0]
    text = ".".join(num) or "1"
    return text + ("/" + ".".join(den) if den else "")


def _candidates(table, fmu: UnitDef):
    """Units a value of ``fmu`` may be typed in: name -> (SI factor, SI offset)."""
    out = {si_name(fmu.exponents): (1.0, 0.0)}
    if fmu.exponents == ANGLE:
        out["deg"] = (DEG, 0.0)
    for u in table.values():
        if u.exponents != fmu.exponents:
            continue
        out.setdefault(u.name, (u.factor, u.offset))
        for name, dfac, doff in u.display:
            # shown = dfac * v + doff, SI = u.factor * v + u.offset
            out.setdefault(name, (u.factor / dfac, u.offset - u.factor * doff / dfac))
    out[fmu.name] = (fmu.factor, fmu.offset)
    return out


def typed_unit(table: dict, fmu_unit: str | None, requested: str | None = None,
               display_unit: str | None = None) -> TypedUnit:
    """The typed unit of a variable declared in ``fmu_unit``.

    ``requested``: None for the default (the SI unit, degrees for angles),
    ``"display"`` for the variable's declared display unit, or a unit name:
    the FMU's unit, one of its display units, another unit the FMU defines
    with the same base units, or the SI unit.  Raises ValueError naming the
    choices when the unit cannot be converted.
    """
    fmu_unit = fmu_unit or ""
    if requested == "display":
        if not display_unit:
            raise ValueError(f"the variable declares no display unit (its unit is {fmu_unit or 'none'})")
        requested = display_unit
    fmu = table.get(fmu_unit)
    if fmu is None and _dimensionless(fmu_unit) and _dimensionless(requested):
        return TypedUnit(fmu_unit, fmu_unit=fmu_unit)  # "1" typed for a variable without a unit
    if fmu is None:  # undefined: values as declared; rad typed in degrees
        if requested is None:
            return TypedUnit("deg", DEG, fmu_unit=fmu_unit) if fmu_unit == "rad" else TypedUnit(fmu_unit,
                                                                                                 fmu_unit=fmu_unit)
        if requested == fmu_unit:
            return TypedUnit(fmu_unit, fmu_unit=fmu_unit)
        if fmu_unit == "rad" and requested == "deg":
            return TypedUnit("deg", DEG, fmu_unit=fmu_unit)
        raise ValueError(f"cannot convert {requested!r} to {fmu_unit or 'no unit'}: the FMU does not define "
                         f"{'the unit ' + repr(fmu_unit) if fmu_unit else 'a unit for it'}")
    choices = _candidates(table, fmu)
    if requested is None:
        if fmu.exponents == ANGLE:
            name = "deg"
        elif fmu.factor == 1.0 and fmu.offset == 0.0:
            name = fmu.name
        else:
            name = si_name(fmu.exponents)
        requested = name
        factor, offset = choices[name] if name != fmu.name else (1.0, 0.0)
    elif requested in choices:
        factor, offset = choices[requested]
    else:
        other = table.get(requested)
        why = (f"{requested} is {si_name(other.exponents)}, {fmu_unit} is {si_name(fmu.exponents)}"
               if other is not None else f"the FMU does not define {requested!r}")
        raise ValueError(f"cannot type a value in {fmu_unit!r} in {requested!r} ({why}); "
                         f"the typed unit may be one of: {', '.join(sorted(choices))}")
    # FMU value f: SI = fmu.factor * f + fmu.offset = q + offset  ->  f = (q + offset - fmu.offset) / fmu.factor
    scale = 1.0 / fmu.factor
    shift = (offset - fmu.offset) / fmu.factor
    if abs(scale - 1.0) < 1e-15 and abs(shift) < 1e-15:
        scale, shift = 1.0, 0.0
    return TypedUnit(requested, factor, offset, scale, shift, fmu_unit)


def internal_unit(unit: TypedUnit, table: dict) -> str:
    """The unit of the internal value of a variable typed in ``unit``
    (a :class:`TypedUnit` of :func:`typed_unit` over the FMU's ``table``):
    the typed unit itself when it converts by factor 1, offset or not (the
    internal value q = t keeps a typed offset: 25 typed in degC is 25 degC
    inside), else the SI unit of the FMU's unit (an FMU unit the table
    does not define converts by factor 1 except rad typed in deg, whose
    internal value is in rad)."""
    if unit.factor == 1.0:
        return unit.name
    fmu = table.get(unit.fmu_unit)
    return si_name(fmu.exponents) if fmu is not None else unit.fmu_unit


def _dimensionless(unit) -> bool:
    return unit in (None, "", "1")


def _operand(unit: str) -> str:
    return f"({unit})" if "/" in unit else unit


def unit_product(a: str | None, b: str | None) -> str:
    """The unit of a product of two quantities; None, "" (a variable without
    a unit) and "1" are dimensionless."""
    parts = [_operand(u) for u in (a, b) if not _dimensionless(u)]
    return ".".join(parts) or "1"


def unit_ratio(num: str | None, den: str | None) -> str:
    """The unit of num / den (gains: input per measured signal); None, ""
    and "1" are dimensionless."""
    num = "1" if _dimensionless(num) else num
    return num if _dimensionless(den) else f"({num})/({den})"


def parse_unit(text: str) -> dict:
    """SI base-unit exponents of a unit string: ``"m/s2"``, ``"(m/s)/(rad/s)"``,
    ``"N.m.s/rad"``, ``"1/rad^2"``, ``"kg/m3"``, ``"1"``.  Symbols: kg, m, s,
    A, K, mol, cd, rad and N, J, W, Pa, Hz; a trailing integer or ``^n``
    is an exponent; ``.`` or ``*`` multiply; ``/`` divides what follows.
    Raises ValueError for anything else."""
    tokens = re.findall(r"\s*([A-Za-z]+(?:\^?-?\d+)?|\d+|[()./*])", text)
    if "".join(tokens) != re.sub(r"\s+", "", text):
        raise ValueError(f"unit {text!r}: cannot parse")
    pos = 0

    def add(a, b, sign=1):
        out = dict(a)
        for k, v in b.items():
            out[k] = out.get(k, 0) + sign * v
        return {k: v for k, v in out.items() if v}

    def factor():
        nonlocal pos
        if pos >= len(tokens):
            raise ValueError(f"unit {text!r}: ends early")
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            value = product()
            if pos >= len(tokens) or tokens[pos] != ")":
                raise ValueError(f"unit {text!r}: missing ')'")
            pos += 1
            return value
        if tok.isdigit():
            if tok != "1":
                raise ValueError(f"unit {text!r}: a number other than 1")
            return {}
        m = re.fullmatch(r"([A-Za-z]+?)(\^?(-?\d+))?", tok)
        if m is None:
            raise ValueError(f"unit {text!r}: unexpected {tok!r}")
        symbol, power = m.group(1), int(m.group(3)) if m.group(3) else 1
        if symbol in BASE:
            base = {symbol: 1}
        elif symbol in DERIVED:
            base = DERIVED[symbol]
        else:
            raise ValueError(f"unit {text!r}: unknown symbol {symbol!r}")
        return {k: v * power for k, v in base.items()}

    def product():
        nonlocal pos
        value = factor()
        while pos < len(tokens) and tokens[pos] in ".*/":
            op = tokens[pos]
            pos += 1
            value = add(value, factor(), -1 if op == "/" else 1)
        return value

    result = product()
    if pos != len(tokens):
        raise ValueError(f"unit {text!r}: unexpected {tokens[pos]!r}")
    return result


def declared_unit(text: str) -> UnitDef:
    """The unit an external plant's declaration types its values in
    (codesign.declared): ``SI = factor * value``.  "" and "1" are
    dimensionless; SCALED_UNITS (mm, deg, ...) or an SI expression of
    :func:`parse_unit`.  ValueError names the choices for anything else."""
    if text in ("", "1"):
        return UnitDef(text, (0,) * len(BASE))
    si, factor = SCALED_UNITS.get(text, (text, 1.0))
    try:
        exponents = parse_unit(si)
    except ValueError:
        raise ValueError(f"unknown unit {text!r}: use an SI expression (kg, m, s, A, K, mol, cd, rad, N, J, W, Pa, "
                         f"Hz with . / and exponents, e.g. m/s2), 1 for none, or one of "
                         f"{', '.join(SCALED_UNITS)}") from None
    return UnitDef(text, tuple(exponents.get(b, 0) for b in BASE), factor)
