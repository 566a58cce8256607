"""Errors the command line reports by kind, importing nothing (so that ``panther --help``
stays light)."""

from __future__ import annotations

__all__ = ["TrajectoryOptimizationError"]


class TrajectoryOptimizationError(RuntimeError):
    """A trajectory optimization did not converge; the message has the solver's status.

    The command line prints it in one line and exits with status 1 (a failed computation,
    not bad input): no reference is made up in its place."""
