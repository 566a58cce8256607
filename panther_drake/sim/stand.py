"""The joint-space stand controller shared by the Panther, R1 and R2 diagrams.

Desired joints and feed-forward torques follow hold - cubic rise - hold
profiles (:func:`hold_rise_hold`); a :class:`JointPdController` tracks them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from panther_drake.sim import plant as plant_util
from panther_drake.sim.scenario import StandConfig
from panther_drake.systems.joint_pd import JointPdController


def hold_rise_hold(config: StandConfig, duration: float, start: np.ndarray,
                   goal: np.ndarray) -> PiecewisePolynomial:
    """``start`` until ``config.start_time``, a cubic with zero end slopes to ``goal``
    over ``config.rise_time``, then ``goal`` past ``duration``."""
    t0 = max(config.start_time, 1e-6)
    t1 = config.start_time + config.rise_time
    breaks = [0.0, t0, t1, max(duration, t1) + 1.0]
    samples = np.column_stack([start, start, goal, goal])
    return PiecewisePolynomial.CubicHermite(breaks, samples, np.zeros_like(samples))


def add_stand_controller(builder: DiagramBuilder, plant: MultibodyPlant,
                         model: ModelInstanceIndex, joint_names: Sequence[str],
                         config: StandConfig, duration: float,
                         q_start: np.ndarray, q_goal: np.ndarray,
                         ff_start: np.ndarray, ff_goal: np.ndarray) -> JointPdController:
    """Adds the stand reference, feed-forward and PD controller driving ``model``'s
    actuators (ordered as ``joint_names``); returns the controller."""
    selector = plant_util.add_joint_state_selector(
        builder, plant, plant_util.joint_indices(plant, model, joint_names))
    controller = builder.AddNamedSystem(
        "stand_controller",
        JointPdController(config.kp, config.kd, plant_util.effort_limits(plant, model)))
    reference = builder.AddNamedSystem(
        "stand_reference",
        TrajectorySource(hold_rise_hold(config, duration, q_start, q_goal),
                         output_derivative_order=1))
    feedforward = builder.AddNamedSystem(
        "stand_feedforward",
        TrajectorySource(hold_rise_hold(config, duration, ff_start, ff_goal)))
    builder.Connect(selector.get_output_port(), controller.GetInputPort("joint_state"))
    builder.Connect(reference.get_output_port(), controller.GetInputPort("desired_state"))
    builder.Connect(feedforward.get_output_port(), controller.GetInputPort("feedforward_torque"))
    builder.Connect(controller.GetOutputPort("joint_torques"),
                    plant.get_actuation_input_port(model))
    return controller
