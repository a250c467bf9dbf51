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
excluded), except for ``simulate_fmu``, which is timed as a whole call.
At the end the final x, z and Phi of every method are compared with the C
driver's (inputs not set) to within 1e-6.

Usage:  python bench/bench_fmu.py [--seconds 3000] [--dt 0.025]
"""
from __future__ import annotations

import argparse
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

from codesign.fmubuild import build_fmu
from codesign.plant import FMUPlant

HERE = pathlib.Path(__file__).resolve().parent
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

def run_fmu2slave(md, unzip_dir, seconds, dt) -> Result:
    refs = {v.name: v.valueReference for v in md.modelVariables}
    vrs = [refs[n] for n in OUTPUTS + STATS]
    i_steps, i_rhs = len(OUTPUTS), len(OUTPUTS) + 1
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmu2slave")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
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
    return Result("fmpy FMU2Slave loop", NOT_SET, wall, steps / n, rhs / n, _final(values))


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


def run_driver(exe, md, unzip_dir, input_values, seconds, dt, set_inputs) -> Result:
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
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True)
    data = json.loads(proc.stdout.strip().splitlines()[-1])  # the logger may print before it
    assert data["steps"] == round(seconds / dt)
    name = "C driver --set-inputs" if set_inputs else "C driver"
    return Result(name, SET if set_inputs else NOT_SET, data["wall_s"], data["mean_cvode_steps"],
                  data["mean_cvode_rhs_evals"], _final(data["final"]))


# -- report ------------------------------------------------------------------------

def print_report(results, fmu_path, seconds, dt):
    limit = {r.inputs: r.wall for r in results if r.method.startswith("C driver")}
    print(f"{fmu_path.name}: {seconds:g} s simulated in {round(seconds / dt)} steps of {dt:g} s")
    print(f"read after every step: {', '.join(OUTPUTS + STATS)}")
    print()
    header = (f"{'inputs':<18}{'method':<23}{'wall [s]':>10}{'sim-s/wall-s':>14}{'ratio to C':>12}"
              f"{'CVODE steps':>13}{'RHS evals':>11}")
    print(header)
    print(f"{'':<18}{'':<23}{'':>10}{'':>14}{'':>12}{'per doStep':>13}{'per doStep':>11}")
    print("-" * len(header))
    for mode in (NOT_SET, SET):
        for r in (r for r in results if r.inputs == mode):
            print(f"{r.inputs:<18}{r.method:<23}{r.wall:>10.3f}{seconds / r.wall:>14.0f}"
                  f"{r.wall / limit[mode]:>12.2f}{r.mean_steps:>13.2f}{r.mean_rhs:>11.2f}")
    print()

    # the same solver work must give the same state; restarting CVODE every
    # step changes the integration error (compared for information only)
    refs = {r.inputs: r for r in results if r.method.startswith("C driver")}
    print("final state, each method against the C driver of its input mode:")
    ok_all = True
    for r in results:
        ref = refs[r.inputs]
        dev = max(abs(r.final[n] - ref.final[n]) for n in CHECKED)
        ok = dev <= TOLERANCE
        ok_all &= ok
        print(f"  {r.method:<23}({r.inputs:<17})  max |diff| of {'/'.join(CHECKED)} = {dev:.2e}  "
              f"{'ok' if ok else 'MISMATCH'}")
    print(f"same final state within {TOLERANCE:g}: {'yes' if ok_all else 'NO'}")
    gap = max(abs(refs[SET].final[n] - refs[NOT_SET].final[n]) for n in CHECKED)
    print(f"restarting CVODE every step moves the final state by {gap:.2e} (rtol 1e-6 integration error)")
    return ok_all


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3000.0, help="simulated time [s] (default 3000)")
    parser.add_argument("--dt", type=float, default=0.025, help="communication step [s] (default 0.025)")
    args = parser.parse_args(argv)

    fmu_path = build_fmu("bat")
    md = read_model_description(str(fmu_path))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    input_values = [starts[n] for n in INPUTS]

    with tempfile.TemporaryDirectory(prefix="bench-fmu-") as tmp:
        tmp = pathlib.Path(tmp)
        unzip_dir = extract(str(fmu_path), str(tmp / "fmu"))
        exe = compile_driver(tmp)
        results = [
            run_driver(exe, md, unzip_dir, input_values, args.seconds, args.dt, set_inputs=False),
            run_simulate_fmu(fmu_path, args.seconds, args.dt),
            run_fmu2slave(md, unzip_dir, args.seconds, args.dt),
            run_plant(fmu_path, input_values, args.seconds, args.dt, set_inputs=False),
            run_driver(exe, md, unzip_dir, input_values, args.seconds, args.dt, set_inputs=True),
            run_plant(fmu_path, input_values, args.seconds, args.dt, set_inputs=True),
        ]
    # in the table the C driver closes each input-mode block
    order = ["fmpy.simulate_fmu", "fmpy FMU2Slave loop", "FMUPlant.step(dt)", "C driver",
             "FMUPlant.step(dt, u)", "C driver --set-inputs"]
    results.sort(key=lambda r: order.index(r.method))
    return 0 if print_report(results, fmu_path, args.seconds, args.dt) else 1


if __name__ == "__main__":
    sys.exit(main())
