"""Executing an MICP plan on R1's Drake plant (Fig. 4.6): tracking, goal, torques, contact;
the jump controller's closed-form model of R1 against MultibodyPlant."""

import base64
import dataclasses
import re

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from panther_drake.control.r1_jump import (
    FLIGHT,
    STANCE,
    R1JumpControllerConfig,
    R1JumpLaw,
    stance_torque,
    swing_target,
)
from panther_drake.planning.micp.cspace import CSpaceConfig
from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
from panther_drake.planning.plan import A_G, JumpPlan
from panther_drake.planning.terrains import micp_terrain
from panther_drake.robots import hopper_r1, loading
from panther_drake.robots.hopper_r1 import (
    HopperR1Params,
    foot_position,
    inertial_constants,
    rigid_body_terms,
    system_com,
)
from panther_drake.sim.r1_execute import execute_plan, plan_pose, record_plan_motion


@pytest.fixture(scope="module")
def step_plan():
    terrain = micp_terrain("step_up")
    cfg = R1PlanConfig(n_jumps=1, formulation="hull", n_nodes=4, bezier_order=3,
                       t_air_step=0.1, objective="goal_l1",
                       cspace=CSpaceConfig(n_angle=3, n_radius=1))
    # SCIP: Drake's B&B needs minutes with the flight clearance's binaries.
    plan, _ = plan_r1(terrain, cfg, solver="scip", time_limit=120)
    assert plan is not None
    return terrain, plan


def test_step_up_executes_to_goal(step_plan):
    """The controller's tracking with ideal motors (the full torque at any speed)."""
    terrain, plan = step_plan
    m = execute_plan(plan, terrain, motor=False)
    print({k: m[k] for k in ("com_rms_deviation_m", "com_max_deviation_m", "max_abs_torque")})
    assert m["reached_goal"] and not m["fell"]
    assert m["stances_reached"] == 2
    assert m["max_abs_torque"] <= m["torque_limit"] + 1e-9
    # Inverse-dynamics stance and retracting swing: ~5 mm RMS, ~1 cm max (was 3.7 / 8.6 cm).
    assert m["com_rms_deviation_m"] < 0.015
    assert m["com_max_deviation_m"] < 0.03
    # The knee observer (2.18) detected the landing near the planned touchdown.
    (td,) = m["touchdown_times"]
    assert td is not None and abs(td - plan.stances[1].t_touchdown) < 0.02


def test_step_up_with_the_motors_torque_speed_line(step_plan):
    """The default plant's motors lose torque with speed: the plan's push asks more torque at
    speed than the line gives (its post-check says so), the execution reaches the goal with
    a coarser track (measured 3.4 cm RMS, 6.9 cm max, against 0.5 / 1.4 cm with ideal
    motors) and never exceeds the no-load speed."""
    terrain, plan = step_plan
    check = plan.info["verification"]["joint_speed"]
    assert check["within_speed_limit"] and check["max_torque_speed_ratio"] > 1.0
    m = execute_plan(plan, terrain)
    assert m["motor_torque_speed"] and m["reached_goal"] and not m["fell"]
    assert m["within_speed_limit"] and m["max_joint_speed_rad_s"] <= m["speed_limit_rad_s"]
    ideal = execute_plan(plan, terrain, motor=False)
    assert m["com_rms_deviation_m"] > 2 * ideal["com_rms_deviation_m"]  # the line matters
    assert m["com_rms_deviation_m"] < 0.045


def _animation_bytes(html) -> int:
    """Size (bytes) of the Meshcat ``set_animation`` command(s) embedded in a static HTML
    recording (base64 msgpack blobs), 0 if there is none."""
    blobs = re.findall(r'fetch\("data:[^;]*;base64,([A-Za-z0-9+/=]+)"\)', html.read_text())
    return sum(len(d) for d in map(base64.b64decode, blobs) if b"set_animation" in d)


