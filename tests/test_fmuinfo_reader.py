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
from codesign.modeldesc import SCHEDULED_EXECUTION_ONLY, describe_fmu, read_variables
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


@pytest.fixture(params=["bat", "oscillator", "statespace3", "fmi3 structural arrays"])
def fmu(request, tmp_path):
    if request.param == "bat":
        return request.getfixturevalue("bat_fmu")
    if request.param in ("oscillator", "statespace3"):
        return build(request.param)
    return zip_files(tmp_path / "arrays.fmu", {"modelDescription.xml": ARRAYS_XML})


def _elements(values, size):
    """An array's start values as inspect lists them (as written) for each of its elements."""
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
        if p.shape:  # an array: inspect lists its start values as written, the plant has one per element
            assert p.start is None
            if v.start is None:
                assert p.start_values is None, v.name
            else:
                assert isinstance(v.start, list) and _elements(v.start, p.size) == p.start_values, v.name
            for shown, number in ((v.min, p.min), (v.max, p.max)):
                assert shown == number, v.name
        elif p.type in NUMERIC_SCALARS:
            assert (v.start, v.min, v.max) == (p.start, p.min, p.max), v.name
        if p.type in ("String", "Binary", "Clock"):  # shown as written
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


def test_a_booleans_start_is_true_or_false_for_inspect_and_the_plant(tmp_path):
    """The one record of a variable carries a Boolean's start (the exports
    write it); `codesign inspect` shows it as true or false too ("1" is
    true: xs:boolean), a string's as written."""
    path = zip_files(tmp_path / "flags.fmu", {"modelDescription.xml": BOOLEANS_XML})
    variables = read_variables(path)
    assert [variables[n].start for n in ("on", "one", "off", "unset")] == [True, True, False, None]
    assert variables["label"].start is None and variables["label"].declared_start == "hi"
    info = read_fmu_info(path)
    assert [v.name for v in info.parameters if v.settable] == ["on", "one", "off", "unset", "label"]
    shown = {v["name"]: v["start"] for v in json.loads(info.to_json())["parameters"]}
    assert shown == {"on": True, "one": True, "off": False, "unset": None, "label": "hi"}
    assert shown["one"] is True and shown["off"] is False  # not 1.0 and 0.0, which compare equal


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


# -- inspect against `python -m fmpy info`, and what the file declares ------------------------------------------

def _fmpy_info(path):
    """({field: text} of fmpy's Model Info, {variable: start text} of its variable list): `python -m fmpy info`."""
    from fmpy.util import fmu_info

    fields, starts, listing = {}, {}, False
    for line in fmu_info(str(path)).splitlines():
        if line.startswith("  Name "):
            listing = True
        elif listing and line.strip():  # fmpy's columns: '  {:18} {:10} {:>23}  {:8} {}' (name, causality, start)
            name, start = line[2:20].strip(), line[32:55].strip()
            if start and not name.startswith("..."):
                starts[name] = start
        elif not listing and re.match(r"^  \S", line):
            m = re.match(r"^  (\S+(?: \S+)*?)\s{2,}(.*)$", line)
            if m:
                fields[m.group(1)] = m.group(2).strip()
    return fields, starts


def test_inspect_tells_at_least_what_fmpy_info_does(fmu):
    """FMI version, platforms, variables, continuous states, event
    indicators and the start of each input and output as `python -m fmpy
    info` prints them, in the text and in --json."""
    assert_at_least_fmpy_info(fmu)


def assert_at_least_fmpy_info(fmu):
    fields, starts = _fmpy_info(fmu)
    info = read_fmu_info(fmu)
    report, data = format_fmu_info(info), json.loads(info.to_json())
    assert data["fmi_version"] == fields["FMI Version"]
    assert ", ".join(data["platforms"]) == fields["Platforms"]
    assert data["counts"]["variables"] == int(fields["Variables"])
    assert data["continuous_states"] == int(fields["Continuous States"])
    assert data["event_indicators"] == int(fields["Event Indicators"])
    assert re.search(rf"^  continuous states\s+{fields['Continuous States']}$", report, re.M)
    assert re.search(rf"^  event indicators\s+{fields['Event Indicators']}$", report, re.M)
    assert re.search(rf"^  variables\s+{fields['Variables']}:", report, re.M)
    shown = {v["name"]: v["start"] for v in data["inputs"] + data["outputs"]}
    rows = _markdown_rows(report)
    cells = {re.sub(r"\[.*", "", r["name"]): r["start"] for r in rows["Inputs"] + rows["Outputs"]}
    for name, text in starts.items():  # an array's as a list of numbers
        expected = [float(t) for t in text.split()]
        assert (shown[name] if isinstance(shown[name], list) else [shown[name]]) == expected, name
        assert [float(t) for t in cells[name].split()] == expected, name
    return fields, starts


