"""Kinodynamic RRT with reachability-informed control sampling (Algorithm 1, Algorithm 2).

A node is ``x = [p_x, p_z, v_x, v_z]``: ``p`` the reference point ``c`` of a
stance (the CoM ``h_nominal`` above the foothold, world frame, m) and ``v``
the incoming (touchdown) velocity of its parabola (m/s); the root starts at
rest.  ``RandomSample`` draws the x-position on the terrain's segments and the
velocity in the map's grid box (3 numbers, Section 5.3.1; ``p_z`` follows from
the terrain).  ``FindParent`` uses the weighted Euclidean metric with weights
``[10, 30, 0.1, 0.01]`` (Section 5.3.2).  ``STEER`` (Algorithm 2): connect the
parent to the sample kinematically (minimum-speed parabola), project that
velocity onto ``R(v_parent)`` (the QP of Section 5.3.2, exact in 2D), sample
around the projection with a Gaussian whose sigma is the distance to the
farthest vertex, reject samples outside ``R(v_parent)``, and fly the parabola
(``Projectile``) until it lands on a segment or collides.

The control set is pluggable: the hybrid planner uses ``R(v_in)`` of the map,
the quasi-static baseline a fixed set (:mod:`.quasi_static`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from panther_drake.planning.hybrid.reachability import ConvexPolygon
from panther_drake.planning.plan import A_G, GRAVITY
from panther_drake.planning.terrain import Terrain

__all__ = ["FlightResult", "RRTConfig", "Tree", "connect", "metric", "projectile", "steer"]

#: Weights of the distance metric on [p_x, p_z, v_x, v_z] (Section 5.3.2).
METRIC_WEIGHTS = np.array([10.0, 30.0, 0.1, 0.01])


@dataclass(frozen=True)
class RRTConfig:
    """Settings of the sampling stage (values the thesis does not give are chosen)."""

    #: CoM height of the node reference point above the foothold (m); equal to
    #: :attr:`StanceTOConfig.h_nominal`.
    h_nominal: float = 0.18
    #: N_try of Algorithm 2; chosen.
    n_try: int = 10
    #: Rejection-sampling attempts per SampleWithBias draw; chosen.
    n_reject: int = 30
    #: Probability of sampling the goal region's x-range (goal bias); chosen.
    goal_bias: float = 0.15
    #: Flight sampling step for collision checks (s); chosen.
    dt: float = 0.01
    #: Longest flight considered (s); chosen.
    max_flight: float = 2.0
    #: Minimum CoM clearance above the ground during a flight (m); chosen (the foot
    #: hangs below the CoM): checked wherever ground is below the CoM.
    clearance: float = 0.1
    #: Distance a foothold keeps from the ends of its segment (m); chosen.
    foot_margin: float = 0.05
    #: Shortest flight accepted (s); chosen (leaves room for liftoff/touchdown shifts).
    min_flight: float = 0.2
    #: Sampling budget of one RRT run; chosen.
    max_samples: int = 20000
    #: Weights of the metric (Section 5.3.2).
    weights: tuple[float, float, float, float] = tuple(METRIC_WEIGHTS.tolist())

    def __post_init__(self) -> None:
        if self.n_try < 1 or self.n_reject < 1 or self.max_samples < 1:
            raise ValueError("n_try, n_reject and max_samples must be >= 1")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must be in [0, 1], got {self.goal_bias}")
        if not (self.dt > 0 and self.max_flight > self.dt):
            raise ValueError("need dt > 0 and max_flight > dt")
        if not 0 <= self.clearance <= self.h_nominal:
            raise ValueError("clearance must be in [0, h_nominal]")


def metric(x1: np.ndarray, X2: np.ndarray, weights=METRIC_WEIGHTS) -> np.ndarray:
    """Weighted Euclidean distance rho (Section 5.3.2) from ``x1`` (4,) to rows of ``X2``."""
    d = np.atleast_2d(X2) - x1
    return np.sqrt(np.sum(np.asarray(weights) * d * d, axis=1))


def connect(p_from: np.ndarray, p_to: np.ndarray) -> tuple[np.ndarray, float]:
    """``Connect`` of Algorithm 2: the minimum-speed parabola from ``p_from`` to ``p_to``.

    ``v(T) = (dp - a_g T^2 / 2) / T``; ``|v|^2`` is smallest at
    ``T^4 = 4 |dp|^2 / g^2``.  Returns the launch velocity and flight time.
    """
    dp = np.asarray(p_to, float) - np.asarray(p_from, float)
    T = max(np.sqrt(2.0 * np.linalg.norm(dp) / GRAVITY), 1e-3)
    return (dp - 0.5 * A_G * T * T) / T, float(T)


def flight_to(p_from: np.ndarray, p_to: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Launch and arrival velocities of the parabola from ``p_from`` to ``p_to`` in time T (4.5)."""
    v = (np.asarray(p_to, float) - np.asarray(p_from, float) - 0.5 * A_G * T * T) / T
    return v, v + A_G * T


