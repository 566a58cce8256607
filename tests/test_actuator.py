"""Tests for the gearbox (Section 2.2, Table 2.2) and friction model (2.20)-(2.21)."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest

from panther_drake.robots.actuator import (
    GEAR_RATIO,
    J_OUT,
    PANTHER_GEARBOX,
    FrictionParams,
    GearboxParams,
    GearTeethBounds,
    actuator_output,
    design_gear_teeth,
    enumerate_gear_teeth,
    friction_compensation,
    friction_torque,
    gear_ratio_from_radii,
    gear_ratio_from_teeth,
    gearbox_report,
    input_inertia,
    output_inertia,
    saturation,
    thesis_bounds,
)

TABLE_J_OUT = {"abad": 1.40e-3, "hip": 1.19e-3, "knee": 1.06e-3}  # Table 2.2

OTHER_BOUNDS = GearTeethBounds(
    r_sun=(3.0e-3, 8.0e-3),
    r_planet1=(5.0e-3, 15.0e-3),
    r_planet2=(3.0e-3, 9.0e-3),
    r_max=30.0e-3,
    module=0.5e-3,
)


def _brute_force(gd: float, bounds: GearTeethBounds) -> list[tuple[Fraction, tuple[int, ...]]]:
    """Independent pure-python enumeration of (2.8), exact, sorted by error."""
    (s_lo, s_hi), (a_lo, a_hi), (b_lo, b_hi), outer = bounds.teeth_ranges()
    out = []
    for ns in range(s_lo, s_hi + 1):
        for n1 in range(a_lo, a_hi + 1):
            if ns + 2 * n1 > outer:
                continue
            for n2 in range(b_lo, b_hi + 1):
                gr = Fraction((ns + n1) * (n1 + n2), ns * n2)
                out.append((abs(gr - Fraction(gd)), (ns, n1, n2)))
    out.sort()
    return out


# --- gear ratio (2.6) ---------------------------------------------------------------------------


def test_gear_ratio_from_teeth_thesis() -> None:
    gr = gear_ratio_from_teeth(12, 53, 16)
    assert gr == pytest.approx(65 / 12 * 69 / 16, rel=1e-15)
    assert gr == pytest.approx(23.36, rel=1e-3)
    assert GEAR_RATIO == 23.36


def test_gear_ratio_from_radii_thesis() -> None:
    assert gear_ratio_from_radii(2.4e-3, 10.6e-3, 3.2e-3) == pytest.approx(23.36, rel=1e-3)
    assert PANTHER_GEARBOX.gear_ratio == pytest.approx(23.359375, rel=1e-12)
    assert PANTHER_GEARBOX.r_s + PANTHER_GEARBOX.r_p1 == pytest.approx(PANTHER_GEARBOX.r_c)
    assert PANTHER_GEARBOX.teeth() == (12, 53, 16, 81)


def test_gear_ratio_bad_input() -> None:
    with pytest.raises(ValueError):
        gear_ratio_from_teeth(0, 53, 16)
    with pytest.raises(ValueError):
        gear_ratio_from_teeth(12.0, 53, 16)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        gear_ratio_from_radii(-1e-3, 1e-2, 3e-3)


# --- inertia (2.12) -----------------------------------------------------------------------------


@pytest.mark.parametrize("module", ["abad", "hip", "knee"])
def test_output_inertia_matches_table(module: str) -> None:
    j_out = output_inertia(PANTHER_GEARBOX, module)
    assert j_out == pytest.approx(TABLE_J_OUT[module], rel=1e-2)
    assert J_OUT[module] == TABLE_J_OUT[module]
    assert PANTHER_GEARBOX.J_out_table[module] == TABLE_J_OUT[module]
    assert j_out == pytest.approx(
        PANTHER_GEARBOX.gear_ratio**2 * input_inertia(PANTHER_GEARBOX, module)
    )


def test_input_inertia_hand_values() -> None:
    # Hand evaluation of (2.12) with Table 2.2 (ABAD): 1.17e-6 + 1.2549e-6 + 1.3517e-7.
    assert input_inertia(PANTHER_GEARBOX, "abad") == pytest.approx(2.56011e-6, rel=1e-4)
    assert output_inertia(PANTHER_GEARBOX, "A") == pytest.approx(1.39695e-3, rel=1e-4)
    assert output_inertia(PANTHER_GEARBOX, "K") == pytest.approx(1.06177e-3, rel=1e-4)
    with pytest.raises(ValueError):
        input_inertia(PANTHER_GEARBOX, "wrist")


def test_gearbox_params_validation() -> None:
    with pytest.raises(ValueError):
        GearboxParams(r_s=0.0)
    with pytest.raises(ValueError):
        GearboxParams(J_s={"abad": 1e-6})


# --- gear-teeth integer program (2.8) -----------------------------------------------------------


def test_thesis_design_is_unique_optimum_of_bounds() -> None:
    ranked = _brute_force(23.36, thesis_bounds())
    assert ranked[0][1] == (12, 53, 16)
    assert ranked[1][0] - ranked[0][0] > Fraction(1, 10_000)


def test_integer_program_thesis_design() -> None:
    design = design_gear_teeth(23.36, thesis_bounds())
    assert design.teeth == (12, 53, 16, 81)
    assert design.solver == "scip"
    assert design.status == "optimal"
    assert design.gear_ratio == pytest.approx(23.359375, rel=1e-12)
    assert design.error == pytest.approx(6.25e-4, rel=1e-9)
    assert design.solve_time_s > 0.0


def test_enumeration_thesis_design() -> None:
    design = enumerate_gear_teeth(23.36, thesis_bounds())
    assert design.teeth == (12, 53, 16, 81)
    assert design.solver == "enumeration"
    assert design.n_candidates == len(_brute_force(23.36, thesis_bounds()))
    assert design_gear_teeth(23.36, solver="enumeration").teeth == design.teeth


@pytest.mark.parametrize("bounds", [thesis_bounds(), OTHER_BOUNDS], ids=["thesis", "other"])
@pytest.mark.parametrize("ratio", [6.0, 10.0, 17.3, 30.0])
def test_integer_program_matches_enumeration(ratio: float, bounds: GearTeethBounds) -> None:
    ip = design_gear_teeth(ratio, bounds)
    enum = enumerate_gear_teeth(ratio, bounds)
    assert ip.status == "optimal"
    assert ip.error == pytest.approx(enum.error, abs=1e-9)
    best = _brute_force(ratio, bounds)[0][0]
    assert enum.error == pytest.approx(float(best), abs=1e-15)
    # The IP's design is feasible and its reported numbers are consistent with its teeth.
    (s_lo, s_hi), (a_lo, a_hi), (b_lo, b_hi), outer = bounds.teeth_ranges()
    assert s_lo <= ip.n_sun <= s_hi and a_lo <= ip.n_planet1 <= a_hi
    assert b_lo <= ip.n_planet2 <= b_hi and ip.n_sun + 2 * ip.n_planet1 <= outer
    assert ip.n_ring == ip.n_sun + ip.n_planet1 + ip.n_planet2
    gr = gear_ratio_from_teeth(ip.n_sun, ip.n_planet1, ip.n_planet2)
    assert ip.gear_ratio == gr and ip.error == pytest.approx(abs(gr - ratio), abs=1e-12)


@pytest.mark.parametrize("ratio", [1.0, 0.5, -3.0, math.nan, math.inf])
def test_bad_ratio_raises(ratio: float) -> None:
    with pytest.raises(ValueError, match="gear ratio"):
        design_gear_teeth(ratio, thesis_bounds())
    with pytest.raises(ValueError, match="gear ratio"):
        enumerate_gear_teeth(ratio, thesis_bounds())


def test_bad_bounds_raise() -> None:
    with pytest.raises(ValueError, match="r_sun"):
        GearTeethBounds((4e-3, 2e-3), (6e-3, 12e-3), (2.4e-3, 6e-3), 24e-3, 0.4e-3)
    with pytest.raises(ValueError, match="module"):
        GearTeethBounds((2e-3, 4e-3), (6e-3, 12e-3), (2.4e-3, 6e-3), 24e-3, 0.0)
    with pytest.raises(ValueError, match="r_planet2"):
        GearTeethBounds((2e-3, 4e-3), (6e-3, 12e-3), (2.4e-3, math.nan), 24e-3, 0.4e-3)
    # No integer teeth: 2 r / m in [10.25, 10.75].
    no_teeth = GearTeethBounds((2.05e-3, 2.15e-3), (6e-3, 12e-3), (2.4e-3, 6e-3), 24e-3, 0.4e-3)
    infeasible = GearTeethBounds((2e-3, 4e-3), (6e-3, 12e-3), (2.4e-3, 6e-3), 10e-3, 0.4e-3)
    for solve in (design_gear_teeth, enumerate_gear_teeth):
        with pytest.raises(ValueError, match="r_sun"):
            solve(23.36, no_teeth)
        with pytest.raises(ValueError, match="r_max"):
            solve(23.36, infeasible)
    with pytest.raises(ValueError, match="solver"):
        design_gear_teeth(23.36, thesis_bounds(), solver="gurobi")


def test_gearbox_report_serializable() -> None:
    report = gearbox_report()
    json.dumps(report)
    assert report["integer_program"]["n_sun"] == 12
    assert report["enumeration"]["n_ring"] == 81
    assert report["same_optimum_error"] is True
    assert report["gear_ratio_from_teeth"] == pytest.approx(23.36, rel=1e-3)
    for module, row in report["inertia"].items():
        assert abs(row["rel_error"]) < 1e-2
        assert row["J_out_table"] == TABLE_J_OUT[module]


# --- friction (2.20)-(2.21) ---------------------------------------------------------------------


def test_saturation_values() -> None:
    assert saturation(0.25, 0.5) == pytest.approx(0.5)
    assert saturation(-0.1, 0.5) == pytest.approx(-0.2)
    assert saturation(0.5, 0.5) == 1.0
    assert saturation(-0.5, 0.5) == -1.0
    assert saturation(-3.0, 0.5) == -1.0
    assert saturation(7.0, 0.5) == 1.0
    assert saturation(0.0, 0.5) == 0.0
    assert isinstance(saturation(0.1, 0.5), float)
    with pytest.raises(ValueError):
        saturation(0.1, 0.0)


def test_friction_compensation_hand_values() -> None:
    # (c1 + c2 tau) sat(omega), middle branch omega / omega_thr.
    assert friction_compensation(0.25, 2.0, 0.05, 0.05, 0.5) == pytest.approx(0.075)
    assert friction_compensation(1.0, -1.0, 0.05, 0.05, 0.5) == pytest.approx(0.0)
    assert friction_compensation(-2.0, 3.0, 0.1, 0.02, 0.5) == pytest.approx(-0.16)
    assert friction_compensation(0.0, 5.0, 0.1, 0.02, 0.5) == 0.0
    params = FrictionParams()
    assert params.compensation(0.1, 1.0) == pytest.approx((0.05 + 0.05) * 0.2)


def test_friction_vectorized_continuous_and_odd() -> None:
    rng = np.random.default_rng(0)
    omega = rng.uniform(-2.0, 2.0, size=(4, 5))
    tau = rng.uniform(-3.0, 3.0, size=(4, 5))
    tf = friction_compensation(omega, tau, 0.08, 0.03, 0.4)
    assert isinstance(tf, np.ndarray) and tf.shape == (4, 5)
    np.testing.assert_allclose(friction_compensation(-omega, tau, 0.08, 0.03, 0.4), -tf)
    for i, j in np.ndindex(omega.shape):
        assert tf[i, j] == pytest.approx(
            friction_compensation(float(omega[i, j]), float(tau[i, j]), 0.08, 0.03, 0.4)
        )
    # Broadcasting a velocity sweep against one torque.
    sweep = friction_compensation(np.linspace(-1, 1, 9), 1.0, 0.08, 0.03, 0.4)
    assert sweep.shape == (9,)
    # Continuity at +-omega_thr.
    for w in (0.4, -0.4):
        lo = friction_compensation(w - 1e-9, 2.0, 0.08, 0.03, 0.4)
        hi = friction_compensation(w + 1e-9, 2.0, 0.08, 0.03, 0.4)
        assert abs(hi - lo) < 1e-8
        assert abs(friction_compensation(w, 2.0, 0.08, 0.03, 0.4)) == pytest.approx(0.14)


def test_friction_params_validation() -> None:
    with pytest.raises(ValueError):
        FrictionParams(omega_thr=-1.0)
    with pytest.raises(ValueError):
        FrictionParams(c1=math.nan)


def test_friction_torque_is_the_scalar_law() -> None:
    # (c1 + c2 load) sat(omega): each branch of (2.21).
    assert friction_torque(0.25, 2.0, 0.05, 0.05, 0.5) == pytest.approx(0.075, rel=1e-15)
    assert friction_torque(-3.0, 2.0, 0.05, 0.05, 0.5) == pytest.approx(-0.15, rel=1e-15)
    assert friction_torque(3.0, -2.0, 0.05, 0.05, 0.5) == pytest.approx(-0.05, rel=1e-15)
    assert friction_torque(0.0, 5.0, 0.1, 0.02, 0.5) == 0.0
    rng = np.random.default_rng(3)
    for omega, load in rng.uniform(-2.0, 2.0, size=(20, 2)):
        assert friction_torque(omega, load, 0.08, 0.03, 0.4) == friction_compensation(
            omega, load, 0.08, 0.03, 0.4)


def test_actuator_output_is_dissipative_and_odd() -> None:
    """The plant-side friction ``tau - (c1 + c2 |tau|) sat(omega)`` never adds energy
    (``(tau_out - tau) omega <= 0``), is odd in ``(tau, omega)``, equals ``tau`` minus the
    printed (2.20) where ``tau >= 0`` (the printed ``c2 tau sat`` is not odd: for
    ``tau < 0`` its load term has the other sign), and at rest delivers the command."""
    rng = np.random.default_rng(4)
    tau = rng.uniform(-3.0, 3.0, 200)
    omega = rng.uniform(-2.0, 2.0, 200)
    out = actuator_output(tau, omega, 0.08, 0.03, 0.4)
    assert np.all((out - tau) * omega <= 0.0)
    assert np.any((out - tau) * omega < -1e-3)
    np.testing.assert_array_equal(actuator_output(-tau, -omega, 0.08, 0.03, 0.4), -out)
    np.testing.assert_allclose(out, tau - friction_compensation(omega, np.abs(tau), 0.08, 0.03,
                                                                0.4), rtol=1e-14, atol=1e-15)
    positive = tau >= 0
    np.testing.assert_allclose(out[positive], tau[positive] - friction_compensation(
        omega[positive], tau[positive], 0.08, 0.03, 0.4), rtol=1e-14)
    negative_driving = (tau < 0) & (omega < -0.4)
    assert np.count_nonzero(negative_driving) > 10
    printed = tau - friction_compensation(omega, tau, 0.08, 0.03, 0.4)
    np.testing.assert_allclose(out[negative_driving] - printed[negative_driving],
                               2 * 0.03 * np.abs(tau[negative_driving]), rtol=1e-12)
    np.testing.assert_array_equal(actuator_output(tau, np.zeros(200), 0.08, 0.03, 0.4), tau)
    with pytest.raises(ValueError, match="actuator: joint torques or joint speeds contain"):
        actuator_output(np.array([np.nan]), np.zeros(1), 0.08, 0.03, 0.4)
