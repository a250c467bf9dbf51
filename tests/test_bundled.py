"""The package data (codesign.bundled): bundled scenarios by name, their
listing and copies, the FMU sources and the report's recorded fronts read
through the package, and every imported third-party package declared.
tests/test_wheel.py checks the same from an installed wheel."""
import ast
import pathlib
import sys
import types

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from codesign import bundled, cli, fmubuild
from codesign.errors import ScenarioError, ToolchainError
from codesign.figures import default_pareto
from codesign.scenario import load_scenario

REPO = pathlib.Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
REPO_SCENARIOS = sorted(REPO.joinpath("scenarios").glob("*.toml"))


def test_every_scenario_file_is_bundled_by_its_stem_with_a_one_line_description():
    assert bundled.scenario_names() == [p.stem for p in REPO_SCENARIOS]
    for scenario in bundled.bundled_scenarios():
        assert scenario.path.read_text() == (REPO / "scenarios" / scenario.path.name).read_text()
        assert scenario.description.strip() and "\n" not in scenario.description, scenario.name
        assert len(scenario.description) <= 88, scenario.name  # one terminal line beside the name


def test_a_bundled_name_loads_the_bundled_file(bat_fmu):
    by_name = load_scenario("quick")
    by_path = load_scenario(REPO / "scenarios" / "quick.toml")
    assert pathlib.Path(by_name.source) == bundled.scenario_path("quick")
    assert by_name.text == by_path.text and by_name.design.names == by_path.design.names
    assert by_name.name == "quick"


def test_an_existing_file_wins_over_a_bundled_name(tmp_path, monkeypatch, bat_fmu):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "quick").write_text('name = "mine"\n[plant]\nfmu = "bundled:bat"\n')
    assert load_scenario("quick").name == "mine"
    (tmp_path / "quick").unlink()
    (tmp_path / "quick").mkdir()  # a folder of that name is not a scenario: the bundled one is read
    assert load_scenario("quick").name == "quick"


def test_an_unknown_name_is_one_line_listing_the_bundled_names(capsys):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("no_such_scenario")
    message = str(caught.value)
    assert message.startswith("no_such_scenario: not a scenario file, nor a bundled scenario")
    assert "\n" not in message and all(name in message for name in bundled.scenario_names())
    for command in ("run", "episode", "adapt", "sweep"):
        extra = ["--grid", "theta_sp=0:10:2"] if command == "sweep" else ["--out", "unused"] if command == "episode" else []
        assert cli.main([command, "no_such_scenario", *extra]) == 1
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"codesign {command}: no_such_scenario: not a scenario file") and "\n" not in err


def test_a_missing_path_is_not_looked_up_by_name_but_hints_at_it(tmp_path):
    with pytest.raises(ScenarioError, match=r"quick\.toml: file not found \(the bundled quick\.toml is named "
                                            r"without a path: quick\)"):
        load_scenario(tmp_path / "quick.toml")
    with pytest.raises(ScenarioError, match=r"elsewhere\.toml: file not found$"):
        load_scenario(tmp_path / "elsewhere.toml")


def test_a_bundled_scenarios_relative_fmu_path_is_relative_to_the_bundled_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the folder it is relative to
    expected = bundled.scenario_path("vendor_oscillator").parent / "../runs/fmus/Oscillator.fmu"
    try:
        scenario = load_scenario("vendor_oscillator")
    except ScenarioError as exc:  # the oscillator FMU is built only by the tests that use it
        assert exc.field == "plant.fmu" and exc.reason.startswith(f"{expected}: FMU not found"), str(exc)
    else:
        assert pathlib.Path(scenario.fmu) == expected


def test_scenarios_lists_every_name_with_its_description(capsys):
    assert cli.main(["scenarios"]) == 0
    rows = capsys.readouterr().out.splitlines()
    for scenario in bundled.bundled_scenarios():
        assert any(row.split()[0] == scenario.name and row.endswith(scenario.description) for row in rows if row)