def test_execute_writes_recording(step_plan, tmp_path):
    """``record=`` writes a standalone Meshcat HTML of the simulated run."""
    terrain, plan = step_plan
    html = tmp_path / "run.html"
    m = execute_plan(plan, terrain, record=html)
    assert m["reached_goal"]
    assert html.read_text()[:200].lstrip().lower().startswith("<!doctype html")
    assert _animation_bytes(html) > 10_000  # frames of the whole run, not an empty clip


def test_plan_motion_recording_and_pose(step_plan, tmp_path):
    """The kinematic playback keeps the foot on the planned foothold in stance and writes a
    non-trivial HTML recording."""
    terrain, plan = step_plan
    p = HopperR1Params(total_mass=plan.mass)
    lift = np.array([0.0, p.foot_radius])
    for s in plan.stances:
        for tl in np.linspace(0.0, s.duration, 5):
            hip, qj = plan_pose(plan, s.t_touchdown + tl, p)
            np.testing.assert_allclose(hip + foot_position(qj, p), s.foot + lift, atol=1e-9)
    t_mid = 0.5 * (plan.stances[0].t_liftoff + plan.stances[1].t_touchdown)
    hip, qj = plan_pose(plan, t_mid, p)
    assert hip[1] + foot_position(qj, p)[1] > plan.stances[0].foot[1] + 0.02  # foot in the air
    html = tmp_path / "plan.html"
    rec = record_plan_motion(plan, terrain, html)
    assert rec["frames"] >= 64 * plan.duration
    assert html.stat().st_size == rec["bytes"] > 100_000
    assert _animation_bytes(html) > 10_000
    with pytest.raises(ValueError):
        record_plan_motion(plan, terrain, html, fps=0.0)


def test_massless_leg_map_tracks_worse(step_plan):
    """The thesis' ``tau = -J^T u`` ignores the legs' and rotors' inertia: the same plan,
    same swing, tracks worse than with the plant-side inverse dynamics."""
    terrain, plan = step_plan
    foot_r = HopperR1Params().foot_radius
    m_id = execute_plan(plan, terrain)
    m_jt = execute_plan(plan, terrain, controller=R1JumpControllerConfig(
        com_offset=foot_r, inverse_dynamics=False))
    assert m_jt["reached_goal"]
    assert m_id["com_rms_deviation_m"] < m_jt["com_rms_deviation_m"]


def test_swing_target_retracts_from_liftoff_to_touchdown(step_plan):
    _, plan = step_plan
    clearance = R1JumpControllerConfig().swing_clearance
    a, b = plan.stances
    p_lo = a.foot - a.liftoff_state(plan.mass)[0]
    p_td = b.foot - b.com_touchdown
    T = plan.flight_times()[0]
    p0, v0 = swing_target(plan, 0, 0.0, clearance)
    np.testing.assert_allclose(p0, p_lo, atol=1e-12)
    assert v0[1] > 0  # the foot leaves the ground upwards
    np.testing.assert_allclose(swing_target(plan, 0, T, clearance)[0], p_td, atol=1e-12)
    np.testing.assert_allclose(swing_target(plan, 0, 2 * T, clearance)[0], p_td, atol=1e-12)
    mid = swing_target(plan, 0, T / 2, clearance)[0]
    assert mid[1] == pytest.approx((p_lo[1] + p_td[1]) / 2 + clearance)


def _law(plan, terrain, **config):
    p = HopperR1Params(total_mass=plan.mass)
    segs = [terrain.segments[terrain.segment_index(s.foot[0])] for s in plan.stances]
    cfg = R1JumpControllerConfig(com_offset=p.foot_radius, **config)
    return R1JumpLaw.make(plan, p, [s.normal for s in segs], [s.mu for s in segs], cfg), p


