"""Vendor FMUs as plants (docs/vendor_fmus.md): FMUs made inside the test
suite by another generator than the BAT's (hand-written C compiled by gcc,
tests/fmus/build.py), model exchange under CVODE with state and time
events, FMI 3.0 arrays, the name map and unit conversion, the generic
controller and expression objectives, broken FMUs and scenarios reported
before anything runs, --fmu, and an oscillator co-designed end to end."""
import json
import math
import shutil
import sys

import numpy as np
import pytest

from codesign.errors import FMUError
from codesign.expression import ExpressionError, compile_expression, parse_objective
from codesign.generic import GenericController
from codesign.specs import ControlSpec, LoopSpec
from codesign.scenario import ScenarioError, load_scenario

from conftest import ARRAY_SCENARIO, REPO, run_cli

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

EXAMPLE = REPO / "scenarios" / "vendor_oscillator.toml"


@pytest.fixture(scope="session")
def osc():
    """FMI 2.0 oscillator, model exchange and co-simulation."""
    return build("oscillator")


@pytest.fixture(scope="session")
def ss3():
    """FMI 3.0 linear state-space model with array parameters."""
    return build("statespace3")


@pytest.fixture(scope="session")
def bat3_fmu():
    from codesign.fmubuild import build_fmu

    return build_fmu("bat3")


def free_response(t, x0, m=1.0, k=4.0, c=0.4):
    """x(t) of m x'' + c x' + k x = 0 from x(0) = x0, x'(0) = 0 (underdamped)."""
    a = c / (2 * m)
    wd = math.sqrt(k / m - a * a)
    return x0 * math.exp(-a * t) * (math.cos(wd * t) + a / wd * math.sin(wd * t))


def run(plant, n, dt=0.01, u=(0.0,)):
    return np.array([plant.step(dt, list(u)).copy() for _ in range(n)])


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path




# -- the plant: model exchange, events, arrays, units ---------------------------------------------

def test_model_exchange_under_cvode_matches_co_simulation_and_the_free_response(osc, plants):
    me = plants(osc, ["F"], ["x", "v"], interface="model_exchange", tolerance=1e-10)
    cs = plants(osc, ["F"], ["x", "v"])
    assert me.interface == "model_exchange" and me.integrator == "cvode" and cs.interface == "co_simulation"
    for plant in (me, cs):
        plant.reset({"x0": 0.1})        # m (the FMU declares x0 in mm)
    x_me, x_cs = run(me, 300)[:, 0], run(cs, 300)[:, 0]
    exact = np.array([free_response(0.01 * (i + 1), 0.1) for i in range(300)])
    np.testing.assert_allclose(x_me, exact, atol=2e-7)
    np.testing.assert_allclose(x_cs, exact, atol=1e-8)
    # reset reuses the instance and the integrator
    me.reset({"x0": -0.05})
    assert run(me, 100)[-1, 0] == pytest.approx(free_response(1.0, -0.05), abs=2e-7)


def test_model_exchange_handles_a_state_event_and_a_time_event(osc, plants):
    me = plants(osc, ["F"], ["x", "v", "impacts"], interface="model_exchange", tolerance=1e-10)
    me.reset({"v0": 0.5, "x_stop": 0.1, "restitution": 0.5})
    y = run(me, 500)
    assert 1 <= y[-1, 2] <= 3                          # the bump stop was hit (event indicator)
    assert y[:, 0].max() <= 0.1 + 1e-9                 # and never passed
    hit = int(np.argmax(y[:, 2] > 0))
    assert y[hit - 1, 1] > 0 > y[hit, 1]               # the velocity reversed there
    # a time event at t_step = 0.505 s, between two samples: the step force switches on exactly there
    cs = plants(osc, ["F"], ["x", "v"])
    for plant in (me, cs):
        plant.reset({"t_step": 0.505, "F_step": 1.0})
    a, b = run(me, 300)[:, 0], run(cs, 300)[:, 0]
    assert a[49] == 0 and a[50] > 0
    np.testing.assert_allclose(a, b, atol=1e-7)


