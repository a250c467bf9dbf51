"""Design variables of every FMI type a modelling tool lets you size (issue
13, item 2): Integer, Boolean and Enumeration plant parameters set through
their own FMI calls, discrete axes of the candidate set on their admissible
values only, a study over them that finds the known optimum, typed values
checked when the scenario is read, and result.json and the exports writing
them back as their type.  The plant is tests/fmus/gearbox, whose loss

    L = (gears - 5)^2 + (overdrive ? 0 : 2) + c(shift) + 4 (k - 0.25)^2,
    c(manual = 1) = 3, c(automatic = 2) = 0, c(sequential = 4) = 1,

its output y reaches through a lag from 0 (dy/dt = (L - y) / tau, tau = 0.2 s)."""
import csv
import json
import math
import sys
import zipfile

import numpy as np
import pytest

from codesign.errors import FMUError
from codesign.outer import CandidateSet
from codesign.outer.space import discrete_axis
from codesign.scenario import ScenarioError, load_scenario
from codesign.specs import DesignSpace

from conftest import REPO, zip_files

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

TAU, T = 0.2, 2.0
SETTLED = 1.0 - math.exp(-T / TAU)  # y(T) / L


def loss(gears, overdrive, shift, k=0.5):
    return (gears - 5) ** 2 + (0.0 if overdrive else 2.0) + {1: 3.0, 2: 0.0, 4: 1.0}[shift] + 4 * (k - 0.25) ** 2


@pytest.fixture(scope="module")
def gearbox():
    return build("gearbox")


def scenario_text(fmu, design, outer="", parameters=""):
    return f"""name = "gearbox"
[plant]
fmu = "{fmu}"
[plant.parameters]
{parameters}
[control]          # no loops: a plant-only design
dt = 0.05
[objective]
expression = "mean(y)"
sense = "min"
[episode]
duration = {T}
[design]
{design}
[outer]
{outer or 'strategy = "gp_bo"'}
"""


DESIGN = "gears = [2, 7]\noverdrive = [0, 1]\nshift = [1, 4]\nk = [0.0, 1.0]"
GP_BO = 'strategy = "gp_bo"\nbatch_size = 6\niterations = 4\npoints_per_axis = 5\nseed = 1'


def run_study(path, run_dir):
    from codesign.executors import SerialExecutor
    from codesign.study import run_study as run, start_study

    scenario = load_scenario(path)
    store = start_study(scenario, run_dir)
    try:
        with SerialExecutor() as executor:
            run(store, scenario, executor)
    finally:
        store.close()
    return scenario, json.loads((run_dir / "result.json").read_text())


@pytest.fixture(scope="module")
def study(gearbox, tmp_path_factory):
    """(scenario, result.json, run directory) of the gp_bo study over all four axes."""
    tmp = tmp_path_factory.mktemp("gearbox")
    path = tmp / "gearbox.toml"
    path.write_text(scenario_text(gearbox, DESIGN, GP_BO))
    scenario, result = run_study(path, tmp / "run")
    return scenario, result, tmp / "run"


# -- the plant -------------------------------------------------------------------

@pytest.mark.parametrize("interface", ["co_simulation", "model_exchange"])
def test_integer_boolean_and_enumeration_parameters_reach_the_fmu_by_their_own_calls(gearbox, plants, interface):
    plant = plants(gearbox, outputs=["y"], interface=interface)
    for parameters, expected in [({}, loss(3, False, 1)),  # the start values
                                 ({"gears": 5, "overdrive": True, "shift": 2, "k": 0.25}, 0.0),
                                 ({"gears": 7.0, "overdrive": 0.0, "shift": 4.0}, loss(7, False, 4)),
                                 ({"gears": 2, "overdrive": 1.0, "shift": 1}, loss(2, True, 1))]:
        plant.reset(parameters)
        for _ in range(int(round(T / 0.01))):
            y = float(plant.step(0.01)[0])
        assert y == pytest.approx(expected * SETTLED, rel=1e-5, abs=1e-12), parameters
    with pytest.raises(FMUError, match=r"gears = 9 is outside its declared range \[1, 8\]"):
        plant.reset({"gears": 9})


