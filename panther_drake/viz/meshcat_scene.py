"""Meshcat for runs that are recorded, not watched: a server that does not announce itself,
and a camera that frames a whole path.

:func:`quiet_meshcat` makes a Meshcat without Drake's "Meshcat listening for connections"
line: a recording is written to a file and nobody is told to open a port (the command line
prints the address itself when it serves a scene live).  :func:`path_camera` is where a
camera sees a set of points (a run's base path) whole; :func:`frame_path` puts Meshcat's
camera there.  :func:`draw_ground_grid` draws lines on the ground, so that a camera that
follows the robot shows it moving over the ground, not on a treadmill.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.geometry import Meshcat, Rgba

#: Where :func:`draw_ground_grid` draws.
GROUND_GRID_PATH = "/ground_grid"
#: Meshcat's default vertical field of view (deg).
FIELD_OF_VIEW_DEG = 75.0


def quiet_meshcat() -> Meshcat:
    """A Meshcat server on a free local port (headless), made without Drake's "listening
    for connections" log line."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(max(logging.WARNING, level))
    try:
        return Meshcat()
    finally:
        logger.setLevel(level)


def path_camera(points: np.ndarray, min_distance: float = 1.2
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(camera, target)`` (world, m) of a camera that sees the points (N, 3) whole: the
    target is the middle of their bounding box; the camera looks at it from the side of the
    box's longer horizontal axis (from -y for a path along x, from +x for one along y),
    raised, far enough for the box's diagonal to fit Meshcat's field of view with a margin,
    and at least ``min_distance`` away."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    if P.size == 0:
        raise ValueError("path_camera: no finite point to frame")
    lo, hi = P.min(axis=0), P.max(axis=0)
    target = 0.5 * (lo + hi)
    half = 0.5 * float(np.linalg.norm(hi - lo))
    direction = (np.array([0.4, -1.0, 0.4]) if hi[0] - lo[0] >= hi[1] - lo[1]
                 else np.array([1.0, 0.4, 0.4]))
    direction /= np.linalg.norm(direction)
    # The half-diagonal fills 3/4 of the half field of view.
    distance = max(min_distance, half / (0.75 * np.tan(np.radians(FIELD_OF_VIEW_DEG / 2))))
    return target + distance * direction, target


def frame_path(meshcat: Meshcat, points: np.ndarray, min_distance: float = 1.2) -> None:
    """Sets Meshcat's camera to :func:`path_camera` of ``points``."""
    camera, target = path_camera(points, min_distance)
    meshcat.SetCameraPose(camera, target)


def draw_ground_grid(meshcat: Meshcat, side: float, spacing: float = 1.0,
                     height: float = 0.0) -> int:
    """Draws lines every ``spacing`` m along x and y over the square ground of side
    ``side`` (m) centred on the origin, at ``height`` (m), as one Meshcat object at
    :data:`GROUND_GRID_PATH`; returns the number of lines."""
    if not (np.isfinite(side) and side > 0 and np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"draw_ground_grid: side and spacing must be positive, got {side}, "
                         f"{spacing}")
    half = 0.5 * side
    ticks = np.arange(-np.floor(half / spacing), np.floor(half / spacing) + 1) * spacing
    n = ticks.size
    start = np.zeros((3, 2 * n))
    end = np.zeros((3, 2 * n))
    start[0, :n], start[1, :n], end[0, :n], end[1, :n] = ticks, -half, ticks, half
    start[0, n:], start[1, n:], end[0, n:], end[1, n:] = -half, ticks, half, ticks
    start[2], end[2] = height, height
    meshcat.SetLineSegments(GROUND_GRID_PATH, start, end, 1.0, Rgba(0.55, 0.55, 0.52, 1.0))
    return 2 * n
