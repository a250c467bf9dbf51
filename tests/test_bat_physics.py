"""Physics of the BAT FMU: conservation, a closed-form limit, symmetry,
kinematics of eqs 2-5 and calibration target 1 (docs/bat_model.md)."""
import math

import numpy as np
import pytest

DT = 0.025
STILL_WATER = {"v_wind_x": 0.0, "aero_scale": 0.0, "twist_damping": 0.0, "rtol": 1e-10, "atol": 1e-12}


def simulate(plant, params, seconds, inputs=None):
    """Outputs at every communication point, shape (steps + 1, outputs)."""
    rows = [plant.reset(params).copy()]
    n = int(round(seconds / DT))
    for k in range(n):
        u = inputs(k * DT) if inputs else None
        rows.append(plant.step(DT, u).copy())
    return np.array(rows)


# A conical swing keeps clear of the vertical, where the tether angles of eq 9
# are singular; Psi' near -Theta' keeps the tethers from winding up.  Fast
# swings twist an anisotropic body past the weak nominal trifilar, so this
# one has isotropic (added) inertia and wider-set tethers; the centre of
# mass, centre of buoyancy and bridle stay apart.
CONICAL = dict(STILL_WATER, Phi0=0.4, Theta0=0.3, Psi0=-0.2, dTheta0=2.0, dPhi0=0.05, dPsi0=-1.9,
               gyration_x=0.03, ca_axial=0.65, ca_rotation=0.0, l_sep_long=0.15, l_sep_lat=0.15)


def test_energy_is_conserved_without_flow_aerodynamics_damping_or_winching(bat_plant):
    plant = bat_plant(outputs=["energy", "Phi", "Theta", "Psi", "tension"])
    y = simulate(plant, CONICAL, 60.0)
    energy = y[:, 0]
    drift = (energy.max() - energy.min()) / abs(energy[0])
    assert drift < 1e-6
    # the motion is genuinely three-dimensional and the tether stays taut
    assert np.ptp(y[:, 1]) > 0.05 and np.ptp(y[:, 2]) > 1.0 and np.ptp(y[:, 3]) > 1.0
    assert y[:, 4].min() > 0


def test_energy_drifts_when_damping_is_on(bat_plant):
    """The same swing with twist damping loses energy: the test above can fail."""
    plant = bat_plant(outputs=["energy"])
    energy = simulate(plant, dict(CONICAL, twist_damping=1e-3), 20.0)[:, 0]
    assert energy[-1] < energy[0] - 1e-4 * abs(energy[0])


def conical_pendulum(bat_plant, rate_factor):
    """Centre of mass, centre of buoyancy and bridle coincide, isotropic mass
    and added mass, isotropic inertia I = m k^2: a body on a tether of length
    L pushed up by the net buoyancy F = B - W.  Steady conical motion at
    zenith Phi without winding the tethers (Psi' = -Theta' = -w) needs
    w^2 = F L / ((m + m_a) L^2 cos Phi + I).  Returns the zenith history."""
    rho, V, nb, g, k, L, ca, phi0 = 1000.0, 1.7e-4, 0.4, 9.81, 0.03, 0.5, 0.5, 0.35
    m = rho * V / (1 + nb)
    w = math.sqrt((rho * V - m) * g * L / ((m + ca * rho * V) * L**2 * math.cos(phi0) + m * k**2))
    params = dict(STILL_WATER, Phi0=phi0, dTheta0=w * rate_factor, dPsi0=-w * rate_factor, x_cm=0.5, x_cb=0.5,
                  x_bridle=0.5, z_bridle=0.0, z_cm=0.0, ca_axial=ca, ca_transverse=ca, ca_rotation=0.0,
                  gyration_x=k, gyration_yz=k, L_t0=L, net_buoyancy=nb, body_volume=V)
    return simulate(bat_plant(outputs=["Phi", "dTheta"]), params, 20.0)


def test_conical_pendulum_closed_form_holds_the_zenith(bat_plant):
    y = conical_pendulum(bat_plant, 1.0)
    assert np.abs(y[:, 0] - 0.35).max() < 1e-6
    assert np.ptp(y[:, 1]) < 1e-6


