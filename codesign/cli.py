"""codesign: nested plant/controller co-design over FMUs.

Commands: build-fmu, episode, sweep.
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import pathlib
import sys

from . import __version__
from .errors import CodesignError, ToolchainError

log = logging.getLogger("codesign")


def cmd_build_fmu(args):
    from .fmubuild import build_fmu

    print(build_fmu("bat", out=args.out, force=args.force))
    return 0


def _scenario(args):
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario, mode=args.mode, assignments=args.set or ())
    if getattr(args, "fmu", None):
        scenario.fmu = str(pathlib.Path(args.fmu).resolve())
    return scenario


def cmd_episode(args):
    """One closed-loop episode at fixed controller parameters."""
    from .episode import run_episode_on

    if args.duration is not None:
        args.set = [*(args.set or ()), f"duration={args.duration}"]
    scenario = _scenario(args)
    config = scenario.episode_config()
    result = run_episode_on(scenario.fmu_path(), config)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "trace.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(result.trace_names)
        writer.writerows(result.trace)
    summary = {**result.summary(), "scenario": scenario.source, "name": scenario.name, "mode": scenario.mode,
               "objective": scenario.objective, "window": list(scenario.window), "fmu": str(scenario.fmu_path()),
               "parameters": scenario.typed()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not result.ok:
        print(f"codesign episode: episode failed at t = {result.failure_time:.3f} s: {result.reason}", file=sys.stderr)
        return 1
    label = "J (eq 22)" if scenario.objective == "quality_of_flight" else "mean power factor (eq 24)"
    print(f"{scenario.name}: {scenario.mode} flight, {result.simulated_seconds:g} s simulated in "
          f"{result.wall_seconds:.2f} s wall")
    print(f"  {label} over [{scenario.window[0]:g}, {scenario.window[1]:g}] s: {result.J:.6g}; "
          f"mean power factor {result.power_factor_mean:.4f}")
    print(f"  wrote {out / 'trace.csv'} and {out / 'summary.json'}")
    return 0


def cmd_sweep(args):
    """Brute-force grid of episodes."""
    from .executors import LocalExecutor, SerialExecutor
    from .sweep import best, format_table, parse_axis, reduce_best, run_sweep, write_csv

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
    sense = "min" if scenario.objective == "quality_of_flight" else "max"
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
    if top:
        lines.append("best: " + ", ".join(f"{k} = {v:g}" for k, v in top[0].items()) + f", J = {top[1].J:.6g}")
    text = "\n".join(lines)
    print(text)
    if args.out:
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "sweep.csv", rows)
        (out / "sweep.md").write_text(text + "\n")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="codesign", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"codesign {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build-fmu", help="build the bundled BAT FMU (cached); prints its path last")
    p.add_argument("--out", help="also copy the FMU to this file or folder")
    p.add_argument("--force", action="store_true", help="rebuild even if cached")
    p.set_defaults(func=cmd_build_fmu)

    def scenario_options(p):
        p.add_argument("scenario", nargs="?", help="scenario TOML (default: the bundled BAT, nominal values)")
        p.add_argument("--mode", choices=["stationary", "squarewave", "crosswind"], help="flight mode")
        p.add_argument("--set", action="append", metavar="NAME=VALUE",
                       help="controller, perturbation, objective or plant parameter (angles in degrees)")
        p.add_argument("--duration", type=float, help="episode length, s")
        p.add_argument("--fmu", help="replace the scenario's FMU")

    p = sub.add_parser("episode", help="one closed-loop episode; writes trace.csv and summary.json")
    scenario_options(p)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=cmd_episode)

    p = sub.add_parser("sweep", help="brute-force grid of episodes (one per point)")
    scenario_options(p)
    p.add_argument("--grid", action="append", required=True, metavar="NAME=LO:HI:N",
                   help="axis: N values from LO to HI, or NAME=V1,V2,...; repeat for more axes")
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores; 1 = serial)")
    p.add_argument("--out", help="folder for sweep.csv and sweep.md")
    p.add_argument("--best-over", metavar="NAME", help="tabulate the best value over this axis (and where)")
    p.add_argument("-q", "--quiet", action="store_true", help="no per-episode progress lines")
    p.set_defaults(func=cmd_sweep)
    return parser


def main(argv=None):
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


if __name__ == "__main__":
    sys.exit(main())
