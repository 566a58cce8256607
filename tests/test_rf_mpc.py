"""RF-MPC core (Section 3.2): linearization to second order, QP against a
reference solver, constraints, bad input, and a closed-loop stand."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.control import rf_mpc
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

PARAMS = SrbParams.panther()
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


def test_closed_form_rotation_rows_equal_kronecker_form():
    p, _v, R, w, u = _op_point(1)
    dt = 0.03
    A, _, d = linearize_srb(p, R, w, u, FEET, PARAMS, dt)
    A_xixi, A_xiw, d_xi = rf_mpc._xi_rows_kron(R, w, dt, R)
    np.testing.assert_allclose(A[6:9, 6:9], A_xixi, atol=1e-14)
    np.testing.assert_allclose(A[6:9, 9:12], A_xiw, atol=1e-14)
    np.testing.assert_allclose(d[6:9], d_xi, atol=1e-14)
    # The LTV form with R_next = R_op reduces to (3.25).
    A2, _B2, d2 = linearize_srb(p, R, w, u, FEET, PARAMS, dt, R_next=R)
    np.testing.assert_allclose(A2, A, atol=1e-14)
    np.testing.assert_allclose(d2, d, atol=1e-14)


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


@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_condensed_qp_matches_sparse_reference_solver(scheme):
    """The condensed QP of every back end agrees with the sparse form (3.42)-(3.43)
    solved by Drake's Clarabel to 1e-6 N."""
    cfg = table_b1("trot", scheme=scheme)
    ref = _reference()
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
# The optimized step against the previous, loop-based implementation
# --------------------------------------------------------------------------
def _reference_linearize(p, R, w, u, feet, dt, R_next=None):
    """The previous :func:`linearize_srb` for one foot configuration, (3.9)-(3.30)."""
    u = u.reshape(4, 3)
    if R_next is None:
        A_xixi, A_xiw, d_xi = np.eye(3) - 0.5 * dt * hat(w), dt * np.eye(3), np.zeros(3)
    else:
        A_xixi, A_xiw, d_xi = rf_mpc._xi_rows_kron(R, w, dt, R_next)
    r_hat = hat(feet - p)
    tau_B = np.einsum("lij,lj->i", r_hat, u) @ R
    I_B, I_inv = PARAMS.inertia_B, PARAMS.inertia_B_inv
    C_w_w = hat(I_B @ w) - hat(w) @ I_B
    C_w_p = R.T @ hat(u.sum(axis=0))
    C_w_c = -hat(w) @ I_B @ w - C_w_w @ w - C_w_p @ p + tau_B
    A, B, d = np.eye(12), np.zeros((12, 12)), np.zeros(12)
    A[0:3, 3:6] = dt * np.eye(3)
    B[3:6, :] = dt / PARAMS.mass * np.tile(np.eye(3), (1, 4))
    d[3:6] = dt * (u.sum(axis=0) / PARAMS.mass + PARAMS.a_g)
    A[6:9, 6:9], A[6:9, 9:12], d[6:9] = A_xixi, A_xiw, d_xi
    A[9:12, 0:3] = dt * I_inv @ C_w_p
    A[9:12, 6:9] = dt * I_inv @ hat(tau_B)
    A[9:12, 9:12] = np.eye(3) + dt * I_inv @ C_w_w
    B[9:12, :] = dt * I_inv @ R.T @ np.hstack(list(r_hat))
    d[9:12] = dt * I_inv @ C_w_c
    return A, B, d


