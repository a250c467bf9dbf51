"""The conformance suite of issue 13 (item 8): every command of the command
line (inspect, episode, sweep, adapt, run, resume, export in all six
formats, report) on each shape vendor FMUs come in, end to end, each as a
process of its own (``python -m codesign.cli``, forked from
tests/forkrun.py's server).

The shapes are the test suite's own FMUs (tests/fmus/build.py, hand-written
C): no inputs through co-simulation and through model exchange (decay, a
plant-only design), state, time and step events (events), a fixed
communication step without state get/set (rigid), a doStep that discards
mid-run (discard), an FMU that logs through the logger callback (chatty),
and FMI 3.0 with a 2-D array and an Int32 parameter (fmi3grid).

Each command exits 0, or (where the shape cannot do what is asked, e.g.
adapt without an input to drive) exits non-zero with one line on stderr
that names the problem; no traceback ever.  Starting the command line
costs seconds (its imports), so the module runs every command of the
selected shapes at once in one fixture, as many at a time as there are
cores, in the order the commands need (run, then resume, then the exports
and the report), and each test reads its command's outcome.
"""
import dataclasses
import json
import os
import sys
import time
import tomllib
import zipfile

import pytest

import forkrun
from conftest import REPO

sys.path.insert(0, str(REPO / "tests" / "fmus"))
from build import build  # noqa: E402

pytestmark = pytest.mark.slow  # every command end to end, studies included

EXPORTS = ("ssv", "ssp", "json", "csv", "mat", "modelica")
EXPORT_FILES = {"ssv": ".ssv", "ssp": ".ssp", "json": ".json", "csv": ".csv", "mat": ".mat", "modelica": ".mo"}
COMMANDS = ("inspect", "inspect_json", "episode", "sweep", "adapt", "run", "resume",
            *(f"export_{f}" for f in EXPORTS), "report")
TIMEOUT = 900  # s, for all the commands together

# a short study: 2 iterations of 3 designs, short episodes
OUTER = """
[outer]
strategy = "gp_bo"
batch_size = 3
iterations = 2
seed = 1
"""

# the inner loop of the shapes with an input: RGP-C over one gain, sized for episodes of a few seconds
INNER = """
[inner]
strategy = "rgp"
eval_seconds = 1.0
warmup = 0.5
[inner.parameters]
{gain} = [{lower}, {upper}, {initial}]
[inner.settings]
points_per_dim = 11
length_scale = 0.3
signal_var = 1e-2
noise_var = 1e-6
tau = 0.5
max_rate = 0.5
select_every = 0.25
eps_R = 0.05
min_time = 1.0
"""

DECAY = """
name = "decay"
[plant]
fmu = "{fmu}"
{interface}
[control]          # no loops: a plant-only design (each design is one fixed-parameter episode)
dt = 0.01
[objective]
expression = "integral((x - 0.5)**2)"
sense = "min"
[episode]
duration = 5.0
[design]
tau = [0.5, 3.0]
""" + OUTER

EVENTS = """
name = "events"
[plant]
fmu = "{fmu}"
interface = "model_exchange"
integrator = "cvode"
[control]
dt = 0.02
[[control.loop]]   # holds the ball at 0.3 m; weak damping: it hits the ground first
name = "h"
measure = "h"
actuate = "F"
sp = 0.3
kp = 15.0
kd = 1.0
u0 = 9.81
u_min = 0.0
u_max = 40.0
[objective]
expression = "integral((h - h_ref)**2)"
sense = "min"
[episode]
duration = 4.0
[design]
m = [0.5, 2.0]
""" + OUTER + INNER.format(gain="kp_h", lower=5.0, upper=40.0, initial=15.0)

RIGID = """
name = "rigid"
[plant]
fmu = "{fmu}"
[control]
dt = 0.01          # the FMU's only communication step
[[control.loop]]
name = "y"
measure = "y"
actuate = "u"
sp = 1.0
kp = 1.0
ki = 1.0
u_min = -10.0
u_max = 10.0
[objective]
expression = "integral((y - y_ref)**2)"
sense = "min"
[episode]
duration = 4.0
[design]
T = [0.2, 2.0]
""" + OUTER + INNER.format(gain="kp_y", lower=0.1, upper=5.0, initial=1.0)

# the discard shape's study drives its input open loop (no loops): designs with a > 0.55 leave |x| <= 3
DISCARD = """
name = "discard"
[plant]
fmu = "{fmu}"
[control]
dt = 0.01
[control.inputs]
u = "0.1*sin(t)"
[objective]
expression = "integral(x**2)"
sense = "min"
[episode]
duration = 2.0
[design]
a = [-1.0, 1.5]
""" + OUTER + """max_failed_fraction = 1.0   # designs with a > 0.55 fail by design: the study goes on
"""

