"""`codesign inspect` and `codesign export`: what an FMU declares (FMI 2.0 and
3.0, arrays, broken files), every export format written and read back by
its own reader, the .ssv against fmpy's SSP schemas, the .ssp simulated by
fmpy with the values applied, the round trip from the quick study back to
its objective, and the dynamic-similarity laws of section 2.4."""
import csv
import hashlib
import json
import math
import pathlib
import re
import sys
import zipfile

import numpy as np
import pytest

from codesign.fmubuild import build_fmu

from conftest import ARRAY_SCENARIO, REPO, run_cli, zip_files


@pytest.fixture(scope="module")
def quick_run(quick_study):
    """The session's quick study: (run dir, result.json)."""
    result = quick_study.result
    assert result["best"].get("objective") is not None and result["best"].get("objective_episode")
    return quick_study.out, result


@pytest.fixture(scope="module")
def exports(quick_run, tmp_path_factory):
    """Every format exported from the quick study by the CLI: {format: path}."""
    run, _ = quick_run
    folder = tmp_path_factory.mktemp("exports")
    paths = {}
    for fmt in ("ssv", "ssp", "json", "csv", "mat", "modelica"):
        proc = run_cli("export", run, "--format", fmt, "-o", f"{folder}/")
        assert proc.returncode == 0, proc.stderr
        paths[fmt] = pathlib.Path(proc.stdout.strip().splitlines()[-1])
        assert paths[fmt].is_file()
    return paths


# -- inspect -----------------------------------------------------------------------

def test_inspect_bat_fmi2_text_and_json():
    fmu = build_fmu("bat")
    proc = run_cli("inspect", fmu)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert re.search(r"FMI version\s+2\.0", text)
    assert "co-simulation (BAT)" in text and "linux64" in text and "binary present" in text
    assert re.search(r"canGetAndSetFMUstate\s+true", text) and re.search(r"canSerializeFMUstate\s+true", text)
    assert re.search(r"needsExecutionTool\s+false", text)
    assert "generation tool" in text and "codesign fmus/bat/variables.py" in text
    assert re.search(r"\| x_cm \| Real \| 0\.48 \| 0\.01 \| 0\.99 \| 1 \| fixed \| parameter", text)
    assert re.search(r"Inputs \(7\)", text) and "| v_wind_x |" in text
    assert re.search(r"Outputs \(40\)", text) and "| theta | Real | rad |" in text

    info = json.loads(run_cli("inspect", fmu, "--json").stdout)
    assert info["fmi_version"] == "2.0" and info["model_name"] == "BAT" and info["runs_here"]
    caps = info["kinds"]["co-simulation"]["capabilities"]
    assert caps["canGetAndSetFMUstate"] and caps["canSerializeFMUstate"] and not caps["needsExecutionTool"]
    assert info["counts"] == {"variables": 103, "parameters": 56, "inputs": 7, "outputs": 40}
    x_cm = next(v for v in info["parameters"] if v["name"] == "x_cm")
    assert (x_cm["start"], x_cm["min"], x_cm["max"], x_cm["variability"], x_cm["causality"]) == \
        (0.48, 0.01, 0.99, "fixed", "parameter")
    assert info["units"]["m/s"]["base"] == {"m": 1, "s": -1}


def test_inspect_bat_fmi3():
    info = json.loads(run_cli("inspect", build_fmu("bat3"), "--json").stdout)
    assert info["fmi_version"] == "3.0" and info["binaries"] == ["x86_64-linux"] and info["runs_here"]
    caps = info["kinds"]["co-simulation"]["capabilities"]
    assert caps["canGetAndSetFMUState"] and caps["canSerializeFMUState"]  # FMI 3.0 spelling
    assert caps["maxOutputDerivativeOrder"] == 0 and caps["hasEventMode"] is False
    assert {v["name"] for v in info["parameters"]} >= {"x_cm", "K_A", "net_buoyancy"}
    assert all(v["type"] == "Float64" for v in info["outputs"])


ARRAYS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Arrays" instantiationToken="{0b9d1f4e-0000-4000-8000-000000000001}"
  generationTool="tests/test_export.py">
  <CoSimulation modelIdentifier="Arrays" canGetAndSetFMUState="true" providesDirectionalDerivatives="true"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="4"/>
    <Float64 name="gains" valueReference="2" causality="parameter" variability="tunable" start="1 2 3" unit="m">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="table" valueReference="3" causality="parameter" variability="fixed" start="0 0 0 0 0 0 0 0">
      <Dimension valueReference="1"/>
      <Dimension start="2"/>
    </Float64>
    <Float64 name="u" valueReference="5" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="4" causality="output" variability="continuous">
      <Dimension start="3"/>
    </Float64>
  </ModelVariables>
  <ModelStructure><Output valueReference="4"/></ModelStructure>
