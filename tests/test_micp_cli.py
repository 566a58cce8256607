"""``panther plan r1``: a small solve with plot and metrics, infeasible, and bad input."""

import json
import subprocess
import sys

import pytest

from panther_drake.cli import main


def test_plan_r1_small_step_up(tmp_path, capsys):
    """A small program whose plan is within the motors' speed limit: exit 0, the files."""
    png, js, html = tmp_path / "plan.png", tmp_path / "plan.json", tmp_path / "plan.html"
    rc = main(["plan", "r1", "--terrain", "step_up", "--jumps", "1", "--small",
               "--cells", "3", "--rings", "2", "--solver", "scip", "--polygon", "0",
               "--formulation", "bigm", "--flight-samples", "0", "--time-limit", "60",
               "--plot", str(png), "--metrics", str(js), "--record", str(html)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "optimal" in out and "in goal: True" in out and "s cpu" in out
    assert png.stat().st_size > 10_000
    metrics = json.loads(js.read_text())
    assert metrics["plan"]["solver"]["solver"] == "scip"
    assert metrics["plan"]["solver"]["clock"] == "cpu"
    assert metrics["plan"]["program"]["binaries"] == 105  # the thesis' program, no clearance
    assert metrics["plan"]["verification"]["max_abs_torque_nodes"] <= 10.0
    speed = metrics["plan"]["verification"]["joint_speed"]
    assert speed["within_speed_limit"] and speed["max_joint_speed_rad_s"] <= 33.4
    assert metrics["plan"]["first_solve"] is None  # no re-plan needed
    # --record without --execute: a Meshcat playback of the planned motion.
    assert html.stat().st_size > 100_000 and "recording:" in out
    assert metrics["recording"]["frames"] > 0


def test_plan_r1_too_fast_for_the_motors(capsys, tmp_path):
    """The 6-cell program's optimum leaps with the knee at 44 rad/s (Table 2.1: 33.4); the
    re-plan with the speed limit at the nodes is infeasible on that coarse grid: exit 1,
    with the peak speed and the limit named."""
    js = tmp_path / "plan.json"
    rc = main(["plan", "r1", "--terrain", "step_up", "--jumps", "1", "--small",
               "--solver", "bnb", "--polygon", "0", "--formulation", "bigm",
               "--flight-samples", "0", "--time-limit", "60", "--metrics", str(js)])
    assert rc == 1
    out = capsys.readouterr().out
    assert "too fast for the motors" in out and "limit 33.4 rad/s" in out
    assert "re-planned with the motors' speed limit" in out and "infeasible" in out
    first = json.loads(js.read_text())["plan"]["first_solve"]
    assert first["joint_speed"]["max_joint_speed_rad_s"] > 40.0
    assert first["joint_speed"]["peak_joint"] == "knee"


def test_plan_r1_wall_clock_option(capsys):
    rc = main(["plan", "r1", "--terrain", "parkour", "--jumps", "1", "--small",
               "--time-limit", "60", "--prioritize", "--wall-clock"])
    assert rc == 1
    assert "s wall;" in capsys.readouterr().out


def test_plan_help_names_the_exit_statuses_and_the_clock(capsys):
    for planner in ("r1", "r2", "hybrid"):
        with pytest.raises(SystemExit):
            main(["plan", planner, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "exit status: 0 a plan found" in out and "2 bad input" in out
        assert "CPU seconds" in out


def test_plan_r1_infeasible_is_reported(capsys):
    rc = main(["plan", "r1", "--terrain", "parkour", "--jumps", "1", "--small",
               "--time-limit", "60", "--prioritize"])
    assert rc == 1  # no plan: exit status 1, with the certificate named
    assert "infeasible" in capsys.readouterr().out


@pytest.mark.parametrize("args, fragment", [
    (["--terrain", "moon"], "unknown terrain"),
    (["--jumps", "0"], "must be positive"),
    (["--polygon", "2"], "--polygon"),
    (["--flight-samples", "-1"], "--flight-samples"),
    (["--solver", "cplex"], "invalid choice"),
])
def test_bad_input_one_line(args, fragment, capsys):
    rc = main(["plan", "r1", *args])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "\n" not in err


def test_plan_help_and_rejected_arguments_do_not_import_pydrake():
    """The plan parsers check terrain names against panther_drake.catalog: ``--help`` and a
    rejected argument answer (status 0 / 2) before pydrake or numba is imported."""
    code = ("import sys\nfrom panther_drake.cli import main\nrcs = []\n"
            "for argv in (['plan', 'r1', '--help'], ['plan', 'hybrid', '--help'],"
            " ['plan', 'r1', '--terrain', 'moon'], ['plan', 'hybrid', '--terrain', 'moon'],"
            " ['plan', 'hybrid', '--terrain', 'flat', '--max-time', '0']):\n"
            "    try:\n        rcs.append(main(argv))\n"
            "    except SystemExit as e:\n        rcs.append(e.code)\n"
            "print(rcs, sorted(m for m in sys.modules if m.startswith(('pydrake', 'numba'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "[0, 0, 2, 2, 2] []"
    assert out.stderr.count("unknown terrain 'moon'") == 2
