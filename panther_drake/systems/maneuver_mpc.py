"""The MPCs of the maneuvers on the full plant: the RF-MPC's settings with Table B.2's Exp.
Backflip column and an absolute normal-force bound (:class:`ManeuverMpcConfig`), and the
Euler-angle MPC as the same periodic system (:class:`EaMpcController`), for the comparison
of Sections 3.3.3 and 3.5.4."""

from dataclasses import dataclass

import numpy as np

from panther_drake.control.ea_mpc import EaMpc
from panther_drake.control.qp import QpSolver
from panther_drake.control.rf_mpc import RfMpcConfig
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.systems.rf_mpc import RfMpcController, RfMpcControllerConfig

#: Table B.2, Exp. Backflip: stage and terminal (in parenthesis there) weights in the
#: order of (3.29), force weights, horizon, decay and prediction step; f_MPC 200 Hz.
TABLE_B2_BACKFLIP = dict(
    q=(1e5, 1e5, 1.5e5, 1e3, 1e3, 150, 4e3, 0.0, 8e2, 60, 0.0, 10),
    q_terminal=(1e5, 2e5, 2.2e5, 1.5e3, 1e3, 150, 6e3, 10, 8e2, 100, 1, 10),
    r=(0.1, 0.12, 0.1), horizon=6, gamma=0.8, dt=0.02,
)
F_MPC_BACKFLIP = 200.0  # Table B.2, Exp. Backflip


@dataclass
class ManeuverMpcConfig(RfMpcControllerConfig):
    """:class:`~panther_drake.systems.rf_mpc.RfMpcControllerConfig` with the tables of the
    maneuvers.

    Attributes:
        table: also ``"b2-backflip"`` (Table B.2, Exp. Backflip, :data:`TABLE_B2_BACKFLIP`).
        fz_max: an absolute bound of each stance foot's normal force (N) replacing the
            core's ``3 M g / n_stance`` (3.40) (chosen per maneuver: the four-foot push of
            the tumble asks 43 N a foot, above the 40 N that factor gives); ``None`` keeps
            the factor.
    """

    rate: float = F_MPC_BACKFLIP  # Table B.2, Exp. Backflip
    table: str = "b2-backflip"
    fz_max: float | None = None

    def mpc_config(self) -> RfMpcConfig:
        """The core's :class:`RfMpcConfig`."""
        extra = dict(mu=self.mu, solver=self.solver, scheme=self.scheme)
        if self.dt is not None:
            extra["dt"] = self.dt
        if self.fz_max is not None:
            extra["fz_max"] = float(self.fz_max)
        if self.table == "b2-backflip":
            return RfMpcConfig(**{**TABLE_B2_BACKFLIP, **extra})
        base = RfMpcControllerConfig(rate=self.rate, table=self.table, mu=self.mu,
                                     solver=self.solver, scheme=self.scheme, dt=self.dt)
        cfg = base.mpc_config()
        if self.fz_max is None:
            return cfg
        from dataclasses import replace

        return replace(cfg, fz_max=float(self.fz_max))


class EaMpcController(RfMpcController):
    """The Euler-angle MPC (:class:`~panther_drake.control.ea_mpc.EaMpc`: Z-Y-X angles and
    world angular velocity as its orientation state, the same cost, constraints and QP) as
    the RF-MPC's system: the same ports, state, rate and fallbacks (a failed model at the
    Euler singularity falls back on the previous plan, as a failed QP does)."""

    def __init__(self, model: QuadrupedModel, config: RfMpcControllerConfig | None = None,
                 solver: QpSolver | None = None,
                 contact_frames: np.ndarray | None = None) -> None:
        super().__init__(model, config, solver, contact_frames)
        self._mpc = EaMpc(self.config.mpc_config(), self._params, self._solver)

    @property
    def mpc(self) -> EaMpc:
        return self._mpc

