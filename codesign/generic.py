"""A generic controller for plants that are not the BAT: SISO PID or lead
loops wired in a scenario from FMU outputs to FMU inputs, plus FMU inputs
driven by expressions of time (disturbances, feed-forward), and objectives
written as expressions over outputs (docs/scenarios.md, "The generic
controller").

Each loop's transfer functions are built with python-control and
discretised once (Tustin) for the episode's sample time; the gains multiply
the filter outputs, so the inner loop may change set-points and gains from
one sample to the next with plain arithmetic (a filter time constant is
fixed for an episode):

    PID:   u = u0 + kp e + ki I(e) + kd D(e),   I = 1/s,  D = s / (tau s + 1)
    lead:  u = u0 + kp L(e) + kd D(e),          L = 1 / (tau s + 1)
           (= u0 + (kd s + kp) / (tau s + 1) e, the lead filter of eqs 14-16)

with e = r - y, r = sp (+ amp * square or sine wave of the given period),
and u clipped to [u_min, u_max] (the PID integrator stops while the output
is saturated in the direction of the error: conditional integration).

A loop named N has the parameters ``N_sp``, ``N_amp``, ``N_period`` (square
and sine references), ``kp_N``, ``ki_N`` (PID), ``kd_N``, ``tau_N``,
``u0_N``, ``u_min_N`` and ``u_max_N``, and the signal ``N_ref`` (its
reference now) that objectives may use.
"""
from __future__ import annotations

import math

from .expression import compile_expression
from .sections import FirstOrderSection
from .specs import ControlSpec, LoopSpec

__all__ = ["GenericController"]

class _Loop:
    def __init__(self, spec: LoopSpec, params: dict, dt: float, index: int):
        self.spec, self.index, self.dt = spec, index, dt
        p = lambda short: params[spec.parameter(short)]  # noqa: E731
        tau = p("tau")
        if not tau > 0:
            raise ValueError(f"{spec.parameter('tau')} = {tau} must be positive")
        self.names = {short: spec.parameter(short) for short in spec.fields()}
        self.derivative = FirstOrderSection([1.0, 0.0], [tau, 1.0], dt)
        self.integrator = FirstOrderSection([1.0], [1.0, 0.0], dt) if spec.kind == "pid" else None
        self.lowpass = FirstOrderSection([1.0], [tau, 1.0], dt) if spec.kind == "lead" else None
        self.wave = {"constant": 0, "square": 1, "sine": 2}[spec.reference]
        self.load(params)
        self.phase = 0.0
        self.ref = self.sp

    def load(self, params):
        n = self.names
        self.sp = params[n["sp"]]
        self.amp = params[n["amp"]] if "amp" in n else 0.0
        self.period = params[n["period"]] if "period" in n else 1.0
        self.kp, self.kd = params[n["kp"]], params[n["kd"]]
        self.ki = params[n["ki"]] if "ki" in n else 0.0
        self.u0, self.u_min, self.u_max = params[n["u0"]], params[n["u_min"]], params[n["u_max"]]

    def reset(self):
        for part in (self.derivative, self.integrator, self.lowpass):
            if part is not None:
                part.reset()
        self.phase = 0.0
        self.ref = self.sp

    def __call__(self, y):
        if self.wave == 0:
            r = self.sp
        else:
            w = (1.0 if self.phase < 0.5 else -1.0) if self.wave == 1 else math.sin(2.0 * math.pi * self.phase)
            r = self.sp + self.amp * w
            self.phase += self.dt / self.period
            if self.phase >= 1.0:
                self.phase -= 1.0
        self.ref = r
        e = r - y
        u = self.u0 + self.kd * self.derivative(e)
        if self.integrator is not None:
            integ = self.integrator
            i_prev = integ.y
            i_new = integ(e)
            u += self.kp * e + self.ki * i_new
            if (u > self.u_max and self.ki * e > 0) or (u < self.u_min and self.ki * e < 0):
                integ.y = i_prev  # conditional integration: the integrator holds while the output saturates
        else:
            u += self.kp * self.lowpass(e)
        return self.u_max if u > self.u_max else (self.u_min if u < self.u_min else u)


class GenericController:
    """The generic controller of a :class:`ControlSpec`.

    Parameters
    ----------
    spec : ControlSpec
    params : dict
        Every controller parameter (``spec.parameter_specs()``), internal units.
    dt : float
        Sample time, s.
    outputs : sequence of str
        The plant's output names, in the order of the vector it returns.

    ``controller(y, t)`` returns the plant inputs (``spec.plant_inputs``
    order) for the outputs y at time t; ``refs`` holds each loop's
    reference of the last call.
    """

    def __init__(self, spec: ControlSpec, params: dict, dt: float, outputs):
        self.spec, self.params, self.dt = spec, dict(params), dt
        outputs = list(outputs)
        self.loops = [_Loop(lp, self.params, dt, outputs.index(lp.measure)) for lp in spec.loops]
        self._by_name = {}
        for loop in self.loops:
            for name in loop.names.values():
                self._by_name[name] = loop
        known = set(self.params) | {"t"}
        self.drives = [compile_expression(text, lambda n: n if n in known else None) for _, text in spec.drives]
        self.adaptable = frozenset(spec.adaptable())

    def set(self, name: str, value: float):
        """Changes a parameter during a run (not a filter time constant)."""
        if name not in self.adaptable:
            raise ValueError(f"{name} cannot change during a run; adaptable: {', '.join(sorted(self.adaptable))}")
        self.params[name] = value
        self._by_name[name].load(self.params)

    def reset(self):
        for loop in self.loops:
            loop.reset()

    @property
    def refs(self):
        return [loop.ref for loop in self.loops]

    def __call__(self, y, t):
        u = [loop(y[loop.index]) for loop in self.loops]
        if self.drives:
            p = self.params
            for expr in self.drives:
                u.append(expr(*[t if n == "t" else p[n] for n in expr.names]))
        return u
