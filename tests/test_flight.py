"""Flight-control parts on their own (no FMU): lead filter, square wave,
crosswind logic, perturbation, objectives."""
import math

import control
import numpy as np
import pytest

from codesign.flight import (AttitudeAltitudeController, CrosswindController, FlowPerturbation, LeadFilter,
                             PowerFactor, QualityOfFlight, SquareWaveRoll, strouhal_frequency)
from codesign.flight.controllers import sideslip_setpoint
from codesign.flight.parameters import CONTROLLER_PARAMETERS, PERTURBATION_PARAMETERS, defaults_si


@pytest.mark.parametrize("kp, kd, tau", [(0.2626, 0.0682, 0.13), (0.1313, 0.0227, 0.173), (0.348, 0.0, 0.866)])
def test_discrete_lead_filter_matches_python_control_continuous_response(kp, kd, tau):
    dt = 0.025
    t_fine = np.arange(0.0, 10.0, dt / 50)
    e = lambda t: np.sin(1.3 * t) + 0.5 * np.sin(4.1 * t)  # noqa: E731  (zero at t = 0: both start at rest)
    cont = control.forced_response(LeadFilter(kp, kd, tau, dt).continuous, t_fine, e(t_fine)).outputs
    f = LeadFilter(kp, kd, tau, dt)
    k = np.arange(1, int(10.0 / dt))
    y = np.array([f(e(kk * dt)) for kk in k])
    reference = np.interp(k * dt, t_fine, cont)
    # Tustin is second order: at 40 Hz the error is a small fraction of the signal
    assert np.abs(y - reference).max() < 0.01 * np.abs(reference).max()


def test_lead_filter_dc_gain_and_bad_time_constant():
    f = LeadFilter(2.0, 0.5, 0.1, 0.025)
    for _ in range(400):
        y = f(1.0)
    assert y == pytest.approx(2.0, rel=1e-9)
    with pytest.raises(ValueError, match="tau"):
        LeadFilter(1.0, 0.0, 0.0, 0.025)


def test_mixing_drives_each_error_through_its_own_tether_combination():
    p = defaults_si(CONTROLLER_PARAMETERS)
    c = AttitudeAltitudeController(p, 0.025)
    u_c, u_s, u_p = c(0.5, 0.0, 0.0, 0.45, 0.0, 0.0)   # too low: release all three equally
    assert u_c > 0 and u_s == pytest.approx(u_c) and u_p == pytest.approx(u_c)
    c.reset()
    u_c, u_s, u_p = c(0.45, 0.1, 0.0, 0.45, 0.0, 0.0)  # nose up wanted: centre out, aft pair in
    assert u_c > 0 and u_s < 0 and u_s == pytest.approx(u_p)
    c.reset()
    u_c, u_s, u_p = c(0.45, 0.0, 0.1, 0.45, 0.0, 0.0)  # starboard down wanted: port out, starboard in
    assert u_c == pytest.approx(0.0) and u_p > 0 and u_p == pytest.approx(-u_s)
    c.reset()
    assert max(abs(u) for u in c(10.0, 1.0, 1.0, 0.0, 0.0, 0.0)) == pytest.approx(p["u_sat"])


def test_square_wave_of_eq_20_and_continuous_phase_when_the_period_changes():
    sq = SquareWaveRoll(0.2, 4.0)
    values = [sq(0.025) for _ in range(320)]  # two periods
    assert values[0] == 0.2 and values[79] == 0.2 and values[81] == -0.2 and values[161] == 0.2
    assert sum(v > 0 for v in values) == pytest.approx(160, abs=2)
    for _ in range(10):
        sq(0.025)
    phase = sq.phase
    sq.T_sq = 8.0  # a period change mid-run moves the phase on smoothly
    sq(0.025)
    assert sq.phase - phase == pytest.approx(0.025 / 8.0)


def test_crosswind_controller_tacks_at_the_azimuth_limit_and_applies_eq_91():
    p = defaults_si(CONTROLLER_PARAMETERS)
    p.update(Theta_lim=math.radians(10), beta_bar_sp=math.radians(4))
    assert sideslip_setpoint(p["beta_bar_sp"], p["Theta_lim"]) == pytest.approx(math.radians(4) * (1 - 2.29 * math.radians(10)))
    cw = CrosswindController(p)
    phi_sp, rudder = cw(0.0, 0.0, 0.0)
    # heading for +y: roll starboard down, and a negative rudder turns the nose to starboard, into the tack
    assert phi_sp > 0 and rudder < 0
    assert cw.sideslip_target() == pytest.approx(-sideslip_setpoint(p["beta_bar_sp"], p["Theta_lim"]))
    cw(math.radians(11), 0.3, 0.0)
    assert cw.direction == -1 and cw.sideslip_target() > 0
    phi_sp, rudder = cw(math.radians(5), 0.3, 0.0)
    assert phi_sp == -p["phi_cw_max"] and rudder > 0  # saturated towards -y, nose to port
    cw(math.radians(-11), -0.3, 0.0)
    assert cw.direction == 1


def test_flow_perturbation_of_eqs_26_to_28():
    p = defaults_si(PERTURBATION_PARAMETERS)
    flow = FlowPerturbation(p)
    assert flow(0.0) == pytest.approx((0.606 + 0.0866, 0.0, 0.00866))
    assert flow(0.25) == pytest.approx((0.606, 0.0650, 0.0), abs=1e-12)  # omega = 2 pi: quarter period
    half = FlowPerturbation(dict(p, amplitude_scale=0.5))
    assert half(0.25)[1] == pytest.approx(0.0325)


def test_strouhal_relation_of_eq_25_and_its_validity_range():
    f = strouhal_frequency(0.606, 0.05)
    Re = 0.606 * 0.05 / 1e-6
    assert f == pytest.approx(0.198 * (1 - 19.7 / Re) * 0.606 / 0.05)
    flow = FlowPerturbation(dict(defaults_si(PERTURBATION_PARAMETERS), strouhal_diameter=0.05))
    assert flow.omega == pytest.approx(2 * math.pi * f)
    with pytest.raises(ValueError, match="250 < Re_D"):
        strouhal_frequency(0.606, 1e-4)


def test_objectives_of_eqs_21_and_23():
    q = QualityOfFlight(1.0, 2.0, 3.0)
    assert q(0.1, 0.2, 0.3) == pytest.approx(0.01 + 2 * 0.04 + 3 * 0.09)
    assert q.sense == "min" and PowerFactor().sense == "max"
