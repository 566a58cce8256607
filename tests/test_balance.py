"""The balance scenario (Section 3.5.1, Fig. 3.10): the tilting platform's structure and
prescribed motion, the balance metrics, and short closed-loop runs."""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from panther_drake.sim import plant as plant_util
from panther_drake.sim.balance import (
    PlatformConfig,
    add_platform,
    balance_metrics,
    connect_platform,
    lowest_plate_point,
    plate_heights,
    platform_angular_velocity,
    platform_motion,
    platform_trajectory,
    rotation_from_angles,
)
from panther_drake.sim.run import run_scenario
from panther_drake.sim.scenario import (
    CONTACT_APPROXIMATIONS,
    SCENARIOS,
    PlantConfig,
    ScenarioError,
    load_scenario,
)
from panther_drake.sim.terrain import terrain_properties


def test_config_validation():
    PlatformConfig().validate()
    for bad in (dict(size=[0.5, 0.3]), dict(size=[0.5, -0.3, 0.02]), dict(pivot_depth=0.01),
                dict(kp=0.0), dict(roll_amplitude=-0.1), dict(pitch_amplitude=0.7),
                dict(roll_frequency=float("nan")), dict(center_xy=[0.0])):
        with pytest.raises(ValueError):
            PlatformConfig(**bad).validate()


def test_contact_approximations_are_drakes():
    # The approximations offered are the installed Drake's; every one builds a plant, and an
    # unknown one is a one-line error that lists them.
    assert {"sap", "similar", "lagged"} <= set(CONTACT_APPROXIMATIONS)
    for name in CONTACT_APPROXIMATIONS:
        plant, _ = plant_util.add_plant(DiagramBuilder(), PlantConfig(contact_approximation=name))
        assert plant.time_step() == pytest.approx(1e-3)
    with pytest.raises(ValueError) as error:
        plant_util.add_plant(DiagramBuilder(), PlantConfig(contact_approximation="bogus"))
    message = str(error.value)
    assert "\n" not in message and "'bogus'" in message
    assert all(name in message for name in CONTACT_APPROXIMATIONS)
    sc = dataclasses.replace(SCENARIOS["balance"](), plant=PlantConfig(contact_approximation="x"))
    with pytest.raises(ScenarioError, match=r"plant\.contact_approximation must be one of"):
        sc.validate()


@pytest.mark.skipif("tamsi" not in CONTACT_APPROXIMATIONS,
                    reason="this Drake has no TAMSI solver (Drake 1.58 removed it), so every "
                           "plant it builds uses SAP and there is nothing to refuse")
def test_platform_refuses_tamsi():
    # The implicit PD actuators need SAP; TAMSI is refused with a clear message.
    builder = DiagramBuilder()
    plant, _ = plant_util.add_plant(builder, PlantConfig(ground=False,
                                                         contact_approximation="tamsi"))
    with pytest.raises(ValueError, match="SAP"):
        add_platform(plant, PlatformConfig())


def test_motion_closed_form():
    cfg = PlatformConfig(start_time=1.0, ramp_time=1.0, pitch_phase=0.3)
    t = np.linspace(0.0, 6.0, 6001)
    q, v = platform_motion(t, cfg)
    assert q.shape == v.shape == (t.size, 2)
    assert np.all(q[t < 1.0] == 0.0) and np.all(v[t < 1.0] == 0.0)
    # The rates are the derivatives of the angles (central differences), and continuous.
    dq = np.gradient(q, t, axis=0)
    assert np.max(np.abs(dq[1:-1] - v[1:-1])) < 1e-4
    # Continuous acceleration too (the quintic ramp): no jump in dv/dt between samples
    # (a cubic smoothstep's jump of 6 A / ramp^2 would be ~1 rad/s^2 here).
    acc = np.diff(v, axis=0) / np.diff(t)[:, None]
    assert np.max(np.abs(np.diff(acc, axis=0))) < 0.1
    # After the ramp: the pure sinusoids.
    late = t >= 2.0
    w = 2 * np.pi * np.array([cfg.pitch_frequency, cfg.roll_frequency])
    phase = np.array([cfg.pitch_phase, cfg.roll_phase])
    amp = np.array([cfg.pitch_amplitude, cfg.roll_amplitude])
    expect = amp * np.sin(np.outer(t[late] - 1.0, w) + phase)
    np.testing.assert_allclose(q[late], expect, atol=1e-12)
    # The scalar form and the sampled PiecewisePolynomial agree with the closed form.
    q1, v1 = platform_motion(3.3, cfg)
    assert q1.shape == v1.shape == (2,)
    traj = platform_trajectory(cfg, 6.0)
    for tk in (0.5, 1.37, 3.3, 5.91):
        qk, vk = platform_motion(tk, cfg)
        np.testing.assert_allclose(traj.value(tk).ravel(), qk, atol=1e-8)
        np.testing.assert_allclose(traj.EvalDerivative(tk, 1).ravel(), vk, atol=1e-5)
    with pytest.raises(ValueError):
        platform_trajectory(cfg, 0.0)


