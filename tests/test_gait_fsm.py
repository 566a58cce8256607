"""The gait FSM of Section 3.4.1 and the GaitScheduler system: structure, maths, a run."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from panther_drake.control import gait_fsm, gait_reference
from panther_drake.control.gait_fsm import FsmState, GaitParams
from panther_drake.control.rf_mpc import MpcReference
from panther_drake.math.so3 import vec
from panther_drake.robots.panther import PantherParams
from panther_drake.systems.gait import GaitScheduler, GaitSchedulerConfig, mpc_reference_fields

DT = 1e-3


def run(gait, t_end, touchdown=None):
    """States of the core FSM every DT from the gait's initial state."""
    state = gait_fsm.initial_state(gait)
    out = [state]
    for k in range(round(t_end / DT)):
        td = touchdown(k * DT, state) if touchdown else None
        state = gait_fsm.step(gait, state, DT, td)
        out.append(state)
    return out


def test_trot_walk_timing_table_b2():
    gait = gait_fsm.trot_walk()
    assert gait.t_stance == [0.3] * 4 and gait.t_swing == [0.15] * 4  # Table B.2
    states = run(gait, 0.45)
    modes = np.array([s.mode for s in states])
    # FL and HR: stance [0, 0.3), swing [0.3, 0.45); FR and HL half a period later.
    t = np.arange(len(states)) * DT
    expected_fl = (t % 0.45) < 0.3 - 1e-9
    assert np.array_equal(modes[:, 0] > 0.5, expected_fl)
    assert np.array_equal(modes[:, 0], modes[:, 3])
    assert np.array_equal(modes[:, 1], modes[:, 2])
    expected_fr = ((t + 0.225) % 0.45) < 0.3 - 1e-9
    assert np.array_equal(modes[:, 1] > 0.5, expected_fr)
    # Diagonal pairs never swing together: four-leg support between the swings.
    assert np.all(modes.sum(axis=1) >= 2)


def test_guard_and_reset_map():
    gait = gait_fsm.custom([0.1] * 4, [0.05] * 4, [0.0] * 4)
    s = gait_fsm.initial_state(gait)
    for _ in range(99):
        s = gait_fsm.step(gait, s, DT)
    assert np.all(s.mode == 1.0)
    assert gait_fsm.phase(gait, s) == pytest.approx(np.full(4, 0.99))
    s = gait_fsm.step(gait, s, DT)  # t_bar reaches T_st: guard G, reset Delta(t_bar) = 0
    assert np.all(s.mode == 0.0) and np.all(s.dwell == 0.0)
    for _ in range(50):
        s = gait_fsm.step(gait, s, DT)
    assert np.all(s.mode == 1.0) and np.all(s.dwell == 0.0)


def test_period_returns_to_initial_state():
    for gait in (gait_fsm.trot_walk(), gait_fsm.trot_run(), gait_fsm.bound(event_based=False)):
        states = run(gait, float(gait.period[0]))
        assert np.allclose(states[-1].to_vector(), states[0].to_vector(), atol=1e-9)


def test_stand_never_swings():
    states = run(gait_fsm.stand(), 0.5)
    assert all(np.all(s.mode == 1.0) for s in states)
    assert np.all(gait_fsm.contact_schedule(gait_fsm.stand(), states[-1], 0.02, 6) == 1.0)


def test_contact_schedule_trot_run_has_aerial_phase():
    gait = gait_fsm.trot_run()  # 0.12 s stance, 0.2 s swing: 40 ms flights (Fig. 3.12)
    sched = gait_fsm.contact_schedule(gait, gait_fsm.initial_state(gait), 0.01, 32)
    flight = np.where(sched.sum(axis=1) == 0)[0]
    assert np.array_equal(flight, [12, 13, 14, 15, 28, 29, 30, 31])
    # It matches the FSM stepped forward.
    states = run(gait, 0.31)
    for k in range(32):
        assert np.array_equal(sched[k], states[10 * k].mode)


