"""Monte-Carlo robustness study of a locomotion scenario on the full control stack
(``panther study monte-carlo``): seeded trials, each with a perturbation drawn from its
own seed (:mod:`panther_drake.sim.perturbations`), fanned out on Dask.

- **Trials.**  Trial ``k`` of a study of seed ``S`` has the seed
  ``task_seeds(S, runs)[k]`` (:func:`panther_drake.parallel.task_seeds`); its draw is a
  pure function of that seed, the perturbation config and the nominal scenario, and is
  stored with its outcome, so a trial re-runs alone (:func:`rerun_trial`).
- **Outcome.**  A trial succeeds when it stays inside the run's health envelope
  (:class:`~panther_drake.sim.metrics.HealthEnvelope`, judged after the ramp like
  :func:`~panther_drake.sim.metrics.health_metrics`): it did not fall, its mean height
  and tilt offsets and its velocity RMS error are inside the bounds, its torques were
  rarely at a limit and its MPC rarely fell back.  The criteria it left are recorded
  (:func:`failed_criteria`); a trial that raised is failed with criterion ``error``.
- **Execution.**  A ``distributed.LocalCluster`` (W processes, one thread each) by
  default, a running scheduler given by its address, or this process (``inline``).
- **Streaming and resume.**  Each finished trial is one JSON line appended (one write,
  flushed and fsynced) to ``OUT/trials.jsonl``, keyed by index and seed; the study's
  config is ``OUT/config.json``.  A study re-run on the same ``OUT`` skips the trials
  already there, and refuses a different config.
- **Summary.**  Per-criterion failure counts and the success rate with its Wilson score
  95 % interval (:func:`wilson_interval`), a table and a figure (:func:`plot`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from panther_drake.parallel import run_tasks, task_seeds
from panther_drake.sim.metrics import HealthEnvelope
from panther_drake.sim.perturbations import (
    Draw,
    PerturbationConfig,
    apply,
    draw,
    draw_from_dict,
)

__all__ = ["CRITERIA", "StudyConfig", "failed_criteria", "plot", "rerun_trial", "run_study",
           "summarize", "table_lines", "wilson_interval"]

#: The success criteria, in the order of the summary's table.
CRITERIA = ("fell", "height", "roll", "pitch", "velocity", "torque_saturation",
            "mpc_fallbacks", "error")
TRIALS_FILE, CONFIG_FILE = "trials.jsonl", "config.json"
#: The success envelope of a scenario whose nominal run sits off the command: the bound's
#: reference height and pitch oscillate (Section 3.3.5), and its unperturbed 10 s run at
#: 1 m/s has mean offsets of -0.033 m and -0.123 rad after the ramp (measured), which the
#: health envelope's 0.02 m and 0.1 rad flag.  Its bounds are those plus the trot's
#: (0.033 + 0.02 m, 0.123 + 0.1 rad, rounded up: chosen); the other scenarios use
#: :class:`HealthEnvelope`'s.
SCENARIO_ENVELOPES: dict[str, HealthEnvelope] = {
    "bound": HealthEnvelope(height_error=0.055, tilt=0.225),  # chosen, see above
}
#: z of the two-sided 95 % normal quantile.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``successes / n`` (two-sided,
    ``z`` = 1.96 for 95 %); ``(0, 1)`` for ``n = 0``."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class StudyConfig:
    """What a study runs (saved as ``config.json``; a resumed study must match it).

    Attributes:
        scenario: a locomotion scenario (:data:`panther_drake.catalog.LOCOMOTION_SCENARIOS`).
        runs: number of trials.
        seed: master seed.
        duration: simulated time per trial (s); None: the scenario's.
        speed: commanded planar speed (m/s) along the scenario's command direction;
            None: the scenario's.
        perturbations: the perturbation model.
        envelope: the success envelope (:func:`study_config`: the scenario's,
            :data:`SCENARIO_ENVELOPES`).
    """

    scenario: str = "trot-walk"
    runs: int = 50
    seed: int = 0
    duration: float | None = None
    speed: float | None = None
    perturbations: PerturbationConfig = field(default_factory=PerturbationConfig)
    envelope: HealthEnvelope = field(default_factory=HealthEnvelope)

    def as_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def nominal(self):
        """The unperturbed scenario (validated)."""
        from panther_drake import catalog
        from panther_drake.sim.scenario import ScenarioError, named_scenario

        if self.scenario not in catalog.LOCOMOTION_SCENARIOS:
            raise ScenarioError(f"unknown locomotion scenario {self.scenario!r}; choose one "
                                f"of {', '.join(catalog.LOCOMOTION_SCENARIOS)}")
        sc = named_scenario(self.scenario, duration=self.duration)
        sc = dataclasses.replace(sc, health=self.envelope)
        if self.speed is not None:
            v = np.asarray(sc.command.velocity[:2], dtype=float)
            norm = float(np.linalg.norm(v))
            if norm == 0.0:
                raise ScenarioError(f"scenario {self.scenario!r} commands no planar velocity "
                                    "to set a speed on")
            v = v / norm * self.speed
            sc = dataclasses.replace(sc, command=dataclasses.replace(
                sc.command, velocity=[float(v[0]), float(v[1]), sc.command.velocity[2]]))
        return sc.validate()

    def validate(self) -> StudyConfig:
        if int(self.runs) != self.runs or self.runs < 1:
            raise ValueError(f"runs must be a positive integer, got {self.runs!r}")
        self.perturbations.validate()
        self.envelope.validate()
        self.nominal()
        return self


@dataclass(frozen=True)
class TrialTask:
    """One trial to run: its index, seed and the study."""

    index: int
    seed: int
    config: StudyConfig


def failed_criteria(metrics: dict, command_speed: float, envelope: HealthEnvelope
                    ) -> list[str]:
    """The criteria of :data:`CRITERIA` a run's metrics violate: the bounds of
    :func:`panther_drake.sim.metrics.health_metrics` (same comparisons), by name."""
    env = envelope
    out = []
    if metrics.get("fell"):
        out.append("fell")
    if not abs(metrics.get("mean_height_error_after_ramp_m", 0.0)) <= env.height_error:
        out.append("height")
    for axis in ("roll", "pitch"):
        if not abs(metrics.get(f"mean_{axis}_error_after_ramp_rad", 0.0)) <= env.tilt:
            out.append(axis)
    allowed = max(env.velocity_error_abs, env.velocity_error_rel * command_speed)
    if not metrics.get("velocity_rms_error_mps", 0.0) <= allowed:
        out.append("velocity")
    if not metrics.get("torque_saturation_fraction", 0.0) <= env.torque_saturation:
        out.append("torque_saturation")
    solves, fallbacks = metrics.get("mpc_solves", 0), metrics.get("mpc_fallbacks", 0)
    if solves and not fallbacks / solves <= env.mpc_fallbacks:
        out.append("mpc_fallbacks")
    return out


#: The metrics a result line keeps.
KEPT = ("fell", "velocity_rms_error_mps", "mean_height_error_after_ramp_m",
        "mean_roll_error_after_ramp_rad", "mean_pitch_error_after_ramp_rad",
        "max_abs_roll_rad", "max_abs_pitch_rad", "torque_saturation_fraction", "mpc_solves",
        "mpc_fallbacks", "final_base_height_m", "distance_travelled_m", "realtime_factor",
        "degraded_reasons")


def _trial_draw(task: TrialTask, nominal) -> Draw:
    from panther_drake.robots.loading import panther_model

    return draw(task.config.perturbations, nominal, task.seed, panther_model().body_size)


def run_trial(task: TrialTask, trial_draw: Draw | None = None) -> dict:
    """Simulates one trial (a pure function of ``task``; ``trial_draw`` replaces the draw,
    e.g. a stored one); returns its result line."""
    from panther_drake import progress
    from panther_drake.sim.run import simulate_locomotion

    cpu0, wall0 = time.process_time(), time.perf_counter()
    nominal = task.config.nominal()
    d = trial_draw if trial_draw is not None else _trial_draw(task, nominal)
    row = {"index": task.index, "seed": task.seed, "scenario": task.config.scenario,
           "draw": dataclasses.asdict(d), "push_magnitude_n": d.push_magnitude()}
    saved = os.environ.get(progress.ENV)
    os.environ[progress.ENV] = "0"  # no simulated-time bar per trial
    try:
        scenario = apply(nominal, d, name=f"{nominal.name}-mc-{task.index}")
        metrics, handles = simulate_locomotion(scenario)
        logs = handles.logs
        speed = float(np.max(np.hypot(logs["command"][:, 0], logs["command"][:, 1]),
                             initial=0.0))
        failed = failed_criteria(metrics, speed, scenario.health)
        x, t = logs["true_body"], logs["t"][:len(logs["true_body"])]
        after = t >= (d.push_start if d.push_start is not None else 0.0)
        row.update({k: metrics[k] for k in KEPT if k in metrics})
        row["max_lateral_speed_after_push_mps"] = float(np.max(np.abs(x[after, 4]),
                                                               initial=0.0))
        row["command_speed_mps"] = speed
    except Exception as e:  # a trial that raised is failed, with the message
        failed = ["error"]
        row["error"] = f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e) else ''}"
    finally:
        if saved is None:
            os.environ.pop(progress.ENV, None)
        else:
            os.environ[progress.ENV] = saved
    row["failed"] = failed
    row["success"] = not failed
    row["cpu_s"] = time.process_time() - cpu0
    row["wall_s"] = time.perf_counter() - wall0
    return row


def _json_line(row: dict) -> str:
    from panther_drake.outputs import json_ready

    return json.dumps(json_ready(row), separators=(",", ":")) + "\n"


def read_trials(path: Path, seeds: list[int]) -> dict[int, dict]:
    """The finished trials in ``path`` (JSON lines) whose index and seed match ``seeds``;
    a torn last line (an interrupted write) is ignored."""
    done: dict[int, dict] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        i = row.get("index")
        if isinstance(i, int) and 0 <= i < len(seeds) and row.get("seed") == seeds[i]:
            done[i] = row
    return done


def _prepare_out(out: Path, config: StudyConfig) -> None:
    out.mkdir(parents=True, exist_ok=True)
    saved = out / CONFIG_FILE
    mine = config.as_dict()
    if saved.exists():
        try:
            theirs = json.loads(saved.read_text())
        except json.JSONDecodeError:
            theirs = None
        if theirs != mine:
            diff = sorted(k for k in mine if theirs is None or theirs.get(k) != mine[k])
            raise ValueError(f"{saved} holds another study's config (differs in "
                             f"{', '.join(diff) or 'its keys'}); use another --out")
    else:
        tmp = saved.with_suffix(".tmp")
        tmp.write_text(json.dumps(mine, indent=1) + "\n")
        os.replace(tmp, saved)


def _dask_executor(workers: int, scheduler: str | None):
    """``(client, cluster)``: a client of ``scheduler``, or of a new LocalCluster of
    ``workers`` processes with one thread each."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:
        raise ValueError("the Monte-Carlo study on Dask needs the 'distributed' package "
                         "(pip install 'panther-drake[dask]')") from e
    if scheduler is not None:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR,
                           memory_limit=0)
    return Client(cluster), cluster


