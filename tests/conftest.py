import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
from typing import NamedTuple

import pytest

from codesign.executors import BLAS_ENV

# one BLAS thread in the test process, as `codesign` itself (cli.main) and its workers have, set before
# numpy loads: on two shared cores threaded OpenBLAS made test_inner's GP fits 20 times slower
for _name, _value in BLAS_ENV.items():
    os.environ.setdefault(_name, _value)
# the suite starts some 400 `codesign` subprocesses: with PYTHONDONTWRITEBYTECODE set (as on these machines)
# each one compiles every module it imports again (0.4 s of its start-up)
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

import forkrun  # noqa: E402
from codesign.fmubuild import build_fmu  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parent.parent
QUICK = REPO / "scenarios" / "quick.toml"
VENDOR = REPO / "scenarios" / "vendor_oscillator.toml"


def run_cli(*args, timeout=900, cwd=REPO, env=None):
    """``codesign ARGS`` (``python -m codesign.cli``, run from the repository unless ``cwd`` says otherwise,
    forked from tests/forkrun.py's server), its output captured: a subprocess.CompletedProcess."""
    return forkrun.run(args, cwd=os.getcwd() if cwd is None else cwd, env=env, timeout=timeout)


class StudyRun(NamedTuple):
    """A finished ``codesign run``: its run directory, result.json and the process (stdout, stderr)."""
    out: pathlib.Path
    result: dict
    proc: subprocess.CompletedProcess


def run_study(scenario, out, *args):
    """``codesign run SCENARIO --out OUT ARGS``, which must succeed."""
    proc = run_cli("run", scenario, "--out", out, *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return StudyRun(out, json.loads((out / "result.json").read_text()), proc)


# The studies several modules read are run once per session (a module's own
# shapes stay in the module).  They are slow: a test that uses one, directly or
# through another fixture, is marked slow here; every other slow test says so itself.
SLOW_FIXTURES = {"quick_study", "vendor_study"}


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config, items):
    reads_a_study = {item.path for item in items if SLOW_FIXTURES & set(getattr(item, "fixturenames", ()))}
    grouped = config.pluginmanager.hasplugin("xdist")
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        if grouped:  # pytest -n N --dist loadgroup (the README's command): a module's tests share one worker, so
            # its module fixtures run once, and the modules that read the session's studies share one
            item.add_marker(pytest.mark.xdist_group("studies" if item.path in reads_a_study else item.path.stem))


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """scenarios/quick.toml (2 iterations of 4, confirmation, Table 16), uninterrupted on the process pool:
    read by test_study, test_export and test_report (which writes its report and figures into the run
    directory; nothing else writes there)."""
    return run_study(QUICK, tmp_path_factory.mktemp("quick") / "run", "--workers", 2)


@pytest.fixture(scope="session")
def vendor_study(tmp_path_factory):
    """scenarios/vendor_oscillator.toml on a copy of the test oscillator (the generic controller with RGP-C,
    the design variable damping the FMU's c): read by test_vendor and test_export."""
    sys.path.insert(0, str(REPO / "tests" / "fmus"))
    from build import build

    fmu = tmp_path_factory.mktemp("osc") / "Oscillator.fmu"
    shutil.copyfile(build("oscillator"), fmu)
    return run_study(VENDOR, tmp_path_factory.mktemp("vendor") / "run", "--fmu", fmu, "--workers", 2)


# -- long checks started with the session -------------------------------------------------------
#
# A command that takes minutes of one core and depends on nothing the tests do starts as soon as
# the session knows it will run the test that checks it, on the core the (serial) test process
# leaves idle; the test then waits for its outcome.

#: node id of the test -> the command it checks
EARLY = {"tests/test_fmu_interface.py::test_generated_sources_are_up_to_date[derive_bat.py]":
         (sys.executable, str(REPO / "fmus" / "bat" / "derive_bat.py"), "--check")}
_STARTED = {}  # node id -> (process, its output file)


def pytest_collection_finish(session):
    if os.environ.get("PYTEST_XDIST_WORKER"):  # every worker collects every test: under xdist, the test runs it
        return
    for item in session.items:
        argv = EARLY.get(item.nodeid)
        if argv and item.nodeid not in _STARTED:
            out = tempfile.TemporaryFile("w+")
            proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, text=True, cwd=REPO)
            # reaped as it ends: a zombie child trips tests that walk this process's children (test_faults)
            threading.Thread(target=proc.wait, daemon=True).start()
            _STARTED[item.nodeid] = (proc, out)


def pytest_sessionfinish(session):
    forkrun.ForkServer.stop()
    for proc, out in _STARTED.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out.close()


def command_outcome(nodeid, argv, timeout=1800):
    """(exit code, stdout and stderr) of ``argv``: the run started with the session for this test
    (EARLY), or one run now."""
    if nodeid in _STARTED:
        assert tuple(argv) == EARLY[nodeid], (argv, EARLY[nodeid])
        proc, out = _STARTED[nodeid]
        proc.wait(timeout)
        out.seek(0)
        return proc.returncode, out.read()
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=REPO)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture(scope="session")
def bat_fmu():
    """The bundled BAT FMU, built on demand (cached by source hash)."""
    return build_fmu("bat")


@pytest.fixture
def plants():
    """A factory of plants over any FMU; all are closed at the end."""
    from codesign.plant import FMUPlant

    made = []

    def make(fmu, inputs=(), outputs=(), **kwargs):
        plant = FMUPlant(fmu, inputs, outputs, **kwargs)
        made.append(plant)
        return plant

    yield make
    for plant in made:
        plant.close()


@pytest.fixture
def bat_plant(bat_fmu, plants):
    """A factory of BAT plants with chosen inputs and outputs."""
    return lambda inputs=(), outputs=(), **kwargs: plants(bat_fmu, inputs, outputs, **kwargs)


def zip_files(path, files):
    """A zip archive at path holding {name: text}: hand-made (broken) FMUs."""
    import zipfile

    with zipfile.ZipFile(path, "w") as zf:
        for name, text in files.items():
            zf.writestr(name, text)
    return path


#: A generic scenario on the FMI 3.0 state-space test FMU (tests/fmus/statespace3) that maps an array
#: element, a whole array and an output typed in mm; format with fmu, head, input_gain, window_start, duration.
ARRAY_SCENARIO = """
{head}
[plant]
fmu = "{fmu}"
interface = "model_exchange"
integrator = "cvode"
[plant.map]
spring = "A[2,1]"          # -k/m of the state-space form
input_gain = "B"
position = {{ fmu = "y", unit = "mm" }}
[plant.parameters]
input_gain = {input_gain}
[control]
dt = 0.05
[[control.loop]]
name = "p"
measure = "position"
actuate = "u"
sp = 100.0                 # mm
kp = 4.0
ki = 2.0
kd = 2.0
[objective]
expression = "integral((position - p_ref)**2)"
sense = "min"
window_start = {window_start}
[episode]
duration = {duration}
[design]
spring = [-8.0, -1.0]
[outer]
strategy = "gp_bo"
batch_size = 2
iterations = 1
"""
