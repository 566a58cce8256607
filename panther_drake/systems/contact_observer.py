"""ContactObserver: the knee momentum residual (2.18) and its threshold ``r_th``, a thin
system around :mod:`panther_drake.estimation.contact`."""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from panther_drake.estimation.contact import MomentumObserver, update_knee_observer
from panther_drake.jit import specialize
from panther_drake.robots.quadruped import QuadrupedModel


@dataclass
class MomentumObserverConfig:
    """Gains of (2.18) for the knees.  The thesis gives no values.

    Attributes:
        k_i: diagonal of ``K_I`` (1/s): chosen 100 (a 10 ms time constant: fast against the
            0.1-0.3 s stance times of Table B.2, slow enough to reject encoder noise).
        threshold: ``r_th`` (N m): chosen 0.15, a third of the knee torque that one leg's
            share of Panther's weight needs at the nominal stance, and above the residual
            a leg swinging in the air produces (the residual also sees the shank's inertia
            and the hip-knee coupling, which the knee-only model of (2.18) leaves out).
    The knee inertia ``I^kn`` is the robot's reflected knee rotor inertia (Table 2.2's
    ``J_out`` for Panther), from the robot model.
    """

    k_i: float = 100.0  # chosen
    threshold: float = 0.15  # chosen

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "MomentumObserverConfig":
        for name in ("k_i", "threshold"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"MomentumObserverConfig.{name} must be positive, got {value}")
        return self

    def observer(self, knee_inertia: np.ndarray, dt: float) -> MomentumObserver:
        """The core observer of the four knees (inertias ``knee_inertia``, kg m^2) at the
        sample period ``dt`` (s)."""
        return MomentumObserver.make(list(knee_inertia), self.k_i, self.threshold, dt)


class ContactObserver(LeafSystem):
    """Proprioceptive contact detection from the knee joints (Section 2.4.3).

    Input ports:
        ``joint_state`` (24): encoders ``[q, q_dot]`` (rad, rad/s).
        ``joint_torques`` (12): the commanded joint torques (N m).
    Output ports (from the state, no direct feedthrough):
        ``contact_detected`` (4): 1 where ``|r_i| > r_th``.
        ``residual`` (4): ``r`` (N m), an estimate of the external knee torques.

    Discrete state: the core's ``[p_0 (4), sum of (2.18) (4), r (4)]`` and an initialized
    flag (13; ``p_0`` is latched at the first update), and the two outputs (4 each).
    Periodic update at ``rate`` (Hz, default 1 kHz).
    """

    def __init__(self, model: QuadrupedModel, config: MomentumObserverConfig | None = None,
                 rate: float = 1000.0):
        super().__init__()
        self._config = (config or MomentumObserverConfig()).validate()
        if not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"ContactObserver: rate must be positive, got {rate}")
        self._observer = self._config.observer(model.knee_rotor_inertia, 1.0 / rate)
        self._inertia = np.asarray(self._observer.inertia, dtype=float)
        self._gain = np.asarray(self._observer.gain, dtype=float)
        self._threshold = np.asarray(self._observer.threshold, dtype=float)
        self._joints = self.DeclareVectorInputPort("joint_state", 24)
        self._tau = self.DeclareVectorInputPort("joint_torques", 12)
        self._state = self.DeclareDiscreteState(13)
        self._detected = self.DeclareDiscreteState(4)
        self._residual = self.DeclareDiscreteState(4)
        self._law = specialize(update_knee_observer, np.zeros(13), np.zeros(24), np.zeros(12),
                               self._inertia, self._gain, self._threshold, self._observer.dt,
                               np.zeros(4), np.zeros(4))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, 0.0, self._update)
        self.DeclareStateOutputPort("contact_detected", self._detected)
        self.DeclareStateOutputPort("residual", self._residual)

    @property
    def config(self) -> "MomentumObserverConfig":
        return self._config

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # Drake hands the update the current discrete state to overwrite: the law updates
        # the core in place and writes the two outputs' groups.
        self._law(discrete_state.get_mutable_value(self._state), self._joints.Eval(context),
                  self._tau.Eval(context), self._inertia, self._gain, self._threshold,
                  self._observer.dt, discrete_state.get_mutable_value(self._detected),
                  discrete_state.get_mutable_value(self._residual))
