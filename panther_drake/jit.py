"""The project's numba settings: every compiled law is decorated with :func:`njit`.

The control laws that run at the plant's rate (sensors, estimator, gait FSM, swing legs,
contact observer, joint controller) and the RF-MPC's linearization and condensing are
written once, as readable array code citing their equations, and compiled by numba.

The machine code is cached on disk, so only the first run after an install (or an edit)
compiles; ``benchmarks/README.md`` gives the time.  numba keys a cached function on its own
source file only: a kernel that calls a kernel of another file would keep running the old
callee after that file changed.  So the cache lives in a directory named by a hash of every
source file of the package that holds compiled code (under ``NUMBA_CACHE_DIR`` if set,
else the user's cache directory): any edit starts a fresh cache.

Set ``NUMBA_DISABLE_JIT=1`` to run the same functions as plain Python (for a debugger or a
coverage run).
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
from pathlib import Path

import numba
import numpy as np

_PACKAGE = Path(__file__).resolve().parent


def _cache_dir() -> str:
    """``<base>/panther_drake-<hash of the sources with compiled code>``."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            digest.update(str(path.relative_to(_PACKAGE)).encode())
            digest.update(text)
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "numba")
    return os.path.join(base, f"panther_drake-{digest.hexdigest()[:16]}")


# Read by numba when each njit function is created (after this line, in every module).
numba.config.CACHE_DIR = _cache_dir()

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
    be given arguments of exactly the example's types.  With ``NUMBA_DISABLE_JIT=1`` it is
    the Python function itself.
    """
    if numba.config.DISABLE_JIT:
        return function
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
