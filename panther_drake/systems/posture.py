"""PostureController: the legs that are not in stance during a maneuver, brought from
where they lifted off to a landing posture, a thin system around
:func:`panther_drake.control.maneuver.posture_torques` (the swing-leg law (2.14)-(2.16)
on foot points in B) and :func:`~panther_drake.control.maneuver.joint_impedance_torques`
(a joint-space impedance)."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from panther_drake.control.maneuver import joint_impedance_torques, posture_torques
from panther_drake.control.swing import SwingConfig
from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.systems.maneuver import POSTURE_START_SIZE

#: The two laws.
POSTURE_MODES: tuple[str, ...] = ("foot", "joint")


@dataclass
class PostureControllerConfig:
    """Settings of :class:`PostureController`.

    Attributes:
        mode: ``"foot"``: the swing-leg law (2.14)-(2.16) on foot points in B (Section
            2.6.2: in the aerial phase "the swing leg controller ... tracks the desired foot
            trajectory"); ``"joint"``: a joint-space impedance (the tumble's landing,
            Section 3.5.4, whose legs swing over the body).
        t_blend: time (s) from a leg's lift-off to reach the landing posture: chosen 0.15.
        swing: gains of the swing-leg law (mode ``"foot"``).
        kp, kd: joint stiffness (N m/rad) and damping (N m s/rad) of the impedance (mode
            ``"joint"``): chosen 12 and 0.4 (a 1 rad error asks more than the 9.8 N m the
            joints have; the damping gives the leg's 0.02 kg m^2 about the hip a damping
            ratio near 0.4).
    """

    mode: str = "foot"
    t_blend: float = 0.15  # chosen
    swing: SwingConfig = field(default_factory=SwingConfig)
    kp: float = 12.0  # chosen
    kd: float = 0.4  # chosen

    def validate(self) -> "PostureControllerConfig":
        if self.mode not in POSTURE_MODES:
            raise ValueError(f"PostureControllerConfig.mode must be one of {POSTURE_MODES}, "
                             f"got {self.mode!r}")
        for name in ("t_blend", "kp", "kd"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"PostureControllerConfig.{name} must be positive, got "
                                 f"{value!r}")
        self.swing.validate()
        return self


class PostureController(LeafSystem):
    """Joint torques of the legs out of stance: each leg's landing posture reached from
    its last lift-off (the blend of :func:`~panther_drake.control.maneuver.posture_blend`).

    Input ports:
        ``joint_state`` (24): encoders ``[q, q_dot]``.
        ``leg_kinematics`` (84): the legs' kinematics of the same sample.
        ``posture_start`` (28): per leg its foot in B and joint angles at its last lift-off
            and the time (the ManeuverScheduler's, :data:`POSTURE_START_SIZE`).
    Output port:
        ``swing_torques`` (12): N m, direct feedthrough; zero for a leg that has not
            lifted off yet.  The joint controller
            applies them to the legs out of stance only.  Stateless.
    """

    def __init__(self, model: QuadrupedModel, target_B: np.ndarray | None = None,
                 target_q: np.ndarray | None = None,
                 config: PostureControllerConfig | None = None) -> None:
        """Args:
            model: the robot (its legs for the swing-leg law).
            target_B: (4, 3) the landing posture's feet in B (m), mode ``"foot"``.
            target_q: (12,) the landing posture's joint angles (rad), mode ``"joint"``.
            config: the law and its gains.
        """
        super().__init__()
        self._config = (config or PostureControllerConfig()).validate()
        cfg = self._config
        self._legs = model.legs
        self._gains = cfg.swing.gains()
        if cfg.mode == "foot":
            if target_B is None:
                raise ValueError("PostureController: mode 'foot' needs target_B (4, 3)")
            self._target_B = np.ascontiguousarray(target_B, dtype=float).reshape(4, 3)
        else:
            if target_q is None:
                raise ValueError("PostureController: mode 'joint' needs target_q (12)")
            self._target_q = np.ascontiguousarray(target_q, dtype=float).reshape(12)
        self._kp = np.full(12, float(cfg.kp))
        self._kd = np.full(12, float(cfg.kd))
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._start = self.DeclareVectorInputPort("posture_start", POSTURE_START_SIZE)
        z = np.zeros
        if cfg.mode == "foot":
            self._foot_law = specialize(posture_torques, self._legs, z(KINEMATICS_SIZE),
                                        z(12), z(12), z((4, 3)), z((4, 3)), z(4), 1.0,
                                        self._gains)
        else:
            self._joint_law = specialize(joint_impedance_torques, z(12), z(12), z(12), z(12),
                                         z(4), 1.0, self._kp, self._kd)
        self.DeclareVectorOutputPort("swing_torques", 12, self._calc)

    @property
    def config(self) -> "PostureControllerConfig":
        return self._config

    def _calc(self, context: Context, output: BasicVector) -> None:
        joints = self._joints.Eval(context)
        start = self._start.Eval(context)
        elapsed = context.get_time() - start[24:28]  # NaN for legs not lifted off yet
        q, v = joints[:12].copy(), joints[12:].copy()
        if self._config.mode == "foot":
            out = self._foot_law(self._legs, self._kinematics.Eval(context), q, v,
                                 np.ascontiguousarray(start[0:12].reshape(4, 3)),
                                 self._target_B, elapsed, self._config.t_blend, self._gains)
        else:
            out = self._joint_law(q, v, start[12:24].copy(), self._target_q, elapsed,
                                  self._config.t_blend, self._kp, self._kd)
        output.SetFromVector(out)
