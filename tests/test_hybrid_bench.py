"""The Fig. 5.7 sweep code path of ``panther bench hybrid`` on one point, one seed (fast).

The full sweeps are a benchmark (benchmarks/README.md), not a test; this checks that the
sweep runs every sampling planner, that its numbers are the planners' own outcomes, and
that the table and the figure are produced.
"""

import numpy as np

from panther_drake.benchmarks.hybrid import run_sweeps, sweep_table
from panther_drake.planning.hybrid.quasi_static import v_max_from_map
from panther_drake.planning.hybrid.reachability import load_default_map
from panther_drake.planning.plan import GRAVITY
from panther_drake.viz.planning_plots import plot_sweeps


def test_one_point_sweep(tmp_path):
    points = {"sweep_h_w0.4": [(0.2, 0.4)], "sweep_w_h0.5": [(0.5, 0.45)]}
    res = run_sweeps(points, runs={"hybrid": 1, "quasi_static": 1, "quasi_static_envelope": 1},
                     micp=False, max_time=3.0, progress=False)
    low = res["sweep_h_w0.4"]
    # A 0.2 m / 0.4 m step pair is well within R1's reach: both planners that use the
    # robot's real (map) capability solve it, and their stances are certified.
    for planner in ("hybrid", "quasi_static"):
        row = low[planner][0]
        assert (row["h"], row["w"]) == (0.2, 0.4)
        assert row["trials"] == 1 and row["successes"] == 1 and row["verified"] == 1
        assert 0 < row["cpu_time_ok_median_s"] < 3.0
    # The thesis' envelope baseline can rise at most v_max^2 / (2 g) per jump from rest;
    # at h = 0.5 m that is not enough (plus the hip clearance), so it must fail within
    # its budget, while the hybrid planner solves the same scene.
    v_max = v_max_from_map(load_default_map())
    assert v_max**2 / (2 * GRAVITY) < 0.5 + 0.1
    high = res["sweep_w_h0.5"]
    assert high["quasi_static_envelope"][0]["successes"] == 0
    assert high["hybrid"][0]["successes"] == 1
    table = sweep_table(res)
    assert "| h (m) |" in table and "| w (m) |" in table and "1/1" in table
    png = plot_sweeps(res, str(tmp_path / "sweeps.png"))
    data = open(png, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert np.isfinite(low["hybrid"][0]["time_median_s"])
