"""A run's health beyond ``fell``: the ``degraded`` flag and its reasons, against the
envelope of :class:`panther_drake.sim.metrics.HealthEnvelope`."""

import dataclasses

import pytest

from panther_drake.sim.metrics import HealthEnvelope, health_metrics
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scenario import SCENARIOS, ScenarioError

#: The metrics of a healthy run (the keys health_metrics reads).
HEALTHY = {"fell": False, "mean_height_error_after_ramp_m": -0.004,
           "mean_roll_error_after_ramp_rad": 0.001, "mean_pitch_error_after_ramp_rad": -0.01,
           "velocity_rms_error_mps": 0.03, "torque_saturation_fraction": 0.0,
           "mpc_solves": 2500, "mpc_fallbacks": 0}


@pytest.mark.parametrize("change, reason", [
    ({"fell": True}, "fell"),
    ({"mean_height_error_after_ramp_m": -0.03}, "height -0.030 m off the command"),
    ({"mean_pitch_error_after_ramp_rad": -0.29}, "mean pitch -0.290 rad"),
    ({"mean_roll_error_after_ramp_rad": 0.12}, "mean roll +0.120 rad"),
    ({"velocity_rms_error_mps": 0.25}, "velocity RMS error 0.250 m/s (> 0.2 m/s)"),
    ({"torque_saturation_fraction": 0.1}, "10.0% of the torque samples at a limit"),
    ({"mpc_fallbacks": 100}, "100 of 2500 MPC updates fell back"),
    ({"velocity_rms_error_mps": float("nan")}, "velocity RMS error nan"),
])
def test_each_bound_flags_the_run(change, reason):
    assert health_metrics(HEALTHY, 1.0) == {"degraded": False, "degraded_reasons": []}
    health = health_metrics({**HEALTHY, **change}, 1.0)
    assert health["degraded"] and len(health["degraded_reasons"]) == 1
    assert health["degraded_reasons"][0].startswith(reason)


def test_the_velocity_bound_grows_with_the_command():
    slow = {**HEALTHY, "velocity_rms_error_mps": 0.3}
    assert health_metrics(slow, 1.0)["degraded"]  # 0.3 > 0.2 * 1.0 m/s
    assert not health_metrics(slow, 2.0)["degraded"]  # 0.3 < 0.2 * 2.0 m/s
    assert not health_metrics(slow, 1.0, HealthEnvelope(velocity_error_abs=0.35))["degraded"]


def test_envelope_and_scenario_validation():
    with pytest.raises(ValueError, match=r"health\.tilt"):
        HealthEnvelope(tilt=-0.1).validate()
    bad = dataclasses.replace(SCENARIOS["trot-walk"](), health=HealthEnvelope(height_error=0))
    with pytest.raises(ScenarioError, match=r"health\.height_error"):
        bad.validate()


def test_a_heavier_plant_sags_and_is_flagged():
    """A plant 25 % heavier than the controllers' model trots without falling but, with
    the integral action on the height error off, sags about 3 cm below the commanded
    height: degraded, for its height only; the nominal plant's run is not."""
    runs = {}
    for mass_error in (0.0, 0.25):
        scenario = dataclasses.replace(SCENARIOS["trot-walk"](), duration=3.5,
                                       mass_error=mass_error)
        scenario.stack.model_error.enabled = False
        runs[mass_error], _ = simulate_locomotion(scenario)
    nominal, heavy = runs[0.0], runs[0.25]
    assert not nominal["fell"] and not heavy["fell"]
    assert not nominal["degraded"], nominal["degraded_reasons"]
    assert heavy["mean_height_error_after_ramp_m"] < -0.02
    assert heavy["degraded"] and len(heavy["degraded_reasons"]) == 1
    assert heavy["degraded_reasons"][0].startswith("height")