@pytest.mark.parametrize("interface", ["co_simulation", "model_exchange"])
def test_an_fmi3_int32_parameter_is_set_by_fmi3SetInt32(plants, interface):
    """fmi3grid's cascade of `stages` lags of time constant tau: y(t) for a unit step is the Erlang CDF."""
    plant = plants(build("fmi3grid"), inputs=["u"], outputs=["y"], interface=interface)
    for stages in (1, 4, 2.0):
        plant.reset({"stages": stages, "tau": 0.5})
        for _ in range(50):
            y = float(plant.step(0.02, [1.0])[0])
        x = 1.0 / 0.5
        erlang = 1.0 - math.exp(-x) * sum(x ** i / math.factorial(i) for i in range(int(stages)))
        assert y == pytest.approx(erlang, rel=1e-4), stages


def test_an_fmi3_step_that_asks_to_terminate_is_a_simulation_error_with_the_fmus_message(plants):
    from codesign.errors import SimulationError

    plant = plants(build("fmi3grid"), inputs=["u"], outputs=["y"])
    plant.reset({})
    for _ in range(5):
        plant.step(0.02, [1.0])
    with pytest.raises(SimulationError) as info:
        plant.step(0.02, [5000.0])  # fmi3grid ends the simulation beyond |u| = 1000 (ok status, terminateSimulation)
    err = info.value
    assert err.function == "fmi3DoStep" and err.status == 0 and err.time == pytest.approx(0.12)
    assert "fmi3DoStep asked to terminate the simulation at t = 0.12 s" in str(err)
    assert "u = 5000 is outside the range of the model" in err.reason
    plant.reset({})  # the plant starts again
    assert math.isfinite(float(plant.step(0.02, [1.0])[0]))


# -- the candidate set and the design space ----------------------------------------

def test_discrete_axes_take_their_admissible_values_only():
    cs = CandidateSet(("gears", "overdrive", "shift", "k"), [2, 0, 1, 0.0], [7, 1, 4, 1.0], 5,
                      values=[range(2, 8), (False, True), (1, 2, 4), None])
    assert cs.points_per_axis.tolist() == [6, 2, 3, 5] and cs.size == 180
    assert [a.tolist() for a in cs.axes] == [[2, 3, 4, 5, 6, 7], [0, 1], [1, 2, 4], [0, 0.25, 0.5, 0.75, 1]]
    assert cs.discrete.tolist() == [True, True, True, False]
    for i, axis in enumerate(cs.axes[:3]):  # exactly the values, not lower + unit * range rounded
        assert set(np.unique(cs.points[:, i])) == set(axis)
    # on the unit cube a discrete axis is its values scaled: shift 2 lies at 1/3
    assert np.unique(cs.unit[:, 2]).tolist() == pytest.approx([0.0, 1 / 3, 1.0])
    # nearest follows the uneven enumeration values
    assert cs.points[cs.nearest([[3.4, 0.2, 3.1, 0.6]])].tolist() == [[3, 0, 4, 0.5]]
    assert cs.points[cs.nearest([[3.6, 0.9, 2.9, 0.6]])].tolist() == [[4, 1, 2, 0.5]]
    # the continuous axis is the grid it is alone
    alone = CandidateSet(("k",), [0.0], [1.0], 5)
    assert np.array_equal(np.unique(cs.points[:, 3]), alone.points[:, 0])


def test_a_long_integer_range_takes_every_integer_up_to_four_times_points_per_axis_then_evenly_spaced_ones():
    assert discrete_axis(range(0, 20), 5).tolist() == list(range(0, 20))  # 20 = 4 x 5: all of them
    assert discrete_axis(range(0, 21), 5).tolist() == [0, 5, 10, 15, 20]
    spaced = discrete_axis(range(0, 1001), 5)
    assert spaced.tolist() == [0, 250, 500, 750, 1000]
    cs = CandidateSet(("n", "g"), [0, 0.0], [100, 1.0], None, values=[range(0, 101), None])
    assert cs.points_per_axis.tolist() == [101, 41] and np.array_equal(cs.axes[0], np.arange(101))
    # with the default budget the continuous axes share what the discrete axes leave of 20000 candidates
    cs = CandidateSet(("n", "a", "b"), [0, 0.0, 0.0], [100, 1.0, 1.0], None, values=[range(0, 101), None, None])
    assert cs.points_per_axis.tolist() == [101, 14, 14] and cs.size <= 20000
    with pytest.raises(ValueError, match="at least two increasing admissible values inside"):
        CandidateSet(("n",), [0], [3], 4, values=[(0, 5)])


