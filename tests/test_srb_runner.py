"""SRB runner pieces: gait schedule, foot placement (2.17), pushes, a short trot."""

from __future__ import annotations

import numpy as np
import pytest

from panther_drake.control.foot_placement import foot_placement
from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.dynamics.srb import SrbParams
from panther_drake.reference.trot import PoseReference, TrotReference, weight_split
from panther_drake.sim.srb_runner import Push, SrbRunConfig, nominal_feet, run_srb
from panther_drake.studies.common import rest_state


def test_trot_schedule_pairs_and_timing():
    g = GaitSchedule.trot()  # Table B.1: T_st 0.3, T_sw 0.15
    assert g.period == pytest.approx(0.45)
    # FL+HR and FR+HL move together, half a period apart.
    for t in np.linspace(0, 2, 401):
        c = g.contact(t)
        assert c[0] == c[3] and c[1] == c[2]
    ts = np.arange(0, 0.45, 1e-3)
    frac = np.mean([g.contact(t)[0] for t in ts])
    assert frac == pytest.approx(0.3 / 0.45, abs=3e-3)
    assert g.contact(0.31).tolist() == [False, True, True, False]
    assert g.stance_start(0.5, 0) == pytest.approx(0.45)


def test_bound_has_two_flight_phases():
    g = GaitSchedule.bound()  # Table B.1: T_st 0.1, T_sw 0.16
    ts = np.arange(0, g.period, 1e-4)
    flight = np.mean([not g.contact(t).any() for t in ts])
    assert flight == pytest.approx(2 * 0.03 / 0.26, abs=2e-3)


def test_foot_placement_2_17():
    p = foot_placement(np.array([0.15, 0.1, 0.2]), np.array([0.6, 0, 0]), np.array([0.5, 0, 0]),
                       0.3, 0.2)
    expect = 0.15 + 0.15 * 0.5 + np.sqrt(0.2 / 9.81) * 0.1
    assert p == pytest.approx([expect, 0.1, 0.0])
    far = foot_placement(np.zeros(3), np.array([5.0, 0, 0]), np.zeros(3), 0.3, 0.2)
    assert far[0] == pytest.approx(0.15)  # clipped
    with pytest.raises(ValueError):
        foot_placement(np.zeros(2), np.zeros(3), np.zeros(3), 0.3, 0.2)


def test_weight_split_3_46():
    u = weight_split(np.array([1, 0, 0, 1]), 5.5)
    assert u.reshape(4, 3)[:, 2] == pytest.approx([5.5 * 9.81 / 2, 0, 0, 5.5 * 9.81 / 2])
    assert np.all(weight_split(np.zeros(4), 5.5) == 0)


def test_trot_reference_ramp():
    ref = TrotReference(v_target=(0.5, 0, 0), accel=0.5)
    p, v, _, _ = ref.state(0.5)
    assert v[0] == pytest.approx(0.25) and p[0] == pytest.approx(0.0625)
    p, v, _, _ = ref.state(2.0)
    assert v[0] == pytest.approx(0.5) and p[0] == pytest.approx(0.25 + 0.5)


def test_push_is_a_half_sine_at_a_body_point():
    push = Push(t_start=1.0, duration=0.2, peak=(0.0, 27.0, 0.0), point_B=(0.15, -0.05, 0.0))
    assert push.force(1.1) == pytest.approx([0, 27.0, 0])
    assert np.all(push.force(0.9) == 0) and np.all(push.force(1.3) == 0)
    w = push.wrench(1.1, np.eye(3))
    assert w[3:] == pytest.approx(np.cross([0.15, -0.05, 0], [0, 27, 0]))


def test_standing_rejects_a_push():
    """Four feet, 27 N lateral push for 0.1 s: the body returns within 1 cm."""
    prm = SrbParams.panther()
    p0 = np.array([0, 0, 0.2])
    log = run_srb(RfMpc(table_b1("trot"), prm), PoseReference(p=p0), GaitSchedule.stand(),
                  rest_state(p0), nominal_feet(p0), prm,
                  SrbRunConfig(t_final=1.0, push=Push(0.2, 0.1, (0.0, 27.0, 0.0))))
    dev = np.linalg.norm(log.position_error(), axis=1)
    assert not log.fell
    assert dev.max() > 2e-3  # the push did move it
    assert dev[-1] < 1e-2
