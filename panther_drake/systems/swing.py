"""SwingLegController: swing foot trajectories to footholds (2.17), tracked with workspace
inverse dynamics (2.14)-(2.15) plus feedback (2.16)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control import gait_fsm, gait_reference
from panther_drake.control.gait_fsm import GaitParams
from panther_drake.control.swing import (
    LegDynamics,
    LegTerms,
    SwingConfig,
    swing_trajectory,
)
from panther_drake.estimation.complementary import leg_kinematics
from panther_drake.robots.panther import PantherParams


@dataclass(frozen=True)
class _SwingGains:
    """The gains of :class:`SwingConfig` as Python floats (for the 1 kHz path)."""

    kp_ff: float
    kd_ff: float
    kp_fb: tuple[float, float, float]
    kd_fb: tuple[float, float, float]
    damping: float

    @staticmethod
    def of(config: SwingConfig) -> _SwingGains:
        return _SwingGains(float(config.kp_ff), float(config.kd_ff),
                           tuple(float(k) for k in config.kp_fb),
                           tuple(float(k) for k in config.kd_fb), float(config.damping))


def swing_torque_from_world(terms: LegTerms, p_W: np.ndarray, v_W: np.ndarray,
                            a_W: np.ndarray, p_WB: np.ndarray, v_WB: np.ndarray,
                            R_WB: np.ndarray, w_B: np.ndarray,
                            gains: _SwingGains) -> np.ndarray:
    """Joint torques (3, N m) of one swing leg tracking the desired foot point ``(p_W,
    v_W, a_W)`` (W): :func:`~panther_drake.control.swing.world_to_body_trajectory`
    followed by :func:`~panther_drake.control.swing.swing_leg_torque` ((2.14)-(2.16)),
    fused and written on Python floats (numpy's per-call overhead on 3-vectors and the
    3x3 damped inverse exceeded the arithmetic at 1 kHz).  Equal to the two functions up
    to rounding (tested); the damped inverse ``J^T (J J^T + lambda^2 I)^{-1}`` uses the
    adjugate of the symmetric 3x3 matrix.

    Raises:
        ValueError: a desired point that is not finite.
    """
    pw, vw, aw = p_W.tolist(), v_W.tolist(), a_W.tolist()
    if not all(map(math.isfinite, pw + vw + aw)):
        raise ValueError("swing torque: the desired foot point must be finite")
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_WB.tolist()
    bx, by, bz = p_WB.tolist()
    ux, uy, uz = v_WB.tolist()
    wx, wy, wz = w_B.tolist()
    # p_B = R^T (p_W - p_WB), v_B = R^T (v_W - v_WB) - w_B x p_B, a_B = R^T a_W.
    dx, dy, dz = pw[0] - bx, pw[1] - by, pw[2] - bz
    px = r00 * dx + r10 * dy + r20 * dz
    py = r01 * dx + r11 * dy + r21 * dz
    pz = r02 * dx + r12 * dy + r22 * dz
    dx, dy, dz = vw[0] - ux, vw[1] - uy, vw[2] - uz
    vx = r00 * dx + r10 * dy + r20 * dz - (wy * pz - wz * py)
    vy = r01 * dx + r11 * dy + r21 * dz - (wz * px - wx * pz)
    vz = r02 * dx + r12 * dy + r22 * dz - (wx * py - wy * px)
    ax = r00 * aw[0] + r10 * aw[1] + r20 * aw[2]
    ay = r01 * aw[0] + r11 * aw[1] + r21 * aw[2]
    az = r02 * aw[0] + r12 * aw[1] + r22 * aw[2]
    # (2.15)
    fx, fy, fz = terms.p_BF.tolist()
    gx, gy, gz = terms.v_BF.tolist()
    e = (px - fx, py - fy, pz - fz)
    ed = (vx - gx, vy - gy, vz - gz)
    kp, kd = gains.kp_ff, gains.kd_ff
    jd = terms.Jdot_qdot.tolist()
    b = [ax + kp * e[0] + kd * ed[0] - jd[0], ay + kp * e[1] + kd * ed[1] - jd[1],
         az + kp * e[2] + kd * ed[2] - jd[2]]
    J = terms.J.tolist()
    # M = J J^T + lambda^2 I (symmetric); y = M^{-1} b by the adjugate.
    lam2 = gains.damping * gains.damping
    m00 = J[0][0] * J[0][0] + J[0][1] * J[0][1] + J[0][2] * J[0][2] + lam2
    m11 = J[1][0] * J[1][0] + J[1][1] * J[1][1] + J[1][2] * J[1][2] + lam2
    m22 = J[2][0] * J[2][0] + J[2][1] * J[2][1] + J[2][2] * J[2][2] + lam2
    m01 = J[0][0] * J[1][0] + J[0][1] * J[1][1] + J[0][2] * J[1][2]
    m02 = J[0][0] * J[2][0] + J[0][1] * J[2][1] + J[0][2] * J[2][2]
    m12 = J[1][0] * J[2][0] + J[1][1] * J[2][1] + J[1][2] * J[2][2]
    c00, c01, c02 = m11 * m22 - m12 * m12, m02 * m12 - m01 * m22, m01 * m12 - m02 * m11
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    y0 = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
    y1 = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
    y2 = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
    # q_ddot = J^T y; tau_ff = D q_ddot + h (2.14); feedback J^T (K_p e + K_d e_dot) (2.16).
    kpf, kdf = gains.kp_fb, gains.kd_fb
    f = [kpf[k] * e[k] + kdf[k] * ed[k] for k in range(3)]
    qdd = [J[0][k] * y0 + J[1][k] * y1 + J[2][k] * y2 for k in range(3)]
    D, h = terms.D.tolist(), terms.h.tolist()
    return np.array([D[k][0] * qdd[0] + D[k][1] * qdd[1] + D[k][2] * qdd[2] + h[k]
                     + (J[0][k] * f[0] + J[1][k] * f[1] + J[2][k] * f[2])
                     for k in range(3)])


class SwingLegController(LeafSystem):
    """Joint torques of the swing legs (zero on stance legs).

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``joint_state`` (24): encoders ``[q, q_dot]``.
        ``gait_state`` (12): ``[mode, phase, mode duration]`` of the GaitScheduler.
        ``command`` (7): the user command (the desired velocity of (2.17)); optional
            (default: stand still at the body's current height).
    Output ports:
        ``swing_torques`` (12): N m, direct feedthrough from all inputs.
        ``foot_targets`` (12): desired foot positions (W, m) of the swing legs now; the
            current foot positions for stance legs.

    Discrete state (16): lift-off positions of the feet (4 x 3, W), latched when a leg
    enters swing, and the previous modes (4).  Periodic update at ``rate``.

    The foothold follows (2.17) with the estimated hip velocity; it is refreshed at every
    evaluation (the predicted hip at touchdown moves with the body), at the lift-off height
    (flat-ground assumption).
    """

    def __init__(self, params: PantherParams | None = None, config: SwingConfig | None = None,
                 gait: GaitParams | None = None, rate: float = 1000.0):
        super().__init__()
        self._params = params or PantherParams()
        self._config = (config or SwingConfig()).validate()
        self._gait = (gait or gait_fsm.stand()).validate()
        if not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"SwingLegController: rate must be positive, got {rate}")
        self._dynamics = LegDynamics(self._params)
        self._gains = _SwingGains.of(self._config)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._gait_state = self.DeclareVectorInputPort("gait_state", 12)
        self._command = self.DeclareVectorInputPort("command", gait_reference.COMMAND_SIZE)
        x0 = np.r_[np.zeros(12), np.ones(4)]
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, 0.0, self._update)
        self.DeclareVectorOutputPort("swing_torques", 12, self._calc_torques)
        self.DeclareVectorOutputPort("foot_targets", 12, self._calc_targets)

    @property
    def config(self) -> SwingConfig:
        return self._config

    def _inputs(self, context: Context, g: np.ndarray | None = None):
        x18 = self._body.Eval(context)
        joints = self._joints.Eval(context)
        if g is None:
            g = self._gait_state.Eval(context)
        if not np.isfinite(np.concatenate([x18, joints, g])).all():
            for name, value in (("body_state", x18), ("joint_state", joints),
                                ("gait_state", g)):
                if not np.isfinite(value).all():
                    raise ValueError(f"SwingLegController: {name} contains NaN or inf")
        return x18, joints, g

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = context.get_discrete_state(self._state).get_value()
        g = self._gait_state.Eval(context)
        mode = g[:4]
        lift = (mode < 0.5) & (state[12:16] > 0.5)
        if not lift.any():
            if not np.isfinite(mode).all():
                raise ValueError("SwingLegController: gait_state contains NaN or inf")
            if mode.tolist() != state[12:16].tolist():
                x = state.copy()
                x[12:16] = mode
                discrete_state.set_value(self._state, x)
            # (else nothing changes: Drake starts the update from the current values)
            return
        x = state.copy()
        x18, joints, g = self._inputs(context, g)
        kin = leg_kinematics(joints[:12], joints[12:], self._params)
        R = x18[6:15].reshape(3, 3, order="F")
        feet_W = x18[:3] + kin.p_BF @ R.T
        lifted = x[:12].reshape(4, 3)
        lifted[lift] = feet_W[lift]
        x[:12] = lifted.ravel()
        x[12:16] = mode
        discrete_state.set_value(self._state, x)

    def _desired(self, context: Context, x18: np.ndarray, joints: np.ndarray,
                 g: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
        """Desired foot (p, v, a) in W per leg, ``None`` for stance legs."""
        cfg = self._config
        mode, phase, duration = g[:4], g[4:8], g[8:12]
        if np.all(mode > 0.5):
            return [None] * 4
        x = context.get_discrete_state(self._state).get_value()
        lifted = x[:12].reshape(4, 3).copy()
        just_lifted = (mode < 0.5) & (x[12:16] > 0.5)  # before this step's latch
        R = x18[6:15].reshape(3, 3, order="F")
        if np.any(just_lifted):
            kin = leg_kinematics(joints[:12], joints[12:], self._params)
            lifted[just_lifted] = (x18[:3] + kin.p_BF @ R.T)[just_lifted]
        if self._command.HasValue(context):
            cmd = gait_reference.check_command(self._command.Eval(context))
        else:
            cmd = gait_reference.default_command(max(float(x18[2]), 1e-3))
        t_sw = np.where(duration > 0.0, duration, 1.0)
        t_remaining = np.maximum((1.0 - phase) * t_sw, 0.0)
        holds = gait_reference.footholds(
            x18, cmd, gait_reference.yaw_of(R), t_remaining,
            np.asarray(self._gait.t_stance, dtype=float), self._params, cfg.step_clip, 0.0)
        out: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = []
        for i in range(4):
            if mode[i] > 0.5:
                out.append(None)
                continue
            target = holds[i].copy()
            target[2] = lifted[i, 2]
            out.append(swing_trajectory(lifted[i], target, cfg.apex_height, float(t_sw[i]),
                                        float(phase[i]), cfg.touchdown_speed))
        return out

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        g = self._gait_state.Eval(context)
        if (g[:4] > 0.5).all():  # every leg in stance
            output.SetFromVector(np.zeros(12))
            return
        x18, joints, g = self._inputs(context, g)
        desired = self._desired(context, x18, joints, g)
        tau = np.zeros(12)
        if any(d is not None for d in desired):
            terms = self._dynamics.terms(joints[:12], joints[12:],
                                         np.array([d is not None for d in desired]))
            R = x18[6:15].reshape(3, 3, order="F")
            for i, d in enumerate(desired):
                if d is None:
                    continue
                tau[3 * i: 3 * i + 3] = swing_torque_from_world(
                    terms[i], *d, x18[:3], x18[3:6], R, x18[15:18], self._gains)
        output.SetFromVector(tau)

    def _calc_targets(self, context: Context, output: BasicVector) -> None:
        x18, joints, g = self._inputs(context)
        desired = self._desired(context, x18, joints, g)
        kin = leg_kinematics(joints[:12], joints[12:], self._params)
        R = x18[6:15].reshape(3, 3, order="F")
        feet_W = x18[:3] + kin.p_BF @ R.T
        out = np.array([feet_W[i] if d is None else d[0] for i, d in enumerate(desired)])
        output.SetFromVector(out.ravel())
