"""The wheel is the product (issue 14): built from this checkout, installed
into a fresh virtual environment outside the repository (conftest.wheel), the
commands a new user types first all work there: build-fmu, scenarios, run
quick (the session's quick study is that run), report, episode.

The wheel is built from a copy of the checkout (the build writes build/ and
*.egg-info beside the sources, and a stale build/ would leak into a later
wheel).  The fresh environment gets the wheel alone (--no-deps); its
third-party packages come from the environment running the tests, through a
.pth file of plain paths, so that environment's own .pth files (its
editable codesign among them) are not read and the checkout is not
importable.  Everything runs from a temporary folder, with a fresh FMU cache.
"""
import json
import pathlib
import shutil
import zipfile

import pytest

from codesign import fmubuild
from conftest import REPO, run_checked as run

pytestmark = pytest.mark.slow


def test_the_wheel_holds_the_bundled_sources_scenarios_and_report_data(wheel):
    names = set(zipfile.ZipFile(wheel.wheel).namelist())
    sources = REPO / "fmus" / "bat"
    built_from = {p for pattern in fmubuild.SOURCE_PATTERNS for p in sources.glob(pattern) if p.is_file()}
    assert sources / "CMakeLists.txt" in built_from and sources / "src" / "bat_model.c" in built_from
    for path in built_from:
        assert f"codesign/bundled/fmus/bat/{path.relative_to(sources).as_posix()}" in names, path
    for scenario in REPO.joinpath("scenarios").glob("*.toml"):
        assert f"codesign/bundled/scenarios/{scenario.name}" in names
    assert "codesign/bundled/studies/d_pareto/pareto.md" in names
    assert "codesign/stepper.c" in names
    assert not [n for n in names if n.startswith(("tests/", "bench/", "docs/", "fmus/", "scenarios/"))]


def test_the_installed_copy_is_imported_not_the_checkout(wheel):
    _, bin_dir, work, env = wheel
    out = run([bin_dir / "python", "-c", "import codesign, codesign.bundled as b; "
               "print(codesign.__file__); print(b.fmu_sources('bat')); print(b.scenario_path('quick'))"],
              work, env).stdout.split()
    venv = bin_dir.parent.resolve()
    for line in out:
        assert pathlib.Path(line).resolve().is_relative_to(venv), out


def test_build_fmu_builds_from_the_packaged_sources_under_the_checkouts_key(wheel):
    _, bin_dir, work, env = wheel
    path = pathlib.Path(run([bin_dir / "codesign", "build-fmu"], work, env).stdout.strip().splitlines()[-1])
    assert path.is_file() and path.name == "BAT.fmu"
    assert path.is_relative_to(pathlib.Path(env["CODESIGN_CACHE"]))
    # the key is the sources' hash: an installed copy and a checkout of the same sources share builds
    assert path.parent.name == f"bat-{fmubuild.source_hash(REPO / 'fmus' / 'bat')}"


def test_the_installed_copy_compiles_its_fmu_step_into_the_cache(wheel):
    _, bin_dir, work, env = wheel
    out = run([bin_dir / "python", "-c", "from codesign import stepper; lib = stepper.library(); "
               "print(stepper.SOURCE); print(lib._name)"], work, env).stdout.split()
    source, library = (pathlib.Path(line) for line in out[-2:])
    assert source.is_file() and source.resolve().is_relative_to(bin_dir.parent.resolve())
    assert library.is_file() and library.is_relative_to(pathlib.Path(env["CODESIGN_CACHE"]))


def test_scenarios_lists_every_bundled_scenario_with_its_description(wheel):
    _, bin_dir, work, env = wheel
    listing = run([bin_dir / "codesign", "scenarios"], work, env).stdout
    for scenario in REPO.joinpath("scenarios").glob("*.toml"):
        line = next((row for row in listing.splitlines() if row.split(" ", 1)[0] == scenario.stem), None)
        assert line is not None and len(line.split()) > 3, (scenario.stem, listing)
    run([bin_dir / "codesign", "scenarios", "--copy", "quick", "mine"], work, env)
    assert (work / "mine" / "quick.toml").read_text() == (REPO / "scenarios" / "quick.toml").read_text()


def test_run_quick_by_name_then_its_report(wheel, quick_study):
    _, bin_dir, work, env = wheel
    assert quick_study.proc.args[:3] == [str(bin_dir / "codesign"), "run", "quick"]  # by the wheel, by name
    assert {"x_cm", "K_A"} <= set(quick_study.result["best"]["plant"])
    shutil.copytree(quick_study.out, work / "quick")  # its own copy: test_report writes into the session's
    run([bin_dir / "codesign", "report", "quick", "--no-rerun", "-q"], work, env)
    report = (work / "quick" / "report.html").read_text()
    assert "Pareto" in report  # Fig 18 from the recorded fronts the wheel ships
    assert (work / "quick" / "figures" / "pareto.png").is_file()


def test_a_short_episode(wheel):
    _, bin_dir, work, env = wheel
    run([bin_dir / "codesign", "episode", "--duration", "20", "--out", "short"], work, env)
    summary = json.loads((work / "short" / "summary.json").read_text())
    assert summary["simulated_seconds"] == pytest.approx(20.0)
