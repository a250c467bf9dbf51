"""The outer loop by ask and tell (issue 18, docs/lab.md): a study whose
episodes are run by someone else -- here `codesign episode` and
codesign.run_episode standing in for the rig -- ends on the design and
table `codesign run` reaches with the same scenario and seed; told files
are checked whole, one line per problem, and a bad one stores nothing.

The cheap plant is the test oscillator's damper study of
tests/test_faults.py (plant-only); the one with an inner loop is the
bundled quick study (slow)."""
import csv
import pathlib
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
import shutil
import json
import subprocess
import sys

import pytest

import codesign
from codesign import TellError
from codesign.scenario import load_scenario

import forkrun
from conftest import REPO, run_cli

sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402
from test_faults import STUDY  # noqa: E402

SKIP = ("id", "role", "case")
VOLATILE = ("wall_seconds", "wall_seconds_this_run", "finished", "episode_wall_seconds", "scenario",
            "simulated_seconds")


def cli(*args, cwd=None):
    return run_cli(*args, timeout=900, cwd=cwd)


@pytest.fixture(scope="module")
def damper(tmp_path_factory):
    path = tmp_path_factory.mktemp("asktell") / "damper.toml"
    path.write_text(STUDY.format(fmu=build("oscillator"), duration=12.0))
    return path


@pytest.fixture(scope="module")
def damper_run(damper, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    done = cli("run", damper, "--out", out, "--workers", "1", "-q")
    assert done.returncode == 0, done.stderr
    return json.loads((out / "result.json").read_text())


def rig_settings(row):
    """The asked row's `codesign episode --set` values (docs/lab.md)."""
    return [f"{k}={v}" for k, v in row.items() if k not in SKIP and not k.startswith("start.") and v != ""]


def told_row(row, summary):
    told = dict(row, J=summary["J"] if summary["J"] is not None else "", status=summary["status"],
                reason=summary["reason"], simulated_seconds=summary["simulated_seconds"])
    for name, value in summary.get("controller", {}).items():
        told[f"{name}*"] = value
    for key in ("optimum_variance", "convergence_time"):
        if summary.get(key) is not None:
            told[key] = summary[key]
    return told


def episode_command(scenario, row, out):
    """The rig of docs/lab.md: `codesign episode` at the asked row; its summary.json."""
    ran = cli("episode", scenario, "--out", out, *[a for s in rig_settings(row) for a in ("--set", s)])
    summary = json.loads((out / "summary.json").read_text())
    assert ran.returncode == (0 if summary["status"] == "ok" else 1), ran.stderr
    return summary


def api_episode(scenario, row, out):
    """The same rig through the Python API (codesign.run_episode writes the same summary.json)."""
    codesign.run_episode(scenario, out=out, **dict(s.split("=", 1) for s in rig_settings(row)))
    return json.loads((out / "summary.json").read_text())


def drive_with_episode_command(scenario, run_dir, tmp_path, seed=None, rig=episode_command, rigs=None):
    """The script of docs/lab.md in Python: ask, an episode per row (two rigs: two at a time), tell,
    until finished."""
    start = ["ask", scenario, "--out", run_dir] + (["--seed", seed] if seed is not None else [])
    asked = cli(*start)
    while True:
        assert asked.returncode == 0, asked.stderr
        last = asked.stdout.strip().splitlines()[-1]
        if last.startswith("study finished"):
            return asked
        batch = last
        with open(batch, newline="") as fh:
            rows = list(csv.DictReader(fh))
        outs = [tmp_path / "episodes" / row["id"] for row in rows]
        with (rigs or ThreadPoolExecutor)(2) as pool:
            told = [told_row(row, summary) for row, summary in
                    zip(rows, pool.map(rig, [scenario] * len(rows), rows, outs))]
        told_path = tmp_path / f"told-{rows[0]['id']}.csv"
        with open(told_path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in told for k in r)))
            writer.writeheader()
            writer.writerows(told)
        done = cli("tell", run_dir, told_path)
        assert done.returncode == 0, done.stderr
        asked = cli("ask", run_dir)


def same_result(a, b, also=()):
    keep = lambda r: {k: v for k, v in r.items() if k not in VOLATILE + also}  # noqa: E731
    assert keep(a) == keep(b)
    assert a["simulated_seconds"] == pytest.approx(b["simulated_seconds"], rel=1e-12)


