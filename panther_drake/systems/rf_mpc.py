"""RfMpcController: the RF-MPC of Section 3.2 as a periodic Drake LeafSystem (Fig. 3.7).

The core :class:`panther_drake.control.rf_mpc.RfMpc` does the work; this system
only keeps what changes between MPC steps in its discrete state (the previous solution
``u_op`` of Fig. 3.7, the latched stance forces, the previous plan and the status) and
hands the GaitScheduler's ports to the core as they are: the ``reference`` vector is the
packed layout of :class:`~panther_drake.control.rf_mpc.MpcReference`, which the core
checks (NaN, inf) at every step.
"""


from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.control.qp import QpSolver, make_qp_solver
from panther_drake.control.rf_mpc import MpcReference, RfMpc, RfMpcConfig, reference_size
from panther_drake.dynamics.srb import SrbParams
from panther_drake.robots.quadruped import QuadrupedModel

#: Layout of the ``status`` output port.
STATUS_FIELDS: tuple[str, ...] = ("solve_time", "success", "fallbacks", "iterations",
                                  "solves")
STATUS_SIZE = len(STATUS_FIELDS)

#: f_MPC of Table B.2, Exp. TrotWalk (Hz); Section 3.4.2 gives 160-250 Hz.
F_MPC_TROT_WALK = 250.0


def table_b2_trot_walk(**overrides) -> RfMpcConfig:
    """RF-MPC weights of Table B.2, column Exp. TrotWalk (terminal weights in parenthesis
    there; where none is given the stage weight is used).  ``overrides`` replace fields."""
    cfg = dict(  # Table B.2, Exp. TrotWalk
        q=(1e5, 1e5, 1.5e5, 1e3, 1e3, 150, 2e3, 2e3, 8e2, 60, 40, 10),
        q_terminal=(1e5, 1.5e5, 2.2e5, 1.5e3, 1e3, 150, 2e3, 2e3, 8e2, 100, 45, 10),
        r=(0.1, 0.18, 0.08), horizon=6, gamma=1.0, dt=0.08,
    )
    cfg.update(overrides)
    return RfMpcConfig(**cfg)


#: Table B.2 columns other than Exp. TrotWalk (terminal weights in parenthesis there; where
#: none is given the stage weight is used) and their f_MPC (Hz).
TABLE_B2: dict[str, dict] = {
    "b2-pose": dict(  # Table B.2, Exp. Pose/Balance
        q=(3e5, 5e5, 2e5, 10, 8, 10, 5e2, 2e3, 1e3, 2, 4, 3),
        q_terminal=(1e5, 1e5, 1e5, 30, 30, 30, 5e2, 3e3, 1e3, 2, 4, 3),
        r=(0.1, 0.1, 0.1), horizon=6, gamma=1.0, dt=0.02,
    ),
    "b2-trot-run": dict(  # Table B.2, Exp. TrotRun
        q=(1e5, 1e5, 2e4, 1e3, 1e3, 100, 1e3, 2e3, 8e2, 60, 40, 10),
        q_terminal=(1e5, 1.5e5, 2e4, 1.5e3, 1e3, 100, 2e3, 2e3, 8e2, 100, 45, 10),
        r=(0.1, 0.18, 0.08), horizon=6, gamma=1.0, dt=0.05,
    ),
    "b2-bound": dict(  # Table B.2, Exp. Bound
        q=(2e5, 4e5, 1.5e5, 50, 200, 30, 3e3, 4e3, 1e3, 3, 6, 5),
        q_terminal=(1.2e5, 4e5, 2e5, 50, 150, 30, 1e3, 8e3, 3e3, 2, 2, 8),
        r=(0.1, 0.18, 0.2), horizon=7, gamma=0.8, dt=0.01,
    ),
}
#: f_MPC of Table B.2 per column (Hz).
F_MPC_TABLE_B2 = {"b2-trot-walk": F_MPC_TROT_WALK, "b2-pose": 250.0, "b2-trot-run": 250.0,
                  "b2-bound": 160.0}  # Table B.2


@dataclass
class RfMpcControllerConfig:
    """Settings of :class:`RfMpcController` (plain data).

    Attributes:
        rate: f_MPC (Hz): 250, Table B.2 Exp. TrotWalk (Section 3.4.2: 160-250 Hz).
        table: weights: ``"b2-trot-walk"`` (Table B.2, Exp. TrotWalk), another Table B.2
            column (:data:`TABLE_B2`: ``"b2-pose"``, ``"b2-trot-run"``, ``"b2-bound"``) or a
            Table B.1 column name (``"pose"``, ``"trot"``, ``"bound"``, ``"acro"``).
        mu: friction pyramid coefficient of (3.40): chosen 0.6 (the thesis gives none for
            the experiments; 0.6 is a safe value for rubber on common floors).
        solver: QP back end (:data:`panther_drake.control.qp.QP_SOLVERS`).
        scheme: ``"operating_point"`` (scheme 2, Section 3.3.4) or ``"reference"``.
        dt: prediction step ``T_pred`` (s) replacing the table's; ``None`` keeps it.
    """

    rate: float = F_MPC_TROT_WALK  # Table B.2
    table: str = "b2-trot-walk"
    mu: float = 0.6  # chosen
    solver: str = "daqp"
    scheme: str = "operating_point"
    dt: float | None = None

    def validate(self) -> "RfMpcControllerConfig":
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"RfMpcControllerConfig.rate must be positive (Hz), got {self.rate}")
        self.mpc_config()
        return self

    def mpc_config(self) -> RfMpcConfig:
        """The core's :class:`RfMpcConfig` for these settings."""
        extra = dict(mu=self.mu, solver=self.solver, scheme=self.scheme)
        if self.dt is not None:
            extra["dt"] = self.dt
        if self.table == "b2-trot-walk":
            return table_b2_trot_walk(**extra)
        if self.table in TABLE_B2:
            return RfMpcConfig(**{**TABLE_B2[self.table], **extra})
        from panther_drake.control.rf_mpc import table_b1

        return table_b1(self.table, **extra)


