"""R2's jump tracking law (Section 4.4.5): a planned wrench trajectory executed on the legs.

Frames and units: world x-z plane (x forward, z up), pitch about +y; m, rad, N, N m, s.
R2's generalized coordinates are ``q_full = [x, z, pitch, q_fh, q_fk, q_bh, q_bk]``
(:mod:`panther_drake.robots.biped_r2`; the torso's CoM at ``[x, z]``).

Stance (of a :class:`~panther_drake.planning.micp.r2_plan.R2Plan`): the desired wrench
about the torso's CoM is the plan's plus a PD on the rigid body's configuration,

    u = u_plan(s) + Kp (q_plan(s) - q) + Kd (v_plan(s) - v),      q = [x, z, theta],

and it is distributed to the feet in contact as in the thesis' "closed-chain-constrained
operational-space control" by a small QP (:func:`distribute_wrench`): the forces ``f_i``
closest to ``u`` (weighted least squares, a small force regularization) within the
friction cones and the joint torque limits, mapped by ``tau_i = -J_i^T f_i`` (massless
legs, (4.23a)).  Which feet push follows from the planned configuration's region (4.21),
Assumption 2; a foot not in contact is held tucked towards its foothold.

Flight: the legs swing in joint space (PD on the inverse kinematics of a foot path that
tucks the feet under the hips early in the flight and extends them to the planned
touchdown posture late in it); the next stance starts when a foot is
within ``touchdown_tolerance`` of the next foothold's height (the boom's encoders measure
``x, z, theta``, so the feet's heights are known) after ``min_flight_fraction`` of the
planned flight, or ``touchdown_timeout`` after the planned touchdown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panther_drake.control.qp import DaqpSolver, QpProblem
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2_plan import R2Plan
from panther_drake.planning.plan import GRAVITY
from panther_drake.planning.terrain import Terrain
from panther_drake.robots import biped_r2
from panther_drake.robots import leg as leg_kinematics
from panther_drake.robots.actuator import available_torque
from panther_drake.robots.biped_r2 import BipedR2Params

STANCE, FLIGHT = 0.0, 1.0


@dataclass(frozen=True)
class R2JumpGains:
    """Gains and settings (chosen: the thesis gives none for R2)."""

    #: Rigid-body PD added to the planned wrench (N/m, N/m, N m/rad; N s/m, ..., N m s/rad).
    kp: tuple[float, float, float] = (1200.0, 1200.0, 40.0)
    kd: tuple[float, float, float] = (60.0, 60.0, 2.0)
    #: Weights of the wrench error in the distribution QP (1/N^2, 1/N^2, 1/(N m)^2) and the
    #: force regularization (1/N^2).  The horizontal force weighs 4 times the vertical
    #: (chosen): braking a landing needs normal force beyond the commanded one (the
    #: friction cone), which equal weights give up; on the motors' line the backward
    #: platform jump falls with 1 and lands in the goal with 2, 4 and 8.
    wrench_weight: tuple[float, float, float] = (4.0, 1.0, 100.0)
    force_regularization: float = 1e-4
    #: Swing legs' joint PD (N m/rad, N m s/rad).
    kp_joint: float = 6.0
    kd_joint: float = 0.25
    #: The swing: the feet move to the tuck offset (from the hip, torso frame, m; its x
    #: against the direction of the jump) in the first ``swing_phases[0]`` of the flight,
    #: hold it until ``swing_phases[1]``, then extend to the planned touchdown posture by
    #: ``swing_phases[2]`` and hold it (minimum-jerk moves), so that they clear the edges
    #: the robot jumps over and are ready for an early touchdown.
    swing_tuck: tuple[float, float] = (0.10, -0.06)
    swing_phases: tuple[float, float, float] = (0.2, 0.5, 0.85)
    #: A stance foot counts as in contact within this height of the terrain under it (m);
    #: a planned stance foot not in contact is driven to its foothold (joint PD).
    contact_tolerance: float = 0.008
    #: A foot not in contact in stance is held at this distance from its hip (m), towards
    #: its foothold.
    tuck_length: float = 0.17
    #: Touchdown: a foot this close to the next foothold's height (m), not before this
    #: fraction of the planned flight; or this long after the planned touchdown (s).
    touchdown_tolerance: float = 0.004
    min_flight_fraction: float = 0.8
    touchdown_timeout: float = 0.03
    #: Vertical offset of the simulated torso above the planned one (m): the feet are
    #: spheres whose centres are their radius above the ground the plan's feet stand on.
    com_offset: float = 0.0
    #: Track the whole robot's CoM (legs included, :func:`whole_body_com`) in x and z
    #: rather than the torso's: the plan's momentum is the whole robot's, and with the
    #: torso tracked the legs' 5 % of the mass cut the take-off velocity short.
    track_whole_com: bool = True
    #: Regulate the whole robot's pitch momentum (:func:`pitch_momentum` over the plan's
    #: ``I_theta``) rather than the torso's pitch rate: the plan's legs are massless, and
    #: the legs' momentum at lift-off otherwise passes to the torso in flight.
    track_momentum: bool = True
    #: Add ``I_r q_ddot`` of the planned motion to the stance torques (the reflected rotor
    #: inertia of Table 2.2 on each joint, the joints' accelerations by the IK of the
    #: planned motion with the feet held): the massless-leg map ``-J^T f`` leaves it out,
    #: and at push-off it takes several N of the feet's force.
    rotor_feedforward: bool = True
    #: Bound the stance joint torques by the motors' torque-speed line at the measured
    #: joint speeds (:func:`joint_torque_bounds`) in the distribution QP, rather than by
    #: the stall torque: the QP then trades the force the motors cannot give at speed
    #: against the wrench's weights (the pitch moment first) instead of the plant clipping
    #: each joint on its own, which at push-off leaves the legs unequal and pitches the
    #: torso.  Off: the full torque at any speed (the plant's ideal motors).
    torque_speed_line: bool = True
    #: Track a stance after a flight relative to where the feet touched down: the plan's
    #: configurations and footholds shifted in x by the touchdown's foothold error (the
    #: feet's mean x at the detected touchdown minus the planned foothold's,
    #: :meth:`R2JumpLaw.foothold_shift`), so that a jump short or long of the plan (less
    #: push at speed on the motors' line) lands with the CoM planned over its feet rather
    #: than behind them.
    anchor_to_feet: bool = True


def torso_state(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[x, z, theta]`` and its rates from R2's state ``[q_full (7), v_full (7)]``."""
    x = np.asarray(x, dtype=float)
    return x[:3].copy(), x[7:10].copy()


