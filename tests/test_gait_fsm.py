"""The gait FSM of Section 3.4.1 (guards, resets, event-based touchdowns, phase lock, the
predicted schedule), the time-based GaitSchedule, and the GaitScheduler system: structure,
a run against the FSM and the schedule, its reference, errors."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator

from panther_drake.control import gait
from panther_drake.control.gait import GaitParams, GaitSchedule
from panther_drake.control.rf_mpc import MpcReference
from panther_drake.reference import gait_reference
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots import kinematics
from panther_drake.robots.loading import panther_model
from panther_drake.systems.gait import (
    GAIT_STATE_SIZE,
    GaitScheduler,
    GaitSchedulerConfig,
    mpc_reference_fields,
)

DT = 1e-3
MODEL = panther_model()
YAW = 16  # the desired heading in the scheduler's state (systems.gait._YAW)


def run(g, t_end, touchdown=None, clock=False):
    """States (K + 1, 12) of the FSM stepped every DT from the gait's initial state;
    ``touchdown(t, state)`` gives detections, ``clock`` the gait clock for phase lock."""
    state = gait.initial_state(g.timing())
    out = [state]
    for k in range(round(t_end / DT)):
        td = touchdown(k * DT, state) if touchdown else None
        state = gait.step(g, state, DT, td, clock=(k + 1) * DT if clock else None)
        out.append(state)
    return np.array(out)


def mode(states):
    return states[..., 0:4]


def dwell(states):
    return states[..., 4:8]


# --- the FSM ---------------------------------------------------------------------------


def test_trot_walk_timing_table_b2():
    g = gait.trot_walk()
    assert g.t_stance == [0.3] * 4 and g.t_swing == [0.15] * 4  # Table B.2
    states = run(g, 0.45)
    modes = mode(states)
    # FL and HR: stance [0, 0.3), swing [0.3, 0.45); FR and HL half a period later.
    t = np.arange(len(states)) * DT
    np.testing.assert_array_equal(modes[:, 0] > 0.5, (t % 0.45) < 0.3 - 1e-9)
    np.testing.assert_array_equal(modes[:, 0], modes[:, 3])
    np.testing.assert_array_equal(modes[:, 1], modes[:, 2])
    np.testing.assert_array_equal(modes[:, 1] > 0.5, ((t + 0.225) % 0.45) < 0.3 - 1e-9)
    # Diagonal pairs never swing together: four-leg support between the swings.
    assert np.all(modes.sum(axis=1) >= 2) and np.any(modes.sum(axis=1) == 2)


def test_guard_and_reset_map():
    g = GaitParams(name="custom", t_stance=[0.1] * 4, t_swing=[0.05] * 4, offset=[0.0] * 4)
    s = gait.initial_state(g.timing())
    for _ in range(99):
        s = gait.step(g, s, DT)
    assert np.all(mode(s) == 1.0)
    np.testing.assert_allclose(gait.phase(g.timing(), s), 0.99, rtol=1e-12)
    s = gait.step(g, s, DT)  # t_bar reaches T_st: guard G, reset Delta(t_bar) = 0
    assert np.all(mode(s) == 0.0) and np.all(dwell(s) == 0.0)
    for _ in range(50):
        s = gait.step(g, s, DT)
    assert np.all(mode(s) == 1.0) and np.all(dwell(s) == 0.0)


def test_initial_state_from_the_offsets():
    g = GaitParams(name="custom", t_stance=[0.2, 0.2, 0.3, 0.25], t_swing=[0.1, 0.1, 0.1, 0.0],
                   offset=[0.05, 0.25, 0.7, 0.3])
    s = gait.initial_state(g.timing())
    # FL stance 0.05 in; FR 0.05 into its swing; HL 0.7 mod 0.4 = 0.3: swing start; HR
    # (no swing) 0.3 mod 0.25 = 0.05 into its stance.
    np.testing.assert_array_equal(mode(s), [1.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(dwell(s), [0.05, 0.05, 0.0, 0.05], atol=1e-12)
    np.testing.assert_array_equal(s[8:], 0.0)


def test_a_leg_without_swing_time_never_swings():
    """A gait where HR has T_sw = 0: the FSM keeps it in stance (its dwell resets every
    T_st), as the prediction does; the other legs keep their periods."""
    g = GaitParams(name="three-legged", t_stance=[0.2, 0.2, 0.2, 0.1],
                   t_swing=[0.1, 0.1, 0.1, 0.0], offset=[0.0, 0.0, 0.0, 0.05])
    states = run(g, 0.6)
    assert np.all(mode(states)[:, 3] == 1.0)
    np.testing.assert_allclose(dwell(states)[:, 3], ((50 + np.arange(601)) % 100) * DT,
                               atol=1e-9)
    t = np.arange(601) * DT
    np.testing.assert_array_equal(mode(states)[:, 0] > 0.5, (t % 0.3) < 0.2 - 1e-9)
    for k in (0, 95, 333):
        contact, _ = gait.predict(g, states[k], 0.01, 20)
        assert np.all(contact[:, 3] == 1.0)


def test_period_returns_to_initial_state():
    for g in (gait.trot_walk(), gait.trot_run(), gait.bound(event_based=False)):
        states = run(g, float(g.period[0]))
        np.testing.assert_allclose(states[-1], states[0], atol=1e-9)


def test_stand_never_swings():
    g = gait.stand()
    states = run(g, 0.5)
    assert np.all(mode(states) == 1.0)
    np.testing.assert_array_equal(gait.phase(g.timing(), states[-1]), 0.0)
    contact, cycle = gait.predict(g, states[-1], 0.02, 6)
    assert np.all(contact == 1.0) and np.all(cycle == 0.0)


def test_contact_schedule_trot_run_has_aerial_phase():
    g = gait.trot_run()  # 0.12 s stance, 0.2 s swing: 40 ms flights (Fig. 3.12)
    sched, _ = gait.predict(g, gait.initial_state(g.timing()), 0.01, 32)
    flight = np.where(sched.sum(axis=1) == 0)[0]
    np.testing.assert_array_equal(flight, [12, 13, 14, 15, 28, 29, 30, 31])
    # It matches the FSM stepped forward.
    states = run(g, 0.31)
    for k in range(32):
        np.testing.assert_array_equal(sched[k], mode(states[10 * k]))


def test_timeline_spans_phases_and_its_cycle_positions_follow_the_fsm():
    """From any state, the predicted contacts equal those of the FSM stepped forward
    (time-based bound), and the cycle positions are the FSM's: the dwell in stance,
    ``T_st`` plus the dwell in swing."""
    g = gait.bound(0.1, 0.16, event_based=False)
    states = run(g, 0.6)
    for i in (0, 37, 123, 250, 480):
        contact, cycle = gait.predict(g, states[i], 0.01, 7)
        for k in range(7):
            later = states[i + 10 * k]
            np.testing.assert_array_equal(contact[k], mode(later))
            np.testing.assert_allclose(cycle[k], np.where(mode(later) > 0.5, dwell(later),
                                                          0.1 + dwell(later)), atol=1e-6)


def test_timeline_runs_a_stretched_swing_to_its_end():
    """A phase-locked swing stretched by +-50 ms (an early or a late lift-off): the
    prediction keeps it in swing for ``T_sw + stretch`` (the current mode runs to its end,
    stretch included), then nominal times; as the FSM does."""
    g = gait.bound_short_swing()  # T_st 0.1, T_sw 0.16
    for stretch in (0.05, -0.05):
        state = np.r_[[0.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0], [stretch, 0.0, 0.0, 0.0]]
        contact, _ = gait.predict(g, state, 0.01, 40)
        states = [state]
        for _ in range(400):
            states.append(gait.step(g, states[-1], DT))  # no clock: no new stretch
        fsm = np.array([mode(s)[0] for s in states[::10]])
        np.testing.assert_array_equal(contact[:, 0], fsm[:40])
        touchdown = np.flatnonzero(contact[:, 0] > 0.5)[0]
        assert touchdown == round((0.16 + stretch) / 0.01)


def test_event_based_early_and_late_touchdown():
    g = gait.bound(t_stance=0.1, t_swing=0.2, event_based=True)
    s = np.r_[[0.0, 0.0, 1.0, 1.0], [0.05, 0.12, 0.0, 0.0], np.zeros(4)]
    nxt = gait.step(g, s, DT, np.array([1.0, 1.0, 0.0, 0.0]))
    # FL at s = 0.255 < 0.5: a detection this early is ignored; FR at s = 0.605 lands.
    assert mode(nxt)[0] == 0.0 and mode(nxt)[1] == 1.0 and dwell(nxt)[1] == 0.0
    # Late touchdown: the swing is extended past s = 1 without detection ...
    s = np.r_[[0.0, 1.0, 1.0, 1.0], [0.199, 0.0, 0.0, 0.0], np.zeros(4)]
    for _ in range(50):
        s = gait.step(g, s, DT, np.zeros(4))
    assert mode(s)[0] == 0.0
    assert gait.phase(g.timing(), s)[0] == pytest.approx(1.245, abs=1e-12)
    s = gait.step(g, s, DT, np.array([1.0, 0.0, 0.0, 0.0]))
    assert mode(s)[0] == 1.0
    # ... up to late_touchdown_phase = 1.5 at most.
    s = np.r_[[0.0, 1.0, 1.0, 1.0], [0.2, 0.0, 0.0, 0.0], np.zeros(4)]
    n = 0
    while mode(s)[0] == 0.0:
        s = gait.step(g, s, DT, np.zeros(4))
        n += 1
    assert n == 100  # 0.2 s x (1.5 - 1.0)
    # Without detections (touchdown None) the event-based FSM is time-based.
    s = np.r_[[0.0, 1.0, 1.0, 1.0], [0.2 - DT, 0.0, 0.0, 0.0], np.zeros(4)]
    assert mode(gait.step(g, s, DT))[0] == 1.0
    # Time-based gaits ignore detections.
    tb = gait.bound(event_based=False)
    s = np.r_[[0.0, 0.0, 1.0, 1.0], [0.15, 0.15, 0.0, 0.0], np.zeros(4)]
    assert np.all(mode(gait.step(tb, s, DT, np.ones(4)))[:2] == 0.0)


def run_with_detections(g, t_end, early_legs, early_phase, clock=True):
    """The event-based FSM where ``early_legs`` detect touchdown as soon as their swing
    phase reaches ``early_phase`` and the others at the nominal end of the swing;
    returns the touchdown times (s) per leg."""
    timing = g.timing()
    state = gait.initial_state(timing)
    touchdowns = [[] for _ in range(4)]
    for k in range(round(t_end / DT)):
        s = gait.phase(timing, state)
        swing = mode(state) < 0.5
        td = swing & np.where(np.isin(np.arange(4), early_legs), s >= early_phase - 1e-9,
                              s >= 1.0 - 1e-9)
        nxt = gait.step(g, state, DT, td.astype(float), clock=(k + 1) * DT if clock else None)
        for i in np.flatnonzero((mode(nxt) > 0.5) & swing):
            touchdowns[i].append((k + 1) * DT)
        state = nxt
    return [np.array(t) for t in touchdowns]


def test_phase_lock_keeps_the_bounding_pairs_half_a_period_apart():
    """Hind legs that always land at 80 % of their swing (32 ms early each cycle): without
    the phase lock the hind pair walks into the front pair's stance; with it the
    hind-to-front touchdown lag stays at the nominal half period (Table B.1 timing)."""
    g = gait.bound_short_swing()
    assert g.phase_lock == 1.0 and g.event_based
    T = float(g.period[0])

    def lag(touchdowns):
        front, hind = touchdowns[0], touchdowns[2]
        return np.array([np.min(np.mod(h - front[front <= h], T)) for h in hind[3:]])

    free = run_with_detections(g, 3.0, early_legs=[2, 3], early_phase=0.8, clock=False)
    locked = run_with_detections(g, 3.0, early_legs=[2, 3], early_phase=0.8)
    # Free: the lag shrinks by 0.2 * T_sw = 32 ms per cycle (mod T).
    assert np.ptp(lag(free)) > 0.1
    # Locked: a touchdown e early stretches the next swing to T_sw - e, landing at 80 % of
    # it, so e' = 0.2 e - 0.2 T_sw: a fixed point e = -0.04 s, not a drift.
    assert np.all(np.abs(lag(locked) - (0.5 * T - 0.04)) < 2e-3)
    # The front legs, landing on time, keep the nominal period.
    np.testing.assert_allclose(np.diff(locked[0]), T, atol=1.5e-3)


def test_phase_lock_stretch_is_the_clock_error_and_bounded():
    g = gait.bound_short_swing()  # T_st 0.1, T_sw 0.16, phase_lock 1
    timing = g.timing()
    # FL at the end of its stance, 12 ms late against the clock (clock 0.112 at lift-off).
    s = np.r_[[1.0, 0.0, 0.0, 1.0], [0.1 - DT, 0.0, 0.0, 0.0], np.zeros(4)]
    nxt = gait.step(g, s, DT, np.zeros(4), clock=0.112)
    assert mode(nxt)[0] == 0.0 and nxt[8] == pytest.approx(-0.012, abs=1e-12)
    assert gait.mode_duration(timing, nxt)[0] == pytest.approx(0.148, abs=1e-12)
    # A lift-off 0.1 s late is clipped to max_swing_stretch (0.5) x 0.16 s.
    assert gait.step(g, s, DT, np.zeros(4), clock=0.2)[8] == pytest.approx(-0.08, abs=1e-12)
    # Early (clock 0.09, 10 ms early): stretched longer.
    assert gait.step(g, s, DT, np.zeros(4), clock=0.09)[8] == pytest.approx(0.01, abs=1e-12)
    # No clock: no stretch; entering stance: none either.
    assert gait.step(g, s, DT, np.zeros(4))[8] == 0.0
    land = np.r_[[0.0, 1.0, 1.0, 1.0], [0.16 - DT, 0.0, 0.0, 0.0], [0.0] * 4]
    assert np.all(gait.step(g, land, DT, None, clock=0.5)[8:] == 0.0)
    with pytest.raises(ValueError, match="phase_lock"):
        GaitParams(phase_lock=1.5)


def test_time_based_fsm_agrees_with_the_time_based_schedule():
    """The FSM stepped in time gives the same contacts as GaitSchedule (the SRB
    simulations' pure function of time)."""
    for fsm_gait, schedule in ((gait.trot_walk(), GaitSchedule.trot(0.3, 0.15)),
                               (gait.bound(0.1, 0.16, event_based=False),
                                GaitSchedule.bound(0.1, 0.16)),
                               (gait.trot_run(), GaitSchedule(0.12, 0.2))):
        states = run(fsm_gait, 0.9)
        for k in range(0, len(states), 7):
            np.testing.assert_array_equal(mode(states[k]) > 0.5, schedule.contact(k * DT),
                                          err_msg=f"{fsm_gait.name} at {k * DT}")


def test_gait_schedule():
    s = GaitSchedule.bound(0.1, 0.16, t_start=0.5)
    assert s.period == pytest.approx(0.26)
    assert np.all(s.contact(0.3))  # before t_start every leg stands
    np.testing.assert_array_equal(s.contact(0.55), [True, True, False, False])
    np.testing.assert_array_equal(s.contact(0.5 + 0.13 + 0.01), [False, False, True, True])
    np.testing.assert_array_equal(s.contact_horizon(0.55, 3, 0.13),
                                  [s.contact(0.55), s.contact(0.68), s.contact(0.81)])
    assert s.stance_start(0.55, 0) == pytest.approx(0.5)
    assert s.stance_start(0.55 + 0.26, 1) == pytest.approx(0.76)
    assert s.stance_start(0.3, 0) == -np.inf
    assert np.all(GaitSchedule.stand().contact(12.3))
    with pytest.raises(ValueError, match="t_stance > 0"):
        GaitSchedule(0.0, 0.1)
    with pytest.raises(ValueError, match="four phase offsets"):
        GaitSchedule(0.1, 0.1, (0.0, 0.5))


@pytest.mark.parametrize("kwargs, message", [
    ({"t_stance": [0.1, 0.1, 0.1]}, "t_stance"),
    ({"t_stance": [0.1, 0.0, 0.1, 0.1]}, "positive"),
    ({"t_swing": [0.1, -0.1, 0.1, 0.1]}, "t_swing"),
    ({"offset": [0.0, np.nan, 0.0, 0.0]}, "offset"),
    ({"early_touchdown_phase": 1.2}, "early_touchdown_phase"),
    ({"late_touchdown_phase": 0.9}, "late_touchdown_phase"),
    ({"max_swing_stretch": 1.0}, "max_swing_stretch"),
])
def test_bad_gaits_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GaitParams(**kwargs)


def test_bad_inputs_raise():
    g = gait.trot_walk()
    x = gait.initial_state(g.timing())
    with pytest.raises(ValueError, match="time step must be positive"):
        gait.step(g, x, 0.0)
    with pytest.raises(ValueError, match="12 finite numbers"):
        gait.step(g, np.full(12, np.nan), DT)
    with pytest.raises(ValueError, match="12 finite numbers"):
        gait.check_state(np.zeros(8))
    with pytest.raises(ValueError, match="touchdown must have 4"):
        gait.step(g, x, DT, np.zeros(3))
    with pytest.raises(ValueError, match="horizon >= 1"):
        gait.predict(g, x, 0.01, 0)


# --- the system ------------------------------------------------------------------------


def standing_inputs(height=0.2, R=None):
    R = np.eye(3) if R is None else R
    x18 = np.r_[0.0, 0.0, height, np.zeros(3), R.flatten(order="F"), np.zeros(3)]
    k84 = np.empty(kinematics.KINEMATICS_SIZE)
    kinematics.leg_kinematics(MODEL.legs, MODEL.nominal_joint_angles, np.zeros(12), k84)
    return x18, k84


def standing_scheduler(g, start_time, horizon=6, dt_pred=0.08, config=None, R=None):
    """A GaitScheduler in a Simulator, its body and kinematics inputs fixed to the
    nominal stance; returns ``(scheduler, simulator, context)``."""
    sched = GaitScheduler(MODEL, g, start_time, horizon, dt_pred, 0.15, config)
    x18, k84 = standing_inputs(R=R)
    sim = Simulator(sched)
    ctx = sim.get_mutable_context()
    sched.GetInputPort("body_state").FixValue(ctx, x18)
    sched.GetInputPort("leg_kinematics").FixValue(ctx, k84)
    return sched, sim, ctx


def test_scheduler_ports_and_feedthrough():
    sched = GaitScheduler(MODEL, gait.trot_walk(), 0.0, 6, 0.08, 0.15)
    sizes = {sched.get_input_port(i).get_name(): sched.get_input_port(i).size()
             for i in range(sched.num_input_ports())}
    assert sizes == {"body_state": 18, "leg_kinematics": 84, "command": 7,
                     "contact_detected": 4}
    outs = {sched.get_output_port(i).get_name(): sched.get_output_port(i).size()
            for i in range(sched.num_output_ports())}
    assert outs == {"contact_schedule": 24, "reference": gait_reference.reference_size(6),
                    "contact_state": 4, "gait_state": GAIT_STATE_SIZE}
    assert gait_reference.reference_size(6) == 18 * 7 + 24 * 6 and GAIT_STATE_SIZE == 24
    inputs = {sched.get_input_port(i).get_name(): i for i in range(sched.num_input_ports())}
    for name in ("contact_schedule", "contact_state", "gait_state"):
        j = sched.GetOutputPort(name).get_index()
        assert not any(sched.HasDirectFeedthrough(i, j) for i in inputs.values()), name
    j = sched.GetOutputPort("reference").get_index()
    for name in ("body_state", "leg_kinematics", "command"):
        assert sched.HasDirectFeedthrough(inputs[name], j), name
    assert not sched.HasDirectFeedthrough(inputs["contact_detected"], j)


def test_scheduler_runs_the_fsm_and_reference():
    sched, sim, ctx = standing_scheduler(gait.trot_walk(), 0.1)
    cmd = np.array([0.5, 0.0, 0.3, 0.19, 0.0, 0.05, 0.0])
    sched.GetInputPort("command").FixValue(ctx, cmd)
    sim.AdvanceTo(0.05)
    assert np.all(sched.GetOutputPort("contact_state").Eval(ctx) == 1.0)  # before start_time
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    np.testing.assert_array_equal(g[:12], np.r_[np.ones(4), np.zeros(4), np.ones(4)])
    sim.AdvanceTo(0.1 + 0.35)
    # The update at t = 0.1 starts the gait; the state at 0.45 holds the updates up to
    # 0.449: 0.349 s into the trot, FL/HR in swing [0.3, 0.45).
    expected = run(gait.trot_walk(), 0.349)[-1]
    np.testing.assert_array_equal(mode(expected), [0.0, 1.0, 1.0, 0.0])
    np.testing.assert_array_equal(sched.GetOutputPort("contact_state").Eval(ctx),
                                  mode(expected))
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    np.testing.assert_allclose(g[4:8], [0.049 / 0.15, 0.124 / 0.3, 0.124 / 0.3, 0.049 / 0.15],
                               atol=1e-9)
    np.testing.assert_allclose(g[8:12], [0.15, 0.3, 0.3, 0.15], atol=1e-12)
    # The lift-off points were latched (FR, HL at 0.175 s, FL, HR at 0.4 s) where the
    # estimate put the feet: under the hips.
    x18, k84 = standing_inputs()
    feet_W = x18[:3] + kinematics.unpack_kinematics(k84)["p_BF"]
    np.testing.assert_allclose(g[12:].reshape(4, 3), feet_W, atol=1e-15)
    ref = mpc_reference_fields(sched.GetOutputPort("reference").Eval(ctx),
                               sched.GetOutputPort("contact_schedule").Eval(ctx), 6)
    np.testing.assert_array_equal(ref["contact"][0], mode(expected) > 0.5)
    assert MpcReference(**ref).horizon == 6  # the fields of the RF-MPC core's reference
    np.testing.assert_allclose(ref["p"][:, 2], 0.19, atol=1e-15)
    # U_d: the weight shared by the stance legs (5.5 kg, Table 2.1).
    np.testing.assert_allclose(ref["u"][:, 2::3].sum(axis=1), 5.5 * 9.81, rtol=1e-12)
    assert np.all(ref["u"][~np.repeat(ref["contact"], 3, axis=1)] == 0.0)
    # Headings advance with the yaw rate; velocity along the heading at 0.5 m/s.
    yaws = np.array([RollPitchYaw(R).yaw_angle() for R in ref["R"]])
    np.testing.assert_allclose(np.diff(yaws), 0.3 * 0.08, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ref["v"], axis=1), 0.5, rtol=1e-12)
    np.testing.assert_allclose(ref["R"][0] @ ref["w"][0], [0.0, 0.0, 0.3], atol=1e-12)
    assert RollPitchYaw(ref["R"][0]).pitch_angle() == pytest.approx(0.05, abs=1e-12)
    # The desired position moved at most max_position_error ahead of the (still) body.
    assert np.linalg.norm(ref["p"][0, :2]) <= sched.config.max_position_error + 1e-9
    assert np.linalg.norm(ref["p"][0, :2]) > 0.9 * sched.config.max_position_error
    # Stance feet stay where they are; swing legs land on a foothold ahead of the hip.
    feet = ref["p_feet"]
    for i in np.flatnonzero(mode(expected) > 0.5):
        np.testing.assert_allclose(feet[0, i], feet_W[i], atol=1e-15)
        assert feet[0, i, 2] == pytest.approx(MODEL.foot_radius, abs=1e-12)
    for i in np.flatnonzero(mode(expected) < 0.5):
        assert feet[0, i, 0] > MODEL.hip_positions_B[i, 0] + 0.02  # forward command
        assert feet[0, i, 2] == pytest.approx(MODEL.foot_radius, abs=1e-15)


