"""Tests of panther_drake.dynamics.srb: wrench (3.7), dynamics (3.8) and the RKMK4 integrator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from panther_drake.dynamics.srb import (
    SrbParams,
    simulate,
    srb_dynamics,
    srb_step,
    state_from,
    unpack,
    wrench_from_forces,
)
from panther_drake.math.so3 import exp_so3, hat, vec
from panther_drake.robots.loading import panther_model
from panther_drake.robots.panther import PantherParams

MODEL = panther_model()
PANTHER = SrbParams.from_model(MODEL)  # Table 2.1

# Nominal feet of the author's SRB code, FL, FR, HL, HR, on the ground.
FEET = np.array(
    [[0.15, 0.094, 0.0], [0.15, -0.094, 0.0], [-0.15, 0.094, 0.0], [-0.15, -0.094, 0.0]]
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(31415)


def _invariants(X: np.ndarray, params: SrbParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World angular momentum R I w, rotational kinetic energy, orthonormality error."""
    R = X[:, 6:15].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major vec -> R
    w = X[:, 15:18]
    Iw = w @ params.inertia_B.T
    L = np.einsum("kij,kj->ki", R, Iw)
    E = 0.5 * np.einsum("ki,ki->k", w, Iw)
    ortho = np.max(np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)), axis=(1, 2))
    return L, E, ortho


# --------------------------------------------------------------------------
# Parameters and packing
# --------------------------------------------------------------------------
def test_panther_params_table_2_1():
    """Panther's single rigid body is its model's: Table 2.1's mass and inertia, as
    PantherParams writes them."""
    table = PantherParams()
    P = SrbParams.from_model(MODEL)
    assert P.mass == pytest.approx(table.total_mass, rel=1e-12)  # the URDF's links summed
    np.testing.assert_array_equal(P.inertia_B, np.diag(table.inertia_table))
    np.testing.assert_array_equal(P.a_g, [0.0, 0.0, -9.81])
    np.testing.assert_allclose(P.inertia_B @ P.inertia_B_inv, np.eye(3), atol=1e-14)
    # Table 2.1 violates the triangle inequality; the SRB model accepts it.
    I = np.diag(P.inertia_B)
    assert I[0] + I[2] < I[1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.mass = 1.0
    with pytest.raises(ValueError):
        P.inertia_B[0, 0] = 1.0  # read-only array


def test_params_from_model_read_the_model():
    """from_model takes the mass and srb_inertia_B of the model it is given (and gravity)."""
    inertia = np.array([[0.2, 0.01, 0.0], [0.01, 0.3, 0.0], [0.0, 0.0, 0.4]])
    other = dataclasses.replace(MODEL, mass=7.25, srb_inertia_B=inertia)
    P = SrbParams.from_model(other, gravity=3.7)
    assert P.mass == 7.25 and P.gravity == 3.7
    np.testing.assert_array_equal(P.inertia_B, inertia)
    np.testing.assert_array_equal(P.a_g, [0.0, 0.0, -3.7])
    assert SrbParams.from_model(MODEL).gravity == 9.81


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mass": 0.0, "inertia_B": np.eye(3)},
        {"mass": float("nan"), "inertia_B": np.eye(3)},
        {"mass": 1.0, "inertia_B": np.eye(2)},
        {"mass": 1.0, "inertia_B": np.diag([1.0, -1.0, 1.0])},
        {"mass": 1.0, "inertia_B": np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]])},
        {"mass": 1.0, "inertia_B": np.eye(3), "gravity": float("inf")},
    ],
)
def test_params_validation(kwargs):
    with pytest.raises(ValueError):
        SrbParams(**kwargs)


