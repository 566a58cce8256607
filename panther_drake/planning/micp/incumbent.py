"""Fix-and-solve incumbents for R2's MICP (4.31): fix the discrete choices, solve the rest.

The full program's branch and bound spends its time in the cells' binaries ``B^cs``
(41 cells per node at Section 4.4.5's ``N_ds, N_fs, N_bs = 21, 10, 10``): its LP relaxation
reaches the goal exactly (bound 0) whatever the segments, so nothing prunes.  A heuristic
guess of the discrete choices makes the rest small:

1. the *segments* of the footholds (:func:`segment_sequence`: the goal's segment last, the
   intermediate stances on the segments between the start's and the goal's, in x order,
   as the stepping stone of Fig. 4.11);
2. a *guessed path*: the local configuration of every node of the take-off stances from
   the LP relaxation of the program with the segments fixed (:func:`relaxed_path`), and
   from it the *cell* of each node (:func:`cells_of_path`: the cell containing it, else the
   nearest);
3. stages, each a smaller MIP solved with a short limit, from the most fixed to the least
   (:func:`find_incumbent`): segments + cells (only the aerial times' binaries left),
   segments + each node's cell or its face neighbours, segments + regions (the node's
   region's cells), segments only.

The first stage that returns a solution gives the incumbent: a full assignment of the
program's variables, feasible for the unfixed program (the fixes only add bounds).  It can
be returned as the plan or handed to SCIP as a starting solution
(:class:`~panther_drake.planning.solvers.ScipOptions` ``start``) so that branch and bound
proves it optimal or improves it (:func:`plan_r2_warm`).

All functions are pure in (program, terrain, config): the program is cloned, never changed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram

from panther_drake.planning import solvers
from panther_drake.planning.micp import mip_tools
from panther_drake.planning.micp.r2_cspace import REGIONS

#: Stages of :func:`find_incumbent`, most fixed first.
STAGES = ("cells", "neighbours", "regions", "segments")


@dataclass
class IncumbentResult(mip_tools.Incumbent):
    """What :func:`find_incumbent` returns (:class:`~.mip_tools.Incumbent`), with the
    segments fixed and the guessed cell per node (indices into ``polys.cells``) per
    take-off stance."""

    segments: list[str] = field(default_factory=list)
    cells: list[np.ndarray] = field(default_factory=list)

    def report(self) -> dict:
        return {**super().report(), "segments": self.segments,
                "cells": [c.tolist() for c in self.cells]}


def segment_sequence(terrain, config) -> list[str]:
    """The foothold segment of every stance after the first (names):
    :func:`~.mip_tools.segment_sequence` for the ``config.n_stances - 1`` stances."""
    return [terrain.segments[i].name
            for i in mip_tools.segment_sequence(terrain, config.n_stances - 1)]


def segment_fixes(rp, segments: list[str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The foothold binaries' values for the segment names (one per stance after the
    first)."""
    half = rp.config.cspace.stance_width / 2
    usable = [s.name for s in rp.terrain.segments
              if s.x_lo + half + rp.config.foothold_margin
              <= s.x_hi - half - rp.config.foothold_margin]
    if len(segments) != len(rp.b_fp):
        raise ValueError(f"{len(segments)} segments for {len(rp.b_fp)} footholds")
    out = []
    for b, name in zip(rp.b_fp, segments, strict=True):
        if name not in usable:
            raise ValueError(f"segment {name!r} is not one of the footholds' {usable}")
        out.append((b, (np.array(usable) == name).astype(float)))
    return out


def _lp_relaxation(prog: MathematicalProgram) -> np.ndarray | None:
    """The LP relaxation's solution (HiGHS), None if infeasible."""
    from scipy.optimize import milp

    m = solvers.to_milp(prog)
    res = milp(m["c"], integrality=np.zeros_like(m["integrality"]), bounds=m["bounds"],
               constraints=m["constraints"])
    return None if res.x is None else np.asarray(res.x, dtype=float)


def node_local_configurations(rp, x: np.ndarray) -> list[np.ndarray]:
    """The local configuration ``q - q_fp`` (N_t, 3) (m, m, rad) at the nodes of every
    take-off stance with cells, in the solution ``x`` of the program's variables."""
    from panther_drake.planning.micp.r2 import _to_plan

    plan = _to_plan(rp, mip_tools.solution_getter(rp.prog, x))
    out = []
    for j, s in enumerate(plan.stances):
        if rp.b_cs[j].shape[1] == 0:
            continue
        tl = np.linspace(0.0, s.duration, rp.b_cs[j].shape[0])
        q, _ = s.state(tl, plan.inertia)
        out.append(q - np.array([*s.foothold, 0.0]))
    return out


