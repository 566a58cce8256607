"""The ``panther`` command line.

    panther sim stand --duration 3 --record stand.html --metrics stand.json
    panther sim trot-run --metrics run.json --plot run.png
    panther study trot --plot trot.png
    panther plan r1 --terrain parkour --execute
    panther design gearbox --ratio 23.36 --metrics gearbox.json
    panther bench sim --runs 3

Every command prints a short summary and where its files went; ``--metrics FILE`` writes
the metrics as JSON and ``--json`` prints them instead of the summary; ``--quiet`` turns
the progress bars off (:mod:`panther_drake.cli.common`).

Each subcommand lives in a module of this package that builds its parser from
:mod:`panther_drake.catalog` alone and imports the simulation, planning or study code
only when it runs, so that ``panther --help`` and a rejected argument answer before
pydrake is loaded.  Expected errors (unknown names, bad YAML, out-of-range values)
print one line ``panther: error: ...`` and exit with status 2; a trajectory optimization
that does not converge prints its solver's status in one line and exits with status 1;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from panther_drake.cli import bench, design, plan, sim, study
from panther_drake.cli.common import CliError, Parser
from panther_drake.errors import TrajectoryOptimizationError
from panther_drake.progress import set_quiet

__all__ = ["CliError", "main"]

#: The subcommand modules: each has ``add_parser(subparsers)``, whose parser sets
#: ``handler=fn`` with ``fn(args) -> int``.
COMMANDS = (sim, study, plan, design, bench)


class _Version(argparse.Action):
    """``--version``: the installed distribution's version (looked up only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from importlib.metadata import PackageNotFoundError, version

        try:
            text = version("panther-drake")
        except PackageNotFoundError:
            text = "unknown (not installed)"
        print(f"panther {text}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="panther", description="The Panther quadruped, its controllers and "
                    "the jumping planners of the dissertation, on Drake.\n\nRun "
                    "'panther COMMAND --help' for a command's options.")
    parser.add_argument("--version", action=_Version, help="print the version and exit")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        set_quiet(getattr(args, "quiet", False))
        return args.handler(args)
    except TrajectoryOptimizationError as e:  # a failed solve, not bad input
        if debug:
            raise
        print(f"panther: {str(e).strip().splitlines()[0]}", file=sys.stderr)
        return 1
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