@pytest.mark.slow
def test_an_ask_tell_study_with_codesign_episode_as_the_rig_ends_where_codesign_run_does(damper, damper_run,
                                                                                         tmp_path):
    """The script of docs/lab.md (bash and jq; where jq is missing, the same loop in Python)."""
    run_dir = tmp_path / "lab"
    if shutil.which("jq"):
        text = (REPO / "docs" / "lab.md").read_text()
        script = tmp_path / "lab.sh"
        script.write_text(text.split("```bash\n", 1)[1].split("```", 1)[0])
        (tmp_path / "bin").mkdir()
        done = subprocess.run(["bash", script, damper, run_dir], capture_output=True, text=True,
                              env=forkrun.executable(tmp_path / "bin"), timeout=900)
        assert done.returncode == 0, done.stderr
        assert (run_dir / "report.html").is_file()
    else:
        drive_with_episode_command(damper, run_dir, tmp_path)
    result = json.loads((run_dir / "result.json").read_text())
    same_result(result, damper_run)
    assert "table16" in result and result["best"]["plant"] == damper_run["best"]["plant"]
    asked = sorted(p.name for p in run_dir.glob("batch-*.csv") if not p.stem.endswith("-told"))  # the script's
    assert asked == [f"batch-{k}.csv" for k in range(1, 6)]
    again = cli("ask", run_dir)  # an ended study writes no batch
    assert again.returncode == 0 and again.stdout.strip().splitlines()[-1].startswith("study finished")
    assert "best design: c = " in again.stdout
    assert not (run_dir / "batch-6.csv").exists()
    exported = cli("export", run_dir, "--format", "json")  # export reads it as any study
    assert exported.returncode == 0, exported.stderr


def asked_rows(study):
    batch = study.ask()
    return batch, [dict(row) for row in batch.rows]


def J_of(row):
    return (float(row["c"]) - 2.0) ** 2 + 0.5  # any function of the design: the study only sees told numbers


def test_the_python_api_mirrors_ask_and_tell_and_a_batch_may_be_told_in_parts(damper, tmp_path):
    study = codesign.ask_tell(damper, out=tmp_path / "api")
    batch, rows = asked_rows(study)
    assert batch.k == 1 and batch.role == "batch" and batch.ids == ["1-1", "1-2", "1-3"]
    assert batch.path == tmp_path / "api" / "batch-1.csv"
    with open(batch.path, newline="") as fh:
        assert next(csv.reader(fh)) == ["id", "role", "c"]
    first = study.tell([{"id": rows[0]["id"], "J": J_of(rows[0])}])
    assert first.recorded == 1 and not first.iterations and not first.finished
    again, rest = asked_rows(codesign.ask_tell(tmp_path / "api"))  # reopened: the two not told yet
    assert again.k == 1 and again.ids == ["1-2", "1-3"]
    told = study.tell([{"id": r["id"], "J": J_of(r)} for r in rest])
    assert told.recorded == 2 and [row["iteration"] for row in told.iterations] == [1]
    assert study.ask().k == 2


def write(path, rows, columns=None):
    columns = columns or list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return path


@pytest.fixture
def asked(damper, tmp_path):
    study = codesign.ask_tell(damper, out=tmp_path / "lab")
    batch, rows = asked_rows(study)
    return study, rows


@pytest.mark.parametrize("change, line", [
    (lambda rows: rows.append(dict(rows[0])), "id 1-1: told twice in this file"),
    (lambda rows: rows[1].update(id="9-9"), "id 9-9: not asked (the batch asked now is batch-1.csv"),
    (lambda rows: rows[1].update(J="nan"), "id 1-2: J: nan is not finite"),
    (lambda rows: rows[1].update(J="fast"), "id 1-2: J: 'fast' is not a number"),
    (lambda rows: rows[1].update(J=""), "id 1-2: J: missing"),
    (lambda rows: rows[2].update(c="9.5"), "id 1-3: c: 9.5 N.s/m lies outside the design space [0.5, 4]"),
    (lambda rows: rows[2].update(status="maybe"), "id 1-3: status: 'maybe' is not ok or failed"),
])
def test_a_bad_told_row_is_one_line_naming_it_and_nothing_of_the_file_is_stored(asked, tmp_path, change, line):
    study, rows = asked
    rows = [dict(r, J=J_of(r)) for r in rows]
    change(rows)
    path = write(tmp_path / "told.csv", rows)
    done = cli("tell", study.run_dir, path)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert any(line in text and str(path) in text for text in lines), done.stderr
    assert lines[-1].endswith("nothing of " + str(path) + " was recorded; what was told before is kept")
    assert "Traceback" not in done.stderr
    assert study.ask().ids == ["1-1", "1-2", "1-3"]  # nothing stored


