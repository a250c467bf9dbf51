"""A study's run directory: what `codesign run` writes, and what resume,
export and report read back.

RUN_DIR/study.sqlite (:mod:`codesign.store`) holds the scenario as run
(its text, --mode/--set overrides, seed, FMU and the FMU's sha256) and
every batch, episode and iteration; RUN_DIR/result.json
(:data:`RESULT_NAME`) the study's outcome once it ends.

:func:`create_run` starts a run directory; :func:`load_run` reads one back
as a :class:`StudyRun`: the open store, what it holds, the result, and the
scenario as run -- the stored text and overrides, the stored seed, bound to
the study's FMU once its sha256 is checked.  What cannot be used is said,
not raised: ``scenario_error`` and ``fmu_problem`` say why, ``notes`` says
it for the report; resume and export turn them into their errors.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import pathlib
import time
from dataclasses import dataclass, field

from . import __version__
from .declared import EXTERNAL
from .errors import CodesignError
from .scenario import Scenario, load_scenario
from .store import Store

__all__ = ["RESULT_NAME", "RunDirError", "StudyRun", "create_run", "load_run", "read_result", "write_result",
           "file_sha256"]

log = logging.getLogger(__name__)

RESULT_NAME = "result.json"

_META_KEYS = ("scenario_text", "scenario_source", "overrides", "fmu", "fmu_sha256", "seed", "codesign_version",
              "started", "created", "wall_seconds", "status", "reason")


class RunDirError(CodesignError, ValueError):
    """A run directory whose files cannot be read (the message says why)."""


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# -- writing ----------------------------------------------------------------

def create_run(scenario, run_dir) -> Store:
    """Creates the run directory's store for a new study of ``scenario``
    and records the scenario as run, in one step (StoreError if it holds a
    study or another process holds its lock).  The store is returned open,
    holding the directory's lock."""
    source = pathlib.Path(scenario.source)
    if scenario.external:  # no FMU: the declarations are in the scenario text
        fmu, sha = scenario.fmu, None
    else:  # absolute paths: a resume may run from another directory
        fmu = scenario.fmu if scenario.fmu.startswith("bundled:") else str(pathlib.Path(scenario.fmu).resolve())
        sha = file_sha256(scenario.fmu_path())
    meta = dict(scenario_text=scenario.text, scenario_source=str(source.resolve()) if source.is_file() else
                scenario.source, overrides=scenario.overrides, fmu=fmu, fmu_sha256=sha, seed=scenario.outer.seed,
                codesign_version=__version__, started=time.time())
    return Store(run_dir, create=True, meta=meta)


def write_result(run_dir, result: dict) -> pathlib.Path:
    """Writes RUN_DIR/result.json atomically; returns its path."""
    path = pathlib.Path(run_dir) / RESULT_NAME
    tmp = path.with_suffix(".json.tmp")
    try:
        tmp.write_text(json.dumps(_finite(result), indent=2, allow_nan=False) + "\n")
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise RunDirError(f"{path}: cannot write the study's result ({exc.strerror}); the episodes are in the "
                          "store: make the directory writable and run `codesign resume` on it") from None
    return path


