"""BAT flight controllers (dissertation section 2.3).

All take SI parameter dicts (see :mod:`codesign.flight.parameters`) and are
stepped once per sample with plain float arithmetic.
"""
from __future__ import annotations


from .lead import LeadFilter

__all__ = ["AttitudeAltitudeController", "SquareWaveRoll", "CrosswindController", "FlightController",
           "sideslip_setpoint"]


def _clip(x, limit):
    return limit if x > limit else (-limit if x < -limit else x)


class AttitudeAltitudeController:
    """Three lead filters (eqs 14-16) and the tether-speed mixing (eqs 17-19).

    The mixing is that of eqs 17-19 for the upright model, the mirror image
    of the inverted rig (docs/bat_model.md): pitch and roll enter with the
    opposite sign,

        u_center = u_z + u_theta,  u_stbd = u_z - u_theta - u_phi,
        u_port   = u_z - u_theta + u_phi,

    each saturated at +-u_sat.
    """

    def __init__(self, params: dict, dt: float):
        p = params
        self.z_filter = LeadFilter(p["kp_z"], p["kd_z"], p["tau_z"], dt)
        self.theta_filter = LeadFilter(p["kp_theta"], p["kd_theta"], p["tau_theta"], dt)
        self.phi_filter = LeadFilter(p["kp_phi"], p["kd_phi"], p["tau_phi"], dt)
        self.u_sat = p["u_sat"]

    def reset(self):
        for f in (self.z_filter, self.theta_filter, self.phi_filter):
            f.reset()

    def __call__(self, z_sp, theta_sp, phi_sp, z, theta, phi):
        """Commanded tether release speeds (u_center, u_stbd, u_port), m/s."""
        u_z = self.z_filter(z_sp - z)                    # eq 14
        u_theta = self.theta_filter(theta_sp - theta)    # eq 15
        u_phi = self.phi_filter(phi_sp - phi)            # eq 16
        s = self.u_sat
        return (_clip(u_z + u_theta, s),                 # eq 17 (upright)
                _clip(u_z - u_theta - u_phi, s),         # eq 18
                _clip(u_z - u_theta + u_phi, s))         # eq 19


class SquareWaveRoll:
    """Square-wave roll set-point of eq 20.

    The phase is the integral of 1/T_sq, so amplitude and period may change
    during a run without a jump in phase: phi_sp = +a_sq while the phase is
    in [0, 0.5], -a_sq in (0.5, 1), and the phase wraps at 1.
    """

    def __init__(self, a_sq: float, T_sq: float):
        self.a_sq, self.T_sq = a_sq, T_sq
        self.phase = 0.0

    def reset(self):
        self.phase = 0.0

    def __call__(self, dt: float) -> float:
        value = self.a_sq if self.phase <= 0.5 else -self.a_sq
        self.phase += dt / self.T_sq
        if self.phase >= 1.0:
            self.phase -= 1.0
        return value


def sideslip_setpoint(beta_bar_sp: float, Theta_lim: float) -> float:
    """Eq 91, radians in and out: beta_sp = beta_bar_sp (1 - 2.29 Theta_lim)."""
    return beta_bar_sp * (1.0 - 2.29 * Theta_lim)


