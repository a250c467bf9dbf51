"""Run a function over many items in parallel, yielding results as they
finish.  Processes, not threads: fmpy is not thread-safe.

Three executors share one interface::

    with make_executor(workers=4) as ex:
        for index, result in ex.map(fn, items, shared_file="plant.fmu"):
            if isinstance(result, TaskFailure):
                ...                      # that item failed; the others go on
            store(index, result)         # each result as soon as it ends

- :class:`SerialExecutor` runs in this process, in order (debugging).
- :class:`LocalExecutor` keeps a pool of worker processes; a worker
  that dies (signal, ``os._exit``, segfault, OOM kill) takes only its own
  item with it and is replaced.
- :class:`DaskExecutor` runs on a ``distributed`` cluster: a local one
  (``"local"``) or a scheduler address.

``fn`` must be an importable module-level function (workers are separate
processes that import it by name; a lambda, a closure or a function defined
in an interactive ``__main__`` cannot be sent).  Items and results must be
picklable.  With ``shared_file`` (a path every call needs, such as an FMU)
``fn`` is called as ``fn(local_path, item)``, where ``local_path`` is valid on
the worker that runs it; without it as ``fn(item)``.

An exception raised by ``fn``, or a worker process that dies, never aborts a
map: that item yields a :class:`TaskFailure` in place of its result.
"""
from __future__ import annotations

import contextlib
import ctypes
import hashlib
import logging
import multiprocessing
import multiprocessing.connection
import os
import pathlib
import pickle
import select
import signal
import stat
import sys
import tempfile
import threading
import time
import traceback as _traceback
import uuid
import weakref
from collections import deque
from dataclasses import dataclass

__all__ = ["TaskFailure", "SerialExecutor", "LocalExecutor", "DaskExecutor", "make_executor", "default_workers",
           "start_method"]

log = logging.getLogger(__name__)

#: Set to "1" in every worker process: the workers already fill the cores,
#: and threaded BLAS on small matrices made parallel runs five times slower.
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@dataclass(frozen=True)
class TaskFailure:
    """Returned by ``map`` in place of the result of an item that failed.

    Attributes
    ----------
    kind : str
        ``"crashed"``: the worker process died while running the item
        (signal, ``os._exit``, segfault, OOM kill); ``"error"``: ``fn``
        raised (or the task or its result could not be transported).
    message : str
        One line for logs and reports, e.g. ``"worker process died (signal
        9, SIGKILL)"`` or ``"ValueError: bad gain (raised in f at mod.py:12)"``.
    traceback : str
        The formatted traceback for ``"error"`` (empty when unknown).
    """

    kind: str
    message: str
    traceback: str = ""

    @property
    def ok(self) -> bool:
        """Always False, so callers may test ``result.ok`` on any result."""
        return False


