"""The nested co-design study (dissertation Fig 2, 10, 11, 29, 31, 34, 37).

Outer loop, between experiments: the outer strategy (codesign.outer)
proposes a batch of designs from the reduced candidate set; one episode per
design runs on the executor, each with the scenario's inner-loop adapter
optimising the controller during the episode; every episode is stored as
it ends; the strategy is told the successful results (J and the variance of
the optimum, eq 90) and excludes the failed ones, refits its response
surface and reduces the design space (eqs 35, 47-49).  After the last
iteration a confirmation episode runs at the perceived optimum, and the
Table 16 comparison against the nominal plant and controller.

Data flow: scenario -> study -> episodes -> store -> result.json.  A
stopped study resumes from its store: finished episodes are never rerun,
and the strategy is rebuilt by replaying the stored results with the same
per-iteration random streams, so it reaches the decisions an uninterrupted
run would have reached.  The run directory is written and read back by
codesign.rundir; codesign.replay rebuilds a finished study's decisions and
reruns its episodes for the figures with the same public pieces
(:func:`episode_config`, :func:`outer_strategy`, :func:`tell_results`,
:func:`update_strategy`, :func:`comparison_cases`).
"""
from __future__ import annotations

import logging
import math
import pathlib
import time
from dataclasses import dataclass, replace

import numpy as np

from . import __version__
from .episode import episode_outcome, make_objective, run_episode_on
from .errors import CodesignError
from .inner import build_adapter
from .rundir import create_run, load_run, write_result
from .scenario import Scenario
from .specs import value_text, values_text
from .store import EpisodeRecord, Store

__all__ = ["Study", "Stage", "worse_than_nominal", "nominal_controller_kept", "kept_nominal_note", "CRASH_ATTEMPTS", "finished_episodes", "StudyError", "StudyResult", "start_study", "resume_study", "run_study", "episode_config", "best_observed", "best_batch_record", "better", "kept_observed_note", "worse_than_observed",
           "outer_strategy", "propose_batch", "tell_results", "update_strategy", "comparison_cases",
           "format_result", "iteration_line"]

log = logging.getLogger(__name__)

CRASH_ATTEMPTS = 3  # runs of an episode whose worker process died before it counts as crashed


class StudyError(CodesignError, RuntimeError):
    """A study that cannot start or go on (the message says why)."""


@dataclass
class StudyResult:
    status: str      # "done", "stopped" or "unconfirmed" (the confirmation episode failed)
    reason: str
    result: dict     # the content of result.json
    path: pathlib.Path


def start_study(scenario: Scenario, run_dir, seed=None, told=False) -> Store:
    """Creates the run directory's store for a new study of ``scenario``;
    ``told``: its episodes are run elsewhere and told (ask/tell), as an
    external plant's must be."""
    if scenario.external and not told:
        scenario.fmu_path()  # the ScenarioError saying to use ask/tell, before anything is made
    if scenario.outer is None or scenario.design is None:
        raise StudyError(f"{scenario.source}: no study to run: the scenario needs [design] and [outer] tables "
                         "(docs/scenarios.md); `codesign episode` runs a single episode")
    if seed is not None:
        scenario.outer.seed = int(seed)
    return create_run(scenario, run_dir)


def resume_study(run_dir, told=False):
    """Opens a stopped study: (store, scenario as it was run); ``told`` as
    for :func:`start_study`."""
    run = load_run(run_dir, exclusive=True)
    try:
        if run.scenario is None:
            raise run.scenario_error
        if run.scenario.external and not told:
            run.scenario.fmu_path()  # the ScenarioError: an external plant's study goes on by ask/tell
        if run.fmu_path is None and not run.scenario.external:  # an external plant has none: its episodes are told
            raise StudyError(f"{run_dir}: {run.fmu_problem}; its stored episodes would not be comparable with new "
                             "ones: start a new study instead")
    except BaseException:
        run.close()
        raise
    return run.store, run.scenario


# -- episodes -------------------------------------------------------------

def episode_config(scenario, point, seed, controller_override=None, adaptive=True):
    """The episode a study runs at design ``point`` (SI): the scenario's
    episode with the point's plant and controller values, then
    ``controller_override``; adaptive with the adapter's ``seed``, or
    (``adaptive=False``) at fixed parameters for as long as an adaptive
    episode's warm-up and evaluation window (the Table 16 comparison)."""
    config = scenario.episode_config()
    config.trace_every = 0
    plant, controller = scenario.design.split(point)
    config.plant.update(plant)
    config.controller.update(controller)
    if controller_override:
        config.controller.update(controller_override)
    if config.adapter is not None:
        if adaptive:
            if "seed" in _adapter_settings(config.adapter.kind):
                config.adapter = replace(config.adapter, settings={**config.adapter.settings, "seed": seed})
        else:
            # fixed-parameter episode of the same length as an adaptive one's evaluation: warm-up, then
            # the evaluation window (eq 51)
            spec = config.adapter
            config.adapter = None
            config.duration = spec.warmup + spec.eval_seconds
            config.window = (spec.warmup, config.duration)
    return config


