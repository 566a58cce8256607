"""Mixed-integer convex kinodynamic planning for the hopper R1 (Chapter 4, Sections 4.2-4.3).

Modules:

- :mod:`.terrains`: the parkour terrain (Fig. 4.5) and two test terrains (gap, step up).
- :mod:`.cspace`: R1's configuration space (4.4) and its inner triangulation (4.9)-(4.10).
- :mod:`.ellipsoids`: the per-cell minimum-trace bounding ellipsoids (4.16), cached, with a
  sampling check of how conservative they are.
- :mod:`.r1`: the MIQCP (4.19) (big-M, as the thesis) and a convex-hull formulation of the
  cell disjunction; returns a :class:`~panther_drake.planning.plan.JumpPlan`.
- :mod:`.cli`: ``panther plan r1``.
"""
