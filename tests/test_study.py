"""The nested study end to end on the bundled BAT: `codesign run`, its store,
resume after SIGKILL, Dask against the process pool, failed episodes and
scenario mistakes."""
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from codesign.scenario import ScenarioError, load_scenario
from codesign.store import EpisodeRecord, Store, StoreError

from conftest import QUICK, REPO, run_cli, run_study

#: scenarios/quick.toml in episodes of 40 s (RGP-C adapts for 25 s and is frozen at t = 30 s for a 10 s
#: evaluation window): the runs compared with each other (killed and resumed, on Dask) are this shape
SHORT_QUICK = {"eval_seconds = 30.0": "eval_seconds = 10.0", "warmup = 10.0": "warmup = 5.0",
               "duration = 600.0": "duration = 40.0"}


@pytest.fixture(scope="module")
def quick_run(quick_study):
    """The quick study, uninterrupted, on the process pool."""
    return quick_study


@pytest.fixture(scope="module")
def short_quick(tmp_path_factory):
    """(scenario path, the uninterrupted run on the process pool) of the shorter quick study."""
    text = QUICK.read_text()
    for old, new in SHORT_QUICK.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path_factory.mktemp("short") / "quick.toml"
    path.write_text(text)
    return path, run_study(path, path.parent / "run", "--workers", 2)


def test_run_writes_result_json_with_design_objective_and_iteration_table(quick_run):
    out, result, proc = quick_run
    scenario = load_scenario(QUICK)
    assert result["status"] == "done"
    best = result["best"]
    for name, (lo, hi) in zip(scenario.design.names, zip(scenario.design.lower, scenario.design.upper)):
        assert lo <= best["plant_si"][name] <= hi
    assert 0 <= best["controller"]["theta_sp"] <= 20
    assert best["objective"] > 0 and best["confirm"]["status"] == "ok"
    assert len(result["iterations"]) == scenario.outer.iterations
    reductions = [row["reduced_percent"] for row in result["iterations"]]
    assert reductions == sorted(reductions)  # the reduced space only shrinks
    n = scenario.outer.iterations * scenario.outer.batch_size + 5
    assert result["episodes"]["episodes"] == n and result["simulated_seconds"] > 0
    # Table 16: the optimised system is at least as good as the nominal one
    table = {row["case"]: row["J"] for row in result["table16"]}
    assert table["optimal system"] <= table["nominal system"] * 1.02
    assert "| iteration |" in proc.stdout and "best design:" in proc.stdout


def test_store_holds_the_scenario_every_episode_and_iteration(quick_run):
    out, result, _ = quick_run
    store = Store(out)
    assert load_scenario(store.meta("scenario_source"), text=store.meta("scenario_text")).name == "quick"
    episodes = store.episodes("batch")
    assert len(episodes) == 8 and all(e.seed is not None and e.wall_seconds > 0 for e in episodes)
    assert [row["iteration"] for row in store.iterations()] == [1, 2]
    with sqlite3.connect(out / "study.sqlite") as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_second_run_into_the_same_directory_is_refused(quick_run):
    out, _, _ = quick_run
    proc = run_cli("run", QUICK, "--out", out)
    assert proc.returncode == 1 and "codesign resume" in proc.stderr


