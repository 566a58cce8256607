"""RF-MPC core (Section 3.2): linearization to second order, QP against a
reference solver, constraints, bad input, and a closed-loop stand."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.control.mpc_qp import HorizonProblem
from panther_drake.control.qp import QP_SOLVERS, QpProblem, QpSolver, make_qp_solver
from panther_drake.control.rf_mpc import (
    MpcReference,
    RfMpc,
    linearize_srb,
    psi_prediction_error,
    table_b1,
)
from panther_drake.dynamics.srb import SrbParams, srb_dynamics, srb_step, state_from
from panther_drake.math.so3 import exp_so3, hat, log_so3, right_jacobian_inverse
from panther_drake.robots.loading import panther_model

PARAMS = SrbParams.from_model(panther_model())  # Table 2.1
FEET = np.array([[0.15, 0.094, 0.0], [0.15, -0.094, 0.0], [-0.15, 0.094, 0.0],
                 [-0.15, -0.094, 0.0]])
WEIGHT = PARAMS.mass * PARAMS.gravity


def _op_point(seed: int = 0):
    """A generic operating point: tilted, spinning, pushing with all four feet."""
    rng = np.random.default_rng(seed)
    p = np.array([0.02, -0.01, 0.21])
    v = np.array([0.3, -0.1, 0.05])
    R = exp_so3(np.array([0.3, -0.5, 0.8]))
    w = np.array([1.5, -2.0, 0.7])
    u = np.tile([0.0, 0.0, WEIGHT / 4], 4) + rng.normal(0, 3.0, 12)
    return p, v, R, w, u


def _local_euler_step(p, v, R_op, xi, w, u, feet, dt):
    """The nonlinear SRB model (3.8) in the MPC's coordinates ``R = R_op exp(xi)``,
    stepped with the same forward-Euler rule (3.22) the linearization uses."""
    R = R_op @ exp_so3(xi)
    xdot = srb_dynamics(state_from(p, v, R, w), u, feet, PARAMS)
    xi_dot = right_jacobian_inverse(xi) @ w  # exact d/dt of xi for R_op fixed
    return np.concatenate([p + dt * v, v + dt * xdot[3:6], xi + dt * xi_dot, w + dt * xdot[15:]])


def _prediction_errors(eps_values, torque_in_body_frame=True, dt=0.01, seed=0):
    p, v, R, w, u = _op_point(seed)
    A, B, d = linearize_srb(p, R, w, u, FEET, PARAMS, dt,
                            torque_in_body_frame=torque_in_body_frame)
    rng = np.random.default_rng(seed + 1)
    dx = rng.normal(size=12)
    du = rng.normal(size=12) * 10.0
    errors = []
    for eps in eps_values:
        x0 = np.concatenate([p, v, np.zeros(3), w]) + eps * dx
        x_lin = A @ x0 + B @ (eps * du) + d
        x_nl = _local_euler_step(x0[0:3], x0[3:6], R, x0[6:9], x0[9:12], u + eps * du, FEET, dt)
        errors.append(np.linalg.norm(x_lin - x_nl))
    return np.array(errors)


def test_linearization_is_second_order():
    """The one-step prediction error falls like eps^2 over four decades."""
    eps = np.logspace(-1, -4, 7)
    err = _prediction_errors(eps)
    slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 1.9 < slope < 2.1, (slope, err)
    local = np.diff(np.log(err)) / np.diff(np.log(eps))
    assert np.all(np.abs(local - 2.0) < 0.15), local


def test_printed_equation_is_only_first_order():
    """The erratum: with tau_op in place of R_op^T tau_op in (3.16)/(3.28) the
    error falls only like eps (the test that catches this class of slip)."""
    eps = np.logspace(-2, -5, 4)
    err = _prediction_errors(eps, torque_in_body_frame=False)
    slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 0.9 < slope < 1.1, slope


def test_linearization_at_zero_perturbation_matches_euler_step():
    p, v, R, w, u = _op_point(3)
    A, _B, d = linearize_srb(p, R, w, u, FEET, PARAMS, 0.02)
    x0 = np.concatenate([p, v, np.zeros(3), w])
    x_nl = _local_euler_step(p, v, R, np.zeros(3), w, u, FEET, 0.02)
    np.testing.assert_allclose(A @ x0 + d, x_nl, atol=1e-12)


def _euler_rotation_map(M, xi, w, dt):
    """(3.22)-(3.25) before linearization: ``xi_{k+1}`` in the tangent space at ``R_b``
    from ``R_b (I + hat(xi_{k+1})) = R (I + hat(xi)) (I + dt hat(w))``, ``M = R_b^T R``,
    projected by ``N^+ vec(.)`` (the vee of the skew part)."""
    X = M @ (np.eye(3) + hat(xi)) @ (np.eye(3) + dt * hat(w))
    S = 0.5 * (X - X.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


@pytest.mark.parametrize("transported", [False, True])
def test_rotation_rows_are_the_jacobian_of_the_euler_map(transported):
    """The closed-form rotation rows of (3.30), scheme 2 (R_next = R_op) and scheme 1
    (R_next != R_op), are the Jacobian of the unlinearized map (3.22)-(3.25) at
    (xi = 0, w_op), by central differences (exact up to round-off: the map is bilinear),
    and reproduce its value there."""
    p, _v, R, w, u = _op_point(1)
    dt = 0.03
    R_next = R @ exp_so3(np.array([0.2, -0.1, 0.3])) if transported else None
    A, _B, d = linearize_srb(p, R, w, u, FEET, PARAMS, dt, R_next=R_next)
    M = np.eye(3) if R_next is None else R_next.T @ R
    h = 1e-4
    J_xi = np.column_stack([(_euler_rotation_map(M, h * e, w, dt)
                             - _euler_rotation_map(M, -h * e, w, dt)) / (2 * h)
                            for e in np.eye(3)])
    J_w = np.column_stack([(_euler_rotation_map(M, np.zeros(3), w + h * e, dt)
                            - _euler_rotation_map(M, np.zeros(3), w - h * e, dt)) / (2 * h)
                           for e in np.eye(3)])
    np.testing.assert_allclose(A[6:9, 6:9], J_xi, rtol=0, atol=1e-11)
    np.testing.assert_allclose(A[6:9, 9:12], J_w, rtol=0, atol=1e-11)
    np.testing.assert_allclose(A[6:9, 9:12] @ w + d[6:9],
                               _euler_rotation_map(M, np.zeros(3), w, dt), rtol=0, atol=1e-14)
    if not transported:  # exactly (3.25)
        np.testing.assert_allclose(A[6:9, 6:9], np.eye(3) - 0.5 * dt * hat(w), atol=1e-15)
        np.testing.assert_array_equal(d[6:9], 0.0)


def test_batched_linearization_matches_the_nonlinear_model_per_step():
    """A batch of K operating points and footholds: at each one the affine model (3.30)
    reproduces the nonlinear Euler step at zero perturbation (scheme 2), and batches
    of one broadcast."""
    rng = np.random.default_rng(8)
    K, dt = 5, 0.02
    p = rng.normal(0, 0.05, (K, 3)) + np.array([0.0, 0.0, 0.2])
    R = np.array([exp_so3(rng.normal(0, 0.6, 3)) for _ in range(K)])
    w = rng.normal(0, 2.0, (K, 3))
    u = np.tile([0.0, 0.0, WEIGHT / 4], (K, 4)) + rng.normal(0, 5.0, (K, 12))
    feet = FEET + rng.normal(0, 0.05, (K, 4, 3))
    A, _B, d = linearize_srb(p, R, w, u[0], feet, PARAMS, dt)  # u broadcast
    assert A.shape == (K, 12, 12) and d.shape == (K, 12)
    for k in range(K):
        x0 = np.concatenate([p[k], np.zeros(3), np.zeros(3), w[k]])
        x_nl = _local_euler_step(p[k], np.zeros(3), R[k], np.zeros(3), w[k], u[0], feet[k], dt)
        np.testing.assert_allclose(A[k] @ x0 + d[k], x_nl, atol=1e-12)
    with pytest.raises(ValueError, match="batch sizes"):
        linearize_srb(p[:2], R[:3], w[0], u[0], feet[0], PARAMS, dt)
    with pytest.raises(ValueError, match="p_feet"):
        linearize_srb(p[0], R[0], w[0], u[0], feet[0, :3], PARAMS, dt)


def test_ltv_transport_between_tangent_spaces():
    """Scheme 1: xi_{k+1} is based at R_next; for w = 0 and no torque the rotation
    does not move, so xi_{k+1} must be log(R_next^T R) to first order."""
    R = exp_so3(np.array([0.2, 0.1, -0.3]))
    R_next = R @ exp_so3(np.array([1e-3, -2e-3, 5e-4]))
    _A, _B, d = linearize_srb(np.zeros(3), R, np.zeros(3), np.zeros(12), FEET, PARAMS, 0.01,
                            R_next=R_next)
    np.testing.assert_allclose(d[6:9], log_so3(R_next.T @ R), atol=1e-8)


# --------------------------------------------------------------------------
# QP
# --------------------------------------------------------------------------
def _reference(N=6, contact=None, p=(0.0, 0.0, 0.2), w=(0.0, 0.0, 0.0), tilt=0.0):
    if contact is None:
        contact = np.ones((N, 4), bool)
        contact[:, 1] = contact[:, 2] = False
        contact[3:] = ~contact[3:]
    contact = np.asarray(contact, bool)
    n = np.maximum(contact.sum(1, keepdims=True), 1)
    u = np.repeat(contact, 3, axis=1) * np.tile([0, 0, 1.0], 4) * WEIGHT / n
    R = exp_so3(np.array([0.0, tilt, 0.0]))
    return MpcReference(
        p=np.tile(p, (N + 1, 1)) + np.outer(np.arange(N + 1), [0.01, 0, 0]),
        v=np.tile([0.1, 0.0, 0.0], (N + 1, 1)), R=np.tile(R, (N + 1, 1, 1)),
        w=np.tile(w, (N + 1, 1)), u=u, contact=contact, p_feet=np.tile(FEET, (N, 1, 1)),
    )


def _state(dp=(0.01, -0.005, -0.01), xi=(0.05, -0.03, 0.02), w=(0.2, -0.1, 0.3)):
    return state_from(np.array([0, 0, 0.2]) + dp, np.array([0.05, 0.02, 0.0]),
                      exp_so3(np.array(xi)), np.array(w))


def _sparse_qp(h: HorizonProblem):
    """The uncondensed QP (3.42)-(3.43), assembled independently of
    :func:`condense`: z = [du_0, x_1, ..., du_{N-1}, x_N]."""
    N = h.A.shape[0]
    n = 24 * N
    P = np.zeros((n, n))
    c = np.zeros(n)
    Aeq, beq = [], []
    iu = [24 * k for k in range(N)]
    ix = [24 * k + 12 for k in range(N)]
    for k in range(N):
        # Control cost (du - g)^T Ru (du - g).
        P[iu[k]:iu[k] + 12, iu[k]:iu[k] + 12] += 2 * np.diag(h.Ru[k])
        c[iu[k]:iu[k] + 12] += -2 * h.Ru[k] * h.g[k]
        # State cost (E x - f)^T W (E x - f).
        EW = h.E[k].T @ np.diag(h.W[k])
        P[ix[k]:ix[k] + 12, ix[k]:ix[k] + 12] += 2 * EW @ h.E[k]
        c[ix[k]:ix[k] + 12] += -2 * EW @ h.f[k]
        # Dynamics x_{k+1} - A x_k - B du_k = d (x_0 known).
        row = np.zeros((12, n))
        row[:, ix[k]:ix[k] + 12] = np.eye(12)
        row[:, iu[k]:iu[k] + 12] = -h.B[k]
        rhs = h.d[k].copy()
        if k == 0:
            rhs += h.A[0] @ h.x0
        else:
            row[:, ix[k - 1]:ix[k - 1] + 12] = -h.A[k]
        Aeq.append(row)
        beq.append(rhs)
        # Swing legs: u = u_lin + du = 0 as equalities.
        for leg in range(4):
            if not h.contact[k, leg]:
                sel = np.zeros((3, n))
                sel[:, iu[k] + 3 * leg:iu[k] + 3 * leg + 3] = np.eye(3)
                Aeq.append(sel)
                beq.append(-h.u_lin[k, 3 * leg:3 * leg + 3])
    Ain, bin_ = [], []
    for k in range(N):
        for leg in range(4):
            if not h.contact[k, leg]:
                continue
            t1, t2, nn = h.frames[k, leg]
            ul = h.u_lin[k, 3 * leg:3 * leg + 3]
            for a in (t1 - h.mu * nn, -t1 - h.mu * nn, t2 - h.mu * nn, -t2 - h.mu * nn):
                r = np.zeros(n)
                r[iu[k] + 3 * leg:iu[k] + 3 * leg + 3] = a
                Ain.append(r)
                bin_.append(-a @ ul)
            r = np.zeros(n)
            r[iu[k] + 3 * leg:iu[k] + 3 * leg + 3] = nn
            Ain += [r, -r]
            bin_ += [h.fz_max[k, leg] - nn @ ul, -(h.fz_min[k, leg] - nn @ ul)]
    return P, c, np.vstack(Aeq), np.concatenate(beq), np.array(Ain), np.array(bin_)


def _solve_sparse_with_drake(P, c, Aeq, beq, Ain, bin_):
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(P.shape[0], "z")
    prog.AddQuadraticCost(P, c, z, is_convex=True)
    prog.AddLinearEqualityConstraint(Aeq, beq, z)
    prog.AddLinearConstraint(Ain, np.full(bin_.size, -np.inf), bin_, z)
    opts = SolverOptions()
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        opts.SetOption(ClarabelSolver.id(), name, 1e-12)
    result = ClarabelSolver().Solve(prog, None, opts)
    assert result.is_success()
    return result.GetSolution(z)


def _sparse_forces(zs, N):
    return np.array([zs[24 * k:24 * k + 12] for k in range(N)])


@pytest.mark.parametrize("w_d", [(0.0, 0.0, 0.0), (0.4, -0.3, 0.6)])
@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_condensed_qp_matches_sparse_reference_solver(scheme, w_d):
    """The condensed QP of every back end agrees with the sparse form (3.42)-(3.43)
    solved by Drake's Clarabel to 1e-6 N (with w_d != 0 the error maps E_k of (3.34)
    are not the identity)."""
    cfg = table_b1("trot", scheme=scheme)
    ref = _reference(w=w_d)
    x = _state()
    u_op = ref.u[0] + np.tile([0.5, -0.3, 2.0], 4) * np.repeat(ref.contact[0], 3)
    mpc = RfMpc(cfg, PARAMS)
    h, _, u_lin = mpc.build(x, u_op, ref)
    du_ref = _sparse_forces(_solve_sparse_with_drake(*_sparse_qp(h)), cfg.horizon)
    for name in QP_SOLVERS:
        sol = RfMpc(table_b1("trot", scheme=scheme, solver=name), PARAMS).solve(x, u_op, ref)
        assert sol.success, (name, sol.status)
        np.testing.assert_allclose(sol.u_plan, u_lin + du_ref, atol=1e-6, err_msg=name)


def test_back_ends_agree_with_active_friction_constraints():
    """A large lateral error makes the friction pyramid active; all back ends agree."""
    ref = _reference()
    x = _state(dp=(0.0, 0.08, -0.03), xi=(0.3, 0.0, 0.0), w=(3.0, 0.0, 0.0))
    u_op = ref.u[0]
    plans = {}
    for name in QP_SOLVERS:
        sol = RfMpc(table_b1("trot", solver=name), PARAMS).solve(x, u_op, ref)
        assert sol.success
        plans[name] = sol.u_plan
    f = plans["daqp"].reshape(-1, 4, 3)
    stance = ref.contact
    # Legs with (numerically) zero normal force have a round-off tangential/normal ratio.
    loaded = stance & (f[..., 2] > 1e-6)
    ratio = np.abs(f[..., :2]).max(axis=-1)[loaded] / f[..., 2][loaded]
    assert np.isclose(ratio.max(), 0.6, atol=1e-9), "pyramid should be active"
    for name in QP_SOLVERS:
        np.testing.assert_allclose(plans[name], plans["daqp"], atol=1e-6, err_msg=name)


def test_force_constraints_hold():
    cfg = table_b1("trot")
    ref = _reference()
    for seed in range(5):
        rng = np.random.default_rng(seed)
        x = _state(dp=rng.normal(0, 0.03, 3), xi=rng.normal(0, 0.2, 3), w=rng.normal(0, 1, 3))
        sol = RfMpc(cfg, PARAMS).solve(x, ref.u[0], ref)
        assert sol.success
        f = sol.u_plan.reshape(-1, 4, 3)
        fz = f[..., 2]
        assert np.all(f[~ref.contact] == 0.0), "swing feet carry no force"
        n = ref.contact.sum(1, keepdims=True)
        assert np.all(fz[ref.contact] >= -1e-9)
        assert np.all((fz - 3 * WEIGHT / n)[ref.contact] <= 1e-9)
        assert np.all(np.abs(f[..., 0]) <= 0.6 * fz + 1e-9)
        assert np.all(np.abs(f[..., 1]) <= 0.6 * fz + 1e-9)


def test_prediction_is_consistent_with_dynamics():
    cfg = table_b1("trot")
    ref = _reference()
    x = _state()
    mpc = RfMpc(cfg, PARAMS)
    sol = mpc.solve(x, ref.u[0], ref)
    h, _, u_lin = mpc.build(x, ref.u[0], ref)
    du = sol.u_plan - u_lin
    for k in range(cfg.horizon):
        pred = h.A[k] @ sol.x_pred[k] + h.B[k] @ du[k] + h.d[k]
        np.testing.assert_allclose(sol.x_pred[k + 1], pred, atol=1e-9)


def test_pure_flight_horizon_is_well_posed():
    ref = _reference(contact=np.zeros((6, 4), bool))
    x = _state()
    sol = RfMpc(table_b1("trot"), PARAMS).solve(x, np.tile([0, 0, 10.0], 4), ref)
    assert sol.success and sol.num_vars == 0
    np.testing.assert_array_equal(sol.u, np.zeros(12))
    # Ballistic prediction: v_z falls by g dt per step.
    np.testing.assert_allclose(np.diff(sol.x_pred[:, 5]), -PARAMS.gravity * 0.08, atol=1e-12)


class _FailingSolver(QpSolver):
    name = "failing"

    def _solve(self, problem: QpProblem):
        return np.full(problem.num_vars, np.nan), False, "forced failure", 0


def test_qp_failure_returns_previous_plan_shifted():
    cfg = table_b1("trot")
    ref = _reference()
    x = _state()
    good = RfMpc(cfg, PARAMS).solve(x, ref.u[0], ref)
    bad = RfMpc(cfg, PARAMS, solver=_FailingSolver()).solve(x, ref.u[0], ref, previous=good)
    assert not bad.success and "forced failure" in bad.status
    mask = np.repeat(ref.contact, 3, axis=1)
    np.testing.assert_allclose(bad.u_plan[:-1], good.u_plan[1:] * mask[:-1])
    # Without a previous plan: the reference forces.
    bad2 = RfMpc(cfg, PARAMS, solver=_FailingSolver()).solve(x, ref.u[0], ref)
    np.testing.assert_allclose(bad2.u, ref.u[0])


def test_bad_input_raises_clear_errors():
    cfg = table_b1("trot")
    mpc = RfMpc(cfg, PARAMS)
    ref = _reference()
    x = _state()
    with pytest.raises(ValueError, match="18-vector"):
        mpc.solve(x[:12], ref.u[0], ref)
    xn = x.copy()
    xn[2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        mpc.solve(xn, ref.u[0], ref)
    xr = x.copy()
    xr[6] += 0.01
    with pytest.raises(ValueError, match="rotation"):
        mpc.solve(xr, ref.u[0], ref)
    with pytest.raises(ValueError, match="12 forces"):
        mpc.solve(x, np.zeros(9), ref)
    with pytest.raises(ValueError, match="horizon"):
        mpc.solve(x, ref.u[0], _reference(N=4))
    with pytest.raises(ValueError, match="shape"):
        MpcReference(p=ref.p[:-1], v=ref.v, R=ref.R, w=ref.w, u=ref.u, contact=ref.contact,
                     p_feet=ref.p_feet)
    with pytest.raises(ValueError, match="infeasible"):
        table_b1("trot", fz_min=50.0, fz_max=20.0)
    with pytest.raises(ValueError, match="infeasible"):
        RfMpc(table_b1("trot", fz_min=90.0), PARAMS).solve(x, ref.u[0], ref)
    with pytest.raises(ValueError, match="gamma"):
        table_b1("trot", gamma=1.5)
    with pytest.raises(ValueError, match="unknown QP solver"):
        make_qp_solver("nope")


def test_psi_is_zero_for_perfect_prediction():
    Rs = np.array([exp_so3(np.array([0.0, 0.1 * k, 0.0])) for k in range(4)])
    assert psi_prediction_error(Rs, Rs) < 1e-12
    bar = Rs @ (np.eye(3) + hat(np.array([0.0, 0.05, 0.0])))
    assert psi_prediction_error(bar, Rs) > 0.1


def test_closed_loop_stand_recovers_from_a_perturbation():
    """MPC at 100 Hz on (3.8) integrated at 1 ms, four feet fixed: a 2 cm / 0.15 rad
    offset is removed within 1 s."""
    cfg = table_b1("trot")
    mpc = RfMpc(cfg, PARAMS)
    contact = np.ones((cfg.horizon, 4), bool)
    ref = _reference(contact=contact)
    ref.p[:] = [0.0, 0.0, 0.2]
    ref.v[:] = 0.0
    x = state_from(np.array([0.02, -0.02, 0.18]), np.zeros(3),
                   exp_so3(np.array([0.1, -0.1, 0.05])), np.zeros(3))
    u = ref.u[0].copy()
    sol = None
    for _ in range(100):  # 1 s at f_MPC = 100 Hz (Table B.1)
        sol = mpc.solve(x, u, ref, previous=sol)
        assert sol.success
        u = sol.u
        for _ in range(10):
            x = srb_step(x, u, FEET, PARAMS, 1e-3)
    R = x[6:15].reshape(3, 3, order="F")
    assert np.linalg.norm(x[0:3] - [0, 0, 0.2]) < 2e-3
    assert np.linalg.norm(log_so3(R)) < 5e-3
    np.testing.assert_allclose(u.reshape(4, 3)[:, 2].sum(), WEIGHT, rtol=1e-2)


# --------------------------------------------------------------------------
# Recorded trot problems, solver state and the step's own state
# --------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_recorded_trot_steps_match_the_sparse_qp(scheme):
    """On problems recorded from a trot rollout (the `panther bench mpc` workload:
    changing contacts, footholds, rotating reference), the step's forces are those of
    the uncondensed QP (3.42)-(3.43) solved by Clarabel, to 1e-6 N."""
    from panther_drake.benchmarks.mpc import record_trot_problems

    cfg = table_b1("trot", scheme=scheme)
    mpc = RfMpc(cfg, PARAMS)
    for x18, u_op, ref in record_trot_problems(cfg.horizon, steps=40)[5::9]:
        sol = mpc.solve(x18, u_op, ref)
        assert sol.success
        h, _, u_lin = mpc.build(x18, u_op, ref)
        du = _sparse_forces(_solve_sparse_with_drake(*_sparse_qp(h)), cfg.horizon)
        np.testing.assert_allclose(sol.u_plan, u_lin + du, atol=1e-6)


def test_osqp_result_depends_only_on_the_problem():
    """No warm start from the solver's history: the same problem gives the same
    forces after other problems were solved."""
    ref = _reference()
    mpc = RfMpc(table_b1("trot", solver="osqp"), PARAMS)
    x = _state()
    first = mpc.solve(x, ref.u[0], ref)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        mpc.solve(_state(dp=rng.normal(0, 0.03, 3), xi=rng.normal(0, 0.2, 3)), ref.u[0], ref)
    again = mpc.solve(x, ref.u[0], ref)
    assert first.success and again.success
    np.testing.assert_array_equal(again.u_plan, first.u_plan)
    assert again.iterations == first.iterations > 0


def test_solve_writes_no_state_and_reports_iterations():
    """``solve`` rebinds no attribute of the MPC or its QP back end and changes none of
    their arrays; the QP iteration count comes with the solution."""
    mpc = RfMpc(table_b1("trot"), PARAMS)

    def snapshot():
        objs = {**{("mpc", k): v for k, v in vars(mpc).items()},
                **{("qp", k): v for k, v in vars(mpc.qp_solver).items()}}
        return {k: (v, v.copy() if isinstance(v, np.ndarray) else None)
                for k, v in objs.items()}

    before = snapshot()
    ref = _reference(w=(0.1, -0.2, 0.3))
    sol = mpc.solve(_state(), ref.u[0], ref)
    assert sol.success and sol.iterations >= 1
    after = snapshot()
    assert before.keys() == after.keys()
    for k, (obj, values) in before.items():
        assert after[k][0] is obj, k
        if values is not None:
            np.testing.assert_array_equal(obj, values, err_msg=str(k))


# --------------------------------------------------------------------------
# The packed reference, the step's input checks and its glue
# --------------------------------------------------------------------------
def _random_port_reference(N=6, seed=0):
    """A reference vector packed by the GaitScheduler's own packing, and its fields."""
    from panther_drake.reference import gait_reference

    rng = np.random.default_rng(seed)
    X = np.array([state_from(rng.normal(size=3), rng.normal(size=3), exp_so3(rng.normal(size=3)),
                             rng.normal(size=3)) for _ in range(N + 1)])
    U, feet = rng.normal(size=(N, 12)), rng.normal(size=(N, 4, 3))
    schedule = rng.random(4 * N)  # stance where > 0.5
    vector = gait_reference.pack_reference(X, U, feet.reshape(N, 12))
    return vector, schedule, X, U, feet


