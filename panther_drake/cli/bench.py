"""``panther bench [NAME|all]``: the speed benchmarks (numbers in benchmarks/README.md)."""

from __future__ import annotations

import argparse
import inspect
import json
import sys
from pathlib import Path

from panther_drake import catalog
from panther_drake.cli.common import CliError, choice, positive_float, positive_int


def add_parser(subparsers) -> None:
    bench = subparsers.add_parser("bench", help="speed benchmarks")
    bench.add_argument("name", nargs="?", default="all",
                       type=choice("benchmark", (*catalog.BENCHMARKS, "all")),
                       help=f"one of: {', '.join(catalog.BENCHMARKS)}, or all (default)")
    bench.add_argument("--runs", type=positive_int, default=5, help="repetitions (median)")
    bench.add_argument("--json", metavar="FILE", help="write the results as JSON")
    bench.add_argument("--duration", type=positive_float,
                       help="simulated time per run (s), for the benchmarks that simulate")
    bench.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from panther_drake import benchmarks

    names = list(catalog.BENCHMARKS) if args.name == "all" else [args.name]
    results = {}
    for name in names:
        print(f"[bench] {name} ({args.runs} runs)", file=sys.stderr)
        kwargs = {"runs": args.runs}
        if args.duration is not None:
            if "duration" in inspect.signature(benchmarks.get(name)).parameters:
                kwargs["duration"] = args.duration
            elif args.name != "all":
                raise CliError(f"benchmark {name!r} has no --duration")
        results[name] = benchmarks.get(name)(**kwargs)
    text = json.dumps(results, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0
