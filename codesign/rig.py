"""A rig simulator (``codesign rig``): flies the scenario's FMU under its
case's controller, paced at ``speed`` times real time, and speaks the live
protocol of :mod:`codesign.live` to an adapter (``codesign adapt --live``):
a sample after every step, the controller parameters of the reply applied
to the next one.  It stands in for a lab's rig, so that the live path runs
end to end against the bundled BAT.

A dropped connection is connected again (for ``wait`` seconds) and the last
sample sent again: the adapter ignores it if it had it, and answers with
the parameters to apply either way.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from .cases import case_of
from .episode import available_outputs
from .errors import SimulationError
from .live import LiveError, connect
from .plant import FMUPlant

__all__ = ["RigResult", "fly"]


@dataclass
class RigResult:
    status: str          # "ok", "failed" (the plant), "stopped" (the adapter never ended the episode)
    J: float | None      # over the adapter's evaluation window, as the rig measured it
    controller: dict     # the last parameters applied (SI)
    t_c: float | None
    state: str
    simulated_seconds: float
    wall_seconds: float
    reconnections: int
    reason: str = ""


def fly(scenario, address, speed=1.0, wait=60.0, say=None) -> RigResult:
    """Flies one episode of ``scenario`` against the adapter at ``address``."""
    say = say or (lambda text: None)
    if not speed > 0:
        raise LiveError(f"--speed {speed:g}: expected a positive factor of real time")
    config = scenario.episode_config()
    case = case_of(config.control)
    spec = config.plant_spec
    fmu = scenario.fmu_path()
    outputs = case.plant_outputs(config, lambda names: available_outputs(fmu, names, spec))
    inputs = case.plant_inputs(config.control)
    plant = FMUPlant(fmu, inputs, outputs, instance_name="rig", **(spec.kwargs() if spec is not None else {}))
    parts = case.loop(plant, config)
    set_derivatives = parts.derivative_setter(plant)
    controller, dt = parts.controller, config.dt
    names = tuple(config.adapter.names) if config.adapter else ()
    p = dict(zip(names, config.adapter.initial)) if config.adapter else {}
    connection = connect(address, wait)
    reconnections = 0
    wall0 = time.perf_counter()
    reply = {}

    def exchange(message):
        nonlocal connection, reconnections
        while True:
            try:
                connection.send(message)
                answer = connection.receive()
                if answer is not None:
                    return answer
            except OSError:
                pass
            if connection.name == "stdin/stdout":
                raise LiveError(f"the adapter's stream ended at t = {message['t']:g} s")
            connection.close()
            say(f"connection to the adapter dropped at t = {message['t']:g} s; connecting again")
            connection = connect(address, wait)
            reconnections += 1

    def sample(t, y, j):
        message = {"t": t, "y": dict(zip(outputs, y))}
        if j is not None:
            message["j"] = j
        return exchange(message)

    n_steps = int(round(config.duration / dt))
    window, j_sum, n_window = None, 0.0, 0
    t = 0.0
    status, reason = "stopped", "the adapter did not end the evaluation window within the episode"
    try:
        y = plant.reset(config.plant).tolist()
        controller.reset()
        for name, value in p.items():
            controller.set(name, value)
        reply = sample(0.0, y, None)
        for k in range(n_steps):
            t = k * dt
            for name, value in reply.get("p", {}).items():
                if name in p:
                    p[name] = float(value)
                    controller.set(name, p[name])
            u = parts.control(y, t)
            if set_derivatives is not None:
                set_derivatives(t)
            y = plant.step(dt, u).tolist()
            t_end = t + dt
            j = parts.index_of(y, u, t_end)
            if window is not None and window[0] < t_end <= window[1] + 1e-9:
                j_sum += j
                n_window += 1
            lag = t_end / speed - (time.perf_counter() - wall0)
            if lag > 0:
                time.sleep(lag)
            reply = sample(t_end, y, j)
            if reply.get("window") and window is None:
                window = tuple(reply["window"])
            if reply.get("state") == "done":
                status, reason = "ok", ""
                break
        else:
            t_end = n_steps * dt
    except SimulationError as exc:
        status, reason = "failed", exc.reason
        t_end = float(exc.time)
    finally:
        try:
            connection.send({"end": True})
        except (OSError, ValueError):
            pass
        connection.close()
    J = (j_sum * dt if parts.objective.integral else j_sum / max(n_window, 1)) if status == "ok" else None
    return RigResult(status, J, dict(p), reply.get("t_c"), reply.get("state", ""), t_end,
                     time.perf_counter() - wall0, reconnections, reason)
