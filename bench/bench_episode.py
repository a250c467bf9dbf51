"""What does closed-loop flight control cost on top of stepping the BAT FMU?

Runs one stationary episode (scenarios/stationary.toml, ``--seconds`` long,
default 3000 s, dt from the scenario: 0.025 s) and reports, in one run:

1. ``closed loop``: ``codesign.episode.run_episode(plant, config)``, timed
   by its own ``wall_seconds`` (which includes the plant reset);
2. ``bare FMU replay``: the plant reset with the same parameters
   (``plant.reset(config.plant)``) and stepped with ``plant.step(dt, u_k)``
   over the very input vectors the controller produced in the closed loop,
   each after the flow derivatives the episode gave before it
   (fmi2SetRealInputDerivatives), with no controller, perturbation or
   objective (the reset is timed too);
3. ``controller only``: the closed-loop body of run_episode without the FMU,
   i.e. FlightController + FlowPerturbation (and its derivatives) + the objective and window
   bookkeeping, fed the recorded plant outputs (the same numpy rows the
   plant returned, so the arithmetic runs on the same scalar types).  A
   second row feeds the same values as Python floats, to show what the
   numpy scalars cost.

The inputs, derivatives and outputs are captured in a separate, untimed
closed-loop run through the benchmarks' recording plant (bench/recording.py;
codesign/ is not modified).  The controller overhead is (closed loop - bare) / bare, with the
goal <= 0.50.  The bare replay must end in the closed loop's final outputs
(max abs difference printed; it is deterministic, so ~0).

Usage:  python bench/bench_episode.py [--seconds 3000] [--repeat 1] [--profile]

``--repeat N`` times every method N times (interleaved) and keeps the fastest.
``--profile`` additionally runs the closed loop under cProfile and prints
the top functions by internal time.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from codesign.cases.bat import BAT_INPUTS, plant_outputs
from codesign.episode import make_objective, run_episode
from codesign.flight import FlightController, FlowPerturbation
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario
from recording import RecordingPlant

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "stationary.toml"
GOAL = 0.50            # max (closed - bare) / bare
FINAL_TOLERANCE = 1e-9  # max |final closed loop - final bare replay|


def record(plant, config):
    rec = RecordingPlant(plant)
    result = run_episode(rec, config)
    if not result.ok:
        sys.exit(f"recording run failed: {result.reason}")
    return result, rec


def closed_loop(plant, config):
    result = run_episode(plant, config)
    if not result.ok:
        sys.exit(f"closed loop failed: {result.reason}")
    final = plant.read().copy()
    return result.wall_seconds, result, final


def bare_replay(plant, config, rec):
    t0 = time.perf_counter()
    y = rec.replay(plant, config.plant, config.dt)  # the flow's derivatives too, as the episode gave them
    wall = time.perf_counter() - t0
    return wall, y.copy()


def controller_only(config, names, outputs):
    """run_episode's loop body with ``plant.step`` replaced by a lookup of the
    recorded output row; returns (wall, J)."""
    index = {n: names.index(n) for n in names}
    controller = FlightController(config.control.mode, config.controller, config.dt)
    perturbation = FlowPerturbation(config.control.perturbation)
    objective = make_objective(config)
    win_start, win_end = config.window_bounds()
    dt = config.dt
    n_steps = int(round(config.duration / dt))
    ic = [index[n] for n in FlightController.MEASURED]
    io = [index[n] for n in objective.MEASURED]
    i_pf = index["power_factor"]
    j_sum = pf_sum = 0.0
    n_window = 0
    sink = None
    t0 = time.perf_counter()
    y = outputs[0]
    controller.reset()
    for k in range(n_steps):
        t = k * dt
        u = controller(*[y[i] for i in ic]) + perturbation(t)
        sink = u, perturbation.derivatives(t)  # what the episode gives the FMU before each step
        y = outputs[k + 1]
        t_end = t + dt
        if win_start < t_end <= win_end + 1e-9:
            j_sum += objective(*[y[i] for i in io])
            pf_sum += y[i_pf]
            n_window += 1
    wall = time.perf_counter() - t0
    del sink
    J = j_sum * dt if objective.integral else j_sum / max(n_window, 1)
    return wall, float(J)


def profile_closed_loop(plant, config, top=25):
    import cProfile
    import io
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run_episode(plant, config)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return ("\ncProfile of the closed loop (sorted by internal time; cProfile inflates Python-call cost):\n"
            + out.getvalue())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3000.0, help="simulated time [s] (default 3000)")
    parser.add_argument("--repeat", type=int, default=1, help="time each method N times, keep the fastest")
    parser.add_argument("--profile", action="store_true", help="also cProfile the closed loop")
    args = parser.parse_args(argv)

    sc = load_scenario(SCENARIO, assignments=[f"duration={args.seconds:g}"])
    config = sc.episode_config()
    config.trace_every = 0
    fmu = sc.fmu_path()
    plant = FMUPlant(fmu, BAT_INPUTS, plant_outputs())
    n_steps = int(round(config.duration / config.dt))
    sim = n_steps * config.dt
    try:
        # Untimed: capture u_k and y_k (also warms up caches and the FMU).
        rec_result, rec = record(plant, config)
        float_outputs = [rec.reset_output] + rec.outputs
        outputs = [np.array(row) for row in float_outputs]  # the rows as the plant returns them

        # Methods interleaved in each round, so slow drift on a shared machine
        # hits them alike; the fastest run of each is kept.
        runs = {"closed": [], "bare": [], "ctrl": [], "ctrl_f": []}
        for _ in range(max(args.repeat, 1)):
            runs["closed"].append(closed_loop(plant, config))
            runs["bare"].append(bare_replay(plant, config, rec))
            runs["ctrl"].append(controller_only(config, plant.output_names, outputs))
            runs["ctrl_f"].append(controller_only(config, plant.output_names, float_outputs))
        t_closed, result, final_closed = min(runs["closed"], key=lambda r: r[0])
        t_bare, final_bare = min(runs["bare"], key=lambda r: r[0])
        t_ctrl, J_ctrl = min(runs["ctrl"], key=lambda r: r[0])
        t_ctrl_f, J_ctrl_f = min(runs["ctrl_f"], key=lambda r: r[0])
        profile = profile_closed_loop(plant, config) if args.profile else ""
    finally:
        plant.close()

    overhead = (t_closed - t_bare) / t_bare
    diff = float(np.max(np.abs(final_closed - final_bare)))
    rec_diff = float(np.max(np.abs(final_closed - outputs[-1])))

    print(f"BAT FMU {fmu.name}, scenario {SCENARIO.name}: {sim:g} s simulated in {n_steps} steps of "
          f"{config.dt:g} s, best of {args.repeat}")
    print(f"outputs read per step: {', '.join(plant.output_names)}")
    print()
    rows = [
        ("closed loop: run_episode", t_closed),
        ("bare FMU replay: plant.step(dt, u_k)", t_bare),
        ("controller+perturbation+objective, no FMU (numpy rows)", t_ctrl),
        ("controller+perturbation+objective, no FMU (float lists)", t_ctrl_f),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"{'method':<{w}}  {'wall s':>8}  {'sim s / wall s':>14}  {'us / step':>9}")
    for name, t in rows:
        print(f"{name:<{w}}  {t:8.3f}  {sim / t:14.1f}  {1e6 * t / n_steps:9.2f}")
    print()
    print(f"closed loop - bare replay          : {t_closed - t_bare:7.3f} s  "
          f"({1e6 * (t_closed - t_bare) / n_steps:.2f} us/step)")
    ok = overhead <= GOAL
    print(f"controller overhead (closed - bare) / bare = {overhead:.3f}   goal <= {GOAL:.2f}   "
          f"{'PASS' if ok else 'FAIL'}")
    same = diff <= FINAL_TOLERANCE
    print(f"final outputs, closed loop vs bare replay: max |diff| = {diff:.3g}   "
          f"(tolerance {FINAL_TOLERANCE:g})   {'PASS' if same else 'FAIL'}")
    print(f"J: closed loop {float(result.J):.12g}, recording run {float(rec_result.J):.12g}, "
          f"controller-only replay {J_ctrl:.12g} / {J_ctrl_f:.12g}; "
          f"recording vs timed final |diff| = {rec_diff:.3g}")
    if profile:
        print(profile)
    return 0 if (ok and same) else 1


if __name__ == "__main__":
    sys.exit(main())
