"""``panther study NAME [--plot FILE.png|svg|pdf] [--metrics FILE.json] [--fast] [--runs N]``.

The Monte-Carlo study (``panther study monte-carlo``) takes more::

    panther study monte-carlo --scenario trot-walk --runs 50 --seed 0 --workers 2 \\
        --out mc-trot --plot mc-trot.png [--perturbations FILE.yaml] [--duration T] \\
        [--speed V] [--scheduler tcp://host:8786] [--in-process] [--trial K]

and ``robustness`` (its preset) takes ``--trials``, ``--workers``, ``--seed`` and
``--scheduler``.
"""

from __future__ import annotations

import argparse
import os

from panther_drake import catalog
from panther_drake.cli.common import (
    add_output_options,
    add_plot_option,
    choice,
    plot_path,
    positive_float,
    positive_int,
    report,
    table,
)

__all__ = ["add_parser"]


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def add_parser(subparsers) -> None:
    """Adds the ``study`` subcommand."""
    lines = "; ".join(f"{k}: {v}" for k, v in catalog.STUDIES.items())
    p = subparsers.add_parser("study", help="simulation studies of Chapter 3",
                              description=f"Studies: {lines}.")
    p.add_argument("name", type=choice("study", tuple(catalog.STUDIES)),
                   help=f"one of: {', '.join(catalog.STUDIES)}")
    add_plot_option(p, "the study's figure")
    p.add_argument("--fast", action="store_true",
                   help="shortened settings (also with PANTHER_FAST=1)")
    p.add_argument("--runs", type=positive_int,
                   help=f"number of seeded trials: backflip-trials 1..{catalog.MAX_STUDY_RUNS} "
                        f"(default 10), monte-carlo 1..{catalog.MAX_MONTE_CARLO_RUNS} "
                        "(default 50)")
    mc = p.add_argument_group("monte-carlo and robustness")
    mc.add_argument("--scenario", type=choice("locomotion scenario",
                                              catalog.LOCOMOTION_SCENARIOS),
                    default="trot-walk", help="monte-carlo: the scenario (default trot-walk)")
    mc.add_argument("--seed", type=_seed, default=0, help="master seed (default 0)")
    mc.add_argument("--workers", type=positive_int,
                    help="local worker processes (monte-carlo: a Dask LocalCluster, "
                         "default 2)")
    mc.add_argument("--scheduler", metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://host:port) instead of local "
                         "workers")
    mc.add_argument("--in-process", action="store_true",
                    help="monte-carlo: run the trials in this process, in order (no Dask)")
    mc.add_argument("--perturbations", metavar="FILE.yaml",
                    help="monte-carlo: the perturbation model's overrides (YAML)")
    mc.add_argument("--out", metavar="DIR",
                    help="monte-carlo: stream the trials to DIR/trials.jsonl (the config in "
                         "DIR/config.json); a re-run resumes")
    mc.add_argument("--duration", type=positive_float,
                    help="monte-carlo: simulated time per trial (s; default the scenario's)")
    mc.add_argument("--speed", type=positive_float,
                    help="monte-carlo: commanded planar speed (m/s; default the scenario's)")
    mc.add_argument("--trial", type=_seed, metavar="K",
                    help="monte-carlo: re-run trial K of the study in --out alone")
    mc.add_argument("--trials", type=positive_int,
                    help="robustness: number of trials (default 20)")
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


_MC_ONLY = ("perturbations", "out", "duration", "speed", "trial", "in_process")


