"""Benchmark of the nested co-design study (issue 5), measured side by side
in one run:

1. the square-wave study (scenarios/study_squarewave_gp_rgp.toml) with 1 and
   with 2 workers: wall seconds and their ratio (the designs must agree);
2. the simulated seconds the nested study needs before one of its episodes
   comes within 1 % of the brute-force grid optimum, against a simultaneous
   batch Bayesian optimisation over all four parameters
   (scenarios/study_squarewave_simultaneous.toml) in which every evaluation
   is a fixed-parameter episode;
3. the acceptance of the ground truth: the study's final design against the
   grid's best objective (within 2 %) and the simulated seconds of the study
   against the grid's (at most one fifth), and the Table 16 comparison.

The grid comes from bench/squarewave_grid.sh (cached in
bench/ground_truth/squarewave_grid*/sweep.csv).

    .venv/bin/python bench/bench_study.py [--out runs/bench_study] [--workers 1,2] [--report docs/nested_study.md]
"""
from __future__ import annotations

import argparse
import csv
import json
import pathlib
import shutil
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from codesign.scenario import load_scenario  # noqa: E402
from codesign.store import Store  # noqa: E402
from codesign.study import format_result  # noqa: E402

NESTED = REPO / "scenarios" / "study_squarewave_gp_rgp.toml"
SIMULTANEOUS = REPO / "scenarios" / "study_squarewave_simultaneous.toml"
GRID = [REPO / "bench" / "ground_truth" / name / "sweep.csv" for name in ("squarewave_grid", "squarewave_grid_even")]


def read_grid(paths, space):
    """The grid's episodes inside the study's design space (typed units)."""
    bounds = {n: (lo / u[1], hi / u[1]) for n, lo, hi, u in zip(space.names, space.lower, space.upper, space.units)}
    rows = [row for path in paths for row in csv.DictReader(open(path))
            if all(lo - 1e-9 <= float(row[n]) <= hi + 1e-9 for n, (lo, hi) in bounds.items())]
    ok = [r for r in rows if r["status"] == "ok"]
    best = max(ok, key=lambda r: float(r["J"]))
    return {"episodes": len(rows), "failed": len(rows) - len(ok), "best_J": float(best["J"]),
            "best": {k: float(best[k]) for k in ("x_cm", "net_buoyancy", "a_sq", "T_sq")},
            "simulated_seconds": sum(float(r["simulated_seconds"]) for r in rows)}


def run_study(scenario, out, workers):
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "codesign.cli", "run", str(scenario), "--out", str(out),
                           "--workers", str(workers), "-q"], capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{scenario.name} failed:\n{proc.stderr}")
    return json.loads((out / "result.json").read_text()), wall


def seconds_to_reach(out, target, sense="max"):
    """Simulated seconds until the best J so far of the outer-loop episodes
    is within 1 % of the target: (in the order episodes finished, counting
    whole batches up to the one that holds it, that J); None if never."""
    def close(J):
        return J is not None and (J >= 0.99 * target if sense == "max" else J <= 1.01 * target)

    store = Store(out)
    by_finish = [(e.iteration, e.J, e.simulated_seconds) for e in store.episodes("batch", by_finish=True)]
    total = 0.0
    for iteration, J, sim in by_finish:
        total += sim
        if close(J):
            batches = sum(e.simulated_seconds for e in store.episodes("batch") if e.iteration <= iteration)
            return total, batches, J
    return None, None, max((J for _, J, _ in by_finish if J is not None), default=None)


LINES = []


def say(text=""):
    print(text, flush=True)
    LINES.append(text)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/bench_study")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts for the nested study")
    parser.add_argument("--report", help="also write the output to this Markdown file")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    grid = read_grid(GRID, load_scenario(NESTED).design)
    say(f"grid: {grid['episodes']} episodes ({grid['failed']} failed), {grid['simulated_seconds']:.0f} s simulated; "
          f"best J = {grid['best_J']:.4f} at {grid['best']}")

    walls, results = {}, {}
    for workers in [int(w) for w in args.workers.split(",")]:
        results[workers], walls[workers] = run_study(NESTED, out / f"nested_{workers}", workers)
        r = results[workers]
        say(f"nested study, {workers} worker(s): {walls[workers]:.0f} s wall, {r['simulated_seconds']:.0f} s "
            f"simulated, {r['episodes']['episodes']} episodes; episodes in flight on average "
            f"{r['episode_wall_seconds'] / r['wall_seconds']:.2f} (their summed wall over the study's; below the "
            f"worker count when the main process or a batch's last episode holds the others up)")
    counts = sorted(walls)
    if len(counts) > 1:
        a, b = counts[0], counts[-1]
        same = results[a]["best"]["plant_si"] == results[b]["best"]["plant_si"]
        say(f"wall time ratio {a} / {b} workers: {walls[a] / walls[b]:.2f} (same design: {same})")
    nested_dir = out / f"nested_{counts[-1]}"
    nested = results[counts[-1]]
    simultaneous, wall_sim = run_study(SIMULTANEOUS, out / "simultaneous", counts[-1])
    say(f"simultaneous BO: {wall_sim:.0f} s wall, {simultaneous['simulated_seconds']:.0f} s simulated, "
          f"{simultaneous['episodes']['episodes']} episodes")

    say("\n| method | simulated s to within 1 % of the grid optimum, episodes in finishing order | the same, "
        "whole batches | best episode J |")
    say("|---|---|---|---|")
    for label, directory in (("nested (GP + RGP-C)", nested_dir), ("simultaneous BO", out / "simultaneous")):
        seconds, batches, J = seconds_to_reach(directory, grid["best_J"])
        if seconds is None:
            say(f"| {label} | not reached | not reached | {J:.4f} |")
        else:
            say(f"| {label} | {seconds:.0f} | {batches:.0f} | {J:.4f} |")

    final = nested["best"]["objective"]
    say(f"\nstudy's final design: J = {final:.4f}, {100 * (final / grid['best_J'] - 1):+.2f} % against the grid's "
          f"best {grid['best_J']:.4f} (goal: within 2 %)")
    say(f"study's simulated seconds: {nested['simulated_seconds']:.0f} = "
          f"{nested['simulated_seconds'] / grid['simulated_seconds']:.3f} of the grid's (goal: at most 0.2)\n")
    say(format_result(nested))
    if args.report:
        pathlib.Path(args.report).write_text(markdown("\n".join(LINES)))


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
            "Generated by `python bench/bench_study.py --report docs/nested_study.md` (the grid:\n"
            "`bash bench/squarewave_grid.sh`).\n\n" + "\n\n".join(blocks) + "\n")


if __name__ == "__main__":
    main()
