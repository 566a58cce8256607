"""Mixed-integer back ends for Drake ``MathematicalProgram`` s (the MICP of Chapter 4).

:func:`solve_mip` solves a mixed-integer convex program (binaries, linear constraints,
bounding boxes, Lorentz and rotated Lorentz cones, linear / convex quadratic / L2-norm
costs) with one of:

- ``"bnb"``: Drake's ``MixedIntegerBranchAndBound`` with Clarabel relaxations, run in a
  child process (forkserver, the program passed as arrays) with a wall-clock limit and a
  memory limit (it has neither of its own, and its tree grows without bound).  A killed
  child has no incumbent to return.
- ``"scip"``: SCIP (pyscipopt) through :func:`to_scip`, a translator from the program's
  bindings (cones become SOC-detectable quadratic constraints on auxiliary variables,
  quadratic and norm costs become epigraph variables).  Native time limit, incumbent and
  gap.
- ``"highs"``: HiGHS through ``scipy.optimize.milp`` (:func:`to_milp`), for MILPs only
  (binaries, linear constraints, bounding boxes, linear costs).  Native time limit, gap,
  best bound and node count; no start solution.
- ``"mosek"`` / ``"gurobi"``: Drake's own interfaces, when Drake reports them available
  and enabled (licence).
- ``"auto"``: Mosek, else Gurobi, else B&B for conic programs and SCIP for MILPs.

Every call returns a :class:`MipResult` (solver, status, objective, best bound, gap,
nodes, time).  An infeasible program returns ``x = None`` and an infeasibility
``certificate``; a time limit returns the incumbent (if any) and the gap.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import resource
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    GurobiSolver,
    MathematicalProgram,
    MixedIntegerBranchAndBound,
    MosekSolver,
    SolutionResult,
    SolverOptions,
)
from pydrake.symbolic import Variable

SOLVERS: tuple[str, ...] = ("auto", "bnb", "scip", "highs", "mosek", "gurobi")

#: Convergence tolerances of Drake's MixedIntegerBranchAndBound (C++ defaults
#: ``absolute_gap_tol_ = 1E-2``, ``relative_gap_tol_ = 1E-2``; pydrake exposes only
#: ``max_explored_nodes``).
BNB_ABS_GAP = 1e-2
BNB_REL_GAP = 1e-2

#: Status strings of :class:`MipResult`.
OPTIMAL, FEASIBLE, INFEASIBLE, TIME_LIMIT, NODE_LIMIT, ERROR = (
    "optimal", "feasible", "infeasible", "time_limit", "node_limit", "error")


@dataclass
class MipResult:
    """Outcome of a mixed-integer solve.

    ``x`` holds the values of ``prog.decision_variables()`` (None without a solution);
    ``gap`` is ``|objective - best_bound| / max(|objective|, 1)`` when both are known
    (relative for objectives above 1, absolute below, where a relative gap is meaningless).
    """

    solver: str
    status: str
    objective: float | None = None
    best_bound: float | None = None
    gap: float | None = None
    nodes: int | None = None
    time_s: float = 0.0
    x: np.ndarray | None = None
    #: For ``status == "infeasible"``: how infeasibility was established.
    certificate: dict | None = None
    message: str = ""
    #: CPU time of the solve (s; this process for SCIP, HiGHS and the commercial back ends,
    #: the child process for Drake's B&B; on a shared machine the fairer measure than the
    #: wall-clock ``time_s``).
    cpu_s: float | None = None
    #: What the time limit counted: ``"cpu"`` or ``"wall"`` (:func:`solve_mip`).
    clock: str = "wall"
    _index: dict = field(default_factory=dict, repr=False)

    @property
    def has_solution(self) -> bool:
        return self.x is not None

    def value(self, variables) -> np.ndarray:
        """Solution values of a variable array (any shape) of the solved program."""
        if self.x is None:
            raise RuntimeError(f"no solution ({self.solver}: {self.status})")
        V = np.asarray(variables, dtype=object)
        flat = [self.x[self._index[v.get_id()]] for v in V.reshape(-1)]
        return np.array(flat, dtype=float).reshape(V.shape)

    def report(self) -> dict:
        """JSON-able summary (no solution vector)."""
        return {"solver": self.solver, "status": self.status, "objective": self.objective,
                "best_bound": self.best_bound, "gap": self.gap, "nodes": self.nodes,
                "time_s": self.time_s, "cpu_s": self.cpu_s, "clock": self.clock,
                "certificate": self.certificate,
                "message": self.message}


def _gap(obj: float | None, bound: float | None) -> float | None:
    if obj is None or bound is None or not (math.isfinite(obj) and math.isfinite(bound)):
        return None
    return abs(obj - bound) / max(abs(obj), 1.0)


def _index(prog: MathematicalProgram) -> dict:
    return {v.get_id(): i for i, v in enumerate(prog.decision_variables())}


def available_solvers() -> dict[str, bool]:
    """Which back ends can run here (Mosek/Gurobi need Drake's report of a licence)."""
    try:
        import pyscipopt  # noqa: F401
        scip = True
    except ImportError:
        scip = False
    try:
        from scipy.optimize import milp  # noqa: F401
        highs = True
    except ImportError:
        highs = False
    return {
        "bnb": True,
        "scip": scip,
        "highs": highs,
        "mosek": bool(MosekSolver().available() and MosekSolver().enabled()),
        "gurobi": bool(GurobiSolver().available() and GurobiSolver().enabled()),
    }


def resolve_solver(name: str, prog: MathematicalProgram | None = None) -> str:
    """``auto`` -> the best usable back end; otherwise checks that ``name`` is usable.

    ``auto`` picks Mosek, else Gurobi, else Drake's B&B for programs with cones and SCIP
    for MILPs (e.g. the polygon form): chosen from the R1 programs' solve times
    (benchmarks/README.md, ``micp``).
    """
    if name not in SOLVERS:
        raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVERS)}")
    avail = available_solvers()
    if name == "auto":
        conic = prog is None or bool(prog.lorentz_cone_constraints()
                                     or prog.rotated_lorentz_cone_constraints()
                                     or prog.quadratic_costs() or prog.l2norm_costs())
        order = ("mosek", "gurobi", "bnb", "scip") if conic else ("mosek", "gurobi", "scip",
                                                                  "bnb")
        for cand in order:
            if avail[cand]:
                return cand
    if not avail[name]:
        raise ValueError(f"solver {name!r} is not usable here (Drake reports it unavailable "
                         f"or unlicensed); available: "
                         f"{', '.join(k for k, v in avail.items() if v)}")
    return name