def _episode_task(fmu_path, item):
    return run_episode_on(fmu_path, item)


class _Episodes:
    """Runs a study's episodes on the executor, storing each result as it ends.

    An episode whose worker process died is stored as "crashed" with its
    attempt count and run again, up to CRASH_ATTEMPTS attempts in all (in
    this run or, after a kill, by resume): a one-off kill (out-of-memory,
    a signal) costs a rerun, not a design; a crash that repeats stays
    crashed and out of the response surface."""

    def __init__(self, scenario, store, executor, progress):
        self.store, self.executor, self.progress = store, executor, progress
        self.fmu = str(scenario.fmu_path())

    def run(self, role, iteration, jobs, attempts=None):
        """jobs: list of (slot, point, seed, config); ``attempts``: {slot:
        attempts already made} of crashed ones being rerun.  Returns
        {slot: EpisodeRecord}."""
        records, attempts = {}, dict(attempts or {})
        pending = list(jobs)
        while pending:
            retry = []
            for index, outcome in self.executor.map(_episode_task, [j[3] for j in pending], shared_file=self.fmu):
                slot, point, seed, _ = job = pending[index]
                record = _record(role, iteration, slot, point, seed, outcome)
                made = attempts.get(slot, 0) + 1
                if record.status == "crashed":
                    record.summary["attempts"] = made
                    if made < CRASH_ATTEMPTS:
                        retry.append(job)
                        log.warning("%s episode %d.%d: %s; running it again (attempt %d of %d)", role,
                                    iteration + 1, slot + 1, record.reason, made + 1, CRASH_ATTEMPTS)
                    else:
                        record.reason = f"{record.reason} ({made} attempts)"
                self.store.save_episode(record, replace=slot in attempts)
                attempts[slot] = made
                if record.status != "crashed" or made >= CRASH_ATTEMPTS:
                    records[slot] = record
                    self.progress.episode_done(record)
            pending = retry
        return records


def finished_episodes(store, role, iteration) -> tuple:
    """({slot: record} of the stored episodes that are final, {slot: attempts
    made} of the crashed ones still to run again)."""
    done, rerun = {}, {}
    for r in store.episodes(role, iteration):
        made = r.summary.get("attempts", CRASH_ATTEMPTS)  # a store of before the retries: final
        if r.status == "crashed" and made < CRASH_ATTEMPTS:
            rerun[r.slot] = made
        else:
            done[r.slot] = r
    return done, rerun


def _adapter_settings(kind):
    import inspect

    from .inner import STRATEGIES

    return inspect.signature(STRATEGIES[kind]).parameters


def _record(role, iteration, slot, point, seed, outcome) -> EpisodeRecord:
    r = episode_outcome(outcome)
    return EpisodeRecord(role, iteration, slot, list(point), r.status, r.J, r.optimum_variance, dict(r.controller),
                         r.convergence_time, r.reason, seed, r.simulated_seconds, r.wall_seconds, r.summary())


def _episode_seed(seed, iteration, slot):
    return int(np.random.SeedSequence([seed, iteration + 1, slot]).generate_state(1)[0])


# -- the study ------------------------------------------------------------

#: The confirmation at the perceived optimum gives way to the best batch design when that beat it by more
#: than this many standard deviations of the response surface at the perceived optimum.
KEEP_OBSERVED_SD = 2.0


@dataclass
class Stage:
    """The episodes a study needs next: its ``role`` ("batch", "confirm" or
    "compare"), ``iteration`` (0-based; -1 after the last), the ``jobs`` not
    yet finished, as (slot, point (SI), seed, EpisodeConfig), ``rerun``
    ({slot: attempts made} of crashed ones being run again), and ``labels``
    ({slot: Table 16 case} of a comparison)."""
    role: str
    iteration: int
    jobs: list
    rerun: dict
    labels: dict