def test_state_pack_unpack(rng):
    p, v, w = rng.normal(size=(3, 3))
    R = exp_so3(rng.normal(size=3))
    x = state_from(p, v, R, w)
    assert x.shape == (18,)
    np.testing.assert_array_equal(x[6:9], R[:, 0])  # column-major vec(R)
    np.testing.assert_array_equal(x[6:15], vec(R))
    for a, b in zip(unpack(x), (p, v, R, w), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="rotation"):
        state_from(p, v, 2.0 * R, w)
    with pytest.raises(ValueError, match="NaN"):
        state_from(p, [np.nan, 0, 0], R, w)
    with pytest.raises(ValueError, match="3-vector"):
        state_from(np.zeros(4), v, R, w)
    with pytest.raises(ValueError, match="18"):
        unpack(np.zeros(17))


# --------------------------------------------------------------------------
# Wrench (3.7) and dynamics (3.8)
# --------------------------------------------------------------------------
def test_wrench_hand_example():
    p_com = np.array([0.0, 0.0, 0.2])
    u = np.zeros((4, 3))
    u[0] = [0.0, 0.0, 10.0]  # FL pushes up at r = (0.15, 0.094, -0.2)
    u[1] = [5.0, 0.0, 0.0]  # FR pushes forward at r = (0.15, -0.094, -0.2)
    # r_FL x u_FL = (0.94, -1.5, 0); r_FR x u_FR = (0, -1.0, 0.47)
    W = wrench_from_forces(p_com, FEET, u)
    np.testing.assert_allclose(W, [5.0, 0.0, 10.0, 0.94, -2.5, 0.47], atol=1e-15)
    np.testing.assert_array_equal(wrench_from_forces(p_com, FEET.ravel(), u.ravel()), W)
    # symmetric vertical support: pure force, no torque
    u_sym = np.tile([0.0, 0.0, 13.4875], (4, 1))
    np.testing.assert_allclose(
        wrench_from_forces(np.array([0.0, 0.0, 0.2]), FEET, u_sym), [0, 0, 53.95, 0, 0, 0],
        atol=1e-13,
    )  # fmt: skip
    with pytest.raises(ValueError):
        wrench_from_forces(p_com, FEET, np.zeros(11))
    with pytest.raises(ValueError):
        wrench_from_forces(p_com, FEET[:3], u)


def test_dynamics_standing_equilibrium():
    P = PANTHER
    x = state_from([0.0, 0.0, 0.2], np.zeros(3), np.eye(3), np.zeros(3))
    u = np.tile([0.0, 0.0, P.mass * P.gravity / 4], 4)
    np.testing.assert_allclose(srb_dynamics(x, u, FEET, P), np.zeros(18), atol=1e-14)


def test_dynamics_terms(rng):
    P = SrbParams(2.0, np.diag([0.1, 0.2, 0.3]), gravity=9.81)
    p, v, w = rng.normal(size=(3, 3))
    R = exp_so3(rng.normal(size=3))
    x = state_from(p, v, R, w)
    u = rng.normal(size=12)
    ext = rng.normal(size=6)
    xd = srb_dynamics(x, u, FEET, P, external_wrench=ext)
    F_tau = wrench_from_forces(p, FEET, u) + ext
    np.testing.assert_array_equal(xd[0:3], v)
    np.testing.assert_allclose(xd[3:6], F_tau[:3] / 2.0 + [0, 0, -9.81], atol=1e-14)
    np.testing.assert_allclose(xd[6:15], vec(R @ hat(w)), atol=1e-15)
    I = np.diag([0.1, 0.2, 0.3])
    # Euler's equations written out by hand for a diagonal inertia
    tb = R.T @ F_tau[3:]
    wd = [
        (tb[0] - (I[2, 2] - I[1, 1]) * w[1] * w[2]) / I[0, 0],
        (tb[1] - (I[0, 0] - I[2, 2]) * w[2] * w[0]) / I[1, 1],
        (tb[2] - (I[1, 1] - I[0, 0]) * w[0] * w[1]) / I[2, 2],
    ]
    np.testing.assert_allclose(xd[15:18], wd, atol=1e-12)