COUNTS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Counts" instantiationToken="{0}">
  <ModelExchange modelIdentifier="Counts"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous" initial="exact" start="1 2 3">
      <Dimension start="3"/></Float64>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" derivative="1">
      <Dimension start="3"/></Float64>
    <Float64 name="v" valueReference="3" causality="local" variability="continuous" initial="exact" start="0"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" derivative="3"/>
    <Float64 name="z" valueReference="5" causality="local" variability="continuous">
      <Dimension start="2"/></Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="4"/>
    <EventIndicator valueReference="5"/>
  </ModelStructure>
</fmiModelDescription>
"""

INTS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Ints" guid="{0}" numberOfEventIndicators="2">
  <ModelExchange modelIdentifier="Ints"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="off" value="1"/><Item name="on" value="2"/></Enumeration>
      </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact">
      <Real start="1"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous">
      <Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="2" causality="parameter" variability="fixed">
      <Integer start="3" min="1" max="10"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="2" min="1" max="2"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="4" causality="parameter" variability="tunable">
      <Boolean start="0"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="5" causality="parameter" variability="tunable">
      <Real start="2" min="0" max="1e3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs><Derivatives><Unknown index="2"/></Derivatives>
  </ModelStructure>
</fmiModelDescription>
"""


@pytest.mark.parametrize("xml, states, indicators", [(INTS_XML, 1, 2), (COUNTS_XML, 4, 2)],
                         ids=["fmi2 Derivatives and numberOfEventIndicators", "fmi3 state and indicator arrays"])
def test_continuous_states_and_event_indicators_are_counted_per_scalar(xml, states, indicators, tmp_path):
    """FMI 2.0: the ModelStructure/Derivatives entries and numberOfEventIndicators;
    FMI 3.0: the elements of the ContinuousStateDerivative and EventIndicator variables."""
    info = read_fmu_info(zip_files(tmp_path / "counts.fmu", {"modelDescription.xml": xml}))
    assert (info.continuous_states, info.event_indicators) == (states, indicators)
    data = json.loads(info.to_json())
    assert (data["continuous_states"], data["event_indicators"]) == (states, indicators)
    report = format_fmu_info(info)
    assert re.search(rf"^  continuous states\s+{states}$", report, re.M)
    assert re.search(rf"^  event indicators\s+{indicators}$", report, re.M)


TYPED_VALUES_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Values" instantiationToken="{0}">
  <CoSimulation modelIdentifier="Values"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Int32 name="k" valueReference="1" causality="parameter" variability="fixed" start="-2" min="-3" max="3"/>
    <UInt64 name="big" valueReference="2" causality="parameter" variability="fixed" start="18446744073709551615"
      min="1"/>
    <Int16 name="steps" valueReference="3" causality="parameter" variability="fixed" start="4 5 6" min="0"
      max="100"><Dimension start="3"/></Int16>
    <Float32 name="w" valueReference="4" causality="parameter" variability="tunable" start="0.5 1.5" min="-1"
      max="2"><Dimension start="2"/></Float32>
    <Float64 name="A" valueReference="5" causality="parameter" variability="tunable" start="1 0 0 1">
      <Dimension start="2"/><Dimension start="2"/></Float64>
    <Boolean name="flags" valueReference="6" causality="parameter" variability="fixed" start="true false 1">
      <Dimension start="3"/></Boolean>
    <Float64 name="same" valueReference="7" causality="parameter" variability="fixed" start="0.25">
      <Dimension start="4"/></Float64>
    <Int8 name="u" valueReference="8" causality="input" variability="discrete" start="7" min="-8" max="8"/>
    <Float64 name="y" valueReference="9" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="9"/></ModelStructure>