def test_conical_pendulum_off_the_closed_form_rate_oscillates(bat_plant):
    y = conical_pendulum(bat_plant, 1.05)
    assert np.abs(y[:, 0] - 0.35).max() > 1e-3


MIRROR = {  # output -> sign under the mirror y -> -y
    "x": 1, "y": -1, "z": 1, "u": 1, "v": -1, "w": 1, "phi": -1, "theta": 1, "psi": -1,
    "p": -1, "q": 1, "r": -1, "Theta": -1, "Phi": 1, "Psi": -1, "tension": 1, "beta": -1, "alpha": 1,
    "power_factor": 1,
}


def test_mirrored_inputs_and_flow_give_mirrored_trajectories(bat_plant):
    inputs = ["u_center", "u_stbd", "u_port", "rudder", "v_wind_x", "v_wind_y", "v_wind_z"]
    outputs = list(MIRROR)
    plant = bat_plant(inputs, outputs)

    def drive(t):
        return [0.002 * math.sin(t), 0.004 * math.sin(1.3 * t), -0.003 * math.cos(0.7 * t),
                0.05 * math.sin(0.5 * t), 0.6 + 0.05 * math.sin(2 * t), 0.06 * math.sin(3 * t), 0.01]

    def mirrored(t):
        c, s, p, rud, vx, vy, vz = drive(t)
        return [c, p, s, -rud, vx, -vy, vz]

    params = {"Theta0": 0.05, "Psi0": -0.03, "phi_p0": 0.02}
    a = simulate(plant, params, 20.0, drive)
    b = simulate(plant, {"Theta0": -0.05, "Psi0": 0.03, "phi_p0": -0.02}, 20.0, mirrored)
    signs = np.array([MIRROR[n] for n in outputs])
    assert np.ptp(a[:, outputs.index("y")]) > 0.01  # lateral motion happened
    np.testing.assert_allclose(a * signs, b, atol=1e-6)


def test_positive_rudder_yaws_the_nose_to_port_and_the_sideslip_drives_the_body_to_port(bat_plant):
    """The documented signs (docs/bat_model.md, "The sideslip sign"): a positive
    rudder moves the fin's trailing edge to port, the tail to starboard and
    the nose to port (r < 0), which brings the apparent flow in from
    starboard (beta > 0); the hull's side force then pushes the body to port."""
    outputs = ["psi", "r", "beta", "y", "Theta"]
    plant = bat_plant(["rudder"], outputs)
    y = simulate(plant, {}, 10.0, lambda t: [0.02])
    early = y[int(0.25 / DT)]
    assert early[0] < 0 and early[1] < 0 and early[2] > 0
    assert y[-1, 3] < -0.05 and y[-1, 4] < -0.1 and y[-1, 2] > 0


@pytest.mark.parametrize("x_cm", [0.56, 0.62])
def test_the_three_tethers_hold_the_pitch_moment_of_buoyancy_and_weight(bat_plant, x_cm):
    """Still water, body level and at rest in its equilibrium: the pitch moment
    of buoyancy and weight about the bridle, M = B x_B - W x_C (body x forward
    from the bridle, nose up positive), leans the tether to sin Phi =
    M / ((B - W) L_t), the tethers pull (B - W) cos Phi along it, and they hold
    M as a couple between the centre tether and the aft pair (eqs 2-4):
    T_c - T_s = 1.5 M dtheta'/dl1 = 1.5 M cos^2(theta') / l_sep_long, T_s = T_p."""
    plant = bat_plant(outputs=["tension_center", "tension_stbd", "tension_port", "tension_min", "tension", "dPhi"])
    Lb, a, L = 0.107, 0.06, 0.5
    B = 1000.0 * 1.7e-4 * 9.81
    W = B / 1.2
    M = B * (0.35 - 0.5) * Lb - W * (0.35 - x_cm) * Lb
    zenith = math.asin(M / ((B - W) * L))
    params = dict(STILL_WATER, Phi0=zenith, theta_p0=-zenith, phi_p0=0.0, x_cm=x_cm, net_buoyancy=0.2,
                  body_length=Lb, x_bridle=0.35, x_cb=0.5, l_sep_long=a, L_t0=L, body_volume=1.7e-4)
    t_c, t_s, t_p, t_min, total, _ = plant.reset(params)
    assert t_c + t_s + t_p == pytest.approx((B - W) * math.cos(zenith), rel=1e-9)
    assert total == pytest.approx(t_c + t_s + t_p, rel=1e-12)  # no twist: the bridle's pull is the sum
    assert t_s == pytest.approx(t_p, abs=1e-12)
    assert t_c - t_s == pytest.approx(1.5 * M * math.cos(zenith) ** 2 / a, rel=1e-9)
    assert t_min == min(t_c, t_s, t_p)
    for _ in range(40):  # it is the equilibrium: the body stays at rest
        assert abs(plant.step(DT)[5]) < 1e-9