def test_contact_schedule_spans_phases_from_any_state():
    gait = gait_fsm.bound(event_based=False)
    states = run(gait, 0.6)
    for i in (0, 37, 123, 250, 480):
        sched = gait_fsm.contact_schedule(gait, states[i], 0.01, 7)
        for k in range(7):
            assert np.array_equal(sched[k], states[i + 10 * k].mode)


def test_event_based_early_and_late_touchdown():
    gait = gait_fsm.bound(t_stance=0.1, t_swing=0.2, event_based=True)
    s = FsmState(np.array([0.0, 0.0, 1.0, 1.0]), np.array([0.05, 0.12, 0.0, 0.0]))
    td = np.array([1.0, 1.0, 0.0, 0.0])
    nxt = gait_fsm.step(gait, s, DT, td)
    # FL at s = 0.255 < 0.5: a detection this early is ignored; FR at s = 0.605 lands.
    assert nxt.mode[0] == 0.0 and nxt.mode[1] == 1.0 and nxt.dwell[1] == 0.0
    # Late touchdown: the swing is extended past s = 1 without detection ...
    s = FsmState(np.array([0.0, 1.0, 1.0, 1.0]), np.array([0.199, 0.0, 0.0, 0.0]))
    for _ in range(50):
        s = gait_fsm.step(gait, s, DT, np.zeros(4))
    assert s.mode[0] == 0.0 and gait_fsm.phase(gait, s)[0] == pytest.approx(1.245)
    s = gait_fsm.step(gait, s, DT, np.array([1.0, 0.0, 0.0, 0.0]))
    assert s.mode[0] == 1.0
    # ... up to late_touchdown_phase = 1.5 at most.
    s = FsmState(np.array([0.0, 1.0, 1.0, 1.0]), np.array([0.2, 0.0, 0.0, 0.0]))
    n = 0
    while s.mode[0] == 0.0:
        s = gait_fsm.step(gait, s, DT, np.zeros(4))
        n += 1
    assert n == 100  # 0.2 s x (1.5 - 1.0)
    # Time-based gaits ignore detections.
    tb = gait_fsm.bound(event_based=False)
    s = FsmState(np.array([0.0, 0.0, 1.0, 1.0]), np.array([0.15, 0.15, 0.0, 0.0]))
    assert np.all(gait_fsm.step(tb, s, DT, np.ones(4)).mode[:2] == 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"t_stance": [0.1, 0.1, 0.1]}, "t_stance"),
    ({"t_stance": [0.1, 0.0, 0.1, 0.1]}, "positive"),
    ({"t_swing": [0.1, -0.1, 0.1, 0.1]}, "t_swing"),
    ({"offset": [0.0, np.nan, 0.0, 0.0]}, "offset"),
    ({"early_touchdown_phase": 1.2}, "early_touchdown_phase"),
])
def test_bad_gaits_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GaitParams(**kwargs)


def test_bad_inputs_raise():
    gait = gait_fsm.trot_walk()
    with pytest.raises(ValueError, match="positive"):
        gait_fsm.step(gait, gait_fsm.initial_state(gait), 0.0)
    with pytest.raises(ValueError, match=r"12 \(or 8\) finite"):
        FsmState.from_vector(np.full(8, np.nan))
    with pytest.raises(ValueError, match="horizon"):
        gait_fsm.contact_schedule(gait, gait_fsm.initial_state(gait), 0.01, 0)
    with pytest.raises(ValueError, match="command"):
        gait_reference.check_command(np.zeros(6))


# --- the system -------------------------------------------------------------------------


def standing_inputs(params, height=0.2):
    x18 = np.r_[0.0, 0.0, height, np.zeros(3), vec(np.eye(3)), np.zeros(3)]
    q = params.nominal_joint_angles()
    return x18, np.r_[q, np.zeros(12)]