</fmiModelDescription>
"""


def _is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def test_json_gives_values_of_their_type_and_array_starts_as_lists(tmp_path):
    """Integer and enumeration start, min and max as ints, floats as floats,
    booleans as true or false, an FMI 3.0 array's start="1 2 3" as a list."""
    fmi2 = read_fmu_info(zip_files(tmp_path / "ints.fmu", {"modelDescription.xml": INTS_XML}))
    fmi3 = read_fmu_info(zip_files(tmp_path / "values.fmu", {"modelDescription.xml": TYPED_VALUES_XML}))
    shown = {v["name"]: v for info in (fmi2, fmi3) for key in ("parameters", "inputs", "outputs")
             for v in json.loads(info.to_json())[key]}
    for name, start, lo, hi in (("n", 3, 1, 10), ("mode", 2, 1, 2), ("k", -2, -3, 3), ("u", 7, -8, 8),
                                ("big", 18446744073709551615, 1, None)):
        v = shown[name]
        assert (v["start"], v["min"], v["max"]) == (start, lo, hi), name
        assert all(_is_int(x) for x in (v["start"], v["min"], v["max"]) if x is not None), name
    gain = shown["gain"]
    assert (gain["start"], gain["min"], gain["max"]) == (2.0, 0.0, 1000.0)
    assert all(isinstance(x, float) for x in (gain["start"], gain["min"], gain["max"]))
    assert shown["on"]["start"] is False and shown["x"]["start"] == 1.0
    assert read_variables(tmp_path / "values.fmu")["big"].min == 1.0  # fmpy drops a UInt's bounds; the plant has them
    steps = shown["steps"]
    assert steps["start"] == [4, 5, 6] and all(_is_int(x) for x in steps["start"])
    assert (steps["min"], steps["max"]) == (0, 100) and _is_int(steps["min"]) and _is_int(steps["max"])
    assert shown["w"]["start"] == [0.5, 1.5] and all(isinstance(x, float) for x in shown["w"]["start"])
    assert (shown["w"]["min"], shown["w"]["max"]) == (-1.0, 2.0)
    assert shown["A"]["start"] == [1.0, 0.0, 0.0, 1.0] and shown["A"]["shape"] == [2, 2]
    assert shown["flags"]["start"] == [True, False, True]
    assert shown["same"]["start"] == [0.25] and shown["same"]["shape"] == [4]  # as written: one for every element
    # the text: integers as integers, arrays space-separated, the declared min and max in every table
    rows = {r["name"]: r for info in (fmi2, fmi3) for title, group in _markdown_rows(format_fmu_info(info)).items()
            for r in group}
    assert (rows["n"]["start"], rows["n"]["min"], rows["n"]["max"]) == ("3", "1", "10")
    assert (rows["mode"]["start"], rows["mode"]["min"], rows["mode"]["max"]) == ("2", "1", "2")
    assert (rows["u"]["start"], rows["u"]["min"], rows["u"]["max"]) == ("7", "-8", "8")
    assert rows["big"]["start"] == "18446744073709551615" and rows["on"]["start"] == "false"
    assert (rows["steps[3]"]["start"], rows["steps[3]"]["min"], rows["steps[3]"]["max"]) == ("4 5 6", "0", "100")
    assert rows["flags[3]"]["start"] == "true false true" and rows["gain"]["max"] == "1000"


CAPABILITIES_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Caps" guid="{0}">
  <CoSimulation modelIdentifier="Caps" canGetAndSetFMUstate="false" canHandleVariableCommunicationStepSize="true"
    maxOutputDerivativeOrder="2" canInterpolateInputs="yes" vendorFlag="42"/>
  <ModelExchange modelIdentifier="Caps"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="discrete" initial="exact">
      <Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def test_capability_flags_declared_are_told_from_fmi_defaults(tmp_path):
    info = read_fmu_info(zip_files(tmp_path / "caps.fmu", {"modelDescription.xml": CAPABILITIES_XML}))
    data = json.loads(info.to_json())
    cs, me = data["kinds"]["co-simulation"], data["kinds"]["model exchange"]
    flags = cs["flags"]
    assert flags["canGetAndSetFMUstate"] == {"value": False, "declared": True}
    assert flags["canHandleVariableCommunicationStepSize"] == {"value": True, "declared": True}
    assert flags["maxOutputDerivativeOrder"] == {"value": 2, "declared": True}
    assert flags["canSerializeFMUstate"] == {"value": False, "declared": False}
    assert flags["needsExecutionTool"] == {"value": False, "declared": False}
    assert flags["canInterpolateInputs"] == {"value": "yes", "declared": True}  # as written, and a warning
    assert any("canInterpolateInputs" in w and "not a boolean" in w for w in data["warnings"])
    assert cs["other_attributes"] == {"vendorFlag": "42"}
    assert cs["capabilities"] == {k: f["value"] for k, f in flags.items()}  # the values in effect
    assert me["flags"] and not any(f["declared"] for f in me["flags"].values())
    report = format_fmu_info(info)
    lines = {m.group(1): m.group(2) for m in re.finditer(r"^  (\w+)\s+(.*)$", report.split("Capabilities (model")[0],
                                                          re.M)}
    assert lines["canGetAndSetFMUstate"] == "false" and lines["canHandleVariableCommunicationStepSize"] == "true"
    assert lines["maxOutputDerivativeOrder"] == "2"
    assert lines["canSerializeFMUstate"] == "false  (FMI default, not declared)"
    assert lines["vendorFlag"] == "42  (declared, not an FMI capability flag)"
    assert "Capabilities (co-simulation): 4 of 10 declared" in report
    assert "Capabilities (model exchange): 0 of 7 declared" in report


