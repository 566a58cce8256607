"""The squat jump (Section 2.6): the point-mass TO (its dynamics by independent integration,
its torque and speed limits against the model's kinematics, the apex, a failure with the
solver's status, the cache), what Table 2.1's limits allow, the maneuver phase machine and
the landing reference in closed form; and the jump on the full plant with the estimator and
the contact observer in the loop (slow)."""

import dataclasses
import math

import numpy as np
import pytest

from panther_drake.control import maneuver as phases
from panther_drake.errors import TrajectoryOptimizationError
from panther_drake.reference.squat_jump import (
    JumpOptimizationError,
    knee_moment_arm,
    optimize_squat_jump,
    squat_jump_setup,
)
from panther_drake.robots import kinematics
from panther_drake.robots.loading import panther_model

MODEL = panther_model()
G = 9.81


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("to_cache")


@pytest.fixture(scope="module")
def plan(cache):
    return optimize_squat_jump(squat_jump_setup(MODEL), "target", cache_dir=cache)


def test_plan_obeys_its_dynamics_limits_and_apex(plan):
    s = plan.setup
    assert plan.status == "kSolutionFound"
    assert s.mass == pytest.approx(5.5) and s.knee_torque_limit == 9.811  # Table 2.1
    assert s.knee_speed_limit == 33.4  # Table 2.1
    # Independent integration of m z_dd = F - m g: RK4 on the sampled force, ten steps per
    # knot interval (the force is linear between knots, so RK4 is exact there).
    z, zd = s.crouch_height, 0.0
    for t0, t1 in zip(plan.t[:-1], plan.t[1:], strict=True):
        for tk in np.linspace(t0, t1, 11)[:-1]:
            dt = (t1 - t0) / 10

            def acc(tt):
                return plan.sample(tt)[2] / s.mass - G

            a1, a2, a4 = acc(tk), acc(tk + dt / 2), acc(tk + dt)
            z += dt * zd + dt * dt * (a1 + 2 * a2) / 6
            zd += dt * (a1 + 4 * a2 + a4) / 6
    zs, zds, _ = plan.sample(plan.duration)
    assert z == pytest.approx(zs, abs=1e-12) and zd == pytest.approx(zds, abs=1e-12)
    assert plan.force[0] == pytest.approx(s.weight) and plan.force[-1] == pytest.approx(0.0)
    assert plan.apex_height == pytest.approx(0.7, abs=1e-6)  # Section 2.6.2's 0.7 m
    tau, w = plan.knee_loads()
    assert np.max(tau) <= s.torque_fraction * 9.811 + 1e-6
    assert np.max(w) <= s.speed_fraction * 33.4 + 1e-6
    assert np.all(plan.z >= s.crouch_height - 1e-9)  # no counter-movement below the crouch


@pytest.mark.parametrize("r", [0.06, 0.12, 0.19, 0.25])
def test_knee_moment_arm_against_the_leg_jacobian(r):
    """The knee torque of a vertical foot force with the foot below the hip, and the knee
    speed of a vertical hip speed, from the model's kinematics and Jacobian."""
    s = squat_jump_setup(MODEL)
    hip = MODEL.hip_positions_B[0]
    q = kinematics.inverse_kinematics(MODEL.legs, 0, hip - np.array([0.0, 0.0, r]),
                                      MODEL.nominal_joint_angles[:3])
    J = kinematics.compute_leg_kinematics(MODEL.legs, np.r_[q, np.zeros(9)],
                                          np.zeros(12))["J"][0]
    z = r + s.foot_radius + s.hip_height_B
    tau = J.T @ np.array([0.0, 0.0, 1.0])
    assert abs(tau[2]) == pytest.approx(knee_moment_arm(s, z), rel=1e-9)
    assert abs(tau[1]) < 1e-9  # the hip carries none of it
    # The foot fixed, the hip moving up at 1 m/s: J q_dot = [0, 0, -1].
    q_dot = np.linalg.solve(J[[0, 2]][:, 1:], np.array([0.0, -1.0]))
    assert abs(q_dot[1]) == pytest.approx(1.0 / knee_moment_arm(s, z), rel=1e-9)


def test_an_unreachable_apex_fails_with_the_solvers_status(cache):
    setup = squat_jump_setup(MODEL, apex=0.95)
    before = set(cache.glob("*"))
    with pytest.raises(JumpOptimizationError, match="did not converge: k") as e:
        optimize_squat_jump(setup, "target", cache_dir=cache)
    assert isinstance(e.value, TrajectoryOptimizationError)
    assert set(cache.glob("*")) == before  # nothing cached


def test_cache_returns_the_same_plan(plan, cache):
    again = optimize_squat_jump(squat_jump_setup(MODEL), "target", cache_dir=cache)
    assert again.from_cache
    np.testing.assert_array_equal(again.z, plan.z)
    assert again.solve_time == plan.solve_time


