"""Swing leg control (Section 2.4.2): foot trajectory, foot placement (2.17), and the
workspace inverse dynamics feed-forward (2.14)-(2.15) plus feedback (2.16).

Frames: W world (z up); B body (at the CoM); foot positions ``p_BF`` of the foot-sphere
centre relative to B, expressed in B.  Each swing leg is "a 3-link serial manipulator
attached to the torso, which is considered as a stationary base" (Section 2.4.2):
:class:`LegDynamics` evaluates ``D(q)``, ``h(q, q_dot)``, ``J`` and ``J_dot q_dot`` on a
MultibodyPlant of Panther with the base welded (it includes the reflected rotor inertia
of Table 2.2 that the URDF carries).  Units SI.
"""


import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from panther_drake.control.foot_placement import foot_placement as placement_2_17
from panther_drake.control.leg_kinematics import cross, feet_and_jacobians
from panther_drake.robots.loading import load_panther
from panther_drake.robots.panther import (
    JOINT_NAMES_PER_LEG,
    LEG_NAMES,
    LEG_SIGNS,
    PantherParams,
)

GRAVITY = 9.81  # m/s^2


@dataclass
class SwingConfig:
    """Swing trajectory, foot placement and swing-leg gains.

    The thesis gives no swing gains (Table B.2 lists only the MPC weights and gait
    timings); the values below are chosen and their reasons given.

    Attributes:
        apex_height: swing height above the higher of lift-off and touchdown (m): 0.10
            (author's public RF-MPC code, DESIGN.md; 0.15 there for the bound).
        kp_ff: ``K_p^ff`` of (2.15), 1/s^2: chosen 900 (a 30 rad/s, 4.8 Hz error dynamics,
            fast against a 0.15 s swing).
        kd_ff: ``K_d^ff`` of (2.15), 1/s: chosen 48 (damping ratio 0.8 with ``kp_ff``).
        kp_fb: ``K_p^fb`` of (2.16) (N/m, applied as ``J^T K e``): chosen 300, below the
            700 N/m set-point stiffness of the force-calibration experiment
            (Section 2.5.4).
        kd_fb: ``K_d^fb`` of (2.16) (N s/m): chosen 6 (the foot's effective mass through
            the reflected inertia is ~0.1 kg, so this damps the feedback loop well).
        step_clip: bound on the foot-placement offset from the hip in x and y (m): 0.15
            (author's public RF-MPC code, DESIGN.md).
        touchdown_speed: downward foot speed (m/s) continued past the end of a swing that
            the event-based FSM extends (late touchdown): chosen 0.3.
        damping: damping of the least-squares inverse of ``J`` near singularities (m):
            chosen 1e-3.
    """

    apex_height: float = 0.10  # DESIGN.md (author's RF-MPC code)
    kp_ff: float = 900.0  # chosen
    kd_ff: float = 48.0  # chosen
    kp_fb: list[float] = field(default_factory=lambda: [300.0, 300.0, 300.0])  # chosen
    kd_fb: list[float] = field(default_factory=lambda: [6.0, 6.0, 6.0])  # chosen
    step_clip: float = 0.15  # DESIGN.md (author's RF-MPC code)
    touchdown_speed: float = 0.3  # chosen
    damping: float = 1e-3  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "SwingConfig":
        scalars = {"apex_height": self.apex_height, "kp_ff": self.kp_ff, "kd_ff": self.kd_ff,
                   "step_clip": self.step_clip, "touchdown_speed": self.touchdown_speed,
                   "damping": self.damping}
        for name, value in scalars.items():
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"SwingConfig.{name} must be finite and >= 0, got {value}")
        for name in ("kp_fb", "kd_fb"):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (3,) or not np.isfinite(k).all() or np.any(k < 0.0):
                raise ValueError(f"SwingConfig.{name} must be 3 gains >= 0, got {k}")
        return self


# ---------------------------------------------------------------------------------------
# Foot trajectory
# ---------------------------------------------------------------------------------------


