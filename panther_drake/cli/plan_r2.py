"""``panther plan r2``: the MICP planner of Section 4.4 for the two-legged R2.

::

    panther plan r2 --terrain platform-forward --execute --plot fwd.png --record fwd.html \\
        --metrics fwd.json
    panther plan r2 --terrain parkour --time-limit 900

Exit status: 0 a plan was found (and, with ``--execute``, the plant reached the goal);
1 no plan (infeasibility proven, with its certificate, or the time limit) or an execution
that did not reach the goal; 2 bad input (one line).
"""

from __future__ import annotations

import argparse

from panther_drake import catalog
from panther_drake.cli.common import add_output_options, positive_int, report
from panther_drake.cli.plan import (
    EXIT_STATUS_HELP,
    add_clock_options,
    replan_lines,
    speed_lines,
    terrain_type,
)

#: Per named terrain: jumps and stance regions by default.  The platform jumps are
#: "constrained within the double stance region" (Section 4.4.5); the parkour uses all
#: three regions and two jumps (Fig. 4.11).
DEFAULTS: dict[str, tuple[int, str]] = {
    "platform-forward": (1, "ds"),
    "platform-backward": (1, "ds"),
    "parkour": (2, "all"),
}
#: Table 4.2's experiment of each platform terrain.
TABLE_4_2_ROWS = {"platform-forward": "forward", "platform-backward": "backward"}


def _cells(text: str) -> tuple[int, int, int]:
    parts = text.split(",")
    try:
        values = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--cells takes N_ds,N_fs,N_bs (integers), got {text!r}") from None
    if len(values) != 3 or any(v < 0 for v in values) or values[0] < 1:
        raise argparse.ArgumentTypeError(
            f"--cells takes N_ds,N_fs,N_bs with N_ds >= 1 and N_fs, N_bs >= 0, got {text!r}")
    return values