# and its adaptation closes a loop around it
DISCARD_ADAPT = """
name = "discard-adapt"
[plant]
fmu = "{fmu}"
[control]
dt = 0.01
[[control.loop]]
name = "x"
measure = "x"
actuate = "u"
sp = 0.0
kp = 2.0
[objective]
expression = "integral(x**2 + 0.1*u**2)"
sense = "min"
[episode]
duration = 4.0
""" + INNER.format(gain="kp_x", lower=1.0, upper=5.0, initial=2.0)

CHATTY = """
name = "chatty"
[plant]
fmu = "{fmu}"
[control]
dt = 0.05
[[control.loop]]
name = "T"
measure = "T"
actuate = "P"
sp = 303.15        # K
kp = 20.0
ki = 2.0
u_min = 0.0
u_max = 500.0
[objective]
expression = "integral((T - T_ref)**2)"
sense = "min"
[episode]
duration = 6.0
[design]
k = [1.0, 10.0]    # W/K
""" + OUTER + INNER.format(gain="kp_T", lower=5.0, upper=100.0, initial=20.0)

FMI3GRID = """
name = "fmi3grid"
[plant]
fmu = "{fmu}"
[plant.parameters]
table = [[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0]]   # the 2-D lookup table, nested rows
[control]
dt = 0.02
[[control.loop]]
name = "y"
measure = "y"
actuate = "u"
sp = 0.5
kp = 1.0
ki = 1.0
u_min = -1.0
u_max = 1.0
[objective]
expression = "integral((y - y_ref)**2)"
sense = "min"
[episode]
duration = 4.0
[design]
tau = [0.1, 1.0]
stages = [1, 4]    # Int32
""" + OUTER + INNER.format(gain="kp_y", lower=0.2, upper=5.0, initial=1.0)


@dataclasses.dataclass(frozen=True)
class Shape:
    variant: str              # tests/fmus/build.py variant
    model: str                # its modelName
    variables: tuple          # some variables inspect lists
    scenario: str             # the study's scenario, formatted with fmu (and interface)
    design: str               # a design variable of the study (what the exports must hold)
    grid: str                 # sweep --grid axis
    adapt: str | None = None  # the scenario adapt runs; None: adapt must refuse (no [inner], nothing to drive)
    interface: str = ""
    refused: tuple = ()       # (command, extra arguments, (old, new) text or None): an episode that must fail


ME = 'interface = "model_exchange"\nintegrator = "cvode"'

SHAPES = {
    "decay": Shape("decay", "Decay", ("tau", "x", "y"), DECAY, "tau", "tau=0.5,3.0"),
    "decay_me": Shape("decay", "Decay", ("tau", "x", "y"), DECAY, "tau", "tau=0.5,3.0", interface=ME),
    "events": Shape("events", "Events", ("F", "h", "bounces", "released"), EVENTS, "m", "m=0.5,2.0", adapt=EVENTS),
    "rigid": Shape("rigid", "Rigid", ("T", "u", "y"), RIGID, "T", "T=0.2,2.0", adapt=RIGID,
                   refused=("episode_other_step", [], ("dt = 0.01 ", "dt = 0.015 "))),
    "discard": Shape("discard", "Discard", ("a", "limit", "x"), DISCARD, "a", "a=-1.0,1.0", adapt=DISCARD_ADAPT,
                     refused=("episode_discarded", ["--set", "a=1.2"], None)),
    "chatty": Shape("chatty", "Chatty", ("log_every", "P", "T"), CHATTY, "k", "k=1.0,10.0", adapt=CHATTY),
    "fmi3grid": Shape("fmi3grid", "Fmi3Grid", ("table", "stages", "x"), FMI3GRID, "stages", "stages=1,4",
                      adapt=FMI3GRID),
}


@dataclasses.dataclass
class Outcome:
    argv: list
    returncode: int | None = None
    stdout: str = ""
    stderr: str = ""
    seconds: float = 0.0

    def __str__(self):
        return (f"$ codesign {' '.join(map(str, self.argv))}\nexit {self.returncode} after {self.seconds:.1f} s\n"
                f"--- stdout\n{self.stdout[-3000:]}\n--- stderr\n{self.stderr[-3000:]}")


