"""The quasi-static baseline planner (Section 5.4.3).

"This method is similar to the proposed one except that it does not utilize
the velocity reachability map ... The quasi-static planning assumes that each
step starts with zero velocity and can achieve maximum velocity v_max in
every direction", so the landing points it can reach lie under the parabolic
envelope of ``v_max`` [39].  Here that is the same RRT (:mod:`.rrt`) whose
control set is the fixed disk sector ``{|v| <= v_max, elevation in
[e_min, 180 deg - e_min]}`` for every node (a 32-gon), whatever the node's
touchdown velocity, and whose goal test only asks for the goal region
(every landing is assumed to stop).  ``v_max`` defaults to the largest speed
the map's ``R(rest)`` reaches *in every direction* of that sector (the
smallest ray extent), i.e. what the robot can do from a standing start.
The baseline returns a kinematic path (no stance TO); it is compared on
success and planning time (Fig. 5.7).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panther_drake.planning.hybrid.planner import HybridConfig, HybridResult, _run, _vin_box
from panther_drake.planning.hybrid.reachability import (
    ConvexPolygon,
    ReachabilityMap,
    load_default_map,
)
from panther_drake.planning.hybrid.rrt import RRTConfig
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
    rrt: RRTConfig = field(default_factory=RRTConfig)
    max_time: float = 30.0
    budget_clock: str = "wall"

    def __post_init__(self) -> None:
        if self.v_max is not None and not self.v_max > 0:
            raise ValueError(f"v_max must be positive, got {self.v_max}")
        if not 0 <= self.min_elevation_deg < 90:
            raise ValueError("min_elevation_deg must be in [0, 90)")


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
    def __init__(self, region: ConvexPolygon):
        self.region = region
        box = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
        self.anything = ConvexPolygon.hull(box)

    def forward(self, v_in):
        return self.region

    def reverse(self, v_out):
        return self.anything

    def can_stop(self, v_in) -> bool:
        return True


def plan_quasi_static(terrain: Terrain, rmap: ReachabilityMap | None = None,
                      config: QuasiStaticConfig | None = None, seed: int = 0,
                      params: HopperR1Params | None = None) -> HybridResult:
    """The baseline of Section 5.4.3 on ``terrain``; ``result.path_shortcut`` is its plan."""
    terrain.validate()
    if terrain.goal is None:
        raise ValueError(f"terrain {terrain.name!r} has no goal region")
    cfg = config or QuasiStaticConfig()
    rmap = rmap or load_default_map()
    v_max = cfg.v_max if cfg.v_max is not None else v_max_from_map(rmap, cfg.min_elevation_deg)
    maps = _QuasiStaticMaps(quasi_static_set(v_max, cfg.min_elevation_deg, cfg.n_vertices))
    hcfg = HybridConfig(rrt=cfg.rrt, max_time=cfg.max_time, budget_clock=cfg.budget_clock)
    res = _run(terrain, maps, params or HopperR1Params.chapter5(), hcfg, seed,
               v_box=_vin_box(rmap), trajopt=False)
    res.verification = {"v_max": v_max}
    return res
