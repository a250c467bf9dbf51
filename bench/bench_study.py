"""Benchmark of the square-wave co-design study against its ground truth
(issues 5 and 17), over several seeds:

1. per seed (the scenario's outer.seed, `codesign run --seed`), three studies
   on the same simulated-time budget:
   - the nested study (scenarios/study_squarewave_gp_rgp.toml: batch BO over
     the plant, RGP-C adapting a_sq and T_sq inside every episode);
   - the simultaneous BO (scenarios/study_squarewave_simultaneous.toml:
     batch BO over all four parameters, every evaluation a fixed-parameter
     episode of the study's length, 150 s);
   - a Latin hypercube search over the same four parameters (the same
     scenario with outer.strategy = "lhs_search": every batch a fresh random
     Latin hypercube, the best design observed is the answer);
   the budget is the nested study's total simulated seconds of that seed: the
   two baselines get as many 16-episode batches as fit in it beside their
   confirmation and Table 16 episodes (150 s each);
2. for each study: simulated seconds until an episode is within 1 % (and
   2 %) of the ground truth's best J* (whole batches up to the one holding
   it, and the same counting its batch's episodes in slot order only up to
   it), the final design's gap to J* (the design flown at fixed parameters
   as the ground truth's long flights are, bench/squarewave_long.py; beside
   it the J the study reported: the Table 16 "optimal system" row, which for
   the baselines is their confirmation episode, and for the nested study its
   confirmed controller, refined on the inner loop's grid (outer.refine),
   at fixed parameters), failed episodes, wall seconds; median and min-max
   over the seeds;
3. determinism: one seed's nested study run twice must give the same store
   (batches, iterations, every episode's fields but its wall time), bit for bit;
4. optionally (--scaling 1,2) the nested study of the first seed with each
   worker count: wall seconds and their ratio (the designs must agree).

The ground truth comes from bench/squarewave_grid.sh (cached sweeps in
bench/ground_truth/*/sweep.csv: the regular grid, and local refinements
around its two optima) and its last step, bench/squarewave_long.py (the
grid's best designs flown for 1500 s: J* is the best of those that fly).

    .venv/bin/python bench/bench_study.py [--seeds 0,1,2,3,4] [--workers 2] [--out runs/bench_study]
        [--repeat-seed 0] [--scaling 1,2] [--reuse] [--nested VARIANT.toml] [--report docs/nested_study.md]

--reuse keeps every study whose run directory already holds a result.json
(a study is run, never resumed, by this script).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import re
import shutil
import sqlite3
import statistics
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from codesign.errors import ScenarioError  # noqa: E402
from codesign.scenario import load_scenario  # noqa: E402
from codesign.store import Store  # noqa: E402
from codesign.study import format_result  # noqa: E402
from squarewave_long import COARSE, NAMES, REFINED, fly_long, grid_rows, read_long  # noqa: E402

NESTED = REPO / "scenarios" / "study_squarewave_gp_rgp.toml"
SIMULTANEOUS = REPO / "scenarios" / "study_squarewave_simultaneous.toml"
FIXED_EPISODE = 150.0  # s: the baselines' (and the grid's) episodes
CLOSE = 0.01  # "within 1 %"
#: in a --report file, the line from which on the text is written by hand and kept when the report is written again
HAND_WRITTEN = "<!-- written by hand from here on: bench_study.py --report keeps it -->"


# -- ground truth -------------------------------------------------------------

def read_grid(sweeps, space):
    """The episodes of the named sweeps inside the study's plant space (typed units): counts and the best."""
    rows = grid_rows(space, sweeps)
    ok = [r for r in rows if r["status"] == "ok"]
    best = max(ok, key=lambda r: float(r["J"]))
    return {"episodes": len(rows), "failed": len(rows) - len(ok), "best_J": float(best["J"]),
            "best": {k: round(float(best[k]), 6) for k in NAMES},
            "simulated_seconds": sum(float(r["simulated_seconds"]) for r in rows)}


