"""The Python API (docs/python_api.md), used as a user would: every codesign
name comes from the top-level package.  Episodes and a study of the test
oscillator released from x0 = 1 m (no controller, a few seconds), and
episodes of the bundled BAT against the command line's."""
import json
import re
import sqlite3
import subprocess
import sys

import numpy as np
import pytest

import codesign
from codesign import (CodesignError, Episode, Run, ScenarioError, StoreError, StudyError, load_scenario, open_run,
                      resume_study, run_episode, run_study)

from conftest import REPO, run_cli

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

DT = 0.05

#: the documented surface (docs/python_api.md)
SURFACE = {"__version__", "load_scenario", "run_episode", "run_study", "resume_study", "open_run", "Episode", "Run",
           "CodesignError", "ScenarioError", "FMUError", "SimulationError", "ToolchainError", "StudyError",
           "StoreError", "RunDirError", "ask_tell", "AskTellStudy", "AskedBatch", "Told", "TellError"}


def damper(fmu, objective="integral(x**2)", study=True):
    """The oscillator released from x0 = 1 m, no input: J = integral of x^2,
    with a study of its damping c (outer.seed 5)."""
    text = f"""name = "damper"
[plant]
fmu = "{fmu}"
[plant.parameters]
x0 = 1.0
[control]
dt = {DT}
[objective]
expression = "{objective}"
sense = "min"
[episode]
duration = 12.0
"""
    if study:
        text += """[design]
c = [0.5, 4.0]
[outer]
strategy = "gp_bo"
batch_size = 3
iterations = 3
points_per_axis = 15
seed = 5
"""
    return text


def integral_x2(c, m=1.0, k=4.0, x0=1.0):
    """The integral of x^2 over [0, inf) of m x'' + c x' + k x = 0 from (x0, 0)."""
    return x0 ** 2 * (m / (2 * c) + c / (2 * k))


