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
codesign code).

    CODESIGN_TESTS_SPAWN=1 pytest ...   # every command line as a real `python -m codesign.cli`
"""
from __future__ import annotations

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

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
PRELOAD = ("codesign.cli", "codesign.api", "codesign.report", "fmpy", "control")
SPAWN = os.environ.get("CODESIGN_TESTS_SPAWN") == "1" or not hasattr(os, "fork")


# -- the client (the test process) -------------------------------------------------------------------------

class ForkedProcess:
    """One command line in a forked child: ``pid``, ``poll()``, ``wait(timeout)``, ``kill()``, ``returncode``."""

    def __init__(self, server_path, argv, cwd, env, stdin, stdout, stderr):
        self.argv = argv
        self.returncode = None
        self._conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._conn.connect(server_path)
        request = dict(argv=[str(a) for a in argv], cwd=str(cwd), env=dict(env), stdin=str(stdin),
                       stdout=str(stdout), stderr=str(stderr))
        self._conn.sendall((json.dumps(request) + "\n").encode())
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
        line = self._reply.readline()
        self.returncode = int(line) if line.strip() else -signal.SIGKILL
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
    request = json.loads(conn.makefile("r").readline())
    pid = os.fork()
    if pid == 0:
        conn.close()
        command(request)
    conn.sendall(f"{pid}\n".encode())
    _, status = os.waitpid(pid, 0)
    conn.sendall(f"{os.waitstatus_to_exitcode(status)}\n".encode())
    conn.close()
    os._exit(0)


def command(request):
    """Becomes ``python -m codesign.cli ARGV`` in the caller's folder, environment and streams."""
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    tempfile.tempdir = None  # TMPDIR as the caller has it
    for fd, (name, flags) in enumerate([("stdin", os.O_RDONLY), ("stdout", os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                                        ("stderr", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)]):
        opened = os.open(request[name], flags, 0o644)
        os.dup2(opened, fd)
        os.close(opened)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.argv = ["codesign", *request["argv"]]
    from codesign.cli import main

    raise SystemExit(main(request["argv"]))  # as `python -m codesign.cli`: atexit, flushed streams, exit code


if __name__ == "__main__":
    serve(sys.argv[1])
