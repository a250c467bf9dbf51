"""Faults and concurrency (issue 15): a run directory belongs to one
process, a worker's death is retried, the store is the truth, and a fault a
user can cause ends in one line that leaves nothing behind.

The plant is the test oscillator released from x0 = 1 m, a plant-only
design of its damper (tests/test_plant_only.py): cheap, deterministic
episodes whose results a retry must reproduce exactly."""
import json
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest

from codesign.executors import LocalExecutor, SerialExecutor, TaskFailure
from codesign.scenario import load_scenario
from codesign.store import LOCK_NAME, STORE_NAME, Store, StoreError
from codesign.study import CRASH_ATTEMPTS, resume_study, run_study, start_study

from conftest import REPO, run_cli

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

STUDY = """name = "damper"
[plant]
fmu = "{fmu}"
[plant.parameters]
x0 = 1.0
[control]
dt = 0.05
[objective]
expression = "integral(x**2)"
sense = "min"
[episode]
duration = {duration}
[design]
c = [0.5, 4.0]
[outer]
strategy = "gp_bo"
batch_size = 3
iterations = 3
points_per_axis = 15
seed = 2
"""


@pytest.fixture(scope="module")
def scenario_path(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("faults")
    path = tmp / "damper.toml"
    path.write_text(STUDY.format(fmu=build("oscillator"), duration=12.0))
    return path


def run(path, run_dir, executor=None):
    scenario = load_scenario(path)
    store = start_study(scenario, run_dir)
    try:
        return run_study(store, scenario, executor or SerialExecutor())
    finally:
        store.close()


@pytest.fixture(scope="module")
def uninterrupted(scenario_path, tmp_path_factory):
    return run(scenario_path, tmp_path_factory.mktemp("clean") / "run").result


def cli(*args, cwd=None, timeout=600, env=None):
    return run_cli(*args, timeout=timeout, cwd=cwd, env=env)


class FlakyExecutor(SerialExecutor):
    """Serial, but the worker "dies" on the items that ``crashes(count)``
    picks (count: the items run so far, 0-based), as LocalExecutor reports it."""

    def __init__(self, crashes):
        self.crashes, self.count = crashes, 0

    def map(self, fn, items, shared_file=None):
        for index, result in super().map(fn, items, shared_file):
            crashed = self.crashes(self.count, items[index])
            self.count += 1
            yield index, TaskFailure("crashed", "worker process died (signal 9, SIGKILL)") if crashed else result


def same_design(a, b):
    return a["best"]["plant"] == b["best"]["plant"] and a["best"]["objective"] == b["best"]["objective"]


# -- 1. one process per run directory ------------------------------------------------

def test_a_second_writer_of_a_run_directory_is_refused_naming_the_process_that_holds_it(scenario_path, tmp_path):
    store = start_study(load_scenario(scenario_path), tmp_path / "run")
    try:
        with pytest.raises(StoreError, match=rf"in use by process {os.getpid()} "):
            Store(tmp_path / "run", exclusive=True)
        with pytest.raises(StoreError, match="in use by process"):
            resume_study(tmp_path / "run")
        Store(tmp_path / "run").close()  # a reader (report, export) beside the run is welcome
    finally:
        store.close()
    again, _ = resume_study(tmp_path / "run")  # released with the store
    again.close()


@pytest.mark.slow
def test_two_runs_of_one_directory_at_once_make_one_store_and_one_clear_refusal(scenario_path, tmp_path):
    for attempt in range(4):
        out = tmp_path / f"run{attempt}"
        procs = [subprocess.Popen([sys.executable, "-m", "codesign.cli", "run", str(scenario_path), "--out",
                                   str(out), "--seed", str(seed), "-q", "--workers", "1"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for seed in (11, 12)]
        outcomes = [(p.wait(timeout=600), *p.communicate()) for p in procs]
        codes = sorted(code for code, _, _ in outcomes)
        assert codes == [0, 1], outcomes
        winner = next(i for i, (code, _, _) in enumerate(outcomes) if code == 0)
        loser = outcomes[1 - winner][2].strip().splitlines()
        assert len(loser) == 1 and ("in use by process" in loser[0] or "already holds a study" in loser[0]), loser
        store = Store(out)
        try:
            assert store.meta("seed") == (11, 12)[winner]  # the store is the winner's, whole
        finally:
            store.close()


def test_a_start_killed_while_making_the_store_blocks_nothing(scenario_path, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / f"{STORE_NAME}.new").write_bytes(b"half a store")  # what a kill during creation leaves
    (run_dir / LOCK_NAME).write_text("process 1 (codesign run, since long ago)")  # a lock file nobody holds
    result = run(scenario_path, run_dir).result
    assert result["status"] == "done" and not (run_dir / f"{STORE_NAME}.new").exists()


def test_a_lock_file_planted_as_a_symlink_is_not_followed(scenario_path, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    target = tmp_path / "victim"
    target.write_text("precious")
    (run_dir / LOCK_NAME).symlink_to(target)
    with pytest.raises(StoreError, match="cannot open the run directory's lock"):
        start_study(load_scenario(scenario_path), run_dir)
    assert target.read_text() == "precious" and not (run_dir / STORE_NAME).exists()


# -- 2. crashes are retried ----------------------------------------------------------

def test_a_one_off_worker_death_is_rerun_and_the_design_is_the_uninterrupted_one(scenario_path, tmp_path,
                                                                                    uninterrupted):
    study = run(scenario_path, tmp_path / "run", FlakyExecutor(lambda count, item: count in (1, 5)))
    assert study.status == "done" and same_design(study.result, uninterrupted)
    assert study.result["episodes"] == uninterrupted["episodes"]  # nothing counted crashed, nothing lost
    records = Store(tmp_path / "run").episodes()
    assert len(records) == uninterrupted["episodes"]["episodes"] and all(r.ok for r in records)


def test_a_crash_that_repeats_stays_crashed_and_out_of_the_model(scenario_path, tmp_path):
    first = []

    def at_the_first_design(count, item):  # every episode at the first design proposed kills its worker
        first.extend([] if first else [item.plant["c"]])
        return item.plant["c"] == first[0]

    study = run(scenario_path, tmp_path / "run", FlakyExecutor(at_the_first_design))
    (crashed,) = [r for r in Store(tmp_path / "run").episodes() if r.status == "crashed"]
    assert (crashed.iteration, crashed.slot) == (0, 0) and crashed.summary["attempts"] == CRASH_ATTEMPTS
    assert crashed.reason.endswith(f"({CRASH_ATTEMPTS} attempts)")
    assert study.status == "done" and study.result["episodes"]["crashed"] == 1


def test_resume_reruns_a_crashed_episode_that_has_attempts_left(scenario_path, tmp_path, uninterrupted):
    """A kill of the whole run right after a worker died: the crashed attempt is stored, resume runs it again."""
    run_dir = tmp_path / "run"

    class KilledAfterCrash(FlakyExecutor):
        def map(self, fn, items, shared_file=None):
            for index, result in super().map(fn, items, shared_file):
                yield index, result
                if isinstance(result, TaskFailure):
                    raise KeyboardInterrupt  # the run stops here, its crashed attempt stored

    with pytest.raises(KeyboardInterrupt):
        run(scenario_path, run_dir, KilledAfterCrash(lambda count, item: count == 4))
    (crashed,) = [r for r in Store(run_dir).episodes() if r.status == "crashed"]
    assert crashed.summary["attempts"] == 1
    store, scenario = resume_study(run_dir)
    try:
        study = run_study(store, scenario, SerialExecutor())
    finally:
        store.close()
    assert same_design(study.result, uninterrupted) and study.result["episodes"]["crashed"] == 0


@pytest.mark.slow
def test_a_worker_killed_by_a_signal_mid_episode_changes_nothing(tmp_path):
    """A real SIGKILL of a LocalExecutor worker while it runs an episode."""
    path = tmp_path / "damper.toml"  # episodes long enough to be caught running
    path.write_text(STUDY.format(fmu=build("oscillator"), duration=600.0))
    expected = run(path, tmp_path / "serial").result
    killed = []

    def kill_a_worker():
        import psutil

        deadline, seen = time.time() + 120, {}
        while time.time() < deadline and not killed:
            for worker in multiprocessing.active_children():  # forked by a fork server or spawned
                if worker.name != "codesign-worker":
                    continue
                try:
                    child = psutil.Process(worker.pid)
                    busy = sum(child.cpu_times()[:2])
                except psutil.Error:
                    continue
                if busy - seen.setdefault(child.pid, busy) > 0.05:  # running an episode, not idle
                    os.kill(child.pid, signal.SIGKILL)
                    killed.append(child.pid)
                    return
            time.sleep(0.02)

    watcher = threading.Thread(target=kill_a_worker)
    watcher.start()
    with LocalExecutor(2) as executor:
        study = run(path, tmp_path / "run", executor)
    watcher.join()
    assert killed, "no worker was caught running"
    assert same_design(study.result, expected) and study.result["episodes"]["crashed"] == 0


# -- 3. the store is the truth -------------------------------------------------------

@pytest.mark.parametrize("fault", ["deleted", "replaced"])
def test_a_store_deleted_or_replaced_mid_run_stops_it_without_a_result(scenario_path, tmp_path, fault):
    run_dir = tmp_path / "run"

    class Saboteur(SerialExecutor):
        def map(self, fn, items, shared_file=None):
            for index, result in super().map(fn, items, shared_file):
                yield index, result
                if index == 1 and (run_dir / STORE_NAME).exists():
                    (run_dir / STORE_NAME).unlink()
                    if fault == "replaced":
                        Store(tmp_path / "other", create=True).close()
                        os.rename(tmp_path / "other" / STORE_NAME, run_dir / STORE_NAME)

    with pytest.raises(StoreError, match=f"{STORE_NAME} was {fault}"):
        run(scenario_path, run_dir, Saboteur())
    assert not (run_dir / "result.json").exists()


def test_a_result_that_cannot_be_written_is_one_line_and_resume_finishes_it(scenario_path, tmp_path, uninterrupted):
    run_dir = tmp_path / "run"
    (run_dir).mkdir()
    (run_dir / "result.json").mkdir()  # in the way of the result file, whatever the user's privileges
    proc = cli("run", scenario_path, "--out", run_dir, "-q", "--workers", "1")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "cannot write the study's result" in lines[0], proc.stderr
    (run_dir / "result.json").rmdir()
    proc = cli("resume", run_dir, "-q", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert same_design(json.loads((run_dir / "result.json").read_text()), uninterrupted)


# -- 5. expression errors in BAT episodes --------------------------------------------

@pytest.mark.parametrize("expression, reason", [
    ("integral(1/(Phi - Phi))", "float division by zero"),
    ("integral(exp(1000*(Phi + 1)))", "math range error"),
])
def test_a_bat_expression_that_divides_by_zero_or_overflows_is_a_failed_episode_with_its_reason(
        tmp_path, expression, reason):
    path = tmp_path / "bat.toml"
    path.write_text(f"[episode]\nduration = 4.0\n[objective]\nwindow_start = 1.0\nexpression = '{expression}'\n"
                    "sense = 'min'\n")
    proc = cli("episode", path, "--out", tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "failed" and reason in summary["reason"], summary
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr


# -- 6. the Dask workers' shared folder is private -----------------------------------

def test_the_shared_fmu_folder_is_private_and_a_planted_copy_is_not_loaded(tmp_path, monkeypatch):
    import hashlib
    import stat

    from codesign import executors

    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    monkeypatch.setattr(executors, "_SHARED_FILES", {})
    data = b"the study's FMU"
    sha = hashlib.sha256(data).hexdigest()
    path = executors._shared_file_on_worker(data, sha, "plant.fmu")
    root = tmp_path / f"codesign-shared-{os.getuid()}"
    assert pathlib.Path(path).parents[1] == root and stat.S_IMODE(os.lstat(root).st_mode) == 0o700
    with open(path, "wb") as fh:  # replaced behind the worker's back after it was cached
        fh.write(b"a planted binary")
    assert executors._shared_file_on_worker(data, sha, "plant.fmu") == path
    assert open(path, "rb").read() == data  # checked again and written back, not loaded as found


def test_a_shared_folder_planted_as_a_symlink_or_open_to_others_is_not_used(tmp_path, monkeypatch):
    import hashlib

    from codesign import executors

    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    monkeypatch.setattr(executors, "_SHARED_FILES", {})
    elsewhere = tmp_path / "attacker"
    elsewhere.mkdir()
    (tmp_path / f"codesign-shared-{os.getuid()}").symlink_to(elsewhere)
    data = b"the study's FMU"
    path = executors._shared_file_on_worker(data, hashlib.sha256(data).hexdigest(), "plant.fmu")
    assert not list(elsewhere.iterdir()) and open(path, "rb").read() == data
    (tmp_path / f"codesign-shared-{os.getuid()}").unlink()
    (tmp_path / f"codesign-shared-{os.getuid()}").mkdir(mode=0o777)
    os.chmod(tmp_path / f"codesign-shared-{os.getuid()}", 0o777)
    assert executors._private_shared_root() != tmp_path / f"codesign-shared-{os.getuid()}"



# -- 4. a fault a user can cause is one line -----------------------------------------

@pytest.fixture(scope="module")
def finished_run(scenario_path, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("finished") / "run"
    run(scenario_path, run_dir)
    return run_dir


def broken_copy(finished_run, tmp_path, result_text):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(finished_run, copy)
    (copy / "result.json").write_text(result_text(json.loads((finished_run / "result.json").read_text())))
    return copy


def without_plant_si(result):
    del result["best"]["plant_si"]
    return json.dumps(result)


@pytest.mark.parametrize("result_text, reason", [
    (lambda r: '{"status": ', "cannot be read as a study's result"),
    (lambda r: "[]", "not a study's result (expected a JSON object with a status, got list)"),
    (without_plant_si, "best must hold the plant and controller values in SI (plant_si, controller_si)"),
])
def test_a_broken_result_file_is_one_line_for_report_and_export_and_resume_writes_it_again(
        finished_run, tmp_path, result_text, reason):
    copy = broken_copy(finished_run, tmp_path, result_text)
    for command in (["report", copy], ["export", copy, "--format", "json", "--out", tmp_path / "x"]):
        proc = cli(*command)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 1 and len(lines) == 1 and reason in lines[0], proc.stderr
        assert f"`codesign resume {copy}` writes it again" in lines[0]
    assert not (tmp_path / "x").exists()  # nothing exported from a result that cannot be trusted
    proc = cli("resume", copy, "-q", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((copy / "result.json").read_text()) ["best"] == json.loads(
        (finished_run / "result.json").read_text())["best"]


@pytest.mark.parametrize("content, command, reason", [
    (None, ["export", "{dir}", "--format", "json"], "no study here (study.sqlite not found)"),
    (b"junk", ["export", "{dir}", "--format", "json"], "not a codesign store"),
    (b"junk", ["run", "{scenario}", "--out", "{dir}"], "not a codesign store (file is not a database): remove it"),
])
def test_an_empty_or_garbage_directory_is_said_to_be_so_not_an_unfinished_study(scenario_path, tmp_path, content,
                                                                                 command, reason):
    run_dir = tmp_path / "dir"
    run_dir.mkdir()
    if content is not None:
        (run_dir / STORE_NAME).write_bytes(content)
    proc = cli(*[a.format(dir=run_dir, scenario=scenario_path) for a in command])
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and reason in lines[0] and "resume" not in lines[0], proc.stderr


@pytest.mark.parametrize("edit, field, reason", [
    (("seed = 2", "seed = 2\npoints_per_axis = 300000"), "outer.points_per_axis",
     "300000 = 3e+05 candidate designs, more than the 200000 the response surface is predicted at"),
    (('expression = "integral(x**2)"', f'expression = "integral(x**2*{"9" * 400})"'), "objective.expression",
     "(400 digits) is beyond the largest float"),
    (('expression = "integral(x**2)"', 'expression = "integral(x**2*1e999)"'), "objective.expression",
     "the number inf is beyond the largest float"),
])
def test_numbers_too_large_for_memory_or_a_float_are_refused_when_the_scenario_is_read(scenario_path, tmp_path,
                                                                                      edit, field, reason):
    path = tmp_path / "big.toml"
    text = scenario_path.read_text()
    text = text.replace("points_per_axis = 15\n", "") if field == "outer.points_per_axis" else text
    path.write_text(text.replace(*edit))
    proc = cli("run", path, "--out", tmp_path / "run")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and f"{field}: " in lines[0] and reason in lines[0], proc.stderr
    assert not (tmp_path / "run").exists()


def test_a_scenario_that_is_not_utf8_is_one_line_naming_the_byte_and_line(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "damper"\n# Dämpfer\n'.encode("latin-1"))
    proc = cli("episode", path, "--out", tmp_path / "out")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and lines == [f"codesign episode: {path}: not UTF-8 text (byte 0xe4 on line 2): "
                                              "save it as UTF-8"], proc.stderr


@pytest.mark.parametrize("command, reason", [
    (["run", "{scenario}", "--out", "{blocked}/run", "-q"], "cannot create the run directory (Not a directory)"),
    (["episode", "{scenario}", "--out", "{blocked}/episode"], "Not a directory (check the path"),
    (["export", "{finished}", "--format", "json", "--out", "{blocked}/export"], "(check the path and its permissions)"),
    (["build-fmu", "--out", "{blocked}/fmu/BAT.fmu"], "(check the path and its permissions)"),
    (["run", "{scenario}", "--out", "{tmp}/workers", "--workers", "-1"],
     "argument --workers: '-1' is not a number of worker processes (0: one per core)"),
])
def test_an_unusable_output_or_option_is_one_line_and_leaves_nothing_behind(scenario_path, finished_run, tmp_path,
                                                                          command, reason):
    blocked = tmp_path / "a-file"
    blocked.write_text("in the way of a directory")
    args = [a.format(scenario=scenario_path, finished=finished_run, blocked=blocked, tmp=tmp_path) for a in command]
    proc = cli(*args)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode in (1, 2) and len(lines) == 1 and reason in lines[0], proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]  # no store, nothing half-made


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_is_one_line_and_leaves_no_store(scenario_path, tmp_path):
    # Dask's own connect timeout (30 s by default), shortened through Dask's configuration
    quick = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="2s")
    proc = cli("run", scenario_path, "--out", tmp_path / "run", "--dask", "tcp://127.0.0.1:9", timeout=120, env=quick)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in \
        lines[0], proc.stderr
    assert not (tmp_path / "run").exists()


def test_output_to_a_closed_pipe_ends_quietly(tmp_path):
    proc = subprocess.run(f"{sys.executable} -m codesign.cli scenarios | head -1", shell=True, capture_output=True,
                          text=True, timeout=120)
    assert proc.stdout.count("\n") == 1 and "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


# -- 7. memory stays flat with duration ----------------------------------------------

def test_a_long_episodes_trace_thins_to_a_bounded_even_record_of_the_whole_episode(scenario_path, monkeypatch):
    from codesign import episode

    scenario = load_scenario(scenario_path, assignments=["duration=60"])
    config = scenario.episode_config()
    config.trace_every = 1
    full = episode.run_episode_on(scenario.fmu_path(), config)
    monkeypatch.setattr(episode, "MAX_TRACE_ROWS", 100)
    thinned = episode.run_episode_on(scenario.fmu_path(), config)
    assert len(full.trace) == 1201 and thinned.J == full.J
    times = [row[0] for row in thinned.trace]
    assert 50 <= len(times) <= 101 and times[0] == 0.0 and times[-1] == pytest.approx(60.0)
    steps = {round(b - a, 9) for a, b in zip(times[:-2], times[1:-1])}
    assert len(steps) == 1  # evenly spaced: every 16th step of 0.05 s
    kept = {row[0]: row for row in full.trace}
    assert all(kept[min(kept, key=lambda t: abs(t - row[0]))] == row for row in thinned.trace)


def test_an_outer_table_without_a_strategy_is_one_line(scenario_path, tmp_path):
    path = tmp_path / "no_strategy.toml"
    path.write_text(scenario_path.read_text().replace('strategy = "gp_bo"\n', ""))
    proc = cli("run", path, "--out", tmp_path / "run")
    assert proc.returncode == 1 and proc.stderr.strip().splitlines() == [
        f"codesign run: {path}: outer.strategy: missing: choose one of gp_bo, g_optimal, lhs_search"], proc.stderr


def zipped_copy(source, dest, change):
    """A copy of the FMU ``source`` with ``change(name, data) -> data or None (left out)`` applied to each member,
    and ``change(None, None)`` -> {name: data} of members to add."""
    import zipfile

    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = change(item.filename, zin.read(item))
            if data is not None:
                zout.writestr(item.filename, data)
        for name, data in (change(None, None) or {}).items():
            zout.writestr(name, data)
    return dest


def test_an_fmu_whose_binary_will_not_load_is_one_line_for_every_episode_not_a_crash(scenario_path, tmp_path):
    broken = zipped_copy(build("oscillator"), tmp_path / "broken.fmu",
                         lambda name, data: b"not a shared library" if name and name.endswith(".so") else data)
    path = tmp_path / "broken.toml"
    path.write_text(scenario_path.read_text().replace(str(build("oscillator")), str(broken)))
    proc = cli("episode", path, "--out", tmp_path / "episode")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "its binary for this platform cannot be loaded" in proc.stderr and "file too short" in proc.stderr, lines
    proc = cli("run", path, "--out", tmp_path / "run", "-q", "--workers", "1")
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["status"] == "stopped" and result["episodes"]["failed"] == 3, result["episodes"]
    assert "every one before its first step: check the FMU on its own" in result["reason"]
    # the second and third episodes in the same worker say the same, not "No such file or directory"
    assert "No such file" not in result["reason"] and proc.returncode == 1


def test_only_what_the_fmu_needs_is_unpacked_within_a_size_limit(tmp_path, monkeypatch):
    from codesign.errors import FMUError
    from codesign.plant import extract_needed

    source = build("oscillator")
    bulky = zipped_copy(source, tmp_path / "bulky.fmu", lambda name, data: data if name else {
        "documentation/manual.bin": bytes(50_000_000), "sources/model.c": b"int x;",
        "binaries/win64/Oscillator.dll": b"MZ", "resources/table.csv": b"1,2\n"})
    folder = tmp_path / "unpacked"
    folder.mkdir()
    extract_needed(bulky, folder, 2)
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    assert files == ["binaries/linux64/Oscillator.so", "modelDescription.xml", "resources/table.csv"]
    monkeypatch.setenv("CODESIGN_MAX_FMU_BYTES", "1000")
    with pytest.raises(FMUError, match=r"unpack to 0 MB, more than the 0 MB allowed \(set CODESIGN_MAX_FMU_BYTES"):
        extract_needed(bulky, tmp_path / "small", 2)
    monkeypatch.delenv("CODESIGN_MAX_FMU_BYTES")
    slip = zipped_copy(source, tmp_path / "slip.fmu", lambda name, data: data if name else {
        "resources/../../outside.txt": b"planted"})
    with pytest.raises(FMUError, match="would unpack outside its folder"):
        extract_needed(slip, tmp_path / "slipped", 2)
    assert not (tmp_path / "outside.txt").exists()


def test_extraction_folders_of_killed_processes_are_removed_at_the_next_start(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    tmp = tmp_path / "tmp"
    left = tmp / f"codesign-fmu-{dead.pid}-abcd"
    alive = tmp / f"codesign-fmu-{os.getpid()}-efgh"
    for folder in (left, alive):
        (folder / "binaries").mkdir(parents=True)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from build import build; "
            "from codesign.plant import FMUPlant; FMUPlant(build('oscillator'), [], ['x']).close()")
    proc = subprocess.run([sys.executable, "-c", code, str(REPO / "tests" / "fmus")], capture_output=True, text=True,
                          env={**os.environ, "TMPDIR": str(tmp)}, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert not left.exists() and alive.exists()  # a live process's folder is its own
    assert [p.name for p in tmp.iterdir() if p.name.startswith("codesign-fmu-")] == [alive.name]


def test_an_fmu_message_over_several_lines_is_one_log_line_and_a_failed_start_is_remembered(tmp_path):
    from codesign.episode import run_episode_on
    from codesign.plant import FMUPlant

    with FMUPlant(build("oscillator"), [], ["x"]) as plant:
        plant._log_line(4, b"", b"Traceback:\n  ModuleNotFoundError: pint\n\n")
        plant._log_line(3, b"logAll", b"one\ntwo")
        assert list(plant.log)[-2:] == ["[fatal] Traceback: | ModuleNotFoundError: pint", "[error] logAll: one | two"]
    broken = zipped_copy(build("oscillator"), tmp_path / "broken.fmu",
                         lambda name, data: b"\x7fELF broken" if name and name.endswith(".so") else data)
    scenario = load_scenario(None, assignments=[], text=STUDY.format(fmu=broken, duration=1.0))
    first, second = (run_episode_on(broken, scenario.episode_config()) for _ in range(2))
    assert first.status == second.status == "failed" and first.reason == second.reason
    assert first.reason.startswith("the plant could not be started: ") and "\n" not in first.reason


def test_a_sweep_whose_every_point_fails_exits_1_with_the_reason(scenario_path, tmp_path):
    broken = zipped_copy(build("oscillator"), tmp_path / "broken.fmu",
                         lambda name, data: b"\x7fELF broken" if name and name.endswith(".so") else data)
    path = tmp_path / "broken.toml"
    path.write_text(STUDY.format(fmu=broken, duration=1.0))
    proc = cli("sweep", path, "--grid", "c=1,2", "--workers", "1", "-q")
    last = proc.stderr.strip().splitlines()[-1]
    assert proc.returncode == 1 and last.startswith("codesign sweep: all 2 episodes failed: the plant could not be "
                                                    "started: "), proc.stderr