def test_scheduler_latches_the_lift_off_points():
    """gait_state's lift-off positions are the feet where the estimate puts them when each
    leg enters swing, and stay until the next lift-off: the body moves 0.1 m before FR and
    HL lift off (75 ms), 0.3 m before FL and HR do (300 ms)."""
    sched, sim, ctx = standing_scheduler(gait.trot_walk(), 0.0)
    x18, k84 = standing_inputs()
    p_BF = kinematics.unpack_kinematics(k84)["p_BF"]
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    np.testing.assert_array_equal(g[12:], 0.0)
    for t, x in ((0.05, 0.1), (0.2, 0.3)):
        sim.AdvanceTo(t)
        moved = x18.copy()
        moved[0] = x
        sched.GetInputPort("body_state").FixValue(ctx, moved)
    sim.AdvanceTo(0.35)
    liftoff = sched.GetOutputPort("gait_state").Eval(ctx)[12:].reshape(4, 3)
    for i, x in ((0, 0.3), (1, 0.1), (2, 0.1), (3, 0.3)):
        np.testing.assert_allclose(liftoff[i], p_BF[i] + [x, 0.0, 0.2], atol=1e-15)


def test_scheduler_outputs_follow_the_time_based_schedule():
    """A time-based trot started at 0.02 s: contact_state at every 7 ms and the
    contact_schedule rows (t + k dt_pred) are those of GaitSchedule.trot started then."""
    start = 0.02
    sched, sim, ctx = standing_scheduler(gait.trot_walk(), start, horizon=6, dt_pred=0.05)
    schedule = GaitSchedule.trot(0.3, 0.15, t_start=start)
    for k in range(1, 120):
        t = k * 7e-3
        sim.AdvanceTo(t + 0.5 * DT)
        np.testing.assert_array_equal(sched.GetOutputPort("contact_state").Eval(ctx) > 0.5,
                                      schedule.contact(t), err_msg=f"t = {t}")
        rows = sched.GetOutputPort("contact_schedule").Eval(ctx).reshape(6, 4) > 0.5
        if t >= start:
            np.testing.assert_array_equal(rows, schedule.contact_horizon(t, 6, 0.05),
                                          err_msg=f"t = {t}")


