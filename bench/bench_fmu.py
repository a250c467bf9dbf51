"""How fast can the BAT co-simulation FMU be stepped from Python?

Simulates the BAT FMU for ``--seconds`` (default 3000 s) in fixed
communication steps of ``--dt`` (default 0.025 s) with constant inputs, and
reports side by side, in one run:

1. ``fmpy.simulate_fmu`` (high level, output_interval = dt, recording the
   outputs below);
2. a direct ``fmpy.fmi2.FMU2Slave`` loop: ``doStep`` then ``getReal``;
3. ``codesign.plant.FMUPlant``: ``plant.step(dt)`` (inputs never set), and
   ``plant.step(dt, u)`` (the 7 inputs written before every step, u_center
   toggled by 1e-9 m/s so that each step starts after a changed input, as in
   a closed loop);
4. ``bench/fmu_driver.c``, a minimal C master compiled at run time, in both
   input modes.  It is the physical limit: the cost of the FMU itself.

Every method reads the same outputs after every step (the 8 in ``OUTPUTS``
plus the two CVODE statistics of the last doStep).  The FMU re-initialises
CVODE at the start of any doStep that follows a changed input, so the two
input modes do different solver work; each method is compared with the C
driver run in its own input mode.

Wall times are of the stepping loop alone (instantiation and initialisation
excluded), except for ``simulate_fmu``, which is timed as a whole call.  The
methods of one input mode run ``--repeats`` times (default 5) round by round
and each is reported by its fastest run: the machines are shared, and noise
only ever adds time.
At the end the final x, z and Phi of every method are compared with the C
driver's (inputs not set) to within 1e-6.

Then the inputs of real closed-loop episodes: ``scenarios/squarewave.toml``
and ``scenarios/stationary.toml`` (``--episode-seconds``, default 300 s) are
run once through ``run_episode`` (timed: the closed loop with its Python
controller), recording every input vector and the flow derivatives the
episode gives before it (fmi2SetRealInputDerivatives); ``FMUPlant.step(dt,
u_k)`` and the C driver (``--replay``, ``--derivatives``) then replay both
with the scenario's plant parameters; the timed closed loop is the same
episode on a plain ``FMUPlant``.  The closed loop is set against a bare ``FMU2Slave``
doStep+getReal loop over the same FMU and parameters with constant inputs for
the same simulated time (issue 16: at most 2.5x, and at most 8 right-hand
sides per control step).

Usage:  python bench/bench_fmu.py [--seconds 3000] [--dt 0.025] [--episode-seconds 300] [--repeats 5]
"""
from __future__ import annotations

import argparse
import functools
import json
import pathlib
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import fmpy
import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from codesign.cases.bat import BAT_INPUTS, plant_outputs
from codesign.episode import run_episode
from codesign.fmubuild import build_fmu
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario
from recording import RecordingPlant

HERE = pathlib.Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "scenarios"
EPISODES = ("squarewave", "stationary")
DRIVER_SOURCE = HERE / "fmu_driver.c"

INPUTS = ["u_center", "u_stbd", "u_port", "rudder", "v_wind_x", "v_wind_y", "v_wind_z"]
OUTPUTS = ["x", "y", "z", "psi", "Theta", "Phi", "tension", "power_factor"]
STATS = ["cvode_steps", "cvode_rhs_evals"]
CHECKED = ["x", "z", "Phi"]  # final-state comparison
TOLERANCE = 1e-6

NOT_SET, SET = "not set", "changed each step"


@dataclass
class Result:
    method: str
    inputs: str          # NOT_SET or SET
    wall: float          # seconds
    mean_steps: float    # CVODE internal steps per doStep
    mean_rhs: float      # CVODE right-hand-side evaluations per doStep
    final: dict          # name -> value after the last step


def _final(values) -> dict:
    return {name: float(values[OUTPUTS.index(name)]) for name in CHECKED}


# -- 1. fmpy.simulate_fmu -----------------------------------------------------

def run_simulate_fmu(fmu_path, seconds, dt) -> Result:
    t0 = time.perf_counter()
    res = simulate_fmu(str(fmu_path), stop_time=seconds, output_interval=dt, output=OUTPUTS + STATS)
    wall = time.perf_counter() - t0
    rows = res[1:]  # row 0 is the initial state, before any doStep
    assert len(rows) == round(seconds / dt), f"simulate_fmu made {len(rows)} steps"
    return Result("fmpy.simulate_fmu", NOT_SET, wall, float(np.mean(rows["cvode_steps"])),
                  float(np.mean(rows["cvode_rhs_evals"])), {n: float(res[n][-1]) for n in CHECKED})


# -- 2. direct fmpy FMU2Slave loop ---------------------------------------------