def test_a_batch_told_twice_is_refused_and_what_was_told_is_kept(asked, tmp_path):
    study, rows = asked
    path = write(tmp_path / "told.csv", [dict(r, J=J_of(r)) for r in rows])
    assert cli("tell", study.run_dir, path).returncode == 0
    twice = cli("tell", study.run_dir, path)
    assert twice.returncode == 1
    assert "id 1-1: already told (batch 1 was told before)" in twice.stderr
    assert len(codesign.open_run(study.run_dir).iterations) == 1 and study.ask().k == 2


def test_a_failed_row_is_kept_out_of_the_model_as_a_failed_episode_is(asked, tmp_path):
    study, rows = asked
    told = [dict(r, J=J_of(r)) for r in rows]
    told[0].update(status="failed", J="", reason="the tether snapped")
    study.tell(told)
    episodes = codesign.open_run(study.run_dir).episodes
    assert [(e["status"], e["reason"]) for e in episodes][0] == ("failed", "the tether snapped")
    assert [e["status"] for e in episodes[1:]] == ["ok", "ok"]


def test_a_told_file_that_is_not_a_table_is_one_line(asked, tmp_path):
    study, rows = asked
    for text, reason in (("", "empty"), ("J\n1.0\n", "no id column")):
        path = tmp_path / "bad.csv"
        path.write_text(text)
        with pytest.raises(TellError) as info:
            study.tell(path)
        assert reason in str(info.value) and str(path) in str(info.value)


def test_ask_of_a_directory_without_a_study_and_a_start_without_out_are_one_line(damper, tmp_path):
    empty = cli("ask", tmp_path)
    assert empty.returncode == 2 and "needs --out DIR" in empty.stderr
    missing = cli("tell", tmp_path, tmp_path / "x.csv")
    assert missing.returncode == 1 and "no study here" in missing.stderr


def test_set_inner_settings_and_inner_off_reach_the_episode():
    quick = REPO / "scenarios" / "quick.toml"
    seeded = load_scenario(quick, assignments=["inner.settings.seed=1234"])
    assert seeded.adapter.settings["seed"] == 1234
    off = load_scenario(quick, assignments=["inner=off", "duration=40", "window_start=10", "window_end=40"])
    assert off.adapter is None and tuple(off.window) == (10.0, 40.0)
    with pytest.raises(codesign.ScenarioError, match="expected off"):
        load_scenario(quick, assignments=["inner=on"])


@pytest.mark.slow
def test_an_ask_tell_study_with_an_inner_loop_ends_where_codesign_run_does(quick_study, tmp_path):
    """The quick study (RGP-C in every episode; `codesign run quick` of the
    installed wheel is the session's quick_study): the rig must run the asked adapter seed, and the
    Table 16 rows at fixed parameters (inner=off).  Its rig is codesign.run_episode in two worker
    processes (a BAT `codesign episode` spends 2 s of its 6 importing)."""
    drive_with_episode_command("quick", tmp_path / "lab", tmp_path, rig=api_episode, rigs=ProcessPoolExecutor)
    expected = quick_study.result
    result = json.loads((tmp_path / "lab" / "result.json").read_text())
    # the session's quick study ran from the wheel, on the same sources built in its own FMU cache: another
    # path, and other bytes (its zip entries record when it was built; their contents are the same)
    same_result(result, expected, also=("fmu", "fmu_sha256"))
    assert [row["J"] for row in result["table16"]] == [row["J"] for row in expected["table16"]]


def test_ask_and_tell_wait_for_no_one_a_directory_in_use_is_one_line(asked, tmp_path):
    from codesign.store import Store, StoreError

    study, rows = asked
    holder = Store(study.run_dir, exclusive=True)  # another writer: a `codesign run` or `resume` of it
    try:
        with pytest.raises(StoreError, match="in use by process"):
            study.ask()
        path = write(tmp_path / "told.csv", [dict(r, J=J_of(r)) for r in rows])
        refused = cli("tell", study.run_dir, path)
        assert refused.returncode == 1 and "in use by process" in refused.stderr
    finally:
        holder.close()
    assert study.ask().ids == ["1-1", "1-2", "1-3"]


def tell_until_finished(study, J_of_row):
    """Tells every asked row J_of_row(row) until the study ends; its result."""
    while True:
        batch = study.ask()
        if batch is None or not batch.rows:
            break
        study.tell([{"id": row["id"], "J": J_of_row(row)} for row in batch.rows])
    return json.loads((study.run_dir / "result.json").read_text())


