"""Helpers shared by the Chapter 3 studies: initial states and references of a robot
model, output files and plotting setup."""

from __future__ import annotations

import numpy as np

from panther_drake.dynamics.srb import state_from
from panther_drake.outputs import json_ready, save_figure, write_metrics
from panther_drake.reference.bounding import BoundingReference
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.studies.srb_runner import hips_body, nominal_com_height

__all__ = ["bounding_reference", "json_ready", "nominal_com", "pyplot",
           "rest_state", "save_figure", "write_metrics"]


def pyplot():
    """matplotlib's pyplot with the non-interactive Agg back end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def rest_state(p: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
    """SRB state (3.6) at rest at ``p`` (m) with orientation ``R``."""
    return state_from(np.asarray(p, float), np.zeros(3), np.eye(3) if R is None else R,
                      np.zeros(3))


def nominal_com(model: QuadrupedModel) -> np.ndarray:
    """The CoM (3,) (m, W) of ``model`` standing in its nominal stance above the world
    origin: ``(0, 0, nominal CoM height)``."""
    return np.array([0.0, 0.0, nominal_com_height(model)])


def bounding_reference(model: QuadrupedModel, **fields) -> BoundingReference:
    """The bounding reference of Section 3.3.5 for ``model``: its mass, the pitch inertia
    of its single rigid body (``srb_inertia_B[1, 1]``), the hips' mean distance from the
    CoM along body x (:func:`~panther_drake.studies.srb_runner.hips_body`) as the lever
    arm and its nominal CoM height; ``fields`` set the rest (timing, speed)."""
    return BoundingReference(
        mass=model.mass, inertia_yy=float(model.srb_inertia_B[1, 1]),
        half_length=float(np.mean(np.abs(hips_body(model)[:, 0]))),
        height=nominal_com_height(model), **fields)
