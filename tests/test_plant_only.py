"""Vendor plants without a controller (issue 13): a plant-only design over a
generic scenario whose [control] has no loops, units of signals without
one, arrays typed as nested lists, and the commands on such a scenario."""
import json
import sys

import numpy as np
import pytest

from codesign.scenario import ScenarioError, load_scenario
from codesign.specs import ControlSpec, LoopSpec
from codesign.study import worse_than_observed
from codesign.units import parse_unit, typed_unit, unit_product, unit_ratio

from conftest import REPO, run_cli

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

DT = 0.05


@pytest.fixture(scope="module")
def osc():
    return build("oscillator")


@pytest.fixture(scope="module")
def ss3():
    return build("statespace3")


def plant_only(fmu, extra=""):
    """The oscillator released from x0 = 1 m (no input driven): the index is
    the integral of x^2, so the outer loop sizes the damper alone."""
    return f"""name = "damper"
[plant]
fmu = "{fmu}"
[plant.parameters]
x0 = 1.0
[control]          # no loops: a plant-only design
dt = {DT}
[objective]
expression = "integral(x**2)"
sense = "min"
[episode]
duration = 12.0
{extra}"""


STUDY = """[design]
c = [0.5, 4.0]
[outer]
strategy = "gp_bo"
batch_size = 3
iterations = 3
points_per_axis = 15
seed = 2
"""


def integral_x2(c, m=1.0, k=4.0, x0=1.0):
    """The integral of x^2 over [0, inf) of m x'' + c x' + k x = 0 from
    (x0, 0): x0^2 (m / 2c + c / 2k), the Lyapunov solution A'P + PA = -Q."""
    return x0 ** 2 * (m / (2 * c) + c / (2 * k))


