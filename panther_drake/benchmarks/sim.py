"""``panther bench sim``: realtime factor of the ``trot-walk`` scenario and where the time goes.

The full 12-DoF stack of ``panther sim trot-walk`` (SensorModel, StateEstimator,
GaitScheduler, RfMpcController at 250 Hz, SwingLegController, ContactObserver,
JointController, ActuatorFriction around the discrete SAP MultibodyPlant at 1 ms), no
Meshcat.  Each run reports the realtime factor (simulated time / wall time of
``Simulator.AdvanceTo``) and the process CPU time of the same call, with its own
"CPU realtime factor" (the better guide on a shared machine: the wall time includes
the time other jobs hold the cores).

The breakdown (one extra run) times every Python callback of the diagram's LeafSystems
(output calculations and discrete updates) in thread CPU time, exclusive of the
callbacks they trigger through ``Eval`` of an upstream port, and the MPC core
(:meth:`RfMpc.solve`) inside the RF-MPC's update; the rest of ``AdvanceTo``'s CPU time
(``cpp_rest``) is C++: the plant (SAP solve, geometry queries), the loggers, the
framework's event dispatch and the pybind11 crossings into the callbacks.  One step of
the plant alone is timed separately on the run's logged states (``plant_step_*``).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import platform
import time
from collections import defaultdict
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import Simulator

__all__ = ["bench_sim", "callback_breakdown", "plant_step_time", "run_once"]

#: Names of the Python callbacks timed by the breakdown: methods of these prefixes,
#: defined on the diagram's LeafSystem classes.
_CALLBACK_PREFIXES = ("_calc", "_update", "_initialize", "_publish")


def _scenario(name: str, duration: float):
    from panther_drake.sim.scenario import SCENARIOS

    if name not in SCENARIOS:
        raise ValueError(f"bench sim: unknown scenario {name!r}")
    scenario = SCENARIOS[name]()
    if not hasattr(scenario, "stack"):
        raise ValueError(f"bench sim: {name!r} is not a locomotion scenario")
    return dataclasses.replace(scenario, duration=float(duration)).validate()


def run_once(scenario) -> tuple[dict, object]:
    """Builds and runs a locomotion ``scenario``; returns ``(timing and metrics, handles)``.

    Only ``Simulator.AdvanceTo`` is timed (wall: ``perf_counter``; CPU: ``process_time``).
    """
    from panther_drake.sim import metrics as metrics_mod
    from panther_drake.sim.locomotion import make_locomotion_diagram
    from panther_drake.sim.run import locomotion_logs

    handles = make_locomotion_diagram(scenario)
    simulator = Simulator(handles.diagram)
    simulator.set_target_realtime_rate(0.0)
    context = simulator.get_mutable_context()
    handles.set_initial_state(context)
    simulator.Initialize()
    c0, t0 = time.process_time(), time.perf_counter()
    simulator.AdvanceTo(scenario.duration)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    handles.last_context = context
    logs = handles.logs = locomotion_logs(handles)
    out = {"wall_time_s": wall, "cpu_time_s": cpu,
           "realtime_factor": scenario.duration / wall,
           "cpu_realtime_factor": scenario.duration / cpu}
    tracking_start = min(scenario.command.ramp_end() + scenario.metrics_delay,
                         0.5 * scenario.duration)
    m = metrics_mod.locomotion_metrics(logs["t"], logs["true_body"], logs["estimate"],
                                       logs["command"], handles.nominal_height, tracking_start)
    out.update({k: m[k] for k in ("fell", "velocity_rms_error_mps", "max_abs_roll_rad",
                                  "max_abs_pitch_rad") if k in m})
    return out, handles


class _Timers:
    """Exclusive CPU time (``thread_time``: a shared machine inflates wall times) and call
    counts of wrapped callables (nesting-aware)."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[float] = []

    def wrap(self, fn: Callable, label: str) -> Callable:
        stack, total, calls, clock = self._stack, self.total, self.calls, time.thread_time

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            stack.append(0.0)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                child = stack.pop()
                total[label] += dt - child
                calls[label] += 1
                if stack:
                    stack[-1] += dt

        return timed


def _leaf_classes() -> list[type]:
    from panther_drake.systems.actuator import ActuatorFriction, MotorTorqueSpeed
    from panther_drake.systems.contact_observer import ContactObserver
    from panther_drake.systems.gait import GaitScheduler
    from panther_drake.systems.joint import JointController
    from panther_drake.systems.leg_kinematics import LegKinematics
    from panther_drake.systems.rf_mpc import RfMpcController
    from panther_drake.systems.sensors import SensorModel
    from panther_drake.systems.state_estimator import StateEstimator
    from panther_drake.systems.swing import SwingLegController

    return [SensorModel, LegKinematics, StateEstimator, GaitScheduler, SwingLegController,
            ContactObserver, JointController, MotorTorqueSpeed, ActuatorFriction,
            RfMpcController]