def relaxed_path(rp, segments: list[str]) -> list[np.ndarray] | None:
    """The guessed path: the nodes' local configurations of the LP relaxation of the
    program with the segments fixed (None if even that is infeasible)."""
    x = _lp_relaxation(mip_tools.fix_variables(rp.prog, segment_fixes(rp, segments)))
    return None if x is None else node_local_configurations(rp, x)


def cells_of_path(rp, path: list[np.ndarray]) -> list[np.ndarray]:
    """Per take-off stance, the cell (index into ``rp.polys.cells``) of each node: the
    program's cell containing the local configuration, else the one it violates least
    (largest halfspace violation)."""
    cells = [rp.polys.cells[k] for k in rp.cell_index]
    out = []
    for q in path:
        viol = np.array([[np.max(c.A @ qi - c.b) for c in cells] for qi in q])
        out.append(rp.cell_index[np.argmin(viol, axis=1)])
    return out


def neighbours(rp) -> dict[int, set[int]]:
    """Cells (indices into ``rp.polys.cells``, the program's) sharing at least three
    vertices (a face) with each cell, the cell itself included."""
    keys = {k: {tuple(np.round(v, 9)) for v in rp.polys.cells[k].vertices}
            for k in rp.cell_index}
    return {k: {m for m in rp.cell_index if len(keys[k] & keys[m]) >= 3} for k in keys}


def _cell_fixes(rp, allowed: list[list[set[int]]]):
    """Zero bounds on the cell binaries outside each node's allowed set."""
    out = []
    stance = 0
    for b in rp.b_cs:
        if b.shape[1] == 0:
            continue
        for i in range(b.shape[0]):
            off = [c for c, k in enumerate(rp.cell_index) if int(k) not in allowed[stance][i]]
            if off:
                out.append((b[i, off], np.zeros(len(off))))
        stance += 1
    return out


def _pump_flights(rp, segments, guess, iterations, res: IncumbentResult,
                  per_flight: int = 2) -> list[np.ndarray]:
    """:func:`pump_cells` with the aerial times fixed, over the ``per_flight`` grid points
    nearest each flight's relaxed aerial time (all combinations, nearest first), then with
    them free; the first zero distance's cells (else the last guess)."""
    import itertools

    from panther_drake.planning.micp.mip_tools import air_times

    cpu0 = time.process_time()
    x = _lp_relaxation(mip_tools.fix_variables(rp.prog, segment_fixes(rp, segments)))
    taus = air_times(rp.config.t_air, rp.config.t_air_step)
    T = [float(mip_tools.solution_getter(rp.prog, x)(np.array([t]))[0]) for t in rp.t_air]
    near = [np.argsort(np.abs(taus - t))[:per_flight] for t in T]
    combos = sorted(itertools.product(*near),
                    key=lambda ks: sum(abs(taus[k] - t) for k, t in zip(ks, T, strict=True)))
    tried = 0
    for ks in [*combos, None]:
        tried += 1
        g, log, _ = pump_cells(rp, segments, guess, iterations,
                                None if ks is None else [int(k) for k in ks])
        if log and log[-1]["distance"] is not None and log[-1]["distance"] < 1e-6:
            res.stages.append({"stage": "pump", "flights": None if ks is None else
                               [float(taus[k]) for k in ks], "combinations": tried,
                               "cpu_s": time.process_time() - cpu0})
            return g
    res.stages.append({"stage": "pump", "flights": None, "combinations": tried,
                       "distance": None, "cpu_s": time.process_time() - cpu0})
    return guess


