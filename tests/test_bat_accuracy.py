"""The BAT FMU's default integration (rtol 1e-4; atol 3e-5 rad on the angles,
atol / 10 ms on the rates; docs/bat_model.md, Integration) against a
reference at rtol 1e-10: 300 s closed-loop square-wave and stationary
episodes stay within the bounds stated there, and J and the power factor
move by less than 0.2 %."""
import pathlib

import numpy as np
import pytest

from codesign.cases.bat import BAT_INPUTS, plant_outputs
from codesign.episode import run_episode
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario

SCENARIOS = pathlib.Path(__file__).resolve().parent.parent / "scenarios"
REFERENCE = {"rtol": 1e-10, "atol": 1e-12}
# largest deviation from the reference over the whole trace (docs/bat_model.md)
BOUNDS = {"phi": 1e-3, "theta": 1e-3, "psi": 1e-3, "Theta": 1e-3, "Phi": 1e-3,  # rad
          "x": 5e-4, "y": 5e-4, "z": 5e-4,                                       # m
          "tension": 2e-3}                                                       # N
RELATIVE = 2e-3  # J and the window-mean power factor


def closed_loop(scenario, solver):
    sc = load_scenario(SCENARIOS / f"{scenario}.toml", assignments=["duration=300"])
    config = sc.episode_config()
    config.trace_every = 1
    config.plant = {**config.plant, **solver}
    with FMUPlant(sc.fmu_path(), BAT_INPUTS, plant_outputs(("tension", "x", "y", "cvode_rhs_evals"))) as plant:
        result = run_episode(plant, config)
    assert result.ok, result.reason
    return result, np.array(result.trace)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["squarewave", "stationary"])
def test_default_tolerances_follow_the_rtol_1e_10_reference_over_300_s(scenario):
    ref, ref_trace = closed_loop(scenario, REFERENCE)
    new, new_trace = closed_loop(scenario, {})
    names = list(new.trace_names)
    assert ref_trace.shape == new_trace.shape
    for name, bound in BOUNDS.items():
        i = names.index(name)
        assert np.max(np.abs(new_trace[:, i] - ref_trace[:, i])) < bound, name
    assert abs(new.J / ref.J - 1.0) < RELATIVE
    assert abs(new.means["power_factor_mean"] / ref.means["power_factor_mean"] - 1.0) < RELATIVE
    # the reference really is the finer integration: it spends more right-hand sides per step
    i_rhs = names.index("cvode_rhs_evals")
    assert np.mean(ref_trace[1:, i_rhs]) > 3 * np.mean(new_trace[1:, i_rhs])
