"""Brute-force sweeps: one episode per point of a grid over typed parameter
names (controller, perturbation, objective or plant), in parallel."""
from __future__ import annotations

import csv
import itertools
import logging
from dataclasses import dataclass

import numpy as np

from .episode import episode_outcome, run_episode_on
from .scenario import ScenarioError, load_scenario

__all__ = ["GridAxis", "parse_axis", "run_sweep", "format_table", "failure_lines", "best", "reduce_best", "write_csv"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GridAxis:
    name: str
    values: tuple


def parse_axis(text: str) -> GridAxis:
    """``NAME=LO:HI:N`` (N evenly spaced values) or ``NAME=V1,V2,...``."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    try:
        if not sep or not name:
            raise ValueError
        if ":" in spec:
            lo, hi, n = spec.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            values = tuple(float(v) for v in np.linspace(float(lo), float(hi), n))
        else:
            values = tuple(float(v) for v in spec.split(","))
    except ValueError:
        raise ScenarioError("--grid", text, "expected NAME=LO:HI:N or NAME=V1,V2,...") from None
    return GridAxis(name, values)


def _task(item):
    fmu, config = item
    return run_episode_on(fmu, config)


def run_sweep(scenario_path, axes, mode=None, assignments=(), executor=None, progress=None):
    """Runs the grid; returns a list of (point dict, EpisodeResult) in grid order.
    Every point's scenario is validated before the first episode starts.  An
    axis over a parameter the scenario's inner loop adapts turns the inner
    loop off: the episodes fly the grid's values, fixed, over the scenario's
    window."""
    from .executors import SerialExecutor

    points, items = [], []
    for combo in itertools.product(*[a.values for a in axes]):
        point = dict(zip([a.name for a in axes], combo))
        extra = [f"{k}={v!r}" for k, v in point.items()]
        scenario = load_scenario(scenario_path, mode=mode, assignments=[*assignments, *extra])
        config = scenario.episode_config()
        config.trace_every = 0
        if config.adapter is not None and set(point) & set(config.adapter.names):
            config.adapter = None  # a swept controller parameter is flown at the grid's value, not adapted away
        points.append(point)
        items.append((str(scenario.fmu_path()), config))
    results = [None] * len(items)
    executor = executor or SerialExecutor()
    for done, (i, result) in enumerate(executor.map(_task, items), 1):
        results[i] = result = episode_outcome(result)
        if progress:
            progress(done, len(items), points[i], result)
    return list(zip(points, results))


def write_csv(path, rows):
    names = list(rows[0][0])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        means = list(dict.fromkeys(k for _, r in rows for k in r.means))  # the case's window means
        w.writerow(names + ["status", "J", *means, "simulated_seconds", "reason"])
        for point, r in rows:
            w.writerow([point[n] for n in names] + [r.status, "" if r.J is None else r.J,
                                                    *["" if r.means.get(k) is None else r.means[k] for k in means],
                                                    r.simulated_seconds, r.reason])


def reduce_best(rows, axis, sense):
    """Collapses an axis to its best point: one row per combination of the
    other axes, holding a result whose ``J`` is the best J and whose
    ``argbest`` is the axis value that gave it."""
    groups = {}
    for point, r in rows:
        key = tuple((k, v) for k, v in point.items() if k != axis)
        groups.setdefault(key, []).append((point[axis], r))
    out = []
    for key, items in groups.items():
        ok = [(v, r) for v, r in items if r.ok]
        if ok:
            v, r = (min if sense == "min" else max)(ok, key=lambda vr: vr[1].J)
            out.append((dict(key), _Best(r.J, v)))
        else:
            out.append((dict(key), _Best(None, None)))
    return out


@dataclass
class _Best:
    J: float | None
    argbest: float | None

    @property
    def ok(self):
        return self.J is not None


def format_table(rows, value="J") -> str:
    """A markdown table: a column for one axis, a matrix for two."""
    names = list(rows[0][0])

    def cell(r):
        v = getattr(r, value)
        if v is None:
            return "fail"
        arg = getattr(r, "argbest", None)
        return f"{v:.4g} @ {arg:g}" if arg is not None else f"{v:.4g}"

    if len(names) == 1:
        lines = [f"| {names[0]} | {value} |", "|---|---|"]
        lines += [f"| {p[names[0]]:g} | {cell(r)} |" for p, r in rows]
        return "\n".join(lines)
    if len(names) == 2:
        a, b = names
        cols = sorted({p[b] for p, _ in rows})
        lines = [f"| {a} \\ {b} | " + " | ".join(f"{c:g}" for c in cols) + " |",
                 "|---|" + "---|" * len(cols)]
        for va in sorted({p[a] for p, _ in rows}):
            by_b = {p[b]: r for p, r in rows if p[a] == va}
            lines.append(f"| {va:g} | " + " | ".join(cell(by_b[c]) for c in cols) + " |")
        return "\n".join(lines)
    lines = [f"| {', '.join(names)} | {value} |", "|---|---|"]
    lines += [f"| {', '.join(f'{p[n]:g}' for n in names)} | {cell(r)} |" for p, r in rows]
    return "\n".join(lines)


def failure_lines(rows, limit: int = 12) -> list:
    """One line per failed point of the grid (its values and the reason), the
    first ``limit`` of them and a count of the rest (sweep.csv has them all)."""
    failed = [(point, result) for point, result in rows if not result.ok]
    lines = [f"- failed at {', '.join(f'{k} = {v:g}' for k, v in point.items())}: {result.reason}"
             for point, result in failed[:limit]]
    if len(failed) > limit:
        lines.append(f"- and {len(failed) - limit} more failed points (sweep.csv lists every one with its reason)")
    return lines


def best(rows, sense):
    ok = [(p, r) for p, r in rows if r.ok]
    if not ok:
        return None
    key = (lambda pr: pr[1].J) if sense == "min" else (lambda pr: -pr[1].J)
    return min(ok, key=key)
