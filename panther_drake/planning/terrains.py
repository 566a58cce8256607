"""The named terrains of both planners, by name.

Every terrain is a :class:`~panther_drake.planning.terrain.Terrain` in the world x-z plane
(x forward, z up, m); goal regions are boxes of CoM positions, ``start`` the CoM start
position (the robot stands at rest on its foot at ``x = start[0]`` on the segment below).
The thesis gives its terrains as pictures or a few numbers; every dimension it does not
give is chosen (said so below) to reproduce what its text says about the terrain.

- :data:`MICP_TERRAINS`, ``panther plan r1 --terrain NAME`` (Chapter 4, R1 of 0.91 kg):
  ``parkour`` (Fig. 4.5), ``gap`` (a 0.30 m gap) and ``step_up`` (a 0.20 m step);
  :func:`micp_terrain` looks them up.
- :data:`HYBRID_TERRAINS`, ``panther plan hybrid --terrain NAME`` (Chapter 5, R1 of 1.1 kg):
  the five terrains of Figs. 5.4-5.5, ``flat``, ``stairs_lrr``, ``gap`` (a wide gap with a
  forbidden saw-tooth), ``stairs_lrl``, ``nine_jump``; besides them :func:`experiment`
  (Fig. 5.1) and :func:`benchmark_terrain` (Fig. 5.7(a)); :func:`hybrid_terrain` looks
  them up.  They are piecewise constant (Section 5.4.2: "the terrains are assumed to be
  represented by piecewise constant functions").

The keys of both registries are :data:`panther_drake.catalog.MICP_TERRAINS` and
:data:`~panther_drake.catalog.HYBRID_TERRAINS` (the command line checks names against the
catalog without importing this module).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from panther_drake.planning.terrain import Region, Terrain, TerrainSegment, load_terrain

__all__ = [
    "HYBRID_TERRAINS",
    "MICP_TERRAINS",
    "R2_TERRAINS",
    "benchmark_terrain",
    "experiment",
    "hybrid_terrain",
    "micp_terrain",
    "mirrored",
    "r2_terrain",
]


# --- Chapter 4: the MICP planner ------------------------------------------------------------
#: Friction coefficient of the parkour's slope: below its tangent, so R1 cannot stand on it
#: statically (Section 4.3.4).  Chosen.
SLOPE_MU = 0.3


def parkour() -> Terrain:
    """Fig. 4.5: R1 starts at rest on the ground, left of a sloped obstacle (the stepping
    stone); the goal region is on the right obstacle, whose top is 0.66 m high.

    The thesis gives "a 0.66 m high goal region" on the right platform, a left platform
    whose "surface is sloped, which prohibits taking individual single jumps since the
    robot cannot stand statically on the slope", and a goal that "cannot be reached with a
    single jump due to the torque limit" (Section 4.3.4).  The rest is chosen so that, for
    R1 (Chapter 4's 0.91 kg, 10 N m, 0.14 m links), one jump cannot reach the goal within
    the torque limit but two jumps via the slope can:

    - ``ground``: the floor the robot starts on, x in [-0.30, 0.25] m;
    - ``slope``: the left obstacle's top, x in [0.35, 0.95] m, falling from 0.525 m to
      0.30 m (slope 0.375, 20.6 deg) with mu = 0.3 < tan(20.6 deg), so R1 cannot stand on it
      statically; its near end is 0.10 m past the ground's end;
    - ``platform``: the right obstacle's top at 0.66 m (Section 4.3.4), x in [1.75, 2.40] m,
      beyond a pit between the obstacles (no foothold there);
    - the goal: CoM in x [1.90, 2.15] m, 0.10-0.28 m above the platform.

    Whether the slope is necessary or only the optimum's choice, and which other
    geometries were tried, is in ``benchmarks/README.md`` (``micp``).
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


def short_gap() -> Terrain:
    """A 0.30 m wide gap between two flat grounds (chosen; Section 4.1.2's "leaping over
    gaps"), ``gap`` of ``panther plan r1``."""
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


# --- Chapter 4: the R2 planner -----------------------------------------------------------
#: The platform of the jumps of Section 4.4.5: "a 0.2 m high platform (80% of robot
#: height)".
R2_PLATFORM_HEIGHT = 0.2
#: R2's start: CoM height above the ground at rest in double stance (m).  Chosen.
R2_START_HEIGHT = 0.17


def r2_platform_forward() -> Terrain:
    """Section 4.4.5, Fig. 4.9: R2 jumps forward and up onto a 0.2 m platform.

    Chosen: R2 starts at rest at x = 0 (feet at +-0.15 m, Table 2.1's body length); the
    platform's wall is 0.10 m ahead of the front foot (x = 0.25 m), room for the front foot
    to tuck after lift-off without touching it; the goal is the CoM 0.13-0.22 m above the
    platform, x 0.45-0.70 m (the back foot at least 0.05 m past the wall)."""
    h = R2_PLATFORM_HEIGHT
    return Terrain(
        name="platform-forward",
        segments=[TerrainSegment(-0.60, 0.25, 0.0, 0.0, "ground", mu=0.8),
                  TerrainSegment(0.25, 1.05, h, h, "platform", mu=0.8)],
        goal=Region.box(0.45, 0.70, h + 0.13, h + 0.22, "goal"),
        start=[0.0, R2_START_HEIGHT],
    ).validate()


def r2_platform_backward() -> Terrain:
    """Section 4.4.5, Fig. 4.10: R2 jumps backward onto the 0.2 m platform: the forward
    jump's terrain mirrored about x = 0 (the robot still faces +x)."""
    return mirrored(r2_platform_forward(), "platform-backward")


def r2_parkour() -> Terrain:
    """Section 4.4.5, Fig. 4.11: "the robot cannot reach the goal region on the high
    platform with a single jump due to actuator limitations"; the MICP "exploits the left
    platform as a stepping stone towards the goal region by making two consecutive jumps".

    The thesis gives the terrain as a picture; the dimensions are chosen (a stepping stone
    half as high as the goal's platform). Measured for this R2 (2.56 kg, Table 2.1's limbs
    and torque limit; ``benchmarks/README.md``, ``micp`` R2): one jump from the ground to
    the goal is proven infeasible (SCIP, 3.6 s CPU); whether two via the left platform are
    feasible is not settled: SCIP finds no incumbent in 600 s CPU, two jumps in double
    stance only are proven infeasible, and the second jump alone (foothold to foothold at
    least 0.50 m and 0.20 m up; the forward platform jump needs 0.45 m) is infeasible or
    undecided from the states tried. With the gap closed (a step at x = 0.75 m, the goal
    x 0.95-1.20 m) SCIP finds a two-jump plan in double stance (not one with single
    stances), but R2's controller does not execute it: kept as below until a terrain is
    both planned and executed. The dimensions:

    - ``ground``: x in [-0.60, 0.25] m, R2 starts at rest at x = 0;
    - ``left_platform``: the stepping stone, 0.20 m high, x in [0.25, 0.85] m;
    - ``high_platform``: 0.40 m high, x in [0.95, 1.75] m, beyond a 0.10 m gap; the goal is
      the CoM 0.13-0.22 m above it, x 1.15-1.40 m.
    """
    return Terrain(
        name="parkour",
        segments=[TerrainSegment(-0.60, 0.25, 0.0, 0.0, "ground", mu=0.8),
                  TerrainSegment(0.25, 0.85, 0.20, 0.20, "left_platform", mu=0.8),
                  TerrainSegment(0.95, 1.75, 0.40, 0.40, "high_platform", mu=0.8)],
        goal=Region.box(1.15, 1.40, 0.40 + 0.13, 0.40 + 0.22, "goal"),
        start=[0.0, R2_START_HEIGHT],
    ).validate()


# --- Chapter 5: the hybrid planner ----------------------------------------------------------
#: CoM height above the foothold used for starts and goals (m), as
#: ``StanceTOConfig.h_nominal`` of the hybrid planner.
H0 = 0.18


def _flat_segment(x_lo, x_hi, z, name) -> TerrainSegment:
    return TerrainSegment(x_lo, x_hi, z, z, name)


def _goal(x_lo, x_hi, z) -> Region:
    """The goal (yellow box in Figs. 5.4-5.5): CoM up to 0.45 m above a platform at ``z``."""
    return Region.box(x_lo, x_hi, z, z + 0.45, "goal")


def flat() -> Terrain:
    """Fig. 5.4(a): flat ground."""
    return Terrain("flat", [_flat_segment(-0.5, 3.0, 0.0, "ground")],
                   goal=_goal(2.1, 2.8, 0.0), start=[0.0, H0]).validate()


def stairs_lrr() -> Terrain:
    """Fig. 5.4(b): three stairs, Left-Right-Right: a low step left of the start, two
    higher steps to its right; the robot can use the left step to gain height and
    momentum."""
    segs = [_flat_segment(-1.0, -0.35, 0.25, "left_step"),
            _flat_segment(-0.35, 0.45, 0.0, "ground"),
            _flat_segment(0.45, 1.05, 0.3, "step_1"),
            _flat_segment(1.05, 1.8, 0.55, "step_2")]
    return Terrain("stairs_lrr", segs, goal=_goal(1.3, 1.8, 0.55), start=[0.1, H0]).validate()


def sawtooth_gap() -> Terrain:
    """Fig. 5.4(c): a wide (0.8 m) gap with a forbidden saw-tooth region in it, ``gap`` of
    ``panther plan hybrid``."""
    segs = [_flat_segment(-0.5, 0.7, 0.0, "near"), _flat_segment(1.5, 2.6, 0.0, "far")]
    teeth = [Region([[x, -0.3], [x + 0.15, -0.3], [x + 0.075, 0.05]], f"tooth_{i}")
             for i, x in enumerate((0.75, 0.9, 1.05, 1.2, 1.35))]
    return Terrain("gap", segs, goal=_goal(2.0, 2.6, 0.0), start=[0.0, H0],
                   forbidden=teeth).validate()


def stairs_lrl() -> Terrain:
    """Fig. 5.4(d): three stairs Left-Right-Left with a wide gap after the last one, where
    intermediate jumps re-direct momentum."""
    segs = [_flat_segment(-1.0, -0.45, 0.25, "left_step"),
            _flat_segment(-0.45, 0.45, 0.0, "ground"),
            _flat_segment(0.45, 0.95, 0.3, "right_step"),
            _flat_segment(1.75, 2.6, 0.3, "far")]
    return Terrain("stairs_lrl", segs, goal=_goal(2.0, 2.6, 0.3), start=[0.0, H0]).validate()


def nine_jump() -> Terrain:
    """Fig. 5.5: a long course of steps and gaps (about nine jumps)."""
    segs = [_flat_segment(-0.4, 0.5, 0.0, "s1"),
            _flat_segment(0.5, 1.0, 0.25, "s2"),
            _flat_segment(1.0, 1.5, 0.5, "s3"),
            _flat_segment(2.0, 2.5, 0.4, "s4"),
            _flat_segment(2.5, 3.0, 0.65, "s5"),
            _flat_segment(3.0, 3.5, 0.35, "s6"),
            _flat_segment(4.1, 4.6, 0.35, "s7"),
            _flat_segment(4.6, 5.2, 0.1, "s8"),
            _flat_segment(5.2, 6.0, 0.35, "s9")]
    return Terrain("nine_jump", segs, goal=_goal(5.5, 6.0, 0.35), start=[0.0, H0]).validate()


def benchmark_terrain(h: float = 0.5, w: float = 0.4, mirror: bool = True) -> Terrain:
    """Fig. 5.7(a): ground, a platform of height ``h``, a gap ``w``, a platform ``2h`` (goal),
    in m.

    ``mirror`` (default) lays the scene out toward -x, the leg's strong jumping direction
    (see :func:`experiment`)."""
    if not (h > 0 and w >= 0):
        raise ValueError(f"benchmark terrain needs h > 0 and w >= 0, got h={h}, w={w}")
    segs = [_flat_segment(-0.5, 0.4, 0.0, "ground"),
            _flat_segment(0.4, 0.9, h, "platform_h")]
    if w > 0:
        segs.append(_flat_segment(0.9 + w, 1.6 + w, 2 * h, "platform_2h"))
    else:
        segs.append(_flat_segment(0.9, 1.6, 2 * h, "platform_2h"))
    t = Terrain(f"benchmark_h{h:g}_w{w:g}", segs, goal=_goal(1.0 + w, 1.6 + w, 2 * h),
                start=[0.0, H0]).validate()
    return mirrored(t, t.name) if mirror else t


def mirrored(terrain: Terrain, name: str | None = None) -> Terrain:
    """The terrain reflected about x = 0 (segments, goal, forbidden regions, start)."""
    segs = [TerrainSegment(-s.x_hi, -s.x_lo, s.z_hi, s.z_lo, s.name, s.mu)
            for s in reversed(terrain.segments)]

    def flip(r: Region | None) -> Region | None:
        return None if r is None else Region([[-x, z] for x, z in r.vertices], r.name)

    start = None if terrain.start is None else [-terrain.start[0], terrain.start[1]]
    return Terrain(name or f"{terrain.name}_mirrored", segs, goal=flip(terrain.goal),
                   start=start, forbidden=[flip(r) for r in terrain.forbidden]).validate()


def experiment() -> Terrain:
    """Fig. 5.1 / Section 5.4.5: the goal on a 0.9 m platform, reachable via a 0.4 m
    platform on the other side of the start (the robot re-directs its momentum there).

    The thesis has the 0.4 m platform on the left and the 0.9 m one on the right; here
    the scene is mirrored so that the decisive climb is a jump toward -x, the direction
    in which the knee-backward leg is strongest (the asymmetry of Fig. 5.3, Section
    5.2.2): with Table 2.1's joint speed limit the model climbs 0.5 m only that way.
    """
    segs = [_flat_segment(-0.9, -0.3, 0.4, "platform_0.4"),
            _flat_segment(-0.3, 0.35, 0.0, "ground"),
            _flat_segment(0.35, 1.1, 0.9, "platform_0.9")]
    thesis = Terrain("experiment", segs, goal=_goal(0.5, 1.1, 0.9), start=[0.05, H0])
    return mirrored(thesis, "experiment")


# --- the registries -------------------------------------------------------------------------
#: ``panther plan r1 --terrain NAME``: name -> builder.
MICP_TERRAINS: dict[str, Callable[[], Terrain]] = {
    "parkour": parkour,
    "gap": short_gap,
    "step_up": step_up,
}

#: ``panther plan r2 --terrain NAME`` (Section 4.4.5).
R2_TERRAINS: dict[str, Callable[[], Terrain]] = {
    "platform-forward": r2_platform_forward,
    "platform-backward": r2_platform_backward,
    "parkour": r2_parkour,
}

#: ``panther plan hybrid --terrain NAME``: the five terrains of Figs. 5.4-5.5 (benchmarked,
#: Fig. 5.6); :func:`experiment` (Fig. 5.1) and :func:`benchmark_terrain` are not in it.
HYBRID_TERRAINS: dict[str, Callable[[], Terrain]] = {
    "flat": flat,
    "stairs_lrr": stairs_lrr,
    "gap": sawtooth_gap,
    "stairs_lrl": stairs_lrl,
    "nine_jump": nine_jump,
}


def _is_yaml(name: str) -> bool:
    return Path(name).suffix in (".yaml", ".yml")


def micp_terrain(name: str) -> Terrain:
    """A terrain of the MICP planner: a name of :data:`MICP_TERRAINS`, or a YAML file
    (loaded with :func:`~panther_drake.planning.terrain.load_terrain`).

    Raises:
        ValueError: for an unknown name that is not a YAML file (``TerrainError``, a
            ValueError, for a missing or malformed file).
    """
    if name in MICP_TERRAINS:
        return MICP_TERRAINS[name]()
    if _is_yaml(name):
        return load_terrain(name)
    raise ValueError(f"unknown terrain {name!r}; choose one of {', '.join(MICP_TERRAINS)} "
                     f"or give a YAML file")


def r2_terrain(name: str) -> Terrain:
    """A terrain of the R2 planner: a name of :data:`R2_TERRAINS` or a YAML file.

    Raises:
        ValueError: for an unknown name that is not a YAML file (``TerrainError`` for a
            missing or malformed file).
    """
    if name in R2_TERRAINS:
        return R2_TERRAINS[name]()
    if _is_yaml(name):
        return load_terrain(name)
    raise ValueError(f"unknown terrain {name!r}; choose one of {', '.join(R2_TERRAINS)} "
                     f"or give a YAML file")


def hybrid_terrain(name: str) -> Terrain:
    """A terrain of the hybrid planner: a name of :data:`HYBRID_TERRAINS`, ``experiment``
    (Fig. 5.1), ``benchmark:h=H,w=W`` (Fig. 5.7(a), m; either may be left out: h = 0.5,
    w = 0.4), or a YAML file.

    Raises:
        ValueError: for an unknown name or benchmark parameter (``TerrainError`` for a
            missing or malformed file).
    """
    if _is_yaml(name):
        return load_terrain(name)
    if name in HYBRID_TERRAINS:
        return HYBRID_TERRAINS[name]()
    if name == "experiment":
        return experiment()
    if name.startswith("benchmark"):
        values = {"h": 0.5, "w": 0.4}
        _, _, rest = name.partition(":")
        for item in filter(None, rest.split(",")):
            key, _, val = item.partition("=")
            if key not in values:
                raise ValueError(f"benchmark terrain takes h and w, got {key!r}")
            values[key] = float(val)
        return benchmark_terrain(**values)
    raise ValueError(f"unknown terrain {name!r}; choose one of {', '.join(HYBRID_TERRAINS)}, "
                     "experiment, benchmark:h=H,w=W or a YAML file")
