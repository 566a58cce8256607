"""Chapter 3 studies in fast mode: physical outcomes from the simulations."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from panther_drake.cli import main
from panther_drake.robots.loading import panther_model
from panther_drake.studies import STUDIES, run_study, singularity


@pytest.fixture(scope="module")
def singularity_fast():
    return singularity.run(fast=True)


def test_singularity_fast_rf_mpc_holds_every_pose(singularity_fast, tmp_path):
    m = singularity_fast
    singularity.plot(m, tmp_path / "sing.png")
    assert (tmp_path / "sing.png").stat().st_size > 10_000
    assert not m["rf_any_fell"]
    # RF-MPC: the CoM returns from the 1.7 cm initial offset to a few mm everywhere,
    # including at the singular pose itself (delta = 0, kappa^-1 = 0).
    assert max(m["com_deviation_m"]["rf_mpc"]) < 5e-3
    assert max(m["orientation_error_rad"]["rf_mpc"]) < 0.03
    assert m["kappa_inv"][0] < 1e-6 and m["kappa_inv"][-1] > 0.5
    assert all(k < 0.15 for d, k in zip(m["delta_rad"], m["kappa_inv"], strict=True) if d < 0.3)


@pytest.mark.xfail(strict=True, reason="thesis Fig. 3.1 not reproduced: our EA-MPC (exact "
                   "T_Theta, nearest-representative Euler error, 100 Hz) does not degrade near "
                   "the singularity; see panther_drake/studies/singularity.py")
def test_singularity_fast_ea_mpc_degrades_near_the_singularity(singularity_fast):
    m = singularity_fast
    # Section 3.1.1: EA-MPC significantly affected once |log(R_s^T R_d)| < 0.3 rad.
    assert m["ea_max_com_deviation_near_m"] > 10.0 * m["rf_max_com_deviation_m"]
    assert m["expectation_reproduced"]


def test_trot_fast_from_the_cli(tmp_path):
    png, js = tmp_path / "trot.png", tmp_path / "trot.json"
    assert main(["study", "trot", "--fast", "--plot", str(png), "--metrics", str(js)]) == 0
    m = json.loads(js.read_text())
    assert png.stat().st_size > 10_000
    assert m["fell"] is False
    assert m["mpc_success_rate"] == 1.0
    # Section 3.3.1: velocity within +-0.1 m/s, orientation within +-0.02 rad.
    assert max(m["max_abs_velocity_error_mps"]) < 0.1
    assert max(m["max_abs_orientation_error_rad"]) < 0.02
    assert m["final_velocity_mps"][0] == pytest.approx(0.5, abs=0.06)


def test_the_trot_study_simulates_the_model_it_is_given():
    """A model 20 % heavier than Panther: the MPC and the simulated body both carry its
    weight (the mean vertical force over whole gait periods is its weight, not Panther's)
    and it still trots."""
    from panther_drake.studies import trot

    model = panther_model()
    heavy = dataclasses.replace(model, mass=1.2 * model.mass)
    log = trot.simulate(t_final=0.9, model=heavy)  # two periods of 0.45 s
    assert not log.fell
    fz = log.u[:-1, 2::3].sum(axis=1).mean()
    assert fz == pytest.approx(heavy.mass * 9.81, rel=0.02)
    assert abs(fz - model.mass * 9.81) > 0.15 * model.mass * 9.81


def test_unknown_study_is_a_one_line_error(capsys):
    assert main(["study", "nope"]) == 2
    assert "unknown study" in capsys.readouterr().err
    with pytest.raises(ValueError):
        run_study("nope")
    assert set(STUDIES) >= {"singularity", "trot"}
    assert np.isfinite(len(STUDIES))


@pytest.mark.slow
def test_full_length_studies(tmp_path):
    m = run_study("singularity", plot=tmp_path / "s.png")
    assert not m["rf_any_fell"] and m["rf_max_com_deviation_m"] < 5e-3
    m = run_study("trot", plot=tmp_path / "t.png")
    assert not m["fell"] and max(m["max_abs_velocity_error_mps"]) < 0.1
    assert max(m["max_abs_orientation_error_rad"]) < 0.02
    m = run_study("bound", plot=tmp_path / "b.png")
    assert not m["fell"] and abs(m["mean_vx_last_two_cycles_mps"] - 2.5) < 0.1
    assert m["poincare_step_last"] < 0.05
    m = run_study("linearization", plot=tmp_path / "l.png")
    assert m["reference"]["fell"] and not m["operating_point"]["fell"]


def test_bound_fast_reaches_a_periodic_orbit_at_2_5_mps(tmp_path):
    from panther_drake.studies import bound

    m, log = bound.run(fast=True)
    bound.plot(log, tmp_path / "bound.png")
    assert not m["fell"]
    assert m["mean_vx_last_two_cycles_mps"] == pytest.approx(2.5, abs=0.1)
    # Poincare section at front touchdowns: consecutive points agree (periodic orbit).
    assert m["poincare_step_last"] < 0.05
    assert m["pitch_amplitude_rad"] > 0.2  # large body attitude oscillation


def test_linearization_fast_scheme_1_fails_scheme_2_recovers(tmp_path):
    from panther_drake.studies import linearization

    m, logs = linearization.run(fast=True)
    linearization.plot(logs, tmp_path / "lin.png")
    s1, s2 = m["reference"], m["operating_point"]
    assert s1["fell"] and 1.0 < s1["fall_time_s"] < 2.0  # fails after the push
    assert not s2["fell"]
    assert s2["max_abs_vy_error_mps"] > 0.5  # the push did act on it
    assert s2["final_orientation_error_rad"] < 0.3
    assert s1["psi_max"] > 3 * s2["psi_max"]  # scheme 1's predictions degrade


@pytest.mark.slow
def test_twist_jump_rf_mpc_tracks_ea_mpc_and_open_loop_diverge(tmp_path):
    from panther_drake.studies import twist_jump

    m, data = twist_jump.run()
    twist_jump.plot(data, tmp_path / "tj.png")
    assert (tmp_path / "tj.png").stat().st_size > 10_000
    # The TO solved to optimality and its reference passes the Euler singularity
    # while the hind feet are in contact (Section 3.3.3: kappa^-1 < 0.1).
    assert m["to_success"] and m["to_max_violation"] < 1e-6
    assert m["reference_min_kappa_inv"] < 0.1
    assert m["to_landing_orientation_error_rad"] < 0.01
    # Open loop on the 45 deg slope replays the reference (it is that simulation).
    assert m["open_loop_45"]["peak_e_R_rad"] < 1e-6
    # RF-MPC tracks the maneuver through the singularity; EA-MPC diverges.
    assert m["rf_mpc_45"]["peak_e_R_rad"] < 0.3 and m["rf_mpc_45"]["peak_e_p_m"] < 0.05
    assert not m["rf_mpc_45"]["diverged"] and m["ea_mpc_45"]["diverged"]
    assert m["ea_mpc_45"]["peak_e_R_rad"] > 3 * m["rf_mpc_45"]["peak_e_R_rad"]
    # 53.6 deg slope (initial pose perturbed): RF-MPC stabilizes it, open loop diverges.
    assert not m["rf_mpc_53.6"]["diverged"] and m["open_loop_53.6"]["diverged"]
    assert m["rf_mpc_53.6"]["final_e_p_m"] < m["rf_mpc_53.6"]["peak_e_p_m"]
    assert m["rf_mpc_53.6"]["peak_e_R_rad"] < 0.3
