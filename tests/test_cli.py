"""The ``panther`` command line, run as a user runs it (a subprocess)."""

import base64
import json
import re
import subprocess
import sys

import pytest


def panther(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "panther_drake.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_sim_stand_writes_metrics_and_recording(tmp_path):
    result = panther("sim", "stand", "--duration", "2.0", "--metrics", "m.json",
                     "--record", "m.html", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "m.json").read_text())
    for key in ("sim_time_s", "wall_time_s", "realtime_factor", "fell",
                "final_base_height_m", "max_tilt_rad"):
        assert key in metrics
    assert metrics["sim_time_s"] == pytest.approx(2.0)
    assert metrics["fell"] is False
    assert abs(metrics["final_base_height_m"] - 0.20) < 0.02
    html = (tmp_path / "m.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html")
    # The page embeds Meshcat's commands as base64 msgpack: the robot's links,
    # the contact-force arrows and the animation are in there.
    data = b"".join(base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html))
    assert b"FL_thigh" in data and b"HR_foot" in data
    assert b"contact_forces" in data
    assert b"animation" in data


@pytest.mark.parametrize("args, fragment", [
    (("sim", "nosuch"), "unknown scenario 'nosuch'"),
    (("sim", "stand", "--duration", "-1"), "--duration"),
    (("sim", "stand", "--duration", "nan"), "--duration"),
    (("sim", "stand", "--config", "missing.yaml"), "not found"),
    (("sim", "stand", "--plot", "x.png"), "only available for the locomotion"),
    (("bench", "nosuch"), "invalid choice: 'nosuch'"),
    (("design", "gearbox", "--ratio", "0"), "--ratio"),
])
def test_bad_input_is_one_line_error(tmp_path, args, fragment):
    result = panther(*args, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    errors = [line for line in lines if not line.startswith(("INFO:", "WARNING:"))]
    assert len(errors) == 1, result.stderr
    assert fragment in errors[0]
    assert "Traceback" not in result.stderr


def test_bad_yaml_values(tmp_path):
    (tmp_path / "bad.yaml").write_text("stand:\n  kp: -3\n")
    result = panther("sim", "stand", "--config", "bad.yaml", cwd=tmp_path)
    assert result.returncode == 2
    assert "stand.kp" in result.stderr and "Traceback" not in result.stderr
    (tmp_path / "broken.yaml").write_text("duration: [1\n")
    result = panther("sim", "stand", "--config", "broken.yaml", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_unknown_contact_approximation_is_one_line_error(tmp_path):
    # What the installed Drake lacks (on Drake 1.58 TAMSI too) is refused before any plant is
    # built, naming the approximations it has.
    from panther_drake.sim.scenario import CONTACT_APPROXIMATIONS
    for name in ("bogus", *(() if "tamsi" in CONTACT_APPROXIMATIONS else ("tamsi",))):
        (tmp_path / "c.yaml").write_text(f"plant:\n  contact_approximation: {name}\n")
        result = panther("sim", "stand", "--config", "c.yaml", cwd=tmp_path)
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        errors = [line for line in result.stderr.strip().splitlines()
                  if not line.startswith(("INFO:", "WARNING:"))]
        assert len(errors) == 1, result.stderr
        assert f"got {name!r}" in errors[0]
        assert all(n in errors[0] for n in CONTACT_APPROXIMATIONS)


def test_config_overrides_apply(tmp_path):
    (tmp_path / "c.yaml").write_text("duration: 1.8\nstand_height: 0.17\n")
    result = panther("sim", "stand", "--config", "c.yaml", "--metrics", "m.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "m.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(1.8)
    assert metrics["final_base_height_m"] == pytest.approx(0.17, abs=0.01)


def test_design_gearbox_metrics(tmp_path):
    result = panther("design", "gearbox", "--metrics", "g.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "g.json").read_text())
    ip = report["integer_program"]
    assert (ip["n_sun"], ip["n_planet1"], ip["n_planet2"], ip["n_ring"]) == (12, 53, 16, 81)
    assert report["gear_ratio_from_teeth"] == pytest.approx(23.36, abs=1e-3)


def test_planar_scenarios_run(tmp_path):
    for name in ("r1-stand", "r2-stand"):
        result = panther("sim", name, "--duration", "1.5", "--metrics", f"{name}.json",
                         cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        metrics = json.loads((tmp_path / f"{name}.json").read_text())
        assert metrics["fell"] is False
        assert metrics["final_base_height_m"] == pytest.approx(0.20, abs=0.02)


def test_catalog_names_equal_the_registries():
    """The command line checks names against panther_drake.catalog without importing the
    registries; each registry has exactly those names."""
    from panther_drake import benchmarks, catalog
    from panther_drake.planning import solvers
    from panther_drake.planning.terrains import HYBRID_TERRAINS, MICP_TERRAINS
    from panther_drake.sim.scenario import SCENARIOS
    from panther_drake.studies import STUDIES

    assert list(SCENARIOS) == list(catalog.SCENARIOS)
    assert list(STUDIES) == list(catalog.STUDIES)
    assert tuple(MICP_TERRAINS) == catalog.MICP_TERRAINS
    assert tuple(HYBRID_TERRAINS) == catalog.HYBRID_TERRAINS
    assert solvers.SOLVERS == catalog.MIP_SOLVERS
    assert all(callable(benchmarks.get(n)) for n in catalog.BENCHMARKS)


def test_help_and_rejected_arguments_do_not_import_pydrake():
    code = ("import sys\nfrom panther_drake.cli import main\n"
            "for argv in (['--help'], ['sim', 'nope'], ['bench', 'nope'], ['study', 'nope'],"
            " ['sim', 'trot-walk', '--duration', '-1']):\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            "print(sorted(m for m in sys.modules if m.startswith(('pydrake', 'numba'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
