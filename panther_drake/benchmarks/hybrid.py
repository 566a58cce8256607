"""``panther bench hybrid``: the hybrid planner's benchmarks (Figs. 5.6 and 5.7).

- Fig. 5.6: ``runs`` seeded trials on each of the five terrains: success count,
  time split RRT / shortcut / TO (mean, std, median), tree size, jumps, TO^2 uses.
- Fig. 5.7: on the benchmark scenario (platforms h and 2h, gap w) the sweeps
  ``w = 0.4 m, h = 0.2..0.7 m`` and ``h = 0.5 m, w = 0.3..0.6 m`` for the hybrid
  planner and the quasi-static baseline (``sweep_runs`` seeds each, the thesis
  used 10), and the MICP planner with two jumps (:mod:`panther_drake.planning.micp`,
  :data:`MICP_CONFIG`, SCIP, one deterministic solve per point under a CPU-time
  limit; a time-out is a failure at that budget) when ``micp=True``.

``python -m panther_drake.benchmarks.hybrid --sweeps-only --plot sweeps.png`` runs the
sweeps alone and draws Fig. 5.7 (b)-(c) (:func:`panther_drake.viz.planning_plots.
plot_sweeps`); :func:`sweep_table` formats them as Markdown.

Every trial is a pure function of (terrain, seed) run through
:func:`panther_drake.parallel.run_tasks`; keep ``workers=1`` for timings that
are not disturbed by other processes.
"""

from __future__ import annotations

import functools
import os
import platform
import time
from dataclasses import replace

import numpy as np

from panther_drake.parallel import run_tasks
from panther_drake.planning.hybrid.planner import HybridConfig, plan_hybrid
from panther_drake.planning.hybrid.quasi_static import QuasiStaticConfig, plan_quasi_static
from panther_drake.planning.terrains import HYBRID_TERRAINS, benchmark_terrain, hybrid_terrain
from panther_drake.viz.planning_plots import SWEEP_LABELS, plot_sweeps

#: Fig. 5.7 (b): w fixed at 0.4 m, h from 0.2 to 0.7 m; (c): h = 0.5 m, w from 0.3 to 0.6 m.
SWEEP_H = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
SWEEP_W = (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)


#: Planners of the sweeps: the hybrid planner, the quasi-static baseline with the robot's
#: true from-rest set R(rest) and with the thesis' v_max envelope (both with TO^1).
SWEEP_PLANNERS = ("hybrid", "quasi_static", "quasi_static_envelope")


@functools.cache
def _sweep_map(path: str | None):
    """The reachability map of a trial (None: the shipped one), loaded once per (worker)
    process: the file does not change during a benchmark and a map is immutable."""
    if path is None:
        return None
    from panther_drake.planning.hybrid.reachability import ReachabilityMap

    return ReachabilityMap.load(path)


def _trial(task) -> dict:
    """One planning run; ``task = (planner, terrain_name or (h, w), seed, max_time)`` or
    ``(..., map_path, joint_speed_limit)``: another map (None: the shipped one) and
    whether the planners' TO^1 enforces the joint speed limit (a study of Section 5.4.3,
    whose (5.1) has none; default True)."""
    planner, where, seed, max_time = task[:4]
    map_path = task[4] if len(task) > 4 else None
    speed_limit = task[5] if len(task) > 5 else True
    rmap = _sweep_map(map_path)
    terrain = benchmark_terrain(*where) if isinstance(where, tuple) else hybrid_terrain(where)
    to = replace(HybridConfig().to, joint_speed_limit=bool(speed_limit))
    # CPU-time budgets: a loaded machine must not turn slow runs into failures.
    if planner == "hybrid":
        res = plan_hybrid(terrain, rmap, config=HybridConfig(
            max_time=max_time, budget_clock="cpu", to=to), seed=seed)
    elif planner in ("quasi_static", "quasi_static_envelope"):
        control = "rest" if planner == "quasi_static" else "envelope"
        res = plan_quasi_static(terrain, rmap, config=QuasiStaticConfig(
            max_time=max_time, budget_clock="cpu", control_set=control, to=to), seed=seed)
    else:
        raise ValueError(f"unknown planner {planner!r}")
    m = res.metrics()
    # The hybrid plan is re-verified (verify_plan); the quasi-static stances are
    # certified one by one by TO^1 and its dense check.
    m["verified"] = bool(res.verification.get("ok", False) if planner == "hybrid"
                         else res.success)
    return m


