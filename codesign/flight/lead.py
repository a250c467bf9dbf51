"""The lead filter C(s) = (k_d s + k_p) / (tau s + 1) of eqs 14-16: a
first-order section discretised once with python-control and then stepped
with plain arithmetic."""
from __future__ import annotations

from ..sections import FirstOrderSection

__all__ = ["LeadFilter"]


class LeadFilter(FirstOrderSection):
    """Discrete lead filter y = C(z) e.

    Parameters
    ----------
    kp, kd : float
        Proportional and derivative gain (output units per input unit, and
        per input unit per second).
    tau : float
        Filter time constant, s (> 0).
    dt : float
        Sample time, s.
    method : str
        python-control discretisation method ('tustin' keeps the filter's
        phase lead best at the rig's 40 Hz).

    Attributes
    ----------
    b0, b1, a1 : float
        y_k = -a1 y_(k-1) + b0 e_k + b1 e_(k-1).
    y, e : float
        Last output and input (the filter state).
    """

    def __init__(self, kp: float, kd: float, tau: float, dt: float, method: str = "tustin"):
        if not tau > 0:
            raise ValueError(f"lead filter time constant tau = {tau} must be positive")
        if not dt > 0:
            raise ValueError(f"sample time dt = {dt} must be positive")
        self.kp, self.kd, self.tau, self.dt = kp, kd, tau, dt
        super().__init__([kd, kp], [tau, 1.0], dt, method)

    def reset(self, e0: float = 0.0):
        """Starts at steady state for a constant input e0."""
        super().reset(e0, self.kp * e0)
