"""Per-step cost of the inner loop's adapter in one adaptive episode, side by
side with the same steps in their array form and with the FMU step.

    python bench/bench_inner_step.py                       # the chapter-6 episode
    python bench/bench_inner_step.py --scenario scenarios/adapt_stationary.toml --repeat 5

One episode of the scenario (default scenarios/study_squarewave_gp_rgp.toml,
RGP-C over a_sq and T_sq with lap means) runs once, untimed, recording every
call it makes to its adapter (propose, observe with the p_c handed back,
avoid) and every input vector it gives the plant.  Then, interleaved and
best of --repeat:

- ``adapter``: the calls replayed on a new adapter of the scenario, p_c
  handed back as the list it proposed (as the episode does);
- ``adapter, p_c checked``: the same with p_c handed back as a new array, so
  that observe checks and scales it as it does a rig's measured values;
- ``array form`` (RGP-C only): a subclass doing the per-step work in small
  numpy arrays: the eq-80 move with np.linalg.norm and np.clip, p_c <-> scaled
  by ParameterSpace.to_unit / from_unit / check_point, the lap-mean sums, and
  the eq-80 selection every time it is due (the form before issue 16);
- ``FMU step``: the recorded inputs and flow derivatives replayed through FMUPlant.

It prints microseconds per adapter step (per plant step for the FMU) and the
ratios.  Every replay must command the same parameters at every step and end
at the same optimum, bit for bit, as the episode did; exit status 1 if not.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from codesign.cases import case_of
from codesign.episode import available_outputs, make_objective, run_episode
from codesign.inner import RGPAdapter, build_adapter
from codesign.plant import FMUPlant
from codesign.scenario import load_scenario
from recording import RecordingPlant

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "study_squarewave_gp_rgp.toml"


class RecordingAdapter:
    """Passes every call through to the adapter and records it."""

    def __init__(self, adapter):
        self.adapter = adapter
        self.calls = []

    def __getattr__(self, name):
        return getattr(self.adapter, name)

    def reset(self, p0):
        self.adapter.reset(p0)

    def propose(self, t):
        p = self.adapter.propose(t)
        self.calls.append(("propose", t, p.tolist()))
        return p

    def observe(self, t, p_c, J_inst):
        self.calls.append(("observe", t, J_inst))
        self.adapter.observe(t, p_c, J_inst)

    def avoid(self, t):
        self.calls.append(("avoid", t))
        self.adapter.avoid(t)


class ArrayFormRGP(RGPAdapter):
    """RGP-C with its per-step work in numpy arrays of d elements, as before
    issue 16: the same law and the same values, for the side-by-side timing."""

    def propose(self, t):
        self._require_reset()
        t = float(t)
        if self.converged:
            return super().propose(t)
        elapsed = 0.0 if self.t_propose is None else max(t - self.t_propose, 0.0)
        self.t_propose = t
        self._move(t, elapsed)
        self.p_c = self.space.from_unit(self.u_c)
        return self.p_c.copy()

    def _move(self, t, elapsed):
        u_c = self.u_c
        if not self.retreating(t) and (self.target is None or t - self.t_select >= self.select_every - 1e-12
                                       or not self.mask[self.target]
                                       or float(np.abs(u_c - self.X[self.target]).max()) <= 1e-12):
            self._selected_for = None  # select every time it is due
            self._select(t)
        delta = self.X[self.target] - u_c
        dist = float(np.linalg.norm(delta))
        step = self.max_rate * elapsed
        self.u_c = np.clip(self.X[self.target].copy() if dist <= step else u_c + delta * (step / dist), 0.0, 1.0)

    def _observed_unit(self, p_c):
        return self.space.to_unit(self.space.check_point(p_c, "p_c", clip=True))

    def _average(self, t, u, J):
        if self._block is None:
            start = self.t_first - self.dt if self._t_block_end is None else self._t_block_end
            self._block = [start, 0, np.zeros_like(u), 0.0]
        blk = self._block
        blk[1] += 1
        blk[2] += u
        blk[3] += J
        if t - blk[0] < self.average_window - 1e-9 * max(1.0, abs(t)):
            return None, None
        self._block = None
        self._t_block_end = t
        return blk[2] / blk[1], blk[3] / blk[1]


def replay(make, spec, calls, checked=False):
    """Wall time of the recorded calls on a new adapter, the parameters it
    proposed and its optimum."""
    adapter = make()
    adapter.reset(list(spec.initial))
    proposed = []
    p = None
    t0 = time.perf_counter()
    for call in calls:
        if call[0] == "propose":
            p = adapter.propose(call[1]).tolist()
            proposed.append(p)
        elif call[0] == "observe":
            adapter.observe(call[1], np.array(p) if checked else p, call[2])
        else:
            adapter.avoid(call[1])
    wall = time.perf_counter() - t0
    return wall, proposed, adapter.best().tolist()


def fmu_replay(plant, config, rec):
    """The recorded inputs (after the flow derivatives the episode gave) through the plant, timed."""
    t0 = time.perf_counter()
    rec.replay(plant, config.plant, config.dt)
    return time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(SCENARIO), help="an adaptive episode's scenario")
    parser.add_argument("--repeat", type=int, default=3, help="keep the fastest of this many timings (default 3)")
    args = parser.parse_args(argv)

    sc = load_scenario(args.scenario)
    config = sc.episode_config()
    spec = config.adapter
    if spec is None:
        sys.exit(f"{args.scenario}: no [inner] section: not an adaptive episode")
    config.trace_every = 0
    fmu = sc.fmu_path()
    case = case_of(config.control)
    outputs = case.plant_outputs(config, lambda names: available_outputs(fmu, names, config.plant_spec))
    kwargs = config.plant_spec.kwargs() if config.plant_spec is not None else {}
    plant = FMUPlant(fmu, case.plant_inputs(config.control), outputs, instance_name="bench", **kwargs)
    recorder = {}

    def wrap(adapter):
        recorder["adapter"] = RecordingAdapter(adapter)
        return recorder["adapter"]

    recording_plant = RecordingPlant(plant)
    result = run_episode(recording_plant, config, wrap)
    if not result.ok:
        sys.exit(f"the recording episode failed: {result.reason}")
    calls = recorder["adapter"].calls
    episode_proposed = [c[2] for c in calls if c[0] == "propose"]
    sense = make_objective(config).sense

    def adapter_of(kind):
        return lambda: (ArrayFormRGP(spec.names, spec.lower, spec.upper, sense=sense, dt=config.dt, **spec.settings)
                        if kind == "array" else build_adapter(spec, sense, config.dt))

    methods = {"adapter": (adapter_of("adapter"), False), "adapter, p_c checked": (adapter_of("adapter"), True)}
    if spec.kind == "rgp":
        methods["array form"] = (adapter_of("array"), False)
    best = {name: float("inf") for name in methods}
    best["FMU step"] = float("inf")
    same = True
    for _ in range(max(args.repeat, 1)):
        for name, (make, checked) in methods.items():
            wall, proposed, optimum = replay(make, spec, calls, checked)
            best[name] = min(best[name], wall)
            if proposed != episode_proposed or optimum != list(result.controller.values()):
                print(f"{name}: the replay commanded other parameters than the episode")
                same = False
        best["FMU step"] = min(best["FMU step"], fmu_replay(plant, config, recording_plant))
    n_adapt, n_plant = len(episode_proposed), len(recording_plant.inputs)
    per_step = {name: best[name] / (n_plant if name == "FMU step" else n_adapt) * 1e6 for name in best}
    print(f"{sc.name}: {n_adapt} adapter steps ({spec.kind}) in {n_plant} plant steps of {config.dt:g} s; "
          f"best of {args.repeat}")
    print(f"{'method':<24}{'us/step':>10}{'/ adapter':>11}{'/ FMU step':>12}")
    for name, us in per_step.items():
        print(f"{name:<24}{us:>10.1f}{us / per_step['adapter']:>11.2f}{us / per_step['FMU step']:>12.2f}")
    print("same parameters at every step and the same optimum: " + ("yes" if same else "NO"))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
