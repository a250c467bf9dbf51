"""`codesign` command lines run in processes forked from one that has
imported codesign already.

The suite runs some 400 command lines end to end.  Started as
``python -m codesign.cli``, each spends most of a second importing numpy,
scipy, fmpy and python-control before it does anything.  A fork server
(this file run as a script, one per test process, started on first use)
imports them once, single-threaded, and forks a fresh process for every
command line: the child takes the caller's working directory, environment,
argv and standard streams and runs ``codesign.cli.main`` as
``python -m codesign.cli`` would, in a process of its own (its own exit
code, its own signals, its own caches: the server itself never runs any
codesign code).  The child ends without tearing down the modules it
inherited (0.6 s of CPU each).  A shell script's ``codesign`` can be one
too (``executable``: a small client on PATH that passes its own streams).

    CODESIGN_TESTS_SPAWN=1 pytest ...   # every command line as a real `python -m codesign.cli`
"""
from __future__ import annotations

import atexit
import importlib
import json
import os
import pathlib
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import traceback

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
PRELOAD = ("codesign.cli", "codesign.api", "codesign.report", "fmpy", "control")
SPAWN = os.environ.get("CODESIGN_TESTS_SPAWN") == "1" or not hasattr(os, "fork")


# -- the client (the test process) -------------------------------------------------------------------------

def request(server_path, argv, cwd, env, streams):
    """Asks the server for ``codesign ARGV`` with the file descriptors ``streams`` as its standard
    input, output and error: the connection, on which the server says the pid, then the exit code."""
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    conn.connect(server_path)
    message = (json.dumps(dict(argv=[str(a) for a in argv], cwd=str(cwd), env=dict(env))) + "\n").encode()
    socket.send_fds(conn, [message[:1]], streams)  # the descriptors travel with the first byte
    conn.sendall(message[1:])
    return conn


def exit_code(line):
    """The exit code the server said (a dropped connection: its watcher was killed)."""
    return int(line) if line.strip() else -signal.SIGKILL


class ForkedProcess:
    """One command line in a forked child: ``pid``, ``poll()``, ``wait(timeout)``, ``kill()``, ``returncode``."""

    def __init__(self, server_path, argv, cwd, env, stdin, stdout, stderr):
        self.argv = argv
        self.returncode = None
        streams = [os.open(stdin, os.O_RDONLY)] + [os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                                                   for path in (stdout, stderr)]
        try:
            self._conn = request(server_path, argv, cwd, env, streams)
        finally:
            for fd in streams:
                os.close(fd)
        self._reply = self._conn.makefile("r")
        self.pid = int(self._reply.readline())

    def poll(self):
        if self.returncode is None and select.select([self._conn], [], [], 0)[0]:
            self._finish()
        return self.returncode

    def wait(self, timeout=None):
        if self.returncode is None:
            if not select.select([self._conn], [], [], timeout)[0]:
                raise subprocess.TimeoutExpired(self.argv, timeout)
            self._finish()
        return self.returncode

    def kill(self):
        if self.returncode is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def _finish(self):
        self.returncode = exit_code(self._reply.readline())
        self._reply.close()
        self._conn.close()


class ForkServer:
    """The fork server of this test process, started on first use."""

    _lock = threading.Lock()
    _process = None
    _path = None

    @classmethod
    def path(cls):
        with cls._lock:
            if cls._process is None or cls._process.poll() is not None:
                folder = tempfile.mkdtemp(prefix="codesign-fork-")  # a short path: AF_UNIX allows 107 bytes
                cls._path = os.path.join(folder, "server")
                cls._process = subprocess.Popen([sys.executable, str(pathlib.Path(__file__)), cls._path],
                                                stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                                                cwd=REPO)
                ready = cls._process.stdout.readline()
                if ready.strip() != "ready":
                    raise RuntimeError(f"the fork server did not start: {ready!r}")
            return cls._path

    @classmethod
    def stop(cls):
        with cls._lock:
            if cls._process is not None and cls._process.poll() is None:
                cls._process.kill()
                cls._process.wait()
            cls._process = None


def start(argv, stdout, stderr, cwd=REPO, env=None, stdin=os.devnull):
    """``codesign ARGV`` started with its streams on the given paths: a ForkedProcess, or a
    subprocess.Popen with CODESIGN_TESTS_SPAWN=1."""
    env = dict(os.environ if env is None else env)
    if SPAWN:
        streams = [open(p, mode) for p, mode in ((stdin, "r"), (stdout, "w"), (stderr, "w"))]
        try:
            return subprocess.Popen([sys.executable, "-m", "codesign.cli", *map(str, argv)], cwd=cwd, env=env,
                                    stdin=streams[0], stdout=streams[1], stderr=streams[2])
        finally:
            for stream in streams:
                stream.close()
    return ForkedProcess(ForkServer.path(), argv, cwd, env, stdin, stdout, stderr)