def run_study(config: StudyConfig, out: str | Path | None = None, workers: int = 2,
              scheduler: str | None = None, backend: str = "dask",
              progress: bool | None = None, max_new: int | None = None,
              plot_path: str | Path | None = None) -> dict:
    """Runs the trials of ``config`` not yet in ``out`` (streaming each to
    ``out/trials.jsonl``); returns :func:`summarize` of all of them, with ``ran`` (the
    indices run now) and ``skipped`` (those found finished).

    Args:
        out: the study's directory (None: nothing on disk, no resume).
        workers: LocalCluster processes (``backend="dask"`` without ``scheduler``).
        scheduler: a running Dask scheduler's address (``tcp://host:port``).
        backend: ``"dask"`` or ``"inline"`` (this process, in order).
        max_new: run at most this many new trials (e.g. a study in parts).
        plot_path: also write :func:`plot` there.

    Raises:
        ValueError: a bad config, another study's ``out``, a bad backend.
    """
    config.validate()
    if backend not in ("dask", "inline"):
        raise ValueError(f"backend must be 'dask' or 'inline', got {backend!r}")
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    seeds = task_seeds(config.seed, config.runs)
    done: dict[int, dict] = {}
    trials_path = None
    if out is not None:
        out = Path(out)
        _prepare_out(out, config)
        trials_path = out / TRIALS_FILE
        done = read_trials(trials_path, seeds)
    skipped = sorted(done)
    todo = [TrialTask(i, s, config) for i, s in enumerate(seeds) if i not in done]
    if max_new is not None:
        todo = todo[:max_new]
    handle = None
    if trials_path is not None:
        torn = trials_path.exists() and trials_path.stat().st_size > 0 and \
            not trials_path.read_bytes().endswith(b"\n")
        handle = open(trials_path, "a")  # closed below
        if torn:  # an interrupted write: end it, so the next line stands alone
            handle.write("\n")

    def on_result(k: int, row: dict) -> None:
        done[row["index"]] = row
        if handle is not None:
            handle.write(_json_line(row))  # one write per line, then to disk
            handle.flush()
            os.fsync(handle.fileno())

    desc = f"{config.scenario} Monte-Carlo trials"
    start = time.perf_counter()
    try:
        if backend == "inline" or not todo:
            run_tasks(run_trial, todo, workers=1, progress=progress, desc=desc,
                      on_result=on_result)
        else:
            client, cluster = _dask_executor(workers, scheduler)
            try:
                run_tasks(run_trial, todo, executor=client.get_executor(),
                          progress=progress, desc=desc, on_result=on_result)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        if handle is not None:
            handle.close()
    wall = time.perf_counter() - start
    summary = summarize(config, [done[i] for i in sorted(done)])
    summary.update({"ran": sorted(t.index for t in todo), "skipped": skipped,
                    "wall_s_this_run": wall,
                    "workers": None if backend == "inline" or scheduler else workers,
                    "out": None if out is None else str(out)})
    if plot_path is not None:
        plot(summary, plot_path)
    return summary


