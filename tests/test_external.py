"""An external plant (issue 18, docs/lab.md): a scenario with ``[plant]
external = true`` declares its variables in place of an FMU's model
description, and its study runs by ask and tell.  The "rig" here is a known
function -- a quadratic bowl with its minimum inside the design space -- so
the study's outcome can be checked against the truth; no FMU is built or
stepped anywhere in this file."""
import contextlib
import csv
import io
import json
import math
import pathlib

import numpy as np
import pytest

import codesign
from codesign.cli import main
from codesign.errors import ScenarioError
from codesign.live import LiveAdapter
from codesign.rundir import load_run
from codesign.scenario import load_scenario

from conftest import REPO

BUNDLED = REPO / "scenarios" / "rig_external.toml"

#: the rig's truth: J = 1 + sum(((v - optimum) / scale)^2), typed units (mm, deg)
OPTIMUM = {"x_cm": 468.0, "theta_sp": 7.0}
SCALE = {"x_cm": 30.0, "theta_sp": 6.0}

STUDY = """
name = "bowl"
description = "a rig whose J is a known quadratic bowl"

[plant]
external = true

[plant.variables.x_cm]
unit = "mm"
start = 480.0
min = 400.0
max = 520.0
description = "centre-of-mass location"

[plant.variables.theta]
causality = "output"
unit = "rad"
description = "pitch angle"

[rig]
dt = 0.1

[rig.controller.theta_sp]
unit = "deg"
start = 12.0
min = 0.0
max = 20.0

[objective]
sense = "min"

[design]
x_cm = [420.0, 500.0]
theta_sp = [0.0, 16.0]
{extra}
[outer]
strategy = "gp_bo"
batch_size = 4
iterations = 4
seed = 3
points_per_axis = 17
"""

ADAPTIVE = """
[inner]
strategy = "rgp"
eval_seconds = 10.0
warmup = 2.0

[inner.parameters]
theta_sp = [0.0, 20.0, 12.0]

[inner.settings]
points_per_dim = 21
length_scale = 0.25
signal_var = 2.5e-3
noise_var = 2.5e-5
max_rate = 0.05
select_every = 1.0
eps_R = 0.05
min_time = 20.0

[episode]
duration = 120.0
"""


def bowl(values) -> float:
    return 1.0 + sum(((float(values[n]) - OPTIMUM[n]) / SCALE[n]) ** 2 for n in OPTIMUM)


