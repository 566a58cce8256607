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
GROUND_SIZE = 40.0  # m, the smallest collision ground
GROUND_THICKNESS = 1.0  # m
GROUND_VISUAL_SIZE = 6.0  # m, the smallest drawn ground
#: What the drawn ground adds around the farthest point the base can reach (m): the legs,
#: the feet's stride and a margin for speeds above the command.
GROUND_MARGIN = 1.5  # m, chosen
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


def ground_size(reach: float = 0.0) -> float:
    """The side (m) of the square ground, centred on the origin, drawn under a robot whose
    base stays within ``reach`` (m) of the origin: ``2 (reach + GROUND_MARGIN)``, at least
    :data:`GROUND_VISUAL_SIZE`."""
    reach = float(reach)
    if not np.isfinite(reach) or reach < 0:
        raise ValueError(f"reach must be a finite distance >= 0, got {reach}")
    return max(GROUND_VISUAL_SIZE, 2.0 * (reach + GROUND_MARGIN))


def add_ground(plant: MultibodyPlant, mu: float = 0.8, reach: float = 0.0) -> None:
    """Adds the flat ground z = 0: a collision box and a visual box (``ground_visual``)
    of side :func:`ground_size` (``reach``: how far from the origin the base can go, m);
    the collision box is at least :data:`GROUND_SIZE`."""
    # A thick box rather than a HalfSpace: same point contact, and Drake warns
    # that half spaces are unsupported for deformable contact.
    world = plant.world_body()
    visual = ground_size(reach)
    side = max(GROUND_SIZE, visual)
    X_WG = RigidTransform([0.0, 0.0, -GROUND_THICKNESS / 2])
    shape = Box(side, side, GROUND_THICKNESS)
    plant.RegisterCollisionGeometry(world, X_WG, shape, "ground", terrain_properties(mu))
    # The visual top sits 1 mm low so that it does not z-fight Meshcat's grid.
    plant.RegisterVisualGeometry(
        world, RigidTransform([0.0, 0.0, -0.001 - GROUND_THICKNESS / 2]),
        Box(visual, visual, GROUND_THICKNESS), "ground_visual",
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