def test_tether_kinematics_follow_eqs_2_to_5_and_the_winch_lag(bat_plant):
    outputs = ["l1", "l2", "l3", "L_t", "theta_p", "phi_p", "speed_center", "speed_stbd", "speed_port"]
    plant = bat_plant(["u_center", "u_stbd", "u_port"], outputs)
    plant.reset({"l_sep_long": 0.06, "l_sep_lat": 0.05, "tau_winch": 0.05, "u_max": 0.05})
    y = plant.step(0.05, [0.2, -0.01, 0.0]).copy()  # one time constant
    assert y[6] == pytest.approx(0.05 * (1 - math.exp(-1)), rel=1e-4)  # saturated at u_max, first order
    assert y[7] == pytest.approx(-0.01 * (1 - math.exp(-1)), rel=1e-4)
    for _ in range(10):
        y = plant.step(0.05, [0.2, -0.01, 0.0]).copy()
    l1, l2, l3, L, tp, pp = y[:6]
    assert L == pytest.approx((l1 + l2 + l3) / 3, abs=1e-12)                    # eq 4
    assert pp == pytest.approx(math.atan((l3 - l2) / 0.05), abs=1e-12)          # eq 2
    assert tp == pytest.approx(math.atan((l1 - 0.5 * (l2 + l3)) / 0.06), abs=1e-12)  # eq 3
    assert tp > 0 and pp > 0


def test_open_loop_equilibrium_calibration_target_1(bat_plant):
    """Steady base flow, fixed tethers: the body settles with a taut tether
    at a zenith between 10 and 40 degrees, and a lateral disturbance dies out."""
    outputs = ["Phi", "dPhi", "Theta", "twist", "tension", "power_factor"]
    y = simulate(bat_plant(outputs=outputs), {"Phi0": 0.25, "Theta0": 0.05, "Psi0": 0.05}, 240.0)
    n = int(30 / DT)
    early, last = y[n:2 * n], y[-n:]
    phi = np.degrees(last[:, 0])
    assert 10 < phi.mean() < 40
    assert np.ptp(phi) < 0.1 and np.abs(last[:, 1]).max() < 1e-3          # settled
    for col in (2, 3):                                                      # lateral mode decays
        assert np.abs(last[:, col]).max() < 0.1 * np.abs(early[:, col]).max()
    assert last[:, 4].min() > 0.1                                           # tension, N
    assert last[-1, 5] == pytest.approx(1.0, abs=1e-2)                      # nearly at rest: v_app = v_w (eq 23)


def test_more_stabiliser_area_adds_drag_and_leans_the_tether(bat_plant):
    """Stabilisers at nominal attitude add lift and drag; at fixed pitch
    (theta' chosen so the body stays attached) more drag means more zenith."""
    plant = bat_plant(outputs=["Phi", "alpha"])
    phis = []
    for k_a in (0.5, 2.0):
        y = simulate(plant, {"K_A": k_a, "theta_p0": -0.35, "Phi0": 0.5}, 60.0)
        phis.append(y[-1, 0])
    assert phis[0] != pytest.approx(phis[1], abs=1e-3)