def call(*argv):
    """codesign's command line in this process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def tell_file(path, rows, fail=()):
    """The asked rows with J measured on the bowl (rows whose id is in ``fail`` failed on the rig)."""
    columns = list(rows[0]) + ["J", "status", "reason"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for row in rows:
            failed = row["id"] in fail
            w.writerow({**row, "J": "" if failed else repr(bowl(row)), "status": "failed" if failed else "ok",
                        "reason": "the rig stalled" if failed else ""})
    return path


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("external") / "bowl.toml"
    path.write_text(STUDY.format(extra=""))
    return path


@pytest.fixture(scope="module")
def cli_study(scenario_file, tmp_path_factory):
    """The study driven from the command line to its end: (run dir, result.json, the asked batch files)."""
    run = tmp_path_factory.mktemp("cli") / "run"
    code, out, err = call("ask", scenario_file, "--out", run)
    batches = []
    while "study finished" not in out:
        assert code == 0, err
        path = pathlib.Path(out.strip().splitlines()[-1])
        batches.append(path)
        rows = list(csv.DictReader(open(path)))
        told = tell_file(run / f"told-{len(batches)}.csv", rows, fail={"1-2"})
        code, out, err = call("tell", run, told)
        assert code == 0, err
        code, out, err = call("ask", run)
    assert code == 0, err
    return run, json.loads((run / "result.json").read_text()), batches


def test_an_external_study_by_ask_and_tell_finds_the_rigs_optimum_inside_the_reduced_space(cli_study):
    run, result, batches = cli_study
    assert result["status"] == "done" and result["fmu"] == "external" and result["mode"] == "rig"
    n = len(result["iterations"])  # the iterations (at most 4: the reduction may stop it), confirm, Table 16
    assert 2 <= n <= 4 and [p.name for p in batches] == [f"batch-{k}.csv" for k in range(1, n + 3)]
    assert result["episodes"]["failed"] == 1  # the failed row is a failed episode, kept out of the model
    best = {**result["best"]["plant"], **result["best"]["controller"]}
    assert best.keys() == OPTIMUM.keys()
    # the grid's step is 5 mm and 1 deg: the best design is within a few steps of the truth
    assert abs(best["x_cm"] - OPTIMUM["x_cm"]) <= 10.0 and abs(best["theta_sp"] - OPTIMUM["theta_sp"]) <= 2.0
    assert result["best"]["objective"] == pytest.approx(bowl(best), rel=1e-12)
    assert bowl(best) < 1.15
    # the truth lies inside the space reduced after the last iteration (eqs 47-49)
    from codesign.replay import replay_outer

    with load_run(run) as stored:
        last = replay_outer(stored)[-1]
        space = stored.scenario.design
    truth = np.array([OPTIMUM["x_cm"] * 1e-3, math.radians(OPTIMUM["theta_sp"])])
    points = last.candidates.points
    scale = np.array([u - lo for lo, u in zip(space.lower, space.upper)])
    nearest = np.argmin((((points - truth) / scale) ** 2).sum(axis=1))
    assert last.mask[nearest] and 0 < last.mask.sum() < len(points)
    # Table 16: the optimal system beats the nominal one, measured on the rig
    table = {row["case"]: row["J"] for row in result["table16"]}
    assert len(table) == 4 and table["optimal system"] < table["nominal system"]
    assert table["nominal system"] == pytest.approx(bowl({"x_cm": 480.0, "theta_sp": 12.0}), rel=1e-12)
    code, out, _ = call("ask", run)  # an ended study writes no batch
    assert code == 0 and "study finished" in out


def test_the_python_api_mirrors_the_command_line(scenario_file, cli_study, tmp_path):
    _, cli_result, _ = cli_study
    study = codesign.ask_tell(scenario_file, tmp_path / "api")
    while (batch := study.ask()) is not None:
        told = [{**row, "J": bowl(row)} for row in batch.rows if row["id"] != "1-2"]
        if batch.k == 1:
            told.append({"id": "1-2", "status": "failed", "reason": "the rig stalled"})
        study.tell(told)
    assert study.finished
    assert study.result["best"]["plant"] == cli_result["best"]["plant"]
    assert study.result["best"]["controller"] == cli_result["best"]["controller"]
    assert study.result["table16"] == cli_result["table16"]


def test_a_replay_of_the_stored_study_recalls_its_fits_and_optimises_nothing(cli_study, monkeypatch):
    """Every ask and tell replays the study from its store, as the report's figures do: the fits
    (the response surface's and, after the failed row, the feasibility classifier's) are recalled."""
    import codesign.outer.feasibility
    import codesign.outer.gp
    from codesign.replay import replay_outer

    run_dir, result, _ = cli_study

    def no_optimiser(*args, **kwargs):
        raise AssertionError("a replayed fit ran the optimiser")

    with load_run(run_dir) as run:
        kinds = {len(value) for value in run.fits.values()}
        assert len(run.fits) >= 2 * len(run.rows) and len(kinds) == 2  # a GP's and a classifier's per update
        monkeypatch.setattr(codesign.outer.gp, "minimize", no_optimiser)
        monkeypatch.setattr(codesign.outer.feasibility, "minimize", no_optimiser)
        replayed = replay_outer(run)
    assert [it.best.tolist() for it in replayed] == [
        [row["best_design"][n] * u[1] for n, u in zip(run.scenario.design.names, run.scenario.design.units)]
        for row in run.rows]
    assert not [note for note in run.notes if "replayed outer loop" in note]


def test_a_partly_told_batch_is_asked_again_for_the_rest_from_a_new_process(scenario_file, tmp_path):
    """What was told is in the store: a new AskTellStudy (another process after a kill) asks only the rest."""
    study = codesign.ask_tell(scenario_file, tmp_path / "run")
    first = study.ask()
    again = codesign.ask_tell(tmp_path / "run").ask()  # a second ask before any tell: the same batch
    assert again.rows == first.rows
    study.tell([{**row, "J": bowl(row)} for row in first.rows[:2]])
    rest = codesign.ask_tell(tmp_path / "run").ask()
    assert rest.k == first.k and rest.rows == first.rows[2:]


def test_export_writes_json_csv_and_mat_and_refuses_the_formats_that_bind_an_fmu(cli_study, tmp_path):
    run, result, _ = cli_study
    code, out, err = call("export", run, "--format", "json", "--out", tmp_path / "x.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "x.json").read_text())
    typed = {p["name"]: (p["typed_value"], p["typed_unit"], p["kind"]) for p in doc["parameters"]}
    assert typed["x_cm"] == (result["best"]["plant"]["x_cm"], "mm", "plant")
    assert typed["theta_sp"] == (pytest.approx(result["best"]["controller"]["theta_sp"]), "deg", "controller")
    assert doc["values"]["plant"]["x_cm"] == pytest.approx(result["best"]["plant"]["x_cm"] * 1e-3)  # SI inside
    assert doc["provenance"]["fmu"] == "external"
    code, _, err = call("export", run, "--format", "csv", "--out", tmp_path / "x.csv")
    assert code == 0, err
    rows = {r["name"]: r for r in csv.DictReader(open(tmp_path / "x.csv"))}
    assert rows["x_cm"]["unit"] == "m" and rows["x_cm"]["description"] == "centre-of-mass location"
    for fmt in ("ssv", "ssp", "modelica"):
        code, out, err = call("export", run, "--format", fmt, "--out", tmp_path)
        assert code == 1 and out == ""
        assert len(err.splitlines()) == 1 and "the plant is external (no FMU)" in err and fmt in err


def test_the_report_shows_the_tables_and_says_why_no_episode_is_rerun(cli_study):
    run, _, _ = cli_study
    code, out, err = call("report", run, "-q")
    assert code == 0, err
    html = pathlib.Path(out.strip()).read_text()
    assert "the plant is external" in html and "Table 16" in html
    assert "external: declared in the scenario" in html and "sha256 None" not in html


@pytest.mark.parametrize("command", ["run", "resume", "episode", "sweep", "adapt", "rig"])
def test_commands_that_simulate_refuse_an_external_plant_in_one_line(command, scenario_file, cli_study, tmp_path):
    adaptive = tmp_path / "adaptive.toml"
    adaptive.write_text(STUDY.format(extra="").replace("theta_sp = [0.0, 16.0]\n", "") + ADAPTIVE)
    argv = {"run": ["run", scenario_file, "--out", tmp_path / "run"],
            "resume": ["resume", cli_study[0]],
            "episode": ["episode", scenario_file, "--out", tmp_path / "episode"],
            "sweep": ["sweep", scenario_file, "--grid", "x_cm=420:500:3"],
            "adapt": ["adapt", adaptive],
            "rig": ["rig", adaptive, "--connect", "127.0.0.1:9", "--wait", "0.1"]}[command]
    code, out, err = call(*argv)
    assert code == 1 and out == ""
    assert len(err.splitlines()) == 1, err
    assert f"codesign {command}: " in err and ": plant.external: the plant is external" in err
    assert "codesign ask" in err and "codesign adapt --live" in err
    assert not (tmp_path / "run").exists() and not (tmp_path / "episode").exists()  # nothing was made


def test_every_mistake_of_the_declarations_is_one_line_and_all_come_at_once(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("""
[plant]
external = true
fmu = "x.fmu"

