"""Fix-and-solve incumbents for R1's MICP (4.19): fix the discrete choices, solve the rest.

R1's branch and bound spends its time in the binaries: foothold segments ``B^fp``, the
aerial-time grid ``B^mc`` and the cells ``B^cs`` of every node.  A guess of them leaves a
small program (only the flight clearance's column binaries free, :mod:`.flight`):

- *from a plan* (:func:`choices_from_plan`): any :class:`~panther_drake.planning.plan.JumpPlan`
  with ``n_jumps + 1`` stances, e.g. the hybrid planner's (Chapter 5): each foothold's
  segment, each flight's aerial time rounded to the grid (:func:`~.r1.air_times`), and the
  cell of the local configuration ``q - p_fp`` at the program's node fractions of each
  stance (the plan's stance durations may differ from the program's fixed ones: the nodes
  are taken at the same fractions ``i / (N_t - 1)``);
- *from the program's structure*: the segments in x order between the start's and the
  goal's (:func:`segment_sequence`) fixed, and the aerial times and cells of either the
  program with the cells' binaries relaxed (relax-and-fix, SCIP,
  :func:`choices_from_relaxed_cells`) or its LP relaxation
  (:func:`choices_from_relaxation`; weak: on the parkour its aerial times, 0.2 and 0.4 s,
  are far from the optimum's 0.65 and 0.60 s, benchmarks/README.md ``micp``).

:func:`find_incumbent` then solves stages, most fixed first (``cells``: segments, aerial
times and cells fixed; ``air``: segments and aerial times; ``segments``), each a smaller
MIP with a short CPU limit (``neighbours``, between ``cells`` and ``air``: each node in
its guessed cell or one sharing an edge with it); the first solution is a full assignment
of the program's variables, feasible for the unfixed program (fixing adds bounds only).
It is handed to SCIP as a starting solution
(:class:`~panther_drake.planning.solvers.ScipOptions` ``start``;
:attr:`~.r1.R1PlanConfig.incumbent` in :func:`~.r1.plan_r1`).

All functions are pure in (program, guess): the program is cloned, never changed.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from panther_drake.planning import solvers
from panther_drake.planning.micp import mip_tools
from panther_drake.planning.plan import JumpPlan

#: Stages of :func:`find_incumbent`, most fixed first.
STAGES = ("cells", "neighbours", "air", "segments")


@dataclass
class Choices:
    """A guess of R1's discrete choices: the segment index of every foothold after the
    first, the aerial-time grid index of every flight, the cell index (into
    ``rp.ellipsoids.cells``) of every node of every stance (arrays of length ``N_t``)."""

    segments: list[int]
    air: list[int]
    cells: list[np.ndarray]
    source: str = ""

    def report(self, rp) -> dict:
        from panther_drake.planning.micp.r1 import air_times

        taus = air_times(rp.config)
        return {"source": self.source,
                "segments": [rp.terrain.segments[k].name for k in self.segments],
                "t_air_s": [float(taus[k]) for k in self.air],
                "cells": [np.asarray(c).tolist() for c in self.cells]}


@dataclass
class IncumbentResult(mip_tools.Incumbent):
    """What :func:`find_incumbent` returns (:class:`~.mip_tools.Incumbent`), with the
    guess (:meth:`Choices.report`)."""

    choices: dict = field(default_factory=dict)

    def report(self) -> dict:
        return {**super().report(), "choices": self.choices}


def segment_sequence(terrain, n_jumps: int) -> list[int]:
    """The foothold segment (index) of every stance after the first
    (:func:`~.mip_tools.segment_sequence`)."""
    return mip_tools.segment_sequence(terrain, n_jumps)


def _nearest_cell(ell, q: np.ndarray) -> int:
    """The cell containing ``q`` (local configuration, m), else the one it violates least."""
    viol = [float(np.max(c.A @ q - c.b)) for c in ell.cells]
    return int(np.argmin(viol))


def choices_from_plan(rp, plan: JumpPlan) -> Choices:
    """The discrete choices of ``plan`` in the program ``rp`` (:class:`~.r1.R1Program`).

    Raises:
        ValueError: a plan with another number of stances, or a foothold over no segment.
    """
    from panther_drake.planning.micp.r1 import air_times

    cfg = rp.config
    if len(plan.stances) != cfg.n_jumps + 1:
        raise ValueError(f"the plan has {len(plan.stances)} stances, the program "
                         f"{cfg.n_jumps + 1}")
    taus = air_times(cfg)
    segs, air, cells = [], [], []
    s_nodes = np.linspace(0.0, 1.0, cfg.n_nodes)
    for j, s in enumerate(plan.stances):
        if j > 0:
            k = rp.terrain.segment_index(float(s.foot[0]))
            if k is None:
                raise ValueError(f"stance {j}: foothold x = {s.foot[0]:.3f} m over no segment")
            segs.append(int(k))
            prev = plan.stances[j - 1]
            t_air = s.t_touchdown - (prev.t_touchdown + prev.duration)
            air.append(int(np.argmin(np.abs(taus - t_air))))
        com, _ = s.state(s_nodes * s.duration, plan.mass)
        cells.append(np.array([_nearest_cell(rp.ellipsoids, q - s.foot) for q in com]))
    return Choices(segs, air, cells, "plan")


def _fixes(rp, ch: Choices, stage: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(variables, values) pairs that fix the choices of ``stage``."""
    out = [(b, np.eye(len(b))[k]) for b, k in zip(rp.b_fp, ch.segments, strict=True)]
    if stage in ("cells", "air"):
        out += [(b, np.eye(len(b))[k]) for b, k in zip(rp.b_mc, ch.air, strict=True)]
    if stage in ("cells", "neighbours"):
        n_cells = len(rp.ellipsoids.cells)
        nb = neighbours(rp.ellipsoids) if stage == "neighbours" else None
        for b, c in zip(rp.b_cs, ch.cells, strict=True):
            for i, k in enumerate(np.asarray(c)):
                if nb is None:
                    out.append((b[i], np.eye(n_cells)[k]))
                else:
                    off = [m for m in range(n_cells) if m not in nb[int(k)]]
                    out.append((b[i, off], np.zeros(len(off))))
    return out


