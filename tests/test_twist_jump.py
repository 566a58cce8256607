"""Twisting-jump TO (Section 3.3.5): the AutoDiff model, its gradients, the cache."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from panther_drake.reference.twist_jump import (
    _initial_guess,
    _outputs,
    optimize_twist_jump,
    rollout_generic,
    simulate_jump,
)
from panther_drake.robots.loading import panther_model
from panther_drake.robots.panther import LEG_NAMES, PantherParams
from panther_drake.studies.srb_runner import srb_params
from panther_drake.studies.twist_jump import jump_setup

MODEL = panther_model()
SETUP = jump_setup(MODEL)
PARAMS = srb_params(MODEL)


def test_the_reference_cores_load_no_drake_systems_no_sim_and_no_urdf():
    """reference/ is a pure core (layer 1): importing it loads neither pydrake.systems nor
    pydrake.multibody, nor the simulation layer, nor the URDF loader."""
    code = ("import sys\n"
            "import panther_drake.reference.twist_jump, panther_drake.reference.trot\n"
            "import panther_drake.reference.bounding\n"
            "bad = [m for m in ('pydrake.systems', 'pydrake.multibody', 'panther_drake.sim',\n"
            "                   'panther_drake.studies', 'panther_drake.robots.loading')\n"
            "       if m in sys.modules]\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""


def test_the_setup_is_the_models():
    """Hips (relative to the CoM), leg reach and CoM height come from the model; the
    initial feet stand on the slope plane below the hips."""
    p = PantherParams()
    expect = np.array([p.hip_position(n) for n in LEG_NAMES])
    np.testing.assert_allclose(SETUP.hips_B, expect, atol=1e-9)
    assert SETUP.leg_reach == pytest.approx(p.thigh_length + p.shank_length, abs=1e-12)
    assert SETUP.height == pytest.approx(p.nominal_height, abs=1e-9)
    x0, feet, R0 = SETUP.initial_state()
    n = SETUP.frame[2]
    np.testing.assert_allclose(feet @ n, 0.0, atol=1e-9)
    hips_W = x0[0:3] + np.asarray(SETUP.hips_B) @ R0.T
    np.testing.assert_allclose(np.linalg.norm(hips_W - feet, axis=1), SETUP.height,
                               atol=1e-9)


def _z() -> np.ndarray:
    z = _initial_guess(SETUP, PARAMS)
    z[0:12:3] += 5.0  # some along-slope push so the body rotates
    z[18:24:3] += [8.0, -3.0]
    return z


def test_generic_rollout_matches_the_rkmk4_simulation():
    z = _z()
    P, _, R, W = rollout_generic(z, SETUP, PARAMS)
    _, X, _ = simulate_jump(z, SETUP, PARAMS, dt=1e-3)
    idx = np.arange(0, X.shape[0], 10)
    np.testing.assert_allclose(P, X[idx, 0:3], atol=1e-9)
    np.testing.assert_allclose(R, X[idx, 6:15].reshape(-1, 3, 3, order="F"), atol=1e-4)
    np.testing.assert_allclose(W, X[idx, 15:18], atol=1e-3)
    assert np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max() < 1e-5


def test_autodiff_gradient_matches_central_differences():
    z = _z()
    J = ExtractGradient(_outputs(InitializeAutoDiff(z).reshape(-1), SETUP, PARAMS))
    h = 1e-5
    for j in (2, 3, 19, 22):  # normal/along-slope forces of both phases
        e = np.zeros(24)
        e[j] = h
        fd = (_outputs(z + e, SETUP, PARAMS) - _outputs(z - e, SETUP, PARAMS)) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-8)


def test_cache_round_trip_and_bad_solver(tmp_path):
    a = optimize_twist_jump(SETUP, PARAMS, solver="ipopt", max_iter=2, cache_dir=tmp_path)
    assert not a.from_cache and len(list(tmp_path.glob("twist_jump_to_*.npz"))) == 1
    b = optimize_twist_jump(SETUP, PARAMS, solver="ipopt", max_iter=2, cache_dir=tmp_path)
    assert b.from_cache and b.status == a.status
    np.testing.assert_array_equal(a.z, b.z)
    c = optimize_twist_jump(dataclasses.replace(SETUP, slope_deg=50.0), PARAMS,
                            solver="ipopt", max_iter=2, cache_dir=tmp_path)
    assert not c.from_cache  # another key
    d = optimize_twist_jump(dataclasses.replace(SETUP, leg_reach=0.9 * SETUP.leg_reach),
                            PARAMS, solver="ipopt", max_iter=2, cache_dir=tmp_path)
    assert not d.from_cache  # another robot, another key
    with pytest.raises(ValueError, match="solver"):
        optimize_twist_jump(SETUP, PARAMS, solver="fmincon", cache_dir=tmp_path)