def test_scheduler_rejects_nan_and_bad_arguments():
    sched, sim, ctx = standing_scheduler(gait.trot_walk(), 0.0)
    x18, _ = standing_inputs()
    x18[3] = np.nan
    sched.GetInputPort("body_state").FixValue(ctx, x18)
    with pytest.raises(ValueError, match="gait reference: body_state, command or the feet "
                                         "contain NaN"):
        sched.GetOutputPort("reference").Eval(ctx)
    with pytest.raises(ValueError, match="gait scheduler: body_state, leg_kinematics, command"):
        sim.AdvanceTo(0.002)
    with pytest.raises(ValueError, match="start_time"):
        GaitScheduler(MODEL, gait.trot_walk(), -1.0, 6, 0.08, 0.15)
    with pytest.raises(ValueError, match="horizon >= 1"):
        GaitScheduler(MODEL, gait.trot_walk(), 0.0, 0, 0.08, 0.15)
    for kwargs, message in (({"rate": 0.0}, "rate"), ({"max_yaw_error": -1.0}, "max_yaw"),
                            ({"bounding_shape": [1.0]}, "bounding_shape"),
                            ({"ground_height": np.nan}, "ground_height")):
        with pytest.raises(ValueError, match=message):
            GaitSchedulerConfig(**kwargs)


