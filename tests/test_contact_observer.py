"""Momentum residual observer core (2.18): closed-form response, detection, n joints, the
knee observer of the four legs, errors."""

import numpy as np
import pytest

from panther_drake.estimation.contact import (
    MomentumObserver,
    detect_contact,
    knee_observer_update,
    observer_step,
    run_observer,
)

KNEES = [2, 5, 8, 11]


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
    assert obs.n == 4 and obs.threshold == (0.3,) * 4
    state = obs.initial_state()
    tau = np.zeros(4)
    # Joint 2 receives an impulse of 0.01 N m s (velocity jump 10 rad/s): r = K I dq.
    state = observer_step(obs, state, np.array([0.0, 0.0, 10.0, 0.0]), tau)
    assert state[8:12] == pytest.approx([0.0, 0.0, 100.0 * 1e-3 * 10.0, 0.0])
    hit = detect_contact(obs, state)
    assert hit.tolist() == [False, False, True, False]


def test_initial_momentum_and_bad_input():
    obs = MomentumObserver.make(1e-3, 20.0, 0.1, 1e-3)
    state = obs.initial_state(np.array([3.0]))  # moving at start, no contact
    state = observer_step(obs, state, np.array([3.0]), np.array([0.0]))
    assert state[2] == 0.0 and not detect_contact(obs, state)[0]
    # Without p_0 the same motion reads as a contact: K I qdot = 0.06 N m.
    state = observer_step(obs, obs.initial_state(), np.array([3.0]), np.array([0.0]))
    assert state[2] == pytest.approx(20.0 * 1e-3 * 3.0)
    with pytest.raises(ValueError, match="gain must be positive"):
        MomentumObserver.make(1e-3, -1.0, 0.1, 1e-3)
    with pytest.raises(ValueError, match="dt must be positive"):
        MomentumObserver.make(1e-3, 1.0, 0.1, 0.0)
    with pytest.raises(ValueError, match="at least one joint"):
        MomentumObserver((), (), (), 1e-3)
    with pytest.raises(ValueError, match="threshold needs 2 entries"):
        MomentumObserver((1e-3, 1e-3), (1.0, 1.0), (0.1,), 1e-3)
    with pytest.raises(ValueError, match=r"qdot \(n,\)"):
        observer_step(obs, state, np.zeros(2), np.zeros(1))


def knee_run(qdot_knees, tau_knees, inertia, gain, threshold, dt=1e-3):
    """The knee observer over sequences of knee rates and torques (K, 4), the other joints
    given unrelated values that it must ignore."""
    rng = np.random.default_rng(0)
    state = np.zeros(13)
    out = []
    for qd, tau_k in zip(qdot_knees, tau_knees, strict=True):
        joints = rng.normal(size=24)
        joints[12 + np.array(KNEES)] = qd
        tau = rng.normal(size=12)
        tau[KNEES] = tau_k
        state, detected, r = knee_observer_update(state, joints, tau, inertia, gain,
                                                  threshold, dt)
        out.append((detected, r))
    return state, out


def test_knee_observer_latches_the_momentum_and_estimates_the_external_torque():
    """Four knees ``I q_ddot = tau + tau_ext`` (exact in discrete time), moving at the first
    sample: the first update latches ``p_0`` (so motion alone is no contact) and counts
    the commanded torque of its step, ``r_0 = -K tau dt``; then the residual is the
    first-order lag ``tau_ext + (r_0 - tau_ext) (1 - K dt)^k``; the other joints are
    ignored; detection where ``|r| > r_th``."""
    dt, inertia = 1e-3, np.array([1.06e-3, 1.0e-3, 1.2e-3, 1.06e-3])
    gain, threshold = np.full(4, 100.0), np.array([0.15, 0.15, 0.15, 0.6])
    tau_ext = np.array([0.3, -0.2, 0.0, 0.5])
    tau_cmd = np.array([0.1, 0.1, -0.4, 0.0])
    steps = 200
    qd = np.empty((steps, 4))
    qd[0] = [1.0, -2.0, 0.5, 0.0]  # moving at the first sample
    for k in range(1, steps):
        qd[k] = qd[k - 1] + (tau_cmd + tau_ext) / inertia * dt
    state, out = knee_run(qd, np.tile(tau_cmd, (steps, 1)), inertia, gain, threshold)
    r = np.array([o[1] for o in out])
    np.testing.assert_allclose(r[0], -gain * tau_cmd * dt, rtol=1e-12)
    # Then r_k - r_{k-1} = K dt (tau_ext - r_{k-1}): r_k = tau_ext + (r_0 - tau_ext) (1 - K dt)^k.
    k = np.arange(steps)[:, None]
    np.testing.assert_allclose(r, tau_ext + (r[0] - tau_ext) * (1 - gain * dt) ** k, atol=1e-9)
    np.testing.assert_allclose(r[-1], tau_ext, atol=2e-3)
    detected = np.array([o[0] for o in out])
    np.testing.assert_array_equal(detected[-1], [1.0, 1.0, 0.0, 0.0])  # 0.5 < 0.6
    np.testing.assert_array_equal(detected, np.abs(r) > threshold)
    assert state[12] == 1.0
    np.testing.assert_allclose(state[:4], inertia * qd[0], rtol=1e-15)


def test_knee_observer_rejects_nan():
    state = np.zeros(13)
    joints = np.zeros(24)
    joints[14] = np.nan
    with pytest.raises(ValueError, match="contact observer: joint_state or joint_torques"):
        knee_observer_update(state, joints, np.zeros(12), np.ones(4), np.ones(4),
                             np.ones(4), 1e-3)
    with pytest.raises(ValueError, match="NaN"):
        knee_observer_update(state, np.zeros(24), np.full(12, np.inf), np.ones(4),
                             np.ones(4), np.ones(4), 1e-3)
