"""ContactObserver: the knee momentum residual (2.18) and its threshold r_th, a thin
system around :mod:`panther_drake.estimation.contact`."""


from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.estimation.contact import MomentumObserver, observer_step, residual
from panther_drake.robots.actuator import J_OUT

#: Indices of the knee joints in the 12 joints (leg-major, ABAD/HIP/KNEE).
KNEES = np.array([2, 5, 8, 11])


@dataclass
class MomentumObserverConfig:
    """Gains of (2.18) for Panther's knees.  The thesis gives no values.

    Attributes:
        k_i: diagonal of ``K_I`` (1/s): chosen 100 (a 10 ms time constant: fast against the
            0.1-0.3 s stance times of Table B.2, slow enough to reject encoder noise).
        threshold: ``r_th`` (N m): chosen 0.15, a third of the ~0.5 N m knee torque that
            one leg's share of the weight needs at the nominal stance, and about twice
            the largest residual a leg swinging in the air produces (0.11 N m measured in
            ``tests/test_swing.py``: the residual also sees the shank's inertia and the
            hip-knee coupling, which the knee-only model of (2.18) leaves out).
        inertia: ``I^kn`` (kg m^2): Table 2.2 ``J_out`` of the knee, 1.06e-3.
    """

    k_i: float = 100.0  # chosen
    threshold: float = 0.15  # chosen
    inertia: float = J_OUT["knee"]  # Table 2.2

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "MomentumObserverConfig":
        for name in ("k_i", "threshold", "inertia"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"MomentumObserverConfig.{name} must be positive, got {value}")
        return self

    def observer(self, dt: float) -> MomentumObserver:
        """The core observer of the four knees at sample period ``dt`` (s)."""
        return MomentumObserver.make([self.inertia] * 4, self.k_i, self.threshold, dt)


class ContactObserver(LeafSystem):
    """Proprioceptive contact detection from the knee joints (Section 2.4.3).

    Input ports:
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
        ``joint_torques`` (12): the commanded joint torques (N m).
    Output ports (from the state, no direct feedthrough):
        ``contact_detected`` (4): 1 where ``|r_i| > r_th``.
        ``residual`` (4): ``r`` (N m), an estimate of the external knee torques.

    Discrete state: the core's ``[p_0 (4), sum of (2.18) (4), r (4)]`` and an
    initialized flag (13; ``p_0`` is latched at the first update), and the two outputs
    (4 each).  Periodic update at ``rate`` (Hz, default 1 kHz).
    """

    def __init__(self, config: MomentumObserverConfig | None = None, rate: float = 1000.0):
        super().__init__()
        self._config = (config or MomentumObserverConfig()).validate()
        if not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"ContactObserver: rate must be positive, got {rate}")
        self._observer = self._config.observer(1.0 / rate)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._tau = self.DeclareVectorInputPort("joint_torques", 12)
        self._state = self.DeclareDiscreteState(13)
        # The outputs are kept in groups of their own and published by state output
        # ports (no Python callback per step).
        self._detected = self.DeclareDiscreteState(4)
        self._residual_group = self.DeclareDiscreteState(4)
        self._threshold = np.asarray(self._observer.threshold, dtype=float)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, 0.0, self._update)
        self.DeclareStateOutputPort("contact_detected", self._detected)
        self.DeclareStateOutputPort("residual", self._residual_group)

    @property
    def config(self) -> "MomentumObserverConfig":
        return self._config

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._state).get_value()
        joints = self._joints.Eval(context)
        tau = self._tau.Eval(context)
        if not (np.isfinite(joints).all() and np.isfinite(tau).all()):
            raise ValueError("ContactObserver: joint_state or joint_torques contain NaN/inf")
        qdot = joints[12 + KNEES]
        core = x[:12] if x[12] > 0.5 else self._observer.initial_state(qdot)
        core = observer_step(self._observer, core, qdot, tau[KNEES])
        r = residual(core, 4)
        discrete_state.set_value(self._state, np.concatenate([core, [1.0]]))
        discrete_state.set_value(self._detected,
                                 (np.abs(r) > self._threshold).astype(float))
        discrete_state.set_value(self._residual_group, r)
