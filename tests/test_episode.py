"""Closed-loop episodes on the BAT FMU, scenario validation and the episode
and sweep commands."""
import json
import math
import pathlib

import numpy as np
import pytest

from codesign.episode import run_episode_on
from conftest import run_cli
from codesign.scenario import ScenarioError, load_scenario

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"


def episode(scenario, *assignments, mode=None, trace_every=0):
    sc = load_scenario(scenario, mode=mode, assignments=assignments)
    config = sc.episode_config()
    config.trace_every = trace_every
    return run_episode_on(sc.fmu_path(), config), config


def trace_column(result, name):
    return np.array([row[result.trace_names.index(name)] for row in result.trace])


def test_stationary_flight_with_the_perturbation_stays_bounded_for_120_s():
    result, _ = episode(SCENARIOS / "stationary.toml", "duration=120", trace_every=4)
    assert result.ok and math.isfinite(result.J) and result.J > 0
    phi, psi, zenith, z = (trace_column(result, n) for n in ("phi", "psi", "Phi", "z"))
    late = slice(len(phi) // 4, None)
    assert np.abs(np.degrees(phi[late])).max() < 5 and np.abs(np.degrees(psi[late])).max() < 5
    assert 5 < np.degrees(zenith[late]).min() and np.degrees(zenith[late]).max() < 30
    assert np.abs(z[late] - 0.45).max() < 0.05
    assert np.ptp(trace_column(result, "Theta")[late]) > 1e-3  # the perturbation does excite it


def test_square_wave_crosswind_at_a_good_point_beats_1_2_in_a_short_run():
    result, _ = episode(SCENARIOS / "squarewave.toml", "a_sq=25", "T_sq=5", "duration=60", "window_start=20")
    assert result.ok and result.J > 1.2
    assert result.J == pytest.approx(result.means["power_factor_mean"])


@pytest.mark.slow
def test_an_unstable_corner_is_a_reported_failure_not_a_crash_or_nan(tmp_path):
    corner = ["x_cm=0.42", "net_buoyancy=0.05", "a_sq=25", "T_sq=15"]
    result, _ = episode(SCENARIOS / "squarewave.toml", *corner)
    assert result.status == "failed" and result.J is None and result.means.get("power_factor_mean") is None
    assert "twist" in result.reason and 0 < result.failure_time < 90
    proc = run_cli("episode", str(SCENARIOS / "squarewave.toml"),
                   *sum((["--set", c] for c in corner), []), "--out", str(tmp_path))
    assert proc.returncode == 1
    assert len(proc.stderr.strip().splitlines()) == 1 and "twist" in proc.stderr and "Traceback" not in proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())  # strict JSON: no NaN
    assert summary["status"] == "failed" and summary["J"] is None


def test_a_positive_sideslip_set_point_drives_the_body_along_its_tack():
    """Eq 91's beta_sp > 0 is the sideslip that keeps the apparent flow on the
    side the body moves away from (section 2.3.2.1): with the roll command off
    (k_cw = 0) and steady flow, the rudder alone holds beta = -beta_sp on the
    first tack (towards +y), and the hull's side force carries the body to +y."""
    result, _ = episode(SCENARIOS / "crosswind.toml", "k_cw=0", "v_cw_sp=0", "amplitude_scale=0", "Theta_lim=20",
                        "beta_bar_sp=10", "duration=20", "window_start=10", trace_every=4)
    assert result.ok
    late = trace_column(result, "time") >= 10
    beta, theta, y = (trace_column(result, n)[late] for n in ("beta", "Theta", "y"))
    assert np.degrees(beta).max() < -0.5                                        # the nose leads the motion
    assert np.degrees(theta).min() > 5 and y.min() > 0.01                       # carried along the tack
    assert np.degrees(theta).max() < 20                                         # without reaching the limit


def test_mirrored_square_waves_give_mirrored_lateral_motion():
    runs = []
    for sign in (1, -1):
        sc = load_scenario(SCENARIOS / "squarewave.toml", assignments=["amplitude_scale=0", "duration=30",
                                                                  "window_start=10"])
        config = sc.episode_config()
        config.controller["a_sq"] *= sign
        config.trace_every = 2
        runs.append(run_episode_on(sc.fmu_path(), config))
    a, b = runs
    assert a.ok and b.ok and a.J == pytest.approx(b.J, rel=1e-6)
    for name, sign in (("y", -1), ("v", -1), ("phi", -1), ("Theta", -1), ("x", 1), ("z", 1)):
        np.testing.assert_allclose(trace_column(a, name), sign * trace_column(b, name), atol=1e-7)
    assert np.ptp(trace_column(a, "y")) > 0.05