def find_incumbent(rp, segments: list[str] | None = None, stages: tuple[str, ...] = STAGES,
                   solver: str = "scip", stage_limit: float = 60.0,
                   path: list[np.ndarray] | None = None, pump: int = 30,
                   verbose: bool = False) -> IncumbentResult:
    """Tries the stages (:data:`STAGES`, in order; each a MIP of ``rp.prog`` with more
    binaries fixed, CPU-second limit ``stage_limit`` for SCIP) until one has a solution.

    ``segments``: the foothold segments (default :func:`segment_sequence`); ``path``: the
    guessed local configurations per take-off stance (default :func:`relaxed_path`), whose
    cells :func:`pump_cells` refines for ``pump`` iterations (0: not).
    """
    cpu0 = time.process_time()
    for s in stages:
        if s not in STAGES:
            raise ValueError(f"unknown stage {s!r}; choose from {STAGES}")
    segments = segments or segment_sequence(rp.terrain, rp.config)
    seg_fix = segment_fixes(rp, segments)
    res = IncumbentResult(None, None, None, segments=list(segments))
    if path is None and any(s != "segments" for s in stages):
        path = relaxed_path(rp, segments)
        if path is None:
            res.stages.append({"stage": "relaxation", "status": "infeasible"})
            res.cpu_s = time.process_time() - cpu0
            return res
    guess = cells_of_path(rp, path) if path is not None else []
    if pump and guess:
        guess = _pump_flights(rp, segments, guess, pump, res)
    res.cells = guess
    nb = neighbours(rp) if "neighbours" in stages else {}
    regions = {int(k): rp.polys.cells[k].region for k in rp.cell_index}
    for stage in stages:
        if stage == "cells":
            allowed = [[{int(k)} for k in g] for g in guess]
        elif stage == "neighbours":
            allowed = [[nb[int(k)] for k in g] for g in guess]
        elif stage == "regions":
            allowed = [[{m for m, r in regions.items() if r == regions[int(k)]} for k in g]
                       for g in guess]
        else:
            allowed = None
        fixes = seg_fix + (_cell_fixes(rp, allowed) if allowed is not None else [])
        prog = mip_tools.fix_variables(rp.prog, fixes)
        n_fixed = sum(np.size(v) for v, _ in fixes)
        scip = solvers.ScipOptions(params={"timing/clocktype": 1}, display=verbose) \
            if solver == "scip" else None
        mip = solvers.solve_mip(prog, solver, stage_limit, 1e-4, scip=scip)
        entry = {"stage": stage, "status": mip.status, "objective": mip.objective,
                 "cpu_s": mip.cpu_s, "nodes": mip.nodes,
                 "binaries_free": rp.stats()["binaries"] - int(n_fixed)}
        if allowed is not None:
            entry["regions"] = [[REGIONS[regions[int(k)]] for k in g] for g in guess]
        res.stages.append(entry)
        if mip.has_solution:
            res.x, res.stage, res.objective = mip.x, stage, mip.objective
            break
    res.cpu_s = time.process_time() - cpu0
    return res


def _binary_columns(rp, prog: MathematicalProgram):
    """Column indices (into ``prog.decision_variables()``) of the take-off stances' cell
    binaries, ``(stance, node, cell) -> column``, and of each flight's grid binaries."""
    idx = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    cs_cols = [np.vectorize(lambda v: idx[v.get_id()], otypes=[int])(b)
               for b in rp.b_cs if b.shape[1]]
    mc_cols = [np.array([idx[v.get_id()] for v in b]) for b in rp.b_mc]
    return cs_cols, mc_cols


def pump_cells(rp, segments: list[str], guess: list[np.ndarray], iterations: int = 30,
               flights: list[int] | None = None, seed: int = 0
               ) -> tuple[list[np.ndarray], list[dict], np.ndarray | None]:
    """A feasibility pump on the cells (chosen heuristic): the LP relaxation of the
    program with the segments fixed (and, if ``flights`` is given, each flight's aerial
    time fixed to that grid index), its objective replaced by the relaxed cell binaries'
    mass off the guessed cells (``sum_i (1 - B_{i, c_i})``); zero iff the guess is
    feasible for the LP with the cells fixed.  The next guess is the cell each node's
    configuration lies in (else its largest relaxed binary); a repeated guess moves
    randomly chosen nodes, weighted by how far off their guess they are, to their next
    largest binary (``seed``).

    Returns the last guess (cell indices into ``polys.cells`` per take-off stance), one
    ``{"distance", "changed"}`` per iteration, and the LP's solution when the distance
    reached zero (with ``flights`` given, a solution of the MIP), else None.
    """
    from scipy.optimize import milp

    rng = np.random.default_rng(seed)
    fixes = segment_fixes(rp, segments)
    if flights is not None:
        fixes += [(b, np.eye(len(b))[k]) for b, k in zip(rp.b_mc, flights, strict=True)]
    prog = mip_tools.fix_variables(rp.prog, fixes)
    m = solvers.to_milp(prog)
    cs_cols, _ = _binary_columns(rp, prog)
    pos = {int(k): c for c, k in enumerate(rp.cell_index)}
    cells = [rp.polys.cells[k] for k in rp.cell_index]
    guess = [np.array(g, dtype=int) for g in guess]
    seen, log = set(), []
    for _ in range(iterations):
        c = np.zeros_like(m["c"])
        for cols, g in zip(cs_cols, guess, strict=True):
            for i, k in enumerate(g):
                c[cols[i]] = 1.0
                c[cols[i, pos[int(k)]]] = 0.0
        res = milp(c, integrality=np.zeros_like(m["integrality"]), bounds=m["bounds"],
                   constraints=m["constraints"])
        if res.x is None:
            log.append({"distance": None, "changed": 0})
            return guess, log, None
        x = np.asarray(res.x)
        dist = float(c @ x)
        if dist < 1e-6:
            log.append({"distance": dist, "changed": 0})
            return guess, log, x
        path = node_local_configurations(rp, x)
        new = []
        for cols, q in zip(cs_cols, path, strict=True):
            B = x[cols]
            g = np.argmax(B, axis=1)
            for i, qi in enumerate(q):
                inside = [a for a, cell in enumerate(cells) if cell.contains(qi, 1e-7)[0]]
                if inside:
                    g[i] = max(inside, key=lambda a: B[i, a])
            new.append(rp.cell_index[g])
        changed = int(sum(np.sum(a != b) for a, b in zip(new, guess, strict=True)))
        key = tuple(np.concatenate(new).tolist())
        while key in seen:  # a cycle: move random far-off nodes to their next binary
            off = np.array([1.0 - x[cols[i, pos[int(k)]]] for cols, g in
                            zip(cs_cols, new, strict=True) for i, k in enumerate(g)])
            nodes = [(s, i) for s, g in enumerate(new) for i in range(len(g))]
            w = off + 1e-3
            pick = rng.choice(len(nodes), size=min(3, len(nodes)), replace=False, p=w / w.sum())
            for n in pick:
                s, i = nodes[n]
                B = x[cs_cols[s][i]] + 1e-3 * rng.random(len(cells))
                B[pos[int(new[s][i])]] = -1.0
                new[s][i] = rp.cell_index[int(np.argmax(B))]
            key = tuple(np.concatenate(new).tolist())
        seen.add(key)
        log.append({"distance": dist, "changed": changed})
        guess = new
    return guess, log, None