def test_swing_reference_meets_the_planned_foothold(step_plan):
    """In the world frame (default) the swing foot's target at the planned touchdown is the
    planned foothold (sphere centre foot_radius above it) whatever the CoM's error; relative
    to the actual CoM it carries that error into the touchdown."""
    terrain, plan = step_plan
    law, p = _law(plan, terrain)
    law_rel, _ = _law(plan, terrain, swing_in_world=False)
    b = plan.stances[1]
    T = plan.flight_times()[0]
    qj = hopper_r1.inverse_kinematics(b.foot - b.com_touchdown, p)
    err = np.array([0.02, -0.015])  # the robot 2 cm ahead of and 1.5 cm below the plan
    x = np.array([*(b.com_touchdown + err), *qj, *b.vel_touchdown, 0.0, 0.0])
    foothold = b.foot + np.array([0.0, p.foot_radius])
    for tf in (T, T + 0.01):
        p_des, _ = law.swing_reference(tf, 0, x)
        np.testing.assert_allclose(x[:2] + p_des, foothold, atol=1e-12)
    p_rel, _ = law_rel.swing_reference(T, 0, x)
    com = system_com(x, p)[0]
    np.testing.assert_allclose(x[:2] + p_rel, com + b.foot - b.com_touchdown, atol=1e-12)
    assert np.linalg.norm(x[:2] + p_rel - foothold) > 0.02


def test_jump_law_phases(step_plan):
    """R1JumpLaw.update: the stance ends after its planned duration; in flight the knee's
    momentum residual (2.18) starts the next stance only after min_flight_fraction of the
    planned flight, and logs the touchdown time."""
    terrain, plan = step_plan
    law, p = _law(plan, terrain)
    s0 = plan.stances[0]
    qj = hopper_r1.inverse_kinematics(s0.foot - s0.com_touchdown, p)
    x = np.array([*s0.com_touchdown, *qj, 0.0, 0.0, 0.0, 0.0])
    xs = law.initial_state()
    assert xs[1] == STANCE and np.isnan(xs[9])
    xs = law.update(s0.duration - 1e-3, xs, x)
    assert xs[1] == STANCE
    t_lo = s0.duration
    xs = law.update(t_lo, xs, x)
    assert xs[0] == 0 and xs[1] == FLIGHT and xs[2] == t_lo
    kick = x.copy()
    kick[7] = 10.0  # a sudden knee rate no torque explains: residual K_I I dq >> r_th
    T = plan.flight_times()[0]
    early = law.update(t_lo + 0.5 * law.config.min_flight_fraction * T, xs, kick)
    assert early[1] == FLIGHT
    t_td = t_lo + law.config.min_flight_fraction * T + 1e-3
    late = law.update(t_td, xs, kick)
    assert late[0] == 1 and late[1] == STANCE and late[9] == pytest.approx(t_td)


def _r1_plant(params):
    plant = MultibodyPlant(0.0)
    model = loading.load_hopper_r1(plant, params)
    plant.Finalize()
    idx = loading.position_indices(plant, model, hopper_r1.JOINT_NAMES)
    return plant, plant.CreateDefaultContext(), model, idx


def _plant_terms(plant, ctx, model, idx, x):
    """M, C v, tau_g, foot and CoM Jacobians and biases (world x, z rows) from the plant,
    in the order [x, z, q_hip, q_knee]."""
    q, v = np.zeros(4), np.zeros(4)
    q[idx], v[idx] = x[:4], x[4:]
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    w, wrt, rows = plant.world_frame(), JacobianWrtVariable.kV, [0, 2]
    foot = plant.GetFrameByName("foot", model)
    Jf = plant.CalcJacobianTranslationalVelocity(ctx, wrt, foot, np.zeros(3), w, w)[rows]
    bf = plant.CalcBiasTranslationalAcceleration(ctx, wrt, foot, np.zeros(3), w, w)[rows, 0]
    Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, [model], wrt, w, w)[rows]
    bc = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, [model], wrt, w, w)[rows]
    com = plant.CalcCenterOfMassPositionInWorld(ctx, [model])[rows]
    vcom = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx, [model])[rows]
    M, c = plant.CalcMassMatrix(ctx), plant.CalcBiasTerm(ctx)
    g = plant.CalcGravityGeneralizedForces(ctx)
    return (M[np.ix_(idx, idx)], c[idx], g[idx], Jf[:, idx], bf, Jc[:, idx], bc, com, vcom)


