"""The speed envelope on the full plant: the bound at the thesis' 2.5 m/s (Section 3.3.2,
Fig. 3.4) and the running trot at 1.0 m/s, 10 s each on the full control stack, against
the envelope the thesis' gaits hold.

The envelope, judged after the command's ramp:

- no fall (:func:`panther_drake.sim.metrics.locomotion_metrics`);
- the mean base height within 2 cm of the commanded height;
- the running trot: the pitch within 0.1 rad of level at every sample;
- the bound, whose pitch oscillates by design: the mean pitch within 0.1 rad of the
  bounding orbit's mean, and every sample within the orbit's pitch range widened by
  0.1 rad on each side.  The orbit is the impulse-scaled periodic orbit of Section 3.3.5
  (:class:`panther_drake.reference.bounding.BoundingReference`, the one the FSM phases
  and the MPC tracks), whose pitch spans +-0.22 rad; Fig. 3.4 (a) shows the thesis' SRB
  bound settling on such a closed orbit, but the text gives no numbers for it (chosen:
  the orbit itself, plus the 0.1 rad the trot is allowed);
- the mean forward speed within 5 % of the command (chosen) and the velocity RMS error
  within the health envelope's (:class:`panther_drake.sim.metrics.HealthEnvelope`).

The bound reaches it with the MPC of the thesis' bounding simulation (Table B.1, Sim.
Bound); with the scenario's experimental column (Table B.2, Exp. Bound) it falls, a strict
xfail.  The running trot misses the height by a millimetre with its best MPC, a strict
xfail with the measured numbers (the probe is :func:`envelope_run`; ``README.md``,
section "What reproduces", has the rows and the diagnosis).
"""

import dataclasses

import numpy as np
import pytest

from panther_drake.math.so3 import log_so3
from panther_drake.robots.loading import panther_model
from panther_drake.sim.metrics import HealthEnvelope
from panther_drake.sim.scenario import MAX_SPEED, SCENARIOS
from panther_drake.systems.rf_mpc import RfMpcControllerConfig

HEIGHT_ERROR = 0.02  # m, the thesis' gaits hold the reference height within 2 cm
PITCH_ERROR = 0.1  # rad, and the body within 0.1 rad
SPEED_ERROR = 0.05  # relative, chosen


def envelope_run(name: str, speed: float, duration: float = 10.0,
                 mpc: RfMpcControllerConfig | None = None) -> dict:
    """Runs scenario ``name`` at ``speed`` (m/s, forward) for ``duration`` s on the full
    plant and returns the envelope's numbers, judged after the ramp: ``fell``,
    ``height_error`` (mean base height less the command, m), ``pitch_mean``,
    ``pitch_min``, ``pitch_max`` (rad, the rotation's y component), the reference's
    ``ref_pitch_mean``, ``ref_pitch_min``, ``ref_pitch_max`` (rad), ``speed`` (mean
    forward speed, m/s), ``velocity_rms`` (m/s), the peak joint speeds
    ``max_abad_speed``, ``max_hip_speed``, ``max_knee_speed`` (rad/s) and
    ``speed_limit`` (Table 2.1's HIP/KNEE speed, rad/s), with the run's ``metrics``."""
    from panther_drake.sim.run import simulate_locomotion

    sc = dataclasses.replace(SCENARIOS[name](), duration=duration)
    if mpc is not None:
        sc.mpc = mpc
    sc.command.velocity = [speed, 0.0, 0.0]
    m, handles = simulate_locomotion(sc.validate())
    logs = handles.logs
    after = logs["t"] >= sc.command.ramp_end()
    body = logs["true_body"][after]
    pitch = np.array([log_so3(x[6:15].reshape(3, 3, order="F"))[1] for x in body])
    ref = logs["reference"][logs["t_reference"] >= sc.command.ramp_end()]
    ref_pitch = np.array([log_so3(x[6:15].reshape(3, 3, order="F"))[1] for x in ref])
    return {
        "fell": m["fell"],
        "height_error": float(np.mean(body[:, 2] - logs["command"][after, 3])),
        "pitch_mean": float(np.mean(pitch)), "pitch_min": float(np.min(pitch)),
        "pitch_max": float(np.max(pitch)),
        "ref_pitch_mean": float(np.mean(ref_pitch)), "ref_pitch_min": float(np.min(ref_pitch)),
        "ref_pitch_max": float(np.max(ref_pitch)),
        "speed": float(np.mean(body[:, 3])), "velocity_rms": m["velocity_rms_error_mps"],
        "max_joint_speed": m["max_joint_speed_rad_s"],
        "max_hip_speed": m["max_hip_speed_rad_s"], "max_knee_speed": m["max_knee_speed_rad_s"],
        "speed_limit": float(panther_model().velocity_limit[1]),
        "metrics": m,
    }


