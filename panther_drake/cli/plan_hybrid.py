"""``panther plan hybrid`` and ``panther plan reachability`` (Chapter 5).

::

    panther plan hybrid --terrain stairs_lrl --seed 3 --plot p.png --metrics m.json
    panther plan hybrid --terrain benchmark:h=0.5,w=0.5 --record plan.html --execute
    panther plan reachability --build --workers 2 [--scheduler tcp://host:8786]
    panther plan reachability --probe-edges     # does the grid truncate R(v_in)?
    panther plan reachability --probe-momentum [--no-joint-speed-limit] [--torque-speed-line]
                              [--leg-length 0.14,0.25]
"""

from __future__ import annotations

from pathlib import Path

from panther_drake import catalog
from panther_drake.cli.common import (
    add_output_options,
    add_plot_option,
    plot_path,
    positive_float,
    report,
)
from panther_drake.cli.plan import EXIT_STATUS_HELP, speed_lines, terrain_type


def add_parser(plan_subparsers) -> None:
    hy = plan_subparsers.add_parser("hybrid", help="hybrid sampling/optimization planner (Ch. 5)",
                                    epilog=EXIT_STATUS_HELP)
    hy.add_argument("--terrain", required=True,
                    type=terrain_type((*catalog.HYBRID_TERRAINS, "experiment"),
                                      {"benchmark": "benchmark:h=H,w=W"}),
                    help=f"one of {', '.join(catalog.HYBRID_TERRAINS)}, experiment (Fig. 5.1), "
                         "benchmark:h=H,w=W (Fig. 5.7(a), m), or a YAML file")
    hy.add_argument("--seed", type=int, default=0, help="RRT seed (default 0)")
    add_plot_option(hy, "terrain, tree, path, stances and flights")
    hy.add_argument("--record", metavar="FILE.html", help="write a Meshcat recording")
    hy.add_argument("--execute", action="store_true",
                    help="execute the plan on R1's Drake plant (sim.r1_execute)")
    hy.add_argument("--map", metavar="FILE.npz", help="reachability map (default: shipped)")
    hy.add_argument("--max-time", type=positive_float, default=30.0,
                    help="planning budget in CPU seconds of this process")
    hy.add_argument("--quasi-static", action="store_true",
                    help="run the quasi-static baseline (Section 5.4.3) instead")
    add_output_options(hy)
    hy.set_defaults(handler=_cmd_hybrid)

    re = plan_subparsers.add_parser("reachability",
                                    help="velocity reachability map (Section 5.2.2)")
    re.add_argument("--build", action="store_true", help="run the TO^1 grid sweep")
    re.add_argument("--workers", type=int, default=None,
                    help="local processes (default: all cores)")
    re.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://h:8786")
    re.add_argument("--out", metavar="FILE.npz", help="output map (default: the shipped map)")
    re.add_argument("--checkpoint", metavar="DIR", help="resumable checkpoint directory")
    add_plot_option(re, "the map (Fig. 5.3)")
    re.add_argument("--probe-edges", action="store_true",
                    help="TO^1 on and one step beyond the map's liftoff grid: does it truncate?")
    re.add_argument("--probe-momentum", action="store_true",
                    help="largest liftoff v_z from rest and from moving touchdowns (TO^1)")
    re.add_argument("--no-joint-speed-limit", action="store_true",
                    help="probes: TO^1 as written in (5.1), without Table 2.1's speed limit")
    re.add_argument("--torque-speed-line", action="store_true",
                    help="probes: add the DC-motor torque-speed line (StanceTOConfig)")
    re.add_argument("--leg-length", metavar="LO,HI",
                    help="probes: leg length bounds of the C-space (m), default the map's")
    add_output_options(re)
    re.set_defaults(handler=_cmd_reachability)