def callback_breakdown(scenario) -> tuple[dict, dict, object]:
    """One instrumented run: ``(timing, breakdown, handles)``.

    ``breakdown`` maps ``"Class.method"`` to ``{"ms_per_sim_s", "calls_per_sim_s",
    "us_per_call"}`` (exclusive CPU times) plus ``"python_total"`` and ``"cpp_rest"`` (the
    plant, loggers and framework: the CPU time of ``AdvanceTo`` minus the callbacks').  The class
    attributes are wrapped only while the diagram is built (Drake binds the callbacks
    then) and while it runs (the MPC core is called through its class), then restored.
    """
    from panther_drake.control.rf_mpc import RfMpc

    timers = _Timers()
    patched: list[tuple[type, str, object]] = []
    for cls in _leaf_classes():
        for name, fn in list(vars(cls).items()):
            if callable(fn) and name.startswith(_CALLBACK_PREFIXES):
                patched.append((cls, name, fn))
                setattr(cls, name, timers.wrap(fn, f"{cls.__name__}.{name}"))
    patched.append((RfMpc, "solve", RfMpc.solve))
    RfMpc.solve = timers.wrap(RfMpc.solve, "RfMpc.solve (MPC core)")
    try:
        timing, handles = run_once(scenario)
    finally:
        for cls, name, fn in patched:
            setattr(cls, name, fn)
    T = scenario.duration
    python = sum(timers.total.values())
    rows = {label: {"ms_per_sim_s": 1e3 * t / T,
                    "calls_per_sim_s": timers.calls[label] / T,
                    "us_per_call": 1e6 * t / max(timers.calls[label], 1)}
            for label, t in sorted(timers.total.items(), key=lambda kv: -kv[1])}
    rows["python_total"] = {"ms_per_sim_s": 1e3 * python / T}
    rows["cpp_rest"] = {"ms_per_sim_s": 1e3 * (timing["cpu_time_s"] - python) / T}
    return timing, rows, handles


def plant_step_time(handles, samples: int = 200) -> dict:
    """CPU time (ms) of one step of the plant alone (geometry queries, contact, SAP solve),
    from ``samples`` of the run's logged states with the logged joint torques.

    A copy of the plant (same :class:`PlantConfig`, same robot) in a diagram of its own
    is advanced by one time step from each logged state.
    """
    from pydrake.systems.framework import DiagramBuilder

    from panther_drake.sim import plant as plant_util

    builder = DiagramBuilder()
    plant, _, model = plant_util.add_quadruped(builder, handles.scenario.plant, handles.robot)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    port = plant.get_actuation_input_port(model)
    states, torques = handles.logs["state"], handles.logs["torque"]
    h = plant.time_step()
    times = []
    for k in np.linspace(0, len(states) - 1, min(samples, len(states))).astype(int):
        context.SetTime(0.0)
        plant.SetPositionsAndVelocities(plant_context, model, states[k])
        port.FixValue(plant_context, torques[k])
        simulator.Initialize()
        c0 = time.thread_time()
        simulator.AdvanceTo(h)
        times.append(time.thread_time() - c0)
    return {"plant_step_cpu_median_ms": 1e3 * float(np.median(times)),
            "plant_step_cpu_p95_ms": 1e3 * float(np.percentile(times, 95))}


def bench_sim(runs: int = 3, duration: float = 3.0, scenario: str = "trot-walk",
              breakdown: bool = True) -> dict:
    """Realtime factor of ``scenario`` (default ``trot-walk``) over ``runs`` runs of
    ``duration`` s (median, min, max) and, with ``breakdown``, where the time goes.

    Raises:
        RuntimeError: the robot fell in a run (the timing would not be representative).
    """
    if runs < 1 or not duration > 0:
        raise ValueError("bench sim: runs must be >= 1 and duration > 0")
    sc = _scenario(scenario, duration)
    load0 = os.getloadavg()
    rows = []
    for _ in range(runs):
        timing, handles = run_once(sc)
        if timing["fell"]:
            raise RuntimeError(f"bench sim: the robot fell in {scenario}; the benchmark is "
                               "invalid")
        rows.append(timing)

    def stats(key: str) -> dict:
        values = [r[key] for r in rows]
        return {"median": float(np.median(values)), "min": float(np.min(values)),
                "max": float(np.max(values))}

    out = {"scenario": scenario, "sim_time_s": float(duration), "runs": runs,
           "plant_time_step_s": sc.plant.time_step, "mpc_rate_hz": sc.mpc.rate,
           "realtime_factor": stats("realtime_factor"),
           "cpu_realtime_factor": stats("cpu_realtime_factor"),
           "wall_time_s": stats("wall_time_s"), "cpu_time_s": stats("cpu_time_s"),
           "metrics_first_run": {k: rows[0][k] for k in
                                 ("fell", "velocity_rms_error_mps", "max_abs_roll_rad",
                                  "max_abs_pitch_rad") if k in rows[0]}}
    # The headline ratio: the whole stack's CPU per simulated step over one step of the
    # plant alone, measured in this run (machines differ; ratios compare).
    out.update(plant_step_time(handles))
    steps = duration / sc.plant.time_step
    out["stack_over_plant_step"] = (out["cpu_time_s"]["median"] / steps
                                    / (1e-3 * out["plant_step_cpu_median_ms"]))
    if breakdown:
        timing, table, _ = callback_breakdown(sc)
        out["breakdown_cpu_time_s"] = timing["cpu_time_s"]
        out["breakdown_ms_per_sim_s"] = table
    out["load_average_1_5_15_start"] = [round(x, 2) for x in load0]
    out["load_average_1_5_15_end"] = [round(x, 2) for x in os.getloadavg()]
    out["cpus"] = os.cpu_count()
    out["machine"] = f"{platform.machine()} {platform.processor() or ''}".strip()
    out["python"] = platform.python_version()
    return out