def run(argv, cwd=REPO, env=None, timeout=900, input=None) -> subprocess.CompletedProcess:
    """``codesign ARGV`` to its end, its output captured as text (subprocess.run's result)."""
    with tempfile.TemporaryDirectory(prefix="codesign-run-") as folder:
        out, err, into = (os.path.join(folder, name) for name in ("out", "err", "in"))
        stdin = os.devnull
        if input is not None:
            pathlib.Path(into).write_text(input)
            stdin = into
        proc = start(argv, out, err, cwd=cwd, env=env, stdin=stdin)
        try:
            code = proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
        return subprocess.CompletedProcess(["codesign", *map(str, argv)], code, pathlib.Path(out).read_text(),
                                           pathlib.Path(err).read_text())


# -- the server --------------------------------------------------------------------------------------------

def serve(path):
    for name in PRELOAD:
        importlib.import_module(name)
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(64)
    server.settimeout(1.0)
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the per-request children reap themselves
    parent = os.getppid()
    print("ready", flush=True)
    while os.getppid() == parent:  # the test process has gone: so does the server
        try:
            conn, _ = server.accept()
        except socket.timeout:
            continue
        if os.fork() == 0:
            server.close()
            conn.settimeout(None)
            watch(conn)
        conn.close()


def watch(conn):
    """The request's watcher: forks the command's process, says its pid, waits, says its exit code."""
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    first, streams, _, _ = socket.recv_fds(conn, 1, 3)
    asked = json.loads(first + conn.makefile("rb").readline())
    pid = os.fork()
    if pid == 0:
        conn.close()
        command(asked, streams)
    for fd in streams:
        os.close(fd)
    conn.sendall(f"{pid}\n".encode())
    _, status = os.waitpid(pid, 0)
    conn.sendall(f"{os.waitstatus_to_exitcode(status)}\n".encode())
    conn.close()
    os._exit(0)


def command(asked, streams):
    """Becomes ``python -m codesign.cli ARGV`` in the caller's folder, environment and streams."""
    os.chdir(asked["cwd"])
    os.environ.clear()
    os.environ.update(asked["env"])
    tempfile.tempdir = None  # TMPDIR as the caller has it
    for fd, stream in enumerate(streams):
        os.dup2(stream, fd)
        os.close(stream)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.argv = ["codesign", *asked["argv"]]
    from codesign.cli import main

    try:
        raise SystemExit(main(asked["argv"]))
    except SystemExit as exc:
        status = exit_status(exc.code)
    except KeyboardInterrupt:  # python prints the traceback and ends by the signal
        traceback.print_exc()
        status = -signal.SIGINT
    except BaseException:
        traceback.print_exc()
        status = 1
    # ends as `python -m codesign.cli` does (atexit functions, flushed streams, the exit status), without
    # tearing down the modules the server imported: that costs 0.6 s of CPU per command line
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    if status < 0:
        signal.signal(-status, signal.SIG_DFL)
        os.kill(os.getpid(), -status)
    os._exit(status)


def exit_status(code):
    """The exit status of ``SystemExit(code)``, as the interpreter makes it."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


# -- a `codesign` executable for scripts -------------------------------------------------------------------

SERVER_ENV = "CODESIGN_TESTS_FORK_SERVER"


def executable(folder) -> dict:
    """The environment under which a script's ``codesign`` is a command line forked from this test
    process's server: a ``codesign`` in ``folder``, first on PATH (with CODESIGN_TESTS_SPAWN=1, the
    installed one)."""
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    if SPAWN:
        return env
    shim = pathlib.Path(folder) / "codesign"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{pathlib.Path(__file__)}" --client "$@"\n')
    shim.chmod(0o755)
    return dict(env, PATH=f"{folder}{os.pathsep}{env['PATH']}", **{SERVER_ENV: ForkServer.path()})


def client(argv):
    """That ``codesign``: its own streams, folder and environment to the server; its exit code."""
    conn = request(os.environ[SERVER_ENV], argv, os.getcwd(), os.environ, [0, 1, 2])
    reply = conn.makefile("r")
    reply.readline()  # the pid
    code = exit_code(reply.readline())
    if code < 0:
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    sys.exit(code)


if __name__ == "__main__":
    if sys.argv[1] == "--client":
        client(sys.argv[2:])
    else:
        serve(sys.argv[1])
