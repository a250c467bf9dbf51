"""Cost of the inner loop: a 2D crosswind episode with RGP-C adaptation on
against the same episode at fixed controller parameters, side by side.

    python bench/bench_adapt.py [--seconds 600]
"""
from __future__ import annotations

import argparse
import pathlib
import sys

from codesign.episode import run_episode_on
from codesign.scenario import load_scenario

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    args = parser.parse_args(argv)
    rows = []
    for label, scenario, extra, settings in (
            ("fixed controller (crosswind.toml)", "crosswind.toml", ["window_start=30"], {}),
            ("RGP-C, an update per sample (15 x 15 basis)", "adapt_crosswind.toml", [], {"average_window": None}),
            ("RGP-C, lap means (adapt_crosswind.toml)", "adapt_crosswind.toml", [], {})):
        sc = load_scenario(ROOT / "scenarios" / scenario, assignments=[f"duration={args.seconds}", *extra])
        config = sc.episode_config()
        if config.adapter is not None:  # never converge: time the whole span with adaptation on
            config.adapter.settings = {**config.adapter.settings, "eps_R": 1e-9, **settings}
            config.adapter.eval_seconds = 1.0
        result = run_episode_on(sc.fmu_path(), config)
        rows.append((label, result.simulated_seconds, result.wall_seconds))
    print(f"{'episode':<50}{'simulated s':>12}{'wall s':>9}{'sim s / wall s':>16}")
    for label, sim, wall in rows:
        print(f"{label:<50}{sim:>12.0f}{wall:>9.2f}{sim / wall:>16.1f}")
    base = rows[0][2] / rows[0][1]
    for label, sim, wall in rows[1:]:
        print(f"{label}: {wall / sim / base:.2f} x the fixed episode's wall time per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