def standing_scheduler(gait, start_time: float, horizon: int, dt_pred: float):
    """A GaitScheduler in a Simulator, its body and joint inputs fixed to the level
    nominal stance; returns ``(scheduler, simulator, context)``."""
    params = PantherParams()
    sched = GaitScheduler(params, GaitSchedulerConfig(gait=gait, start_time=start_time,
                                                      horizon=horizon, dt_pred=dt_pred))
    x18, joints = standing_inputs(params)
    sim = Simulator(sched)
    ctx = sim.get_mutable_context()
    sched.GetInputPort("body_state").FixValue(ctx, x18)
    sched.GetInputPort("joint_state").FixValue(ctx, joints)
    return sched, sim, ctx


def test_scheduler_ports():
    sched = GaitScheduler(config=GaitSchedulerConfig(horizon=6))
    sizes = {sched.get_input_port(i).get_name(): sched.get_input_port(i).size()
             for i in range(sched.num_input_ports())}
    assert sizes == {"body_state": 18, "joint_state": 24, "command": 7, "contact_detected": 4}
    outs = {sched.get_output_port(i).get_name(): sched.get_output_port(i).size()
            for i in range(sched.num_output_ports())}
    assert outs == {"contact_schedule": 24, "reference": gait_reference.reference_size(6),
                    "contact_state": 4, "gait_state": 12}
    assert gait_reference.reference_size(6) == 18 * 7 + 24 * 6


def test_scheduler_runs_the_fsm_and_reference():
    sched, sim, ctx = standing_scheduler(gait_fsm.trot_walk(), 0.1, 6, 0.08)
    cfg, params = sched.config, PantherParams()
    cmd = np.array([0.5, 0.0, 0.3, 0.19, 0.0, 0.05, 0.0])
    sched.GetInputPort("command").FixValue(ctx, cmd)
    sim.AdvanceTo(0.05)
    assert np.all(sched.GetOutputPort("contact_state").Eval(ctx) == 1.0)  # before start_time
    sim.AdvanceTo(0.1 + 0.35)
    # The update at t = 0.1 starts the gait; the state at 0.45 holds the updates up to
    # 0.449: 0.349 s into the trot, FL/HR in swing [0.3, 0.45).
    expected = run(gait_fsm.trot_walk(), 0.349)[-1]
    assert np.array_equal(expected.mode, [0.0, 1.0, 1.0, 0.0])
    assert np.array_equal(sched.GetOutputPort("contact_state").Eval(ctx), expected.mode)
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    assert g[4:8] == pytest.approx(gait_fsm.phase(cfg.gait, expected), abs=1e-9)
    ref = mpc_reference_fields(sched.GetOutputPort("reference").Eval(ctx),
                               sched.GetOutputPort("contact_schedule").Eval(ctx), 6)
    assert np.array_equal(ref["contact"][0], expected.mode > 0.5)
    mpc_ref = MpcReference(**ref)  # the fields of the RF-MPC core's reference
    assert mpc_ref.horizon == 6
    assert ref["p"][:, 2] == pytest.approx(np.full(7, 0.19))
    # U_d: the weight shared by the stance legs (5.5 kg, Table 2.1).
    assert ref["u"][:, 2::3].sum(axis=1) == pytest.approx(np.full(6, 5.5 * 9.81))
    assert np.all(ref["u"][~np.repeat(ref["contact"], 3, axis=1)] == 0.0)
    # Headings advance with the yaw rate; velocity along the heading at 0.5 m/s.
    yaws = np.array([gait_reference.yaw_of(R) for R in ref["R"]])
    assert np.diff(yaws) == pytest.approx(np.full(6, 0.3 * 0.08), abs=1e-9)
    assert np.linalg.norm(ref["v"], axis=1) == pytest.approx(np.full(7, 0.5))
    assert ref["R"][0] @ ref["w"][0] == pytest.approx([0.0, 0.0, 0.3])
    pitch = -np.arcsin(ref["R"][0][2, 0])
    assert pitch == pytest.approx(0.05)
    # The desired position moved at most max_position_error ahead of the (still) body.
    assert np.linalg.norm(ref["p"][0, :2]) <= cfg.max_position_error + 1e-9
    # Stance feet stay where they are; swing legs land on a foothold ahead of the hip.
    feet = ref["p_feet"]
    stance = np.where(expected.mode > 0.5)[0]
    for i in stance:
        assert feet[0, i, 2] == pytest.approx(params.foot_radius, abs=2e-3)
    swing = np.where(expected.mode < 0.5)[0]
    for i in swing:
        hip_x = params.hip_position(("FL", "FR", "HL", "HR")[i])[0]
        assert feet[0, i, 0] > hip_x  # forward velocity command: step ahead


