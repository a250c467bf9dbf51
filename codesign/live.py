"""The inner loop against a live signal (``codesign adapt --live``): the
protocol a rig speaks and the adapter's end of it (docs/lab.md).

The protocol is a line of JSON per message, over TCP or a pipe
(stdin/stdout).  The rig sends a sample at the end of every step, the
first at t = 0 before any step::

    {"t": 12.35, "y": {"theta": 0.17, ...}, "j": 0.0412}

``y`` holds the scenario's mapped outputs (SI, as the FMU names them),
``j`` the instantaneous index J_inst (optional: without it the adapter
computes it from ``y``, and ``u``, the inputs applied, if sent, with the
scenario's index).  The adapter answers
every sample with the controller parameters to apply for the next step
and its state::

    {"t": 12.35, "p": {"theta_sp": 0.19}, "state": "exploring", "t_c": null,
     "window": null, "reduced": {"theta_sp": [0.14, 0.24]}}

``state`` is warmup, exploring, converged (at ``t_c``; then ``window`` is
the evaluation window of eq 51) or frozen (forced at the latest start that
leaves the window, as an in-process episode is), and done once the window
has passed (with ``J`` over it).  Values are SI.  The rig may end with
``{"end": true}``.

The adaptation is codesign.episode.Adaptation, the in-process episode's
own: a live run whose samples all arrive reproduces the in-process episode.
A sample whose time is not after the last one's (late, repeated after a
reconnection) is answered with the current parameters and ignored; a gap
(missing samples) is observed at the sample's own time and counted; a
dropped TCP connection waits ``wait`` seconds for the rig to connect again
and goes on where it stopped.
"""
from __future__ import annotations

import json
import math
import select
import socket
import sys
import time
from dataclasses import dataclass

import numpy as np

from .cases import case_of
from .episode import Adaptation, EpisodeResult, available_outputs
from .errors import CodesignError

__all__ = ["LiveError", "LiveAdapter", "Connection", "parse_address", "serve", "connect", "SignalPlant"]


class LiveError(CodesignError, RuntimeError):
    """A live session that cannot go on (the message says why)."""


def parse_address(text):
    """"-" (stdin/stdout) -> None; "HOST:PORT" or ":PORT" -> (host, port)."""
    if text == "-":
        return None
    host, sep, port = str(text).rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) < 65536:
        raise LiveError(f"{text!r}: expected HOST:PORT (e.g. 127.0.0.1:5555; port 0 picks one) or - for "
                        "stdin/stdout")
    return host or "127.0.0.1", int(port)


class Connection:
    """Lines of JSON over a socket or a pair of pipes."""

    def __init__(self, reader, writer, closer=None, name=""):
        self.reader, self.writer, self.closer, self.name = reader, writer, closer, name

    @classmethod
    def of_socket(cls, sock, name=""):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return cls(sock.makefile("r", encoding="utf-8", newline="\n"),
                   sock.makefile("w", encoding="utf-8", newline="\n"), sock.close, name)

    @classmethod
    def of_stdio(cls):
        return cls(sys.stdin, sys.stdout, None, "stdin/stdout")

    def send(self, message: dict):
        self.writer.write(json.dumps(message, allow_nan=False) + "\n")
        self.writer.flush()

    def receive(self):
        """The next message (a dict), or None at the end of the stream."""
        while True:
            line = self.reader.readline()
            if not line:
                return None
            if line.strip():
                try:
                    message = json.loads(line)
                except ValueError as exc:
                    return {"_bad": f"not JSON ({exc}): {line.strip()[:80]!r}"}
                return message if isinstance(message, dict) else {"_bad": "not a JSON object"}

    def close(self):
        for f in (self.reader, self.writer):
            if f not in (sys.stdin, sys.stdout):
                try:
                    f.close()
                except OSError:
                    pass
        if self.closer:
            self.closer()


class SignalPlant:
    """What a case's loop needs of a plant (its output and input names) for a
    plant whose steps happen elsewhere."""

    def __init__(self, output_names, input_names):
        self.output_names, self.input_names = tuple(output_names), tuple(input_names)


@dataclass
class Sample:
    t: float
    y: list
    j: float | None
    u: list | None = None  # the plant inputs the rig applied over the step, when it sends them