@pytest.mark.slow
def test_study_killed_during_a_batch_resumes_to_the_same_design(short_quick, tmp_path):
    scenario, (_, reference, _) = short_quick
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "codesign.cli", "run", str(scenario), "--out", str(out),
                             "--workers", "2", "-q"], cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    done = 0
    while time.time() < deadline and proc.poll() is None:  # kill after two episodes, inside the first batch
        time.sleep(0.5)
        if (out / "study.sqlite").exists():
            try:
                with sqlite3.connect(out / "study.sqlite") as db:
                    done = db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
            except sqlite3.OperationalError:
                continue
            if done >= 2:
                break
    assert proc.poll() is None, "the study ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    store = Store(out)
    before = {(e.iteration, e.slot): e.J for e in store.episodes("batch")}
    store.close()
    assert 2 <= len(before) < 8
    resumed = run_cli("resume", out, "--workers", 2)
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming" in resumed.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["best"]["plant_si"] == reference["best"]["plant_si"]
    assert result["best"]["objective"] == pytest.approx(reference["best"]["objective"], rel=1e-9)
    after = {(e.iteration, e.slot): e.J for e in Store(out).episodes("batch")}
    assert {k: after[k] for k in before} == before  # finished episodes were kept, not rerun
    assert result["episodes"]["episodes"] == reference["episodes"]["episodes"]


@pytest.mark.slow
def test_dask_local_cluster_gives_the_process_pool_results(short_quick, tmp_path):
    pytest.importorskip("distributed")
    scenario, (_, reference, _) = short_quick
    out = tmp_path / "dask"
    proc = run_cli("run", scenario, "--out", out, "--dask", "local", "--workers", 2)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["best"]["plant_si"] == reference["best"]["plant_si"]
    assert [r["best_design"] for r in result["iterations"]] == [r["best_design"] for r in reference["iterations"]]
    assert result["best"]["objective"] == pytest.approx(reference["best"]["objective"], rel=1e-9)


@pytest.mark.slow
def test_failed_episodes_are_stored_kept_out_of_the_model_and_stop_a_bad_study(tmp_path):
    # a roll set-point far beyond what the winches can hold, on a nearly neutral body: nearly every episode
    # diverges (the seed's first batch of quick.toml has one design, x_cm 0.496, K_A 1.0, that holds it)
    text = QUICK.read_text().replace("[controller]", "") + "\n[controller]\nphi_sp = 45.0\n"
    text = text.replace("x_cm = 0.48\nK_A = 1.0", "x_cm = 0.48\nK_A = 1.0\nnet_buoyancy = 0.01")
    path = tmp_path / "doomed.toml"
    path.write_text(text)
    out = tmp_path / "doomed"
    proc = run_cli("run", path, "--out", out, "--workers", 2)
    result = json.loads((out / "result.json").read_text())
    assert proc.returncode == 1 and "study stopped" in proc.stderr and "episodes failed" in proc.stderr
    assert result["status"] == "stopped" and "best" not in result
    episodes = Store(out).episodes("batch")
    failed = [e for e in episodes if not e.ok]
    assert len(failed) > len(episodes) / 2 and all(e.reason and e.J is None for e in failed)


