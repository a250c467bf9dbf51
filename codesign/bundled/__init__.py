"""The data codesign ships with: the bundled FMU sources, the bundled
scenarios and the recorded Pareto fronts the report draws by default.

In the repository they live at the top level (fmus/, scenarios/,
docs/studies/); pyproject.toml maps those folders into this package as
``codesign.bundled.fmus``, ``codesign.bundled.scenarios`` and
``codesign.bundled.studies``, so a wheel and an editable install
(``pip install -e .``) both read them here, through importlib.resources.

A bundled scenario is named by its file's stem (``quick`` for quick.toml):
every command that takes a scenario accepts the name where a file path
would go (:func:`scenario_path`; an existing file of that name wins).
"""
from __future__ import annotations

import importlib.resources
import os
import pathlib
from dataclasses import dataclass

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..errors import ScenarioError, ToolchainError

__all__ = ["BundledScenario", "fmu_sources", "bundled_scenarios", "scenario_names", "bundled_scenario", "scenario_path",
           "copy_scenario", "recorded_pareto"]

FMU_PACKAGE = "codesign.bundled.fmus"
SCENARIO_PACKAGE = "codesign.bundled.scenarios"
STUDY_PACKAGE = "codesign.bundled.studies"
REINSTALL_HINT = "reinstall codesign (pip install codesign-*.whl, or pip install -e . in its repository)"


def package_folder(package: str) -> pathlib.Path:
    """The folder holding a data package's files (CMake and the scenario
    loader need real files, so a package inside a zip is refused)."""
    try:
        root = importlib.resources.files(package)
    except ModuleNotFoundError:
        raise ToolchainError(f"codesign's package data {package} is not installed: {REINSTALL_HINT}") from None
    if not isinstance(root, pathlib.Path) or not root.is_dir():
        raise ToolchainError(f"codesign's package data {package} is not a folder on disk ({root}): "
                             "install codesign with pip, not as a zip")
    return root


def fmu_sources(folder: str) -> pathlib.Path:
    """The source folder of a bundled FMU (``"bat"``: the BAT's C model,
    FMI wrappers and CMake build)."""
    path = package_folder(FMU_PACKAGE) / folder
    if not (path / "CMakeLists.txt").is_file():
        raise ToolchainError(f"bundled FMU sources not found at {path}: {REINSTALL_HINT}")
    return path


@dataclass(frozen=True)
class BundledScenario:
    """One bundled scenario file."""

    name: str            # the file's stem: what commands accept in place of a path
    path: pathlib.Path
    description: str     # its one-line ``description``
    fmu: str             # its plant.fmu as written ("bundled:bat", or a path relative to the file)


def scenario_names() -> list[str]:
    """The bundled scenarios' names, sorted."""
    return sorted(p.stem for p in package_folder(SCENARIO_PACKAGE).glob("*.toml"))


def bundled_scenario(name: str) -> BundledScenario:
    """The bundled scenario ``name``; an unknown name raises ScenarioError listing the names."""
    names = scenario_names()
    if name not in names:
        raise ScenarioError(name, "", f"not a bundled scenario (bundled: {', '.join(names)})")
    path = package_folder(SCENARIO_PACKAGE) / f"{name}.toml"
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, "", f"not valid TOML: {exc}") from None
    description = data.get("description", "")
    fmu = data.get("plant", {}).get("fmu", "") if isinstance(data.get("plant"), dict) else ""
    return BundledScenario(name, path, description if isinstance(description, str) else "", str(fmu))


def bundled_scenarios() -> list[BundledScenario]:
    """Every bundled scenario, sorted by name.  (No function here is named
    like a data package, fmus, scenarios or studies: importing the package
    sets that attribute.)"""
    return [bundled_scenario(name) for name in scenario_names()]


def looks_like_name(text: str) -> bool:
    """A bare name (no folder, no .toml), as opposed to a path."""
    separators = {os.sep, os.altsep} - {None}
    return bool(text) and not any(s in text for s in separators) and not text.endswith(".toml")


def scenario_path(given) -> pathlib.Path:
    """The file a scenario argument names: an existing file, else the bundled
    scenario of that name.  A missing path or an unknown name raises
    ScenarioError (the names listed)."""
    path = pathlib.Path(given)
    if path.is_file():
        return path
    text, names = str(given), scenario_names()
    if looks_like_name(text):
        if text not in names:
            raise ScenarioError(text, "", f"not a scenario file, nor a bundled scenario (bundled: {', '.join(names)})")
        return bundled_scenario(text).path
    reason = "file not found"
    if path.stem in names:
        reason += f" (the bundled {path.name} is named without a path: {path.stem})"
    raise ScenarioError(text, "", reason)


def copy_scenario(name: str, folder) -> pathlib.Path:
    """Writes the bundled scenario ``name`` to ``folder``/<name>.toml (the
    folder is created) and returns that path; an existing file is not
    overwritten (ScenarioError)."""
    scenario = bundled_scenario(name)
    folder = pathlib.Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ScenarioError(folder, "", "not a folder (scenarios --copy NAME DIR writes DIR/NAME.toml)")
    dest = folder / scenario.path.name
    if dest.exists():
        raise ScenarioError(dest, "", "already exists; not overwritten (remove it or copy into another folder)")
    folder.mkdir(parents=True, exist_ok=True)
    dest.write_text(scenario.path.read_text())
    return dest


def recorded_pareto() -> pathlib.Path | None:
    """bench/pareto.py's recorded Pareto fronts (docs/studies/d_pareto/pareto.md), None when not shipped."""
    path = package_folder(STUDY_PACKAGE) / "d_pareto" / "pareto.md"
    return path if path.is_file() else None