def summarize(config: StudyConfig, rows: list[dict]) -> dict:
    """Success rate (Wilson 95 % interval), per-criterion failure counts and the worst
    trials' numbers of the result lines ``rows``."""
    n = len(rows)
    ok = sum(1 for r in rows if r["success"])
    low, high = wilson_interval(ok, n)
    counts = {c: sum(1 for r in rows if c in r["failed"]) for c in CRITERIA}

    def worst(key: str) -> float | None:
        values = [abs(r[key]) for r in rows if key in r and r[key] is not None]
        return max(values) if values else None

    return {"scenario": config.scenario, "config": config.as_dict(), "trials": n,
            "runs": config.runs, "successes": ok,
            "success_rate": ok / n if n else float("nan"),
            "success_rate_wilson95": [low, high],
            "failures_by_criterion": counts,
            "failed_trials": [r["index"] for r in rows if not r["success"]],
            "worst_velocity_rms_error_mps": worst("velocity_rms_error_mps"),
            "worst_height_error_m": worst("mean_height_error_after_ramp_m"),
            "worst_max_abs_roll_rad": worst("max_abs_roll_rad"),
            "worst_max_abs_pitch_rad": worst("max_abs_pitch_rad"),
            "cpu_s_per_trial_mean": float(np.mean([r["cpu_s"] for r in rows])) if n else None,
            "rows": rows}