def run_fmu2slave(md, unzip_dir, seconds, dt, parameters=None, label="fmpy FMU2Slave loop", mode=NOT_SET) -> Result:
    refs = {v.name: v.valueReference for v in md.modelVariables}
    vrs = [refs[n] for n in OUTPUTS + STATS]
    i_steps, i_rhs = len(OUTPUTS), len(OUTPUTS) + 1
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmu2slave")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if parameters:
        fmu.setReal([refs[k] for k in parameters], list(parameters.values()))
    fmu.exitInitializationMode()

    n, t, steps, rhs = round(seconds / dt), 0.0, 0.0, 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t += dt
        values = fmu.getReal(vrs)
        steps += values[i_steps]
        rhs += values[i_rhs]
    wall = time.perf_counter() - t0

    fmu.terminate()
    fmu.freeInstance()
    return Result(label, mode, wall, steps / n, rhs / n, _final(values))


# -- 5. closed-loop episodes, and their inputs replayed ------------------------------

def episode_config(scenario, seconds):
    sc = load_scenario(SCENARIOS / f"{scenario}.toml", assignments=[f"duration={seconds:g}"])
    config = sc.episode_config()
    config.trace_every = 0
    return config


def record_closed_loop(fmu_path, scenario, seconds):
    """One closed-loop episode's inputs, input derivatives and solver
    statistics (untimed: the recording costs time), with its plant parameters."""
    config = episode_config(scenario, seconds)
    with FMUPlant(fmu_path, BAT_INPUTS, plant_outputs((*CHECKED, *STATS))) as plant:
        rec = RecordingPlant(plant)
        result = run_episode(rec, config)
        i_steps, i_rhs = (plant.output_names.index(n) for n in STATS)
    if not result.ok:
        sys.exit(f"{scenario}: the closed-loop episode failed: {result.reason}")
    if rec.derivative_names and not all(rec.derivatives):
        sys.exit(f"{scenario}: the episode gave no flow derivatives before some steps; the replays assume every step")
    stats = float(np.mean([y[i_steps] for y in rec.outputs])), float(np.mean([y[i_rhs] for y in rec.outputs]))
    rows = np.array([(*u, *d) for u, d in zip(rec.inputs, rec.derivatives)])
    return rows, rec.derivative_names, dict(config.plant), config.dt, stats


def run_closed_loop(fmu_path, scenario, seconds, stats) -> Result:
    """The same closed-loop episode on a plain FMUPlant, timed by run_episode."""
    config = episode_config(scenario, seconds)
    with FMUPlant(fmu_path, BAT_INPUTS, plant_outputs((*CHECKED, *STATS))) as plant:
        result = run_episode(plant, config)
        final = dict(zip(plant.output_names, plant.read()))
    return Result("closed loop run_episode", f"{scenario} episode", result.wall_seconds, *stats,
                  {n: float(final[n]) for n in CHECKED})


def run_plant_replay(fmu_path, parameters, rows, derivative_names, dt, mode) -> Result:
    """FMUPlant.step over recorded rows: the inputs, then the derivatives of derivative_names."""
    i_steps, i_rhs = len(OUTPUTS), len(OUTPUTS) + 1
    steps = rhs = 0.0
    n_in = len(BAT_INPUTS)
    with FMUPlant(fmu_path, inputs=BAT_INPUTS, outputs=OUTPUTS + STATS) as plant:
        plant.reset(parameters)
        step = plant.step
        set_derivatives = plant.input_derivatives(derivative_names, 2) if derivative_names else None
        inputs, derivatives = rows[:, :n_in].tolist(), rows[:, n_in:].tolist()  # as the episode gives them
        t0 = time.perf_counter()
        for k, u in enumerate(inputs):
            if set_derivatives is not None:
                set_derivatives(derivatives[k])
            out = step(dt, u)
            steps += out[i_steps]
            rhs += out[i_rhs]
        wall = time.perf_counter() - t0
        final = _final(out)
    return Result("FMUPlant.step(dt, u_k)", mode, wall, steps / len(rows), rhs / len(rows), final)


# -- 3. codesign FMUPlant --------------------------------------------------------

def run_plant(fmu_path, input_values, seconds, dt, set_inputs) -> Result:
    i_steps, i_rhs = len(OUTPUTS), len(OUTPUTS) + 1
    u = np.array(input_values) if set_inputs else None
    n, steps, rhs = round(seconds / dt), 0.0, 0.0
    with FMUPlant(fmu_path, inputs=INPUTS, outputs=OUTPUTS + STATS) as plant:
        plant.reset({})
        t0 = time.perf_counter()
        for k in range(n):
            if u is not None:
                u[0] += -1e-9 if k & 1 else 1e-9  # as the C driver: a changed input each step
            out = plant.step(dt, u)
            steps += out[i_steps]
            rhs += out[i_rhs]
        wall = time.perf_counter() - t0
        final = _final(out)
    name = "FMUPlant.step(dt, u)" if set_inputs else "FMUPlant.step(dt)"
    return Result(name, SET if set_inputs else NOT_SET, wall, steps / n, rhs / n, final)


