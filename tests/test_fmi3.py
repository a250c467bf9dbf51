"""The FMI 3.0 co-simulation build of BAT (BAT3.fmu, same sources as the
FMI 2.0 BAT.fmu) and the plant adapter's FMI 3.0 path: validation, equal
trajectories to the FMI 2.0 build, failures, recovery and FMU state."""
import math
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from codesign import fmubuild
from codesign.errors import SimulationError

DT = 0.025
INPUTS = ["u_center", "u_stbd", "u_port", "rudder", "v_wind_x", "v_wind_y", "v_wind_z"]
OUTPUTS = ["x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r", "Theta", "Phi", "Psi",
           "L_t", "l1", "l2", "l3", "tension", "power_factor", "cvode_steps"]


@pytest.fixture(scope="session")
def bat3_fmu():
    return fmubuild.build_fmu("bat3")


def drive(t):
    """Steady flow with a gust, small tether commands and rudder."""
    return [0.002 * math.sin(t), 0.004 * math.sin(1.3 * t), -0.003 * math.cos(0.7 * t),
            0.05 * math.sin(0.5 * t), 0.6 + 0.05 * math.sin(2 * t), 0.06 * math.sin(3 * t), 0.01]


def test_bat3_is_a_valid_fmi3_co_simulation_fmu(bat3_fmu, bat_fmu):
    assert bat3_fmu.name == "BAT3.fmu"
    assert validate_fmu(str(bat3_fmu)) == []
    md3, md2 = read_model_description(str(bat3_fmu)), read_model_description(str(bat_fmu))
    assert md3.fmiVersion == "3.0" and md3.coSimulation is not None and md3.modelExchange is None
    assert md3.coSimulation.modelIdentifier == "BAT" and md3.coSimulation.canGetAndSetFMUstate
    assert md3.guid == md2.guid  # instantiationToken = the FMI 2.0 GUID
    with zipfile.ZipFile(bat3_fmu) as z:
        names = z.namelist()
    assert "binaries/x86_64-linux/BAT.so" in names and "sources/fmi3_bat.c" in names
    # the same variables and value references, all Float64, plus the independent time
    v3 = {v.name: v for v in md3.modelVariables}
    assert v3.pop("time").causality == "independent"
    assert {v.type for v in v3.values()} == {"Float64"}
    assert [(v.name, v.valueReference, v.causality, v.unit, v.min, v.max) for v in v3.values()] == \
        [(v.name, v.valueReference, v.causality, v.unit, v.min, v.max) for v in md2.modelVariables]
    assert {u.variable.name for u in md3.outputs} == {v.name for v in md2.modelVariables if v.causality == "output"}


def test_bat3_build_is_cached_by_source_hash(bat3_fmu, bat_fmu):
    assert fmubuild.build_fmu("bat3") == bat3_fmu
    assert bat3_fmu.stat().st_mtime == fmubuild.build_fmu("bat3").stat().st_mtime
    assert bat3_fmu.parent != bat_fmu.parent


def test_fmi3_and_fmi2_builds_fly_the_same_trajectory(bat3_fmu, bat_fmu, plants):
    p3, p2 = plants(bat3_fmu, INPUTS, OUTPUTS), plants(bat_fmu, INPUTS, OUTPUTS)
    assert p3.fmi_version == 3 and p2.fmi_version == 2
    assert p3.variables["tension"].type == "Float64" and p2.variables["tension"].type == "Real"
    params = {"Theta0": 0.05, "Psi0": -0.03, "phi_p0": 0.02}
    rows3, rows2 = [p3.reset(params).copy()], [p2.reset(params).copy()]
    for k in range(int(round(20.0 / DT))):
        u = drive(k * DT)
        rows3.append(p3.step(DT, u).copy())
        rows2.append(p2.step(DT, u).copy())
    a, b = np.array(rows3), np.array(rows2)
    assert np.ptp(a[:, OUTPUTS.index("y")]) > 0.01 and np.ptp(a[:, OUTPUTS.index("l1")]) > 1e-3  # it moved
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert p3.time == pytest.approx(20.0) and p3.get(["time"])[0] == pytest.approx(20.0)
    assert p3._last_successful_time.value == pytest.approx(20.0) and not p3._terminate_simulation.value