def table_lines(summary: dict) -> list[str]:
    """The summary's table: the success rate with its interval, then each criterion's
    failures."""
    n, ok = summary["trials"], summary["successes"]
    low, high = summary["success_rate_wilson95"]
    lines = [f"panther study monte-carlo: {summary['scenario']}, {n} of {summary['runs']} "
             f"trials",
             f"  success          {ok}/{n} = {ok / max(n, 1):.1%}  (Wilson 95 %: "
             f"{low:.1%} - {high:.1%})",
             "  failures by criterion (a trial may fail several):"]
    for c, k in summary["failures_by_criterion"].items():
        lines.append(f"    {c:<18} {k}")
    if summary["failed_trials"]:
        lines.append(f"  failed trials    {summary['failed_trials']}")
    return lines


def rerun_trial(out: str | Path, index: int) -> dict:
    """Re-runs trial ``index`` of the study in ``out`` alone, from its stored draw if it
    has one (else drawn again from its seed); returns the new result line.

    Raises:
        ValueError: no study in ``out`` or no such trial.
    """
    out = Path(out)
    path = out / CONFIG_FILE
    if not path.exists():
        raise ValueError(f"no Monte-Carlo study in {str(out)!r} (no {CONFIG_FILE})")
    config = config_from_dict(json.loads(path.read_text()))
    if not 0 <= index < config.runs:
        raise ValueError(f"--trial must be in [0, {config.runs}), got {index}")
    seeds = task_seeds(config.seed, config.runs)
    stored = read_trials(out / TRIALS_FILE, seeds).get(index)
    d = draw_from_dict(stored["draw"]) if stored else None
    return run_trial(TrialTask(index, seeds[index], config), d)


