"""Regenerates ``models/*.urdf`` from the parameter dataclasses.

Run ``python -m panther_drake.robots.write_models`` after changing a parameter;
a test fails while a committed URDF differs from its generator's output.
"""

from __future__ import annotations

import sys

import numpy as np

from panther_drake.robots.biped_r2 import biped_r2_urdf
from panther_drake.robots.hopper_r1 import hopper_r1_urdf
from panther_drake.robots.loading import MODELS_DIR
from panther_drake.robots.panther import PantherParams, panther_urdf

GENERATORS = {
    "panther.urdf": panther_urdf,
    "hopper_r1.urdf": hopper_r1_urdf,
    "biped_r2.urdf": biped_r2_urdf,
}


def write_models() -> list[str]:
    """Writes every model file; returns the names of the files that changed."""
    changed = []
    for name, generate in GENERATORS.items():
        path = MODELS_DIR / name
        text = generate()
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
            changed.append(name)
    return changed


def main() -> int:
    changed = write_models()
    print("changed: " + (", ".join(changed) if changed else "nothing"))
    p = PantherParams()
    table = np.diag(p.inertia_table)
    composite = p.composite_inertia()
    np.set_printoptions(precision=5, suppress=True)
    print("Panther inertia (kg m^2), Table 2.1:", np.diag(table))
    print("  URDF composite at the nominal stance:\n", composite)
    print("  largest entry deviation:", float(np.max(np.abs(composite - table))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
