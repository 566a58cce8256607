"""Path shortcut (Algorithm 3) with ConnectWithR (5.2).

A path is a list of :class:`PathNode`: stance reference points ``p`` (world,
m), the touchdown velocity ``v_in`` and the liftoff velocity ``v_out`` of
each stance (m/s; None at rest: the start has no ``v_in``, the goal stance no
``v_out``), and the flight time to the next node.

ConnectWithR (5.2) asks for ``v_out^i in R(v_in^i)`` (5.2b),
``v_in^j in R^-1(v_out^j)`` (5.2c) and ``x_in^j = Phi(x_out^i, T_air)`` (5.2d)
with a constant objective.  For a fixed ``T_air`` (5.2d) fixes both
velocities (:func:`~panther_drake.planning.hybrid.rrt.flight_to`), so the NLP is
one-dimensional in disguise; we solve it globally by scanning ``T_air`` and
keep the flight time with the largest margin inside both polygons.  We also
require ``v_out^j in R(v_in^j)`` for the new ``v_in^j`` (the forward map at the
next stance), which (5.2c) approximates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from panther_drake.planning.hybrid.reachability import ConvexPolygon
from panther_drake.planning.hybrid.rrt import RRTConfig, flight_to, projectile
from panther_drake.planning.terrain import Terrain

__all__ = ["PathNode", "ShortcutConfig", "connect_with_r", "shortcut"]


@dataclass
class PathNode:
    p: np.ndarray
    v_in: np.ndarray | None
    v_out: np.ndarray | None
    t_air: float = 0.0  # flight time to the next node (s)
    segment: int | None = None
    tree_id: int = -1
    flight: np.ndarray | None = None  # sampled CoM points of the flight to the next node


@dataclass(frozen=True)
class ShortcutConfig:
    #: Flight-time range and resolution scanned by ConnectWithR (s); chosen.
    air_time: tuple[float, float] = (0.2, 1.6)
    n_scan: int = 300
    #: Minimum margin inside the polygons (m/s); chosen (robustness to the
    #: nearest-cell approximation of the map).
    margin: float = 0.0


ForwardMap = Callable[[np.ndarray | None], ConvexPolygon | None]


def connect_with_r(p_i: np.ndarray, v_in_i: np.ndarray | None, p_j: np.ndarray,
                   v_out_j: np.ndarray | None, forward: ForwardMap, reverse: ForwardMap,
                   cfg: ShortcutConfig | None = None):
    """Solves (5.2); returns ``(v_out_i, v_in_j, T_air)`` or None if infeasible."""
    cfg = cfg or ShortcutConfig()
    R_i = forward(v_in_i)
    R_j = reverse(v_out_j)
    if R_i is None or R_j is None:
        return None
    T = np.linspace(cfg.air_time[0], cfg.air_time[1], cfg.n_scan)
    vo, vi = flight_to(p_i, p_j, T[:, None])
    margin = np.minimum(R_i.margin(vo), R_j.margin(vi))
    feasible = margin >= cfg.margin
    if not feasible.any():
        return None
    order = np.argsort(-np.where(feasible, margin, -np.inf))
    for k in order[: min(len(order), 20)]:
        if not feasible[k]:
            break
        if v_out_j is not None:
            R_next = forward(vi[k])
            if R_next is None or not R_next.contains(v_out_j):
                continue
        return vo[k], vi[k], float(T[k])
    return None


def shortcut(path: list[PathNode], forward: ForwardMap, reverse: ForwardMap, terrain: Terrain,
             rrt_cfg: RRTConfig, cfg: ShortcutConfig | None = None) -> list[PathNode]:
    """Algorithm 3: replaces chains of jumps by single jumps where (5.2) and the
    terrain allow.  Returns a new path; the input is not modified."""
    cfg = cfg or ShortcutConfig()
    nodes = [replace(n) for n in path]
    N = len(nodes) - 1
    out = [nodes[0]]
    i = 0
    while i < N:
        for j in range(N, i, -1):
            xi, xj = out[-1], nodes[j]
            success = False
            if j > i + 1:
                sol = connect_with_r(xi.p, xi.v_in, xj.p, xj.v_out, forward, reverse, cfg)
                if sol is not None:
                    v_out = sol[0]
                    fl = projectile(xi.p, v_out, terrain, rrt_cfg, target_x=float(xj.p[0]))
                    success = not fl.collision
            if success:
                out[-1] = replace(xi, v_out=v_out, t_air=fl.t_flight, flight=fl.points)
                out.append(replace(xj, v_in=fl.v_land, p=fl.p_land))
                i = j
                break
            if j == i + 1:
                out.append(xj)
                i += 1
    return out
