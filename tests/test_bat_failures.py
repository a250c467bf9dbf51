"""Failure behaviour of the BAT FMU and of the plant adapter around it:
bad parameters, failures during stepping, recovery, FMU state round trip."""
import math
import zipfile

import numpy as np
import pytest

from codesign.errors import FMUError, SimulationError
from codesign.plant import FMUPlant

DT = 0.025


@pytest.mark.parametrize("name, value", [
    ("net_buoyancy", 0.0), ("net_buoyancy", -0.2), ("x_cm", 0.0), ("x_cm", 1.0), ("x_cm", 1.3),
    ("body_length", -0.1), ("l_sep_lat", -0.01), ("L_t0", -0.5), ("tau_winch", 0.0),
])
def test_bad_parameter_is_an_fmi_error_at_initialisation_naming_it(bat_plant, name, value):
    plant = bat_plant(outputs=["z"])
    with pytest.raises(SimulationError) as info:
        plant.reset({name: value}, check_ranges=False)  # let the FMU itself judge
    err = info.value
    assert err.function == "fmi2ExitInitializationMode" and err.status == 3
    assert any(name in line and "[error]" in line for line in err.log)
    # the same instance is fine afterwards
    assert plant.reset()[0] > 0


def test_adapter_checks_declared_ranges_before_the_fmu_sees_them(bat_plant):
    plant = bat_plant(outputs=["z"])
    with pytest.raises(FMUError, match=r"x_cm = 1\.2 is outside its declared range \[0\.01, 0\.99\]"):
        plant.reset({"x_cm": 1.2})
    with pytest.raises(FMUError, match="no variable named 'xcm'"):
        plant.reset({"xcm": 0.5})
    with pytest.raises(FMUError, match="tension .*cannot be set"):
        plant.reset({"tension": 1.0})


def slack_run(plant):
    """After a second of steady flight the winches release far faster than
    the buoyant body can rise: the tether goes slack."""
    plant.reset({"u_max": 5.0})
    for _ in range(40):
        plant.step(DT, [0.0, 0.0, 0.0])
    for _ in range(160):
        plant.step(DT, [5.0, 5.0, 5.0])


def test_slack_tether_discards_the_step_with_last_successful_time(bat_plant):
    plant = bat_plant(["u_center", "u_stbd", "u_port"], ["tension", "z"])
    with pytest.raises(SimulationError) as info:
        slack_run(plant)
    err = info.value
    assert err.function == "fmi2DoStep" and err.status == 2
    assert 40 * DT - 1e-9 <= err.time < 200 * DT
    assert plant.time <= err.time < plant.time + DT  # inside the failed step
    assert "slack" in err.reason
    # the FMU says it cannot go on, and refuses another step
    assert plant._fmu.getBooleanStatus(3) is True
    with pytest.raises(SimulationError):
        plant.step(DT)
    # reset recovers the same instance; a fresh instance works as well
    assert plant.reset()[0] > 0 and math.isfinite(plant.step(DT, [0, 0, 0])[0])


def test_a_fresh_instance_works_after_a_failure(bat_plant):
    with pytest.raises(SimulationError):
        slack_run(bat_plant(["u_center", "u_stbd", "u_port"], ["tension"]))
    plant = bat_plant(outputs=["tension"])
    plant.reset()
    for _ in range(40):
        y = plant.step(DT)
    assert y[0] > 0


def test_non_finite_input_is_refused(bat_plant):
    plant = bat_plant(["rudder"], ["z"])
    plant.reset()
    with pytest.raises(SimulationError) as info:
        plant.step(DT, [float("nan")])
    assert info.value.function == "fmi2SetReal" and "rudder" in info.value.reason


def test_fixed_parameter_cannot_change_between_steps(bat_plant):
    plant = bat_plant(outputs=["z"])
    plant.reset()
    with pytest.raises(Exception):
        plant._fmu.setReal([plant.variables["K_A"].value_reference], [2.0])
    assert any("fixed parameter" in line for line in plant.log)


def test_state_round_trip_reproduces_outputs_exactly(bat_plant):
    inputs = ["u_center", "u_stbd", "u_port", "rudder", "v_wind_y"]
    plant = bat_plant(inputs, ["x", "y", "z", "phi", "theta", "psi", "tension", "power_factor"])
    plant.reset({"Theta0": 0.1})

    def drive(k):
        t = k * DT
        return [0.003 * math.sin(t), -0.003 * math.sin(t), 0.002, 0.05 * math.cos(t), 0.03 * math.sin(2 * t)]

    for k in range(80):
        plant.step(DT, drive(k))
    state, t_saved = plant.save_state(), plant.time
    first = np.array([plant.step(DT, drive(80 + k)).copy() for k in range(40)])
    plant.restore_state(state)
    plant.time = t_saved
    second = np.array([plant.step(DT, drive(80 + k)).copy() for k in range(40)])
    plant.free_state(state)
    assert np.ptp(first[:, 1]) > 0  # it moved
    assert np.array_equal(first, second)


def test_serialized_state_restores_in_another_instance(bat_plant):
    a = bat_plant(outputs=["Phi", "Theta"])
    a.reset({"Theta0": 0.2})
    for _ in range(40):
        a.step(DT)
    fmu = a._fmu
    blob = fmu.serializeFMUstate(fmu.getFMUstate())
    expected = np.array([a.step(DT).copy() for _ in range(10)])
    b = bat_plant(outputs=["Phi", "Theta"])
    b.reset()
    b._fmu.setFMUstate(b._fmu.deSerializeFMUstate(blob))
    b.time = 40 * DT
    # another instance's solver need not round alike: equal to integration noise
    np.testing.assert_allclose(np.array([b.step(DT).copy() for _ in range(10)]), expected, rtol=1e-10, atol=1e-12)


def test_missing_and_foreign_fmus_are_named(tmp_path):
    with pytest.raises(FMUError, match="FMU not found"):
        FMUPlant(tmp_path / "nope.fmu")
    junk = tmp_path / "junk.fmu"
    junk.write_text("not a zip")
    with pytest.raises(FMUError, match="not a zip archive"):
        FMUPlant(junk)
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(FMUError, match="not a readable FMU"):
        FMUPlant(empty)


def test_missing_binary_for_this_platform_is_reported(bat_fmu, tmp_path):
    stripped = tmp_path / "nobinary.fmu"
    with zipfile.ZipFile(bat_fmu) as src, zipfile.ZipFile(stripped, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    with pytest.raises(FMUError, match="no binary for this platform"):
        FMUPlant(stripped)


def test_unknown_or_miscast_variables_are_named(bat_fmu):
    with pytest.raises(FMUError, match="no variable named 'u_centre'"):
        FMUPlant(bat_fmu, inputs=["u_centre"])
    with pytest.raises(FMUError, match="tension has causality 'output'"):
        FMUPlant(bat_fmu, inputs=["tension"])
