"""codesign: nested plant/controller co-design over FMUs.

Commands: run, resume, ask, tell, episode, adapt, rig, sweep, build-fmu, scenarios, inspect, export, report.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import pathlib
import sys

from . import __version__
from .errors import CodesignError, ToolchainError
from .specs import values_text

log = logging.getLogger("codesign")


def cmd_build_fmu(args):
    from .fmubuild import build_fmu

    print(build_fmu("bat", out=args.out, force=args.force))
    return 0


def cmd_scenarios(args):
    """The bundled scenarios with their descriptions, or one copied out."""
    from .bundled import bundled_scenario, bundled_scenarios, copy_scenario

    if args.copy:
        name, folder = args.copy
        path = copy_scenario(name, folder)
        print(path)
        fmu = bundled_scenario(name).fmu
        if fmu and not fmu.startswith("bundled:"):  # an external plant has none
            print(f"codesign scenarios: note: its plant.fmu = {fmu!r} is relative to the copy: point it at your FMU",
                  file=sys.stderr)
        return 0
    listed = bundled_scenarios()
    width = max(len(s.name) for s in listed)
    for s in listed:
        print(f"{s.name:<{width}}  {s.description}")
    print("\nrun one with `codesign run NAME` (or episode, adapt, sweep); "
          "`codesign scenarios --copy NAME DIR` writes DIR/NAME.toml to start your own")
    return 0


def _scenario(args):
    from .api import load_scenario

    # --fmu: the scenario is checked against the replacement before anything runs
    return load_scenario(args.scenario, mode=args.mode, set=args.set or (), fmu=getattr(args, "fmu", None))


def cmd_episode(args):
    """One closed-loop episode at fixed controller parameters."""
    from .api import run_episode

    if args.duration is not None:  # with the --set values: one read checks them together
        args.set = [*(args.set or ()), f"duration={args.duration}"]
    result = run_episode(_scenario(args), out=args.out)
    scenario, out = result.scenario, result.path
    if not result.ok:
        print(f"codesign episode: episode failed at t = {result.failure_time:.3f} s: {result.reason}", file=sys.stderr)
        return 1
    label = scenario.index_label()
    print(f"{scenario.name}: {scenario.case_title()}, {result.simulated_seconds:g} s simulated in "
          f"{result.wall_seconds:.2f} s wall")
    if scenario.adapter is not None:
        print("  " + _adapted_line(scenario, result))
    window = result.window
    means = "".join(f"; {key.replace('_', ' ')} {value:.4f}" for key, value in result.means.items())
    print(f"  {label} over [{window[0]:g}, {window[1]:g}] s: {result.J:.6g}{means}")
    print(f"  wrote {out / 'trace.csv'} and {out / 'summary.json'}")
    return 0


def _adapted_line(scenario, result):
    def with_unit(name, value):
        unit = scenario.controller_unit(name)
        return f"{name} = {value:.4g}" + ("" if unit in ("", "1") else f" {unit}")  # dimensionless: no unit

    typed = ", ".join(with_unit(n, v) for n, v in result.controller.items())
    conv = (f"converged at t = {result.convergence_time:.1f} s" if result.convergence_time is not None
            else "not converged (frozen at the latest start of the evaluation window)")
    reduced = "" if result.reduced_fraction is None else f", reduced space {100 * result.reduced_fraction:.1f} %"
    return f"{scenario.adapter.kind}: {conv}, optimum {typed}{reduced}"


def cmd_adapt(args):
    """Adaptive episodes from several initial conditions (Table 7)."""
    from dataclasses import replace

    from .episode import episode_outcome
    from .executors import LocalExecutor, SerialExecutor
    from .scenario import ScenarioError

    if args.duration is not None:
        args.set = [*(args.set or ()), f"duration={args.duration}"]
    scenario = _scenario(args)
    spec = scenario.adapter
    if spec is None:
        raise ScenarioError(scenario.source, "inner", "the scenario has no [inner] section to adapt with")
    starts = []
    for text in args.start or [""]:
        initial = dict(zip(spec.names, spec.initial))
        for item in filter(None, text.split(",")):
            name, sep, value = item.partition("=")
            if not sep or name not in initial:
                raise ScenarioError("--start", item, f"expected NAME=VALUE with NAME one of {', '.join(spec.names)}")
            initial[name] = scenario.controller_specs[name].to_si(float(value))
        for i, name in enumerate(spec.names):
            if not spec.lower[i] <= initial[name] <= spec.upper[i]:
                raise ScenarioError("--start", name, "initial value outside the adapted bounds")
        starts.append(initial)
    if args.live is not None:
        return _adapt_live(args, scenario, starts)
    items = []
    for initial in starts:
        config = scenario.episode_config()
        config.adapter = replace(spec, initial=tuple(initial[n] for n in spec.names))
        config.trace_every = 0
        items.append((str(scenario.fmu_path()), config))
    executor = SerialExecutor() if args.workers == 1 or len(items) == 1 else LocalExecutor(args.workers)
    results = [None] * len(items)
    try:
        for i, result in executor.map(_adapt_task, items):
            results[i] = episode_outcome(result)
    finally:
        executor.close()
    return _adapt_report(args, scenario, starts, results)


def _adapt_live(args, scenario, starts):
    """The inner loop against a rig's live signal (codesign.live, docs/lab.md)."""
    import time

    from .live import LiveAdapter, serve

    if len(starts) > 1:
        print("codesign adapt: --live runs one episode: give at most one --start", file=sys.stderr)
        return 2
    session = LiveAdapter(scenario, starts[0])
    wall = time.perf_counter()
    serve(session, args.live, wait=args.wait, say=lambda text: print(f"codesign adapt: {text}", file=sys.stderr,
                                                                      flush=True))
    result = session.result(time.perf_counter() - wall)
    if session.missing or session.ignored:
        print(f"codesign adapt: {session.samples} samples, {session.missing} missing, {session.ignored} ignored",
              file=sys.stderr)
    costs = sorted(session.wall_update)
    if costs:
        print(f"codesign adapt: an update took {1e3 * costs[len(costs) // 2]:.3f} ms (median), "
              f"{1e3 * costs[int(0.99 * (len(costs) - 1))]:.3f} ms (99th percentile) of the "
              f"{1e3 * scenario.dt:g} ms sample period", file=sys.stderr)
    if args.live == "-":  # stdout is the protocol: the table goes to stderr
        return _adapt_report(args, scenario, starts, [result], stream=sys.stderr)
    return _adapt_report(args, scenario, starts, [result])