def _links(q_full: np.ndarray, v_full: np.ndarray, p: BipedR2Params):
    """Per rigid body (torso, thighs, shanks): mass, Iyy about its CoM, world CoM
    position and velocity, world pitch rate."""
    th, w = q_full[2], v_full[2]
    c, s = np.cos(th), np.sin(th)
    R = np.array([[c, s], [-s, c]])
    dR = w * np.array([[-s, c], [-c, -s]])
    l1, l2 = p.thigh_length, p.shank_length
    out = [(p.body_mass, p.torso_pitch_inertia, q_full[:2].copy(), v_full[:2].copy(), w)]
    for i in range(2):
        ql, vl = q_full[3 + 2 * i:5 + 2 * i], v_full[3 + 2 * i:5 + 2 * i]
        hip = p.hip_offset(i)
        thigh_J = np.array([[-0.5 * l1 * np.cos(ql[0]), 0.0],
                            [0.5 * l1 * np.sin(ql[0]), 0.0]])
        for m, iyy, pos, jac, rate in (
                (p.thigh_mass, p.thigh_mass * (3 * p.thigh_radius**2 + l1**2) / 12,
                 leg_kinematics.knee_position(ql, l1 / 2), thigh_J, w + vl[0]),
                (p.shank_mass, p.shank_mass * (3 * p.shank_radius**2 + l2**2) / 12,
                 leg_kinematics.foot_position(ql, l1, l2 / 2),
                 leg_kinematics.foot_jacobian(ql, l1, l2 / 2), w + vl[0] + vl[1])):
            r_B = hip + pos
            out.append((m, iyy, q_full[:2] + R @ r_B,
                        v_full[:2] + dR @ r_B + R @ (jac @ vl), rate))
    return out