@dataclass
class FlightResult:
    """Outcome of ``Projectile``: a landing node or a collision."""

    collision: bool
    p_land: np.ndarray | None = None  # reference point c of the landing stance
    v_land: np.ndarray | None = None
    t_flight: float = 0.0
    segment: int | None = None
    points: np.ndarray | None = None  # sampled CoM path (K, 2)


def _segment_ok(terrain: Terrain, k: int, x: float, margin: float) -> bool:
    s = terrain.segments[k]
    return s.x_lo + margin <= x <= s.x_hi - margin


def projectile(p0: np.ndarray, v0: np.ndarray, terrain: Terrain, cfg: RRTConfig,
               target_x: float | None = None) -> FlightResult:
    """``Projectile``: flies the CoM parabola from ``p0`` with ``v0`` and finds its landing.

    The CoM lands where it first comes down to ``h_nominal`` above a segment
    (descending, the foothold at least ``foot_margin`` inside the segment).
    Collision: the CoM gets below that height while ascending (clipping a
    step), comes within ``clearance`` of the ground, enters a forbidden region,
    leaves the terrain's x-range or falls below it.  ``target_x``: a landing is
    accepted only at that foothold x (the shortcut's check), within 1 mm.
    """
    p0 = np.asarray(p0, float)
    v0 = np.asarray(v0, float)
    ts = np.arange(cfg.dt, cfg.max_flight + 0.5 * cfg.dt, cfg.dt)
    P = p0 + np.outer(ts, v0) + 0.5 * np.outer(ts * ts, A_G)
    vz = v0[1] - GRAVITY * ts
    x_lo, x_hi = terrain.x_range
    z_floor = min(min(s.z_lo, s.z_hi) for s in terrain.segments)
    h = terrain.height(P[:, 0])
    below = np.where(np.isnan(h), False, P[:, 1] < h + cfg.h_nominal)
    out = (P[:, 0] < x_lo) | (P[:, 0] > x_hi) | (P[:, 1] < z_floor)
    first_below = int(np.argmax(below)) if below.any() else len(ts)
    first_out = int(np.argmax(out)) if out.any() else len(ts)
    if first_out <= first_below or first_below == len(ts):
        return FlightResult(True, points=P[:first_out + 1])
    k = first_below
    if vz[k] >= 0:
        return FlightResult(True, points=P[:k + 1])
    seg = terrain.segment_index(P[k, 0])
    s = terrain.segments[seg]
    # Exact crossing with z = h_seg + h_nominal (flat segment), the descending root.
    z_target = s.height(P[k, 0]) + cfg.h_nominal
    a, b, c = -0.5 * GRAVITY, v0[1], p0[1] - z_target
    disc = b * b - 4 * a * c
    if disc < 0:
        return FlightResult(True, points=P[:k + 1])
    t_land = float((-b - np.sqrt(disc)) / (2 * a))
    x_land = p0[0] + v0[0] * t_land
    if not _segment_ok(terrain, seg, x_land, cfg.foot_margin) or t_land < cfg.min_flight:
        return FlightResult(True, points=P[:k + 1])
    if abs(s.slope) > 1e-9 and abs(s.height(x_land) + cfg.h_nominal - z_target) > 1e-6:
        return FlightResult(True, points=P[:k + 1])
    # Clearance and forbidden regions along the flight up to the landing.
    mask = ts < t_land
    Pf = np.vstack([P[mask], [x_land, z_target]])
    hf = terrain.height(Pf[:-1, 0])
    low = np.where(np.isnan(hf), False, Pf[:-1, 1] < hf + cfg.clearance)
    if low.any() or any(r.contains(Pf).any() for r in terrain.forbidden):
        return FlightResult(True, points=Pf)
    if target_x is not None and abs(x_land - target_x) > 1e-3:
        return FlightResult(True, points=Pf)
    return FlightResult(False, np.array([x_land, z_target]), v0 + A_G * t_land, t_land, seg, Pf)


def sample_with_bias(rng: np.random.Generator, v_proj: np.ndarray, region: ConvexPolygon,
                     n_reject: int) -> np.ndarray | None:
    """``SampleWithBias``: Gaussian around ``v_proj`` with sigma = distance to the farthest
    vertex of ``region``; samples outside ``region`` are rejected (Section 5.3.2)."""
    sigma = max(region.farthest_vertex_distance(v_proj), 1e-6)
    V = v_proj + sigma * rng.standard_normal((n_reject, 2))
    inside = region.contains(V)
    if not inside.any():
        return None
    return V[int(np.argmax(inside))]


