"""Speed benchmarks run by ``panther bench NAME``; each returns a JSON-able dict.

Results measured on the project's reference machine are kept in
``benchmarks/README.md`` at the top of the repository.
"""

from __future__ import annotations

from collections.abc import Callable

from panther_drake.benchmarks.hybrid import bench_hybrid
from panther_drake.benchmarks.micp import bench_micp
from panther_drake.benchmarks.mpc import bench_mpc
from panther_drake.benchmarks.sim import bench_sim
from panther_drake.benchmarks.stand import bench_stand

BENCHMARKS: dict[str, Callable[..., dict]] = {
    "stand": bench_stand,
    "micp": bench_micp,
    "mpc": bench_mpc,
    "hybrid": bench_hybrid,
    "sim": bench_sim,
}
