"""Speed benchmarks run by ``panther bench NAME``; each returns a JSON-able dict.

Results measured on the project's reference machine are kept in
``benchmarks/README.md`` at the top of the repository.  The benchmark modules are
imported when one runs (:func:`get`), not with this package.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from panther_drake import catalog

#: Benchmark name -> ``(module, function)``; the keys are :data:`catalog.BENCHMARKS`.
_FUNCTIONS: dict[str, tuple[str, str]] = {
    "stand": ("panther_drake.benchmarks.stand", "bench_stand"),
    "micp": ("panther_drake.benchmarks.micp", "bench_micp"),
    "mpc": ("panther_drake.benchmarks.mpc", "bench_mpc"),
    "hybrid": ("panther_drake.benchmarks.hybrid", "bench_hybrid"),
    "sim": ("panther_drake.benchmarks.sim", "bench_sim"),
    "maneuvers": ("panther_drake.benchmarks.maneuvers", "bench_maneuvers"),
    "startup": ("panther_drake.benchmarks.startup", "bench_startup"),
    "monte-carlo": ("panther_drake.benchmarks.monte_carlo", "bench_monte_carlo"),
}
assert tuple(_FUNCTIONS) == catalog.BENCHMARKS


def get(name: str) -> Callable[..., dict]:
    """The benchmark function of ``name`` (one of :data:`catalog.BENCHMARKS`)."""
    if name not in _FUNCTIONS:
        raise ValueError(f"unknown benchmark {name!r}; choose one of "
                         f"{', '.join(catalog.BENCHMARKS)}")
    module, function = _FUNCTIONS[name]
    return getattr(importlib.import_module(module), function)
