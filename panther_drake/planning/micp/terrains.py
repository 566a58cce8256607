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
    """Fig. 4.5: a start pedestal, a sloped platform (stepping stone) and the 0.66 m goal
    platform.

    The slope falls at 0.375 (20.6 deg) toward the goal with mu = 0.3 < tan(20.6 deg), so
    standing on it statically is impossible (Section 4.3.4), but its forward-tilted normal
    helps a forward push.  The goal platform's top is at 0.66 m (Section 4.3.4, Fig. 4.5);
    the rest is chosen.  The start is a narrow pedestal: on a wide ground the planner finds
    a different two-jump strategy (a preparatory hop on the ground, then one long jump).
    One jump cannot reach the goal; two can.  Which stepping stone the optimum uses depends
    on the discretization: the small test-size program (6 cells) lands on the slope, the
    full one (24 cells, less conservative) jumps onto the platform's near end and hops on.
    """
    return Terrain(
        name="parkour",
        segments=[
            TerrainSegment(-0.05, 0.05, 0.0, 0.0, "pedestal", mu=0.8),  # chosen
            TerrainSegment(0.35, 0.95, 0.525, 0.30, "slope", mu=SLOPE_MU),  # chosen
            TerrainSegment(1.30, 2.40, 0.66, 0.66, "platform", mu=0.8),  # 0.66 m: Sec. 4.3.4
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