def _states(n, seed=0):
    """R1 states: knee bent (backward) or nearly straight, any hip angle, fast joints."""
    rng = np.random.default_rng(seed)
    return [np.array([rng.uniform(-1, 1), rng.uniform(0, 1), rng.uniform(-np.pi, np.pi),
                      rng.uniform(-2.8, -0.05), *rng.uniform(-3, 3, 2), *rng.uniform(-30, 30, 2)])
            for _ in range(n)]


@pytest.mark.parametrize("params", [HopperR1Params(), HopperR1Params.chapter5()],
                         ids=["chapter4", "chapter5"])
def test_closed_form_dynamics_match_multibody_plant(params):
    """rigid_body_terms and system_com (the controller's model of R1) against MultibodyPlant on
    the URDF of the same parameters: mass matrix with reflected rotor inertia, Coriolis
    and gravity forces, foot and CoM Jacobians and bias accelerations."""
    plant, ctx, model, idx = _r1_plant(params)
    k = inertial_constants(params)
    for x in _states(20):
        ref = _plant_terms(plant, ctx, model, idx, x)
        ours = rigid_body_terms(x[2:4].copy(), x[6:8].copy(), k)
        for name, a, b in zip(("M", "c", "g", "Jf", "bf", "Jc", "bc"), ours, ref[:7], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)
        com, vcom = system_com(x, params)
        np.testing.assert_allclose(com, ref[7], atol=1e-12)
        np.testing.assert_allclose(vcom, ref[8], atol=1e-12)


def test_stance_torque_gives_the_commanded_com_acceleration():
    """With the torques of stance_torque and the foot held on the ground (a contact force
    f, no foot acceleration), the plant's own equations of motion give the whole-robot CoM
    the commanded acceleration, and f is m (a - a_g): the GRF the controller commands."""
    params = HopperR1Params()
    plant, ctx, model, idx = _r1_plant(params)
    k = inertial_constants(params)
    rng = np.random.default_rng(1)
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = 1.0
    for x in _states(20, seed=2):
        a_com = rng.uniform(-20, 20, 2)
        tau = stance_torque(x, a_com, k)
        assert tau is not None
        M, c, g, Jf, bf, Jc, bc, _, _ = _plant_terms(plant, ctx, model, idx, x)
        # [M  -Jf^T] [vdot]   [g + B tau - c]
        # [Jf   0  ] [f   ] = [-bf          ]
        K = np.block([[M, -Jf.T], [Jf, np.zeros((2, 2))]])
        sol = np.linalg.solve(K, np.concatenate([g + B @ tau - c, -bf]))
        vdot, f = sol[:4], sol[4:]
        np.testing.assert_allclose(Jc @ vdot + bc, a_com, atol=1e-9)
        np.testing.assert_allclose(f, params.total_mass * (a_com - A_G), atol=1e-9)


def test_stance_torque_declines_the_straight_leg():
    """At the straight-leg singularity the foot and CoM Jacobians are dependent: no inverse
    dynamics (the controller falls back to -J^T u)."""
    k = inertial_constants(HopperR1Params())
    assert stance_torque(np.array([0.0, 0.28, 0.3, 0.0, 0, 0, 0, 0]), np.zeros(2), k) is None
    assert stance_torque(np.array([0.0, 0.2, 0.3, -1.0, 0, 0, 0, 0]), np.zeros(2), k) is not None


