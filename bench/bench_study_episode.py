"""Per-step cost of the chapter-6 study's episodes, part by part, in one run.

    python bench/bench_study_episode.py                      # the final design of docs/nested_study.md
    python bench/bench_study_episode.py --point 0.49 0.22 --repeat 3

The two kinds of episode the study (scenarios/study_squarewave_gp_rgp.toml)
runs, built by the functions its workers call (``study.episode_config``,
then ``run_episode`` on an FMUPlant opened as ``run_episode_on`` opens it):
an adaptive RGP-C episode (up to 1500 s; it ends at t_c + settle + eval) and
a fixed-parameter episode of the Table 16 comparison (warm-up + evaluation
window, 150 s).  Each runs once, untimed, recording the inputs, input
derivatives and outputs of every plant step; then, interleaved and best of
--repeat, in CPU seconds of this process (time.process_time):

- ``episode``: the whole episode, run_episode;
- ``FMU step``: the recorded inputs and derivatives replayed through
  FMUPlant (set_derivatives + step), no Python control code;
- ``controller + flow + index``: the case's control law, flow perturbation
  and its derivatives, and the index, on the recorded outputs, no FMU;
- ``adapter``: the episode's Adaptation (propose, guard, observe) on the
  recorded outputs and indices, no FMU; ``adapter set-up``, its
  construction (the basis, the prior covariance and its Cholesky factor);
- ``loop (rest)``: the episode less the parts above: the loop itself, and
  what the parts cost more when they alternate step by step than each on
  its own;
- ``FMU step, numpy exp between``: the FMU replay with one numpy exp of a
  float between the steps (what RGP-C's per-step mapping of T_sq did before
  it mapped its points in runs), beside ``FMU step``.

Then, in fresh processes (what every spawned worker pays once): the CPU
seconds of importing codesign.episode, of the first episode's extra imports
and plant instantiation (a 1 s episode), and of importing python-control.

Every replay must end in the same state as the episode (the FMU's final
outputs, the adapter's commanded parameters), bit for bit; exit status 1 if
not.
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import subprocess
import sys
import time

# as in the study's workers (codesign.executors.BLAS_ENV), set before numpy loads: one BLAS thread
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

from codesign.cases import case_of
from codesign.episode import Adaptation, available_outputs, make_objective, run_episode
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario
from codesign.study import episode_config
from recording import RecordingPlant

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "study_squarewave_gp_rgp.toml"
FINAL_DESIGN = (0.44, 0.243)  # docs/nested_study.md: the study's final design


def cpu(fn):
    t0 = time.process_time()
    value = fn()
    return time.process_time() - t0, value


def fmu_replay(plant, config, rec):
    """set_derivatives + step over the recorded inputs; the final outputs."""
    return rec.replay(plant, config.plant, config.dt).tolist()


def fmu_replay_numpy_exp(plant, config, rec):
    """fmu_replay with one numpy exp of a float after every step."""
    setter = rec.derivative_setter(plant)
    dt, step, exp = config.dt, plant.step, np.exp
    plant.reset(config.plant)
    y = None
    x = 0.3
    for u, d in zip(rec.inputs, rec.derivatives):
        if d and setter is not None:
            setter(d)
        y = step(dt, u)
        x = 0.3 + 1e-3 * float(exp(x))
    return y.tolist()


def control_replay(plant, config, rec):
    """The case's control, flow derivatives and index on the recorded outputs."""
    parts = case_of(config.control).loop(plant, config)
    control, index_of, derivatives = parts.control, parts.index_of, parts.input_derivatives
    dt = config.dt
    y = plant.reset(config.plant).tolist()
    parts.controller.reset()
    j = None
    for k, y_next in enumerate(rec.outputs):
        t = k * dt
        u = control(y, t)
        if derivatives is not None and rec.derivative_names:
            derivatives(t)
        y = y_next
        j = index_of(y, u, t + dt)
    return j


def adapter_replay(plant, config, rec, j_values):
    """The episode's Adaptation on the recorded outputs and indices; its
    commanded parameters at the end.  Returns (set-up CPU s, steps CPU s, p)."""
    parts = case_of(config.control).loop(plant, config)
    sense = make_objective(config).sense
    t0 = time.process_time()
    inner = Adaptation(config, sense, parts.controller, parts.output_index)
    setup = time.process_time() - t0
    dt = config.dt
    t0 = time.process_time()
    for k, y in enumerate(rec.outputs):
        t = k * dt
        if not inner.adapting(t):
            if inner.t_c is not None:
                break
            continue
        inner.propose(t)
        inner.observe(t + dt, y, j_values[k])
    return setup, time.process_time() - t0, list(inner.p)


def index_values(plant, config, rec):
    parts = case_of(config.control).loop(plant, config)
    return [parts.index_of(y, u, (k + 1) * config.dt) for k, (u, y) in enumerate(zip(rec.inputs, rec.outputs))]


STARTUP = r"""
import sys, time
t0 = time.process_time()
import codesign.episode
t1 = time.process_time()
from codesign.scenario import load_scenario
from codesign.study import episode_config
from codesign.episode import run_episode_on
sc = load_scenario(sys.argv[1])
config = episode_config(sc, [float(sys.argv[2]), float(sys.argv[3])], None, adaptive=False)
config.duration, config.window = 1.0, (0.0, 1.0)
t2 = time.process_time()
run_episode_on(str(sc.fmu_path()), config)
t3 = time.process_time()
print(t1 - t0, t3 - t2)
"""