# -- 4. C driver -------------------------------------------------------------------

def compile_driver(tmp: pathlib.Path) -> pathlib.Path:
    exe = tmp / "fmu_driver"
    include = pathlib.Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["cc", "-O2", f"-I{include}", str(DRIVER_SOURCE), "-ldl", "-o", str(exe)], check=True)
    return exe


def run_driver(exe, md, unzip_dir, input_values, seconds, dt, set_inputs, replay=None, parameters=None,
               mode=None, derivative_names=()) -> Result:
    refs = {v.name: v.valueReference for v in md.modelVariables}
    model = md.coSimulation.modelIdentifier
    cmd = [str(exe),
           "--lib", str(pathlib.Path(unzip_dir) / "binaries" / "linux64" / f"{model}.so"),
           "--model", model, "--guid", md.guid,
           "--resources", (pathlib.Path(unzip_dir) / "resources").as_uri(),
           "--seconds", repr(seconds), "--dt", repr(dt),
           "--outputs", ",".join(str(refs[n]) for n in OUTPUTS),
           "--stats", ",".join(str(refs[n]) for n in STATS),
           "--inputs", ",".join(f"{refs[n]}={v!r}" for n, v in zip(INPUTS, input_values))]
    if set_inputs:
        cmd.append("--set-inputs")
    if replay is not None:
        cmd += ["--replay", str(replay)]
    if derivative_names:
        cmd += ["--derivatives", ",".join(str(refs[n]) for n in derivative_names)]
    if parameters:
        cmd += ["--params", ",".join(f"{refs[k]}={float(v)!r}" for k, v in parameters.items())]
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True)
    data = json.loads(proc.stdout.strip().splitlines()[-1])  # the logger may print before it
    assert data["steps"] == round(seconds / dt)
    name = "C driver --replay" if replay is not None else ("C driver --set-inputs" if set_inputs else "C driver")
    return Result(name, mode or (SET if set_inputs else NOT_SET), data["wall_s"], data["mean_cvode_steps"],
                  data["mean_cvode_rhs_evals"], _final(data["final"]))


# -- rounds ------------------------------------------------------------------------

def fastest(methods, repeats):
    """Each method run ``repeats`` times, round by round (so that a noisy
    spell of the machine hits every method alike), as its fastest run; the
    runs of one method must end in the same state."""
    runs = [[] for _ in methods]
    for _ in range(max(repeats, 1)):
        for method, kept in zip(methods, runs):
            kept.append(method())
    best = []
    for kept in runs:
        assert all(r.final == kept[0].final for r in kept), f"{kept[0].method}: the repeats ended apart"
        best.append(min(kept, key=lambda r: r.wall))
    return best


# -- report ------------------------------------------------------------------------

CONSTANT = "fmpy loop, constant u"  # the bare loop the closed loop is judged against
GOAL_CLOSED_LOOP = 2.5   # closed-loop episode / bare constant-input fmpy loop, same FMU and time
GOAL_RHS = 8.0           # right-hand sides per control step in the closed loop
GOAL_PLANT = 1.3         # FMUPlant.step(dt, u_k) / C driver replaying the same inputs


