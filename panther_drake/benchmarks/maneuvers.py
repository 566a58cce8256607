"""``panther bench maneuvers``: the squat jump's wrench QP step and the maneuvers' TOs.

**The wrench QP step** (2.22)-(2.24), what :class:`~panther_drake.systems.wrench_qp.
WrenchQpController` does at every update: the desired wrench (2.23)-(2.24), the QP's
matrices (12 variables, 40 rows: bounds, friction pyramids, joint torques) in one compiled
call, and the solve by each back end of :mod:`panther_drake.control.qp`.  The problems are
the squat jump's: the body on the TO's push-off heights (its legs by inverse kinematics,
feet below the hips), the TO's force with feedback of a few millimetres and centimetres
per second, a small orientation error, all four feet in stance; a tenth of them ask for a
sideways force the pyramid cannot give (the pyramid binds).  Median and 95th percentile
of the wall and process CPU time per step; the goal is Section 2.6.2's 4 kHz loop (0.25
ms).  The systems' own per-update overhead (port evaluations) is not in these numbers.

**The TOs**: a cold solve (no cache) of the squat jump (the ``target`` plan and the
``max`` probe), the tumble (27 knots, 272 variables) and, unless ``quick``, the twist
jump (24 variables, about a minute); each TO caches its result on disk and reads it back
in milliseconds afterwards.
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from panther_drake.control.qp import QP_SOLVERS, QpProblem, make_qp_solver
from panther_drake.control.wrench_qp import WrenchQpConfig, desired_wrench, wrench_qp_problem
from panther_drake.jit import specialize
from panther_drake.robots.kinematics import KINEMATICS_SIZE, inverse_kinematics, leg_kinematics
from panther_drake.robots.loading import panther_model
from panther_drake.systems.wrench_qp import _jump_gains, usable_torque

__all__ = ["bench_maneuvers", "squat_jump_qp_problems"]


def squat_jump_qp_problems(n: int, seed: int = 0) -> list[tuple]:
    """``n`` wrench-QP inputs ``(x18, kinematics, com_B, contact, p_d, v_d, R_d, w_d,
    f_ff)`` along the squat jump's push-off (module docstring)."""
    from panther_drake.reference.squat_jump import optimize_squat_jump, squat_jump_setup

    model = panther_model()
    plan = optimize_squat_jump(squat_jump_setup(model))
    rng = np.random.default_rng(seed)
    hips = model.hip_positions_B
    out = []
    for k in range(n):
        t = rng.uniform(0.0, plan.duration)
        z, zd, F = (float(a) for a in plan.sample(t))
        r = plan.setup.leg_length(z)
        q = np.concatenate([inverse_kinematics(model.legs, i, hips[i] - [0.0, 0.0, r],
                                               model.nominal_joint_angles[3 * i: 3 * i + 3])
                            for i in range(4)])
        kin = np.empty(KINEMATICS_SIZE)
        leg_kinematics(model.legs, q, rng.normal(0.0, 0.5, 12), kin)
        tilt = rng.normal(0.0, 0.01, 3)
        c, s = np.cos(tilt[1]), np.sin(tilt[1])
        R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        x18 = np.r_[rng.normal(0.0, 0.003, 2), z + rng.normal(0.0, 0.003),
                    rng.normal(0.0, 0.02, 2), zd + rng.normal(0.0, 0.02),
                    R.flatten(order="F"), rng.normal(0.0, 0.1, 3)]
        f_ff = np.array([0.0, 0.0, F])
        if k % 10 == 9:  # beyond the pyramid
            f_ff[0] = 1.2 * F
        out.append((x18, kin, np.zeros(3), np.ones(4), np.array([0.0, 0.0, z]),
                    np.array([0.0, 0.0, zd]), np.eye(3), np.zeros(3), f_ff))
    return out


