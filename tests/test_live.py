"""The inner loop against a live signal (issue 18, docs/lab.md): the
adapter of `codesign adapt --live` fed by the rig simulator of `codesign
rig` over TCP or a pipe reaches what the in-process episode reaches;
late, repeated and missing samples and a dropped connection are handled."""
import re
import subprocess
import sys
import threading

import pytest

from codesign.episode import run_episode_on
from codesign.live import LiveAdapter, LiveError, serve
from codesign.rig import fly
from codesign.scenario import load_scenario
import codesign.rig as rig_module

QUICK_LIVE = ["duration=150"]  # the quick study's RGP-C episode at its nominal plant, shortened (it explores from 10 s)


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "codesign.cli", *map(str, args)], text=True, **kwargs)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("quick", assignments=QUICK_LIVE)


@pytest.fixture(scope="module")
def in_process(scenario):
    config = scenario.episode_config()
    config.trace_every = 0
    return run_episode_on(scenario.fmu_path(), config)


def live_run(scenario, break_connection_at=None, port=0):
    """fly() against serve() on loopback, the server in a thread; the rig's
    connection breaks once after ``break_connection_at`` messages."""
    session = LiveAdapter(scenario)
    said = []
    ready = threading.Event()

    def say(text):
        said.append(text)
        ready.set()

    server = threading.Thread(target=serve, args=(session, f"127.0.0.1:{port}", 30.0, say), daemon=True)
    server.start()
    assert ready.wait(30)
    address = said[0].removeprefix("listening on ")
    connect = rig_module.connect
    sent = [0]

    def flaky_connect(addr, wait=60.0):
        connection = connect(addr, wait)
        send = connection.send

        def send_once_broken(message):
            sent[0] += 1
            if break_connection_at is not None and sent[0] == break_connection_at:
                connection.close()  # the cable is pulled: the message is lost
                raise ConnectionResetError("connection reset")
            send(message)
        connection.send = send_once_broken
        return connection

    rig_module.connect = flaky_connect
    try:
        result = fly(scenario, address, speed=1e6, wait=30.0)
    finally:
        rig_module.connect = connect
    server.join(30)
    return session, result, said


@pytest.mark.slow  # the live rig end to end: a BAT RGP-C episode over TCP
def test_the_live_adapter_fed_by_the_rig_over_tcp_reproduces_the_in_process_episode(scenario, in_process):
    session, result, said = live_run(scenario)
    assert result.status == "ok" and session.done
    assert result.J == in_process.J == session.J
    assert result.controller == in_process.controller
    assert session.inner.t_c == in_process.convergence_time or not session.inner.converged
    assert session.missing == 0 and session.ignored == 0
    report = session.result(0.0)
    assert report.adapter_report["reduced_lower"] == in_process.adapter_report["reduced_lower"]


@pytest.mark.slow  # the live rig end to end: a BAT RGP-C episode over TCP
def test_a_dropped_connection_resumes_where_it_stopped(scenario, in_process):
    session, result, said = live_run(scenario, break_connection_at=2000)
    assert result.reconnections == 1 and result.status == "ok"
    assert any("connect again" in line for line in said)
    assert result.J == in_process.J and result.controller == in_process.controller


def message(session, t, **changes):
    y = {name: 0.0 for name in session.outputs}
    y.update(changes.pop("y", {}))
    return {"t": t, "y": y, "j": 1.0, **changes}


def test_late_repeated_missing_and_broken_samples_are_answered_and_counted(scenario):
    session = LiveAdapter(scenario)
    dt = scenario.dt
    first = session.sample(message(session, 0.0))
    assert first["state"] == "warmup" and first["p"] == {"theta_sp": pytest.approx(10 * 3.141592653589793 / 180)}
    again = session.sample(message(session, 0.0))
    assert "not after the last sample" in again["note"] and session.ignored == 1
    gap = session.sample(message(session, 5 * dt))
    assert "4 sample(s) missing" in gap["note"] and session.missing == 4
    late = session.sample(message(session, 2 * dt))
    assert "ignored" in late["note"] and session.ignored == 2
    broken = session.sample({"t": 6 * dt, "y": {}})
    assert "missing" in broken["error"] and session.ignored == 3
    for bad in ({"t": "soon", "y": {}}, {"t": float("nan"), "y": {}},
                message(session, 7 * dt, j=float("inf"))):
        assert "sample ignored" in session.sample(bad)["error"]
    t = 7 * dt
    while t < scenario.adapter.warmup + 1.0:  # past the warm-up it explores
        t += dt
        reply = session.sample(message(session, t))
    assert reply["state"] == "exploring" and reply["reduced"]["theta_sp"][0] < reply["reduced"]["theta_sp"][1]