CONTROL_IMPORT = "import time; t0 = time.process_time(); import control; print(time.process_time() - t0)"


def startup(scenario, point):
    """CPU s of a fresh process's import of codesign.episode and of its first 1 s episode."""
    out = subprocess.run([sys.executable, "-c", STARTUP, str(scenario), *map(str, point)], check=True,
                         capture_output=True, text=True).stdout.split()
    control = subprocess.run([sys.executable, "-c", CONTROL_IMPORT], check=True, capture_output=True,
                             text=True).stdout.split()
    return float(out[0]), float(out[1]), float(control[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(SCENARIO))
    parser.add_argument("--point", type=float, nargs=2, default=FINAL_DESIGN, metavar=("X_CM", "NET_BUOYANCY"),
                        help="the design (SI) of both episodes (default: the study's final design)")
    parser.add_argument("--seed", type=int, default=1, help="the adaptive episode's adapter seed")
    parser.add_argument("--repeat", type=int, default=2, help="keep the fastest of this many timings (default 2)")
    args = parser.parse_args(argv)

    sc = load_scenario(args.scenario)
    point = list(args.point)
    adaptive = episode_config(sc, point, args.seed)
    fmu = sc.fmu_path()
    case = case_of(adaptive.control)
    outputs = case.plant_outputs(adaptive, lambda names: available_outputs(fmu, names, adaptive.plant_spec))
    kwargs = adaptive.plant_spec.kwargs() if adaptive.plant_spec is not None else {}
    plant = FMUPlant(fmu, case.plant_inputs(adaptive.control), outputs, instance_name="bench", **kwargs)

    rec = RecordingPlant(plant)
    first = run_episode(rec, adaptive)
    if not first.ok:
        sys.exit(f"the adaptive episode failed: {first.reason}")
    controller = {n: first.controller[n] for n in sc.adapter.names}
    fixed = episode_config(sc, point, None, controller, adaptive=False)
    rec_fixed = RecordingPlant(plant)
    first_fixed = run_episode(rec_fixed, fixed)
    episodes = {"adaptive": (adaptive, rec, first), "fixed": (fixed, rec_fixed, first_fixed)}
    same = True
    best = {}

    def keep(name, seconds):
        best[name] = min(best.get(name, math.inf), seconds)

    j_adaptive = index_values(plant, adaptive, rec)
    adapted_p = None
    for _ in range(args.repeat):
        for kind, (config, recorded, reference) in episodes.items():
            seconds, result = cpu(lambda: run_episode(plant, config))
            same &= result.J == reference.J and result.controller == reference.controller
            keep((kind, "episode"), seconds)
            seconds, y_end = cpu(lambda: fmu_replay(plant, config, recorded))
            same &= y_end == recorded.outputs[-1]
            keep((kind, "FMU step"), seconds)
            seconds, y_end = cpu(lambda: fmu_replay_numpy_exp(plant, config, recorded))
            same &= y_end == recorded.outputs[-1]
            keep((kind, "FMU step, numpy exp between"), seconds)
            seconds, _ = cpu(lambda: control_replay(plant, config, recorded))
            keep((kind, "controller + flow + index"), seconds)
            if config.adapter is not None:
                setup, steps, adapted_p = adapter_replay(plant, config, recorded, j_adaptive)
                keep((kind, "adapter set-up"), setup)
                keep((kind, "adapter"), steps)
    same &= adapted_p == list(first.controller.values())
    import_s, first_s, control_s = startup(args.scenario, point)

    print(f"{sc.name} at x_cm, net_buoyancy = {point}; CPU us per plant step, best of {args.repeat}")
    print(f"{'part':<28}{'adaptive':>10}{'fixed':>10}{'adaptive/fixed':>16}")
    steps = {kind: len(episodes[kind][1].inputs) for kind in episodes}
    parts = ["episode", "FMU step", "controller + flow + index", "adapter", "adapter set-up"]
    for kind in episodes:
        known = sum(best.get((kind, p), 0.0) for p in parts[1:])
        best[(kind, "loop (rest)")] = best[(kind, "episode")] - known
    for part in [*parts, "loop (rest)", "FMU step, numpy exp between"]:
        us = {kind: 1e6 * best.get((kind, part), 0.0) / steps[kind] for kind in episodes}
        ratio = f"{us['adaptive'] / us['fixed']:16.2f}" if us["fixed"] > 0 else f"{'':16}"
        print(f"{part:<28}{us['adaptive']:10.1f}{us['fixed']:10.1f}{ratio}")
    print(f"plant steps: adaptive {steps['adaptive']} ({first.simulated_seconds:g} s simulated, t_c "
          f"{first.convergence_time}), fixed {steps['fixed']}")
    print(f"episode / FMU step: adaptive {best[('adaptive', 'episode')] / best[('adaptive', 'FMU step')]:.2f}, "
          f"fixed {best[('fixed', 'episode')] / best[('fixed', 'FMU step')]:.2f}")
    print(f"a fresh process: import codesign.episode {import_s:.2f} CPU s, its first 1 s episode {first_s:.2f} "
          f"CPU s (import python-control alone: {control_s:.2f} s), once per worker")
    print(f"replays in the episodes' final state, J and controller as recorded: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
