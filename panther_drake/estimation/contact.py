"""Momentum-residual contact observer (2.18), generic over n joints (Section 2.4.3).

The residual of the thesis (2.18) for joints with diagonal inertia ``I`` (kg m^2)::

    r_k = K_I [ I qdot_k - p_0 - sum_{i=1}^{k} (tau_i + r_{i-1}) dt ],   r_0 = 0

with ``qdot`` the joint velocities (rad/s), ``tau`` the commanded joint torques (N m),
``K_I`` a diagonal gain (1/s) and ``dt`` the sample period (s).  It is a first-order
estimate (time constant ``1 / K_I``) of the external joint torque (N m) that the commanded
torque does not explain.  ``p_0 = I qdot_0`` is the momentum at the start (the thesis
starts at rest, ``p_0 = 0``).  Contact is declared on a joint when ``|r| > r_th``.

For Panther the thesis uses the four knees (``n = 4``); for R1 its one knee.  The core is
pure: :func:`observer_step` maps ``(state, qdot, tau)`` to the new state, so a
``LeafSystem`` can keep the state in its discrete state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panther_drake.jit import all_finite, njit


@dataclass(frozen=True)
class MomentumObserver:
    """Constants of (2.18) for ``n`` joints.

    Attributes:
        inertia: ``I^kn`` diagonal, one entry per joint (kg m^2).
        gain: ``K_I`` diagonal (1/s).
        threshold: ``r_th`` (N m), scalar or per joint.
        dt: sample period (s).
    """

    inertia: tuple[float, ...]
    gain: tuple[float, ...]
    threshold: tuple[float, ...]
    dt: float

    def __post_init__(self) -> None:
        n = len(self.inertia)
        if n == 0:
            raise ValueError("MomentumObserver needs at least one joint")
        for name in ("gain", "threshold"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"MomentumObserver.{name} needs {n} entries, got "
                                 f"{len(getattr(self, name))}")
        arrays = {"inertia": self.inertia, "gain": self.gain, "threshold": self.threshold}
        for name, v in arrays.items():
            a = np.asarray(v, dtype=float)
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ValueError(f"MomentumObserver.{name} must be positive, got {v}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"MomentumObserver.dt must be positive (s), got {self.dt}")
        # The constants as arrays, once (observer_step runs at 1 kHz).
        object.__setattr__(self, "_inertia_a", np.asarray(self.inertia, dtype=float))
        object.__setattr__(self, "_gain_a", np.asarray(self.gain, dtype=float))

    @classmethod
    def make(cls, inertia, gain, threshold, dt: float) -> MomentumObserver:
        """Broadcasts scalar ``gain``/``threshold`` to the joints of ``inertia``."""
        inertia = tuple(float(x) for x in np.atleast_1d(inertia))
        n = len(inertia)
        return cls(inertia, tuple(np.broadcast_to(np.asarray(gain, float), (n,)).tolist()),
                   tuple(np.broadcast_to(np.asarray(threshold, float), (n,)).tolist()),
                   float(dt))

    @property
    def n(self) -> int:
        return len(self.inertia)

    def initial_state(self, qdot0: np.ndarray | None = None) -> np.ndarray:
        """State ``[p_0 (n), integral (n), r (n)]`` (N m s, N m s, N m); ``r_0 = 0``."""
        p0 = np.zeros(self.n) if qdot0 is None else np.asarray(self.inertia) * np.asarray(
            qdot0, dtype=float).reshape(self.n)
        return np.concatenate([p0, np.zeros(self.n), np.zeros(self.n)])


def observer_step(obs: MomentumObserver, state: np.ndarray, qdot: np.ndarray,
                  tau: np.ndarray) -> np.ndarray:
    """One step of (2.18): returns the new state ``[p_0, sum (tau_i + r_{i-1}) dt, r_k]``.

    ``qdot`` (rad/s) and ``tau`` (N m, commanded, the one applied during the last step)
    have one entry per joint.
    """
    n = len(obs.inertia)
    state = np.asarray(state, dtype=float)
    qdot = np.asarray(qdot, dtype=float).reshape(-1)
    tau = np.asarray(tau, dtype=float).reshape(-1)
    if state.shape != (3 * n,) or qdot.shape != (n,) or tau.shape != (n,):
        raise ValueError(f"observer_step: state (3n,), qdot (n,), tau (n,) with n = {n}; "
                         f"got {state.shape}, {qdot.shape}, {tau.shape}")
    return residual_update(state, qdot, tau, obs._inertia_a, obs._gain_a, obs.dt)


@njit
def residual_update(state: np.ndarray, qdot: np.ndarray, tau: np.ndarray,
                    inertia: np.ndarray, gain: np.ndarray, dt: float) -> np.ndarray:
    """(2.18) on arrays (no checks): the state after one step, see :func:`observer_step`."""
    n = inertia.shape[0]
    out = np.empty(3 * n)
    p0, integral, r_prev = state[:n], state[n:2 * n], state[2 * n:]
    out[:n] = p0
    out[n:2 * n] = integral + (tau + r_prev) * dt
    out[2 * n:] = gain * (inertia * qdot - p0 - out[n:2 * n])  # (2.18)
    return out


@njit
def update_knee_observer(state: np.ndarray, joints: np.ndarray, tau: np.ndarray,
                         inertia: np.ndarray, gain: np.ndarray, threshold: np.ndarray,
                         dt: float, detected: np.ndarray, r: np.ndarray) -> None:
    """One step of (2.18) on the four knees (joint indices 2, 5, 8, 11 of the 12), in
    place: ``state`` becomes ``state'``; ``detected`` (4) gets the contact flags, ``r`` (4)
    the residual.

    ``state`` is ``[p_0 (4), integral (4), r (4), initialized]`` (13): ``p_0`` latches the
    knees' momentum at the first step; ``joints`` the encoders ``[q, q_dot]`` (24); ``tau``
    the commanded torques (12).  Contact where ``|r| > threshold``.
    """
    if not (all_finite(joints) and all_finite(tau)):
        raise ValueError("contact observer: joint_state or joint_torques contain NaN/inf")
    qdot = joints[14:24:3]  # the knees' rates and torques
    tau_knee = tau[2:12:3]
    if state[12] < 0.5:
        state[:12] = 0.0
        state[:4] = inertia * qdot
    state[:12] = residual_update(state[:12], qdot, tau_knee, inertia, gain, dt)
    state[12] = 1.0
    r[:] = state[8:12]
    detected[:] = np.where(np.abs(r) > threshold, 1.0, 0.0)


@njit
def knee_observer_update(state: np.ndarray, joints: np.ndarray, tau: np.ndarray,
                         inertia: np.ndarray, gain: np.ndarray, threshold: np.ndarray,
                         dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`update_knee_observer` on a copy of ``state``: ``(state', contact_detected,
    residual)``."""
    out, detected, r = state.copy(), np.empty(4), np.empty(4)
    update_knee_observer(out, joints, tau, inertia, gain, threshold, dt, detected, r)
    return out, detected, r


def residual(state: np.ndarray, n: int) -> np.ndarray:
    """The residual ``r_k`` (N m) stored in an observer state."""
    return np.asarray(state, dtype=float)[2 * n:3 * n]


def detect_contact(obs: MomentumObserver, state: np.ndarray) -> np.ndarray:
    """Per joint: ``|r_k| > r_th`` (the contact test of Section 2.4.3)."""
    return np.abs(residual(state, obs.n)) > np.asarray(obs.threshold)


def run_observer(obs: MomentumObserver, qdot: np.ndarray, tau: np.ndarray,
                 qdot0: np.ndarray | None = None) -> np.ndarray:
    """Residuals (K, n) over sequences ``qdot`` (K, n) and ``tau`` (K, n)."""
    qdot = np.asarray(qdot, dtype=float).reshape(len(qdot), -1)
    tau = np.asarray(tau, dtype=float).reshape(len(tau), -1)
    state = obs.initial_state(qdot0)
    out = np.zeros_like(qdot)
    for k in range(len(qdot)):
        state = observer_step(obs, state, qdot[k], tau[k])
        out[k] = residual(state, obs.n)
    return out
