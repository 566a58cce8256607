"""Writing what runs produce: metrics JSON and figures (one implementation for every command)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def json_ready(obj):
    """``obj`` with numpy scalars/arrays turned into plain Python, NaN/inf into None."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj


def write_metrics(metrics: dict, path: str | Path) -> Path:
    """Writes ``metrics`` as indented, valid JSON; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_ready(metrics), indent=2) + "\n")
    return path


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Saves a matplotlib figure as PNG (creating folders), closes it, returns the path."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