class RfMpcController(LeafSystem):
    """The RF-MPC block of Fig. 3.7, periodic at f_MPC.

    Input ports:
        ``body_state`` (18): estimate ``[p_W, v_W, vec(R_WB) column-major, w_B]``
            (m, m/s, -, rad/s).
        ``contact_schedule`` (4 N): contact flags of step ``k``, row-major ``(N, 4)``.
        ``reference`` (18 (N+1) + 24 N): ``X_d``, ``U_d``, foot positions (W), see
            :mod:`panther_drake.reference.gait_reference`.
    Output ports (from the discrete state: no direct feedthrough):
        ``stance_forces`` (12): the latched GRFs ``u_op`` (N, W), legs FL, FR, HL, HR.
        ``status`` (5): ``[solve_time (s, whole MPC step), success (1/0), fallbacks
            (cumulative count), QP iterations, solves (count)]``.
        ``reference_state`` (18): ``X_d[0]`` of the reference the last update read (the
            SRB state layout of ``body_state``; zeros before the first update).

    Discrete state: ``u_op`` (12), the previous plan ``U`` (12 N) with a valid flag (1),
    the status (5) and the reference state (18).  At each update the QP (3.41) is
    linearized about the estimate and ``u_op`` (scheme 2) and its first force latched.
    A failed QP never raises: the core returns the previous plan shifted (Fig. 3.7),
    counted as a fallback.  Non-finite or malformed inputs keep the previous forces and
    count a fallback too.  Before the first update ``stance_forces`` is the weight
    shared by the four feet.
    """

    def __init__(self, model: QuadrupedModel, config: RfMpcControllerConfig | None = None,
                 solver: QpSolver | None = None,
                 contact_frames: np.ndarray | None = None) -> None:
        """Args:
            model: the robot; its mass and SRB inertia make the MPC's single rigid body.
            config: rate, weights and QP back end (default :class:`RfMpcControllerConfig`).
            solver: a QP back end overriding ``config.solver`` (e.g. for tests).
            contact_frames: (4, 3, 3) the ground's frame under each foot (rows: two
                tangents, the normal) for the friction pyramid (3.39)-(3.40), e.g. a slope;
                default: the flat ground's (world axes).
        """
        super().__init__()
        self._config = (config or RfMpcControllerConfig()).validate()
        self._params = SrbParams.from_model(model)
        mpc_cfg = self._config.mpc_config()
        self._solver = solver or make_qp_solver(mpc_cfg.solver)
        self._mpc = RfMpc(mpc_cfg, self._params, self._solver)
        n = mpc_cfg.horizon
        self._n = n
        self._frames = None if contact_frames is None else np.ascontiguousarray(
            np.broadcast_to(np.asarray(contact_frames, dtype=float).reshape(4, 3, 3),
                            (n, 4, 3, 3)))
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._schedule = self.DeclareVectorInputPort("contact_schedule", 4 * n)
        self._reference = self.DeclareVectorInputPort("reference", reference_size(n))
        weight = np.tile([0.0, 0.0, self._params.mass * self._params.gravity / 4.0], 4)
        self._forces = self.DeclareDiscreteState(weight)
        self._plan = self.DeclareDiscreteState(np.zeros(12 * n + 1))
        self._status = self.DeclareDiscreteState(np.zeros(STATUS_SIZE))
        self._reference_state = self.DeclareDiscreteState(np.zeros(18))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / self._config.rate, 0.0, self._update)
        self.DeclareStateOutputPort("stance_forces", self._forces)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareStateOutputPort("reference_state", self._reference_state)

    @property
    def config(self) -> RfMpcControllerConfig:
        return self._config

    @property
    def mpc(self) -> RfMpc:
        return self._mpc

    @property
    def horizon(self) -> int:
        return self._n

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # discrete_state starts as a copy of the state: what is not set here keeps its value.
        state = context.get_discrete_state()
        status = discrete_state.get_mutable_value(self._status)
        status[4] += 1.0  # solves
        reference = self._reference.Eval(context)
        discrete_state.set_value(self._reference_state, reference[:18])
        plan = state.get_value(self._plan)  # the previous plan U and its valid flag
        try:
            ref = MpcReference.from_vector(reference, self._schedule.Eval(context), self._frames)
            sol = self._mpc.solve(self._body.Eval(context), state.get_value(self._forces), ref,
                                  plan[:-1].reshape(self._n, 12) if plan[-1] >= 0.5 else None)
        except ValueError:  # NaN/inf or malformed inputs: keep the previous forces
            status[0:4] = (0.0, 0.0, status[2] + 1.0, 0.0)
            return
        status[0] = sol.step_time
        status[1] = 1.0 if sol.success else 0.0
        status[2] += 0.0 if sol.success else 1.0
        status[3] = sol.iterations
        discrete_state.set_value(self._forces, sol.u)
        new_plan = discrete_state.get_mutable_value(self._plan)
        new_plan[:-1] = sol.u_plan.reshape(-1)
        new_plan[-1] = 1.0

    def status_dict(self, context: Context) -> dict[str, float]:
        """The ``status`` port of ``context`` as a dict of :data:`STATUS_FIELDS`."""
        port = self.GetOutputPort("status")
        values = port.Eval(context)
        return dict(zip(STATUS_FIELDS, (float(v) for v in values), strict=True))