def _cmd_hybrid(args) -> int:
    args.plot = plot_path(args)
    from panther_drake.planning.hybrid.planner import HybridConfig, plan_hybrid
    from panther_drake.planning.hybrid.quasi_static import QuasiStaticConfig, plan_quasi_static
    from panther_drake.planning.hybrid.reachability import ReachabilityMap, load_default_map
    from panther_drake.planning.terrains import hybrid_terrain

    terrain = hybrid_terrain(args.terrain)
    rmap = ReachabilityMap.load(args.map) if args.map else load_default_map()
    if args.quasi_static:
        if args.execute or args.record:
            raise ValueError("the quasi-static baseline returns stop-and-go stances, not "
                             "one trajectory; --execute and --record need the hybrid planner")
        result = plan_quasi_static(terrain, rmap, QuasiStaticConfig(max_time=args.max_time),
                                   seed=args.seed)
    else:
        result = plan_hybrid(terrain, rmap, config=HybridConfig(max_time=args.max_time),
                             seed=args.seed)
    metrics = result.metrics()
    metrics["terrain"] = terrain.name
    metrics["seed"] = args.seed
    speed = None
    if result.plan is not None and not args.quasi_static:
        from panther_drake.planning.joint_speed import r1_plan_speed_check
        from panther_drake.robots.hopper_r1 import HopperR1Params

        speed = r1_plan_speed_check(result.plan, HopperR1Params(total_mass=result.plan.mass))
        metrics["joint_speed"] = speed
    if args.plot:
        from panther_drake.viz.planning_plots import plot_hybrid_result

        plot_hybrid_result(result, terrain, args.plot)
    if args.record and result.plan is not None and not args.execute:
        from panther_drake.viz.planning_meshcat import record_com_plan

        record_com_plan(result.plan, terrain, args.record)
    if args.execute:
        if result.plan is None:
            raise ValueError(f"no plan to execute: {result.message}")
        from panther_drake.sim.r1_execute import execute_plan

        ex = execute_plan(result.plan, terrain, record=args.record)
        metrics["execution"] = {k: v for k, v in ex.items()
                                if k not in ("times", "com", "com_plan")}  # scalars only
    lines = [f"{terrain.name}: {'solved' if result.success else 'FAILED: ' + result.message} "
             f"in {metrics['time_total_s']:.3f} s (RRT {metrics['time_rrt_s']:.3f}, shortcut "
             f"{metrics['time_shortcut_s']:.3f}, trajectory optimization "
             f"{metrics['time_to_s']:.3f})",
             f"tree {metrics['tree_nodes']} nodes, {metrics['jumps']} jumps (RRT path "
             f"{metrics['path_jumps']}); TO^2 (5.3, two stances at once) tried "
             f"{metrics['to2_uses']} time(s) where the one-stance TO^1 (5.1) failed"]
    if args.execute:
        ex = metrics["execution"]
        lines.append(f"execution: CoM RMS {ex['com_rms_deviation_m']:.3f} m, max "
                     f"{ex['com_max_deviation_m']:.3f} m, max |tau| {ex['max_abs_torque']:.2f} "
                     f"N m, stances {ex['stances_reached']}/{ex['n_stances']}, final CoM "
                     f"{[round(x, 3) for x in ex['final_com']]}, reached goal: "
                     f"{ex['reached_goal']}")
        lines += speed_lines(ex, "execution")
    if speed is not None:
        lines += speed_lines(speed, "plan (stances)")
    report(args, metrics, lines, {"plot": args.plot, "recording": args.record})
    ok = result.success and (speed is None or speed["within_speed_limit"])
    if args.execute:
        ok = ok and metrics["execution"]["reached_goal"] and metrics["execution"][
            "within_speed_limit"]
    # 1: no plan, a plan too fast for the motors, or an execution that missed the goal or
    # broke the speed limit
    return 0 if ok else 1


