"""Helpers shared by the Chapter 3 studies: output files and plotting setup."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panther_drake.dynamics.srb import state_from

__all__ = ["json_ready", "pyplot", "rest_state", "write_metrics"]


def json_ready(obj):
    """``obj`` with numpy scalars/arrays turned into plain Python for JSON."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj


def write_metrics(metrics: dict, path: str | Path) -> Path:
    """Write ``metrics`` as indented JSON; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_ready(metrics), indent=2) + "\n")
    return path


def pyplot():
    """matplotlib's pyplot with the non-interactive Agg back end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def rest_state(p: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
    """SRB state (3.6) at rest at ``p`` (m) with orientation ``R``."""
    return state_from(np.asarray(p, float), np.zeros(3), np.eye(3) if R is None else R,
                      np.zeros(3))