def micp_config():
    """The MICP (4.19) set-up of the Fig. 5.7 comparison: two jumps, hull formulation,
    a feasibility objective, and a problem sized for a 2-jump scene (chosen): 6 C-space
    cells (3 angles x 1 radius instead of Fig. 4.2(b)'s 24), 4 nodes per stance, GRF
    Bezier order 3, T_air grid 0.1 s, torque ellipses replaced by inscribed octagons
    (conservative, a MILP); the full-size program's solve times are in
    benchmarks/README.md (``micp``)."""
    from panther_drake.planning.micp.cspace import CSpaceConfig
    from panther_drake.planning.micp.r1 import R1PlanConfig

    return R1PlanConfig(n_jumps=2, formulation="hull", objective="feasibility",
                        torque_polygon=8, n_nodes=4, bezier_order=3, t_air_step=0.1,
                        cspace=CSpaceConfig(n_angle=3, n_radius=1))


def _micp_trial(task) -> dict:
    """One MICP solve on the Fig. 5.7 scene; ``task = (h, w, time_limit)``, the limit in
    CPU seconds of SCIP (``timing/clocktype = 1``: a loaded machine does not shrink it)."""
    h, w, time_limit = task
    from panther_drake.planning import solvers
    from panther_drake.planning.micp.r1 import plan_r1

    t0, c0 = time.perf_counter(), time.process_time()
    out: dict = {}
    try:
        plan, res = plan_r1(benchmark_terrain(h, w), micp_config(), solver="scip",
                            time_limit=time_limit, speed_replan=False,  # (4.19) as written
                            scip=solvers.ScipOptions(params={"timing/clocktype": 1}))
        ver = res.verification or {}
        # Success: an incumbent (optimal or feasible) whose final CoM is in the goal; the
        # torque limits are those of the (conservative) octagons at the nodes.
        ok = plan is not None and bool(ver.get("final_in_goal", False))
        status = res.status
        out = {"nodes": res.mip.nodes, "binaries": res.program_stats.get("binaries"),
               "max_abs_torque_nodes": ver.get("max_abs_torque_nodes"),
               "max_abs_torque_dense": ver.get("max_abs_torque_dense")}
    except Exception as e:  # a failing back end is a failed trial, reported as such
        ok, status = False, f"error: {type(e).__name__}: {e}"
    return {"success": ok, "status": status, "time_total_s": time.perf_counter() - t0,
            "cpu_time_s": time.process_time() - c0, **out}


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
        out["cpu_time_std_s"] = float(np.std(cpu))
    cpu_ok = [t["cpu_time_s"] for t in ok if "cpu_time_s" in t]
    if cpu_ok:  # successful runs only (Fig. 5.7's curves)
        out["cpu_time_ok_median_s"] = float(np.median(cpu_ok))
        out["cpu_time_ok_mean_s"] = float(np.mean(cpu_ok))
        out["cpu_time_ok_std_s"] = float(np.std(cpu_ok))
        out["cpu_time_ok_min_s"] = float(np.min(cpu_ok))
        out["cpu_time_ok_max_s"] = float(np.max(cpu_ok))
    for key in ("cpu_rrt_s", "cpu_shortcut_s", "cpu_to_s", "cpu_to_workers_s"):
        vals = [t[key] for t in trials if key in t]
        if vals:
            out[f"{key}_mean"] = float(np.mean(vals))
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