def test_dynamics_input_validation():
    P = PANTHER
    x = state_from(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        srb_dynamics(x, np.full(12, np.nan), FEET, P)
    with pytest.raises(ValueError, match="forces"):
        srb_dynamics(x, np.zeros(9), FEET, P)
    with pytest.raises(ValueError, match="18"):
        srb_dynamics(x[:15], np.zeros(12), FEET, P)
    with pytest.raises(ValueError, match="external_wrench"):
        srb_dynamics(x, np.zeros(12), FEET, P, external_wrench=np.zeros(3))
    with pytest.raises(ValueError, match="dt"):
        srb_step(x, np.zeros(12), FEET, P, 0.0)


# --------------------------------------------------------------------------
# Integrator
# --------------------------------------------------------------------------
def _reference(x0, u, feet, params, t_final, ext=None):
    sol = solve_ivp(
        lambda t, x: srb_dynamics(x, u, feet, params, ext),
        (0.0, t_final), x0, method="DOP853", rtol=1e-13, atol=1e-13,
    )  # fmt: skip
    return sol.y[:, -1]


def test_step_matches_high_accuracy_ode_solution(rng):
    P = PANTHER
    R0 = exp_so3(np.array([0.2, -0.3, 0.5]))
    # near-balanced stance; the residual torque spins the body up to ~10 rad/s in 0.5 s
    x0 = state_from([0.0, 0.0, 0.21], [0.05, -0.02, 0.03], R0, [1.0, -2.0, 0.5])
    u = np.tile([0.0, 0.0, P.mass * P.gravity / 4], 4) + 0.2 * rng.normal(size=12)
    feet = FEET + 0.01 * rng.normal(size=(4, 3))
    ext = np.array([0.5, -0.2, 0.1, 0.02, 0.01, -0.03])
    t_final = 0.5
    ref = _reference(x0, u, feet, P, t_final, ext)
    errs = []
    for dt in (0.01, 0.005):
        _, X = simulate(x0, u, feet, P, dt, t_final, external_wrench_fn=ext)
        errs.append(np.max(np.abs(X[-1] - ref)))
    assert errs[1] < 1e-6
    # fourth order: halving dt divides the error by ~16
    assert errs[0] / errs[1] > 12.0
    # at 1 ms the integrator reaches the reference to ~1e-10
    _, X = simulate(x0, lambda t, x: u, lambda t, x: feet, P, 1e-3, t_final, lambda t, x: ext)
    assert np.max(np.abs(X[-1] - ref)) < 1e-9


def test_simulate_equals_repeated_steps(rng):
    P = PANTHER
    x = state_from([0, 0, 0.2], [0.1, 0, 0], exp_so3([0.1, 0.2, 0.3]), [0.3, 0.2, -0.1])

    def u_fn(t, x):
        return np.tile([0.0, 0.0, 13.0 + 5.0 * math.sin(20 * t)], 4) + 0.1 * x[15:18].sum()

    t, X = simulate(x, u_fn, FEET, P, 2e-3, 0.0205)
    assert t.shape == (12,) and X.shape == (12, 18)
    assert t[-1] == 0.0205 and t[-2] == pytest.approx(0.02)  # last step shortened
    xk = x.copy()
    for k in range(11):
        xk = srb_step(xk, u_fn(t[k], xk), FEET, P, t[k + 1] - t[k])
        np.testing.assert_allclose(X[k + 1], xk, atol=1e-15)
    t0, X0 = simulate(x, u_fn, FEET, P, 1e-3, 0.0)
    assert t0.shape == (1,) and np.array_equal(X0[0], x)


@pytest.mark.parametrize(
    ("name", "params", "w0"),
    [
        # Panther's Table 2.1 inertia; a generic spin
        ("panther", SrbParams.from_model(MODEL, gravity=0.0), np.array([2.0, -1.0, 3.0])),
        # intermediate-axis tumble (Dzhanibekov): Izz = 0.075 is the middle moment
        ("tumble", SrbParams.from_model(MODEL, gravity=0.0), np.array([0.01, 0.01, 4.0])),
    ],
)
def test_free_rotation_conserves_momentum_and_energy(name, params, w0):
    R0 = exp_so3(np.array([0.3, -0.2, 0.1]))
    x0 = state_from(np.zeros(3), np.zeros(3), R0, w0)
    _, X = simulate(x0, None, None, params, 1e-3, 10.0)
    L, E, ortho = _invariants(X, params)
    dL = np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0])
    dE = np.max(np.abs(E - E[0])) / E[0]
    # measured over 10 s at 1 ms: dL ~1e-11, dE ~5e-13, ortho ~2e-14 (target was 1e-6)
    assert dL < 1e-10, dL
    assert dE < 1e-10, dE
    assert np.max(ortho) < 1e-12
    np.testing.assert_allclose(X[:, 0:6], 0.0, atol=0.0)  # no force: CoM stays put
    if name == "tumble":
        # the spin about the intermediate axis is unstable and flips sign
        assert X[0, 17] > 3.9 and np.min(X[:, 17]) < -3.9


