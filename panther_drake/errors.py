"""Errors the command line reports by kind, importing nothing (so that ``panther --help``
stays light)."""

from __future__ import annotations

__all__ = ["RobotDescriptionError", "TrajectoryOptimizationError"]


class TrajectoryOptimizationError(RuntimeError):
    """A trajectory optimization did not converge; the message has the solver's status.

    The command line prints it in one line and exits with status 1 (a failed computation,
    not bad input): no reference is made up in its place."""


class RobotDescriptionError(ValueError):
    """A robot description (:class:`~panther_drake.robots.quadruped.QuadrupedDescription`)
    that does not give a working robot: a link or joint its URDF does not have, fewer than
    12 leg joints, no floating base, a collision mesh Drake cannot use, a limit that is not
    positive.  The message is one line and names the description's field.

    A ``ValueError``: the command line prints it and exits with status 2 (bad input)."""