class Study:
    """The nested study as a state machine, written once for ``codesign
    run`` and for ask/tell (codesign.asktell): :meth:`stages` walks the
    study from its store -- proposing batches, telling the strategy the
    stored episodes, refitting and reducing, then the confirmation and the
    Table 16 comparison -- and yields a :class:`Stage` wherever episodes
    are missing.  Whoever runs them stores them, then the walk goes on
    (``codesign run`` runs them on an executor; ask hands them out and tell
    stores what the rig measured).  When the walk ends, :meth:`conclude`
    writes result.json.  A walk begun again on the same store replays the
    stored episodes with the same random streams (resume)."""

    def __init__(self, store: Store, scenario: Scenario, progress=None):
        from .progress import Progress

        self.store, self.scenario = store, scenario
        self.progress = progress or Progress(enabled=False)
        self.wall_start = time.perf_counter()
        self.wall_before = store.meta("wall_seconds", 0.0)  # of earlier runs of this study (resume)
        self.rows, self.status, self.reason, self.final = [], "done", "", {}
        self.new_rows = []  # iteration rows not in the store before this walk
        self.ended = False
        self.progress.start(total=scenario.outer.iterations * scenario.outer.batch_size + _final_episodes(scenario),
                            done=len(store.episodes()))

    def stages(self):
        """Walks the study; yields a Stage wherever episodes are missing (the
        walk goes on once they are stored).  Sets ``ended`` at the end."""
        scenario, store = self.scenario, self.store
        outer = scenario.outer
        strategy = outer_strategy(scenario)
        strategy.fit_memo = store.fit_memo()
        rows, status, reason = self.rows, "done", ""
        summary = None
        for iteration in range(outer.iterations):
            points = store.batch(iteration)
            if points is None:
                points = propose_batch(strategy, scenario, iteration)
                if not points:
                    reason = (f"iteration {iteration + 1}: every design left in the reduced space has run "
                              "(outer.settings.repeat_designs = true runs them again)")
                    status = "stopped" if iteration == 0 else "done"
                    break
                store.save_batch(iteration, points)
            jobs = [(slot, p, seed, episode_config(scenario, p, seed)) for slot, p in enumerate(points)
                    for seed in [_episode_seed(outer.seed, iteration, slot)]]
            done = yield from self._episodes("batch", iteration, jobs)
            results = [done[slot] for slot in range(len(points))]
            ok, failed = tell_results(strategy, scenario, results)
            if len(failed) > outer.max_failed_fraction * len(results) or not (ok or rows):
                reasons = sorted({r.reason for r in failed})
                at_start = all(r.summary.get("failure_time") == 0.0 for r in failed)
                hint = ("every one before its first step: check the FMU on its own (`codesign episode`)" if at_start
                        else "the design space or the controller is probably wrong for this plant")
                status, reason = "stopped", (f"iteration {iteration + 1}: {len(failed)} of {len(results)} episodes "
                                             f"failed ({'; '.join(reasons[:3])}{'; ...' if len(reasons) > 3 else ''}); "
                                             + hint)
                break
            summary = update_strategy(strategy, scenario, iteration)
            row = _iteration_row(scenario, iteration, summary, store, ok, failed)
            stored = {s["iteration"]: s for s in store.iterations()}
            if iteration + 1 in stored and stored[iteration + 1]["best_design"] != row["best_design"]:
                log.warning("iteration %d replayed to a different design than stored", iteration + 1)
            if iteration + 1 not in stored:
                self.new_rows.append(row)
            store.save_iteration(iteration + 1, row)
            store.set_meta(wall_seconds=self.wall_before + time.perf_counter() - self.wall_start)
            rows.append(row)
            self.progress.iteration_done(row, iteration_line(scenario, row))
            if summary.reduced_percent >= outer.stop_reduction:
                reason = f"design space reduced by {summary.reduced_percent:.1f} % (stop_reduction {outer.stop_reduction:g} %)"
                break
            if outer.stop_flatness > 0 and summary.flatness_percent <= outer.stop_flatness:
                reason = (f"response surface flat to {summary.flatness_percent:.2f} % over the reduced space "
                          f"(stop_flatness {outer.stop_flatness:g} %)")
                break
        else:
            reason = f"{outer.iterations} iterations"
        self.status, self.reason = status, reason
        if status == "done" and summary is not None:
            self.final = yield from self._finish(summary)
        self.ended = True

    def _episodes(self, role, iteration, jobs, labels=None):
        """{slot: final record} of ``jobs`` once all are stored; yields a
        Stage of those still missing until then."""
        while True:
            done, rerun = finished_episodes(self.store, role, iteration)
            missing = [job for job in jobs if job[0] not in done]
            if not missing:
                return done
            yield Stage(role, iteration, missing, rerun, dict(labels or {}))

    def _finish(self, summary):
        """The confirmation episode at the perceived optimum and the Table 16
        comparison with the nominal plant and controller."""
        scenario = self.scenario
        outer, space = scenario.outer, scenario.design
        best = [summary.best_point[n] for n in space.names]
        final = {"design": best}
        if not outer.confirm:
            return final
        seed = _episode_seed(outer.seed, -1, 0)
        confirm = (yield from self._episodes("confirm", -1, [(0, best, seed, episode_config(scenario, best, seed))]))[0]
        final["confirm"] = confirm
        observed = best_batch_record(scenario.sense, self.store.episodes("batch"))
        margin = KEEP_OBSERVED_SD * summary.predicted_sd
        if (confirm.ok and observed is not None and observed.design != best
                and better(scenario.sense, observed.J + (margin if scenario.sense == "min" else -margin), confirm.J,
                           _largest_J(self.store))):
            # the perceived optimum flew worse than a design the study has flown, by more than the response
            # surface's uncertainty there: that one is the answer, its batch episode (measured as a
            # confirmation is) its confirmation
            final.update(perceived={"design": best, "confirm": confirm}, design=list(observed.design),
                         confirm=observed)
            best, confirm = list(observed.design), observed
        if not confirm.ok:
            return final
        controller = confirm.controller
        if outer.refine:
            controller = yield from self._refine(final, best, controller)
        if not outer.compare:
            return final
        cases = comparison_cases(scenario, best, controller)
        jobs = [(slot, point, None, episode_config(scenario, point, None, controller, adaptive=False))
                for slot, (_, point, controller) in enumerate(cases)]
        done = yield from self._episodes("compare", -1, jobs, {slot: label for slot, (label, _, _) in enumerate(cases)})
        final["compare"] = [(label, point, controller, done[slot])
                            for slot, (label, point, controller) in enumerate(cases)]
        return final

    def _refine(self, final, best, adapted):
        """The confirmed controller and its neighbours on the inner loop's
        grid, flown at fixed parameters at the study's design (the Table 16
        episode); returns the best of them, the confirmed one unless a
        neighbour beat it.  The inner loop's answer is a grid point of a
        noisy estimate: near a sharp optimum one step off costs more than
        the 2 d such episodes (docs/nested_study.md)."""
        scenario = self.scenario
        spec = scenario.adapter
        grid = build_adapter(spec, scenario.sense, scenario.dt)
        points = grid.grid_neighbours([adapted[n] for n in spec.names])
        controllers = [dict(adapted)] + [dict(zip(spec.names, p.tolist())) for p in points[1:]]
        jobs = [(slot, best, None, episode_config(scenario, best, None, c, adaptive=False))
                for slot, c in enumerate(controllers)]
        done = yield from self._episodes("refine", -1, jobs)
        flown = final["refine"] = [(c, done[slot]) for slot, c in enumerate(controllers)]
        chosen = 0
        for slot, (_, record) in enumerate(flown):
            if record.ok and (not flown[chosen][1].ok or better(scenario.sense, record.J, flown[chosen][1].J,
                                                                  _largest_J(self.store))):
                chosen = slot
        final["refined"] = chosen
        return flown[chosen][0]

    def conclude(self) -> StudyResult:
        """Writes result.json of a study whose walk has ended."""
        store, scenario = self.store, self.scenario
        wall = time.perf_counter() - self.wall_start
        store.set_meta(wall_seconds=self.wall_before + wall)
        result = _result(scenario, store, self.status, self.reason, self.rows, self.final, self.wall_before + wall,
                         wall)
        status, reason = result["status"], result["reason"]
        store.check_same()  # the store is the truth: no result.json for episodes it no longer holds
        path = write_result(store.run_dir, result)
        store.set_meta(status=status, reason=reason)
        self.progress.finish()
        return StudyResult(status, reason, result, path)


