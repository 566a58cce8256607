"""``panther bench micp``: MIQCP (4.19) solve times per terrain x formulation x solver, and
R2's MICP (4.31) on its three experiments of Section 4.4.5 (``r2``).

Each back end gets the program form it is good at: Drake's branch and bound (``bnb``,
Clarabel relaxations) the thesis' MIQCP with torque ellipses as Lorentz cones; SCIP
(``scip``) the MILP with the ellipses replaced by inscribed 12-gons (conservative, the
CLI default); Mosek/Gurobi, when licensed, the cone form.  SCIP's time limit is in CPU
seconds (``timing/clocktype = 1``) so that a loaded machine does not cut it short; each
entry reports both the wall-clock and the CPU time of the solve.

The problem size is ``size`` (``"small"`` by default, the test-suite size; ``"full"`` is
Fig. 4.2's 24 cells), or the environment variable ``PANTHER_MICP_SIZE`` when ``size`` is
None (``panther bench micp`` passes only ``--runs``).

R2 (``r2_cases``): the full programs of Section 4.4.5 (cells 21/10/10, the platform jumps in
double stance, the parkour in all three regions), hull formulation, on SCIP (CPU-second
limit, branching priorities as ``panther plan r2``) and HiGHS (wall-clock limit), each
beside the thesis' Gurobi time (Section 4.4.5: 0.84 s forward, 5.94 s backward, 27 s the
parkour; :data:`R2_THESIS_S`).  The FWP cells are computed once and cached before timing.
"""

from __future__ import annotations

import os
import platform

import numpy as np

from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
from panther_drake.planning.solvers import ScipOptions, available_solvers
from panther_drake.planning.terrains import micp_terrain

#: Problem sizes: "small" is the test-suite size (6 cells, 4 nodes, Bezier order 3, T_air
#: grid 0.1 s); "full" the default R1PlanConfig (24 cells as Fig. 4.2, 5 nodes, order 4).
SIZES = {
    "small": dict(n_nodes=4, bezier_order=3, t_air_step=0.1,
                  cspace=CSpaceConfig(n_angle=3, n_radius=1)),
    "full": {},
}
CASES = (("step_up", 1), ("gap", 1), ("parkour", 2), ("parkour", 1))
#: R2's cases: terrain, jumps, regions.  The one-jump parkour is the infeasibility proof.
R2_CASES = (("platform-forward", 1, "ds"), ("platform-backward", 1, "ds"),
            ("parkour", 2, "all"), ("parkour", 1, "all"))
#: The thesis' solve times with Gurobi (s), Section 4.4.5 (text beside Table 4.2 and
#: Fig. 4.11); no time is given for the one-jump parkour.
R2_THESIS_S = {("platform-forward", 1): 0.84, ("platform-backward", 1): 5.94,
               ("parkour", 2): 27.0}
#: R1 cases with and without the fix-and-solve incumbent (:mod:`..planning.micp.r1_incumbent`):
#: terrain, jumps, the motors' speed limit in the program; always at the full size (the
#: parkour is infeasible at the test size), SCIP, hull, 12-gons.
INCUMBENT_CASES = (("parkour", 2, False), ("parkour", 2, True))
#: Torque-constraint form per back end: None keeps the cones, an int is a polygon.
POLYGON = {"bnb": None, "scip": 12, "mosek": None, "gurobi": None}