# -- running the studies ------------------------------------------------------

def baseline_scenario(out_dir, strategy, seed, iterations):
    """The simultaneous scenario with ``iterations`` batches, as gp_bo (its own settings) or as lhs_search."""
    text = SIMULTANEOUS.read_text()
    head, outer = text[:text.index("[outer]")], text[text.index("[outer]"):]
    outer, n = re.subn(r"(?m)^iterations = \d+", f"iterations = {iterations}", outer)
    assert n == 1, "the simultaneous scenario's [outer] has no iterations line"
    if strategy == "lhs_search":  # the same [outer] fields, no settings of gp_bo
        head = head.replace('name = "squarewave-simultaneous"', 'name = "squarewave-lhs-search"')
        outer = outer[:outer.index("[outer.settings]")] if "[outer.settings]" in outer else outer
        outer = re.sub(r'(?m)^strategy = "gp_bo"', 'strategy = "lhs_search"', outer)
    path = out_dir / "scenarios" / f"{strategy}_{iterations}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# Generated by bench/bench_study.py from {SIMULTANEOUS.relative_to(REPO)}: "
                    f"{iterations} batches\n" + head + outer)
    return path


def run_study(scenario, out, workers, seed, reuse):
    """result.json of `codesign run SCENARIO --seed SEED` in ``out`` (kept with ``reuse`` when finished)."""
    if reuse and (out / "result.json").exists():
        return json.loads((out / "result.json").read_text())
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.strftime("%H:%M:%S")
    proc = subprocess.run([sys.executable, "-m", "codesign.cli", "run", str(scenario), "--out", str(out),
                           "--workers", str(workers), "--seed", str(seed), "-q"], capture_output=True, text=True,
                          cwd=REPO)
    if proc.returncode != 0 and not (out / "result.json").exists():
        raise SystemExit(f"{scenario.name} seed {seed} failed:\n{proc.stderr}")
    result = json.loads((out / "result.json").read_text())
    print(f"  {out.relative_to(out.parent.parent)}: started {started}, {result['wall_seconds']:.0f} s wall, "
          f"{result['simulated_seconds']:.0f} s simulated, status {result['status']}", flush=True)
    return result


def baseline_iterations(budget, batch=16):
    """Batches of fixed-parameter episodes that fit in ``budget`` beside a confirmation and 4 Table 16 episodes."""
    return max(1, round((budget - 5 * FIXED_EPISODE) / (batch * FIXED_EPISODE)))


# -- measures -----------------------------------------------------------------

def time_to_close(out, target, close=CLOSE):
    """(simulated s of whole batches up to the first holding an episode within 1 % of ``target``, the same with
    that batch counted in slot order up to the episode, its J) or (None, None, best batch J)."""
    episodes = Store(out).episodes("batch")  # by iteration, then slot: the same in every run of the seed
    before, iterations = 0.0, sorted({e.iteration for e in episodes})
    for iteration in iterations:
        batch = [e for e in episodes if e.iteration == iteration]
        in_slot_order = before
        for e in batch:
            in_slot_order += e.simulated_seconds
            if e.J is not None and e.J >= (1.0 - close) * target:
                return before + sum(x.simulated_seconds for x in batch), in_slot_order, e.J
        before += sum(x.simulated_seconds for x in batch)
    return None, None, max((e.J for e in episodes if e.J is not None), default=None)


def measures(result, out, target):
    whole, slot, J = time_to_close(out, target)
    best = result.get("best", {})
    confirm = best.get("confirm") or {}
    return {"seed": result["seed"], "status": result["status"], "to_close": whole, "to_close_slot": slot,
            "final_J": best.get("objective"), "confirm_J": confirm.get("J"),
            "failed": result["episodes"]["episodes"] - result["episodes"]["ok"],
            "episodes": result["episodes"]["episodes"], "simulated": result["simulated_seconds"],
            "wall": result["wall_seconds"], "design": {**best.get("plant", {}), **best.get("controller", {})},
            "iterations": len(result.get("iterations", [])), "best_batch_J": J}


