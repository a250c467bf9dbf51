"""The recording plant of the benchmarks: an episode is run once through it,
untimed, and the benchmarks then time replays of what it recorded.

A replay must give the FMU what the episode gave it, the flow's input
derivatives (fmi2SetRealInputDerivatives, eqs 26-28) included: without them
the FMU holds the flow over each step, does other solver work and flies
another trajectory.
"""
from __future__ import annotations


class RecordingPlant:
    """Passes reset, step and the input derivatives through to a plant and
    records, step by step: the input vector, the derivatives given since the
    step before (() when none were) and the outputs after it (lists of
    floats); ``reset_output`` is the output of the last reset."""

    def __init__(self, plant):
        self.plant = plant
        self.output_names = plant.output_names
        self.derivative_names = ()
        self.inputs, self.derivatives, self.outputs = [], [], []
        self.reset_output = None
        self._given = ()

    def reset(self, parameters=None):
        self.inputs, self.derivatives, self.outputs = [], [], []
        self._given = ()
        y = self.plant.reset(parameters)
        self.reset_output = y.tolist()
        return y

    def input_derivatives(self, names, order=2):
        assert order == 2, "the replays give first and second derivatives"
        setter = self.plant.input_derivatives(names, order)
        if setter is None:
            return None
        self.derivative_names = tuple(names)

        def record(values):
            self._given = tuple(values)
            setter(values)

        return record

    def step(self, dt, u):
        self.inputs.append(tuple(u))
        self.derivatives.append(self._given)
        self._given = ()
        y = self.plant.step(dt, u)
        self.outputs.append(y.tolist())
        return y

    def derivative_setter(self, plant):
        """The setter of the recorded derivatives on plant (another plant over the same FMU), or None."""
        return plant.input_derivatives(self.derivative_names, 2) if self.derivative_names else None

    def replay(self, plant, parameters, dt):
        """The recorded steps on plant from a reset with these parameters,
        derivatives first where they were given: the last outputs."""
        setter = self.derivative_setter(plant)
        step = plant.step
        y = plant.reset(parameters)
        for u, d in zip(self.inputs, self.derivatives):
            if d and setter is not None:
                setter(d)
            y = step(dt, u)
        return y