def cli(*args, cwd):
    return run_cli(*args, timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def osc():
    return build("oscillator")


@pytest.fixture(scope="module")
def damper_file(osc, tmp_path_factory):
    path = tmp_path_factory.mktemp("api") / "damper.toml"
    path.write_text(damper(osc))
    return path


# ---------------------------------------------------------------- the surface

def documented_names():
    """The names of docs/python_api.md's reference tables: rows starting with `codesign.NAME`."""
    text = (REPO / "docs" / "python_api.md").read_text()
    return set(re.findall(r"^\| `codesign\.(\w+)", text, flags=re.M))


def test_the_package_exports_exactly_the_documented_surface():
    assert set(codesign.__all__) == SURFACE
    assert len(codesign.__all__) == len(SURFACE)
    assert documented_names() == SURFACE - {"__version__"}
    assert "`codesign.__version__`" in (REPO / "docs" / "python_api.md").read_text()
    for name in SURFACE:
        assert getattr(codesign, name) is not None, name
    assert {"run_episode", "Run"} <= set(dir(codesign))
    with pytest.raises(AttributeError, match="no attribute 'episode_config'"):
        codesign.episode_config  # noqa: B018 - not part of the surface


def test_every_function_and_result_has_a_numpydoc_docstring():
    for name in ("load_scenario", "run_episode", "run_study", "resume_study", "open_run"):
        doc = getattr(codesign, name).__doc__
        assert "Parameters\n    ----------" in doc and "Returns\n    -------" in doc, name
        assert "Raises\n    ------" in doc, name
    for cls in (Episode, Run):
        assert "Attributes\n    ----------" in cls.__doc__, cls


def test_importing_codesign_loads_no_numerical_module():
    code = ("import sys, codesign\n"
            "assert codesign.ScenarioError.__name__ == 'ScenarioError'\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy', 'fmpy', 'matplotlib')"
            " or m in ('codesign.api', 'codesign.study', 'codesign.scenario')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_the_errors_are_the_packages_own():
    for name in ("ScenarioError", "FMUError", "SimulationError", "ToolchainError", "StudyError", "StoreError",
                 "RunDirError"):
        assert issubclass(getattr(codesign, name), CodesignError), name


# ---------------------------------------------------------------- episodes

def test_run_episode_gives_the_cli_episodes_J_trace_and_summary(damper_file, tmp_path):
    proc = cli("episode", damper_file, "--set", "c=1.5", "--out", tmp_path / "cli", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    from_cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    episode = run_episode(load_scenario(damper_file), c=1.5, out=tmp_path / "api")
    assert isinstance(episode, Episode) and episode.ok and episode.path == tmp_path / "api"
    assert episode.J == from_cli["J"]
    written = json.loads((tmp_path / "api" / "summary.json").read_text())
    timing = ("wall_seconds",)
    assert {k: v for k, v in written.items() if k not in timing} == {k: v for k, v in from_cli.items()
                                                                      if k not in timing}
    assert (tmp_path / "api" / "trace.csv").read_text() == (tmp_path / "cli" / "trace.csv").read_text()
    columns = np.genfromtxt(tmp_path / "cli" / "trace.csv", delimiter=",", names=True)
    assert list(episode.trace) == ["time", "x"]
    np.testing.assert_array_equal(episode.trace["x"], columns["x"])
    assert episode.parameters["plant"] == {"x0": 1.0, "c": 1.5}


def test_the_values_reach_the_plant_and_the_duration_the_episode(damper_file):
    """J of each c is the closed form less the rectangle rule's dt x0^2 / 2
    (the samples at the end of each step)."""
    scenario = load_scenario(damper_file)
    for c in (1.5, 3.0):
        assert run_episode(scenario, c=c).J == pytest.approx(integral_x2(c) - DT / 2, abs=2e-3)
    short = run_episode(scenario, c=3.0, duration=6.0)
    assert short.scenario.duration == 6.0 and short.window == (0.0, 6.0)
    assert short.trace["time"][-1] == pytest.approx(6.0)
    assert short.path is None
    # the scenario passed in is not changed by an episode's values
    assert scenario.duration == 12.0 and "c" not in scenario.plant
    # a mapping to load_scenario is the same as the keywords
    assert run_episode(load_scenario(damper_file, set={"c": 3.0})).J == run_episode(scenario, c=3.0).J


def test_a_value_out_of_range_raises_a_scenario_error_naming_it(damper_file):
    scenario = load_scenario(damper_file)
    with pytest.raises(ScenarioError, match=r"damper.toml: --set c: -1 N.s/m is outside the FMU's declared range") as info:
        run_episode(scenario, c=-1.0)
    assert info.value.field == "--set c"
    with pytest.raises(ScenarioError, match="unknown name 'dampnig'") as info:
        load_scenario(damper_file, set={"dampnig": 1.0})
    assert info.value.field == "--set dampnig"
    with pytest.raises(ScenarioError, match="--set duration: -2 s must be positive"):
        run_episode(scenario, duration=-2.0)
    with pytest.raises(TypeError, match="expected a number, a bool, a name or a list of numbers"):
        run_episode(scenario, c=object())


def test_a_failing_episode_is_returned_with_its_reason(osc, tmp_path):
    path = tmp_path / "log.toml"
    path.write_text(damper(osc, objective="integral(log(x))", study=False))  # x < 0 once it swings back
    episode = run_episode(path)
    assert episode.status == "failed" and not episode.ok and episode.J is None
    assert "math domain error" in episode.reason and 0 < episode.failure_time < 12.0


def test_a_bat_episode_at_a_typed_angle_is_the_cli_episode(tmp_path):
    """theta_sp typed in degrees, as --set takes it."""
    proc = cli("episode", "--set", "theta_sp=12", "--duration", "30", "--out", tmp_path, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    episode = run_episode(load_scenario(), theta_sp=12.0, duration=30.0)
    assert episode.J == json.loads((tmp_path / "summary.json").read_text())["J"]
    assert episode.parameters["controller"]["theta_sp"] == pytest.approx(12.0)
    assert set(episode.means) == {"power_factor_mean"} and 0 < episode.means["power_factor_mean"] <= 1


@pytest.mark.slow
def test_an_adaptive_episode_of_the_quick_scenario_reports_its_converged_controller(tmp_path):
    quick = REPO / "scenarios" / "quick.toml"
    proc = cli("episode", quick, "--set", "K_A=0.8", "--out", tmp_path, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    episode = run_episode(load_scenario(quick), K_A=0.8)
    assert episode.J == summary["J"] and episode.convergence_time == summary["convergence_time"]
    assert 0.0 <= episode.controller["theta_sp"] <= 20.0  # degrees, the [inner.parameters] bounds
    assert episode.window[1] - episode.window[0] == pytest.approx(30.0)  # eval_seconds
    assert "theta_sp" in episode.trace


# ---------------------------------------------------------------- studies

@pytest.fixture(scope="module")
def study(damper_file, tmp_path_factory):
    """(scenario, the Run of run_study with seed 2, its directory)."""
    scenario = load_scenario(damper_file)
    out = tmp_path_factory.mktemp("study") / "run"
    return scenario, run_study(scenario, out=out, workers=1, seed=2), out


def store_rows(run_dir):
    with sqlite3.connect(run_dir / "study.sqlite") as db:
        return db.execute("SELECT role, iteration, slot, status, J, design, controller, reason, seed "
                          "FROM episodes ORDER BY iteration, role, slot").fetchall()


def test_run_study_finds_the_damping_of_least_energy(study):
    """d/dc (m/2c + c/2k) = 0 at c = sqrt(k m) = 2 N s/m."""
    scenario, run, out = study
    assert isinstance(run, Run) and run.path == out and run.status == "done"
    assert run.result == json.loads((out / "result.json").read_text())
    assert abs(run.best_design["c"] - 2.0) <= 0.25 + 1e-9  # a step of the 15-point grid
    assert run.objective == run.result["best"]["objective"]
    assert run.objective == pytest.approx(integral_x2(run.best_design["c"]) - DT / 2, rel=0.01)
    assert run.iterations == run.result["iterations"] and [r["iteration"] for r in run.iterations] == [1, 2, 3]
    assert run.result["seed"] == 2 and scenario.outer.seed == 5  # seed= leaves the scenario passed in as it was


def test_open_run_gives_the_episodes_as_the_store_holds_them(study):
    _, _, out = study
    run = open_run(out)
    stored = {(role, iteration + 1 if iteration >= 0 else None, slot): rest
              for role, iteration, slot, *rest in store_rows(out)}
    assert len(run.episodes) == len(stored) == 9 + 1 + 2  # batches, confirmation, Table 16 (plant only)
    for row in run.episodes:
        status, J, design, controller, reason, seed = stored[row["role"], row["iteration"], row["slot"]]
        assert (row["status"], row["J"], row["reason"], row["seed"]) == (status, J, reason, seed)
        assert row["design_si"] == json.loads(design) and row["controller_si"] == json.loads(controller)
        assert row["design"] == {"c": pytest.approx(json.loads(design)[0])}
    # in the study's order: the batches by iteration and slot, the confirmation, the comparison
    assert [(r["role"], r["iteration"], r["slot"]) for r in run.episodes] == (
        [("batch", i, s) for i in (1, 2, 3) for s in range(3)] + [("confirm", None, 0)]
        + [("compare", None, s) for s in range(2)])
    assert run.iterations == run.result["iterations"] and run.scenario.name == "damper"
    # the scenario as run flies episodes like any other
    assert run_episode(run.scenario, c=2.0).J == pytest.approx(integral_x2(2.0) - DT / 2, abs=2e-3)
    best = min((r for r in run.episodes if r["role"] == "batch"), key=lambda r: r["J"])
    assert best["J"] == run.result["best_observed"]["J"]


def test_run_study_refuses_a_directory_that_holds_a_study(study):
    scenario, _, out = study
    before = store_rows(out)
    with pytest.raises(StoreError, match=r"already holds a study .*codesign\.resume_study"):
        run_study(scenario, out=out, workers=1)
    assert store_rows(out) == before


def test_resume_study_of_a_finished_study_reruns_nothing(study):
    _, run, out = study
    before = store_rows(out)
    again = resume_study(out, workers=1)
    assert store_rows(out) == before
    assert again.status == "done" and again.best_design == run.best_design and again.objective == run.objective


def test_a_scenario_without_a_study_is_refused_before_anything_is_written(osc, damper_file, tmp_path):
    path = tmp_path / "episode_only.toml"
    path.write_text(damper(osc, study=False))
    with pytest.raises(StudyError, match=r"no study to run: the scenario needs \[design\] and \[outer\]"):
        run_study(path, out=tmp_path / "run", workers=1)
    assert not (tmp_path / "run" / "study.sqlite").exists()
    with pytest.raises(ValueError, match="workers: expected a number of worker processes"):
        run_study(damper_file, out=tmp_path / "run", workers=-1)


def test_open_run_of_a_directory_without_a_study(tmp_path):
    with pytest.raises(StoreError, match="no study here"):
        open_run(tmp_path)