def test_heading_keeps_a_commanded_yaw_offset():
    """With the body already turned by the commanded yaw offset, the desired heading
    stays put (it excludes the offset) instead of being dragged toward the body yaw; the
    reference's orientation carries the offset."""
    offset = 0.5  # rad, beyond max_yaw_error
    R = RollPitchYaw(0.0, 0.0, offset).ToRotationMatrix().matrix()
    sched, sim, ctx = standing_scheduler(gait.stand(), 0.0, R=R)
    sched.GetInputPort("command").FixValue(ctx, [0, 0, 0, 0.2, 0, 0, offset])
    sim.AdvanceTo(0.05)
    assert abs(ctx.get_discrete_state(0).get_value()[YAW]) < 1e-12
    ref = gait_reference.unpack_reference(sched.GetOutputPort("reference").Eval(ctx), 6)
    np.testing.assert_allclose(ref["R"][0], R, atol=1e-12)
    # A yaw rate moves the heading, and the heading stays within max_yaw_error of the body.
    sched.GetInputPort("command").FixValue(ctx, [0, 0, 2.0, 0.2, 0, 0, offset])
    sim.AdvanceTo(0.5)
    heading = ctx.get_discrete_state(0).get_value()[YAW]
    assert heading == pytest.approx(sched.config.max_yaw_error, abs=1e-9)


