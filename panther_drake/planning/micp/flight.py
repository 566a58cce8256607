"""R1's flights against the terrain: the swing foot's path and the free space above the
terrain, for the flight clearance of the MIQCP (4.19) and for R1's jump controller.

The MIQCP's flight (4.5) moves the point mass ballistically and says nothing about the
terrain in between, so (4.19) admits flights through an obstacle.  The thesis' other
planners keep the robot out of the environment ("collision avoidance with the
environment", Section 3.4.3's twist-jump TO; the collision check of *Projectile* in
Algorithm 2, Section 5.3.2; the knee-terrain constraints of Section 4.4), and so does
this planner, through:

- :func:`swing_offset`, the foot's offset from the CoM during a flight: a minimum-jerk
  move from the liftoff offset to the touchdown offset plus a retraction ``r sin(pi s)``
  towards the hip (Section 5.4.5: "rapid swing foot retraction to avoid collision").  It
  is the path the jump controller (:mod:`panther_drake.control.r1_jump`) tracks and the
  one the planner keeps clear of the terrain: one implementation, on floats and on the
  planner's symbolic expressions (it is affine in the offsets for a fixed ``s``).
- :func:`free_columns`, the free space above a terrain as a union of convex pieces: the
  x-axis cut into columns, each with the segment lines a point in it must stay above.
  "Above the terrain" is a disjunction over the columns, which the planner encodes with
  one binary per column like the foothold choice (4.6)-(4.8).

Frames and units: world x-z plane (x forward, z up), m, s.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from panther_drake.planning.terrain import Terrain

#: Retraction of the swing foot towards the hip at mid-flight (m); chosen, the default of
#: both the planner's model and the controller (``benchmarks/README.md``, ``hybrid``,
#: gives what other values do).
SWING_RETRACTION = 0.05


def min_jerk(s):
    """The minimum-jerk blend ``h(s) = 10 s^3 - 15 s^4 + 6 s^5`` on ``s`` in [0, 1] and its
    derivative ``dh/ds``; zero velocity and acceleration at both ends."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def swing_offset(p_lo, p_td, s: float, retraction: float = SWING_RETRACTION):
    """Swing foot minus CoM (m, world ``[x, z]``) at the fraction ``s`` in [0, 1] of a
    flight: ``p_lo + (p_td - p_lo) h(s) + [0, r sin(pi s)]``, with ``p_lo`` the foot's
    offset at liftoff, ``p_td`` at touchdown (arrays of floats or of symbolic
    expressions) and ``r`` the retraction.  Returns the offset and its derivative with
    respect to ``s`` (divide by the flight time for m/s)."""
    s = float(np.clip(s, 0.0, 1.0))
    h, dh = min_jerk(s)
    up = np.array([0.0, retraction])
    # numpy's spurious "invalid value" on object arrays (see math/bezier.py).
    with np.errstate(invalid="ignore"):
        d = np.asarray(p_td) - np.asarray(p_lo)
        return (np.asarray(p_lo) + d * h + up * np.sin(np.pi * s),
                d * dh + up * (np.pi * np.cos(np.pi * s)))


@dataclass(frozen=True)
class Column:
    """An x-interval ``[x_lo, x_hi]`` (m) of the free space and the lines ``z >= a x + b``
    (rows ``[a, b]``; none over a gap) that a point in it must stay above."""

    x_lo: float
    x_hi: float
    lines: np.ndarray


def free_columns(terrain: Terrain, widen: float, x_pad: float = 2.0) -> list[Column]:
    """The free space above ``terrain`` as columns over ``[x_range[0] - x_pad,
    x_range[1] + x_pad]``: each segment's pillar (:meth:`Terrain.to_boxes`: solid below
    the segment over its x-domain) widened by ``widen`` (m) on both sides, the first and
    last pillars out to the ends (chosen: the robot stays over the terrain; one column
    less each); over a column where widened pillars overlap a point must be above all of
    their lines, over a gap above none (the terrain has no floor there).  Lines extend
    the segments beyond their ends.  Forbidden regions are not included."""
    if not widen >= 0:
        raise ValueError(f"free_columns: widen must be >= 0, got {widen}")
    segs = terrain.segments
    lo, hi = terrain.x_range[0] - x_pad, terrain.x_range[1] + x_pad
    spans = [(s.x_lo - widen, s.x_hi + widen) for s in segs]
    spans[0] = (lo, spans[0][1])
    spans[-1] = (spans[-1][0], hi)
    cuts = sorted({lo, hi, *(a for a, _ in spans), *(b for _, b in spans)})
    cuts = [c for c in cuts if lo <= c <= hi]
    out = []
    for a, b in pairwise(cuts):
        if b - a < 1e-9:
            continue
        mid = 0.5 * (a + b)
        lines = [[s.slope, s.z_lo - s.slope * s.x_lo] for s, (x0, x1) in zip(segs, spans,
                                                                          strict=True)
                 if x0 <= mid <= x1]
        out.append(Column(a, b, np.array(lines, dtype=float).reshape(-1, 2)))
    return out


def clearance(points: np.ndarray, columns: list[Column]) -> np.ndarray:
    """Height (m) of points ``[x, z]`` (K, 2) above the free space's floor of
    :func:`free_columns` (``inf`` over a gap, ``-inf`` outside the columns)."""
    P = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.full(len(P), -np.inf)
    for c in columns:
        inside = (P[:, 0] >= c.x_lo) & (P[:, 0] <= c.x_hi)
        if not inside.any():
            continue
        if len(c.lines) == 0:
            gap = np.full(int(inside.sum()), np.inf)
        else:
            floor = (P[inside, 0:1] * c.lines[:, 0] + c.lines[:, 1]).max(axis=1)
            gap = P[inside, 1] - floor
        out[inside] = np.maximum(out[inside], gap)
    return out
