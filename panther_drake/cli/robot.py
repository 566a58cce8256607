"""``panther robot check NAME|FILE.yaml``: a robot description's derived numbers and a
standing test (:mod:`panther_drake.sim.robot_check`).

Exit status 0 when the check passes, 1 when the robot does not stand as it should, 2 for
a description that does not give a working robot (a one-line error naming the field).
"""

from __future__ import annotations

import argparse

from panther_drake import catalog
from panther_drake.cli.common import add_output_options, positive_float, report, table


def add_parser(subparsers) -> None:
    robot = subparsers.add_parser("robot", help="check a robot description")
    sub = robot.add_subparsers(dest="robot_command", required=True,
                               parser_class=type(robot))
    check = sub.add_parser("check", help="derive a robot from its description and stand it")
    check.add_argument("robot", metavar="NAME|FILE.yaml",
                       help=f"a shipped robot ({', '.join(catalog.ROBOTS)}) or a robot "
                            "description YAML file")
    check.add_argument("--duration", type=positive_float, default=1.5,
                       help="simulated time of the standing test in seconds")
    add_output_options(check)
    check.set_defaults(handler=run_check)


def _fmt3(values) -> str:
    return " ".join(f"{v:.4g}" for v in values)


def summary(m: dict) -> list[str]:
    effort, speed = m["effort_limit_nm"], m["velocity_limit_rad_s"]
    stand = m["stand"]
    rows = [
        ("mass", m["mass_kg"], "kg"),
        ("CoM in B", _fmt3(m["com_B_m"]), "m"),
        ("inertia diag (nominal stance)", _fmt3(m["inertia_diag_kgm2"]), "kg m^2"),
        ("MPC body inertia diag", _fmt3(m["srb_inertia_diag_kgm2"]), "kg m^2"),
        ("hip (FL) in B", _fmt3(m["hip_positions_B_m"][0]), "m"),
        ("thigh, shank", _fmt3([m["thigh_length_m"], m["shank_length_m"]]), "m"),
        ("foot radius", m["foot_radius_m"], "m"),
        ("nominal height", m["nominal_height_m"], "m"),
        ("torque limits ABAD HIP KNEE", _fmt3(effort[:3]), "N m"),
        ("speed limits ABAD HIP KNEE", _fmt3(speed[:3]), "rad/s"),
        ("standing torque / limit", m["standing_torque_fraction"], ""),
        ("stand: fell", stand["fell"], ""),
        ("stand: final height error", stand["final_height_error_m"], "m"),
        ("stand: max tilt", stand["max_tilt_rad"], "rad"),
        ("stand: max joint torque", stand["max_joint_torque_nm"], "N m"),
        ("passed", m["passed"], ""),
    ]
    lines = [f"panther robot check {m['robot']}", *table(rows)]
    lines += [f"  failed: {f}" for f in m.get("failures", [])]
    return lines


def run_check(args: argparse.Namespace) -> int:
    from panther_drake.sim.robot_check import check_robot

    metrics = check_robot(args.robot, duration=args.duration)
    report(args, metrics, summary(metrics))
    return 0 if metrics["passed"] else 1