def _sweep_points() -> dict[str, list[tuple[float, float]]]:
    return {"sweep_h_w0.4": [(h, 0.4) for h in SWEEP_H],
            "sweep_w_h0.5": [(0.5, w) for w in SWEEP_W]}


def run_sweeps(points: dict[str, list[tuple[float, float]]] | None = None,
               runs: dict[str, int] | None = None, micp: bool = True,
               max_time: float = 10.0, micp_time_limit: float = 60.0, workers: int = 1,
               seed: int = 0, progress: bool | None = None, map_path: str | None = None,
               joint_speed_limit: bool = True) -> dict:
    """The Fig. 5.7 sweeps: per point (h, w) and planner the success count and the
    time (wall and CPU; mean/std/median over all trials, failures at their budget).

    ``runs``: seeds per planner (default 10 hybrid, 5 for each quasi-static variant; 0
    skips a planner); ``max_time``: CPU budget of one sampling planner run (s);
    ``micp``: one SCIP solve per point under ``micp_time_limit`` CPU seconds;
    ``map_path``: another reachability map (None: the shipped one) and
    ``joint_speed_limit``: whether the sampling planners' TO^1 enforces it (a study; the
    MICP is unaffected).
    """
    points = points or _sweep_points()
    runs = {"hybrid": 10, "quasi_static": 5, "quasi_static_envelope": 5, **(runs or {})}
    out: dict = {"runs": runs, "max_time_s": max_time, "map": map_path or "shipped",
                 "joint_speed_limit": joint_speed_limit}
    for label, pts in points.items():
        section: dict = {}
        for planner in SWEEP_PLANNERS:
            n = runs.get(planner, 0)
            if n <= 0:
                continue
            tasks = [(planner, p, seed + k, max_time, map_path, joint_speed_limit)
                     for p in pts for k in range(n)]
            res = run_tasks(_trial, tasks, workers=workers, progress=progress,
                            desc=f"{label} {planner}")
            section[planner] = [{"h": p[0], "w": p[1], **_summary(
                [r for t, r in zip(tasks, res, strict=True) if t[1] == p])} for p in pts]
        if micp:
            res = run_tasks(_micp_trial, [(h, w, micp_time_limit) for h, w in pts],
                            workers=workers, progress=progress, desc=f"{label} micp")
            section["micp"] = [{"h": p[0], "w": p[1], **r}
                               for p, r in zip(pts, res, strict=True)]
        out[label] = section
    if micp:
        out["micp_time_limit_s"] = micp_time_limit
    return out


