"""The project's numba settings: every compiled law is decorated with :func:`njit`.

The control laws that run at the plant's rate (sensors, estimator, gait FSM, swing legs,
contact observer, joint controller) and the RF-MPC's linearization and condensing are
written once, as readable array code citing their equations, and compiled by numba.
``cache=True`` keeps the machine code in ``__pycache__`` next to the sources, so only the
first run after an install compiles (``benchmarks/README.md`` gives the time).  Set
``NUMBA_DISABLE_JIT=1`` to run the same functions as plain Python (for a debugger or a
coverage run).
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

#: ``numba.njit`` with the project's settings: compiled on first call, cached on disk, IEEE
#: arithmetic (no ``fastmath``: results equal the interpreted code's to rounding).
njit = functools.partial(numba.njit, cache=True)

__all__ = ["all_finite", "njit", "specialize"]


def specialize(function, *example_args):
    """The machine code numba compiled (or loaded from its cache) for ``function`` and the
    types of ``example_args``, as a callable that skips numba's per-call type dispatch.

    The LeafSystems call their laws at the plant's rate, always with arguments of the same
    types (float64 C-contiguous arrays, floats, ints, the robot's NamedTuples), so they
    look the compiled code up once: the dispatch costs a few microseconds per call
    (several for a NamedTuple argument), more than many of the laws.  The callable must
    be given arguments of exactly the example's types.
    """
    signature = tuple(numba.typeof(a) for a in example_args)
    function.compile(signature)
    return function.overloads[signature].entry_point


@njit
def all_finite(a: np.ndarray) -> bool:
    """Whether every entry of the array ``a`` is finite (for the compiled laws' input
    checks, which raise ``ValueError`` on NaN or inf)."""
    for x in a.flat:
        if not math.isfinite(x):
            return False
    return True
