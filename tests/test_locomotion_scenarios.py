"""The locomotion scenarios beyond the walking trot: the figure of a run's signals
(``--plot``), the flight-phase, touchdown and pose metrics, the running trot (Fig. 3.12), the
bound (Fig. 3.13) and the pose control (Fig. 3.9).  Each closed loop here
is short; the 10 s acceptance runs are marked slow."""

import numpy as np
import pytest

from panther_drake.sim import metrics as metrics_mod
from panther_drake.sim.locomotion import command_trajectory
from panther_drake.sim.run import run_scenario
from panther_drake.sim.scenario import (
    SCENARIOS,
    ScenarioError,
    VelocityCommandConfig,
    pose_waypoints,
)
from panther_drake.systems.rf_mpc import TABLE_B2, RfMpcControllerConfig
from panther_drake.viz.locomotion_plots import plot_locomotion

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic_logs(n: int = 200, dt: float = 0.005) -> dict:
    """Logs of a level body moving at 0.3 m/s in x, legs alternating in pairs."""
    t = np.arange(n) * dt
    body = np.zeros((n, 18))
    body[:, 0] = 0.3 * t
    body[:, 2] = 0.2
    body[:, 3] = 0.3
    body[:, 6:15] = np.eye(3).reshape(-1)
    sched = np.zeros((n, 4))
    on = (np.floor(t / 0.16) % 2) == 0
    sched[:, [0, 3]] = on[:, None]
    sched[:, [1, 2]] = ~on[:, None]
    forces = np.zeros((n, 12))
    forces[:, 2::3] = 27.0 * sched
    command = np.zeros((n, 7))
    command[:, 0], command[:, 3] = 0.3, 0.2
    return {"t": t, "true_body": body, "estimate": body + 0.01, "command": command,
            "forces": forces, "schedule": sched, "in_contact": sched > 0.5}


def test_plot_writes_png(tmp_path):
    path = plot_locomotion(synthetic_logs(), tmp_path / "sub" / "fig.png", title="synthetic")
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 20_000


def test_plot_with_the_scheduler_reference(tmp_path):
    logs = synthetic_logs()
    logs["reference"], logs["t_reference"] = logs["true_body"][::2].copy(), logs["t"][::2]
    path = plot_locomotion(logs, tmp_path / "ref.png")
    assert path.read_bytes().startswith(PNG_MAGIC)


def test_plot_window_and_without_true_contact(tmp_path):
    logs = synthetic_logs()
    del logs["in_contact"]
    path = plot_locomotion(logs, tmp_path / "w.png", window=(0.2, 0.6))
    assert path.read_bytes().startswith(PNG_MAGIC)


