"""``panther sim SCENARIO``: a scenario on the full MultibodyPlant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from panther_drake import catalog
from panther_drake.cli.common import (
    add_output_options,
    add_plot_option,
    choice,
    plot_path,
    positive_float,
    report,
    table,
)


def add_parser(subparsers) -> None:
    sim = subparsers.add_parser("sim", help="simulate a scenario on the full MultibodyPlant")
    sim.add_argument("scenario", type=choice("scenario", tuple(catalog.SCENARIOS)),
                     help=f"one of: {', '.join(catalog.SCENARIOS)}")
    sim.add_argument("--duration", type=positive_float,
                     help="simulated time in seconds (default: the scenario's)")
    sim.add_argument("--record", metavar="FILE.html", help="write a Meshcat recording")
    add_plot_option(sim, "the run's signals (locomotion and maneuver scenarios)")
    sim.add_argument("--meshcat", action="store_true",
                     help="serve the scene live in Meshcat and run in real time")
    sim.add_argument("--teleop", action="store_true",
                     help="drive a locomotion scenario from Meshcat (gamepad sticks; keys "
                          "W/S, A/D, Q/E, Space; or the sliders); implies --meshcat")
    sim.add_argument("--config", metavar="FILE.yaml", help="scenario overrides (YAML)")
    sim.add_argument("--robot", metavar="NAME|FILE.yaml",
                     help=f"locomotion scenarios: the robot, a shipped one "
                          f"({', '.join(catalog.ROBOTS)}) or a robot description YAML file "
                          "(default panther; check it first with 'panther robot check')")
    lo, hi = catalog.STAGE_HEIGHT_RANGE
    sim.add_argument("--stage-height", metavar="M", type=_in_range("stage height", lo, hi,
                                                                  "m"),
                     help=f"backflip: the stage under the front feet, {lo:g}-{hi:g} m "
                          "(default 0.08; the thesis' perturbation: 0.13)")
    lo, hi = catalog.SLOPE_RANGE_DEG
    sim.add_argument("--slope-deg", metavar="D", type=_in_range("slope", lo, hi, "deg"),
                     help=f"twist-jump: the plant's slope, {lo:g}-{hi:g} deg (default 45; "
                          "the thesis' perturbation: 53.6)")
    add_output_options(sim)
    sim.set_defaults(handler=run)


def _in_range(what: str, lo: float, hi: float, unit: str):
    """An argument type: a number in ``[lo, hi]`` (a one-line error otherwise)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not lo <= value <= hi:  # also rejects NaN
            raise argparse.ArgumentTypeError(f"{what} must be in [{lo:g}, {hi:g}] {unit}, "
                                             f"got {text!r}")
        return value

    return parse


#: The summary's rows: metric key, label, unit.
SUMMARY = (
    ("fell", "fell", ""),
    ("teleop_max_abs_command", "largest command received |v_x|, |v_y|, |yaw rate|",
     "m/s, m/s, rad/s"),
    ("velocity_rms_error_mps", "velocity RMS error after the ramp", "m/s"),
    ("yaw_rate_rms_error_rad_s", "yaw-rate RMS error after the ramp", "rad/s"),
    ("max_abs_roll_rad", "max |roll|", "rad"),
    ("max_abs_pitch_rad", "max |pitch|", "rad"),
    ("max_tilt_rad", "max tilt", "rad"),
    ("estimator_horizontal_velocity_rms_error_mps", "estimator velocity RMS error", "m/s"),
    ("orientation_error_rms_rad", "estimator orientation error RMS", "rad"),
    ("orientation_error_max_rad", "estimator orientation error max", "rad"),
    ("final_yaw_drift_rad", "estimator yaw drift at the end", "rad"),
    ("distance_travelled_m", "distance travelled", "m"),
    ("final_base_height_m", "final base height", "m"),
    ("mpc_fallbacks", "MPC fallbacks", ""),
    ("jumping_height_m", "jumping height (peak CoM height)", "m"),
    ("peak_foot_clearance_m", "peak foot clearance", "m"),
    ("takeoff_angular_velocity_rad_s", "take-off angular velocity", "rad/s"),
    ("landing_max_abs_roll_rad", "max |roll| after touchdown", "rad"),
    ("landing_max_abs_pitch_rad", "max |pitch| after touchdown", "rad"),
    ("landing_xy_settle_time_s", "x-y speed below 0.1 m/s after touchdown in", "s"),
    ("qp_fallbacks", "wrench QP fallbacks (failed QPs)", ""),
    ("min_kappa_inv_hind_stance", "min kappa^-1 (3.4) in the hind stance", ""),
    ("peak_e_R_stance_rad", "peak |e_R| (3.44) in stance", "rad"),
    ("peak_e_p_stance_m", "peak |e_p| (3.44) in stance", "m"),
    ("landed", "landed without falling", ""),
    ("landed_upright", "landed upright", ""),
    ("torque_saturation_fraction", "joint torque samples at a limit", ""),
    ("max_joint_torque_nm", "max joint torque", "N m"),
    ("realtime_factor", "realtime factor", ""),
)


def _text(value):
    """A list of numbers as ``a, b, c`` (4 significant digits); anything else as is."""
    if isinstance(value, list | tuple):
        return ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value)
    return value


def summary(name: str, metrics: dict) -> list[str]:
    """A few lines for people: the scenario, then its main numbers."""
    rows = [(label, _text(metrics[key]), unit) for key, label, unit in SUMMARY
            if key in metrics]
    if "degraded" in metrics:  # the run's health in the first row, in place of "fell"
        outcome = ("degraded: " + "; ".join(metrics["degraded_reasons"])
                   if metrics["degraded"] else "inside the health envelope")
        rows = [("outcome", outcome, ""), *(r for r in rows if r[0] != "fell")]
    head = f"panther sim {name}"
    if metrics.get("robot", "panther") != "panther":
        head += f" --robot {metrics['robot']}"
    if "sim_time_s" in metrics:
        head += f": {metrics['sim_time_s']:g} s simulated"
    return [head, *table(rows)]


def run(args: argparse.Namespace) -> int:
    from panther_drake.cli.common import CliError

    locomotion = args.scenario in catalog.LOCOMOTION_SCENARIOS
    args.plot = plot_path(args)
    if args.plot and not (locomotion or args.scenario in catalog.MANEUVER_SCENARIOS):
        raise CliError(f"--plot is only available for the locomotion and maneuver "
                       f"scenarios, not {args.scenario!r}")
    if args.teleop and not locomotion:
        raise CliError(f"--teleop needs a locomotion scenario, not {args.scenario!r}")
    if args.config and not Path(args.config).is_file():
        raise CliError(f"config file not found: {args.config}")
    if args.stage_height is not None and args.scenario != "backflip":
        raise CliError(f"--stage-height is only for backflip, not {args.scenario!r}")
    if args.slope_deg is not None and args.scenario != "twist-jump":
        raise CliError(f"--slope-deg is only for twist-jump, not {args.scenario!r}")
    if args.robot is not None and not locomotion:
        raise CliError(f"--robot is only for the locomotion scenarios, not {args.scenario!r}")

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
                           teleop=args.teleop, robot=args.robot,
                           stage_height=args.stage_height,
                           slope_deg=args.slope_deg)
    report(args, metrics, summary(args.scenario, metrics),
           {"recording": args.record, "plot": args.plot})
    if meshcat is not None and sys.stdin.isatty():
        input("The scene stays up in Meshcat; press Enter to exit. ")
    return 0