def _time_steps(problems, solver, params, gains, problem_law, wrench_law, runs: int):
    wall, cpu, ok = [], [], 0
    for _ in range(runs):
        for x18, kin, com, contact, p_d, v_d, R_d, w_d, f_ff in problems:
            t0, c0 = time.perf_counter(), time.process_time()
            f_d, tau_d = wrench_law(x18, p_d, v_d, R_d, w_d, f_ff, np.zeros(3), gains)
            H, g, A, lb, ub = problem_law(x18, kin, com, contact, f_d, tau_d, params)
            res = solver.solve(QpProblem(H, g, A, lb, ub))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            ok += bool(res.success)
    return np.array(wall), np.array(cpu), ok


def _to_times(quick: bool) -> dict:
    from panther_drake.reference.squat_jump import optimize_squat_jump, squat_jump_setup
    from panther_drake.reference.tumble import optimize_tumble, tumble_setup

    model = panther_model()
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        for objective in ("target", "max"):
            t0 = time.perf_counter()
            plan = optimize_squat_jump(squat_jump_setup(model), objective, cache_dir=cache)
            out[f"squat_jump_{objective}_solve_s"] = time.perf_counter() - t0
            out[f"squat_jump_{objective}_status"] = plan.status
            t0 = time.perf_counter()
            optimize_squat_jump(squat_jump_setup(model), objective, cache_dir=cache)
            out[f"squat_jump_{objective}_cached_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        plan = optimize_tumble(tumble_setup(model), cache_dir=cache)
        out["tumble_solve_s"] = time.perf_counter() - t0
        out["tumble_status"] = plan.status
        out["tumble_variables"] = plan.num_variables
        out["tumble_constraints"] = plan.constraint_count
        t0 = time.perf_counter()
        optimize_tumble(tumble_setup(model), cache_dir=cache)
        out["tumble_cached_s"] = time.perf_counter() - t0
        if not quick:
            from panther_drake.dynamics.srb import SrbParams
            from panther_drake.reference.twist_jump import optimize_twist_jump
            from panther_drake.sim.maneuvers import twist_jump_setup_for

            params = SrbParams.from_model(model)
            t0 = time.perf_counter()
            jump = optimize_twist_jump(twist_jump_setup_for(model, 45.0), params,
                                       cache_dir=cache)
            out["twist_jump_solve_s"] = time.perf_counter() - t0
            out["twist_jump_status"] = jump.status
    return out


def bench_maneuvers(runs: int = 5, problems: int = 400, quick: bool = False,
                    solvers: tuple[str, ...] = QP_SOLVERS) -> dict:
    """The wrench QP step per back end and the TOs' solve times (module docstring)."""
    model = panther_model()
    cfg = WrenchQpConfig()
    params = cfg.params(usable_torque(model.effort_limit, None))
    gains = _jump_gains().gains()
    z = np.zeros
    problem_law = specialize(wrench_qp_problem, z(18), z(KINEMATICS_SIZE), z(3), z(4), z(3),
                             z(3), params)
    wrench_law = specialize(desired_wrench, z(18), z(3), z(3), np.eye(3), z(3), z(3), z(3),
                            gains)
    cases = squat_jump_qp_problems(problems)
    out: dict = {"problems": len(cases), "runs": runs, "variables": 12,
                 "constraint_rows": 40, "target_s": 2.5e-4}
    for name in solvers:
        solver = make_qp_solver(name)
        _time_steps(cases[:20], solver, params, gains, problem_law, wrench_law, 1)  # warm
        wall, cpu, ok = _time_steps(cases, solver, params, gains, problem_law, wrench_law,
                                    runs)
        out[name] = {"wall_median_s": float(np.median(wall)),
                     "wall_p95_s": float(np.percentile(wall, 95)),
                     "cpu_median_s": float(np.median(cpu)),
                     "cpu_p95_s": float(np.percentile(cpu, 95)),
                     "solved_fraction": ok / (runs * len(cases)),
                     "fits_4khz_p95": bool(np.percentile(wall, 95) <= 2.5e-4)}
    out["to"] = _to_times(quick)
    return out
