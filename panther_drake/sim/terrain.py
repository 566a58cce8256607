"""Ground and static terrain (boxes, platforms, slopes) for a MultibodyPlant."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, HalfSpace, ProximityProperties
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant

from panther_drake.sim.scenario import TerrainBox

#: Terrain is stiff next to the feet (combined in series with the foot's stiffness).
TERRAIN_STIFFNESS = 1e7  # N/m, chosen
TERRAIN_RELAXATION_TIME = 0.01  # s, chosen (SAP dissipation)
TERRAIN_COLOR = np.array([0.55, 0.6, 0.55, 1.0])


def _properties(mu: float) -> ProximityProperties:
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    props.AddProperty("material", "point_contact_stiffness", TERRAIN_STIFFNESS)
    props.AddProperty("material", "relaxation_time", TERRAIN_RELAXATION_TIME)
    props.AddProperty("material", "hunt_crossley_dissipation", 5.0)
    return props


def add_ground(plant: MultibodyPlant, mu: float = 0.8) -> None:
    """Adds the flat ground z = 0 (collision half-space and a large visual box)."""
    world = plant.world_body()
    plant.RegisterCollisionGeometry(world, RigidTransform(), HalfSpace(), "ground",
                                    _properties(mu))
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.005]), Box(10.0, 10.0, 0.01),
                                 "ground_visual", np.array([0.8, 0.8, 0.78, 1.0]))


def add_terrain_boxes(plant: MultibodyPlant, boxes: list[TerrainBox]) -> None:
    """Welds each :class:`TerrainBox` to the world as collision and visual geometry."""
    world = plant.world_body()
    for i, box in enumerate(boxes):
        X_WB = RigidTransform(RollPitchYaw(box.rpy), box.position)
        shape = Box(*box.size)
        name = f"terrain_{i}_{box.name}"
        plant.RegisterCollisionGeometry(world, X_WB, shape, name, _properties(box.mu))
        plant.RegisterVisualGeometry(world, X_WB, shape, f"{name}_visual", TERRAIN_COLOR)