def swing_trajectory_numpy(p0: np.ndarray, p1: np.ndarray, apex_height: float,
                           t_swing: float, s: float, touchdown_speed: float = 0.0
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot position, velocity and acceleration (W) at swing phase ``s``: the reference
    implementation (numpy) of :func:`swing_trajectory`.

    Horizontal: the cubic Bezier blend ``b(s) = 3 s^2 - 2 s^3`` (control points 0, 0, 1, 1)
    from ``p0`` to ``p1``.  Vertical: the same blend plus a bump ``16 h s^2 (1 - s)^2`` of
    apex ``h`` above ``max(z0, z1)`` at ``s = 1/2``.  Velocities and accelerations are zero
    at both ends.  For ``s > 1`` (a swing extended by the event-based FSM) the foot keeps
    ``p1``'s x, y and moves down at ``touchdown_speed``.

    Args:
        p0: lift-off position (m), p1: touchdown target (m).
        apex_height: ``h`` (m), >= 0.
        t_swing: swing time ``T_sw`` (s), > 0.
        s: phase ``t_bar / T_sw``; clipped below at 0.
        touchdown_speed: descent speed for ``s > 1`` (m/s).
    """
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    if p0.shape != (3,) or p1.shape != (3,) or not np.isfinite(p0 + p1).all():
        raise ValueError("swing_trajectory: p0 and p1 must be finite 3-vectors")
    if not (np.isfinite(t_swing) and t_swing > 0.0) or not np.isfinite(s):
        raise ValueError(f"swing_trajectory: need t_swing > 0 and finite s, got {t_swing}, {s}")
    s = max(float(s), 0.0)
    if s > 1.0:
        p = p1.copy()
        p[2] -= touchdown_speed * (s - 1.0) * t_swing
        return p, np.array([0.0, 0.0, -touchdown_speed]), np.zeros(3)
    b, db, ddb = 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s
    # At s = 1/2 the blend is at the mean height: size the bump so that the foot is
    # apex_height above the higher end there.
    h = apex_height + max(p0[2], p1[2]) - 0.5 * (p0[2] + p1[2])
    bump, dbump, ddbump = (16 * s**2 * (1 - s) ** 2, 32 * s * (1 - s) * (1 - 2 * s),
                           32 * (1 - 6 * s + 6 * s**2))
    d = p1 - p0
    e_z = np.array([0.0, 0.0, 1.0])
    p = p0 + b * d + h * bump * e_z
    v = (db * d + h * dbump * e_z) / t_swing
    a = (ddb * d + h * ddbump * e_z) / t_swing**2
    return p, v, a


def swing_trajectory(p0: np.ndarray, p1: np.ndarray, apex_height: float, t_swing: float,
                     s: float, touchdown_speed: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot position, velocity and acceleration (W) at swing phase ``s``::

        p(s) = p0 + b(s) (p1 - p0) + h bump(s) e_z,   b = 3 s^2 - 2 s^3,
        bump = 16 s^2 (1 - s)^2,   h = apex + max(z0, z1) - (z0 + z1) / 2,
        v = p'(s) / T_sw,   a = p''(s) / T_sw^2

    and for ``s > 1`` the descent at ``touchdown_speed`` below ``p1``.  The float fast
    path of :func:`swing_trajectory_numpy` (the reference, which documents the
    arguments; tests/test_swing.py compares them).
    """
    P0 = np.asarray(p0, dtype=float).tolist()
    P1 = np.asarray(p1, dtype=float).tolist()
    if len(P0) != 3 or len(P1) != 3 or not all(math.isfinite(x) for x in P0 + P1) or \
            np.ndim(p0) != 1 or np.ndim(p1) != 1:
        raise ValueError("swing_trajectory: p0 and p1 must be finite 3-vectors")
    if not (math.isfinite(t_swing) and t_swing > 0.0) or not math.isfinite(s):
        raise ValueError(f"swing_trajectory: need t_swing > 0 and finite s, got {t_swing}, {s}")
    s = max(float(s), 0.0)
    if s > 1.0:
        return (np.array([P1[0], P1[1], P1[2] - touchdown_speed * (s - 1.0) * t_swing]),
                np.array([0.0, 0.0, -touchdown_speed]), np.zeros(3))
    b, db, ddb = 3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s
    h = apex_height + max(P0[2], P1[2]) - 0.5 * (P0[2] + P1[2])
    bump, dbump, ddbump = (16 * s**2 * (1 - s) ** 2, 32 * s * (1 - s) * (1 - 2 * s),
                           32 * (1 - 6 * s + 6 * s**2))
    d0, d1, d2 = P1[0] - P0[0], P1[1] - P0[1], P1[2] - P0[2]
    T2 = t_swing**2
    p = np.array([P0[0] + b * d0, P0[1] + b * d1, P0[2] + b * d2 + h * bump])
    v = np.array([db * d0 / t_swing, db * d1 / t_swing, (db * d2 + h * dbump) / t_swing])
    a = np.array([ddb * d0 / T2, ddb * d1 / T2, (ddb * d2 + h * ddbump) / T2])
    return p, v, a


# ---------------------------------------------------------------------------------------
# Foot placement (2.17)
# ---------------------------------------------------------------------------------------


def foot_placement(p_hip: np.ndarray, v_hip: np.ndarray, v_hip_des: np.ndarray,
                   t_stance: float, z0: float, t_remaining: float = 0.0,
                   clip: float = 0.15, ground_z: float = 0.0) -> np.ndarray:
    """Desired step location (W) on the ground plane, (2.17)::

        p_step = p^h + T_st/2 v_d^h + sqrt(z0/g) (v^h - v_d^h)

    The velocity-based feed-forward plus the capture-point [113] feedback.  ``p^h`` is
    the hip's ground projection *at touchdown*, predicted as ``p_hip + v_hip_des
    t_remaining`` (chosen: the target is refreshed during the swing, so it converges to
    (2.17) evaluated at touchdown).  The offset from the predicted hip is clipped to
    ``+-clip`` in x and y (DESIGN.md, author's RF-MPC code).  (2.17) itself is
    :func:`panther_drake.control.foot_placement.foot_placement`.

    Args:
        p_hip: hip position (W) now (m); only x, y are used.
        v_hip, v_hip_des: measured and desired hip velocity (W) (m/s); x, y used.
        t_stance: prescribed stance time ``T_st`` (s).
        z0: nominal hip height ``z_0^h`` (m), > 0.
        t_remaining: swing time left (s).
        clip: bound of the offset (m).
        ground_z: height of the returned point (m).
    """
    for name, x in (("p_hip", p_hip), ("v_hip", v_hip), ("v_hip_des", v_hip_des)):
        if np.shape(x) != (3,) or not np.isfinite(x).all():
            raise ValueError(f"foot_placement: {name} must be a finite 3-vector, got {x}")
    if not (z0 > 0.0 and t_stance > 0.0 and t_remaining >= 0.0):
        raise ValueError("foot_placement: need z0 > 0, t_stance > 0, t_remaining >= 0")
    v_des = np.asarray(v_hip_des, dtype=float)
    hip_td = np.asarray(p_hip, dtype=float) + v_des * t_remaining
    return placement_2_17(hip_td, np.asarray(v_hip, dtype=float), v_des, t_stance, z0,
                          GRAVITY, clip, ground_z)


# ---------------------------------------------------------------------------------------
# Swing leg dynamics and control (2.14)-(2.16)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LegTerms:
    """Swing-leg model terms of one leg at ``(q, q_dot)`` (B frame, stationary base).

    ``D`` (3x3, kg m^2), ``h`` (3, N m: Coriolis, centrifugal and gravity, so that
    ``tau = D q_ddot + h``), ``J`` (3x3, m), ``Jdot_qdot`` (3, m/s^2), foot position
    ``p_BF`` (3, m) and velocity ``v_BF = J q_dot`` (3, m/s).
    """

    D: np.ndarray
    h: np.ndarray
    J: np.ndarray
    Jdot_qdot: np.ndarray
    p_BF: np.ndarray
    v_BF: np.ndarray


class LegDynamics:
    """``D(q)``, ``h(q, q_dot)``, ``J``, ``J_dot q_dot`` of Panther's legs on a welded base.

    Holds a MultibodyPlant of Panther whose base is welded to the world (the "stationary
    base" of Section 2.4.2) and one Context of it used as a scratch workspace: every call
    overwrites it completely, so no information is carried between calls.
    """

    def __init__(self, params: PantherParams | None = None):
        self.params = params or PantherParams()
        plant = MultibodyPlant(0.0)
        model = load_panther(plant, self.params)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model),
                         RigidTransform())
        plant.Finalize()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._base = plant.GetFrameByName("base", model)
        self._feet = [plant.GetFrameByName(f"{n}_foot", model) for n in LEG_NAMES]
        names = [f"{n}_{j}" for n in LEG_NAMES for j in JOINT_NAMES_PER_LEG]
        self._q_index = np.array([plant.GetJointByName(n, model).position_start()
                                  for n in names])
        self._v_index = np.array([plant.GetJointByName(n, model).velocity_start()
                                  for n in names])
        # The welded plant's coordinates are the 12 joints in leg order (checked): then
        # ``terms`` sets them in one call and slices the leg blocks.
        self._identity_order = bool(
            plant.num_positions() == 12 and plant.num_velocities() == 12
            and np.array_equal(self._q_index, np.arange(12))
            and np.array_equal(self._v_index, np.arange(12)))

    def terms(self, q: np.ndarray, v: np.ndarray,
              legs: np.ndarray | None = None) -> list[LegTerms | None]:
        """Per-leg terms (FL, FR, HL, HR) for the 12 joint angles (rad) and rates (rad/s);
        with a mask ``legs`` (4, truthy), ``None`` for the legs not asked for.

        ``D`` and ``h`` come from the plant; ``p_BF`` and ``J`` from the closed-form
        kinematics :func:`~panther_drake.control.leg_kinematics.feet_and_jacobians` (the
        same foot-sphere centres), which the other 1 kHz systems have already evaluated
        for the same encoder sample, and ``J_dot q_dot`` from its closed form
        :func:`foot_bias_accelerations`; all equal to the plant's to rounding
        (tests/test_swing.py).  :meth:`terms_plant` is the reference that takes every
        term from the plant.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (12,) or v.shape != (12,) or not np.isfinite(q + v).all():
            raise ValueError("LegDynamics.terms: q and v must be 12 finite numbers each")
        M, h_full = self._mass_and_bias(q, v)
        p_BF, J_all = feet_and_jacobians(q, self.params)
        Jdv_all = foot_bias_accelerations(q, v, self.params)
        out: list[LegTerms | None] = []
        for i in range(4):
            if legs is not None and not legs[i]:
                out.append(None)
                continue
            iv = self._v_index[3 * i: 3 * i + 3]
            J = J_all[i]
            if self._identity_order:
                D = M[3 * i: 3 * i + 3, 3 * i: 3 * i + 3]
                h = h_full[3 * i: 3 * i + 3]
            else:
                D, h = M[np.ix_(iv, iv)], h_full[iv]
            out.append(LegTerms(D, h, J, np.array(Jdv_all[i]), p_BF[i],
                                J @ v[3 * i: 3 * i + 3]))
        return out

    def _mass_and_bias(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The legged model's mass matrix ``M`` and ``h = C v - g`` at the joint state
        ``(q, v)`` (the fixed base's coordinates, if any, at zero)."""
        plant, ctx = self._plant, self._context
        if self._identity_order:
            plant.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
        else:
            q_full = np.zeros(plant.num_positions())
            v_full = np.zeros(plant.num_velocities())
            q_full[self._q_index] = q
            v_full[self._v_index] = v
            plant.SetPositions(ctx, q_full)
            plant.SetVelocities(ctx, v_full)
        M = plant.CalcMassMatrix(ctx)
        return M, plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)

    def terms_plant(self, q: np.ndarray, v: np.ndarray,
                    legs: np.ndarray | None = None) -> list[LegTerms | None]:
        """The reference of :meth:`terms`: every term, ``p_BF`` and ``J`` too, from the
        plant."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (12,) or v.shape != (12,) or not np.isfinite(q + v).all():
            raise ValueError("LegDynamics.terms: q and v must be 12 finite numbers each")
        M, h_full = self._mass_and_bias(q, v)
        plant, ctx = self._plant, self._context
        out: list[LegTerms | None] = []
        for i, foot in enumerate(self._feet):
            if legs is not None and not legs[i]:
                out.append(None)
                continue
            iv = self._v_index[3 * i: 3 * i + 3]
            J_full = plant.CalcJacobianTranslationalVelocity(
                ctx, JacobianWrtVariable.kV, foot, np.zeros(3), self._base, self._base)
            Jdv = plant.CalcBiasTranslationalAcceleration(
                ctx, JacobianWrtVariable.kV, foot, np.zeros(3), self._base, self._base)
            J = J_full[:, iv]
            p_BF = plant.CalcPointsPositions(ctx, foot, np.zeros(3), self._base).ravel()
            out.append(LegTerms(M[np.ix_(iv, iv)], h_full[iv], J, Jdv.ravel(), p_BF,
                                J @ v[3 * i: 3 * i + 3]))
        return out


def foot_bias_accelerations(q: np.ndarray, v: np.ndarray,
                            params: PantherParams) -> list[list[float]]:
    """``J_dot q_dot`` (4 x 3, m/s^2, B frame) of every foot: the second time derivative
    of the foot position of :mod:`panther_drake.control.leg_kinematics` at ``q_ddot = 0``.

    With ``x_s = -l1 s1 - l2 s12``, ``z_s = -l1 c1 - l2 c12`` (sagittal chain), the ABAD
    offset ``d_y = +-d`` and ``p = [x_a + x_s, y_a + c_a d_y - s_a z_s, z_a + s_a d_y +
    c_a z_s]``::

        z_s' = l1 s1 w1 + l2 s12 w12,   x_s'' = l1 s1 w1^2 + l2 s12 w12^2,
        z_s'' = l1 c1 w1^2 + l2 c12 w12^2   (w12 = w1 + w2)
        a_x = x_s''
        a_y = -c_a w_a^2 d_y + s_a w_a^2 z_s - 2 c_a w_a z_s' - s_a z_s''
        a_z = -s_a w_a^2 d_y - c_a w_a^2 z_s - 2 s_a w_a z_s' + c_a z_s''

    ``q`` (12, rad), ``v`` (12, rad/s), leg-major FL, FR, HL, HR x ABAD, HIP, KNEE.
    """
    l1, l2 = float(params.thigh_length), float(params.shank_length)
    qs, vs = np.asarray(q, dtype=float).tolist(), np.asarray(v, dtype=float).tolist()
    cos, sin = math.cos, math.sin
    out = []
    for i, name in enumerate(LEG_NAMES):
        d_y = LEG_SIGNS[name][1] * float(params.abad_offset)
        qa, q1, q2 = qs[3 * i: 3 * i + 3]
        wa, w1, w2 = vs[3 * i: 3 * i + 3]
        w12 = w1 + w2
        c1, s1, c12, s12 = cos(q1), sin(q1), cos(q1 + q2), sin(q1 + q2)
        ca, sa = cos(qa), sin(qa)
        z_s = -l1 * c1 - l2 * c12
        dz_s = l1 * s1 * w1 + l2 * s12 * w12
        ddx_s = l1 * s1 * w1 * w1 + l2 * s12 * w12 * w12
        ddz_s = l1 * c1 * w1 * w1 + l2 * c12 * w12 * w12
        wa2 = wa * wa
        out.append([ddx_s,
                    -ca * wa2 * d_y + sa * wa2 * z_s - 2.0 * ca * wa * dz_s - sa * ddz_s,
                    -sa * wa2 * d_y - ca * wa2 * z_s - 2.0 * sa * wa * dz_s + ca * ddz_s])
    return out


def damped_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^T (J J^T + lambda^2 I)^{-1}``: ``J^{-1}`` away from singularities."""
    return J.T @ np.linalg.inv(J @ J.T + damping**2 * np.eye(J.shape[0]))