def test_plot_is_only_for_locomotion_scenarios(tmp_path):
    with pytest.raises(ScenarioError, match="only available for the locomotion"):
        run_scenario("stand", duration=0.1, plot=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_aerial_phase_metrics_closed_form():
    """Two 40 ms flights per 0.32 s cycle (the running trot's timing) at 1 ms samples."""
    dt, period = 1e-3, 0.32
    t = np.arange(0.0, 1.0, dt)
    phase = np.mod(t, 0.16)
    contact = np.zeros((t.size, 4), dtype=bool)
    stance = phase < 0.12 - 1e-9
    first = np.mod(t, period) < 0.16
    contact[:, 0] = contact[:, 3] = stance & first
    contact[:, 1] = contact[:, 2] = stance & ~first
    m = metrics_mod.aerial_phase_metrics(t, contact, period, start=0.0)
    assert len(m["aerial_phase_ms"]) == 3  # cycles [0, .32), [.32, .64), [.64, .96)
    assert m["aerial_phase_ms"] == pytest.approx([80.0] * 3, abs=1.5)
    assert m["aerial_phase_min_ms"] == pytest.approx(80.0, abs=1.5)
    assert m["aerial_time_fraction"] == pytest.approx(0.25, abs=0.01)
    stand = metrics_mod.aerial_phase_metrics(t, np.ones_like(contact), period, start=0.0)
    assert stand["aerial_phase_min_ms"] == 0.0 and stand["aerial_time_fraction"] == 0.0


def test_table_b2_columns():
    run = RfMpcControllerConfig(table="b2-trot-run").mpc_config()
    assert (run.horizon, run.dt, run.gamma) == (6, 0.05, 1.0)  # Table B.2, Exp. TrotRun
    assert run.q[2] == 2e4 and run.q_final[0] == 1e5
    bound = RfMpcControllerConfig(table="b2-bound").mpc_config()
    assert (bound.horizon, bound.dt, bound.gamma) == (7, 0.01, 0.8)  # Table B.2, Exp. Bound
    pose = RfMpcControllerConfig(table="b2-pose").mpc_config()
    assert (pose.horizon, pose.dt) == (6, 0.02)  # Table B.2, Exp. Pose/Balance
    assert set(TABLE_B2) == {"b2-pose", "b2-trot-run", "b2-bound"}


def test_trot_run_scenario_data():
    sc = SCENARIOS["trot-run"]().validate()
    gait = sc.gait_params()
    assert gait.t_stance == [0.12] * 4 and gait.t_swing == [0.2] * 4  # Table B.2, TrotRun
    assert sc.mpc.rate == 250.0 and sc.mpc.mpc_config().dt == 0.05
    assert sc.stack.scheduler.impulse_scaling


def test_trot_run_short_has_flight_phases(tmp_path):
    """1.2 s: the gait starts at 0.5 s; the full cycle from 0.82 s on is judged."""
    png = tmp_path / "run.png"
    m = run_scenario("trot-run", duration=1.2, plot=png)
    assert m["fell"] is False
    assert len(m["aerial_phase_ms"]) >= 1
    assert m["aerial_phase_min_ms"] >= 30.0
    assert m["final_base_height_m"] > 0.14
    assert png.read_bytes().startswith(PNG_MAGIC)


@pytest.mark.slow
def test_trot_run_10s_acceptance():
    """Aerial phases (all feet off >= 30 ms) in every cycle, no fall in 10 s."""
    m = run_scenario("trot-run")
    assert m["fell"] is False
    assert len(m["aerial_phase_ms"]) >= 25
    assert m["aerial_phase_min_ms"] >= 30.0
    assert m["velocity_rms_error_mps"] < 0.15


def test_pose_waypoints_and_command():
    rows = pose_waypoints(start=1.0, steps=((0, 0.02), (2, 0.1)), ramp=0.5, hold=1.0)
    assert rows == [[1.0, 0, 0, 0, 0], [1.5, 0.02, 0, 0, 0], [2.5, 0.02, 0, 0, 0],
                    [3.0, 0.02, 0, 0.1, 0], [4.0, 0.02, 0, 0.1, 0]]
    cmd = command_trajectory(VelocityCommandConfig(velocity=[0, 0, 0], pose_waypoints=rows),
                             0.2, duration=9.0)
    assert cmd.value(0.0).ravel() == pytest.approx([0, 0, 0, 0.2, 0, 0, 0])
    assert cmd.value(1.25).ravel() == pytest.approx([0, 0, 0, 0.21, 0, 0, 0])
    assert cmd.value(2.75).ravel() == pytest.approx([0, 0, 0, 0.22, 0, 0.05, 0])
    assert cmd.value(9.0).ravel() == pytest.approx([0, 0, 0, 0.22, 0, 0.1, 0])


def test_velocity_command_ramp():
    """The ramp: zero until start_time, linear to the target at |v| / acceleration, held."""
    config = VelocityCommandConfig(velocity=[0.4, -0.3, 0.2], start_time=1.0,
                                   acceleration=0.5)
    cmd = command_trajectory(config, 0.21, duration=5.0)
    assert config.ramp_end() == pytest.approx(2.0)  # |v| = 0.5 m/s at 0.5 m/s^2
    assert cmd.value(0.5).ravel() == pytest.approx([0, 0, 0, 0.21, 0, 0, 0])
    assert cmd.value(1.5).ravel() == pytest.approx([0.2, -0.15, 0.1, 0.21, 0, 0, 0])
    assert cmd.value(4.0).ravel() == pytest.approx([0.4, -0.3, 0.2, 0.21, 0, 0, 0])
    # A pure turn has no planar ramp: the yaw rate steps at start_time.
    turn = command_trajectory(VelocityCommandConfig(velocity=[0, 0, 0.5]), 0.2, 3.0)
    assert turn.value(0.99).ravel()[2] == 0.0
    assert turn.value(1.01).ravel()[2] == pytest.approx(0.5)


def test_pose_waypoints_are_validated():
    sc = SCENARIOS["pose"]()
    sc.command.pose_waypoints = [[1.0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0]]
    with pytest.raises(ScenarioError, match="increase"):
        sc.validate()
    sc.command.pose_waypoints = [[1.0, 0, 0, 0]]
    with pytest.raises(ScenarioError, match="rows of 5"):
        sc.validate()


def test_pose_metrics_closed_form():
    """A body that lags a height step by a constant 2 mm and pitches 0.01 rad too far."""
    t = np.arange(0.0, 2.0, 0.005)
    c = np.zeros((t.size, 7))
    c[:, 3] = np.where(t < 1.0, 0.2, 0.22)
    c[:, 5] = 0.1
    body = np.zeros((t.size, 18))
    body[:, 2] = c[:, 3] - 0.002
    p = 0.11
    R = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    body[:, 6:15] = R.reshape(-1, order="F")
    m = metrics_mod.pose_metrics(t, body, c, start=0.0)
    assert m["pose_height_rms_error"] == pytest.approx(0.002, abs=1e-9)
    assert m["pose_pitch_steady_max_error"] == pytest.approx(0.01, abs=1e-9)
    assert m["pose_yaw_rms_error"] == pytest.approx(0.0, abs=1e-9)
    # steady: [0.4, 1.0) and [1.4, 2.0)
    assert m["pose_steady_samples"] == pytest.approx(240, abs=2)


def test_pose_short_tracks_height_step():
    """2.1 s: the +2.5 cm height step (ramp 1.0-1.3 s, hold to 2.0 s), Table B.2 Pose."""
    m = run_scenario("pose", duration=2.1)
    assert m["fell"] is False
    assert m["pose_steady_samples"] > 0
    assert m["pose_height_steady_max_error"] < 0.01  # within 1 cm
    assert m["pose_pitch_steady_max_error"] < 0.05
    assert m["pose_yaw_steady_max_error"] < 0.05


@pytest.mark.slow
def test_pose_full_sequence_acceptance():
    """Height within 1 cm, pitch and yaw within 0.05 rad at steady state."""
    m = run_scenario("pose")
    assert m["fell"] is False
    assert m["pose_height_steady_max_error"] < 0.01
    assert m["pose_pitch_steady_max_error"] < 0.05
    assert m["pose_yaw_steady_max_error"] < 0.05


def test_touchdown_metrics_closed_form():
    t = np.arange(0.0, 1.0, 0.005)
    sched = np.zeros((t.size, 4))
    sched[(t >= 0.3) & (t < 0.5)] = 1.0
    sched[t >= 0.8] = 1.0
    det = np.zeros_like(sched)
    det[(t >= 0.295) & (t < 0.5), :2] = 1.0  # legs 0, 1 detected 5 ms before the switch
    det[t >= 0.7, 0] = 1.0  # 0.1 s early: not the switch's cause
    m = metrics_mod.touchdown_metrics(t, sched, det)
    assert m["touchdowns"] == 8
    assert m["touchdowns_on_detection"] == pytest.approx(2 / 8)


def test_bound_scenario_data():
    sc = SCENARIOS["bound"]().validate()
    gait = sc.gait_params()
    assert gait.event_based and gait.phase_lock == 1.0
    assert gait.t_stance == [0.1] * 4 and gait.t_swing == [0.16] * 4  # Tables B.2 / B.1
    assert gait.offset == [0.0, 0.0, 0.13, 0.13]
    assert sc.mpc.rate == 160.0 and sc.mpc.mpc_config().horizon == 7  # Table B.2, Exp. Bound
    assert sc.command.velocity == [1.0, 0.0, 0.0]  # chosen: 1 m/s
    assert sc.command.acceleration == 1.0  # Section 3.3.2
    assert sc.stack.scheduler.bounding_reference  # Section 3.3.5


def bound_run(duration: float):
    """The ``bound`` scenario for ``duration`` s: metrics, and from the logs the pitch
    range after the ramp (rad), the fraction of the FSM's touchdowns at which the foot
    is truly on the ground within 10 ms, the lags (s) from each front (FL) touchdown
    to the next hind (HL) one (half a period, 0.13 s, in a bound; 0 in a pronk), and the
    pitch range of the logged scheduler reference after the ramp (rad)."""
    import dataclasses

    from panther_drake.math.so3 import log_so3
    from panther_drake.sim.run import simulate_locomotion

    sc = dataclasses.replace(SCENARIOS["bound"](), duration=duration)
    m, handles = simulate_locomotion(sc)
    logs = handles.logs
    t, sched, contact = logs["t"], logs["schedule"] > 0.5, logs["in_contact"]
    after = t >= sc.command.ramp_end()
    pitch = np.array([log_so3(x[6:15].reshape(3, 3, order="F"))[1]
                      for x in logs["true_body"][after]])
    ref_pitch = np.array([log_so3(x[6:15].reshape(3, 3, order="F"))[1]
                          for x in logs["reference"][logs["t_reference"] >= sc.command.ramp_end()]])
    real, total = 0, 0
    for i in range(4):
        for k in np.flatnonzero(sched[1:, i] & ~sched[:-1, i]) + 1:
            near = np.abs(t - t[k]) <= 0.01
            total += 1
            real += bool(np.any(contact[near, i]))
    front, hind = (t[1:][sched[1:, i] & ~sched[:-1, i]] for i in (0, 2))
    lags = np.array([np.min(h - front[front < h]) for h in hind if np.any(front < h)])
    return m, float(np.ptp(pitch)), real / max(total, 1), lags, float(np.ptp(ref_pitch))


def test_bound_short_at_1mps_from_observer_touchdowns():
    """3 s of the bound (the 1 m/s command is reached at 2 s): it bounds at the
    commanded speed with the pitch oscillation of a bound, flight phases, every FSM
    touchdown from an observer detection and at a real foot contact."""
    m, pitch_range, real, lags, ref_range = bound_run(3.0)
    assert m["fell"] is False
    assert m["final_base_height_m"] > 0.14
    assert m["mean_velocity_after_ramp_mps"][0] > 0.9
    assert abs(m["mean_velocity_after_ramp_mps"][1]) < 0.1
    assert m["touchdowns"] >= 34  # 2.5 s of a 0.26 s cycle, 4 legs
    assert m["touchdowns_on_detection"] >= 0.97
    assert real >= 0.97
    assert m["aerial_phase_min_ms"] >= 30.0
    assert pitch_range > 0.2  # the reference orbit's is 0.47 rad (Section 3.3.5)
    assert 0.35 < ref_range < 0.5  # the logged reference is that orbit
    assert np.all(np.abs(lags - 0.13) < 0.02)  # still a bound, the pairs half a cycle apart


@pytest.mark.slow
def test_bound_10s_at_1mps_acceptance():
    """Bound 10 s at 1 m/s without falling, touchdowns from the observer."""
    m, pitch_range, real, lags, _ = bound_run(10.0)
    assert m["fell"] is False
    assert m["mean_velocity_after_ramp_mps"][0] >= 0.95
    assert m["velocity_rms_error_mps"] < 0.15
    assert m["touchdowns"] >= 130
    assert m["touchdowns_on_detection"] == 1.0
    assert real == 1.0
    assert m["aerial_phase_min_ms"] >= 30.0
    assert m["max_abs_roll_rad"] < 0.05
    assert pitch_range > 0.2
    assert np.all(np.abs(lags - 0.13) < 0.02)  # a bound to the end, not a pronk
