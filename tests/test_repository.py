"""The repository's promises: README's two commands, CI running the test one."""
import pathlib
import re
import shlex
import tomllib

REPO = pathlib.Path(__file__).resolve().parent.parent


def readme_commands():
    text = (REPO / "README.md").read_text()
    section = text.split("## Set-up and the two commands", 1)[1].split("\n## ", 1)[0]
    return [line.strip() for line in section.splitlines() if line.startswith("    ")]


def test_readme_gives_exactly_two_commands_and_ci_runs_the_test_one():
    commands = readme_commands()
    assert len(commands) == 2
    main, tests = commands
    assert "codesign " in main and "pytest" in tests
    ci = (REPO / ".ci" / "run").read_text()
    assert tests in ci.splitlines()


#: what names codesign to pip: the checkout (``.``, ``-e .``, ``'.[test]'``) or a wheel of it
#: (``codesign-0.1.0-py3-none-any.whl``, ``dist/*.whl``), with its extras in brackets
PROJECT = re.compile(r"^(?:\.|(?:.*/)?(?:codesign-[^/]*|\*)\.whl)(?:\[(?P<extras>[\w,-]*)\])?$")


def installed_extras(command):
    """The extras of every pip install of codesign in a shell command (None if it installs none)."""
    found = None
    for step in command.split("&&"):
        words = shlex.split(step)
        starts = [i + 1 for i, w in enumerate(words[1:], 1)
                  if w == "install" and pathlib.PurePath(words[i - 1]).name in ("pip", "pip3")]
        for word in words[starts[0]:] if starts else ():
            match = PROJECT.match(word)
            if match:
                found = (found or set()) | set(filter(None, (match["extras"] or "").split(",")))
    return found


def test_installed_extras_reads_the_checkout_and_wheel_forms():
    assert installed_extras(".venv/bin/pip install -q -e . && x") == set()
    assert installed_extras(".venv/bin/pip install -q '.[test,derive]'") == {"test", "derive"}
    assert installed_extras("pip install dist/codesign-0.1.0-py3-none-any.whl[test]") == {"test"}
    assert installed_extras("python3 -m pip install -q 'codesign-0.1.0-py3-none-any.whl'") == set()
    assert installed_extras("pip install -q numpy && pytest") is None


def test_readme_commands_install_what_a_fresh_machine_lacks():
    """Each command installs SUNDIALS and codesign (from the checkout or a wheel, either way) into a fresh
    venv; the test one with extras that exist and bring pytest, and it runs the whole suite."""
    optional = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    main, tests = readme_commands()
    for command in (main, tests):
        assert "apt-get install" in command and "libsundials-dev" in command
        assert " -m venv " in command and installed_extras(command) is not None, command
    extras = installed_extras(tests)
    assert extras <= set(optional), extras - set(optional)
    assert any(r.startswith("pytest") for e in extras for r in optional[e]), extras
    run, test = (shlex.split(command.split("&&")[-1]) for command in (main, tests))
    assert pathlib.PurePath(run[0]).name == "codesign" and run[1] == "run", run
    assert "pytest" in test and not {"-m", "-k"} & set(test[test.index("pytest"):]), test  # CI runs every test


def test_scenario_documentation_lists_every_parameter():
    from codesign.flight.parameters import CONTROLLER_PARAMETERS, OBJECTIVE_PARAMETERS, PERTURBATION_PARAMETERS

    doc = (REPO / "docs" / "scenarios.md").read_text()
    for specs in (CONTROLLER_PARAMETERS, PERTURBATION_PARAMETERS, OBJECTIVE_PARAMETERS):
        for name in specs:
            assert f"`{name}`" in doc, name
