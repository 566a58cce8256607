"""Ground and static terrain (boxes, platforms, slopes) for a MultibodyPlant."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, ProximityProperties
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant

from panther_drake.planning.terrain import TerrainBox

#: Terrain is stiff next to the feet (combined in series with the foot's stiffness).
TERRAIN_STIFFNESS = 1e7  # N/m, chosen
TERRAIN_RELAXATION_TIME = 0.01  # s, chosen (SAP dissipation)
GROUND_SIZE = 40.0  # m
GROUND_THICKNESS = 1.0  # m
GROUND_VISUAL_SIZE = 6.0  # m
TERRAIN_COLOR = np.array([0.55, 0.6, 0.55, 1.0])


def terrain_properties(mu: float) -> ProximityProperties:
    """Proximity properties of the ground and terrain: compliant point contact with
    Coulomb friction ``mu`` (static = dynamic)."""
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    props.AddProperty("material", "point_contact_stiffness", TERRAIN_STIFFNESS)
    props.AddProperty("material", "relaxation_time", TERRAIN_RELAXATION_TIME)
    props.AddProperty("material", "hunt_crossley_dissipation", 5.0)
    return props


def add_ground(plant: MultibodyPlant, mu: float = 0.8) -> None:
    """Adds the flat ground z = 0 (collision half-space and a large visual box)."""
    # A thick box rather than a HalfSpace: same point contact, and Drake warns
    # that half spaces are unsupported for deformable contact.
    world = plant.world_body()
    X_WG = RigidTransform([0.0, 0.0, -GROUND_THICKNESS / 2])
    shape = Box(GROUND_SIZE, GROUND_SIZE, GROUND_THICKNESS)
    plant.RegisterCollisionGeometry(world, X_WG, shape, "ground", terrain_properties(mu))
    # The visual top sits 1 mm low so that it does not z-fight Meshcat's grid.
    plant.RegisterVisualGeometry(
        world, RigidTransform([0.0, 0.0, -0.001 - GROUND_THICKNESS / 2]),
        Box(GROUND_VISUAL_SIZE, GROUND_VISUAL_SIZE, GROUND_THICKNESS), "ground_visual",
        np.array([0.8, 0.8, 0.78, 1.0]))


def add_terrain_boxes(plant: MultibodyPlant, boxes: list[TerrainBox]) -> None:
    """Welds each :class:`TerrainBox` to the world as collision and visual geometry."""
    world = plant.world_body()
    for i, box in enumerate(boxes):
        X_WB = RigidTransform(RollPitchYaw(box.rpy), box.position)
        shape = Box(*box.size)
        name = f"terrain_{i}_{box.name}"
        plant.RegisterCollisionGeometry(world, X_WB, shape, name, terrain_properties(box.mu))
        plant.RegisterVisualGeometry(world, X_WB, shape, f"{name}_visual", TERRAIN_COLOR)
