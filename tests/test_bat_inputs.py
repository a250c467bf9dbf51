"""The BAT FMU's inputs over a communication step: held, or interpolated from
the time derivatives a master gives (fmi2SetRealInputDerivatives,
canInterpolateInputs; docs/bat_model.md, Integration), and a BAT episode
giving the flow's derivatives of eqs 26-28."""
import numpy as np
import pytest
from fmpy import read_model_description

from codesign import fmubuild
from codesign.cases.bat import BAT_INPUTS, plant_outputs
from codesign.episode import run_episode
from codesign.errors import SimulationError
from codesign.flight import FlowPerturbation
from codesign.scenario import load_scenario

from conftest import REPO

DT = 0.025
STATE = ("Theta", "Phi", "Psi", "dTheta", "dPhi", "dPsi", "tension")


def fly(plant, seconds, dt, flow=None, derivatives=None):
    """Steps a plant whose inputs are the three flow components; ``flow``
    (t -> value) is written before every step, ``derivatives`` once at t = 0
    (tight tolerances: the integration error stays below what is compared)."""
    plant.reset({"atol": 1e-12}, check_ranges=False)
    if derivatives is not None:
        plant.input_derivatives(("v_wind_x", "v_wind_y", "v_wind_z"), 2)(derivatives)
    y = None
    for k in range(int(round(seconds / dt))):
        y = plant.step(dt, None if flow is None else flow(k * dt))
    return np.array(y, dtype=float)


def test_the_fmu_declares_that_it_interpolates_inputs(bat_fmu):
    assert read_model_description(str(bat_fmu)).coSimulation.canInterpolateInputs


def test_an_interpolated_input_follows_its_polynomial_from_the_time_it_was_set(bat_plant):
    plant = bat_plant(("v_wind_x",), ("v_wind_x",))
    plant.reset({})
    plant.step(DT, [0.6])
    plant.input_derivatives(("v_wind_x",), 2)([0.1, 0.2])
    for _ in range(20):  # 0.5 s without writing the value again
        y = plant.step(DT, None)
    assert y[0] == pytest.approx(0.6 + 0.1 * 0.5 + 0.5 * 0.2 * 0.5 ** 2, abs=1e-12)
    y = plant.step(DT, [0.5])  # a written value starts the polynomial again; the derivatives hold
    assert y[0] == pytest.approx(0.5 + 0.1 * DT + 0.5 * 0.2 * DT ** 2, abs=1e-12)


def test_a_flow_ramp_given_by_its_derivative_is_the_limit_of_ever_finer_held_steps(bat_plant):
    """u(t) = u0 + a t: the interpolating FMU at 25 ms steps against held
    values at the midpoints of 0.5 ms and 25 ms steps."""
    u0, slope = np.array([0.606, 0.0, 0.0]), np.array([0.2, 0.15, 0.02])
    plant = bat_plant(("v_wind_x", "v_wind_y", "v_wind_z"), STATE, tolerance=1e-10)
    ramp = fly(plant, 1.0, DT, derivatives=np.ravel([slope, [0, 0, 0]], order="F"))  # u0: the start values
    fine = fly(plant, 1.0, 0.0005, flow=lambda t: u0 + slope * (t + 0.00025))
    coarse = fly(plant, 1.0, DT, flow=lambda t: u0 + slope * t)  # a zero-order hold of the ramp
    error_ramp, error_coarse = np.abs(ramp - fine), np.abs(coarse - fine)
    assert np.max(error_ramp[:6]) < 1e-5 and error_ramp[6] < 1e-3  # measured 3e-6 (dPsi), 1.1e-4 N
    assert np.max(error_coarse[:6]) > 100 * np.max(error_ramp[:6])  # measured 8.7e-3 (Psi)