def test_an_address_that_is_not_one_is_one_line(scenario):
    with pytest.raises(LiveError, match="expected HOST:PORT"):
        serve(LiveAdapter(scenario), "localhost")
    with pytest.raises(LiveError, match="no \\[inner\\] loop"):
        LiveAdapter(load_scenario("quick", assignments=["inner=off"]))


def test_a_rig_that_never_reconnects_is_one_line_from_the_adapter(tmp_path):
    adapt = cli("adapt", "quick", "--set", "duration=150", "--live", "127.0.0.1:0", "--wait", "1",
                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    address = re.search(r"listening on (\S+)", adapt.stderr.readline()).group(1)
    import socket
    with socket.create_connection(tuple([address.split(":")[0], int(address.split(":")[1])])) as sock:
        sock.sendall(b'{"t": 0.0, "y": {}}\n')
        sock.recv(4096)
    _, err = adapt.communicate(timeout=120)
    assert adapt.returncode == 1
    assert err.strip().splitlines()[-1].startswith("codesign adapt: the rig's connection dropped before its first sample")
    assert "Traceback" not in err


@pytest.mark.slow
def test_adapt_live_over_a_pipe_with_the_rig_as_its_other_end(in_process):
    adapt = cli("adapt", "quick", "--set", "duration=150", "--live", "-", stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    rig = cli("rig", "quick", "--set", "duration=150", "--connect", "-", "--speed", "1000", stdin=adapt.stdout,
              stdout=adapt.stdin, stderr=subprocess.PIPE)
    adapt.stdin.close()
    adapt.stdout.close()
    rig_err, adapt_err = rig.stderr.read(), adapt.stderr.read()  # the pipes' ends belong to the two processes
    rig.wait(600)
    adapt.wait(60)
    assert rig.returncode == 0 and adapt.returncode == 0, rig_err + adapt_err
    assert f"J = {in_process.J:.6g}" in rig_err and f"{in_process.J:.5g}" in adapt_err


@pytest.mark.slow
def test_adapt_live_against_the_rig_at_20x_converges_inside_the_in_process_reduced_interval():
    """docs/studies.md (a): its outermost starts (2 and 18 deg; each start costs some 50 s of CPU),
    the rig paced at 20x real time over TCP, the two adapter-rig pairs at once (two rigs in a lab)."""
    from dataclasses import replace

    starts = [2, 18]
    scenario = load_scenario("adapt_stationary")
    spec = scenario.adapter
    pairs = {}
    for start in starts:
        adapt = cli("adapt", "adapt_stationary", "--start", f"theta_sp={start}", "--live", "127.0.0.1:0",
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        address = re.search(r"listening on (\S+)", adapt.stderr.readline()).group(1)
        rig = cli("rig", "adapt_stationary", "--set", f"theta_sp={start}", "--connect", address, "--speed", "20",
                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        pairs[start] = (adapt, rig)
    for start, (adapt, rig) in pairs.items():
        config = scenario.episode_config()
        config.trace_every = 0
        config.adapter = replace(spec, initial=(scenario.controller_specs["theta_sp"].to_si(start),))
        expected = run_episode_on(scenario.fmu_path(), config)
        lo, hi = (scenario.typed_controller(expected.adapter_report[k])["theta_sp"]
                  for k in ("reduced_lower", "reduced_upper"))
        rig_out, rig_err = rig.communicate(timeout=900)
        out, err = adapt.communicate(timeout=60)
        assert rig.returncode == 0 and adapt.returncode == 0, rig_err + err
        converged = float(re.search(r"theta_sp = ([-0-9.e]+)", rig_out).group(1))
        assert lo <= converged <= hi, start
        assert f"theta_sp [{lo:.4g}, {hi:.4g}]" in out


@pytest.mark.slow  # the live rig end to end: a BAT RGP-C episode over TCP
def test_a_sample_without_its_index_gets_the_scenarios_index_of_its_outputs(scenario, in_process):
    """The rig's samples stripped of j: the adapter computes J_inst itself and reaches the same episode."""
    from codesign.live import Connection

    send = Connection.send

    def without_index(self, message):
        if "y" in message:
            message = {k: v for k, v in message.items() if k != "j"}
        send(self, message)

    Connection.send = without_index
    try:
        session, result, _ = live_run(scenario)
    finally:
        Connection.send = send
    assert result.J == in_process.J and result.controller == in_process.controller