def test_fmi3_arrays_map_elements_and_whole_arrays(ss3, plants):
    for interface in ("co_simulation", "model_exchange"):
        plant = plants(ss3, ["u"], ["y", "x[2]", "x[1]"], interface=interface, tolerance=1e-10)
        plant.reset({"x0[1]": 0.1, "A[2,2]": -0.4})    # elements: the other ones keep their start values
        y = run(plant, 300)
        assert y[-1, 0] == pytest.approx(free_response(3.0, 0.1), abs=1e-6)
        assert y[-1, 2] == y[-1, 0]                    # y = C x with C = [1, 0]
        plant.reset({"B": [0.0, 2.0], "A": [0.0, 1.0, -4.0, -0.4]})   # whole arrays
        np.testing.assert_allclose(plant.get(["B[2]", "A[2,1]"]), [2.0, -4.0])
        y = run(plant, 300, u=(0.5,))                  # x'' + 0.4 x' + 4 x = 2 u: static gain 0.25
        assert y[-1, 0] == pytest.approx(0.25 * (1 - free_response(3.0, 1.0)), abs=1e-6)
    with pytest.raises(FMUError, match=r"A\[3,1\]: index out of range for A of shape 2x2"):
        plants(ss3, [], ["A[3,1]"])
    with pytest.raises(FMUError, match="x is an array of shape 2; an output is a scalar or one element"):
        plants(ss3, [], ["x"])


def test_name_map_and_units_convert_between_typed_fmu_and_internal_values(osc, plants):
    plant = plants(osc, ["force"], ["pos", "T_out", "T_C"], interface="model_exchange",
                   name_map={"pos": "x", "force": "F", "x_init": "x0", "T_C": "T_out"},
                   units={"pos": "mm", "T_C": "degC"})
    y = plant.reset({"x_init": 0.1, "T_ambient": 300.0})  # m (FMU: mm); K (FMU: degC)
    assert y[0] == pytest.approx(0.1)          # internal values are SI whatever the typed unit
    assert y[1] == pytest.approx(300.0)        # degC from the FMU, K inside codesign
    assert y[2] == pytest.approx(26.85)        # typed in degC: its internal value keeps the offset
    np.testing.assert_allclose(plant.get(["x0", "T_ambient"]), [0.1, 300.0])
    assert plant._fmu.getReal([plant.variables["x0"].value_reference]) == [pytest.approx(100.0)]
    with pytest.raises(FMUError, match=r"x_init = 2 is outside its declared range \[-1, 1\] m"):
        plant.reset({"x_init": 2.0})


def test_scenario_units_typed_display_and_offsets(osc, tmp_path):
    text = f"""
[plant]
fmu = "{osc}"
[plant.map]
x_init = {{ fmu = "x0", unit = "mm" }}
stiff = {{ fmu = "k", unit = "display" }}
T = {{ fmu = "T_ambient", unit = "degC" }}
[plant.parameters]
x_init = 50.0
stiff = 0.006
T = 25.0
[control]
[[control.loop]]
measure = "x"
actuate = "F"
[objective]
expression = "integral(x**2)"
sense = "min"
[episode]
duration = 1.0
"""
    from codesign.episode import run_episode_on

    sc = load_scenario(write(tmp_path, text))
    assert sc.plant["x_init"] == pytest.approx(0.05)           # 50 mm, in m
    assert sc.plant["stiff"] == pytest.approx(6.0)             # 0.006 N/mm (the display unit), in N/m
    assert sc.plant["T"] == pytest.approx(25.0)                # degC typed: internal keeps the offset
    assert sc.typed()["plant"] == pytest.approx({"x_init": 50.0, "stiff": 0.006, "T": 25.0})
    si = load_scenario(write(tmp_path, text.replace(', unit = "mm"', "").replace("x_init = 50.0", "x_init = 0.05")
                             .replace(', unit = "display"', "").replace("stiff = 0.006", "stiff = 6.0"), "si.toml"))
    assert si.plant_units["x_init"] == ("m", 1.0) and si.plant_units["stiff"] == ("N/m", 1.0)
    a, b = (run_episode_on(s.fmu_path(), s.episode_config()) for s in (sc, si))
    assert a.ok and a.J > 0 and a.J == b.J                     # the FMU saw the same values
    with pytest.raises(ScenarioError) as info:                 # 2000 K is 1726.85 degC, above the FMU's 1000
        load_scenario(write(tmp_path, text.replace("T = 25.0", "T_ambient = 2000.0"), "hot.toml"))
    assert info.value.field == "plant.parameters.T_ambient"
    assert "2000 K is outside the FMU's declared range [0, 1273.15] K" in info.value.reason
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text.replace("T = 25.0", "T = 25.0\nT_ambient = 300.0"), "twice.toml"))
    assert info.value.field == "plant.parameters.T_ambient" and "sets the same FMU variable as T" in info.value.reason


