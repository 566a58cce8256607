"""Loading the robots' URDFs into a MultibodyPlant.

The URDFs live in the top-level ``models/`` directory of the repository, installed as
``panther_drake/models``; Drake finds them as ``package://panther_drake/models/<file>``
once :func:`register_package` has run on a parser.  This is the only module of
:mod:`panther_drake.robots` that needs :mod:`pydrake.multibody`: the parameter modules
(:mod:`~panther_drake.robots.panther`, :mod:`~panther_drake.robots.hopper_r1`,
:mod:`~panther_drake.robots.biped_r2`) are plain data and URDF text.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from panther_drake.robots import biped_r2, hopper_r1
from panther_drake.robots.biped_r2 import BipedR2Params, biped_r2_urdf
from panther_drake.robots.hopper_r1 import HopperR1Params, hopper_r1_urdf
from panther_drake.robots.panther import PantherParams, panther_urdf

PACKAGE_NAME = "panther_drake"
#: The directory holding the URDFs (``models/`` of the source tree, or
#: ``site-packages/panther_drake/models`` of an installed wheel).
MODELS_DIR = Path(str(importlib.resources.files("panther_drake.models")))


def register_package(parser: Parser) -> None:
    """Makes ``package://panther_drake/models/...`` URLs resolvable by ``parser``: the
    package root is the directory that holds ``models/``."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(MODELS_DIR.parent))


def model_url(filename: str) -> str:
    """``package://`` URL of a model file in ``models/``."""
    if not (MODELS_DIR / filename).is_file():
        raise FileNotFoundError(f"no model named {filename!r} in {MODELS_DIR}")
    return f"package://{PACKAGE_NAME}/models/{filename}"


def _add(plant: MultibodyPlant, parser: Parser | None, filename: str,
         text: str | None) -> ModelInstanceIndex:
    parser = parser or Parser(plant)
    register_package(parser)
    if text is None:
        (instance,) = parser.AddModels(url=model_url(filename))
    else:
        (instance,) = parser.AddModelsFromString(text, "urdf")
    return instance


def load_panther(plant: MultibodyPlant, params: PantherParams | None = None,
                 parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds Panther to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/panther.urdf``; other
    parameters load the URDF generated for them (:func:`~panther_drake.robots.panther.
    panther_urdf`).
    """
    default = params is None or params == PantherParams()
    return _add(plant, parser, "panther.urdf", None if default else panther_urdf(params))


def load_hopper_r1(plant: MultibodyPlant, params: HopperR1Params | None = None,
                   parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds R1 to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/hopper_r1.urdf``; any other
    parameters (e.g. :meth:`HopperR1Params.chapter5`) load the URDF generated for them.
    Pass ``parser`` to control naming (e.g. auto-renaming).
    """
    default = params is None or params == HopperR1Params()
    return _add(plant, parser, hopper_r1.URDF_FILENAME,
                None if default else hopper_r1_urdf(params))


def load_biped_r2(plant: MultibodyPlant, params: BipedR2Params | None = None,
                  parser: Parser | None = None) -> ModelInstanceIndex:
    """Adds R2 to ``plant`` (before ``Finalize``) and returns its model instance.

    Default parameters load ``package://panther_drake/models/biped_r2.urdf``; any other
    parameters load the URDF generated for them.
    """
    default = params is None or params == BipedR2Params()
    return _add(plant, parser, biped_r2.URDF_FILENAME,
                None if default else biped_r2_urdf(params))


def position_indices(plant: MultibodyPlant, instance: ModelInstanceIndex,
                     joint_names: tuple[str, ...]) -> np.ndarray:
    """Indices into the plant's ``q`` of the named 1-DoF joints (all of R1's and R2's
    joints are 1-DoF, so these index ``v`` too): ``q_plant[idx] = q``, with ``q`` in the
    order of ``joint_names`` (e.g. :data:`panther_drake.robots.hopper_r1.JOINT_NAMES`)."""
    return np.array([plant.GetJointByName(n, instance).position_start() for n in joint_names])