@dataclass
class ScipOptions:
    """Tuning of the SCIP back end (ignored by the others).

    ``emphasis``: a SCIP emphasis setting (``"feasibility"``, ``"optimality"``,
    ``"easycip"``, ``"hardlp"``, ...); ``presolve`` / ``heuristics``: ``"aggressive"``,
    ``"fast"`` or ``"off"``; ``params``: raw SCIP parameters ``{name: value}``;
    ``priorities``: branching priorities ``{drake variable id: int}`` (higher first);
    ``start``: a (partial) starting solution ``{drake variable id: value}`` handed to SCIP
    as a partial solution, which its heuristics complete; ``display``: show SCIP's log.
    """

    emphasis: str | None = None
    presolve: str | None = None
    heuristics: str | None = None
    params: dict = field(default_factory=dict)
    priorities: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    display: bool = False


#: The clocks a time limit can count (:func:`solve_mip`).
CLOCKS = ("cpu", "wall")


def solve_mip(prog: MathematicalProgram, solver: str = "auto", time_limit: float = 60.0,
              rel_gap: float = 1e-4, memory_limit_gb: float = 3.0,
              verbose: bool = False, scip: ScipOptions | None = None,
              clock: str = "cpu") -> MipResult:
    """Solves ``prog`` with the chosen back end under ``time_limit`` (s).

    ``clock``: what the limit counts, ``"cpu"`` (default: the solver's CPU seconds, so that
    a limit means the same work on a busy machine as on a quiet one) or ``"wall"``.  SCIP
    counts its own CPU clock (``timing/clocktype`` 1) or the wall clock (2); Drake's
    branch and bound, run in a child process, is stopped when the child's CPU time
    (``/proc``; the wall clock where that cannot be read) reaches the limit.  HiGHS,
    Mosek and Gurobi only have wall-clock limits: for them ``clock`` is ``"wall"``
    whatever is asked (single-threaded HiGHS spends at most one CPU second per wall
    second, so a wall limit never gives it more CPU than asked).

    Raises:
        ValueError: unknown/unusable solver, bad limits, or (SCIP) a binding the translator
            does not support.
    """
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"time_limit must be positive and finite (s), got {time_limit}")
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
    if not rel_gap >= 0:
        raise ValueError(f"rel_gap must be >= 0, got {rel_gap}")
    name = resolve_solver(solver, prog)
    cpu0 = time.process_time()
    if name == "bnb":
        result = _solve_bnb(prog, time_limit, memory_limit_gb, clock)
    elif name == "scip":
        result = _solve_scip(prog, time_limit, rel_gap, verbose, scip, clock)
    elif name == "highs":
        result = _solve_highs(prog, time_limit, rel_gap, verbose)
    else:
        result = _solve_commercial(prog, name, time_limit, rel_gap)
    if name != "bnb":  # B&B runs in a child process
        result.cpu_s = time.process_time() - cpu0
    result.clock = clock if name in ("scip", "bnb") else "wall"
    result._index = _index(prog)
    return result


