"""The controlled tumble (Section 3.5.4): its collocation TO (size, dynamics, contact
phases, friction and reach, the via pose past upright, the landing), the 3-D reference
sampled from it, a failed solve, the maneuver MPC's Table B.2 column; the seeded trials on
the full plant with the estimator and the observer in the loop, the 130 mm stage and the
EA-MPC (slow)."""

import math

import numpy as np
import pytest

from panther_drake.control.rf_mpc import RfMpcConfig
from panther_drake.errors import TrajectoryOptimizationError
from panther_drake.math.so3 import euler_zyx_from_rotation, kappa_inv
from panther_drake.reference.tumble import (
    INTERVALS,
    TumbleOptimizationError,
    optimize_tumble,
    start_pose,
    tumble_maneuver,
    tumble_setup,
)
from panther_drake.robots.loading import panther_model
from panther_drake.systems.maneuver_mpc import TABLE_B2_BACKFLIP, ManeuverMpcConfig

MODEL = panther_model()


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    return optimize_tumble(tumble_setup(MODEL), cache_dir=tmp_path_factory.mktemp("c"))


def test_size_27_knots_272_variables(plan):
    assert plan.status == "kSolutionFound"
    assert plan.t.size == 27 and sum(INTERVALS) == 26  # Section 3.3.5: 27 time steps
    assert plan.num_variables == 272  # Section 3.3.5: 272 variables
    assert plan.constraint_count > 300  # the thesis: 366 (its full list is not printed)


