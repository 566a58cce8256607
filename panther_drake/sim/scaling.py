"""Controllers that scale with the robot: a locomotion scenario tuned for Panther
(Table B.2's weights and gait timing, the chosen swing and observer gains) made
dynamically similar for another robot.

The rule (Froude, or dynamic, similarity).  With ``lam = l / l_P`` (leg length: thigh
plus shank, :attr:`~panther_drake.robots.quadruped.QuadrupedModel.leg_length`) and
``mu = m / m_P`` (mass), against the reference robot P (Panther, ``panther_model()``), the units of
the scaled robot are its leg length ``l``, its time ``sqrt(l / g)`` and its weight
``m g``.  Every setting expressed in those units stays Panther's:

- times (gait stance, swing and offsets of Table B.2, the MPC step ``T_pred`` of
  Table B.2 / B.1) by ``sqrt(lam)``, the MPC rate f_MPC by ``1 / sqrt(lam)``;
- speeds (the command, the touchdown speed) by ``sqrt(lam)``, the command's
  acceleration unchanged (``g``);
- lengths (swing apex, step clip, the scheduler's reference leash) by ``lam``;
- the RF-MPC cost (3.31)-(3.38) made dimensionless: ``Q_p`` by ``lam^-2``, ``Q_pdot`` by
  ``lam^-1``, ``Q_R`` unchanged, ``Q_w`` by ``lam``, ``R`` by ``mu^-2``; the force bounds
  (3.40) are multiples of ``m g`` already (``fz_max_factor``);
- the swing law (2.15)'s ``K_p^ff`` (1/s^2) by ``1 / lam`` and ``K_d^ff`` (1/s) by
  ``1 / sqrt(lam)``; (2.16)'s ``K_p^fb`` (N/m) by ``mu / lam``, ``K_d^fb`` (N s/m) by
  ``mu / sqrt(lam)``;
- the contact observer (2.18): threshold ``r_th`` (N m) by ``mu lam``, gain ``K_I``
  (1/s) by ``1 / sqrt(lam)``; the friction model (2.20)'s ``c1`` (N m) by ``mu lam``.

A ``lam = mu = 1`` robot gets Panther's scenario back unchanged.  The walking trot at
Panther's 0.5 m/s (Froude number ``v^2 / (g l)`` = 0.091) is Go1's 0.62 m/s.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import QuadrupedModel


def scale_factors(model: QuadrupedModel,
                  reference: QuadrupedModel | None = None) -> tuple[float, float]:
    """``(lam, mu)``: the robot's leg length and mass over the reference's (Panther's)."""
    reference = reference or panther_model()
    return (model.leg_length / reference.leg_length, model.mass / reference.mass)


def froude_number(speed: float, model: QuadrupedModel, gravity: float = 9.81) -> float:
    """``v^2 / (g l)`` of ``speed`` (m/s) for the robot's leg length ``l``."""
    return speed**2 / (gravity * model.leg_length)


def scale_to_robot(scenario, model: QuadrupedModel, reference: QuadrupedModel | None = None):
    """``scenario`` (a :class:`~panther_drake.sim.scenario.LocomotionScenario` tuned for
    ``reference``, default Panther) made dynamically similar for ``model`` by the rule
    of the module docstring.  Pose waypoints' height offsets are lengths (by ``lam``);
    their times and angles are kept (the pose sequence is a slow demonstration schedule,
    quasi-static for every robot).  Pushes are kept as they are: a scenario's default
    has none, and a YAML override is read after scaling, in the robot's own newtons."""
    lam, mu = scale_factors(model, reference)
    if lam == 1.0 and mu == 1.0:
        return scenario
    t = math.sqrt(lam)
    mpc = scenario.mpc
    base_dt = replace(mpc, state_weight_scale=None, force_weight_scale=1.0).mpc_config().dt
    q_scale = np.repeat([lam**-2, lam**-1, 1.0, lam], 3)
    if mpc.state_weight_scale is not None:
        q_scale = q_scale * np.asarray(mpc.state_weight_scale, dtype=float)
    mpc = replace(mpc, rate=mpc.rate / t, dt=base_dt * t,
                  state_weight_scale=[float(x) for x in q_scale],
                  force_weight_scale=mpc.force_weight_scale * mu**-2)
    stack = scenario.stack
    swing = replace(stack.swing, apex_height=stack.swing.apex_height * lam,
                    step_clip=stack.swing.step_clip * lam,
                    touchdown_speed=stack.swing.touchdown_speed * t,
                    kp_ff=stack.swing.kp_ff / lam, kd_ff=stack.swing.kd_ff / t,
                    kp_fb=[k * mu / lam for k in stack.swing.kp_fb],
                    kd_fb=[k * mu / t for k in stack.swing.kd_fb])
    observer = replace(stack.observer, threshold=stack.observer.threshold * mu * lam,
                       k_i=stack.observer.k_i / t)
    scheduler = replace(stack.scheduler,
                        max_position_error=stack.scheduler.max_position_error * lam)
    joint = replace(stack.joint, friction_c1=stack.joint.friction_c1 * mu * lam)
    stack = replace(stack, swing=swing, observer=observer, scheduler=scheduler, joint=joint,
                    friction_c1=stack.friction_c1 * mu * lam)
    command = replace(scenario.command,
                      velocity=[scenario.command.velocity[0] * t,
                                scenario.command.velocity[1] * t,
                                scenario.command.velocity[2] / t],
                      pose_waypoints=[[row[0], row[1] * lam, *row[2:]]
                                      for row in scenario.command.pose_waypoints])
    return replace(scenario, mpc=mpc, stack=stack, command=command,
                   gait_time_scale=scenario.gait_time_scale * t).validate()
