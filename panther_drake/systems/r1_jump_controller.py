"""R1's jump controller (Section 4.3.4): the planned GRF as feed-forward through J^T in
stance, operational-space PD on the swing foot in flight, stance started by the contact
observer (2.18).

Phases follow the :class:`~panther_drake.planning.plan.JumpPlan`: stance ``j`` lasts the
planned duration from its (detected) start, then flight ``j`` until the knee's momentum
residual exceeds its threshold, which starts stance ``j + 1``.  The last stance holds its
final planned force and position.

Stance: ``u = u_plan(s) + Kp (p_plan(s) - p) + Kd (v_plan(s) - v)`` (world GRF, N, ``s``
the time since the detected touchdown; the PD terms are a chosen addition to the thesis'
pure feed-forward), clipped to the friction cone of the planned segment (4.20).  The
thesis maps it by ``tau = -J(q)^T u`` (massless leg: the leg pushes the ground with
``-u``); on the plant the legs (0.06 kg) and the reflected rotor inertia (Table 2.2) take
part of that torque, which left the take-offs ~10 % short, so by default the torques come
from the inverse dynamics of the controller's own MultibodyPlant with the foot held fixed
(the whole-robot CoM gets ``u / m + a_g``, hence the GRF is ``u``); ``-J^T u`` remains the
fallback near the straight-leg singularity.  Flight: ``tau = J^T (Kp_f (p_des(s) - p_HF) +
Kd_f (v_des(s) - v_HF))`` along :meth:`R1JumpController.swing_target`, a retracting
minimum-jerk swing from the planned liftoff to the planned touchdown foot offset (a PD on
the touchdown offset alone swung the foot forward while it still touched the ground, which
kicked ~30 % of the horizontal take-off velocity away).  Torques are clipped at the
actuator limit.

The controller state (discrete, updated every ``dt``) holds everything: phase index, mode,
phase start time, observer state and the last torque; the output is a function of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.estimation.contact import MomentumObserver, detect_contact, observer_step
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan
from panther_drake.robots import hopper_r1
from panther_drake.robots.hopper_r1 import (
    HopperR1Params,
    foot_jacobian,
    foot_position,
    knee_position,
)
from panther_drake.robots.loading import load_hopper_r1, position_indices

STANCE, FLIGHT = 0.0, 1.0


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


@dataclass(frozen=True)
class R1JumpControllerConfig:
    """Gains (chosen: the thesis gives none for R1)."""

    #: CoM feedback added to the planned GRF in stance (N/m, N s/m).
    kp_com: float = 600.0
    kd_com: float = 40.0
    #: Swing-foot operational-space PD (N/m, N s/m).
    kp_foot: float = 300.0
    kd_foot: float = 8.0
    #: Retraction of the swing foot towards the hip at mid-flight (m, chosen: with 0.04-0.07 m
    #: Fig. 5.1 reaches the goal at ~3 cm RMS, with 0.03 m it drifts 0.45 m RMS).
    swing_clearance: float = 0.05
    #: Observer (2.18) on the knee: gain K_I (1/s), threshold r_th (N m).
    observer_gain: float = 100.0
    observer_threshold: float = 0.4
    #: Contact is not tested before this fraction of the planned flight time.
    min_flight_fraction: float = 0.85
    dt: float = 1e-3
    #: Track the whole-robot CoM (legs included, :func:`system_com`) rather than the hip.
    track_system_com: bool = True
    #: Stance torques by inverse dynamics of the plant-side model (legs' mass and reflected
    #: rotor inertia, foot held fixed) so that the GRF equals the commanded one; False: the
    #: massless-leg map ``tau = -J^T u`` of the thesis.
    inverse_dynamics: bool = True
    #: Vertical offset of the simulated CoM above the planned one (m): the foot sphere's
    #: radius, since the plan's footholds are on the surface and Drake's foot point is the
    #: sphere's centre.
    com_offset: float = 0.0


class R1JumpController(LeafSystem):
    """Input ``state`` (8): R1's ``[x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]``.
    Outputs ``joint_torques`` (2, N m) and ``phase`` (3: index, mode 0 stance / 1 flight,
    phase start time s).  ``normals``/``mus``: per stance, the foothold segment's normal and
    friction coefficient."""

    def __init__(self, plan: JumpPlan, params: HopperR1Params, normals: list[np.ndarray],
                 mus: list[float], config: R1JumpControllerConfig | None = None):
        super().__init__()
        if not plan.stances:
            raise ValueError("R1JumpController: the plan has no stance")
        if len(normals) != len(plan.stances) or len(mus) != len(plan.stances):
            raise ValueError("R1JumpController: one normal and mu per stance required")
        self._plan, self._p = plan, params
        self._cfg = cfg = config or R1JumpControllerConfig()
        self._normals = [np.asarray(n, dtype=float) for n in normals]
        self._mus = list(mus)
        inertia = params.reflected_inertia("knee") + params.shank_mass * params.shank_length**2 / 3
        self._obs = MomentumObserver.make(inertia, cfg.observer_gain, cfg.observer_threshold,
                                          cfg.dt)
        self._flights = plan.flight_times()
        self._model = _PlantModel(params)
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
        """The control law for plant state ``x`` at time ``t`` in phase ``(j, mode)``."""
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
            u = _friction_clip(u, self._normals[j], self._mus[j])
            tau = None
            if cfg.inverse_dynamics:
                tau = self._model.stance_torque(x, u / self._plan.mass + A_G)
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
        """Swing-foot offset from the hip (m) and its rate (m/s) ``t_flight`` s into flight
        ``j``: a minimum-jerk move from the planned liftoff offset to the planned touchdown
        offset over the planned flight time, plus a retraction ``swing_clearance sin(pi s)``
        towards the hip, so that the foot leaves the ground upwards instead of kicking it
        (Section 5.4.5: "rapid swing foot retraction to avoid collision")."""
        nxt = self._plan.stances[min(j + 1, self._n - 1)]
        p_td = nxt.foot - nxt.com_touchdown
        if j >= self._n - 1 or self._flights[j] <= 0:
            return p_td, np.zeros(2)
        prev = self._plan.stances[j]
        p_lo = prev.foot - prev.liftoff_state(self._plan.mass)[0]
        T = self._flights[j]
        s = float(np.clip(t_flight / T, 0.0, 1.0))
        h = 10 * s**3 - 15 * s**4 + 6 * s**5
        dh = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if s < 1.0 else 0.0
        up = np.array([0.0, self._cfg.swing_clearance])
        p_des = p_lo + (p_td - p_lo) * h + up * np.sin(np.pi * s)
        v_des = (p_td - p_lo) * dh + up * (np.pi / T * np.cos(np.pi * s) if s < 1.0 else 0.0)
        return p_des, v_des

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


class _PlantModel:
    """R1's own MultibodyPlant (the controller's model of the robot: legs' mass, reflected
    rotor inertia) for stance inverse dynamics with the foot held on the ground."""

    def __init__(self, params: HopperR1Params):
        self._plant = plant = MultibodyPlant(0.0)
        model = load_hopper_r1(plant, params)
        plant.Finalize()
        self._ctx = plant.CreateDefaultContext()
        self._idx = position_indices(plant, model, hopper_r1.JOINT_NAMES)
        self._foot = plant.GetFrameByName("foot", model)
        self._world = plant.world_frame()
        self._models = [model]
        self._B = np.zeros((4, 2))
        self._B[2, 0] = self._B[3, 1] = 1.0

    def stance_torque(self, x: np.ndarray, a_com: np.ndarray) -> np.ndarray | None:
        """Joint torques (N m) giving the whole-robot CoM the world acceleration ``a_com``
        (m/s^2) with the foot not accelerating, or None near a kinematic singularity.
        The GRF is then ``m (a_com - a_g)`` by momentum; the torques follow from
        ``M vdot + C - tau_g = B tau + J_foot^T f``."""
        plant, ctx, i = self._plant, self._ctx, self._idx
        q, v = np.zeros(4), np.zeros(4)
        q[i], v[i] = x[:4], x[4:8]
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        rows = [0, 2]  # world x and z
        w, wrt = self._world, JacobianWrtVariable.kV
        Jf = plant.CalcJacobianTranslationalVelocity(ctx, wrt, self._foot, np.zeros(3), w,
                                                     w)[rows]
        bf = plant.CalcBiasTranslationalAcceleration(ctx, wrt, self._foot, np.zeros(3), w,
                                                     w)[rows, 0]
        Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, self._models, wrt, w,
                                                                 w)[rows]
        bc = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, self._models, wrt, w,
                                                                 w)[rows]
        A = np.vstack([Jf, Jc])
        if np.linalg.cond(A) > 1e6:
            return None
        vdot = np.linalg.solve(A, np.concatenate([-bf, a_com - bc]))
        rhs = (plant.CalcMassMatrix(ctx) @ vdot + plant.CalcBiasTerm(ctx)
               - plant.CalcGravityGeneralizedForces(ctx))
        return np.linalg.solve(np.hstack([Jf.T, self._B]), rhs)[2:].copy()


def _friction_clip(u: np.ndarray, n: np.ndarray, mu: float) -> np.ndarray:
    """Projects a GRF into the friction cone (4.20) of normal ``n`` (keeps the normal part)."""
    t = np.array([n[1], -n[0]])
    un, ut = max(float(u @ n), 0.0), float(u @ t)
    ut = float(np.clip(ut, -mu * un, mu * un))
    return un * n + ut * t
