"""codesign sweep over a parameter the scenario's inner loop adapts; the
failed points of its report."""
import math

from codesign.episode import EpisodeResult
from codesign.sweep import GridAxis, failure_lines, run_sweep


def test_a_sweep_over_an_adapted_parameter_flies_each_value_fixed():
    axes = [GridAxis("theta_sp", (8.0, 14.0))]
    rows = run_sweep("quick", axes, assignments=["duration=60.0"])
    assert all(result.ok and not result.controller for _, result in rows)  # no adapter: no converged controller
    (_, low), (_, high) = rows
    # fixed pitch set-points: the episodes differ (an adapted one would end at the same optimum from both)
    assert not math.isclose(low.J, high.J, rel_tol=1e-3)


def test_a_sweep_report_lists_the_first_failed_points_and_counts_the_rest():
    rows = [({"x": float(k)}, EpisodeResult.failed(f"slack at {k}", 1.0) if k % 3 else EpisodeResult.succeeded(1.0, 2.0, 0.1))
            for k in range(30)]  # 20 failed
    lines = failure_lines(rows, limit=12)
    assert lines[:2] == ["- failed at x = 1: slack at 1", "- failed at x = 2: slack at 2"]
    assert len(lines) == 13 and lines[-1].startswith("- and 8 more failed points")
    assert failure_lines(rows[:3]) == ["- failed at x = 1: slack at 1", "- failed at x = 2: slack at 2"]