def _adapt_report(args, scenario, starts, results, stream=None):
    spec = scenario.adapter
    names = list(spec.names)
    units = [scenario.controller_unit(n) for n in names]
    head = ([f"{n}_0 ({u})" for n, u in zip(names, units)] + [f"{n}* ({u})" for n, u in zip(names, units)]
            + ["conv. time (s)", "J", "var of optimum (eq 90)", "reduced space (%)", "reduced bounds",
               "flatness reduced / full (%)"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for initial, r in zip(starts, results):
        t0 = [f"{scenario.controller_specs[n].from_si(initial[n]):.4g}" for n in names]
        if not r.ok:
            lines.append("| " + " | ".join(t0 + ["failed: " + r.reason] + [""] * (len(head) - len(t0) - 1)) + " |")
            continue
        best = [f"{v:.4g}" for v in scenario.typed_controller(r.controller).values()]
        conv = "not converged" if r.convergence_time is None else f"{r.convergence_time:.1f}"
        red = "" if r.reduced_fraction is None else f"{100 * r.reduced_fraction:.1f}"
        rep = r.adapter_report
        bounds = flat = ""
        if rep:
            lo, hi = (scenario.typed_controller(rep[k]) for k in ("reduced_lower", "reduced_upper"))
            bounds = "; ".join(f"{n} [{lo[n]:.4g}, {hi[n]:.4g}]" for n in names)
            flat = f"{100 * rep['flatness_reduced']:.2f} / {100 * rep['flatness_full']:.1f}"
        lines.append("| " + " | ".join(t0 + best + [conv, f"{r.J:.5g}", f"{r.optimum_variance:.3g}", red, bounds,
                                                    flat]) + " |")
    text = (f"{scenario.name}: {spec.kind} adaptation of {', '.join(names)} ({scenario.mode}, {scenario.objective}), "
            f"evaluation window {spec.eval_seconds:g} s after convergence\n\n" + "\n".join(lines))
    print(text, file=stream or sys.stdout)
    if args.out:
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "adapt.md").write_text(text + "\n")
        (out / "adapt.json").write_text(json.dumps(
            [{"initial": scenario.typed_controller(s), "result": r.summary(),
              "optimum": scenario.typed_controller(r.controller)}
             for s, r in zip(starts, results)], indent=2) + "\n")
    failed = [r for r in results if not r.ok]
    if failed:
        print(f"codesign adapt: {len(failed)} of {len(results)} starts failed: {failed[0].reason}", file=sys.stderr)
    return 0 if not failed else 1


def _adapt_task(item):
    from .episode import run_episode_on

    fmu, config = item
    return run_episode_on(fmu, config)


def cmd_rig(args):
    """A rig simulator speaking the live protocol (codesign.rig)."""
    from .rig import fly

    if args.duration is not None:
        args.set = [*(args.set or ()), f"duration={args.duration}"]
    scenario = _scenario(args)
    result = fly(scenario, args.connect, speed=args.speed, wait=args.wait,
                 say=lambda text: print(f"codesign rig: {text}", file=sys.stderr, flush=True))
    out = sys.stderr if args.connect == "-" else sys.stdout
    controller = values_text(scenario.typed_controller(result.controller), 5)
    tc = "" if result.t_c is None else f", t_c = {result.t_c:.1f} s"
    again = f", {result.reconnections} reconnection(s)" if result.reconnections else ""
    print(f"{scenario.name}: {result.simulated_seconds:g} s flown in {result.wall_seconds:.1f} s wall "
          f"({result.simulated_seconds / max(result.wall_seconds, 1e-9):.1f}x real time){again}; {result.state}{tc}; "
          f"{controller}" + (f"; J = {result.J:.6g}" if result.J is not None else ""), file=out)
    if result.status != "ok":
        print(f"codesign rig: episode {result.status}: {result.reason}", file=sys.stderr)
        return 1
    return 0


def cmd_sweep(args):
    """Brute-force grid of episodes."""
    from .executors import LocalExecutor, SerialExecutor
    from .sweep import best, failure_lines, format_table, parse_axis, reduce_best, run_sweep, write_csv

    axes = [parse_axis(g) for g in args.grid]
    assignments = list(args.set or ())
    if args.duration is not None:
        assignments.append(f"duration={args.duration}")
    executor = SerialExecutor() if args.workers == 1 else LocalExecutor(args.workers)

    def progress(done, total, point, result):
        if not args.quiet:
            value = "failed: " + result.reason if not result.ok else f"J = {result.J:.5g}"
            print(f"[{done}/{total}] {', '.join(f'{k}={v:g}' for k, v in point.items())}: {value}",
                  file=sys.stderr, flush=True)

    try:
        rows = run_sweep(args.scenario, axes, args.mode, assignments, executor, progress)
    finally:
        executor.close()
    from .scenario import load_scenario
    scenario = load_scenario(args.scenario, mode=args.mode, assignments=assignments)
    sense = scenario.sense
    table = format_table(rows)
    if args.best_over:
        if args.best_over not in rows[0][0]:
            print(f"codesign sweep: --best-over {args.best_over} is not a --grid axis", file=sys.stderr)
            return 1
        table = (f"best {args.best_over} for each point (J @ {args.best_over}):\n\n"
                 + format_table(reduce_best(rows, args.best_over, sense)))
    top = best(rows, sense)
    failed = sum(1 for _, r in rows if not r.ok)
    lines = [f"Sweep of {scenario.name} ({scenario.mode}, {scenario.objective}, window "
             f"[{scenario.window[0]:g}, {scenario.window[1]:g}] s), {len(rows)} episodes, {failed} failed", "",
             table, ""]
    if failed:
        lines += [*failure_lines(rows), ""]
    if top:
        lines.append("best: " + ", ".join(f"{k} = {v:g}" for k, v in top[0].items()) + f", J = {top[1].J:.6g}")
    text = "\n".join(lines)
    print(text)
    if args.out:
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "sweep.csv", rows)
        (out / "sweep.md").write_text(text + "\n")
    if failed == len(rows):
        reason = next(r.reason for _, r in rows)
        print(f"codesign sweep: all {len(rows)} episodes failed: {reason}", file=sys.stderr)
        return 1
    return 0


