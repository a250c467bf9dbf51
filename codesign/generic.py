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
from dataclasses import dataclass, field

import control

from .expression import Expression, compile_expression
from .flight.parameters import ParameterSpec

__all__ = ["LoopSpec", "ControlSpec", "GenericController", "LOOP_KINDS", "REFERENCES", "LOOP_FIELDS",
           "ObjectiveSpec", "ExpressionObjective"]

LOOP_KINDS = ("pid", "lead")
REFERENCES = ("constant", "square", "sine")
INF = math.inf

#: short name in a loop table -> (full name pattern, default, min, max, unit kind, description, adaptable)
#: unit kind: "y" the measured signal's unit, "gain" (u per y), "gain_i" (u per y s), "gain_d" (u s per y),
#: "s" seconds, "u" the actuated input's unit
LOOP_FIELDS = {
    "sp": ("{}_sp", 0.0, -INF, INF, "y", "Set-point (the reference's mean)", True),
    "amp": ("{}_amp", 0.0, -INF, INF, "y", "Reference amplitude (square and sine references)", True),
    "period": ("{}_period", 10.0, 1e-6, INF, "s", "Reference period (square and sine references)", True),
    "kp": ("kp_{}", 1.0, -INF, INF, "gain", "Proportional gain", True),
    "ki": ("ki_{}", 0.0, -INF, INF, "gain_i", "Integral gain (PID)", True),
    "kd": ("kd_{}", 0.0, -INF, INF, "gain_d", "Derivative gain", True),
    "tau": ("tau_{}", 0.1, 1e-6, INF, "s", "Derivative / lead filter time constant (fixed during an episode)",
            False),
    "u0": ("u0_{}", 0.0, -INF, INF, "u", "Output bias", True),
    "u_min": ("u_min_{}", -INF, -INF, INF, "u", "Output lower limit", True),
    "u_max": ("u_max_{}", INF, -INF, INF, "u", "Output upper limit", True),
}


@dataclass(frozen=True)
class LoopSpec:
    """One SISO loop: the plant output it measures, the plant input it drives."""
    name: str
    kind: str
    measure: str
    actuate: str
    reference: str = "constant"

    def fields(self):
        """The short parameter names this loop has."""
        names = ["sp"]
        if self.reference != "constant":
            names += ["amp", "period"]
        names += ["kp", "ki", "kd", "tau"] if self.kind == "pid" else ["kp", "kd", "tau"]
        return names + ["u0", "u_min", "u_max"]

    def parameter(self, short: str) -> str:
        return LOOP_FIELDS[short][0].format(self.name)

    @property
    def signal(self) -> str:
        return f"{self.name}_ref"


@dataclass(frozen=True)
class ControlSpec:
    """The generic controller of a scenario (picklable).

    loops : the SISO loops, in order
    drives : (plant input, expression text) pairs: inputs set from
        expressions of ``t`` and the controller parameters
    """
    loops: tuple
    drives: tuple = ()

    @property
    def plant_inputs(self) -> tuple:
        return tuple(lp.actuate for lp in self.loops) + tuple(name for name, _ in self.drives)

    @property
    def measured(self) -> tuple:
        out = []
        for lp in self.loops:
            if lp.measure not in out:
                out.append(lp.measure)
        return tuple(out)

    @property
    def signals(self) -> tuple:
        return tuple(lp.signal for lp in self.loops)

    def parameter_specs(self, units=None) -> dict:
        """name -> ParameterSpec.  ``units``: plant name -> (typed unit,
        factor) of the measured and actuated signals, for the set-points'
        typed units (their factor) and the gains' unit labels."""
        units = units or {}
        specs = {}
        for lp in self.loops:
            y_unit, y_factor = units.get(lp.measure, ("", 1.0))
            u_unit, _ = units.get(lp.actuate, ("", 1.0))
            y_si = units.get(lp.measure + "#internal", y_unit)
            u_si = units.get(lp.actuate + "#internal", u_unit)
            for short in lp.fields():
                pattern, default, lo, hi, kind, text, _ = LOOP_FIELDS[short]
                unit, factor = {"y": (y_unit, y_factor), "s": ("s", 1.0), "u": (u_unit, 1.0),
                                "gain": (_ratio(u_si, y_si), 1.0), "gain_i": (_ratio(u_si, y_si + ".s"), 1.0),
                                "gain_d": (_ratio(u_si + ".s", y_si), 1.0)}[kind]
                name = pattern.format(lp.name)
                specs[name] = ParameterSpec(name, default, lo, hi, unit,
                                            f"{text} of loop {lp.name} ({lp.measure} -> {lp.actuate})", factor)
        return specs

    def adaptable(self) -> tuple:
        return tuple(lp.parameter(s) for lp in self.loops for s in lp.fields() if LOOP_FIELDS[s][6])


def _ratio(num, den):
    num, den = num or "1", den or "1"
    return num if den == "1" else f"({num})/({den})"


class _Section:
    """y_k = b0 e_k + b1 e_(k-1) - a1 y_(k-1): a first-order transfer function
    discretised once by python-control (Tustin)."""

    def __init__(self, num, den, dt):
        d = control.sample_system(control.tf(num, den), dt, method="tustin")
        n, m = list(d.num[0][0]), list(d.den[0][0])
        n = [0.0] * (2 - len(n)) + n
        self.b0, self.b1, self.a1 = n[0] / m[0], n[1] / m[0], m[1] / m[0]
        self.e = self.y = 0.0

    def reset(self):
        self.e = self.y = 0.0

    def __call__(self, e):
        y = self.b0 * e + self.b1 * self.e - self.a1 * self.y
        self.e, self.y = e, y
        return y


class _Loop:
    def __init__(self, spec: LoopSpec, params: dict, dt: float, index: int):
        self.spec, self.index, self.dt = spec, index, dt
        p = lambda short: params[spec.parameter(short)]  # noqa: E731
        tau = p("tau")
        if not tau > 0:
            raise ValueError(f"{spec.parameter('tau')} = {tau} must be positive")
        self.names = {short: spec.parameter(short) for short in spec.fields()}
        self.derivative = _Section([1.0, 0.0], [tau, 1.0], dt)
        self.integrator = _Section([1.0], [1.0, 0.0], dt) if spec.kind == "pid" else None
        self.lowpass = _Section([1.0], [tau, 1.0], dt) if spec.kind == "lead" else None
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


@dataclass(frozen=True)
class ObjectiveSpec:
    """An expression objective (picklable): ``aggregate(integrand)`` over the
    evaluation window, to be minimised or maximised."""
    text: str
    aggregate: str
    integrand: str
    sense: str
    names: tuple = field(default=())   # canonical names the integrand reads


class ExpressionObjective:
    """J_inst = the integrand; the index is its integral (rectangle rule) or
    its mean over the evaluation window, like eqs 22 and 24."""

    def __init__(self, spec: ObjectiveSpec):
        known = set(spec.names)
        self.spec = spec
        self.expression: Expression = compile_expression(spec.integrand, lambda n: n if n in known else None)
        self.MEASURED = self.expression.names
        self.sense = spec.sense
        self.integral = spec.aggregate == "integral"

    def __call__(self, *values):
        return self.expression.fn(*values)
