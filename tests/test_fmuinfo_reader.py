"""`codesign inspect` (codesign/fmuinfo.py) and the plant (codesign/plant.py)
read an FMU through one reader, codesign/modeldesc.py: every variable
inspect lists is the plant's VariableInfo, and a broken file is the same
error both ways."""
import json
import re
import sys
from types import SimpleNamespace

import pytest

from codesign.errors import FMUError
from codesign.fmuinfo import PARAMETER_CAUSALITIES, format_fmu_info, read_fmu_info, variable_entry
from codesign.modeldesc import describe_fmu, read_variables
from codesign.plant import FMUPlant

from conftest import REPO, zip_files

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

NUMERIC_SCALARS = ("Real", "Integer", "Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                   "Int64", "UInt64")

# FMI 3.0 with an array whose size is held by a structural parameter (no binary: read, never run)
ARRAYS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Arrays" instantiationToken="{0}">
  <CoSimulation modelIdentifier="Arrays" providesDirectionalDerivatives="true"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit></UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="4"/>
    <Float64 name="gains" valueReference="2" causality="parameter" variability="tunable" start="1 2 3" min="-5"
      max="5" unit="m" displayUnit="mm" description="one per axis">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="table" valueReference="3" causality="parameter" variability="fixed" start="0.5">
      <Dimension valueReference="1"/>
      <Dimension start="2"/>
    </Float64>
    <Int32 name="k" valueReference="6" causality="parameter" variability="fixed" start="-2" min="-3" max="3"/>
    <Float64 name="u" valueReference="5" causality="input" variability="continuous" start="0.25" unit="m"/>
    <Float64 name="y" valueReference="4" causality="output" variability="continuous">
      <Dimension start="3"/>
    </Float64>
  </ModelVariables>
  <ModelStructure><Output valueReference="4"/></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(params=["bat", "statespace3", "fmi3 structural arrays"])
def fmu(request, tmp_path):
    if request.param == "bat":
        return request.getfixturevalue("bat_fmu")
    if request.param == "statespace3":
        return build("statespace3")
    return zip_files(tmp_path / "arrays.fmu", {"modelDescription.xml": ARRAYS_XML})


def _numbers(text, size):
    values = [float(s) for s in text.split()]
    return tuple(values * size if len(values) == 1 else values)


def _markdown_rows(report):
    """{section title: [{column: cell}]} of the tables of the inspect report."""
    sections, title, head = {}, None, None
    for line in report.splitlines():
        m = re.match(r"^(Parameters|Inputs|Outputs) \(\d+\)$", line)
        if m:
            title, head = m.group(1), None
            sections[title] = []
        elif title and line.startswith("| "):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            if head is None:
                head = cells
            else:
                sections[title].append(dict(zip(head, cells)))
    return sections


def test_inspect_lists_exactly_the_plants_variables(fmu):
    info = read_fmu_info(fmu)
    variables = read_variables(fmu)
    assert describe_fmu(fmu).variables == variables
    assert [v.name for v in info.variables] == list(variables)
    assert info.variables == list(variables.values())  # one record of a variable, inspect's and the plant's
    for p in info.variables:
        v = SimpleNamespace(**variable_entry(p))  # the variable as inspect shows it
        assert (v.value_reference, v.type, v.causality, v.variability, v.initial) == \
            (p.value_reference, p.type, p.causality, p.variability, p.initial), v.name
        assert (v.unit, v.display_unit, v.description) == (p.unit, p.display_unit, p.description), v.name
        assert v.dimensions == list(p.dimensions) and p.is_array == bool(p.shape), v.name
        assert v.shape == (list(p.shape) if p.dimensions else []), v.name
        if p.shape:  # an array: inspect shows the start as written, the plant has the numbers
            assert p.start is None
            if v.start is None:
                assert p.start_values is None, v.name
            else:
                assert _numbers(v.start, p.size) == p.start_values, v.name
            for shown, number in ((v.min, p.min), (v.max, p.max)):
                assert (shown is None and number is None) or float(shown) == number, v.name
        elif p.type in NUMERIC_SCALARS:
            assert (v.start, v.min, v.max) == (p.start, p.min, p.max), v.name
        if p.shape or p.type in ("String", "Binary", "Clock"):  # shown as written
            assert (v.start, v.min, v.max) == (p.declared_start, p.declared_min, p.declared_max), v.name
    # the --json groups and the Markdown tables of `codesign inspect`
    data = json.loads(info.to_json())
    groups = {"parameters": PARAMETER_CAUSALITIES, "inputs": ("input",), "outputs": ("output",)}
    for key, causalities in groups.items():
        expected = [n for n, p in variables.items() if p.causality in causalities]
        assert [v["name"] for v in data[key]] == expected, key
        for v in data[key]:
            p = variables[v["name"]]
            assert (v["value_reference"], v["type"], v["unit"], v["dimensions"]) == \
                (p.value_reference, p.type, p.unit, list(p.dimensions))
    rows = _markdown_rows(format_fmu_info(info))
    for title, key in (("Parameters", "parameters"), ("Inputs", "inputs"), ("Outputs", "outputs")):
        names = [v["name"] for v in data[key]]
        assert len(rows[title]) == len(names), title
        for row, name in zip(rows[title], names):
            p = variables[name]
            dims = f"[{','.join(map(str, p.dimensions))}]" if p.dimensions else ""
            assert row["name"] == name + dims and row["type"] == p.type and row["unit"] == (p.unit or "")
            assert row["variability"] == p.variability
            if "start" in row and not p.shape and p.start is not None:
                assert float(row["start"]) == pytest.approx(p.start, rel=1e-5), name
            if "start" in row and p.shape and p.declared_start is not None:
                assert row["start"] == p.declared_start


def test_fmi3_array_dimensions_as_declared(tmp_path):
    variables = read_variables(zip_files(tmp_path / "arrays.fmu", {"modelDescription.xml": ARRAYS_XML}))
    table, gains = variables["table"], variables["gains"]
    assert table.dimensions == ("n", 2) and table.shape == (4, 2) and table.start_values == (0.5,) * 8
    assert gains.dimensions == (3,) and gains.start_values == (1.0, 2.0, 3.0)
    assert (gains.min, gains.max, gains.unit, gains.display_unit, gains.description) == (-5.0, 5.0, "m", "mm",
                                                                                          "one per axis")
    assert variables["k"].start == -2.0 and variables["u"].dimensions == () and variables["u"].start == 0.25


TYPED_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Typed" guid="{0}">
  <CoSimulation modelIdentifier="Typed"/>
  <TypeDefinitions>
    <SimpleType name="Mass"><Real quantity="Mass" unit="kg" min="0" max="1000"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="m" valueReference="0" causality="parameter" variability="fixed">
      <Real declaredType="Mass" start="1"/></ScalarVariable>
    <ScalarVariable name="m_small" valueReference="1" causality="parameter" variability="fixed">
      <Real declaredType="Mass" start="1" max="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"""


def test_a_declared_types_range_and_unit_hold_for_its_variables(tmp_path):
    """FMI 2.0 section 2.2.3: a variable's min, max and unit default to its
    declared type's; its own attributes override them."""
    variables = read_variables(zip_files(tmp_path / "typed.fmu", {"modelDescription.xml": TYPED_XML}))
    m, small = variables["m"], variables["m_small"]
    assert (m.min, m.max, m.unit) == (0.0, 1000.0, "kg")
    assert (small.min, small.max, small.unit) == (0.0, 2.0, "kg")


BOOLEANS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Flags" guid="{0}">
  <CoSimulation modelIdentifier="Flags"/>
  <ModelVariables>
    <ScalarVariable name="on" valueReference="0" causality="parameter" variability="fixed"><Boolean start="true"/>
      </ScalarVariable>
    <ScalarVariable name="one" valueReference="1" causality="parameter" variability="fixed"><Boolean start="1"/>
      </ScalarVariable>
    <ScalarVariable name="off" valueReference="2" causality="parameter" variability="tunable"><Boolean start="false"/>
      </ScalarVariable>
    <ScalarVariable name="unset" valueReference="3" causality="parameter" variability="fixed"><Boolean/>
      </ScalarVariable>
    <ScalarVariable name="label" valueReference="4" causality="parameter" variability="fixed"><String start="hi"/>
      </ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"""


def test_a_booleans_start_is_true_or_false_and_inspect_shows_it_as_written(tmp_path):
    """The one record of a variable carries a Boolean's start (the exports
    write it); `codesign inspect` shows every start as written, a number
    where the text is one."""
    path = zip_files(tmp_path / "flags.fmu", {"modelDescription.xml": BOOLEANS_XML})
    variables = read_variables(path)
    assert [variables[n].start for n in ("on", "one", "off", "unset")] == [True, True, False, None]
    assert variables["label"].start is None and variables["label"].declared_start == "hi"
    info = read_fmu_info(path)
    assert [v.name for v in info.parameters if v.settable] == ["on", "one", "off", "unset", "label"]
    shown = {v["name"]: v["start"] for v in json.loads(info.to_json())["parameters"]}
    assert shown == {"on": True, "one": 1.0, "off": False, "unset": None, "label": "hi"}


BROKEN = {
    "missing": ("FMU not found", "file not found"),
    "folder": ("is a folder, not an FMU file",),
    "not a zip": ("not an FMU: not a zip archive",),
    "damaged zip": ("not an FMU: damaged zip archive",),
    "no modelDescription.xml": ("not a readable FMU", "no modelDescription.xml at the root of the archive"),
    "zipped folder": ("no modelDescription.xml at the root of the archive", "found plant/modelDescription.xml"),
    "malformed XML": ("modelDescription.xml is not well-formed XML",),
    "empty XML": ("modelDescription.xml is not well-formed XML",),
    "foreign root": ("root element <foo>, expected <fmiModelDescription>",),
    "unknown FMI version": ("fmiVersion '4.0' is not supported",),
    "unreadable by fmpy": ("not a readable FMU", 'declaredType="Nope"'),
}


def broken_file(kind, tmp_path):
    path = tmp_path / "broken.fmu"
    if kind == "missing":
        return path
    if kind == "folder":
        path.mkdir()
        return path
    if kind == "not a zip":
        path.write_text("not a zip")
        return path
    if kind == "damaged zip":  # stored, not deflated: flip bytes of modelDescription.xml, its CRC fails
        data = bytearray(zip_files(path, {"modelDescription.xml": ARRAYS_XML}).read_bytes())
        i = data.index(b"one per axis")
        data[i:i + 3] = b"ONE"
        path.write_bytes(bytes(data))
        return path
    files = {"no modelDescription.xml": {"binaries/linux64/x.so": ""},
             "zipped folder": {"plant/modelDescription.xml": ARRAYS_XML},
             "malformed XML": {"modelDescription.xml": ARRAYS_XML[:400]},
             "empty XML": {"modelDescription.xml": ""},
             "foreign root": {"modelDescription.xml": '<?xml version="1.0"?>\n<foo fmiVersion="2.0"/>'},
             "unknown FMI version": {"modelDescription.xml": ARRAYS_XML.replace('fmiVersion="3.0"',
                                                                                'fmiVersion="4.0"')},
             "unreadable by fmpy": {"modelDescription.xml": ARRAYS_XML.replace(
                 'name="k" valueReference="6"', 'name="k" valueReference="6" declaredType="Nope"')}}[kind]
    return zip_files(path, files)


@pytest.mark.parametrize("kind", list(BROKEN))
def test_a_broken_file_is_the_same_error_for_inspect_and_the_plant(kind, tmp_path):
    path = broken_file(kind, tmp_path)
    messages = []
    for read in (read_fmu_info, describe_fmu, read_variables, FMUPlant):
        with pytest.raises(FMUError) as err:
            read(path)
        messages.append(str(err.value))
    assert len(set(messages)) == 1, messages
    assert messages[0].startswith(f"{path}: ") and "\n" not in messages[0]
    for reason in BROKEN[kind]:
        assert reason in messages[0]