def test_slack_tether_is_a_discard_with_last_successful_time_and_reset_recovers(bat3_fmu, plants):
    plant = plants(bat3_fmu, ["u_center", "u_stbd", "u_port"], ["tension", "z"])
    plant.reset({"u_max": 5.0})
    with pytest.raises(SimulationError) as info:
        for _ in range(40):
            plant.step(DT, [0.0, 0.0, 0.0])
        for _ in range(160):
            plant.step(DT, [5.0, 5.0, 5.0])
    err = info.value
    assert err.function == "fmi3DoStep" and err.status == 2
    assert 40 * DT - 1e-9 <= err.time < 200 * DT
    assert plant.time <= err.time < plant.time + DT  # inside the failed step
    assert "slack" in err.reason and any("[discard]" in line for line in err.log)
    assert plant._terminate_simulation.value is True  # fmi3DoStep's terminateSimulation
    with pytest.raises(SimulationError) as again:
        plant.step(DT)
    assert again.value.status == 3 and "reset or restore" in again.value.reason
    # reset recovers the same instance
    assert plant.reset()[0] > 0
    for _ in range(40):
        y = plant.step(DT, [0.0, 0.0, 0.0])
    assert y[0] > 0 and math.isfinite(y[1])


def test_bad_parameter_is_an_error_at_exit_initialization_naming_it(bat3_fmu, plants):
    plant = plants(bat3_fmu, outputs=["z"])
    with pytest.raises(SimulationError) as info:
        plant.reset({"net_buoyancy": 0.0}, check_ranges=False)  # let the FMU itself judge
    err = info.value
    assert err.function == "fmi3ExitInitializationMode" and err.status == 3
    assert any("net_buoyancy" in line and "[error]" in line for line in err.log)
    assert plant.reset()[0] > 0


def test_fixed_parameter_and_non_finite_input_are_refused(bat3_fmu, plants):
    plant = plants(bat3_fmu, ["rudder"], ["z"])
    plant.reset()
    with pytest.raises(FMICallException):
        plant._fmu.setFloat64([plant.variables["K_A"].value_reference], [2.0])
    assert any("fixed parameter" in line and "fmi3ExitInitializationMode" in line for line in plant.log)
    with pytest.raises(SimulationError) as info:
        plant.step(DT, [float("nan")])
    assert info.value.function == "fmi3SetFloat64" and "rudder" in info.value.reason


def test_state_round_trip_reproduces_outputs_exactly(bat3_fmu, plants):
    plant = plants(bat3_fmu, INPUTS, OUTPUTS)
    plant.reset({"Theta0": 0.05})
    for k in range(80):
        plant.step(DT, drive(k * DT))
    state, t_saved = plant.save_state(), plant.time
    first = np.array([plant.step(DT, drive(t_saved + k * DT)).copy() for k in range(40)])
    plant.restore_state(state)
    plant.time = t_saved
    second = np.array([plant.step(DT, drive(t_saved + k * DT)).copy() for k in range(40)])
    plant.free_state(state)
    assert np.ptp(first[:, OUTPUTS.index("y")]) > 0
    assert np.array_equal(first, second)


def test_serialized_state_restores_in_another_instance(bat3_fmu, plants):
    a = plants(bat3_fmu, outputs=["Phi", "Theta"])
    a.reset({"Theta0": 0.2})
    for _ in range(40):
        a.step(DT)
    blob = a._fmu.serializeFMUState(a._fmu.getFMUState())
    expected = np.array([a.step(DT).copy() for _ in range(10)])
    b = plants(bat3_fmu, outputs=["Phi", "Theta"])
    b.reset()
    b.restore_state(b._fmu.deserializeFMUState(blob))
    b.time = 40 * DT
    np.testing.assert_allclose(np.array([b.step(DT).copy() for _ in range(10)]), expected, rtol=1e-10, atol=1e-12)
    with pytest.raises(FMICallException):
        b._fmu.deserializeFMUState(blob[:-1])
    assert any("byte count" in line for line in b.log)


def test_unsupported_functions_fail_cleanly(bat3_fmu, plants):
    plant = plants(bat3_fmu, outputs=["z"])
    plant.reset()
    fmu = plant._fmu
    with pytest.raises(FMICallException) as info:
        fmu.getInt32([1])
    assert info.value.status == 3 and "no Int32 variables" in plant.log[-1]
    for call in (fmu.enterEventMode, fmu.enterStepMode, fmu.enterConfigurationMode):
        with pytest.raises(FMICallException):
            call()
    with pytest.raises(FMICallException):
        fmu.setFloat64([0], [1.0])  # time is the independent variable
    assert "independent" in plant.log[-1]
    # still usable
    assert plant.step(DT)[0] > 0


def test_wrong_instantiation_token_is_refused(bat3_fmu, tmp_path):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    extract(str(bat3_fmu), str(tmp_path))
    messages = []
    fmu = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(tmp_path),
                    modelIdentifier="BAT", instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    fmu.freeLibrary()
    assert any("instantiation token" in m for m in messages)
