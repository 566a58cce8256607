"""``panther bench mpc``: the full RF-MPC step (linearize + assemble + solve).

The MPC problems are recorded from a real trot rollout (the ``trot`` study:
Table B.1, Sim. TrotWalk, SRB model at 1 ms, MPC at 100 Hz), for horizons
N = 6 and N = 10, and each recorded step is then re-solved by every QP back
end; the median and 95th percentile of the wall time of
:meth:`~panther_drake.control.rf_mpc.RfMpc.solve` are reported, with the
largest force difference to the default back end (daqp) as a sanity check.
Wall time is inflated on a loaded machine; the process CPU time
(``time.process_time``, one thread with ``OMP_NUM_THREADS=1``) is reported
beside it.

For the default back end a second pass times the stages of the step separately
(CPU medians): linearize + assemble (:meth:`RfMpc.build`), condense
(:func:`~panther_drake.control.mpc_qp.condense`), the QP solve
(:meth:`~panther_drake.control.qp.QpSolver.solve` of the condensed problem), DAQP's own
``daqp.solve`` on the arrays the back end hands it (prepared beforehand; the second solve
of the problem, its data in cache), and the whole step; ``step_over_qp`` and
``step_over_daqp`` are the ratios of the medians of the whole step and of those two, all
measured in that pass (the figures of merit of the step's overhead).

The robot is Panther's model (:func:`~panther_drake.robots.loading.panther_model`): its
single rigid body (:meth:`~panther_drake.dynamics.srb.SrbParams.from_model`) and nominal
CoM height (:func:`~panther_drake.studies.common.nominal_com`).

``compile`` times the first MPC step and the first SRB integrator step of a fresh
process, once with an empty numba cache (everything compiles, as after deleting the
package's ``__pycache__/*.nbi``, ``*.nbc``) and once right after (the cache is loaded).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from panther_drake.control.gait import GaitSchedule
from panther_drake.control.mpc_qp import condense
from panther_drake.control.qp import QP_SOLVERS
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.dynamics.srb import SrbParams
from panther_drake.reference.trot import TrotReference
from panther_drake.robots.loading import panther_model
from panther_drake.studies.common import nominal_com, rest_state
from panther_drake.studies.srb_runner import SrbRunConfig, nominal_feet, run_srb

__all__ = ["bench_mpc", "first_step_times", "record_trot_problems"]


class _Recorder:
    """Wraps an MPC and records every (x, u_op, reference) it is asked to solve."""

    def __init__(self, mpc: RfMpc) -> None:
        self.mpc = mpc
        self.config = mpc.config
        self.calls: list = []

    def solve(self, x, u_op, ref, previous=None):
        self.calls.append((x.copy(), np.asarray(u_op).copy(), ref))
        return self.mpc.solve(x, u_op, ref, previous)


def record_trot_problems(horizon: int, steps: int = 500) -> list:
    """MPC problems of Panther's trot rollout (``steps`` MPC ticks at 100 Hz)."""
    model = panther_model()
    prm = SrbParams.from_model(model)
    p0 = nominal_com(model)
    rec = _Recorder(RfMpc(table_b1("trot", horizon=horizon), prm))  # Table B.1, Sim. TrotWalk
    log = run_srb(rec, TrotReference(mass=prm.mass, p0=tuple(p0)), GaitSchedule.trot(),
                  rest_state(p0), nominal_feet(model, p0), model,
                  SrbRunConfig(t_final=steps / 100.0), params=prm)
    if log.fell:
        raise RuntimeError("bench mpc: the trot rollout fell; the benchmark is invalid")
    return rec.calls[:steps]


def bench_mpc(runs: int = 1, steps: int = 500, horizons: tuple[int, ...] = (6, 10),
              compile_time: bool = True) -> dict:
    """Times :meth:`RfMpc.solve` per back end on recorded trot problems.

    ``runs`` passes over the ``steps`` recorded problems; statistics are over
    all ``runs * steps`` solves.  ``compile_time`` adds the first-step times of a
    cold and a warm numba cache (two subprocesses; see the module docstring).
    """
    prm = SrbParams.from_model(panther_model())
    results: dict = {"steps": steps, "runs": runs, "machine": platform.machine(),
                     "python": platform.python_version()}
    for N in horizons:
        problems = record_trot_problems(N, steps)
        plans = {}
        for solver in QP_SOLVERS:
            mpc = RfMpc(table_b1("trot", horizon=N, solver=solver), prm)
            times, cpu, qp_times, fails, us = [], [], [], 0, []
            for _ in range(runs):
                prev = None
                for x, u_op, ref in problems:
                    c0, t0 = time.process_time(), time.perf_counter()
                    sol = mpc.solve(x, u_op, ref, prev)
                    times.append(time.perf_counter() - t0)
                    cpu.append(time.process_time() - c0)
                    qp_times.append(sol.qp_time)
                    fails += not sol.success
                    us.append(sol.u)
                    prev = sol
            plans[solver] = np.array(us)
            results[f"N{N}_{solver}"] = {
                "step_median_ms": float(np.median(times) * 1e3),
                "step_p95_ms": float(np.percentile(times, 95) * 1e3),
                "step_cpu_median_ms": float(np.median(cpu) * 1e3),
                "step_cpu_p95_ms": float(np.percentile(cpu, 95) * 1e3),
                "qp_median_ms": float(np.median(qp_times) * 1e3),
                "failures": int(fails),
                "qp_vars_median": int(np.median([3 * ref.contact.sum() for _, _, ref in
                                                 problems])),
            }
        for solver in QP_SOLVERS:
            results[f"N{N}_{solver}"]["max_force_diff_to_daqp_N"] = float(
                np.abs(plans[solver] - plans["daqp"]).max())
        results[f"N{N}_daqp"]["stages_cpu_median_ms"] = _stage_times(N, problems, runs)
    if compile_time:
        results["compile"] = _compile_times()
    return results


