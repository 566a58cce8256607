"""``panther plan r1``: the MICP planner of Section 4.3 on a named terrain.

::

    panther plan r1 --terrain parkour --jumps 2 --formulation hull --solver auto \\
        --time-limit 120 --plot parkour.png --metrics parkour.json --execute
"""

from __future__ import annotations

import argparse
import dataclasses

from panther_drake import catalog
from panther_drake.cli.common import (
    add_output_options,
    add_plot_option,
    plot_path,
    positive_int,
    report,
)
from panther_drake.cli.plan import (
    EXIT_STATUS_HELP,
    add_clock_options,
    replan_lines,
    speed_lines,
    terrain_type,
)


def add_parser(plan_subparsers) -> None:
    """Adds ``r1`` to ``panther plan``."""
    p = plan_subparsers.add_parser("r1", help="MICP kinodynamic planner for R1 (Sec. 4.3)",
                                   epilog=EXIT_STATUS_HELP)
    p.add_argument("--terrain", default="parkour", type=terrain_type(catalog.MICP_TERRAINS),
                   help=f"one of {', '.join(catalog.MICP_TERRAINS)} or a terrain YAML file")
    p.add_argument("--jumps", type=positive_int, default=2, help="number of jumps (default 2)")
    p.add_argument("--formulation", choices=("bigm", "hull"), default="hull",
                   help="cell disjunction: thesis big-M or convex hull (default)")
    p.add_argument("--solver", choices=catalog.MIP_SOLVERS, default="auto")
    add_clock_options(p, 600.0)
    p.add_argument("--no-speed-replan", action="store_true",
                   help="keep the first plan when it is too fast for the motors (the thesis' "
                        "program; still checked: exit 1) instead of re-planning with the "
                        "speed limit in the program")
    p.add_argument("--cells", type=positive_int, default=None,
                   help="angular sectors of the C-space grid (N_d = 2 x this x rings)")
    p.add_argument("--rings", type=positive_int, default=None, help="radial rings of the grid")
    p.add_argument("--nodes", type=positive_int, default=None, help="nodes N_t per stance")
    p.add_argument("--polygon", type=int, default=12,
                   help="torque ellipses as inscribed polygons with this many sides (a MILP, "
                        "which auto sends to SCIP); 0 keeps the cones (default 12)")
    p.add_argument("--prioritize", action="store_true",
                   help="SCIP branches on footholds, then flight times, then cells (faster; "
                        "may pick another plan of equal objective)")
    p.add_argument("--incumbent", choices=("off", "relaxed_cells", "relaxation", "hybrid"),
                   default="off",
                   help="SCIP starts from a fix-and-solve incumbent (micp/r1_incumbent.py; "
                        "relaxed_cells halves the parkour's CPU time, default off)")
    p.add_argument("--flight-samples", type=int, default=None, metavar="N",
                   help="flight clearance: CoM and swing foot above the terrain at N "
                        "samples per flight and between them (default 9); 0: none, the "
                        "thesis' (4.19)")
    p.add_argument("--small", action="store_true",
                   help="test-size program: 6 cells, 4 nodes, Bezier order 3, T_air grid 0.1 s")
    add_plot_option(p, "terrain, CoM path, GRFs, torques")
    p.add_argument("--record", metavar="FILE.html",
                   help="Meshcat HTML recording: of the simulation with --execute, else of "
                        "the planned motion (kinematic playback)")
    p.add_argument("--execute", action="store_true", help="run the plan on the Drake plant")
    add_output_options(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    args.plot = plot_path(args)
    from panther_drake.planning.micp.cspace import CSpaceConfig
    from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
    from panther_drake.planning.terrains import micp_terrain

    terrain = micp_terrain(args.terrain)
    cs = CSpaceConfig()
    cs_changes = {k: v for k, v in (("n_angle", args.cells), ("n_radius", args.rings))
                  if v is not None}
    if cs_changes:
        cs = dataclasses.replace(cs, **cs_changes)
    if args.polygon != 0 and args.polygon < 3:
        raise ValueError(f"--polygon needs 0 or >= 3 sides, got {args.polygon}")
    extra = {"n_nodes": 4, "bezier_order": 3, "t_air_step": 0.1} if args.small else {}
    if args.small and not cs_changes:
        cs = dataclasses.replace(cs, n_angle=3, n_radius=1)
    if args.nodes:
        extra["n_nodes"] = args.nodes
    if args.flight_samples is not None:
        if args.flight_samples < 0:
            raise ValueError(f"--flight-samples must be >= 0, got {args.flight_samples}")
        extra["flight_samples"] = args.flight_samples
    cfg = R1PlanConfig(n_jumps=args.jumps, formulation=args.formulation, cspace=cs,
                       objective="goal_l1", torque_polygon=args.polygon or None,
                       incumbent=args.incumbent, **extra)
    plan, result = plan_r1(terrain, cfg, solver=args.solver, time_limit=args.time_limit,
                           prioritize=args.prioritize,
                           clock="wall" if args.wall_clock else "cpu",
                           speed_replan=not args.no_speed_replan)
    mip = result.mip
    cpu = f"{mip.cpu_s:.2f} s CPU, " if mip.cpu_s is not None else ""
    lines = [f"{terrain.name}: {args.jumps} jump(s), {args.formulation}, {mip.solver}: "
             f"{mip.status} in {cpu}{mip.time_s:.2f} s wall (limit {args.time_limit:g} s "
             f"{mip.clock}; objective {mip.objective}, gap {mip.gap}, "
             f"nodes {mip.nodes}; {result.program_stats['binaries']} binaries)"]
    ok = plan is not None
    metrics = {"terrain": terrain.name, "plan": result.report()}
    if result.first_solve is not None:
        lines += replan_lines(result.first_solve)
    if plan is None:
        if mip.status == "infeasible":
            lines.append(f"infeasible: {mip.certificate['method']}")
        else:
            lines.append(f"no plan: {mip.message}")
    else:
        v = result.verification
        lines.append(f"plan: footholds on {v['foothold_segments']}, max |tau| at nodes "
                     f"{v['max_abs_torque_nodes']:.2f} N m (limit {v['torque_limit']}), final "
                     f"CoM {[round(x, 3) for x in v['final_com']]} in goal: "
                     f"{v['final_in_goal']}")
        lines += speed_lines(v["joint_speed"], "plan (stances)")
        ok = v["joint_speed"]["within_speed_limit"]
        ex = None
        if args.execute:
            from panther_drake.sim.r1_execute import execute_plan
            ex = execute_plan(plan, terrain, cfg.params, record=args.record)
            metrics["execution"] = {k: v for k, v in ex.items()
                                    if k not in ("times", "com", "com_plan")}
            lines.append(f"execution: CoM RMS {ex['com_rms_deviation_m']:.3f} m, max "
                         f"{ex['com_max_deviation_m']:.3f} m, max |tau| "
                         f"{ex['max_abs_torque']:.2f} N m, stances {ex['stances_reached']}/"
                         f"{ex['n_stances']}, final CoM {[round(x, 3) for x in ex['final_com']]}"
                         f", reached goal: {ex['reached_goal']}")
            lines += speed_lines(ex, "execution")
            ok = ok and ex["reached_goal"] and ex["within_speed_limit"]
        if args.plot:
            from panther_drake.viz.planning_plots import plot_micp_plan
            plot_micp_plan(plan, terrain, cfg, args.plot, executed=ex)
        if args.record and not args.execute:
            from panther_drake.sim.r1_execute import record_plan_motion
            rec = record_plan_motion(plan, terrain, args.record, cfg.params)
            metrics["recording"] = rec
    written = plan is not None
    report(args, metrics, lines, {"plot": args.plot if written else None,
                                  "recording": args.record if written else None})
    # 1: proven infeasible, no plan in the time limit, a plan too fast for the motors, or an
    # execution that missed the goal or broke the speed limit
    return 0 if ok else 1