def cmd_run(args):
    """A nested co-design study (outer loop over [design], inner loop per episode)."""
    from .api import default_run_dir
    from .study import start_study

    scenario = _scenario(args)
    out = pathlib.Path(args.out) if args.out else default_run_dir(scenario)
    return _run_study(args, lambda: (start_study(scenario, out, seed=args.seed), scenario))


def cmd_resume(args):
    """Continues a stopped study from its store."""
    from .study import resume_study

    return _run_study(args, lambda: resume_study(args.run_dir))


def _run_study(args, open_store):
    from .api import complete_study
    from .progress import Progress
    from .study import format_result

    def progress(store, scenario):
        outer = scenario.outer
        if not args.quiet:
            inner = (scenario.adapter.kind + " inner loop over " + ", ".join(scenario.adapter.names)
                     if scenario.adapter else "fixed controller")
            print(f"{scenario.name}: {outer.strategy} outer loop over {', '.join(scenario.design.names)}, {inner}"
                  f"; {outer.iterations} iterations of {outer.batch_size}; store {store.path}", file=sys.stderr)
        return Progress(enabled=not args.quiet, verbose=args.verbose, sense=scenario.sense)

    study = complete_study(open_store, args.workers, args.dask, progress)
    result = study.result
    print(format_result(result))
    best = result.get("best")
    if best:
        values = {**best["plant"], **best["controller"]}
        objective = best.get("objective")
        print("\nbest design: " + values_text(values, 5)
              + (f"; J = {objective:.6g}" if objective is not None else ""))
    observed = result.get("best_observed")
    if observed:
        print("best observed: " + values_text({**observed["design"], **observed["controller"]}, 5)
              + f"; J = {observed['J']:.6g} (iteration {observed['iteration']})")
    for warning in result.get("warnings", ()):
        print(f"codesign {args.command}: warning: {warning}", file=sys.stderr)
    e = result["episodes"]
    errors = f", {e['error']} raised an error" if e["error"] else ""
    print(f"{e['episodes']} episodes ({e['ok']} ok, {e['failed']} failed, {e['crashed']} crashed{errors}), "
          f"{result['simulated_seconds']:.0f} s simulated; {study.reason}; wrote {study.result_path}")
    if study.status != "done":
        what = "study stopped" if study.status == "stopped" else "design not confirmed"
        print(f"codesign {args.command}: {what}: {study.reason}", file=sys.stderr)
        return 1
    return 0