def test_winch_command_derivatives_are_ignored_with_a_warning(bat_plant):
    held = bat_plant(("u_center",), STATE)
    held.reset({})
    for _ in range(40):
        expected = held.step(DT, [0.01]).copy()
    plant = bat_plant(("u_center",), STATE)
    plant.reset({})
    plant.input_derivatives(("u_center",), 1)([0.5])  # fmi2Warning: the call goes through
    assert any("[warning]" in line and "u_center is held over each step" in line for line in plant.log)
    for _ in range(40):
        y = plant.step(DT, [0.01])
    assert np.array_equal(y, expected)


@pytest.mark.parametrize("names, order, message", [
    (("v_wind_x",), 3, "derivative order 3"),
    (("v_wind_x", "rudder"), 3, "derivative order 3"),
])
def test_an_unsupported_derivative_order_is_an_error_naming_it(bat_plant, names, order, message):
    plant = bat_plant(names, ("z",))
    plant.reset({})
    set_derivatives = plant.input_derivatives(names, order)
    with pytest.raises(SimulationError, match=message):
        set_derivatives([0.1] * (len(names) * order))


def test_a_derivative_that_is_not_finite_is_refused(bat_plant):
    plant = bat_plant(("v_wind_x",), ("z",))
    plant.reset({})
    with pytest.raises(SimulationError, match="derivative of v_wind_x = nan is not finite"):
        plant.input_derivatives(("v_wind_x",), 1)([float("nan")])


def test_a_restored_state_continues_the_same_interpolation(bat_fmu):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(bat_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(bat_fmu)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="restore")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setRealInputDerivatives([vr["v_wind_x"], vr["v_wind_y"]], [1, 2], [0.3, -0.4])
    t = 0.0
    for _ in range(10):
        fmu.doStep(t, DT)
        t += DT
    out = [vr[n] for n in ("Theta", "Phi", "Psi", "dPsi", "v_wind_x", "v_wind_y")]
    state = fmu.serializeFMUstate(fmu.getFMUstate())

    def run_on(t):
        for _ in range(10):
            fmu.doStep(t, DT)
            t += DT
        return fmu.getReal(out)

    first = run_on(t)
    fmu.setFMUstate(fmu.deSerializeFMUstate(state))
    assert run_on(t) == first
    assert first[4] == pytest.approx(0.606 + 0.3 * 20 * DT, abs=1e-12)
    fmu.terminate()
    fmu.freeInstance()


def test_fmi3_has_no_input_derivatives_so_its_inputs_are_held(plants):
    plant = plants(fmubuild.build_fmu("bat3"), ("v_wind_x",), ("z",))
    assert plant.input_derivatives(("v_wind_x",)) is None


class HeldInputs:
    """A plant that offers no input derivatives: the episode holds the flow over each step."""

    def __init__(self, plant):
        self.plant, self.output_names = plant, plant.output_names

    def reset(self, parameters=None):
        return self.plant.reset(parameters)

    def step(self, dt, u):
        return self.plant.step(dt, u)


def test_a_bat_episode_gives_the_fmu_the_flow_of_eqs_26_28_between_samples(bat_plant):
    config = load_scenario(REPO / "scenarios" / "squarewave.toml", assignments=["duration=60"]).episode_config()
    config.trace_every = 0
    plant = bat_plant(BAT_INPUTS, plant_outputs(("v_wind_x", "v_wind_y")))
    interpolated = run_episode(plant, config)
    i = plant.output_names.index("v_wind_x")
    flow = FlowPerturbation(config.control.perturbation)
    t_end = plant.time
    # the flow the FMU saw at the end of the last step is eqs 26-28 there, not the sample of its start
    assert plant.read()[i] == pytest.approx(flow(t_end)[0], abs=1e-4)
    assert abs(flow(t_end)[0] - flow(t_end - config.dt)[0]) > 1e-3
    held = run_episode(HeldInputs(plant), config)
    assert plant.read()[i] == pytest.approx(flow(t_end - config.dt)[0], abs=1e-12)
    assert interpolated.ok and held.ok
    assert interpolated.J == pytest.approx(held.J, rel=2e-3)
    assert interpolated.J != held.J