def _stage_times(N: int, problems: list, runs: int) -> dict:
    """CPU medians (ms) of the stages of the default step, in their usual order, DAQP's
    own solve, and the ratios of the whole step to the QP solve and to DAQP's."""
    mpc = RfMpc(table_b1("trot", horizon=N), SrbParams.from_model(panther_model()))
    daqp_solve, daqp_arguments = mpc.qp_solver.daqp.solve, mpc.qp_solver.daqp_arguments
    stages: dict[str, list[float]] = {"build": [], "condense": [], "qp": [], "daqp": [],
                                      "total": []}
    clock = time.process_time
    for _ in range(runs):
        for x, u_op, ref in problems:
            c0 = clock()
            h, _, _ = mpc.build(x, u_op, ref)
            c1 = clock()
            cq = condense(h)
            c2 = clock()
            mpc.qp_solver.solve(cq.qp)
            c3 = clock()
            q = cq.qp
            args = daqp_arguments(q.H, q.f, q.A, q.lb, q.ub)
            c4 = clock()
            daqp_solve(*args)
            c5 = clock()
            mpc.solve(x, u_op, ref)  # the whole step once more
            stages["build"].append(c1 - c0)
            stages["condense"].append(c2 - c1)
            stages["qp"].append(c3 - c2)
            stages["daqp"].append(c5 - c4)
            stages["total"].append(clock() - c5)
    med = {k: float(np.median(v) * 1e3) for k, v in stages.items()}
    med["rest"] = med["total"] - med["build"] - med["condense"] - med["qp"]
    med["step_over_qp"] = med["total"] / med["qp"]
    med["step_over_daqp"] = med["total"] / med["daqp"]
    return med


def first_step_times() -> dict:
    """Wall times (s) of the first MPC step (Table B.1 trot, a standing reference; the
    construction of the :class:`RfMpc` included) and of the second, the first and second
    SRB integrator step of this process, and their total ``steps_s``."""
    from panther_drake.control.rf_mpc import MpcReference
    from panther_drake.dynamics.srb import srb_step

    model = panther_model()
    t1 = time.perf_counter()
    prm = SrbParams.from_model(model)
    cfg = table_b1("trot")
    p0 = nominal_com(model)
    N, feet = cfg.horizon, nominal_feet(model, p0)
    weight = np.tile([0.0, 0.0, prm.mass * prm.gravity / 4], 4)
    ref = MpcReference(p=np.tile(p0, (N + 1, 1)), v=np.zeros((N + 1, 3)),
                       R=np.tile(np.eye(3), (N + 1, 1, 1)), w=np.zeros((N + 1, 3)),
                       u=np.tile(weight, (N, 1)), contact=np.ones((N, 4), bool),
                       p_feet=np.tile(feet, (N, 1, 1)))
    x = rest_state(p0)
    out = {}
    t2 = time.perf_counter()
    mpc = RfMpc(cfg, prm)  # looks its compiled calls up (compiles them on a cold cache)
    for key, fn in (("mpc_step", lambda: mpc.solve(x, weight, ref)),
                    ("srb_step", lambda: srb_step(x, weight, feet, prm, 1e-3))):
        fn()
        t3 = time.perf_counter()
        fn()
        out[f"first_{key}_s"] = t3 - t2
        out[f"second_{key}_s"] = time.perf_counter() - t3
        t2 = time.perf_counter()
    out["steps_s"] = time.perf_counter() - t1
    return out


def _compile_times() -> dict:
    """:func:`first_step_times` in a process with an empty numba cache (everything
    compiles), then in one that loads what it wrote.  The cache is a temporary
    ``NUMBA_CACHE_DIR``: the package's own ``__pycache__`` is left alone."""
    code = ("import json, time; t = time.perf_counter(); "
            "from panther_drake.benchmarks.mpc import first_step_times; "
            "d = first_step_times(); d['import_s'] = time.perf_counter() - t - d['steps_s']; "
            "print(json.dumps(d))")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for name in ("cold_cache", "warm_cache"):
            run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True, env=env)
            out[name] = json.loads(run.stdout.strip().splitlines()[-1])
    return out
