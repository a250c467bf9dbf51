"""Executors: same results everywhere, crashes and errors confined to their
item, workers that do not outlive a map abandoned early or a killed parent,
shared files delivered once per worker.

The task functions are module-level functions of this module: the spawned
worker processes import them by name (pytest puts tests/ on sys.path, and a
spawned child inherits the parent's sys.path).
"""
import contextlib
import hashlib
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import pytest

from codesign import executors
from codesign.errors import ToolchainError
from codesign.executors import DaskExecutor, LocalExecutor, SerialExecutor, TaskFailure, make_executor

# ------------------------------------------------------------ task functions


def square(x):
    return x * x


def crash_or_square(item):
    x, how = item
    if how == "exit":
        os._exit(3)
    if how == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if how == "raise":
        raise ValueError(f"bad item {x}")
    return x * x


def pid_of(x):
    return os.getpid()


def slow_pid(x):
    time.sleep(0.3)
    return os.getpid()


def blas_env(x):
    return {k: os.environ.get(k) for k in executors.BLAS_ENV}


def environment_and_folder(name):
    return os.environ.get(name), os.getcwd()


_SEEN = set()


def read_shared(path, item):
    """(pid, path, was_new, content, writes of this process) for a shared file."""
    was_new = path not in _SEEN
    _SEEN.add(path)
    return os.getpid(), path, was_new, pathlib.Path(path).read_bytes(), sum(executors._SHARED_WRITES.values())


# ------------------------------------------------------------------ helpers


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def worker_children():
    return [p for p in multiprocessing.active_children() if p.name == "codesign-worker"]


@pytest.fixture(scope="module")
def dask_executor():
    pytest.importorskip("distributed")
    with DaskExecutor("local", 2) as ex:
        yield ex


@pytest.fixture
def local():
    with LocalExecutor(2) as ex:
        yield ex
    assert not worker_children()


# --------------------------------------------------------------------- tests


@pytest.mark.parametrize("kind", ["serial", "local", pytest.param("dask", marks=pytest.mark.slow)])
def test_all_executors_give_the_same_results(kind, request):
    items = list(range(7))
    with contextlib.ExitStack() as stack:
        ex = {"serial": SerialExecutor, "local": lambda: stack.enter_context(LocalExecutor(2)),
              "dask": lambda: request.getfixturevalue("dask_executor")}[kind]()
        pairs = list(ex.map(square, items))
    assert sorted(i for i, _ in pairs) == items  # every item exactly once
    assert dict(pairs) == {i: i * i for i in items}


@pytest.mark.parametrize("how, text", [("exit", "exit code 3"), ("kill", "signal 9, SIGKILL")])
def test_local_a_dying_worker_takes_only_its_item(local, how, text):
    items = [(x, how if x == 4 else None) for x in range(10)]  # more items than workers, on both sides
    results = dict(local.map(crash_or_square, items))
    assert sorted(results) == list(range(10))
    failure = results.pop(4)
    assert isinstance(failure, TaskFailure) and failure.kind == "crashed" and not failure.ok
    assert text in failure.message
    assert results == {x: x * x for x in range(10) if x != 4}
    # the pool is whole again and still usable
    assert dict(local.map(square, range(4))) == {x: x * x for x in range(4)}
    assert len(worker_children()) == 2


def test_local_several_crashes_in_one_map(local):
    items = [(x, "kill" if x % 3 == 0 else None) for x in range(9)]
    results = dict(local.map(crash_or_square, items))
    assert {i for i, r in results.items() if isinstance(r, TaskFailure)} == {0, 3, 6}
    assert all(results[x] == x * x for x in range(9) if x % 3)


def test_local_an_exception_is_an_error_and_the_worker_goes_on(local):
    before = {pid for _, pid in local.map(pid_of, range(2))}
    results = dict(local.map(crash_or_square, [(x, "raise" if x == 2 else None) for x in range(6)]))
    failure = results.pop(2)
    assert failure.kind == "error"
    assert failure.message.startswith("ValueError: bad item 2")
    assert "crash_or_square" in failure.message and "raise ValueError" in failure.traceback
    assert results == {x: x * x for x in range(6) if x != 2}
    assert {p.pid for p in worker_children()} == before  # no worker was replaced


