"""Helpers shared by the Chapter 3 studies: output files and plotting setup."""

from __future__ import annotations

import numpy as np

from panther_drake.dynamics.srb import state_from
from panther_drake.outputs import json_ready, save_figure, write_metrics

__all__ = ["json_ready", "pyplot", "rest_state", "save_figure", "write_metrics"]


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
