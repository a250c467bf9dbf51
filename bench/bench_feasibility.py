"""The outer loop's updates of a real study, with the failure classifier's
EP as it is and as it was: every iteration of a finished study's outer loop
replayed from its store (its batches told, the strategy updated, with the
study's random streams; no episode flown and no fit recalled), timed per
update, with the damping of EP's parallel sweeps halved when log Z swings
back and forth (the product) and with it fixed (the rule before session
13, whose sweeps can cycle): two strategies in lockstep, side by side.  Prints wall
seconds per update and their ratio, and whether both reach the same
perceived optimum.  The default study is the simultaneous square-wave BO of
seed 0 (bench_study.py's run directory; 10 failed episodes of 245).

    .venv/bin/python bench/bench_feasibility.py [RUN_DIR]
"""
import argparse
import os
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as `codesign run` (cli.main)
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import codesign.outer.feasibility as feasibility  # noqa: E402
from codesign.rundir import load_run  # noqa: E402
from codesign.study import outer_strategy, tell_results, update_strategy  # noqa: E402

DEFAULT_RUN = "runs/bench_study/simultaneous/seed0"
BACKOFF = feasibility._EP_BACKOFF


def replay(run):
    """[(wall s with the damping halved, wall s with it fixed, failed so far, the same perceived optimum)]
    of every stored iteration: two strategies told the same batches in lockstep, their updates timed
    in turn (which goes first alternates, so neither always meets a cold cache)."""
    scenario = run.scenario
    strategies = {BACKOFF: outer_strategy(scenario), 1.0: outer_strategy(scenario)}
    for strategy in strategies.values():
        strategy.fit_memo = {}  # fit every time, as the study did the first time
    out, failed = [], 0
    try:
        for iteration in range(len(run.rows)):
            points = run.batches[iteration]
            by_slot = {r.slot: r for r in run.episodes if r.role == "batch" and r.iteration == iteration}
            records = [by_slot[s] for s in range(len(points))]
            wall, best = {}, {}
            for backoff in (BACKOFF, 1.0) if iteration % 2 == 0 else (1.0, BACKOFF):
                feasibility._EP_BACKOFF = backoff
                _, bad = tell_results(strategies[backoff], scenario, records)
                start = time.perf_counter()
                best[backoff] = update_strategy(strategies[backoff], scenario, iteration).best_point
                wall[backoff] = time.perf_counter() - start
            failed += len(bad)
            same = all(np.isclose(best[BACKOFF][n], best[1.0][n], rtol=1e-9, atol=1e-12) for n in best[1.0])
            out.append((wall[BACKOFF], wall[1.0], failed, same))
    finally:
        feasibility._EP_BACKOFF = BACKOFF
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", nargs="?", default=DEFAULT_RUN)
    args = parser.parse_args()
    try:
        run = load_run(args.run_dir)
    except Exception as exc:
        raise SystemExit(f"{args.run_dir}: {exc}; run `python bench/bench_study.py` first (or name a run "
                         "directory)") from None
    with run:
        rows = replay(run)
    print(f"{args.run_dir}: {len(rows)} updates\n")
    print("| iteration | designs (failed) | halved damping: s | fixed damping: s | ratio | same optimum |")
    print("|---|---|---|---|---|---|")
    designs = 0
    for k, (t_new, t_old, failed, same) in enumerate(rows):
        designs += len(run.batches[k])
        print(f"| {k + 1} | {designs} ({failed}) | {t_new:.1f} | {t_old:.1f} | {t_old / max(t_new, 1e-9):.1f} | "
              f"{'yes' if same else 'no'} |")
    total_new, total_old = sum(r[0] for r in rows), sum(r[1] for r in rows)
    print(f"\nall updates: {total_new:.1f} s halved, {total_old:.1f} s fixed, ratio {total_old / total_new:.1f}")


if __name__ == "__main__":
    main()