def store_fingerprint(out, iterations=None):
    """Everything a study decided and measured, from its store, without wall times and clock stamps (only the
    batches of the first ``iterations`` outer iterations and their episodes, if given)."""
    db = sqlite3.connect(f"file:{out / 'study.sqlite'}?mode=ro", uri=True)
    try:
        batches = db.execute("SELECT iteration, points FROM batches ORDER BY iteration").fetchall()
        rows = [(i - 1, s) for i, s in db.execute("SELECT iteration, summary FROM iterations ORDER BY iteration")]
        episodes = []
        for row in db.execute("SELECT role, iteration, slot, design, status, J, optimum_variance, controller, "
                              "convergence_time, reason, seed, simulated_seconds, summary FROM episodes "
                              "ORDER BY role, iteration, slot"):
            summary = {k: v for k, v in json.loads(row[-1]).items() if "wall" not in k}
            episodes.append(row[:-1] + (json.dumps(summary, sort_keys=True),))
    finally:
        db.close()
    if iterations is not None:
        batches = [b for b in batches if b[0] < iterations]
        rows = [r for r in rows if r[0] < iterations]
        episodes = [e for e in episodes if e[0] == "batch" and e[1] < iterations]
    return batches, rows, episodes


# -- report -------------------------------------------------------------------

LINES = []


def say(text=""):
    print(text, flush=True)
    LINES.append(text)


def spread(values, fmt="{:.0f}", scale=1.0):
    """median (min-max) of the values that exist, and how many are missing."""
    have = [v * scale for v in values if v is not None]
    missing = len(values) - len(have)
    if not have:
        return "never"
    text = fmt.format(statistics.median(have)) + (f" ({fmt.format(min(have))} to {fmt.format(max(have))})"
                                                   if len(have) > 1 else "")
    if missing:
        text += f"; {missing} of {len(values)} never" if missing else ""
    return text


def spaces(scenario):
    """The design space and the inner loop's adapted parameters with their bounds (None without an inner loop)."""
    adapter = scenario.adapter
    return scenario.design, None if adapter is None else (adapter.names, adapter.lower, adapter.upper)


def design_text(design):
    return ", ".join(f"{n} {design[n]:.4g}" for n in NAMES if n in design)


def gap(J, best):
    return None if J is None else 100.0 * (J / best - 1.0)


