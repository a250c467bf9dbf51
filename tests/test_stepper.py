"""The compiled co-simulation step (codesign.stepper) against the same calls
made one by one through ctypes: the same outputs bit for bit, the same
failures, and a plant that still runs where the library cannot be built."""
import logging
import os
import subprocess
import sys

import numpy as np
import pytest

from codesign import stepper
from codesign.cases.bat import BAT_INPUTS, plant_outputs
from codesign.errors import SimulationError
from codesign.plant import FMUPlant

from conftest import REPO

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402


@pytest.fixture(scope="module")
def osc():
    return build("oscillator")


def fused(plant):
    return plant._fused is not None


def episode(bat_fmu, scenario):
    """A closed-loop episode of a bundled scenario (the flow's derivatives set every step), every step traced."""
    from codesign.episode import run_episode
    from codesign.scenario import load_scenario

    config = load_scenario(REPO / "scenarios" / f"{scenario}.toml", assignments=["duration=40"]).episode_config()
    config.trace_every = 1
    with FMUPlant(bat_fmu, BAT_INPUTS, plant_outputs(("cvode_rhs_evals",))) as plant:
        result = run_episode(plant, config)
        return fused(plant), result


@pytest.mark.parametrize("scenario", ["squarewave", "stationary"])
def test_the_compiled_step_flies_an_episode_bit_for_bit_as_the_calls_one_by_one(bat_fmu, monkeypatch, scenario):
    was_fused, compiled = episode(bat_fmu, scenario)
    monkeypatch.setattr(stepper, "library", lambda: None)
    was_not_fused, one_by_one = episode(bat_fmu, scenario)
    assert was_fused and not was_not_fused
    assert compiled.ok and compiled.trace == one_by_one.trace and compiled.J == one_by_one.J


def failure(plant, inputs, n_steps=200):
    plant.reset({})
    with pytest.raises(SimulationError) as info:
        for _ in range(n_steps):
            plant.step(0.01, inputs)
    err = info.value
    return err.function, err.reason, err.status, err.time, plant.time


@pytest.mark.parametrize("force, function", [
    (float("inf"), "fmi2SetReal"),   # the FMU refuses the input
    (1e300, "outputs"),              # the energy output overflows
    (1e308, "fmi2DoStep"),           # the states overflow inside the step
])
def test_a_failed_call_or_output_is_the_same_error_from_either_path(osc, monkeypatch, force, function):
    with FMUPlant(osc, ["F"], ["x", "v", "energy"]) as plant:
        assert fused(plant)
        compiled = failure(plant, [force])
    monkeypatch.setattr(stepper, "library", lambda: None)
    with FMUPlant(osc, ["F"], ["x", "v", "energy"]) as plant:
        one_by_one = failure(plant, [force])
    assert compiled == one_by_one
    assert compiled[0] == function


def test_a_discarded_step_names_the_last_successful_time_from_either_path(monkeypatch):
    discard = build("discard")
    with FMUPlant(discard, ["u"], ["x"]) as plant:
        assert fused(plant)
        compiled = failure(plant, [0.0], n_steps=2000)
    monkeypatch.setattr(stepper, "library", lambda: None)
    with FMUPlant(discard, ["u"], ["x"]) as plant:
        one_by_one = failure(plant, [0.0], n_steps=2000)
    assert compiled == one_by_one and compiled[0] == "fmi2DoStep" and "discard" in compiled[1]


def test_the_library_is_built_once_into_the_cache_and_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    stepper.library.cache_clear()
    try:
        assert stepper.library() is not None
        built = list(tmp_path.glob("stepper/*/libcodesign_stepper.so"))
        assert len(built) == 1 and not list(tmp_path.glob("stepper/*/.build-*"))
        stamp = built[0].stat().st_mtime_ns
        stepper.library.cache_clear()
        assert stepper.library() is not None and built[0].stat().st_mtime_ns == stamp
    finally:
        stepper.library.cache_clear()


def test_a_damaged_library_in_the_cache_is_built_again(tmp_path):
    env = {**os.environ, "CODESIGN_CACHE": str(tmp_path)}
    load = [sys.executable, "-c", "from codesign import stepper; assert stepper.library() is not None"]
    subprocess.run(load, env=env, check=True)  # a process of its own: this one keeps what it loaded mapped
    built = next(tmp_path.glob("stepper/*/libcodesign_stepper.so"))
    built.unlink()
    built.write_bytes(b"not a shared library")  # a copy cut short, a full disk
    subprocess.run(load, env=env, check=True)
    assert built.read_bytes()[:4] == b"\x7fELF"


@pytest.mark.parametrize("setting", ["no compiler", "a compiler that fails", "switched off"])
def test_without_the_library_plants_step_call_by_call(osc, tmp_path, monkeypatch, caplog, setting):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    if setting == "no compiler":
        monkeypatch.setattr(stepper, "find_compiler", lambda: None)
    elif setting == "a compiler that fails":
        monkeypatch.setattr(stepper, "find_compiler", lambda: "/bin/false")
    else:
        monkeypatch.setenv(stepper.ENABLE_VARIABLE, "0")
    stepper.library.cache_clear()
    try:
        with caplog.at_level(logging.INFO, logger="codesign.stepper"):
            assert stepper.library() is None
        if setting == "a compiler that fails":
            assert "/bin/false failed" in caplog.text and not list(tmp_path.glob("stepper/*/*"))
        with FMUPlant(osc, ["F"], ["x"]) as plant:
            assert not fused(plant)
            plant.reset({})
            assert np.isfinite(plant.step(0.01, [1.0])).all()
    finally:
        stepper.library.cache_clear()
