"""The ``panther`` command line.

::

    panther sim stand --duration 3 --record stand.html --metrics stand.json
    panther sim r1-stand --record r1.html
    panther sim trot-run --metrics run.json --plot run.png
    panther sim trot-walk --teleop --duration 120
    panther design gearbox --ratio 23.36 --json gearbox.json
    panther bench stand --runs 5

Expected errors (unknown scenario, bad YAML, out-of-range values) print one
line ``panther: error: ...`` and exit with status 2; ``--debug`` shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

#: Modules that add their own subcommands (``panther study``, ``panther plan``):
#: each has ``add_parser(subparsers)``, which adds one subcommand whose parser
#: calls ``set_defaults(handler=fn)`` with ``fn(args) -> int``, and may raise
#: :class:`CliError` or ValueError for a one-line error.
PLUGIN_MODULES: tuple[str, ...] = ("panther_drake.planning.cli", "panther_drake.studies.cli")


class CliError(Exception):
    """An error to report to the user in one line."""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line too."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(f"{self.prog}: error: {message}")


def _build_parser() -> argparse.ArgumentParser:
    from panther_drake.sim.scenarios import SCENARIOS

    parser = _Parser(prog="panther", description=__doc__.split("\n\n")[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("sim", help="simulate a scenario on the full MultibodyPlant")
    sim.add_argument("scenario", help=f"one of: {', '.join(SCENARIOS)}")
    sim.add_argument("--duration", type=_positive_float, help="simulated time (s)")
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

    design = sub.add_parser("design", help="actuator design tools (Section 2.2)")
    design_sub = design.add_subparsers(dest="what", required=True, parser_class=_Parser)
    gearbox = design_sub.add_parser("gearbox", help="gear ratio, inertia, gear-teeth IP (2.8)")
    gearbox.add_argument("--ratio", type=_positive_float, default=23.36,
                         help="desired gear ratio (default 23.36, Section 2.2.2)")
    gearbox.add_argument("--json", metavar="FILE", help="write the report as JSON")

    bench = sub.add_parser("bench", help="speed benchmarks")
    bench.add_argument("name", nargs="?", default="all", help="benchmark name or 'all'")
    bench.add_argument("--runs", type=_positive_int, default=5, help="repetitions (median)")
    bench.add_argument("--json", metavar="FILE", help="write the results as JSON")
    bench.add_argument("--duration", type=_positive_float,
                       help="simulated time per run (s), for the benchmarks that simulate")

    sim.set_defaults(handler=_cmd_sim)
    gearbox.set_defaults(handler=_cmd_design)
    bench.set_defaults(handler=_cmd_bench)
    for module_name in PLUGIN_MODULES:
        importlib.import_module(module_name).add_parser(sub)
    return parser


def _cmd_sim(args: argparse.Namespace) -> int:
    from panther_drake.sim.run import write_metrics
    from panther_drake.sim.scenarios import SCENARIOS, run_scenario

    if args.scenario not in SCENARIOS:
        raise CliError(f"unknown scenario {args.scenario!r}; choose one of {', '.join(SCENARIOS)}")
    meshcat = None
    if args.teleop:
        args.meshcat = True
    if args.meshcat:
        from panther_drake.sim.run import make_meshcat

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
            "max_abs_roll_rad", "max_abs_pitch_rad", "realtime_factor")
    print(", ".join(f"{k}={metrics[k]:.4g}" if isinstance(metrics[k], float) else
                    f"{k}={metrics[k]}" for k in keys if k in metrics))
    for label, path in (("recording", args.record), ("metrics", args.metrics),
                        ("plot", args.plot)):
        if path:
            print(f"{label}: {Path(path).resolve()}")
    if meshcat is not None and sys.stdin.isatty():
        input("The scene stays up in Meshcat; press Enter to exit. ")
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from panther_drake.robots.actuator import gearbox_report

    report = gearbox_report(args.ratio)
    text = json.dumps(report, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from panther_drake.benchmarks import BENCHMARKS

    names = list(BENCHMARKS) if args.name == "all" else [args.name]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise CliError(f"unknown benchmark {unknown[0]!r}; choose one of "
                       f"{', '.join(BENCHMARKS)} or 'all'")
    results = {}
    for name in names:
        print(f"[bench] {name} ({args.runs} runs)", file=sys.stderr)
        kwargs = {"runs": args.runs}
        if args.duration is not None:
            if "duration" in inspect.signature(BENCHMARKS[name]).parameters:
                kwargs["duration"] = args.duration
            elif args.name != "all":
                raise CliError(f"benchmark {name!r} has no --duration")
        results[name] = BENCHMARKS[name](**kwargs)
    text = json.dumps(results, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        args = _build_parser().parse_args(argv)
        return args.handler(args)
    except (CliError, ValueError, OSError) as e:
        if debug:
            raise
        message = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        if not message.startswith("panther"):
            message = f"panther: error: {message}"
        print(message, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
