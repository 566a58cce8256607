"""WrenchQpController: the QP wrench controller of the squat jump (2.22)-(2.24) as a
periodic LeafSystem, a thin system around :mod:`panther_drake.control.wrench_qp`."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.control.joint import JointControllerConfig
from panther_drake.control.qp import QpProblem, QpSolver, make_qp_solver
from panther_drake.control.wrench_qp import (
    WrenchGainsConfig,
    WrenchQpConfig,
    desired_wrench,
    wrench_qp_problem,
)
from panther_drake.dynamics.centroidal import com_offset, legs_angular_momentum
from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.systems.maneuver import WRENCH_REFERENCE_SIZE

#: Layout of the ``status`` output (that of the RF-MPC's status port).
STATUS_FIELDS: tuple[str, ...] = ("solve_time", "success", "fallbacks", "iterations",
                                  "solves")
STATUS_SIZE = len(STATUS_FIELDS)


def usable_torque(limits: np.ndarray, friction: JointControllerConfig | None) -> np.ndarray:
    """The joint torques (12, N m) a stance leg may ask for: the limits less what the
    joint controller's friction compensation (2.20) adds at full load, ``(limit - c1) /
    (1 + c2)`` (the compensation's largest value there is ``c1 + c2 |tau|``)."""
    limits = np.asarray(limits, dtype=float)
    if friction is None or not friction.compensate_friction:
        return limits.copy()
    return (limits - friction.friction_c1) / (1.0 + abs(friction.friction_c2))


def _hold_gains() -> WrenchGainsConfig:
    return WrenchGainsConfig(kp=[1000.0, 1000.0, 800.0], kd=[40.0, 40.0, 40.0],
                             kr=[30.0, 30.0, 30.0], kw=[1.0, 1.0, 1.0])


def _jump_gains() -> WrenchGainsConfig:
    return WrenchGainsConfig(kp=[300.0, 300.0, 1500.0], kd=[30.0, 30.0, 150.0],
                             kr=[60.0, 60.0, 60.0], kw=[20.0, 20.0, 20.0])


def _landing_gains() -> WrenchGainsConfig:
    return WrenchGainsConfig(kp=[30.0, 30.0, 300.0], kd=[30.0, 30.0, 50.0],
                             kr=[30.0, 30.0, 30.0], kw=[1.5, 1.5, 1.5])


@dataclass
class WrenchQpControllerConfig:
    """Settings of :class:`WrenchQpController`.

    Attributes:
        rate: QP rate (Hz): chosen 1 kHz, the plant's step (Section 2.6.2: 4 kHz on the
            robot; faster than the plant steps would re-solve the same sample).
        qp: weights and bounds of (2.22).
        centroidal: the angular velocity error (2.24) is taken on the centroidal angular
            velocity ``w_B + I^-1 L_legs`` (``I`` the robot's composite inertia, ``L_legs``
            the legs' angular momentum about the CoM from the encoders,
            :func:`~panther_drake.dynamics.centroidal.legs_angular_momentum`) instead of the
            body's: in the push-off the legs swing at up to 30 rad/s and hold three times
            the body's angular momentum, which the GRFs' torque builds unseen by ``w_B``
            and which turns into a 0.45 rad/s pitch of the body once the legs stop in the
            air (measured on Panther's squat jump).  An addition to (2.24), chosen.
        hold, jump, landing: the gains of (2.23) before the jump (holding the crouch),
            in the jumping phase and in the landing phase.  Landing ``kd`` is Section
            2.6.2's ``K_pdot = diag(30, 30, 50)`` N s/m; the rest is chosen (the thesis
            gives no other gain): the jump's stiff ``K_p`` (1500 N/m in z: a 1 cm lag
            costs 15 N against a peak feed-forward of 180 N) keeps the CoM on the
            trajectory, the landing's soft one (300 N/m in z) lets the damping absorb the
            impact ("too high of a proportional gain may destabilize landing").
    """

    rate: float = 1000.0  # chosen
    centroidal: bool = True  # chosen
    qp: WrenchQpConfig = field(default_factory=WrenchQpConfig)
    hold: WrenchGainsConfig = field(default_factory=_hold_gains)  # chosen
    jump: WrenchGainsConfig = field(default_factory=_jump_gains)  # chosen
    landing: WrenchGainsConfig = field(default_factory=_landing_gains)  # Section 2.6.2

    def validate(self) -> "WrenchQpControllerConfig":
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"WrenchQpControllerConfig.rate must be positive, got "
                             f"{self.rate}")
        self.qp.validate()
        for g in (self.hold, self.jump, self.landing):
            g.validate()
        return self


