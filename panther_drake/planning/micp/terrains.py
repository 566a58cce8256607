"""Terrains of the R1 MICP planner: parkour (Fig. 4.5), a gap and a step up.

All are :class:`~panther_drake.planning.terrain.Terrain` objects in the x-z plane (m).  The
goal regions are boxes of CoM (hip) positions.  ``start`` is the CoM start position: the
robot stands at rest on its foot at ``x = start[0]`` on the first segment.

The thesis gives only "a 0.66 m high goal region" on the right platform and a left platform
whose "surface is sloped, which prohibits taking individual single jumps since the robot
cannot stand statically on the slope" (Section 4.3.4, Fig. 4.5).  Every other dimension
below is chosen (marked) so that, for R1 (0.91 kg, 10 N m, 0.14 m links), one jump cannot
reach the goal within the torque limit but two jumps via the slope can.
"""

from __future__ import annotations

from collections.abc import Callable

from panther_drake.planning.terrain import Region, Terrain, TerrainSegment

#: Friction coefficient of the slope: below its tangent, so R1 cannot stand on it
#: statically (Section 4.3.4).  Chosen.
SLOPE_MU = 0.3


def parkour() -> Terrain:
    """Fig. 4.5: R1 starts at rest on the ground, left of a sloped obstacle (the stepping
    stone); the goal region is on the right obstacle, whose top is 0.66 m high.

    Geometry (Section 4.3.4: "the surface of the left platform is sloped, which prohibits
    taking individual single jumps since the robot cannot stand statically on the slope";
    the goal "on the right obstacle ... cannot be reached with a single jump due to the
    torque limit"; "0.66 m high goal region"; the rest chosen):

    - ``ground``: the floor the robot starts on, x in [-0.30, 0.25] m;
    - ``slope``: the left obstacle's top, x in [0.35, 0.95] m, falling from 0.525 m to
      0.30 m (slope 0.375, 20.6 deg) with mu = 0.3 < tan(20.6 deg), so R1 cannot stand on it
      statically (Section 4.3.4); its near end is 0.10 m past the ground's end;
    - ``platform``: the right obstacle's top at 0.66 m (Section 4.3.4), x in [1.75, 2.40] m,
      beyond a pit between the obstacles (no foothold there);
    - the goal: CoM in x [1.90, 2.15] m, 0.10-0.28 m above the platform.

    Measured at full size (24 cells, hull, 12-gon torque polygons, SCIP): one jump is
    infeasible; the two-jump optimum lands on the slope's upper end and leaves it at once
    (Fig. 4.5).  Two jumps are also possible *without* the slope, by an in-place
    countermovement hop on the ground followed by one 1.8 m leap, so the slope is the
    optimum's choice among equally good plans (objective 0), not a necessity: with the
    default SCIP settings the plan uses the slope, with branching priorities or
    ``hull_footholds`` SCIP returns the ground hop.  Attempts to make the slope necessary by
    geometry alone (platform farther away) made the slope route infeasible too (issue-5
    notes in benchmarks/README.md).
    """
    return Terrain(
        name="parkour",
        segments=[
            TerrainSegment(-0.30, 0.25, 0.0, 0.0, "ground", mu=0.8),  # chosen
            TerrainSegment(0.35, 0.95, 0.525, 0.30, "slope", mu=SLOPE_MU),  # chosen
            TerrainSegment(1.75, 2.40, 0.66, 0.66, "platform", mu=0.8),  # 0.66 m: Sec. 4.3.4
        ],
        goal=Region.box(1.90, 2.15, 0.66 + 0.10, 0.66 + 0.28, "goal"),  # chosen
        start=[0.0, 0.13],  # chosen: crouched at rest, CoM 0.13 m above the foot
    ).validate()


def gap() -> Terrain:
    """A 0.30 m wide gap between two flat grounds (chosen; Section 4.1.2's "leaping over
    gaps")."""
    return Terrain(
        name="gap",
        segments=[
            TerrainSegment(-0.30, 0.20, 0.0, 0.0, "near", mu=0.8),
            TerrainSegment(0.50, 1.20, 0.0, 0.0, "far", mu=0.8),
        ],
        goal=Region.box(0.65, 0.95, 0.10, 0.28, "goal"),
        start=[0.0, 0.18],
    ).validate()


def step_up() -> Terrain:
    """A 0.20 m step up onto a platform (chosen; Section 4.1.2's "jumping on high
    platforms")."""
    return Terrain(
        name="step_up",
        segments=[
            TerrainSegment(-0.30, 0.30, 0.0, 0.0, "ground", mu=0.8),
            TerrainSegment(0.40, 1.00, 0.20, 0.20, "step", mu=0.8),
        ],
        goal=Region.box(0.50, 0.80, 0.30, 0.48, "goal"),
        start=[0.0, 0.18],
    ).validate()


#: Named terrains of ``panther plan r1 --terrain NAME``.
TERRAINS: dict[str, Callable[[], Terrain]] = {
    "parkour": parkour,
    "gap": gap,
    "step_up": step_up,
}


def get_terrain(name: str) -> Terrain:
    """A named terrain, or a YAML file path (loaded with ``load_terrain``).

    Raises:
        ValueError: for an unknown name that is not an existing file.
    """
    if name in TERRAINS:
        return TERRAINS[name]()
    from pathlib import Path

    from panther_drake.planning.terrain import load_terrain

    if Path(name).suffix in (".yaml", ".yml"):
        return load_terrain(name)
    raise ValueError(f"unknown terrain {name!r}; choose one of {', '.join(TERRAINS)} "
                     f"or give a YAML file")
