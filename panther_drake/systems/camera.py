"""``CameraFollower``: Meshcat's camera kept beside a moving body, looking at it, for live
runs (a person watching, or driving the robot with teleop).

The camera sits at a fixed world-frame offset from the body's horizontal position and looks
at the body at a fixed height (:func:`follow_camera`), so that the trot's bobbing does not
shake the view.  A recording is framed once, on the whole path, after the run
(:func:`panther_drake.viz.meshcat_scene.frame_path`), not by this system.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, EventStatus, LeafSystem

#: The camera's offset from the followed point (m, world): behind-right and raised, about
#: the view of the fixed camera the short runs had.
FOLLOW_OFFSET = (0.6, -1.4, 0.55)  # chosen


def follow_camera(p_WB: np.ndarray, offset: np.ndarray, target_height: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(camera, target)`` (world, m) for a body at ``p_WB``: the target is the body's
    ``(x, y)`` at ``target_height``, the camera ``target + offset``."""
    p = np.asarray(p_WB, dtype=float)
    target = np.array([p[0], p[1], float(target_height)])
    return target + np.asarray(offset, dtype=float), target


class CameraFollower(LeafSystem):
    """Every ``period`` s (and at initialization and on a forced publish), sets
    ``meshcat``'s camera to :func:`follow_camera` of the body ``body_index``'s pose, read
    from the abstract input ``body_poses`` (a MultibodyPlant's ``body_poses`` output).  No
    state, no outputs."""

    def __init__(self, meshcat: Meshcat, body_index, target_height: float,
                 offset: tuple[float, float, float] = FOLLOW_OFFSET,
                 period: float = 1.0 / 32.0) -> None:
        super().__init__()
        offset = np.asarray(offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)) or not np.any(offset):
            raise ValueError(f"CameraFollower: offset must be 3 finite numbers, not all "
                             f"zero, got {offset}")
        if not period > 0:
            raise ValueError(f"CameraFollower: period must be positive, got {period}")
        self._meshcat = meshcat
        self._body = int(body_index)
        self._offset = offset
        self._height = float(target_height)
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context: Context) -> EventStatus:
        X_WB = self.get_input_port().Eval(context)[self._body]
        camera, target = follow_camera(X_WB.translation(), self._offset, self._height)
        self._meshcat.SetCameraPose(camera, target)
        return EventStatus.Succeeded()