def test_execute_rejects_bad_plans(step_plan):
    terrain, plan = step_plan
    with pytest.raises(ValueError):
        execute_plan(plan, terrain, HopperR1Params(total_mass=2.0))
    s = plan.stances[1]
    off = dataclasses.replace(s, foot=np.array([0.35, 0.0]))  # over the gap before the step
    with pytest.raises(ValueError):
        execute_plan(JumpPlan(plan.mass, [plan.stances[0], off]), terrain)
    with pytest.raises(ValueError):
        execute_plan(JumpPlan(plan.mass, []), terrain)


@pytest.fixture(scope="module")
def parkour_plan():
    """The full-size parkour plan of the thesis' program (no speed limit in it; SCIP
    ~3-10 min)."""
    terrain = micp_terrain("parkour")
    cfg = R1PlanConfig(n_jumps=2, formulation="hull", objective="goal_l1", torque_polygon=12)
    plan, _ = plan_r1(terrain, cfg, solver="scip", time_limit=1200, speed_replan=False)
    assert plan is not None
    return terrain, cfg, plan


@pytest.mark.long_solve
@pytest.mark.slow
def test_parkour_executes_to_goal(parkour_plan):
    """Fig. 4.5/4.6 at full size (24 cells, flight clearance, two jumps via the slope; SCIP
    ~3-10 min), on ideal motors (the full torque at any speed): the executed CoM follows the
    plan (measured 1.75 cm RMS, 4.8 cm max with SCIP 10.0's plan) and the robot ends in the
    goal on the 0.66 m platform, every stance started by the contact observer near its
    planned time."""
    terrain, _, plan = parkour_plan
    assert plan.info["verification"]["foothold_segments"] == ["ground", "slope", "platform"]
    m = execute_plan(plan, terrain, motor=False)
    print({k: m[k] for k in ("com_rms_deviation_m", "com_max_deviation_m", "max_abs_torque",
                             "touchdown_times", "planned_touchdown_times")})
    assert m["reached_goal"] and not m["fell"]
    assert m["stances_reached"] == 3
    assert m["max_abs_torque"] <= m["torque_limit"] + 1e-9
    assert m["com_rms_deviation_m"] < 0.045
    assert m["com_max_deviation_m"] < 0.10
    for td, tp in zip(m["touchdown_times"], m["planned_touchdown_times"], strict=True):
        assert td is not None and abs(td - tp) < 0.05


@pytest.mark.long_solve
@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "no two-jump parkour plan within the motors' speed: the thesis' program's optimum leaps "
    "with the knee at 75.1 rad/s (Table 2.1's limit 33.4 rad/s), and with the limit at the "
    "nodes SCIP 10 proves the program infeasible in every variant tried (CPU s): the speed "
    "ball at 0.9 of the limit with stance_time 0.30 s (48), 0.40 s (21), 0.50 s (77); with "
    "48 cells (n_radius 4, 63); the per-joint speed polygon (speed_bound='polygon') at 0.9 "
    "(327) and at the full limit (558); no incumbent in 600 with that polygon and 48 "
    "cells, nor with three jumps; see benchmarks/README.md, micp, 'The parkour within "
    "the motors' speed'"))
def test_parkour_respects_the_motors_speed():
    """R1 on the shipped parkour within the motors' speed limit: the planner with the limit
    at the nodes (:func:`plan_r1`'s re-plan) finds a plan whose dense post-check is within
    the limit, and on the default plant (the torque-speed line on) it reaches the goal
    without a joint passing the limit."""
    terrain = micp_terrain("parkour")
    cfg = R1PlanConfig(n_jumps=2, formulation="hull", objective="goal_l1", torque_polygon=12,
                       joint_speed_limit=True)
    plan, res = plan_r1(terrain, cfg, solver="scip", time_limit=1200)
    assert plan is not None, res.status
    assert plan.info["verification"]["joint_speed"]["within_speed_limit"]
    m = execute_plan(plan, terrain)
    assert m["reached_goal"] and m["within_speed_limit"]
