"""Progress bars for long work (tqdm, on stderr): simulated time, trials, solves.

A bar is shown when stderr is a terminal.  The environment variable ``PANTHER_PROGRESS``
overrides that: ``0`` never shows one (the command line's ``--quiet`` sets it), ``1``
always does (e.g. in a CI log).  Worker processes inherit the setting with the
environment.  Bars never write to stdout, so a command's ``--json`` output stays clean.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["ENV", "advance", "bar", "enabled", "set_quiet"]

#: The environment variable that turns the bars on (``1``) or off (``0``).
ENV = "PANTHER_PROGRESS"


def enabled(request: bool | None = None) -> bool:
    """Whether to draw a bar: ``request`` if given, else ``PANTHER_PROGRESS``, else whether
    stderr is a terminal."""
    if request is not None:
        return bool(request)
    value = os.environ.get(ENV, "").strip().lower()
    if value in ("0", "false", "no", "off"):
        return False
    if value in ("1", "true", "yes", "on"):
        return True
    return sys.stderr.isatty()


def set_quiet(quiet: bool) -> None:
    """``--quiet``: no bars in this process and the processes it starts."""
    if quiet:
        os.environ[ENV] = "0"


class _NoBar:
    """What :func:`bar` returns when no bar is drawn: the same methods, doing nothing."""

    n = 0.0

    def update(self, n: float = 1) -> None:
        self.n += n

    def set_postfix_str(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


@contextmanager
def bar(total: float | None, desc: str, unit: str = "it",
        show: bool | None = None) -> Iterator[object]:
    """A tqdm bar of ``total`` ``unit`` (or a do-nothing stand-in, see :func:`enabled`),
    closed on exit."""
    progress = _NoBar()
    if enabled(show):
        try:
            from tqdm import tqdm
        except ImportError:  # tqdm missing: no bar
            pass
        else:
            progress = tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True,
                            file=sys.stderr, leave=False,
                            bar_format=None if unit != "s" else
                            "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s "
                            "[{elapsed}<{remaining}]")
    try:
        yield progress
    finally:
        progress.close()


def advance(simulator, t_final: float, desc: str = "simulating",
            show: bool | None = None) -> None:
    """``simulator.AdvanceTo(t_final)`` with a bar in simulated seconds.

    The bar is moved by a Simulator monitor (called after every step; it reads the time
    and changes nothing), so the trajectory is the one ``AdvanceTo`` alone gives.
    """
    t0 = simulator.get_context().get_time()
    if not enabled(show) or t_final <= t0:
        simulator.AdvanceTo(t_final)
        return
    from pydrake.systems.framework import EventStatus

    span = t_final - t0
    with bar(span, desc, unit="s", show=True) as progress:
        shown = [0.0]  # simulated time drawn so far

        def monitor(context) -> EventStatus:
            done = context.get_time() - t0
            if done - shown[0] >= 0.005 * span:
                progress.update(done - shown[0])
                shown[0] = done
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        try:
            simulator.AdvanceTo(t_final)
            progress.update(simulator.get_context().get_time() - t0 - shown[0])
        finally:
            simulator.clear_monitor()
