"""Tests of panther_drake.math.so3: hat/vee/vec, N of (3.18), exp/log, Euler angles (3.1)-(3.4)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from scipy.spatial.transform import Rotation

from panther_drake.math.so3 import (
    N_MATRIX,
    N_PINV,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_zyx_from_rotation,
    exp_so3,
    hat,
    kappa_inv,
    log_so3,
    orthonormalize,
    right_jacobian_inverse,
    rotation_from_euler_zyx,
    rpy_matrix,
    unvec,
    vec,
    vee,
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


def _unit(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def _is_rotation(R: np.ndarray, tol: float = 1e-12) -> bool:
    return bool(np.max(np.abs(R.T @ R - np.eye(3))) < tol and abs(np.linalg.det(R) - 1) < tol)


def Rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# --------------------------------------------------------------------------
# hat / vee / vec / N
# --------------------------------------------------------------------------
def test_hat_is_cross_product_and_vee_inverts(rng):
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(hat(a) @ b, np.cross(a, b), atol=1e-15)
    S = hat(a)
    np.testing.assert_array_equal(S, -S.T)
    np.testing.assert_array_equal(vee(S), a)
    V = rng.normal(size=(5, 3))
    np.testing.assert_array_equal(vee(hat(V)), V)  # batched


def test_vee_rejects_non_skew_and_bad_shapes():
    with pytest.raises(ValueError, match="skew"):
        vee(np.eye(3))
    # tiny asymmetry noise passes the loose check and is averaged away
    S = hat(np.array([1.0, 2.0, 3.0])) + 1e-10 * np.ones((3, 3))
    np.testing.assert_allclose(vee(S), [1.0, 2.0, 3.0], atol=1e-15)
    with pytest.raises(ValueError):
        hat(np.zeros(4))
    with pytest.raises(ValueError):
        vee(np.zeros((2, 2)))


def test_vec_is_column_major():
    M = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(vec(M), [0, 3, 6, 1, 4, 7, 2, 5, 8])
    np.testing.assert_array_equal(unvec(vec(M)), M)
    A = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(unvec(vec(A), rows=2), A)
    with pytest.raises(ValueError):
        unvec(np.zeros(7), rows=3)


def test_n_matrix_and_pseudo_inverse(rng):
    for _ in range(20):
        v = rng.normal(size=3)
        np.testing.assert_allclose(N_MATRIX @ v, vec(hat(v)), atol=1e-15)
        np.testing.assert_allclose(N_PINV @ vec(hat(v)), v, atol=1e-15)
    np.testing.assert_array_equal(N_MATRIX.T @ N_MATRIX, 2.0 * np.eye(3))
    np.testing.assert_allclose(N_PINV @ N_MATRIX, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(N_PINV, np.linalg.pinv(N_MATRIX), atol=1e-14)
    assert N_MATRIX.shape == (9, 3)
    assert not N_MATRIX.flags.writeable


def test_kronecker_identity_of_318(rng):
    # vec(A X) = (I kron A) vec(X), used to vectorize (3.15) in (3.18)
    R = exp_so3(rng.normal(size=3))
    xi = rng.normal(size=3)
    np.testing.assert_allclose(vec(R @ hat(xi)), np.kron(np.eye(3), R) @ N_MATRIX @ xi, atol=1e-14)


# --------------------------------------------------------------------------
# exp / log
# --------------------------------------------------------------------------
def test_exp_matches_scipy_and_is_rotation(rng):
    for _ in range(50):
        xi = rng.normal(size=3) * rng.uniform(0.0, 3.0)
        R = exp_so3(xi)
        assert _is_rotation(R)
        np.testing.assert_allclose(R, Rotation.from_rotvec(xi).as_matrix(), atol=1e-14)
    np.testing.assert_array_equal(exp_so3(np.zeros(3)), np.eye(3))


def test_exp_log_round_trip_random(rng):
    for _ in range(200):
        xi = _unit(rng) * rng.uniform(0.0, math.pi - 1e-3)
        np.testing.assert_allclose(log_so3(exp_so3(xi)), xi, atol=1e-12)
    for _ in range(200):
        R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        xi = log_so3(R)
        assert np.linalg.norm(xi) <= math.pi
        np.testing.assert_allclose(exp_so3(xi), R, atol=1e-13)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1.0001e-4, 1e-3])
def test_exp_log_small_angles(rng, angle):
    xi = _unit(rng) * angle
    R = exp_so3(xi)
    assert _is_rotation(R)
    # relative accuracy even for tiny angles (not just absolute)
    np.testing.assert_allclose(log_so3(R), xi, rtol=1e-9, atol=1e-20)
    np.testing.assert_allclose(R, Rotation.from_rotvec(xi).as_matrix(), atol=1e-16)


@pytest.mark.parametrize("delta", [1e-2, 1e-4, 1e-7, 1e-10])
def test_exp_log_near_pi(rng, delta):
    for _ in range(20):
        xi = _unit(rng) * (math.pi - delta)
        R = exp_so3(xi)
        out = log_so3(R)
        np.testing.assert_allclose(out, xi, atol=1e-9)
        assert np.linalg.norm(out) <= math.pi


def test_log_exactly_pi(rng):
    axes = [np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])]
    axes += [_unit(rng) for _ in range(20)]
    for a in axes:
        R = exp_so3(math.pi * a)
        out = log_so3(R)
        assert abs(np.linalg.norm(out) - math.pi) < 1e-9
        # either sign is a valid logarithm at pi
        assert min(np.linalg.norm(out - math.pi * a), np.linalg.norm(out + math.pi * a)) < 1e-9
        np.testing.assert_allclose(exp_so3(out), R, atol=1e-12)
        # consistent sign convention: largest-magnitude component positive
        assert out[np.argmax(np.abs(out))] > 0
    # diag(1, -1, -1) is rotation by pi about x, exactly
    np.testing.assert_allclose(log_so3(np.diag([1.0, -1.0, -1.0])), [math.pi, 0, 0], atol=1e-15)


def test_log_beyond_pi_wraps(rng):
    a = _unit(rng)
    out = log_so3(exp_so3((math.pi + 1e-7) * a))
    assert np.linalg.norm(out) <= math.pi
    np.testing.assert_allclose(out, -(math.pi - 1e-7) * a, atol=1e-9)


def test_log_rejects_bad_input():
    with pytest.raises(ValueError):
        log_so3(np.eye(4))
    with pytest.raises(ValueError):
        log_so3(np.full((3, 3), np.nan))
    with pytest.raises(ValueError):
        exp_so3(np.array([np.nan, 0.0, 0.0]))


def test_right_jacobian_inverse_is_dexpinv(rng):
    # d/dt [R0 exp(xi(t))] = R hat(w) with xi_dot = Jr^{-1}(xi) w
    xi = rng.normal(size=3)
    w = rng.normal(size=3)
    xi_dot = right_jacobian_inverse(xi) @ w
    h = 1e-6
    R_dot = (exp_so3(xi + h * xi_dot) - exp_so3(xi - h * xi_dot)) / (2 * h)
    np.testing.assert_allclose(vee(exp_so3(xi).T @ R_dot), w, atol=1e-8)
    # small-angle series branch agrees with the closed form across the switch
    a = _unit(rng)
    np.testing.assert_allclose(
        right_jacobian_inverse(0.999e-3 * a), right_jacobian_inverse(1.001e-3 * a), atol=1e-5
    )


def test_orthonormalize(rng):
    R = exp_so3(rng.normal(size=3))
    noisy = R + 1e-4 * rng.normal(size=(3, 3))
    Rp = orthonormalize(noisy)
    assert _is_rotation(Rp, 1e-14)
    assert np.max(np.abs(Rp - R)) < 1e-3
    np.testing.assert_allclose(orthonormalize(R), R, atol=1e-14)
    # a reflection is projected to a proper rotation
    assert _is_rotation(orthonormalize(np.diag([1.0, 1.0, -1.0])), 1e-14)


# --------------------------------------------------------------------------
# Euler angles (3.1)-(3.4)
# --------------------------------------------------------------------------
def test_euler_zyx_matches_drake_and_manual(rng):
    for _ in range(20):
        r, p, y = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = rotation_from_euler_zyx(r, p, y)
        np.testing.assert_allclose(R, Rz(y) @ Ry(p) @ Rx(r), atol=1e-15)
        np.testing.assert_allclose(
            R, RollPitchYaw(r, p, y).ToRotationMatrix().matrix(), atol=1e-15
        )
        np.testing.assert_allclose(euler_zyx_from_rotation(R), [r, p, y], atol=1e-12)


def test_euler_rate_matrix_against_finite_differences(rng):
    for _ in range(20):
        theta = np.array([rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)])
        theta_dot = rng.normal(size=3)
        h = 1e-6
        R_p = rotation_from_euler_zyx(*(theta + h * theta_dot))
        R_m = rotation_from_euler_zyx(*(theta - h * theta_dot))
        R_dot = (R_p - R_m) / (2 * h)
        w_world = vee(R_dot @ rotation_from_euler_zyx(*theta).T)  # hat(w_W) = R_dot R^T
        T = euler_rate_matrix(theta)
        np.testing.assert_allclose(T @ theta_dot, w_world, atol=1e-8)
        # Drake's own map agrees
        w_drake = RollPitchYaw(theta).CalcAngularVelocityInParentFromRpyDt(theta_dot)
        np.testing.assert_allclose(T @ theta_dot, w_drake, atol=1e-14)
        # (3.3) is the inverse
        np.testing.assert_allclose(euler_rate_matrix_inverse(theta) @ T, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="singular"):
        euler_rate_matrix_inverse(np.array([0.0, math.pi / 2, 0.0]))


def test_kappa_inv_values(rng):
    assert kappa_inv(np.zeros(3)) == 1.0
    assert kappa_inv(np.array([1.0, 0.0, -2.0])) == pytest.approx(1.0, abs=1e-15)
    for _ in range(50):
        theta = rng.uniform(-math.pi, math.pi, size=3)
        T = euler_rate_matrix(theta)
        assert kappa_inv(theta) == pytest.approx(1.0 / np.linalg.cond(T, 2), rel=1e-9, abs=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kappa_inv(np.array([0.3, math.pi / 2, 0.2])) == 0.0
        assert kappa_inv(np.array([0.3, -math.pi / 2, 0.2])) == 0.0
    # approaches 0 as pitch -> pi/2, like sqrt(delta^2 / 4) = delta / 2
    for delta in (1e-2, 1e-4, 1e-6):
        assert kappa_inv(np.array([0.0, math.pi / 2 - delta, 0.0])) == pytest.approx(
            delta / 2, rel=1e-3
        )


def test_kappa_inv_monotone_in_pitch():
    pitches = np.linspace(0.0, math.pi / 2, 2001)
    k = np.array([kappa_inv(np.array([0.4, p, -1.1])) for p in pitches])
    assert np.all(np.diff(k) < 0.0)
    assert k[0] == 1.0 and k[-1] == 0.0
    assert np.all((k >= 0.0) & (k <= 1.0))
    # even in pitch
    k_neg = np.array([kappa_inv(np.array([0.4, -p, -1.1])) for p in pitches])
    np.testing.assert_allclose(k, k_neg, atol=1e-15)


def test_compiled_rpy_matrix_is_drakes():
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform(-3.0, 3.0, (20, 3)):
        np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw),
                                   rotation_from_euler_zyx(roll, pitch, yaw), atol=1e-14)