def test_reference_is_packed_as_the_gait_schedulers_port():
    """MpcReference.from_vector reads the GaitScheduler's reference port without a copy, and
    its fields are those the scheduler packed (vec(R) column-major); the field constructor
    packs the same vector."""
    from panther_drake.reference import gait_reference

    N = 6
    vector, schedule, X, U, feet = _random_port_reference(N)
    ref = MpcReference.from_vector(vector, schedule)
    assert np.shares_memory(ref.data, vector) and ref.horizon == N  # no copy
    np.testing.assert_array_equal(ref.contact, schedule.reshape(N, 4) > 0.5)
    np.testing.assert_array_equal(ref.p, X[:, 0:3])
    np.testing.assert_array_equal(ref.v, X[:, 3:6])
    np.testing.assert_array_equal(ref.w, X[:, 15:18])
    np.testing.assert_array_equal(ref.R, X[:, 6:15].reshape(N + 1, 3, 3).transpose(0, 2, 1))
    np.testing.assert_array_equal(ref.u, U)
    np.testing.assert_array_equal(ref.p_feet, feet)
    fields = gait_reference.unpack_reference(vector, N)
    for name, value in fields.items():
        np.testing.assert_array_equal(getattr(ref, name), value, err_msg=name)
    packed = MpcReference(**fields, contact=ref.contact)
    np.testing.assert_array_equal(packed.data, vector)
    np.testing.assert_array_equal(packed.frames, np.tile(np.eye(3), (N, 4, 1, 1)))
    ref.p[:, 2] = 0.3  # the fields are views of the packed vector
    assert np.all(vector[2:18 * (N + 1):18] == 0.3)


