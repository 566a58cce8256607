"""R2's MICP (Section 4.4, (4.28)-(4.31)) on the three experiments of Section 4.4.5: the
jumps forward and backward onto the 0.2 m platform (double stance only) and the two-jump
parkour of Fig. 4.11; each plan checked at its nodes against the joint torque limit with the
robot model's own IK and Jacobian (not the planner's C-space module) and executed on R2's
Drake plant.  The solves take 10-60 s of CPU each and the executions about as long: slow.
Bad input to ``panther plan r2`` is fast."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import linprog

from panther_drake.cli import main
from panther_drake.planning import joint_speed
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2 import R2PlanConfig, legs_in_region, plan_r2
from panther_drake.planning.solvers import ScipOptions
from panther_drake.planning.terrains import r2_terrain
from panther_drake.robots import biped_r2

MU = 0.8  # the terrains' friction coefficient
SCIP = ScipOptions(params={"timing/clocktype": 1})


def _leg(q_base: np.ndarray, foot_W: np.ndarray, leg: int, p) -> np.ndarray:
    """World Jacobian (2, 2) of ``leg``'s foot w.r.t. its joints with the foot at ``foot_W``
    (biped_r2's IK and Jacobian; the other foot below its hip, where it does not matter)."""
    feet = biped_r2.hip_positions(q_base, p).copy()
    feet[:, 1] -= 0.8 * (p.thigh_length + p.shank_length)
    feet[leg] = foot_W
    q_full = np.concatenate([q_base, biped_r2.joint_angles_for_feet(q_base, feet, p)])
    assert np.allclose(biped_r2.foot_positions(q_full, p)[leg], foot_W, atol=1e-9)
    return biped_r2.foot_jacobian(q_full, p, leg)[:, 3 + 2 * leg:5 + 2 * leg]


def _min_max_torque(q_base, feet_W, legs, u, p) -> float:
    """The smallest largest joint torque ``|J_i^T f_i|`` of forces in the friction cones of
    the ``legs`` in contact that produce the wrench ``u = [F_x, F_z, tau_y]`` about the CoM
    (an LP; one leg: the force is ``u[:2]`` and its moment must be ``u[2]``)."""
    J = {i: _leg(q_base, feet_W[i], i, p) for i in legs}
    r = {i: feet_W[i] - q_base[:2] for i in legs}
    if len(legs) == 1:
        (i,) = legs
        f = u[:2]
        assert abs(r[i][1] * f[0] - r[i][0] * f[1] - u[2]) <= 1e-6  # tau_y = r_z f_x - r_x f_z
        assert abs(f[0]) <= MU * f[1] + 1e-6
        return float(np.max(np.abs(J[i].T @ f)))
    # x = [f0x, f0z, f1x, f1z, t]
    A_eq, A_ub = np.zeros((3, 5)), []
    for k, i in enumerate(legs):
        A_eq[:2, 2 * k:2 * k + 2] = np.eye(2)
        A_eq[2, 2 * k:2 * k + 2] = [r[i][1], -r[i][0]]
        for row in np.vstack([J[i].T, -J[i].T]):
            A_ub.append([*np.pad(row, (2 * k, 2 - 2 * k)), -1.0])
        for row in ([1.0, -MU], [-1.0, -MU]):
            A_ub.append([*np.pad(row, (2 * k, 2 - 2 * k)), 0.0])
    res = linprog(np.eye(5)[4], A_ub=np.array(A_ub), b_ub=np.zeros(len(A_ub)), A_eq=A_eq,
                  b_eq=u, bounds=[(None, None)] * 5, method="highs")
    assert res.status == 0, "no forces in the friction cones produce the planned wrench"
    return float(res.x[4])


def _max_node_torque(plan, params) -> float:
    """The largest joint torque the plan needs at its nodes (every stance, every node)."""
    half = params.body_length / 2
    worst = 0.0
    for s in plan.stances:
        tl = np.linspace(0.0, s.duration, len(s.node_regions))
        q, _ = s.state(tl, plan.inertia)
        u = s.wrench(tl)
        d = np.array([half, 0.0])
        feet = np.array([s.foothold + d, s.foothold - d])
        for qi, ui, region in zip(q, u, s.node_regions, strict=True):
            legs = {cs.DS: (0, 1), cs.FS: (0,), cs.BS: (1,)}[int(region)]
            worst = max(worst, _min_max_torque(qi, feet, legs, ui, params))
    return worst


def _solve(name: str, jumps: int, regions: tuple[str, ...], time_limit: float = 900.0):
    terrain = r2_terrain(name)
    cfg = R2PlanConfig(n_jumps=jumps, formulation="hull", objective="goal_l1",
                       regions=regions)
    plan, result = plan_r2(terrain, cfg, solver="scip", time_limit=time_limit, scip=SCIP,
                           prioritize=True)
    return terrain, cfg, plan, result


def _assert_executed_onto(plan, terrain, segment: str, motor: bool = True):
    from panther_drake.sim.r2_execute import execute_plan

    ex = execute_plan(plan, terrain, motor=motor)
    seg = next(s for s in terrain.segments if s.name == segment)
    x, z, _pitch = ex["final_q"]
    # The simulated robot stands on the segment: both stances' feet there, torso above it
    # in the goal, at rest, not fallen.
    assert not ex["fell"]
    assert ex["stances_reached"] == ex["n_stances"] == len(plan.stances)
    assert seg.x_lo + cs.R2CSpaceConfig().stance_width / 2 <= x <= seg.x_hi
    assert terrain.in_goal(np.array([x, z]), tol=1e-3)
    assert z - seg.z_lo >= 0.13 - 1e-3
    assert np.linalg.norm(ex["final_velocity"][:2]) < 0.05
    assert ex["reached_goal"]
    assert ex["max_abs_torque"] <= ex["torque_limit"] + 1e-9
    return ex


@pytest.mark.slow
@pytest.mark.parametrize("name, motor", [
    ("platform-forward", True), ("platform-backward", False), ("platform-backward", True)])
def test_platform_jump_is_optimal_within_the_torque_limit_and_lands_on_the_platform(
        name, motor):
    """``motor``: the execution's plant has the motors' torque-speed line (else ideal
    motors).  The plans are within the speed limit but not within the line (the backward
    one asks 1.44 times the torque the line gives at speed); on the line the controller
    bounds its torques by it and lands relative to its feet
    (:class:`~panther_drake.control.r2_jump.R2JumpGains`)."""
    terrain, cfg, plan, result = _solve(name, 1, ("ds",))
    assert result.mip.status == "optimal" and plan is not None
    # Double stance at every node, as Section 4.4.5 constrains the platform jumps.
    assert all(np.all(s.node_regions == cs.DS) for s in plan.stances)
    assert [_seg(terrain, s.foothold[0]) for s in plan.stances] == ["ground", "platform"]
    tau = _max_node_torque(plan, cfg.params)
    assert tau <= cfg.params.torque_limit + 1e-6
    assert plan.info["verification"]["joint_speed"]["within_speed_limit"]
    _assert_executed_onto(plan, terrain, "platform", motor)


@pytest.mark.slow
def test_platform_backward_within_the_torque_speed_line_is_proven_infeasible():
    """The backward platform jump with the motors' line in the program (every node's
    wrench and joint speeds sharing it, the speeds within 0.9 of the limit): SCIP proves
    it infeasible, so the execution on the motors relies on the controller."""
    terrain = r2_terrain("platform-backward")
    cfg = R2PlanConfig(n_jumps=1, regions=("ds",), joint_speed_limit=True,
                       torque_speed_line=True)
    plan, result = plan_r2(terrain, cfg, solver="scip", time_limit=300.0, scip=SCIP,
                           prioritize=True)
    assert plan is None and result.mip.status == "infeasible"
    assert result.mip.certificate["solver"] == "scip"


@pytest.mark.long_solve
@pytest.mark.slow
def test_platform_backward_with_the_speed_limit_in_the_program_lands_on_the_motors():
    """``R2PlanConfig.joint_speed_limit`` (the speeds only, within 0.9 of the limit at the
    nodes): SCIP's optimum (100 s CPU; 5.7 cm from the goal's centre, the unlimited plan
    reaches it) keeps every take-off node within 0.9 of the limit, the dense check within
    it (measured 28.9 rad/s, and 0.99 of the torque-speed line), and is executed onto the
    platform on the motors."""
    terrain = r2_terrain("platform-backward")
    cfg = R2PlanConfig(n_jumps=1, regions=("ds",), joint_speed_limit=True)
    plan, result = plan_r2(terrain, cfg, solver="scip", time_limit=600.0, scip=SCIP,
                           prioritize=True)
    assert result.mip.status == "optimal" and plan is not None
    n = cfg.n_nodes
    _, qd = joint_speed.r2_stance_joint_speeds(
        plan, cfg.params, lambda ql: legs_in_region(ql, cfg.cspace), n)
    assert np.abs(qd[:n]).max() <= cfg.speed_margin * cfg.params.speed_limit + 1e-6
    ver = plan.info["verification"]
    assert ver["joint_speed"]["within_speed_limit"] and ver["final_in_goal"]
    assert _max_node_torque(plan, cfg.params) <= cfg.params.torque_limit + 1e-6
    _assert_executed_onto(plan, terrain, "platform", motor=True)


def _seg(terrain, x):
    i = terrain.segment_index(float(x))
    return None if i is None else terrain.segments[i].name


@pytest.mark.slow
def test_parkour_one_jump_is_proven_infeasible():
    """Fig. 4.11: "the robot cannot reach the goal region on the high platform with a single
    jump due to actuator limitations"."""
    _, _, plan, result = _solve("parkour", 1, ("ds", "fs", "bs"))
    assert plan is None and result.mip.status == "infeasible"
    assert result.mip.certificate["solver"] == "scip"


@pytest.mark.long_solve
@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not reproduced: the two-jump program (602 binaries) "
                   "has no incumbent after 600 s CPU with SCIP (900 s wall with HiGHS), nor "
                   "with the segments fixed (276 s SCIP) or segments and node regions fixed "
                   "(122 s SCIP), and the fix-and-solve guesses (relaxed path, cell pump) "
                   "are infeasible; the second jump alone, from rest on the left platform's "
                   "far end, is infeasible in double stance (7 s); the thesis solves it in "
                   "27 s with Gurobi (benchmarks/README.md, micp R2)")
