"""Robustness of the walking trot on the full control stack: seeded trials, each with a
random lateral push and a mass error of the plant against the controllers' model.

Each trial is ``trot-walk`` (0.5 m/s, Table B.2 timing and weights) in which the plant's
total mass is off by ``U(-mass_error, +mass_error)`` of the robot's nominal mass and a
``push_duration`` push of ``U(0, max_push)`` N acts on the base at its origin, along
``+y`` or ``-y`` (world; the robot walks along ``x``), starting at a uniform time between
0.5 s after the ramp and 2 s before the end.  27 N is the push of the thesis' Section 3.3.4
study; the acceptance is that at least 19 of 20 such trials do not fall.

The study is a preset of the Monte-Carlo study (:func:`preset`,
:mod:`panther_drake.sim.monte_carlo`): only its mass and lateral push terms, drawn as this
study always drew them; the trials fan out on Dask (or run in this process with
``workers=1``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panther_drake.parallel import task_seeds
from panther_drake.sim.perturbations import MAX_PUSH_N, PerturbationConfig

__all__ = ["MAX_PUSH_N", "RobustnessConfig", "Trial", "draw_trials", "plot", "preset",
           "run_trial", "run_trials", "trial_scenario"]


@dataclass(frozen=True)
class RobustnessConfig:
    """How the trials are drawn.

    Attributes:
        trials: number of seeded trials.
        seed: master seed (each trial gets its own from it).
        duration: simulated time per trial (s).
        max_push: largest push force (N).
        push_duration: how long a push lasts (s).
        mass_error: the plant's mass error is drawn from ``U(-mass_error, mass_error)``.
    """

    trials: int = 20
    seed: int = 0
    duration: float = 10.0
    max_push: float = MAX_PUSH_N
    push_duration: float = 0.1
    mass_error: float = 0.1

    def validate(self) -> RobustnessConfig:
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")
        if not self.duration > 0 or not self.push_duration > 0:
            raise ValueError("duration and push_duration must be positive")
        if not 0 <= self.max_push < 1e3 or not 0 <= self.mass_error < 0.5:
            raise ValueError("max_push must be in [0, 1000) N and mass_error in [0, 0.5)")
        return self


@dataclass(frozen=True)
class Trial:
    """One drawn trial: push start (s), lateral force (N, signed, world y), mass error."""

    index: int
    push_start: float
    push_force_y: float
    mass_error: float
    duration: float
    push_duration: float


def preset(config: RobustnessConfig = RobustnessConfig()):
    """The Monte-Carlo study of ``config``: ``trot-walk`` with only the mass error and
    the lateral push of ``U(0, max_push)`` N at the base origin
    (:class:`~panther_drake.sim.monte_carlo.StudyConfig`)."""
    from panther_drake.sim.monte_carlo import StudyConfig

    config.validate()
    p = PerturbationConfig.none()
    p.mass = dataclasses.replace(p.mass, enabled=True, mass=config.mass_error, inertia=0.0,
                                 com_offset=0.0)
    p.push = dataclasses.replace(p.push, enabled=True, max_force=config.max_push,
                                 duration=config.push_duration, direction="lateral",
                                 point_fraction=0.0, start_after_ramp=0.5, recovery=2.0)
    return StudyConfig(scenario="trot-walk", runs=config.trials, seed=config.seed,
                       duration=config.duration, perturbations=p)


def _trial(index: int, d, config: RobustnessConfig) -> Trial:
    return Trial(index=index, push_start=float(d.push_start),
                 push_force_y=float(d.push_force[1]), mass_error=float(d.mass_error),
                 duration=config.duration, push_duration=config.push_duration)


def draw_trials(config: RobustnessConfig = RobustnessConfig()) -> list[Trial]:
    """The seeded trials of ``config`` (the same list for the same config).

    Raises:
        ValueError: the duration leaves no time for a push after the ramp and 2 s of
            recovery.
    """
    from panther_drake.sim.monte_carlo import TrialTask, _trial_draw

    study = preset(config)
    nominal = study.nominal()
    return [_trial(i, _trial_draw(TrialTask(i, s, study), nominal), config)
            for i, s in enumerate(task_seeds(config.seed, config.trials))]


def trial_scenario(trial: Trial):
    """The ``trot-walk`` :class:`LocomotionScenario` of ``trial``."""
    from panther_drake.sim.scenario import trot_walk
    from panther_drake.systems.push import PushConfig

    push = PushConfig(start_time=trial.push_start, duration=trial.push_duration,
                      force=[0.0, trial.push_force_y, 0.0])
    return dataclasses.replace(trot_walk(f"trot-walk-push-{trial.index}"),
                               duration=trial.duration, pushes=[push],
                               mass_error=trial.mass_error).validate()


def _legacy_row(row: dict, config: RobustnessConfig) -> dict:
    """A Monte-Carlo result line with this study's keys first."""
    d = row["draw"]
    return {"index": row["index"], "push_start": d["push_start"],
            "push_force_y": d["push_force"][1], "mass_error": d["mass_error"],
            "duration": config.duration, "push_duration": config.push_duration, **row}


