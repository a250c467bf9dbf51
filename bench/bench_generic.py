"""What does the generic closed loop cost over bare FMU stepping?

On the test suite's oscillator (FMI 2.0 co-simulation, hand-written C,
tests/fmus/oscillator: cheap, so that the Python side dominates), the same
episode is run side by side, in one run:

1. a bare fmpy loop: ``fmpy.fmi2.FMU2Slave`` with ``setReal`` of the two
   inputs, ``doStep``, ``getReal`` of the outputs, the PID law of the
   scenario written inline in Python (the least a Python master can do);
2. ``codesign.episode.run_episode`` on the scenario of
   scenarios/vendor_oscillator.toml at fixed controller values, co-simulation
   (the generic PID loop of codesign.generic, the driven disturbance input,
   the expression objective, the evaluation window), on a plant opened once;
3. the same episode through ``run_episode_on`` (the cached plant of a worker).

Target (issue 13): (2) costs at most 3x (1).  Both loops compute the same
trajectory: their final positions are compared (to 1e-6: the same
arithmetic in another order).

Usage:  python bench/bench_generic.py [--seconds 600] [--dt 0.01] [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import pathlib
import shutil
import sys
import tempfile
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from codesign.cases import case_of
from codesign.episode import run_episode, run_episode_on
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

SCENARIO = REPO / "scenarios" / "vendor_oscillator.toml"


def bare_loop(fmu, seconds, dt, kp, ki, kd, tau):
    """The PID of codesign.generic (Tustin sections) on x, F_dist = 0.5 sin t,
    written inline over FMU2Slave; returns (wall of the loop, final x)."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu)
    try:
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bare")
        slave.instantiate()
        slave.setReal([vr["c"], vr["k"]], [1.0, 4.0])
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        inputs, outputs = [vr["F"], vr["F_dist"]], [vr["x"]]
        # derivative s/(tau s + 1) and integrator 1/s, Tustin
        a = 2 * tau / dt
        d_b0, d_b1, d_a1 = 2 / dt / (a + 1), -2 / dt / (a + 1), (1 - a) / (a + 1)
        i_b = dt / 2
        e_prev = d_prev = i_prev = 0.0
        x = 0.0
        n = int(round(seconds / dt))
        t0 = time.perf_counter()
        for k in range(n):
            t = k * dt
            e = -x
            d = d_b0 * e + d_b1 * e_prev - d_a1 * d_prev
            i = i_prev + i_b * (e + e_prev)
            u = max(-50.0, min(50.0, kp * e + ki * i + kd * d))
            e_prev, d_prev, i_prev = e, d, i
            slave.setReal(inputs, [u, 0.5 * math.sin(t)])
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            x = slave.getReal(outputs)[0]
        wall = time.perf_counter() - t0
        slave.terminate()
        slave.freeInstance()
        return wall, x
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    fmu = str(build("oscillator"))
    with tempfile.TemporaryDirectory() as tmp:
        scenario_file = pathlib.Path(tmp) / "osc.toml"
        text = SCENARIO.read_text().replace('fmu = "../runs/fmus/Oscillator.fmu"', f'fmu = "{fmu}"')
        text = text.replace('interface = "model_exchange"', 'interface = "co_simulation"').replace(
            'integrator = "cvode"\n', "")
        scenario_file.write_text(text)
        sc = load_scenario(scenario_file, assignments=[f"duration={args.seconds}", f"dt={args.dt}",
                                                         "window_start=0"])
    config = sc.episode_config()
    config.adapter = None  # fixed controller values: the loop itself is measured
    n = int(round(args.seconds / args.dt))
    config.trace_every = n  # the first and the last sample only
    p = config.controller
    kp, ki, kd, tau = p["kp_x"], p["ki_x"], p["kd_x"], p["tau_x"]
    case = case_of(config.control)
    outputs = case.plant_outputs(config, lambda names: names)
    plant = FMUPlant(sc.fmu_path(), case.plant_inputs(config.control), outputs, instance_name="bench",
                     **config.plant_spec.kwargs())
    bare, loop, cached = [], [], []
    for _ in range(args.repeat):
        wall, x_bare = bare_loop(fmu, args.seconds, args.dt, kp, ki, kd, tau)
        bare.append(wall)
        result = run_episode(plant, config)
        loop.append(result.wall_seconds)
        x_loop = result.trace[-1][list(result.trace_names).index("position")]
        if abs(x_loop - x_bare) > 1e-6:
            raise SystemExit(f"the two loops disagree: final x {x_loop!r} (codesign) and {x_bare!r} (bare)")
        cached.append(run_episode_on(str(sc.fmu_path()), config).wall_seconds)
    best_bare, best_loop, best_cached = min(bare), min(loop), min(cached)
    print(f"oscillator, co-simulation, {n} steps of {args.dt:g} s, best of {args.repeat}:")
    print(f"  bare fmpy loop (setReal, doStep, getReal, inline PID)  {best_bare:8.3f} s  "
          f"{1e6 * best_bare / n:6.1f} us/step  1.00x")
    print(f"  codesign run_episode (generic PID, objective)           {best_loop:8.3f} s  "
          f"{1e6 * best_loop / n:6.1f} us/step  {best_loop / best_bare:.2f}x")
    print(f"  codesign run_episode_on (cached plant)                  {best_cached:8.3f} s  "
          f"{1e6 * best_cached / n:6.1f} us/step  {best_cached / best_bare:.2f}x")
    print(f"  target: at most 3x -> {'met' if best_loop <= 3 * best_bare else 'NOT met'}")
    plant.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
