"""Tests of panther_drake.math.bezier: Bernstein basis and the integration operator (A.1)-(A.2)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram
from pydrake.trajectories import BezierCurve
from scipy.integrate import quad
from scipy.special import comb

from panther_drake.math.bezier import (
    bernstein_basis,
    bezier_eval,
    differentiate_coefficients,
    integrate_coefficients,
    integration_operator,
    phi_matrix,
    to_drake,
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_bernstein_basis_values_and_partition_of_unity(rng):
    s = rng.uniform(0, 1, size=50)
    for M in range(0, 8):
        B = bernstein_basis(M, s)
        assert B.shape == (50, M + 1)
        np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-14)
        k = 3 if M >= 3 else M
        np.testing.assert_allclose(
            B[:, k], comb(M, k) * s**k * (1 - s) ** (M - k), rtol=1e-14
        )
    # scalar input gives a 1-D row; endpoints are the first/last basis function
    np.testing.assert_array_equal(bernstein_basis(4, 0.0), [1, 0, 0, 0, 0])
    np.testing.assert_array_equal(bernstein_basis(4, 1.0), [0, 0, 0, 0, 1])


def test_bernstein_matches_drake(rng):
    M = 5
    curve = BezierCurve(0.0, 1.0, rng.normal(size=(1, M + 1)))
    for s in rng.uniform(0, 1, size=10):
        B = bernstein_basis(M, s)
        drake = [curve.BernsteinBasis(i, s) for i in range(M + 1)]
        np.testing.assert_allclose(B, drake, atol=1e-14)


def test_bezier_eval_matches_drake(rng):
    for M in (1, 3, 6):
        alpha = rng.normal(size=(M + 1, 3))
        T, t0 = 0.37, 1.25
        curve = to_drake(alpha, t0, T)
        assert curve.start_time() == t0 and curve.end_time() == pytest.approx(t0 + T)
        assert curve.order() == M
        t = np.linspace(0, T, 17)
        X = bezier_eval(alpha, t, T)
        assert X.shape == (17, 3)
        X_drake = np.array([curve.value(t0 + ti).ravel() for ti in t])
        np.testing.assert_allclose(X, X_drake, atol=1e-13)
        # scalar time and 1-D coefficients
        assert bezier_eval(alpha, 0.1, T).shape == (3,)
        np.testing.assert_allclose(bezier_eval(alpha[:, 0], t, T), X[:, 0], atol=1e-15)
    # the curve interpolates its end control points
    np.testing.assert_allclose(bezier_eval(alpha, [0.0, T], T), alpha[[0, -1]], atol=1e-15)


def test_phi_matrix_is_a2():
    T = 0.3
    expected = np.array(
        [
            [-1, 1, 0, 0, 0],
            [0, -1, 1, 0, 0],
            [0, 0, -1, 1, 0],
            [0, 0, 0, -1, 1],
            [T / 4, 0, 0, 0, 0],
        ]
    )
    np.testing.assert_array_equal(phi_matrix(3, T), expected)
    assert phi_matrix(0, 1.0).shape == (2, 2)


@pytest.mark.parametrize("M", [2, 3, 4, 5, 6])
def test_integration_against_quadrature(rng, M):
    d = 3
    alpha = rng.normal(size=(M + 1, d)) * 5.0
    x0 = rng.normal(size=d)
    T = rng.uniform(0.1, 2.0)
    alpha_int = integrate_coefficients(alpha, x0, T)
    assert alpha_int.shape == (M + 2, d)
    t_check = np.linspace(0.0, T, 9)
    X = bezier_eval(alpha_int, t_check, T)
    for j in range(d):
        for i, t in enumerate(t_check):
            ref, _ = quad(lambda s, j=j: bezier_eval(alpha[:, j], s, T), 0.0, t, epsabs=1e-14)
            assert X[i, j] == pytest.approx(x0[j] + ref, abs=1e-10)
    # (A.1) solved directly with Phi gives the same coefficients
    lhs = (M + 1) / T * phi_matrix(M, T)
    np.testing.assert_allclose(
        np.linalg.solve(lhs, np.vstack([alpha, x0[None, :]])), alpha_int, atol=1e-12
    )
    # and the first M + 1 rows of (A.1) hold: (M+1)/T (b[i+1] - b[i]) = alpha[i]
    np.testing.assert_allclose((M + 1) / T * np.diff(alpha_int, axis=0), alpha, atol=1e-12)
    np.testing.assert_array_equal(alpha_int[0], x0)


def test_integration_against_cumulative_trapezoid(rng):
    from scipy.integrate import cumulative_trapezoid

    M, T = 4, 0.8
    alpha = rng.normal(size=(M + 1, 2))
    x0 = np.array([0.5, -1.0])
    t = np.linspace(0.0, T, 20001)
    ref = x0 + cumulative_trapezoid(bezier_eval(alpha, t, T), t, axis=0, initial=0.0)
    X = bezier_eval(integrate_coefficients(alpha, x0, T), t, T)
    np.testing.assert_allclose(X, ref, atol=1e-8)  # trapezoid error O(h^2)


@pytest.mark.parametrize("M", [0, 1, 2, 5])
def test_integration_operator_is_inverse_of_a1(M):
    T = 0.45
    A, B = integration_operator(M, T)
    assert A.shape == (M + 2, M + 1) and B.shape == (M + 2, 1)
    inv = np.linalg.inv((M + 1) / T * phi_matrix(M, T))
    np.testing.assert_allclose(np.hstack([A, B]), inv, atol=1e-13)


def test_integration_matches_drake_derivative(rng):
    M, T, t0 = 4, 0.6, 2.0
    alpha = rng.normal(size=(M + 1, 3))
    alpha_int = integrate_coefficients(alpha, rng.normal(size=3), T)
    curve = to_drake(alpha_int, t0, T)
    np.testing.assert_allclose(curve.MakeDerivative().control_points().T, alpha, atol=1e-12)
    D = curve.AsLinearInControlPoints(1).toarray()  # derivative.cp = cp @ D
    np.testing.assert_allclose((alpha_int.T @ D).T, alpha, atol=1e-12)
    np.testing.assert_allclose(differentiate_coefficients(alpha_int, T), alpha, atol=1e-12)
    # double integration (twist -> configuration, Appendix A)
    q_coeff = integrate_coefficients(alpha_int, np.zeros(3), T)
    assert q_coeff.shape == (M + 3, 3)
    np.testing.assert_allclose(
        to_drake(q_coeff, t0, T).MakeDerivative(2).control_points().T, alpha, atol=1e-11
    )


def test_integration_operator_with_decision_variables():
    M, T = 3, 0.5
    prog = MathematicalProgram()
    alpha = prog.NewContinuousVariables(M + 1, 3, "alpha")
    x0 = prog.NewContinuousVariables(1, 3, "x0")
    A, B = integration_operator(M, T)
    # numpy's object loops report a spurious FP "invalid" flag with Drake
    # expressions (RobotLocomotion/drake#17898); silence it locally.
    with np.errstate(invalid="ignore"):
        expr = A @ alpha + B @ x0
    assert expr.shape == (M + 2, 3)
    # the last coefficient is x0 + T/(M+1) * sum(alpha)
    value = np.arange(12.0).reshape(4, 3)
    env = {v: value[i, j] for (i, j), v in np.ndenumerate(alpha)}
    env.update({v: 1.0 for v in x0.ravel()})
    got = expr[-1, 1].Evaluate(env)
    assert got == pytest.approx(1.0 + T / (M + 1) * value[:, 1].sum(), abs=1e-14)


def test_input_validation():
    alpha = np.zeros((4, 3))
    with pytest.raises(ValueError, match="positive"):
        integrate_coefficients(alpha, np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="positive"):
        phi_matrix(3, -1.0)
    with pytest.raises(ValueError, match="positive"):
        bezier_eval(alpha, 0.0, float("nan"))
    with pytest.raises(ValueError, match="x0"):
        integrate_coefficients(alpha, np.zeros(2), 1.0)
    with pytest.raises(ValueError, match="shape"):
        integrate_coefficients(np.zeros((2, 2, 2)), np.zeros(2), 1.0)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        bernstein_basis(3, 1.5)
    with pytest.raises(ValueError, match="\\[0, 1\\]"):
        bezier_eval(alpha, 2.0, 1.0)
    with pytest.raises(ValueError, match="non-negative integer"):
        phi_matrix(-1, 1.0)
    with pytest.raises(ValueError, match="non-negative integer"):
        bernstein_basis(2.5, 0.3)
    with pytest.raises(ValueError, match="finite"):
        integrate_coefficients(np.full((3, 1), np.nan), [0.0], 1.0)