def neighbours(ell) -> list[set[int]]:
    """Per cell, the cells sharing an edge (two vertices) with it, itself included."""
    keys = [{tuple(np.round(v, 9)) for v in c.vertices} for c in ell.cells]
    return [{m for m, km in enumerate(keys) if len(k & km) >= 2} for k in keys]


def choices_from_relaxation(rp, segments: list[int] | None = None) -> Choices | None:
    """The guess from the program's structure: ``segments`` (default
    :func:`segment_sequence`) fixed, the aerial times and cells of the LP relaxation's
    solution (HiGHS; quadratic costs dropped, so this needs ``torque_polygon``); the
    largest relaxed binary per flight and per node.  None if the relaxation is infeasible.
    """
    from scipy.optimize import milp

    segments = segments if segments is not None else segment_sequence(rp.terrain,
                                                                       rp.config.n_jumps)
    ch = Choices(list(segments), [], [], "relaxation")
    prog = mip_tools.fix_variables(rp.prog, _fixes(rp, ch, "segments"))
    for c in list(prog.quadratic_costs()):
        prog.RemoveCost(c)
    m = solvers.to_milp(prog)
    res = milp(m["c"], integrality=np.zeros_like(m["integrality"]), bounds=m["bounds"],
               constraints=m["constraints"])
    if res.x is None:
        return None
    from panther_drake.planning.micp.r1 import _to_plan

    # The relaxed path: its aerial times (relaxed T = sum_k tau_k lam_k) round to the grid,
    # its nodes' configurations give the cells.
    get = mip_tools.solution_getter(prog, np.asarray(res.x))
    guess = choices_from_plan(rp, _to_plan(rp, get))
    return Choices(list(segments), guess.air, guess.cells, "relaxation")


def choices_from_relaxed_cells(rp, segments: list[int] | None = None,
                               time_limit: float = 30.0) -> Choices | None:
    """Relax-and-fix: ``segments`` (default :func:`segment_sequence`) fixed, SCIP on the
    program with the cells' binaries relaxed to [0, 1] (the aerial-time grid and the flight
    clearance stay binary, so the flights are exactly ballistic and clear the terrain),
    ``time_limit`` CPU s; its aerial times and its nodes' cells (containing the
    configuration, else the nearest).  None without a solution."""
    from panther_drake.planning.micp.r1 import _to_plan

    segments = segments if segments is not None else segment_sequence(rp.terrain,
                                                                       rp.config.n_jumps)
    prog = mip_tools.fix_variables(rp.prog,
                                   _fixes(rp, Choices(list(segments), [], []), "segments"))
    model, xs = solvers.to_scip(prog)
    idx = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    for b in rp.b_cs:
        for v in np.asarray(b, dtype=object).reshape(-1):
            if hasattr(v, "get_id"):
                model.chgVarType(xs[idx[v.get_id()]], "C")
    model.hideOutput()
    model.setParam("timing/clocktype", 1)
    model.setParam("limits/time", float(time_limit))
    model.optimize()
    if model.getNSols() == 0:
        return None
    sol = model.getBestSol()
    x = np.array([model.getSolVal(sol, v) for v in xs])
    guess = choices_from_plan(rp, _to_plan(rp, mip_tools.solution_getter(prog, x)))
    return Choices(list(segments), guess.air, guess.cells, "relaxed_cells")