def cell(value, fmt):
    return "-" if value is None else fmt.format(value)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/bench_study")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat-seed", type=int, default=None,
                        help="run this seed's nested study a second time and compare the stores (default: the first seed)")
    parser.add_argument("--no-repeat", action="store_true", help="skip the determinism check")
    parser.add_argument("--repeat-dir", help="instead of a second run: compare the nested study of --repeat-seed with "
                                             "this run directory of the same seed, over the outer iterations both "
                                             "stored (e.g. one stopped early)")
    parser.add_argument("--scaling", default="", help="comma-separated worker counts for a scaling run of the "
                                                       "nested study of the first seed (e.g. 1,2)")
    parser.add_argument("--reuse", action="store_true", help="keep finished studies already in --out")
    parser.add_argument("--nested-only", default="", help="comma-separated further seeds of the nested study alone "
                                                          "(no baselines), in OUT/nested_extra/seedN")
    parser.add_argument("--nested", default=str(NESTED), help="a variant of the nested scenario (its own inner "
                                                               "settings) on the same design and controller space")
    parser.add_argument("--report", help="also write the output to this Markdown file")
    args = parser.parse_args()
    out = pathlib.Path(args.out).resolve()
    nested_scenario = pathlib.Path(args.nested).resolve()
    bundled = load_scenario(NESTED)
    try:
        variant = load_scenario(nested_scenario)
    except ScenarioError as exc:
        raise SystemExit(f"--nested: {exc}") from None
    if spaces(variant) != spaces(bundled):
        raise SystemExit(f"{nested_scenario}: its design or adapted controller space differs from {NESTED.name}'s, "
                         "which the ground truth is for")
    seeds = [int(s) for s in args.seeds.split(",")]
    studies = {"nested": [], "simultaneous": [], "lhs": []}  # (result, run directory) per seed
    for seed in seeds:
        nested = run_study(nested_scenario, out / "nested" / f"seed{seed}", args.workers, seed, args.reuse)
        studies["nested"].append((nested, out / "nested" / f"seed{seed}"))
        n = baseline_iterations(nested["simulated_seconds"])
        for kind, strategy in (("simultaneous", "gp_bo"), ("lhs", "lhs_search")):
            scenario = baseline_scenario(out, strategy, seed, n)
            directory = out / kind / f"seed{seed}"
            studies[kind].append((run_study(scenario, directory, args.workers, seed, args.reuse), directory))
    if not args.no_repeat:
        seed = seeds[0] if args.repeat_seed is None else args.repeat_seed
        first = out / "nested" / f"seed{seed}"
        if args.repeat_dir:
            again = pathlib.Path(args.repeat_dir).resolve()
            a, b = store_fingerprint(first), store_fingerprint(again)
            common, rows = min(len(a[0]), len(b[0])), min(len(a[1]), len(b[1]))
            a, b = store_fingerprint(first, common), store_fingerprint(again, common)
            same = a[0] == b[0] and a[2] == b[2] and a[1][:rows] == b[1][:rows]
            compared = (f"against {again.relative_to(REPO) if again.is_relative_to(REPO) else again}: the "
                        f"{common} batches and their {len(a[2])} episodes both ran, {rows} iteration row(s)")
        else:
            again = out / "nested_repeat" / f"seed{seed}"
            run_study(nested_scenario, again, args.workers, seed, args.reuse)
            same, compared = store_fingerprint(first) == store_fingerprint(again), "the whole study"
    extra = [int(s) for s in args.nested_only.split(",") if s]
    extra_runs = [(run_study(nested_scenario, out / "nested_extra" / f"seed{s}", args.workers, s, args.reuse),
                   out / "nested_extra" / f"seed{s}") for s in extra]
    if args.scaling:
        counts = [int(w) for w in args.scaling.split(",")]
        scaling = {w: run_study(nested_scenario, out / "scaling" / f"workers{w}", w, seeds[0], args.reuse)
                   for w in counts}

    space = bundled.design
    coarse, refined = read_grid(COARSE, space), read_grid(COARSE + REFINED, space)
    long_flights = read_long()
    flown_ok = [f for f in long_flights if f["status"] == "ok"]
    best_long = max(flown_ok, key=lambda f: f["J_long"])
    target = best_long["J_long"]
    say(f"ground truth inside the study's plant space {dict(zip(space.names, zip(space.lower, space.upper)))}:")
    say(f"- regular grid (fixed-parameter episodes as long as the studies' own: 30 s warm-up, J over 120 s): "
        f"{coarse['episodes']} episodes ({coarse['failed']} failed), {coarse['simulated_seconds']:.0f} s simulated; "
        f"best J = {coarse['best_J']:.4f} at {coarse['best']}")
    say(f"- with the local refinements: {refined['episodes']} episodes ({refined['failed']} failed); best J = "
        f"{refined['best_J']:.4f} at {refined['best']} ({100 * (refined['best_J'] / coarse['best_J'] - 1):+.2f} % on "
        f"the regular grid's best)")
    rises = [f["J_long"] - f["J_150"] for f in flown_ok]
    dropped = sorted((f for f in long_flights if f["status"] != "ok"), key=lambda f: -f["J_150"])
    cut = min(f["J_150"] for f in long_flights)
    say(f"- long flights (bench/squarewave_long.py): the {len(long_flights)} designs with a 150 s J >= {cut:.4f} flown "
        f"at fixed parameters for {bundled.duration:g} s, as long as a nested episode, J over all "
        f"of it after the warm-up: {len(dropped)} failed, among them "
        + "; ".join(f"{design_text(f)} (J {f['J_150']:.4f} over 150 s): {f['reason'].split(' (')[0]}"
                    for f in dropped[:2])
        + f". J changed by {min(rises):+.4f} to {max(rises):+.4f} from its 150 s value in those that flew")
    say(f"- **J* = {target:.4f}** at {design_text(best_long)}, the best long flight; within 1 % means J >= "
        f"{(1 - CLOSE) * target:.4f}, within 2 % J >= {0.98 * target:.4f}. A design below the cut would need its J "
        f"to rise by {target - cut:+.4f} in the long flight to beat it")

    runs = {kind: [measures(result, directory, target) for result, directory in rows]
            for kind, rows in studies.items()}
    runs_extra = [measures(result, directory, target) for result, directory in extra_runs]
    every_run = [r for rows in runs.values() for r in rows] + runs_extra
    for r, flight in zip(every_run, fly_long([r["design"] for r in every_run], args.workers)):
        r["long"] = flight
    labels = {"nested": "nested (GP + RGP-C)", "simultaneous": "simultaneous BO (GP, EI)",
              "lhs": "Latin hypercube search"}
    say(f"\n{len(seeds)} seeds ({', '.join(map(str, seeds))}), {args.workers} workers; median (min-max) over the "
        "seeds. Time to 1 %: simulated seconds of all batches up to the first holding an episode with J within "
        "1 % of J*; \"never\" counts the seeds that did not get there. Final gap: the final design flown at fixed "
        "parameters as the ground truth's long flights are (a failed flight is no design: it counts as not within "
        "2 %); beside it the final J the study reported (Table 16 \"optimal system\"; the baselines' "
        "confirmation: 150 s).")
    say("\n| method | simulated s (budget) | time to 1 % of J*, whole batches | the same, slot order | time to 2 % "
        "of J* | final gap to J*, % | seeds within 2 % of J* | final designs that failed the long flight | "
        "reported final J | failed episodes | wall s |")
    say("|---|---|---|---|---|---|---|---|---|---|---|")
    for kind, rows in runs.items():
        gaps = [gap(r["long"]["J_long"], target) for r in rows]
        within = sum(1 for g in gaps if g is not None and g >= -200 * CLOSE)
        crashed = sum(1 for r in rows if r["long"]["status"] != "ok")
        to_2 = [time_to_close(directory, target, 2 * CLOSE)[0] for _, directory in studies[kind]]
        say(f"| {labels[kind]} | {spread([r['simulated'] for r in rows])} | {spread([r['to_close'] for r in rows])} "
            f"| {spread([r['to_close_slot'] for r in rows])} | {spread(to_2)} | {spread(gaps, '{:+.2f}')} "
            f"| {within} of {len(rows)} | {crashed} of {len(rows)} "
            f"| {spread([r['final_J'] for r in rows], '{:.4f}')} "
            f"| {spread([r['failed'] for r in rows])} | {spread([r['wall'] for r in rows])} |")

    say("\nPer seed:")
    say("\n| method | seed | status | batches | episodes (failed) | simulated s | time to 1 % | J of that episode "
        "(else the best batch J) | final design flown long: J (gap to J* %) | reported final J | adaptive "
        "confirmation J | final design | wall s |")
    say("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for kind, rows in list(runs.items()) + [("nested", runs_extra)]:
        for r in rows:
            long = r["long"]
            flown = (f"{long['J_long']:.4f} ({gap(long['J_long'], target):+.2f})" if long["status"] == "ok"
                     else f"failed at {long['flown_seconds']:.0f} s")
            confirm = cell(r["confirm_J"], "{:.4f}") if kind == "nested" else "-"
            say(f"| {labels[kind]} | {r['seed']} | {r['status']} | {r['iterations']} | {r['episodes']} "
                f"({r['failed']}) | {r['simulated']:.0f} | {cell(r['to_close'], '{:.0f}')} | "
                f"{cell(r['best_batch_J'], '{:.4f}')} | {flown} | {cell(r['final_J'], '{:.4f}')} | {confirm} "
                f"| {design_text(r['design'])} | {r['wall']:.0f} |")

    every_nested = runs["nested"] + runs_extra
    within = sum(1 for r in every_nested if r["long"]["status"] == "ok" and r["long"]["J_long"] >= 0.98 * target)
    failed_nested = statistics.median([r["failed"] for r in every_nested])
    failed_simultaneous = statistics.median([r["failed"] for r in runs["simultaneous"]])
    if runs_extra:
        say(f"\nthe nested study alone on seed(s) {', '.join(map(str, extra))} (no baselines run for them): final "
            "design flown long " + "; ".join(
                f"{cell(r['long']['J_long'], '{:.4f}')} ({cell(gap(r['long']['J_long'], target), '{:+.2f}')} % of "
                f"J*), {r['failed']} failed episodes" for r in runs_extra))
    n = len(every_nested)
    say(f"\nissue 17's criterion: the nested study within 2 % of J* in at least 4 of 5 seeds: {within} of {n} seeds "
        f"run ({'met' if within >= 4 else 'not met'}); fewer failed episodes than the simultaneous BO (medians "
        f"{failed_nested:g} over {n} seeds and {failed_simultaneous:g} over {len(runs['simultaneous'])}): "
        f"{'met' if failed_nested < failed_simultaneous else 'not met'}")

    if not args.no_repeat:
        say(f"\ndeterminism: the nested study of seed {seed} run twice ({compared}) gives "
            f"{'the same' if same else 'a DIFFERENT'} store (batches, iteration rows, every episode but its wall time "
            f"and finishing stamp), bit for bit")
    if args.scaling:
        for w, r in scaling.items():
            say(f"\nnested study, seed {seeds[0]}, {w} worker(s): {r['wall_seconds']:.0f} s wall; episodes in flight "
                f"on average {r['episode_wall_seconds'] / r['wall_seconds']:.2f}")
        a, b = counts[0], counts[-1]
        say(f"\nwall time ratio {a} / {b} workers: {scaling[a]['wall_seconds'] / scaling[b]['wall_seconds']:.2f} "
            f"(same design: {scaling[a]['best']['plant_si'] == scaling[b]['best']['plant_si']})")

    say(f"\nThe nested study of seed {seeds[0]}, per iteration and its Table 16:\n")
    say(format_result(json.loads((out / "nested" / f"seed{seeds[0]}" / "result.json").read_text())))
    if args.report:
        report = pathlib.Path(args.report)
        kept = report.read_text() if report.exists() else ""
        kept = kept[kept.index(HAND_WRITTEN):] if HAND_WRITTEN in kept else ""
        report.write_text(markdown("\n".join(LINES)) + ("\n" + kept if kept else ""))


def markdown(text):
    """The printed output as Markdown: table rows kept together, every other line a paragraph."""
    blocks, table = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        if table:
            blocks.append("\n".join(table))
            table = []
        if line.strip():
            blocks.append(line)
    if table:
        blocks.append("\n".join(table))
    return ("# The square-wave co-design study against its ground truth\n\n"
            "Generated by `python bench/bench_study.py --report docs/nested_study.md` (the ground truth:\n"
            "`bash bench/squarewave_grid.sh`, which ends with the long flights of `bench/squarewave_long.py`).\n"
            "J* and every final design are judged by a long flight, 1500 s at fixed parameters (the first\n"
            "hand-written section says why).\n\n" + "\n\n".join(blocks) + "\n")


if __name__ == "__main__":
    main()
