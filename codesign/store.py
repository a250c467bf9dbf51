"""The study's store: one SQLite file in the run directory (stdlib sqlite3,
write-ahead log).  It holds the scenario as run, every proposed batch, every
episode as soon as it ends and every finished iteration, so that a study
killed at any moment resumes without rerunning a finished episode.

Only the study's main process writes; workers return their results to it.
A writer holds the run directory's lock (:class:`RunLock`) for as long as
the store is open, so a second run or resume of the same directory is
refused instead of running the same episodes twice.  A new store is written
whole (schema and metadata) under another name and renamed into place, so
a killed start leaves no half-made store behind.  Every write first checks
that the file is still the one opened: a store deleted or replaced mid-run
stops the run rather than losing its episodes without a word.
"""
from __future__ import annotations

import fcntl
import json
import os
import pathlib
import sqlite3
import sys
import time
from dataclasses import dataclass, field

from .errors import CodesignError

__all__ = ["Store", "StoreError", "EpisodeRecord", "RunLock", "STORE_NAME", "LOCK_NAME"]

STORE_NAME = "study.sqlite"
LOCK_NAME = ".codesign.lock"
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS batches (
    iteration INTEGER PRIMARY KEY,
    points TEXT NOT NULL,            -- JSON list of SI design vectors
    proposed_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS episodes (
    role TEXT NOT NULL,              -- 'batch', 'confirm', 'refine' or 'compare'
    iteration INTEGER NOT NULL,      -- outer iteration (-1 after the last)
    slot INTEGER NOT NULL,           -- index in the batch or comparison
    design TEXT NOT NULL,            -- JSON SI design vector
    status TEXT NOT NULL,            -- 'ok', 'failed' (the plant), 'error' (the episode raised), 'crashed' (its worker died)
    J REAL,
    optimum_variance REAL,           -- eq 90, of J_inst
    controller TEXT NOT NULL,        -- JSON converged controller parameters, SI
    convergence_time REAL,
    reason TEXT NOT NULL,
    seed INTEGER,
    simulated_seconds REAL NOT NULL,
    wall_seconds REAL NOT NULL,
    summary TEXT NOT NULL,           -- JSON EpisodeResult.summary()
    finished_at REAL NOT NULL,
    PRIMARY KEY (role, iteration, slot));
CREATE TABLE IF NOT EXISTS iterations (
    iteration INTEGER PRIMARY KEY,
    summary TEXT NOT NULL,           -- JSON row of the per-iteration table
    finished_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS fits (
    key TEXT PRIMARY KEY,            -- codesign.outer.fitmemo.fit_key of the fit's inputs
    value TEXT NOT NULL);            -- JSON list of the optimiser's result
"""


class StoreError(CodesignError, RuntimeError):
    """A run directory that cannot be used (missing, foreign, or of another version)."""


@dataclass
class EpisodeRecord:
    role: str
    iteration: int
    slot: int
    design: list
    status: str
    J: float | None
    optimum_variance: float | None = None
    controller: dict = field(default_factory=dict)
    convergence_time: float | None = None
    reason: str = ""
    seed: int | None = None
    simulated_seconds: float = 0.0
    wall_seconds: float = 0.0
    summary: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.status == "ok"


class RunLock:
    """The exclusive lock of a run directory (an flock on RUN_DIR/.codesign.lock,
    released when the process ends, however it ends), naming its holder."""

    def __init__(self, run_dir):
        self.path = pathlib.Path(run_dir) / LOCK_NAME
        flags = os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(self.path, flags, 0o600)
        except OSError as exc:
            raise StoreError(f"{self.path}: cannot open the run directory's lock ({exc.strerror}); "
                             "check the directory's permissions") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 512, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise StoreError(f"{self.path.parent}: in use by {holder}; wait for it to end (or stop it), "
                             "then resume") from None
        os.ftruncate(fd, 0)
        command = " ".join(["codesign", *sys.argv[1:3]]) if sys.argv and sys.argv[0] else "python"
        os.pwrite(fd, f"process {os.getpid()} ({command}, since {time.strftime('%Y-%m-%d %H:%M:%S')})".encode(), 0)
        self.fd = fd

    def release(self):
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None


class Store:
    """Open the store of a run directory.

    ``create=True`` creates it, with ``meta`` written in the same
    transaction (StoreError if the directory holds one); ``exclusive=True``
    opens an existing one for writing.  Both take the directory's
    :class:`RunLock` first and hold it until :meth:`close`.  Without either
    the store is opened to read it (report, export) beside a running study."""

    def __init__(self, run_dir, create=False, meta=None, exclusive=False):
        self.run_dir = pathlib.Path(run_dir)
        self.path = self.run_dir / STORE_NAME
        self.lock = None
        if create:
            try:
                self.run_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"{self.run_dir}: cannot create the run directory ({exc.strerror})") from None
        elif not self.path.is_file():
            raise StoreError(f"{self.run_dir}: no study here ({STORE_NAME} not found)")
        if create or exclusive:
            self.lock = RunLock(self.run_dir)
        try:
            if create:
                self._create(meta or {})
            self._open()
        except BaseException:
            if self.lock is not None:
                self.lock.release()
            raise

    def _create(self, meta):
        if self.path.exists():
            try:
                Store(self.run_dir).close()
            except StoreError as exc:
                raise StoreError(f"{exc}: remove it or choose another --out") from None
            raise StoreError(f"{self.run_dir}: already holds a study ({STORE_NAME}); continue it with "
                             f"`codesign resume {self.run_dir}` or choose another --out")
        staging = self.run_dir / f"{STORE_NAME}.new"  # a killed start leaves only this, removed here next time
        for stale in (staging, *(staging.with_name(staging.name + s) for s in ("-journal", "-wal", "-shm"))):
            stale.unlink(missing_ok=True)
        try:
            db = sqlite3.connect(staging, isolation_level=None)
            try:
                db.executescript(_SCHEMA)
                with db:
                    db.executemany("INSERT INTO meta VALUES (?, ?)", [
                        (k, json.dumps(v)) for k, v in {"schema_version": SCHEMA_VERSION, "created": time.time(),
                                                        **meta}.items()])
            finally:
                db.close()
            os.rename(staging, self.path)
        except (OSError, sqlite3.Error) as exc:
            staging.unlink(missing_ok=True)
            raise StoreError(f"{self.path}: cannot create the store ({getattr(exc, 'strerror', None) or exc})") \
                from None

    def _open(self):
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None)
            self.identity = _identity(self.path)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: a killed process loses nothing committed
            self._db.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a codesign store ({exc})") from None
        if self.meta("schema_version") != SCHEMA_VERSION:
            raise StoreError(f"{self.path}: store schema version {self.meta('schema_version')!r}, "
                             f"this codesign reads version {SCHEMA_VERSION}")

    def close(self):
        self._db.close()
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def check_same(self):
        """StoreError unless the store file is still the one opened (not
        deleted, moved away or replaced since)."""
        try:
            now = _identity(self.path)
        except OSError:
            now = None
        if now != self.identity:
            what = "was deleted" if now is None else "was replaced by another file"
            raise StoreError(f"{self.path} {what} while the study ran: stopped without writing result.json; "
                             "the episodes written since are lost")

    # -- metadata ------------------------------------------------------
    def set_meta(self, **values):
        self.check_same()
        with self._db:
            self._db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                 [(k, json.dumps(v)) for k, v in values.items()])

    def meta(self, key, default=None):
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    # -- batches -------------------------------------------------------
    def save_batch(self, iteration, points):
        self.check_same()
        with self._db:
            self._db.execute("INSERT INTO batches VALUES (?, ?, ?)",
                             (iteration, json.dumps([list(map(float, p)) for p in points]), time.time()))

    def batch(self, iteration):
        row = self._db.execute("SELECT points FROM batches WHERE iteration = ?", (iteration,)).fetchone()
        return None if row is None else json.loads(row[0])

    # -- episodes ------------------------------------------------------
    def save_episode(self, r: EpisodeRecord, replace=False):
        """Stores an episode; ``replace``: over a stored attempt of the same
        (role, iteration, slot) whose worker died (a retry)."""
        self.check_same()
        with self._db:
            self._db.execute(
                f"INSERT {'OR REPLACE ' if replace else ''}INTO episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (r.role, r.iteration, r.slot, json.dumps(list(map(float, r.design))), r.status, r.J,
                 r.optimum_variance, json.dumps(r.controller), r.convergence_time, r.reason, r.seed,
                 r.simulated_seconds, r.wall_seconds, json.dumps(r.summary), time.time()))

    def episodes(self, role=None, iteration=None, by_finish=False) -> list[EpisodeRecord]:
        """Stored episodes, by (iteration, role, slot) or in the order they finished."""
        query, args = "SELECT * FROM episodes", []
        clauses = []
        if role is not None:
            clauses.append("role = ?")
            args.append(role)
        if iteration is not None:
            clauses.append("iteration = ?")
            args.append(iteration)
        if clauses:
            query += " WHERE " + " AND ".join(clauses)
        query += " ORDER BY finished_at" if by_finish else " ORDER BY iteration, role, slot"
        out = []
        for row in self._db.execute(query, args):
            (role_, it, slot, design, status, J, var, controller, t_c, reason, seed, sim, wall, summary, _) = row
            out.append(EpisodeRecord(role_, it, slot, json.loads(design), status, J, var, json.loads(controller),
                                     t_c, reason, seed, sim, wall, json.loads(summary)))
        return out

    # -- iterations ----------------------------------------------------
    def save_iteration(self, iteration, summary: dict):
        self.check_same()
        with self._db:
            self._db.execute("INSERT OR REPLACE INTO iterations VALUES (?, ?, ?)",
                             (iteration, json.dumps(summary), time.time()))

    def iterations(self) -> list[dict]:
        return [json.loads(s) for (s,) in self._db.execute("SELECT summary FROM iterations ORDER BY iteration")]

    # -- fits ----------------------------------------------------------
    def fit(self, key):
        """The optimiser's result stored under ``key``, or None."""
        row = self._db.execute("SELECT value FROM fits WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    def save_fit(self, key, value):
        self.check_same()
        with self._db:
            self._db.execute("INSERT OR REPLACE INTO fits VALUES (?, ?)", (key, json.dumps(list(value))))

    def fits(self) -> dict:
        """Every stored fit: key -> the optimiser's result."""
        return {key: json.loads(value) for key, value in self._db.execute("SELECT key, value FROM fits")}

    def fit_memo(self) -> "FitMemo":
        """The outer strategy's memo of hyperparameter fits (codesign.outer.fitmemo), kept here: a
        replay of the study (ask, tell, resume) recalls them instead of fitting again."""
        return FitMemo(self)

    def totals(self) -> dict:
        """Episode counts and simulated/wall seconds over the whole store."""
        rows = self._db.execute("SELECT status, COUNT(*), SUM(simulated_seconds), SUM(wall_seconds) "
                                "FROM episodes GROUP BY status").fetchall()
        counts = {status: n for status, n, _, _ in rows}
        return {"episodes": sum(counts.values()), "ok": counts.get("ok", 0), "failed": counts.get("failed", 0),
                "error": counts.get("error", 0), "crashed": counts.get("crashed", 0),
                "simulated_seconds": float(sum(s or 0.0 for _, _, s, _ in rows)),
                "episode_wall_seconds": float(sum(w or 0.0 for _, _, _, w in rows))}


class FitMemo:
    """The mapping codesign.outer.fitmemo reads and writes, over the store's fits table."""

    def __init__(self, store: Store):
        self.store = store

    def get(self, key, default=None):
        value = self.store.fit(key)
        return default if value is None else value

    def __setitem__(self, key, value):
        self.store.save_fit(key, value)


def _identity(path):
    """(device, inode) of a file: a file deleted and made again under the same name differs."""
    st = os.stat(path)
    return st.st_dev, st.st_ino