def bench_micp(runs: int = 1, size: str | None = None, time_limit: float = 120.0,
               solvers: tuple[str, ...] | None = None,
               cases: tuple[tuple[str, int], ...] = CASES,
               formulations: tuple[str, ...] = ("bigm", "hull"),
               r2_cases: tuple[tuple[str, int, str], ...] = R2_CASES,
               r2_solvers: tuple[str, ...] = ("scip", "highs"),
               r2_incumbent: bool = True,
               incumbent_cases: tuple[tuple[str, int, bool], ...] = INCUMBENT_CASES,
               incumbent: str = "relaxed_cells") -> dict:
    """Solves every case with each formulation and each usable solver (``runs`` times,
    median times).  Each entry: status, objective, gap, nodes, wall and CPU time (s),
    binaries, torque form, and the footholds' segments of the plan.  ``r2``: the same per
    R2 case and solver (of ``r2_solvers`` that are usable), with the thesis' time; with
    ``r2_incumbent`` also the fix-and-solve incumbent alone (``solver`` ``"incumbent"``)
    and SCIP started from it (``"scip+incumbent"``), :mod:`~panther_drake.planning.micp.
    incumbent`.  ``incumbent``: per ``incumbent_cases`` entry, R1 with SCIP without and
    with the ``incumbent`` start (:attr:`~..planning.micp.r1.R1PlanConfig.incumbent`; its
    CPU time counts).

    Raises:
        ValueError: unknown size.
    """
    size = size or os.environ.get("PANTHER_MICP_SIZE", "small")
    if size not in SIZES:
        raise ValueError(f"size must be one of {', '.join(SIZES)}, got {size!r}")
    avail = available_solvers()
    names = solvers or tuple(s for s in ("bnb", "scip", "mosek", "gurobi") if avail[s])
    table = []
    for terrain_name, jumps in cases:
        terrain = micp_terrain(terrain_name)
        for form in formulations:
            for solver in names:
                cfg = R1PlanConfig(n_jumps=jumps, formulation=form, objective="goal_l1",
                                   torque_polygon=POLYGON.get(solver), **SIZES[size])
                scip = ScipOptions(params={"timing/clocktype": 1}) if solver == "scip" \
                    else None
                walls, cpus, last = [], [], None
                for _ in range(max(1, runs)):
                    _, res = plan_r1(terrain, cfg, solver=solver, time_limit=time_limit,
                                     scip=scip, speed_replan=False)  # the thesis' program
                    walls.append(res.mip.time_s)
                    cpus.append(res.mip.cpu_s if res.mip.cpu_s is not None else np.nan)
                    last = res
                ver = last.verification or {}
                table.append({"terrain": terrain_name, "jumps": jumps, "formulation": form,
                              "solver": solver, "torque": "cone" if cfg.torque_polygon is None
                              else f"{cfg.torque_polygon}-gon",
                              "status": last.mip.status,
                              "objective": last.mip.objective, "gap": last.mip.gap,
                              "nodes": last.mip.nodes, "time_s": float(np.median(walls)),
                              "cpu_s": float(np.median(cpus)),
                              "binaries": last.program_stats["binaries"],
                              "segments": ver.get("foothold_segments")})
    return {"size": size, "time_limit_s": time_limit, "results": table,
            "r2": _bench_r2(runs, time_limit, r2_cases,
                            tuple(s for s in r2_solvers if avail.get(s))
                            + (("incumbent", "scip+incumbent") if r2_incumbent
                               and avail.get("scip") else ())),
            "incumbent": _bench_incumbent(time_limit, incumbent_cases, incumbent)
            if avail["scip"] else [],
            "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "load_average": list(os.getloadavg())}


def _bench_incumbent(time_limit: float, cases, source: str) -> list[dict]:
    rows = []
    for terrain_name, jumps, speed in cases:
        terrain = micp_terrain(terrain_name)
        for inc in ("off", source):
            cfg = R1PlanConfig(n_jumps=jumps, formulation="hull", objective="goal_l1",
                               torque_polygon=12, joint_speed_limit=speed, incumbent=inc)
            _, res = plan_r1(terrain, cfg, solver="scip", time_limit=time_limit,
                             scip=ScipOptions(params={"timing/clocktype": 1}),
                             speed_replan=False)
            found = res.program_stats.get("incumbent", {})
            rows.append({"terrain": terrain_name, "jumps": jumps, "speed_limit": speed,
                         "incumbent": inc, "status": res.mip.status,
                         "objective": res.mip.objective, "nodes": res.mip.nodes,
                         "mip_cpu_s": res.mip.cpu_s,
                         "incumbent_cpu_s": found.get("cpu_s", 0.0),
                         "incumbent_stage": found.get("stage"),
                         "incumbent_objective": found.get("objective"),
                         "cpu_s": (res.mip.cpu_s or 0.0) + found.get("cpu_s", 0.0)})
    return rows


def _bench_r2(runs: int, time_limit: float, cases, solvers: tuple[str, ...]) -> list[dict]:
    from panther_drake.planning.micp import fwp
    from panther_drake.planning.micp.incumbent import plan_r2_warm
    from panther_drake.planning.micp.r2 import R2PlanConfig, plan_r2
    from panther_drake.planning.terrains import r2_terrain

    rows = []
    if not cases or not solvers:
        return rows
    polys = fwp.cell_polytopes()  # the default cells (cached), outside the timing
    for terrain_name, jumps, regions in cases:
        terrain = r2_terrain(terrain_name)
        cfg = R2PlanConfig(n_jumps=jumps, formulation="hull", objective="goal_l1",
                           regions=("ds",) if regions == "ds" else ("ds", "fs", "bs"))
        for solver in solvers:
            scip = ScipOptions(params={"timing/clocktype": 1}) if solver == "scip" else None
            walls, cpus, last = [], [], None
            for _ in range(max(1, runs)):
                if solver in ("incumbent", "scip+incumbent"):
                    _, res = plan_r2_warm(terrain, cfg, time_limit=time_limit,
                                          solve=solver != "incumbent", polys=polys)
                else:
                    _, res = plan_r2(terrain, cfg, solver=solver, time_limit=time_limit,
                                     scip=scip, prioritize=solver == "scip", polys=polys)
                walls.append(res.mip.time_s)
                cpus.append(res.mip.cpu_s if res.mip.cpu_s is not None else np.nan)
                last = res
            ver = last.verification or {}
            rows.append({"terrain": terrain_name, "jumps": jumps, "regions": regions,
                         "solver": solver, "status": last.mip.status,
                         "objective": last.mip.objective, "gap": last.mip.gap,
                         "nodes": last.mip.nodes, "time_s": float(np.median(walls)),
                         "cpu_s": float(np.median(cpus)),
                         "thesis_gurobi_s": R2_THESIS_S.get((terrain_name, jumps)),
                         "binaries": last.program_stats["binaries"],
                         "segments": ver.get("foothold_segments")})
    return rows
