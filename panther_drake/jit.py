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

import numba

#: ``numba.njit`` with the project's settings: compiled on first call, cached on disk, IEEE
#: arithmetic (no ``fastmath``: results equal the interpreted code's to rounding).
njit = functools.partial(numba.njit, cache=True)

__all__ = ["njit"]