def test_scheduler_rejects_nan_state():
    params = PantherParams()
    sched = GaitScheduler(params)
    ctx = sched.CreateDefaultContext()
    x18, joints = standing_inputs(params)
    x18[3] = np.nan
    sched.GetInputPort("body_state").FixValue(ctx, x18)
    sched.GetInputPort("joint_state").FixValue(ctx, joints)
    with pytest.raises(ValueError, match="NaN"):
        sched.GetOutputPort("reference").Eval(ctx)


def test_time_based_fsm_agrees_with_the_srb_runners_schedule():
    """The FSM stepped in time gives the same contacts as the time-based GaitSchedule of
    panther_drake.control.gait (used by the SRB-only runner)."""
    from panther_drake.control.gait import GaitSchedule

    for fsm_gait, schedule in ((gait_fsm.trot_walk(), GaitSchedule.trot(0.3, 0.15)),
                               (gait_fsm.bound(0.1, 0.16, event_based=False),
                                GaitSchedule.bound(0.1, 0.16))):
        states = run(fsm_gait, 0.9)
        for k in range(0, len(states), 7):
            t = k * DT
            assert np.array_equal(states[k].mode > 0.5, schedule.contact(t)), (fsm_gait, t)


def test_heading_keeps_a_commanded_yaw_offset():
    """With the body already turned by the commanded yaw offset, the desired heading
    stays put (it excludes the offset) instead of being dragged toward the body yaw."""
    from pydrake.systems.analysis import Simulator

    from panther_drake.math.so3 import rotation_from_euler_zyx
    from panther_drake.systems.gait import _YAW

    params = PantherParams()
    sched = GaitScheduler(params)
    sim = Simulator(sched)
    ctx = sim.get_mutable_context()
    x18, joints = standing_inputs(params)
    offset = 0.5  # rad, beyond max_yaw_error
    x18[6:15] = rotation_from_euler_zyx(0.0, 0.0, offset).ravel(order="F")
    sched.GetInputPort("body_state").FixValue(ctx, x18)
    sched.GetInputPort("joint_state").FixValue(ctx, joints)
    sched.GetInputPort("command").FixValue(ctx, [0, 0, 0, 0.2, 0, 0, offset])
    sim.AdvanceTo(0.05)
    heading = ctx.get_discrete_state(0).get_value()[_YAW]
    # The body's yaw is entirely the commanded offset: the heading is zero.
    assert abs(heading) < 1e-9


# --- phase lock and the bounding reference (Section 3.3.5) ------------------------------


def run_with_detections(gait, t_end, early_legs, early_phase, clock=True):
    """The event-based FSM where ``early_legs`` detect touchdown as soon as their swing
    phase reaches ``early_phase`` and the others at the nominal end of the swing;
    returns the touchdown times (s) per leg."""
    state = gait_fsm.initial_state(gait)
    touchdowns = [[] for _ in range(4)]
    for k in range(round(t_end / DT)):
        s = gait_fsm.phase(gait, state)
        swing = state.mode < 0.5
        td = swing & np.where(np.isin(np.arange(4), early_legs), s >= early_phase - 1e-9,
                              s >= 1.0 - 1e-9)
        nxt = gait_fsm.step(gait, state, DT, td.astype(float),
                            clock=(k + 1) * DT if clock else None)
        for i in np.flatnonzero((nxt.mode > 0.5) & swing):
            touchdowns[i].append((k + 1) * DT)
        state = nxt
    return [np.array(t) for t in touchdowns]