def _cmd_study(args: argparse.Namespace) -> int:
    from panther_drake.cli.common import CliError

    args.plot = plot_path(args)
    given = {k for k in (*_MC_ONLY, "trials", "workers", "scheduler")
             if getattr(args, k) not in (None, False)}
    if args.name == "monte-carlo":
        if "trials" in given:
            raise CliError("--trials is for robustness; monte-carlo takes --runs")
        return _cmd_monte_carlo(args)
    if args.name == "robustness":
        bad = given & set(_MC_ONLY)
        if bad or args.runs is not None:
            raise CliError(f"robustness takes --trials, --workers, --seed, --scheduler, not "
                           f"--{sorted(bad or {'runs'})[0].replace('_', '-')}")
        return _cmd_robustness(args)
    if given or args.seed:
        raise CliError(f"--{sorted(given or {'seed'})[0].replace('_', '-')} is for "
                       f"monte-carlo and robustness, not {args.name!r}")
    if args.runs is not None and args.name not in ("backflip-trials",):
        raise CliError(f"--runs is only for backflip-trials and monte-carlo, not {args.name!r}")
    if args.runs is not None and args.runs > catalog.MAX_STUDY_RUNS:
        raise CliError(f"--runs: at most {catalog.MAX_STUDY_RUNS} runs, got {args.runs}")
    from panther_drake.studies import run_study

    fast = args.fast or os.environ.get("PANTHER_FAST", "") not in ("", "0")
    metrics = run_study(args.name, fast=fast, plot=args.plot, runs=args.runs)
    report(args, metrics, summary(args.name, metrics), {"plot": args.plot})
    return 0


def _cmd_robustness(args: argparse.Namespace) -> int:
    import dataclasses

    from panther_drake.parallel import default_workers
    from panther_drake.sim import robustness

    fast = args.fast or os.environ.get("PANTHER_FAST", "") not in ("", "0")
    config = (robustness.RobustnessConfig(trials=3, duration=5.0) if fast
              else robustness.RobustnessConfig())
    config = dataclasses.replace(config, seed=args.seed,
                                 trials=args.trials or config.trials).validate()
    workers = args.workers or min(default_workers(), config.trials)
    metrics = robustness.run_trials(config, workers=workers, scheduler=args.scheduler)
    if args.plot:
        robustness.plot(metrics, args.plot)
    report(args, metrics, summary("robustness", metrics), {"plot": args.plot})
    return 0


def _cmd_monte_carlo(args: argparse.Namespace) -> int:
    from panther_drake.cli.common import CliError
    from panther_drake.sim import monte_carlo

    if args.trial is not None:
        if not args.out:
            raise CliError("--trial K re-runs trial K of the study in --out DIR: give --out")
        row = monte_carlo.rerun_trial(args.out, args.trial)
        lines = [f"panther study monte-carlo --trial {args.trial}: "
                 f"{'success' if row['success'] else 'FAILED: ' + ', '.join(row['failed'])}",
                 *table([(k, row[k]) for k in monte_carlo.KEPT if k in row
                         and k != "degraded_reasons"])]
        report(args, row, lines)
        return 0
    if args.runs is not None and args.runs > catalog.MAX_MONTE_CARLO_RUNS:
        raise CliError(f"--runs: at most {catalog.MAX_MONTE_CARLO_RUNS}, got {args.runs}")
    if args.scheduler and (args.workers or args.in_process):
        raise CliError("--scheduler uses the cluster's workers: drop --workers/--in-process")
    fast = args.fast or os.environ.get("PANTHER_FAST", "") not in ("", "0")
    runs = args.runs or (2 if fast else 50)
    duration = args.duration if args.duration is not None else (5.0 if fast else None)
    config = monte_carlo.study_config(args.scenario, runs=runs, seed=args.seed,
                                      duration=duration, speed=args.speed,
                                      perturbations=args.perturbations)
    metrics = monte_carlo.run_study(
        config, out=args.out, workers=args.workers or 2, scheduler=args.scheduler,
        backend="inline" if args.in_process else "dask", plot_path=args.plot)
    lines = monte_carlo.table_lines(metrics)
    if metrics["skipped"]:
        lines.append(f"  resumed: {len(metrics['skipped'])} trials were in {args.out}, "
                     f"ran {len(metrics['ran'])}")
    report(args, metrics, lines, {"plot": args.plot, "trials": args.out and os.path.join(
        args.out, monte_carlo.TRIALS_FILE)})
    return 0