@dataclass
class Tree:
    """The RRT: nodes in arrays; ``alive`` marks nodes not trimmed (Algorithm 1, line 14)."""

    root: np.ndarray  # reference point c of the start stance (m)
    capacity: int = 1024
    X: np.ndarray = field(init=False)  # (n, 4) [p, v_in]
    parent: list[int] = field(init=False)
    v_out: list[np.ndarray | None] = field(init=False)  # parent's liftoff velocity to here
    t_air: list[float] = field(init=False)
    segment: list[int | None] = field(init=False)
    alive: list[bool] = field(init=False)
    flights: list[np.ndarray | None] = field(init=False)

    def __post_init__(self) -> None:
        self.X = np.zeros((self.capacity, 4))
        self.X[0, :2] = self.root
        self.parent, self.v_out, self.t_air = [-1], [None], [0.0]
        self.segment, self.alive, self.flights = [None], [True], [None]
        self.n = 1

    def add(self, parent: int, p: np.ndarray, v_in: np.ndarray, v_out: np.ndarray,
            t_air: float, segment: int | None, flight: np.ndarray | None) -> int:
        if self.n == len(self.X):
            self.X = np.vstack([self.X, np.zeros_like(self.X)])
        i = self.n
        self.X[i, :2], self.X[i, 2:] = p, v_in
        self.parent.append(parent)
        self.v_out.append(np.asarray(v_out, float))
        self.t_air.append(float(t_air))
        self.segment.append(segment)
        self.alive.append(True)
        self.flights.append(flight)
        self.n += 1
        return i

    def path_to(self, i: int) -> list[int]:
        """``T.FindPath``: node indices from the root to ``i``."""
        out = []
        while i >= 0:
            out.append(i)
            i = self.parent[i]
        return out[::-1]

    def trim(self, i: int) -> int:
        """``T.Trim``: removes the sub-tree rooted at ``i`` (never the root); returns the count."""
        if i == 0:
            raise ValueError("the root cannot be trimmed")
        children: dict[int, list[int]] = {}
        for k in range(1, self.n):
            children.setdefault(self.parent[k], []).append(k)
        stack, count = [i], 0
        while stack:
            k = stack.pop()
            if self.alive[k]:
                self.alive[k] = False
                count += 1
            stack.extend(children.get(k, []))
        return count

    def nearest(self, x: np.ndarray, expandable: np.ndarray, weights) -> int | None:
        """``FindParent``: nearest alive, expandable node under the metric."""
        mask = np.asarray(self.alive[: self.n]) & expandable[: self.n]
        if not mask.any():
            return None
        d = metric(x, self.X[: self.n], weights)
        d[~mask] = np.inf
        return int(np.argmin(d))

    @property
    def size(self) -> int:
        return int(np.sum(self.alive[: self.n]))


def random_sample(rng: np.random.Generator, terrain: Terrain, v_box: np.ndarray,
                  cfg: RRTConfig) -> np.ndarray:
    """``RandomSample``: x on a segment (by length), ``p_z`` from the terrain, ``v`` in the box.

    With probability ``goal_bias`` the x-position is drawn over the goal region.
    """
    segs = terrain.segments
    if terrain.goal is not None and rng.random() < cfg.goal_bias:
        V = terrain.goal.array()
        x = rng.uniform(V[:, 0].min(), V[:, 0].max())
        k = terrain.segment_index(x)
        if k is None:
            k = int(np.argmin([abs(0.5 * (s.x_lo + s.x_hi) - x) for s in segs]))
    else:
        lengths = np.array([s.x_hi - s.x_lo for s in segs])
        k = int(rng.choice(len(segs), p=lengths / lengths.sum()))
        x = rng.uniform(segs[k].x_lo, segs[k].x_hi)
    z = float(segs[k].height(x)) + cfg.h_nominal
    v = rng.uniform(v_box[0], v_box[1])
    return np.array([x, z, v[0], v[1]])


def steer(rng: np.random.Generator, x_rand: np.ndarray, p_parent: np.ndarray,
          region: ConvexPolygon, terrain: Terrain, cfg: RRTConfig,
          accept: Callable[[FlightResult], bool] | None = None,
          ) -> tuple[FlightResult, np.ndarray] | None:
    """``STEER`` (Algorithm 2).  Returns the landing and the liftoff velocity, or None."""
    v_guess, _ = connect(p_parent, x_rand[:2])
    v_proj = region.project(v_guess)
    for _ in range(cfg.n_try):
        v = sample_with_bias(rng, v_proj, region, cfg.n_reject)
        if v is None:
            continue
        fl = projectile(p_parent, v, terrain, cfg)
        if not fl.collision and (accept is None or accept(fl)):
            return fl, v
    return None
