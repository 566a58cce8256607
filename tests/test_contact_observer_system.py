"""The ContactObserver system around the momentum residual (2.18): its maths on the knees,
ports, and touchdowns of swinging legs on the ground driving the event-based FSM."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from test_swing import build_hanging_leg

from panther_drake.control import gait
from panther_drake.robots.loading import panther_model
from panther_drake.systems.contact_observer import ContactObserver, MomentumObserverConfig

DT = 1e-3
MODEL = panther_model()
KNEES = [2, 5, 8, 11]


def test_config():
    cfg = MomentumObserverConfig()
    obs = cfg.observer(MODEL.knee_rotor_inertia, DT)
    assert obs.inertia == pytest.approx((1.06e-3,) * 4, rel=1e-3)  # Table 2.2, J_out K
    assert obs.gain == (100.0,) * 4 and obs.threshold == (0.15,) * 4 and obs.dt == DT
    for kwargs, message in (({"threshold": 0.0}, "threshold"), ({"k_i": -1.0}, "k_i"),
                            ({"k_i": np.nan}, "k_i")):
        with pytest.raises(ValueError, match=message):
            MomentumObserverConfig(**kwargs)
    with pytest.raises(ValueError, match="rate must be positive"):
        ContactObserver(MODEL, rate=0.0)


def test_ports_and_no_direct_feedthrough():
    obs = ContactObserver(MODEL)
    sizes = {obs.get_input_port(i).get_name(): obs.get_input_port(i).size()
             for i in range(obs.num_input_ports())}
    assert sizes == {"joint_state": 24, "joint_torques": 12}
    outs = {obs.get_output_port(i).get_name(): obs.get_output_port(i).size()
            for i in range(obs.num_output_ports())}
    assert outs == {"contact_detected": 4, "residual": 4}
    for i in range(obs.num_input_ports()):
        for j in range(obs.num_output_ports()):
            assert not obs.HasDirectFeedthrough(i, j)


@pytest.mark.parametrize("rate", [1000.0, 500.0])
def test_system_update_on_fixed_inputs(rate):
    """Knees moving at constant rates against constant commanded torques: the first update
    latches p_0 = I q_dot (r = -K tau dt), then the ground "holds" the knee and
    r -> -tau at the rate K (r_k = -tau (1 - (1 - K dt)^(k+1))), detected above the
    threshold, at the observer's rate (dt = 1 / rate); the hips and ABADs are not
    watched."""
    dt = 1.0 / rate
    obs = ContactObserver(MODEL, MomentumObserverConfig(k_i=50.0, threshold=0.1), rate=rate)
    sim = Simulator(obs)
    ctx = sim.get_mutable_context()
    joints = np.zeros(24)
    joints[12 + np.array(KNEES)] = [1.0, 2.0, 0.0, -1.0]
    joints[12:14] = [5.0, -3.0]  # a moving ABAD and hip
    obs.GetInputPort("joint_state").FixValue(ctx, joints)
    tau = np.zeros(12)
    tau[KNEES] = [0.0, 0.0, 0.5, -0.05]
    tau[0] = 2.0
    obs.GetInputPort("joint_torques").FixValue(ctx, tau)
    sim.AdvanceTo(0.5 * dt)  # the update at t = 0
    r = obs.GetOutputPort("residual").Eval(ctx)
    np.testing.assert_allclose(r, -50.0 * tau[KNEES] * dt, rtol=1e-12)
    n = round(0.1 * rate) + 1
    sim.AdvanceTo(0.1 + 0.5 * dt)
    r = obs.GetOutputPort("residual").Eval(ctx)
    np.testing.assert_allclose(r, -tau[KNEES] * (1 - (1 - 50.0 * dt) ** n), rtol=1e-9,
                               atol=1e-15)
    np.testing.assert_array_equal(obs.GetOutputPort("contact_detected").Eval(ctx),
                                  [0, 0, 1, 0])
    joints[12 + 5] = np.nan
    obs.GetInputPort("joint_state").FixValue(ctx, joints)
    with pytest.raises(ValueError, match="contact observer: joint_state or joint_torques "
                                         "contain NaN"):
        sim.AdvanceTo(0.2)


def touchdown_phases(base_height, duration):
    """Swing phases at which the event-based bound's legs touched down (the FSM's
    swing-to-stance switches), the observer's detections driving it."""
    bound = gait.bound(t_stance=0.1, t_swing=0.2, event_based=True)
    sim, logs = build_hanging_leg(base_height, bound, events=True)
    sim.AdvanceTo(duration)
    ctx = sim.get_context()
    c = logs[2].FindLog(ctx).data().T
    s = logs[4].FindLog(ctx).data().T[:, 4:8]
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
