"""The ContactObserver system around the momentum residual (2.18): its maths on the knees,
ports, and touchdowns of a swinging leg on the ground driving the event-based FSM."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from test_swing import build_hanging_leg

from panther_drake.control import gait_fsm
from panther_drake.estimation.contact import observer_step, residual
from panther_drake.robots.actuator import J_OUT
from panther_drake.systems.contact_observer import KNEES, ContactObserver, MomentumObserverConfig

DT = 1e-3


def simulate_knee(tau_ext, tau_cmd, k_i=100.0, inertia=J_OUT["knee"], steps=200):
    """Four free knees ``I q_ddot = tau + tau_ext`` (explicit Euler) observed by (2.18)
    with the configuration's core observer."""
    obs = MomentumObserverConfig(k_i=k_i, inertia=inertia).observer(DT)
    qdot = np.zeros(4)
    state = obs.initial_state()
    rs = []
    for _ in range(steps):
        qdot = qdot + (tau_cmd + tau_ext) / inertia * DT
        state = observer_step(obs, state, qdot, tau_cmd)
        rs.append(residual(state, 4))
    return np.array(rs)


def test_residual_is_a_first_order_estimate_of_the_external_torque():
    tau_ext = np.array([0.3, -0.2, 0.0, 0.5])
    tau_cmd = np.array([0.1, 0.1, -0.4, 0.0])
    rs = simulate_knee(tau_ext, tau_cmd)
    # Closed form of the discrete observer: r_k = tau_ext (1 - (1 - K dt)^k).
    k = np.arange(1, 201)[:, None]
    assert rs == pytest.approx(tau_ext * (1 - (1 - 100 * DT) ** k), abs=1e-9)
    assert rs[-1] == pytest.approx(tau_ext, abs=1e-4)
    # The commanded torque alone (no contact) leaves no residual.
    assert np.abs(simulate_knee(np.zeros(4), tau_cmd)).max() < 1e-9


def test_config():
    cfg = MomentumObserverConfig()
    assert cfg.inertia == J_OUT["knee"] == 1.06e-3  # Table 2.2
    assert cfg.observer(DT).inertia == (1.06e-3,) * 4
    with pytest.raises(ValueError, match="threshold"):
        MomentumObserverConfig(threshold=0.0)
    with pytest.raises(ValueError, match="rate"):
        ContactObserver(rate=0.0)


def test_system_ports_and_update():
    obs = ContactObserver(MomentumObserverConfig(k_i=50.0, threshold=0.1))
    assert [obs.get_input_port(i).get_name() for i in range(2)] == ["joint_state",
                                                                    "joint_torques"]
    assert obs.GetOutputPort("contact_detected").size() == 4
    sim = Simulator(obs)
    ctx = sim.get_mutable_context()
    joints = np.zeros(24)
    joints[12 + KNEES] = [1.0, 2.0, 0.0, -1.0]
    obs.GetInputPort("joint_state").FixValue(ctx, joints)
    tau = np.zeros(12)
    tau[KNEES] = [0.0, 0.0, 0.5, 0.0]
    obs.GetInputPort("joint_torques").FixValue(ctx, tau)
    sim.AdvanceTo(0.5 * DT)  # the update at t = 0
    # First update: p_0 = I q_dot (the knees were moving), so r = -K tau dt.
    r = obs.GetOutputPort("residual").Eval(ctx)
    assert r == pytest.approx(-50.0 * np.array([0.0, 0.0, 0.5, 0.0]) * DT)
    # A constant knee rate against a constant commanded torque: the ground holds the
    # knee, r -> -tau, detected above the threshold.
    sim.AdvanceTo(0.3)
    assert obs.GetOutputPort("residual").Eval(ctx)[2] == pytest.approx(-0.5, abs=1e-5)
    assert np.array_equal(obs.GetOutputPort("contact_detected").Eval(ctx), [0, 0, 1, 0])


def touchdown_phases(base_height, duration):
    gait = gait_fsm.bound(t_stance=0.1, t_swing=0.2, event_based=True)
    sim, _, (_, _, contact, _, phase) = build_hanging_leg(base_height, gait, events=True)
    sim.AdvanceTo(duration)
    ctx = sim.get_context()
    c = contact.FindLog(ctx).data().T
    s = phase.FindLog(ctx).data().T[:, 4:8]
    return [s[k - 1, i] for k in range(1, len(c)) for i in range(4)
            if c[k - 1, i] < 0.5 and c[k, i] > 0.5]


def test_touchdowns_come_from_the_observer():
    """Closed loop, base held at the nominal height: swinging feet come back to the ground
    at s = 1 and, pressing on it during the late-touchdown extension, are detected within
    a few milliseconds; with the base 0.4 m up nothing is detected and every swing runs to
    the late_touchdown_phase limit of 1.5."""
    on_ground = touchdown_phases(0.2, 0.33)  # hind legs land at ~0.16 s, front at ~0.31 s
    assert len(on_ground) == 4
    assert all(1.0 < s < 1.1 for s in on_ground), on_ground
    in_air = touchdown_phases(0.4, 0.26)  # hind legs: swing from 0.05 s in, to s = 1.5
    assert len(in_air) >= 2
    assert all(s == pytest.approx(1.5, abs=6e-3) for s in in_air), in_air
