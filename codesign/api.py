"""The Python API: what the command line does, as functions
(docs/python_api.md).  ``codesign/__init__.py`` exports these names; the
command line (:mod:`codesign.cli`) calls them too, so that a scenario is
loaded, an episode run and written, and a study run the same way from
either.

:func:`load_scenario` reads a scenario; :func:`run_episode` runs one
closed-loop episode of it (``codesign episode``); :func:`run_study` runs
its nested study into a run directory (``codesign run``) and
:func:`resume_study` continues a stopped one (``codesign resume``); both
return the run directory read back by :func:`open_run` as a :class:`Run`.
"""
from __future__ import annotations

import copy
import csv
import json
import math
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

from . import study as study_module
from .episode import run_episode_on
from .errors import CodesignError, FMUError, ScenarioError, SimulationError, ToolchainError
from .executors import make_executor
from .progress import Progress
from .rundir import RESULT_NAME, RunDirError, load_run
from .scenario import Scenario
from .scenario import load_scenario as read_scenario
from .store import STORE_NAME, StoreError
from .study import StudyError
from .asktell import AskTellStudy, AskedBatch, TellError, Told, is_study_dir

__all__ = ["load_scenario", "run_episode", "run_study", "resume_study", "open_run", "Episode", "Run",
           "CodesignError", "ScenarioError", "FMUError", "SimulationError", "ToolchainError", "StudyError",
           "StoreError", "RunDirError", "ask_tell", "AskTellStudy", "AskedBatch", "Told", "TellError",
           "assignments", "default_run_dir", "complete_study"]


# -- scenarios ------------------------------------------------------------

def load_scenario(scenario=None, *, mode=None, set=None, fmu=None) -> Scenario:
    """Reads and validates a scenario, as every command does.

    Parameters
    ----------
    scenario : str or os.PathLike, optional
        A scenario TOML file (docs/scenarios.md), or the name of a bundled
        scenario ("quick"; ``codesign scenarios`` lists them).  None: the
        bundled BAT with nominal values (what ``codesign episode`` flies
        without a scenario).
    mode : str, optional
        The case's mode (``--mode``); the BAT's are "stationary",
        "squarewave" and "crosswind".
    set : mapping or iterable of str, optional
        Values that replace the scenario's (``--set``): a mapping
        ``{name: value}`` with values typed in the scenario's units (angles
        in degrees; a list or array for an array parameter, a bool for a
        Boolean one, an item's name for an enumeration), or
        ``"NAME=VALUE"`` strings as on the command line.  Names are the
        FMU's parameters (or the scenario's names for them), the
        controller, perturbation and objective parameters, and
        ``duration``, ``dt``, ``window_start``, ``window_end``.
    fmu : str or os.PathLike, optional
        Replaces the scenario's FMU (``--fmu``): a path, relative to the
        working directory, or "bundled:bat".  Everything is checked
        against the replacement.

    Returns
    -------
    Scenario
        The validated scenario (:class:`codesign.scenario.Scenario`),
        parameter values in SI.  ``name``, ``source``, ``mode``,
        ``design`` (the design variables, None without a study),
        ``outer``, ``adapter`` (the inner loop, or None) and ``typed()``
        (the values as typed) describe it.

    Raises
    ------
    ScenarioError
        Naming the file, the field and the reason (a ``set`` value as
        ``--set NAME``); its ``errors`` lists every mistake found.
    FMUError, ToolchainError
        The FMU cannot be read, or the bundled one cannot be built.
    """
    fmu = fmu if fmu is None or str(fmu).startswith("bundled:") else str(pathlib.Path(fmu).resolve())
    return read_scenario(scenario, mode=mode, assignments=assignments(set), fmu=fmu)


def assignments(values) -> list:
    """``NAME=VALUE`` items, as ``--set`` takes them, of a mapping of typed
    values or of such items (None: none)."""
    if values is None:
        return []
    if isinstance(values, str):
        return [values]
    if hasattr(values, "items"):
        return [f"{name}={_typed_text(value)}" for name, value in values.items()]
    items = list(values)
    for item in items:
        if not isinstance(item, str):
            raise TypeError(f"set: expected a mapping of values or NAME=VALUE strings, got {item!r}")
    return items