@pytest.mark.parametrize("field", ["p", "v", "R", "w", "u", "p_feet"])
def test_non_finite_reference_is_rejected_by_the_step(field):
    """A NaN or inf anywhere in the reference (checked in the compiled step, not when the
    reference is made) raises ValueError in solve and build, of the RF- and the EA-MPC."""
    from panther_drake.control.ea_mpc import EaMpc

    cfg = table_b1("trot")
    x = _state()
    for bad in (np.nan, np.inf):
        ref = _reference()
        getattr(ref, field)[-1].flat[0] = bad
        u_op = np.tile([0.0, 0.0, WEIGHT / 4], 4)
        with pytest.raises(ValueError, match="reference contains NaN or inf"):
            RfMpc(cfg, PARAMS).solve(x, u_op, ref)
        with pytest.raises(ValueError, match="reference contains NaN or inf"):
            RfMpc(cfg, PARAMS).build(x, u_op, ref)
        with pytest.raises(ValueError, match="reference contains NaN or inf"):
            EaMpc(cfg, PARAMS).solve(x, u_op, ref)


def test_non_finite_forces_and_bad_packed_references_raise():
    cfg = table_b1("trot")
    mpc = RfMpc(cfg, PARAMS)
    ref, x = _reference(), _state()
    for bad in (np.nan, -np.inf):
        u_op = ref.u[0].copy()
        u_op[4] = bad
        with pytest.raises(ValueError, match="u_op contains NaN or inf"):
            mpc.solve(x, u_op, ref)
    vector, schedule, *_ = _random_port_reference(cfg.horizon)
    with pytest.raises(ValueError, match="horizon"):  # one entry short
        mpc.solve(x, ref.u[0], MpcReference.from_vector(vector[:-1], schedule))
    with pytest.raises(ValueError, match="horizon"):  # contacts of another horizon
        mpc.solve(x, ref.u[0], MpcReference.from_vector(vector, schedule[:-4]))
    with pytest.raises(ValueError, match="vector"):
        MpcReference.from_vector(vector.reshape(-1, 2), schedule)
    with pytest.raises(ValueError, match="frames"):
        MpcReference.from_vector(vector, schedule, frames=np.zeros((cfg.horizon, 3, 3, 3)))