def test_start_on_the_stage_at_rest(plan):
    s = plan.setup
    assert s.stage_height == 0.08  # Section 3.5.4
    q0, feet = start_pose(s)
    assert feet[0][1] == pytest.approx(0.08 + s.foot_radius)
    assert feet[1][1] == pytest.approx(s.foot_radius)
    np.testing.assert_allclose(plan.X[0], np.r_[q0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(plan.derivative()[0, 3:], 0.0, atol=1e-6)  # held at rest
    # the legs vertical and equally long: hips above their feet
    for j, sign in ((0, 1.0), (1, -1.0)):
        hip_x = q0[0] + sign * s.hip_x * math.cos(q0[2])
        assert hip_x == pytest.approx(feet[j][0], abs=1e-12)


def test_collocation_defects_and_contact_phases(plan):
    f = plan.derivative()
    h = np.diff(plan.t)
    defects = plan.X[1:] - plan.X[:-1] - 0.5 * h[:, None] * (f[:-1] + f[1:])
    # the knot after a lift-off carries the next phase's dynamics at its start; (3.8)'s
    # collocation there uses the interval's own phase, which derivative() reproduces
    assert np.max(np.abs(defects)) < 1e-5
    n1, n2, _ = INTERVALS
    np.testing.assert_allclose(plan.F[n1:, 0:2], 0.0, atol=1e-9)  # front pair in the air
    np.testing.assert_allclose(plan.F[n1 + n2:, 2:4], 0.0, atol=1e-9)
    s = plan.setup
    for j in range(2):
        fx, fz = plan.F[:, 2 * j], plan.F[:, 2 * j + 1]
        assert np.all(fz >= -1e-9) and np.all(fz <= s.fz_max + 1e-6)
        assert np.all(np.abs(fx) <= s.mu * fz + 1e-6)  # (3.39)
    assert plan.t_liftoff_front == pytest.approx(0.12)  # Table B.2, Exp. Backflip
    assert abs(plan.t_liftoff_hind - 0.3) <= 0.06 + 1e-9


def test_passes_upright_in_contact_and_lands_upside_down(plan):
    n1, n2, _ = INTERVALS
    s = plan.setup
    assert plan.X[n1 + n2, 2] <= -math.pi / 2 - s.past_upright + 1e-9
    assert plan.X[-1, 2] == pytest.approx(-math.pi - s.over_rotation, abs=1e-9)
    assert plan.X[-1, 1] == pytest.approx(s.landing_height, abs=1e-9)
    man = tumble_maneuver(plan, MODEL.hip_positions_B[:, 1])
    t = man.times()
    hind = (t >= man.phase_end[0]) & (t < man.phase_end[1])
    R = man.rotations()
    kinv = np.array([kappa_inv(euler_zyx_from_rotation(Rk)) for Rk in R])
    assert kinv[hind].min() < 0.1  # Section 3.5.4: the singularity with the hind feet down
    assert kinv[~hind & (t < man.phase_end[0])].min() > 0.1
    # the 3-D reference: knots reproduced, forces shared by each pair's two feet
    Xs, _ = plan.sample(plan.t)
    np.testing.assert_allclose(Xs, plan.X, atol=1e-12)  # the interpolation hits the knots
    Xt, Ft = plan.sample(t)
    np.testing.assert_allclose(man.X[:, 2], Xt[:, 1], atol=1e-12)
    np.testing.assert_allclose(man.U[:, 2], 0.5 * Ft[:, 1], atol=1e-12)
    np.testing.assert_allclose(man.U[:, 2] + man.U[:, 5], man.U[:, 2] * 2.0, atol=1e-12)
    for kk in (0, 50, 150):
        Rk = R[kk]
        assert Rk[0, 0] == pytest.approx(math.cos(plan.sample(np.array([t[kk]]))[0][0, 2]))


def test_reach_of_the_stance_feet(plan):
    s = plan.setup
    n1, n2, _ = INTERVALS
    for k in range(n1 + n2 + 1):
        x, z, th = plan.X[k, 0:3]
        for j, sign in ((1, -1.0),) + (((0, 1.0),) if k <= n1 else ()):
            hip = np.array([x + sign * s.hip_x * math.cos(th), z - sign * s.hip_x * math.sin(th)])
            assert np.linalg.norm(hip - plan.feet[j]) <= s.leg_reach + 1e-6


def test_an_impossible_tumble_fails_with_the_solvers_status(tmp_path):
    setup = tumble_setup(MODEL, fz_max=10.0)  # 20 N a pair cannot lift 54 N
    with pytest.raises(TumbleOptimizationError, match="did not converge: k") as e:
        optimize_tumble(setup, cache_dir=tmp_path)
    assert isinstance(e.value, TrajectoryOptimizationError)
    assert not list(tmp_path.glob("*"))
    with pytest.raises(ValueError, match="stage_height"):
        tumble_setup(MODEL, stage_height=0.5)


def test_table_b2_backflip_column():
    cfg = ManeuverMpcConfig(table="b2-backflip").mpc_config()
    assert cfg.horizon == 6 and cfg.gamma == 0.8 and cfg.dt == 0.02  # Table B.2
    assert cfg.q[7] == 0.0 and cfg.q[10] == 0.0  # Q_Ry = Q_wy = 0
    assert tuple(cfg.q_final)[7] == 10  # (10)
    assert RfMpcConfig(**TABLE_B2_BACKFLIP).r == (0.1, 0.12, 0.1)
    acro = ManeuverMpcConfig(table="acro", fz_max=80.0).mpc_config()
    assert acro.fz_max == 80.0 and acro.horizon == 7  # Table B.1, Acro. Mnvr.


@pytest.mark.slow
def test_ten_seeded_tumbles_on_the_full_plant():
    """Section 3.5.4 / Fig. 3.16: ten trials with seeded sensor noise pass the upright pose
    (kappa^-1 < 0.1) with the hind feet in contact and land upside down without falling in
    at least 9; so does the 130 mm stage; the EA-MPC on the same reference, with the same
    weights and seed, does not complete the tumble.  On the default plant, with the motors'
    torque-speed line."""
    from panther_drake.sim.backflip_trials import run_trials

    m, data = run_trials(10, workers=2)
    assert m["runs"] == 10 and m["all_pass_singularity_in_contact"]
    assert m["min_kappa_inv_hind_stance_max"] < 0.1
    assert m["landed"] >= 9, m["not_landed_seeds"]
    assert m["perturbed_landed"]
    assert m["peak_e_R_stance_max_rad"] < 0.1
    assert m["mpc_fallbacks"] == 0
    assert not m["ea_mpc_landed"]
    # The EA-MPC tracks the tumble's stance worse than the RF-MPC (measured with the
    # motors' torque-speed line: 0.20 rad against at most 0.1; 0.44 rad with ideal motors).
    assert m["ea_mpc_peak_e_R_stance_rad"] > 2 * m["peak_e_R_stance_max_rad"]
    assert len(data["series"]) == 12
