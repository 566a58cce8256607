"""The quasi-static baseline planner (Section 5.4.3).

"This method is similar to the proposed one except that it does not utilize
the velocity reachability map ... The quasi-static planning assumes that each
step starts with zero velocity and can achieve maximum velocity v_max in
every direction", so the landing points it can reach lie under the parabolic
envelope of ``v_max`` [39].  Here that is the same RRT (:mod:`.rrt`) with one
control set for every node, whatever the node's touchdown velocity: the robot
comes to rest at every foothold and jumps again from rest.  Two choices of
that set (``QuasiStaticConfig.control_set``):

- ``"rest"`` (default): ``R(rest)`` of the map (eroded like the hybrid planner's
  sets), the launch velocities this robot really reaches from a standing start;
- ``"envelope"``: the thesis' disk sector ``{|v| <= v_max, elevation in
  [e_min, 180 deg - e_min]}`` (a 32-gon), ``v_max`` by default the smallest
  extent of ``R(rest)`` over the sector (:func:`v_max_from_map`).

A landing is accepted only where the map says it can stop.  With
``trajopt=True`` (default) every foothold's stances are certified like the
hybrid planner's: TO^1 of the landing to rest and TO^1 of the jump from rest
(trim and resume on a failure), so its time is comparable with the hybrid
planner's (Fig. 5.7).  The result has no :class:`JumpPlan` (the stop-and-go
stances are not joined into one trajectory); ``result.stances`` holds them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from panther_drake.planning.hybrid.planner import HybridConfig, HybridResult, _run, _vin_box
from panther_drake.planning.hybrid.reachability import (
    ConvexPolygon,
    ReachabilityMap,
    load_default_map,
)
from panther_drake.planning.hybrid.rrt import RRTConfig
from panther_drake.planning.hybrid.stance_to import StanceTOConfig
from panther_drake.planning.terrain import Terrain
from panther_drake.robots.hopper_r1 import HopperR1Params

__all__ = ["QuasiStaticConfig", "plan_quasi_static", "quasi_static_set", "v_max_from_map"]


@dataclass(frozen=True)
class QuasiStaticConfig:
    #: Launch speed bound (m/s); None derives it from the map (:func:`v_max_from_map`).
    v_max: float | None = None
    #: Smallest launch elevation (deg); chosen: the map's grid starts at v_z = 0.5 m/s, so
    #: flatter launch directions are limited by the grid, not by the robot.
    min_elevation_deg: float = 45.0
    n_vertices: int = 32
    #: "rest": R(rest) of the map; "envelope": the v_max disk sector (see the module).
    control_set: str = "rest"
    #: Certify every stance with TO^1 (landing to rest, jump from rest).
    trajopt: bool = True
    #: Erosion of R(rest) (m/s), as :attr:`HybridConfig.map_margin`.
    map_margin: float = 0.2
    rrt: RRTConfig = field(default_factory=RRTConfig)
    max_time: float = 30.0
    budget_clock: str = "wall"
    #: TO^1 of the certification; None: that of :class:`HybridConfig` (same stances).
    to: StanceTOConfig | None = None

    def __post_init__(self) -> None:
        if self.v_max is not None and not self.v_max > 0:
            raise ValueError(f"v_max must be positive, got {self.v_max}")
        if not 0 <= self.min_elevation_deg < 90:
            raise ValueError("min_elevation_deg must be in [0, 90)")
        if self.control_set not in ("rest", "envelope"):
            raise ValueError(f"control_set must be 'rest' or 'envelope', got "
                             f"{self.control_set!r}")


def _ray_extent(poly: ConvexPolygon, u: np.ndarray) -> float:
    """Largest s with s u in ``poly`` (0 if the origin is outside and the ray misses)."""
    Au = poly.A @ u
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(Au > 1e-12, poly.b / Au, np.inf)
    lo = np.where(Au < -1e-12, poly.b / Au, -np.inf)
    s_hi, s_lo = float(np.min(s)), float(np.max(lo))
    return max(0.0, s_hi) if s_hi >= max(s_lo, 0.0) else 0.0


def v_max_from_map(rmap: ReachabilityMap, min_elevation_deg: float = 45.0,
                   n: int = 64) -> float:
    """Smallest extent of ``R(rest)`` over launch directions in the sector (m/s)."""
    R0 = rmap.forward(None)
    if R0 is None:
        raise ValueError("the map has no jump from rest")
    e = np.radians(min_elevation_deg)
    angles = np.linspace(e, np.pi - e, n)
    return min(_ray_extent(R0, np.array([np.cos(a), np.sin(a)])) for a in angles)


def quasi_static_set(v_max: float, min_elevation_deg: float = 45.0,
                     n_vertices: int = 32) -> ConvexPolygon:
    """The disk sector of launch velocities (a convex polygon with the origin)."""
    e = np.radians(min_elevation_deg)
    a = np.linspace(e, np.pi - e, n_vertices - 1)
    pts = np.vstack([[0.0, 0.0], np.column_stack([np.cos(a), np.sin(a)]) * v_max])
    poly = ConvexPolygon.hull(pts)
    if poly is None:
        raise ValueError("degenerate quasi-static set")
    return poly


class _QuasiStaticMaps:
    """One control set for every node; a landing must be able to stop (map)."""

    def __init__(self, region: ConvexPolygon, rmap: ReachabilityMap):
        self.region = region
        self.rmap = rmap
        box = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
        self.anything = ConvexPolygon.hull(box)

    def forward(self, v_in):
        return self.region if v_in is None or self.rmap.can_stop(v_in) else None

    def reverse(self, v_out):
        return self.anything

    def can_stop(self, v_in) -> bool:
        return self.rmap.can_stop(v_in)


def plan_quasi_static(terrain: Terrain, rmap: ReachabilityMap | None = None,
                      config: QuasiStaticConfig | None = None, seed: int = 0,
                      params: HopperR1Params | None = None) -> HybridResult:
    """The baseline of Section 5.4.3 on ``terrain``; ``result.path_shortcut`` is its path."""
    terrain.validate()
    if terrain.goal is None:
        raise ValueError(f"terrain {terrain.name!r} has no goal region")
    cfg = config or QuasiStaticConfig()
    rmap = rmap or load_default_map()
    hcfg = HybridConfig(rrt=cfg.rrt, max_time=cfg.max_time, budget_clock=cfg.budget_clock,
                        map_margin=cfg.map_margin)
    if cfg.to is not None:
        hcfg = replace(hcfg, to=cfg.to)
    if cfg.control_set == "rest":
        region = rmap.eroded("forward", rmap.vin_index(None), cfg.map_margin)
        if region is None:
            raise ValueError("the map has no jump from rest")
        v_max = float(np.max(np.linalg.norm(region.vertices, axis=1)))
    else:
        v_max = (cfg.v_max if cfg.v_max is not None
                 else v_max_from_map(rmap, cfg.min_elevation_deg))
        region = quasi_static_set(v_max, cfg.min_elevation_deg, cfg.n_vertices)
    maps = _QuasiStaticMaps(region, rmap)
    res = _run(terrain, maps, params or HopperR1Params.chapter5(), hcfg, seed,
               v_box=_vin_box(rmap), trajopt="quasi_static" if cfg.trajopt else False)
    res.verification = {"v_max": v_max, "control_set": cfg.control_set}
    return res
