"""State lives only in the Context: two simulations of one diagram, interleaved in one
process, and a cloned Context each give exactly the result of one run alone."""

import dataclasses

import numpy as np
from pydrake.systems.analysis import Simulator

from panther_drake.sim.locomotion import make_locomotion_diagram
from panther_drake.sim.scenario import trot_walk

DURATION = 1.2  # s: the gait starts at 0.5 s, the command ramps from 1 s


def _simulator(handles):
    sim = Simulator(handles.diagram)
    handles.set_initial_state(sim.get_mutable_context())
    sim.Initialize()
    return sim


def _snapshot(handles, sim) -> np.ndarray:
    """The whole diagram's state (every discrete state group, the plant's included) but the
    MPC's measured solve time, a wall-clock reading."""
    context = sim.get_context()
    mpc = handles.stack.mpc
    status = mpc.GetOutputPort("status").Eval(mpc.GetMyContextFromRoot(context)).copy()
    discrete = context.get_discrete_state()
    groups = [discrete.get_vector(i).CopyToVector() for i in range(discrete.num_groups())]
    timed = [i for i, g in enumerate(groups) if g.shape == status.shape
             and np.array_equal(g, status)]
    assert len(timed) == 1
    groups[timed[0]][0] = 0.0  # STATUS_FIELDS[0] == "solve_time"
    return np.concatenate(groups)


def test_interleaved_simulations_and_a_cloned_context_equal_one_run():
    scenario = dataclasses.replace(trot_walk(), duration=DURATION).validate()
    handles = make_locomotion_diagram(scenario)
    alone = _simulator(handles)
    alone.AdvanceTo(DURATION)
    reference = _snapshot(handles, alone)

    # Stop times between the 1 ms steps: a stop on an event time (k * 1 ms) would leave
    # the Simulator a floating-point choice of whether that event is already past.
    a, b = _simulator(handles), _simulator(handles)
    for k in range(round(DURATION / 0.05)):
        a.AdvanceTo(k * 0.05 + 0.0005)
        b.AdvanceTo(k * 0.05 + 0.0255)  # out of step with a
    a.AdvanceTo(DURATION)
    b.AdvanceTo(DURATION)
    assert np.array_equal(_snapshot(handles, a), reference)
    assert np.array_equal(_snapshot(handles, b), reference)

    # A Context cloned in the middle of a run continues exactly like the original.
    c = _simulator(handles)
    c.AdvanceTo(0.7005)
    clone = Simulator(handles.diagram, c.get_context().Clone())
    clone.Initialize()
    c.AdvanceTo(DURATION)
    clone.AdvanceTo(DURATION)
    assert np.array_equal(_snapshot(handles, clone), reference)
    # The robot really walked (the test would pass trivially on a robot lying still).
    q = handles.plant.GetPositions(handles.plant.GetMyContextFromRoot(alone.get_context()))
    assert q[6] > 0.15  # the base is up
    assert reference.size > 200
