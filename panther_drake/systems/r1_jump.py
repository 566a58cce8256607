"""R1JumpController: a :class:`~panther_drake.planning.plan.JumpPlan` executed on R1's
plant (Section 4.3.4), a thin system around :mod:`panther_drake.control.r1_jump` (the law,
its gains and their reasons)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control.r1_jump import R1JumpControllerConfig, R1JumpLaw
from panther_drake.planning.plan import JumpPlan
from panther_drake.robots.hopper_r1 import HopperR1Params


class R1JumpController(LeafSystem):
    """Input ``state`` (8): R1's ``[x, z, q_hip, q_knee, vx, vz, v_hip, v_knee]``.
    Outputs (from the discrete state, no direct feedthrough) ``joint_torques`` (2, N m),
    ``phase`` (3: index, mode 0 stance / 1 flight, phase start time s) and
    ``touchdown_times`` (one per stance, s; NaN until detected, stance 0 at 0).
    ``normals``/``mus``: per stance, the foothold segment's unit normal and friction
    coefficient.  Discrete state: :meth:`R1JumpLaw.initial_state`'s, updated every
    ``config.dt`` s by :meth:`R1JumpLaw.update`."""

    def __init__(self, plan: JumpPlan, params: HopperR1Params, normals: list[np.ndarray],
                 mus: list[float], config: R1JumpControllerConfig | None = None):
        super().__init__()
        self._law = law = R1JumpLaw.make(plan, params, normals, mus, config)
        n = law.n_stances
        self._state_in = self.DeclareVectorInputPort("state", 8)
        self._x_index = self.DeclareDiscreteState(law.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(law.config.dt, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._x_index)}
        self.DeclareVectorOutputPort("joint_torques", 2, self._output(slice(6, 8)), ticket)
        self.DeclareVectorOutputPort("phase", 3, self._output(slice(0, 3)), ticket)
        self.DeclareVectorOutputPort("touchdown_times", n, self._output(slice(8, 8 + n)),
                                     ticket)

    @property
    def law(self) -> R1JumpLaw:
        return self._law

    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        xs = context.get_discrete_state(self._x_index).get_value()
        discrete.set_value(self._x_index, self._law.update(context.get_time(), xs,
                                                           self._state_in.Eval(context)))

    def _output(self, rows: slice):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._x_index).get_value()[rows])
        return calc