def _reference_step(cfg, x18, u_op, ref):
    """The previous RF-MPC step, step by step with loops: linearize each step (3.30),
    cost (3.31)-(3.38), condense with the prediction matrices built row by row, and
    solve with daqp; returns the planned forces (N, 12)."""
    N, dt = cfg.horizon, cfg.dt
    p, v, w = x18[0:3], x18[3:6], x18[15:18]
    R = x18[6:15].reshape(3, 3, order="F")
    lti = cfg.scheme == "operating_point"
    A, B, d = np.empty((N, 12, 12)), np.empty((N, 12, 12)), np.empty((N, 12))
    for k in range(N):
        if lti:
            A[k], B[k], d[k] = _reference_linearize(p, R, w, u_op, ref.p_feet[k], dt)
        else:
            A[k], B[k], d[k] = _reference_linearize(ref.p[k], ref.R[k], ref.w[k], ref.u[k],
                                                    ref.p_feet[k], dt, R_next=ref.R[k + 1])
    R_lin = np.array([R] * (N + 1)) if lti else ref.R
    u_lin = np.array([u_op] * N) if lti else ref.u
    xi0 = np.zeros(3) if lti else log_so3(ref.R[0].T @ R)
    x = np.concatenate([p, v, xi0, w])
    # x_k = s_k + G_k du, with du the full N*12 force vector.
    G, s, row = np.zeros((N, 12, 12 * N)), np.zeros((N, 12)), np.zeros((12, 12 * N))
    for k in range(N):
        row = A[k] @ row
        row[:, 12 * k:12 * k + 12] = B[k]
        x = A[k] @ x + d[k]
        G[k], s[k] = row, x
    mask = np.repeat(ref.contact, 3, axis=1).reshape(-1)
    du_fixed = np.where(mask, 0.0, -u_lin.reshape(-1))
    s = s + G @ du_fixed
    H = np.diag(2.0 * np.tile(cfg.r, 4 * N)[mask])  # gamma = 1 (trot)
    f = -2.0 * np.tile(cfg.r, 4 * N)[mask] * (ref.u - u_lin).reshape(-1)[mask]
    for k in range(N):
        RdtRl = ref.R[k + 1].T @ R_lin[k + 1]
        b = RdtRl.T @ ref.w[k + 1]
        E = np.eye(12)
        E[9:12, 6:9] = -hat(b)
        target = np.concatenate([ref.p[k + 1], ref.v[k + 1], -log_so3(RdtRl), b])
        q = np.asarray(cfg.q if k < N - 1 else cfg.q_final)
        EG = E @ G[k][:, mask]
        H += 2.0 * EG.T @ (q[:, None] * EG)
        f += 2.0 * EG.T @ (q * (E @ s[k] - target))
    rows, lo, hi = [], [], []
    fz_max = cfg.fz_max_factor * WEIGHT / np.maximum(ref.contact.sum(axis=1), 1)
    stance = list(zip(*np.nonzero(ref.contact), strict=True))
    for block, (k, leg) in enumerate(stance):  # (3.40), about u_lin
        t1, t2, nn = ref.frames[k, leg]
        ul = u_lin[k, 3 * leg:3 * leg + 3]
        for a in (t1 - cfg.mu * nn, -t1 - cfg.mu * nn, t2 - cfg.mu * nn, -t2 - cfg.mu * nn):
            rows.append(np.zeros(3 * len(stance)))
            rows[-1][3 * block:3 * block + 3] = a
            lo.append(-np.inf)
            hi.append(-a @ ul)
        rows.append(np.zeros(3 * len(stance)))
        rows[-1][3 * block:3 * block + 3] = nn
        lo.append(cfg.fz_min - nn @ ul)
        hi.append(fz_max[k] - nn @ ul)
    qp = QpProblem(0.5 * (H + H.T), f, np.array(rows), np.array(lo), np.array(hi))
    res = make_qp_solver("daqp").solve(qp)
    assert res.success
    du = du_fixed.copy()
    du[mask] = res.z
    plan = u_lin + du.reshape(N, 12)
    plan[~np.repeat(ref.contact, 3, axis=1)] = 0.0
    return plan


