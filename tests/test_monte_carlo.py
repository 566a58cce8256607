"""The Monte-Carlo study: its perturbation model, the Wilson interval, the Dask and the
in-process paths, streaming and resume, the command line's bad input."""

import dataclasses
import json

import numpy as np
import pytest

from panther_drake.cli import main
from panther_drake.sim import monte_carlo as mc
from panther_drake.sim import perturbations as pert
from panther_drake.sim.locomotion import make_locomotion_diagram, perturbed_inertia
from panther_drake.sim.scenario import ScenarioError, trot_walk

BODY = [0.301, 0.088, 0.05]  # m, Table 2.1


def short_perturbations() -> pert.PerturbationConfig:
    """The defaults, with the push placed in a 2 s trial (1.0-1.5 s)."""
    p = pert.PerturbationConfig()
    p.push = dataclasses.replace(p.push, start_after_ramp=-1.0, recovery=0.5)
    return p


def short_study(runs: int = 4, seed: int = 5) -> mc.StudyConfig:
    return mc.study_config("trot-walk", runs=runs, seed=seed, duration=2.0,
                           perturbations=short_perturbations())


@pytest.mark.parametrize("k, n, low, high", [
    (19, 20, 0.7639, 0.9911),  # the textbook values of the Wilson score interval
    (0, 10, 0.0, 0.2775),
    (5, 10, 0.2366, 0.7634),
    (81, 263, 0.2553, 0.3662),  # Newcombe (1998), method 3
])
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = mc.wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def test_wilson_interval_contains_the_rate_and_narrows():
    assert mc.wilson_interval(0, 0) == (0.0, 1.0)
    lo1, hi1 = mc.wilson_interval(9, 10)
    lo2, hi2 = mc.wilson_interval(90, 100)
    assert lo1 < 0.9 < hi1 and lo2 < 0.9 < hi2 and hi2 - lo2 < hi1 - lo1


def test_draws_are_seeded_bounded_and_independent_per_term():
    sc = trot_walk()
    config = pert.PerturbationConfig()
    a, b = pert.draw(config, sc, 11, BODY), pert.draw(config, sc, 11, BODY)
    assert a == b and pert.draw(config, sc, 12, BODY) != a
    assert abs(a.mass_error) <= 0.1 and max(map(abs, a.inertia_error)) <= 0.2
    assert max(map(abs, a.com_offset)) <= config.mass.com_offset
    assert 0.6 <= a.ground_mu <= 1.0 and 0 <= a.push_magnitude() <= 27.0
    assert sc.command.ramp_end() + 0.5 <= a.push_start <= sc.duration - 2.0
    assert a.actuation_delay in (0.0, 0.001, 0.002)
    assert len(a.terrain) == 12 and all(0.002 <= box[5] <= 0.01 for box in a.terrain)
    # Switching the terrain and the IMU off leaves every other term's values.
    off = pert.PerturbationConfig()
    off.terrain.enabled = off.imu.enabled = False
    c = pert.draw(off, sc, 11, BODY)
    assert c.terrain == [] and c.imu_noise_scale is None and c.sensor_seed is None
    assert (c.mass_error, c.inertia_error, c.com_offset, c.push_force, c.ground_mu,
            c.friction_scale, c.actuation_delay) == (
        a.mass_error, a.inertia_error, a.com_offset, a.push_force, a.ground_mu,
        a.friction_scale, a.actuation_delay)
    none = pert.draw(pert.PerturbationConfig.none(), sc, 11, BODY)
    assert none == pert.Draw(seed=11)


def test_apply_builds_the_perturbed_plant():
    sc = dataclasses.replace(trot_walk(), duration=3.0)
    p = short_perturbations()
    p.latency.max_delay = 0.003
    d = dataclasses.replace(pert.draw(p, sc, 3, BODY), actuation_delay=0.003)
    run = pert.apply(sc, d)
    assert len(run.terrain) == 12 and run.pushes[0].force == d.push_force
    assert run.plant.ground_mu == d.ground_mu == run.terrain[0].mu
    assert run.stack.sensors.seed == 3 and run.stack.sensors.accel_bias == d.accel_bias
    assert run.stack.friction_c1 == pytest.approx(sc.stack.friction_c1 * d.friction_scale[0])
    handles = make_locomotion_diagram(run)
    delay = handles.diagram.GetSubsystemByName("actuation_delay")
    assert delay.get_input_port().size() == 12
    # The stored draw rebuilds the same trial.
    assert pert.apply(sc, pert.draw_from_dict(json.loads(json.dumps(
        dataclasses.asdict(d))))) == run
    with pytest.raises(ScenarioError, match="actuation_delay must be a non-negative"):
        dataclasses.replace(sc, stack=dataclasses.replace(
            sc.stack, actuation_delay=0.0015)).validate()


