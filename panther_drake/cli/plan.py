"""``panther plan r1|hybrid|reachability``: the jumping planners of Chapters 4-5."""

from __future__ import annotations

from panther_drake.cli import plan_hybrid, plan_r1
from panther_drake.cli.common import Parser


def add_parser(subparsers) -> None:
    plan = subparsers.add_parser("plan", help="jumping planners for R1 and R2 (Chapters 4-5)")
    plan_sub = plan.add_subparsers(dest="planner", required=True, parser_class=Parser)
    plan_r1.add_parser(plan_sub)
    plan_hybrid.add_parser(plan_sub)