# -- the generic controller and expressions ---------------------------------------------------------

def test_generic_lead_loop_is_the_lead_filter_and_pid_integrates_with_anti_windup():
    from codesign.flight.lead import LeadFilter

    loop = LoopSpec("z", "lead", "y", "u")
    params = {n: s.to_si(s.default) for n, s in ControlSpec((loop,)).parameter_specs().items()}
    params.update(kp_z=1.5, kd_z=0.3, tau_z=0.2, z_sp=1.0)
    ctrl = GenericController(ControlSpec((loop,)), params, 0.025, ["y"])
    ref = LeadFilter(1.5, 0.3, 0.2, 0.025)
    ys = np.sin(np.linspace(0, 3, 50))
    np.testing.assert_allclose([ctrl([y], 0.0)[0] for y in ys], [ref(1.0 - y) for y in ys], rtol=1e-12)
    pid = LoopSpec("p", "pid", "y", "u")
    params = {n: s.to_si(s.default) for n, s in ControlSpec((pid,)).parameter_specs().items()}
    params.update(kp_p=0.0, ki_p=2.0, p_sp=1.0, u_max_p=1.0)
    ctrl = GenericController(ControlSpec((pid,)), params, 0.1, ["y"])
    u = [ctrl([0.0], 0.1 * k)[0] for k in range(20)]
    assert u[4] == pytest.approx(2.0 * 0.1 * 4.5)            # Tustin integral of e = 1
    assert max(u) == 1.0 and ctrl.loops[0].integrator.y < 0.6  # saturated, the integrator held
    ctrl.set("ki_p", 1.0)
    with pytest.raises(ValueError, match="tau_p cannot change during a run"):
        ctrl.set("tau_p", 1.0)


@pytest.mark.parametrize("text, reason", [
    ("integral(__import__('os').system('true'))", "\"__import__('os').system\" is not a function"),
    ("integral(x.__class__)", "attribute access is not allowed"),
    ("integral((lambda: x)())", "'lambda: x' is not a function an expression may call"),
    ("integral([x for x in y])", "listcomp is not allowed"),
    ("integral(x if x else 1)", "ifexp is not allowed"),
    ("integral(open('f'))", "'open' is not a function"),
    ("integral(x) + 1", "an objective is one of integral(...), mean(...)"),
    ("mean(mean(x))", "mean() can only be the whole objective"),
    ("integral('x')", "'x' is not a number"),
])
def test_unsafe_or_malformed_expressions_are_refused(text, reason):
    with pytest.raises(ExpressionError) as info:
        _, inner = parse_objective(text)
        compile_expression(inner, lambda n: n if n in ("x", "y") else None)
    assert reason in str(info.value)


def test_expressions_read_dotted_fmu_names_and_array_elements():
    expr = compile_expression("(body.xcm - x_ref)**2 + 0.1*A[2,1] + sqrt(abs(t)) * pi",
                              lambda n: n if n in ("body.xcm", "x_ref", "A[2,1]", "t") else None)
    assert expr.names == ("body.xcm", "x_ref", "A[2,1]", "t")
    assert expr(3.0, 1.0, 10.0, 4.0) == pytest.approx(4.0 + 1.0 + 2 * math.pi)


# -- the BAT and its FMI 3.0 build as vendor FMUs ------------------------------------------------------

