"""ModelErrorIntegral: the integral action of :mod:`panther_drake.control.model_error`
between the gait scheduler's ``reference`` and the MPC's (a thin system)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.control.model_error import (
    INTEGRAL_SIZE,
    ModelErrorIntegralConfig,
    integral_update,
    shifted_reference,
)
from panther_drake.jit import specialize
from panther_drake.reference.gait_reference import reference_size


class ModelErrorIntegral(LeafSystem):
    """Integrates the height, roll and pitch errors and shifts the reference by them.

    Input ports:
        ``reference`` (18 (N+1) + 24 N): the gait scheduler's reference.
        ``body_state`` (18): the estimate ``[p_W, v_W, vec(R_WB), w_B]``.
        ``contact_schedule`` (4 N): the scheduler's contact flags (row 0: now).
    Output port:
        ``reference``: the same layout, ``X_d``'s height and attitude shifted by the
            integral (direct feedthrough from ``reference``).

    Discrete state: the integral ``[I_z (m), I_roll, I_pitch (rad)]``, periodic update
    at ``config.rate``.
    """

    def __init__(self, horizon: int, config: ModelErrorIntegralConfig | None = None):
        super().__init__()
        self._config = (config or ModelErrorIntegralConfig(enabled=True)).validate()
        self._n = int(horizon)
        size = reference_size(self._n)
        self._params = self._config.params()
        self._dt = 1.0 / float(self._config.rate)
        self._reference = self.DeclareVectorInputPort("reference", size)
        self._body = self.DeclareVectorInputPort("body_state", 18)
        self._schedule = self.DeclareVectorInputPort("contact_schedule", 4 * self._n)
        self._integral = self.DeclareDiscreteState(INTEGRAL_SIZE)
        self._update_law = specialize(integral_update, np.zeros(INTEGRAL_SIZE),
                                      np.zeros(size), np.zeros(18), np.zeros(4 * self._n),
                                      self._params, self._dt)
        self._shift_law = specialize(shifted_reference, np.zeros(size),
                                     np.zeros(INTEGRAL_SIZE), self._n, np.zeros(size))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "reference", size, self._calc,
            prerequisites_of_calc={self.input_port_ticket(self._reference.get_index()),
                                   self.discrete_state_ticket(self._integral)})

    @property
    def config(self) -> ModelErrorIntegralConfig:
        return self._config

    def _update(self, context: Context, state: DiscreteValues) -> None:
        self._update_law(state.get_mutable_value(self._integral),
                         self._reference.Eval(context), self._body.Eval(context),
                         self._schedule.Eval(context), self._params, self._dt)

    def _calc(self, context: Context, output: BasicVector) -> None:
        self._shift_law(self._reference.Eval(context),
                        context.get_discrete_state(self._integral).get_value(), self._n,
                        output.get_mutable_value())