def run_study(store: Store, scenario: Scenario, executor, progress=None) -> StudyResult:
    """Runs (or continues) the study in ``store`` to its end and writes
    result.json.  ``progress``: a codesign.progress.Progress (or None)."""
    study = Study(store, scenario, progress)
    episodes = _Episodes(scenario, store, executor, study.progress)
    for stage in study.stages():
        episodes.run(stage.role, stage.iteration, stage.jobs, stage.rerun)
    return study.conclude()


def outer_strategy(scenario):
    """The scenario's outer strategy over its candidate set, before its first iteration."""
    from .outer import CandidateSet, make_strategy

    outer, space = scenario.outer, scenario.design
    candidates = CandidateSet(space.names, space.lower, space.upper, outer.points_per_axis, space.values)
    return make_strategy(outer.strategy, candidates, scenario.sense, **outer.settings)


# Each iteration draws from its own random streams, [seed, iteration, 0] to propose and [seed, iteration, 1]
# to update: a resumed study and a replay reach the decisions of an uninterrupted run.

def propose_batch(strategy, scenario, iteration) -> list:
    """The batch of designs (SI) the strategy proposes for ``iteration`` (0-based)."""
    outer = scenario.outer
    return strategy.propose(outer.batch_size, np.random.default_rng([outer.seed, iteration, 0])).tolist()


