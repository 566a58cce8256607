"""SRB runner pieces: the robot model it takes, gait schedule, foot placement (2.17),
pushes, a short stand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from panther_drake.control.foot_placement import foot_placement
from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.dynamics.srb import SrbParams
from panther_drake.reference.trot import PoseReference, TrotReference, weight_split
from panther_drake.robots.loading import panther_model
from panther_drake.robots.panther import LEG_NAMES, PantherParams
from panther_drake.studies.common import nominal_com, rest_state
from panther_drake.studies.srb_runner import (
    Push,
    SrbRunConfig,
    hips_body,
    nominal_com_height,
    nominal_feet,
    run_srb,
    srb_params,
)
from panther_drake.studies.twist_jump import OpenLoop

MODEL = panther_model()


def test_the_srb_is_the_models():
    """Mass and inertia come from the model (its URDF and Table 2.1's MPC inertia); the
    hips, relative to the CoM, are those of the parameters the URDF is written from."""
    prm = srb_params(MODEL)
    assert prm.mass == MODEL.mass and np.array_equal(prm.inertia_B, MODEL.srb_inertia_B)
    assert prm.mass == pytest.approx(PantherParams().total_mass, rel=1e-12)
    expect = np.array([PantherParams().hip_position(n) for n in LEG_NAMES])
    np.testing.assert_allclose(hips_body(MODEL), expect, atol=1e-9)
    assert nominal_com_height(MODEL) == pytest.approx(PantherParams().nominal_height, abs=1e-9)


def test_nominal_feet_stand_on_the_ground_below_the_hips():
    p = nominal_com(MODEL)
    feet = nominal_feet(MODEL, p)
    np.testing.assert_allclose(feet[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(feet[:, :2], p[:2] + hips_body(MODEL)[:, :2], atol=1e-15)
    # Tilted body: the feet stay below the hips along the body z axis, at the CoM height.
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # R_y(pi/2)
    feet = nominal_feet(MODEL, p, R)
    hips_W = p + hips_body(MODEL) @ R.T
    np.testing.assert_allclose(feet - hips_W, np.tile(-nominal_com_height(MODEL) * R[:, 2],
                                                      (4, 1)), atol=1e-15)


def _open_loop_stand(model, params=None, t_final=0.2):
    p0 = nominal_com(model)
    ref = PoseReference(p=p0, mass=model.mass)
    return run_srb(OpenLoop(table_b1("pose")), ref, GaitSchedule.stand(), rest_state(p0),
                   nominal_feet(model, p0), model, SrbRunConfig(t_final=t_final),
                   params=params)


def test_the_simulated_body_is_the_models_unless_params_say_otherwise():
    """The reference forces carry the model's weight: a heavier model still stands still
    (so the runner simulates that model), and a body 10 % heavier than the model (the
    ``params`` override) sinks at ``g (1 - 1/1.1)``, the closed form."""
    heavy = dataclasses.replace(MODEL, mass=2.0 * MODEL.mass)
    log = _open_loop_stand(heavy)
    assert np.abs(log.x[:, 0:6] - log.x[0, 0:6]).max() < 1e-12
    prm = srb_params(MODEL)
    log = _open_loop_stand(MODEL, SrbParams(mass=1.1 * prm.mass, inertia_B=prm.inertia_B))
    a = prm.gravity * (1.0 - 1.0 / 1.1)
    np.testing.assert_allclose(log.x[:, 2], log.x[0, 2] - 0.5 * a * log.t**2, atol=1e-12)


def test_trot_schedule_pairs_and_timing():
    g = GaitSchedule.trot()  # Table B.1: T_st 0.3, T_sw 0.15
    assert g.period == pytest.approx(0.45)
    # FL+HR and FR+HL move together, half a period apart.
    for t in np.linspace(0, 2, 401):
        c = g.contact(t)
        assert c[0] == c[3] and c[1] == c[2]
    ts = np.arange(0, 0.45, 1e-3)
    frac = np.mean([g.contact(t)[0] for t in ts])
    assert frac == pytest.approx(0.3 / 0.45, abs=3e-3)
    assert g.contact(0.31).tolist() == [False, True, True, False]
    assert g.stance_start(0.5, 0) == pytest.approx(0.45)


def test_bound_has_two_flight_phases():
    g = GaitSchedule.bound()  # Table B.1: T_st 0.1, T_sw 0.16
    ts = np.arange(0, g.period, 1e-4)
    flight = np.mean([not g.contact(t).any() for t in ts])
    assert flight == pytest.approx(2 * 0.03 / 0.26, abs=2e-3)


def test_foot_placement_2_17():
    p = foot_placement(np.array([0.15, 0.1, 0.2]), np.array([0.6, 0, 0]), np.array([0.5, 0, 0]),
                       0.3, 0.2)
    expect = 0.15 + 0.15 * 0.5 + np.sqrt(0.2 / 9.81) * 0.1
    assert p == pytest.approx([expect, 0.1, 0.0])
    far = foot_placement(np.zeros(3), np.array([5.0, 0, 0]), np.zeros(3), 0.3, 0.2)
    assert far[0] == pytest.approx(0.15)  # clipped
    with pytest.raises(ValueError, match="z0 > 0"):
        foot_placement(np.zeros(3), np.zeros(3), np.zeros(3), 0.3, 0.0)  # no hip height
    with pytest.raises(ValueError, match="t_stance > 0"):
        foot_placement(np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 0.2)


def test_weight_split_3_46():
    u = weight_split(np.array([1, 0, 0, 1]), 3.0)
    assert u.reshape(4, 3)[:, 2] == pytest.approx([3.0 * 9.81 / 2, 0, 0, 3.0 * 9.81 / 2])
    assert np.all(weight_split(np.zeros(4), 3.0) == 0)


def test_trot_reference_ramp():
    ref = TrotReference(mass=3.0, p0=(0.0, 0.0, 0.3), v_target=(0.5, 0, 0), accel=0.5)
    p, v, _, _ = ref.state(0.5)
    assert v[0] == pytest.approx(0.25) and p[0] == pytest.approx(0.0625)
    p, v, _, _ = ref.state(2.0)
    assert v[0] == pytest.approx(0.5) and p[0] == pytest.approx(0.25 + 0.5)


def test_push_is_a_half_sine_at_a_body_point():
    push = Push(t_start=1.0, duration=0.2, peak=(0.0, 27.0, 0.0), point_B=(0.15, -0.05, 0.0))
    assert push.force(1.1) == pytest.approx([0, 27.0, 0])
    assert np.all(push.force(0.9) == 0) and np.all(push.force(1.3) == 0)
    w = push.wrench(1.1, np.eye(3))
    assert w[3:] == pytest.approx(np.cross([0.15, -0.05, 0], [0, 27, 0]))


def test_standing_rejects_a_push():
    """Four feet, 27 N lateral push for 0.1 s: the body returns within 1 cm."""
    prm = srb_params(MODEL)
    p0 = nominal_com(MODEL)
    log = run_srb(RfMpc(table_b1("trot"), prm), PoseReference(p=p0, mass=prm.mass),
                  GaitSchedule.stand(), rest_state(p0), nominal_feet(MODEL, p0), MODEL,
                  SrbRunConfig(t_final=1.0, push=Push(0.2, 0.1, (0.0, 27.0, 0.0))))
    dev = np.linalg.norm(log.position_error(), axis=1)
    assert not log.fell
    assert dev.max() > 2e-3  # the push did move it
    assert dev[-1] < 1e-2