def assert_speed_tracked(e: dict, speed: float) -> None:
    env = HealthEnvelope()
    assert abs(e["speed"] - speed) <= SPEED_ERROR * speed
    assert e["velocity_rms"] <= max(env.velocity_error_abs, env.velocity_error_rel * speed)


def test_envelope_speeds_are_accepted():
    """The two speeds are within what a locomotion scenario accepts (the bound's is the
    fastest, the thesis' 2.5 m/s)."""
    assert MAX_SPEED == 2.5
    for name in ("bound", "trot-run"):
        sc = SCENARIOS[name]()
        sc.command.velocity = [MAX_SPEED, 0.0, 0.0]
        sc.validate()


#: The MPC of the thesis' simulated 2.5 m/s bound (Section 3.3.2, Fig. 3.4): Table B.1's
#: Sim. Bound column, its T_pred (0.01 s), N_hor (6) and f_MPC (100 Hz).
BOUND_SIM_MPC = dict(table="bound", rate=100.0)  # Table B.1, Sim. Bound


@pytest.mark.slow
def test_bound_2p5mps_10s_envelope():
    """The bound of Fig. 3.4 at 2.5 m/s for 10 s on the full plant, with the MPC of the
    thesis' bounding simulation (Table B.1, Sim. Bound).  Measured: height -1.7 cm, mean
    pitch -0.02 rad in [-0.24, +0.20] (orbit +-0.22 rad), 2.55 m/s, peak hip speed
    35 rad/s (Table 2.1: 33.4 rad/s; the plant does not cap joint speeds)."""
    speed = MAX_SPEED
    e = envelope_run("bound", speed, mpc=RfMpcControllerConfig(**BOUND_SIM_MPC))
    print({k: v for k, v in e.items() if k != "metrics"})
    assert e["fell"] is False
    assert abs(e["height_error"]) <= HEIGHT_ERROR
    assert abs(e["pitch_mean"] - e["ref_pitch_mean"]) <= PITCH_ERROR
    assert e["ref_pitch_min"] - PITCH_ERROR <= e["pitch_min"]
    assert e["pitch_max"] <= e["ref_pitch_max"] + PITCH_ERROR
    assert e["ref_pitch_max"] - e["ref_pitch_min"] > 0.35  # the orbit, not a level body
    assert_speed_tracked(e, speed)
    assert e["metrics"]["mpc_fallbacks"] == 0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "the bound scenario's own MPC (Table B.2, Exp. Bound, T_pred 0.025 s) falls at "
    "2.5 m/s: the base is below 0.1 m at t = 3.38 s (1.87 m/s); the pitch weight Q_Ry is "
    "4e3 there (Table B.1's Sim. Bound: 5e5) and the mean pitch drifts nose-up with speed, "
    "-0.12 rad at 1 m/s, -0.24 rad at 1.6 m/s, until the front feet miss their stances "
    "and the estimate's forward speed leaves the truth by 0.5 m/s"))
def test_bound_2p5mps_table_b2_falls():
    e = envelope_run("bound", MAX_SPEED)
    assert e["fell"] is False


#: The best MPC found for the running trot at 1 m/s (chosen after a sweep): Table B.1's
#: Sim. TrotWalk weights (the thesis simulates no running trot) with T_pred 0.02 s: Table
#: B.2's 0.05 s step cannot resolve the 40 ms flight of the 0.12 s / 0.2 s gait (the
#: horizon's contact flags are sampled at the steps' starts), at Table B.2's f_MPC.
TROT_RUN_MPC = dict(table="trot", rate=250.0, dt=0.02)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "running trot at 1.0 m/s misses the height by 0.9 mm: with Table B.1 Sim. TrotWalk "
    "weights and T_pred 0.02 s the body runs 2.09 cm low (pitch -0.047..-0.026 rad, "
    "0.971 m/s, RMS 0.056 m/s all inside); the scenario's own Table B.2 Exp. TrotRun MPC "
    "runs 6.7 cm low at a pitch of -0.27 rad; the estimate reads the height 1.0 cm high "
    "(its vertical velocity biased +0.028 m/s; the stance feet sink 3 mm into the "
    "contact), so the MPC holds the estimate 1.1 cm low"))
def test_trot_run_1mps_10s_envelope():
    speed = 1.0
    e = envelope_run("trot-run", speed, mpc=RfMpcControllerConfig(**TROT_RUN_MPC))
    print({k: v for k, v in e.items() if k != "metrics"})
    assert e["fell"] is False
    assert abs(e["height_error"]) <= HEIGHT_ERROR
    assert max(abs(e["pitch_min"]), abs(e["pitch_max"])) <= PITCH_ERROR
    assert_speed_tracked(e, speed)