def test_what_table_2_1_allows(cache):
    """At the full Table 2.1 limits the CoM rises to 0.82 m at most; with the legs in the
    0.21 m landing posture (CoM 0.22 m above the feet) that is 0.60 m of foot clearance."""
    best = optimize_squat_jump(squat_jump_setup(MODEL, torque_fraction=1.0), "max",
                               cache_dir=cache)
    assert 0.81 < best.apex_height < 0.83
    assert best.apex_height - 0.22 < 0.7
    tau, w = best.knee_loads()
    assert np.max(w) == pytest.approx(33.4, abs=1e-5)  # the speed limit binds at lift-off
    assert np.max(tau) == pytest.approx(9.811, abs=1e-5)


@pytest.mark.xfail(raises=JumpOptimizationError, strict=True,
                   reason="Table 2.1's knee torque (9.811 N m) and speed (33.4 rad/s) limits "
                          "give at most a 0.82 m CoM apex: a 0.7 m foot clearance with the "
                          "landing posture needs 0.92 m")
def test_a_0_7_m_foot_clearance_at_table_2_1_limits(cache):
    optimize_squat_jump(squat_jump_setup(MODEL, torque_fraction=1.0, apex=0.92), "target",
                        cache_dir=cache)


TIMING = phases.ManeuverTiming(0.5, np.array([0.1, 0.2]),
                               np.array([[1.0, 1, 1, 1], [0, 0, 1, 1]]), 0.3, 0.5, 1.5, 1,
                               True)


