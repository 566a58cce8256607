"""Jumping planners for the planar robots (Chapters 4-5) and the data they share.

- :mod:`.terrain`: the terrain model (segments (4.7), goal and forbidden regions, the boxes
  a plant holds); :mod:`.terrains`: the named terrains of both planners.
- :mod:`.plan`: :class:`~.plan.JumpPlan`, the planners' common output.
- :mod:`.solvers`: mixed-integer back ends; :mod:`.micp`: the MICP planner of Chapter 4;
  :mod:`.hybrid`: the sampling/optimization planner of Chapter 5.

A pure core (layer 1 of ``docs/ARCHITECTURE.md``): numpy, scipy and pydrake's solvers,
no systems, plants or geometry.  Figures and Meshcat drawing are in
:mod:`panther_drake.viz`, execution on R1's plant in :mod:`panther_drake.sim.r1_execute`.
"""
