"""``panther study NAME [--plot FILE.png] [--metrics FILE.json] [--fast]``."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from panther_drake import catalog
from panther_drake.cli.common import choice

__all__ = ["add_parser"]


def add_parser(subparsers) -> None:
    """Adds the ``study`` subcommand."""
    lines = "; ".join(f"{k}: {v}" for k, v in catalog.STUDIES.items())
    p = subparsers.add_parser("study", help="simulation studies of Chapter 3",
                              description=f"Studies: {lines}.")
    p.add_argument("name", type=choice("study", tuple(catalog.STUDIES)),
                   help=f"one of: {', '.join(catalog.STUDIES)}")
    p.add_argument("--plot", metavar="FILE.png", help="write the figure")
    p.add_argument("--metrics", metavar="FILE.json", help="write the metrics as JSON")
    p.add_argument("--fast", action="store_true",
                   help="shortened settings (also with PANTHER_FAST=1)")
    p.set_defaults(handler=_cmd_study)


def _cmd_study(args: argparse.Namespace) -> int:
    from panther_drake.studies import run_study
    from panther_drake.studies.common import json_ready, write_metrics

    fast = args.fast or os.environ.get("PANTHER_FAST", "") not in ("", "0")
    metrics = run_study(args.name, fast=fast, plot=args.plot)
    if args.metrics:
        write_metrics(metrics, args.metrics)
    summary = {k: v for k, v in json_ready(metrics).items()
               if not isinstance(v, list | dict) or k.startswith("max_")}
    print(json.dumps(summary, indent=2))
    for label, path in (("plot", args.plot), ("metrics", args.metrics)):
        if path:
            print(f"{label}: {Path(path).resolve()}")
    return 0
