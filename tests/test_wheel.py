"""The wheel is the product (issue 14): built from this checkout, installed
into a fresh virtual environment outside the repository, the commands a new
user types first all work there: build-fmu, scenarios, run quick, report,
episode.

The wheel is built from a copy of the checkout (the build writes build/ and
*.egg-info beside the sources, and a stale build/ would leak into a later
wheel).  The fresh environment gets the wheel alone (--no-deps); its
third-party packages come from the environment running the tests, through a
.pth file of plain paths, so that environment's own .pth files (its
editable codesign among them) are not read and the checkout is not
importable.  Everything runs from a temporary folder, with a fresh FMU cache.
"""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile

import pytest

from codesign import fmubuild

pytestmark = pytest.mark.slow

REPO = pathlib.Path(__file__).resolve().parent.parent
NOT_SOURCES = (".git", ".venv", "build", "dist", "runs", "*.egg-info", "__pycache__", ".pytest_cache")


def run(cmd, cwd, env, timeout=900):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(wheel, the fresh environment's bin folder, a working folder, the environment variables)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    run([sys.executable, "-m", "pip", "wheel", src, "--no-deps", "-q", "-w", root / "dist"], root, env)
    wheel, = (root / "dist").glob("codesign-*.whl")

    venv = root / "venv"
    run([sys.executable, "-m", "venv", venv], root, env)
    bin_dir = venv / "bin"
    run([bin_dir / "python", "-m", "pip", "install", "-q", "--no-deps", wheel], root, env)
    site = run([bin_dir / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
               root, env).stdout.strip()
    parent = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    pathlib.Path(site, "codesign_test_dependencies.pth").write_text("\n".join(parent) + "\n")

    work = root / "work"
    work.mkdir()
    env.update(CODESIGN_CACHE=str(root / "cache"), PATH=f"{bin_dir}{os.pathsep}{env.get('PATH', '')}")
    return wheel, bin_dir, work, env


def test_the_wheel_holds_the_bundled_sources_scenarios_and_report_data(installed):
    wheel = installed[0]
    names = set(zipfile.ZipFile(wheel).namelist())
    sources = REPO / "fmus" / "bat"
    built_from = {p for pattern in fmubuild.SOURCE_PATTERNS for p in sources.glob(pattern) if p.is_file()}
    assert sources / "CMakeLists.txt" in built_from and sources / "src" / "bat_model.c" in built_from
    for path in built_from:
        assert f"codesign/bundled/fmus/bat/{path.relative_to(sources).as_posix()}" in names, path
    for scenario in REPO.joinpath("scenarios").glob("*.toml"):
        assert f"codesign/bundled/scenarios/{scenario.name}" in names
    assert "codesign/bundled/studies/d_pareto/pareto.md" in names
    assert not [n for n in names if n.startswith(("tests/", "bench/", "docs/", "fmus/", "scenarios/"))]


def test_the_installed_copy_is_imported_not_the_checkout(installed):
    _, bin_dir, work, env = installed
    out = run([bin_dir / "python", "-c", "import codesign, codesign.bundled as b; "
               "print(codesign.__file__); print(b.fmu_sources('bat')); print(b.scenario_path('quick'))"],
              work, env).stdout.split()
    venv = bin_dir.parent.resolve()
    for line in out:
        assert pathlib.Path(line).resolve().is_relative_to(venv), out


def test_build_fmu_builds_from_the_packaged_sources_under_the_checkouts_key(installed):
    _, bin_dir, work, env = installed
    path = pathlib.Path(run([bin_dir / "codesign", "build-fmu"], work, env).stdout.strip().splitlines()[-1])
    assert path.is_file() and path.name == "BAT.fmu"
    assert path.is_relative_to(pathlib.Path(env["CODESIGN_CACHE"]))
    # the key is the sources' hash: an installed copy and a checkout of the same sources share builds
    assert path.parent.name == f"bat-{fmubuild.source_hash(REPO / 'fmus' / 'bat')}"


def test_scenarios_lists_every_bundled_scenario_with_its_description(installed):
    _, bin_dir, work, env = installed
    listing = run([bin_dir / "codesign", "scenarios"], work, env).stdout
    for scenario in REPO.joinpath("scenarios").glob("*.toml"):
        line = next((row for row in listing.splitlines() if row.split(" ", 1)[0] == scenario.stem), None)
        assert line is not None and len(line.split()) > 3, (scenario.stem, listing)
    run([bin_dir / "codesign", "scenarios", "--copy", "quick", "mine"], work, env)
    assert (work / "mine" / "quick.toml").read_text() == (REPO / "scenarios" / "quick.toml").read_text()


def test_run_quick_by_name_then_its_report(installed):
    _, bin_dir, work, env = installed
    run([bin_dir / "codesign", "run", "quick", "--out", "quick", "-q"], work, env)
    result = json.loads((work / "quick" / "result.json").read_text())
    assert {"x_cm", "K_A"} <= set(result["best"]["plant"])
    run([bin_dir / "codesign", "report", "quick", "--no-rerun", "-q"], work, env)
    report = (work / "quick" / "report.html").read_text()
    assert "Pareto" in report  # Fig 18 from the recorded fronts the wheel ships
    assert (work / "quick" / "figures" / "pareto.png").is_file()


def test_a_short_episode(installed):
    _, bin_dir, work, env = installed
    run([bin_dir / "codesign", "episode", "--duration", "20", "--out", "short"], work, env)
    summary = json.loads((work / "short" / "summary.json").read_text())
    assert summary["simulated_seconds"] == pytest.approx(20.0)
