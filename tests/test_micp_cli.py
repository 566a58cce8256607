"""``panther plan r1``: a small solve with plot and metrics, infeasible, and bad input."""

import json
import subprocess
import sys

import pytest

from panther_drake.cli import main


def test_plan_r1_small_step_up(tmp_path, capsys):
    png, js, html = tmp_path / "plan.png", tmp_path / "plan.json", tmp_path / "plan.html"
    rc = main(["plan", "r1", "--terrain", "step_up", "--jumps", "1", "--small",
               "--solver", "bnb", "--polygon", "0", "--formulation", "bigm",
               "--flight-samples", "0", "--time-limit", "60", "--plot", str(png),
               "--metrics", str(js), "--record", str(html)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "optimal" in out and "in goal: True" in out
    assert png.stat().st_size > 10_000
    metrics = json.loads(js.read_text())
    assert metrics["plan"]["solver"]["solver"] == "bnb"
    assert metrics["plan"]["program"]["binaries"] == 57  # the thesis' program, no clearance
    assert metrics["plan"]["verification"]["max_abs_torque_nodes"] <= 10.0
    # --record without --execute: a Meshcat playback of the planned motion.
    assert html.stat().st_size > 100_000 and "recording:" in out
    assert metrics["recording"]["frames"] > 0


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
