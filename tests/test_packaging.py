"""Packaging: the package list in pyproject.toml is complete, and a non-editable wheel
carries every URDF and robot description of the top-level ``models/`` so that
``package://panther_drake/models/`` URLs and ``robot_model('panther')`` load from an
installed package."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_directory_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "panther_drake").rglob("__init__.py")}
    found.add("panther_drake.models")
    assert listed == found


def test_installed_wheel_loads_every_model(tmp_path):
    """Builds the wheel, installs it (no dependencies: they come from this environment)
    into a fresh virtual environment, and parses every model from the installed copy,
    outside the source tree.  The new environment sees this one's site-packages through a
    plain path entry (so drake is found, but not an editable install of this package,
    whose finder a nested ``.pth`` would register)."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                    "-q", "-w", str(wheels), str(ROOT)], check=True)
    (wheel,) = wheels.glob("panther_drake-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path("
                           "'purelib'))"], check=True, capture_output=True, text=True)
    parent = [p for p in sys.path if p.endswith("site-packages")]
    (Path(site.stdout.strip()) / "parent_env.pth").write_text("\n".join(parent) + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall",
                    str(wheel)], check=True)
    script = (
        "import panther_drake, pathlib\n"
        "from pydrake.multibody.plant import MultibodyPlant\n"
        "from panther_drake.robots import loading\n"
        "assert 'site-packages' in panther_drake.__file__, panther_drake.__file__\n"
        "names = sorted(p.name for p in loading.MODELS_DIR.glob('*.urdf'))\n"
        "assert names == ['biped_r2.urdf', 'hopper_r1.urdf', 'panther.urdf'], names\n"
        "robots = sorted(p.name for p in (loading.MODELS_DIR / 'robots').glob('*.yaml'))\n"
        "assert robots == ['a1.yaml', 'go1.yaml', 'panther.yaml', 'solo12.yaml'], robots\n"
        "assert abs(loading.robot_model('panther').mass - 5.5) < 1e-9\n"
        "for load in (loading.load_panther, loading.load_hopper_r1, loading.load_biped_r2):\n"
        "    plant = MultibodyPlant(1e-3)\n"
        "    load(plant)\n"
        "    plant.Finalize()\n"
        "    assert plant.num_actuators() > 0\n"
        "print('ok', loading.MODELS_DIR)\n")
    out = subprocess.run([str(python), "-c", script], cwd=tmp_path, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
    assert "site-packages" in out.stdout