class LiveAdapter:
    """The scenario's inner loop fed by samples (:meth:`sample` -> reply)."""

    def __init__(self, scenario, initial=None):
        config = self.config = scenario.episode_config()
        if config.adapter is None:
            raise LiveError(f"{scenario.source}: the scenario has no [inner] loop to run live")
        if initial is not None:
            from dataclasses import replace
            config.adapter = replace(config.adapter, initial=tuple(initial[n] for n in config.adapter.names))
        case = case_of(config.control)
        spec = config.plant_spec
        if scenario.external:  # the declared outputs: every one is the rig's
            self.outputs = case.plant_outputs(config, lambda names: tuple(names))
        else:
            fmu = scenario.fmu_path()
            self.outputs = case.plant_outputs(config, lambda names: available_outputs(fmu, names, spec))
        parts = self.parts = case.loop(SignalPlant(self.outputs, case.plant_inputs(config.control)), config)
        self.objective = parts.objective
        self.inner = Adaptation(config, parts.objective.sense, parts.controller, parts.output_index)
        self.names = self.inner.names
        self.dt = config.dt
        self.last_t = self.step_start = None
        self.window = None
        self.j_sum, self.n_window = 0.0, 0
        self.samples = self.ignored = self.missing = 0
        self.done = False
        self.J = None
        self.wall_update = []  # seconds per adapter update (the real-time budget: docs/lab.md)

    # -- one sample ----------------------------------------------------------
    def read(self, message) -> Sample:
        """A sample message checked (LiveError naming what is wrong)."""
        t = message.get("t")
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise LiveError(f"t: expected the sample's time in s, got {t!r}")
        y = message.get("y")
        if not isinstance(y, dict):
            raise LiveError("y: expected an object of the outputs " + ", ".join(self.outputs))
        missing = [n for n in self.outputs if n not in y]
        if missing:
            raise LiveError(f"y: missing {', '.join(missing)}")
        values = []
        for n in self.outputs:
            v = y[n]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise LiveError(f"y.{n}: expected a finite number, got {v!r}")
            values.append(float(v))
        j = message.get("j")
        if j is None and self.parts.index_of is None:
            raise LiveError("j: missing: the index is measured on the rig (an external plant): send j with every "
                            "sample")
        if j is not None and (isinstance(j, bool) or not isinstance(j, (int, float)) or not math.isfinite(j)):
            raise LiveError(f"j: expected a finite number, got {j!r}")
        u = message.get("u")
        if u is not None:
            names = self.parts.input_names
            if not isinstance(u, dict) or any(n not in u for n in names):
                raise LiveError("u: expected an object of the inputs " + ", ".join(names))
            u = [float(u[n]) for n in names]
        return Sample(float(t), values, None if j is None else float(j), u)

    def sample(self, message) -> dict:
        """The reply to one message from the rig."""
        try:
            s = self.read(message)
        except LiveError as exc:
            self.ignored += 1
            return {**self.state(), "error": f"sample ignored: {exc}"}
        note = None
        if self.last_t is not None and s.t <= self.last_t + 1e-9 * max(1.0, abs(self.last_t)):
            self.ignored += 1
            return {**self.state(), "note": f"t = {s.t:g} s is not after the last sample's {self.last_t:g} s: ignored"}
        start = time.perf_counter()
        inner = self.inner
        if self.last_t is not None:
            steps = round((s.t - self.last_t) / self.dt)
            if steps > 1:
                self.missing += steps - 1
                note = f"{steps - 1} sample(s) missing before t = {s.t:g} s"
            j = s.j if s.j is not None else self.index(s)
            if inner.t_c is None and inner.adapting(self.step_start):
                start_end = inner.observe(s.t, s.y, j)
                if inner.t_c is not None:
                    self.window = start_end
            elif self.window is not None and self.window[0] < s.t <= self.window[1] + 1e-9:
                self.j_sum += j
                self.n_window += 1
            if self.window is not None and s.t >= self.window[1] - 1e-9 and not self.done:
                self.done = True
                self.J = (self.j_sum * self.dt if self.objective.integral else self.j_sum / max(self.n_window, 1))
        self.last_t = s.t
        # the next step starts at the sample's time on the step grid (k dt, as an in-process episode's steps)
        self.step_start = round(s.t / self.dt) * self.dt
        self.samples += 1
        if inner.t_c is None and inner.adapting(self.step_start):
            inner.propose(self.step_start)
        self.wall_update.append(time.perf_counter() - start)
        reply = self.state()
        if note:
            reply["note"] = note
        return reply

    def index(self, s) -> float:
        """J_inst of a sample without one: the scenario's index of its outputs
        (and of its inputs: as sent, else what the scenario's controller
        commands at those outputs)."""
        u = s.u if s.u is not None else self.parts.control(s.y, self.last_t)
        return float(self.parts.index_of(s.y, u, s.t))

    def state(self) -> dict:
        inner = self.inner
        if self.done:
            state = "done"
        elif inner.t_c is not None:
            state = "converged" if inner.converged else "frozen"
        elif self.last_t is None or not inner.adapting(self.step_start):
            state = "warmup"
        else:
            state = "exploring"
        reply = {"t": self.last_t, "p": dict(zip(self.names, map(float, inner.p))), "state": state,
                 "t_c": inner.t_c, "window": list(self.window) if self.window else None,
                 "reduced": self.reduced()}
        if self.done:
            reply["J"] = self.J
        return reply

    def reduced(self):
        adapter = self.inner.adapter
        basis, mask = getattr(adapter, "basis", None), getattr(adapter, "reduced_mask", None)
        if basis is None or mask is None:
            return None
        kept = np.asarray(basis)[np.asarray(mask)]
        if not len(kept):
            return None
        return {n: [float(lo), float(hi)] for n, lo, hi in zip(self.names, kept.min(axis=0), kept.max(axis=0))}

    def result(self, wall) -> EpisodeResult:
        """The session as an EpisodeResult (the table of ``codesign adapt``)."""
        t = self.last_t or 0.0
        if not self.done:
            return EpisodeResult.failed(f"the rig stopped at t = {t:g} s, before the evaluation window ended",
                                        t, wall, **self.inner.result())
        return EpisodeResult.succeeded(self.J, t, wall, **self.inner.result())