def test_phase_lock_keeps_the_bounding_pairs_half_a_period_apart():
    """Hind legs that always land at 80 % of their swing (16 ms early each cycle): without
    the phase lock the hind pair walks into the front pair's stance; with it the
    hind-to-front touchdown lag stays at the nominal half period (Table B.1 timing)."""
    gait = gait_fsm.bound_short_swing()
    assert gait.phase_lock == 1.0 and gait.event_based
    T = float(gait.period[0])

    def lag(touchdowns):
        front, hind = touchdowns[0], touchdowns[2]
        return np.array([np.min(np.mod(h - front[front <= h], T)) for h in hind[3:]])

    free = run_with_detections(gait, 3.0, early_legs=[2, 3], early_phase=0.8, clock=False)
    locked = run_with_detections(gait, 3.0, early_legs=[2, 3], early_phase=0.8)
    # Free: the lag shrinks by 0.2 * T_sw = 32 ms per cycle (mod T).
    assert np.ptp(lag(free)) > 0.1
    # Locked: a touchdown e early stretches the next swing to T_sw - e, landing at 80 % of
    # it, so e' = 0.2 e - 0.2 T_sw: a fixed point e = -0.04 s, not a drift.
    assert np.all(np.abs(lag(locked) - (0.5 * T - 0.04)) < 2e-3)
    # The front legs, landing on time, keep the nominal period.
    assert np.diff(locked[0]) == pytest.approx(np.full(len(locked[0]) - 1, T), abs=1.5e-3)


def test_phase_lock_stretch_is_the_clock_error_and_bounded():
    gait = gait_fsm.bound_short_swing()  # T_st 0.1, T_sw 0.16, phase_lock 1
    # FL at the end of its stance, 12 ms late against the clock (clock 0.112 at lift-off).
    s = FsmState(np.array([1.0, 0.0, 0.0, 1.0]), np.array([0.1 - DT, 0.0, 0.0, 0.0]))
    nxt = gait_fsm.step(gait, s, DT, np.zeros(4), clock=0.112)
    assert nxt.mode[0] == 0.0 and nxt.stretch[0] == pytest.approx(-0.012)
    assert gait_fsm.mode_duration(gait, nxt.mode, nxt.stretch)[0] == pytest.approx(0.148)
    # A lift-off 0.1 s late is clipped to max_swing_stretch (0.5) x 0.16 s.
    nxt = gait_fsm.step(gait, s, DT, np.zeros(4), clock=0.2)
    assert nxt.stretch[0] == pytest.approx(-0.08)
    # No clock: no stretch; the vector form round-trips.
    assert gait_fsm.step(gait, s, DT, np.zeros(4)).stretch[0] == 0.0
    v = nxt.to_vector()
    assert v.shape == (FsmState.SIZE,)
    assert np.array_equal(FsmState.from_vector(v).to_vector(), v)
    with pytest.raises(ValueError, match="phase_lock"):
        GaitParams(phase_lock=1.5)


def test_timeline_cycle_positions_follow_the_fsm():
    """The predicted cycle positions over the horizon equal those of the FSM stepped
    forward (time-based bound), and the stance phase is position / T_st."""
    gait = gait_fsm.bound(0.1, 0.16, event_based=False)
    states = run(gait, 0.6)
    for i in (0, 37, 123, 250, 480):
        contact, cycle = gait_fsm.timeline(gait, states[i], 0.01, 7)
        for k in range(7):
            later = states[i + 10 * k]
            expected = np.where(later.mode > 0.5, later.dwell, 0.1 + later.dwell)
            assert cycle[k] == pytest.approx(expected, abs=1e-6)
            assert np.array_equal(contact[k], later.mode)


def bound_reference_at(gait, bref, state, dt=0.025, n=7, command=None):
    params = PantherParams()
    x18, _ = standing_inputs(params)
    feet = np.array([params.hip_position(leg) - [0, 0, 0.19] for leg in
                     ("FL", "FR", "HL", "HR")])
    sched = gait_fsm.contact_schedule(gait, state, dt, n)
    cmd = command if command is not None else np.array([1.0, 0, 0, 0.2, 0, 0, 0])
    ref = gait_reference.build_reference(x18, cmd, np.zeros(2), 0.0, sched, state, gait,
                                         feet, dt, 5.5, params, bounding=bref)
    return mpc_reference_fields(ref, sched.ravel(), n)