def default_workers() -> int:
    """The number of cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def make_executor(workers: int | None = None, dask: str | None = None):
    """The executor for a ``--workers`` / ``--dask`` pair of options.

    Parameters
    ----------
    workers : int, optional
        Worker processes; ``None`` or ``0``: one per core.  Even ``1`` is a
        worker process, so that a crashing item cannot take the study with
        it (:class:`SerialExecutor` is there for in-process debugging).
    dask : str, optional
        ``None``: a :class:`LocalExecutor`; ``"local"``: a
        :class:`DaskExecutor` on a new local cluster of ``workers``
        single-threaded processes; ``"tcp://host:port"``: a
        :class:`DaskExecutor` on that scheduler.
    """
    workers = workers or None
    if dask:
        return DaskExecutor(None if dask == "local" else dask, workers)
    return LocalExecutor(workers)


def _describe(exc: BaseException) -> str:
    """``"Type: message (raised in f at file.py:12)"``, the last line of the
    traceback plus where it was raised."""
    text = "".join(_traceback.format_exception_only(type(exc), exc)).strip()
    frames = _traceback.extract_tb(exc.__traceback__)
    if frames:
        last = frames[-1]
        text += f" (raised in {last.name} at {os.path.basename(last.filename)}:{last.lineno})"
    return text


def _error(exc: BaseException) -> TaskFailure:
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None and tb.tb_frame.f_code.co_filename == __file__:
        tb = tb.tb_next  # the frames of this module only run fn
    return TaskFailure("error", _describe(exc), "".join(_traceback.format_exception(type(exc), exc, tb)))


def _death_message(exitcode) -> str:
    if exitcode is None:
        return "worker process died (exit status unknown)"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown signal"
        return f"worker process died (signal {-exitcode}, {name})"
    return f"worker process died (exit code {exitcode})"


def _shared_path(shared_file) -> str | None:
    if shared_file is None:
        return None
    path = pathlib.Path(shared_file)
    if not path.is_file():
        raise FileNotFoundError(f"shared_file {str(path)!r} is not a file")
    return str(path.resolve())


class _Executor:
    workers: int

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialExecutor(_Executor):
    """In this process, in order (debugging, a single item, tests).

    Same contract as the others: an exception raised by ``fn`` yields a
    :class:`TaskFailure`; a crash of ``fn`` is a crash of this process.
    """

    workers = 1

    def map(self, fn, items, shared_file=None):
        """Yields ``(index, result_or_TaskFailure)`` in item order."""
        shared = _shared_path(shared_file)
        return self._map(fn, items, () if shared is None else (shared,))

    @staticmethod
    def _map(fn, items, prefix):
        for i, item in enumerate(items):
            try:
                result = fn(*prefix, item)
            except Exception as exc:
                result = _error(exc)
            yield i, result


# ---------------------------------------------------------------- local pool

_PR_SET_PDEATHSIG = 1


def _die_with_owner(owner_pid: int):
    """The worker ends when the executor's process does, however it ends, so
    a killed study leaves no workers.  A spawned worker's parent is that
    process: on Linux the kernel sends it SIGKILL when its parent (the thread
    that started it) dies.  A fork server's worker is the server's child, and
    the server outlives the executor's process while its workers hold its
    pipe: a thread of the worker waits for the owner to exit and ends it."""
    if os.getppid() != owner_pid:
        threading.Thread(target=_exit_when_gone, args=(owner_pid,), name="owner-watch", daemon=True).start()
        return
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != owner_pid:  # the parent died before prctl took effect
        os._exit(1)


def _exit_when_gone(pid: int):
    try:
        handle = os.pidfd_open(pid)  # Linux 5.3: readable once the process has exited
    except (AttributeError, OSError):
        handle = None
    if handle is not None:
        select.select([handle], [], [])
        os._exit(1)
    while True:  # pragma: no cover - no pidfd: poll
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:
            pass
        time.sleep(0.2)


def _worker_main(conn, owner_pid: int, environ: dict):
    """A LocalExecutor worker: receive one pickled ``(fn, args)``, reply with
    ``("ok", result)`` or ``("error", TaskFailure)``, repeat; exit on an empty
    message or on EOF (the parent closed the pipe or died).  ``environ``: the
    executor's environment when it started this worker (a fork server's
    children would otherwise keep the environment the server started with)."""
    _die_with_owner(owner_pid)
    os.environ.clear()
    os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    while True:
        try:
            message = conn.recv_bytes()
        except (EOFError, OSError):
            return
        if not message:
            return
        try:
            fn, args = pickle.loads(message)
        except Exception as exc:
            failure = _error(exc)
            reply = ("error", TaskFailure("error", "the task could not be loaded in the worker process ("
                                          + failure.message + "); functions passed to map must be importable "
                                          "module-level functions", failure.traceback))
        else:
            try:
                reply = ("ok", fn(*args))
            except Exception as exc:
                reply = ("error", _error(exc))
        try:
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            failure = _error(exc)
            data = pickle.dumps(("error", TaskFailure("error", "the result could not be pickled ("
                                                      + failure.message + ")", failure.traceback)))
        del message, reply
        try:
            conn.send_bytes(data)
        except OSError:
            return
        del data


@contextlib.contextmanager
def _environment(values):
    """os.environ updated with ``values`` for the duration (a spawned child,
    and the fork server started with the first worker, inherit the
    environment at start, before they import numpy)."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Worker:
    __slots__ = ("process", "conn", "index", "done")

    def __init__(self, process, conn):
        self.process = process
        self.conn = conn
        self.index = None  # the item it is running
        self.done = 0  # items it has finished


def _terminate(pool, timeout=1.0):
    """Ends every worker in ``pool`` (a list of _Worker) and empties it."""
    for w in pool:
        with contextlib.suppress(Exception):
            w.process.terminate()
    for w in pool:
        with contextlib.suppress(Exception):
            w.process.join(timeout)
            if w.process.is_alive():
                w.process.kill()
                w.process.join(timeout)
        with contextlib.suppress(Exception):
            w.conn.close()
    pool.clear()