def add_parser(plan_subparsers) -> None:
    """Adds ``r2`` to ``panther plan``."""
    p = plan_subparsers.add_parser("r2", help="MICP kinodynamic planner for R2 (Sec. 4.4)",
                                   epilog=EXIT_STATUS_HELP)
    p.add_argument("--terrain", default="platform-forward",
                   type=terrain_type(catalog.R2_TERRAINS),
                   help=f"one of {', '.join(catalog.R2_TERRAINS)} or a terrain YAML file")
    p.add_argument("--jumps", type=positive_int, default=None,
                   help="number of jumps (default: 1 on the platforms, 2 on the parkour)")
    p.add_argument("--regions", choices=("ds", "all"), default=None,
                   help="stance regions: double stance only (the platforms' default) or "
                        "all three (the parkour's)")
    p.add_argument("--cells", type=_cells, default=None, metavar="N_DS,N_FS,N_BS",
                   help="cells per region (default 21,10,10 as Section 4.4.5)")
    p.add_argument("--nodes", type=positive_int, default=None, help="nodes N_t per stance")
    p.add_argument("--formulation", choices=("bigm", "hull"), default="hull",
                   help="cell disjunction: thesis big-M or convex hull (default)")
    p.add_argument("--objective", choices=("goal_l1", "goal_l2", "feasibility"),
                   default="goal_l1", help="(4.31a); default goal_l1 (a MILP)")
    p.add_argument("--no-landing", action="store_true",
                   help="the thesis' program: the last touchdown in the goal (no landing "
                        "stance; cannot be executed)")
    p.add_argument("--no-prioritize", action="store_true",
                   help="no SCIP branching priorities (footholds, flights, then cells)")
    p.add_argument("--solver", choices=catalog.MIP_SOLVERS, default="auto")
    add_clock_options(p, 600.0)
    p.add_argument("--no-speed-replan", action="store_true",
                   help="keep the first plan when it is too fast for the motors (the thesis' "
                        "program) instead of re-planning with the speed limit in the program")
    p.add_argument("--plot", metavar="FILE.png", help="terrain, poses, wrenches, torques")
    p.add_argument("--record", metavar="FILE.html",
                   help="Meshcat HTML recording: of the simulation with --execute, else of "
                        "the planned motion (kinematic playback)")
    p.add_argument("--execute", action="store_true", help="run the plan on the Drake plant")
    add_output_options(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from panther_drake.cli.common import table
    from panther_drake.planning.micp.r2 import TABLE_4_2, R2PlanConfig, plan_r2
    from panther_drake.planning.micp.r2_cspace import R2CSpaceConfig
    from panther_drake.planning.terrains import r2_terrain

    terrain = r2_terrain(args.terrain)
    jumps, regions = DEFAULTS.get(args.terrain, (1, "all"))
    jumps = args.jumps or jumps
    regions = args.regions or regions
    if args.no_landing and args.execute:
        raise ValueError("--execute needs the landing stance (drop --no-landing)")
    cs = R2CSpaceConfig() if args.cells is None else R2CSpaceConfig(n_cells=args.cells)
    extra = {"n_nodes": args.nodes} if args.nodes else {}
    cfg = R2PlanConfig(n_jumps=jumps, formulation=args.formulation, objective=args.objective,
                       landing=not args.no_landing, cspace=cs,
                       regions=("ds",) if regions == "ds" else ("ds", "fs", "bs"), **extra)
    plan, result = plan_r2(terrain, cfg, solver=args.solver, time_limit=args.time_limit,
                           prioritize=not args.no_prioritize,
                           clock="wall" if args.wall_clock else "cpu",
                           speed_replan=not args.no_speed_replan)
    mip, stats = result.mip, result.program_stats
    cpu = f"{mip.cpu_s:.2f} s CPU, " if mip.cpu_s is not None else ""
    lines = [f"{terrain.name}: {jumps} jump(s), {regions} regions, {args.formulation}, "
             f"{mip.solver}: {mip.status} in {cpu}{mip.time_s:.2f} s wall (limit "
             f"{args.time_limit:g} s {mip.clock}; objective "
             f"{mip.objective}, gap {mip.gap}, nodes {mip.nodes}; {stats['variables']} "
             f"variables: {stats['continuous']} continuous, {stats['binaries']} binaries)"]
    metrics = {"terrain": terrain.name, "plan": result.report()}
    ex = None
    if result.first_solve is not None:
        lines += replan_lines(result.first_solve)
    if plan is None:
        if mip.status == "infeasible":
            lines.append(f"no plan: infeasible ({mip.certificate['method']})")
        else:
            lines.append(f"no plan: {mip.status} ({mip.message})")
    else:
        v = result.verification
        metrics["plan"]["trajectory"] = plan.to_dict()
        lines.append(f"plan: footholds on {v['foothold_segments']}, max |tau| at the nodes "
                     f"{v['max_abs_torque_nodes']:.2f} N m (dense "
                     f"{v['max_abs_torque_dense']:.2f}; limit {v['torque_limit']}), final q "
                     f"{np.round(v['final_q'], 3).tolist()} in goal: {v['final_in_goal']}")
        lines += speed_lines(v["joint_speed"], "plan (stances)")
        alpha = plan.stances[0].wrench_bezier
        row = TABLE_4_2_ROWS.get(args.terrain)
        lines.append("take-off wrench Bezier coefficients (N, N, N m)"
                     + (f", Table 4.2 (jump {row}) below:" if row else ":"))
        rows = []
        for d, name in enumerate(("alpha_fx", "alpha_fz", "alpha_tau_y")):
            rows.append((name, ", ".join(f"{a:.1f}" for a in alpha[:, d])))
            if row:
                rows.append(("  thesis", ", ".join(f"{a:.1f}" for a in TABLE_4_2[row][:, d])))
        lines += table(rows)
        metrics["table_4_2"] = {"here": alpha.tolist(),
                                "thesis": TABLE_4_2[row].tolist() if row else None}
        if args.execute:
            from panther_drake.sim.r2_execute import execute_plan
            ex = execute_plan(plan, terrain, record=args.record)
            metrics["execution"] = {k: val for k, val in ex.items()
                                    if not isinstance(val, np.ndarray)}
            lines.append(f"execution: CoM RMS {ex['com_rms_deviation_m']:.3f} m (max "
                         f"{ex['com_max_deviation_m']:.3f}), pitch RMS "
                         f"{ex['pitch_rms_deviation_rad']:.3f} rad, max |tau| "
                         f"{ex['max_abs_torque']:.2f} N m, stances {ex['stances_reached']}/"
                         f"{ex['n_stances']}, final q {np.round(ex['final_q'], 3).tolist()}, "
                         f"reached goal: {ex['reached_goal']}")
            lines += speed_lines(ex, "execution")
        if args.plot:
            from panther_drake.viz.r2_plots import plot_r2_plan
            plot_r2_plan(plan, terrain, cfg, args.plot, executed=ex)
        if args.record and not args.execute:
            from panther_drake.sim.r2_execute import record_plan_motion
            metrics["recording"] = record_plan_motion(plan, terrain, args.record)
    written = plan is not None
    report(args, metrics, lines, {"plot": args.plot if written else None,
                                  "recording": args.record if written else None})
    # 1: proven infeasible, no plan in the time limit, a plan too fast for the motors, or an
    # execution that missed the goal or broke the speed limit
    if plan is None or not result.verification["joint_speed"]["within_speed_limit"]:
        return 1
    return 0 if ex is None or (ex["reached_goal"] and ex["within_speed_limit"]) else 1