def plan_r2_warm(terrain, config=None, time_limit: float = 60.0, rel_gap: float = 1e-4,
                 stages: tuple[str, ...] = ("cells", "neighbours"), stage_limit: float = 30.0,
                 pump: int = 10, solve: bool = True, polys=None, start=None):
    """:func:`~.r2.plan_r2` with a fix-and-solve incumbent: :func:`find_incumbent` on the
    program, then (``solve``) SCIP on the full program with the incumbent as its starting
    solution and the branching priorities, for the rest of ``time_limit`` CPU seconds
    (the incumbent's search counts); without ``solve``, or when SCIP returns nothing, the
    incumbent is the plan.  Returns ``(plan or None, result)`` as ``plan_r2``, with the
    incumbent's report in ``plan.info["incumbent"]`` and ``result.report()``.
    """
    from panther_drake.planning.micp import r2
    from panther_drake.planning.micp.mip_tools import values

    cfg = config or r2.R2PlanConfig()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    rp = r2.build_program(terrain, cfg, polys, start)
    inc = find_incumbent(rp, stages=stages, stage_limit=stage_limit, pump=pump)
    used = time.process_time() - cpu0
    idx = {v.get_id(): i for i, v in enumerate(rp.prog.decision_variables())}
    if solve and time_limit - used > 1.0:
        scip = solvers.ScipOptions(params={"timing/clocktype": 1},
                                   priorities=r2.branch_priorities(rp),
                                   start=inc.start(rp.prog) if inc.found else {})
        mip = solvers.solve_mip(rp.prog, "scip", time_limit - used, rel_gap, scip=scip)
    else:
        mip = solvers.MipResult("incumbent", solvers.FEASIBLE if inc.found else
                                solvers.TIME_LIMIT, inc.objective, x=inc.x)
    if not mip.has_solution and inc.found:
        mip = solvers.MipResult("incumbent", solvers.FEASIBLE, inc.objective, x=inc.x,
                                message=f"SCIP: {mip.status}; the incumbent")
    mip._index = idx
    mip.cpu_s = time.process_time() - cpu0
    mip.time_s = time.perf_counter() - wall0
    stats = rp.stats()
    if not mip.has_solution:
        out = r2.R2PlanResult(mip.status, mip, None, stats)
        out.incumbent = inc.report()
        return None, out
    plan = r2._to_plan(rp, lambda a: values(mip, a))
    ver = r2.verify_plan(plan, rp.terrain, cfg)
    out = r2.R2PlanResult(mip.status, mip, plan, stats, ver)
    out.incumbent = inc.report()
    plan.info.update({"planner": "micp_r2_warm", "terrain": terrain.name,
                      "incumbent": out.incumbent, **out.report()})
    return plan, out