@pytest.mark.parametrize("confirmation", ["worse", "as measured"])
def test_a_perceived_optimum_that_flies_worse_than_a_flown_design_gives_way_to_it(damper, tmp_path, confirmation):
    """The study's answer is never worse than a batch episode it has
    flown: a confirmation worse than the best batch design keeps that design
    (its batch episode as its confirmation, Table 16 flown there)."""
    def J_of_row(row):
        if row["role"] == "confirm" and confirmation == "worse":
            return 10.0
        return (float(row["c"]) - 2.4) ** 2 + 0.5

    # one iteration of four (c = 0.5, 1.75, 2.75, 3.75): the perceived optimum, 2.25, has not flown
    scenario = tmp_path / "damper.toml"
    scenario.write_text(damper.read_text().replace("iterations = 3", "iterations = 1")
                        .replace("batch_size = 3", "batch_size = 4"))
    study = codesign.ask_tell(scenario, out=tmp_path / "lab")
    result = tell_until_finished(study, J_of_row)
    best, observed = result["best"], result["best_observed"]
    table = {row["case"]: row for row in result["table16"]}
    if confirmation == "worse":
        assert best["design_source"] == "observed" and best["plant"] == {"c": pytest.approx(2.75)}
        assert best["plant"] == observed["design"] and best["confirm"]["J"] == observed["J"]
        assert best["perceived_optimum"]["confirm"]["J"] == 10.0
        assert best["perceived_optimum"]["design"] != observed["design"] and best["predicted_J"] is None
        assert table["optimal system"]["plant"] == observed["design"]
        assert any("the study keeps the observed design" in w for w in result["warnings"])
    else:
        assert best["design_source"] == "perceived optimum" and "perceived_optimum" not in best
        assert best["confirm"]["J"] <= observed["J"]
        assert table["optimal system"]["plant"] == best["plant"]


def test_a_refinement_is_asked_after_the_confirmation_and_a_better_neighbour_is_kept(tmp_path):
    """outer.refine by ask and tell: the confirmed controller (told as theta_sp* = 9 deg) and its grid
    neighbours (8 and 10 deg) are asked at fixed parameters as batch n + 2; the neighbour told best is
    the study's controller, and the Table 16 optimal system (batch n + 3) is asked with it."""
    scenario = tmp_path / "quick.toml"
    scenario.write_text((REPO / "scenarios" / "quick.toml").read_text().replace("[outer]\n",
                                                                                "[outer]\nrefine = true\n", 1))
    study = codesign.ask_tell(scenario, out=tmp_path / "lab")
    asked = []
    while True:
        batch = study.ask()
        if batch is None or not batch.rows:
            break
        asked.append((batch.k, batch.role, [dict(row) for row in batch.rows]))
        told = []
        for row in batch.rows:
            design = (float(row["x_cm"]) - 0.45) ** 2 + (float(row["K_A"]) - 0.8) ** 2 + 1.0
            if row["role"] in ("batch", "confirm"):
                told.append({"id": row["id"], "J": design, "theta_sp*": 9.0})
            else:  # fixed parameters: J of the pitch set-point flown, best at 10 deg
                told.append({"id": row["id"], "J": design + (float(row["theta_sp"]) - 10.0) ** 2 * 1e-3})
        study.tell(told)
    roles = [(k, role) for k, role, _ in asked]
    assert roles[-3:] == [(3, "confirm"), (4, "refine"), (5, "compare")]
    refine_rows = asked[-2][2]
    assert [float(r["theta_sp"]) for r in refine_rows] == pytest.approx([9.0, 8.0, 10.0])
    assert all(r["inner"] == "off" for r in refine_rows)
    assert len({(r["x_cm"], r["K_A"]) for r in refine_rows}) == 1  # all at the confirmed plant
    result = json.loads((tmp_path / "lab" / "result.json").read_text())
    best = result["best"]
    assert best["controller_source"] == "refined" and best["controller"]["theta_sp"] == pytest.approx(10.0)
    assert best["adapted_controller"]["theta_sp"] == pytest.approx(9.0)
    assert [row["kept"] for row in best["refine"]] == [False, False, True]
    optimal = next(r for r in asked[-1][2] if r["case"] == "optimal system")
    assert float(optimal["theta_sp"]) == pytest.approx(10.0)
    exported = cli("export", tmp_path / "lab", "--format", "json")
    assert exported.returncode == 0, exported.stderr
    entries = json.loads(pathlib.Path(exported.stdout.strip().splitlines()[-1]).read_text())["parameters"]
    theta = next(e for e in entries if e["name"] == "theta_sp")
    assert theta["origin"] == "refined" and theta["typed_value"] == pytest.approx(10.0)