def test_scenario_with_several_mistakes_reports_each_once_and_runs_nothing(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(QUICK.read_text().replace("x_cm = [0.42, 0.50]", "x_cm = [0.42, 1.5]")
                    .replace("batch_size = 4", "batch_size = 0")
                    .replace('strategy = "gp_bo"', 'strategy = "gp_bo"\nitertions = 3')
                    .replace("K_A = [0.4, 1.2]", "K_A = [1.2, 0.4]"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    found = {(e.field, e.reason.split(";")[0]) for e in info.value.errors}
    assert len(info.value.errors) == 4 == len(found)
    fields = {e.field for e in info.value.errors}
    assert fields == {"design.x_cm", "design.K_A", "outer.batch_size", "outer.itertions"}
    assert all(str(path) in line for line in str(info.value).splitlines())
    proc = run_cli("run", path, "--out", tmp_path / "never")
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 4
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("outer, field, reason", [
    ("strategy = 'simplex'", "outer.strategy", "not one of"),
    ("strategy = 'gp_bo'\nbatch_size = 100000", "outer.batch_size", "exceeds"),
    ("strategy = 'gp_bo'\n[outer.settings]\nacquisiton = 'ei'", "outer.settings", "acquisiton"),
    ("strategy = 'gp_bo'\nconfirm = 'yes'", "outer.confirm", "true or false"),
    ("strategy = 'gp_bo'\nrefine = true", "outer.refine", "needs an inner loop with a grid law"),
])
def test_outer_mistakes_are_named(tmp_path, outer, field, reason):
    path = tmp_path / "outer.toml"
    path.write_text("[design]\nx_cm = [0.44, 0.52]\n[outer]\n" + outer + "\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field and reason in info.value.reason


def test_design_variables_must_be_settable_and_not_adapted(tmp_path):
    path = tmp_path / "design.toml"
    path.write_text(QUICK.read_text().replace("K_A = [0.4, 1.2]", "K_A = [0.4, 1.2]\ntheta_sp = [5, 15]\n"
                                              "tension = [0, 1]"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    reasons = {e.field: e.reason for e in info.value.errors}
    assert "adapted by the inner loop" in reasons["design.theta_sp"]
    assert "not a settable parameter" in reasons["design.tension"]


def test_store_refuses_a_foreign_file_and_a_missing_study(tmp_path):
    with pytest.raises(StoreError, match="no study here"):
        Store(tmp_path)
    (tmp_path / "study.sqlite").write_text("not a database, just text " * 100)
    with pytest.raises(StoreError, match="not a codesign store"):
        Store(tmp_path)


def test_store_round_trips_an_episode_record(tmp_path):
    store = Store(tmp_path / "s", create=True)
    record = EpisodeRecord("batch", 0, 3, [0.5, 1.25], "failed", None, None, {"theta_sp": 0.2}, None,
                           "tether went slack", 7, 12.5, 0.3, {"status": "failed"})
    store.save_episode(record)
    store.close()
    (back,) = Store(tmp_path / "s").episodes()
    assert back == record


def test_resume_reads_the_scenario_as_run_with_its_overrides(tmp_path, monkeypatch):
    from codesign.study import resume_study, start_study

    scenario = load_scenario(QUICK, assignments=["z_sp=0.55"])
    start_study(scenario, tmp_path / "run", seed=7).close()
    monkeypatch.chdir(tmp_path)  # resume from elsewhere: stored paths are absolute
    store, again = resume_study(tmp_path / "run")
    assert again.controller["z_sp"] == pytest.approx(0.55) and again.outer.seed == 7
    assert again.design == scenario.design and again.adapter == scenario.adapter


def test_one_reader_of_a_run_directory_for_resume_export_and_report(tmp_path):
    """codesign.rundir.load_run: the scenario as run with its stored seed and FMU, the FMU checked by its
    sha256; an FMU that changed is a note for the report and an error for resume; the FMU result.json
    names is found where the store's has changed, and is the one a rerun uses."""
    import math
    import shutil

    from codesign.rundir import RESULT_NAME, file_sha256, load_run, read_result, write_result
    from codesign.study import StudyError, resume_study, start_study

    scenario = load_scenario(QUICK)
    built = scenario.fmu_path()
    run_dir = tmp_path / "run"
    start_study(scenario, run_dir, seed=3).close()
    with load_run(run_dir) as run:
        assert run.result is None and run.can_rerun and run.notes == []
        assert run.scenario.outer.seed == 3 and run.scenario.fmu == "bundled:bat" and run.fmu_path == built
    store = Store(run_dir)
    store.set_meta(fmu_sha256="0" * 64)  # as if the bundled BAT had been built from other sources since
    store.close()
    with load_run(run_dir) as run:
        assert run.scenario is not None and not run.can_rerun
        assert run.fmu_problem == (f"the FMU {built} has changed since the study started "
                                   f"(sha256 {file_sha256(built)[:12]} now, 000000000000 then)")
        assert run.notes == [f"{run.fmu_problem}: no episode is rerun, so the figures that need traces are left out"]
    with pytest.raises(StudyError, match=r"has changed since the study started .*: start a new study instead"):
        resume_study(run_dir)
    earlier = tmp_path / "earlier" / "BAT.fmu"  # the study's build, still where result.json says
    earlier.parent.mkdir()
    shutil.copyfile(built, earlier)
    with open(earlier, "ab") as fh:
        fh.write(b"another build")
    store = Store(run_dir)
    store.set_meta(fmu_sha256=file_sha256(earlier))
    store.close()
    path = write_result(run_dir, {"status": "stopped", "fmu": str(earlier), "J": math.inf, "Js": [1.0, math.nan]})
    assert path == run_dir / RESULT_NAME
    assert read_result(run_dir) == {"status": "stopped", "fmu": str(earlier), "J": None, "Js": [1.0, None]}
    with load_run(run_dir) as run:
        assert run.can_rerun and run.fmu_path == earlier and run.scenario.fmu == str(earlier)
        assert run.result["status"] == "stopped"
    store, again = resume_study(run_dir)
    store.close()
    assert again.fmu_path() == earlier and again.outer.seed == 3


def test_progress_is_plain_lines_when_not_a_terminal():
    import io

    from codesign.progress import Progress

    stream = io.StringIO()
    progress = Progress(stream=stream, sense="max")
    progress.start(total=3)
    for J in (1.2, None, 1.5):
        progress.episode_done(EpisodeRecord("batch", 0, 0, [0.5], "ok" if J else "failed", J, reason="slack"))
    progress.iteration_done({}, "iteration 1: best x = 0.5")
    progress.finish()
    text = stream.getvalue()
    assert "\x1b" not in text and "\r" not in text
    assert "iteration 1: best x = 0.5" in text and "3/3 episodes, 1 failed, best J 1.5" in text


def test_a_table16_row_that_beats_the_optimal_system_is_a_warning_naming_it():
    from codesign.study import worse_than_nominal

    table = [{"case": "optimal system", "J": 1.064}, {"case": "optimal plant, nominal controller", "J": 1.032},
             {"case": "nominal plant, optimal controller", "J": 1.5}, {"case": "nominal system", "J": None}]
    warning = worse_than_nominal("min", table)
    assert warning.startswith("the optimal plant, nominal controller (J = 1.032) beats the optimal system "
                              "(J = 1.064)")
    assert worse_than_nominal("max", table).startswith("the nominal plant, optimal controller (J = 1.5) beats")
    assert worse_than_nominal("min", [{"case": "optimal system", "J": 1.0}, {"case": "nominal system",
                                                                             "J": 1.0 + 1e-12}]) == ""


def test_two_objectives_at_the_noise_floor_of_the_study_are_not_a_warning():
    from codesign.study import worse_than_observed

    observed = {"J": 1.29e-39, "design": {"c": 3.0}, "controller": {}, "iteration": 2}
    assert worse_than_observed("min", 2.41e-36, observed, {"c": 2.9}) != ""  # relative to each other: differ
    assert worse_than_observed("min", 2.41e-36, observed, {"c": 2.9}, scale=2.55e-6) == ""  # the study's scale


def test_a_nominal_controller_that_beats_the_adapted_one_at_the_optimal_plant_is_kept():
    from codesign.episode import EpisodeResult
    from codesign.study import kept_nominal_note, nominal_controller_kept

    def case(label, ctrl, J):
        return (label, [0.43, 0.64], ctrl, EpisodeResult.succeeded(J, 40.0, 1.0) if J is not None
                else EpisodeResult.failed("slack"))

    compare = [case("optimal system", {"theta_sp": 0.192}, 1.064),
               case("optimal plant, nominal controller", {"theta_sp": 0.1745}, 1.032),
               case("nominal plant, optimal controller", {"theta_sp": 0.192}, 1.51),
               case("nominal system", {"theta_sp": 0.1745}, 1.52)]
    assert nominal_controller_kept("min", compare) == ({"theta_sp": 0.1745}, 1.032)
    assert nominal_controller_kept("max", compare) is None  # for a maximised index the adapted one is better
    compare[1] = case("optimal plant, nominal controller", {"theta_sp": 0.1745}, None)
    assert nominal_controller_kept("min", compare) is None  # a failed nominal episode is not better
    note = kept_nominal_note({"adapted_controller": {"theta_sp": 11.0}, "controller": {"theta_sp": 10.0},
                              "objective": 1.032})
    assert "theta_sp = 11" in note and "theta_sp = 10" in note and "keeps the nominal controller" in note


def test_no_warning_calls_the_answer_worse_than_an_episode_it_beats(quick_run):
    """The best design's J (a kept nominal controller's fixed-parameter J included) against the best
    batch episode: the study warns that its answer is worse only when it is."""
    result = quick_run.result
    answer, seen = result["best"]["objective"], result["best_observed"]["J"]
    worse = [w for w in result.get("warnings", ()) if "is worse than J" in w]
    elsewhere = result["best_observed"]["design"] != result["best"]["plant"]
    assert bool(worse) == (answer > seen and elsewhere), (answer, seen, worse)


@pytest.mark.slow
def test_refine_flies_the_confirmed_controller_and_its_grid_neighbours_and_keeps_the_best(short_quick):
    """outer.refine: after the confirmation, the adapted controller and its neighbours one step of the
    inner loop's grid away (theta_sp: 21 points over [0, 20] deg, 1 deg apart) at fixed parameters at the
    final plant; the best of them is the study's controller and the Table 16 optimal system."""
    path, _ = short_quick
    refined = path.parent / "refine.toml"
    refined.write_text(path.read_text().replace("[outer]\n", "[outer]\nrefine = true\n", 1))
    run = run_study(refined, path.parent / "refine_run", "--workers", 2)
    best = run.result["best"]
    flown = best["refine"]
    adapted = best.get("adapted_controller", best["controller"])["theta_sp"]
    assert flown[0]["controller"]["theta_sp"] == pytest.approx(adapted, rel=1e-12)
    steps = sorted(round(row["controller"]["theta_sp"] - adapted, 9) for row in flown[1:])
    assert steps == [s for s in (-1.0, 1.0) if 0.0 <= adapted + s <= 20.0]
    ok = [row for row in flown if row["J"] is not None]
    kept = [row for row in flown if row["kept"]]
    assert len(kept) == 1 and kept[0]["J"] == min(row["J"] for row in ok)  # quick.toml minimises
    assert best["controller"]["theta_sp"] == pytest.approx(kept[0]["controller"]["theta_sp"], rel=1e-12)
    assert best["controller_source"] == ("adapted" if flown[0]["kept"] else "refined")
    optimal = run.result["table16"][0]
    assert optimal["case"] == "optimal system" and optimal["J"] == kept[0]["J"]  # the same fixed episode again
    store = sqlite3.connect(run.out / "study.sqlite")
    stored = store.execute("SELECT J, simulated_seconds FROM episodes WHERE role = 'refine' ORDER BY slot").fetchall()
    assert [J for J, _ in stored] == [row["J"] for row in flown]
    assert all(seconds == pytest.approx(15.0) for _, seconds in stored)  # warm-up and window, not adapting
    assert "| refinement | theta_sp | J |" in run.proc.stdout


@pytest.mark.parametrize("scenario, change, reason", [
    ("study_stationary_gdoe_es.toml", "refine = true", "grid law (rgp or entropy_doe, not extremum_seeking)"),
    ("quick.toml", "refine = true\nconfirm = false", "needs outer.confirm = true"),
])
def test_refine_without_a_grid_or_a_confirmation_is_named(tmp_path, scenario, change, reason):
    path = tmp_path / scenario
    path.write_text((REPO / "scenarios" / scenario).read_text().replace("[outer]\n", f"[outer]\n{change}\n", 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == "outer.refine" and reason in info.value.reason
