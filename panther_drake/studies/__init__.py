"""The simulation studies of Chapter 3, each run by ``panther study NAME`` (on the SRB
model; ``robustness`` on the full control stack).

Every study returns a metrics dict (what a user and a test judge it by) and
can write a PNG reproducing its thesis figure; see :data:`STUDIES`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from panther_drake import catalog

__all__ = ["STUDIES", "run_study"]


def _singularity(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.studies import singularity

    m = singularity.run(fast=fast)
    if plot:
        singularity.plot(m, plot)
    return m


def _trot(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.studies import trot

    m, log = trot.run(fast=fast)
    if plot:
        trot.plot(log, plot)
    return m


def _bound(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.studies import bound

    m, log = bound.run(fast=fast)
    if plot:
        bound.plot(log, plot)
    return m


def _linearization(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.studies import linearization

    m, logs = linearization.run(fast=fast)
    if plot:
        linearization.plot(logs, plot)
    return m


def _twist_jump(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.studies import twist_jump

    m, data = twist_jump.run(fast=fast)
    if plot:
        twist_jump.plot(data, plot)
    return m


def _robustness(fast: bool, plot: str | Path | None) -> dict:
    from panther_drake.parallel import default_workers
    from panther_drake.sim import robustness

    config = (robustness.RobustnessConfig(trials=3, duration=5.0) if fast
              else robustness.RobustnessConfig())
    m = robustness.run_trials(config, workers=min(default_workers(), config.trials),
                              progress=None)
    if plot:
        robustness.plot(m, plot)
    return m


def _monte_carlo(fast: bool, plot: str | Path | None, runs: int | None = None) -> dict:
    from panther_drake.parallel import default_workers
    from panther_drake.sim import monte_carlo

    runs = runs if runs is not None else (2 if fast else 50)
    config = monte_carlo.study_config("trot-walk", runs=runs,
                                      duration=5.0 if fast else None)
    return monte_carlo.run_study(config, workers=min(default_workers(), runs),
                                 plot_path=plot)


def _backflip_trials(fast: bool, plot: str | Path | None, runs: int | None = None) -> dict:
    from panther_drake.parallel import default_workers
    from panther_drake.sim import backflip_trials

    runs = runs if runs is not None else (2 if fast else 10)
    m, data = backflip_trials.run_trials(runs, workers=min(default_workers(), runs + 2),
                                         perturbed=True, ea_mpc=not fast)
    if plot:
        backflip_trials.plot(data, plot)
    return m


#: The studies that take ``--runs``.
RUNS_STUDIES = ("monte-carlo", "backflip-trials")

#: name -> function(fast, plot_path) -> metrics; the names and their descriptions are
#: :data:`panther_drake.catalog.STUDIES`.
STUDIES: dict[str, Callable[[bool, str | Path | None], dict]] = {
    "singularity": _singularity,
    "trot": _trot,
    "bound": _bound,
    "linearization": _linearization,
    "twist-jump": _twist_jump,
    "robustness": _robustness,
    "monte-carlo": _monte_carlo,
    "backflip-trials": _backflip_trials,
}
assert tuple(STUDIES) == tuple(catalog.STUDIES)


def run_study(name: str, fast: bool = False, plot: str | Path | None = None,
              runs: int | None = None) -> dict:
    """Run study ``name``; writes the PNG to ``plot`` if given; returns the metrics.
    ``runs``: the number of trials of the studies of :data:`RUNS_STUDIES`.

    Raises:
        ValueError: an unknown study, or ``runs`` for a study without trials.
    """
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; choose one of {', '.join(STUDIES)}")
    if runs is not None:
        if name not in RUNS_STUDIES:
            raise ValueError(f"study {name!r} has no --runs (only {', '.join(RUNS_STUDIES)})")
        return STUDIES[name](fast, plot, runs=runs)
    return STUDIES[name](fast, plot)
