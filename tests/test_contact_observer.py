"""Momentum residual observer core (2.18): closed-form response, detection, n joints, errors."""

import numpy as np
import pytest

from panther_drake.estimation.contact import (
    MomentumObserver,
    detect_contact,
    observer_step,
    run_observer,
)


def _simulate_joint(inertia, tau_cmd, tau_ext, dt, steps):
    """Exact double-integrator joint: I qddot = tau_cmd + tau_ext, velocities sampled."""
    v = np.zeros(np.size(inertia))
    qd = []
    for k in range(steps):
        v = v + (tau_cmd[k] + tau_ext[k]) / inertia * dt
        qd.append(v.copy())
    return np.array(qd)


def test_residual_tracks_external_torque_first_order():
    dt, K, I = 1e-3, 50.0, 1.2e-3
    steps = 400
    tau_cmd = np.full((steps, 1), 0.2)
    tau_ext = np.zeros((steps, 1))
    tau_ext[100:] = 0.5  # a contact torque from step 100 on
    qd = _simulate_joint(np.array([I]), tau_cmd, tau_ext, dt, steps)
    obs = MomentumObserver.make(I, K, 0.1, dt)
    r = run_observer(obs, qd, tau_cmd)[:, 0]
    assert np.max(np.abs(r[:100])) < 1e-9  # commanded torque fully explained
    # Discrete first-order lag: r_k = (1 - (1 - K dt)^(k - 99)) * 0.5 after the step.
    k = np.arange(100, steps)
    expected = 0.5 * (1.0 - (1.0 - K * dt) ** (k - 99))
    np.testing.assert_allclose(r[100:], expected, atol=1e-9)


def test_detection_after_impact_and_generic_n():
    dt = 1e-3
    obs = MomentumObserver.make([1e-3, 2e-3, 1e-3, 1e-3], [100.0] * 4, 0.3, dt)
    state = obs.initial_state()
    tau = np.zeros(4)
    # Joint 2 receives an impulse of 0.01 N m s (velocity jump 10 rad/s).
    state = observer_step(obs, state, np.array([0.0, 0.0, 10.0, 0.0]), tau)
    hit = detect_contact(obs, state)
    assert hit.tolist() == [False, False, True, False]


def test_initial_momentum_and_bad_input():
    obs = MomentumObserver.make(1e-3, 20.0, 0.1, 1e-3)
    state = obs.initial_state(np.array([3.0]))  # moving at start, no contact
    state = observer_step(obs, state, np.array([3.0]), np.array([0.0]))
    assert not detect_contact(obs, state)[0]
    with pytest.raises(ValueError):
        MomentumObserver.make(1e-3, -1.0, 0.1, 1e-3)
    with pytest.raises(ValueError):
        observer_step(obs, state, np.zeros(2), np.zeros(1))
