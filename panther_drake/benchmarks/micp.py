"""``panther bench micp``: MIQCP (4.19) solve times per terrain x formulation x solver."""

from __future__ import annotations

import platform

import numpy as np

from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
from panther_drake.planning.micp.terrains import get_terrain
from panther_drake.planning.solvers import available_solvers

#: Problem sizes: "small" is the test-suite size (6 cells, 4 nodes, Bezier order 3, T_air
#: grid 0.1 s); "full" the default R1PlanConfig (24 cells as Fig. 4.2, 5 nodes, order 4).
SIZES = {
    "small": dict(n_nodes=4, bezier_order=3, t_air_step=0.1,
                  cspace=CSpaceConfig(n_angle=3, n_radius=1)),
    "full": {},
}
CASES = (("step_up", 1), ("gap", 1), ("parkour", 2), ("parkour", 1))


def bench_micp(runs: int = 1, size: str = "small", time_limit: float = 120.0,
               solvers: tuple[str, ...] | None = None) -> dict:
    """Solves every case with both formulations and each usable solver (``runs`` times,
    median time).  Each entry: status, objective, gap, nodes, time (s), binaries."""
    if size not in SIZES:
        raise ValueError(f"size must be one of {', '.join(SIZES)}, got {size!r}")
    avail = available_solvers()
    names = solvers or tuple(s for s in ("bnb", "scip", "mosek", "gurobi") if avail[s])
    table = []
    for terrain_name, jumps in CASES:
        terrain = get_terrain(terrain_name)
        for form in ("bigm", "hull"):
            cfg = R1PlanConfig(n_jumps=jumps, formulation=form, objective="goal_l1",
                               **SIZES[size])
            for solver in names:
                times, last = [], None
                for _ in range(max(1, runs)):
                    _, res = plan_r1(terrain, cfg, solver=solver, time_limit=time_limit)
                    times.append(res.mip.time_s)
                    last = res
                table.append({"terrain": terrain_name, "jumps": jumps, "formulation": form,
                              "solver": solver, "status": last.mip.status,
                              "objective": last.mip.objective, "gap": last.mip.gap,
                              "nodes": last.mip.nodes, "time_s": float(np.median(times)),
                              "binaries": last.program_stats["binaries"]})
    return {"size": size, "time_limit_s": time_limit, "results": table,
            "machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