def test_inputs_of_any_layout_give_the_same_step():
    """The compiled step takes C-contiguous float arrays: strided, integer, nested-list,
    (4, 3) and read-only inputs are converted (or read in place) and give the step of
    their contiguous float copies, bit for bit."""
    cfg = table_b1("trot")
    mpc = RfMpc(cfg, PARAMS)
    ref, x = _reference(w=(0.1, -0.2, 0.3)), _state()
    u_op = np.round(ref.u[0]) + np.tile([1.0, -2.0, 3.0], 4) * np.repeat(ref.contact[0], 3)
    want = mpc.solve(x, u_op, ref)
    strided_x = np.repeat(x, 2)[::2]
    readonly_u = u_op.copy()
    readonly_u.setflags(write=False)
    frames = np.broadcast_to(np.eye(3), (cfg.horizon, 4, 3, 3))  # not contiguous
    odd_ref = MpcReference(p=ref.p, v=ref.v.tolist(), R=ref.R, w=np.asfortranarray(ref.w),
                           u=ref.u, contact=ref.contact.astype(int), p_feet=ref.p_feet,
                           frames=frames)
    for xi, ui, ri in ((strided_x, u_op, ref), (x.tolist(), u_op.astype(int), ref),
                       (x, u_op.reshape(4, 3), odd_ref), (x, readonly_u, ref)):
        got = mpc.solve(xi, ui, ri)
        assert got.success
        np.testing.assert_array_equal(got.u_plan, want.u_plan)
        np.testing.assert_array_equal(got.x_pred, want.x_pred)
        np.testing.assert_array_equal(got.R_pred, want.R_pred)


