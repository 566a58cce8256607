"""The terrains of Figs. 5.4-5.5 and the benchmark scenario of Fig. 5.7, rebuilt from the text.

The thesis gives these terrains only as pictures with a scale bar, so the
dimensions below are chosen (m) to reproduce what the text says about each:

- ``flat``         Fig. 5.4(a): flat ground.
- ``stairs_lrr``   Fig. 5.4(b): three stairs, Left-Right-Right: a low step left
                   of the start, two higher steps to its right; the robot can use
                   the left step to gain height and momentum.
- ``gap``          Fig. 5.4(c): a wide gap with a forbidden saw-tooth region in it.
- ``stairs_lrl``   Fig. 5.4(d): three stairs Left-Right-Left with a wide gap after
                   the last one, where intermediate jumps re-direct momentum.
- ``nine_jump``    Fig. 5.5: a long course of steps and gaps (about nine jumps).
- ``experiment``   Fig. 5.1: a 0.4 m platform left of the start, the goal on a 0.9 m
                   platform to the right (three jumps in the thesis).
- :func:`benchmark_terrain` Fig. 5.7(a): platforms of height h and 2h separated by a
  gap of width w.

The terrains are piecewise constant (Section 5.4.2: "the terrains are assumed
to be represented by piecewise constant functions"), the goal (yellow box in
the figures) is a region of CoM positions, the start a CoM position.
"""

from __future__ import annotations

from panther_drake.planning.terrain import Region, Terrain, TerrainSegment

__all__ = ["TERRAINS", "benchmark_terrain", "make_terrain"]

#: CoM height above the foothold used for starts and goals (m), as
#: :attr:`StanceTOConfig.h_nominal`.
H0 = 0.18


def _flat_segment(x_lo, x_hi, z, name) -> TerrainSegment:
    return TerrainSegment(x_lo, x_hi, z, z, name)


def _goal(x_lo, x_hi, z) -> Region:
    return Region.box(x_lo, x_hi, z, z + 0.45, "goal")


def flat() -> Terrain:
    return Terrain("flat", [_flat_segment(-0.5, 3.0, 0.0, "ground")],
                   goal=_goal(2.1, 2.8, 0.0), start=[0.0, H0]).validate()


def stairs_lrr() -> Terrain:
    segs = [_flat_segment(-1.0, -0.35, 0.25, "left_step"),
            _flat_segment(-0.35, 0.45, 0.0, "ground"),
            _flat_segment(0.45, 1.05, 0.3, "step_1"),
            _flat_segment(1.05, 1.8, 0.55, "step_2")]
    return Terrain("stairs_lrr", segs, goal=_goal(1.3, 1.8, 0.55), start=[0.1, H0]).validate()


def gap() -> Terrain:
    segs = [_flat_segment(-0.5, 0.7, 0.0, "near"), _flat_segment(1.5, 2.6, 0.0, "far")]
    teeth = [Region([[x, -0.3], [x + 0.15, -0.3], [x + 0.075, 0.05]], f"tooth_{i}")
             for i, x in enumerate((0.75, 0.9, 1.05, 1.2, 1.35))]
    return Terrain("gap", segs, goal=_goal(2.0, 2.6, 0.0), start=[0.0, H0],
                   forbidden=teeth).validate()


def stairs_lrl() -> Terrain:
    segs = [_flat_segment(-1.0, -0.45, 0.25, "left_step"),
            _flat_segment(-0.45, 0.45, 0.0, "ground"),
            _flat_segment(0.45, 0.95, 0.3, "right_step"),
            _flat_segment(1.75, 2.6, 0.3, "far")]
    return Terrain("stairs_lrl", segs, goal=_goal(2.0, 2.6, 0.3), start=[0.0, H0]).validate()


def nine_jump() -> Terrain:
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
    """Fig. 5.7(a): ground, a platform of height ``h``, a gap ``w``, a platform ``2h`` (goal).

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


#: The five terrains of Figs. 5.4-5.5 (benchmarked); :func:`experiment` is Fig. 5.1's.
TERRAINS = {"flat": flat, "stairs_lrr": stairs_lrr, "gap": gap, "stairs_lrl": stairs_lrl,
            "nine_jump": nine_jump}


def make_terrain(name: str) -> Terrain:
    """One of :data:`TERRAINS` by name, or ``benchmark:h=0.5,w=0.4``."""
    if name in TERRAINS:
        return TERRAINS[name]()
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
    raise ValueError(f"unknown terrain {name!r}; choose one of {', '.join(TERRAINS)}, "
                     "experiment or benchmark:h=H,w=W")
