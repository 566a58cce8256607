"""R1's jump controller (Section 4.3.4), the control law: a
:class:`~panther_drake.planning.plan.JumpPlan` executed on R1.  The planned GRF is the
feed-forward in stance, an operational-space PD holds the swing foot in flight, and each
stance starts when the contact observer (2.18) on the knee fires.  Pure: the system
(:mod:`panther_drake.systems.r1_jump`) keeps the state in its Context and calls
:meth:`R1JumpLaw.update`.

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
``u`` (:func:`stance_torque`, on the closed-form dynamics
:func:`~panther_drake.robots.hopper_r1.rigid_body_terms`); ``-J^T u`` remains the fallback
near the straight-leg singularity.  Flight: ``tau = J^T (Kp_f (p_des(s) - p_HF) + Kd_f
(v_des(s) - v_HF))`` along :func:`swing_target`, the retracting minimum-jerk swing of
:func:`~panther_drake.planning.micp.flight.swing_offset` from the planned liftoff to the
planned touchdown foot offset (chosen over a PD on the touchdown offset alone, which swings
the foot forward while it still touches the ground; the MICP keeps this path clear of the
terrain), added to the planned CoM: the foot follows the planned path in the world and
meets the planned foothold at the planned time (chosen; relative to the actual CoM a
1 cm low CoM made a slow landing 15 ms early, and the error grew over the next leap).
Torques are clipped at the actuator limit.  ``benchmarks/README.md`` (``micp``) gives
what these choices measured.

The discrete state holds everything (:meth:`R1JumpLaw.initial_state`): phase index, mode,
phase start time, observer state, the last torque and the detected touchdown times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panther_drake.estimation.contact import MomentumObserver, detect_contact, observer_step
from panther_drake.jit import njit
from panther_drake.planning.micp.flight import SWING_RETRACTION, swing_offset
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan
from panther_drake.robots.hopper_r1 import (
    HopperR1Params,
    foot_jacobian,
    foot_position,
    inertial_constants,
    rigid_body_terms,
    system_com,
)

STANCE, FLIGHT = 0.0, 1.0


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
    #: ``hybrid`` section of benchmarks/README.md for what other values do.  The MICP's
    #: flight clearance assumes the same value (``R1PlanConfig.swing_retraction``).
    swing_clearance: float = SWING_RETRACTION
    #: Observer (2.18) on the knee: gain K_I (1/s), threshold r_th (N m).
    observer_gain: float = 100.0
    observer_threshold: float = 0.4
    #: Contact is not tested before this fraction of the planned flight time.
    min_flight_fraction: float = 0.85
    #: Period of the discrete update (s).
    dt: float = 1e-3
    #: Track the whole-robot CoM (legs included, :func:`system_com`) rather than the hip:
    #: the plan's point mass (Table 4.1) is that CoM, whose flights stay ballistic although
    #: the legs and rotors exchange momentum with the body at liftoff.
    track_system_com: bool = True
    #: The swing foot tracks the planned foot path in the world (the planned CoM plus
    #: :func:`swing_target`), so that it meets the planned foothold at the planned
    #: touchdown time whatever the CoM's error; False: the offset from the actual CoM,
    #: which carries the CoM's error into the touchdown (``benchmarks/README.md``,
    #: ``micp``, gives both).
    swing_in_world: bool = True
    #: Stance torques by R1's inverse dynamics (legs' mass and reflected rotor inertia,
    #: foot held fixed, :func:`stance_torque`) so that the GRF equals the commanded one;
    #: False: the massless-leg map ``tau = -J^T u`` of the thesis.
    inverse_dynamics: bool = True
    #: Vertical offset of the simulated CoM above the planned one (m): the foot sphere's
    #: radius, since the plan's footholds are on the surface and Drake's foot point is the
    #: sphere's centre.
    com_offset: float = 0.0


def swing_target(plan: JumpPlan, j: int, t_flight: float, clearance: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Swing-foot offset from the CoM (m) and its rate (m/s) ``t_flight`` s into flight
    ``j`` of ``plan``: :func:`~panther_drake.planning.micp.flight.swing_offset` from the
    planned liftoff offset to the planned touchdown offset over the planned flight time,
    retracted by ``clearance`` (m) at mid-flight so that the foot leaves the ground
    upwards instead of kicking it (Section 5.4.5: "rapid swing foot retraction to avoid
    collision").  After the flight's planned end, after the last stance or for a zero-time
    flight: the touchdown offset at rest."""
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
    p_des, dp_ds = swing_offset(p_lo, p_td, s, clearance)
    return p_des, (dp_ds / T if s < 1.0 else np.zeros(2))