def test_forces_cancelling_gravity_give_free_rotation():
    P = SrbParams(3.0, np.diag([1.0, 2.0, 3.0]), gravity=9.81)
    x0 = state_from([0, 0, 1], np.zeros(3), np.eye(3), [0.01, 2.0, 0.01])  # y is intermediate
    ext = np.array([0.0, 0.0, 3.0 * 9.81, 0.0, 0.0, 0.0])
    _, X = simulate(x0, None, None, P, 1e-3, 10.0, external_wrench_fn=ext)
    L, E, ortho = _invariants(X, P)
    assert np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0]) < 1e-10
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-10
    assert np.max(ortho) < 1e-12
    np.testing.assert_allclose(X[:, 0:3], np.broadcast_to([0, 0, 1.0], (len(X), 3)), atol=1e-12)
    assert np.min(X[:, 16]) < -1.9  # tumbled


def test_constant_force_closed_form(rng):
    P = PANTHER
    p0, v0 = np.array([0.1, -0.2, 0.3]), np.array([1.0, 0.5, 2.0])
    x0 = state_from(p0, v0, exp_so3([0.4, 0.1, -0.2]), [1.0, 2.0, -0.5])
    # foot forces (which also spin the body) plus an external force
    u = rng.normal(size=12) * 5.0
    ext = np.array([3.0, -1.0, 2.0, 0.0, 0.0, 0.0])
    F = u.reshape(4, 3).sum(axis=0) + ext[:3]
    t, X = simulate(x0, u, FEET, P, 1e-3, 2.0, external_wrench_fn=ext)
    a = F / P.mass + P.a_g
    p_exact = p0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    v_exact = v0 + a * t[:, None]
    np.testing.assert_allclose(X[:, 0:3], p_exact, rtol=0, atol=1e-10)
    np.testing.assert_allclose(X[:, 3:6], v_exact, rtol=0, atol=1e-10)
    assert np.max(np.abs(X[:, 15:18] - X[0, 15:18])) > 1.0  # the torque did act


def test_total_energy_of_spinning_projectile():
    P = PANTHER
    x0 = state_from([0, 0, 0], [1.0, 0.0, 4.0], np.eye(3), [3.0, 1.0, -2.0])
    _, X = simulate(x0, None, None, P, 1e-3, 1.0)
    _, E_rot, _ = _invariants(X, P)
    E = E_rot + 0.5 * P.mass * np.sum(X[:, 3:6] ** 2, axis=1) + P.mass * P.gravity * X[:, 2]
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-12


def test_simulate_validation():
    P = PANTHER
    x0 = state_from(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="t_final"):
        simulate(x0, None, None, P, 1e-3, -1.0)
    with pytest.raises(ValueError, match="NaN"):
        simulate(x0, lambda t, x: np.full(12, np.nan), FEET, P, 1e-3, 0.01)
    with pytest.raises(ValueError, match="p_feet"):
        simulate(x0, None, np.zeros((3, 3)), P, 1e-3, 0.01)
