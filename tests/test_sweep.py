"""codesign sweep over a parameter the scenario's inner loop adapts."""
import math

from codesign.sweep import GridAxis, run_sweep


def test_a_sweep_over_an_adapted_parameter_flies_each_value_fixed():
    axes = [GridAxis("theta_sp", (8.0, 14.0))]
    rows = run_sweep("quick", axes, assignments=["duration=60.0"])
    assert all(result.ok and not result.controller for _, result in rows)  # no adapter: no converged controller
    (_, low), (_, high) = rows
    # fixed pitch set-points: the episodes differ (an adapted one would end at the same optimum from both)
    assert not math.isclose(low.J, high.J, rel_tol=1e-3)
