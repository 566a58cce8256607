"""PushForce: pushes on the robot's base, as ``ExternallyAppliedSpatialForce``."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import Context, LeafSystem


@dataclass
class PushConfig:
    """A constant force on the base for a while (a push).

    Attributes:
        start_time: the push starts here (s).
        duration: how long it lasts (s).
        force: the force ``[f_x, f_y, f_z]`` (N, world frame).
        point: where it acts, ``[x, y, z]`` (m, base frame).
    """

    start_time: float = 2.0
    duration: float = 0.1
    force: list[float] = field(default_factory=lambda: [0.0, 27.0, 0.0])
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self) -> "PushConfig":
        if not (np.isfinite(self.start_time) and self.start_time >= 0):
            raise ValueError(f"push start_time must be >= 0, got {self.start_time}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"push duration must be positive, got {self.duration}")
        for name in ("force", "point"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"push {name} must be 3 finite numbers, got "
                                 f"{getattr(self, name)}")
        return self


class PushForce(LeafSystem):
    """The pushes as ``ExternallyAppliedSpatialForce`` on ``body`` (output
    ``spatial_forces``, for the plant's ``applied_spatial_force`` input).  Depends on time
    only; outside every push the list is empty."""

    def __init__(self, pushes: list[PushConfig], body_index) -> None:
        super().__init__()
        self._pushes = [p.validate() for p in pushes]
        self._body_index = body_index
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def force(self, t: float) -> list[ExternallyAppliedSpatialForce]:
        """The applied forces at time ``t`` (s)."""
        out = []
        for push in self._pushes:
            if push.start_time <= t < push.start_time + push.duration:
                f = ExternallyAppliedSpatialForce()
                f.body_index = self._body_index
                f.p_BoBq_B = np.asarray(push.point, dtype=float)
                f.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(push.force, dtype=float))
                out.append(f)
        return out

    def _calc(self, context: Context, output) -> None:
        output.set_value(self.force(context.get_time()))