def jobs_of(name, shape, folder):
    """{command: (argv, the commands it waits for)} of one shape, its scenarios written into folder."""
    fmu = build(shape.variant)
    folder.mkdir()
    scenario = folder / f"{name}.toml"
    scenario.write_text(shape.scenario.format(fmu=fmu, interface=shape.interface))
    adapt = scenario
    if shape.adapt not in (None, shape.scenario):
        adapt = folder / f"{name}_adapt.toml"
        adapt.write_text(shape.adapt.format(fmu=fmu, interface=shape.interface))
    run = folder / "run"
    jobs = {   # the study first: resume, the exports and the report wait for it
        "run": (["run", scenario, "--out", run, "--workers", 1, "-q"], ()),
        "resume": (["resume", run, "--workers", 1, "-q"], ("run",)),
        "report": (["report", run, "-q"], ("resume",)),
        **{f"export_{fmt}": (["export", run, "--format", fmt, "-o", folder / f"export{EXPORT_FILES[fmt]}"],
                             ("resume",)) for fmt in EXPORTS},
        "inspect": (["inspect", fmu], ()),
        "inspect_json": (["inspect", fmu, "--json"], ()),
        "episode": (["episode", scenario, "--out", folder / "episode"], ()),
        "sweep": (["sweep", scenario, "--grid", shape.grid, "--workers", 1, "--out", folder / "sweep", "-q"], ()),
        "adapt": (["adapt", adapt, "--workers", 1, "--out", folder / "adapt"], ()),
    }
    if shape.refused:
        command, extra, change = shape.refused
        refused = folder / f"{command}.toml"
        refused.write_text(scenario.read_text().replace(*change) if change else scenario.read_text())
        jobs[command] = (["episode", refused, "--out", folder / command, *extra], ())
    return jobs


def run_jobs(jobs, folder, limit):
    """Runs {key: (argv, after)} as codesign subprocesses, at most limit at a time, each once the
    jobs it waits for have ended; {key: Outcome}.  A job still running at the deadline is killed,
    one not started by then is not started (returncode None: the test says so)."""
    waiting, running, done = dict(jobs), {}, {}
    deadline = time.monotonic() + TIMEOUT
    while waiting or running:
        late = time.monotonic() > deadline
        for key in [k for k, (_, after) in waiting.items() if all(a in done for a in after)]:
            if late:
                done[key] = Outcome(waiting.pop(key)[0], stderr=f"not started within the suite's {TIMEOUT} s")
                continue
            if len(running) >= limit:
                break
            argv, _ = waiting.pop(key)
            out, err = (folder / f"{'-'.join(key)}.{s}" for s in ("out", "err"))
            running[key] = (forkrun.start(argv, out, err), out, err, time.monotonic(), argv)
        time.sleep(0.05)
        for key, (proc, out, err, started, argv) in list(running.items()):
            if proc.poll() is None and not late:
                continue
            timed_out = proc.returncode is None
            if timed_out:
                proc.kill()
                proc.wait()
            done[key] = Outcome(argv, None if timed_out else proc.returncode, out.read_text(),
                                err.read_text() + (f"\nkilled after the suite's {TIMEOUT} s" if timed_out else ""),
                                time.monotonic() - started)
            del running[key]
    return done


@pytest.fixture(scope="module")
def outcomes(request, tmp_path_factory):
    """Every command of every shape that the session's selected tests ask for: {(shape, command): Outcome}."""
    wanted = {item.callspec.params["shape"] for item in request.session.items
              if item.module is request.module and "shape" in getattr(getattr(item, "callspec", None), "params", {})}
    root = tmp_path_factory.mktemp("conformance")
    jobs = {}
    for name in sorted(wanted or SHAPES):
        for command, (argv, after) in jobs_of(name, SHAPES[name], root / name).items():
            jobs[(name, command)] = (argv, tuple((name, a) for a in after))
    results = run_jobs(jobs, root, limit=max(2, os.cpu_count() or 2) + 1)
    (root / "seconds.txt").write_text("".join(f"{o.seconds:6.1f} s  exit {o.returncode}  {' '.join(k)}\n"
                                              for k, o in sorted(results.items(), key=lambda kv: -kv[1].seconds)))
    return {key: (outcome, root / key[0]) for key, outcome in results.items()}


def outcome_of(outcomes, shape, command):
    outcome, folder = outcomes[(shape, command)]
    assert "Traceback" not in outcome.stderr, outcome
    return outcome, folder


