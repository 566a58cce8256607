"""Sensor faults on the full plant: the estimator's orientation error metrics (closed
forms) and a short walking trot whose IMU gyro is biased, where the heading the IMU's
attitude filter reports drifts at the bias and the robot, holding that heading, turns."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from panther_drake.estimation.sensors import SensorConfig
from panther_drake.sim.metrics import orientation_error_metrics
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scenario import SCENARIOS


def _body(R_list):
    x = np.zeros((len(R_list), 18))
    for i, R in enumerate(R_list):
        x[i, 6:15] = np.asarray(R).T.reshape(9)  # vec(R), column-major
    return x


def test_orientation_error_metrics_closed_form():
    """An estimate yawed by ``psi`` from a tilted truth: the error angle is ``|psi|`` and
    the final yaw drift ``psi``; a tilt error of ``theta`` about B's x gives ``theta`` and
    no yaw drift; the RMS and max over samples."""
    R_true = [RotationMatrix(RollPitchYaw(0.1 * i, -0.2, 0.3 * i)).matrix() for i in range(4)]
    psis = [0.0, 0.01, -0.02, 0.05]
    R_est = [RotationMatrix.MakeZRotation(p).matrix() @ R for p, R in zip(psis, R_true,
                                                                          strict=True)]
    m = orientation_error_metrics(_body(R_true), _body(R_est))
    assert m["final_yaw_drift_rad"] == pytest.approx(0.05, abs=1e-12)
    assert m["orientation_error_max_rad"] == pytest.approx(0.05, abs=1e-9)
    assert m["orientation_error_rms_rad"] == pytest.approx(
        np.sqrt(np.mean(np.square(psis))), abs=1e-9)
    tilted = [R_true[-1] @ RotationMatrix.MakeXRotation(0.03).matrix()]
    m = orientation_error_metrics(_body(R_true[-1:]), _body(tilted))
    assert m["orientation_error_max_rad"] == pytest.approx(0.03, abs=1e-9)
    # A rotation about B's x of a body pitched by -0.2 has a small world-yaw part only.
    assert abs(m["final_yaw_drift_rad"]) < 0.03 * np.sin(0.2) + 1e-3


def test_a_biased_gyro_drifts_the_heading_of_a_walking_trot():
    """3 s of the walking trot with a 0.03 rad/s gyro bias about B's z: the estimate's
    heading drifts by ``b t`` (the attitude filter cannot see it), its tilt stays within
    a few mrad, and the MPC, holding the estimated heading, turns the true robot the other
    way at about ``-b``.  With ideal sensors nothing drifts and the robot does not turn."""
    bias = 0.03  # rad/s: 30x the default bias, to stand out of the gait's yaw oscillation
    runs = {}
    for name, sensors in (("ideal", SensorConfig.ideal()),
                          ("biased", SensorConfig(gyro_bias=[0.0, 0.0, bias]))):
        sc = dataclasses.replace(SCENARIOS["trot-walk"](), duration=3.0)
        sc.stack.sensors = sensors
        runs[name], handles = simulate_locomotion(sc)
        if name == "biased":
            x = handles.logs["true_body"]
    ideal, biased = runs["ideal"], runs["biased"]
    assert not ideal["fell"] and not biased["fell"]
    assert abs(ideal["final_yaw_drift_rad"]) < 1e-3
    assert ideal["orientation_error_max_rad"] < 5e-3  # the estimate's 1 ms delay only
    assert biased["final_yaw_drift_rad"] == pytest.approx(bias * 3.0, rel=0.1)
    assert biased["orientation_error_max_rad"] == pytest.approx(bias * 3.0, rel=0.15)
    # The true heading turned by about -b t (the controller follows the estimate).
    yaw = np.unwrap(np.arctan2(x[:, 7], x[:, 6]))
    assert yaw[-1] - yaw[0] == pytest.approx(-bias * 3.0, rel=0.3)
    assert abs(ideal["mean_yaw_rate_after_ramp_rad_s"]) < 0.2 * bias
