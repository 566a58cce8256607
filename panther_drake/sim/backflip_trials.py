"""Ten controlled tumbles (Fig. 3.16): seeded trials of ``panther sim backflip``, the
perturbed case and the Euler-angle MPC on the same reference.

Each trial is the ``backflip`` scenario (the 80 mm stage, the RF-MPC) whose sensors draw
their noise from their own seed (``SensorConfig.seed``, the IMU's and encoders' white noise
and the same biases): the spread of Fig. 3.16's ten hardware trials, here from the
measurement noise alone.  The perturbed case raises the stage to 130 mm with the 80 mm
reference (Section 3.5.4); the EA-MPC case runs :class:`~panther_drake.systems.
maneuver_mpc.EaMpcController` with the same weights, reference and seed as trial 0.

The runs are independent: :func:`run_trials` fans them out with
:func:`panther_drake.parallel.run_tasks`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panther_drake.catalog import MAX_STUDY_RUNS
from panther_drake.parallel import run_tasks

__all__ = ["MAX_RUNS", "BackflipTask", "run_trial", "run_trials"]

#: The largest number of runs (the command line's bound).
MAX_RUNS = MAX_STUDY_RUNS
#: The thesis' perturbed stage (m), Section 3.5.4.
PERTURBED_STAGE = 0.13


@dataclass(frozen=True)
class BackflipTask:
    """One run: the sensors' seed, the plant's stage (m), the MPC, a label."""

    label: str
    seed: int
    stage_height: float = 0.08
    controller: str = "rf-mpc"


def run_trial(task: BackflipTask) -> dict:
    """Runs one tumble; returns its metrics and the series of Fig. 3.16
    (:func:`panther_drake.sim.run.backflip_series`) under ``series``."""
    from panther_drake.sim.run import backflip_series, simulate_backflip
    from panther_drake.sim.scenario import BackflipScenario

    sc = BackflipScenario(stage_height=task.stage_height, controller=task.controller)
    sc.stack.sensors = dataclasses.replace(sc.stack.sensors, seed=int(task.seed))
    metrics, handles = simulate_backflip(sc)
    metrics.update({"label": task.label, "seed": task.seed})
    metrics["series"] = {k: np.asarray(v) for k, v in backflip_series(handles).items()}
    return metrics


def run_trials(runs: int = 10, seed: int = 0, workers: int | None = 1,
               perturbed: bool = True, ea_mpc: bool = True,
               progress: bool | None = None) -> tuple[dict, dict]:
    """``runs`` seeded trials (seeds ``seed .. seed + runs - 1``), the 130 mm case and the
    EA-MPC case; returns ``(metrics, data)``: the counts and extremes, each run's numbers
    (``rows``, without the series), and in ``data`` the series for the figure.

    Raises:
        ValueError: ``runs`` outside ``1 .. MAX_RUNS``.
    """
    if int(runs) != runs or not 1 <= runs <= MAX_RUNS:
        raise ValueError(f"runs must be an integer in 1..{MAX_RUNS}, got {runs!r}")
    tasks = [BackflipTask(f"trial {i}", seed + i) for i in range(int(runs))]
    if perturbed:
        tasks.append(BackflipTask("130 mm stage", seed, PERTURBED_STAGE))
    if ea_mpc:
        tasks.append(BackflipTask("EA-MPC", seed, 0.08, "ea-mpc"))
    results = run_tasks(run_trial, tasks, workers=workers, progress=progress,
                        desc="backflip trials")
    series = {r["label"]: r.pop("series") for r in results}
    trials = [r for r in results if r["label"].startswith("trial")]
    landed = [r["seed"] for r in trials if r["landed"]]
    kinv = np.array([r["min_kappa_inv_hind_stance"] for r in trials], dtype=float)
    metrics = {
        "study": "backflip-trials", "figure": "3.16", "runs": len(trials),
        "landed": len(landed), "not_landed_seeds": [r["seed"] for r in trials
                                                    if not r["landed"]],
        "settled": int(sum(r["settled"] for r in trials)),
        "min_kappa_inv_hind_stance_max": float(np.max(kinv)),
        "min_kappa_inv_hind_stance_mean": float(np.mean(kinv)),
        "all_pass_singularity_in_contact": bool(np.all(kinv < 0.1)),
        "peak_e_R_stance_max_rad": float(max(r["peak_e_R_stance_rad"] for r in trials)),
        "peak_e_p_stance_max_m": float(max(r["peak_e_p_stance_m"] for r in trials)),
        "mpc_fallbacks": int(sum(r["mpc_fallbacks"] for r in trials)),
        "to_variables": trials[0]["to_variables"],
        "to_constraints": trials[0]["to_constraints"],
        "to_solve_time_s": trials[0]["to_solve_time_s"],
    }
    for r in results:
        if r["label"] == "130 mm stage":
            metrics["perturbed_landed"] = bool(r["landed"])
            metrics["perturbed_settled"] = bool(r["settled"])
            metrics["perturbed_min_kappa_inv_hind_stance"] = r["min_kappa_inv_hind_stance"]
            metrics["perturbed_peak_e_R_stance_rad"] = r["peak_e_R_stance_rad"]
        if r["label"] == "EA-MPC":
            metrics["ea_mpc_landed"] = bool(r["landed"])
            metrics["ea_mpc_peak_e_R_stance_rad"] = r["peak_e_R_stance_rad"]
            metrics["ea_mpc_min_kappa_inv_hind_stance"] = r["min_kappa_inv_hind_stance"]
            metrics["ea_mpc_fallbacks"] = r["mpc_fallbacks"]
    metrics["rows"] = results
    return metrics, {"series": series}


def plot(data: dict, path: str | Path) -> Path:
    """Fig. 3.16 of the trials (:func:`panther_drake.viz.maneuver_plots.
    plot_backflip_trials`)."""
    from panther_drake.viz.maneuver_plots import plot_backflip_trials

    series = data["series"]
    trials = [v for k, v in series.items() if k.startswith("trial")]
    return plot_backflip_trials(trials, series.get("130 mm stage"), path,
                                title=f"Controlled tumble: {len(trials)} seeded trials and "
                                      "the 130 mm stage (Fig. 3.16)")