def refusal_line(outcome):
    """The one line a command that refused wrote (warnings aside)."""
    lines = [line for line in outcome.stderr.splitlines()
             if line.strip() and ": warning: " not in line and not line.startswith("WARNING ")]
    assert outcome.returncode not in (0, None) and len(lines) == 1, outcome
    assert lines[0].startswith(f"codesign {outcome.argv[0]}: "), outcome
    return lines[0]


def succeeded(outcomes, shape, command):
    outcome, folder = outcome_of(outcomes, shape, command)
    assert outcome.returncode == 0, outcome
    return outcome, folder


# -- the commands on each shape -------------------------------------------------------------------------------

@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("shape", SHAPES)
def test_every_command_exits_0_or_refuses_in_one_line(outcomes, shape, command):
    outcome, _ = outcome_of(outcomes, shape, command)
    if outcome.returncode != 0:
        refusal_line(outcome)


@pytest.mark.parametrize("shape", SHAPES)
def test_inspect_names_the_model_its_interfaces_and_variables(outcomes, shape):
    text, _ = succeeded(outcomes, shape, "inspect")
    assert SHAPES[shape].model in text.stdout
    listing, _ = succeeded(outcomes, shape, "inspect_json")
    names = json.dumps(json.loads(listing.stdout))
    for variable in SHAPES[shape].variables:
        assert f'"{variable}"' in names, (variable, listing.stdout[:2000])


@pytest.mark.parametrize("shape", SHAPES)
def test_episode_writes_its_trace_and_summary(outcomes, shape):
    outcome, folder = succeeded(outcomes, shape, "episode")
    summary = json.loads((folder / "episode" / "summary.json").read_text())
    assert summary["J"] is not None and summary["J"] >= 0, summary
    trace = (folder / "episode" / "trace.csv").read_text().splitlines()
    assert len(trace) > 10, trace[:3]
    assert f": {summary['J']:.6g}" in outcome.stdout, outcome    # the objective it computed, printed


