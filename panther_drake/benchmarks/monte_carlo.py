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

    Per worker count W, on a cluster started (``cluster_start_s``) and warmed up (2 W
    trials of 0.5 s: each worker imports the stack and loads the compiled laws,
    ``warm_up_s``): ``wall_s`` (the study),
    ``trials_per_cpu_hour`` (trials per hour of the W cores the study held,
    ``trials / (W wall)``), ``trials_per_hour`` (wall), ``trial_cpu_s_mean`` (the CPU
    time a trial spent in its worker) and ``efficiency`` (throughput over W times
    the one-worker throughput).
    """
    import dataclasses
    import logging

    from distributed import LocalCluster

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
    warm = mc.study_config(scenario, runs=1, duration=0.5,
                           perturbations=PerturbationConfig.none())
    for w in counts:
        start = time.perf_counter()
        cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR,
                               memory_limit=0)
        try:
            started = time.perf_counter() - start
            # Each worker imports the stack and loads the compiled laws once: not part of
            # the steady throughput.
            mc.run_study(dataclasses.replace(warm, runs=2 * w),
                         scheduler=cluster.scheduler_address, progress=False)
            warmed = time.perf_counter() - start - started
            start = time.perf_counter()
            summary = mc.run_study(config, scheduler=cluster.scheduler_address,
                                   progress=False)
            wall = time.perf_counter() - start
        finally:
            cluster.close()
        rate = trials / wall * 3600.0
        base = base or rate
        out[f"workers_{w}"] = {
            "cluster_start_s": started,
            "warm_up_s": warmed,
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