def test_the_design_space_gives_discrete_values_as_their_type():
    space = DesignSpace(("gears", "overdrive", "shift", "k"), ("plant",) * 4, (2.0, 0.0, 1.0, 0.0),
                        (7.0, 1.0, 4.0, 1.0), (("", 1.0),) * 4, ("Integer", "Boolean", "Enumeration", "Real"),
                        (range(2, 8), (False, True), (1, 2, 4), None))
    typed = space.typed([5.0, 1.0, 2.0, 0.25])
    assert typed == {"gears": 5, "overdrive": True, "shift": 2, "k": 0.25}
    assert [type(v) for v in typed.values()] == [int, bool, int, float]
    plant, controller = space.split([4.0, 0.0, 4.0, 0.5])
    assert plant == {"gears": 4, "overdrive": False, "shift": 4, "k": 0.5} and controller == {}
    assert space.discrete == (True, True, True, False)
    plain = DesignSpace(("k",), ("plant",), (0.0,), (1.0,), (("", 1.0),))  # the constructor as it was
    assert plain.types == ("Real",) and plain.values == (None,) and plain.typed([0.3]) == {"k": 0.3}


# -- reading a scenario --------------------------------------------------------------

def test_the_scenario_records_each_design_variables_type_and_admissible_values(gearbox, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, DESIGN + "\ntau = [0.1, 0.3]"))
    s = load_scenario(path)
    assert s.design.types == ("Integer", "Boolean", "Enumeration", "Real", "Real")
    assert s.design.values == (range(2, 8), (False, True), (1, 2, 4), None, None)
    assert s.plant == {"gears": 3, "overdrive": False, "shift": 1}  # the nominal design, as its type


@pytest.mark.parametrize("design, field, reason", [
    ("gears = [2, 6.5]", "design.gears", "gears is an Integer parameter: its bounds must be whole numbers, "
                                         "got [2, 6.5]"),
    ("gears = [0, 5]", "design.gears", "0 is outside the FMU's declared range [1, 8]"),
    ("overdrive = [0, 2]", "design.overdrive", "overdrive is a Boolean parameter: its bounds are false and true "
                                               "(or 0 and 1), got [0, 2]"),
    ("shift = [1, 3]", "design.shift", "3 is not an item of shift's enumeration ShiftMode: its items are "
                                       "manual = 1, automatic = 2, sequential = 4"),
])
def test_a_typed_value_that_is_not_admissible_is_refused_in_one_line(gearbox, tmp_path, design, field, reason):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, design))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert len(err.errors) == 1 and err.field == field and reason in err.reason, str(err)
    assert len(str(err).splitlines()) == 1


def test_inputs_and_outputs_stay_floating_point(tmp_path):
    """events' bounces is an Integer output: an objective may not read it."""
    path = tmp_path / "s.toml"
    path.write_text(f"""[plant]
fmu = "{build('events')}"
interface = "model_exchange"
integrator = "cvode"
[control]
dt = 0.05
[objective]
expression = "mean(bounces)"
sense = "min"
[episode]
duration = 1.0
""")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == "objective.expression"
    assert "bounces is of type Integer; codesign sets and reads floating-point inputs and outputs" in str(info.value)


# -- a study over them -----------------------------------------------------------------

@pytest.mark.slow
def test_a_study_finds_the_known_optimum_on_admissible_values_only(study):
    from codesign.store import Store

    scenario, result, run_dir = study
    best = result["best"]
    assert best["plant"] == {"gears": 5, "overdrive": True, "shift": 2, "k": 0.25}
    assert [type(v) for v in best["plant"].values()] == [int, bool, int, float]
    assert best["objective"] == pytest.approx(0.0, abs=1e-12)
    store = Store(run_dir)
    designs = [r.design for r in store.episodes("batch")]
    store.close()
    assert len(designs) == 24
    for gears, overdrive, shift, k in designs:  # every proposal a candidate: admissible values only
        assert gears in range(2, 8) and overdrive in (0, 1) and shift in (1, 2, 4) and k in (0, .25, .5, .75, 1)
    assert result["design_variables"] == {
        "gears": {"kind": "plant", "lower": 2, "upper": 7, "unit": "", "type": "Integer"},
        "overdrive": {"kind": "plant", "lower": False, "upper": True, "unit": "", "type": "Boolean",
                      "values": [False, True]},
        "shift": {"kind": "plant", "lower": 1, "upper": 4, "unit": "", "type": "Enumeration", "values": [1, 2, 4]},
        "k": {"kind": "plant", "lower": 0.0, "upper": 1.0, "unit": ""}}
    nominal = result["table16"][-1]
    assert nominal["plant"] == {"gears": 3, "overdrive": False, "shift": 1, "k": 0.5}
    text = (run_dir / "result.json").read_text()
    assert '"overdrive": true' in text and '"gears": 5,' in text