def _cmd_reachability(args) -> int:
    args.plot = plot_path(args)
    from panther_drake.planning.hybrid.reachability import (
        DEFAULT_MAP_PATH,
        ReachabilityMap,
        build_reachability_map,
        load_default_map,
    )

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out) if args.out else DEFAULT_MAP_PATH
    lines, metrics, files = [], {}, {"plot": args.plot}
    if args.build:
        rmap = build_reachability_map(workers=args.workers, scheduler=args.scheduler,
                                      checkpoint_dir=args.checkpoint, progress=None)
        rmap.save(out)
        files["map"] = out
        lines.append(f"built the {rmap.success.shape[0]} x {rmap.success.shape[1]} grid of "
                     f"one-stance optimizations TO^1 (5.1) in {rmap.build_time:.1f} s, "
                     f"{int(rmap.success.sum())} successes")
        metrics["build_time_s"] = rmap.build_time
    else:
        rmap = ReachabilityMap.load(out) if args.out else load_default_map()
        lines.append(f"map {out}")
    n_in = len(rmap.vin)
    metrics.update({"map": str(out), "touchdown_velocities": n_in,
                    "liftoff_velocities": len(rmap.vout),
                    "successes": int(rmap.success.sum()),
                    "nonempty_touchdown_cells": int((rmap.areas() > 0).sum())})
    lines.append(f"{n_in} touchdown x {len(rmap.vout)} liftoff velocities, "
                 f"{metrics['successes']} successes, {metrics['nonempty_touchdown_cells']} of "
                 f"{n_in} touchdown cells with a non-empty R(v_in)")
    if args.probe_edges:
        from panther_drake.planning.hybrid.reachability import probe_beyond_grid

        r = probe_beyond_grid(rmap.grid, params=rmap.params, config=rmap.config)
        metrics["probe_edges"] = r
        for k, v in enumerate(r["v_in"]):
            e, o = r["edge_success"][k], r["outside_success"][k]
            beyond = ", ".join(f"({a:g}, {b:g})" for a, b in r["outside_v_out"][o]) or "none"
            lines.append(f"v_in {'rest' if v is None else v}: grid boundary "
                         f"{int(e.sum())}/{len(e)} solved; one step outside "
                         f"{int(o.sum())}/{len(o)}: {beyond}")
    if args.probe_momentum:
        metrics["probe_momentum"] = _probe_momentum(rmap, args, lines)
    if args.plot:
        from panther_drake.viz.planning_plots import plot_reachability_map

        plot_reachability_map(rmap, args.plot)
    report(args, metrics, lines, files)
    return 0


def _probe_momentum(rmap, args, lines: list[str]) -> dict:
    from dataclasses import replace

    import numpy as np

    from panther_drake.planning.hybrid.reachability import probe_momentum

    overrides = {}
    if args.no_joint_speed_limit:
        overrides["joint_speed_limit"] = False
    if args.torque_speed_line:
        overrides["torque_speed_line"] = True
    if args.leg_length:
        try:
            lo, hi = (float(v) for v in args.leg_length.split(","))
        except ValueError:
            raise ValueError(f"--leg-length must be LO,HI in m, got {args.leg_length!r}") from None
        overrides["leg_length"] = (lo, hi)
    config = replace(rmap.config, **overrides)
    r = probe_momentum(params=rmap.params, config=config, workers=args.workers)
    vx = ", ".join(f"{v:g}" for v in r["vx"])
    lines.append(f"largest liftoff v_z (m/s) at v_x = {vx} m/s; leg length "
                 f"{config.leg_length} m, joint speed limit "
                 f"{'on' if config.joint_speed_limit else 'off'}, torque-speed line "
                 f"{'on' if config.torque_speed_line else 'off'}")
    for v, row in zip(r["v_in"], r["max_vz"], strict=True):
        cells = ", ".join("none" if np.isnan(z) else f"{z:g}" for z in row)
        lines.append(f"  v_in {'rest' if v is None else v}: {cells}")
    return r
