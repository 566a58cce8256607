"""``panther plan r1|r2|hybrid|reachability``: the jumping planners of Chapters 4-5."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from panther_drake.cli.common import Parser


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