@pytest.mark.slow
def test_the_g_optimal_doe_proposes_admissible_designs(gearbox, tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(scenario_text(gearbox, "gears = [2, 7]\noverdrive = [0, 1]\nshift = [1, 4]",
                                  'strategy = "g_optimal"\nbatch_size = 8\niterations = 2\nseed = 3\ncompare = false'))
    scenario, result = run_study(path, tmp_path / "run")
    assert result["status"] == "done"
    best = result["best"]["plant"]
    assert best["gears"] in range(2, 8) and isinstance(best["overdrive"], bool) and best["shift"] in (1, 2, 4)
    from codesign.store import Store

    store = Store(tmp_path / "run")
    designs = {tuple(r.design) for r in store.episodes("batch")}
    store.close()
    assert len(designs) == 16 and all(g in range(2, 8) and o in (0, 1) and s in (1, 2, 4) for g, o, s in designs)


# -- the exports --------------------------------------------------------------------------

@pytest.mark.slow
def test_the_exports_write_discrete_values_as_their_type(study, tmp_path):
    from codesign.export import export_run, read_ssv
    from scipy.io import loadmat

    _, _, run_dir = study
    paths = {fmt: export_run(run_dir, fmt, tmp_path) for fmt in ("json", "csv", "ssv", "mat", "modelica")}
    doc = json.loads(paths["json"].read_text())
    assert doc["values"]["plant"] == {"gears": 5, "overdrive": True, "shift": 2, "k": 0.25}
    types = {p["name"]: p["value_type"] for p in doc["parameters"]}
    assert types == {"gears": "Integer", "overdrive": "Boolean", "shift": "Enumeration", "k": "Real"}
    rows = {r["name"]: r for r in csv.DictReader(paths["csv"].open())}
    assert [rows[n]["value"] for n in ("gears", "overdrive", "shift", "k")] == ["5", "true", "2", "0.25"]
    ssv = paths["ssv"].read_text()
    assert '<ssv:Integer value="5"/>' in ssv and '<ssv:Boolean value="true"/>' in ssv
    assert '<ssv:Enumeration value="automatic"/>' in ssv
    assert read_ssv(paths["ssv"])["plant"] == {"gears": 5, "overdrive": True, "shift": "automatic", "k": 0.25}
    modelica = paths["modelica"].read_text()
    assert "Gearbox(gears = 5, overdrive = true, shift = ShiftMode.automatic, k = 0.25)" in modelica
    mat = loadmat(str(paths["mat"]), squeeze_me=True)["plant"]
    assert int(mat["gears"]) == 5 and bool(mat["overdrive"]) and int(mat["shift"]) == 2


@pytest.mark.slow
def test_fixed_discrete_parameters_and_their_exports_applied_back_reproduce_the_plant(gearbox, tmp_path):
    """[plant.parameters] holds a Boolean false and an Enumeration item; the SSP (fmpy's SSP simulation)
    and the JSON values (fmpy's simulate_fmu start values) set them back as the study did."""
    from fmpy import simulate_fmu

    from codesign.export import export_run, simulate_ssp

    path = tmp_path / "fixed.toml"
    path.write_text(scenario_text(gearbox, "gears = [2, 7]", 'strategy = "gp_bo"\nbatch_size = 3\niterations = 2\n'
                                  'points_per_axis = 6\nseed = 0', "overdrive = 0\nshift = 4"))
    scenario, result = run_study(path, tmp_path / "run")
    assert scenario.plant == {"overdrive": 0.0, "shift": 4.0, "gears": 3}  # gears: its nominal, the FMU start
    assert result["best"]["plant"] == {"gears": 5}
    expected = loss(5, False, 4) * SETTLED
    ssp = export_run(tmp_path / "run", "ssp", tmp_path)
    with zipfile.ZipFile(ssp) as zf:
        ssv = next(zf.read(n).decode() for n in zf.namelist() if n.endswith(".ssv"))
    assert '<ssv:Boolean value="false"/>' in ssv and '<ssv:Enumeration value="sequential"/>' in ssv
    out = simulate_ssp(ssp, stop_time=T, step_size=0.01)
    assert out["Gearbox.y"][-1] == pytest.approx(expected, rel=1e-3)
    values = json.loads(export_run(tmp_path / "run", "json", tmp_path).read_text())["values"]["plant"]
    assert values == {"overdrive": False, "shift": 4, "gears": 5}
    out = simulate_fmu(str(gearbox), stop_time=T, output_interval=0.01, start_values=values, output=["y"])
    assert out["y"][-1] == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("parameters, reason", [
    ("gears = 3.5", "gears is an Integer parameter: its bounds must be whole numbers"),
    ("overdrive = 2", "overdrive is a Boolean parameter"),
    ("shift = 3", "3 is not an item of shift's enumeration"),
])
def test_a_discrete_plant_parameter_takes_only_its_admissible_values(gearbox, tmp_path, parameters, reason):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, "k = [0.0, 1.0]", parameters=parameters))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert len(info.value.errors) == 1 and reason in info.value.reason, str(info.value)