def test_copy_writes_the_bundled_file_and_never_overwrites(tmp_path, capsys):
    folder = tmp_path / "mine"
    assert cli.main(["scenarios", "--copy", "quick", str(folder)]) == 0
    copy = folder / "quick.toml"
    assert capsys.readouterr().out.strip() == str(copy)
    assert copy.read_text() == (REPO / "scenarios" / "quick.toml").read_text()
    copy.write_text(copy.read_text() + "# my edit\n")
    assert cli.main(["scenarios", "--copy", "quick", str(folder)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"codesign scenarios: {copy}: already exists; not overwritten (remove it or copy into another folder)"
    assert copy.read_text().endswith("# my edit\n")
    assert cli.main(["scenarios", "--copy", "no_such_scenario", str(folder)]) == 1
    assert capsys.readouterr().err.startswith("codesign scenarios: no_such_scenario: not a bundled scenario (bundled: ")
    (tmp_path / "a_file").write_text("")
    with pytest.raises(ScenarioError, match="a_file: not a folder"):
        bundled.copy_scenario("quick", tmp_path / "a_file")


def test_copying_a_scenario_with_a_relative_fmu_says_to_point_it_at_yours(tmp_path, capsys):
    assert cli.main(["scenarios", "--copy", "vendor_oscillator", str(tmp_path)]) == 0
    assert "'../runs/fmus/Oscillator.fmu' is relative to the copy" in capsys.readouterr().err
    assert cli.main(["scenarios", "--copy", "stationary", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""  # bundled:bat resolves anywhere


def test_the_fmu_sources_are_read_from_the_package_with_the_checkouts_hash():
    sources = fmubuild.bundled_fmu_dir("bat")
    assert sources == bundled.fmu_sources("bat")
    assert fmubuild.source_hash(sources) == fmubuild.source_hash(REPO / "fmus" / "bat")
    with pytest.raises(ToolchainError, match=r"bundled FMU sources not found at .*no_such_fmu: reinstall codesign"):
        bundled.fmu_sources("no_such_fmu")


def test_missing_package_data_names_the_package_and_the_fix():
    with pytest.raises(ToolchainError, match=r"package data codesign\.bundled\.nothing is not installed: reinstall"):
        bundled.package_folder("codesign.bundled.nothing")


def test_the_report_defaults_to_the_shipped_pareto_fronts_for_stationary_studies(tmp_path):
    def run(mode):
        return types.SimpleNamespace(run_dir=tmp_path, scenario=types.SimpleNamespace(mode=mode))

    shipped = default_pareto(run("stationary"))
    assert shipped.read_text() == (REPO / "docs" / "studies" / "d_pareto" / "pareto.md").read_text()
    assert default_pareto(run("crosswind")) is None
    (tmp_path / "pareto.md").write_text("mine")
    assert default_pareto(run("crosswind")) == tmp_path / "pareto.md"


# -- packaging ------------------------------------------------------------------

def test_every_package_is_listed_and_every_mapped_folder_is_a_package():
    listed = PYPROJECT["tool"]["setuptools"]["packages"]
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "codesign").rglob("__init__.py")}
    mapped = PYPROJECT["tool"]["setuptools"]["package-dir"]
    assert found | set(mapped) == set(listed)
    for package, folder in mapped.items():
        assert (REPO / folder / "__init__.py").is_file(), f"{folder} needs an __init__.py to be mapped as {package}"
        assert package.startswith("codesign.bundled.")


def _requirement_name(requirement):
    for stop in "<>=!~[; ":
        requirement = requirement.split(stop, 1)[0]
    return requirement.strip().lower().replace("_", "-")


def _third_party_imports():
    """{top-level module: at module level?} over every import in codesign/."""
    found = {}
    for path in (REPO / "codesign").rglob("*.py"):
        tree = ast.parse(path.read_text())
        top_level = {id(node) for node in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                root = module.split(".")[0]
                if root != "codesign" and root not in sys.stdlib_module_names:
                    found[root] = found.get(root, False) or id(node) in top_level or _in_top_level_try(tree, node)
    return found


def _in_top_level_try(tree, node):
    return any(isinstance(stmt, ast.Try) and any(n is node for n in ast.walk(stmt)) for stmt in tree.body)


def test_every_imported_package_is_declared_and_extras_are_imported_on_use():
    from importlib.metadata import packages_distributions

    project = PYPROJECT["project"]
    core = {_requirement_name(r) for r in project["dependencies"]}
    extras = {_requirement_name(r) for group in project["optional-dependencies"].values() for r in group}
    distributions = packages_distributions()
    imports = _third_party_imports()
    assert "lxml" in imports and "numpy" in imports  # the walk sees both kinds of import
    for module, at_module_level in sorted(imports.items()):
        names = {d.lower().replace("_", "-") for d in distributions.get(module, [module])}
        assert names & (core | extras), f"{module} is imported but no dependency provides it"
        if at_module_level:
            assert names & core, f"{module} is imported at module level but only an extra provides it"