def update_strategy(strategy, scenario, iteration):
    """The strategy's update after ``iteration``'s results (0-based): its IterationSummary."""
    return strategy.update(np.random.default_rng([scenario.outer.seed, iteration, 1]))


def tell_results(strategy, scenario, records):
    """Gives the outer strategy an iteration's episodes: failed ones are
    excluded (no invented value), successful ones told with their J and the
    noise of eq 90.  Returns (ok, failed) records."""
    ok = [r for r in records if r.ok]
    failed = [r for r in records if not r.ok]
    if failed:
        strategy.exclude(np.array([r.design for r in failed]))
    if ok:
        strategy.tell(np.array([r.design for r in ok]), np.array([r.J for r in ok]), _noise_variances(scenario, ok))
    return ok, failed


def _final_episodes(scenario):
    plant_only = scenario.adapter is None and "controller" not in scenario.design.kinds
    cases = 2 if plant_only else 4  # comparison_cases
    outer = scenario.outer
    refine = 1 + 2 * len(scenario.adapter.names) if outer.refine else 0  # at most
    return (1 + refine + (cases if outer.compare else 0)) if outer.confirm else 0


def _noise_variances(scenario, records):
    """Per-point noise of the outer GP: the inner loop's variance of the
    optimum (eq 90, of J_inst) in units of the episode's J (eq 22 integrates
    J_inst over the evaluation window, eq 24 averages it); None without it."""
    spec = scenario.adapter
    if spec is None:
        return None
    variances = [r.optimum_variance for r in records]
    if any(v is None or not math.isfinite(v) for v in variances):
        return None
    integral = make_objective(scenario.episode_config()).integral
    scale = spec.eval_seconds ** 2 if integral else 1.0
    return np.array(variances) * scale


def _nearest_record(design_point, records, space):
    span = np.array(space.upper) - np.array(space.lower)
    d = [np.linalg.norm((np.array(r.design) - design_point) / span) for r in records]
    return records[int(np.argmin(d))]


def _iteration_row(scenario, iteration, summary, store, ok, failed):
    space = scenario.design
    point = np.array([summary.best_point[n] for n in space.names])
    evaluated = [r for r in store.episodes("batch") if r.ok and r.iteration <= iteration]
    nearest = _nearest_record(point, evaluated, space)
    return {"iteration": iteration + 1, "best_design": space.typed(point),
            "controller": scenario.typed_controller(nearest.controller),
            "controller_from": space.typed(nearest.design),
            "predicted_J": summary.predicted_J, "predicted_sd": summary.predicted_sd,
            "reduced_percent": summary.reduced_percent, "flatness_percent": summary.flatness_percent,
            "episodes_ok": len(ok), "episodes_failed": len(failed), "model": summary.model}


def iteration_line(scenario, row) -> str:
    """An iteration's row as the line `codesign run` prints."""
    design, controller = values_text(row["best_design"]), values_text(row["controller"])
    return (f"iteration {row['iteration']}: best {design}" + (f"; {controller}" if controller else "")
            + f"; J^ = {row['predicted_J']:.5g} +- {row['predicted_sd']:.2g}; "
            f"reduction {row['reduced_percent']:.1f} %; {row['episodes_ok']} ok, {row['episodes_failed']} failed")


def comparison_cases(scenario, best, adapted) -> list:
    """The Table 16 comparison: (label, design point, controller values)
    of the optimal system (``best`` with the ``adapted`` controller of its
    confirmation episode), the optimal plant with the nominal controller,
    the nominal plant with the optimal controller and the nominal system,
    each flown at fixed parameters."""
    nominal_point = _nominal_point(scenario)
    if scenario.adapter is None:  # controller design variables are part of the point: mix them explicitly
        return _mix_fixed_controller_cases(scenario, best, nominal_point)
    adapted = dict(adapted)
    nominal_controller = {n: v for n, v in zip(scenario.adapter.names, scenario.adapter.initial)}
    return [("optimal system", best, adapted), ("optimal plant, nominal controller", best, nominal_controller),
            ("nominal plant, optimal controller", nominal_point, adapted),
            ("nominal system", nominal_point, nominal_controller)]