def test_episode_command_writes_trace_and_summary(tmp_path):
    """A short episode as asked for (`--duration 20`: the default window scales to it), its trace and summary."""
    proc = run_cli("episode", "--mode", "crosswind",
                   "--set", "Theta_lim=12", "--duration", "20", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("status", "J", "power_factor_mean", "simulated_seconds", "wall_seconds"):
        assert key in summary
    assert summary["status"] == "ok" and summary["simulated_seconds"] == pytest.approx(20)
    assert math.isfinite(summary["J"])
    assert summary["parameters"]["controller"]["Theta_lim"] == pytest.approx(12)  # reported as typed, degrees
    header, *rows = (tmp_path / "trace.csv").read_text().splitlines()
    assert header.split(",")[:2] == ["time", "u_center"] and len(rows) > 100


@pytest.mark.parametrize("args, message", [
    (["--set", "theta_spp=5"], "unknown name 'theta_spp'; did you mean theta_sp"),
    (["--set", "theta_sp=80"], "theta_sp: 80 deg is outside [-30, 45] deg"),
    (["--set", "x_cm=1.5"], "x_cm: 1.5 is outside the FMU's declared range [0.01, 0.99]"),
    (["--set", "theta_sp=abc"], "'abc' is not a number"),
])
def test_episode_command_names_bad_input_in_one_line(tmp_path, args, message):
    proc = run_cli("episode", *args, "--out", str(tmp_path))
    assert proc.returncode == 1 and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("text, field, reason", [
    ("[plant]\nfmu = 'bundled:bat'\n[plant.parameters]\nK_A = 'big'\n", "plant.parameters.K_A", "expected a number"),
    ("[flight]\nmode = 'loop'\n", "flight.mode", "'loop' is not one of"),
    ("[controler]\ntheta_sp = 1\n", "controler", "did you mean controller"),
    ("[objective]\nkind = 'power'\n", "objective.kind", "not one of"),
    ("[objective]\nwindow_start = 100\n", "objective.window_start", "must lie inside the episode"),
    ("[episode]\ntrace_every = -1\n", "episode.trace_every", "whole number"),
    ("[plant]\nfmu = 'missing.fmu'\n", "plant.fmu", "FMU not found"),
    ("[controller\n", "", "not valid TOML"),
])
def test_scenario_mistakes_name_file_field_and_reason(tmp_path, text, field, reason):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.source == str(path) and err.field == field and reason in err.reason
    assert str(path) in str(err)


def test_bundled_scenarios_load_and_convert_degrees_once():
    for name in ("stationary", "squarewave", "crosswind"):
        sc = load_scenario(SCENARIOS / f"{name}.toml")
        assert sc.mode == ("stationary" if name == "stationary" else name)
    sc = load_scenario(SCENARIOS / "squarewave.toml", assignments=["a_sq=20", "theta_p0=-5"])
    assert sc.controller["a_sq"] == pytest.approx(math.radians(20))
    assert sc.plant["theta_p0"] == pytest.approx(math.radians(-5))
    assert sc.typed()["plant"]["theta_p0"] == pytest.approx(-5)


@pytest.mark.slow
def test_sweep_command_tabulates_a_grid(tmp_path):
    proc = run_cli("sweep", str(SCENARIOS / "stationary.toml"), "-q",
                   "--grid", "theta_sp=6,12", "--duration", "40", "--workers", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert rows[0].startswith("theta_sp,status,J") and len(rows) == 3
    assert "| theta_sp | J |" in (tmp_path / "sweep.md").read_text() and "best: theta_sp = " in proc.stdout


@pytest.mark.parametrize("inner, field, reason", [
    ("strategy = 'simplex'\n[inner.parameters]\ntheta_sp = [0, 20, 2]\n", "inner.strategy", "not one of"),
    ("strategy = 'rgp'\n[inner.parameters]\ntheta_sp = [20, 0, 2]\n", "inner.parameters.theta_sp", "must be below"),
    ("strategy = 'rgp'\n[inner.parameters]\ntheta_sp = [0, 20, 30]\n", "inner.parameters.theta_sp", "outside"),
    ("strategy = 'rgp'\n[inner.parameters]\nkp_phi = [0, 1, 0.2]\n", "inner.parameters.kp_phi", "cannot change"),
    ("strategy = 'rgp'\n[inner.parameters]\ntheta_sp = [0, 20, 2]\n[inner.settings]\ntau = -1\n",
     "inner.settings", "tau"),
    ("strategy = 'rgp'\n[inner.parameters]\ntheta_sp = [0, 20, 2]\n[inner.settings]\nlenght_scale = 0.2\n",
     "inner.settings", "lenght_scale: not a setting of rgp"),
    ("strategy = 'rgp'\n[inner.parameters]\ntheta_sp = [0, 20, 2]\n[inner.settings]\npoints_per_dim = 100000\n",
     "inner.settings", "points_per_dim"),
])
def test_bad_inner_loop_settings_are_named_before_anything_runs(tmp_path, inner, field, reason):
    path = tmp_path / "inner.toml"
    path.write_text("[inner]\n" + inner)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field and reason in info.value.reason


@pytest.mark.slow
def test_rgp_adaptation_from_two_starts_converges_near_the_brute_force_best(tmp_path):
    """Study (a) of docs/studies.md in miniature, by `codesign adapt` from 2 and
    18 deg at once: from 2 deg (the scenario's start) RGP-C reduces [0, 20] deg
    to an interval holding the brute-force best (11 deg, 1 deg sweep) and flat
    to 5 % (eq 84), then evaluates J there; from 18 deg it finds the same
    optimum to 10 % of the range; the table lists both starts."""
    scenario = SCENARIOS / "adapt_stationary.toml"
    proc = run_cli("adapt", str(scenario),
                   "--start", "theta_sp=2", "--start", "theta_sp=18", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| 2 ") or line.startswith("| 18 ")]
    assert len(rows) == 2
    optima = [float(r.split("|")[2]) for r in rows]
    assert abs(optima[0] - optima[1]) <= 2.0  # 10 % of the range
    data = json.loads((tmp_path / "adapt.json").read_text())
    assert [d["initial"]["theta_sp"] for d in data] == pytest.approx([2, 18])
    from_2 = data[0]["result"]
    assert from_2["status"] == "ok" and from_2["convergence_time"] is not None
    lo, hi = (math.degrees(from_2[k]["theta_sp"]) for k in ("reduced_lower", "reduced_upper"))
    assert lo <= 11.0 <= hi and hi - lo < 10
    assert from_2["flatness_reduced"] <= 0.05 < from_2["flatness_full"]
    assert 8 <= data[0]["optimum"]["theta_sp"] <= 14
    eval_seconds = load_scenario(scenario).adapter.eval_seconds
    assert from_2["simulated_seconds"] == pytest.approx(from_2["convergence_time"] + eval_seconds, abs=0.03)
    assert from_2["J"] < 3.2 and from_2["optimum_variance"] > 0


@pytest.mark.slow
def test_settle_moves_the_evaluation_window_after_convergence(bat_fmu):
    from dataclasses import replace

    from codesign.episode import run_episode_on

    config = load_scenario(SCENARIOS / "quick.toml").episode_config()
    config.adapter = replace(config.adapter, eval_seconds=10.0)  # where the window starts shows as well in 10 s
    plain = run_episode_on(bat_fmu, config)
    config.adapter = replace(config.adapter, settle=15.0)
    settled = run_episode_on(bat_fmu, config)
    assert plain.convergence_time == settled.convergence_time  # the adaptation itself is unchanged
    eval_seconds = config.adapter.eval_seconds
    assert plain.simulated_seconds == pytest.approx(plain.convergence_time + eval_seconds, abs=0.03)
    assert settled.simulated_seconds == pytest.approx(settled.convergence_time + 15.0 + eval_seconds, abs=0.03)
    assert settled.J != plain.J


def test_a_short_episode_scales_the_default_window_and_an_explicit_one_names_the_duration_it_needs(tmp_path):
    """The BAT's default window leaves out the 30 s start-up transient; a 20 s
    episode leaves out its first third instead.  A window the scenario sets
    is kept, and a duration too short for it is refused with the one that fits."""
    sc = load_scenario(None, assignments=["duration=20"])
    assert sc.window == pytest.approx((20 / 3, 20))
    assert load_scenario(None, assignments=["duration=120"]).window == (30.0, 120.0)
    path = tmp_path / "window.toml"
    path.write_text("[objective]\nwindow_start = 30\nwindow_end = 60\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, assignments=["duration=40"])
    assert info.value.field == "objective.window_start"
    assert "a duration of at least 60 s" in info.value.reason, str(info.value)
    # `codesign episode --duration 20`: test_episode_command_writes_trace_and_summary