</fmiModelDescription>
"""


def test_inspect_fmi3_arrays_with_their_dimensions(tmp_path):
    fmu = zip_files(tmp_path / "arrays.fmu", {"modelDescription.xml": ARRAYS_XML})
    proc = run_cli("inspect", fmu)
    assert proc.returncode == 0, proc.stderr
    assert "| gains[3] | Float64 | 1 2 3 |" in proc.stdout and "| table[n,2] |" in proc.stdout
    assert "| y[3] |" in proc.stdout
    assert "NO BINARY" in proc.stdout and "no binary for this platform" in proc.stdout
    assert re.search(r"providesDirectionalDerivatives\s+true", proc.stdout)
    info = json.loads(run_cli("inspect", fmu, "--json").stdout)
    table = next(v for v in info["parameters"] if v["name"] == "table")
    assert table["dimensions"] == ["n", 2] and table["shape"] == [4, 2]
    assert next(v for v in info["parameters"] if v["name"] == "n")["causality"] == "structuralParameter"


def test_inspect_broken_files_each_with_its_own_message(tmp_path):
    missing = tmp_path / "missing.fmu"
    not_zip = tmp_path / "text.fmu"
    not_zip.write_text("not a zip")
    no_md = zip_files(tmp_path / "empty.fmu", {"binaries/linux64/x.so": ""})
    nested = zip_files(tmp_path / "nested.fmu", {"plant/modelDescription.xml": ARRAYS_XML})
    malformed = zip_files(tmp_path / "malformed.fmu", {"modelDescription.xml": ARRAYS_XML[:400]})
    cases = [(missing, "file not found"), (not_zip, "not an FMU: not a zip archive"),
             (no_md, "no modelDescription.xml at the root of the archive"),
             (nested, "found plant/modelDescription.xml"),
             (malformed, "modelDescription.xml is not well-formed XML")]
    messages = set()
    for path, reason in cases:
        proc = run_cli("inspect", path)
        assert proc.returncode == 1, (path, proc.stdout)
        assert proc.stderr.startswith(f"codesign inspect: {path}: ") and reason in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
        messages.add(proc.stderr.split(": ", 2)[2])
    assert len(messages) == len(cases)


# -- every format, read back ---------------------------------------------------------

# the exported theta_sp's origin: the adapted value, or the scenario's own when the study kept the nominal
# controller (it beat the adapted one at the optimal plant in Table 16)
ORIGIN = {"adapted": "adapted", "refined": "refined", "nominal": "default"}


def test_json_export(quick_run, exports):
    _, result = quick_run
    best = result["best"]
    data = json.loads(exports["json"].read_text())
    assert data["format"] == "codesign.export" and data["model"] == "BAT"
    assert data["values"]["plant"] == best["plant_si"]
    assert data["values"]["controller"]["theta_sp"] == best["controller_si"]["theta_sp"]
    assert set(data["values"]["controller"]) >= {"kp_theta", "kd_theta", "tau_z", "u_sat"}
    params = {(p["kind"], p["name"]): p for p in data["parameters"]}
    assert params["plant", "x_cm"]["origin"] == "optimised" and params["plant", "x_cm"]["unit"] == "1"
    theta = params["controller", "theta_sp"]
    assert theta["origin"] == ORIGIN[best["controller_source"]] and theta["unit"] == "rad" and \
        theta["typed_unit"] == "deg"
    assert theta["typed_value"] == pytest.approx(best["controller"]["theta_sp"], rel=1e-12)
    assert params["flow", "v_x_base"]["unit"] == "m/s"
    obj = data["objective"]
    assert obj["value"] == best["objective"] and obj["episode"] == best["objective_episode"]
    assert (obj["kind"], obj["sense"], obj["unit"]) == ("quality_of_flight", "min", "s")
    prov = data["provenance"]
    assert prov["fmu_sha256"] == result["fmu_sha256"] and prov["fmu"] == result["fmu"]
    assert prov["scenario"] == result["scenario"] and prov["codesign_version"] and prov["exported"]
    assert prov["study_finished"] == result["finished"]


def test_csv_export(quick_run, exports):
    _, result = quick_run
    with open(exports["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    params = {(r["kind"], r["name"]): r for r in rows if r["kind"] in ("plant", "controller", "flow")}
    for name, value in result["best"]["plant_si"].items():
        assert float(params["plant", name]["value"]) == value
    theta = params["controller", "theta_sp"]
    assert float(theta["value"]) == result["best"]["controller_si"]["theta_sp"]
    assert float(theta["typed_value"]) == pytest.approx(result["best"]["controller"]["theta_sp"], rel=1e-12)
    assert (theta["unit"], theta["typed_unit"], theta["origin"]) == \
        ("rad", "deg", ORIGIN[result["best"]["controller_source"]])
    (J,) = [r for r in rows if r["kind"] == "objective"]
    assert float(J["value"]) == result["best"]["objective"]
    prov = {r["name"]: r["value"] for r in rows if r["kind"] == "provenance"}
    assert prov["fmu_sha256"] == result["fmu_sha256"] and prov["study"] == "quick"


def test_mat_export(quick_run, exports):
    from scipy.io import loadmat

    _, result = quick_run
    m = loadmat(exports["mat"], simplify_cells=True)
    assert {k: float(v) for k, v in m["plant"].items()} == result["best"]["plant_si"]
    assert m["controller"]["theta_sp"] == result["best"]["controller_si"]["theta_sp"]
    assert m["units"]["controller"]["kp_theta"] == "(m/s)/rad" and m["units"]["plant"]["x_cm"] == "1"
    assert m["objective"]["value"] == result["best"]["objective"] and m["objective"]["kind"] == "quality_of_flight"
    assert list(m["objective"]["window"]) == result["best"]["objective_episode"]["window"]
    assert m["provenance"]["fmu_sha256"] == result["fmu_sha256"]


def test_modelica_export(quick_run, exports):
    _, result = quick_run
    text = exports["modelica"].read_text()
    (modifier,) = re.findall(r"^BAT\(([^)]*)\)$", text, flags=re.M | re.S)
    values = dict(re.findall(r"(\w+)\s*=\s*([-+0-9.eE]+)", modifier))
    assert {k: float(v) for k, v in values.items()} == result["best"]["plant_si"]
    record = re.search(r"^record BATController .*?^end BATController;$", text, flags=re.M | re.S).group(0)
    theta = re.search(r'parameter Real theta_sp\(unit = "rad"\) = ([-+0-9.eE]+) "', record)
    assert float(theta.group(1)) == result["best"]["controller_si"]["theta_sp"]
    assert re.search(r'parameter Real kp_theta\(unit = "m/\(s\.rad\)"\) = ', record)
    assert f"fmu_sha256: {result['fmu_sha256']}" in text


def test_ssv_passes_fmpy_schema_and_declares_its_units(quick_run, exports):
    from fmpy.ssp.ssd import read_ssv, validate_tree
    from lxml import etree

    _, result = quick_run
    root = etree.parse(str(exports["ssv"])).getroot()
    validate_tree(root, "SystemStructureParameterValues.xsd")  # raises with the schema's errors
    assert root.get("version") == "1.0"
    pset = read_ssv(str(exports["ssv"]))  # fmpy's reader validates too
    assert {p.name: float(p.value) for p in pset.parameters} == result["best"]["plant_si"]
    assert all(p.type == "Real" and p.unit == "1" for p in pset.parameters)
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    for pset_el in [root] + root.findall(".//ssv:ParameterSet", ns):  # the plant set and the annotated ones
        declared = {u.get("name") for u in pset_el.findall("ssv:Units/ssc:Unit", ns)}
        used = {r.get("unit") for r in pset_el.findall("ssv:Parameters/ssv:Parameter/ssv:Real", ns)}
        assert used <= declared, used - declared
    unit = root.find("ssv:Units/ssc:Unit[@name='1']", ns)
    assert unit.find("ssc:BaseUnit", ns).attrib == {}
    ctrl_units = {u.get("name"): dict(u.find("ssc:BaseUnit", ns).attrib) for u in root.findall(".//ssc:Unit", ns)}
    assert ctrl_units["(m/s)/rad"] == {"m": "1", "s": "-1", "rad": "-1"}


def test_ssp_is_read_and_simulated_by_fmpy_with_the_values_applied(quick_run, exports):
    import fmpy
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp
    from fmpy.ssp.ssd import read_ssd

    from codesign.export import simulate_ssp

    _, result = quick_run
    ssp = exports["ssp"]
    with zipfile.ZipFile(ssp) as zf:
        names = zf.namelist()
        fmu_bytes = zf.read("resources/BAT.fmu")
    assert {"SystemStructure.ssd", "resources/BAT.fmu", "resources/quick.ssv"} <= set(names)
    assert hashlib.sha256(fmu_bytes).hexdigest() == result["fmu_sha256"]
    ssd = read_ssd(str(ssp))  # validates against the SSD schema
    (component,) = ssd.system.elements
    (binding,) = component.parameterBindings
    assert binding.source == "resources/quick.ssv"
    assert {p.name: float(p.value) for p in binding.parameterValues[0].parameters} == result["best"]["plant_si"]

    out = ["theta", "z", "Phi"]
    sim = simulate_ssp(ssp, stop_time=3.0, step_size=0.025)
    fmu = result["fmu"]
    applied = fmpy.simulate_fmu(fmu, stop_time=3.0, step_size=0.025, output_interval=0.025,
                                start_values=result["best"]["plant_si"], output=out)
    nominal = fmpy.simulate_fmu(fmu, stop_time=3.0, step_size=0.025, output_interval=0.025, output=out)
    bare = fmpy_simulate_ssp(str(ssp), stop_time=3.0, step_size=0.025)  # fmpy alone: bindings read, not applied
    # fmpy's SSP rows carry the outputs after the step that starts at their time; its loop accumulates time
    # (t += h), so the communication points differ in the last bits and the results to the solver's tolerance
    n = len(applied) - 1
    for name in out:
        assert np.allclose(sim[f"BAT.{name}"][:n], applied[name][1:], rtol=0, atol=1e-7)
        assert np.allclose(bare[f"BAT.{name}"][:n], nominal[name][1:], rtol=0, atol=1e-7)
    # x_cm and K_A changed: the pitch attitude at t > 0 moves well beyond the solver's tolerance
    assert abs(sim["BAT.theta"][n - 1] - nominal["theta"][n]) > 1e-2


def test_round_trip_ssv_to_episode_reproduces_the_objective(quick_run, exports):
    from fmpy.ssp.ssd import read_ssv

    from codesign.episode import run_episode_on
    from codesign.export import read_ssv as read_export
    from codesign.scenario import load_scenario
    from codesign.store import Store

    run, result = quick_run
    plant = {p.name: float(p.value) for p in read_ssv(str(exports["ssv"])).parameters}
    controller = read_export(exports["ssv"])["controller"]
    store = Store(run)
    scenario = load_scenario(store.meta("scenario_source"), text=store.meta("scenario_text"))
    store.close()
    config = scenario.episode_config()
    config.adapter = None
    config.trace_every = 0
    episode = result["best"]["objective_episode"]
    config.duration, config.window = episode["duration"], tuple(episode["window"])
    config.plant.update(plant)
    config.controller.update(controller)
    outcome = run_episode_on(result["fmu"], config)
    assert outcome.ok, outcome.reason
    assert outcome.J == pytest.approx(result["best"]["objective"], rel=1e-9)


# -- dynamic similarity ----------------------------------------------------------------

MADE_UP_SCENARIO = """
name = "made_up"
[plant]
fmu = "bundled:bat"
[plant.parameters]
L_t0 = 0.6
[controller]
kp_theta = 0.2
kd_theta = 0.1
kp_z = 0.4
T_sq = 5.0
tau_phi = 0.2
[perturbation]
v_x_base = 0.5
"""


@pytest.fixture
def made_up_run(tmp_path):
    """A run directory with a made-up result (no episode is run)."""
    from codesign.store import Store
    from codesign.rundir import file_sha256

    run = tmp_path / "made_up"
    store = Store(run, create=True)
    store.set_meta(scenario_text=MADE_UP_SCENARIO, scenario_source=str(tmp_path / "made_up.toml"),
                   fmu="bundled:bat")
    store.close()
    fmu = build_fmu("bat")
    result = {"status": "done", "reason": "made up", "name": "made_up", "scenario": "made_up.toml", "fmu": str(fmu),
              "fmu_sha256": file_sha256(fmu), "finished": "2026-01-01T00:00:00+0000", "codesign_version": "0.1.0",
              "best": {"plant_si": {"x_cm": 0.45}, "controller_si": {"theta_sp": 0.2}, "objective": 1.5,
                       "objective_episode": {"duration": 40.0, "window": [10.0, 40.0]}}}
    (run / "result.json").write_text(json.dumps(result))
    return run


def test_scale_applies_the_laws(made_up_run, tmp_path):
    from codesign.export import collect, export_run

    plain = collect(made_up_run)
    assert plain.values("plant") == {"x_cm": 0.45, "L_t0": 0.6}  # the run's values only, without --scale
    proc = run_cli("export", made_up_run, "--format", "json", "--scale", 4, "-o", tmp_path / "x4.json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "x4.json").read_text())
    plant, ctrl, flow = (data["values"][k] for k in ("plant", "controller", "flow"))
    base = {e.name: e.value for e in plain.entries}
    expect = {"kd_theta": 4, "kd_phi": 4, "kp_theta": 2, "kp_phi": 2, "u_sat": 2, "kp_z": 0.25, "T_sq": 4,
              "tau_phi": 4, "tau_theta": 4, "tau_z": 4, "theta_sp": 1, "z_sp": 4, "a_sq": 1, "k_cw": 0.5}
    for name, factor in expect.items():
        assert ctrl[name] == pytest.approx(base[name] * factor, rel=1e-12), name
    assert flow["v_x_base"] == pytest.approx(0.5 * 2) and flow["omega_dist"] == pytest.approx(2 * math.pi / 2)
    assert plant["x_cm"] == 0.45 and plant["net_buoyancy"] == 0.25 and plant["K_A"] == 1.0
    assert plant["L_t0"] == pytest.approx(2.4) and plant["body_length"] == pytest.approx(0.107 * 4)
    assert plant["A_H0"] == pytest.approx(0.002 * 16) and plant["body_volume"] == pytest.approx(1.7e-4 * 64)
    assert plant["tau_winch"] == pytest.approx(0.05 * 2) and plant["rho"] == 1000.0
    assert len(plant) == 56  # every settable parameter of the FMU once scaled
    params = {p["name"]: p for p in data["parameters"]}
    assert params["kp_z"]["law"] == "1/L (controller rule 3)" and params["kp_z"]["factor"] == 0.25
    assert data["provenance"]["scale"] == 4.0 and data["objective"]["scaled_times"]["duration"] == 80.0
    # the scaled sets are valid SSP too, and a Modelica modifier of all 56
    from fmpy.ssp.ssd import read_ssv
    ssv = export_run(made_up_run, "ssv", out=tmp_path / "x4.ssv", scale=4, warn=lambda m: None)
    assert len(read_ssv(str(ssv)).parameters) == 56


def test_scale_warns_outside_the_fmu_range_and_rejects_bad_factors(made_up_run, tmp_path):
    proc = run_cli("export", made_up_run, "--format", "csv", "--scale", 100, "-o", tmp_path / "x100.csv")
    assert proc.returncode == 0 and "body_length = 10.7 m is outside the FMU's declared range" in proc.stderr
    for bad in ("0", "-2"):
        proc = run_cli("export", made_up_run, "--format", "csv", f"--scale={bad}", "-o", tmp_path / "bad.csv")
        assert proc.returncode == 1 and "must be a positive number" in proc.stderr, proc.stderr
        assert not (tmp_path / "bad.csv").exists()


def test_a_parameter_without_a_law_is_an_error_only_with_scale(made_up_run, monkeypatch):
    from codesign import similarity
    from codesign.export import collect
    from codesign.similarity import SimilarityError

    for kind, name in (("plant", "twist_damping"), ("controller", "k_beta")):
        monkeypatch.setitem(similarity.LAWS, kind, {k: v for k, v in similarity.LAWS[kind].items() if k != name})
    with pytest.raises(SimilarityError, match=r"no similarity law for plant parameters twist_damping; "
                                              r"controller parameters k_beta"):
        collect(made_up_run, scale=2)
    assert collect(made_up_run).values("plant") == {"x_cm": 0.45, "L_t0": 0.6}


def test_every_parameter_has_a_law_agreeing_with_froude_except_the_stated_rules():
    from codesign.flight.parameters import CONTROLLER_PARAMETERS, OBJECTIVE_PARAMETERS, PERTURBATION_PARAMETERS
    from codesign.fmuinfo import read_fmu_info
    from codesign.similarity import FROUDE_LAWS, LAWS, froude_exponent
    from codesign.units import parse_unit

    info = read_fmu_info(build_fmu("bat"))
    assert set(LAWS["plant"]) == {v.name for v in info.parameters if v.settable}
    units = {v.name: info.units[v.unit]["base"] for v in info.parameters}
    for kind, specs in (("controller", CONTROLLER_PARAMETERS), ("flow", PERTURBATION_PARAMETERS),
                        ("objective", OBJECTIVE_PARAMETERS)):
        assert set(LAWS[kind]) == set(specs), kind
        units.update({n: parse_unit("rad" if s.unit == "deg" else s.unit) for n, s in specs.items()})
    deviating = set()
    for kind, laws in LAWS.items():
        for name, law in laws.items():
            assert FROUDE_LAWS[kind][name].exponent == froude_exponent(units[name]), name
            if law.exponent != froude_exponent(units[name]):
                deviating.add((name, law.source))
    assert deviating == {("kp_z", "controller rule 3"), ("tau_z", "controller rule 4"),
                         ("tau_theta", "controller rule 4"), ("tau_phi", "controller rule 4"),
                         ("T_sq", "controller rule 4")}


def test_froude_laws_fly_the_lab_trajectory_at_scale(quick_run, tmp_path):
    """--laws froude at L = 4 with dt and the episode times scaled by 2: the
    same closed loop in twice the time, so the integral J doubles."""
    from codesign.episode import run_episode_on
    from codesign.export import export_run, read_ssv
    from codesign.scenario import load_scenario
    from codesign.store import Store

    run, result = quick_run
    path = export_run(run, "ssv", out=tmp_path / "froude.ssv", scale=4, laws="froude", warn=lambda m: None)
    data = read_ssv(path)
    store = Store(run)
    scenario = load_scenario(store.meta("scenario_source"), text=store.meta("scenario_text"))
    store.close()
    config = scenario.episode_config()
    config.adapter, config.trace_every = None, 0
    times = data["objective"]["scaled_times"]
    config.dt, config.duration, config.window = times["dt"], times["duration"], tuple(times["window"])
    config.plant.update(data["plant"])
    config.controller.update(data["controller"])
    config.control.perturbation.update(data["flow"])
    outcome = run_episode_on(result["fmu"], config)
    assert outcome.ok, outcome.reason
    # the same ODE in scaled time: CVODE's own steps differ, so J agrees to its rtol (1e-4), not closer
    assert outcome.J == pytest.approx(2 * result["best"]["objective"], rel=1e-4)
    assert data["objective"]["expected_value"] == pytest.approx(2 * result["best"]["objective"], rel=1e-12)


def test_docs_table_is_the_laws_table():
    from codesign.similarity import laws_table

    assert laws_table() in (REPO / "docs" / "exports.md").read_text()


def test_export_errors_name_the_run_dir(tmp_path, made_up_run):
    proc = run_cli("export", tmp_path, "--format", "json")
    assert proc.returncode == 1 and "no study here (study.sqlite not found)" in proc.stderr
    result = json.loads((made_up_run / "result.json").read_text())
    del result["best"]
    result["status"] = "stopped"
    (made_up_run / "result.json").write_text(json.dumps(result))
    proc = run_cli("export", made_up_run, "--format", "ssv")
    assert proc.returncode == 1 and "no best design to export (status stopped" in proc.stderr


# -- vendor FMUs: the FMU's names and units, FMI 3.0 array elements ----------------------------------

def _test_fmu(kind):
    """A test FMU of tests/fmus/build.py (cached by the script)."""
    sys.path.insert(0, str(REPO / "tests" / "fmus"))
    from build import build

    return build(kind)


@pytest.fixture(scope="module")
def osc_fmu():
    return _test_fmu("oscillator")


@pytest.fixture(scope="module")
def vendor_run(vendor_study):
    """The session's study of scenarios/vendor_oscillator.toml on a copy of the oscillator
    (the design variable damping is the FMU's c): (run dir, result.json)."""
    result = vendor_study.result
    assert result["best"].get("objective") is not None and result["best"].get("objective_episode")
    return vendor_study.out, result


def made_up_vendor_run(tmp_path, text, fmu, best):
    """A run directory of a vendor scenario with a made-up result (no episode is run)."""
    from codesign.store import Store
    from codesign.rundir import file_sha256

    source = tmp_path / "vendor_made_up.toml"
    source.write_text(text)
    run = tmp_path / "vendor_made_up"
    store = Store(run, create=True)
    store.set_meta(scenario_text=text, scenario_source=str(source), fmu=str(fmu))
    store.close()
    result = {"status": "done", "reason": "made up", "name": "vendor_made_up", "scenario": str(source),
              "fmu": str(fmu), "fmu_sha256": file_sha256(fmu), "finished": "2026-01-01T00:00:00+0000",
              "codesign_version": "0.1.0", "best": best}
    (run / "result.json").write_text(json.dumps(result))
    return run


def _episode_by_fmu_names(scenario, fmu, plant, controller=None, episode=None):
    """J of a fixed-parameter episode with the plant set by the FMU's names
    to values in the FMU's units (what an importer of the export sets): each
    value is what the FMU receives."""
    from codesign.episode import run_episode_on
    from codesign.modeldesc import describe_fmu

    desc = describe_fmu(fmu)
    config = scenario.episode_config()
    config.adapter, config.trace_every = None, 0
    if episode:
        config.duration, config.window = episode["duration"], tuple(episode["window"])
    config.plant = {name: desc.resolve(name).unit.from_fmu(value) for name, value in plant.items()}
    config.controller.update(controller or {})
    outcome = run_episode_on(str(fmu), config)
    assert outcome.ok, outcome.reason
    return outcome.J


def _episode_as_scenario(scenario, fmu, plant):
    """J of the scenario's own fixed-parameter episode with ``plant`` (its names, internal values) over its plant."""
    from codesign.episode import run_episode_on

    config = scenario.episode_config()
    config.adapter, config.trace_every = None, 0
    config.plant.update(plant)
    outcome = run_episode_on(str(fmu), config)
    assert outcome.ok, outcome.reason
    return outcome.J


def test_vendor_export_names_the_fmu_variables_and_records_the_scenario_names(vendor_run, tmp_path):
    from fmpy.ssp.ssd import read_ssd, read_ssv
    from scipy.io import loadmat

    run, result = vendor_run
    best = result["best"]
    paths = {}
    for fmt in ("ssv", "ssp", "json", "csv", "mat", "modelica"):
        proc = run_cli("export", run, "--format", fmt, "-o", f"{tmp_path}/")
        assert proc.returncode == 0, proc.stderr
        paths[fmt] = pathlib.Path(proc.stdout.strip().splitlines()[-1])
    c = best["plant_si"]["damping"]
    want = {"c": c, "k": 4.0}                     # damping = "c" (optimised), stiffness = "k" (the scenario's)
    pset = read_ssv(str(paths["ssv"]))
    assert {p.name: float(p.value) for p in pset.parameters} == want
    assert {p.name: p.unit for p in pset.parameters} == {"c": "N.s/m", "k": "N/m"}
    from lxml import etree
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    described = {p.get("name"): p.get("description")
                 for p in etree.parse(str(paths["ssv"])).getroot().findall("ssv:Parameters/ssv:Parameter", ns)}
    assert described == {"c": "Viscous damping [codesign name damping]",
                         "k": "Spring stiffness [codesign name stiffness]"}
    (component,) = read_ssd(str(paths["ssp"])).system.elements
    assert {p.name: float(p.value) for p in component.parameterBindings[0].parameterValues[0].parameters} == want

    data = json.loads(paths["json"].read_text())
    assert data["values"]["plant"] == want and data["model"] == "Oscillator"
    params = {(p["kind"], p["name"]): p for p in data["parameters"]}
    assert params["plant", "c"]["codesign_name"] == "damping" and params["plant", "c"]["origin"] == "optimised"
    assert params["plant", "k"]["codesign_name"] == "stiffness" and params["plant", "k"]["origin"] == "scenario"
    assert params["controller", "kp_x"]["value"] == best["controller_si"]["kp_x"]
    assert data["provenance"]["name_map"] == {"position": "x", "force": "F", "damping": "c", "stiffness": "k"}
    with open(paths["csv"], newline="") as fh:
        rows = {(r["kind"], r["name"]): r for r in csv.DictReader(fh)}
    assert float(rows["plant", "c"]["value"]) == c and rows["plant", "c"]["codesign_name"] == "damping"
    m = loadmat(paths["mat"], simplify_cells=True)
    assert {k: float(v) for k, v in m["plant"].items()} == want
    assert m["codesign_names"]["plant"] == {"c": "damping", "k": "stiffness"}
    assert m["units"]["plant"] == {"c": "N.s/m", "k": "N/m"}
    text = paths["modelica"].read_text()
    assert f'Oscillator(k = 4.0 "stiffness", c = {c!r} "damping")' in text


def test_vendor_round_trip_ssv_by_fmu_names_reproduces_the_objective(vendor_run, tmp_path):
    """The oscillator study's .ssv, read by fmpy's SSP reader and applied to
    the FMU by its own names in its own units, gives the study's objective."""
    from fmpy.ssp.ssd import read_ssv

    from codesign.export import export_run, read_ssv as read_export
    from codesign.scenario import load_scenario
    from codesign.store import Store

    run, result = vendor_run
    path = export_run(run, "ssv", out=tmp_path / "osc.ssv")
    pset = read_ssv(str(path))
    plant = {p.name: float(p.value) for p in pset.parameters}
    units = {p.name: p.unit for p in pset.parameters}
    assert "damping" not in plant and set(plant) == {"c", "k"}
    store = Store(run)
    scenario = load_scenario(store.meta("scenario_source"), text=store.meta("scenario_text"), fmu=result["fmu"])
    store.close()
    assert units == {"c": "N.s/m", "k": "N/m"}
    J = _episode_by_fmu_names(scenario, result["fmu"], plant, read_export(path)["controller"],
                              result["best"]["objective_episode"])
    assert J == pytest.approx(result["best"]["objective"], rel=1e-12)


TYPED = """
name = "typed"
[plant]
fmu = "{fmu}"
[plant.map]
position = "x"
force = "F"
damping = "c"
x_init = {{ fmu = "x0", unit = "cm" }}          # the FMU declares x0 in mm
stiff = {{ fmu = "k", unit = "display" }}        # N/m, displayed in N/mm
T = {{ fmu = "T_ambient", unit = "K" }}          # the FMU declares degC
[plant.parameters]
x_init = 5.0
stiff = 0.006
T = 300.0
[control]
dt = 0.05
[[control.loop]]
name = "x"
measure = "position"
actuate = "force"
kp = 2.0
[objective]
expression = "integral(position**2 + 1e-6*T_out)"
sense = "min"
[episode]
duration = 4.0
[design]
damping = [0.2, 3.0]
[outer]
strategy = "gp_bo"
batch_size = 2
iterations = 1
"""


def test_typed_units_are_exported_in_the_fmu_units_and_reproduce_the_plant(osc_fmu, tmp_path):
    from fmpy.ssp.ssd import read_ssv
    from lxml import etree

    from codesign.export import collect, export_run
    from codesign.scenario import load_scenario

    text = TYPED.format(fmu=osc_fmu)
    run = made_up_vendor_run(tmp_path, text, osc_fmu, {"plant_si": {"damping": 2.5}, "controller_si": {},
                                                       "objective": 1.0})
    export = collect(run)
    plant = {e.name: e for e in export.of("plant")}
    assert list(plant) == ["k", "c", "x0", "T_ambient"]          # the FMU's order
    expect = {"x0": (50.0, "mm", 5.0, "cm", "x_init"), "k": (6.0, "N/m", 0.006, "N/mm", "stiff"),
              "T_ambient": (26.85, "degC", 300.0, "K", "T"), "c": (2.5, "N.s/m", 2.5, "N.s/m", "damping")}
    for name, (value, unit, typed, typed_unit, codesign_name) in expect.items():
        e = plant[name]
        assert e.value == pytest.approx(value, rel=1e-12), name
        assert (e.unit, e.typed_unit, e.codesign_name) == (unit, typed_unit, codesign_name)
        assert e.typed_value == pytest.approx(typed, rel=1e-12), name
    assert plant["c"].origin == "optimised" and plant["x0"].origin == "scenario"

    path = export_run(run, "ssv", out=tmp_path / "typed.ssv")
    pset = read_ssv(str(path))
    values = {p.name: float(p.value) for p in pset.parameters}
    units = {p.name: p.unit for p in pset.parameters}
    assert units == {"k": "N/m", "c": "N.s/m", "x0": "mm", "T_ambient": "degC"}
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    root = etree.parse(str(path)).getroot()
    declared = {u.get("name"): dict(u.find("ssc:BaseUnit", ns).attrib) for u in root.findall("ssv:Units/ssc:Unit", ns)}
    assert declared["mm"] == {"m": "1", "factor": "0.001"} and declared["degC"] == {"K": "1", "offset": "273.15"}
    # set by the FMU's names in the FMU's units, the FMU gets what the scenario's typed values gave it
    scenario = load_scenario(tmp_path / "vendor_made_up.toml")
    direct = _episode_as_scenario(scenario, osc_fmu, {"damping": 2.5})
    assert _episode_by_fmu_names(scenario, osc_fmu, values) == pytest.approx(direct, rel=1e-12) and direct > 0
    wrong = dict(values, T_ambient=300.0)                          # K taken as degC: another plant
    assert _episode_by_fmu_names(scenario, osc_fmu, wrong) != pytest.approx(direct, rel=1e-6)


def test_scaling_a_vendor_fmu_says_the_laws_are_the_bats(osc_fmu, tmp_path):
    from codesign.export import collect
    from codesign.similarity import SimilarityError

    run = made_up_vendor_run(tmp_path, TYPED.format(fmu=osc_fmu), osc_fmu,
                             {"plant_si": {"damping": 2.5}, "controller_si": {}, "objective": 1.0})
    proc = run_cli("export", run, "--format", "json", "--scale", 2, "-o", tmp_path / "x2.json")
    assert proc.returncode == 1 and not (tmp_path / "x2.json").exists()
    assert "cannot scale to L = 2: no similarity law for plant parameters m, k, c, x0" in proc.stderr, proc.stderr
    assert ("defined for the bundled BAT's parameters only; Oscillator.fmu (model Oscillator) is not the BAT: "
            "export without --scale") in proc.stderr
    with pytest.raises(SimilarityError, match="controller parameters x_sp, kp_x"):
        collect(run, scale=2)
    assert collect(run).values("plant")["c"] == 2.5                # without --scale it exports


def arrays_scenario(fmu):
    return ARRAY_SCENARIO.format(head='name = "arrays"', fmu=fmu, input_gain="[0.0, 2.0]", window_start=2.0,
                                 duration=10.0)


def test_fmi3_array_elements_are_kept_assembled_or_refused_by_format(tmp_path):
    from scipy.io import loadmat

    from codesign.export import ExportError, check_format, collect, export_run
    from codesign.scenario import load_scenario

    ss3 = _test_fmu("statespace3")
    run = made_up_vendor_run(tmp_path, arrays_scenario(ss3), ss3, {"plant_si": {"spring": -6.0},
                                                                     "controller_si": {}, "objective": 1.0})
    # SSP 1.0 binds scalar variables by name: an element of an FMI 3.0 array is refused, nothing is written
    for fmt in ("ssv", "ssp"):
        out = tmp_path / f"a.{fmt}"
        proc = run_cli("export", run, "--format", fmt, "-o", out)
        assert proc.returncode == 1 and not out.exists(), proc.stderr
        assert (f"codesign export: {out}: plant parameter A[2,1] (spring in the scenario): an element of the FMI "
                "3.0 array A (2x2); an SSP 1.0 parameter set binds scalar FMU variables by name") in proc.stderr
        assert "export it with --format json, csv, mat or modelica" in proc.stderr

    want = {"A[2,1]": -6.0, "B[1]": 0.0, "B[2]": 2.0}
    data = json.loads(export_run(run, "json", out=tmp_path / "a.json").read_text())
    assert data["values"]["plant"] == want
    params = {(p["kind"], p["name"]): p for p in data["parameters"]}
    assert (params["plant", "A[2,1]"]["array"], params["plant", "A[2,1]"]["index"]) == ("A", [2, 1])
    assert params["plant", "A[2,1]"]["codesign_name"] == "spring" and params["plant", "B[2]"]["codesign_name"] == \
        "input_gain"
    p_sp = params["controller", "p_sp"]                               # typed in mm, exported SI
    assert (p_sp["value"], p_sp["unit"], p_sp["typed_value"], p_sp["typed_unit"]) == \
        (pytest.approx(0.1), "m", pytest.approx(100.0), "mm")
    with open(export_run(run, "csv", out=tmp_path / "a.csv"), newline="") as fh:
        rows = {r["name"]: r for r in csv.DictReader(fh) if r["kind"] == "plant"}
    assert {n: float(r["value"]) for n, r in rows.items()} == want and rows["A[2,1]"]["codesign_name"] == "spring"
    # MAT and Modelica set whole arrays: the elements the run did not set at the FMU's start values
    m = loadmat(export_run(run, "mat", out=tmp_path / "a.mat"), simplify_cells=True)
    np.testing.assert_array_equal(m["plant"]["A"], [[0.0, 1.0], [-6.0, -0.4]])
    np.testing.assert_array_equal(m["plant"]["B"], [0.0, 2.0])
    assert m["codesign_names"]["plant"] == {"A": "A[2,1]: spring", "B": "input_gain"}
    text = export_run(run, "modelica", out=tmp_path / "a.mo").read_text()
    assert 'StateSpace3(A = {{0.0, 1.0}, {-6.0, -0.4}} "A[2,1]: spring", B = {0.0, 2.0} "input_gain")' in text
    export = collect(run)
    export.arrays["A"]["start"] = None                                # an array without start values
    with pytest.raises(ExportError, match=r"x.mo: plant parameter A\[2,1\] \(spring in the scenario\): a modelica "
                                          r"file sets the whole FMI 3.0 array A, and the FMU declares no start "
                                          r"values for its other elements"):
        check_format(export, "modelica", tmp_path / "x.mo")
    # applied by the FMU's element names, the values give the plant of the run
    scenario = load_scenario(tmp_path / "vendor_made_up.toml")
    direct = _episode_as_scenario(scenario, ss3, {"spring": -6.0})
    assert _episode_by_fmu_names(scenario, ss3, data["values"]["plant"]) == direct > 0