def friction_clip(u: np.ndarray, n: np.ndarray, mu: float) -> np.ndarray:
    """Projects a GRF ``u`` (N) into the friction cone (4.20) of unit normal ``n`` and
    friction coefficient ``mu``: the normal part kept (at least 0), the tangential part
    clipped to ``mu`` times it."""
    t = np.array([n[1], -n[0]])
    un, ut = max(float(u @ n), 0.0), float(u @ t)
    ut = float(np.clip(ut, -mu * un, mu * un))
    return un * n + ut * t


@njit
def _stance_torque(q_joint: np.ndarray, v_joint: np.ndarray, a_com: np.ndarray,
                   k: np.ndarray):
    """``(tau, ok)`` of :func:`stance_torque`; ``ok`` False near a singularity."""
    M, c, g, Jf, bf, Jc, bc = rigid_body_terms(q_joint, v_joint, k)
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
    :func:`~panther_drake.robots.hopper_r1.inertial_constants`.  None near a kinematic
    singularity (the foot and CoM Jacobians stacked have a condition number above 1e6).

    ``Jf vdot + bf = 0`` and ``Jc vdot + bc = a_com`` fix ``vdot``; then
    ``M vdot + c - g = B tau + Jf^T f`` gives ``tau`` and the ground force ``f``, which by
    momentum is ``m (a_com - a_g)``."""
    x = np.asarray(x, dtype=float)
    tau, ok = _stance_torque(x[2:4].copy(), x[6:8].copy(), np.asarray(a_com, dtype=float), k)
    return tau if ok else None


@dataclass(frozen=True)
class R1JumpLaw:
    """The jump controller's constants for one plan; :meth:`update` is the law.

    ``normals``/``mus``: per stance, the foothold segment's unit normal and friction
    coefficient.  Build with :meth:`make`."""

    plan: JumpPlan
    params: HopperR1Params
    normals: tuple[np.ndarray, ...]
    mus: tuple[float, ...]
    config: R1JumpControllerConfig
    #: :func:`~panther_drake.robots.hopper_r1.inertial_constants` of ``params``.
    k: np.ndarray = field(repr=False)
    observer: MomentumObserver = field(repr=False)
    flights: tuple[float, ...] = field(repr=False)

    @classmethod
    def make(cls, plan: JumpPlan, params: HopperR1Params, normals, mus,
             config: R1JumpControllerConfig | None = None) -> R1JumpLaw:
        """Raises ValueError for a plan without stances or a normal and mu missing."""
        if not plan.stances:
            raise ValueError("R1JumpController: the plan has no stance")
        if len(normals) != len(plan.stances) or len(mus) != len(plan.stances):
            raise ValueError("R1JumpController: one normal and mu per stance required")
        cfg = config or R1JumpControllerConfig()
        # (2.18) on the knee: the reflected rotor and the shank about the knee.
        inertia = params.reflected_inertia("knee") + params.shank_mass * params.shank_length**2 / 3
        obs = MomentumObserver.make(inertia, cfg.observer_gain, cfg.observer_threshold, cfg.dt)
        return cls(plan, params, tuple(np.asarray(n, dtype=float) for n in normals),
                   tuple(float(m) for m in mus), cfg, inertial_constants(params), obs,
                   tuple(plan.flight_times()))

    @property
    def n_stances(self) -> int:
        return len(self.plan.stances)

    def initial_state(self) -> np.ndarray:
        """The discrete state ``[index, mode (0 stance, 1 flight), t_start (s), observer
        (3), tau (2, N m), touchdown times (n_stances, s; NaN until detected)]`` at the
        start: stance 0 from t = 0."""
        x0 = np.concatenate([[0.0, STANCE, 0.0], self.observer.initial_state(), np.zeros(2),
                             np.full(self.n_stances, np.nan)])
        x0[8] = 0.0
        return x0

    def torque(self, t: float, j: int, mode: float, t_start: float, x: np.ndarray
               ) -> np.ndarray:
        """The joint torques (N m) for plant state ``x`` at time ``t`` in phase
        ``(j, mode)`` started at ``t_start`` (see the module docstring)."""
        p, cfg, plan = self.params, self.config, self.plan
        q, v = x[:4], x[4:]
        J = foot_jacobian(q[2:], p)
        if mode == STANCE:
            s = plan.stances[j]
            tl = min(t - t_start, s.duration)
            p_ref, v_ref = s.state(tl, plan.mass)
            u = s.grf(tl)
            if j == self.n_stances - 1 and t - t_start >= s.duration:
                v_ref = np.zeros(2)
                u = np.array([0.0, plan.mass * GRAVITY])
            p_ref = p_ref + np.array([0.0, cfg.com_offset])
            com, vcom = system_com(x, p) if cfg.track_system_com else (q[:2], v[:2])
            u = u + cfg.kp_com * (p_ref - com) + cfg.kd_com * (v_ref - vcom)
            u = friction_clip(u, self.normals[j], self.mus[j])
            tau = None
            if cfg.inverse_dynamics:
                tau = stance_torque(x, u / plan.mass + A_G, self.k)
            if tau is None:
                tau = -J.T @ u
        else:
            p_des, v_des = self.swing_reference(t - t_start, j, x)
            p_rel = foot_position(q[2:], p)
            v_rel = J @ v[2:]
            tau = J.T @ (cfg.kp_foot * (p_des - p_rel) + cfg.kd_foot * (v_des - v_rel))
        return np.clip(tau, -p.torque_limit, p.torque_limit)

    def swing_reference(self, t_flight: float, j: int, x: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """The swing foot's target relative to the hip (m) and its rate (m/s)
        ``t_flight`` s into flight ``j`` at plant state ``x``: :func:`swing_target` added to
        the planned CoM (``swing_in_world``; after the planned flight time the touchdown
        foothold, still) or to the actual CoM (or hip, without ``track_system_com``);
        within 99 % of the leg's reach."""
        p, cfg, plan = self.params, self.config, self.plan
        q, v = x[:4], x[4:]
        p_des, v_des = swing_target(plan, j, t_flight, cfg.swing_clearance)
        if cfg.swing_in_world:
            T = self.flights[j] if j < self.n_stances - 1 else 0.0
            com, vcom = plan.com_state(plan.stances[j].t_liftoff + min(t_flight, T))
            com = com + np.array([0.0, cfg.com_offset])
            if t_flight >= T:
                vcom = np.zeros(2)
        elif cfg.track_system_com:
            # The plan's foot offsets are from the CoM; the hip is ~8 mm above it.
            com, vcom = system_com(x, p)
        else:
            com, vcom = q[:2], v[:2]
        p_des, v_des = p_des + com - q[:2], v_des + vcom - v[:2]
        reach = np.linalg.norm(p_des)
        if reach > 0.99 * p.reach:
            p_des = p_des * (0.99 * p.reach / reach)
        return p_des, v_des

    def update(self, t: float, xs: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The discrete state after the update at time ``t`` (s) from state ``xs``
        (:meth:`initial_state`'s layout) and plant state ``x``: the observer steps on the
        knee rate and the last torque; a stance ends after its planned duration (the last
        one never), a flight when the observer fires after ``min_flight_fraction`` of its
        planned time; then the torque of the new phase."""
        xs = np.array(xs, dtype=float)
        j, mode, t_start = int(xs[0]), xs[1], xs[2]
        obs_state = observer_step(self.observer, xs[3:6], x[7:8], xs[7:8])
        if mode == STANCE and j < self.n_stances - 1 \
                and t - t_start >= self.plan.stances[j].duration:
            mode, t_start = FLIGHT, t
            obs_state = self.observer.initial_state(x[7:8])
        elif mode == FLIGHT:
            min_t = self.config.min_flight_fraction * self.flights[j]
            if t - t_start >= min_t and detect_contact(self.observer, obs_state)[0]:
                j, mode, t_start = j + 1, STANCE, t
                xs[8 + j] = t
        xs[0], xs[1], xs[2] = j, mode, t_start
        xs[3:6] = obs_state
        xs[6:8] = self.torque(t, j, mode, t_start, x)
        return xs
