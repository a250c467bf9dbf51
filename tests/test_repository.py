"""The repository's promises: README's two commands, CI running the test one."""
import pathlib
import re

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


def test_readme_commands_install_what_a_fresh_machine_lacks():
    for command in readme_commands():
        assert "apt-get install" in command and "libsundials-dev" in command
        assert re.search(r"pip install .*-e '?\.", command)


def test_scenario_documentation_lists_every_parameter():
    from codesign.flight.parameters import CONTROLLER_PARAMETERS, OBJECTIVE_PARAMETERS, PERTURBATION_PARAMETERS

    doc = (REPO / "docs" / "scenarios.md").read_text()
    for specs in (CONTROLLER_PARAMETERS, PERTURBATION_PARAMETERS, OBJECTIVE_PARAMETERS):
        for name in specs:
            assert f"`{name}`" in doc, name
