"""Hybrid sampling/optimization planner for jumping (thesis Chapter 5).

- :mod:`.stance_to`: TO^1 (5.1) and TO^2 (5.3)-(5.4), Drake MathematicalProgram + SNOPT/IPOPT.
- :mod:`.reachability`: velocity reachability map R(v_in), R^-1(v_out) (Section 5.2.2),
  built through :mod:`panther_drake.parallel`; a default map ships in ``panther_drake/data``.
- :mod:`.rrt`: kinodynamic RRT, STEER (Algorithms 1-2); :mod:`.shortcut`: Algorithm 3, (5.2).
- :mod:`.planner`: the full loop, :func:`plan_hybrid`, :func:`verify_plan`.
- :mod:`.quasi_static`: the baseline of Section 5.4.3.

The terrains of Figs. 5.4-5.5, Fig. 5.1 and Fig. 5.7(a) are in
:mod:`panther_drake.planning.terrains`.  Example::

    from panther_drake.planning.hybrid import plan_hybrid
    from panther_drake.planning.terrains import hybrid_terrain
    result = plan_hybrid(hybrid_terrain("stairs_lrl"), seed=0)
    result.plan            # a JumpPlan: stances with GRF Bezier coefficients
"""

from panther_drake.planning.hybrid.planner import (
    HybridConfig,
    HybridResult,
    plan_hybrid,
    verify_plan,
)
from panther_drake.planning.hybrid.reachability import ReachabilityMap, load_default_map

__all__ = [
    "HybridConfig",
    "HybridResult",
    "ReachabilityMap",
    "load_default_map",
    "plan_hybrid",
    "verify_plan",
]
