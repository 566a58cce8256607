"""``ReferenceGhost``: the body pose the controller is asked to track, drawn in Meshcat as
a translucent box (the size of Panther's body) with its frame axes, beside the robot."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from panther_drake.reference import gait_reference

GHOST_PATH = "reference_ghost"
GHOST_COLOR = Rgba(0.3, 0.6, 1.0, 0.35)


def reference_pose(reference: np.ndarray) -> RigidTransform:
    """The first reference state's pose ``X_WB_d`` from a flattened reference
    ``[X_d (18 (N+1)), U_d (12 N)]`` (each state ``[p, v, vec(R), w]``, vec column-major)."""
    x = np.asarray(reference, dtype=float)[:18]
    R = x[6:15].reshape(3, 3, order="F")
    if not np.all(np.isfinite(x)) or not abs(np.linalg.det(R) - 1.0) < 0.1:
        raise ValueError("reference: the first state's vec(R) is not a rotation matrix")
    return RigidTransform(RotationMatrix.ProjectToRotationMatrix(R), x[0:3])


class ReferenceGhost(LeafSystem):
    """Draws the reference body pose (input ``reference`` of the GaitScheduler's layout for
    a horizon of ``horizon`` steps) in ``meshcat`` every ``period`` s.  While Meshcat is
    recording, the poses go into the recording at their simulation times, so the static
    HTML replays the ghost with the robot."""

    def __init__(self, meshcat: Meshcat, horizon: int, body_size: tuple[float, float, float],
                 period: float = 1.0 / 64.0) -> None:
        super().__init__()
        self._meshcat = meshcat
        self.DeclareVectorInputPort("reference", gait_reference.reference_size(horizon))
        # 15 % larger than the body, so that it shows around the robot where they agree.
        meshcat.SetObject(f"{GHOST_PATH}/body", Box(*(1.15 * np.asarray(body_size))),
                          GHOST_COLOR)
        length, radius = 0.6 * max(body_size), 0.004
        for axis, color, rpy in ((0, Rgba(1, 0, 0, 0.6), (0, np.pi / 2, 0)),
                                 (1, Rgba(0, 1, 0, 0.6), (-np.pi / 2, 0, 0)),
                                 (2, Rgba(0, 0, 1, 0.6), (0, 0, 0))):
            path = f"{GHOST_PATH}/axis{axis}"
            meshcat.SetObject(path, Cylinder(radius, length), color)
            offset = np.zeros(3)
            offset[axis] = length / 2
            meshcat.SetTransform(path, RigidTransform(RollPitchYaw(*rpy), offset))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context: Context) -> EventStatus:
        try:
            X = reference_pose(self.get_input_port().Eval(context))
        except ValueError:  # no reference yet: leave the ghost where it is
            return EventStatus.DidNothing()
        self._meshcat.SetTransform(GHOST_PATH, X, time_in_recording=context.get_time())
        return EventStatus.Succeeded()