# --- Drake branch and bound in a child process -------------------------------------------
def _dense(A) -> np.ndarray:
    return np.asarray(A.todense() if hasattr(A, "todense") else A, dtype=float)


def program_data(prog: MathematicalProgram) -> dict | None:
    """The bindings of ``prog`` as plain arrays (picklable), or None if it has a binding
    :func:`program_from_data` cannot rebuild (supported: binary and continuous variables,
    bounding boxes, linear (in)equalities, Lorentz and rotated Lorentz cones, linear,
    quadratic and L2-norm costs: what :func:`solve_mip` accepts for B&B)."""
    idx = _index(prog)
    types = []
    for v in prog.decision_variables():
        if v.get_type() == Variable.Type.BINARY:
            types.append("B")
        elif v.get_type() == Variable.Type.CONTINUOUS:
            types.append("C")
        else:
            return None

    def ids(b):
        return np.array([idx[v.get_id()] for v in b.variables()], dtype=int)

    data = {"types": types, "bbox": [], "linear": [], "lorentz": [], "rotated": [],
            "linear_cost": [], "quadratic_cost": [], "l2_cost": []}
    for b in prog.bounding_box_constraints():
        e = b.evaluator()
        data["bbox"].append((ids(b), e.lower_bound(), e.upper_bound()))
    for b in list(prog.linear_constraints()) + list(prog.linear_equality_constraints()):
        e = b.evaluator()
        data["linear"].append((ids(b), _dense(e.GetDenseA()), e.lower_bound(), e.upper_bound()))
    for key, bindings in (("lorentz", prog.lorentz_cone_constraints()),
                          ("rotated", prog.rotated_lorentz_cone_constraints())):
        for b in bindings:
            e = b.evaluator()
            data[key].append((ids(b), _dense(e.A()), np.asarray(e.b(), dtype=float)))
    for b in prog.linear_costs():
        e = b.evaluator()
        data["linear_cost"].append((ids(b), np.asarray(e.a(), dtype=float), float(e.b())))
    for b in prog.quadratic_costs():
        e = b.evaluator()
        data["quadratic_cost"].append((ids(b), _dense(e.Q()), np.asarray(e.b(), dtype=float),
                                       float(e.c())))
    for b in prog.l2norm_costs():
        e = b.evaluator()
        data["l2_cost"].append((ids(b), _dense(e.get_sparse_A()),
                                np.asarray(e.b(), dtype=float)))
    n_constraints = len(data["bbox"]) + len(data["linear"]) + len(data["lorentz"]) + len(
        data["rotated"])
    n_costs = len(data["linear_cost"]) + len(data["quadratic_cost"]) + len(data["l2_cost"])
    if (n_constraints != len(prog.GetAllConstraints())
            or n_costs != len(prog.GetAllCosts())):
        return None
    return data


