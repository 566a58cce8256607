"""R2's jump tracking controller as a LeafSystem (the law: :mod:`panther_drake.control.r2_jump`).

Input ``state`` (14): R2's ``[x, z, pitch, q_fh, q_fk, q_bh, q_bk]`` and their rates.
Outputs ``joint_torques`` (4, N m, in :data:`panther_drake.robots.biped_r2.ACTUATED_JOINTS`
order), ``phase`` (3: stance index, mode 0 stance / 1 flight, phase start time s),
``wrench`` (3: the commanded wrench in stance, N and N m) and ``touchdown_times`` (one per
stance, s; NaN until detected, stance 0 at 0).

The discrete state (updated every ``dt``) holds the phase, the last torques and wrench, the
detected touchdown times and the current stance's foothold shift
(:meth:`~panther_drake.control.r2_jump.R2JumpLaw.foothold_shift`); the outputs are
functions of it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control.r2_jump import FLIGHT, STANCE, R2JumpGains, R2JumpLaw
from panther_drake.planning.micp.r2_plan import R2Plan
from panther_drake.planning.terrain import Terrain
from panther_drake.robots.biped_r2 import BipedR2Params


class R2JumpController(LeafSystem):
    """Executes an :class:`~panther_drake.planning.micp.r2_plan.R2Plan` (see the module
    docstring); ``mu``: the terrain's friction coefficient; ``terrain``: for the
    touchdown test (the ground under the feet)."""

    def __init__(self, plan: R2Plan, params: BipedR2Params, mu: float,
                 gains: R2JumpGains | None = None, dt: float = 1e-3,
                 terrain: Terrain | None = None):
        super().__init__()
        if not dt > 0:
            raise ValueError(f"R2JumpController: dt must be positive, got {dt}")
        self._law = R2JumpLaw(plan, params, mu, gains, ground=terrain)
        self._n = n = len(plan.stances)
        self._state_in = self.DeclareVectorInputPort("state", 14)
        # [index, mode, t_start, tau (4), wrench (3), touchdown log (n), foothold shift]
        x0 = np.concatenate([[0.0, STANCE, 0.0], np.zeros(7), np.full(n, np.nan), [0.0]])
        x0[10] = 0.0  # stance 0 starts at t = 0
        self._x = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._x)}
        self.DeclareVectorOutputPort("joint_torques", 4, self._out(3, 7), ticket)
        self.DeclareVectorOutputPort("phase", 3, self._out(0, 3), ticket)
        self.DeclareVectorOutputPort("wrench", 3, self._out(7, 10), ticket)
        self.DeclareVectorOutputPort("touchdown_times", n, self._out(10, 10 + n), ticket)

    @property
    def law(self) -> R2JumpLaw:
        return self._law

    def _out(self, a: int, b: int):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._x).get_value()[a:b])
        return calc

    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        xs = context.get_discrete_state(self._x).get_value().copy()
        t = context.get_time()
        x = self._state_in.Eval(context)
        law = self._law
        j, mode, t_start = int(xs[0]), xs[1], xs[2]
        if mode == STANCE and j < self._n - 1 and t - t_start >= law.plan.stances[j].duration:
            mode, t_start = FLIGHT, t
        elif mode == FLIGHT and law.touchdown(x, j, t - t_start):
            j, mode, t_start = j + 1, STANCE, t
            xs[10 + j] = t
            xs[-1] = law.foothold_shift(x, j)
        if mode == STANCE:
            tau, u = law.stance_torques(x, j, t - t_start, xs[-1])
        else:
            tau, u = law.flight_torques(x, j, t - t_start), np.zeros(3)
        xs[0], xs[1], xs[2] = j, mode, t_start
        xs[3:7], xs[7:10] = tau, u
        discrete.set_value(self._x, xs)