@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_optimized_step_matches_loop_reference(scheme):
    """The vectorized, cached step gives the forces of the loop-based reference to
    1e-9 N on random states, with footholds that change within the horizon."""
    cfg = table_b1("trot", scheme=scheme)
    mpc = RfMpc(cfg, PARAMS)
    for seed in range(4):
        rng = np.random.default_rng(10 + seed)
        ref = _reference(w=rng.normal(0, 0.3, 3), tilt=rng.normal(0, 0.1))
        ref.p_feet[3:] += [0.05, 0.0, 0.0]  # touchdown at new footholds
        x = _state(dp=rng.normal(0, 0.02, 3), xi=rng.normal(0, 0.1, 3),
                   w=rng.normal(0, 0.5, 3))
        u_op = ref.u[0] + rng.normal(0, 2.0, 12) * np.repeat(ref.contact[0], 3)
        sol = mpc.solve(x, u_op, ref)
        assert sol.success
        np.testing.assert_allclose(sol.u_plan, _reference_step(cfg, x, u_op, ref), rtol=0,
                                   atol=1e-9)


# --------------------------------------------------------------------------
# Fast paths against the literal equations (speed work, issue 3)
# --------------------------------------------------------------------------
def _random_op_points(rng, K):
    """K random operating points with different footholds."""
    p = rng.normal(0, 0.05, (K, 3)) + np.array([0.0, 0.0, 0.2])
    R = np.array([exp_so3(rng.normal(0, 0.6, 3)) for _ in range(K)])
    w = rng.normal(0, 2.0, (K, 3))
    u = np.tile([0.0, 0.0, WEIGHT / 4], (K, 4)) + rng.normal(0, 5.0, (K, 12))
    feet = FEET + rng.normal(0, 0.05, (K, 4, 3))
    return p, R, w, u, feet


def test_ltv_closed_form_equals_kronecker_form():
    """Scheme 1 (R_next != R_op): the closed-form rotation rows of linearize_srb are
    the literal Kronecker products (3.18)-(3.25) of _xi_rows_kron."""
    rng = np.random.default_rng(7)
    p, R, w, u, feet = _random_op_points(rng, 5)
    R_next = np.array([Rk @ exp_so3(rng.normal(0, 0.3, 3)) for Rk in R])
    for k in range(5):
        A, _B, d = linearize_srb(p[k], R[k], w[k], u[k], feet[k], PARAMS, 0.02,
                                 R_next=R_next[k])
        A_xixi, A_xiw, d_xi = rf_mpc._xi_rows_kron(R[k], w[k], 0.02, R_next[k])
        np.testing.assert_allclose(A[6:9, 6:9], A_xixi, rtol=0, atol=1e-14)
        np.testing.assert_allclose(A[6:9, 9:12], A_xiw, rtol=0, atol=1e-14)
        np.testing.assert_allclose(d[6:9], d_xi, rtol=0, atol=1e-14)


def test_batched_linearization_equals_per_step_calls():
    """A batch of operating points (the LTV horizon) gives what K separate calls give,
    and the scheme-2 horizon fast path gives what linearize_srb gives per foothold."""
    rng = np.random.default_rng(8)
    K, dt = 6, 0.05
    p, R, w, u, feet = _random_op_points(rng, K)
    R_next = np.array([Rk @ exp_so3(rng.normal(0, 0.1, 3)) for Rk in R])
    Ab, Bb, db = linearize_srb(p, R, w, u, feet, PARAMS, dt, R_next=R_next)
    for k in range(K):
        A, B, d = linearize_srb(p[k], R[k], w[k], u[k], feet[k], PARAMS, dt, R_next=R_next[k])
        for batched, single in ((Ab[k], A), (Bb[k], B), (db[k], d)):
            np.testing.assert_allclose(batched, single, rtol=1e-14, atol=1e-12)
    Af, Bf, df = rf_mpc.linearize_srb_horizon_lti(p[0], R[0], w[0], u[0], feet, PARAMS, dt)
    for k in range(K):
        A, B, d = linearize_srb(p[0], R[0], w[0], u[0], feet[k], PARAMS, dt)
        for fast, single in ((Af[k], A), (Bf[k], B), (df[k], d)):
            np.testing.assert_allclose(fast, single, rtol=1e-14, atol=1e-12)
    with pytest.raises(ValueError, match="batch sizes"):
        linearize_srb(p[:2], R[:3], w[0], u[0], feet[0], PARAMS, dt)
    with pytest.raises(ValueError, match="p_feet"):
        linearize_srb(p[0], R[0], w[0], u[0], feet[0, :3], PARAMS, dt)