def test_rotation_and_angular_velocity():
    rng = np.random.default_rng(0)
    pitch, roll = rng.uniform(-0.5, 0.5, 20), rng.uniform(-0.5, 0.5, 20)
    R = rotation_from_angles(pitch, roll)
    for k in range(20):
        expect = RollPitchYaw(roll[k], pitch[k], 0.0).ToRotationMatrix().matrix()
        np.testing.assert_allclose(R[k], expect, atol=1e-14)
    # w_P = vee(R^T R_dot), by finite differences along a random motion.
    h = 1e-6
    rates = rng.uniform(-1.0, 1.0, (20, 2))
    w = platform_angular_velocity(np.c_[pitch, roll, rates])
    R2 = rotation_from_angles(pitch + h * rates[:, 0], roll + h * rates[:, 1])
    for k in range(20):
        W = R[k].T @ (R2[k] - R[k]) / h
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w[k], atol=1e-5)


def _platform_plant(cfg: PlatformConfig, duration: float, load_xy=(0.1, 0.05)):
    """The platform alone with a 5.5 kg box (Panther's mass) resting off-centre on it."""
    builder = DiagramBuilder()
    plant, _ = plant_util.add_plant(builder, PlantConfig(ground=False))
    platform = add_platform(plant, cfg)
    load = plant.AddRigidBody("load", plant.AddModelInstance("load"), SpatialInertia(
        5.5, np.zeros(3), UnitInertia.SolidBox(0.1, 0.1, 0.1)))
    plant.RegisterCollisionGeometry(load, RigidTransform(), Box(0.1, 0.1, 0.1), "load",
                                    terrain_properties(1.0))
    plant.Finalize()
    connect_platform(builder, plant, platform, duration)
    logger = LogVectorOutput(plant.get_state_output_port(platform.model), builder,
                             publish_period=5e-3)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, load, RigidTransform([*load_xy, 0.05]))
    return diagram, plant, platform, logger, context, load


def test_platform_structure_and_prescribed_motion():
    cfg = PlatformConfig(enabled=True, start_time=0.2, ramp_time=0.3)
    duration = 2.0
    diagram, plant, platform, logger, context, load = _platform_plant(cfg, duration)
    assert plant.num_positions(platform.model) == 2
    assert plant.num_actuators(platform.model) == 2
    assert plant.get_desired_state_input_port(platform.model).size() == 4
    assert [j.name() for j in platform.joints] == ["platform_pitch", "platform_roll"]
    # At zero tilt the plate's top centre (P's origin) is the world origin, z up.
    pc = plant.GetMyContextFromRoot(context)
    X_WP = plant.EvalBodyPoseInWorld(pc, platform.plate)
    np.testing.assert_allclose(X_WP.translation(), 0.0, atol=1e-14)
    assert platform.floor_height < lowest_plate_point(cfg) < 0.0

    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)
    log = logger.FindLog(context)
    t, x = log.sample_times(), log.data().T
    q, v = platform_motion(t, cfg)
    # The implicit PD follows the trajectory with the 5.5 kg load on it: the angle error
    # is mostly the one-step (1 ms) sample lag |v| dt (< 0.7e-3 rad), under 1 % of the
    # 0.2 rad amplitude; the rates carry the load's contact transients, RMS under 5 % of
    # the 0.63 rad/s peak rate.
    assert np.max(np.abs(x[:, :2] - q)) < 1.5e-3
    assert np.sqrt(np.mean((x[:, 2:] - v) ** 2)) < 0.03
    assert np.max(np.abs(x[:, 1])) > 0.19 and np.max(np.abs(x[:, 0])) > 0.15
    # The plate's pose is R_WP = Ry(pitch) Rx(roll) about the pivot; the load rides on
    # it (its bottom stays on the plate's top plane, within the contact penetration).
    X_WP = plant.EvalBodyPoseInWorld(pc, platform.plate)
    R = rotation_from_angles(x[-1, 0], x[-1, 1])
    np.testing.assert_allclose(X_WP.rotation().matrix(), R, atol=1e-12)
    pivot = np.array([0.0, 0.0, -cfg.pivot_depth])
    np.testing.assert_allclose(X_WP.translation(), pivot + R @ -pivot, atol=1e-12)
    X_WL = plant.EvalBodyPoseInWorld(pc, load)
    bottom = X_WL.translation() - 0.05 * X_WL.rotation().matrix()[:, 2]
    height = plate_heights(x[-1:], bottom[None, None, :], cfg)[0, 0]
    assert abs(height) < 2e-3