def test_the_bat_under_a_name_map_and_its_fmi3_build_fly_the_same_episode(bat_fmu, bat3_fmu, tmp_path):
    from codesign.episode import run_episode_on

    # a steady flow: FMI 3.0 has no input derivatives, so only the FMI 2.0 build interpolates eqs 26-28
    base = ("[flight]\nmode = 'stationary'\n[episode]\nduration = 6.0\n[objective]\nwindow_start = 2.0\n"
            "[perturbation]\namplitude_scale = 0.0\n")
    plain = load_scenario(write(tmp_path, base + "[plant.parameters]\nx_cm = 0.46\n", "plain.toml"))
    mapped = f"""
[plant]
fmu = "{bat_fmu}"
[plant.map]
centre_of_mass = "x_cm"
[plant.parameters]
centre_of_mass = 0.46
"""
    mapped = load_scenario(write(tmp_path, base + mapped, "mapped.toml"))
    # the map is honoured for the flight controller's names too: here pitch and roll are swapped
    swapped = load_scenario(write(tmp_path, base + f"[plant]\nfmu = '{bat_fmu}'\n[plant.map]\ntheta = 'phi'\n"
                                  "phi = 'theta'\n", "swapped.toml"))
    fmi3 = load_scenario(write(tmp_path, base + f"[plant]\nfmu = '{bat3_fmu}'\n[plant.parameters]\nx_cm = 0.46\n",
                               "fmi3.toml"))
    assert mapped.plant_spec.name_map == (("centre_of_mass", "x_cm"),) and fmi3.plant_spec is None
    a, b, c = (run_episode_on(s.fmu_path(), s.episode_config()) for s in (plain, mapped, fmi3))
    assert a.ok and b.ok and c.ok
    assert b.J == a.J and c.J == pytest.approx(a.J, rel=1e-6)
    s = run_episode_on(swapped.fmu_path(), swapped.episode_config())
    assert not s.ok or s.J != pytest.approx(a.J, rel=1e-3)


# -- broken FMUs and scenarios: each its own message, nothing runs -------------------------------

OSC_SCENARIO = """
[plant]
fmu = "{fmu}"
{interface}
[plant.map]
position = "{position}"
force = "{force}"
damping = "c"
[plant.parameters]
damping = {damping}
[control]
dt = 0.05
[[control.loop]]
name = "x"
measure = "position"
actuate = "force"
[objective]
expression = "mean(position**2)"
sense = "min"
[episode]
duration = 10.0
[design]
damping = [0.2, 3.0]
[outer]
strategy = "gp_bo"
batch_size = 2
iterations = 1
"""
ME = 'interface = "model_exchange"\nintegrator = "cvode"'


def broken_fmu(kind, osc, tmp_path):
    if kind == "not a zip":
        path = tmp_path / "junk.fmu"
        path.write_text("this is not an FMU")
        return path
    if kind == "no binary":
        return build("oscillator_win")
    if kind == "model exchange only":
        return build("oscillator_me")
    return osc


@pytest.mark.parametrize("kind, changes, field, reason", [
    ("not a zip", {}, "plant.fmu", "not an FMU: not a zip archive"),
    ("no binary", {}, "plant.fmu", "no binary for this platform (linux64); the FMU has: win64"),
    ("model exchange only", {"interface": ""}, "plant.fmu",
     "co-simulation required but the FMU has no co-simulation interface; the FMU supports model exchange only: "
     "choose an integrator"),
    ("missing variable", {"position": "xpos"}, "plant.map.position",
     "position is mapped to 'xpos', which the FMU does not have"),
    ("wrong causality", {"force": "energy"}, "control.loop[1].actuate",
     "force (FMU variable energy) has causality 'output'; the controller drives inputs"),
    ("wrong causality", {"position": "k"}, "control.loop[1].measure",
     "position (FMU variable k) has causality 'parameter'; a measurement must be an output"),
    ("out of range", {"damping": "250.0"}, "plant.parameters.damping",
     "250 N.s/m is outside the FMU's declared range [0, 100] N.s/m"),
])
def test_broken_fmus_and_scenarios_are_named_before_anything_runs(osc, tmp_path, kind, changes, field, reason):
    values = {"fmu": broken_fmu(kind, osc, tmp_path), "interface": ME, "position": "x", "force": "F",
              "damping": "1.0", **changes}
    path = write(tmp_path, OSC_SCENARIO.format(**values))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert len(err.errors) == 1 and err.field == field and reason in err.reason, str(err)
    assert str(path) in str(err)
    if kind in ("not a zip", "out of range"):  # the command prints any ScenarioError so: a file and a value
        proc = run_cli("run", path, "--out", tmp_path / "never")
        assert proc.returncode == 1 and field in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "never").exists()