def config_from_dict(data: dict) -> StudyConfig:
    """A :class:`StudyConfig` from its :meth:`StudyConfig.as_dict`."""
    data = dict(data)
    terms = {f.name: f.default_factory for f in dataclasses.fields(PerturbationConfig)}
    pert = PerturbationConfig(**{k: terms[k]().__class__(**v)
                                 for k, v in data.pop("perturbations").items()})
    envelope = HealthEnvelope(**data.pop("envelope"))
    return StudyConfig(**data, perturbations=pert, envelope=envelope)


def plot(summary: dict, path: str | Path) -> Path:
    """Success against the push magnitude (binned, Wilson intervals) and as a scatter
    against the peak tilt; histograms of the velocity RMS error, the mean height offset and
    the mean tilt offset with the envelope's bounds.  Failed trials in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from panther_drake.outputs import save_figure

    rows = [r for r in summary["rows"] if "velocity_rms_error_mps" in r]
    env = summary["config"]["envelope"]
    push = np.array([r["push_magnitude_n"] for r in summary["rows"]])
    ok_all = np.array([r["success"] for r in summary["rows"]])
    ok = np.array([r["success"] for r in rows], dtype=bool)
    colors = np.where(ok, "tab:blue", "tab:red")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    ax = axes[0, 0]
    if push.size and push.max() > 0:
        edges = np.linspace(0.0, float(push.max()) + 1e-9, 6)
        which = np.clip(np.digitize(push, edges) - 1, 0, len(edges) - 2)
        for b in range(len(edges) - 1):
            sel = which == b
            if not np.any(sel):
                continue
            k, m = int(np.sum(ok_all[sel])), int(np.sum(sel))
            lo, hi = wilson_interval(k, m)
            mid = 0.5 * (edges[b] + edges[b + 1])
            ax.errorbar(mid, k / m, yerr=[[k / m - lo], [hi - k / m]], fmt="o",
                        color="tab:blue", capsize=3)
            ax.annotate(f"{k}/{m}", (mid, k / m), textcoords="offset points",
                        xytext=(4, -12), fontsize=8)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("push force (N)")
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_title("success per push magnitude")
    tilt = np.array([max(r["max_abs_roll_rad"], r["max_abs_pitch_rad"]) for r in rows])
    axes[0, 1].scatter([r["push_magnitude_n"] for r in rows], tilt, c=colors, s=18)
    axes[0, 1].set_xlabel("push force (N)")
    axes[0, 1].set_ylabel("peak |roll| or |pitch| (rad)")
    axes[0, 1].set_title("push vs peak tilt (red: failed)")
    # The stack is most sensitive to a lateral CoM offset (no integral term on the
    # attitude): the mean roll against it.
    axes[0, 2].scatter([1e3 * r["draw"]["com_offset"][1] for r in rows],
                       [r["mean_roll_error_after_ramp_rad"] for r in rows], c=colors, s=18)
    axes[0, 2].set_xlabel("plant's lateral CoM offset, base y (mm)")
    axes[0, 2].set_ylabel("mean roll offset after the ramp (rad)")
    for sign in (-1.0, 1.0):
        axes[0, 2].axhline(sign * env["tilt"], color="tab:red", ls="--")
    axes[0, 2].set_title("CoM offset vs lean (dashed: envelope)")
    speed = max([r.get("command_speed_mps", 0.0) for r in rows] or [0.0])
    v_bound = max(env["velocity_error_abs"], env["velocity_error_rel"] * speed)
    for ax, values, bound, label in (
            (axes[1, 0], [r["velocity_rms_error_mps"] for r in rows], v_bound,
             "velocity RMS error after the ramp (m/s)"),
            (axes[1, 1], [abs(r["mean_height_error_after_ramp_m"]) for r in rows],
             env["height_error"], "|mean height offset| after the ramp (m)"),
            (axes[1, 2], [max(abs(r["mean_roll_error_after_ramp_rad"]),
                              abs(r["mean_pitch_error_after_ramp_rad"])) for r in rows],
             env["tilt"], "|mean roll or pitch offset| after the ramp (rad)")):
        if values:
            ax.hist(values, bins=15, color="tab:blue", alpha=0.8)
        ax.axvline(bound, color="tab:red", ls="--", label="envelope bound")
        ax.set_xlabel(label)
        ax.set_ylabel("trials")
        ax.legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    low, high = summary["success_rate_wilson95"]
    fig.suptitle(f"{summary['scenario']}: {summary['successes']}/{summary['trials']} trials "
                 f"inside the envelope (Wilson 95 %: {low:.0%}-{high:.0%})")
    fig.tight_layout()
    return save_figure(fig, path)


def study_config(scenario: str = "trot-walk", runs: int = 50, seed: int = 0,
                 duration: float | None = None, speed: float | None = None,
                 perturbations: str | Path | PerturbationConfig | None = None,
                 envelope: HealthEnvelope | None = None) -> StudyConfig:
    """A validated :class:`StudyConfig`; ``perturbations`` a YAML file or a config;
    ``envelope`` None: the scenario's (:data:`SCENARIO_ENVELOPES`, else the default).

    Raises:
        ValueError (ScenarioError, PerturbationError): bad input, one line.
    """
    from panther_drake.sim.perturbations import load_perturbations

    if not isinstance(perturbations, PerturbationConfig):
        perturbations = load_perturbations(perturbations)
    if envelope is None:
        envelope = SCENARIO_ENVELOPES.get(scenario, HealthEnvelope())
    config = StudyConfig(scenario=scenario, runs=runs, seed=seed, duration=duration,
                         speed=speed, perturbations=perturbations, envelope=envelope)
    _trial_draw(TrialTask(0, 0, config), config.validate().nominal())  # the push fits
    return config