@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_step_equals_its_stages_on_recorded_trot_problems(scheme):
    """solve (one compiled call before the QP, one after) gives, bit for bit, the forces
    and predicted states of its stages called one by one: build, condense, the QP back
    end on the QpProblem, the forces and states of the CondensedQp."""
    from panther_drake.benchmarks.mpc import record_trot_problems
    from panther_drake.control.mpc_qp import condense

    cfg = table_b1("trot", scheme=scheme)
    mpc = RfMpc(cfg, PARAMS)
    for x18, u_op, ref in record_trot_problems(cfg.horizon, steps=30)[::3]:
        sol = mpc.solve(x18, u_op, ref)
        h, R_lin, u_lin = mpc.build(x18, u_op, ref)
        cq = condense(h)
        res = mpc.qp_solver.solve(cq.qp)
        assert sol.success and res.success and sol.iterations == res.iterations
        u_plan = u_lin + cq.forces(res.z)
        u_plan[~np.repeat(ref.contact, 3, axis=1)] = 0.0
        np.testing.assert_array_equal(sol.u_plan, u_plan)
        np.testing.assert_array_equal(sol.u, u_plan[0])
        X = cq.trajectory(res.z)
        np.testing.assert_array_equal(sol.x_pred, X)
        np.testing.assert_allclose(sol.R_pred, R_lin + R_lin @ hat(X[:, 6:9]), rtol=0,
                                   atol=1e-15)  # (3.9), numpy's products: to round-off
        assert sol.num_vars == cq.qp.num_vars and sol.qp_time > 0.0