def _finite(value):
    """JSON has no inf or NaN: they become null (an unbounded or unknown figure)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


# -- reading ------------------------------------------------------------------

def read_result(run_dir) -> dict | None:
    """RUN_DIR/result.json, None while the study has not finished."""
    path = pathlib.Path(run_dir) / RESULT_NAME
    if not path.is_file():
        return None
    again = f"`codesign resume {path.parent}` writes it again from the store"
    try:
        result = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
        raise RunDirError(f"{path}: cannot be read as a study's result ({exc}); {again}") from None
    if not isinstance(result, dict) or not isinstance(result.get("status"), str):
        raise RunDirError(f"{path}: not a study's result (expected a JSON object with a status, got "
                          f"{type(result).__name__}); {again}")
    best = result.get("best")
    if best is not None and not (isinstance(best, dict) and all(isinstance(best.get(k), dict) for k in (
            "plant_si", "controller_si"))):
        raise RunDirError(f"{path}: best must hold the plant and controller values in SI (plant_si, "
                          f"controller_si); {again}")
    return result


@dataclass
class StudyRun:
    """A run directory, read by :func:`load_run`.

    Attributes
    ----------
    run_dir : pathlib.Path
    store : Store
        Open; :meth:`close` (or a ``with`` block) closes it.
    meta : dict
        The stored metadata (scenario text and source, FMU, seed, ...).
    result : dict or None
        result.json (None while the study has not finished).
    rows : list of dict
        The stored per-iteration rows (Tables 9-15), in order.
    episodes : list of EpisodeRecord
    batches : dict
        iteration (0-based) -> proposed SI points.
    fits : dict
        The outer loop's memo of hyperparameter fits (codesign.outer.fitmemo).
    scenario : Scenario or None
        The scenario as run (None when it no longer loads: ``scenario_error``).
    fmu_path : pathlib.Path or None
        The study's FMU, found with the sha256 it ran with (None:
        ``fmu_problem`` says why).
    scenario_error : Exception or None
    fmu_problem : str or None
    notes : list of str
        What of the run cannot be used and why, for the report.

    ``meta``, ``rows``, ``episodes``, ``batches`` and ``fits`` are as read when loaded.
    """

    run_dir: pathlib.Path
    store: Store
    meta: dict
    result: dict | None
    rows: list
    episodes: list
    batches: dict
    fits: dict = field(default_factory=dict)
    scenario: Scenario | None = None
    fmu_path: pathlib.Path | None = None
    scenario_error: Exception | None = None
    fmu_problem: str | None = None
    notes: list = field(default_factory=list)

    @property
    def can_rerun(self) -> bool:
        """Whether episodes of the store can be rerun: the scenario loads
        and the FMU is the one the study ran."""
        return self.scenario is not None and self.fmu_path is not None

    def episodes_of(self, role, iteration=None):
        return [r for r in self.episodes if r.role == role and (iteration is None or r.iteration == iteration)]

    def close(self):
        self.store.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def load_run(run_dir, exclusive=False) -> StudyRun:
    """Reads a run directory (study.sqlite, result.json if present);
    ``exclusive``: to write it (resume), holding the directory's lock.

    The scenario is the stored text with the stored overrides and seed,
    bound to the study's FMU: result.json's, else the stored one (the
    bundled BAT as built now), whichever still has the stored sha256.

    Raises
    ------
    codesign.store.StoreError
        When the directory holds no study.
    RunDirError
        When result.json is not valid JSON.
    """
    run_dir = pathlib.Path(run_dir)
    try:
        result = read_result(run_dir)
    except RunDirError as exc:
        if not exclusive:
            raise
        log.warning("%s", exc)  # resume: the store is the truth, the result is written again from it
        result = None
    store = Store(run_dir, exclusive=exclusive)
    try:
        meta = {k: v for k in _META_KEYS for v in [store.meta(k)] if v is not None}
        rows = store.iterations()
        batches = {}
        for it in range(len(rows) + 1):
            points = store.batch(it)
            if points is not None:
                batches[it] = points
        run = StudyRun(run_dir, store, meta, result, rows, store.episodes(), batches, store.fits())
        _scenario_as_run(run)
    except BaseException:
        store.close()
        raise
    return run


def _scenario_as_run(run):
    """Sets run.scenario and run.fmu_path, or says why not (scenario_error, fmu_problem, notes)."""
    meta, result = run.meta, run.result or {}
    stored = meta.get("fmu")  # "bundled:bat", "external" or an absolute path
    if stored == EXTERNAL:  # declared in the scenario: nothing to find, and no episode to rerun here
        run.scenario = _stored_scenario(run, None)
        if run.scenario_error is not None:
            run.notes.append(f"the stored scenario no longer loads ({run.scenario_error}); only the tables and the "
                             "Pareto fronts are shown")
        else:
            run.notes.append("the plant is external (its episodes ran on the rig): no episode is rerun, so the "
                             "figures that need traces are left out")
        return
    stored_path = pathlib.Path(stored) if stored and not stored.startswith("bundled:") else None
    want = meta.get("fmu_sha256") or result.get("fmu_sha256")
    candidates = [pathlib.Path(result["fmu"])] if result.get("fmu") else []
    if stored_path is not None and stored_path not in candidates:
        candidates.append(stored_path)
    found = _find_fmu(candidates, want)
    # an FMU file (the scenario's own or a --fmu replacement): the scenario is checked against the study's
    scenario = run.scenario = _stored_scenario(run, (found or stored_path) if stored_path is not None else None)
    unavailable = None
    if scenario is not None and stored_path is None:  # the bundled BAT: where it is built now
        try:
            stored_path = scenario.fmu_path()
        except (CodesignError, OSError) as exc:
            log.warning("%s", exc)
            unavailable = f"the FMU {scenario.fmu} is not available ({exc})"
        else:
            if stored_path not in candidates:
                candidates.append(stored_path)
            found = found or _find_fmu(candidates, want)
    if found is None:
        run.fmu_problem = unavailable or _fmu_problem(candidates, stored_path, want)
    elif (scenario is not None and not _same_file(found, stored_path)
          and (stored_path is None or _find_fmu([stored_path], want) is None)):
        scenario.fmu = str(found)  # only result.json's is the study's (a rebuilt BAT differs): rerun that one
    run.fmu_path = found
    if run.scenario_error is not None:
        run.notes.append(f"the stored scenario no longer loads ({run.scenario_error}); only the tables and the "
                         "Pareto fronts are shown")
    elif run.fmu_problem is not None:
        run.notes.append(f"{run.fmu_problem}: no episode is rerun, so the figures that need traces are left out")


def _stored_scenario(run, fmu):
    """The stored scenario text with its overrides and seed (``fmu``: bound
    to that FMU file), or None with run.scenario_error set."""
    meta = run.meta
    if meta.get("scenario_text") is None:
        run.scenario_error = RunDirError(f"{run.store.path}: holds no scenario (meta scenario_text)")
        return None
    overrides = meta.get("overrides") or {}
    try:
        scenario = load_scenario(meta.get("scenario_source"), mode=overrides.get("mode"),
                                 assignments=overrides.get("assignments", ()), text=meta["scenario_text"], fmu=fmu)
    except (CodesignError, ValueError, OSError) as exc:
        run.scenario_error = exc
        return None
    if meta.get("fmu"):
        scenario.fmu = meta["fmu"]
    if scenario.outer is not None and meta.get("seed") is not None:
        scenario.outer.seed = meta["seed"]
    return scenario


def _find_fmu(candidates, want):
    """The first candidate that is a file with sha256 ``want`` (any file when want is None)."""
    for path in candidates:
        try:
            if path.is_file() and (want is None or file_sha256(path) == want):
                return path
        except OSError:
            continue
    return None


def _same_file(a, b):
    if b is None:
        return False
    try:
        return a.resolve() == pathlib.Path(b).resolve()
    except OSError:
        return False


def _fmu_problem(candidates, stored_path, want):
    """Why none of the candidates is the study's FMU."""
    for path in ([stored_path] if stored_path is not None else []) + list(candidates):
        try:
            digest = file_sha256(path) if path.is_file() else None
        except OSError:
            digest = None
        if digest is not None:
            return (f"the FMU {path} has changed since the study started (sha256 {digest[:12]} now, "
                    f"{str(want)[:12]} then)")
    shown = ", ".join(str(p) for p in candidates) or "none recorded"
    return f"the study's FMU (sha256 {str(want)[:12]}) is not at {shown} any more"