def test_every_mistake_of_a_vendor_scenario_is_reported_at_once(osc, tmp_path):
    text = OSC_SCENARIO.format(fmu=osc, interface=ME, position="x", force="F", damping="400") \
        .replace('expression = "mean(position**2)"', 'expression = "mean(positon**2)"') \
        .replace("damping = [0.2, 3.0]", "damping = [0.2, 300.0]\nkp_x = [0, 5]\ntau_x = [0.01, 0.1]")
    text = text.replace("[plant.parameters]", "[plant.parameters]\nk = -1\nx0 = 2.0")
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    fields = [e.field for e in info.value.errors]
    assert fields == ["objective.expression", "plant.parameters.k", "plant.parameters.x0",
                      "plant.parameters.damping", "design.damping"]
    assert "did you mean position" in info.value.errors[0].reason


def test_structural_bat_only_and_unknown_names_are_refused(osc, tmp_path):
    text = OSC_SCENARIO.format(fmu=osc, interface=ME, position="x", force="F", damping="1.0")
    cases = [
        (text + "\n[perturbation]\namplitude_scale = 0\n", "perturbation", "BAT flight controller's"),
        (text.replace("[control]\n", "[control]\nfoo = 1\n"), "control.foo", "unknown name 'foo'"),
        (text.replace('name = "x"', 'name = "x"\nki = 1\nkind = "lead"'), "control.loop[1].ki",
         "a lead loop has no integral gain"),
        (text.replace("[episode]", "[inner]\nstrategy = 'rgp'\n[inner.parameters]\ntau_x = [0.1, 1, 0.5]\n"
                      "[episode]"), "inner.parameters.tau_x", "fixed during an episode"),
        (text.replace('sense = "min"\n', ''), "objective.sense", "needs sense"),
        (text.replace('expression = "mean(position**2)"', 'kind = "power_factor"'), "objective.kind",
         "for the BAT's indices"),
        (text.replace("[objective]", "[control.inputs]\nF_dist = 'sin(omega*t)'\n[objective]"),
         "control.inputs.F_dist", "unknown name 'omega'"),
    ]
    for scenario, field, reason in cases:
        with pytest.raises(ScenarioError) as info:
            load_scenario(write(tmp_path, scenario))
        assert any(e.field == field and reason in e.reason for e in info.value.errors), str(info.value)


