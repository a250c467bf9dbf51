"""Pareto fronts of extremum seeking against RGP-C (dissertation Fig 18):
several convergence thresholds, several plant designs; the mean convergence
time and the mean integral index per threshold.

The pitch set-point is adapted over [2, 20] deg from 2 deg for every plant:
at x_cm = 0.44 a set-point of 1 deg or less lets the twist diverge until the
tether goes slack (codesign sweep fails at 0 and 1 deg), and an adapter that
explores the whole space, as RGP-C must before it reduces it, ends the
episode there.  RGP-C runs twice: with the hyperparameters of
scenarios/adapt_stationary.toml (set at x_cm = 0.48) and with hyperparameters
fitted per plant on the first 120 s (hyper_window).

    python bench/pareto.py [--out docs/studies/d_pareto] [--workers N]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import statistics
import sys

from codesign.episode import run_episode_on
from codesign.executors import LocalExecutor
from codesign.scenario import load_scenario

ROOT = pathlib.Path(__file__).resolve().parent.parent
PLANTS = ["x_cm=0.44", "x_cm=0.48", "x_cm=0.52"]
LOWER_DEG = 2.0  # lower bound of theta_sp, deg (see above)
HYPER_WINDOW = 120.0  # s, the per-plant fit of the last study
STUDIES = {  # label: (scenario, threshold setting, thresholds, other settings)
    "extremum seeking (eps_ES, 1/s)": ("adapt_stationary_es.toml", "eps_es", [3e-3, 1e-3, 3e-4], {}),
    "RGP-C (eps_R)": ("adapt_stationary.toml", "eps_R", [0.10, 0.05, 0.02], {}),
    "RGP-C, fitted per plant (eps_R)": ("adapt_stationary.toml", "eps_R", [0.10, 0.05, 0.02],
                                        {"hyper_window": HYPER_WINDOW}),
}


def task(item):
    fmu, config = item
    return run_episode_on(fmu, config)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "studies" / "d_pareto"))
    parser.add_argument("--workers", type=int, default=0)
    args = parser.parse_args(argv)
    items, keys = [], []
    for label, (scenario, setting, thresholds, extra) in STUDIES.items():
        for threshold in thresholds:
            for plant in PLANTS:
                sc = load_scenario(ROOT / "scenarios" / scenario, assignments=[plant])
                config = sc.episode_config()
                spec = config.adapter
                lower = list(spec.lower)
                lower[spec.names.index("theta_sp")] = math.radians(LOWER_DEG)
                config.adapter = dataclasses.replace(spec, lower=tuple(lower),
                                                     settings={**spec.settings, **extra, setting: threshold})
                items.append((str(sc.fmu_path()), config))
                keys.append((label, threshold, plant))
    results = {}
    with LocalExecutor(args.workers or None) as ex:
        for i, r in ex.map(task, items):
            results[keys[i]] = r
    lines = ["| adapter (threshold) | threshold | mean convergence time (s) | mean J (eq 22) | converged |",
             "|---|---|---|---|---|"]
    for label, (_, _, thresholds, _) in STUDIES.items():
        for threshold in thresholds:
            rs = [results[(label, threshold, p)] for p in PLANTS]
            ok = [r for r in rs if r.ok]
            times = [r.convergence_time for r in ok if r.convergence_time is not None]
            mean_t = f"{statistics.mean(times):.1f}" if times else "-"
            mean_j = f"{statistics.mean(r.J for r in ok):.4f}" if ok else "-"
            failed = len(rs) - len(ok)
            lines.append(f"| {label} | {threshold:g} | {mean_t} | {mean_j} | {len(times)} of {len(rs)}"
                         + (f" ({failed} failed)" if failed else "") + " |")
    per_plant = ["| adapter (threshold) | threshold | " + " | ".join(f"J at {p}" for p in PLANTS) + " |",
                 "|---|---|" + "---|" * len(PLANTS)]
    for label, (_, _, thresholds, _) in STUDIES.items():
        for threshold in thresholds:
            cells = []
            for p in PLANTS:
                r = results[(label, threshold, p)]
                cells.append("failed" if not r.ok else f"{r.J:.4f}" + ("" if r.convergence_time is not None else " (n.c.)"))
            per_plant.append(f"| {label} | {threshold:g} | " + " | ".join(cells) + " |")
    text = (f"Pareto fronts, stationary flight, pitch set-point in [{LOWER_DEG:g}, 20] deg from 2 deg, plants "
            + ", ".join(PLANTS) + "\n\n" + "\n".join(lines)
            + "\n\nPer plant (n.c.: not converged, frozen at the latest start of the evaluation window):\n\n"
            + "\n".join(per_plant))
    print(text)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "pareto.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
