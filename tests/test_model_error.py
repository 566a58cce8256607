"""The integral action against a model error: its law (rates, clip, window, freeze in
flight, reset after a fall, the reference's shifted height and attitude) and, slow, the
walking trot of a plant 25 % heavier than the model without the steady sag."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from panther_drake.control.model_error import (
    ModelErrorIntegralConfig,
    integral_update,
    shifted_reference,
)
from panther_drake.estimation.complementary import roll_pitch
from panther_drake.reference.gait_reference import reference_size
from panther_drake.sim.run import simulate_locomotion
from panther_drake.sim.scenario import SCENARIOS

N = 3
PARAMS = ModelErrorIntegralConfig(enabled=True).params()


def _state(z, rpy):
    x = np.zeros(18)
    x[2] = z
    x[6:15] = RotationMatrix(RollPitchYaw(*rpy)).matrix().T.reshape(9)
    return x


def _reference(z, rpy):
    ref = np.zeros(reference_size(N))
    for k in range(N + 1):
        ref[18 * k: 18 * (k + 1)] = _state(z, (rpy[0], rpy[1], rpy[2] + 0.1 * k))
    return ref


STANCE = np.tile([1.0, 0.0, 0.0, 1.0], N)


def test_the_integral_grows_at_k_e_and_is_clipped():
    """A steady 2 cm sag and a 0.03 rad nose-down lean (body yawed 1 rad, in the heading
    frame) integrate at ``K e``; the clip bounds them; a window-sized error is skipped."""
    ref = _reference(0.25, (0.0, 0.0, 1.0))
    body = _state(0.23, (0.0, 0.03, 1.0))
    integral = np.zeros(3)
    dt = 0.004
    for _ in range(50):
        integral_update(integral, ref, body, STANCE, PARAMS, dt)
    np.testing.assert_allclose(integral, 50 * dt * PARAMS.gains * [0.02, 0.0, -0.03],
                               atol=1e-9)
    for _ in range(5000):
        integral_update(integral, ref, body, STANCE, PARAMS, dt)
    np.testing.assert_allclose(integral, [PARAMS.limits[0], 0.0, -PARAMS.limits[2]],
                               atol=1e-9)
    pushed = _state(0.15, (0.0, 0.0, 1.0))  # 10 cm low: a transient, not integrated
    before = integral.copy()
    integral_update(integral, ref, pushed, STANCE, PARAMS, dt)
    np.testing.assert_array_equal(integral, before)


def test_frozen_in_flight_and_reset_after_a_fall():
    ref = _reference(0.25, (0.0, 0.0, 0.0))
    integral = np.array([0.01, 0.02, -0.03])
    integral_update(integral, ref, _state(0.22, (0, 0, 0)), np.zeros(4 * N), PARAMS, 0.004)
    np.testing.assert_array_equal(integral, [0.01, 0.02, -0.03])  # no stance leg: frozen
    integral_update(integral, ref, _state(0.22, (1.0, 0, 0)), STANCE, PARAMS, 0.004)
    np.testing.assert_array_equal(integral, 0.0)  # tilted over: reset
    integral[:] = 0.01
    integral_update(integral, ref, _state(0.1, (0, 0, 0)), STANCE, PARAMS, 0.004)
    np.testing.assert_array_equal(integral, 0.0)  # below half the height: reset
    with pytest.raises(ValueError, match="NaN"):
        integral_update(integral, ref, np.full(18, np.nan), STANCE, PARAMS, 0.004)


def test_the_reference_is_shifted_in_height_and_heading_frame_attitude():
    ref = _reference(0.25, (0.05, -0.02, 0.7))
    out = np.empty_like(ref)
    shifted_reference(ref, np.array([0.03, 0.01, 0.04]), N, out)
    X, X0 = out[:18 * (N + 1)].reshape(N + 1, 18), ref[:18 * (N + 1)].reshape(N + 1, 18)
    np.testing.assert_allclose(X[:, 2], X0[:, 2] + 0.03)
    roll, pitch = roll_pitch(X)
    roll0, pitch0 = roll_pitch(X0)
    np.testing.assert_allclose(pitch, pitch0 + 0.04, atol=2e-3)  # small-angle composition
    np.testing.assert_allclose(roll, roll0 + 0.01, atol=2e-3)
    # The heading is kept, and everything else (velocities, rates, U_d, feet) too.
    np.testing.assert_allclose(np.arctan2(X[:, 7], X[:, 6]), np.arctan2(X0[:, 7], X0[:, 6]),
                               atol=1e-3)
    keep = np.ones(ref.size, dtype=bool)
    for k in range(N + 1):
        keep[18 * k + 2] = False
        keep[18 * k + 6: 18 * k + 15] = False
    np.testing.assert_array_equal(out[keep], ref[keep])
    shifted_reference(ref, np.zeros(3), N, out)
    np.testing.assert_allclose(out, ref, atol=1e-15)


def _walk(mass_error, integral):
    sc = dataclasses.replace(SCENARIOS["trot-walk"](), duration=10.0, mass_error=mass_error)
    sc.stack.model_error = ModelErrorIntegralConfig(enabled=integral)
    metrics, handles = simulate_locomotion(sc)
    x = handles.logs["true_body"]
    t = handles.logs["t"][:len(x)]
    c = handles.logs["command"][:len(x)]
    last = t >= sc.duration - 5.0
    _, pitch = roll_pitch(x)
    return metrics, {"height_error": float(np.mean(x[last, 2] - c[last, 3])),
                     "pitch": float(np.mean(pitch[last])),
                     "speed": float(np.mean(x[last, 3])), "command": float(c[-1, 0])}


@pytest.mark.slow
def test_a_heavier_plant_walks_without_a_steady_sag():
    """10 s of the walking trot, the plant 25 % heavier than the model, with the integral
    action: the true height error over the last 5 s below 1 cm (chosen: a third of the
    sag without it, measured 2.9 cm, and half the health envelope's 2 cm; what is left is
    the estimator's own height offset, 4-5 mm on the nominal plant too), the mean pitch
    below 0.01 rad (the IMU's attitude error of a few mrad, which the integral cannot
    see, stays), the speed within 10 % of the command and the velocity RMS error within
    the health envelope's 20 %.  On the nominal plant the integral leaves the run as it
    was: not degraded, height within 5 mm, the speed of the run without it within 1 %."""
    heavy, h = _walk(0.25, True)
    assert not heavy["fell"]
    assert abs(h["height_error"]) < 0.01, h
    assert abs(h["pitch"]) < 0.01, h
    assert h["speed"] == pytest.approx(h["command"], rel=0.1), h
    assert heavy["velocity_rms_error_mps"] < 0.2 * h["command"]
    nominal, n = _walk(0.0, True)
    _, n_off = _walk(0.0, False)
    assert not nominal["fell"] and not nominal["degraded"], nominal["degraded_reasons"]
    assert abs(n["height_error"]) < 0.005, n
    assert abs(n["pitch"]) < 0.01, n
    assert n["speed"] == pytest.approx(n_off["speed"], rel=0.01), (n, n_off)