def _roundoff_sensitivity(cfg, x18, u_op, ref, trials=4):
    """How far the reference forces move (N) when the condensed H and f are perturbed
    by one unit in the last place: the round-off floor of the problem."""
    mpc = RfMpc(cfg, PARAMS)
    h, _, _ = mpc.build(x18, u_op, ref)
    from panther_drake.control.mpc_qp import condense

    qp = condense(h).qp
    solver = make_qp_solver("daqp")
    z0 = solver.solve(qp).z
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(trials):
        S = rng.choice([-1.0, 1.0], qp.H.shape)
        S = np.triu(S) + np.triu(S, 1).T
        H = qp.H * (1.0 + 2.2e-16 * S)
        f = qp.f * (1.0 + 2.2e-16 * rng.choice([-1.0, 1.0], qp.f.shape))
        z = solver.solve(QpProblem(H, f, qp.A, qp.lb, qp.ub)).z
        worst = max(worst, float(np.abs(z - z0).max()))
    return worst


@pytest.mark.parametrize("horizon", [6, 10])
@pytest.mark.parametrize("scheme", ["operating_point", "reference"])
def test_fast_step_matches_loop_reference_on_recorded_trot(scheme, horizon):
    """On problems recorded from a real trot rollout (the `panther bench mpc`
    workload), the step gives the forces of the loop-based reference implementation
    of the same equations to 1e-9 N -- or, where the QP is so ill-conditioned that a
    one-ulp change of H moves the forces more than that (N = 10: cond(H) ~ 1e8), to
    within 10x of that measured round-off floor."""
    from panther_drake.benchmarks.mpc import record_trot_problems

    problems = record_trot_problems(horizon, steps=60)
    cfg = table_b1("trot", horizon=horizon, scheme=scheme)
    mpc = RfMpc(cfg, PARAMS)
    worst = 0.0
    for x18, u_op, ref in problems[::3]:
        sol = mpc.solve(x18, u_op, ref)
        assert sol.success
        err = float(np.abs(sol.u_plan - _reference_step(cfg, x18, u_op, ref)).max())
        tol = max(1e-9, 10.0 * _roundoff_sensitivity(cfg, x18, u_op, ref)) if err > 1e-9 \
            else 1e-9
        assert err <= tol, (err, tol)
        worst = max(worst, err)
    if horizon == 6:
        assert worst <= 1e-9, worst


def test_log_rows_match_log_so3():
    """The hot-path logarithm (3.36) equals log_so3, for repeated and distinct
    rotations, tiny angles and angles near pi."""
    rng = np.random.default_rng(9)
    xis = [rng.normal(0, 0.5, 3), np.array([1e-6, -2e-6, 3e-7]), np.array([0.0, 0.0, 3.14]),
           np.array([0.0, np.pi, 0.0])]
    Ms = np.array([exp_so3(xi) for xi in xis + xis[:1]])
    out = np.empty((len(Ms), 3))
    rf_mpc._log_so3_rows(Ms, out, -1.0)
    np.testing.assert_allclose(out, [-log_so3(M) for M in Ms], rtol=0, atol=1e-15)
    same = np.repeat(Ms[:1], 4, axis=0)
    out = np.empty((4, 3))
    rf_mpc._log_so3_rows(same, out)
    np.testing.assert_allclose(out, np.tile(log_so3(Ms[0]), (4, 1)), rtol=0, atol=1e-15)