def run_trial(trial: Trial) -> dict:
    """Simulates one trial; returns the trial's data and its main metrics (the
    Monte-Carlo result line, :func:`panther_drake.sim.monte_carlo.run_trial`)."""
    from panther_drake.sim.monte_carlo import TrialTask
    from panther_drake.sim.monte_carlo import run_trial as mc_trial
    from panther_drake.sim.perturbations import Draw

    config = RobustnessConfig(duration=trial.duration, push_duration=trial.push_duration)
    d = Draw(seed=0, mass_error=trial.mass_error, push_start=trial.push_start,
             push_duration=trial.push_duration, push_force=[0.0, trial.push_force_y, 0.0],
             push_point=[0.0, 0.0, 0.0])
    study = dataclasses.replace(preset(config), runs=trial.index + 1)
    return _legacy_row(mc_trial(TrialTask(trial.index, 0, study), d), config)


def run_trials(config: RobustnessConfig = RobustnessConfig(), workers: int | None = 1,
               scheduler: str | None = None, progress: bool | None = None,
               out: str | Path | None = None) -> dict:
    """Runs every trial of ``config`` (``workers=1``: in this process; more: a Dask
    LocalCluster; ``out``: stream and resume there); returns the summary and the
    per-trial rows (with the Monte-Carlo summary's success rate and criteria)."""
    from panther_drake.parallel import default_workers
    from panther_drake.sim.monte_carlo import run_study

    workers = default_workers() if workers is None else workers
    inline = workers == 1 and scheduler is None
    summary = run_study(preset(config), out=out, workers=workers, scheduler=scheduler,
                        backend="inline" if inline else "dask", progress=progress)
    rows = [_legacy_row(r, config) for r in summary.pop("rows")]
    fell = [r["index"] for r in rows if r.get("fell", True)]
    return {
        **summary,
        "config": dataclasses.asdict(config),
        "trials": len(rows),
        "not_fallen": len(rows) - len(fell),
        "fallen_trials": fell,
        "max_abs_roll_rad": max(r.get("max_abs_roll_rad", np.nan) for r in rows),
        "max_abs_pitch_rad": max(r.get("max_abs_pitch_rad", np.nan) for r in rows),
        "rows": rows,
    }


def plot(summary: dict, path: str | Path) -> Path:
    """Per trial: push force vs the largest lateral speed after it and the peak roll;
    fallen trials in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from panther_drake.outputs import save_figure

    rows = summary["rows"]
    force = np.array([r["push_force_y"] for r in rows])
    fell = np.array([r["fell"] for r in rows])
    colors = np.where(fell, "tab:red", "tab:blue")
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, label in (
            (axes[0], "max_lateral_speed_after_push_mps", "max |v_y| after push (m/s)"),
            (axes[1], "max_abs_roll_rad", "max |roll| (rad)"),
            (axes[2], "max_abs_pitch_rad", "max |pitch| (rad)")):
        ax.scatter(force, [r[key] for r in rows], c=colors)
        ax.set_xlabel("push force, world y (N)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"trot-walk, {summary['trials']} trials with a 0.1 s push and a mass "
                 f"error: {summary['not_fallen']} did not fall (red: fell)")
    fig.tight_layout()
    return save_figure(fig, path)
