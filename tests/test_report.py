"""Figures and the HTML report of a study (codesign.rundir, codesign.replay, codesign.figures, codesign.report,
`codesign report`), and progress on a terminal and off it.

The session's stored quick study (scenarios/quick.toml, about a minute on two
cores; tests/conftest.py) is read, and a shorter one of a plant that is not
the BAT (the test oscillator under the generic controller, a few seconds) is
made for the module; the figures their stores cannot give (2D inner loops, 1D
and 3D design spaces) are drawn from synthetic data.
"""
import base64
import html
import io
import json
import logging
import math
import pathlib
import re
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli

REPO = pathlib.Path(__file__).resolve().parent.parent
QUICK = REPO / "scenarios" / "quick.toml"
VENDOR = REPO / "scenarios" / "vendor_oscillator.toml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes):
    """(width, height) from the IHDR chunk of PNG bytes; AssertionError if not a PNG."""
    assert data[:8] == PNG_SIGNATURE, "not a PNG (signature)"
    assert data[12:16] == b"IHDR", "not a PNG (no IHDR chunk first)"
    return struct.unpack(">II", data[16:24])


def assert_sensible_png(path_or_bytes, min_size=(500, 300), max_size=(3000, 3000)):
    data = path_or_bytes if isinstance(path_or_bytes, bytes) else pathlib.Path(path_or_bytes).read_bytes()
    w, h = png_size(data)
    assert min_size[0] <= w <= max_size[0] and min_size[1] <= h <= max_size[1], (w, h)
    assert len(data) > 10_000, len(data)  # a drawn figure, not an empty canvas
    assert data[-12:-8] == b"\x00\x00\x00\x00" and data[-8:-4] == b"IEND", "truncated PNG"
    return w, h


@pytest.fixture(scope="module")
def run_dir(quick_study):
    """The session's finished quick study (2 iterations of 4, confirmation, Table 16), run by the CLI."""
    return quick_study.out