def start_method() -> str:
    """How :class:`LocalExecutor` starts its workers: ``"forkserver"`` where
    the platform has it, else ``"spawn"``.  A fork server is a fresh,
    single-threaded process (so forking it is safe whatever threads this
    process runs) that imports the mapped function's module once; each
    worker is a fork of it, where a spawned worker imports numpy, scipy and
    fmpy again (most of a second of CPU each)."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


class LocalExecutor(_Executor):
    """A pool of worker processes (``workers``; None or 0: one per core),
    forked from a fork server (:func:`start_method`; it imports the first
    mapped function's module, and sets multiprocessing's fork-server
    preload list to it) or spawned.

    ``map(fn, items, shared_file=None)`` yields ``(index, result)`` in
    completion order.  Workers live as long as the executor, so a worker's
    cached FMU instance is reused across items (and across maps), and run
    with one BLAS thread each (:data:`BLAS_ENV`).

    Crash semantics: each worker runs one item at a time over its own pipe.
    A worker that dies while running an item (signal, ``os._exit``,
    segfault, OOM kill) yields ``TaskFailure("crashed", "worker process died
    (signal 9, SIGKILL)")`` for that item only; a replacement worker is
    started for the items still to run.  An exception raised by ``fn``
    yields ``TaskFailure("error", ...)`` and the worker keeps going.

    Stopping early (breaking out of the loop over ``map``, an exception or
    KeyboardInterrupt in it, ``close()``) terminates the workers.  Workers
    also die with this process: forked ones as soon as it exits (a thread
    of theirs waits for it), spawned ones on Linux through
    ``PR_SET_PDEATHSIG`` (which fires when the *thread* that started them
    ends, so use an executor from a long-lived thread), and all on EOF of
    their pipe.  Each worker
    takes this process's environment as it was when the worker started.
    One map at a time per executor.
    """

    def __init__(self, workers: int | None = None):
        self.workers = int(workers) if workers else default_workers()  # None or 0: one per core
        if self.workers < 1:
            raise ValueError(f"LocalExecutor needs at least 1 worker, got {workers!r}")
        self._ctx = multiprocessing.get_context(start_method())
        self._pool: list[_Worker] = []  # live workers
        self._mapping = False
        self._closed = False
        self._finalizer = weakref.finalize(self, _terminate, self._pool)

    def map(self, fn, items, shared_file=None):
        """Yields ``(index, result_or_TaskFailure)`` in completion order, for
        every item exactly once.  ``fn`` must be an importable module-level
        function; with ``shared_file`` it is called as ``fn(path, item)``."""
        if self._closed:
            raise RuntimeError("LocalExecutor.map after close()")
        try:
            pickle.dumps(fn)
        except Exception as exc:
            raise TypeError(f"map needs an importable module-level function, got {fn!r} "
                            f"({type(exc).__name__}: {exc})") from None
        shared = _shared_path(shared_file)
        return self._map(fn, items, () if shared is None else (shared,))

    def _spawn(self, fn) -> _Worker:
        module = getattr(fn, "__module__", None)
        if self._ctx.get_start_method() == "forkserver" and module not in (None, "__main__"):
            self._ctx.set_forkserver_preload([module])  # read when the server starts
        parent_conn, child_conn = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(target=_worker_main, args=(child_conn, os.getpid(), {**os.environ, **BLAS_ENV}),
                                    name="codesign-worker", daemon=True)
        with _environment(BLAS_ENV):
            process.start()
        child_conn.close()
        worker = _Worker(process, parent_conn)
        self._pool.append(worker)
        log.debug("started worker process %d", process.pid)
        return worker

    def _discard(self, worker: _Worker):
        self._pool.remove(worker)
        with contextlib.suppress(Exception):
            worker.process.join(1.0)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(1.0)
        with contextlib.suppress(Exception):
            worker.conn.close()

    def _collect(self, worker: _Worker):
        """The outcome of the item ``worker`` was running (its pipe or its
        sentinel is ready)."""
        try:
            if not worker.conn.poll():
                raise EOFError
            status, value = worker.conn.recv()
        except (EOFError, OSError):
            worker.process.join(5.0)
            failure = TaskFailure("crashed", _death_message(worker.process.exitcode))
            log.warning("item %d: %s (pid %d)", worker.index, failure.message,
                        worker.process.pid)
            self._discard(worker)
            return failure
        except Exception as exc:  # the whole message was read: the worker is fine
            failure = _error(exc)
            value = TaskFailure("error", "the result could not be unpickled (" + failure.message + ")",
                                failure.traceback)
        worker.done += 1
        return value

    def _map(self, fn, items, prefix):
        if self._mapping:
            raise RuntimeError("a map is already running on this executor; finish or close it first")
        self._mapping = True
        pending = iter(enumerate(items))
        exhausted = False
        retry = deque()  # (index, task) sent to a worker that turned out to have died idle
        running: dict[_Worker, int] = {}
        for w in [w for w in self._pool if not w.process.is_alive()]:
            self._discard(w)
        idle = list(self._pool)
        finished = False

        def refill():
            """Gives an item to every idle worker, starting workers up to
            ``self.workers``; returns the failures to yield now."""
            nonlocal exhausted
            now = []
            while retry or not exhausted:
                if not idle and len(self._pool) >= self.workers:
                    break
                if retry:
                    i, task = retry.popleft()
                else:
                    try:
                        i, item = next(pending)
                    except StopIteration:
                        exhausted = True
                        break
                    try:
                        task = pickle.dumps((fn, (*prefix, item)), protocol=pickle.HIGHEST_PROTOCOL)
                    except Exception as exc:
                        failure = _error(exc)
                        now.append((i, TaskFailure("error", "the item could not be pickled (" + failure.message
                                                   + ")", failure.traceback)))
                        continue
                worker = idle.pop() if idle else self._spawn(fn)
                try:
                    worker.conn.send_bytes(task)
                except OSError:  # the worker has died without an item
                    fresh = worker.done == 0
                    self._discard(worker)
                    if fresh:  # it could not even start: a failure of this item, so this ends
                        now.append((i, TaskFailure("crashed", _death_message(worker.process.exitcode)
                                                   + " before running the item")))
                    else:
                        retry.append((i, task))
                    continue
                worker.index = i
                running[worker] = i
            return now

        try:
            yield from refill()
            while running:
                waitables = {}
                for w in running:
                    waitables[w.conn] = w
                    waitables[w.process.sentinel] = w
                ready = multiprocessing.connection.wait(list(waitables))
                if self._closed:
                    raise RuntimeError("the executor was closed during map")
                done = []
                for w in {waitables[r] for r in ready}:
                    i = running.pop(w)
                    done.append((i, self._collect(w)))
                    w.index = None
                    if w in self._pool:
                        idle.append(w)
                # the next items go out before the results are yielded, so the
                # workers keep going while the caller stores them
                done += refill()
                yield from done
            finished = True
        finally:
            self._mapping = False
            if not finished:
                _terminate(self._pool)

    def close(self):
        """Stops the workers (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._mapping:
            _terminate(self._pool)
            return
        for w in self._pool:
            with contextlib.suppress(OSError):
                w.conn.send_bytes(b"")
        for w in self._pool:
            w.process.join(2.0)
        _terminate(self._pool)


# ---------------------------------------------------------------------- dask

def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        from .errors import ToolchainError

        raise ToolchainError("the Dask executor needs the 'distributed' package, which is not installed: "
                             "pip install 'codesign[dask]'") from exc
    return distributed


#: Per worker process: sha256 -> local path of a shared file already in place.
_SHARED_FILES: dict[str, str] = {}
#: Per worker process: sha256 -> times the file was written by this process
#: (at most once; read by the tests).
_SHARED_WRITES: dict[str, int] = {}


def _private_shared_root() -> pathlib.Path:
    """``<tempdir>/codesign-shared-<uid>``, made with mode 0700; used only if
    it is a real directory (no symlink) owned by this user and closed to
    others, else a fresh private one of this process: on a shared host
    another user must not be able to plant the binary a worker loads."""
    root = pathlib.Path(tempfile.gettempdir()) / f"codesign-shared-{os.getuid()}"
    with contextlib.suppress(FileExistsError):
        os.mkdir(root, 0o700)
    st = os.lstat(root)
    if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o077:
        return root
    log.warning("%s is not a private directory of this user (a symlink, another owner, or open to others): "
                "using a new private one", root)
    return pathlib.Path(tempfile.mkdtemp(prefix="codesign-shared-"))


def _matches(path, sha: str) -> bool:
    try:
        with open(path, "rb", opener=lambda p, flags: os.open(p, flags | os.O_NOFOLLOW)) as fh:
            return hashlib.sha256(fh.read()).hexdigest() == sha
    except OSError:
        return False


def _shared_file_on_worker(data: bytes, sha: str, name: str) -> str:
    """The local copy of a shared file on this worker, in a private folder
    (``<tempdir>/codesign-shared-<uid>/<sha256>/<name>``), written once
    per worker process (atomically: a temporary file renamed into place; a
    complete copy left there by another process of this user is reused) and
    its sha256 checked every time an item needs it."""
    path = _SHARED_FILES.get(sha)
    if path is not None and _matches(path, sha):
        return path
    folder = _private_shared_root() / sha
    target = folder / name
    if not _matches(target, sha):
        folder.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        _SHARED_WRITES[sha] = _SHARED_WRITES.get(sha, 0) + 1
    _SHARED_FILES[sha] = str(target)
    return str(target)


def _dask_call(fn, item, shared=None, sha=None, name=None):
    """Runs ``fn`` on a Dask worker (``shared``: the scattered bytes of the
    shared file); an exception becomes a TaskFailure here, where its
    traceback is."""
    try:
        if shared is None:
            return fn(item)
        return fn(_shared_file_on_worker(shared, sha, name), item)
    except Exception as exc:
        return _error(exc)


class DaskExecutor(_Executor):
    """Items as tasks on a Dask ``distributed`` cluster.

    Parameters
    ----------
    address : str, optional
        ``None`` or ``"local"``: start a LocalCluster on 127.0.0.1 with
        ``workers`` single-threaded worker processes, no dashboard, one BLAS
        thread per worker, and no retry of a task whose worker died
        (allowed-failures 0), closed with the executor.  Otherwise the
        address of a running scheduler (``"tcp://host:port"``); its own
        allowed-failures applies (Dask's default reruns a crashing task on
        up to three more workers before giving up).
    workers : int, optional
        Local cluster size (default: one per core); for a remote scheduler
        the most items kept in flight (default: its worker threads at
        connection).

    Crash semantics: a worker process that dies while running an item
    yields ``TaskFailure("crashed")`` for it (Dask's KilledWorker); the
    nanny restarts the worker.  No more items are in flight than there are
    live worker threads (at most ``workers``), so a single-threaded worker
    holds only the item it runs and its crash takes no other item with it;
    while a worker restarts, its share waits here.  An exception raised by ``fn`` yields
    ``TaskFailure("error")``.  Breaking out of ``map`` cancels the items
    not yet finished.

    ``shared_file`` is read once here, scattered to every worker and written
    once per worker process to
    ``<tempdir>/codesign-shared/<sha256>/<file name>``; ``fn`` receives that
    path.
    """

    def __init__(self, address: str | None = None, workers: int | None = None):
        distributed = _import_distributed()
        self.address = address
        self._cluster = None
        if address is None or address == "local":
            import dask

            n = int(workers) if workers else default_workers()
            if n < 1:
                raise ValueError(f"DaskExecutor needs at least 1 worker, got {workers!r}")
            environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **BLAS_ENV}
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
                self._cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                    # no dashboard; its HTTP server on a free port, not 8787 (two local clusters at once)
                    dashboard_address="127.0.0.1:0", scheduler_kwargs={"allowed_failures": 0, "dashboard": False},
                    env=dict(BLAS_ENV),
                    silence_logs=logging.ERROR)
            try:
                self._client = distributed.Client(self._cluster, set_as_default=False)
            except BaseException:
                self._cluster.close()
                raise
            self.workers = n
        else:
            try:
                self._client = distributed.Client(address, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                from .errors import ExecutorError

                raise ExecutorError(f"cannot reach the Dask scheduler at {address} ({exc}): start one "
                                    "(`dask scheduler` and `dask worker ADDRESS`) or use --dask local") from None
            self.workers = int(workers) if workers else max(1, sum(self._client.nthreads().values()))
        self._closed = False

    @property
    def client(self):
        """The ``distributed.Client`` (for a dashboard link or diagnostics)."""
        return self._client

    def map(self, fn, items, shared_file=None):
        """Yields ``(index, result_or_TaskFailure)`` in completion order, for
        every item exactly once.  With ``shared_file`` ``fn`` is called as
        ``fn(local_path, item)`` on the worker."""
        if self._closed:
            raise RuntimeError("DaskExecutor.map after close()")
        shared = None
        if shared_file is not None:
            path = pathlib.Path(_shared_path(shared_file))
            data = path.read_bytes()
            shared = (data, hashlib.sha256(data).hexdigest(), path.name)
        return self._map(fn, items, shared)

    def _map(self, fn, items, shared):
        distributed = _import_distributed()
        from distributed.scheduler import KilledWorker

        client = self._client
        label = getattr(fn, "__name__", "task")
        run = uuid.uuid4().hex[:8]
        pending = iter(enumerate(items))
        retry = deque()
        futures = {}  # future -> (index, item, times it was lost from the cluster)
        scattered = None
        completed = distributed.as_completed(loop=client.loop)

        scattered_to = None  # the workers that held the scattered bytes

        def submit(i, item, lost, live):
            nonlocal scattered, scattered_to
            if shared is None:
                extra = ()
            else:
                # a task runs only where its data is: a worker that (re)joined
                # since the last broadcast gets the bytes too
                if scattered is None or scattered.status != "finished" or not set(live) <= scattered_to:
                    scattered = client.scatter(shared[0], broadcast=True, hash=False)
                    scattered_to = set(client.who_has(scattered).get(scattered.key, ())) or set(live)
                extra = (scattered, shared[1], shared[2])
            future = client.submit(_dask_call, fn, item, *extra, pure=False, key=f"{label}-{run}-{i}-{lost}")
            futures[future] = (i, item, lost)
            completed.add(future)

        exhausted = False

        def refill():
            """Submits items up to one per live worker thread (at most
            ``workers``), so that a single-threaded worker never holds an item
            it is not running: the scheduler would fail that item too if the
            worker died.  Returns that number."""
            nonlocal exhausted
            live = client.nthreads()
            room = min(self.workers, sum(live.values()))
            while len(futures) < room:
                if retry:
                    submit(*retry.popleft(), live)
                    continue
                try:
                    i, item = next(pending)
                except StopIteration:
                    exhausted = True
                    return room
                submit(i, item, 0, live)
            return room

        try:
            room = refill()
            while futures or retry or not exhausted:
                if not futures:
                    time.sleep(0.2)  # no live worker (yet): wait for one
                    room = refill()
                    continue
                if (retry or not exhausted) and room < self.workers:
                    # short of workers (one is restarting): look again soon
                    deadline = time.monotonic() + 0.5
                    while not completed.has_ready() and time.monotonic() < deadline:
                        time.sleep(0.02)
                    batch = completed.next_batch(block=False) if completed.has_ready() else []
                else:
                    batch = [next(completed)]
                done = []
                for future in batch:
                    i, item, lost = futures.pop(future)
                    result = self._outcome(future, KilledWorker)
                    future.release()
                    if result is None:  # lost, not failed: run it again
                        if lost < 2:
                            retry.append((i, item, lost + 1))
                            continue
                        result = TaskFailure("crashed", "the item (or the shared file it needs) was lost from "
                                             "the cluster three times")
                    done.append((i, result))
                # the next items go out before the results are yielded
                room = refill()
                yield from done
        finally:
            if futures:
                with contextlib.suppress(Exception):
                    client.cancel(list(futures), force=True)
            if scattered is not None:
                with contextlib.suppress(Exception):
                    scattered.release()

    @staticmethod
    def _outcome(future, KilledWorker):
        """The result or TaskFailure of a finished future; None when it was
        cancelled by the cluster (a lost dependency: run it again)."""
        status = future.status
        if status == "finished":
            try:
                return future.result()
            except Exception as exc:
                failure = _error(exc)
                return TaskFailure("error", "the result could not be received (" + failure.message + ")",
                                   failure.traceback)
        if status in ("cancelled", "lost"):
            return None
        try:
            exc = future.exception()
        except Exception as exc2:  # cancelled meanwhile
            log.debug("future %s: %s", future.key, exc2)
            return None
        if isinstance(exc, KilledWorker):
            worker = getattr(getattr(exc, "last_worker", None), "address", "?")
            tries = getattr(exc, "allowed_failures", 0) + 1
            attempts = "" if tries == 1 else f" on {tries} workers in turn"
            message = f"worker process died while running the item{attempts} (dask worker {worker})"
            log.warning("%s: %s", future.key, message)
            return TaskFailure("crashed", message)
        tb = future.traceback()
        text = "".join(_traceback.format_exception(type(exc), exc, tb)) if tb is not None else ""
        return TaskFailure("error", _describe(exc.with_traceback(tb) if tb is not None else exc), text)

    def close(self):
        """Closes the client, and the local cluster if this executor made it."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
