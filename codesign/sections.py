"""One discretised first-order section: a transfer function of first order
(or lower), discretised once by python-control, then stepped with plain
arithmetic.  The BAT's lead filter (eqs 14-16) and the generic controller's
derivative, integrator and low-pass are all this section."""
from __future__ import annotations


__all__ = ["FirstOrderSection"]


class FirstOrderSection:
    """y_k = b0 e_k + b1 e_(k-1) - a1 y_(k-1): num(s) / den(s) of first
    order discretised once by python-control.

    Parameters
    ----------
    num, den : sequence of float
        Continuous numerator and denominator, highest power of s first
        (den of degree 1).
    dt : float
        Sample time, s.
    method : str
        python-control discretisation method (default 'tustin').

    Attributes
    ----------
    continuous : control.TransferFunction
        num(s) / den(s).
    b0, b1, a1 : float
        The difference equation's coefficients.
    e, y : float
        Last input and output (the section's state).
    """

    def __init__(self, num, den, dt: float, method: str = "tustin"):
        import control  # python-control, imported on first use: it costs seconds at start-up

        self.continuous = control.tf(num, den)
        d = control.sample_system(self.continuous, dt, method=method)
        n, m = list(d.num[0][0]), list(d.den[0][0])
        n = [0.0] * (2 - len(n)) + n  # a numerator of lower degree: leading zeros
        self.b0, self.b1, self.a1 = float(n[0] / m[0]), float(n[1] / m[0]), float(m[1] / m[0])
        self.reset()

    def reset(self, e0: float = 0.0, y0: float = 0.0):
        """Start from the input e0 and output y0 (default at rest)."""
        self.e, self.y = e0, y0

    def __call__(self, e: float) -> float:
        y = self.b0 * e + self.b1 * self.e - self.a1 * self.y
        self.e, self.y = e, y
        return y