def print_report(results, fmu_path, seconds, dt, episode_seconds):
    limit = {r.inputs: r.wall for r in results if r.method.startswith("C driver")}
    modes = list(dict.fromkeys(r.inputs for r in results))
    print(f"{fmu_path.name}, steps of {dt:g} s: {seconds:g} s simulated with constant or toggled inputs, "
          f"{episode_seconds:g} s in each episode mode")
    print(f"read after every step: {', '.join(OUTPUTS + STATS)}")
    print()
    w_mode, w_method = 22, 26
    header = (f"{'inputs':<{w_mode}}{'method':<{w_method}}{'wall [s]':>10}{'sim-s/wall-s':>14}{'ratio to C':>12}"
              f"{'CVODE steps':>13}{'RHS evals':>11}")
    print(header)
    print(f"{'':<{w_mode}}{'':<{w_method}}{'':>10}{'':>14}{'':>12}{'per doStep':>13}{'per doStep':>11}")
    print("-" * len(header))
    for mode in modes:
        span = seconds if mode in (NOT_SET, SET) else episode_seconds
        for r in (r for r in results if r.inputs == mode):
            print(f"{r.inputs:<{w_mode}}{r.method:<{w_method}}{r.wall:>10.3f}{span / r.wall:>14.0f}"
                  f"{r.wall / limit[mode]:>12.2f}{r.mean_steps:>13.2f}{r.mean_rhs:>11.2f}")
    print()

    # the same inputs must give the same state (the constant-input loop of an
    # episode mode flies another trajectory and is left out)
    refs = {r.inputs: r for r in results if r.method.startswith("C driver")}
    print("final state, each method against the C driver of its input mode:")
    ok_all = True
    for r in results:
        if r.method == CONSTANT:
            continue
        ref = refs[r.inputs]
        dev = max(abs(r.final[n] - ref.final[n]) for n in CHECKED)
        ok = dev <= TOLERANCE
        ok_all &= ok
        print(f"  {r.method:<{w_method}}({r.inputs:<{w_mode - 2}})  max |diff| of {'/'.join(CHECKED)} = {dev:.2e}  "
              f"{'ok' if ok else 'MISMATCH'}")
    print(f"same final state within {TOLERANCE:g}: {'yes' if ok_all else 'NO'}")
    print()
    for mode in modes:
        if mode in (NOT_SET, SET):
            continue
        by = {r.method: r for r in results if r.inputs == mode}
        closed, bare = by["closed loop run_episode"], by[CONSTANT]
        plant, driver = by["FMUPlant.step(dt, u_k)"], by["C driver --replay"]
        ratio, rhs, share = closed.wall / bare.wall, closed.mean_rhs, plant.wall / driver.wall
        print(f"{mode}: closed loop / bare constant-input fmpy loop = {ratio:.2f} (goal <= {GOAL_CLOSED_LOOP:g}); "
              f"RHS per control step {rhs:.2f} (goal <= {GOAL_RHS:g}); "
              f"FMUPlant replay / C replay = {share:.2f} (goal <= {GOAL_PLANT:g})")
    return ok_all


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3000.0, help="simulated time [s] (default 3000)")
    parser.add_argument("--dt", type=float, default=0.025, help="communication step [s] (default 0.025)")
    parser.add_argument("--episode-seconds", type=float, default=300.0,
                        help="length of each recorded closed-loop episode [s] (default 300)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="rounds over each input mode's methods; the fastest of each is reported (default 5)")
    args = parser.parse_args(argv)

    fmu_path = build_fmu("bat")
    md = read_model_description(str(fmu_path))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    input_values = [starts[n] for n in INPUTS]

    with tempfile.TemporaryDirectory(prefix="bench-fmu-") as tmp:
        tmp = pathlib.Path(tmp)
        unzip_dir = extract(str(fmu_path), str(tmp / "fmu"))
        exe = compile_driver(tmp)
        seconds, dt = args.seconds, args.dt
        blocks = [[  # the methods of one input mode, timed round by round
            lambda: run_driver(exe, md, unzip_dir, input_values, seconds, dt, set_inputs=False),
            lambda: run_simulate_fmu(fmu_path, seconds, dt),
            lambda: run_fmu2slave(md, unzip_dir, seconds, dt),
            lambda: run_plant(fmu_path, input_values, seconds, dt, set_inputs=False),
        ], [
            lambda: run_driver(exe, md, unzip_dir, input_values, seconds, dt, set_inputs=True),
            lambda: run_plant(fmu_path, input_values, seconds, dt, set_inputs=True),
        ]]
        for scenario in EPISODES:
            rows, derivative_names, parameters, step, stats = record_closed_loop(fmu_path, scenario,
                                                                                 args.episode_seconds)
            mode = f"{scenario} episode"
            replay = tmp / f"{scenario}_inputs.txt"
            np.savetxt(replay, rows, fmt="%.17g")  # the driver reads them back exactly
            span = len(rows) * step
            blocks.append([
                functools.partial(run_closed_loop, fmu_path, scenario, args.episode_seconds, stats),
                functools.partial(run_fmu2slave, md, unzip_dir, span, step, parameters, label=CONSTANT, mode=mode),
                functools.partial(run_plant_replay, fmu_path, parameters, rows, derivative_names, step, mode),
                functools.partial(run_driver, exe, md, unzip_dir, input_values, span, step, set_inputs=False,
                                  replay=replay, parameters=parameters, mode=mode, derivative_names=derivative_names),
            ])
        results = [fastest(block, args.repeats) for block in blocks]
        results = [r for block in results for r in block]
    # in the table the C driver closes each input-mode block
    order = ["fmpy.simulate_fmu", "fmpy FMU2Slave loop", "FMUPlant.step(dt)", "C driver",
             "FMUPlant.step(dt, u)", "C driver --set-inputs",
             "closed loop run_episode", CONSTANT, "FMUPlant.step(dt, u_k)", "C driver --replay"]
    modes = list(dict.fromkeys(r.inputs for r in results))
    results.sort(key=lambda r: (modes.index(r.inputs), order.index(r.method)))
    return 0 if print_report(results, fmu_path, args.seconds, args.dt, args.episode_seconds) else 1


if __name__ == "__main__":
    sys.exit(main())