def bench_hybrid(runs: int = 20, sweep_runs: int = 10, sweeps: bool = True, micp: bool = True,
                 max_time: float = 30.0, sweep_max_time: float = 10.0,
                 micp_time_limit: float = 60.0, workers: int = 1, seed: int = 0) -> dict:
    """Runs the Fig. 5.6 trials and (``sweeps``) the Fig. 5.7 sweeps; returns a JSON-able dict.

    ``sweep_runs`` seeds for the hybrid planner per sweep point, half as many for each
    quasi-static variant."""
    t0 = time.perf_counter()
    out: dict = {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
                 "python": platform.python_version(), "runs": runs,
                 "load_average": list(os.getloadavg())}
    tasks = [("hybrid", name, seed + k, max_time) for name in HYBRID_TERRAINS
             for k in range(runs)]
    results = run_tasks(_trial, tasks, workers=workers, progress=None, desc="terrains")
    out["terrains"] = {name: _summary([r for t, r in zip(tasks, results, strict=True)
                                       if t[1] == name]) for name in HYBRID_TERRAINS}
    if sweeps:
        qs = max(1, sweep_runs // 2)
        out["sweeps"] = run_sweeps(runs={"hybrid": sweep_runs, "quasi_static": qs,
                                         "quasi_static_envelope": qs},
                                   micp=micp, max_time=sweep_max_time,
                                   micp_time_limit=micp_time_limit, workers=workers, seed=seed)
    out["load_average_end"] = list(os.getloadavg())
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def sweep_table(sweeps: dict) -> str:
    """The sweeps as a Markdown table: per point and planner ``successes/trials`` and the
    median CPU time (s) of the successful trials."""
    lines = []
    for label in ("sweep_h_w0.4", "sweep_w_h0.5"):
        sec = sweeps.get(label)
        if not sec:
            continue
        planners = [p for p in (*SWEEP_PLANNERS, "micp") if p in sec]
        var = "h" if label.startswith("sweep_h") else "w"
        lines.append(f"| {var} (m) | " + " | ".join(SWEEP_LABELS[p] for p in planners) + " |")
        lines.append("| --- " * (len(planners) + 1) + "|")
        for k, row in enumerate(sec[planners[0]]):
            cells = [f"{row[var]:g}"]
            for p in planners:
                e = sec[p][k]
                if p == "micp":
                    cpu = e.get("cpu_time_s", e["time_total_s"])
                    cells.append(f"{e['status']} {cpu:.1f} s" if e["success"]
                                 else f"fail ({e['status']}, {cpu:.1f} s)")
                else:
                    t = e.get("cpu_time_ok_median_s")
                    cells.append(f"{e['successes']}/{e['trials']}"
                                 + (f", {t:.2f} s" if t is not None else ""))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m panther_drake.benchmarks.hybrid``: the benchmark with more knobs than
    ``panther bench hybrid`` (sweeps only, plot, seeds, workers)."""
    import argparse
    import json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps-only", action="store_true")
    ap.add_argument("--runs", type=int, default=20, help="seeds per terrain (Fig. 5.6)")
    ap.add_argument("--sweep-runs", type=int, default=10, help="hybrid seeds per point")
    ap.add_argument("--qs-runs", type=int, default=5, help="quasi-static seeds per point")
    ap.add_argument("--no-micp", action="store_true")
    ap.add_argument("--micp-time-limit", type=float, default=60.0)
    ap.add_argument("--max-time", type=float, default=10.0, help="CPU budget per sweep run")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--plot", metavar="FILE.png")
    ap.add_argument("--map", metavar="FILE.npz", help="sweeps: another reachability map")
    ap.add_argument("--no-joint-speed-limit", action="store_true",
                    help="sweeps: TO^1 without the joint speed limit (a study; (5.1) has none)")
    a = ap.parse_args(argv)
    if not a.sweeps_only and (a.map or a.no_joint_speed_limit):
        raise ValueError("--map and --no-joint-speed-limit apply to --sweeps-only")
    if a.sweeps_only:
        res = {"load_average": list(os.getloadavg())}
        res["sweeps"] = run_sweeps(runs={"hybrid": a.sweep_runs, "quasi_static": a.qs_runs,
                                         "quasi_static_envelope": a.qs_runs},
                                   micp=not a.no_micp, max_time=a.max_time,
                                   micp_time_limit=a.micp_time_limit, workers=a.workers,
                                   map_path=a.map, joint_speed_limit=not a.no_joint_speed_limit)
        res["load_average_end"] = list(os.getloadavg())
    else:
        res = bench_hybrid(runs=a.runs, sweep_runs=a.sweep_runs, micp=not a.no_micp,
                           sweep_max_time=a.max_time, micp_time_limit=a.micp_time_limit,
                           workers=a.workers)
    text = json.dumps(res, indent=1, default=float)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    if a.plot and "sweeps" in res:
        plot_sweeps(res["sweeps"], a.plot)
    if "sweeps" in res:
        print(sweep_table(res["sweeps"]))
    return 0


__all__ = ["SWEEP_H", "SWEEP_PLANNERS", "SWEEP_W", "bench_hybrid", "micp_config", "run_sweeps",
           "sweep_table"]

if __name__ == "__main__":
    raise SystemExit(main())
