import fcntl
import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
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


# The installed wheel and the studies several modules read are made once per
# session, by whichever xdist worker asks first (the others wait for it), and
# each worker reads a copy of a study of its own (a module's own shapes stay
# in the module).  They are slow:
# a test that uses one, directly or through another fixture, is marked slow
# here; every other slow test says so itself.
SLOW_FIXTURES = {"quick_study", "vendor_study", "wheel"}

# the modules that take longest start first (pytest -n N --dist loadgroup runs a module on one worker),
# so that none of them is left running alone at the end
LONGEST_FIRST = ("test_asktell", "test_conformance", "test_wheel", "test_live", "test_faults", "test_study",
                 "test_inner", "test_report", "test_export")


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config, items):
    grouped = config.pluginmanager.hasplugin("xdist")
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        if grouped:  # pytest -n N --dist loadgroup (the README's command): a module's tests share one worker, so
            item.add_marker(pytest.mark.xdist_group(item.path.stem))  # its module fixtures run once
    if grouped:
        rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
        items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))  # stable: the rest keep their order


def shared_once(tmp_path_factory, name, make):
    """``make(folder)``'s JSON-able value, computed once per session whatever the number of xdist
    workers: the first worker to ask runs it in a folder shared by all (holding a lock), the others
    wait and read it.  Returns (its folder, the value)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's folder, above each worker's own
    folder, done = root / name, root / f"{name}.json"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            folder.mkdir(exist_ok=True)
            value = make(folder)
            done.write_text(json.dumps(value))
    return folder, json.loads(done.read_text())


def shared_study(tmp_path_factory, name, run):
    """A study run once per session (shared_once) by ``run(out)`` (a finished process: its output is
    kept); this worker's own copy of its run directory (the report tests write into it)."""
    def make(folder):
        done = run(folder / "run")
        return dict(args=[str(a) for a in done.args], returncode=done.returncode, stdout=done.stdout,
                    stderr=done.stderr)

    folder, proc = shared_once(tmp_path_factory, name, make)
    out = tmp_path_factory.mktemp(name) / "run"
    shutil.copytree(folder / "run", out)
    return StudyRun(out, json.loads((out / "result.json").read_text()), subprocess.CompletedProcess(**proc))


def run_checked(cmd, cwd, env, timeout=900):
    """``cmd`` as a subprocess, which must succeed."""
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


class Installed(NamedTuple):
    """The wheel and the fresh environment it is installed in: its bin folder, a working folder outside
    the repository, the environment variables (a fresh FMU cache, its bin folder first on PATH)."""
    wheel: pathlib.Path
    bin_dir: pathlib.Path
    work: pathlib.Path
    env: dict


#: what the wheel is not built from (a stale build/ would leak into it)
NOT_SOURCES = (".git", ".venv", "build", "dist", "runs", "*.egg-info", "__pycache__", ".pytest_cache")


def install_wheel(root):
    """Builds the wheel from a copy of the checkout and installs it alone (--no-deps) into a fresh virtual
    environment whose third-party packages come from this one, through a .pth file of plain paths (so
    this environment's own .pth files, its editable codesign among them, are not read)."""
    src = root / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    run_checked([sys.executable, "-m", "pip", "wheel", src, "--no-deps", "-q", "-w", root / "dist"], root, env)
    wheel, = (root / "dist").glob("codesign-*.whl")
    venv = root / "venv"
    run_checked([sys.executable, "-m", "venv", venv], root, env)
    bin_dir = venv / "bin"
    run_checked([bin_dir / "python", "-m", "pip", "install", "-q", "--no-deps", wheel], root, env)
    site = run_checked([bin_dir / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                       root, env).stdout.strip()
    parent = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    pathlib.Path(site, "codesign_test_dependencies.pth").write_text("\n".join(parent) + "\n")
    work = root / "work"
    work.mkdir()
    env.update(CODESIGN_CACHE=str(root / "cache"), PATH=f"{bin_dir}{os.pathsep}{env.get('PATH', '')}")
    return dict(wheel=str(wheel), bin_dir=str(bin_dir), work=str(work), env=env)


@pytest.fixture(scope="session")
def wheel(tmp_path_factory):
    """The wheel of this checkout, installed outside the repository (install_wheel, once per session)."""
    _, value = shared_once(tmp_path_factory, "wheel", install_wheel)
    return Installed(pathlib.Path(value["wheel"]), pathlib.Path(value["bin_dir"]), pathlib.Path(value["work"]),
                     value["env"])


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory, wheel):
    """``codesign run quick`` (scenarios/quick.toml by name: 2 iterations of 4, confirmation, Table 16),
    uninterrupted on the process pool, by the wheel installed outside the repository: read by test_study,
    test_export, test_asktell, test_report (which writes its report and figures into the run directory)
    and test_wheel."""
    return shared_study(tmp_path_factory, "quick", lambda out: run_checked(
        [wheel.bin_dir / "codesign", "run", "quick", "--out", out, "--workers", 2], wheel.work, wheel.env))


@pytest.fixture(scope="session")
def vendor_study(tmp_path_factory):
    """scenarios/vendor_oscillator.toml on a copy of the test oscillator (the generic controller with RGP-C,
    the design variable damping the FMU's c): read by test_vendor and test_export."""
    sys.path.insert(0, str(REPO / "tests" / "fmus"))
    from build import build

    def run(out):
        fmu = shutil.copyfile(build("oscillator"), out.parent / "Oscillator.fmu")
        return run_study(VENDOR, out, "--fmu", fmu, "--workers", 2).proc

    return shared_study(tmp_path_factory, "vendor", run)


def pytest_sessionfinish(session):
    forkrun.ForkServer.stop()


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