def swing_leg_torque(terms: LegTerms, p_des: np.ndarray, v_des: np.ndarray,
                     a_des: np.ndarray, config: SwingConfig) -> np.ndarray:
    """Joint torques (3, N m) of one swing leg tracking a foot trajectory (B frame).

    Feed-forward (2.14) with the workspace acceleration (2.15)::

        a_x = a_d + K_p^ff (p_d - p) + K_d^ff (v_d - v)
        tau_ff = D J^{-1} (a_x - J_dot q_dot) + h

    plus the feedback (2.16), applied as a foot force through ``J^T``::

        tau = tau_ff + J^T (K_p^fb (p_d - p) + K_d^fb (v_d - v))

    Args:
        terms: the leg's model terms (:meth:`LegDynamics.terms`).
        p_des, v_des, a_des: desired foot position (m), velocity (m/s) and acceleration
            (m/s^2) relative to B, in B.
        config: gains.
    """
    for name, x in (("p_des", p_des), ("v_des", v_des), ("a_des", a_des)):
        if np.shape(x) != (3,) or not np.isfinite(x).all():
            raise ValueError(f"swing_leg_torque: {name} must be a finite 3-vector, got {x}")
    e = p_des - terms.p_BF
    e_dot = v_des - terms.v_BF
    a_x = a_des + config.kp_ff * e + config.kd_ff * e_dot  # (2.15)
    J_inv = damped_inverse(terms.J, config.damping)
    tau_ff = terms.D @ (J_inv @ (a_x - terms.Jdot_qdot)) + terms.h  # (2.14)
    f_fb = np.asarray(config.kp_fb) * e + np.asarray(config.kd_fb) * e_dot
    return tau_ff + terms.J.T @ f_fb  # (2.16)


def world_to_body_trajectory(p_W: np.ndarray, v_W: np.ndarray, a_W: np.ndarray,
                             p_WB: np.ndarray, v_WB: np.ndarray, R_WB: np.ndarray,
                             w_B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A foot trajectory point in W to B (relative to the moving body)::

        p_B = R^T (p_W - p_WB),   v_B = R^T (v_W - v_WB) - w_B x p_B,   a_B = R^T a_W

    (the body's own acceleration is not known to the swing controller and is dropped:
    the stationary-base model of Section 2.4.2).
    """
    p_B = R_WB.T @ (p_W - p_WB)
    v_B = R_WB.T @ (v_W - v_WB) - cross(w_B, p_B)
    return p_B, v_B, R_WB.T @ a_W
