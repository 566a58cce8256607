"""Mixed-integer convex kinodynamic planning for the hopper R1 (Chapter 4, Sections 4.2-4.3).

Modules:

- :mod:`.cspace`: R1's configuration space (4.4) and its inner triangulation (4.9)-(4.10).
- :mod:`.ellipsoids`: the per-cell minimum-trace bounding ellipsoids (4.16), with a
  sampling check of how conservative they are.
- :mod:`.flight`: the swing foot's path in flight and the free space above a terrain, for
  the flight clearance (which (4.19) lacks) and the jump controller.
- :mod:`.r1`: the MIQCP (4.19) (big-M, as the thesis) and a convex-hull formulation of the
  cell disjunction, with the flight clearance; returns a
  :class:`~panther_drake.planning.plan.JumpPlan`.

The terrains (the parkour of Fig. 4.5, a gap, a step up) are in
:mod:`panther_drake.planning.terrains`; ``panther plan r1`` is :mod:`panther_drake.cli.plan_r1`.
"""
