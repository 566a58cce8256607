"""The terrain model shared by the planners and the simulator.

Two views of one terrain:

- :class:`Terrain`, what the planners of Chapters 4-5 reason about: a piecewise affine
  ground in the world x-z plane (x forward, z up, m), a list of line segments ``seg_s``
  with x-domains ``[x_lo, x_hi]`` (4.7) and no ground between them (a gap); a goal region
  (Fig. 4.1, purple) and forbidden regions (the saw-tooth of Fig. 5.4), convex polygons of
  CoM positions; and the CoM start.
- :class:`TerrainBox`, what a MultibodyPlant holds: static boxes in the 3D world (platforms,
  steps, slopes).  :meth:`Terrain.to_boxes` turns a planar terrain into boxes for R1's plant
  (R1 moves in the plane y = 0); scenarios list boxes directly.  The plant adapter
  (``sim/terrain.py``) welds them to the world.

Everything is plain data (no pydrake.geometry here), loadable from YAML with
:func:`load_terrain`.  The named terrains are in :mod:`panther_drake.planning.terrains`;
figures and Meshcat drawing in :mod:`panther_drake.viz`.
"""

from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed


@dataclass
class TerrainBox:
    """A static box in the world: platforms, steps, slopes (tilt with ``rpy``)."""

    name: str = "box"
    #: Full extents (m).
    size: list[float] = field(default_factory=lambda: [1.0, 1.0, 0.1])
    #: Centre of the box in the world (m).
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, -0.05])
    #: Roll, pitch, yaw of the box (rad).
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    mu: float = 0.8


class TerrainError(ValueError):
    """A terrain is malformed."""