def whole_body_com(q_full: np.ndarray, v_full: np.ndarray, params: BipedR2Params
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The whole robot's CoM ``[x, z]`` (world, m) and its velocity (m/s): the torso's
    and each leg link's (the masses and link geometry of
    :class:`~panther_drake.robots.biped_r2.BipedR2Params`)."""
    links = _links(np.asarray(q_full, dtype=float), np.asarray(v_full, dtype=float), params)
    M = sum(b[0] for b in links)
    return sum(b[0] * b[2] for b in links) / M, sum(b[0] * b[3] for b in links) / M


def pitch_momentum(q_full: np.ndarray, v_full: np.ndarray, params: BipedR2Params) -> float:
    """The whole robot's angular momentum about +y through its CoM (kg m^2/s): each body's
    ``I_yy w + m (r x v)_y`` with ``r, v`` relative to the CoM (the rotors' reflected
    inertia acts on the joints only, as in MultibodyPlant)."""
    links = _links(np.asarray(q_full, dtype=float), np.asarray(v_full, dtype=float), params)
    M = sum(b[0] for b in links)
    c = sum(b[0] * b[2] for b in links) / M
    vc = sum(b[0] * b[3] for b in links) / M
    L = 0.0
    for m, iyy, pos, vel, rate in links:
        r, v = pos - c, vel - vc
        L += iyy * rate + m * (r[1] * v[0] - r[0] * v[1])
    return float(L)


def leg_jacobians(q_full: np.ndarray, params: BipedR2Params) -> np.ndarray:
    """World foot Jacobians with respect to each leg's own joints (2 legs, 2, 2)."""
    return np.stack([biped_r2.foot_jacobian(q_full, params, i)[:, 3 + 2 * i:5 + 2 * i]
                     for i in range(2)])