@pytest.mark.parametrize("shape", SHAPES)
def test_sweep_tabulates_the_grid_and_picks_a_best_point(outcomes, shape):
    outcome, folder = succeeded(outcomes, shape, "sweep")
    rows = (folder / "sweep" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3, rows              # header and the two grid points
    assert "best: " in outcome.stdout, outcome


@pytest.mark.parametrize("shape", SHAPES)
def test_adapt_adapts_where_a_loop_drives_an_input_and_refuses_in_one_line_elsewhere(outcomes, shape):
    if SHAPES[shape].adapt is None:
        outcome, _ = outcome_of(outcomes, shape, "adapt")
        assert "[inner]" in refusal_line(outcome)
        return
    outcome, folder = succeeded(outcomes, shape, "adapt")
    (result,) = json.loads((folder / "adapt" / "adapt.json").read_text())
    assert result["result"]["J"] is not None and result["optimum"], result


@pytest.mark.parametrize("shape", SHAPES)
def test_run_finishes_a_tiny_study_inside_the_design_bounds(outcomes, shape):
    outcome, folder = succeeded(outcomes, shape, "run")
    result = json.loads((folder / "run" / "result.json").read_text())
    assert result["status"] == "done", result.get("status")
    assert 1 <= len(result["iterations"]) <= 2     # the outer loop may stop early (reduction, flatness)
    assert "best design:" in outcome.stdout, outcome
    design = SHAPES[shape].design
    lower, upper = tomllib.loads((folder / f"{shape}.toml").read_text())["design"][design]
    assert lower <= result["best"]["plant"][design] <= upper


@pytest.mark.parametrize("shape", SHAPES)
def test_resume_of_a_finished_study_reruns_nothing_and_keeps_its_result(outcomes, shape):
    ran, folder = succeeded(outcomes, shape, "run")
    resumed, _ = succeeded(outcomes, shape, "resume")

    def summary(outcome):   # the best design and the episode count ("9 episodes (9 ok, ...)")
        return [line for line in outcome.stdout.splitlines()
                if line.startswith("best design:") or " episodes (" in line]

    assert len(summary(ran)) == 2 and summary(resumed) == summary(ran), (ran, resumed)
    assert json.loads((folder / "run" / "result.json").read_text())["status"] == "done"


@pytest.mark.parametrize("fmt", EXPORTS)
@pytest.mark.parametrize("shape", SHAPES)
def test_export_writes_each_format(outcomes, shape, fmt):
    if shape == "fmi3grid" and fmt in ("ssv", "ssp"):
        # SSP 1.0 parameter sets bind scalar variables by name and have no array values: the fixed 2-D table
        # is refused in one line that names it and the formats that carry it
        outcome, _ = outcome_of(outcomes, shape, f"export_{fmt}")
        lines = outcome.stderr.strip().splitlines()
        assert outcome.returncode == 1 and len(lines) == 1, outcome
        assert "table[1,1]" in lines[0] and "has no array values" in lines[0] and "--format json" in lines[0]
        return
    outcome, folder = succeeded(outcomes, shape, f"export_{fmt}")
    path = folder / f"export{EXPORT_FILES[fmt]}"
    assert path.is_file() and path.stat().st_size > 0, outcome
    design = SHAPES[shape].design
    best = json.loads((folder / "run" / "result.json").read_text())["best"]["plant"][design]
    if fmt == "json":
        assert json.loads(path.read_text())["values"]["plant"][design] == pytest.approx(best)
    elif fmt == "csv":
        rows = {row.split(",")[0]: row.split(",") for row in path.read_text().splitlines()}
        assert float(rows[design][2]) == pytest.approx(best)
    elif fmt == "mat":
        from scipy.io import loadmat

        assert float(loadmat(path)["plant"][design][0, 0].squeeze()) == pytest.approx(best)
    elif fmt == "ssp":
        with zipfile.ZipFile(path) as zf:
            assert "SystemStructure.ssd" in zf.namelist()
            text = "".join(zf.read(n).decode(errors="replace") for n in zf.namelist() if n.endswith((".ssv", ".ssd")))
        assert f'name="{design}"' in text, text[:2000]
    elif fmt == "ssv":
        assert f'name="{design}"' in path.read_text()
    else:
        assert f"{design} = " in path.read_text()


@pytest.mark.parametrize("shape", SHAPES)
def test_report_writes_a_self_contained_page(outcomes, shape):
    outcome, folder = succeeded(outcomes, shape, "report")
    page = (folder / "run" / "report.html").read_text()
    assert "<html" in page and "Traceback" not in page
    assert "BAT flight controller only" not in page


# -- what each shape adds --------------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", ["events"])
def test_events_the_ball_hits_the_ground_and_bounces_in_the_episode(outcomes, shape):
    _, folder = succeeded(outcomes, shape, "episode")
    rows = (folder / "episode" / "trace.csv").read_text().splitlines()
    h = [float(row.split(",")[rows[0].split(",").index("h")]) for row in rows[1:]]
    low = min(range(len(h)), key=h.__getitem__)
    assert h[0] == pytest.approx(1.0) and h[low] < 0.05 and max(h[low:]) > h[low] + 0.05   # a bounce
    assert min(h) >= -1e-6                                           # the event indicator kept it above ground


@pytest.mark.parametrize("shape", ["discard"])
def test_discard_some_designs_fail_mid_run_and_the_study_goes_on(outcomes, shape):
    _, folder = succeeded(outcomes, shape, "run")
    result = json.loads((folder / "run" / "result.json").read_text())
    assert result["best"]["plant"]["a"] < 0.55
    sweep_md = (folder / "sweep" / "sweep.md").read_text()
    assert "1 failed" in sweep_md and "- failed at a = 1: " in sweep_md and "exceeds limit = 3" in sweep_md
    rows = (folder / "sweep" / "sweep.csv").read_text().splitlines()
    assert rows[2].startswith("1.0,failed,") and "exceeds limit = 3" in rows[2]   # a = 1 reaches |x| = 3 after ln 3 s


@pytest.mark.parametrize("shape", ["discard"])
def test_discard_a_design_that_fails_mid_run_is_one_line_with_the_fmus_reason(outcomes, shape):
    outcome, _ = outcome_of(outcomes, shape, "episode_discarded")
    line = refusal_line(outcome)
    assert "episode failed at t = " in line and "exceeds limit = 3" in line, line


@pytest.mark.parametrize("shape", ["rigid"])
def test_rigid_a_communication_step_other_than_its_own_is_refused_in_one_line(outcomes, shape):
    outcome, _ = outcome_of(outcomes, shape, "episode_other_step")
    line = refusal_line(outcome)
    assert "control.dt: 0.015 s: the FMU cannot vary its communication step" in line, line
    assert "declares a step of 0.01 s (DefaultExperiment stepSize)" in line, line


@pytest.mark.parametrize("shape", ["chatty"])
def test_chatty_the_fmus_messages_stay_in_the_plants_log_not_on_the_terminal(outcomes, shape):
    for command in ("episode", "run", "adapt", "report"):
        outcome, _ = succeeded(outcomes, shape, command)
        assert "logStep" not in outcome.stderr + outcome.stdout and "step 10: t = " not in outcome.stderr, outcome
