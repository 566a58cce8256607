"""``panther bench [NAME]``: the speed benchmarks (the numbers are in benchmarks/README.md).

::

    panther bench sim --runs 3 --duration 3
    panther bench mpc --quick
    panther bench            # every benchmark, each with its defaults

Each benchmark is a subcommand with its own options; ``--quick`` runs a shortened version
(under a minute on the reference machine) that shows the same numbers with fewer
repetitions.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

from panther_drake import catalog
from panther_drake.cli.common import (
    CliError,
    Parser,
    add_output_options,
    positive_float,
    positive_int,
    report,
    table,
)


@dataclass(frozen=True)
class _Option:
    """A command-line option of a benchmark: ``--flag`` maps to keyword ``kwarg``."""

    flag: str
    kwarg: str
    type: object
    help: str


@dataclass(frozen=True)
class _Bench:
    """What the command line knows of a benchmark before importing it."""

    help: str
    options: tuple[_Option, ...] = ()
    #: Keyword arguments of the ``--quick`` run.
    quick: dict = field(default_factory=dict)
    #: Result keys shown first in the summary.
    headline: tuple[str, ...] = ()


_RUNS = _Option("--runs", "runs", positive_int, "repetitions (median)")
_DURATION = _Option("--duration", "duration", positive_float, "simulated time per run (s)")

BENCHES: dict[str, _Bench] = {
    "stand": _Bench("realtime factor of the stand scenario", (_RUNS, _DURATION),
                    {"runs": 1, "duration": 1.0}, ("realtime_factor_median",)),
    "micp": _Bench("MIQCP (4.19) solve times per terrain, formulation and solver; R2's "
                   "MICP (4.31) on its platform jumps and parkour",
                   (_RUNS, _Option("--time-limit", "time_limit", positive_float,
                                   "CPU seconds per solve")),
                   {"runs": 1, "time_limit": 20.0, "cases": (("step_up", 1),),
                    "formulations": ("hull",), "r2_cases": (),
                     "incumbent_cases": ()}),
    "mpc": _Bench("the RF-MPC step (N = 6, 10) against its QP alone",
                  (_RUNS, _Option("--steps", "steps", positive_int,
                                  "recorded trot problems per pass")),
                  {"runs": 1, "steps": 100, "horizons": (6,), "compile_time": False}),
    "hybrid": _Bench("the hybrid planner's trials (Fig. 5.6) and sweeps (Fig. 5.7)",
                     (_RUNS, _Option("--sweep-runs", "sweep_runs", positive_int,
                                     "seeds per sweep point (default: --runs)")),
                     {"runs": 1, "sweeps": False, "micp": False, "max_time": 10.0}),
    "sim": _Bench("the trot-walk stack's CPU per step over one plant step's",
                  (_RUNS, _DURATION), {"runs": 1, "duration": 1.0},
                  ("stack_over_plant_step", "plant_step_cpu_median_ms")),
    "maneuvers": _Bench("the squat jump's wrench QP step (12 variables) per back end and the "
                        "maneuvers' TO solve times",
                        (_RUNS, _Option("--problems", "problems", positive_int,
                                        "recorded push-off QPs per pass")),
                        {"runs": 1, "problems": 100, "quick": True}),
    "startup": _Bench("'panther --help' and a rejected argument against 'import numpy'",
                      (_RUNS,), {"runs": 3}, ("help_over_numpy", "rejected_over_numpy")),
    "monte-carlo": _Bench("Monte-Carlo trials per CPU-hour on Dask at 1, 2 (and --workers) "
                          "LocalCluster workers, and the scaling efficiency",
                          (_Option("--trials", "trials", positive_int, "trials per worker "
                                   "count"), _DURATION,
                           _Option("--workers", "workers", positive_int,
                                   "a third worker count besides 1 and 2")),
                          {"trials": 4, "duration": 2.0},
                          ("workers_1.trials_per_cpu_hour", "workers_2.trials_per_cpu_hour",
                           "workers_2.efficiency")),
}
assert tuple(BENCHES) == catalog.BENCHMARKS


def add_parser(subparsers) -> None:
    bench = subparsers.add_parser(
        "bench", help="speed benchmarks",
        description="Speed benchmarks; 'panther bench NAME --help' shows one's options. "
                    "Without NAME every benchmark runs with its defaults.")
    add_output_options(bench)
    bench.add_argument("--quick", action="store_true",
                       help="a shortened run of every benchmark (about a minute each)")
    bench.set_defaults(handler=run, name=None)
    sub = bench.add_subparsers(dest="name", parser_class=Parser, metavar="NAME")
    for name, spec in BENCHES.items():
        p = sub.add_parser(name, help=spec.help, description=f"panther bench {name}: "
                           f"{spec.help}.")
        for option in spec.options:
            p.add_argument(option.flag, dest=option.kwarg, type=option.type,
                           help=option.help + " (default: the benchmark's)")
        p.add_argument("--quick", action="store_true",
                       help="a shortened run (under a minute on the reference machine)")
        add_output_options(p)
        p.set_defaults(handler=run)


def _kwargs(name: str, args: argparse.Namespace) -> dict:
    spec = BENCHES[name]
    kwargs = dict(spec.quick) if args.quick else {}
    for option in spec.options:
        value = getattr(args, option.kwarg, None)
        if value is not None:
            kwargs[option.kwarg] = value
    if name == "hybrid" and "runs" in kwargs and "sweep_runs" not in kwargs:
        kwargs["sweep_runs"] = kwargs["runs"]  # --runs shortens the sweeps too
    return kwargs


def _scalars(result: dict, prefix: str = "") -> list[tuple[str, object]]:
    """The scalar entries of a (nested) result, with dotted names."""
    rows = []
    for key, value in result.items():
        if isinstance(value, dict):
            rows += _scalars(value, f"{prefix}{key}.")
        elif isinstance(value, bool | int | float | str):
            rows.append((f"{prefix}{key}", value))
    return rows


def summary(results: dict, limit: int = 8) -> list[str]:
    """Per benchmark: its headline numbers, then other scalars, at most ``limit`` rows."""
    lines = []
    for name, result in results.items():
        rows = dict(_scalars(result))
        first = [(k, rows.pop(k)) for k in BENCHES[name].headline if k in rows]
        shown = (first + list(rows.items()))[:limit]
        lines += [f"panther bench {name}", *table(shown)]
        if len(first) + len(rows) > len(shown):
            lines.append(f"  ... {len(first) + len(rows) - len(shown)} more numbers with "
                         "--metrics or --json")
    return lines


def run(args: argparse.Namespace) -> int:
    from panther_drake import benchmarks

    names = list(catalog.BENCHMARKS) if args.name is None else [args.name]
    results = {}
    for name in names:
        try:
            results[name] = benchmarks.get(name)(**_kwargs(name, args))
        except TypeError as e:  # an option the benchmark does not take
            raise CliError(f"panther bench {name}: {e}") from None
    report(args, results, summary(results))
    return 0