def test_bounding_reference_in_the_fsm_reference():
    """X_d follows the planar orbit of Section 3.3.5 phased by the FSM; U_d is the Bezier
    force of each pair split between its legs, impulse-scaled (a period's average is the
    weight); w_B is the derivative of the reference pitch."""
    from panther_drake.math.so3 import log_so3
    from panther_drake.reference.bounding import BoundingReference

    gait = gait_fsm.bound_short_swing()
    bref = BoundingReference(t_stance=0.1, t_swing=0.16)
    states = run(gait, 0.26)
    # Front stance, 40 ms in: the cycle time is 0.04 s.
    st = states[40]
    assert gait_reference.bound_cycle_time(gait, st) == pytest.approx(0.04, abs=1e-9)
    ref = bound_reference_at(gait, bref, st)
    orbit = bref.orbit(0.04 + 0.025 * np.arange(8))
    pitch = np.array([log_so3(R)[1] for R in ref["R"]])
    assert pitch == pytest.approx(orbit[:, 2], abs=1e-9)
    assert ref["p"][:, 2] == pytest.approx(0.2 + orbit[:, 0] - bref.height, abs=1e-12)
    assert ref["v"][:, 2] == pytest.approx(orbit[:, 1])
    assert ref["w"][:, 1] == pytest.approx(orbit[:, 3])
    # theta_dot is the derivative of theta (central differences on a fine grid).
    tc = np.linspace(0.0, 0.26, 521)
    o = bref.orbit(tc)
    assert np.gradient(o[:, 2], tc)[5:-5] == pytest.approx(o[5:-5, 3], abs=0.05)
    # U_d now: FL and FR at stance phase 0.4 carry half of the pair's force each.
    half = 0.5 * bref.stance_force(np.array([0.4]))[0]
    assert ref["u"][0, [2, 5]] == pytest.approx([half, half])
    assert np.all(ref["u"][0, [8, 11]] == 0.0)
    assert np.all(ref["u"][~np.repeat(ref["contact"], 3, axis=1)] == 0.0)
    # Impulse scaling: U_d[0] averaged over one period (FSM stepped in time) is M g.
    total = [bound_reference_at(gait, bref, s, n=1)["u"][0, 2::3].sum() for s in states[:-1]]
    assert np.mean(total) == pytest.approx(5.5 * 9.81, rel=0.01)


def test_scheduler_bounding_reference_requires_a_bound():
    with pytest.raises(ValueError, match="bounding_reference needs a bound"):
        GaitScheduler(config=GaitSchedulerConfig(gait=gait_fsm.trot_run(),
                                                 bounding_reference=True))
    sched = GaitScheduler(config=GaitSchedulerConfig(gait=gait_fsm.bound_short_swing(),
                                                     bounding_reference=True, horizon=7,
                                                     dt_pred=0.025))
    assert sched.GetOutputPort("reference").size() == gait_reference.reference_size(7)


def test_scheduler_reports_the_phase_locked_swing_time():
    """Detections always on: each swing ends at phase 0.5 (early_touchdown_phase), 80 ms
    early; the next lift-off is then 80 ms early against the gait clock and that swing is
    stretched by the clipped 0.5 x 0.16 s = 80 ms, which gait_state reports (the swing
    controller's timing)."""
    sched, sim, ctx = standing_scheduler(gait_fsm.bound_short_swing(), 0.0, 7, 0.025)
    sched.GetInputPort("contact_detected").FixValue(ctx, np.ones(4))
    sim.AdvanceTo(0.30)  # FL: stance [0, 0.1), swing to 0.18, stance to 0.28, then swing
    g = sched.GetOutputPort("gait_state").Eval(ctx)
    assert g[0] == 0.0  # FL in swing
    assert g[8] == pytest.approx(0.16 + 0.08, abs=1e-9)
    assert g[4] == pytest.approx(0.02 / 0.24, abs=0.01)