def test_a_discrete_plant_parameter_is_kept_as_its_type(gearbox, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, "k = [0.0, 1.0]", parameters="gears = 4\noverdrive = 1\nshift = 4"))
    plant = load_scenario(path).plant
    assert (plant["gears"], plant["overdrive"], plant["shift"]) == (4, True, 4)
    assert type(plant["gears"]) is int and type(plant["overdrive"]) is bool


def test_value_references_are_numbered_per_base_type_in_fmi2(gearbox, tmp_path):
    """FMI 2.0 value references are unique per base type only (OpenModelica
    numbers each type from 0): an Integer and a Real sharing one are two
    variables, not one set twice."""
    with zipfile.ZipFile(gearbox) as z:
        files = {n: z.read(n) for n in z.namelist()}
    xml = files["modelDescription.xml"].decode()
    k_vr = 'name="k" valueReference="4"'
    assert k_vr in xml
    files["modelDescription.xml"] = xml.replace(k_vr, 'name="k" valueReference="1"').encode()  # gears is Integer 1
    shared = tmp_path / "Shared.fmu"
    zip_files(shared, files)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(shared, "k = [0.0, 1.0]", parameters="gears = 4"))
    sc = load_scenario(path)
    assert sc.plant["gears"] == 4 and sc.design.names == ("k",)


def test_booleans_and_item_names_are_written_as_toml_and_on_the_command_line(gearbox, tmp_path):
    """true/false for a Boolean and an enumeration item by name, in [plant.parameters], in [design]
    bounds and in --set, read as the same typed values as 1/0 and the item's number."""
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, 'shift = ["manual", "sequential"]\nk = [0.0, 1.0]',
                                  parameters='overdrive = true'))
    s = load_scenario(path)
    assert s.plant["overdrive"] is True
    index = s.design.names.index("shift")
    assert (s.design.lower[index], s.design.upper[index], s.design.values[index]) == (1, 4, (1, 2, 4))
    s = load_scenario(path, assignments=["overdrive=false", "shift=automatic"])
    assert s.plant["overdrive"] is False and s.plant["shift"] == 2


@pytest.mark.parametrize("design, parameters, field, reason", [
    ("k = [0.0, 1.0]", 'gears = "five"', "plant.parameters.gears",
     "gears is an Integer parameter: expected a whole number, got 'five'"),
    ("k = [0.0, 1.0]", "shift = true", "plant.parameters.shift",
     "shift is an Enumeration parameter: expected an item's name or value, got True"),
    ("k = [0.0, 1.0]", 'shift = "reverse"', "plant.parameters.shift",
     "'reverse' is not an item of shift's enumeration ShiftMode: its items are manual = 1, automatic = 2"),
    ('k = ["low", "high"]', "", "design.k", "k is a Real parameter: expected a number, got 'low'"),
    ('shift = ["sequential", "manual"]', "", "design.shift",
     "the lower bound 'sequential' must come before the upper bound 'manual' (their values are 4 and 1)"),
    ("k = [0.0, 1.0]", "overdrive = [true]", "plant.parameters.overdrive[1]", "expected a number"),
])
def test_a_boolean_or_name_where_the_fmu_type_takes_none_is_one_line(gearbox, tmp_path, design, parameters,
                                                                      field, reason):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(gearbox, design, parameters=parameters))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert len(err.errors) == 1 and err.field == field and reason in err.reason, str(err)
