"""R1's jump controller (Section 4.3.4): a :class:`~panther_drake.planning.plan.JumpPlan`
executed on R1's plant.  The planned GRF is the feed-forward in stance, an
operational-space PD holds the swing foot in flight, and each stance starts when the
contact observer (2.18) on the knee fires.

Frames and units: world x-z plane (x forward, z up), m, m/s, N, N m, s.  R1's state is
``x = [x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]`` (:mod:`panther_drake.robots.hopper_r1`:
the base translates, the hip is at ``[x, z]``).

Phases follow the plan: stance ``j`` lasts the planned duration from its (detected) start,
then flight ``j`` until the knee's momentum residual exceeds its threshold, which starts
stance ``j + 1``.  The last stance holds its final planned force and position.

Stance: ``u = u_plan(s) + Kp (p_plan(s) - p) + Kd (v_plan(s) - v)`` (world GRF, N, ``s``
the time since the detected touchdown; the PD terms are a chosen addition to the thesis'
pure feed-forward), projected into the friction cone of the planned segment (4.20).  The
thesis maps it by ``tau = -J(q)^T u`` (massless leg: the leg pushes the ground with
``-u``).  On the plant the legs and the reflected rotor inertia (Table 2.2) take part of
that torque, so by default (chosen) the torques come from R1's inverse dynamics with the
foot held on the ground: the whole-robot CoM gets ``a = u / m + a_g``, hence the GRF is
``u`` (:func:`stance_torque`); ``-J^T u`` remains the fallback near the straight-leg
singularity.  Flight: ``tau = J^T (Kp_f (p_des(s) - p_HF) + Kd_f (v_des(s) - v_HF))`` along
:func:`swing_target`, a retracting minimum-jerk swing from the planned liftoff to the
planned touchdown foot offset (chosen over a PD on the touchdown offset alone, which swings
the foot forward while it still touches the ground).  Torques are clipped at the actuator
limit.  ``benchmarks/README.md`` (``micp``) gives what these choices measured.

R1's dynamics are written out in closed form (:func:`r1_dynamics`, the Lagrangian of the
two-link leg on the translating base) instead of being evaluated on a MultibodyPlant.
Chosen over a Drake cache entry holding a scratch plant Context because then the
controller holds no scratch object at all: its only state is the discrete state of its
Context, the law is array code compiled like every law that runs at the plant's rate, and
the tests check it against MultibodyPlant (``tests/test_r1_execute.py``).

The discrete state (updated every ``dt``) holds everything: phase index, mode, phase start
time, observer state, the last torque and the detected touchdown times; the outputs are
functions of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.estimation.contact import MomentumObserver, detect_contact, observer_step
from panther_drake.jit import njit
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan
from panther_drake.robots.hopper_r1 import (
    HopperR1Params,
    foot_jacobian,
    foot_position,
    knee_position,
)
from panther_drake.robots.urdf import rod_inertia_z

STANCE, FLIGHT = 0.0, 1.0


# --- R1's model --------------------------------------------------------------------------
def system_com(x: np.ndarray, params: HopperR1Params) -> tuple[np.ndarray, np.ndarray]:
    """Whole-robot CoM position and velocity (world ``[x, z]``, m and m/s) from R1's state
    ``[x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]``: body at the hip, thigh and shank at
    their midpoints (as in the URDF), massless foot.  The plan's point mass (Table 4.1) is
    this CoM; tracking it instead of the hip keeps the flights ballistic although the legs
    and rotors exchange momentum with the body at liftoff."""
    p = params
    q, v = np.asarray(x[:4], dtype=float), np.asarray(x[4:8], dtype=float)
    knee = knee_position(q[2:], p)
    foot = foot_position(q[2:], p)
    c_th, c_sh = p.thigh_mass / p.total_mass, p.shank_mass / p.total_mass
    offset = c_th * knee / 2 + c_sh * (knee + foot) / 2
    Jk = np.array([[-p.thigh_length * np.cos(q[2]), 0.0],
                   [p.thigh_length * np.sin(q[2]), 0.0]])
    Jf = foot_jacobian(q[2:], p)
    v_off = (c_th * Jk / 2 + c_sh * (Jk + Jf) / 2) @ v[2:]
    return q[:2] + offset, v[:2] + v_off


def r1_constants(params: HopperR1Params) -> np.ndarray:
    """The inertial constants of :func:`r1_dynamics`, from the same parameters and
    formulas the URDF is written from: ``[m_base, m_thigh, m_shank (kg), l_thigh,
    l_shank (m), I_thigh, I_shank (kg m^2, about y through the link's CoM), I_r,hip,
    I_r,knee (kg m^2, reflected rotor inertia GR^2 J_rotor, Table 2.2)]``."""
    p = params
    return np.array([
        p.body_mass, p.thigh_mass, p.shank_mass, p.thigh_length, p.shank_length,
        rod_inertia_z(p.thigh_mass, p.thigh_length, p.thigh_radius)[1, 1],
        rod_inertia_z(p.shank_mass, p.shank_length, p.shank_radius)[1, 1],
        p.reflected_inertia("hip"), p.reflected_inertia("knee")])


@njit
def r1_dynamics(q_joint: np.ndarray, v_joint: np.ndarray, k: np.ndarray):
    """R1's rigid-body terms at joint angles ``q_joint = [q_hip, q_knee]`` (rad) and rates
    ``v_joint`` (rad/s), in generalized velocities ``v = [vx, vz, v_hip, v_knee]``; ``k``
    from :func:`r1_constants`.  (They do not depend on the base position.)

    Returns ``(M, c, g, Jf, bf, Jc, bc)``: the mass matrix ``M`` (4, 4) and the Coriolis
    and centripetal forces ``c = C(q, v) v`` (4,) and generalized gravity forces ``g`` (4,)
    of ``M vdot + c = g + B tau + Jf^T f``; the foot's world Jacobian ``Jf`` (2, 4) and
    bias acceleration ``bf = Jf_dot v`` (2,); the same for the whole-robot CoM, ``Jc``,
    ``bc``.

    Derivation: with ``e(a) = [-sin a, -cos a]`` (a link pointing down at angle ``a``,
    :mod:`panther_drake.robots.leg`), the thigh's CoM is at ``hip + l1 e(q1) / 2``, the
    shank's at ``hip + l1 e(q1) + l2 e(q1 + q2) / 2``; each link ``i`` contributes
    ``m_i J_i^T J_i`` (CoM Jacobian ``J_i``) plus ``I_i`` on its angular rate (``q1``,
    ``q1 + q2``; planar rotation about y, a principal axis, so no gyroscopic term) to
    ``M``, ``m_i J_i^T J_i_dot v`` to ``c`` and ``m_i J_i^T a_g`` to ``g``; the reflected
    rotor inertias add to the joints' diagonal entries, as MultibodyPlant does.
    """
    m_b, m1, m2, l1, l2, i1, i2, ir1, ir2 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], \
        k[8]
    q1, q12 = q_joint[0], q_joint[0] + q_joint[1]
    w1, w12 = v_joint[0], v_joint[0] + v_joint[1]
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    # CoM Jacobians (columns vx, vz, v_hip, v_knee) and J_dot v of base, thigh, shank.
    Jb = np.zeros((2, 4))
    Jb[0, 0] = Jb[1, 1] = 1.0
    J1 = Jb.copy()
    J1[0, 2], J1[1, 2] = -0.5 * l1 * c1, 0.5 * l1 * s1
    J2 = Jb.copy()
    J2[0, 2], J2[1, 2] = -l1 * c1 - 0.5 * l2 * c12, l1 * s1 + 0.5 * l2 * s12
    J2[0, 3], J2[1, 3] = -0.5 * l2 * c12, 0.5 * l2 * s12
    a1 = np.array([0.5 * l1 * s1 * w1 * w1, 0.5 * l1 * c1 * w1 * w1])
    a2 = np.array([l1 * s1 * w1 * w1 + 0.5 * l2 * s12 * w12 * w12,
                   l1 * c1 * w1 * w1 + 0.5 * l2 * c12 * w12 * w12])
    M = m_b * (Jb.T @ Jb) + m1 * (J1.T @ J1) + m2 * (J2.T @ J2)
    M[2, 2] += i1 + i2 + ir1
    M[2, 3] += i2
    M[3, 2] += i2
    M[3, 3] += i2 + ir2
    c = m1 * (J1.T @ a1) + m2 * (J2.T @ a2)
    g = (m_b * Jb.T + m1 * J1.T + m2 * J2.T) @ np.array([0.0, -GRAVITY])
    # The foot: hip + l1 e(q1) + l2 e(q1 + q2) (the foot sphere's centre).
    Jf = Jb.copy()
    Jf[0, 2], Jf[1, 2] = -l1 * c1 - l2 * c12, l1 * s1 + l2 * s12
    Jf[0, 3], Jf[1, 3] = -l2 * c12, l2 * s12
    bf = np.array([l1 * s1 * w1 * w1 + l2 * s12 * w12 * w12,
                   l1 * c1 * w1 * w1 + l2 * c12 * w12 * w12])
    m = m_b + m1 + m2
    Jc = (m_b * Jb + m1 * J1 + m2 * J2) / m
    bc = (m1 * a1 + m2 * a2) / m
    return M, c, g, Jf, bf, Jc, bc


@njit
def _stance_torque(q_joint: np.ndarray, v_joint: np.ndarray, a_com: np.ndarray,
                   k: np.ndarray):
    """``(tau, ok)`` of :func:`stance_torque`; ``ok`` False near a singularity."""
    M, c, g, Jf, bf, Jc, bc = r1_dynamics(q_joint, v_joint, k)
    A = np.vstack((Jf, Jc))
    if np.linalg.cond(A) > 1e6:
        return np.zeros(2), False
    vdot = np.linalg.solve(A, np.concatenate((-bf, a_com - bc)))
    rhs = M @ vdot + c - g
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = 1.0
    return np.linalg.solve(np.hstack((Jf.T, B)), rhs)[2:], True


def stance_torque(x: np.ndarray, a_com: np.ndarray, k: np.ndarray) -> np.ndarray | None:
    """Joint torques (N m) giving R1's whole-robot CoM the world acceleration ``a_com``
    (m/s^2) with the foot not accelerating, at state ``x`` (8,); ``k`` from
    :func:`r1_constants`.  None near a kinematic singularity (the foot and CoM Jacobians
    stacked have a condition number above 1e6).

    ``Jf vdot + bf = 0`` and ``Jc vdot + bc = a_com`` fix ``vdot``; then
    ``M vdot + c - g = B tau + Jf^T f`` gives ``tau`` and the ground force ``f``, which by
    momentum is ``m (a_com - a_g)``."""
    x = np.asarray(x, dtype=float)
    tau, ok = _stance_torque(x[2:4].copy(), x[6:8].copy(), np.asarray(a_com, dtype=float), k)
    return tau if ok else None


# --- the control law ---------------------------------------------------------------------
def swing_target(plan: JumpPlan, j: int, t_flight: float, clearance: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Swing-foot offset from the hip (m) and its rate (m/s) ``t_flight`` s into flight
    ``j`` of ``plan``: a minimum-jerk move from the planned liftoff offset to the planned
    touchdown offset over the planned flight time, plus a retraction
    ``clearance sin(pi s)`` (m) towards the hip, so that the foot leaves the ground upwards
    instead of kicking it (Section 5.4.5: "rapid swing foot retraction to avoid
    collision").  After the last stance (or a zero-time flight) the touchdown offset."""
    n = len(plan.stances)
    nxt = plan.stances[min(j + 1, n - 1)]
    p_td = nxt.foot - nxt.com_touchdown
    flights = plan.flight_times()
    if j >= n - 1 or flights[j] <= 0:
        return p_td, np.zeros(2)
    prev = plan.stances[j]
    p_lo = prev.foot - prev.liftoff_state(plan.mass)[0]
    T = flights[j]
    s = float(np.clip(t_flight / T, 0.0, 1.0))
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    dh = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if s < 1.0 else 0.0
    up = np.array([0.0, clearance])
    p_des = p_lo + (p_td - p_lo) * h + up * np.sin(np.pi * s)
    v_des = (p_td - p_lo) * dh + up * (np.pi / T * np.cos(np.pi * s) if s < 1.0 else 0.0)
    return p_des, v_des


def friction_clip(u: np.ndarray, n: np.ndarray, mu: float) -> np.ndarray:
    """Projects a GRF ``u`` (N) into the friction cone (4.20) of unit normal ``n`` and
    friction coefficient ``mu``: the normal part kept (at least 0), the tangential part
    clipped to ``mu`` times it."""
    t = np.array([n[1], -n[0]])
    un, ut = max(float(u @ n), 0.0), float(u @ t)
    ut = float(np.clip(ut, -mu * un, mu * un))
    return un * n + ut * t


@dataclass(frozen=True)
class R1JumpControllerConfig:
    """Gains (chosen: the thesis gives none for R1)."""

    #: CoM feedback added to the planned GRF in stance (N/m, N s/m).
    kp_com: float = 600.0
    kd_com: float = 40.0
    #: Swing-foot operational-space PD (N/m, N s/m).
    kp_foot: float = 300.0
    kd_foot: float = 8.0
    #: Retraction of the swing foot towards the hip at mid-flight (m); chosen, see the
    #: ``hybrid`` section of benchmarks/README.md for what other values do.
    swing_clearance: float = 0.05
    #: Observer (2.18) on the knee: gain K_I (1/s), threshold r_th (N m).
    observer_gain: float = 100.0
    observer_threshold: float = 0.4
    #: Contact is not tested before this fraction of the planned flight time.
    min_flight_fraction: float = 0.85
    #: Period of the discrete update (s).
    dt: float = 1e-3
    #: Track the whole-robot CoM (legs included, :func:`system_com`) rather than the hip.
    track_system_com: bool = True
    #: Stance torques by R1's inverse dynamics (legs' mass and reflected rotor inertia,
    #: foot held fixed, :func:`stance_torque`) so that the GRF equals the commanded one;
    #: False: the massless-leg map ``tau = -J^T u`` of the thesis.
    inverse_dynamics: bool = True
    #: Vertical offset of the simulated CoM above the planned one (m): the foot sphere's
    #: radius, since the plan's footholds are on the surface and Drake's foot point is the
    #: sphere's centre.
    com_offset: float = 0.0


class R1JumpController(LeafSystem):
    """Input ``state`` (8): R1's ``[x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]``.
    Outputs ``joint_torques`` (2, N m), ``phase`` (3: index, mode 0 stance / 1 flight,
    phase start time s) and ``touchdown_times`` (one per stance, s; NaN until detected,
    stance 0 at 0).  ``normals``/``mus``: per stance, the foothold segment's unit normal
    and friction coefficient."""

    def __init__(self, plan: JumpPlan, params: HopperR1Params, normals: list[np.ndarray],
                 mus: list[float], config: R1JumpControllerConfig | None = None):
        super().__init__()
        if not plan.stances:
            raise ValueError("R1JumpController: the plan has no stance")
        if len(normals) != len(plan.stances) or len(mus) != len(plan.stances):
            raise ValueError("R1JumpController: one normal and mu per stance required")
        self._plan, self._p = plan, params
        self._cfg = cfg = config or R1JumpControllerConfig()
        self._normals = tuple(np.asarray(n, dtype=float) for n in normals)
        self._mus = tuple(mus)
        self._k = r1_constants(params)
        inertia = params.reflected_inertia("knee") + params.shank_mass * params.shank_length**2 / 3
        self._obs = MomentumObserver.make(inertia, cfg.observer_gain, cfg.observer_threshold,
                                          cfg.dt)
        self._flights = tuple(plan.flight_times())
        self._state_in = self.DeclareVectorInputPort("state", 8)
        # [index, mode, t_start, observer (3), tau (2), touchdown log (n_stances)]
        self._n = len(plan.stances)
        x0 = np.concatenate([[0.0, STANCE, 0.0], self._obs.initial_state(), np.zeros(2),
                             np.full(self._n, np.nan)])
        x0[8] = 0.0  # stance 0 starts at t = 0
        self._x_index = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(cfg.dt, 0.0, self._update)
        self.DeclareVectorOutputPort("joint_torques", 2, self._calc_tau,
                                     {self.discrete_state_ticket(self._x_index)})
        self.DeclareVectorOutputPort("phase", 3, self._calc_phase,
                                     {self.discrete_state_ticket(self._x_index)})
        self.DeclareVectorOutputPort("touchdown_times", self._n, self._calc_td,
                                     {self.discrete_state_ticket(self._x_index)})

    # --- pure pieces ---------------------------------------------------------------------
    def torque(self, t: float, j: int, mode: float, t_start: float, x: np.ndarray) -> np.ndarray:
        """The control law for plant state ``x`` at time ``t`` in phase ``(j, mode)``
        started at ``t_start`` (see the module docstring)."""
        p, cfg = self._p, self._cfg
        q, v = x[:4], x[4:]
        J = foot_jacobian(q[2:], p)
        if mode == STANCE:
            s = self._plan.stances[j]
            tl = min(t - t_start, s.duration)
            p_ref, v_ref = s.state(tl, self._plan.mass)
            u = s.grf(tl)
            if j == self._n - 1 and t - t_start >= s.duration:
                v_ref = np.zeros(2)
                u = np.array([0.0, self._plan.mass * GRAVITY])
            p_ref = p_ref + np.array([0.0, cfg.com_offset])
            com, vcom = system_com(x, p) if cfg.track_system_com else (q[:2], v[:2])
            u = u + cfg.kp_com * (p_ref - com) + cfg.kd_com * (v_ref - vcom)
            u = friction_clip(u, self._normals[j], self._mus[j])
            tau = None
            if cfg.inverse_dynamics:
                tau = stance_torque(x, u / self._plan.mass + A_G, self._k)
            if tau is None:
                tau = -J.T @ u
        else:
            p_des, v_des = self.swing_target(j, t - t_start)
            if cfg.track_system_com:
                # The plan's foot offsets are from the CoM; the hip is ~8 mm above it.
                com, vcom = system_com(x, p)
                p_des, v_des = p_des + com - q[:2], v_des + vcom - v[:2]
            p_rel = foot_position(q[2:], p)
            v_rel = J @ v[2:]
            tau = J.T @ (cfg.kp_foot * (p_des - p_rel) + cfg.kd_foot * (v_des - v_rel))
        return np.clip(tau, -p.torque_limit, p.torque_limit)

    def swing_target(self, j: int, t_flight: float) -> tuple[np.ndarray, np.ndarray]:
        """:func:`swing_target` of this controller's plan and ``swing_clearance``."""
        return swing_target(self._plan, j, t_flight, self._cfg.swing_clearance)

    # --- system callbacks ----------------------------------------------------------------
    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        xs = context.get_discrete_state(self._x_index).get_value().copy()
        t = context.get_time()
        x = self._state_in.Eval(context)
        j, mode, t_start = int(xs[0]), xs[1], xs[2]
        obs_state = observer_step(self._obs, xs[3:6], x[7:8], xs[7:8])
        if mode == STANCE and j < self._n - 1 and t - t_start >= self._plan.stances[j].duration:
            mode, t_start = FLIGHT, t
            obs_state = self._obs.initial_state(x[7:8])
        elif mode == FLIGHT:
            min_t = self._cfg.min_flight_fraction * self._flights[j]
            if t - t_start >= min_t and detect_contact(self._obs, obs_state)[0]:
                j, mode, t_start = j + 1, STANCE, t
                xs[8 + j] = t
        xs[0], xs[1], xs[2] = j, mode, t_start
        xs[3:6] = obs_state
        xs[6:8] = self.torque(t, j, mode, t_start, x)
        discrete.set_value(self._x_index, xs)

    def _calc_tau(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x_index).get_value()[6:8])

    def _calc_phase(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x_index).get_value()[:3])

    def _calc_td(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x_index).get_value()[8:])
