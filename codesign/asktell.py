"""The outer loop by ask and tell: a study whose episodes run elsewhere
(a rig in a lab, a simulator that is not run by codesign).

The study is the one ``codesign run`` walks (:class:`codesign.study.Study`,
written once): ask writes the episodes it needs next as
RUN_DIR/batch-<k>.csv, in the scenario's units; tell stores the results
measured on the rig, then the walk goes on exactly as after a batch of
``codesign run`` -- the strategy refitted, the space reduced, the next
batch proposed -- up to the confirmation and the Table 16 episodes, asked
like any batch, and result.json.  Ask and tell each hold the run
directory's lock for their duration (one writer at a time); a told file is
checked whole before anything of it is stored, so a bad file stores
nothing and loses nothing told before.

An asked row: ``id``, ``role`` (batch, confirm, refine, compare; ``case`` names a
Table 16 row), one column per design variable under its scenario name;
for an adaptive episode ``start.<name>``, the controller the inner loop
starts from, and ``inner.settings.seed``, the adapter's seed (eq-for-eq
what ``codesign run`` would run: ``codesign episode --set
inner.settings.seed=...``); for a fixed-parameter episode of an adaptive
study the controller values under their names, ``inner`` = off and the
episode's ``duration``, ``window_start`` and ``window_end``.  Every column
but ``id``, ``role``, ``case`` and ``start.*`` is a ``--set NAME=VALUE`` of
``codesign episode``.

A told row: the asked row with ``J`` (and optionally ``status`` ok or
failed, ``reason``, the converged controller as ``<name>*`` in the
scenario's units, ``optimum_variance`` (eq 90), ``convergence_time``,
``simulated_seconds`` and ``wall_seconds``).
"""
from __future__ import annotations

import csv
import io
import math
import pathlib
from dataclasses import dataclass, field

from .errors import CodesignError
from .rundir import RESULT_NAME, read_result
from .store import EpisodeRecord, STORE_NAME
from .study import Study, StudyError, resume_study, start_study

__all__ = ["AskTellStudy", "AskedBatch", "Told", "TellError", "BATCH_PREFIX", "is_study_dir"]

BATCH_PREFIX = "batch-"
STATUSES = ("ok", "failed")
#: columns of an asked row that are not ``codesign episode --set`` values
INFO_COLUMNS = ("id", "role", "case")
START_PREFIX = "start."
#: optional told columns, each a finite number
TOLD_NUMBERS = ("optimum_variance", "convergence_time", "simulated_seconds", "wall_seconds")


class TellError(CodesignError, ValueError):
    """A told file that cannot be recorded; ``lines`` has one line per problem."""

    def __init__(self, lines):
        self.lines = list(lines)
        super().__init__("\n".join(self.lines))


@dataclass
class AskedBatch:
    """The episodes a study needs next, written to ``path``: ``rows`` (one
    dict per episode, the CSV's columns), ``k`` (the batch's number) and its
    ``role``."""
    k: int
    role: str
    path: pathlib.Path
    rows: list = field(repr=False)

    @property
    def ids(self) -> list:
        return [row["id"] for row in self.rows]


@dataclass
class Told:
    """What a tell recorded: the number of rows, the iteration rows it
    completed, and whether the study has ended (``result`` then holds
    result.json)."""
    recorded: int
    iterations: list
    finished: bool
    result: dict | None = None


def is_study_dir(path) -> bool:
    return (pathlib.Path(path) / STORE_NAME).is_file()