def test_balance_metrics_closed_form():
    cfg = PlatformConfig(start_time=1.0)
    t = np.linspace(0.0, 5.0, 5001)
    plat = np.zeros((t.size, 4))
    plat[:, 0] = 0.2 * np.sin(2 * np.pi * 0.5 * t)  # pitch
    plat[:, 1] = 0.1 * np.sin(2 * np.pi * 1.0 * t)  # roll
    body_roll, body_pitch = 0.25 * plat[:, 1], 0.5 * plat[:, 0]
    body_roll[t < 1.0] = 1.0  # ignored: before the motion's start
    m = balance_metrics(t, body_roll, body_pitch, plat, cfg)
    assert m["platform_max_abs_pitch_rad"] == pytest.approx(0.2, abs=1e-6)
    assert m["platform_rms_roll_rad"] == pytest.approx(0.1 / np.sqrt(2), rel=1e-3)
    assert m["balance_ratio_max_abs_roll"] == pytest.approx(0.25)
    assert m["balance_ratio_rms_pitch"] == pytest.approx(0.5)
    assert m["balance_ratio_ok"] is False  # the pitch ratio 0.5 > 1/3
    m = balance_metrics(t, 0.25 * plat[:, 1], 0.3 * plat[:, 0], plat, cfg)
    assert m["balance_ratio_ok"] is True
    with pytest.raises(ValueError):
        balance_metrics(t, body_roll, body_pitch, plat, cfg, judge_from=10.0)


def test_scenario_data_and_yaml(tmp_path):
    sc = SCENARIOS["balance"]().validate()
    assert sc.gait == "stand" and sc.platform.enabled and not sc.plant.ground
    assert sc.mpc.table == "b2-pose" and sc.mpc.rate == 250.0  # Table B.2, Exp. Balance
    with pytest.raises(ScenarioError, match="floor"):
        dataclasses.replace(sc, plant=PlantConfig(ground=True)).validate()
    yaml = tmp_path / "b.yaml"
    yaml.write_text("platform:\n  roll_amplitude: 0.1\n  pitch_frequency: 0.2\n")
    loaded = load_scenario(type(sc), yaml, defaults=sc)
    assert loaded.platform.roll_amplitude == 0.1 and loaded.platform.pitch_frequency == 0.2
    assert loaded.platform.enabled
    yaml.write_text("platform:\n  roll_amplitude: 0.9\n")
    with pytest.raises(ScenarioError):
        load_scenario(type(sc), yaml, defaults=sc)


def _check_balance(m: dict, min_platform_tilt: float) -> None:
    assert not m["fell"]
    assert m["mpc_fallbacks"] == 0
    assert m["platform_max_abs_roll_rad"] > min_platform_tilt
    assert m["platform_max_abs_pitch_rad"] > min_platform_tilt
    # Body roll/pitch at most a third of the platform's (chosen bound).
    assert m["body_max_abs_roll_rad"] <= m["platform_max_abs_roll_rad"] / 3
    assert m["body_max_abs_pitch_rad"] <= m["platform_max_abs_pitch_rad"] / 3
    assert m["balance_ratio_ok"]
    assert m["platform_max_foot_slip_m"] < 0.02


def test_balance_short_closed_loop(tmp_path):
    """3 s: the platform starts at 0.3 s with a 0.5 s ramp (faster than the scenario's
    1 s + 1 s, so that it reaches most of its amplitude in the short run)."""
    yaml = tmp_path / "short.yaml"
    yaml.write_text("platform:\n  start_time: 0.3\n  ramp_time: 0.5\n")
    png = tmp_path / "balance.png"
    m = run_scenario("balance", config=yaml, duration=3.0, plot=png)
    _check_balance(m, 0.15)
    assert png.stat().st_size > 10_000


@pytest.mark.slow
def test_balance_10s_acceptance():
    m = run_scenario("balance")
    _check_balance(m, 0.19)
    assert m["balance_ratio_max_abs_tilt"] <= 1 / 3
