"""Performance indices of section 2.5: quality of flight (eqs 21-22) and
power factor (eqs 23-24)."""
from __future__ import annotations

__all__ = ["QualityOfFlight", "PowerFactor"]


class QualityOfFlight:
    """J_inst = k1 Phi^2 + k2 psi_e^2 + k3 phi_e^2 (eq 21), minimised.

    psi_e = psi_flow - psi and phi_e = phi_des - phi with psi_flow = phi_des
    = 0 (stationary flight); the integral index (eq 22) is the integral of
    J_inst over the evaluation window.
    """

    MEASURED = ("Phi", "psi", "phi")
    sense = "min"
    integral = True  # eq 22 integrates; eq 24 averages

    def __init__(self, k1: float = 1.0, k2: float = 1.0, k3: float = 1.0):
        self.k1, self.k2, self.k3 = k1, k2, k3

    def __call__(self, Phi, psi, phi):
        return self.k1 * Phi * Phi + self.k2 * psi * psi + self.k3 * phi * phi


class PowerFactor:
    """J_inst = (|v_app| / |v_w|)^3 (eq 23), maximised; the FMU's power_factor
    output.  The index is its average over the evaluation window (eq 24)."""

    MEASURED = ("power_factor",)
    sense = "max"
    integral = False

    def __call__(self, power_factor):
        return power_factor
