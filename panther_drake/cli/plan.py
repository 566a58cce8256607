"""``panther plan r1|r2|hybrid|reachability``: the jumping planners of Chapters 4-5."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from panther_drake.cli.common import Parser, positive_float


def add_parser(subparsers) -> None:
    from panther_drake.cli import plan_hybrid, plan_r1, plan_r2

    plan = subparsers.add_parser("plan", help="jumping planners for R1 and R2 (Chapters 4-5)")
    plan_sub = plan.add_subparsers(dest="planner", required=True, parser_class=Parser)
    plan_r1.add_parser(plan_sub)
    plan_r2.add_parser(plan_sub)
    plan_hybrid.add_parser(plan_sub)


def terrain_type(names: tuple[str, ...], patterns: dict[str, str] | None = None
                 ) -> Callable[[str], str]:
    """The ``--terrain`` argument type: one of ``names`` (from :mod:`panther_drake.catalog`),
    a name starting with a key of ``patterns`` (its value shows the form; the planner
    checks the rest), or a YAML file.  Anything else is rejected in one line before the
    planners (and pydrake) are imported."""
    patterns = patterns or {}

    def parse(text: str) -> str:
        if (text in names or text.startswith(tuple(patterns))
                or Path(text).suffix in (".yaml", ".yml")):
            return text
        raise argparse.ArgumentTypeError(
            f"unknown terrain {text!r}; choose one of {', '.join((*names, *patterns.values()))}"
            " or give a YAML file")

    return parse


#: The exit statuses of ``plan r1|r2|hybrid`` (2, bad input, is every command's).
EXIT_STATUS_HELP = ("exit status: 0 a plan found (with --execute: executed to the goal within "
                    "the motors' speed limit), 1 no plan (proven infeasible, time limit, or "
                    "a plan too fast for the motors), 2 bad input")


def add_clock_options(p: argparse.ArgumentParser, default_limit: float) -> None:
    """``--time-limit S`` and ``--wall-clock`` of the MICP planners."""
    p.add_argument("--time-limit", type=positive_float, default=default_limit,
                   help="solver time limit in CPU seconds (SCIP's CPU clock; Drake's B&B: "
                        "its process' CPU time; HiGHS, Mosek, Gurobi: wall clock only)")
    p.add_argument("--wall-clock", action="store_true",
                   help="count the time limit in wall-clock seconds instead of CPU seconds")


def speed_lines(check: dict, what: str) -> list[str]:
    """One line on the peak joint speed of a plan's stances or of an execution (``check``:
    :func:`~panther_drake.planning.joint_speed.speed_report` keys) against the limit."""
    line = (f"{what}: peak joint speed {check['max_joint_speed_rad_s']:.1f} rad/s"
            + (f" ({check['peak_joint']} at t = {check['peak_time_s']:.3f} s)"
               if "peak_joint" in check else "")
            + (f" (at t = {check['peak_joint_speed_time_s']:.3f} s)"
               if "peak_joint_speed_time_s" in check else "")
            + f", limit {check['speed_limit_rad_s']:g} rad/s")
    if "max_torque_speed_ratio" in check:
        line += (f"; torque over the motors' torque-speed line: "
                 f"{check['max_torque_speed_ratio']:.2f} x")
    if not check["within_speed_limit"]:
        line += " -- too fast for the motors"
    return [line]


def replan_lines(first: dict) -> list[str]:
    """The lines on a plan's first solve when the planner re-planned it with the motors'
    speed limit (``first``: the result's ``first_solve``)."""
    return [*speed_lines(first["joint_speed"], "first solve's plan (stances)"),
            "re-planned with the motors' speed limit at the nodes"
            + (f" ({first['replan']})" if "replan" in first else
               f" (first solve: {first['mip']['status']}, objective {first['objective']})")]
