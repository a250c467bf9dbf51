"""Units of FMU variables (codesign.units): the unit an internal value is in,
and the unit strings parsed for dimensional analysis.  No FMU is run: the
unit definitions come from the oscillator test FMU's modelDescription.xml
(degC with an offset, K with a degC display unit, mm, N/m with N/mm)."""
import fmpy
import pytest

from codesign.units import BASE, internal_unit, parse_unit, si_name, typed_unit, unit_table

from conftest import REPO


@pytest.fixture(scope="module")
def table():
    md = fmpy.read_model_description(str(REPO / "tests" / "fmus" / "oscillator" / "modelDescription.xml"))
    return unit_table(md)


def _typed_names(table, fmu):
    """Every unit a value declared in the FMU unit ``fmu`` may be typed in."""
    names = {si_name(fmu.exponents)}
    for u in table.values():
        if u.exponents == fmu.exponents:
            names.add(u.name)
            names.update(d[0] for d in u.display)
    return sorted(names)


def test_internal_unit_of_an_offset_unit_keeps_the_offset(table):
    # the internal value of a variable typed in degC is t itself (factor 1): 25 typed is 25 degC inside,
    # so its unit is degC, not K (K would read it as 25 K, 273.15 K off)
    deg_c = typed_unit(table, "degC", "degC")
    assert (deg_c.factor, deg_c.offset) == (1.0, 273.15)
    assert internal_unit(deg_c, table) == "degC"
    assert internal_unit(typed_unit(table, "K", "degC"), table) == "degC"   # K's display unit degC
    assert internal_unit(typed_unit(table, "degC"), table) == "K"           # default: typed in K
    assert internal_unit(typed_unit(table, "mm"), table) == "m"             # default: typed in m
    assert internal_unit(typed_unit(table, "mm", "mm"), table) == "m"       # factor 0.001: inside in m
    assert internal_unit(typed_unit(table, "N/m", "N/mm"), table) == "kg/s2"
    assert internal_unit(typed_unit(table, "rad"), table) == "rad"          # undefined rad, typed in deg
    assert internal_unit(typed_unit(table, "V"), table) == "V"              # undefined: as declared


def test_an_internal_value_read_in_its_internal_unit_is_the_typed_quantity(table):
    """For every FMU unit and every unit its values may be typed in: the
    internal value q = factor t, read in internal_unit, is the SI quantity
    the typed value t stands for."""
    checked = 0
    for fmu in table.values():
        for name in _typed_names(table, fmu):
            typed = typed_unit(table, fmu.name, name)
            inside = typed_unit(table, fmu.name, internal_unit(typed, table))
            for t in (-40.0, 0.0, 25.0):
                q = typed.to_internal(t)
                assert inside.factor * q + inside.offset == pytest.approx(typed.factor * t + typed.offset,
                                                                          abs=1e-12), (fmu.name, name, t)
            checked += 1
    assert checked >= 12


def test_parse_unit_gives_base_exponents():
    assert parse_unit("m/s2") == {"m": 1, "s": -2}
    assert parse_unit("(m/s)/(rad/s)") == {"m": 1, "rad": -1}
    assert parse_unit("N.m.s/rad") == {"kg": 1, "m": 2, "s": -1, "rad": -1}
    assert parse_unit("1/rad^2") == {"rad": -2}
    assert parse_unit("1") == {}
    assert set(parse_unit("W/K")) <= set(BASE)
    for bad in ("degC", "m/", "2/s", "m)"):
        with pytest.raises(ValueError, match="unit"):
            parse_unit(bad)
