"""``panther design gearbox``: the actuator design tools of Section 2.2."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from panther_drake.cli.common import Parser, positive_float


def add_parser(subparsers) -> None:
    design = subparsers.add_parser("design", help="actuator design tools (Section 2.2)")
    design_sub = design.add_subparsers(dest="what", required=True, parser_class=Parser)
    gearbox = design_sub.add_parser("gearbox", help="gear ratio, inertia, gear-teeth IP (2.8)")
    gearbox.add_argument("--ratio", type=positive_float, default=23.36,
                         help="desired gear ratio (default 23.36, Section 2.2.2)")
    gearbox.add_argument("--json", metavar="FILE", help="write the report as JSON")
    gearbox.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from panther_drake.robots.actuator import gearbox_report

    report = gearbox_report(args.ratio)
    text = json.dumps(report, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0