def _typed_text(value) -> str:
    """A typed value as --set writes it; floats by repr, so the value read back is the same float."""
    if hasattr(value, "tolist"):  # a numpy array or scalar
        value = value.tolist()
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return json.dumps(_plain(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    raise TypeError(f"set: expected a number, a bool, a name or a list of numbers, got {value!r}")


def _plain(value):
    return [_plain(v) for v in value] if isinstance(value, (list, tuple)) else value


def _with_values(scenario, items):
    """The scenario read again with its own --mode/--set and then ``items``
    (one read, so that values that depend on each other, such as a window
    and a duration, are checked together)."""
    if not items:
        return scenario
    overrides = scenario.overrides or {}
    path = None if scenario.source == "(defaults)" else scenario.source
    return read_scenario(path, mode=overrides.get("mode"), assignments=[*overrides.get("assignments", ()), *items],
                         text=scenario.text or None, fmu=scenario.fmu)


# -- one episode ----------------------------------------------------------

@dataclass
class Episode:
    """One closed-loop episode, returned by :func:`run_episode`.

    Attributes
    ----------
    status : str
        "ok", or "failed" (the plant or the objective failed: ``reason``).
    ok : bool
        ``status == "ok"``.
    J : float or None
        The objective over the evaluation window; None when it failed.
    reason : str
        Why the episode failed ("" when it did not).
    failure_time : float or None
        Simulated time of the failure, s.
    means : dict
        The window means the case reports beside J (the BAT's
        ``power_factor_mean``; none for the generic controller).
    window : tuple of float
        The evaluation window (start, end), s: the scenario's, or with an
        inner loop the one after its convergence (eq 51).
    controller : dict
        With an inner loop: the converged controller parameters, typed
        (degrees for angles); else empty.
    convergence_time : float or None
        With an inner loop: when it converged, s (None: not converged, or
        no inner loop).
    optimum_variance : float or None
        With an inner loop: the variance of the optimum (eq 90).
    reduced_fraction : float or None
        With an inner loop that reduces its space: the fraction left.
    simulated_seconds, wall_seconds : float
    trace : dict of str to numpy.ndarray
        The trace's columns (time, the plant's inputs and outputs, the
        adapted parameters; SI, one sample every ``trace_every`` steps).
    parameters : dict
        The parameter values flown, as typed ("plant", "controller" and
        the case's tables).
    scenario : Scenario
        The scenario as flown, with the episode's values applied.
    path : pathlib.Path or None
        The folder holding trace.csv and summary.json (``out``), or None.
    """

    status: str
    J: float | None
    reason: str
    failure_time: float | None
    means: dict
    window: tuple
    controller: dict
    convergence_time: float | None
    optimum_variance: float | None
    reduced_fraction: float | None
    simulated_seconds: float
    wall_seconds: float
    trace: dict = field(repr=False)
    parameters: dict
    scenario: Scenario = field(repr=False)
    path: pathlib.Path | None = None
    summary: dict = field(default_factory=dict, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def run_episode(scenario, /, *, duration=None, out=None, **values) -> Episode:
    """Runs one closed-loop episode, as ``codesign episode`` does: at fixed
    controller parameters, or with the scenario's inner loop adapting them.

    Parameters
    ----------
    scenario : Scenario or str or os.PathLike
        A scenario from :func:`load_scenario`, or a scenario file or
        bundled name read with its defaults.
    duration : float, optional
        The episode's length, s (``--duration``).
    out : str or os.PathLike, optional
        A folder to write trace.csv and summary.json into (what
        ``codesign episode --out`` writes); None writes nothing.
    **values
        Values that replace the scenario's for this episode, by the names
        and in the units of :func:`load_scenario`'s ``set`` (``theta_sp=12``
        in degrees; a name that is not an identifier as ``**{"A[2,1]": -4}``).

    Returns
    -------
    Episode
        Status, J, the case's window means, the trace and, with an inner
        loop, the converged controller.  A plant failure is an episode
        with status "failed" and its reason, not an exception.

    Raises
    ------
    ScenarioError
        A value that is unknown, of the wrong type or out of range, named
        as ``--set NAME``.
    FMUError, ToolchainError
        The FMU cannot be opened, or the bundled one cannot be built.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    items = assignments(values)
    if duration is not None:
        items.append(f"duration={_typed_text(duration)}")
    scenario = _with_values(scenario, items)
    result = run_episode_on(scenario.fmu_path(), scenario.episode_config())
    if scenario.adapter is not None:
        window = (result.simulated_seconds - scenario.adapter.eval_seconds, result.simulated_seconds)
    else:
        window = tuple(scenario.window)
    summary = {**result.summary(), "scenario": scenario.source, "name": scenario.name, "mode": scenario.mode,
               "objective": scenario.objective, "window": list(scenario.window), "fmu": str(scenario.fmu_path()),
               "parameters": scenario.typed()}
    if scenario.adapter is not None:  # the converged controller, typed: what a rig tells an ask/tell study
        summary["controller"] = scenario.typed_controller(result.controller)
    rows = np.array(result.trace, dtype=float).reshape(len(result.trace), len(result.trace_names))
    episode = Episode(result.status, result.J, result.reason, result.failure_time, dict(result.means), window,
                      scenario.typed_controller(result.controller), result.convergence_time, result.optimum_variance,
                      result.reduced_fraction, result.simulated_seconds, result.wall_seconds,
                      {name: rows[:, i].copy() for i, name in enumerate(result.trace_names)}, scenario.typed(),
                      scenario, None, summary)
    if out is not None:
        episode.path = _write_episode(out, result, summary)
    return episode


def _write_episode(out, result, summary) -> pathlib.Path:
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "trace.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(result.trace_names)
        writer.writerows(result.trace)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return out


# -- studies --------------------------------------------------------------

@dataclass
class Run:
    """A study's run directory read back: returned by :func:`open_run`,
    :func:`run_study` and :func:`resume_study`.

    Attributes
    ----------
    path : pathlib.Path
        The run directory (study.sqlite, result.json).
    status : str
        "done", "stopped", "unconfirmed" (the confirmation episode
        failed), or "unfinished" while the study has not ended.
    reason : str
        Why the study ended ("" while unfinished).
    result : dict or None
        result.json (docs/scenarios.md): best design, objective,
        per-iteration table, Table 16, episode counts, seconds; None while
        unfinished.
    iterations : list of dict
        The finished iterations' rows (the dissertation's Tables 9-15):
        ``iteration`` (from 1), ``best_design``, ``controller``,
        ``predicted_J``, ``predicted_sd``, ``reduced_percent``, ...
    episodes : list of dict
        Every stored episode, in the study's order (the batches by
        iteration and slot, then the confirmation, the refinement and the
        comparison): ``role`` ("batch", "confirm", "refine" or "compare"),
        ``iteration`` (from 1; None for the episodes after the last
        iteration), ``slot``, ``status`` ("ok", "failed", "error",
        "crashed"), ``J``, ``reason``, ``design`` and ``controller`` (typed
        dicts; None when the scenario no longer loads), ``design_si``
        (list) and ``controller_si`` (dict), ``optimum_variance``,
        ``convergence_time``, ``seed``, ``simulated_seconds``,
        ``wall_seconds`` and ``summary`` (the episode's summary, the
        case's window means included).
    best : dict or None
        result.json's ``best``: plant and controller (typed and SI),
        objective, confirmation.
    best_design : dict or None
        The best plant and controller parameters, typed, in one dict.
    objective : float or None
        J of the best design (its confirmation or Table 16 episode).
    warnings : list of str
    scenario : Scenario or None
        The scenario as run (stored text, overrides and seed); None when
        it no longer loads (``scenario_error`` says why).
    scenario_error : Exception or None
    fmu_path : pathlib.Path or None
        The study's FMU, found by its sha256; None when it is gone.
    notes : list of str
        What of the run cannot be used and why.
    """

    path: pathlib.Path
    status: str
    reason: str
    result: dict | None
    iterations: list
    episodes: list = field(repr=False)
    scenario: Scenario | None = field(default=None, repr=False)
    scenario_error: Exception | None = None
    fmu_path: pathlib.Path | None = None
    notes: list = field(default_factory=list)

    @property
    def best(self) -> dict | None:
        return (self.result or {}).get("best")

    @property
    def best_design(self) -> dict | None:
        best = self.best
        return None if best is None else {**best["plant"], **best["controller"]}

    @property
    def objective(self) -> float | None:
        return (self.best or {}).get("objective")

    @property
    def warnings(self) -> list:
        return list((self.result or {}).get("warnings", ()))

    @property
    def result_path(self) -> pathlib.Path | None:
        """RUN_DIR/result.json, None while unfinished."""
        return self.path / RESULT_NAME if self.result is not None else None


def open_run(run_dir) -> Run:
    """Reads a study's run directory, finished or not.

    Parameters
    ----------
    run_dir : str or os.PathLike
        What :func:`run_study` or ``codesign run --out`` wrote.

    Returns
    -------
    Run
        Its result, iterations and episodes (as the store holds them),
        and the scenario as run.

    Raises
    ------
    StoreError
        The directory holds no study (no study.sqlite, or not codesign's).
    RunDirError
        Its result.json is not valid JSON.
    """
    with load_run(run_dir) as stored:
        scenario = stored.scenario
        result = stored.result
        episodes = [_episode_row(record, scenario) for record in sorted(stored.episodes, key=_in_study_order)]
        status = result["status"] if result is not None else "unfinished"
        return Run(stored.run_dir, status, result["reason"] if result is not None else "", result,
                   list(stored.rows), episodes, scenario, stored.scenario_error, stored.fmu_path, list(stored.notes))


_ROLE_ORDER = {"batch": 0, "confirm": 1, "refine": 2, "compare": 3}


def _in_study_order(record):
    """Batches by iteration, then the confirmation, the refinement and the Table 16 comparison (the store
    keeps the episodes after the last iteration as iteration -1)."""
    return (record.iteration if record.iteration >= 0 else math.inf, _ROLE_ORDER.get(record.role, 4), record.slot)


def _episode_row(record, scenario) -> dict:
    typed = scenario is not None and scenario.design is not None and len(record.design) == len(scenario.design.names)
    return {"role": record.role, "iteration": record.iteration + 1 if record.iteration >= 0 else None,
            "slot": record.slot, "status": record.status, "J": record.J, "reason": record.reason,
            "design": scenario.design.typed(record.design) if typed else None,
            "controller": scenario.typed_controller(record.controller) if typed else None,
            "design_si": list(record.design), "controller_si": dict(record.controller),
            "optimum_variance": record.optimum_variance, "convergence_time": record.convergence_time,
            "seed": record.seed, "simulated_seconds": record.simulated_seconds, "wall_seconds": record.wall_seconds,
            "summary": dict(record.summary)}


def run_study(scenario, out=None, *, workers=None, dask=None, seed=None, progress=False) -> Run:
    """Runs a nested co-design study to its end, as ``codesign run`` does.

    The outer loop proposes batches of designs, one episode per design
    runs in parallel (with the inner loop adapting the controller), every
    episode is stored as it ends; then the confirmation episode and the
    Table 16 comparison (docs/nested_study.md).

    Parameters
    ----------
    scenario : Scenario or str or os.PathLike
        A scenario with ``[design]`` and ``[outer]`` tables, from
        :func:`load_scenario`, or a file or bundled name read with its
        defaults.
    out : str or os.PathLike, optional
        The run directory; it must not hold a study yet (continue one with
        :func:`resume_study`).  Default: runs/<scenario name> under the
        working directory, as the command line's.
    workers : int, optional
        Worker processes; None: one per core.  Even 1 runs the episodes in
        a worker process, so that a crashing FMU cannot take the study
        with it.
    dask : str, optional
        Run the episodes on Dask instead: "local" (a cluster on loopback)
        or a scheduler address "tcp://HOST:PORT" (``pip install
        'codesign[dask]'``).
    seed : int, optional
        Replaces the scenario's ``outer.seed`` (the scenario passed in is
        left unchanged).
    progress : bool, default False
        Show the progress line and a line per iteration on stderr.

    Returns
    -------
    Run
        The finished run directory read back: ``status``, ``best_design``,
        ``objective``, ``iterations``, ``episodes``, ``result``.  A study
        that stopped (too many failed episodes) or whose confirmation
        failed is returned with that status, not raised.

    Raises
    ------
    StudyError
        The scenario has no study (no ``[design]`` and ``[outer]``).
    StoreError
        ``out`` already holds a study.
    ScenarioError, FMUError, ToolchainError
        As :func:`load_scenario`.

    Notes
    -----
    The worker processes are started fresh and import the main script, as
    Python's multiprocessing does: a script that runs a study keeps its
    work under ``if __name__ == "__main__":``, or every worker runs the
    script again and dies.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    out = pathlib.Path(out) if out is not None else default_run_dir(scenario)
    if (out / STORE_NAME).exists():
        raise StoreError(f"{out}: already holds a study ({STORE_NAME}); continue it with "
                         f"codesign.resume_study({str(out)!r}) or choose another out")
    if seed is not None:
        scenario = copy.deepcopy(scenario)  # start_study sets the seed on it
    _check_workers(workers)
    return complete_study(lambda: (study_module.start_study(scenario, out, seed=seed), scenario), workers, dask,
                          lambda store, sc: _progress(progress, sc))


def resume_study(run_dir, *, workers=None, dask=None, progress=False) -> Run:
    """Continues a stopped or killed study from its run directory, as
    ``codesign resume`` does.

    Finished episodes are never rerun, and the outcome is the one an
    uninterrupted run reaches.  The study runs the scenario it was started
    with (stored in the run directory), on the FMU it started with.
    A finished study is finished again: nothing is rerun and result.json
    is written anew.

    Parameters
    ----------
    run_dir : str or os.PathLike
        The study's run directory.
    workers, dask, progress
        As :func:`run_study`.

    Returns
    -------
    Run
        As :func:`run_study`.

    Raises
    ------
    StoreError
        The directory holds no study.
    StudyError
        The study's FMU has changed or is gone.
    ScenarioError
        The stored scenario no longer loads.
    """
    _check_workers(workers)
    return complete_study(lambda: study_module.resume_study(run_dir), workers, dask,
                          lambda store, sc: _progress(progress, sc))


def complete_study(open_store, workers=None, dask=None, progress=None) -> Run:
    """Runs a study to its end and returns its run directory read back.

    The executor of ``workers`` and ``dask`` is made first, then the store
    (``open_store() -> (store, scenario)``: start_study or resume_study),
    so that an executor that cannot start (an unreachable Dask scheduler)
    leaves no store behind.  ``progress(store, scenario)`` gives the
    codesign.progress.Progress (or None).  Store and executor are closed."""
    executor = make_executor(workers or None, dask)
    try:
        store, scenario = open_store()
        try:
            study_module.run_study(store, scenario, executor, progress(store, scenario) if progress else None)
        finally:
            store.close()
    finally:
        executor.close()
    return open_run(store.run_dir)


def ask_tell(scenario, out=None, *, seed=None) -> AskTellStudy:
    """A study driven by ask and tell, whose episodes run elsewhere (a rig;
    ``codesign ask`` and ``codesign tell``, docs/lab.md).

    Parameters
    ----------
    scenario : Scenario or str or os.PathLike
        A scenario (or a file or bundled name) to start a study of, into
        ``out``; or the run directory of a study started before (then
        ``out`` and ``seed`` are not given).
    out : str or os.PathLike, optional
        The new study's run directory (it must not hold a study).
    seed : int, optional
        Replaces the scenario's ``outer.seed``.

    Returns
    -------
    AskTellStudy
        ``study.ask()`` writes RUN_DIR/batch-<k>.csv and returns it as an
        :class:`AskedBatch` (``rows``, ``ids``, ``path``), or None once the
        study has ended (``study.result`` is result.json);
        ``study.tell(results)`` records measured results (a CSV path, or a
        list of dicts ``{"id": ..., "J": ...}``) and returns a :class:`Told`.

    Raises
    ------
    TellError
        (from ``tell``) Rows that cannot be recorded, one line each in
        ``lines``; nothing of them is stored.
    StudyError, StoreError, ScenarioError
        As :func:`run_study` and :func:`resume_study`.
    """
    if out is None and seed is None and isinstance(scenario, (str, pathlib.Path)) and (
            is_study_dir(scenario) or pathlib.Path(scenario).is_dir()):  # a directory: a study's (or none)
        return AskTellStudy(scenario)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if out is None:
        raise ValueError("out: a new ask/tell study needs its run directory")
    if seed is not None:
        scenario = copy.deepcopy(scenario)
    return AskTellStudy.start(scenario, out, seed=seed)


def default_run_dir(scenario) -> pathlib.Path:
    """runs/<scenario name> (a name made safe for a folder)."""
    return pathlib.Path("runs") / (re.sub(r"[^A-Za-z0-9._-]+", "-", scenario.name).strip("-") or "study")


def _check_workers(workers):
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise ValueError(f"workers: expected a number of worker processes (None: one per core), got {workers!r}")


def _progress(show, scenario):
    return Progress(enabled=bool(show), sense=scenario.sense, design=scenario.design)