class AskTellStudy:
    """A study driven by ask and tell (docs/lab.md).  ``AskTellStudy.start``
    makes its run directory, ``AskTellStudy(run_dir)`` opens it again; each
    :meth:`ask` and :meth:`tell` opens the store, takes the lock and closes
    it when done, so several processes can take turns."""

    def __init__(self, run_dir):
        self.run_dir = pathlib.Path(run_dir)
        if not is_study_dir(self.run_dir):
            raise StudyError(f"{self.run_dir}: no study here ({STORE_NAME} not found); start one with "
                             "`codesign ask SCENARIO --out DIR`")

    @classmethod
    def start(cls, scenario, run_dir, seed=None) -> "AskTellStudy":
        """Creates the run directory of a new study of ``scenario`` (a
        Scenario; StoreError if ``run_dir`` holds a study)."""
        start_study(scenario, run_dir, seed=seed, told=True).close()
        return cls(run_dir)

    # -- the walk --------------------------------------------------------
    def _walk(self, act):
        """Opens the store, walks the study to its first stage that needs
        episodes and calls ``act(study, stage)`` (stage None: the study has
        ended; result.json is written first)."""
        store, scenario = resume_study(self.run_dir, told=True)
        try:
            study = Study(store, scenario)
            walk = study.stages()
            stage = next(walk, None)
            if stage is None:
                study.conclude()
            return act(study, stage, walk)
        finally:
            store.close()

    @property
    def result(self) -> dict | None:
        """result.json once the study has ended, else None."""
        return read_result(self.run_dir)

    @property
    def finished(self) -> bool:
        return self.result is not None and not self.pending()

    def pending(self) -> bool:
        """True while the study needs episodes (without writing a batch)."""
        return self._walk(lambda study, stage, walk: stage is not None)

    def ask(self) -> AskedBatch | None:
        """Writes the next batch as RUN_DIR/batch-<k>.csv (the episodes of the
        batch not told yet) and returns it; None when the study has ended
        (result.json holds its result)."""
        def act(study, stage, walk):
            if stage is None:
                return None
            k = batch_number(study, stage)
            rows = asked_rows(study.scenario, stage, k)
            path = self.run_dir / f"{BATCH_PREFIX}{k}.csv"
            write_rows(path, rows)
            return AskedBatch(k, stage.role, path, rows)

        return self._walk(act)

    def tell(self, results, source=None) -> Told:
        """Records measured results: a CSV file (its path), CSV text in a
        file object, or a list of dicts with the told columns.  The rows
        are checked whole first (TellError lists every problem; nothing is
        stored then); then the study walks on to its next batch."""
        source, rows = read_told(results, source)

        def act(study, stage, walk):
            if stage is None:
                raise TellError([f"{source}: the study has ended (nothing is asked); its result is "
                                 f"{self.run_dir / RESULT_NAME}"])
            k = batch_number(study, stage)
            records = check_told(study, stage, k, source, rows)
            for record in records:
                study.store.save_episode(record, replace=record.slot in stage.rerun)
            before = len(study.new_rows)
            nxt = next(walk, None)
            if nxt is None:
                done = study.conclude()
                return Told(len(records), study.new_rows[before:], True, done.result)
            return Told(len(records), study.new_rows[before:], False)

        return self._walk(act)


# -- asked rows --------------------------------------------------------------

def batch_number(study, stage) -> int:
    """k of batch-<k>.csv: the iteration's number for a batch, then the
    confirmation and the Table 16 comparison after the last iteration."""
    if stage.role == "batch":
        return stage.iteration + 1
    return final_number(study.scenario, len(study.rows), stage.role)


def final_number(scenario, iterations, role) -> int:
    """k of the episodes after ``iterations`` iterations: the confirmation,
    then the refinement (outer.refine), then the Table 16 comparison."""
    return iterations + {"confirm": 1, "refine": 2, "compare": 3 if scenario.outer.refine else 2}[role]


def episode_id(k, slot) -> str:
    return f"{k}-{slot + 1}"


def asked_rows(scenario, stage, k) -> list:
    space = scenario.design
    rows = []
    for slot, point, _seed, config in stage.jobs:
        row = {"id": episode_id(k, slot), "role": stage.role}
        if stage.role == "compare":
            row["case"] = stage.labels[slot]
        row.update(space.typed(point))
        adapter = config.adapter
        if adapter is not None:
            row.update({f"{START_PREFIX}{n}": v for n, v in scenario.typed_controller(
                dict(zip(adapter.names, adapter.initial))).items()})
            row.update({f"inner.settings.{key}": value for key, value in adapter.settings.items() if key == "seed"})
        elif scenario.adapter is not None:  # a fixed-parameter episode of an adaptive study (Table 16)
            names = scenario.adapter.names
            row.update(scenario.typed_controller({n: config.controller[n] for n in names}))
            row.update({"inner": "off", "duration": config.duration, "window_start": config.window[0],
                        "window_end": config.window[1]})
        rows.append(row)
    return rows


