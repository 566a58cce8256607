"""``panther robot check``: what a robot description derives, and a short standing test.

:func:`check_robot` loads a description (a shipped robot or a YAML file), reports the
numbers derived from its URDF (mass, CoM, composite inertia in the nominal stance, leg
lengths, hips, limits) and runs the stand scenario on it: the robot drops from 1 cm in a
crouch and rises to its nominal stance on the joint PD stand controller
(:func:`panther_drake.sim.stand.make_stand_diagram`), with gains scaled from Panther's
(:func:`stand_config`).  It passes when the robot ends standing at its nominal height,
level, with the torques inside the limits.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from panther_drake.robots.loading import panther_model, robot_model
from panther_drake.robots.quadruped import GRAVITY, QuadrupedModel
from panther_drake.sim.scenario import StandConfig, StandScenario
from panther_drake.sim.stand import standing_feedforward

#: The standing test passes with the final base height within this fraction of the
#: nominal height, ...
HEIGHT_TOLERANCE = 0.05
#: ... the body tilted less than this after the rise (rad), ...
TILT_TOLERANCE = 0.05
#: ... and the standing torques below this fraction of the limits (chosen: room for the
#: controllers to work).
STANDING_TORQUE_FRACTION = 0.5


def stand_config(model: QuadrupedModel, base: StandConfig | None = None) -> StandConfig:
    """The stand controller's PD gains for ``model``, scaled from Panther's
    (:class:`~panther_drake.sim.scenario.StandConfig`, chosen for Panther).

    Rule: a joint's stiffness ``kp`` scales with the gravity moment it holds, ``m g l``
    (mass ``m``, leg length ``l``), so that every robot sags by the same angle under its
    weight; ``kd`` scales the same way, keeping the time constant ``kd / kp``.
    """
    base = base or StandConfig()
    ref = panther_model()
    ratio = (model.mass * model.leg_length) / (ref.mass * ref.leg_length)
    return replace(base, kp=base.kp * ratio, kd=base.kd * ratio)


def stand_scenario(model: QuadrupedModel, duration: float = 1.5) -> StandScenario:
    """The standing test: a drop from 1 cm in a crouch (the feet at 80 % of the nominal
    stance's hip-to-foot distance) and a 0.5 s rise to the nominal stance."""
    hip_z = float(model.hip_positions_B[0, 2])
    stance = model.nominal_height + hip_z - model.foot_radius
    config = replace(stand_config(model), start_time=0.3, rise_time=0.5)
    return StandScenario(name="robot-check", duration=duration, drop_height=0.01,
                         crouch_leg_length=0.8 * stance, stand=config)


def model_metrics(model: QuadrupedModel) -> dict:
    """The numbers derived from the URDF (SI units)."""
    q = model.nominal_joint_angles
    tau = standing_feedforward(model, q)
    return {
        "robot": model.name,
        "urdf": model.description.urdf,
        "mass_kg": float(model.mass),
        "weight_n": float(model.weight),
        "com_B_m": model.com_B.tolist(),
        "inertia_B_kgm2": model.inertia_B.tolist(),
        "inertia_diag_kgm2": np.diag(model.inertia_B).tolist(),
        "srb_inertia_diag_kgm2": np.diag(model.srb_inertia_B).tolist(),
        "hip_positions_B_m": model.hip_positions_B.tolist(),
        "thigh_length_m": float(np.mean(model.thigh_lengths)),
        "shank_length_m": float(np.mean(model.shank_lengths)),
        "foot_radius_m": float(model.foot_radius),
        "nominal_height_m": float(model.nominal_height),
        "nominal_joint_angles_rad": q.tolist(),
        "effort_limit_nm": model.effort_limit.tolist(),
        "velocity_limit_rad_s": model.velocity_limit.tolist(),
        "standing_torque_fraction": float(np.max(np.abs(tau) / model.effort_limit)),
        "standing_torque_nm": tau.tolist(),
        "gravity_m_s2": GRAVITY,
    }


def check_robot(source: str, duration: float = 1.5) -> dict:
    """Derives the robot of ``source`` (a shipped name or a description YAML file) and
    runs the standing test; returns the metrics, with ``passed`` and, when it did not
    pass, ``failures`` (one line each).

    Raises:
        RobotDescriptionError: the description does not give a working robot.
    """
    from panther_drake.sim.run import simulate_stand

    model = robot_model(str(source))
    out = model_metrics(model)
    stand, _ = simulate_stand(stand_scenario(model, duration), robot=model)
    out["stand"] = {k: stand[k] for k in (
        "fell", "final_base_height_m", "final_height_error_m", "max_tilt_rad",
        "max_joint_torque_nm", "torque_saturation_fraction", "realtime_factor") if k in stand}
    failures = []
    if stand["fell"]:
        failures.append("the standing test fell")
    if abs(stand["final_height_error_m"]) > HEIGHT_TOLERANCE * model.nominal_height:
        failures.append(f"the standing test ended {stand['final_height_error_m']:+.3f} m off "
                        f"the nominal height (tolerance {HEIGHT_TOLERANCE:.0%})")
    if stand["max_tilt_rad"] > TILT_TOLERANCE:
        failures.append(f"the standing test tilted {stand['max_tilt_rad']:.3f} rad "
                        f"(tolerance {TILT_TOLERANCE} rad)")
    if out["standing_torque_fraction"] > STANDING_TORQUE_FRACTION:
        failures.append(f"standing takes {out['standing_torque_fraction']:.0%} of a joint's "
                        f"torque limit (at most {STANDING_TORQUE_FRACTION:.0%})")
    out["passed"] = not failures
    if failures:
        out["failures"] = failures
    return out
