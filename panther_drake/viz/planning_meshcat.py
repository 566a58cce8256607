"""Meshcat drawing for the jumping planners: the terrain scene and a planned CoM path.

All drawing is in the world frame (m); the planar terrains and plans of Chapters 4-5 live in
the x-z plane at y = 0.

- :func:`draw_terrain`: the terrain's boxes (:meth:`Terrain.to_boxes`, the same boxes the
  plant collides with), the goal region (purple) and forbidden regions (red).
- :func:`terrain_camera`: a side view framing a terrain.
- :func:`record_com_plan`: a recording of a plan's CoM alone (no robot, no simulation).
- :func:`save_recording`: stops a Meshcat recording and writes it as one HTML file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

from panther_drake.planning.plan import JumpPlan
from panther_drake.planning.terrain import Terrain
from panther_drake.viz.meshcat_scene import quiet_meshcat

__all__ = ["draw_terrain", "record_com_plan", "save_recording", "terrain_camera"]

TERRAIN_RGBA = Rgba(0.55, 0.6, 0.55, 1.0)
GOAL_RGBA = Rgba(0.6, 0.2, 0.8, 0.3)
FORBIDDEN_RGBA = Rgba(0.9, 0.1, 0.1, 0.3)


def draw_terrain(meshcat: Meshcat, terrain: Terrain, path: str = "/terrain") -> None:
    """Draws the terrain's boxes, the goal region and the forbidden regions under ``path``.

    Regions are drawn as their bounding boxes, 0.3 m deep in y."""
    for i, box in enumerate(terrain.to_boxes()):
        meshcat.SetObject(f"{path}/segment_{i}", Box(*box.size), TERRAIN_RGBA)
        meshcat.SetTransform(f"{path}/segment_{i}",
                             RigidTransform(RollPitchYaw(box.rpy), box.position))
    regions = [("goal", terrain.goal, GOAL_RGBA)] if terrain.goal else []
    regions += [(f"forbidden_{i}", r, FORBIDDEN_RGBA) for i, r in enumerate(terrain.forbidden)]
    for name, region, color in regions:
        V = region.array()
        lo, hi = V.min(axis=0), V.max(axis=0)
        meshcat.SetObject(f"{path}/{name}", Box(hi[0] - lo[0], 0.3, hi[1] - lo[1]), color)
        meshcat.SetTransform(f"{path}/{name}",
                             RigidTransform([(lo[0] + hi[0]) / 2, 0.0, (lo[1] + hi[1]) / 2]))


def terrain_camera(terrain: Terrain) -> tuple[tuple[float, float, float],
                                              tuple[float, float, float]]:
    """Camera position and target (world, m) viewing ``terrain`` from -y: aimed at the
    middle of its x-range at half the height of its highest segment or goal, far enough
    back to see all of it (at least 1.2 m), slightly from above."""
    x_lo, x_hi = terrain.x_range
    z_hi = max(max(s.z_lo, s.z_hi) for s in terrain.segments)
    if terrain.goal is not None:
        z_hi = max(z_hi, float(terrain.goal.array()[:, 1].max()))
    xc, zc = 0.5 * (x_lo + x_hi), 0.5 * z_hi
    dist = max(1.2, 1.1 * (x_hi - x_lo), 1.6 * z_hi)
    return (xc, -dist, zc + 0.15 * dist), (xc, 0.0, zc)


def save_recording(meshcat: Meshcat, filename: str | Path) -> Path:
    """Stops the recording of ``meshcat``, publishes it and writes the standalone HTML page
    (creating folders); returns the path."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    path = Path(filename)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path


def record_com_plan(plan: JumpPlan, terrain: Terrain, filename: str | Path,
                    meshcat: Meshcat | None = None, fps: float = 60.0) -> Path:
    """Writes a Meshcat HTML file animating the planned CoM (x-z plane at y = 0) over the
    terrain, with the CoM path as a line and the footholds as spheres; no robot and no
    simulation (``sim.r1_execute.record_plan_motion`` poses R1's legs too)."""
    meshcat = meshcat or quiet_meshcat()
    draw_terrain(meshcat, terrain)
    s = plan.sample(dt=1.0 / fps)
    P = s["com"]
    line = np.vstack([P[:, 0], np.zeros(len(P)), P[:, 1]])
    meshcat.SetLine("/plan/com_path", line, 2.0, Rgba(0.1, 0.1, 0.1, 1.0))
    for k, st in enumerate(plan.stances):
        meshcat.SetObject(f"/plan/foot_{k}", Sphere(0.015), Rgba(0.2, 0.2, 0.9, 1.0))
        meshcat.SetTransform(f"/plan/foot_{k}", RigidTransform([st.foot[0], 0.0, st.foot[1]]))
    meshcat.SetObject("/plan/com", Sphere(0.03), Rgba(0.9, 0.5, 0.1, 1.0))
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    anim = meshcat.get_mutable_recording()
    for i in range(len(s["t"])):
        anim.SetTransform(i, "/plan/com", RigidTransform([P[i, 0], 0.0, P[i, 1]]))
    return save_recording(meshcat, filename)