# --- the float fast paths against the numpy reference functions -------------------------


def random_fsm_states(gait, rng, n=40):
    """States of the FSM run with random detections, plus random stretches."""
    states = run(gait, 0.9, touchdown=lambda t, s: (rng.random(4) < 0.3).astype(float))
    picks = [states[i] for i in rng.choice(len(states), n, replace=False)]
    return [FsmState(s.mode, s.dwell, rng.uniform(-0.05, 0.05, 4) * (s.mode < 0.5))
            for s in picks]


FAST_GAITS = [gait_fsm.trot_walk(), gait_fsm.trot_run(), gait_fsm.bound_short_swing(),
              gait_fsm.bound(event_based=False), gait_fsm.stand(),
              gait_fsm.custom([0.2, 0.25, 0.3, 0.22], [0.1, 0.12, 0.0, 0.15],
                              [0.0, 0.05, 0.31, 0.17], event_based=True)]


@pytest.mark.parametrize("gait", FAST_GAITS, ids=lambda g: g.name)
def test_fsm_float_paths_equal_the_reference_functions(gait):
    rng = np.random.default_rng(11)
    consts = gait_fsm.GaitConstants.of(gait)
    for state in random_fsm_states(gait, rng):
        lists = state.mode.tolist(), state.dwell.tolist(), state.stretch.tolist()
        for touchdown in (None, rng.random(4).round()):
            clock = float(rng.uniform(0.0, 3.0))
            ref = gait_fsm.step(gait, state, DT, touchdown, clock=clock)
            fast = gait_fsm.step_floats(consts, *lists, DT,
                                        None if touchdown is None else touchdown.tolist(),
                                        clock=clock)
            assert np.array_equal(np.concatenate(fast), ref.to_vector())
        contact, cycle = gait_fsm.timeline(gait, state, 0.025, 7)
        fast_contact, fast_cycle = gait_fsm.timeline_floats(consts, *lists, 0.025, 7)
        assert np.array_equal(np.reshape(fast_contact, (7, 4)), contact)
        assert np.reshape(fast_cycle, (7, 4)) == pytest.approx(cycle, abs=1e-15)
        g = gait_fsm.gait_state_floats(consts, *lists, started=True)
        if not gait.is_stand:
            assert g[4:8] == pytest.approx(gait_fsm.phase(gait, state), rel=1e-15)
            assert g[8:] == pytest.approx(
                gait_fsm.mode_duration(gait, state.mode, state.stretch), rel=1e-15)
    with pytest.raises(ValueError, match="positive"):
        gait_fsm.step_floats(consts, [1.0] * 4, [0.0] * 4, [0.0] * 4, 0.0)


def test_phase_lock_is_exercised_by_the_float_step():
    """The lift-off stretch of the float step equals the reference's (nonzero)."""
    gait = gait_fsm.bound_short_swing()
    consts = gait_fsm.GaitConstants.of(gait)
    state = FsmState(np.ones(4), np.full(4, 0.1 - 0.5 * DT), np.zeros(4))
    ref = gait_fsm.step(gait, state, DT, np.zeros(4), clock=0.137)
    fast = gait_fsm.step_floats(consts, [1.0] * 4, state.dwell.tolist(), [0.0] * 4, DT,
                                [0.0] * 4, clock=0.137)
    assert np.all(ref.mode == 0.0) and np.any(ref.stretch != 0.0)
    assert np.array_equal(np.concatenate(fast), ref.to_vector())


def random_body_state(rng):
    from panther_drake.math.so3 import rotation_from_euler_zyx

    R = rotation_from_euler_zyx(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi))
    return np.r_[rng.normal(scale=0.3, size=2), 0.2, rng.normal(scale=0.5, size=3),
                 vec(R), rng.normal(size=3)]