def test_scheduler_bounding_reference_requires_a_bound():
    with pytest.raises(ValueError, match="bounding reference needs a bound"):
        GaitScheduler(MODEL, gait.trot_run(), 0.0, 7, 0.025, 0.15,
                      GaitSchedulerConfig(bounding_reference=True))
    sched = GaitScheduler(MODEL, gait.bound_short_swing(), 0.0, 7, 0.025, 0.15,
                          GaitSchedulerConfig(bounding_reference=True))
    assert sched.GetOutputPort("reference").size() == gait_reference.reference_size(7)


def test_bounding_reference_in_the_schedulers_reference():
    """The scheduler's X_d follows the planar orbit of Section 3.3.5 phased by the FSM
    (front stance 40 ms in: cycle time 0.04 s): height, pitch, their rates; U_d is each
    pair's Bezier force split between its legs (here FL and FR at stance phase 0.4)."""
    g = gait.bound_short_swing()
    cfg = GaitSchedulerConfig(bounding_reference=True)
    sched, sim, ctx = standing_scheduler(g, 0.0, horizon=7, dt_pred=0.025, config=cfg)
    sim.AdvanceTo(0.04 + 0.5 * DT)  # updates at 0, 1, ..., 40 ms: 40 FSM steps
    np.testing.assert_array_equal(sched.GetOutputPort("contact_state").Eval(ctx), [1, 1, 0, 0])
    ref = mpc_reference_fields(sched.GetOutputPort("reference").Eval(ctx),
                               sched.GetOutputPort("contact_schedule").Eval(ctx), 7)
    bref = BoundingReference(mass=MODEL.mass, inertia_yy=float(MODEL.srb_inertia_B[1, 1]),
                             half_length=float(MODEL.hip_positions_B[0, 0]),
                             height=MODEL.nominal_height, t_stance=0.1, t_swing=0.16,
                             shape=tuple(cfg.bounding_shape))
    orbit = bref.orbit(0.04 + 0.025 * np.arange(8))
    pitch = np.array([RollPitchYaw(R).pitch_angle() for R in ref["R"]])
    np.testing.assert_allclose(pitch, orbit[:, 2], atol=1e-9)
    np.testing.assert_allclose(ref["p"][:, 2], orbit[:, 0], atol=1e-12)  # command height 0.2
    np.testing.assert_allclose(ref["v"][:, 2], orbit[:, 1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ref["w"][:, 1], orbit[:, 3], rtol=1e-9, atol=1e-12)
    half = 0.5 * bref.stance_force(np.array([0.4]))[0]
    np.testing.assert_allclose(ref["u"][0, [2, 5]], [half, half], rtol=1e-9)
    assert np.all(ref["u"][0, [8, 11]] == 0.0) and half > 0.5 * MODEL.weight
    assert np.all(ref["u"][~np.repeat(ref["contact"], 3, axis=1)] == 0.0)


def test_scheduler_reports_the_phase_locked_swing_time():
    """Detections always on: each swing ends at phase 0.5 (early_touchdown_phase), 80 ms
    early; the next lift-off is then 80 ms early against the gait clock and that swing is
    stretched by the clipped 0.5 x 0.16 s = 80 ms, which gait_state reports (the swing
    controller's timing)."""
    sched, sim, ctx = standing_scheduler(gait.bound_short_swing(), 0.0, 7, 0.025)
    sched.GetInputPort("contact_detected").FixValue(ctx, np.ones(4))
    sim.AdvanceTo(0.30)  # FL: stance [0, 0.1), swing to 0.18, stance to 0.28, then swing
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    assert g[0] == 0.0  # FL in swing
    assert g[8] == pytest.approx(0.16 + 0.08, abs=1e-9)
    assert g[4] == pytest.approx(0.02 / 0.24, abs=0.01)