[plant.variables.a]
unit = "furlong"
start = 1.0
min = 0.0
max = 2.0

[plant.variables.b]
unit = "mm"
start = 5.0
min = 0.0

[plant.variables.c]
unit = "m"
start = 5.0
min = 0.0
max = 2.0

[plant.variables.d]
unit = "m"
start = 1.0
min = 3.0
max = 2.0

[plant.variables.e]
unit = "m"
start = 1.0
min = 0.0
max = 2.0

[plant.variables.y]
causality = "output"
unit = "rad"
min = 0

[rig.controller.k]
start = 1.0
min = 0
max = 2

[objective]
expression = "integral(y)"

[design]
a = [0.5, 1.5]
e = [1.0, 3.0]
zz = [0, 1]

[outer]
strategy = "gp_bo"
""")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    found = {e.field: e.reason for e in caught.value.errors}
    expected = {
        "plant.fmu": "an external plant has no FMU",
        "plant.variables.a.unit": "unknown unit 'furlong'",
        "plant.variables.b.max": "missing: the upper bound of b",
        "plant.variables.c.start": "nominal value 5 lies outside [0, 2]",
        "plant.variables.d.min": "lower bound 3 must be below the upper bound 2",
        "plant.variables.y.min": "an output is measured",
        "rig.controller.k.unit": "missing: the unit",
        "objective.expression": "measured on the rig",
        "objective.sense": "missing",
        "design.e": "3 m is outside the declared range [0, 2] m",
        "design.zz": "unknown name 'zz'",
    }
    assert set(found) == set(expected), found  # design.a: its declaration's mistake is not said twice
    for field, reason in expected.items():
        assert reason in found[field], (field, found[field])
    assert all(line.startswith(f"{path}: ") for line in str(caught.value).splitlines())


def test_declared_variables_without_external_and_fmu_with_it_are_refused(tmp_path):
    path = tmp_path / "fmu.toml"
    path.write_text('[plant]\nfmu = "bundled:bat"\n[plant.variables.x]\nunit = "m"\nstart = 1\nmin = 0\nmax = 2\n')
    with pytest.raises(ScenarioError, match=r"plant.variables: declared variables are an external plant's"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"--fmu: the plant is external"):
        load_scenario(BUNDLED, fmu="bundled:bat")


def test_the_bundled_example_is_listed_and_its_declarations_bind_in_their_units(tmp_path):
    code, out, _ = call("scenarios")
    assert code == 0 and any(line.startswith("rig_external ") and "ask/tell" in line for line in out.splitlines())
    code, out, err = call("scenarios", "--copy", "rig_external", tmp_path)
    assert code == 0 and err == "" and (tmp_path / "rig_external.toml").read_text() == BUNDLED.read_text()
    scenario = load_scenario("rig_external")
    assert scenario.external and scenario.design.names == ("x_cm", "K_A", "theta_sp")
    assert scenario.design.lower[0] == pytest.approx(0.42) and scenario.design.units[0] == ("mm", 0.001)
    assert scenario.design.upper[2] == pytest.approx(math.radians(18.0))
    assert scenario.typed()["plant"] == {"x_cm": pytest.approx(480.0), "K_A": 1.0}


def test_the_live_adapter_tunes_an_external_plants_controller_from_the_rigs_j(tmp_path):
    """``codesign adapt --live`` on an external plant: the rig sends j (the index is measured there); the
    adapter answers with the parameter to apply and moves it from 12 deg towards the bowl's 7 deg."""
    path = tmp_path / "adaptive.toml"
    path.write_text(STUDY.format(extra="").replace("theta_sp = [0.0, 16.0]\n", "") + ADAPTIVE)
    scenario = load_scenario(path)
    session = LiveAdapter(scenario)
    assert session.outputs == ("theta",)
    reply = session.sample({"t": 0.0, "y": {"theta": 0.1}})
    assert "j: missing" in reply["error"]
    reply = session.sample({"t": 0.0, "y": {"theta": 0.1}, "j": 0.0})
    t = 0.0
    while not session.done and t < scenario.duration:
        t = round(t + scenario.dt, 9)
        p = math.degrees(reply["p"]["theta_sp"])
        reply = session.sample({"t": t, "y": {"theta": reply["p"]["theta_sp"]}, "j": bowl({"x_cm": 468.0,
                                                                                         "theta_sp": p})})
    assert reply["state"] == "done" and reply["t_c"] is not None
    assert abs(math.degrees(reply["p"]["theta_sp"]) - OPTIMUM["theta_sp"]) <= 2.0
    assert reply["J"] == pytest.approx(bowl({"x_cm": 468.0, "theta_sp": math.degrees(reply["p"]["theta_sp"])}),
                                       rel=1e-9)


def test_an_adaptive_external_study_asks_for_the_start_and_the_adapters_seed(tmp_path):
    path = tmp_path / "adaptive.toml"
    path.write_text(STUDY.format(extra="").replace("theta_sp = [0.0, 16.0]\n", "") + ADAPTIVE)
    batch = codesign.ask_tell(path, tmp_path / "run").ask()
    row = batch.rows[0]
    assert set(row) == {"id", "role", "x_cm", "start.theta_sp", "inner.settings.seed"}
    assert row["start.theta_sp"] == pytest.approx(12.0)
