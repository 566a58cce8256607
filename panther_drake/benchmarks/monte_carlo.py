"""Throughput of the Monte-Carlo study on Dask: trials per CPU-hour at 1, 2 (and more)
LocalCluster workers, and the scaling efficiency."""

from __future__ import annotations

import os
import platform
import time

from panther_drake.parallel import default_workers


def bench_monte_carlo(trials: int = 8, duration: float = 3.0, workers: int | None = None,
                      scenario: str = "trot-walk") -> dict:
    """Runs the same ``trials`` seeded trials of ``duration`` s (default perturbations,
    the push placed inside the short run) on a LocalCluster of 1, 2 and ``workers``
    processes (one thread each).

    Per worker count W: ``wall_s`` (the whole study, the cluster's start included),
    ``trials_per_cpu_hour`` (trials per hour of the W cores the study held,
    ``trials / (W wall)``), ``trials_per_hour`` (wall), ``trial_cpu_s_mean`` (the CPU
    time a trial spent in its worker) and ``efficiency`` (throughput over W times
    the one-worker throughput).
    """
    import dataclasses

    from panther_drake.sim import monte_carlo as mc
    from panther_drake.sim.perturbations import PerturbationConfig

    p = PerturbationConfig()
    p.push = dataclasses.replace(p.push, start_after_ramp=-1.0, recovery=0.5)
    config = mc.study_config(scenario, runs=trials, seed=0, duration=duration,
                             perturbations=p)
    counts = sorted({1, 2, *(() if workers is None else (int(workers),))})
    out: dict = {"scenario": scenario, "trials": trials, "sim_time_s": duration,
                 "cores": default_workers(), "load_average_1min": os.getloadavg()[0]}
    base = None
    for w in counts:
        start = time.perf_counter()
        summary = mc.run_study(config, workers=w, progress=False)
        wall = time.perf_counter() - start
        rate = trials / wall * 3600.0
        base = base or rate
        out[f"workers_{w}"] = {
            "wall_s": wall,
            "trials_per_hour": rate,
            "trials_per_cpu_hour": rate / w,
            "trial_cpu_s_mean": summary["cpu_s_per_trial_mean"],
            "efficiency": rate / (w * base),
            "successes": summary["successes"],
        }
    out["machine"] = f"{platform.machine()} {platform.processor() or ''}".strip()
    out["python"] = platform.python_version()
    return out