def test_a_bat_scenario_on_a_foreign_fmu_says_what_the_flight_controller_needs(osc, tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(REPO / "scenarios" / "quick.toml", fmu=osc)
    first = info.value.errors[0]
    assert first.field == "plant.fmu" and "the BAT flight controller needs input u_center" in first.reason
    assert "output power_factor" in first.reason and "[plant.map]" in first.reason


# -- end to end: the oscillator co-designed from a scenario file ------------------------------------

@pytest.fixture(scope="module")
def example_run(vendor_study):
    """The session's study of this scenario on a copy of the oscillator: (run dir, the run command's process)."""
    return vendor_study.out, vendor_study.proc


@pytest.mark.slow
def test_a_fixed_controller_study_of_the_oscillator_runs_with_a_replaced_fmu(osc, tmp_path):
    head, rest = EXAMPLE.read_text().split("[inner]", 1)
    text = (head + "[episode]" + rest.split("[episode]", 1)[1]).replace("kp = 2.0", "kp = 5.0") \
        .replace("duration = 300.0", "duration = 40.0") \
        .replace('sense = "min"', 'sense = "min"\nwindow_start = 8.5841')     # ten periods of x^2
    path = write(tmp_path, text, "fixed.toml")
    fmu = tmp_path / "copy" / "Oscillator.fmu"
    fmu.parent.mkdir()
    shutil.copyfile(osc, fmu)
    proc = run_cli("run", path, "--fmu", fmu, "--out", tmp_path / "run", "--workers", 2)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["fmu"] == str(fmu) and result["status"] == "done"
    best = result["best"]
    assert best["plant"]["damping"] >= 2.6
    c = best["plant"]["damping"]
    assert best["objective"] == pytest.approx((1 + 0.05 * 25) / (64 + c ** 2) / 8, rel=0.03)


def test_the_oscillator_is_co_designed_end_to_end_with_the_generic_controller(example_run):
    out, proc = example_run
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "done" and result["mode"] == "generic"
    assert result["objective"] == {"kind": "expression", "sense": "min"}
    best = result["best"]
    # the index (1 + 0.05 kp^2) / ((3 + kp)^2 + c^2) / 8 falls with c everywhere: c at the upper bound
    assert best["plant"]["damping"] >= 2.6
    assert 3.0 <= best["controller"]["kp_x"] <= 9.0    # flat optimum near 5 at c = 3
    kp, c = best["controller"]["kp_x"], best["plant"]["damping"]
    analytic = (1 + 0.05 * kp ** 2) / ((3 + kp) ** 2 + c ** 2) / 8
    assert best["objective"] == pytest.approx(analytic, rel=0.05)
    table = {row["case"]: row["J"] for row in result["table16"]}
    assert table["optimal system"] < table["nominal system"]
    assert result["episodes"]["ok"] == result["episodes"]["episodes"] == 13


def test_fmu_replacement_with_another_interface_is_refused_before_anything_runs(bat_fmu, tmp_path):
    proc = run_cli("run", EXAMPLE, "--fmu", bat_fmu, "--out", tmp_path / "never")
    assert proc.returncode == 1 and not (tmp_path / "never").exists()
    assert "plant.interface" in proc.stderr and "no model-exchange interface" in proc.stderr
    assert "plant.map.force: force is mapped to 'F', which the FMU does not have" in proc.stderr
    missing = run_cli("run", EXAMPLE, "--fmu", tmp_path / "nope.fmu", "--out", tmp_path / "never")
    assert missing.returncode == 1 and "FMU not found" in missing.stderr


def test_a_scenario_maps_fmi3_array_elements_and_whole_arrays(ss3, tmp_path):
    from codesign.episode import run_episode_on

    text = ARRAY_SCENARIO.format(head="", fmu=ss3, input_gain="[0.0, 1.0]", window_start=5.0, duration=20.0)
    sc = load_scenario(write(tmp_path, text))
    assert sc.plant == {"input_gain": [0.0, 1.0], "spring": -4.0}  # the design's nominal: A[2,1]'s start
    assert sc.controller["p_sp"] == pytest.approx(0.1)              # typed in mm, m inside
    assert sc.typed_controller({"p_sp": 0.1}) == {"p_sp": pytest.approx(100.0)}
    config = sc.episode_config()
    config.trace_every = 20
    result = run_episode_on(sc.fmu_path(), config)
    assert result.ok and 0 <= result.J < 1e-3
    assert result.trace[-1][result.trace_names.index("position")] == pytest.approx(0.1, abs=1e-3)  # PID settles
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text.replace("input_gain = [0.0, 1.0]", "input_gain = [0.0, 1.0, 2.0]")
                            .replace('spring = "A[2,1]"', 'spring = "A[3,1]"'), "bad.toml"))
    reasons = {e.field: e.reason for e in info.value.errors}
    assert "index out of range for A of shape 2x2" in reasons["plant.map.spring"]
    assert "input_gain takes 2 values, got 3" in reasons["plant.parameters.input_gain"]