def cmd_ask(args):
    """The next batch of an ask/tell study (docs/lab.md); prints its path last."""
    from .api import ask_tell
    from .asktell import is_study_dir

    if is_study_dir(args.target):
        if args.out or args.seed is not None or args.set or args.mode or args.fmu:
            print(f"codesign ask: {args.target} holds a study: its scenario is the one it started with "
                  "(no --out, --seed, --set, --mode or --fmu)", file=sys.stderr)
            return 2
        study = ask_tell(args.target)
    else:
        if not args.out:
            print(f"codesign ask: starting a study of {args.target} needs --out DIR (later: codesign ask DIR)",
                  file=sys.stderr)
            return 2
        args.scenario = args.target
        study = ask_tell(_scenario(args), out=args.out, seed=args.seed)
    batch = study.ask()
    if batch is None:
        result = study.result
        best = result.get("best")
        if best:
            print("best design: " + values_text({**best["plant"], **best["controller"]}, 5)
                  + (f"; J = {best['objective']:.6g}" if best.get("objective") is not None else ""))
        for warning in result.get("warnings", ()):
            print(f"codesign ask: warning: {warning}", file=sys.stderr)
        print(f"study finished ({result['status']}: {result['reason']}); result in {study.run_dir / 'result.json'}")
        return 0
    what = {"batch": f"iteration {batch.k}", "confirm": "the confirmation episode at the perceived optimum",
            "refine": "the refinement of the confirmed controller", "compare": "the Table 16 comparison"}[batch.role]
    print(f"{len(batch.rows)} episode{'s' if len(batch.rows) != 1 else ''} of {what}: run them and "
          f"`codesign tell {study.run_dir} FILE.csv` (this file with a column J added)", file=sys.stderr)
    print(batch.path)
    return 0


def cmd_tell(args):
    """Records results measured on the rig; the study then walks on."""
    from .api import ask_tell
    from .study import iteration_line

    from .asktell import TellError

    study = ask_tell(args.run_dir)
    try:
        told = study.tell(args.file)
    except TellError as exc:  # one line per problem; nothing of the file is stored
        for line in exc.lines:
            print(f"codesign tell: {line}", file=sys.stderr)
        print(f"codesign tell: nothing of {args.file} was recorded; what was told before is kept", file=sys.stderr)
        return 1
    print(f"recorded {told.recorded} episode{'s' if told.recorded != 1 else ''} from {args.file}")
    scenario = None
    for row in told.iterations:
        if scenario is None:
            from .rundir import load_run
            run = load_run(study.run_dir)
            scenario = run.scenario
            run.close()
        print(iteration_line(scenario, row))
    print("study finished: `codesign ask` prints the result" if told.finished
          else f"next: codesign ask {study.run_dir}")
    return 0