class WrenchQpController(LeafSystem):
    """The GRFs of (2.22) for the wrench of (2.23)-(2.24), periodic at ``config.rate``.

    Input ports:
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``leg_kinematics`` (84): the legs' kinematics (the feet in B, their Jacobians).
        ``joint_state`` (24): encoders ``[q, q_dot]`` (the CoM's shift as the legs fold,
            :func:`~panther_drake.dynamics.centroidal.com_offset`).
        ``contact_state`` (4): legs that may carry force (1) or must not (0).
        ``wrench_reference`` (25): ``[p_d, v_d, vec(R_d), w_d, f_ff, tau_ff, gain set]``
            (:data:`panther_drake.systems.maneuver.WRENCH_REFERENCE_SIZE`; gain set 0, 1,
            2 = hold, jump, landing; -1: no stance forces, the QP is not solved).
    Output ports (from the discrete state, latched at each update):
        ``stance_forces`` (12): the GRFs on the feet (N, W), FL FR HL HR.
        ``status`` (5): ``[solve_time (s), success (1/0), fallbacks (cumulative), QP
            iterations, solves (cumulative)]``, the RF-MPC's layout.
        ``desired_wrench`` (6): ``[f_d (N, W), tau_d (N m, B)]`` of (2.23) at the last
            update.

    A failed QP, or a NaN in an input, keeps the last feasible forces and counts a
    fallback; it never raises.  Before the first update the forces are the weight shared
    by the four feet.
    """

    def __init__(self, model: QuadrupedModel, config: WrenchQpControllerConfig | None = None,
                 friction: JointControllerConfig | None = None,
                 solver: QpSolver | None = None) -> None:
        """Args:
            model: the robot (its weight, its torque limits).
            config: rate, QP, gains.
            friction: the joint controller's friction compensation, which takes its part
                of the torque limits first (:func:`usable_torque`).
            solver: a QP back end overriding ``config.qp.solver``.
        """
        super().__init__()
        self._config = (config or WrenchQpControllerConfig()).validate()
        cfg = self._config
        self._params = cfg.qp.params(usable_torque(model.effort_limit, friction))
        self._gains = (cfg.hold.gains(), cfg.jump.gains(), cfg.landing.gains())
        self._solver = solver or make_qp_solver(cfg.qp.solver)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._kinematics = self.DeclareVectorInputPort("leg_kinematics", KINEMATICS_SIZE)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._contact = self.DeclareVectorInputPort("contact_state", 4)
        self._reference = self.DeclareVectorInputPort("wrench_reference",
                                                      WRENCH_REFERENCE_SIZE)
        weight = np.tile([0.0, 0.0, model.weight / 4.0], 4)
        self._forces = self.DeclareDiscreteState(weight)
        self._status = self.DeclareDiscreteState(np.zeros(STATUS_SIZE))
        self._wrench = self.DeclareDiscreteState(np.zeros(6))
        z = np.zeros
        self._wrench_law = specialize(desired_wrench, z(18), z(3), z(3), np.eye(3), z(3),
                                      z(3), z(3), self._gains[0])
        self._problem_law = specialize(wrench_qp_problem, z(18), z(KINEMATICS_SIZE), z(3),
                                       z(4), z(3), z(3), self._params)
        self._legs, self._mass = model.legs, float(model.mass)
        self._q_nominal = np.asarray(model.nominal_joint_angles, dtype=float).copy()
        self._com_law = specialize(com_offset, self._legs, z(12), z(12), self._mass)
        self._momentum_law = specialize(legs_angular_momentum, self._legs, z(12), z(12),
                                        z(3))
        self._inertia_inv = np.linalg.inv(np.asarray(model.inertia_B, dtype=float))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / cfg.rate, 0.0, self._update)
        self.DeclareStateOutputPort("stance_forces", self._forces)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareStateOutputPort("desired_wrench", self._wrench)

    @property
    def config(self) -> "WrenchQpControllerConfig":
        return self._config

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        status = context.get_discrete_state(self._status).get_value().copy()
        ref = self._reference.Eval(context)
        gain_set = round(ref[24])
        if gain_set < 0:  # no stance forces wanted (flight)
            discrete_state.set_value(self._forces, np.zeros(12))
            status[0:2] = 0.0, 1.0
            discrete_state.set_value(self._status, status)
            return
        status[4] += 1.0
        try:
            x18 = np.array(self._body.Eval(context), dtype=float)
            kinematics = np.array(self._kinematics.Eval(context), dtype=float)
            contact = np.array(self._contact.Eval(context), dtype=float)
            R_d = np.ascontiguousarray(ref[6:15].reshape(3, 3).T)
            joints = np.array(self._joints.Eval(context), dtype=float)
            com_B = self._com_law(self._legs, joints[:12].copy(), self._q_nominal, self._mass)
            if self._config.centroidal:
                L = self._momentum_law(self._legs, joints[:12].copy(), joints[12:].copy(),
                                       com_B)
                x18[15:18] += self._inertia_inv @ L
            f_d, tau_d = self._wrench_law(x18, ref[0:3].copy(), ref[3:6].copy(), R_d,
                                          ref[15:18].copy(), ref[18:21].copy(),
                                          ref[21:24].copy(),
                                          self._gains[min(max(gain_set, 0), 2)])
            H, g, A, lb, ub = self._problem_law(x18, kinematics, com_B, contact, f_d, tau_d,
                                                self._params)
        except ValueError:  # NaN or inf in an input: keep the last forces
            status[0:4] = [0.0, 0.0, status[2] + 1.0, 0.0]
            discrete_state.set_value(self._status, status)
            return
        res = self._solver.solve(QpProblem(H, g, A, lb, ub))
        discrete_state.set_value(self._wrench, np.r_[f_d, tau_d])
        status[0], status[3] = res.solve_time, float(res.iterations)
        if res.success:
            status[1] = 1.0
            discrete_state.set_value(self._forces, res.z)
        else:
            status[1] = 0.0
            status[2] += 1.0
        discrete_state.set_value(self._status, status)