def test_an_expression_objective_on_the_bat_equals_the_built_in_index(tmp_path):
    from codesign.episode import run_episode_on

    base = "[episode]\nduration = 8.0\n[objective]\nwindow_start = 2.0\n"
    built_in = load_scenario(write(tmp_path, base + "kind = 'quality_of_flight'\nk2 = 30\nk3 = 30\n", "a.toml"))
    expr = load_scenario(write(tmp_path, base + "expression = 'integral(Phi**2 + 30*psi**2 + 30*phi**2)'\n"
                               "sense = 'min'\n", "b.toml"))
    assert expr.objective == "expression" and expr.sense == "min" and expr.mode == "stationary"
    a, b = (run_episode_on(s.fmu_path(), s.episode_config()) for s in (built_in, expr))
    assert a.ok and b.J == pytest.approx(a.J, rel=1e-12)
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, base + "expression = 'integral(Phi**2 * t)'\nsense = 'min'\n", "c.toml"))
    assert "unknown name 't'" in info.value.reason and "plant outputs (with the BAT" in info.value.reason


@pytest.mark.parametrize("drive, reason", [
    ("1e308*1e308", "fmi2SetReal: input 12 = inf is not finite"),   # the FMU says why
    ("1/(0*t)", "expression failed at t = 0 s: float division by zero"),
])
def test_a_failing_model_exchange_episode_is_a_result_with_its_reason(osc, tmp_path, drive, reason):
    from codesign.episode import run_episode_on

    text = OSC_SCENARIO.format(fmu=osc, interface=ME, position="x", force="F", damping="1.0")
    text = text.replace("[objective]", f"[control.inputs]\nF_dist = '{drive}'\n[objective]")
    sc = load_scenario(write(tmp_path, text))
    result = run_episode_on(sc.fmu_path(), sc.episode_config())
    assert result.status == "failed" and result.J is None and reason in result.reason, result.reason


# -- a guard on the plant's outputs during adaptation -------------------------------------------

def example_with(osc, guard=""):
    text = EXAMPLE.read_text().replace('"../runs/fmus/Oscillator.fmu"', f'"{osc}"')
    return text.replace("[episode]", f"{guard}\n[episode]", 1) if guard else text


def test_a_guard_that_never_fails_changes_nothing_and_one_that_always_fails_acts_once_per_hold(osc, tmp_path):
    from codesign.episode import run_episode_on

    results = {}
    for name, guard in [("none", ""), ("never", "[inner.guard]\nposition = { min = -1e9, max = 1e9 }"),
                        ("always", "[inner.guard]\nposition = { max = -1e9 }")]:
        sc = load_scenario(write(tmp_path, example_with(osc, guard), f"{name}.toml"))
        results[name] = run_episode_on(str(sc.fmu_path()), sc.episode_config())
    none, never, always = results["none"], results["never"], results["always"]
    assert none.ok and never.ok and always.ok
    assert never.J == none.J and never.controller == none.controller
    assert none.adapter_report["guard_events"] == never.adapter_report["guard_events"] == 0
    # once per guard_hold (select_every = 1 s) from the end of the warm-up (10 s) to convergence
    adapting = always.convergence_time - 10.0
    assert abs(always.adapter_report["guard_events"] - adapting / 1.0) <= 1.5
    assert always.reduced_fraction < none.reduced_fraction


def test_guard_mistakes_are_each_named(osc, tmp_path):
    guard = ("[inner.guard]\nposition = { min = 1.0, max = 0.5 }\nvelocity = { max = 2.0 }\n"
             "force = 3.0\nstiffness = { max = 9.0 }\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, example_with(osc, guard)))
    errors = {e.field: e.reason for e in info.value.errors}
    assert set(errors) == {"inner.guard.position", "inner.guard.velocity", "inner.guard.force",
                           "inner.guard.stiffness"}, errors
    assert "min = 1 must be below max = 0.5" in errors["inner.guard.position"]
    assert "unknown name 'velocity'" in errors["inner.guard.velocity"]
    assert "expected a table with min and/or max" in errors["inner.guard.force"]
    assert "a measurement must be an output" in errors["inner.guard.stiffness"]
    es = example_with(osc, "[inner.guard]\nposition = { max = 1.0 }").replace('strategy = "rgp"',
                                                                              'strategy = "extremum_seeking"')
    es = es[:es.index("[inner.settings]")] + es[es.index("[inner.guard]"):]
    with pytest.raises(ScenarioError, match="inner.guard.position: extremum_seeking has no design space"):
        load_scenario(write(tmp_path, es, "es.toml"))