@pytest.fixture(scope="module")
def report(run_dir):
    """`codesign report RUN_DIR`: (path, stdout, stderr)."""
    proc = run_cli("report", str(run_dir), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run_dir / "report.html", proc.stdout, proc.stderr


# ---------------------------------------------------------------- figures from the store

def test_report_command_writes_every_figure_of_the_run_as_a_png(report, run_dir):
    path, stdout, stderr = report
    assert stdout.strip().splitlines()[-1] == str(path) and path.is_file()
    pngs = {p.stem: p for p in (run_dir / "figures").glob("*.png")}
    expected = {"response_surface", "inner_exploration", "inner_surfaces", "rgp_vs_rgpc",
                "table16_quality_of_flight", "table16_flight_paths", "table16_attitude", "pareto"}
    assert expected <= set(pngs), sorted(pngs)
    for p in pngs.values():
        assert_sensible_png(p)
    assert "rerunning the confirm episode" in stderr


def _loaded(run_dir):
    """The run directory as codesign.rundir reads it (its store closed again)."""
    from codesign.rundir import load_run

    run = load_run(run_dir)
    run.close()
    return run


def test_reruns_reproduce_the_stored_episodes(run_dir):
    from codesign import replay

    run = _loaded(run_dir)
    assert run.can_rerun, run.notes
    trace = replay.trace_inner(run)
    assert trace.role == "confirm" and trace.reproduced, (trace.J, trace.stored_J)
    assert trace.names == ("theta_sp",) and trace.units == ("deg",)
    assert trace.p.shape == (trace.t.size, 1) and trace.J_inst.size == trace.t.size
    assert np.all((trace.p >= trace.lower - 1e-9) & (trace.p <= trace.upper + 1e-9))  # typed: degrees
    assert trace.snapshots and trace.snapshots[-1][0] == pytest.approx(trace.t[-1])
    best = run.result["best"]  # the converged controller (the study may have kept the nominal one instead)
    assert trace.best[0] == pytest.approx(best.get("adapted_controller", best["controller"])["theta_sp"])
    cases = replay.trace_comparison(run)
    assert [c.case for c in cases] == [row["case"] for row in run.result["table16"]]
    assert all(c.reproduced for c in cases), [(c.J, c.stored_J) for c in cases]


def test_a_study_that_kept_its_best_batch_design_has_that_episode_rerun_not_the_confirmation(run_dir, tmp_path):
    """result.json of a study that kept a batch design (design_source "observed", study.py): the inner-loop
    and trace figures rerun the best batch episode, which reproduces its stored J."""
    from codesign import replay

    kept = tmp_path / "kept"
    shutil.copytree(run_dir, kept)
    result = json.loads((kept / "result.json").read_text())
    result["best"]["design_source"] = "observed"
    (kept / "result.json").write_text(json.dumps(result))
    run = _loaded(kept)
    assert replay.kept_batch_design(run) and not replay.kept_batch_design(_loaded(run_dir))
    batch = [r for r in run.episodes_of("batch") if r.ok]
    best = min(batch, key=lambda r: r.J)  # the quick study minimises
    assert replay.inner_record(run) == best
    trace = replay.trace_inner(run)
    assert trace.role == "batch" and trace.reproduced and trace.stored_J == best.J
    case = replay.confirmation_trace(run, trace)
    assert case.case == "batch episode kept (adaptive)" and case.stored_J == best.J


def test_replayed_outer_loop_matches_the_stored_iterations(run_dir):
    from codesign import replay

    run = _loaded(run_dir)
    its = replay.replay_outer(run)
    assert [it.iteration for it in its] == [row["iteration"] for row in run.rows]
    for it, row in zip(its, run.rows):
        assert it.predicted_J == pytest.approx(row["predicted_J"], rel=1e-9)
        assert it.reduced_percent == pytest.approx(row["reduced_percent"])
        assert 100 * (1 - it.mask.mean()) == pytest.approx(row["reduced_percent"])
        assert len(it.ok_points) == row["episodes_ok"] and len(it.failed_points) == row["episodes_failed"]
    assert not any("replayed" in n for n in run.notes)


def test_case_series_of_power_factor_and_lateral_velocity(run_dir, tmp_path):
    from codesign import figures, replay

    run = _loaded(run_dir)
    cases = replay.trace_comparison(run)
    for signal in ("power_factor", "v", "J_inst"):
        fig = figures.plot_case_series(cases, signal)
        fig.savefig(tmp_path / f"{signal}.png", dpi=figures.FIGURE_DPI)
        assert_sensible_png(tmp_path / f"{signal}.png")


# ---------------------------------------------------------------- figures from synthetic data

def _inner_trace(d=2, kind="rgp"):
    from codesign.replay import InnerTrace

    n = 11
    axes = [np.linspace(5.0, 25.0, n), np.linspace(3.0, 15.0, n)][:d]
    mesh = np.meshgrid(*axes, indexing="ij")
    basis = np.stack([m.ravel() for m in mesh], axis=1)
    t = np.arange(30.0, 330.0, 0.5)
    p = np.column_stack([15 + 10 * np.sin(t / 40), 9 + 6 * np.cos(t / 55)][:d])
    truth = 1.4 - ((basis - basis.mean(0)) ** 2 / (basis.std(0) ** 2)).sum(1) * 0.1
    snapshots = []
    for k, ts in enumerate(np.linspace(40, 320, 15)):
        mask = truth >= truth.max() - 0.6 * (1 - k / 15)
        snapshots.append((float(ts), truth * (k + 1) / 15 + 1.0 * (1 - (k + 1) / 15), np.full(basis.shape[0], 1e-3),
                          mask))
    trace_t = np.arange(0.0, 450.0, 0.1)
    cols = [np.interp(trace_t, t, p[:, i]) for i in range(d)]
    names = ("a_sq", "T_sq")[:d]
    factors = np.array([math.pi / 180, 1.0])[:d]
    trace = np.column_stack([trace_t] + [c * f for c, f in zip(cols, factors)])
    return InnerTrace(role="confirm", design={"x_cm": 0.45, "net_buoyancy": 0.2}, kind=kind, names=names,
                      units=("deg", "s")[:d], factors=factors, lower=np.array([5.0, 3.0])[:d],
                      upper=np.array([25.0, 15.0])[:d], t=t, p=p, J_inst=1.2 + 0.1 * np.sin(t),
                      snapshots=snapshots, basis=basis, points_per_dim=np.array([n] * d), t_c=320.0, converged=True,
                      best=basis[int(np.argmax(truth))], trace_names=("time", *names), trace=trace,
                      window=(320.0, 440.0), warmup=30.0, J=1.45, stored_J=1.45, sense="max", settings={})


@pytest.mark.parametrize("d", [1, 2])
def test_inner_figures_from_a_synthetic_trace(tmp_path, d):
    from codesign import figures

    trace = _inner_trace(d)
    for name, fig in [("exploration", figures.plot_inner_exploration(trace)),
                      ("surfaces", figures.plot_inner_surfaces(trace))]:
        fig.savefig(tmp_path / f"{name}.png", dpi=figures.FIGURE_DPI)
        assert_sensible_png(tmp_path / f"{name}.png")
    assert len(figures.choose_times(trace)) == 4 and figures.choose_times(trace)[-1] == len(trace.snapshots) - 1


def test_fig17_is_for_a_one_parameter_inner_loop():
    from codesign import figures

    with pytest.raises(figures.FigureError, match="one-parameter"):
        figures.plot_rgp_comparison(_inner_trace(2))


def _outer_iterations(d, n_iter=2):
    from codesign.replay import OuterIteration
    from codesign.outer import CandidateSet

    names = ("x_cm", "K_A", "net_buoyancy")[:d]
    cs = CandidateSet(names, [0.42, 0.4, 0.1][:d], [0.5, 1.2, 0.3][:d], [21, 15, 9][:d])
    U = cs.unit
    mean = 1.0 + ((U - 0.3) ** 2).sum(1)
    its = []
    for k in range(n_iter):
        mask = mean <= mean.max() - (k + 1) * 0.2 * (mean.max() - mean.min())
        best = cs.points[int(np.argmin(mean))]
        its.append(OuterIteration(iteration=k + 1, candidates=cs, mean=mean, var=np.full(mean.size, 1e-3),
                                  mask=mask, best=best, predicted_J=float(mean.min()), predicted_sd=0.03,
                                  reduced_percent=100 * (1 - mask.mean()), ok_points=cs.points[[0, 5, 17]],
                                  ok_J=mean[[0, 5, 17]], failed_points=cs.points[[-1]],
                                  earlier_points=cs.points[[7]] if k else cs.points[[]],
                                  next_batch=cs.points[[9, 19]]))
    return its


@pytest.mark.parametrize("d", [1, 3])
def test_response_surface_in_one_and_three_dimensions(tmp_path, d):
    from codesign import figures
    from codesign.scenario import load_scenario

    scenario = load_scenario(QUICK)
    names = ("x_cm", "K_A", "net_buoyancy")[:d]
    scenario.design = type(scenario.design)(names, ("plant",) * d, (0.42, 0.4, 0.1)[:d], (0.5, 1.2, 0.3)[:d],
                                            (("1", 1.0),) * d)
    fig = figures.plot_response_surfaces(_outer_iterations(d), scenario)
    if d == 3:
        assert "slice through the final perceived optimum at net_buoyancy" in fig._suptitle.get_text()
    fig.savefig(tmp_path / "surface.png", dpi=figures.FIGURE_DPI)
    assert_sensible_png(tmp_path / "surface.png")


def test_pareto_fronts_from_bench_output(tmp_path):
    from codesign import figures

    title, fronts, ylabel = figures.read_pareto(REPO / "docs" / "studies" / "d_pareto")
    assert any(label.startswith("extremum seeking") for label in fronts)
    assert any(label.startswith("RGP-C") for label in fronts)
    assert "eq 22" in ylabel and all(len(rows) >= 2 for rows in fronts.values())
    fig = figures.plot_pareto(title, fronts, ylabel)
    fig.savefig(tmp_path / "pareto.png", dpi=figures.FIGURE_DPI)
    assert_sensible_png(tmp_path / "pareto.png")


# ---------------------------------------------------------------- the HTML report

def test_report_is_self_contained(report, run_dir):
    path, _, _ = report
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//|file:)""", text), "a network or file reference"
    assert "<link" not in text and "@import" not in text
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == len(list((run_dir / "figures").glob("*.png"))) >= 7
    for data in images:
        assert_sensible_png(base64.b64decode(data))
    result = json.loads((run_dir / "result.json").read_text())
    scenario_text = QUICK.read_text()
    assert "[outer]" in scenario_text and "strategy = &quot;gp_bo&quot;" in text  # the scenario, escaped
    for row in result["iterations"]:
        assert f"<td>{row['reduced_percent']:.2f}</td>" in text
    for row in result["table16"]:
        assert row["case"] in text
    # the best row is marked, and a report whose best row is not the optimal system says why
    top = min((r for r in result["table16"] if r["J"] is not None), key=lambda r: r["J"])  # J is minimised
    assert re.search(r'<tr class="best"><td class="l">([^<]+)</td>', text).group(1) == top["case"]
    note = re.search(r'<p class="note" id="table16-note">([^<]+)</p>', text)
    assert (note is not None) == (top["case"] != "optimal system")
    if note is not None:  # the study's own reason, from its warnings
        assert any(html.escape(w) in note.group(1) for w in result.get("warnings", ()) if "Table 16" in w)
    for caption in ("Fig 30", "Fig 16", "Fig 17", "Fig 21", "Fig 19", "Fig 24", "Fig 18"):
        assert caption in text, caption


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed (the README test command installs it)")
    return exe


def test_report_opens_in_headless_chromium_without_console_errors(report, run_dir, tmp_path):
    exe = _chromium()
    path, _, _ = report
    proc = subprocess.run([exe, "--headless", "--disable-gpu", "--no-sandbox", "--no-first-run",
                           f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
                           "--virtual-time-budget=5000", "--dump-dom", path.resolve().as_uri()],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console  # the report's own check logs a figure that did not decode
    dom = proc.stdout
    table = re.search(r'<table id="final-design">(.*?)</table>', dom, re.S)
    assert table, dom[:2000]
    best = json.loads((run_dir / "result.json").read_text())["best"]
    for name, value in {**best["plant"], **best["controller"]}.items():
        assert f"<code>{name}</code>" in table.group(1)
        assert f"<td>{value:.5g}</td>" in table.group(1), (name, value)
    assert dom.count("<figure") >= 7


def test_report_screenshot_renders(report, tmp_path):
    exe = _chromium()
    path, _, _ = report
    shot = tmp_path / "report.png"
    proc = subprocess.run([exe, "--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars",
                           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2400",
                           f"--screenshot={shot}", path.resolve().as_uri()], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    assert png_size(shot.read_bytes()) == (1280, 2400)


def test_report_of_an_unfinished_study_without_reruns(run_dir, tmp_path, monkeypatch):
    """A study stopped after its first iteration: no result.json yet; --no-rerun draws from the store only;
    --open hands the file to the system browser."""
    from codesign import report as report_module
    from codesign.store import Store

    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(run_dir / "study.sqlite", partial / "study.sqlite")
    store = Store(partial)
    store._db.execute("DELETE FROM iterations WHERE iteration > 1")
    store._db.execute("DELETE FROM episodes WHERE iteration != 0")
    store._db.execute("DELETE FROM batches WHERE iteration > 1")
    store.close()
    opened = []
    monkeypatch.setattr("webbrowser.open", lambda uri, *a, **k: opened.append(uri) or True)
    path = report_module.write_report(partial, rerun=False, open_browser=True)
    text = path.read_text()
    assert opened == [path.resolve().as_uri()]
    assert 'id="final-design"' in text and "has not finished" in text
    assert "--no-rerun" in text  # the note says why the trace figures are missing
    assert (partial / "figures" / "response_surface.png").is_file()
    assert not (partial / "figures" / "inner_exploration.png").exists()


def test_report_of_a_directory_without_a_study(tmp_path):
    proc = run_cli("report", str(tmp_path), timeout=60)
    assert proc.returncode == 1 and "no study here" in proc.stderr


# ---------------------------------------------------------------- a plant that is not the BAT

#: scenarios/vendor_oscillator.toml made short: one iteration of two designs, episodes of a minute at most, the
#: FMU's (faster) co-simulation interface
SHORT_VENDOR = {"eval_seconds = 31.4159": "eval_seconds = 6.28319", "warmup = 10.0": "warmup = 5.0",
                "min_time = 40.0": "min_time = 10.0", "duration = 300.0": "duration = 60.0",
                "batch_size = 4": "batch_size = 2", "iterations = 2": "iterations = 1",
                'interface = "model_exchange"': "", 'integrator = "cvode"': ""}


@pytest.fixture(scope="module")
def vendor_report(tmp_path_factory):
    """A finished short study of the test oscillator under the generic controller with an RGP-C inner loop, and
    its report: (run dir, report.html text)."""
    sys.path.insert(0, str(REPO / "tests" / "fmus"))
    from build import build

    from codesign.report import write_report

    text = VENDOR.read_text()
    for old, new in SHORT_VENDOR.items():
        assert old in text, old
        text = text.replace(old, new)
    folder = tmp_path_factory.mktemp("vendor")
    scenario = folder / "oscillator.toml"
    scenario.write_text(text)
    out = folder / "run"
    proc = run_cli("run", str(scenario), "--fmu",
                   str(build("oscillator")), "--out", str(out), "--workers", "1", timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, write_report(out).read_text()


@pytest.mark.slow
def test_the_report_of_a_generic_study_has_its_traces_and_inner_loop_figures(vendor_report):
    run_dir, text = vendor_report
    pngs = {p.stem for p in (run_dir / "figures").glob("*.png")}
    assert {"response_surface", "inner_exploration", "inner_surfaces", "trace"} <= pngs, sorted(pngs)
    assert not {p for p in pngs if p.startswith("table16_")}  # the BAT's flight figures
    for stem in pngs:
        assert_sensible_png(run_dir / "figures" / f"{stem}.png")
    for key in ("trace", "inner_exploration", "inner_surfaces"):
        assert f'id="fig-{key}"' in text, key
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == len(pngs)
    assert "Plant inputs and outputs against time" in text
    assert "J_inst = position ** 2 + 0.05 * force ** 2" in text  # the expression's integrand, not eq 21 or 23
    # nothing of the BAT outside the scenario as run (whose comments may name it)
    shown = re.sub(r"<img [^>]*>", "", text.split('<section id="scenario">')[0])
    for bat in ("BAT", "flight", "flown", "power factor", "quality of flight", "attitude", "eq 21", "eq 22", "eq 23",
                "eq 24"):
        assert bat not in shown, bat


@pytest.mark.slow
def test_generic_reruns_trace_every_plant_input_and_output(vendor_report):
    from codesign import figures, replay

    run_dir, _ = vendor_report
    run = _loaded(run_dir)
    inner = replay.trace_inner(run)
    assert inner.reproduced and inner.names == ("kp_x",)
    assert inner.objective == "expression" and inner.integrand
    confirmation = replay.confirmation_trace(run, inner)
    again = replay.confirmation_trace(run)  # rerun without the inner trace: the same episode
    assert again.reproduced and again.J == confirmation.J
    assert again.window == pytest.approx(confirmation.window)
    cases = replay.trace_comparison(run)
    assert [c.case for c in cases] == [row["case"] for row in run.result["table16"]]
    for c in [confirmation, again, *cases]:
        assert c.reproduced, (c.case, c.J, c.stored_J)
        assert c.inputs == ("force", "F_dist") and c.outputs == ("position",)
        assert c.signal_units == {"force": "N", "F_dist": "N", "position": "m"}
        assert c.weights == ()
        t = c.column("time")
        assert t[0] == 0.0 and c.window[0] < c.window[1] <= t[-1] + 1e-9
        # the disturbance is the driven expression 0.5 sin(t) (the last sample holds the last step's inputs)
        assert np.allclose(c.column("F_dist")[:-1], 0.5 * np.sin(t[:-1]), atol=1e-12)
    fig = figures.plot_traces(cases, confirmation)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == 2 * 3  # confirmation | Table 16, one row per signal
    assert [ax.get_ylabel() for ax in fig.axes[::2]] == ["input\nforce (N)", "input\nF_dist (N)",
                                                         "output\nposition (m)"]
    with pytest.raises(figures.FigureError, match="no traced episode"):
        figures.plot_traces([])


# ---------------------------------------------------------------- progress

def test_study_progress_off_a_terminal_is_plain_lines(quick_study):
    stderr = quick_study.proc.stderr
    assert "\x1b" not in stderr and "\r" not in stderr
    assert re.search(r"^iteration 1: best x_cm = [\d.]+, K_A = [\d.]+; theta_sp = [\d.]+; J\^ = ", stderr, re.M)
    assert re.search(r"^13/13 episodes(, \d+ failed)?, best J [\d.]+, p\* x_cm = [\d.]+, K_A = ",
                     stderr, re.M), stderr


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _record(J, slot=0, design=(0.45, 0.8)):
    from codesign.store import EpisodeRecord

    return EpisodeRecord("batch", 0, slot, list(design), "ok" if J is not None else "failed", J, reason="slack")


def test_progress_on_a_terminal_fits_the_width_and_survives_log_records(monkeypatch):
    from codesign.progress import Progress
    from codesign.scenario import DesignSpace

    monkeypatch.setenv("COLUMNS", "60")
    stream = _Terminal()
    handler = logging.StreamHandler(stream)
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        design = DesignSpace(("x_cm", "K_A"), ("plant", "plant"), (0.42, 0.4), (0.5, 1.2), (("1", 1.0),) * 2)
        progress = Progress(stream=stream, sense="min", design=design)
        progress.start(total=4)
        progress.episode_done(_record(1.3))
        logging.getLogger("codesign.test").warning("a log record while the bar is shown")
        progress.episode_done(_record(1.1, 1, (0.43, 0.6)))
        progress.iteration_done({"best_design": {"x_cm": 0.43, "K_A": 0.6}}, "iteration 1: best x_cm = 0.43")
        progress.finish()
        assert handler.stream is stream  # given back
    finally:
        root.removeHandler(handler)
    out = stream.getvalue()
    # every redraw starts by clearing the line; the log record stands on a line of its own
    assert "\r\x1b[Ka log record while the bar is shown\n[" in out
    assert "\r\x1b[Kiteration 1: best x_cm = 0.43\n" in out
    for chunk in out.split("\r\x1b[K"):
        for line in chunk.split("\n"):
            assert len(line) <= 59, line  # never wraps on a 60-column terminal
    assert "best J 1.1" in out and out.endswith("\n")
    wide = Progress(stream=_Terminal(), sense="min", design=design)
    monkeypatch.setenv("COLUMNS", "200")
    wide.start(total=2)
    wide.episode_done(_record(1.2, 0, (0.44, 0.7)))
    assert "best J 1.2 at x_cm = 0.44, K_A = 0.7" in wide.stream.getvalue()


def test_progress_quiet_writes_nothing():
    from codesign.progress import Progress

    stream = _Terminal()
    progress = Progress(enabled=False, stream=stream)
    progress.start(total=2)
    progress.episode_done(_record(1.0))
    progress.iteration_done({}, "iteration 1")
    progress.finish()
    assert stream.getvalue() == ""