def test_local_workers_live_as_long_as_the_executor(local):
    first = {pid for _, pid in local.map(slow_pid, range(4))}
    second = {pid for _, pid in local.map(pid_of, range(6))}
    assert len(first) == 2 and second <= first


def test_serial_and_local_error_semantics_agree(local):
    items = [(0, None), (1, "raise")]
    serial = dict(SerialExecutor().map(crash_or_square, items))
    pooled = dict(local.map(crash_or_square, items))
    assert serial[0] == pooled[0] == 0
    assert serial[1].kind == pooled[1].kind == "error"
    assert serial[1].message == pooled[1].message


def test_local_breaking_out_early_stops_the_workers():
    with LocalExecutor(2) as ex:
        pids = []
        for _, pid in ex.map(slow_pid, range(8)):
            pids.append(pid)
            break
        assert pids and not worker_children()
        assert not any(alive(p) for p in pids)
        # the executor starts new workers for the next map
        assert dict(ex.map(square, range(3))) == {0: 0, 1: 1, 2: 4}


def test_local_keyboard_interrupt_stops_the_workers():
    pids = []
    with pytest.raises(KeyboardInterrupt):
        with LocalExecutor(2) as ex:
            for _, pid in ex.map(slow_pid, range(8)):
                pids.append(pid)
                raise KeyboardInterrupt
    assert not worker_children() and not any(alive(p) for p in pids)


def test_local_workers_have_one_blas_thread(local, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "8")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")  # not the test process's 1 (conftest): the workers' own
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    assert dict(local.map(blas_env, [0]))[0] == dict.fromkeys(executors.BLAS_ENV, "1")
    assert os.environ["OMP_NUM_THREADS"] == "8" and os.environ["OPENBLAS_NUM_THREADS"] == "4"
    assert "MKL_NUM_THREADS" not in os.environ


def test_each_new_worker_takes_this_process_environment_and_folder_as_they_are_then(monkeypatch, tmp_path):
    """Forked from a fork server started earlier, a worker still sees the variables and the folder of
    the moment its executor started it, as a spawned one does."""
    seen = []
    for k in range(2):
        folder = tmp_path / f"folder{k}"
        folder.mkdir()
        monkeypatch.setenv("CODESIGN_TEST_VALUE", f"value {k}")
        monkeypatch.chdir(folder)
        with LocalExecutor(1) as ex:
            seen.append(dict(ex.map(environment_and_folder, ["CODESIGN_TEST_VALUE"]))[0])
    assert seen == [("value 0", str(tmp_path / "folder0")), ("value 1", str(tmp_path / "folder1"))]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux only")
