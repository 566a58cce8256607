"""Robustness of the walking trot on the full control stack: seeded trials, each with a
random lateral push and a mass error of the plant against the controllers' model.

Each trial is ``trot-walk`` (0.5 m/s, Table B.2 timing and weights) in which the plant's
total mass is off by ``U(-mass_error, +mass_error)`` of the robot's nominal mass and a
``push_duration`` push of ``U(0, max_push)`` N acts on the base at its origin, along
``+y`` or ``-y`` (world; the robot walks along ``x``), starting at a uniform time between
0.5 s after the ramp and 2 s before the end.  27 N is the push of the thesis' Section 3.3.4
study; the acceptance is that at least 19 of 20 such trials do not fall.

The trials are independent: :func:`run_trials` fans them out with
:func:`panther_drake.parallel.run_tasks` (local processes or Dask).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panther_drake.parallel import run_tasks, task_seeds

MAX_PUSH_N = 27.0  # N, the push of Section 3.3.4 (Fig. 3.6)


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


def draw_trials(config: RobustnessConfig = RobustnessConfig()) -> list[Trial]:
    """The seeded trials of ``config`` (the same list for the same config)."""
    from panther_drake.sim.scenario import trot_walk

    config.validate()
    base = trot_walk()
    first = base.command.ramp_end() + 0.5
    last = config.duration - 2.0
    if last <= first:
        raise ValueError(f"duration {config.duration} s leaves no time for a push after the "
                         f"ramp (ends {base.command.ramp_end()} s) and 2 s of recovery")
    trials = []
    for i, s in enumerate(task_seeds(config.seed, config.trials)):
        rng = np.random.default_rng(s)
        magnitude = rng.uniform(0.0, config.max_push)
        sign = rng.choice([-1.0, 1.0])
        trials.append(Trial(index=i, push_start=float(rng.uniform(first, last)),
                            push_force_y=float(sign * magnitude),
                            mass_error=float(rng.uniform(-config.mass_error,
                                                         config.mass_error)),
                            duration=config.duration, push_duration=config.push_duration))
    return trials


def trial_scenario(trial: Trial):
    """The ``trot-walk`` :class:`LocomotionScenario` of ``trial``."""
    from panther_drake.sim.scenario import trot_walk
    from panther_drake.systems.push import PushConfig

    push = PushConfig(start_time=trial.push_start, duration=trial.push_duration,
                      force=[0.0, trial.push_force_y, 0.0])
    return dataclasses.replace(trot_walk(f"trot-walk-push-{trial.index}"),
                               duration=trial.duration, pushes=[push],
                               mass_error=trial.mass_error).validate()


def run_trial(trial: Trial) -> dict:
    """Simulates one trial (a pure function of ``trial``, for process pools); returns
    the trial's data and its main metrics."""
    from panther_drake.sim.run import simulate_locomotion

    metrics, handles = simulate_locomotion(trial_scenario(trial))
    x = handles.logs["true_body"]
    t = handles.logs["t"][:len(x)]
    after = t >= trial.push_start
    return {
        **dataclasses.asdict(trial),
        "fell": metrics["fell"],
        "max_abs_roll_rad": metrics["max_abs_roll_rad"],
        "max_abs_pitch_rad": metrics["max_abs_pitch_rad"],
        "velocity_rms_error_mps": metrics["velocity_rms_error_mps"],
        "max_lateral_speed_after_push_mps": float(np.max(np.abs(x[after, 4]))),
        "final_base_height_m": metrics["final_base_height_m"],
        "realtime_factor": metrics["realtime_factor"],
    }


def run_trials(config: RobustnessConfig = RobustnessConfig(), workers: int | None = 1,
               scheduler: str | None = None, progress: bool | None = None) -> dict:
    """Runs every trial of ``config``; returns the summary and the per-trial rows."""
    trials = draw_trials(config)
    rows = run_tasks(run_trial, trials, workers=workers, scheduler=scheduler,
                     progress=progress, desc="trot-walk push trials")
    fell = [r["index"] for r in rows if r["fell"]]
    return {
        "config": dataclasses.asdict(config),
        "trials": len(rows),
        "not_fallen": len(rows) - len(fell),
        "fallen_trials": fell,
        "max_abs_roll_rad": max(r["max_abs_roll_rad"] for r in rows),
        "max_abs_pitch_rad": max(r["max_abs_pitch_rad"] for r in rows),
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