# -- the adapter's end: a server ----------------------------------------------------

def serve(session: LiveAdapter, address, wait=60.0, say=None):
    """Answers the rig's samples until the evaluation window has passed or
    the rig ends; returns the session.  ``address``: "HOST:PORT" to listen
    on, or "-" for stdin/stdout.  ``say(text)``: progress lines."""
    say = say or (lambda text: None)
    where = parse_address(address)
    if where is None:
        connection = Connection.of_stdio()
        if not _converse(session, connection):
            raise LiveError(f"the rig's stream (stdin) ended at t = {session.last_t} s, before the evaluation "
                            "window ended")
        return session
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind(where)
    except OSError as exc:
        raise LiveError(f"{address}: cannot listen there ({exc.strerror})") from None
    listener.listen(1)
    host, port = listener.getsockname()[:2]
    say(f"listening on {host}:{port}")
    try:
        first = True
        while True:
            ready, _, _ = select.select([listener], [], [], None if first else wait)
            if not ready:
                when = "before its first sample" if session.last_t is None else f"at t = {session.last_t:g} s"
                raise LiveError(f"the rig's connection dropped {when} and it did not connect again within {wait:g} s")
            sock, peer = listener.accept()
            connection = Connection.of_socket(sock, f"{peer[0]}:{peer[1]}")
            say(f"rig connected from {connection.name}" + ("" if first else f" again (at t = {session.last_t} s)"))
            first = False
            try:
                if _converse(session, connection):
                    return session
            except OSError:
                pass
            finally:
                connection.close()
            say(f"the rig's connection dropped at t = {session.last_t} s; waiting {wait:g} s for it to connect again")
    finally:
        listener.close()


def _converse(session, connection) -> bool:
    """True when the session ended (window passed, or the rig said end)."""
    while True:
        message = connection.receive()
        if message is None:
            return False
        if message.get("end"):
            return True
        if "_bad" in message:
            connection.send({**session.state(), "error": f"message ignored: {message['_bad']}"})
            continue
        reply = session.sample(message)
        connection.send(reply)
        if session.done:
            return True


# -- the rig's end: a client ----------------------------------------------------------

def connect(address, wait=60.0):
    """A Connection to the adapter at ``address`` ("-": stdin/stdout), trying
    again for ``wait`` seconds while it is not listening yet."""
    where = parse_address(address)
    if where is None:
        return Connection.of_stdio()
    deadline = time.monotonic() + wait
    while True:
        try:
            sock = socket.create_connection(where, timeout=wait)
            sock.settimeout(None)
            return Connection.of_socket(sock, address)
        except OSError as exc:
            if time.monotonic() >= deadline:
                raise LiveError(f"{address}: cannot connect to the adapter ({exc.strerror or exc}) within "
                                f"{wait:g} s; start `codesign adapt SCENARIO --live {address}` first") from None
            time.sleep(0.1)