def program_from_data(data: dict) -> MathematicalProgram:
    """The program of :func:`program_data`, its decision variables in the same order."""
    prog = MathematicalProgram()
    x = np.array([prog.NewBinaryVariables(1)[0] if t == "B" else
                  prog.NewContinuousVariables(1)[0] for t in data["types"]], dtype=object)
    for i, lo, hi in data["bbox"]:
        prog.AddBoundingBoxConstraint(lo, hi, x[i])
    for i, A, lo, hi in data["linear"]:
        if np.array_equal(lo, hi):
            prog.AddLinearEqualityConstraint(A, lo, x[i])
        else:
            prog.AddLinearConstraint(A, lo, hi, x[i])
    for i, A, b in data["lorentz"]:
        prog.AddLorentzConeConstraint(A, b, x[i])
    for i, A, b in data["rotated"]:
        prog.AddRotatedLorentzConeConstraint(A, b, x[i])
    for i, a, b in data["linear_cost"]:
        prog.AddLinearCost(a, b, x[i])
    for i, Q, b, c in data["quadratic_cost"]:
        prog.AddQuadraticCost(Q, b, c, x[i])
    for i, A, b in data["l2_cost"]:
        prog.AddL2NormCost(A, b, x[i])
    return prog


def _bnb_child(prog, memory_limit_gb: float, conn) -> None:
    """Runs Drake's B&B on ``prog`` (a program, or its :func:`program_data`)."""
    try:
        if isinstance(prog, dict):
            prog = program_from_data(prog)
        limit = int(memory_limit_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        bnb = MixedIntegerBranchAndBound(prog, ClarabelSolver().solver_id())
        status = bnb.Solve()
        if status == SolutionResult.kSolutionFound:
            x = np.asarray(bnb.GetSolution(prog.decision_variables()), dtype=float)
            conn.send(("ok", float(bnb.GetOptimalCost()), x))
        elif status == SolutionResult.kInfeasibleConstraints:
            conn.send(("infeasible", None, None))
        else:
            conn.send(("error", str(status), None))
    except BaseException as e:  # report every failure (incl. MemoryError) to the parent
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def _process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of the process ``pid`` (Linux ``/proc``), None where it
    cannot be read."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _wait_for_child(recv, child, time_limit: float, clock: str) -> tuple[bool, float | None]:
    """Waits for the child's answer on ``recv`` until ``time_limit`` s of its CPU time
    (``clock == "cpu"``, falling back to the wall clock where ``/proc`` cannot be read) or
    of the wall clock have passed; returns ``(answered, child CPU seconds or None)``."""
    start = time.perf_counter()
    cpu = None
    while True:
        if clock == "cpu":
            cpu = _process_cpu_seconds(child.pid) if child.is_alive() else cpu
            used = cpu if cpu is not None else time.perf_counter() - start
        else:
            used = time.perf_counter() - start
        if recv.poll(min(0.1, max(time_limit - used, 0.0))):
            return True, cpu
        if used >= time_limit and not recv.poll(0):
            return False, cpu


def _solve_bnb(prog: MathematicalProgram, time_limit: float,
               memory_limit_gb: float, clock: str = "cpu") -> MipResult:
    # The child gets the program as arrays and rebuilds it (a MathematicalProgram does not
    # pickle), in a forkserver (else spawn) process: a fork of this multi-threaded process
    # (Drake, BLAS, numba threads) could deadlock, and Python 3.12 warns about it.  Only a
    # program with bindings program_data does not know is still forked.
    data = program_data(prog)
    if data is None:
        ctx = mp.get_context("fork")
    else:
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
    recv, send = ctx.Pipe(duplex=False)
    start = time.perf_counter()
    child = ctx.Process(target=_bnb_child, args=(prog if data is None else data,
                                                 memory_limit_gb, send), daemon=True)
    child.start()
    send.close()
    got, cpu = _wait_for_child(recv, child, time_limit, clock)
    elapsed = time.perf_counter() - start
    if not got:
        child.kill()
        child.join()
        which = "CPU time" if clock == "cpu" and cpu is not None else "wall clock"
        return MipResult("bnb", TIME_LIMIT, time_s=elapsed, cpu_s=cpu,
                         message=f"killed after {time_limit:g} s of {which}; Drake's "
                                 f"branch and bound keeps no incumbent outside the process")
    try:
        kind, value, x = recv.recv()
    except EOFError:
        kind, value, x = "error", f"child exited with code {child.exitcode}", None
    cpu = _process_cpu_seconds(child.pid) or cpu  # an exited, unreaped child keeps its stat
    child.join()
    elapsed = time.perf_counter() - start
    result = _bnb_result(kind, value, x, elapsed)
    result.cpu_s = cpu
    return result


def _bnb_result(kind: str, value, x, elapsed: float) -> MipResult:
    if kind == "ok":
        # Drake's B&B stops when upper - lower <= 1e-2 or (upper - lower)/|lower| <= 1e-2
        # (its C++ defaults, not settable from Python): a guaranteed lower bound is
        # ``value - max(1e-2, 1.0101e-2 |value|)``.
        bound = value - max(BNB_ABS_GAP, 1.0101 * BNB_REL_GAP * abs(value))
        return MipResult("bnb", OPTIMAL, value, bound, _gap(value, bound), None, elapsed, x,
                         message="optimal within Drake B&B's default gaps (abs 1e-2, rel 1e-2)")
    if kind == "infeasible":
        return MipResult("bnb", INFEASIBLE, time_s=elapsed, certificate={
            "method": "Drake MixedIntegerBranchAndBound explored the whole tree; every "
                      "leaf's convex (Clarabel) relaxation was infeasible or pruned",
            "solver": "bnb", "time_s": elapsed})
    return MipResult("bnb", ERROR, time_s=elapsed, message=str(value))


# --- SCIP -------------------------------------------------------------------------------
def to_scip(prog: MathematicalProgram):
    """Translates ``prog`` into a ``pyscipopt.Model``; returns ``(model, scip_vars)`` with
    ``scip_vars[i]`` the SCIP variable of ``prog.decision_variables()[i]``.

    Supported: binary and continuous variables, bounding boxes, linear (in)equalities,
    Lorentz cones ``z0 >= |z_1:|`` and rotated Lorentz cones ``z0 z1 >= |z_2:|^2`` on
    affine ``z = A x + b`` (both as SOC-detectable quadratics on auxiliary variables),
    linear costs, convex quadratic costs and L2-norm costs (epigraph variables).

    Raises:
        ValueError: for any other binding (named).
    """
    from pyscipopt import Model, quicksum

    model = Model("drake_prog")
    dvars = prog.decision_variables()
    idx = _index(prog)
    lb = np.full(len(dvars), -np.inf)
    ub = np.full(len(dvars), np.inf)
    for b in prog.bounding_box_constraints():
        for v, lo, hi in zip(b.variables(), b.evaluator().lower_bound(),
                             b.evaluator().upper_bound(), strict=True):
            i = idx[v.get_id()]
            lb[i], ub[i] = max(lb[i], lo), min(ub[i], hi)
    xs = []
    for i, v in enumerate(dvars):
        if v.get_type() == Variable.Type.BINARY:
            xs.append(model.addVar(f"b{i}", vtype="B", lb=max(0.0, lb[i]), ub=min(1.0, ub[i])))
        elif v.get_type() == Variable.Type.CONTINUOUS:
            xs.append(model.addVar(f"x{i}", vtype="C",
                                   lb=None if np.isinf(lb[i]) else lb[i],
                                   ub=None if np.isinf(ub[i]) else ub[i]))
        else:
            raise ValueError(f"to_scip: unsupported variable type {v.get_type()} of {v}")

    def affine(binding, A, c):
        vs = [xs[idx[v.get_id()]] for v in binding.variables()]
        A = np.asarray(A.todense() if hasattr(A, "todense") else A)
        return [quicksum(float(a) * x for a, x in zip(row, vs, strict=True) if a != 0.0)
                + float(ci) for row, ci in zip(A, c, strict=True)]

    handled = len(prog.bounding_box_constraints())
    for b in list(prog.linear_constraints()) + list(prog.linear_equality_constraints()):
        e = b.evaluator()
        rows = affine(b, e.GetDenseA(), np.zeros(e.num_constraints()))
        for r, lo, hi in zip(rows, e.lower_bound(), e.upper_bound(), strict=True):
            if lo == hi:
                model.addCons(r == float(lo))
            else:
                if np.isfinite(lo):
                    model.addCons(r >= float(lo))
                if np.isfinite(hi):
                    model.addCons(r <= float(hi))
        handled += 1

    def soc(z):  # z0 >= |z[1:]| via auxiliary variables (SCIP's SOC detection)
        y = [model.addVar(vtype="C", lb=0.0 if k == 0 else None, ub=None)
             for k in range(len(z))]
        for yk, zk in zip(y, z, strict=True):
            model.addCons(yk == zk)
        model.addCons(quicksum(yk * yk for yk in y[1:]) <= y[0] * y[0])

    for b in prog.lorentz_cone_constraints():
        e = b.evaluator()
        soc(affine(b, e.A(), e.b()))
        handled += 1
    for b in prog.rotated_lorentz_cone_constraints():
        e = b.evaluator()
        z = affine(b, e.A(), e.b())
        soc([z[0] + z[1], z[0] - z[1], *[2.0 * zk for zk in z[2:]]])
        handled += 1
    n_all = len(prog.GetAllConstraints())
    if handled != n_all:
        raise ValueError(f"to_scip: {n_all - handled} constraint(s) of unsupported type "
                         f"(supported: linear, bounding box, Lorentz, rotated Lorentz)")

    obj = 0.0
    for b in prog.linear_costs():
        e = b.evaluator()
        obj = obj + affine(b, e.a()[None, :], [e.b()])[0]
    for b in prog.quadratic_costs():
        e = b.evaluator()
        vs = [xs[idx[v.get_id()]] for v in b.variables()]
        t = model.addVar(vtype="C", lb=None)
        Q, bb = e.Q(), e.b()
        quad = quicksum(0.5 * float(Q[i, j]) * vs[i] * vs[j] for i in range(len(vs))
                        for j in range(len(vs)) if Q[i, j] != 0.0)
        model.addCons(quad + quicksum(float(bi) * v for bi, v in zip(bb, vs, strict=True))
                      + float(e.c()) <= t)
        obj = obj + t
    for b in prog.l2norm_costs():
        e = b.evaluator()
        t = model.addVar(vtype="C", lb=0.0)
        soc([t, *affine(b, e.get_sparse_A(), e.b())])
        obj = obj + t
    n_costs = len(prog.GetAllCosts())
    if n_costs != (len(prog.linear_costs()) + len(prog.quadratic_costs())
                   + len(prog.l2norm_costs())):
        raise ValueError("to_scip: unsupported cost type (supported: linear, quadratic, L2)")
    if not isinstance(obj, float):
        model.setObjective(obj, "minimize")
    return model, xs


def _apply_scip_options(model, xs, idx: dict, opts: ScipOptions) -> None:
    from pyscipopt import SCIP_PARAMEMPHASIS, SCIP_PARAMSETTING

    if opts.emphasis:
        key = opts.emphasis.upper()
        if not hasattr(SCIP_PARAMEMPHASIS, key):
            raise ValueError(f"unknown SCIP emphasis {opts.emphasis!r}")
        model.setEmphasis(getattr(SCIP_PARAMEMPHASIS, key))
    for name, setter in (("presolve", model.setPresolve), ("heuristics", model.setHeuristics)):
        val = getattr(opts, name)
        if val:
            if val.upper() not in ("AGGRESSIVE", "FAST", "OFF", "DEFAULT"):
                raise ValueError(f"SCIP {name} must be aggressive|fast|off|default, got {val!r}")
            setter(getattr(SCIP_PARAMSETTING, val.upper()))
    for k, v in opts.params.items():
        model.setParam(k, v)
    for vid, prio in opts.priorities.items():
        model.chgVarBranchPriority(xs[idx[vid]], int(prio))
    if opts.start:
        sol = model.createPartialSol()
        for vid, val in opts.start.items():
            model.setSolVal(sol, xs[idx[vid]], float(val))
        model.addSol(sol)


def _solve_scip(prog: MathematicalProgram, time_limit: float, rel_gap: float,
                verbose: bool, opts: ScipOptions | None = None,
                clock: str = "cpu") -> MipResult:
    start = time.perf_counter()
    cpu0 = time.process_time()
    model, xs = to_scip(prog)
    if not (verbose or (opts is not None and opts.display)):
        model.hideOutput()
    # SCIP's clocks: 1 CPU, 2 wall (timing/clocktype; ``opts.params`` may still set it);
    # the translation's time counts too.
    model.setParam("timing/clocktype", 1 if clock == "cpu" else 2)
    if opts is not None:
        _apply_scip_options(model, xs, _index(prog), opts)
    used = (time.process_time() - cpu0) if clock == "cpu" else time.perf_counter() - start
    model.setParam("limits/time", float(max(time_limit - used, 1.0)))
    model.setParam("limits/gap", float(rel_gap))
    model.setParam("parallel/maxnthreads", 1)
    model.optimize()
    elapsed = time.perf_counter() - start
    status = str(model.getStatus())
    nodes = int(model.getNNodes())
    if status == "infeasible":
        return MipResult("scip", INFEASIBLE, nodes=nodes, time_s=elapsed, certificate={
            "method": "SCIP proved infeasibility (branch and bound with convex "
                      "relaxations; status 'infeasible')",
            "solver": "scip", "nodes": nodes, "time_s": elapsed})
    bound = float(model.getDualbound())
    if model.getNSols() == 0:
        st = TIME_LIMIT if status == "timelimit" else ERROR
        return MipResult("scip", st, best_bound=bound, nodes=nodes, time_s=elapsed,
                         message=f"SCIP status {status!r}, no incumbent")
    sol = model.getBestSol()
    x = np.array([model.getSolVal(sol, v) for v in xs], dtype=float)
    obj = float(model.getSolObjVal(sol)) if prog.GetAllCosts() else 0.0
    st = {"optimal": OPTIMAL, "gaplimit": OPTIMAL, "timelimit": TIME_LIMIT}.get(status,
                                                                                 FEASIBLE)
    if not prog.GetAllCosts():
        bound = 0.0
    return MipResult("scip", st, obj, bound, _gap(obj, bound), nodes, elapsed, x,
                     message=f"SCIP status {status!r}")


# --- HiGHS (scipy.optimize.milp) --------------------------------------------------------
def to_milp(prog: MathematicalProgram) -> dict:
    """The MILP ``prog`` in ``scipy.optimize.milp`` form: ``c`` (and the constant ``c0``),
    ``integrality``, ``bounds`` (lb, ub), one sparse ``LinearConstraint``.

    Raises:
        ValueError: for a binding that is not linear (cones, quadratic costs, ...).
    """
    from scipy.optimize import Bounds, LinearConstraint
    from scipy.sparse import coo_array

    dvars = prog.decision_variables()
    idx = _index(prog)
    n = len(dvars)
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    integrality = np.zeros(n)
    for i, v in enumerate(dvars):
        if v.get_type() == Variable.Type.BINARY:
            integrality[i], lb[i], ub[i] = 1, 0.0, 1.0
        elif v.get_type() != Variable.Type.CONTINUOUS:
            raise ValueError(f"to_milp: unsupported variable type {v.get_type()} of {v}")
    for b in prog.bounding_box_constraints():
        for v, lo, hi in zip(b.variables(), b.evaluator().lower_bound(),
                             b.evaluator().upper_bound(), strict=True):
            i = idx[v.get_id()]
            lb[i], ub[i] = max(lb[i], lo), min(ub[i], hi)
    rows, cols, data, lo_all, hi_all, r0 = [], [], [], [], [], 0
    bindings = list(prog.linear_constraints()) + list(prog.linear_equality_constraints())
    for b in bindings:
        e = b.evaluator()
        A = e.GetDenseA()
        vi = np.array([idx[v.get_id()] for v in b.variables()])
        rr, cc = np.nonzero(A)
        rows.append(rr + r0)
        cols.append(vi[cc])
        data.append(A[rr, cc])
        lo_all.append(e.lower_bound())
        hi_all.append(e.upper_bound())
        r0 += A.shape[0]
    handled = len(prog.bounding_box_constraints()) + len(bindings)
    if handled != len(prog.GetAllConstraints()):
        raise ValueError("to_milp: the program has non-linear constraints (HiGHS takes "
                         "MILPs only)")
    if len(prog.GetAllCosts()) != len(prog.linear_costs()):
        raise ValueError("to_milp: the program has non-linear costs (HiGHS takes MILPs "
                         "only)")
    c, c0 = np.zeros(n), 0.0
    for b in prog.linear_costs():
        e = b.evaluator()
        for v, a in zip(b.variables(), e.a(), strict=True):
            c[idx[v.get_id()]] += a
        c0 += e.b()

    def cat(xs):
        return np.concatenate(xs) if xs else np.zeros(0)

    A = coo_array((cat(data), (cat(rows).astype(int), cat(cols).astype(int))),
                  shape=(r0, n)).tocsc()
    return {"c": c, "c0": c0, "integrality": integrality, "bounds": Bounds(lb, ub),
            "constraints": LinearConstraint(A, cat(lo_all), cat(hi_all))}


def _solve_highs(prog: MathematicalProgram, time_limit: float, rel_gap: float,
                 verbose: bool) -> MipResult:
    from scipy.optimize import milp

    start = time.perf_counter()
    m = to_milp(prog)
    res = milp(m["c"], integrality=m["integrality"], bounds=m["bounds"],
               constraints=m["constraints"],
               options={"time_limit": float(max(time_limit - (time.perf_counter() - start),
                                                1.0)),
                        "mip_rel_gap": float(rel_gap), "disp": bool(verbose)})
    elapsed = time.perf_counter() - start
    nodes = getattr(res, "mip_node_count", None)
    bound = getattr(res, "mip_dual_bound", None)
    bound = None if bound is None else float(bound) + m["c0"]
    if res.status == 2:
        return MipResult("highs", INFEASIBLE, nodes=nodes, time_s=elapsed, certificate={
            "method": "HiGHS proved infeasibility (branch and bound with LP relaxations; "
                      "scipy.optimize.milp status 2)",
            "solver": "highs", "nodes": nodes, "time_s": elapsed}, message=res.message)
    if res.x is None:
        st = TIME_LIMIT if res.status == 1 else ERROR
        return MipResult("highs", st, best_bound=bound, nodes=nodes, time_s=elapsed,
                         message=f"HiGHS: {res.message}, no incumbent")
    obj = float(res.fun) + m["c0"]
    st = OPTIMAL if res.status == 0 else (TIME_LIMIT if res.status == 1 else FEASIBLE)
    return MipResult("highs", st, obj, bound, _gap(obj, bound), nodes, elapsed,
                     np.asarray(res.x, dtype=float), message=f"HiGHS: {res.message}")


# --- Mosek / Gurobi through Drake ---------------------------------------------------------
def _solve_commercial(prog: MathematicalProgram, name: str, time_limit: float,
                      rel_gap: float) -> MipResult:
    solver = MosekSolver() if name == "mosek" else GurobiSolver()
    options = SolverOptions()
    if name == "mosek":
        options.SetOption(solver.id(), "MSK_DPAR_OPTIMIZER_MAX_TIME", float(time_limit))
        options.SetOption(solver.id(), "MSK_DPAR_MIO_TOL_REL_GAP", float(rel_gap))
    else:
        options.SetOption(solver.id(), "TimeLimit", float(time_limit))
        options.SetOption(solver.id(), "MIPGap", float(rel_gap))
    start = time.perf_counter()
    result = solver.Solve(prog, None, options)
    elapsed = time.perf_counter() - start
    sr = result.get_solution_result()
    if sr == SolutionResult.kInfeasibleConstraints:
        return MipResult(name, INFEASIBLE, time_s=elapsed, certificate={
            "method": f"{name} reported the program infeasible", "solver": name})
    if not result.is_success():
        return MipResult(name, ERROR, time_s=elapsed, message=str(sr))
    obj = float(result.get_optimal_cost())
    x = np.asarray(result.GetSolution(prog.decision_variables()), dtype=float)
    return MipResult(name, OPTIMAL, obj, None, None, None, elapsed, x, message=str(sr))