@pytest.mark.parametrize("gait, bounding, impulse", [
    (gait_fsm.trot_walk(), False, False), (gait_fsm.trot_run(), False, True),
    (gait_fsm.stand(), False, False), (gait_fsm.bound_short_swing(), True, False)],
    ids=["trot-walk", "trot-run-impulse", "stand", "bound-bounding-reference"])
def test_reference_float_paths_equal_the_numpy_reference(gait, bounding, impulse):
    from panther_drake.reference.bounding import BoundingReference

    rng = np.random.default_rng(5)
    params = PantherParams()
    bref = BoundingReference(t_stance=0.1, t_swing=0.16, height=0.2) if bounding else None
    for state in random_fsm_states(gait, rng, n=15):
        x18 = random_body_state(rng)
        cmd = np.r_[rng.normal(scale=0.5, size=3), 0.19, rng.normal(scale=0.1, size=3)]
        t_rem = rng.uniform(0.0, 0.3, 4)
        t_st = np.asarray(gait.t_stance, dtype=float)
        heading = float(rng.uniform(-np.pi, np.pi))
        clip = 0.05  # small: the clip is exercised
        assert gait_reference.footholds(x18, cmd, heading, t_rem, t_st, params, clip, 0.02) \
            == pytest.approx(gait_reference.footholds_numpy(
                x18, cmd, heading, t_rem, t_st, params, clip, 0.02), abs=1e-14)
        schedule = gait_fsm.contact_schedule(gait, state, 0.025, 7)
        feet = rng.normal(scale=0.2, size=(4, 3))
        args = (x18, cmd, x18[:2] + 0.01, heading, schedule, state, gait, feet, 0.025, 5.5,
                params, 0.15, 0.02, impulse, bref)
        fast = gait_reference.build_reference(*args)
        ref = gait_reference.build_reference_numpy(*args)
        assert fast.shape == ref.shape
        assert fast == pytest.approx(ref, rel=1e-13, abs=1e-13)
    with pytest.raises(ValueError, match="command"):
        gait_reference.footholds(x18, np.zeros(6), 0.0, t_rem, t_st, params, 0.1, 0.0)
    with pytest.raises(ValueError, match="t_remaining"):
        gait_reference.footholds(x18, cmd, 0.0, -t_rem, t_st, params, 0.1, 0.0)


def test_scheduler_state_outputs_equal_the_reference_functions():
    """contact_state, gait_state and contact_schedule (state output ports) are those of
    the FSM's reference functions of the scheduler's state, at every step of a bound with
    detections."""
    sched, sim, ctx = standing_scheduler(gait_fsm.bound_short_swing(), 0.02, 7, 0.025)
    cfg = sched.config
    detected = sched.GetInputPort("contact_detected").FixValue(ctx, np.zeros(4))
    rng = np.random.default_rng(3)
    seen_swing = False
    for k in range(1, 200):
        detected.GetMutableData().set_value(np.array((rng.random(4) < 0.2), dtype=float))
        sim.AdvanceTo(k * 2e-3)
        x = ctx.get_discrete_state(0).get_value()
        state = FsmState.from_vector(x[:12])
        started = x[12] > 0.5
        gait = cfg.gait if started else gait_fsm.stand()
        assert np.array_equal(sched.GetOutputPort("contact_state").Eval(ctx), state.mode)
        assert np.array_equal(sched.GetOutputPort("contact_schedule").Eval(ctx),
                              gait_fsm.contact_schedule(gait, state, 0.025, 7).ravel())
        g = sched.GetOutputPort("gait_state").Eval(ctx)
        if started:
            assert g[4:8] == pytest.approx(gait_fsm.phase(cfg.gait, state), rel=1e-15)
            assert g[8:] == pytest.approx(
                gait_fsm.mode_duration(cfg.gait, state.mode, state.stretch), rel=1e-15)
            seen_swing |= bool(np.any(state.mode < 0.5))
        else:
            assert np.array_equal(g, np.r_[np.ones(4), np.zeros(4), np.ones(4)])
    assert seen_swing
