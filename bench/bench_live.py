"""The live adapter's real-time budget (issue 18, docs/lab.md): the wall
cost of one sample's update (observe the sample, propose the next
parameters: what `codesign adapt --live` does per message) against the
sample period dt, for the inner loop of every bundled scenario that has
one, at its own basis size.  The samples come from an in-process episode
of the scenario at its nominal values (the first ``--seconds`` simulated
seconds, exploring most of them); the JSON and TCP round trip is timed
separately by `codesign adapt --live` (it prints its median and 99th
percentile).

    .venv/bin/python bench/bench_live.py [--seconds 200]
"""
import argparse
import time

import numpy as np

from codesign.bundled import bundled_scenarios
from codesign.episode import run_episode_on
from codesign.errors import ScenarioError
from codesign.scenario import load_scenario


class Timed:
    """An adapter whose propose and observe are timed, one sample's update being their sum."""

    def __init__(self, adapter):
        self.adapter, self.costs, self.pending = adapter, [], 0.0

    def __getattr__(self, name):
        return getattr(self.adapter, name)

    def propose(self, t):
        start = time.perf_counter()
        p = self.adapter.propose(t)
        self.pending += time.perf_counter() - start
        return p

    def observe(self, t, p, j):
        start = time.perf_counter()
        self.adapter.observe(t, p, j)
        self.costs.append(self.pending + time.perf_counter() - start)
        self.pending = 0.0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=200.0, help="simulated seconds per scenario")
    args = parser.parse_args()
    print("| scenario | inner loop | basis points | dt (ms) | update median (ms) | 99th pct (ms) | max (ms) | "
          "99th pct / dt |")
    print("|---|---|---|---|---|---|---|---|")
    for entry in bundled_scenarios():
        try:
            scenario = load_scenario(entry.name)
        except ScenarioError:  # a vendor scenario whose FMU is not built here
            continue
        spec = scenario.adapter
        if spec is None or scenario.fmu != "bundled:bat":
            continue
        config = scenario.episode_config()
        config.trace_every = 0
        config.duration = max(args.seconds, spec.warmup + spec.settle + spec.eval_seconds + 10.0)
        timed = []
        run_episode_on(scenario.fmu_path(), config, wrap_adapter=lambda a: timed.append(Timed(a)) or timed[-1])
        costs = np.array(timed[0].costs) * 1e3
        basis = getattr(timed[0].adapter, "basis", None)
        size = len(basis) if basis is not None else "-"
        dt = scenario.dt * 1e3
        p99 = np.percentile(costs, 99)
        print(f"| {entry.name} | {spec.kind} | {size} | {dt:g} | {np.median(costs):.3f} | {p99:.3f} | "
              f"{costs.max():.2f} | {p99 / dt:.3f} |", flush=True)


if __name__ == "__main__":
    main()