def test_phase_machine_time_and_event_guards():
    s = phases.initial_state()
    no, yes = np.zeros(4), np.array([0.0, 1.0, 0.0, 0.0])
    s = phases.maneuver_step(TIMING, s, 0.499, yes)
    assert s[0] == 0
    s = phases.maneuver_step(TIMING, s, 0.5, no)
    assert s[0] == 1 and s[1] == 0.5
    s = phases.maneuver_step(TIMING, s, 0.6, no)
    assert s[0] == 2 and s[1] == pytest.approx(0.6)
    s = phases.maneuver_step(TIMING, s, 0.7, no)
    assert s[0] == 3 and s[3] == pytest.approx(0.7)  # flight, lift-off latched
    s2 = phases.maneuver_step(TIMING, s, 0.7 + 0.149, yes)  # before half the flight
    assert s2[0] == 3
    s2 = phases.maneuver_step(TIMING, s, 0.7 + 0.15, yes)
    assert s2[0] == 4 and s2[2] == pytest.approx(0.85)  # touchdown on the detection
    s3 = phases.maneuver_step(TIMING, s, 0.7 + 0.449, no)
    assert s3[0] == 3
    s3 = phases.maneuver_step(TIMING, s, 0.7 + 0.45, no)
    assert s3[0] == 4  # no detection: landing at 1.5 times the flight
    for phase, contact, stance in ((0, 1, 1), (2, [0, 0, 1, 1], [0, 0, 1, 1]), (3, 0, 0),
                                   (4, 1, 1)):
        c, st = phases.contact_flags(TIMING, phase)
        np.testing.assert_array_equal(c, np.broadcast_to(contact, 4))
        np.testing.assert_array_equal(st, np.broadcast_to(stance, 4))
    impedance = TIMING._replace(landing_stance=False)
    np.testing.assert_array_equal(phases.contact_flags(impedance, 4)[1], 0.0)
    pred = phases.predicted_contact(TIMING, phases.maneuver_step(
        TIMING, phases.initial_state(), 0.55, no), 0.55, 0.05, 7)
    np.testing.assert_array_equal(pred[:, 0], [1, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(pred[:, 2], [1, 1, 1, 0, 0, 0, 0])


def test_landing_reference_stops_over_the_stroke():
    prof = phases.LandingProfile(0.1, 0.2, 0.5, 0.5)
    p_td, v_td = np.array([0.1, 0.0, 0.22]), np.array([0.2, 0.0, -3.0])
    m = MODEL.mass
    t_stop = 2 * 0.1 / 3.0
    p, v, f = phases.landing_reference(p_td, v_td, 0.0, m, G, prof)
    np.testing.assert_allclose(v, v_td)
    np.testing.assert_allclose(f, m * (np.array([0, 0, G]) - v_td / t_stop), rtol=1e-12)
    p, v, f = phases.landing_reference(p_td, v_td, t_stop - 1e-9, m, G, prof)
    np.testing.assert_allclose(p, p_td + 0.5 * v_td * t_stop, atol=1e-8)
    assert p_td[2] - p[2] == pytest.approx(0.1, abs=1e-8)  # the stroke
    np.testing.assert_allclose(v, 0.0, atol=1e-6)
    p, v, f = phases.landing_reference(p_td, v_td, t_stop + 0.5, m, G, prof)
    assert p[2] == pytest.approx(0.2) and f[2] == pytest.approx(m * G)


@pytest.mark.slow
def test_squat_jump_on_the_full_plant():
    """Section 2.6.2 / Figs. 2.10-2.12 with the estimator and the observer in the loop:
    the robot leaves the ground, its CoM reaches 0.69 m (the thesis: 0.7 m), it lands on
    the observer's touchdown without falling, level within 0.15 rad, its x-y speed below
    0.1 m/s within 1 s, its joint torques within Table 2.1.  With ideal motors (the full
    torque up to Table 2.1's speed, the point-mass TO's box limits): with the motors'
    torque-speed line see :func:`test_squat_jump_with_the_motors_torque_speed_line`."""
    from panther_drake.sim.run import simulate_squat_jump
    from panther_drake.sim.scenario import SquatJumpScenario

    scenario = SquatJumpScenario()
    scenario = dataclasses.replace(scenario, plant=dataclasses.replace(
        scenario.plant, motor_torque_speed=False))
    m, _ = simulate_squat_jump(scenario)
    assert m["jumped"] and m["flight_time_s"] > 0.5
    assert m["jumping_height_m"] > 0.68
    assert m["peak_foot_clearance_m"] > 0.44
    assert not m["fell"]
    assert m["landing_max_abs_roll_rad"] < 0.15 and m["landing_max_abs_pitch_rad"] < 0.15
    assert m["landing_xy_settle_time_s"] is not None and m["landing_xy_settle_time_s"] <= 1.0
    assert m["torques_within_limits"]
    assert 0.0 <= m["touchdown_detection_delay_s"] <= 0.01  # the observer's touchdown
    assert m["takeoff_angular_velocity_rad_s"] < 0.3
    assert m["qp_fallbacks"] == 0
    assert abs(m["final_base_height_m"] - 0.2) < 0.01  # back at the standing height
    assert m["max_apex_table_2_1_limits_m"] < m["com_apex_for_0.7_m_clearance_m"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "the point-mass TO plans the push to 33.1 rad/s at the knee within Table 2.1's box "
    "limits, where the DC motor's torque-speed line (zero torque at 33.4 rad/s) leaves "
    "almost none: on the default plant the CoM peaks at 0.464 m (0.688 m with ideal "
    "motors), the feet 0.239 m clear (0.465 m)"))
def test_squat_jump_with_the_motors_torque_speed_line():
    """The squat jump on the default plant, the motors' torque-speed line on."""
    from panther_drake.sim.run import simulate_squat_jump
    from panther_drake.sim.scenario import SquatJumpScenario

    m, _ = simulate_squat_jump(SquatJumpScenario())
    assert m["jumped"] and not m["fell"]
    assert m["jumping_height_m"] > 0.68


def test_scenario_bad_values_are_one_line_errors():
    from panther_drake.sim.scenario import ScenarioError, SquatJumpConfig, SquatJumpScenario

    with pytest.raises(ScenarioError, match="apex_height"):
        SquatJumpScenario(jump=SquatJumpConfig(apex_height=0.05)).validate()
    with pytest.raises(ScenarioError, match="torque_fraction"):
        SquatJumpScenario(jump=SquatJumpConfig(torque_fraction=1.5)).validate()
    with pytest.raises(ScenarioError, match="solver"):
        SquatJumpScenario(jump=SquatJumpConfig(solver="fmincon")).validate()
    assert dataclasses.replace(SquatJumpScenario(), duration=1.0).validate().duration == 1.0
    assert math.isfinite(SquatJumpScenario().t_start)


def _panther(*args, cwd=None):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "panther_drake.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_cli_a_non_converged_to_exits_1_and_bad_input_2(tmp_path):
    (tmp_path / "high.yaml").write_text("jump: {apex_height: 0.95}\n")
    result = _panther("sim", "squat-jump", "--config", "high.yaml", cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    lines = [x for x in result.stderr.strip().splitlines()
             if not x.startswith(("INFO:", "WARNING:"))]
    assert len(lines) == 1 and "did not converge: kInfeasible" in lines[0]
    assert "Traceback" not in result.stderr
    (tmp_path / "bad.yaml").write_text("jump: {torque_fraction: 2.0}\n")
    result = _panther("sim", "squat-jump", "--config", "bad.yaml", cwd=tmp_path)
    assert result.returncode == 2 and "torque_fraction" in result.stderr


@pytest.mark.slow
def test_cli_squat_jump_recording_and_plot(tmp_path):
    import base64
    import json
    import re

    result = _panther("sim", "squat-jump", "--record", "j.html", "--plot", "j.png",
                      "--metrics", "j.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    m = json.loads((tmp_path / "j.json").read_text())
    assert m["jumping_height_definition"] == "peak CoM height above the ground"
    assert (tmp_path / "j.png").stat().st_size > 10_000
    html = (tmp_path / "j.html").read_text()
    data = b"".join(base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html))
    for name in (b"FL_thigh", b"contact_forces", b"reference_ghost", b"animation"):
        assert name in data
