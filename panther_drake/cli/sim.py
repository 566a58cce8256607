"""``panther sim SCENARIO``: a scenario on the full MultibodyPlant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from panther_drake import catalog
from panther_drake.cli.common import choice, positive_float


def add_parser(subparsers) -> None:
    sim = subparsers.add_parser("sim", help="simulate a scenario on the full MultibodyPlant")
    sim.add_argument("scenario", type=choice("scenario", tuple(catalog.SCENARIOS)),
                     help=f"one of: {', '.join(catalog.SCENARIOS)}")
    sim.add_argument("--duration", type=positive_float, help="simulated time (s)")
    sim.add_argument("--record", metavar="FILE.html", help="write a Meshcat recording")
    sim.add_argument("--metrics", metavar="FILE.json", help="write the metrics as JSON")
    sim.add_argument("--plot", metavar="FILE.png",
                     help="write a figure of the run's signals (locomotion scenarios)")
    sim.add_argument("--meshcat", action="store_true",
                     help="serve the scene live in Meshcat and run in real time")
    sim.add_argument("--teleop", action="store_true",
                     help="drive a locomotion scenario from Meshcat (gamepad sticks; keys "
                          "W/S, A/D, Q/E, Space; or the sliders); implies --meshcat")
    sim.add_argument("--config", metavar="FILE.yaml", help="scenario overrides (YAML)")
    sim.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from panther_drake.cli.common import CliError

    locomotion = args.scenario in catalog.LOCOMOTION_SCENARIOS
    if args.plot and not (locomotion or args.scenario in catalog.MANEUVER_SCENARIOS):
        raise CliError(f"--plot is only available for the locomotion and maneuver "
                       f"scenarios, not {args.scenario!r}")
    if args.teleop and not locomotion:
        raise CliError(f"--teleop needs a locomotion scenario, not {args.scenario!r}")
    if args.config and not Path(args.config).is_file():
        raise CliError(f"config file not found: {args.config}")

    from panther_drake.outputs import write_metrics
    from panther_drake.sim.run import make_meshcat, run_scenario

    meshcat = None
    if args.teleop:
        args.meshcat = True
    if args.meshcat:
        meshcat = make_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
        if args.teleop:
            print("Teleop: open Meshcat, then use a gamepad, the keys W/S (forward), A/D "
                  "(left), Q/E (turn), Space (stop), or the sliders.", file=sys.stderr)
    metrics = run_scenario(args.scenario, config=args.config, duration=args.duration,
                           record=args.record, meshcat=meshcat,
                           realtime_rate=1.0 if args.meshcat else 0.0, plot=args.plot,
                           teleop=args.teleop)
    if args.metrics:
        write_metrics(metrics, args.metrics)
    keys = ("fell", "final_base_height_m", "max_tilt_rad", "velocity_rms_error_mps",
            "max_abs_roll_rad", "max_abs_pitch_rad", "jumping_height_m",
            "peak_foot_clearance_m", "landing_max_abs_roll_rad", "landing_max_abs_pitch_rad",
            "landing_xy_settle_time_s", "realtime_factor")
    print(", ".join(f"{k}={metrics[k]:.4g}" if isinstance(metrics[k], float) else
                    f"{k}={metrics[k]}" for k in keys if k in metrics))
    for label, path in (("recording", args.record), ("metrics", args.metrics),
                        ("plot", args.plot)):
        if path:
            print(f"{label}: {Path(path).resolve()}")
    if meshcat is not None and sys.stdin.isatty():
        input("The scene stays up in Meshcat; press Enter to exit. ")
    return 0