@dataclass
class TerrainSegment:
    """The segment from ``(x_lo, z_lo)`` to ``(x_hi, z_hi)`` (m), ground below it."""

    x_lo: float = 0.0
    x_hi: float = 1.0
    z_lo: float = 0.0
    z_hi: float = 0.0
    name: str = ""
    mu: float = 0.8

    @property
    def slope(self) -> float:
        """dz/dx of the segment."""
        return (self.z_hi - self.z_lo) / (self.x_hi - self.x_lo)

    @property
    def angle(self) -> float:
        """Inclination (rad), positive uphill in +x."""
        return float(np.arctan(self.slope))

    @property
    def normal(self) -> np.ndarray:
        """Unit normal ``n_hat`` pointing out of the ground, ``[x, z]`` (used in (4.4))."""
        n = np.array([-self.slope, 1.0])
        return n / np.linalg.norm(n)

    @property
    def tangent(self) -> np.ndarray:
        """Unit tangent pointing toward +x, ``[x, z]``."""
        t = np.array([1.0, self.slope])
        return t / np.linalg.norm(t)

    def height(self, x: np.ndarray | float) -> np.ndarray | float:
        """Ground height (m) of the segment's line at ``x``."""
        return self.z_lo + self.slope * (np.asarray(x) - self.x_lo)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A_s, b_s)`` with ``A_s p <= b_s`` for the points of the segment (4.7):
        on its line (two inequalities) and within its x-domain."""
        n = np.array([-self.slope, 1.0])
        c = n @ np.array([self.x_lo, self.z_lo])
        A = np.array([n, -n, [1.0, 0.0], [-1.0, 0.0]])
        b = np.array([c, -c, self.x_hi, -self.x_lo])
        return A, b


@dataclass
class Region:
    """A convex polygon in the x-z plane (counter-clockwise or clockwise vertices, m)."""

    vertices: list[list[float]] = field(default_factory=list)
    name: str = ""

    @staticmethod
    def box(x_lo: float, x_hi: float, z_lo: float, z_hi: float, name: str = "") -> "Region":
        return Region([[x_lo, z_lo], [x_hi, z_lo], [x_hi, z_hi], [x_lo, z_hi]], name)

    def array(self) -> np.ndarray:
        return np.asarray(self.vertices, dtype=float).reshape(-1, 2)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` with ``A p <= b`` inside the polygon."""
        V = self.array()
        center = V.mean(axis=0)
        A, b = [], []
        for i in range(len(V)):
            edge = V[(i + 1) % len(V)] - V[i]
            n = np.array([edge[1], -edge[0]])
            n /= np.linalg.norm(n)
            if n @ (center - V[i]) > 0:  # make n point outward
                n = -n
            A.append(n)
            b.append(n @ V[i])
        return np.array(A), np.array(b)

    def contains(self, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Whether each point ``[x, z]`` (shape (2,) or (K, 2)) is inside (within ``tol``)."""
        A, b = self.halfspaces()
        P = np.atleast_2d(points)
        inside = np.all(P @ A.T <= b + tol, axis=1)
        return inside if np.ndim(points) > 1 else bool(inside[0])


@dataclass
class Terrain:
    """Segments (sorted by x, not overlapping), a goal region and forbidden regions."""

    name: str = "flat"
    segments: list[TerrainSegment] = field(
        default_factory=lambda: [TerrainSegment(-1.0, 3.0, 0.0, 0.0, "ground")])
    #: CoM positions that count as arrived (Fig. 4.1's purple region).
    goal: Region | None = None
    #: CoM start position ``[x, z]`` (m); None lets the planner choose.
    start: list[float] | None = None
    forbidden: list[Region] = field(default_factory=list)

    def validate(self) -> "Terrain":
        if not self.segments:
            raise TerrainError(f"terrain {self.name!r} has no segments")
        for s in self.segments:
            values = (s.x_lo, s.x_hi, s.z_lo, s.z_hi, s.mu)
            if not all(np.isfinite(v) for v in values):
                raise TerrainError(f"terrain {self.name!r}: segment {s.name!r} has NaN or inf")
            if not s.x_hi > s.x_lo:
                raise TerrainError(f"terrain {self.name!r}: segment {s.name!r} needs "
                                   f"x_hi > x_lo, got [{s.x_lo}, {s.x_hi}]")
            if s.mu < 0:
                raise TerrainError(f"terrain {self.name!r}: segment {s.name!r} has mu < 0")
        order = sorted(self.segments, key=lambda s: s.x_lo)
        for a, b in pairwise(order):
            if b.x_lo < a.x_hi - 1e-12:
                raise TerrainError(f"terrain {self.name!r}: segments {a.name!r} and "
                                   f"{b.name!r} overlap in x")
        self.segments = order
        for region in ([self.goal] if self.goal else []) + list(self.forbidden):
            V = region.array()
            if len(V) < 3 or not np.all(np.isfinite(V)):
                raise TerrainError(f"terrain {self.name!r}: region {region.name!r} needs "
                                   f">= 3 finite vertices")
        if self.start is not None and (len(self.start) != 2
                                       or not np.all(np.isfinite(self.start))):
            raise TerrainError(f"terrain {self.name!r}: start must be [x, z]")
        return self

    @property
    def x_range(self) -> tuple[float, float]:
        return self.segments[0].x_lo, self.segments[-1].x_hi

    def segment_index(self, x: float) -> int | None:
        """Index of the segment under ``x``, or None over a gap or outside."""
        for i, s in enumerate(self.segments):
            if s.x_lo <= x <= s.x_hi:
                return i
        return None

    def height(self, x: np.ndarray | float) -> np.ndarray:
        """Ground height under ``x`` (m); NaN over gaps and outside the terrain."""
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.full(xs.shape, np.nan)
        for s in self.segments:
            mask = (xs >= s.x_lo) & (xs <= s.x_hi)
            out[mask] = np.maximum(np.where(np.isnan(out[mask]), -np.inf, out[mask]),
                                   s.height(xs[mask]))
        return out if np.ndim(x) else out[:1]

    def collides(self, points: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """Whether points ``[x, z]`` (K, 2) are below the ground plus ``clearance`` or
        inside a forbidden region.  Over a gap only forbidden regions count."""
        P = np.atleast_2d(np.asarray(points, dtype=float))
        h = self.height(P[:, 0])
        below = np.where(np.isnan(h), False, P[:, 1] < h + clearance)
        for region in self.forbidden:
            below |= region.contains(P)
        return below

    def in_goal(self, point: np.ndarray, tol: float = 1e-6) -> bool:
        return self.goal is not None and bool(self.goal.contains(np.asarray(point), tol))

    def to_boxes(self, depth: float = 1.0, width: float = 1.0,
                 slab: float = 0.05) -> list[TerrainBox]:
        """The terrain as :class:`TerrainBox` es in the world frame (m, rad), ``width`` deep
        in y around the plane y = 0 in which the planar robots move.

        Each segment becomes a slab of thickness ``slab`` whose top face is the segment
        (pitched by ``-angle`` about world y: a positive pitch turns +x toward -z), on a
        pillar over the segment's x-domain that reaches ``depth`` below the lowest segment,
        so steps have vertical walls and gaps stay empty.
        """
        z_floor = min(min(s.z_lo, s.z_hi) for s in self.segments) - depth
        boxes = []
        for s in self.segments:
            name = s.name or "segment"
            length = float(np.hypot(s.x_hi - s.x_lo, s.z_hi - s.z_lo))
            mid = np.array([(s.x_lo + s.x_hi) / 2, (s.z_lo + s.z_hi) / 2])
            center = mid - s.normal * slab / 2
            boxes.append(TerrainBox(name=f"{name}_surface", size=[length, width, slab],
                                    position=[float(center[0]), 0.0, float(center[1])],
                                    rpy=[0.0, -s.angle, 0.0], mu=s.mu))
            top = min(s.z_lo, s.z_hi) - slab * np.cos(s.angle)
            if top > z_floor:
                boxes.append(TerrainBox(
                    name=f"{name}_pillar", size=[s.x_hi - s.x_lo, width, float(top - z_floor)],
                    position=[float(mid[0]), 0.0, float((top + z_floor) / 2)], mu=s.mu))
        return boxes


def load_terrain(filename: str | Path) -> Terrain:
    """Loads a :class:`Terrain` from YAML (``yaml_load_typed``) and validates it."""
    path = Path(filename)
    if not path.is_file():
        raise TerrainError(f"terrain file not found: {path}")
    try:
        terrain = yaml_load_typed(schema=Terrain, filename=str(path))
    except Exception as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise TerrainError(f"{path}: {first}") from e
    return terrain.validate()