def test_parkour_two_jumps_are_found_and_executed_to_the_goal():
    terrain, cfg, plan, result = _solve("parkour", 2, ("ds", "fs", "bs"), time_limit=600.0)
    assert plan is not None and result.mip.status == "optimal"
    # The left platform is the stepping stone (Fig. 4.11).
    assert [_seg(terrain, s.foothold[0]) for s in plan.stances] == \
        ["ground", "left_platform", "high_platform"]
    assert _max_node_torque(plan, cfg.params) <= cfg.params.torque_limit + 1e-6
    _assert_executed_onto(plan, terrain, "high_platform")


@pytest.mark.parametrize("args, fragment", [
    (["--terrain", "moon"], "unknown terrain"),
    (["--jumps", "0"], "must be positive"),
    (["--cells", "1,2"], "--cells"),
    (["--cells", "21,1,10"], "too few"),
    (["--time-limit", "-1"], "must be a positive"),
    (["--solver", "cplex"], "invalid choice"),
    (["--no-landing", "--execute"], "--execute needs the landing stance"),
])
def test_bad_input_one_line(args, fragment, capsys):
    rc = main(["plan", "r2", *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "\n" not in err


def test_malformed_terrain_file_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("segments: [{x_lo: 0.5, x_hi: 0.1}]\n")
    assert main(["plan", "r2", "--terrain", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err


@pytest.mark.slow
def test_plan_r2_cli_output_convention(tmp_path, capsys):
    """``--json`` prints what ``--metrics`` writes; the summary is short and has Table 4.2
    beside the plan's coefficients."""
    js = tmp_path / "fwd.json"
    args = ["plan", "r2", "--terrain", "platform-forward"]
    assert main([*args, "--json", "--metrics", str(js)]) == 0
    captured = capsys.readouterr()
    m = json.loads(js.read_text())
    assert json.loads(captured.out) == m
    assert "metrics:" in captured.err
    assert len(m["table_4_2"]["here"]) == 6 and m["table_4_2"]["thesis"] is not None
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "thesis" in out and 1 <= len(out.strip().splitlines()) <= 15