class CrosswindController:
    """Simulation crosswind controller of Fig 9.

    Motion set-point: the tack direction reverses when the azimuth passes
    +-Theta_lim, and the lateral-velocity target is direction * v_cw_sp
    (direction +1: towards ground +y, starboard).  Crosswind controller: roll
    set-point proportional to the lateral-velocity error, limited to
    +-phi_cw_max, to the lower-level roll loop.  Rudder: proportional on the
    error to the sideslip target -direction * beta_sp, beta_sp from eq 91,
    limited to +-rudder_max.

    beta is the plant's aerospace sideslip (positive: the apparent flow comes
    from starboard), and a positive rudder raises it (docs/bat_model.md).  A
    positive beta_sp turns the nose into the tack by beta_sp from the apparent
    flow, so the flow meets the hull from the side the body moves away from
    and the hull's side force points along the motion: the sideslip "that
    keeps apparent wind on the correct side of the BAT" (section 2.3.2.1),
    which eq 91's range [0, 5] deg takes as positive.
    """

    def __init__(self, params: dict):
        p = params
        self.Theta_lim = p["Theta_lim"]
        self.beta_sp = sideslip_setpoint(p["beta_bar_sp"], p["Theta_lim"])
        self.v_cw_sp, self.k_cw, self.phi_max = p["v_cw_sp"], p["k_cw"], p["phi_cw_max"]
        self.k_beta, self.rudder_max = p["k_beta"], p["rudder_max"]
        self.direction = 1.0

    def reset(self):
        self.direction = 1.0

    def sideslip_target(self) -> float:
        """The sideslip the rudder holds on the present tack, rad: beta_sp
        into the direction of motion (see the class docstring)."""
        return -self.direction * self.beta_sp

    def __call__(self, Theta, lateral_velocity, beta):
        """(roll set-point, rudder), rad."""
        if self.direction > 0 and Theta > self.Theta_lim:
            self.direction = -1.0
        elif self.direction < 0 and Theta < -self.Theta_lim:
            self.direction = 1.0
        d = self.direction
        phi_sp = _clip(self.k_cw * (d * self.v_cw_sp - lateral_velocity), self.phi_max)
        rudder = _clip(self.k_beta * (self.sideslip_target() - beta), self.rudder_max)
        return phi_sp, rudder


class FlightController:
    """The BAT flight controller of one flight mode.

    Parameters
    ----------
    mode : {'stationary', 'squarewave', 'crosswind'}
    params : dict
        Controller parameters in SI units (all of CONTROLLER_PARAMETERS).
    dt : float
        Sample time, s.

    Reads the plant outputs ``MEASURED`` and returns the four control inputs
    (u_center, u_stbd, u_port, rudder).
    """

    MEASURED = ("z", "theta", "phi", "Theta", "v", "beta")
    COMMANDS = ("u_center", "u_stbd", "u_port", "rudder")
    #: parameters an inner loop may change while the controller runs
    ADAPTABLE = ("theta_sp", "phi_sp", "z_sp", "a_sq", "T_sq", "Theta_lim", "beta_bar_sp", "v_cw_sp")

    def __init__(self, mode: str, params: dict, dt: float):
        if mode not in ("stationary", "squarewave", "crosswind"):
            raise ValueError(f"unknown flight mode {mode!r}: expected stationary, squarewave or crosswind")
        self.mode, self.params, self.dt = mode, dict(params), dt
        self.attitude = AttitudeAltitudeController(params, dt)
        self.square_wave = SquareWaveRoll(params["a_sq"], params["T_sq"]) if mode == "squarewave" else None
        self.crosswind = CrosswindController(params) if mode == "crosswind" else None
        self.phi_sp = params["phi_sp"]
        self.rudder = 0.0

    def set(self, name: str, value: float):
        """Changes an ADAPTABLE parameter (SI) during a run, without a jump in
        the controller's state (the square wave keeps its phase, eq 20)."""
        if name not in self.ADAPTABLE:
            raise ValueError(f"{name} cannot change during a run; adaptable: {', '.join(self.ADAPTABLE)}")
        self.params[name] = value
        if self.square_wave is not None and name in ("a_sq", "T_sq"):
            setattr(self.square_wave, name, value)
        if self.crosswind is not None and name in ("Theta_lim", "beta_bar_sp", "v_cw_sp"):
            cw = self.crosswind
            cw.Theta_lim, cw.v_cw_sp = self.params["Theta_lim"], self.params["v_cw_sp"]
            cw.beta_sp = sideslip_setpoint(self.params["beta_bar_sp"], self.params["Theta_lim"])
        if name == "phi_sp" and self.square_wave is None and self.crosswind is None:
            self.phi_sp = value

    def reset(self):
        self.attitude.reset()
        for part in (self.square_wave, self.crosswind):
            if part is not None:
                part.reset()
        self.phi_sp, self.rudder = self.params["phi_sp"], 0.0

    def __call__(self, z, theta, phi, Theta, v, beta):
        p = self.params
        if self.square_wave is not None:
            self.phi_sp = self.square_wave(self.dt)
        elif self.crosswind is not None:
            self.phi_sp, self.rudder = self.crosswind(Theta, v, beta)
        u_c, u_s, u_p = self.attitude(p["z_sp"], p["theta_sp"], self.phi_sp, z, theta, phi)
        return u_c, u_s, u_p, self.rudder
