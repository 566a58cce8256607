"""A Meshcat recording of a jump plan (no simulation): terrain, CoM path, an animated CoM."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.planning.plan import JumpPlan
from panther_drake.planning.terrain import Terrain, draw_terrain


def record_plan(plan: JumpPlan, terrain: Terrain, filename: str | Path, meshcat=None,
                fps: float = 60.0) -> Path:
    """Writes a Meshcat StaticHtml file animating the planned CoM (x-z plane at y = 0)."""
    from pydrake.geometry import Meshcat, Rgba, Sphere
    from pydrake.math import RigidTransform

    meshcat = meshcat or Meshcat()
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
    meshcat.StopRecording()
    meshcat.PublishRecording()
    path = Path(filename)
    path.write_text(meshcat.StaticHtml())
    return path
