"""The twist jump off a slope (Section 3.3.3, Fig. 3.5) on the full plant with the
estimator and the observer in the loop: the RF-MPC keeps |e_R| of (3.44) below 0.3 rad in
stance at 45 deg and at the 53.6 deg perturbation (slow); the flight is left to itself and
the landing is not reached (a strict xfail with the reason); bad input."""

import pytest

from panther_drake.sim.scenario import ScenarioError, TwistJumpScenario, named_scenario


def test_bad_slopes_are_one_line_errors():
    with pytest.raises(ScenarioError, match=r"slope_deg must be in \[30, 60\] deg"):
        TwistJumpScenario(slope_deg=75.0).validate()
    with pytest.raises(ScenarioError, match="slope_mu"):
        TwistJumpScenario(slope_mu=0.0).validate()
    with pytest.raises(ScenarioError, match="has no stage-height"):
        named_scenario("twist-jump", stage_height=0.1)
    assert named_scenario("twist-jump", slope_deg=53.6).slope_deg == 53.6


@pytest.fixture(scope="module", params=[45.0, 53.6])
def run(request):
    from panther_drake.sim.run import simulate_twist_jump

    return simulate_twist_jump(TwistJumpScenario(slope_deg=request.param))[0]


@pytest.mark.slow
def test_rf_mpc_tracks_the_stance_on_the_full_plant(run):
    assert run["mpc_fallbacks"] == 0
    assert run["peak_e_R_stance_rad"] < 0.3  # Section 3.3.3 / Fig. 3.5 (c)
    assert run["peak_e_p_stance_m"] < 0.1
    assert run["min_kappa_inv_hind_stance"] < 0.1  # near the singularity in contact


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the flight is uncontrolled: in the hind stance the "
                   "MPC asks up to 170 N of each hind foot and 16 % of the hind legs' torques "
                   "sit at Table 2.1's limits, |e_R| leaves at 0.25 rad and the 0.3 s flight "
                   "takes it beyond 1.4 rad: the robot lands on its side")
def test_lands_upright(run):
    assert run["landed_upright"]