def joint_torque_bounds(qdot: np.ndarray, tau_max: float, w_max: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: the joint torques (N m) the DC motors give at the joint speeds ``qdot``
    (rad/s), the torque-speed line of :func:`~panther_drake.robots.actuator.available_torque`
    (driving, the stall torque ``tau_max`` falls to zero at ``w_max``; braking, the full
    ``tau_max``).  ``lo <= 0 <= hi``."""
    qdot = np.asarray(qdot, dtype=float)
    full = np.full(qdot.shape, float(tau_max))
    return (np.asarray(available_torque(-full, qdot, tau_max, w_max)),
            np.asarray(available_torque(full, qdot, tau_max, w_max)))


def distribute_wrench(u: np.ndarray, legs: tuple[int, ...], J: np.ndarray, r: np.ndarray,
                      mu: float, tau_max: float, gains: R2JumpGains,
                      solver: DaqpSolver | None = None,
                      tau_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Forces ``f`` (2 legs, 2) on the feet in ``legs`` closest to the wrench ``u`` (3,)
    about the CoM: ``min |W^1/2 (sum_i G_i f_i - u)|^2 + eps |f|^2`` with ``G_i = [I;
    r_i^]`` (``r_i^ f = r_z f_x - r_x f_z``), subject to ``|f_x| <= mu f_z`` and
    ``|J_i^T f_i| <= tau_max``, or with ``tau_bounds = (lo, hi)`` (4,) (N m, the joints
    in :data:`~panther_drake.robots.biped_r2.ACTUATED_JOINTS` order, ``lo <= 0 <= hi``)
    the legs' torques ``-J_i^T f_i`` within ``[lo, hi]``.  ``J`` (2, 2, 2): world foot
    Jacobians; ``r`` (2, 2): feet relative to the CoM.  Zero force for the other leg; zero
    if the QP fails."""
    legs = tuple(legs)
    if tau_bounds is None:
        lo_tau, hi_tau = np.full(4, -float(tau_max)), np.full(4, float(tau_max))
    else:
        lo_tau, hi_tau = (np.asarray(b, dtype=float) for b in tau_bounds)
    n = 2 * len(legs)
    G = np.zeros((3, n))
    rows, lb, ub = [], [], []
    for k, i in enumerate(legs):
        G[:2, 2 * k:2 * k + 2] = np.eye(2)
        G[2, 2 * k:2 * k + 2] = [r[i, 1], -r[i, 0]]
        for s in (1.0, -1.0):
            row = np.zeros(n)
            row[2 * k], row[2 * k + 1] = s, -mu  # +-f_x - mu f_z <= 0
            rows.append(row)
            lb.append(-np.inf)
            ub.append(0.0)
        for jnt in range(2):
            row = np.zeros(n)
            row[2 * k:2 * k + 2] = J[i][:, jnt]
            rows.append(row)  # lo <= -J^T f <= hi
            lb.append(-hi_tau[2 * i + jnt])
            ub.append(-lo_tau[2 * i + jnt])
    A = np.array(rows)
    lb, ubv = np.array(lb), np.array(ub)
    W = np.diag(gains.wrench_weight)
    H = 2.0 * (G.T @ W @ G + gains.force_regularization * np.eye(n))
    f = -2.0 * G.T @ W @ np.asarray(u, dtype=float)
    res = (solver or DaqpSolver()).solve(QpProblem(H, f, A, lb, ubv))
    out = np.zeros((2, 2))
    if res.success:
        for k, i in enumerate(legs):
            out[i] = res.z[2 * k:2 * k + 2]
    return out


def foot_offsets_body(q_torso: np.ndarray, feet_W: np.ndarray,
                      params: BipedR2Params) -> np.ndarray:
    """Feet relative to their hips in the torso frame (2, 2) for a torso pose and world
    foot positions (2, 2)."""
    hips = biped_r2.hip_positions(np.asarray(q_torso, dtype=float), params)
    c, s = np.cos(q_torso[2]), np.sin(q_torso[2])
    R = np.array([[c, s], [-s, c]])
    return (feet_W - hips) @ R  # R^T (p - hip) row-wise


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _clip_reach(p: np.ndarray, params: BipedR2Params, margin: float = 0.999) -> np.ndarray:
    r = np.linalg.norm(p, axis=-1, keepdims=True)
    lim = margin * params.reach
    return np.where(r > lim, p * lim / np.maximum(r, 1e-12), p)


class R2JumpLaw:
    """The control law for one plan (everything fixed at construction: the plan, the
    robot, the terrain's friction and the gains); :meth:`stance_torques`,
    :meth:`flight_torques` and :meth:`touchdown` are functions of their arguments."""

    def __init__(self, plan: R2Plan, params: BipedR2Params, mu: float,
                 gains: R2JumpGains | None = None,
                 cspace: cs.R2CSpaceConfig | None = None,
                 ground: Terrain | None = None) -> None:
        if not plan.stances:
            raise ValueError("R2JumpLaw: the plan has no stance")
        self.plan, self.p, self.mu = plan, params, float(mu)
        self.gains = gains or R2JumpGains()
        self.cspace = cspace or cs.R2CSpaceConfig(params=params)
        self.n = len(plan.stances)
        self.ground = ground
        self.flights = tuple(plan.flight_times())
        self._qp = DaqpSolver()
        half = params.body_length / 2
        self._feet_local = np.array([[half, 0.0], [-half, 0.0]])
        self._lift = np.array([0.0, params.foot_radius])
        self._rotor = np.array([params.reflected_inertia("hip"),
                                params.reflected_inertia("knee")] * 2)

    # --- references ---------------------------------------------------------------------
    def reference(self, j: int, s: float, shift: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
        """Planned ``(q, v, u, legs)`` of stance ``j`` at ``s`` s after its start, ``q``
        shifted by ``shift`` m in x; after the last stance's end: its final configuration
        at rest with the weight."""
        st = self.plan.stances[j]
        sl = min(s, st.duration)
        q, v = st.state(sl, self.plan.inertia)
        u = st.wrench(sl)
        if j == self.n - 1 and s >= st.duration:
            v = np.zeros(3)
            u = np.array([0.0, self.plan.mass * GRAVITY, 0.0])
        local = q - np.array([*st.foothold, 0.0])
        region = int(cs.stance_region(local, self.cspace, tol=1e-3)[0])
        legs = (0, 1) if region in (cs.DS, cs.NONE) else ((0,) if region == cs.FS else (1,))
        q = q + np.array([shift, self.gains.com_offset, 0.0])
        return q, v, u, legs

    def feet_targets(self, j: int, shift: float = 0.0) -> np.ndarray:
        """World positions of stance ``j``'s feet (2, 2): its foothold +- L/2, lifted by the
        foot radius, shifted by ``shift`` m in x."""
        return (self.plan.stances[j].foothold + self._feet_local + self._lift
                + np.array([shift, 0.0]))

    def foothold_shift(self, x: np.ndarray, j: int) -> float:
        """The x error (m) of stance ``j``'s foothold at its touchdown: the feet's mean x
        (state ``x``) minus the planned foothold's; 0 for the first stance or with
        ``anchor_to_feet`` off."""
        if j == 0 or not self.gains.anchor_to_feet:
            return 0.0
        feet = biped_r2.foot_positions(np.asarray(x, dtype=float)[:7], self.p)
        return float(np.mean(feet[:, 0]) - self.plan.stances[j].foothold[0])

    # --- the law ----------------------------------------------------------------------
    def stance_torques(self, x: np.ndarray, j: int, s: float, shift: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Joint torques (4,) and the commanded wrench (3,) in stance ``j`` at ``s``, the
        plan shifted by ``shift`` m in x (:meth:`foothold_shift`)."""
        g, p = self.gains, self.p
        q_full, v_full = x[:7], x[7:]
        q, v = q_full[:3], v_full[:3]
        q_ref, v_ref, u_ff, planned = self.reference(j, s, shift)
        if g.track_whole_com:
            com, vcom = whole_body_com(q_full, v_full, p)
            q, v = np.array([*com, q[2]]), np.array([*vcom, v[2]])
        if g.track_momentum:
            v = np.array([v[0], v[1], pitch_momentum(q_full, v_full, p)
                          / self.plan.inertia[2]])
        u = u_ff + np.array(g.kp) * (q_ref - q) + np.array(g.kd) * (v_ref - v)
        J = leg_jacobians(q_full, p)
        feet = biped_r2.foot_positions(q_full, p)
        touching = self.in_contact(feet)
        legs = tuple(i for i in planned if touching[i]) or planned
        r = feet - q[:2]
        tau = np.zeros(4)
        if g.rotor_feedforward:
            tau += self._rotor * self.planned_joint_acceleration(j, s)
        lo, hi = np.full(4, -p.torque_limit), np.full(4, p.torque_limit)
        bounds = None
        if g.torque_speed_line:  # the line at the joints' speeds; the forces get what the
            lo, hi = joint_torque_bounds(v_full[3:], p.torque_limit, p.speed_limit)
            tau = np.clip(tau, lo, hi)  # rotor feedforward leaves of it
            bounds = (lo - tau, hi - tau)
        f = distribute_wrench(u, legs, J, r, self.mu, p.torque_limit, g, self._qp, bounds)
        for i in range(2):
            if i in legs:
                tau[2 * i:2 * i + 2] += -J[i].T @ f[i]
            elif i in planned:  # not down yet: reach for the foothold
                tau[2 * i:2 * i + 2] = self._reach(q_full, v_full, i, j, shift)
            else:  # tucked towards its foothold
                tau[2 * i:2 * i + 2] = self._tuck(q_full, v_full, i, j, shift)
        return np.clip(tau, lo, hi), u

    def planned_joint_acceleration(self, j: int, s: float, h: float = 2e-3) -> np.ndarray:
        """Joint accelerations (4,) of stance ``j``'s planned motion at ``s`` with the feet
        on their footholds (second central difference of the IK, step ``h`` s; zero where
        the IK is out of reach or after the stance's end)."""
        st = self.plan.stances[j]
        if not h <= s <= st.duration - h:
            return np.zeros(4)
        feet = self.feet_targets(j)
        off = np.array([0.0, self.gains.com_offset, 0.0])
        try:
            qs = [leg_angles_for(st.state(t, self.plan.inertia)[0] + off, feet, self.p,
                                 clip=False) for t in (s - h, s, s + h)]
        except ValueError:
            return np.zeros(4)
        return (qs[0] - 2 * qs[1] + qs[2]) / (h * h)

    def in_contact(self, feet: np.ndarray) -> np.ndarray:
        """Whether each foot (world positions (2, 2)) is within ``contact_tolerance`` of
        the terrain under it (all True without a terrain)."""
        if self.ground is None:
            return np.ones(2, dtype=bool)
        z = self.ground.height(feet[:, 0])
        return np.isfinite(z) & (feet[:, 1] - self.p.foot_radius - z
                                 <= self.gains.contact_tolerance)

    def _reach(self, q_full, v_full, i: int, j: int, shift: float = 0.0) -> np.ndarray:
        rel = foot_offsets_body(q_full[:3], self.feet_targets(j, shift), self.p)[i]
        q_des = biped_r2.inverse_kinematics(_clip_reach(rel, self.p), self.p)
        return self._joint_pd(q_full[3 + 2 * i:5 + 2 * i], v_full[3 + 2 * i:5 + 2 * i],
                              q_des, np.zeros(2))

    def _joint_pd(self, q_leg, v_leg, q_des, v_des) -> np.ndarray:
        g = self.gains
        return g.kp_joint * (q_des - q_leg) + g.kd_joint * (v_des - v_leg)

    def _tuck(self, q_full, v_full, i: int, j: int, shift: float = 0.0) -> np.ndarray:
        p = self.p
        hip = biped_r2.hip_positions(q_full[:3], p)[i]
        d = self.feet_targets(j, shift)[i] - hip
        target_W = hip + d * min(1.0, self.gains.tuck_length / max(np.linalg.norm(d), 1e-9))
        rel = foot_offsets_body(q_full[:3], np.stack([target_W, target_W]), p)[i]
        q_des = biped_r2.inverse_kinematics(_clip_reach(rel, p), p)
        return self._joint_pd(q_full[3 + 2 * i:5 + 2 * i], v_full[3 + 2 * i:5 + 2 * i],
                              q_des, np.zeros(2))

    def swing_target(self, j: int, t_flight: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (4,) and rates (4,) of the swing in flight ``j`` (after stance
        ``j``) ``t_flight`` s after lift-off."""
        p, g = self.p, self.gains
        if j >= self.n - 1 or self.flights[j] <= 0:
            q_td = self.plan.stances[-1].state(self.plan.stances[-1].duration,
                                               self.plan.inertia)[0]
            rel = foot_offsets_body(q_td + np.array([0.0, g.com_offset, 0.0]),
                                    self.feet_targets(self.n - 1), p)
            return self._ik(rel), np.zeros(4)
        prev, nxt = self.plan.stances[j], self.plan.stances[j + 1]
        off = np.array([0.0, g.com_offset, 0.0])
        q_lo = prev.liftoff_state(self.plan.inertia)[0] + off
        q_td = nxt.q_touchdown + off
        p_lo = foot_offsets_body(q_lo, self.feet_targets(j), p)
        p_td = foot_offsets_body(q_td, self.feet_targets(j + 1), p)
        T = self.flights[j]
        v_lo = prev.liftoff_state(self.plan.inertia)[1]
        tuck = np.array([-np.sign(v_lo[0]) * g.swing_tuck[0], g.swing_tuck[1]])

        def path(t):
            sn = float(np.clip(t / T, 0.0, 1.0))
            a, b, c = g.swing_phases
            if sn < a:
                return p_lo + (tuck - p_lo) * _min_jerk(sn / a)
            if sn < b:
                return np.broadcast_to(tuck, p_lo.shape)
            return tuck + (p_td - tuck) * _min_jerk((sn - b) / (c - b))

        dt = 1e-4
        qd, qd2 = self._ik(path(t_flight)), self._ik(path(t_flight + dt))
        rate = (qd2 - qd) / dt if t_flight + dt <= T else np.zeros(4)
        return qd, rate

    def _ik(self, rel: np.ndarray) -> np.ndarray:
        return biped_r2.inverse_kinematics(_clip_reach(np.asarray(rel), self.p), self.p
                                           ).reshape(4)

    def flight_torques(self, x: np.ndarray, j: int, t_flight: float) -> np.ndarray:
        q_des, v_des = self.swing_target(j, t_flight)
        tau = self._joint_pd(x[3:7], x[10:14], q_des, v_des)
        return np.clip(tau, -self.p.torque_limit, self.p.torque_limit)

    def touchdown(self, x: np.ndarray, j: int, t_flight: float) -> bool:
        """Whether flight ``j`` ends: a foot at the next foothold's height (within the
        tolerance) late enough in the flight, or the timeout."""
        g = self.gains
        T = self.flights[j]
        if t_flight < g.min_flight_fraction * T:
            return False
        if t_flight >= T + g.touchdown_timeout:
            return True
        feet = biped_r2.foot_positions(x[:7], self.p)
        if self.ground is not None:  # the terrain under each foot (NaN over a gap)
            z = self.ground.height(feet[:, 0])
            return bool(np.any(np.isfinite(z) & (feet[:, 1] - self.p.foot_radius - z
                                                 <= g.touchdown_tolerance)))
        z_td = self.plan.stances[j + 1].foothold[1] + self.p.foot_radius
        return bool(np.any(feet[:, 1] <= z_td + g.touchdown_tolerance))


def leg_angles_for(q_torso: np.ndarray, feet_W: np.ndarray, params: BipedR2Params,
                   clip: bool = True) -> np.ndarray:
    """Joint angles (4,) that put the feet at ``feet_W`` (2, 2) for a torso pose (IK);
    ``clip``: targets beyond reach are pulled in (else ValueError)."""
    rel = foot_offsets_body(q_torso, feet_W, params)
    if clip:
        rel = _clip_reach(rel, params)
    return leg_kinematics.inverse_kinematics(rel, params.thigh_length,
                                             params.shank_length).reshape(4)
