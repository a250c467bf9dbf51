"""The FMU's log lines reach the plant whose instance wrote them, however
many FMI 2.0 plants (or other fmpy users) the process has."""
import ctypes

import pytest

from codesign.errors import SimulationError

DT = 0.025
WINCHES = ["u_center", "u_stbd", "u_port"]


def slack_failure(plant):
    """The SimulationError of a run whose tether goes slack (the BAT logs why)."""
    plant.reset({"u_max": 5.0})
    with pytest.raises(SimulationError) as info:
        for _ in range(40):
            plant.step(DT, [0.0, 0.0, 0.0])
        for _ in range(160):
            plant.step(DT, [5.0, 5.0, 5.0])
    return info.value


def test_log_lines_reach_their_own_plant_when_another_was_instantiated_later(bat_plant):
    # a cached episode plant, then another plant on the same FMU (another
    # scenario's outputs): fmpy's logging proxy holds one logger per process
    first = bat_plant(WINCHES, ["tension", "z"], instance_name="episode")
    second = bat_plant(WINCHES, ["z"], instance_name="episode")
    second.reset()
    err = slack_failure(first)
    assert err.function == "fmi2DoStep" and err.status == 2
    assert any("slack" in line for line in err.log) and "slack" in err.reason
    assert "logged nothing" not in str(err)
    assert list(second.log) == []
    # and the other way round, the first reset since
    first.reset()
    assert "slack" in slack_failure(second).reason
    assert list(first.log) == []


def test_log_lines_reach_the_plant_after_other_code_took_fmpys_logging_proxy(bat_plant):
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    plant = bat_plant(WINCHES, ["tension"])
    foreign = []
    callbacks = fmi2CallbackFunctions()  # as fmpy.simulate_fmu(..., logger=...) does
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: foreign.append(args[-1]))
    addLoggerProxy(ctypes.byref(callbacks))
    try:
        err = slack_failure(plant)
    finally:
        plant.reset()  # points the proxy back at the plants before `callbacks` goes away
    assert "slack" in err.reason and foreign == []


def test_the_cached_episode_plant_keeps_its_log_after_the_exports_sequence(bat_fmu, bat_plant):
    """The test-order defect of issue 14 in one process: tests/test_export.py's in-process sequence (an
    episode on the process's cached plant, fmpy simulating the same FMU, with and without a logger of its
    own, and an FMI 2.0 plant instantiated after the cached one), then tests/test_episode.py's unstable
    corner on that cached plant.  Before the dispatcher the corner said "(the FMU logged nothing)": its
    messages went to the plant instantiated last."""
    import fmpy

    from codesign.episode import run_episode_on
    from codesign.scenario import load_scenario

    from conftest import REPO

    squarewave = REPO / "scenarios" / "squarewave.toml"
    config = load_scenario(squarewave, assignments=["duration=4", "window_start=1"]).episode_config()
    assert run_episode_on(bat_fmu, config).ok  # the cached plant of every fixed-parameter BAT episode
    fmpy.simulate_fmu(str(bat_fmu), stop_time=0.5, step_size=DT, output=["z"])
    foreign = []
    fmpy.simulate_fmu(str(bat_fmu), stop_time=0.5, step_size=DT, output=["z"],
                      logger=lambda *args: foreign.append(args[-1]))
    later = bat_plant(WINCHES, ["z"], instance_name="episode")  # instantiated after the cached one
    later.reset()
    corner = load_scenario(squarewave, assignments=["x_cm=0.42", "net_buoyancy=0.05", "a_sq=25", "T_sq=15"])
    result = run_episode_on(bat_fmu, corner.episode_config())
    assert result.status == "failed" and "twist" in result.reason, result.reason
    assert "logged nothing" not in result.reason and list(later.log) == []