def cli(*args, cwd):
    return run_cli(*args, timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def damper_run(osc, tmp_path_factory):
    """(run directory, the run command's process) of the plant-only study."""
    tmp = tmp_path_factory.mktemp("damper")
    path = tmp / "damper.toml"
    path.write_text(plant_only(osc, STUDY))
    return tmp / "run", cli("run", path, "--out", tmp / "run", "-q", cwd=tmp)


@pytest.mark.slow
def test_a_plant_only_study_finds_the_damping_of_least_energy(damper_run):
    """d/dc (m/2c + c/2k) = 0 at c = sqrt(k m) = 2 N s/m; the rectangle rule
    on the samples at the end of each step leaves out about dt x0^2 / 2."""
    run_dir, proc = damper_run
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    result = json.loads((run_dir / "result.json").read_text())
    c = result["best"]["plant"]["c"]
    assert abs(c - 2.0) <= 0.25 + 1e-9  # one step of the 15-point candidate grid
    expected = integral_x2(c) - DT / 2
    assert result["best"]["objective"] == pytest.approx(expected, rel=0.01)
    # no controller: the comparison is the optimal against the nominal plant (the FMU's c = 0.4)
    cases = {row["case"]: row for row in result["table16"]}
    assert list(cases) == ["optimal system", "nominal system"]
    assert cases["nominal system"]["plant"]["c"] == pytest.approx(0.4)
    assert cases["nominal system"]["J"] == pytest.approx(integral_x2(0.4) - DT / 2, rel=0.02)
    assert cases["optimal system"]["J"] < cases["nominal system"]["J"]
    observed = result["best_observed"]
    assert observed["J"] >= result["best"]["objective"] - 1e-12 and "warnings" not in result
    assert "best observed: c = " in proc.stdout


def rectangle_integral_x2(x, dt=DT):
    """The episode's rectangle rule: the samples at the end of each step."""
    return float(np.sum(np.asarray(x[1:]) ** 2) * dt)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_exported_values_applied_by_fmpy_reproduce_the_studys_J(damper_run, osc, fmt):
    """The exported plant values (in the FMU's own units: x0 in mm) as fmpy
    start values give the J the study reports for its final design."""
    import csv

    from fmpy import simulate_fmu

    run_dir, _ = damper_run
    proc = cli("export", run_dir, "--format", fmt, cwd=run_dir)
    assert proc.returncode == 0, proc.stderr
    path = run_dir / f"damper.{fmt}"
    if fmt == "json":
        rows = json.loads(path.read_text())["parameters"]
    else:
        rows = list(csv.DictReader(path.open()))
    start = {r["name"]: float(r["value"]) for r in rows if r["kind"] == "plant"}
    assert start["x0"] == pytest.approx(1000.0)  # mm, the FMU's declared unit
    out = simulate_fmu(str(osc), fmi_type="CoSimulation", start_values=start, output=["x"], step_size=DT,
                       output_interval=DT, stop_time=12.0)
    J = json.loads((run_dir / "result.json").read_text())["best"]["objective"]
    assert rectangle_integral_x2(out["x"]) == pytest.approx(J, rel=1e-6)


@pytest.mark.slow
def test_the_exported_ssp_simulated_by_fmpy_reproduces_the_studys_J(damper_run):
    from codesign.export import simulate_ssp

    run_dir, _ = damper_run
    proc = cli("export", run_dir, "--format", "ssp", cwd=run_dir)
    assert proc.returncode == 0, proc.stderr
    out = simulate_ssp(run_dir / "damper.ssp", stop_time=12.0, step_size=DT)
    x = out[[n for n in out.dtype.names if n.endswith(".x")][0]]
    # fmpy's SSP master keeps one row per step, the outputs after it: x(dt), ..., x(12 s)
    assert len(x) == round(12.0 / DT) and x[0] < 1.0
    J = json.loads((run_dir / "result.json").read_text())["best"]["objective"]
    assert float(np.sum(x ** 2) * DT) == pytest.approx(J, rel=1e-6)


@pytest.mark.slow
def test_episode_and_sweep_of_a_plant_only_scenario(osc, tmp_path):
    path = tmp_path / "damper.toml"
    path.write_text(plant_only(osc))
    proc = cli("episode", path, "--set", "c=2", "--out", tmp_path / "ep", cwd=tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "plant only (no controller)" in proc.stdout
    assert "J = integral(x**2) over [0, 12] s" in proc.stdout
    summary = json.loads((tmp_path / "ep" / "summary.json").read_text())
    assert summary["J"] == pytest.approx(integral_x2(2.0) - DT / 2, rel=0.01)
    assert "power_factor_mean" not in summary
    # sweep: the best point by the scenario's sense (min), not the BAT's
    proc = cli("sweep", path, "--grid", "c=0.5,2.0,8.0", "--workers", 1, "--out", tmp_path / "sweep", "-q",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "best: c = 2, J = " in proc.stdout
    header = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()[0]
    assert header == "c,status,J,simulated_seconds,reason"


def test_a_plant_only_scenario_has_no_bat_defaults(osc, tmp_path):
    path = tmp_path / "damper.toml"
    path.write_text(plant_only(osc).replace("duration = 12.0", "duration = 10.0"))
    sc = load_scenario(path)
    assert sc.window == (0.0, 10.0) and sc.mode == "generic" and sc.sense == "min"
    assert sc.control.plant_inputs == () and sc.controller == {}


def test_gains_of_signals_without_a_unit_are_dimensionless():
    loop = LoopSpec("x", "pid", "x", "u")
    specs = ControlSpec((loop,)).parameter_specs({})
    units = {n: specs[n].unit for n in ("kp_x", "ki_x", "kd_x")}
    assert units == {"kp_x": "1", "ki_x": "(1)/(s)", "kd_x": "s"}
    assert [parse_unit(u) for u in units.values()] == [{}, {"s": -1}, {"s": 1}]
    # with units the labels are the ratios of the signals' units
    specs = ControlSpec((loop,)).parameter_specs({"x": ("m", 1.0), "u": ("N", 1.0)})
    assert (specs["kp_x"].unit, specs["ki_x"].unit, specs["kd_x"].unit) == ("(N)/(m)", "(N)/(m.s)", "(N.s)/(m)")
    assert parse_unit(unit_product("m/s", "s")) == {"m": 1}
    assert unit_ratio(None, "") == "1"


def test_unit_1_types_a_variable_without_a_unit_and_a_bad_unit_is_a_value_error():
    unit = typed_unit({}, None, "1")
    assert (unit.factor, unit.to_internal(2.5)) == (1.0, 2.5)
    with pytest.raises(ValueError, match="cannot convert 'mm'"):
        typed_unit({}, None, "mm")
    for text in (".s", "(1)/(.s)", "m//s"):
        with pytest.raises(ValueError, match="unit"):
            parse_unit(text)


def test_the_perceived_optimum_worse_than_an_observed_design_is_a_warning():
    observed = {"J": 0.8, "design": {"c": 1.5}, "iteration": 2}
    assert "worse than J = 0.8 observed at c = 1.5 (iteration 2)" in worse_than_observed("min", 1.0, observed)
    assert worse_than_observed("min", 0.8, observed) == ""      # the same design
    assert worse_than_observed("max", 1.0, observed) == ""      # higher is better: the optimum is better
    assert worse_than_observed("max", 0.5, observed) != ""
    assert worse_than_observed("min", None, observed) == ""
    assert worse_than_observed("min", 1.0, observed, {"c": 1.5}) == ""  # the same design, measured otherwise
    assert worse_than_observed("min", 1.0, observed, {"c": 2.0}) != ""


# -- arrays ---------------------------------------------------------------------------------------

def array_scenario(fmu, parameters, extra=""):
    return f"""[plant]
fmu = "{fmu}"
[plant.parameters]
{parameters}
[control]
dt = 0.01
[objective]
expression = "integral(y**2)"
sense = "min"
[episode]
duration = 2.0
{extra}"""


def test_a_nested_list_is_the_row_major_array(ss3, tmp_path):
    nested, flat = tmp_path / "n.toml", tmp_path / "f.toml"
    nested.write_text(array_scenario(ss3, "A = [[0, 1], [-4, -0.4]]\nx0 = [0.5, 0]"))
    flat.write_text(array_scenario(ss3, "A = [0, 1, -4, -0.4]\nx0 = [0.5, 0]"))
    assert load_scenario(nested).plant == load_scenario(flat).plant == {"A": [0.0, 1.0, -4.0, -0.4],
                                                                        "x0": [0.5, 0.0]}
    by_set = load_scenario(flat, assignments=["A=[[0, 1], [-9, -0.4]]", "x0=[0.25, 0]"])
    assert by_set.plant == {"A": [0.0, 1.0, -9.0, -0.4], "x0": [0.25, 0.0]}


@pytest.mark.parametrize("parameters, assignments, field, reason", [
    ("A = [[0, 1, 2], [-4, -0.4, 1]]", (), "plant.parameters.A", "A is an array of shape 2x2; the list is 2x3"),
    ("A = [[0, 1], [-4]]", (), "plant.parameters.A", "the rows of a nested list must have the same shape"),
    ("A = [0, 1, -4, -0.4]", ("x0=[0.5,",), "--set x0", "is not a list of numbers"),
    ("A = [0, 1, -4, -0.4]", ("x0=[[0.5, 0]]",), "--set x0", "x0 is an array of shape 2; the list is 1x2"),
])
def test_a_wrong_array_is_one_clear_error(ss3, tmp_path, parameters, assignments, field, reason):
    path = tmp_path / "s.toml"
    path.write_text(array_scenario(ss3, parameters))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, assignments=assignments)
    assert info.value.field == field and reason in info.value.reason, str(info.value)


@pytest.mark.parametrize("parameters, extra", [
    ('A = [0, 1, -4, -0.4]\n"A[1,1]" = 0.5', ""),
    ('"A[1,1]" = 0.5\nA = [0, 1, -4, -0.4]', ""),
    ('A = [0, 1, -4, -0.4]', '[plant.map]\na11 = "A[1,1]"\n[design]\na11 = [-1.0, 1.0]\n'
                             '[outer]\nstrategy = "gp_bo"\nbatch_size = 2\niterations = 1\n'),
])
def test_a_whole_array_and_one_of_its_elements_is_one_error_naming_both(ss3, tmp_path, parameters, extra):
    path = tmp_path / "s.toml"
    path.write_text(array_scenario(ss3, parameters, extra))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert len(info.value.errors) == 1
    element = "design.a11" if extra else 'plant.parameters.A[1,1]'
    assert f"plant.parameters.A sets the whole array A and {element} one of its elements" in str(info.value)


def test_a_plant_only_episode_equals_the_free_response(osc, tmp_path):
    """The trace of a plant-only episode is the oscillator's free response."""
    from codesign.episode import run_episode_on

    path = tmp_path / "damper.toml"
    path.write_text(plant_only(osc))
    sc = load_scenario(path, assignments=["c=0.4"])
    config = sc.episode_config()
    config.trace_every = 1
    result = run_episode_on(sc.fmu_path(), config)
    names = list(result.trace_names)
    trace = np.array(result.trace)
    t, x = trace[:, names.index("time")], trace[:, names.index("x")]
    a, wd = 0.2, np.sqrt(4.0 - 0.04)
    exact = np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    assert np.abs(x - exact).max() < 1e-3
