"""The controller, perturbation and objective parameters users type in
scenario files and with ``--set``.

Angles are typed in degrees, as the dissertation reports them, and converted
once to radians here; everything else is SI.  Nominal gains are the
UNC-Charlotte rig's (output in volts, +-1.65 V = full winch speed 0.05 m/s)
converted to tether speed: 1 V = 0.05 / 1.65 m/s.  Altitude was in cm there.
"""
from __future__ import annotations

import math
from ..specs import ParameterSpec

__all__ = ["CONTROLLER_PARAMETERS", "PERTURBATION_PARAMETERS", "OBJECTIVE_PARAMETERS",
           "FLIGHT_MODES", "defaults_si"]

DEG = math.pi / 180.0
VOLT = 0.05 / 1.65  # m/s of tether speed per rig volt

FLIGHT_MODES = ("stationary", "squarewave", "crosswind")


def _angle(name, default, lo, hi, description):
    return ParameterSpec(name, default, lo, hi, "deg", description, DEG)


CONTROLLER_PARAMETERS = {p.name: p for p in [
    _angle("theta_sp", 10.0, -30.0, 45.0, "Pitch set-point (eq 15)"),
    _angle("phi_sp", 0.0, -45.0, 45.0, "Roll set-point in stationary flight (eq 16)"),
    ParameterSpec("z_sp", 0.45, 0.05, 10.0, "m", "Altitude set-point (eq 14)"),
    ParameterSpec("kp_z", 11.5 * VOLT, 0.0, 10.0, "(m/s)/m", "Altitude proportional gain (rig 0.115 V/cm)"),
    ParameterSpec("kd_z", 0.0, 0.0, 10.0, "(m/s)/(m/s)", "Altitude derivative gain"),
    ParameterSpec("tau_z", 0.866, 1e-3, 100.0, "s", "Altitude lead-filter time constant"),
    ParameterSpec("kp_theta", 4.333 * VOLT, 0.0, 10.0, "(m/s)/rad", "Pitch proportional gain (rig 4.333 V/rad)"),
    ParameterSpec("kd_theta", 0.75 * VOLT, 0.0, 10.0, "(m/s)/(rad/s)", "Pitch derivative gain (rig 0.75)"),
    ParameterSpec("tau_theta", 0.173, 1e-3, 100.0, "s", "Pitch lead-filter time constant"),
    ParameterSpec("kp_phi", 8.666 * VOLT, 0.0, 10.0, "(m/s)/rad", "Roll proportional gain (rig 8.666 V/rad)"),
    ParameterSpec("kd_phi", 2.25 * VOLT, 0.0, 10.0, "(m/s)/(rad/s)", "Roll derivative gain (rig 2.25)"),
    ParameterSpec("tau_phi", 0.130, 1e-3, 100.0, "s", "Roll lead-filter time constant"),
    ParameterSpec("u_sat", 0.05, 1e-4, 10.0, "m/s", "Tether release-speed saturation v_l^sat"),
    _angle("a_sq", 15.0, 0.0, 45.0, "Square-wave roll amplitude (eq 20)"),
    ParameterSpec("T_sq", 7.0, 0.1, 100.0, "s", "Square-wave roll period (eq 20)"),
    _angle("Theta_lim", 15.0, 0.0, 60.0, "Azimuth at which the crosswind controller tacks (Fig 9)"),
    _angle("beta_bar_sp", 2.0, -10.0, 10.0,
           "Sideslip design variable; beta_sp = beta_bar_sp (1 - 2.29 Theta_lim) (eq 91), positive with the nose turned "
           "into the tack"),
    ParameterSpec("v_cw_sp", 0.5, 0.0, 10.0, "m/s", "Crosswind (lateral) velocity target of the motion set-point (Fig 9)"),
    ParameterSpec("k_cw", 3.0, 0.0, 100.0, "rad/(m/s)", "Crosswind controller: roll set-point per lateral-velocity error"),
    _angle("phi_cw_max", 30.0, 0.0, 60.0, "Crosswind controller: roll set-point limit"),
    ParameterSpec("k_beta", 2.0, 0.0, 100.0, "rad/rad", "Rudder gain on the sideslip error"),
    _angle("rudder_max", 25.0, 0.0, 60.0, "Rudder deflection limit"),
]}

PERTURBATION_PARAMETERS = {p.name: p for p in [
    ParameterSpec("v_x_base", 0.606, 0.0, 10.0, "m/s", "Base flow along ground x (eq 26)"),
    ParameterSpec("v_x0", 0.0866, 0.0, 10.0, "m/s", "Streamwise perturbation amplitude (eq 26)"),
    ParameterSpec("v_y0", 0.0650, 0.0, 10.0, "m/s", "Lateral perturbation amplitude (eq 27)"),
    ParameterSpec("v_z0", 0.00866, 0.0, 10.0, "m/s", "Vertical perturbation amplitude (eq 28)"),
    ParameterSpec("amplitude_scale", 1.0, 0.0, 10.0, "1", "Scale on all perturbation amplitudes (0 = steady flow)"),
    ParameterSpec("omega_dist", 2 * math.pi, 0.0, 1000.0, "rad/s", "Perturbation frequency (eqs 26-28)"),
    ParameterSpec("strouhal_diameter", 0.0, 0.0, 10.0, "m",
                  "Cylinder diameter; > 0 sets omega_dist from the Strouhal relation (eq 25)"),
]}

OBJECTIVE_PARAMETERS = {p.name: p for p in [
    ParameterSpec("k1", 1.0, 0.0, 1e6, "1/rad^2", "Weight on the zenith squared (eq 21)"),
    ParameterSpec("k2", 1.0, 0.0, 1e6, "1/rad^2", "Weight on the yaw error squared (eq 21)"),
    ParameterSpec("k3", 1.0, 0.0, 1e6, "1/rad^2", "Weight on the roll error squared (eq 21)"),
]}


def defaults_si(specs) -> dict:
    """Nominal values of a parameter table, in SI units."""
    return {name: spec.to_si(spec.default) for name, spec in specs.items()}