def cell(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back to the same float
    return str(value)


def write_rows(path, rows):
    columns = list(dict.fromkeys(key for row in rows for key in row))
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")  # plain lines, for shell tools as well
        writer.writerow(columns)
        for row in rows:
            writer.writerow([cell(row[c]) if c in row else "" for c in columns])
    tmp.replace(path)


# -- told rows ---------------------------------------------------------------

def read_told(results, source=None):
    """(source name, list of {column: text}) of what was told."""
    if isinstance(results, (str, pathlib.Path)):
        path = pathlib.Path(results)
        try:
            text = path.read_bytes().decode("utf-8-sig")
        except OSError as exc:
            raise TellError([f"{path}: cannot be read ({exc.strerror})"]) from None
        except UnicodeDecodeError:
            raise TellError([f"{path}: not UTF-8 text: save it as UTF-8 CSV"]) from None
        return str(path), parse_csv(str(path), text)
    if hasattr(results, "read"):
        name = source or getattr(results, "name", "told results")
        return str(name), parse_csv(str(name), results.read())
    name = source or "told results"
    rows = []
    for i, row in enumerate(results):
        if not isinstance(row, dict):
            raise TellError([f"{name}: item {i + 1}: expected a dict of column -> value, got {type(row).__name__}"])
        rows.append({str(k): "" if v is None else (cell(v) if not isinstance(v, str) else v) for k, v in row.items()})
    return name, rows


def parse_csv(source, text):
    reader = csv.reader(io.StringIO(text, newline=None))  # \n, \r\n or \r line ends
    try:
        lines = list(reader)
    except csv.Error as exc:
        raise TellError([f"{source}: not a CSV file ({exc})"]) from None
    lines = [line for line in lines if any(c.strip() for c in line)]
    if not lines:
        raise TellError([f"{source}: empty: expected a header with id and J, then one row per episode"])
    head = [c.strip() for c in lines[0]]
    problems = []
    if "id" not in head:
        problems.append(f"{source}: header: no id column (tell the asked CSV with a column J added)")
    repeated = sorted({c for c in head if head.count(c) > 1 and c})
    if repeated:
        problems.append(f"{source}: header: column {', '.join(repeated)} appears more than once")
    if problems:
        raise TellError(problems)
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if len(line) > len(head):
            raise TellError([f"{source}: line {n}: {len(line)} cells for {len(head)} columns"])
        rows.append({c: v.strip() for c, v in zip(head, line)})
    if not rows:
        raise TellError([f"{source}: no rows: expected one row per told episode"])
    return rows


def check_told(study, stage, k, source, rows) -> list:
    """EpisodeRecords of the told rows, or TellError naming every problem
    (one line each)."""
    scenario, store = study.scenario, study.store
    jobs = {episode_id(k, slot): job for job in stage.jobs for slot in [job[0]]}
    told_before = {episode_id(batch_number_of(study, r), r.slot) for r in store.episodes()
                   if r.status != "crashed"}
    problems, records, seen = [], [], set()
    for row in rows:
        rid = row.get("id", "")
        where = f"{source}: id {rid}" if rid else f"{source}: a row"
        if not rid:
            problems.append(f"{where}: no id")
            continue
        if rid in seen:
            problems.append(f"{where}: told twice in this file")
            continue
        seen.add(rid)
        if rid not in jobs:
            if rid in told_before:
                batch = rid.split("-")[0]
                problems.append(f"{where}: already told (batch {batch} was told before); nothing of this file "
                                "is recorded")
            else:
                problems.append(f"{where}: not asked (the batch asked now is {BATCH_PREFIX}{k}.csv, ids "
                                f"{', '.join(jobs)})")
            continue
        record, errors = told_record(scenario, stage, jobs[rid], row, where)
        problems += errors
        if record is not None:
            records.append(record)
    if problems:
        raise TellError(problems)
    return records


def batch_number_of(study, record) -> int:
    if record.role == "batch":
        return record.iteration + 1
    return final_number(study.scenario, len(study.store.iterations()), record.role)


def number(text, where, field, problems, required=False, minimum=None):
    if text is None or text == "":
        if required:
            problems.append(f"{where}: {field}: missing (a number is needed)")
        return None
    try:
        value = float(text)
    except ValueError:
        problems.append(f"{where}: {field}: {text!r} is not a number")
        return None
    if not math.isfinite(value):
        problems.append(f"{where}: {field}: {text} is not finite")
        return None
    if minimum is not None and value < minimum:
        problems.append(f"{where}: {field}: {value:g} is below {minimum:g}")
        return None
    return value


def told_record(scenario, stage, job, row, where):
    slot, point, seed, config = job
    problems = []
    space = scenario.design
    status = (row.get("status") or "ok").lower()
    if status not in STATUSES:
        problems.append(f"{where}: status: {row.get('status')!r} is not ok or failed")
    # the design as told must be the one asked, inside the space
    asked = space.typed(point)
    for name, lo, hi, unit, admissible in zip(space.names, space.lower, space.upper, space.units, space.values):
        text = row.get(name)
        if text is None or text == "":
            continue
        if admissible is not None:
            if text.strip().lower() != cell(asked[name]).lower():
                problems.append(f"{where}: {name}: {text} is not the asked {cell(asked[name])}")
            continue
        value = number(text, where, name, problems)
        if value is None:
            continue
        # (the Table 16 nominal plant may lie outside the space: it is only checked against the asked value)
        if stage.role != "compare" and not (lo / unit[1] - 1e-12 * abs(lo / unit[1]) <= value
                                            <= hi / unit[1] + 1e-12 * abs(hi / unit[1])):
            problems.append(f"{where}: {name}: {value:g} {unit[0]} lies outside the design space "
                            f"[{lo / unit[1]:g}, {hi / unit[1]:g}]")
        elif abs(value - asked[name]) > 1e-9 * max(abs(asked[name]), 1e-300):
            problems.append(f"{where}: {name}: {value:g} is not the asked {asked[name]!r}")
    J = None
    if status == "ok":
        J = number(row.get("J"), where, "J", problems, required=True)
    extras = {key: number(row.get(key), where, key, problems, minimum=0.0) for key in TOLD_NUMBERS}
    controller = {}
    adapter = config.adapter
    if adapter is not None and status == "ok":
        for name, lo, hi, x0 in zip(adapter.names, adapter.lower, adapter.upper, adapter.initial):
            spec = scenario.controller_specs[name]
            value = number(row.get(f"{name}*"), where, f"{name}*", problems)
            if value is None:
                controller[name] = x0  # not told: the rig flew the start
                continue
            si = spec.to_si(value)
            if not lo - 1e-12 * abs(lo) <= si <= hi + 1e-12 * abs(hi):
                problems.append(f"{where}: {name}*: {value:g} {spec.unit} lies outside the adapted bounds "
                                f"[{spec.from_si(lo):g}, {spec.from_si(hi):g}]")
            controller[name] = si
    if problems:
        return None, problems
    reason = row.get("reason", "") if status != "ok" else ""
    if status != "ok" and not reason:
        reason = "failed on the rig"
    variance = extras["optimum_variance"] if adapter is not None else None
    t_c = extras["convergence_time"] if adapter is not None else None
    summary = {"status": status, "J": J, "reason": reason, "convergence_time": t_c, "optimum_variance": variance,
               "told": True}
    record = EpisodeRecord(stage.role, stage.iteration, slot, list(point), status, J, variance, controller, t_c,
                           reason, seed, extras["simulated_seconds"] or 0.0, extras["wall_seconds"] or 0.0, summary)
    return record, []