def test_previous_plan_may_be_an_array():
    """A failed QP shifts the previous plan, given as the MpcSolution or as its u_plan."""
    cfg = table_b1("trot")
    ref, x = _reference(), _state()
    good = RfMpc(cfg, PARAMS).solve(x, ref.u[0], ref)
    failing = RfMpc(cfg, PARAMS, solver=_FailingSolver())
    a = failing.solve(x, ref.u[0], ref, previous=good)
    b = failing.solve(x, ref.u[0], ref, previous=good.u_plan)
    assert not a.success and not b.success
    np.testing.assert_array_equal(a.u_plan, b.u_plan)
    mask = np.repeat(ref.contact, 3, axis=1)
    np.testing.assert_array_equal(b.u_plan[:-1], good.u_plan[1:] * mask[:-1])


def test_daqp_takes_infinite_bounds_and_equalities():
    """DAQP on the bare arrays, with one-sided, free and equality rows, agrees with
    quadprog and with itself on the QpProblem."""
    rng = np.random.default_rng(3)
    n, m = 8, 14
    M = rng.normal(size=(n, n))
    H, f, A = M @ M.T + np.eye(n), rng.normal(size=n), rng.normal(size=(m, n))
    lb, ub = -rng.random(m) - 0.1, rng.random(m) + 0.1
    lb[:4] = -np.inf  # A z <= ub
    ub[4:6] = np.inf  # A z >= lb
    lb[6], ub[6] = -np.inf, np.inf  # free
    lb[7] = ub[7] = 0.05  # equality
    problem = QpProblem(H, f, A, lb, ub)
    daqp, ref = make_qp_solver("daqp"), make_qp_solver("quadprog").solve(problem)
    z, ok, status, iters, seconds = daqp.solve_arrays(H, f, A, lb, ub)
    assert ok and status == "exitflag 1" and ref.success and seconds > 0.0 and iters >= 1
    assert abs(A[7] @ z - 0.05) < 1e-12 and np.all(A[:6] @ z <= ub[:6] + 1e-12)
    np.testing.assert_allclose(z, ref.z, atol=1e-9)
    np.testing.assert_array_equal(daqp.solve(problem).z, z)
