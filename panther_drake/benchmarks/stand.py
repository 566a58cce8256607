"""Realtime factor of ``panther sim stand`` (no Meshcat), median of several runs."""

from __future__ import annotations

import platform

import numpy as np

from panther_drake.sim.run import simulate_stand
from panther_drake.sim.scenario import StandScenario


def bench_stand(runs: int = 5, duration: float = 3.0) -> dict:
    """Runs the stand scenario ``runs`` times; reports realtime factors and wall times."""
    factors, walls = [], []
    for _ in range(runs):
        metrics, _ = simulate_stand(StandScenario(duration=duration))
        if metrics["fell"]:
            raise RuntimeError("bench stand: the robot fell; the benchmark is invalid")
        factors.append(metrics["realtime_factor"])
        walls.append(metrics["wall_time_s"])
    return {
        "sim_time_s": duration,
        "runs": runs,
        "realtime_factor_median": float(np.median(factors)),
        "realtime_factor_min": float(np.min(factors)),
        "realtime_factor_max": float(np.max(factors)),
        "wall_time_median_s": float(np.median(walls)),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(),
    }
