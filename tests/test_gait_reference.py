"""The FSM's desired trajectories (X_d, U_d) and foot positions over the MPC horizon
(reference/gait_reference.py): closed forms of the command, the weight sharing and
impulse scaling, the footholds of (2.17), the bounding reference of Section 3.3.5."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from panther_drake.control import gait
from panther_drake.math.so3 import log_so3
from panther_drake.reference import gait_reference
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots.loading import panther_model

MODEL = panther_model()
MG = MODEL.mass * 9.81
HIPS = MODEL.hip_positions_B
DT = 1e-3


def body(p=(0.0, 0.0, 0.2), v=(0.0, 0.0, 0.0), R=None, w_B=(0.0, 0.0, 0.0)):
    R = np.eye(3) if R is None else R
    return np.r_[p, v, R.flatten(order="F"), w_B].astype(float)


def nominal_feet(x18):
    R = x18[6:15].reshape(3, 3, order="F")
    return x18[:3] + (HIPS - [0.0, 0.0, MODEL.nominal_height - MODEL.foot_radius]) @ R.T


def build(g, state, command, x18=None, dt=0.05, n=6, p_d=(0.0, 0.0), yaw_d=0.0, feet=None,
          impulse=False, bounding=None, clip=0.15, ground_z=0.0):
    x18 = body() if x18 is None else x18
    feet = nominal_feet(x18) if feet is None else feet
    schedule, ref = gait_reference.build_reference(
        x18, np.asarray(command, dtype=float), np.asarray(p_d, dtype=float), yaw_d, state,
        g.timing(), feet, dt, n, MODEL.mass, HIPS, clip, ground_z, impulse, bounding)
    return schedule, gait_reference.unpack_reference(ref, n)


def fsm_states(g, t_end):
    state = gait.initial_state(g.timing())
    out = [state]
    for _ in range(round(t_end / DT)):
        state = gait.step(g, state, DT)
        out.append(state)
    return out


def test_reference_size_and_layout():
    assert gait_reference.reference_size(6) == 18 * 7 + 24 * 6
    n = 3
    flat = np.arange(gait_reference.reference_size(n), dtype=float)
    f = gait_reference.unpack_reference(flat, n)
    X = flat[:18 * 4].reshape(4, 18)
    np.testing.assert_array_equal(f["p"], X[:, :3])
    np.testing.assert_array_equal(f["R"][1], X[1, 6:15].reshape(3, 3).T)  # vec column-major
    np.testing.assert_array_equal(f["u"], flat[72:72 + 36].reshape(3, 12))
    np.testing.assert_array_equal(f["p_feet"][2, 3], flat[-3:])
    with pytest.raises(ValueError, match="entries for a horizon 3"):
        gait_reference.unpack_reference(flat[:-1], n)


def test_desired_states_follow_the_command():
    """X_d: p = [p_d + v_d t_k, height], v_d = Rz(psi_k) [v_x, v_y, 0],
    R = Rz(psi_k + yaw_offset) Ry(pitch) Rx(roll), psi_k = psi_d + yaw_rate t_k, and
    w_B is the body rate that turns R_k into R_{k+1}."""
    cmd = np.array([0.4, -0.1, 0.3, 0.19, 0.05, -0.1, 0.2])
    p_d, yaw_d, dt, n = np.array([0.3, -0.2]), 0.7, 0.05, 6
    _, ref = build(gait.stand(), gait.standing_state(), cmd, dt=dt, n=n, p_d=p_d, yaw_d=yaw_d)
    for k in range(n + 1):
        t = k * dt
        psi = yaw_d + 0.3 * t
        v = np.array([np.cos(psi) * 0.4 + np.sin(psi) * 0.1,
                      np.sin(psi) * 0.4 - np.cos(psi) * 0.1, 0.0])
        np.testing.assert_allclose(ref["v"][k], v, rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(ref["p"][k], np.r_[p_d + v[:2] * t, 0.19], rtol=1e-14)
        R = RollPitchYaw(0.05, -0.1, psi + 0.2).ToRotationMatrix().matrix()
        np.testing.assert_allclose(ref["R"][k], R, atol=1e-15)
        np.testing.assert_allclose(ref["w"][k], R.T @ [0.0, 0.0, 0.3], atol=1e-15)
    for k in range(n):
        np.testing.assert_allclose(log_so3(ref["R"][k].T @ ref["R"][k + 1]) / dt, ref["w"][k],
                                   atol=1e-12)
    # The stand: every leg in contact, its feet where they stand, the weight shared.
    np.testing.assert_array_equal(ref["p_feet"], np.broadcast_to(nominal_feet(body()),
                                                                 (n, 4, 3)))
    np.testing.assert_allclose(ref["u"][:, 2::3], MG / 4, rtol=1e-14)
    np.testing.assert_array_equal(ref["u"][:, 0::3], 0.0)


def test_forces_share_the_weight_or_its_impulse():
    """U_d: the weight shared by the legs in stance at each step (nothing in flight); with
    impulse scaling each stance leg carries m g / sum_i (T_st / T), so that the forces
    average to the weight over a period (checked by stepping the FSM)."""
    g = gait.trot_run()  # aerial phases
    states = fsm_states(g, float(g.period[0]))
    schedule, ref = build(g, states[0], gait_reference.default_command(0.2), dt=0.01, n=32)
    for k in range(32):
        stance = schedule[k] > 0.5
        expected = np.where(stance, MG / stance.sum() if stance.any() else 0.0, 0.0)
        np.testing.assert_allclose(ref["u"][k, 2::3], expected, rtol=1e-14)
    assert np.any(schedule.sum(axis=1) == 0) and np.any(schedule.sum(axis=1) == 2)
    fz = MG / np.sum(0.12 / 0.32 * np.ones(4))
    assert gait_reference.impulse_force(g.timing(), MODEL.mass) == pytest.approx(fz, rel=1e-14)
    totals = []
    for s in states[:-1]:
        sched, r = build(g, s, gait_reference.default_command(0.2), n=1, impulse=True)
        np.testing.assert_allclose(r["u"][0, 2::3], np.where(sched[0] > 0.5, fz, 0.0),
                                   rtol=1e-14)
        totals.append(r["u"][0, 2::3].sum())
    assert np.mean(totals) == pytest.approx(MG, rel=2e-3)


def test_feet_stay_until_lift_off_and_land_on_the_footholds():
    """A walking trot with FL, HR 0.2 s into their stance (lift-off in 0.1 s) and FR, HL
    0.05 s into their swing (touchdown in 0.1 s), the body moving and turning: stance feet
    stay where they are until their lift-off, then (and the swing legs throughout) they
    are at the foothold of (2.17) for their next touchdown, computed here by hand."""
    g = gait.trot_walk()
    state = np.r_[[1.0, 0.0, 0.0, 1.0], [0.2, 0.05, 0.05, 0.2], np.zeros(4)]
    R = RollPitchYaw(0.02, -0.03, 0.4).ToRotationMatrix().matrix()
    x18 = body((0.1, 0.2, 0.21), (0.45, 0.05, 0.0), R, (0.0, 0.0, 0.2))
    cmd = np.array([0.5, 0.0, 0.2, 0.2, 0.0, 0.0, 0.0])
    yaw_d = 0.35
    feet = nominal_feet(x18)
    schedule, ref = build(g, state, cmd, x18=x18, dt=0.05, n=6, yaw_d=yaw_d, feet=feet,
                          ground_z=0.01)
    np.testing.assert_array_equal(schedule[:, 0], [1, 1, 0, 0, 0, 1])  # swing [0.1, 0.25)
    t_touchdown = np.array([0.1 + 0.15, 0.1, 0.1, 0.1 + 0.15])
    v_d = np.array([0.5 * np.cos(yaw_d), 0.5 * np.sin(yaw_d), 0.0])
    w_W = R @ x18[15:]
    holds = np.empty((4, 3))
    for i in range(4):
        r = R @ HIPS[i]
        v_hip = x18[3:6] + np.cross(w_W, r)
        v_hip_d = v_d + np.cross([0.0, 0.0, 0.2], r)
        hip = x18[:3] + r + v_hip_d * t_touchdown[i]
        offset = 0.3 / 2 * v_hip_d + np.sqrt(0.2 / 9.81) * (v_hip - v_hip_d)  # (2.17)
        holds[i] = np.r_[hip[:2] + np.clip(offset[:2], -0.15, 0.15), 0.01]
    for k in range(6):
        for i in range(4):
            stays = i in (0, 3) and k * 0.05 < 0.1
            np.testing.assert_allclose(ref["p_feet"][k, i], feet[i] if stays else holds[i],
                                       rtol=1e-13, atol=1e-15, err_msg=f"step {k}, leg {i}")
    # The clip: a large velocity error puts the foothold 0.05 m from the hip's projection.
    fast = x18.copy()
    fast[3] = 3.0
    _, clipped = build(g, state, cmd, x18=fast, dt=0.05, n=6, yaw_d=yaw_d, feet=feet,
                       clip=0.05)
    hip_x = fast[0] + (R @ HIPS[1])[0] + (v_d + np.cross([0, 0, 0.2], R @ HIPS[1]))[0] * 0.1
    assert clipped["p_feet"][0, 1, 0] == pytest.approx(hip_x + 0.05, rel=1e-13)


def test_bounding_reference_in_the_fsm_reference():
    """X_d follows the planar orbit of Section 3.3.5 phased by the FSM; U_d is the Bezier
    force of each pair split between its legs, impulse-scaled (a period's average is the
    weight); w_B is the derivative of the reference pitch."""
    g = gait.bound_short_swing()
    bref = BoundingReference(mass=MODEL.mass, inertia_yy=float(MODEL.srb_inertia_B[1, 1]),
                             half_length=float(HIPS[0, 0]), height=0.2, t_stance=0.1,
                             t_swing=0.16)
    states = fsm_states(g, 0.26)
    # Front stance, 40 ms in: the cycle time is 0.04 s.
    st = states[40]
    assert gait_reference.bound_cycle_time(g.timing(), st) == pytest.approx(0.04, abs=1e-9)
    cmd = np.array([1.0, 0, 0, 0.2, 0, 0, 0])
    schedule, ref = build(g, st, cmd, dt=0.025, n=7, bounding=bref)
    orbit = bref.orbit(0.04 + 0.025 * np.arange(8))
    pitch = np.array([log_so3(R)[1] for R in ref["R"]])
    np.testing.assert_allclose(pitch, orbit[:, 2], atol=1e-9)
    np.testing.assert_allclose(ref["p"][:, 2], 0.2 + orbit[:, 0] - bref.height, atol=1e-12)
    np.testing.assert_allclose(ref["v"][:, 2], orbit[:, 1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ref["w"][:, 1], orbit[:, 3], rtol=1e-9, atol=1e-12)
    # theta_dot is the derivative of theta (central differences on a fine grid).
    tc = np.linspace(0.0, 0.26, 521)
    o = bref.orbit(tc)
    np.testing.assert_allclose(np.gradient(o[:, 2], tc)[5:-5], o[5:-5, 3], atol=0.05)
    # U_d now: FL and FR at stance phase 0.4 carry half of the pair's force each.
    half = 0.5 * bref.stance_force(np.array([0.4]))[0]
    np.testing.assert_allclose(ref["u"][0, [2, 5]], [half, half], rtol=1e-12)
    assert np.all(ref["u"][0, [8, 11]] == 0.0)
    assert np.all(ref["u"][np.repeat(schedule < 0.5, 3, axis=1)] == 0.0)
    # Impulse scaling: U_d[0] averaged over one period (FSM stepped in time) is M g.
    total = [build(g, s, cmd, n=1, bounding=bref)[1]["u"][0, 2::3].sum() for s in states[:-1]]
    assert np.mean(total) == pytest.approx(MG, rel=0.01)


def test_bad_commands_and_states_raise():
    with pytest.raises(ValueError, match="command must be 7 finite"):
        gait_reference.check_command(np.zeros(6))
    with pytest.raises(ValueError, match="command must be 7 finite"):
        gait_reference.check_command(np.r_[np.zeros(6), np.nan])
    with pytest.raises(ValueError, match="height must be positive"):
        gait_reference.check_command(np.zeros(7))
    x18 = body()
    x18[4] = np.inf
    with pytest.raises(ValueError, match="gait reference: body_state, command or the feet"):
        build(gait.trot_walk(), gait.standing_state(), gait_reference.default_command(0.2),
              x18=x18, feet=nominal_feet(body()))