def _nominal_point(scenario):
    """The design variables at the scenario's nominal values: its plant
    parameters (else the FMU's start values) and controller values."""
    from .modeldesc import read_variables

    variables = None
    point = []
    for name, kind in zip(scenario.design.names, scenario.design.kinds):
        if kind == "controller":
            point.append(scenario.controller[name])
        elif name in scenario.plant:  # an external plant's are all here: its declared starts
            point.append(scenario.plant[name])
        else:
            variables = variables or read_variables(scenario.fmu_path())
            point.append(variables[name].start)
    return point


def _mix_fixed_controller_cases(scenario, best, nominal):
    kinds = scenario.design.kinds

    def mix(plant_from, controller_from):
        return [p if k == "plant" else c for p, c, k in zip(plant_from, controller_from, kinds)]

    if "controller" not in kinds:  # a plant-only design: no controller to mix
        return [("optimal system", best, {}), ("nominal system", nominal, {})]
    return [("optimal system", best, {}), ("optimal plant, nominal controller", mix(best, nominal), {}),
            ("nominal plant, optimal controller", mix(nominal, best), {}), ("nominal system", nominal, {})]


def _result(scenario, store, status, reason, rows, final, wall_seconds, wall_this_run):
    space = scenario.design
    totals = store.totals()
    out = {"status": status, "reason": reason, "name": scenario.name, "scenario": scenario.source,
           "fmu": scenario.fmu if scenario.external else str(scenario.fmu_path()), "fmu_sha256": store.meta("fmu_sha256"), "mode": scenario.mode,
           "objective": {"kind": scenario.objective, "sense": scenario.sense},
           "strategy": {"outer": scenario.outer.strategy, "inner": scenario.adapter.kind if scenario.adapter else None},
           "seed": scenario.outer.seed, "design_variables": _design_variables(space),
           "iterations": rows, "episodes": {k: totals[k] for k in ("episodes", "ok", "failed", "error", "crashed")},
           "simulated_seconds": totals["simulated_seconds"], "episode_wall_seconds": totals["episode_wall_seconds"],
           "wall_seconds": wall_seconds, "wall_seconds_this_run": wall_this_run, "codesign_version": __version__,
           "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    observed = best_observed(scenario, store)
    if observed is not None:
        out["best_observed"] = observed
    if not final:
        return out
    plant, controller = space.split(final["design"])
    best = {"plant": _typed_plant(scenario, plant), "plant_si": plant, "controller": scenario.typed_controller(controller),
            "controller_si": controller, "predicted_J": rows[-1]["predicted_J"] if rows else None}
    perceived = final.get("perceived")
    if perceived is not None:  # the perceived optimum flew worse than the best batch episode: that design is kept
        record = perceived["confirm"]
        best["design_source"] = "observed"
        best["perceived_optimum"] = {"design": space.typed(perceived["design"]), "predicted_J": best["predicted_J"],
                                     "confirm": {"status": record.status, "J": record.J, "reason": record.reason,
                                                 "convergence_time": record.convergence_time}}
        best["predicted_J"] = None
    elif final.get("confirm") is not None:
        best["design_source"] = "perceived optimum"
    confirm = final.get("confirm")
    if confirm is not None:
        best["confirm"] = {"status": confirm.status, "J": confirm.J, "reason": confirm.reason,
                           "convergence_time": confirm.convergence_time}
        if confirm.ok:
            best["controller_si"] = {**controller, **confirm.controller}
            best["controller"] = scenario.typed_controller(best["controller_si"])
            best["objective"] = confirm.J
        else:
            out["status"] = "unconfirmed"
            out["reason"] += f"; the confirmation episode at the perceived optimum failed: {confirm.reason}"
    refine = final.get("refine")
    if refine:
        chosen = final["refined"]
        best["refine"] = [{"controller": scenario.typed_controller(c), "status": r.status, "J": r.J,
                           "reason": r.reason, "kept": slot == chosen} for slot, (c, r) in enumerate(refine)]
        if chosen:  # a neighbour beat the confirmed controller
            best["adapted_controller"] = best["controller"]
            best["controller_si"] = {**best["controller_si"], **refine[chosen][0]}
            best["controller"] = scenario.typed_controller(best["controller_si"])
            best["objective"] = refine[chosen][1].J
    compare = final.get("compare")
    if compare:
        table = []
        for label, point, ctrl, record in compare:
            p, c = space.split(point)
            table.append({"case": label, "plant": _typed_plant(scenario, p),
                          "controller": scenario.typed_controller({**c, **ctrl}), "status": record.status, "J": record.J,
                          "reason": record.reason})
        out["table16"] = table
        if compare[0][3].ok:
            best["objective"] = compare[0][3].J  # the fixed-parameter episode an export reproduces
            spec = scenario.adapter
            best["objective_episode"] = ({"duration": spec.warmup + spec.eval_seconds,
                                          "window": [spec.warmup, spec.warmup + spec.eval_seconds]} if spec else
                                         {"duration": scenario.duration, "window": list(scenario.window)})
        kept = nominal_controller_kept(scenario.sense, compare) if scenario.adapter is not None else None
        if kept is not None:  # the adapted controller lost to the nominal one at the optimal plant: keep the nominal
            best["controller_source"] = "nominal"
            best.setdefault("adapted_controller", best["controller"])
            best["controller_si"] = {**best["controller_si"], **kept[0]}
            best["controller"] = scenario.typed_controller(best["controller_si"])
            best["objective"] = kept[1]
        elif scenario.adapter is not None:
            best["controller_source"] = "refined" if refine and final["refined"] else "adapted"
    out["best"] = best
    # the batch episodes are measured as the confirmation is (adaptive, when there is an inner loop); a kept
    # nominal controller's fixed-parameter J is the study's answer itself
    kept_nominal = best.get("controller_source") == "nominal"
    measured = (best["confirm"]["J"] if confirm is not None and confirm.ok and not kept_nominal
                else best.get("objective"))
    scale = _largest_J(store)
    warnings = [kept_observed_note(best, observed) if perceived is not None else
                worse_than_observed(scenario.sense, measured, observed, space.typed(final["design"]), scale),
                kept_nominal_note(best) if kept_nominal else worse_than_nominal(scenario.sense, out.get("table16", ()))]
    if any(warnings):
        out["warnings"] = [w for w in warnings if w]  # the command line prints them
    return out


def nominal_controller_kept(sense, compare):
    """(nominal controller values SI, its J) when the Table 16 row "optimal
    plant, nominal controller" beats the "optimal system" (the same plant
    with the adapted controller, both flown at fixed parameters over the
    same window), else None: the study then keeps the nominal controller
    (issue 17: an adapted controller worse than the nominal one in the
    confirmation is not the study's answer)."""
    rows = {label: (ctrl, record) for label, _, ctrl, record in compare}
    if "optimal system" not in rows or "optimal plant, nominal controller" not in rows:
        return None
    adapted, nominal = rows["optimal system"][1], rows["optimal plant, nominal controller"]
    if not (adapted.ok and nominal[1].ok):
        return None
    if not better(sense, nominal[1].J, adapted.J):
        return None
    return dict(nominal[0]), nominal[1].J


def kept_nominal_note(best) -> str:
    """The warning of a study that kept the nominal controller at its optimal plant."""
    adapted = ", ".join(f"{k} = {v:.6g}" for k, v in best["adapted_controller"].items())
    nominal = ", ".join(f"{k} = {v:.6g}" for k, v in best["controller"].items())
    return (f"at the optimal plant the adapted controller ({adapted}) is worse than the nominal one ({nominal}, "
            f"J = {best['objective']:.6g}) in the Table 16 confirmation: the study keeps the nominal controller")


def kept_observed_note(best, observed) -> str:
    """The warning of a study that kept its best batch design over the perceived optimum."""
    perceived = best["perceived_optimum"]
    return (f"the perceived optimum ({values_text(perceived['design'], 5)}) flew "
            f"J = {perceived['confirm']['J']:.6g} in its confirmation, worse than J = {observed['J']:.6g} observed at "
            f"{values_text(observed['design'], 5)} (iteration {observed['iteration']}) by more than "
            f"{KEEP_OBSERVED_SD:g} standard deviations of the response surface: the study keeps the observed design")


def worse_than_nominal(sense, table16) -> str:
    """A warning when a Table 16 row beats the optimal system, else ""."""
    rows = {row["case"]: row for row in table16 if row["J"] is not None}
    best = rows.get("optimal system")
    if best is None:
        return ""
    winners = [r for label, r in rows.items() if label != "optimal system" and better(sense, r["J"], best["J"])]
    if not winners:
        return ""
    top = (min if sense == "min" else max)(winners, key=lambda r: r["J"])
    return (f"the {top['case']} (J = {top['J']:.6g}) beats the optimal system (J = {best['J']:.6g}) in the "
            "Table 16 comparison: the study did not find a better design than that one; run more iterations or "
            "a larger batch, or check the inner loop's settings")


def worse_than_observed(sense, J, observed, design=None, scale=0.0) -> str:
    """A warning when the perceived optimum's J is worse than the best
    observed episode's (``observed`` of :func:`best_observed`) at another
    design, else "".  ``design``: the perceived optimum, typed (at the same
    design the two J differ only by how they were measured: an adaptive
    batch episode against the fixed-parameter one)."""
    if J is None or observed is None or (design is not None and observed["design"] == design):
        return ""
    seen = observed["J"]
    if not better(sense, seen, J, scale):
        return ""
    return (f"the perceived optimum's J = {J:.6g} is worse than J = {seen:.6g} observed at "
            + values_text(observed["design"], 5)
            + f" (iteration {observed['iteration']}); the response surface may be wrong there: run more "
            "iterations or a larger batch, or take the observed design")


def best_batch_record(sense, records):
    """The best successful one of a study's batch episodes (EpisodeRecords), None before any."""
    ok = [r for r in records if r.ok]
    if not ok:
        return None
    return (min if sense == "min" else max)(ok, key=lambda rec: rec.J)


def better(sense, a, b, scale=0.0) -> bool:
    """J = a better than J = b beyond rounding; ``scale``, the largest |J|
    of the study, keeps two values at the noise floor from differing."""
    return (a < b if sense == "min" else a > b) and abs(a - b) > 1e-9 * max(abs(a), abs(b), scale)


def _largest_J(store) -> float:
    return max((abs(r.J) for r in store.episodes() if r.ok), default=0.0)


def best_observed(scenario, store):
    """The best successful batch episode of the study: its design (typed),
    J, iteration (1-based) and slot; None before any."""
    r = best_batch_record(scenario.sense, store.episodes("batch"))
    if r is None:
        return None
    return {"design": scenario.design.typed(r.design), "J": r.J, "iteration": r.iteration + 1, "slot": r.slot,
            "controller": scenario.typed_controller(r.controller)}


def _typed_plant(scenario, plant):
    units = dict(zip(scenario.design.names, scenario.design.units))
    return {n: v if isinstance(v, (bool, int)) else v / units[n][1] for n, v in plant.items()}  # ints, bools as is


def _design_variables(space) -> dict:
    """result.json's design variables: kind, bounds as typed, unit; a discrete one's FMI type and its
    admissible values as their type (an integer range by its bounds)."""
    out = {}
    for n, k, lo, hi, u, t, a in zip(space.names, space.kinds, space.lower, space.upper, space.units, space.types,
                                     space.values):
        if a is None:
            out[n] = {"kind": k, "lower": lo / u[1], "upper": hi / u[1], "unit": u[0]}
        else:
            out[n] = {"kind": k, "lower": a[0], "upper": a[-1], "unit": u[0], "type": t,
                      **({} if isinstance(a, range) else {"values": list(a)})}
    return out


def format_result(result: dict) -> str:
    """The per-iteration table (Tables 9-15) and the Table 16 comparison, as Markdown."""
    lines = []
    rows = result.get("iterations", [])
    if rows:
        design = list(rows[0]["best_design"])
        controller = list(rows[0]["controller"])
        head = ["iteration", *[f"{n}*" for n in design], *[f"{n}*" for n in controller], "J^ (predicted)",
                "% reduction"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in rows:
            cells = [str(row["iteration"]), *[value_text(row['best_design'][n]) for n in design],
                     *[f"{row['controller'].get(n, float('nan')):.4g}" for n in controller],
                     f"{row['predicted_J']:.5g}", f"{row['reduced_percent']:.2f}"]
            lines.append("| " + " | ".join(cells) + " |")
    refine = (result.get("best") or {}).get("refine")
    if refine:
        names = list(refine[0]["controller"])
        lines += ["", "| refinement | " + " | ".join(names) + " | J |", "|" + "---|" * (len(names) + 2)]
        for k, row in enumerate(refine):
            label = ("confirmed controller" if k == 0 else "grid neighbour") + (" (kept)" if row["kept"] else "")
            J = f"{row['J']:.5g}" if row["J"] is not None else f"failed: {row['reason']}"
            lines.append("| " + " | ".join([label, *[f"{row['controller'][n]:.4g}" for n in names], J]) + " |")
    if "table16" in result:
        t = result["table16"]
        plant_names, ctrl_names = list(t[0]["plant"]), list(t[0]["controller"])
        head = ["case", *plant_names, *ctrl_names, "J"]
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in t:
            J = f"{row['J']:.5g}" if row["J"] is not None else f"failed: {row['reason']}"
            lines.append("| " + " | ".join([row["case"], *[value_text(row['plant'][n]) for n in plant_names],
                                            *[f"{row['controller'][n]:.4g}" for n in ctrl_names], J]) + " |")
    return "\n".join(lines)