def test_perturbed_inertia_stays_physical_and_moves_the_com():
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    M = SpatialInertia.MakeFromCentralInertia(3.0, [0.01, 0.0, 0.0],
                                              RotationalInertia(0.002, 0.01, 0.011))
    same = perturbed_inertia(M, 0.0, [0, 0, 0], [0, 0, 0])
    assert np.allclose(same.CopyToFullMatrix6(), M.CopyToFullMatrix6())
    N = perturbed_inertia(M, 0.3, [0.4, -0.4, 0.0], [0.0, 0.005, 0.0])
    assert N.get_mass() == pytest.approx(3.3)
    assert np.allclose(N.get_com(), [0.01, 0.005, 0.0])
    assert N.IsPhysicallyValid()


def test_perturbation_yaml_loads_and_rejects_bad_input(tmp_path):
    good = tmp_path / "p.yaml"
    good.write_text("push:\n  max_force: 10.0\n  direction: lateral\nterrain:\n"
                    "  enabled: false\n")
    p = pert.load_perturbations(good)
    assert p.push.max_force == 10.0 and p.push.direction == "lateral"
    assert not p.terrain.enabled and p.mass.enabled and p.mass.mass == 0.1
    for text, match in (("push:\n  max_fors: 10.0\n", "max_fors"),
                        ("wind:\n  enabled: true\n", "wind"),
                        ("push:\n  max_force: -5.0\n", "push.max_force"),
                        ("ground:\n  mu_min: 1.2\n  mu_max: 0.9\n", "mu_min <= mu_max")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(pert.PerturbationError, match=match):
            pert.load_perturbations(bad)


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "nonsense"], "unknown locomotion scenario 'nonsense'"),
    (["--perturbations", "NEG"], "push.max_force must be in"),
    (["--perturbations", "UNKNOWN"], "max_fors"),
    (["--trials", "3"], "--trials is for robustness"),
    (["--trial", "1"], "give --out"),
])
def test_monte_carlo_cli_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    (tmp_path / "neg.yaml").write_text("push:\n  max_force: -5.0\n")
    (tmp_path / "unknown.yaml").write_text("push:\n  max_fors: 5.0\n")
    argv = [{"NEG": str(tmp_path / "neg.yaml"),
             "UNKNOWN": str(tmp_path / "unknown.yaml")}.get(a, a) for a in argv]
    assert main(["study", "monte-carlo", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_robustness_and_other_studies_refuse_foreign_options(capsys):
    assert main(["study", "robustness", "--runs", "3"]) == 2
    assert main(["study", "robustness", "--out", "x"]) == 2
    assert main(["study", "trot", "--workers", "2"]) == 2
    assert main(["study", "backflip-trials", "--runs", "51"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 4


def _outcome(row: dict) -> tuple:
    keys = ("velocity_rms_error_mps", "mean_height_error_after_ramp_m",
            "mean_roll_error_after_ramp_rad", "max_abs_pitch_rad", "final_base_height_m")
    return (row["index"], row["seed"], row["draw"], row["failed"],
            tuple(round(row[k], 9) for k in keys))


def test_dask_and_in_process_give_the_same_trials_and_a_study_resumes(tmp_path):
    """4 seeded 2 s trials: in this process in two parts (2, then the study re-run on the
    same directory runs only the other 2), and on a 2-worker LocalCluster; the same
    per-trial outcomes."""
    config = short_study()
    inline_dir = tmp_path / "inline"
    first = mc.run_study(config, out=inline_dir, backend="inline", max_new=2,
                         progress=False)
    assert first["ran"] == [0, 1] and first["skipped"] == [] and first["trials"] == 2
    lines = (inline_dir / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2
    with open(inline_dir / "trials.jsonl", "a") as f:
        f.write('{"index": 2, "seed": ')  # a write interrupted mid-line
    second = mc.run_study(config, out=inline_dir, backend="inline", progress=False)
    assert second["ran"] == [2, 3] and second["skipped"] == [0, 1]
    lines2 = (inline_dir / "trials.jsonl").read_text().splitlines()
    assert lines2[:2] == lines and len(lines2) == 5  # the finished ones were not re-run
    assert sorted(json.loads(x)["index"] for x in lines2[:2] + lines2[3:]) == [0, 1, 2, 3]
    # A finished study re-run does nothing.
    third = mc.run_study(config, out=inline_dir, backend="inline", progress=False)
    assert third["ran"] == [] and third["trials"] == 4

    dask = mc.run_study(config, out=tmp_path / "dask", workers=2, progress=False)
    assert dask["ran"] == [0, 1, 2, 3] and dask["workers"] == 2
    assert [_outcome(r) for r in dask["rows"]] == [_outcome(r) for r in second["rows"]]
    for r in dask["rows"]:
        # The success criteria are the health envelope's: success iff not degraded.
        assert r["success"] == (not r["degraded_reasons"]), r
        assert r["draw"]["sensor_seed"] == r["seed"]
        assert np.isfinite(r["final_base_height_m"]) and r["final_base_height_m"] > 0.1
    assert dask["trials"] == 4 and 0 <= dask["successes"] <= 4
    assert dask["success_rate_wilson95"] == list(mc.wilson_interval(dask["successes"], 4))
    # Another study's directory is refused.
    other = dataclasses.replace(config, seed=6)
    with pytest.raises(ValueError, match=r"another study's config .*seed"):
        mc.run_study(other, out=inline_dir, backend="inline")
    assert sum(dask["failures_by_criterion"].values()) >= 4 - dask["successes"]
    png = mc.plot(dask, tmp_path / "mc.png")
    assert png.stat().st_size > 20_000


def test_cli_runs_resumes_and_reruns_one_trial(tmp_path, capsys):
    """The command line on a 1-trial 2 s study in this process, then the same study again
    (skipped), then --trial 0 alone from the stored draw: the same outcome."""
    yaml = tmp_path / "p.yaml"
    yaml.write_text("push:\n  start_after_ramp: -1.0\n  recovery: 0.5\n")
    out = tmp_path / "study"
    argv = ["study", "monte-carlo", "--runs", "1", "--duration", "2", "--in-process",
            "--perturbations", str(yaml), "--out", str(out), "--quiet"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "success" in text and "Wilson 95 %" in text and "fell" in text
    (row,) = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    assert main(argv) == 0
    assert "resumed: 1 trials" in capsys.readouterr().out
    assert main(["study", "monte-carlo", "--out", str(out), "--trial", "0", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert _outcome(again) == _outcome(row)
    # A different config on the same directory: one line, exit 2.
    assert main([*argv, "--seed", "1"]) == 2
    assert "another study's config" in capsys.readouterr().err


@pytest.mark.slow
def test_small_trot_study_without_the_com_offset_stays_in_the_envelope():
    """8 seeded 6 s walking-trot trials with every default perturbation but the CoM
    offset, on 2 Dask workers: at least 7 stay inside the health envelope."""
    p = pert.PerturbationConfig()
    p.mass.com_offset = 0.0
    summary = mc.run_study(mc.study_config("trot-walk", runs=8, duration=6.0,
                                           perturbations=p), workers=2, progress=False)
    assert summary["successes"] >= 7, summary["failures_by_criterion"]
    assert summary["failures_by_criterion"]["fell"] == 0


@pytest.mark.slow
def test_small_trot_study_with_the_default_perturbations_reaches_95_percent():
    """The first 8 trials of the 50-trial acceptance study (seed 0, 10 s): all inside the
    envelope, as the 95 % acceptance on 8 trials.  Without the walking trot's integral
    action on the attitude error 4 of them (0, 2, 5, 6) leaned beyond 0.1 rad of roll
    (a lateral CoM offset over 2.6 mm; 23 of the 50 trials passed)."""
    summary = mc.run_study(mc.study_config("trot-walk", runs=8), workers=2, progress=False)
    assert summary["successes"] == 8, summary["failures_by_criterion"]


def test_robustness_cli_takes_trials_workers_and_seed(capsys):
    """``study robustness`` (the Monte-Carlo preset) with one 5 s trial in this process:
    its draw is the preset's (a lateral push, a mass error, nothing else)."""
    assert main(["study", "robustness", "--fast", "--trials", "1", "--workers", "1",
                 "--seed", "2", "--json", "--quiet"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["trials"] == 1 and m["config"]["seed"] == 2 and m["not_fallen"] == 1
    (row,) = m["rows"]
    assert row["draw"]["push_force"][0] == 0.0 and abs(row["push_force_y"]) > 0
    assert row["draw"]["terrain"] == [] and row["draw"]["actuation_delay"] == 0.0
    assert row["draw"]["com_offset"] == [0.0, 0.0, 0.0] and row["draw"]["ground_mu"] is None