def cmd_inspect(args):
    """What an FMU declares: version, kinds, platforms, capabilities, variables."""
    from .fmuinfo import format_fmu_info, read_fmu_info

    info = read_fmu_info(args.fmu)
    print(info.to_json() if args.json else format_fmu_info(info))
    return 0


def cmd_export(args):
    """The optimised design of a finished study for modelling tools."""
    from .export import export_run

    def warn(message):
        print(f"codesign export: warning: {message}", file=sys.stderr)

    path = export_run(args.run_dir, args.format, out=args.out, scale=args.scale, laws=args.laws, warn=warn)
    print(path)
    return 0


def cmd_report(args):
    """A self-contained HTML report of a study: tables, figures, scenario."""
    from .report import write_report

    def say(message):
        if not args.quiet:
            print(f"codesign report: {message}", file=sys.stderr, flush=True)

    path = write_report(args.run_dir, rerun=not args.no_rerun, pareto=args.pareto, open_browser=args.open, say=say)
    print(path)
    return 0


class Parser(argparse.ArgumentParser):
    """argparse with a usage mistake in one line (the command, what is wrong, where the help is)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def worker_count(text):
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of worker processes (0: one per core)")
    return value


def build_parser():
    parser = Parser(prog="codesign", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"codesign {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    p = sub.add_parser("build-fmu", help="build the bundled BAT FMU (cached); prints its path last")
    p.add_argument("--out", help="also copy the FMU to this file or folder")
    p.add_argument("--force", action="store_true", help="rebuild even if cached")
    p.set_defaults(func=cmd_build_fmu)

    p = sub.add_parser("scenarios", help="list the bundled scenarios (any command takes a NAME for a path)")
    p.add_argument("--copy", nargs=2, metavar=("NAME", "DIR"), help="write the bundled NAME to DIR/NAME.toml "
                   "(an existing file is not overwritten)")
    p.set_defaults(func=cmd_scenarios)

    def scenario_options(p):
        p.add_argument("scenario", nargs="?", help="scenario TOML, or a bundled scenario's name (codesign scenarios) "
                       "(default: the bundled BAT, nominal values)")
        p.add_argument("--mode", help="the case's mode (the BAT's flight modes: stationary, squarewave, crosswind)")
        p.add_argument("--set", action="append", metavar="NAME=VALUE",
                       help="controller, perturbation, objective or plant parameter (angles in degrees)")
        p.add_argument("--duration", type=float, help="episode length, s")
        p.add_argument("--fmu", help="replace the scenario's FMU")

    def study_options(p):
        p.add_argument("--workers", type=worker_count, default=0, help="worker processes (default: all cores)")
        p.add_argument("--dask", metavar="ADDRESS",
                       help="run episodes on a Dask cluster: a scheduler address, or 'local' for one on loopback")
        p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("run", help="a nested co-design study; writes DIR/study.sqlite and DIR/result.json")
    scenario_options(p)
    p.add_argument("--out", help="run directory (default: runs/<scenario name>)")
    p.add_argument("--seed", type=int, help="replace the scenario's outer.seed")
    study_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("resume", help="continue a stopped study; finished episodes are not rerun")
    p.add_argument("run_dir", help="the study's run directory")
    study_options(p)
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("ask", help="the next batch of an ask/tell study as DIR/batch-<k>.csv (docs/lab.md)")
    p.add_argument("target", metavar="SCENARIO|DIR", help="a scenario to start a study (with --out), or its run "
                   "directory to go on")
    p.add_argument("--mode", help="the case's mode (starting a study)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="as for run (starting a study)")
    p.add_argument("--fmu", help="replace the scenario's FMU (starting a study)")
    p.add_argument("--out", help="the new study's run directory")
    p.add_argument("--seed", type=int, help="replace the scenario's outer.seed (starting a study)")
    p.set_defaults(func=cmd_ask)

    p = sub.add_parser("tell", help="record results measured for an asked batch (the CSV with a column J)")
    p.add_argument("run_dir", help="the study's run directory")
    p.add_argument("file", help="the asked CSV with J (and optionally status, reason, NAME*, optimum_variance, "
                   "convergence_time) added")
    p.set_defaults(func=cmd_tell)

    p = sub.add_parser("episode", help="one closed-loop episode; writes trace.csv and summary.json")
    scenario_options(p)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=cmd_episode)

    p = sub.add_parser("adapt", help="adaptive episodes of a scenario's [inner] loop from several starts (Table 7)")
    scenario_options(p)
    p.add_argument("--start", action="append", metavar="NAME=VALUE,...",
                   help="initial controller parameters of one run (repeat for more runs)")
    p.add_argument("--workers", type=worker_count, default=0, help="processes (default: all cores; 1 = serial)")
    p.add_argument("--out", help="folder for adapt.md and adapt.json")
    p.add_argument("--live", metavar="ADDRESS", help="run against a rig's live signal instead: listen on HOST:PORT "
                   "(port 0 picks one), or - for stdin/stdout (docs/lab.md)")
    p.add_argument("--wait", type=float, default=60.0, help="with --live: seconds to wait for a dropped rig to "
                   "connect again (default 60)")
    p.set_defaults(func=cmd_adapt)

    p = sub.add_parser("rig", help="a rig simulator: flies the scenario's FMU for `adapt --live` (docs/lab.md)")
    scenario_options(p)
    p.add_argument("--connect", required=True, metavar="ADDRESS", help="the adapter's HOST:PORT, or - for "
                   "stdin/stdout")
    p.add_argument("--speed", type=float, default=1.0, help="times real time (default 1)")
    p.add_argument("--wait", type=float, default=60.0, help="seconds to keep trying to connect (default 60)")
    p.set_defaults(func=cmd_rig)

    p = sub.add_parser("sweep", help="brute-force grid of episodes (one per point)")
    scenario_options(p)
    p.add_argument("--grid", action="append", required=True, metavar="NAME=LO:HI:N",
                   help="axis: N values from LO to HI, or NAME=V1,V2,...; repeat for more axes")
    p.add_argument("--workers", type=worker_count, default=0, help="processes (default: all cores; 1 = serial)")
    p.add_argument("--out", help="folder for sweep.csv and sweep.md")
    p.add_argument("--best-over", metavar="NAME", help="tabulate the best value over this axis (and where)")
    p.add_argument("-q", "--quiet", action="store_true", help="no per-episode progress lines")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("inspect", help="FMI version, kinds, platforms, capabilities and variables of an FMU")
    p.add_argument("fmu", help="the .fmu file")
    p.add_argument("--json", action="store_true", help="print JSON instead of text and tables")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("export", help="the best design of a finished study as SSP, JSON, CSV, MATLAB or Modelica")
    p.add_argument("run_dir", help="the study's run directory (result.json, study.sqlite)")
    p.add_argument("--format", required=True, choices=["ssv", "ssp", "json", "csv", "mat", "modelica"])
    p.add_argument("-o", "--out", metavar="PATH", help="output file or folder (default: RUN_DIR/<study>.<ext>)")
    p.add_argument("--scale", type=float, metavar="L",
                   help="length scale factor: apply the dynamic-similarity laws (docs/exports.md)")
    p.add_argument("--laws", choices=["dissertation", "froude"], default="dissertation",
                   help="with --scale: the dissertation's rules (default) or Froude similarity throughout")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("report", help="RUN_DIR/report.html: tables and figures of a study, self-contained")
    p.add_argument("run_dir", help="the study's run directory (study.sqlite, result.json)")
    p.add_argument("--open", action="store_true", help="open the report with the system browser")
    p.add_argument("--no-rerun", action="store_true",
                   help="draw only what the store holds (no episode is rerun for the trace figures)")
    p.add_argument("--pareto", metavar="PATH", help="bench/pareto.py's pareto.md (or its folder) for Fig 18 "
                   "(default: RUN_DIR/pareto.md, or docs/studies/d_pareto for a stationary study)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress messages on stderr")
    p.set_defaults(func=cmd_report)
    return parser


def main(argv=None):
    # one BLAS thread: the work is many small matrices while worker processes fill the cores, where threaded
    # OpenBLAS runs up to 10x slower (set before numpy loads)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except ToolchainError as exc:
        print(f"codesign {args.command}: {exc}", file=sys.stderr)
        return 2
    except CodesignError as exc:
        print(f"codesign {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"codesign {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `codesign scenarios | head`: the reader has gone; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # the file system said no: an unwritable --out, a full disk, ...
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"codesign {args.command}: {where}{exc.strerror or exc} (check the path and its permissions)",
              file=sys.stderr)
        return 1
    except MemoryError:
        print(f"codesign {args.command}: out of memory", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
