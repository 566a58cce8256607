"""``panther bench hybrid``: the hybrid planner's benchmarks (Figs. 5.6 and 5.7).

- Fig. 5.6: ``runs`` seeded trials on each of the five terrains: success count,
  time split RRT / shortcut / TO (mean, std, median), tree size, jumps, TO^2 uses.
- Fig. 5.7: on the benchmark scenario (platforms h and 2h, gap w) the sweeps
  ``w = 0.4 m, h = 0.2..0.7 m`` and ``h = 0.5 m, w = 0.3..0.6 m`` for the hybrid
  planner and the quasi-static baseline (``sweep_runs`` seeds each, the thesis
  used 10), and the MICP planner with two jumps (:mod:`panther_drake.planning.micp`,
  one deterministic solve per point with a time limit) when ``micp=True``.

Every trial is a pure function of (terrain, seed) run through
:func:`panther_drake.parallel.run_tasks`; keep ``workers=1`` for timings that
are not disturbed by other processes.
"""

from __future__ import annotations

import platform
import time

import numpy as np

from panther_drake.parallel import run_tasks
from panther_drake.planning.hybrid.planner import HybridConfig, plan_hybrid
from panther_drake.planning.hybrid.quasi_static import QuasiStaticConfig, plan_quasi_static
from panther_drake.planning.hybrid.terrains import TERRAINS, benchmark_terrain, make_terrain

#: Fig. 5.7 (b): w fixed at 0.4 m, h from 0.2 to 0.7 m; (c): h = 0.5 m, w from 0.3 to 0.6 m.
SWEEP_H = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
SWEEP_W = (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)


def _trial(task) -> dict:
    """One planning run; ``task = (planner, terrain_name or (h, w), seed, max_time)``."""
    planner, where, seed, max_time = task
    terrain = benchmark_terrain(*where) if isinstance(where, tuple) else make_terrain(where)
    # CPU-time budgets: a loaded machine must not turn slow runs into failures.
    if planner == "hybrid":
        res = plan_hybrid(terrain, config=HybridConfig(max_time=max_time, budget_clock="cpu"),
                          seed=seed)
    else:
        res = plan_quasi_static(terrain, config=QuasiStaticConfig(max_time=max_time,
                                                                  budget_clock="cpu"), seed=seed)
    m = res.metrics()
    m["verified"] = bool(res.verification.get("ok", planner != "hybrid"))
    return m


def _micp_trial(task) -> dict:
    h, w, time_limit = task
    from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1

    t0 = time.perf_counter()
    try:
        plan, res = plan_r1(benchmark_terrain(h, w), R1PlanConfig(n_jumps=2),
                            time_limit=time_limit)
        ok = plan is not None and bool((res.verification or {}).get("ok", True))
        status = res.status
    except Exception as e:  # a failing back end is a failed trial, reported as such
        ok, status = False, f"error: {type(e).__name__}: {e}"
    return {"success": ok, "time_total_s": time.perf_counter() - t0, "status": status}


def _summary(trials: list[dict]) -> dict:
    ok = [t for t in trials if t["success"]]
    total = np.array([t["time_total_s"] for t in trials])
    out = {"trials": len(trials), "successes": len(ok),
           "time_median_s": float(np.median(total)), "time_mean_s": float(total.mean()),
           "time_std_s": float(total.std())}
    cpu = [t["cpu_time_s"] for t in trials if "cpu_time_s" in t]
    if cpu:  # CPU time of the planning process: comparable across machine loads
        out["cpu_time_median_s"] = float(np.median(cpu))
        out["cpu_time_mean_s"] = float(np.mean(cpu))
    for key in ("time_rrt_s", "time_shortcut_s", "time_to_s", "tree_nodes", "jumps",
                "path_jumps", "to2_uses", "to1_failures", "trims"):
        vals = [t[key] for t in trials if key in t]
        if vals:
            out[f"{key}_mean"] = float(np.mean(vals))
            out[f"{key}_std"] = float(np.std(vals))
    if ok and "time_shortcut_s" in ok[0]:
        gains = [t["path_jumps"] - t["jumps"] for t in ok]
        out["shortcut_removed_jumps_mean"] = float(np.mean(gains))
    if trials and "verified" in trials[0]:
        out["verified"] = int(sum(t["verified"] for t in trials))
    return out


def bench_hybrid(runs: int = 20, sweep_runs: int = 10, sweeps: bool = True, micp: bool = False,
                 max_time: float = 30.0, sweep_max_time: float = 10.0,
                 micp_time_limit: float = 120.0, workers: int = 1, seed: int = 0) -> dict:
    """Runs the Fig. 5.6 trials and (``sweeps``) the Fig. 5.7 sweeps; returns a JSON-able dict."""
    t0 = time.perf_counter()
    out: dict = {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
                 "python": platform.python_version(), "runs": runs}
    tasks = [("hybrid", name, seed + k, max_time) for name in TERRAINS for k in range(runs)]
    results = run_tasks(_trial, tasks, workers=workers, progress=True, desc="terrains")
    out["terrains"] = {name: _summary([r for t, r in zip(tasks, results, strict=True)
                                       if t[1] == name]) for name in TERRAINS}
    if sweeps:
        out["sweep_runs"] = sweep_runs
        for label, points in (("sweep_h_w0.4", [(h, 0.4) for h in SWEEP_H]),
                              ("sweep_w_h0.5", [(0.5, w) for w in SWEEP_W])):
            section: dict = {}
            for planner in ("hybrid", "quasi_static"):
                tasks = [(planner, p, seed + k, sweep_max_time) for p in points
                         for k in range(sweep_runs)]
                res = run_tasks(_trial, tasks, workers=workers, progress=True,
                                desc=f"{label} {planner}")
                section[planner] = [{"h": p[0], "w": p[1], **_summary(
                    [r for t, r in zip(tasks, res, strict=True) if t[1] == p])} for p in points]
            if micp:
                res = run_tasks(_micp_trial, [(h, w, micp_time_limit) for h, w in points],
                                workers=workers, progress=True, desc=f"{label} micp")
                section["micp"] = [{"h": p[0], "w": p[1], **r}
                                   for p, r in zip(points, res, strict=True)]
            out[label] = section
    out["wall_time_s"] = time.perf_counter() - t0
    return out


__all__ = ["SWEEP_H", "SWEEP_W", "bench_hybrid", "make_terrain"]
