"""``panther study NAME [--plot FILE.png] [--metrics FILE.json] [--fast] [--runs N]``."""

from __future__ import annotations

import argparse
import os

from panther_drake import catalog
from panther_drake.cli.common import add_output_options, choice, positive_int, report, table

__all__ = ["add_parser"]


def add_parser(subparsers) -> None:
    """Adds the ``study`` subcommand."""
    lines = "; ".join(f"{k}: {v}" for k, v in catalog.STUDIES.items())
    p = subparsers.add_parser("study", help="simulation studies of Chapter 3",
                              description=f"Studies: {lines}.")
    p.add_argument("name", type=choice("study", tuple(catalog.STUDIES)),
                   help=f"one of: {', '.join(catalog.STUDIES)}")
    p.add_argument("--plot", metavar="FILE.png", help="write the figure")
    p.add_argument("--fast", action="store_true",
                   help="shortened settings (also with PANTHER_FAST=1)")
    p.add_argument("--runs", type=_runs,
                   help=f"number of seeded trials, 1..{catalog.MAX_STUDY_RUNS} "
                        "(backflip-trials; default 10)")
    add_output_options(p)
    p.set_defaults(handler=_cmd_study)


def summary(name: str, metrics: dict, limit: int = 12) -> list[str]:
    """The study's scalar metrics as a table (at most ``limit`` rows; the rest are in the
    ``--metrics`` file)."""
    from panther_drake.outputs import json_ready

    rows = [(k, v) for k, v in json_ready(metrics).items()
            if isinstance(v, bool | int | float | str) or v is None]
    lines = [f"panther study {name}", *table(rows[:limit])]
    if len(rows) > limit:
        lines.append(f"  ... {len(rows) - limit} more numbers with --metrics or --json")
    return lines


def _runs(text: str) -> int:
    n = positive_int(text)
    if n > catalog.MAX_STUDY_RUNS:
        raise argparse.ArgumentTypeError(f"at most {catalog.MAX_STUDY_RUNS} runs, got {n}")
    return n


def _cmd_study(args: argparse.Namespace) -> int:
    from panther_drake.cli.common import CliError

    if args.runs is not None and args.name not in ("backflip-trials",):
        raise CliError(f"--runs is only for backflip-trials, not {args.name!r}")
    from panther_drake.studies import run_study

    fast = args.fast or os.environ.get("PANTHER_FAST", "") not in ("", "0")
    metrics = run_study(args.name, fast=fast, plot=args.plot, runs=args.runs)
    report(args, metrics, summary(args.name, metrics), {"plot": args.plot})
    return 0