def find_incumbent(rp, choices: Choices, stages: tuple[str, ...] = STAGES,
                   stage_limit: float = 30.0) -> IncumbentResult:
    """Solves the stages (:data:`STAGES`, in order; each ``rp.prog`` with more binaries
    fixed, SCIP, ``stage_limit`` CPU s) until one has a solution."""
    for s in stages:
        if s not in STAGES:
            raise ValueError(f"unknown stage {s!r}; choose from {STAGES}")
    cpu0 = time.process_time()
    res = IncumbentResult(None, None, None, choices=choices.report(rp))
    n_bin = rp.stats()["binaries"]
    for stage in stages:
        fixes = _fixes(rp, choices, stage)
        fixed = mip_tools.fix_variables(rp.prog, fixes)
        mip = solvers.solve_mip(fixed, "scip", stage_limit, 1e-4,
                                scip=solvers.ScipOptions(params={"timing/clocktype": 1}))
        res.stages.append({"stage": stage, "status": mip.status, "objective": mip.objective,
                           "cpu_s": mip.cpu_s, "nodes": mip.nodes,
                           "binaries_free": n_bin - int(sum(np.size(v) for v, _ in fixes))})
        if mip.has_solution:
            res.x, res.stage, res.objective = mip.x, stage, mip.objective
            break
    res.cpu_s = time.process_time() - cpu0
    return res


def incumbent_for(rp, plan: JumpPlan | None = None, stages: tuple[str, ...] = STAGES,
                  stage_limit: float = 30.0, source: str = "relaxed_cells"
                  ) -> IncumbentResult:
    """:func:`find_incumbent` from ``plan``'s choices, else from ``source``'s:
    ``"relaxed_cells"`` (:func:`choices_from_relaxed_cells`, ``stage_limit`` CPU s) or
    ``"relaxation"`` (:func:`choices_from_relaxation`)."""
    cpu0 = time.process_time()
    if plan is not None:
        ch = choices_from_plan(rp, plan)
    elif source == "relaxed_cells":
        ch = choices_from_relaxed_cells(rp, time_limit=stage_limit)
    elif source == "relaxation":
        ch = choices_from_relaxation(rp)
    else:
        raise ValueError(f"source must be 'relaxed_cells' or 'relaxation', got {source!r}")
    if ch is None:
        return IncumbentResult(None, None, None, stages=[{"stage": source,
                                                          "status": "no solution"}],
                               cpu_s=time.process_time() - cpu0)
    res = find_incumbent(rp, ch, stages, stage_limit)
    res.cpu_s = time.process_time() - cpu0
    return res


def scip_start(rp, inc: IncumbentResult, scip: solvers.ScipOptions | None = None
               ) -> solvers.ScipOptions:
    """``scip`` (default options) with the incumbent as SCIP's starting solution."""
    base = scip or solvers.ScipOptions(params={"timing/clocktype": 1})
    return dataclasses.replace(base, start=inc.start(rp.prog)) if inc.found else base


def hybrid_plan(rp, seed: int = 0, max_time: float = 10.0) -> JumpPlan | None:
    """The hybrid planner's plan (Chapter 5) on ``rp``'s terrain for ``rp``'s robot, if it
    finds one in ``max_time`` CPU s with the program's number of jumps, else None."""
    from panther_drake.planning.hybrid.planner import HybridConfig, plan_hybrid

    res = plan_hybrid(rp.terrain, params=rp.config.params,
                      config=HybridConfig(max_time=max_time, budget_clock="cpu"), seed=seed)
    if not res.success or len(res.plan.stances) != rp.config.n_jumps + 1:
        return None
    return res.plan


def warm_start(rp, source: str = "relaxed_cells", stage_limit: float = 30.0
               ) -> IncumbentResult:
    """The incumbent of :attr:`~.r1.R1PlanConfig.incumbent` ``source``: ``"hybrid"``
    (:func:`hybrid_plan`'s choices; relax-and-fix without a plan), ``"relaxed_cells"`` or
    ``"relaxation"`` (:func:`incumbent_for`)."""
    cpu0 = time.process_time()
    plan = hybrid_plan(rp) if source == "hybrid" else None
    res = incumbent_for(rp, plan, stage_limit=stage_limit,
                        source="relaxed_cells" if source == "hybrid" else source)
    res.cpu_s = time.process_time() - cpu0
    res.choices["source"] = "hybrid" if plan is not None else (
        "relaxed_cells" if source == "hybrid" else source)
    return res
