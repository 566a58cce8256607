"""Euler-angle MPC baseline (3.1)-(3.3): linearization, singular pose, stand."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.control.ea_mpc import (
    EaMpc,
    euler_rate_inverse_jacobian,
    linearize_srb_euler,
    wrap_angle,
)
from panther_drake.control.rf_mpc import MpcReference, RfMpc, table_b1
from panther_drake.dynamics.srb import SrbParams, srb_dynamics, srb_step, state_from
from panther_drake.math.so3 import (
    euler_rate_matrix_inverse,
    euler_zyx_from_rotation,
    exp_so3,
    log_so3,
    rotation_from_euler_zyx,
)
from panther_drake.robots.loading import panther_model

PARAMS = SrbParams.from_model(panther_model())  # Table 2.1
FEET = np.array([[0.15, 0.094, 0.0], [0.15, -0.094, 0.0], [-0.15, 0.094, 0.0],
                 [-0.15, -0.094, 0.0]])
WEIGHT = PARAMS.mass * PARAMS.gravity


def test_jacobian_of_euler_rates_matches_finite_differences():
    theta = np.array([0.3, 0.7, -1.1])
    w = np.array([0.4, -1.2, 0.9])
    J = euler_rate_inverse_jacobian(theta, w)
    h = 1e-6
    Jfd = np.column_stack([
        (euler_rate_matrix_inverse(theta + h * e) @ w
         - euler_rate_matrix_inverse(theta - h * e) @ w) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, Jfd, atol=1e-7)


def _euler_step(x, u, dt):
    """Nonlinear SRB (3.8) in EA-MPC coordinates [p, v, Theta, w_W], forward Euler."""
    p, v, th, wW = x[0:3], x[3:6], x[6:9], x[9:12]
    R = rotation_from_euler_zyx(*th)
    xd = srb_dynamics(state_from(p, v, R, R.T @ wW), u, FEET, PARAMS)
    wW_dot = R @ xd[15:18]  # d/dt (R w_B) = R w_B_dot (w_B x w_B = 0)
    return np.concatenate([p + dt * v, v + dt * xd[3:6],
                           th + dt * euler_rate_matrix_inverse(th) @ wW, wW + dt * wW_dot])


def test_linearization_second_order_at_fixed_orientation():
    """Perturbing (p, v, w, u) the error falls like eps^2 (the frozen world
    inertia I_W makes the Theta-dependence of w_dot first order by design)."""
    th = np.array([0.2, -0.4, 0.6])
    wW = np.array([0.5, -0.8, 1.1])
    p = np.array([0.0, 0.01, 0.2])
    v = np.array([0.2, 0.0, 0.0])
    u = np.tile([0, 0, WEIGHT / 4], 4) + np.arange(12) * 0.3
    A, B, d = linearize_srb_euler(p, th, wW, u, FEET, PARAMS, 0.01)
    rng = np.random.default_rng(0)
    dx = rng.normal(size=12)
    dx[6:9] = 0.0
    du = rng.normal(size=12) * 10
    eps = np.logspace(-1, -4, 5)
    err = []
    for e in eps:
        x0 = np.concatenate([p, v, th, wW]) + e * dx
        err.append(np.linalg.norm(A @ x0 + B @ (e * du) + d - _euler_step(x0, u + e * du, 0.01)))
    slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 1.9 < slope < 2.1, slope


def test_euler_rows_second_order_in_theta():
    th = np.array([0.2, -0.4, 0.6])
    wW = np.array([0.5, -0.8, 1.1])
    A, _, d = linearize_srb_euler(np.zeros(3), th, wW, np.zeros(12), FEET, PARAMS, 0.01)
    rng = np.random.default_rng(1)
    dth, dw = rng.normal(size=3), rng.normal(size=3)
    eps = np.logspace(-1, -4, 5)
    err = []
    for e in eps:
        t1, w1 = th + e * dth, wW + e * dw
        x = np.concatenate([np.zeros(6), t1, w1])
        pred = (A @ x + d)[6:9]
        err.append(np.linalg.norm(pred - (t1 + 0.01 * euler_rate_matrix_inverse(t1) @ w1)))
    slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 1.9 < slope < 2.1, slope


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle(np.array([np.pi + 0.1, -np.pi - 0.1, 0.3])),
                               [-np.pi + 0.1, np.pi - 0.1, 0.3])


def _stand_reference(N, R=None):
    R = np.eye(3) if R is None else R
    contact = np.ones((N, 4), bool)
    return MpcReference(p=np.tile([0, 0, 0.2], (N + 1, 1)), v=np.zeros((N + 1, 3)),
                        R=np.tile(R, (N + 1, 1, 1)), w=np.zeros((N + 1, 3)),
                        u=np.tile([0, 0, WEIGHT / 4], (N, 4)), contact=contact,
                        p_feet=np.tile(FEET, (N, 1, 1)))


def test_matches_rf_mpc_forces_near_upright():
    """Near the upright pose both MPCs see nearly the same problem."""
    cfg = table_b1("trot")
    ref = _stand_reference(cfg.horizon)
    x = state_from(np.array([0.005, 0.0, 0.199]), np.zeros(3), exp_so3(np.array([1e-3, 0, 0])),
                   np.zeros(3))
    u_rf = RfMpc(cfg, PARAMS).solve(x, ref.u[0], ref).u
    u_ea = EaMpc(cfg, PARAMS).solve(x, ref.u[0], ref).u
    np.testing.assert_allclose(u_ea, u_rf, atol=0.05)


def test_singular_pose_does_not_raise():
    cfg = table_b1("pose", mu=None)
    R_s = exp_so3(np.array([0.0, np.pi / 2, 0.0]))
    ref = _stand_reference(cfg.horizon, R_s)
    x = state_from(np.array([0, 0, 0.2]), np.zeros(3), R_s, np.zeros(3))
    assert abs(np.cos(euler_zyx_from_rotation(R_s)[1])) < 1e-12
    sol = EaMpc(cfg, PARAMS).solve(x, ref.u[0], ref)
    assert not sol.success and "singular" in sol.status
    np.testing.assert_allclose(sol.u, ref.u[0])
    with pytest.raises(ValueError, match="NaN"):
        EaMpc(cfg, PARAMS).solve(np.full(18, np.nan), ref.u[0], ref)


def test_closed_loop_stand_recovers():
    cfg = table_b1("trot")
    mpc = EaMpc(cfg, PARAMS)
    ref = _stand_reference(cfg.horizon)
    x = state_from(np.array([0.02, -0.02, 0.18]), np.zeros(3),
                   exp_so3(np.array([0.1, -0.1, 0.05])), np.zeros(3))
    u, sol = ref.u[0].copy(), None
    for _ in range(100):
        sol = mpc.solve(x, u, ref, previous=sol)
        assert sol.success
        u = sol.u
        for _ in range(10):
            x = srb_step(x, u, FEET, PARAMS, 1e-3)
    assert np.linalg.norm(x[0:3] - [0, 0, 0.2]) < 2e-3
    assert np.linalg.norm(log_so3(x[6:15].reshape(3, 3, order="F"))) < 5e-3


def test_frozen_rate_matrix_variant_drops_only_the_theta_derivative():
    th = np.array([0.2, 1.3, 0.6])  # near the singularity: T^-1 entries ~ 3.7
    wW = np.array([0.5, -0.8, 1.1])
    u = np.tile([0, 0, WEIGHT / 4], 4)
    A1, B1, d1 = linearize_srb_euler(np.zeros(3), th, wW, u, FEET, PARAMS, 0.01)
    A0, B0, d0 = linearize_srb_euler(np.zeros(3), th, wW, u, FEET, PARAMS, 0.01,
                                     rate_jacobian=False)
    np.testing.assert_array_equal(A0[6:9, 6:9], np.eye(3))
    np.testing.assert_allclose(A0[6:9, 9:12], 0.01 * euler_rate_matrix_inverse(th))
    assert np.all(d0[6:9] == 0.0)
    rows = np.r_[0:6, 9:12]
    np.testing.assert_array_equal(A0[rows], A1[rows])
    np.testing.assert_array_equal(B0, B1)
    # Both predict the same Euler step at the operating point itself.
    x = np.concatenate([np.zeros(6), th, wW])
    np.testing.assert_allclose((A0 @ x + d0)[6:9], (A1 @ x + d1)[6:9], atol=1e-12)


def test_euler_error_uses_the_nearest_representative():
    """Reference roll -pi + 0.01, measured roll pi - 0.01: the cost target is 0.02
    rad away (a 2 pi shift), not 2 pi - 0.02."""
    cfg = table_b1("trot")
    R_meas = rotation_from_euler_zyx(np.pi - 0.01, 0.3, 0.1)
    R_ref = rotation_from_euler_zyx(-np.pi + 0.01, 0.3, 0.1)
    ref = _stand_reference(cfg.horizon, R_ref)
    x = state_from(np.array([0, 0, 0.2]), np.zeros(3), R_meas, np.zeros(3))
    h = EaMpc(cfg, PARAMS).build(x, ref.u[0], ref)
    np.testing.assert_allclose(h.f[:, 6] - h.x0[6], 0.02, atol=1e-9)