def test_local_workers_die_with_a_killed_parent(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent("""
        import os, time
        from codesign.executors import LocalExecutor

        def work(x):
            os.write(1, f"{os.getpid()}\\n".encode())  # one write: the two workers do not interleave
            time.sleep(60)

        if __name__ == "__main__":
            for _ in LocalExecutor(2).map(work, range(2)):
                pass
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        pids = [int(parent.stdout.readline()) for _ in range(2)]
        assert all(alive(p) for p in pids)
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 5
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in pids)


def test_map_needs_an_importable_function(local):
    with pytest.raises(TypeError, match="module-level function"):
        local.map(lambda x: x, [1])


@pytest.mark.parametrize("kind", ["serial", "local"])
def test_shared_file_is_passed_as_a_local_path(tmp_path, kind):
    shared = tmp_path / "plant.fmu"
    shared.write_bytes(os.urandom(2048))
    with (SerialExecutor() if kind == "serial" else LocalExecutor(2)) as ex:
        results = dict(ex.map(read_shared, range(4), shared_file=shared))
    assert sorted(results) == [0, 1, 2, 3]
    for _, path, _, content, _ in results.values():
        assert content == shared.read_bytes()


def test_shared_file_that_does_not_exist(tmp_path):
    with pytest.raises(FileNotFoundError):
        SerialExecutor().map(read_shared, [0], shared_file=tmp_path / "missing.fmu")


@pytest.mark.slow
def test_dask_shared_file_is_written_once_per_worker(dask_executor, tmp_path):
    data = os.urandom(4096)  # a new sha256: no worker has it yet
    shared = tmp_path / "plant.fmu"
    shared.write_bytes(data)
    sha = hashlib.sha256(data).hexdigest()
    results = dict(dask_executor.map(read_shared, range(8), shared_file=str(shared)))
    assert sorted(results) == list(range(8))
    expected = pathlib.Path(tempfile.gettempdir()) / f"codesign-shared-{os.getuid()}" / sha / "plant.fmu"
    by_pid = {}
    for pid, path, was_new, content, writes in results.values():
        assert content == data and pathlib.Path(path) == expected
        by_pid.setdefault(pid, []).append((was_new, writes))
    for seen in by_pid.values():
        assert sum(new for new, _ in seen) == 1  # one path per worker process, kept
        assert max(w for _, w in seen) <= 1  # written at most once by each
    assert sum(max(w for _, w in seen) for seen in by_pid.values()) >= 1
    assert expected.read_bytes() == data


@pytest.mark.slow
def test_dask_a_crash_takes_only_its_item(dask_executor):
    items = [(x, "exit" if x == 2 else "raise" if x == 5 else None) for x in range(8)]
    results = dict(dask_executor.map(crash_or_square, items))
    assert sorted(results) == list(range(8))
    crashed, error = results.pop(2), results.pop(5)
    assert crashed.kind == "crashed" and "worker process died" in crashed.message
    assert error.kind == "error" and error.message.startswith("ValueError: bad item 5")
    assert results == {x: x * x for x in range(8) if x not in (2, 5)}
    # the cluster is whole again afterwards
    assert dict(dask_executor.map(square, range(4))) == {x: x * x for x in range(4)}


@pytest.mark.slow
def test_dask_breaking_out_early_cancels_the_rest(dask_executor):
    for _ in dask_executor.map(slow_pid, range(6)):
        break
    assert dict(dask_executor.map(square, range(3))) == {0: 0, 1: 1, 2: 4}


def test_dask_needs_distributed(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ToolchainError, match=r"pip install 'codesign\[dask\]'"):
        DaskExecutor("local", 1)


def test_make_executor(monkeypatch):
    with make_executor(0) as ex:
        assert isinstance(ex, LocalExecutor) and ex.workers == executors.default_workers()
    with make_executor(2) as ex:
        assert isinstance(ex, LocalExecutor) and ex.workers == 2
    made = []
    monkeypatch.setattr(executors, "DaskExecutor", lambda address, workers: made.append((address, workers)))
    make_executor(3, dask="local")
    make_executor(dask="tcp://10.0.0.1:8786")
    assert made == [(None, 3), ("tcp://10.0.0.1:8786", None)]


def test_a_task_failure_becomes_a_failed_episode():
    from codesign.episode import episode_outcome

    result = episode_outcome(TaskFailure("crashed", "worker process died (signal 11, SIGSEGV)"))
    assert not result.ok and result.status == "crashed" and result.J is None
    assert result.reason == "worker process died (signal 11, SIGSEGV)"


@pytest.mark.slow
def test_two_local_dask_clusters_at_once_take_no_fixed_port(recwarn):
    """`--dask local` twice on one machine (two studies, or two test workers): no dashboard on 8787."""
    with DaskExecutor("local", 1) as first, DaskExecutor("local", 1) as second:
        assert dict(first.map(square, range(2))) == dict(second.map(square, range(2))) == {0: 0, 1: 1}
    assert not [w for w in recwarn if "already in use" in str(w.message)]
