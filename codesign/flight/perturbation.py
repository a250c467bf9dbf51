"""Flow perturbation of eqs 25-28: a vortex-shedding-like sinusoid at the body."""
from __future__ import annotations

import math

__all__ = ["FlowPerturbation", "strouhal_frequency"]

WATER_KINEMATIC_VISCOSITY = 1.0e-6  # m^2/s at 20 C


def strouhal_frequency(U: float, diameter: float, nu: float = WATER_KINEMATIC_VISCOSITY) -> float:
    """Shedding frequency f (Hz) behind a cylinder, eq 25:
    St = f D / U = 0.198 (1 - 19.7 / Re_D), valid for 250 < Re_D < 2e5."""
    Re = U * diameter / nu
    if not 250.0 < Re < 2.0e5:
        raise ValueError(f"Strouhal relation (eq 25) holds for 250 < Re_D < 2e5; Re_D = {Re:.4g} "
                         f"for U = {U} m/s and D = {diameter} m")
    return 0.198 * (1.0 - 19.7 / Re) * U / diameter


class FlowPerturbation:
    """Flow velocity at the body (ground frame), eqs 26-28.

    Parameters (SI) are those of PERTURBATION_PARAMETERS; amplitude_scale
    multiplies all three amplitudes, and strouhal_diameter > 0 replaces
    omega_dist by 2 pi f of eq 25 at the base flow.
    """

    def __init__(self, params: dict):
        p = params
        scale = p["amplitude_scale"]
        self.v_x_base = p["v_x_base"]
        self.v_x0, self.v_y0, self.v_z0 = scale * p["v_x0"], scale * p["v_y0"], scale * p["v_z0"]
        if p["strouhal_diameter"] > 0:
            self.omega = 2.0 * math.pi * strouhal_frequency(self.v_x_base, p["strouhal_diameter"])
        else:
            self.omega = p["omega_dist"]

    def __call__(self, t: float):
        wt = self.omega * t
        s, c = math.sin(wt), math.cos(wt)  # sin(wt + pi/2) = cos(wt)
        return (self.v_x_base + self.v_x0 * c,   # eq 26
                self.v_y0 * s,                   # eq 27
                self.v_z0 * c)                   # eq 28

    def derivatives(self, t: float):
        """First and second time derivatives of eqs 26-28 at t, component by
        component: (v_x', v_x'', v_y', v_y'', v_z', v_z'')."""
        w = self.omega
        wt = w * t
        s, c = math.sin(wt), math.cos(wt)
        return (-self.v_x0 * w * s, -self.v_x0 * w * w * c,
                self.v_y0 * w * c, -self.v_y0 * w * w * s,
                -self.v_z0 * w * s, -self.v_z0 * w * w * c)