def test_fmi3_fixed_internal_step_size_has_no_default(tmp_path):
    info = read_fmu_info(zip_files(tmp_path / "arrays.fmu", {"modelDescription.xml": ARRAYS_XML}))
    flags = json.loads(info.to_json())["kinds"]["co-simulation"]["flags"]
    assert flags["providesDirectionalDerivatives"] == {"value": True, "declared": True}
    assert flags["fixedInternalStepSize"] == {"value": None, "declared": False}
    assert flags["hasEventMode"] == {"value": False, "declared": False}
    assert re.search(r"^  fixedInternalStepSize\s+\(not declared, no default\)$", format_fmu_info(info), re.M)


SCHEDULED_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Scheduled" instantiationToken="{0}">
  <ScheduledExecution modelIdentifier="Scheduled" canGetAndSetFMUState="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Clock name="tick" valueReference="1" causality="input" variability="discrete" intervalVariability="constant"
      intervalDecimal="0.1"/>
    <Int32 name="n" valueReference="2" causality="parameter" variability="fixed" start="3" min="1" max="10"/>
    <Float64 name="y" valueReference="3" causality="output" variability="discrete" clocks="1"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="3"/></ModelStructure>
</fmiModelDescription>
"""


def test_an_fmi3_fmu_with_only_scheduled_execution_is_told_so(tmp_path):
    path = zip_files(tmp_path / "scheduled.fmu", {"modelDescription.xml": SCHEDULED_XML})
    info = read_fmu_info(path)
    assert list(info.kinds) == ["scheduled execution"] and not info.runnable
    assert info.kinds["scheduled execution"]["flags"]["canGetAndSetFMUState"] == {"value": True, "declared": True}
    report = format_fmu_info(info)
    assert re.search(r"^  kinds\s+scheduled execution \(Scheduled\)$", report, re.M)
    assert report.count(SCHEDULED_EXECUTION_ONLY) == 1 and SCHEDULED_EXECUTION_ONLY in info.warnings
    assert "codesign cannot run" in SCHEDULED_EXECUTION_ONLY and "neither" not in report
    for read in (lambda p: describe_fmu(p).interface_for(), FMUPlant):  # a study says the same, in one line
        with pytest.raises(FMUError) as err:
            read(path)
        assert SCHEDULED_EXECUTION_ONLY in str(err.value) and "neither" not in str(err.value)
        assert "\n" not in str(err.value)
    runnable = read_fmu_info(zip_files(tmp_path / "caps.fmu", {"modelDescription.xml": CAPABILITIES_XML}))
    assert runnable.runnable and SCHEDULED_EXECUTION_ONLY not in runnable.warnings


@pytest.mark.parametrize("xml", ["COUNTS_XML", "INTS_XML", "TYPED_VALUES_XML", "CAPABILITIES_XML", "SCHEDULED_XML"])
def test_inspect_tells_at_least_what_fmpy_info_does_on_odd_shapes(xml, tmp_path):
    path = zip_files(tmp_path / "odd.fmu", {"modelDescription.xml": globals()[xml]})
    fields, _ = assert_at_least_fmpy_info(path)
    assert fields["FMI Version"] and fields["Variables"]
