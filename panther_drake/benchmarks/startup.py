"""``panther bench startup``: how long the command line takes to answer.

Wall times of fresh processes, each the median of ``runs``: ``panther --help``, a
rejected argument (``panther sim no-such-scenario``), and, as the yardstick measured in
the same run, ``python -c "import numpy"`` (machines differ by 2-3x; the ratio is the
number to compare).
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np


def _wall(argv: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=False)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_startup(runs: int = 5) -> dict:
    """Median wall times (s) and their ratios to ``import numpy``."""
    cli = [sys.executable, "-m", "panther_drake.cli"]
    numpy_s = _wall([sys.executable, "-c", "import numpy"], runs)
    help_s = _wall([*cli, "--help"], runs)
    rejected_s = _wall([*cli, "sim", "no-such-scenario"], runs)
    pydrake = subprocess.run(
        [sys.executable, "-c", "import sys; from panther_drake.cli import build_parser; "
         "build_parser(); print(any(m.startswith('pydrake') for m in sys.modules))"],
        capture_output=True, text=True, check=True).stdout.strip()
    return {"runs": runs, "import_numpy_s": numpy_s, "help_s": help_s,
            "rejected_argument_s": rejected_s, "help_over_numpy": help_s / numpy_s,
            "rejected_over_numpy": rejected_s / numpy_s,
            "parser_imports_pydrake": pydrake == "True"}
