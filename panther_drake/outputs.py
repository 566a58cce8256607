"""Writing what runs produce: metrics JSON and figures (one implementation for every command)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panther_drake.catalog import FIGURE_FORMATS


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


def figure_format(path: str | Path) -> str:
    """The format of a figure file by its suffix: one of
    :data:`panther_drake.catalog.FIGURE_FORMATS`.

    Raises:
        ValueError: another suffix, or none.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise ValueError(f"unknown figure format {('.' + suffix) if suffix else '(no suffix)'} "
                         f"of {str(path)!r}: the file must end in "
                         f"{', '.join('.' + f for f in FIGURE_FORMATS)}")
    return suffix


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Saves a matplotlib figure (creating folders) as PNG, SVG or PDF by the suffix of
    ``path`` (:func:`figure_format`), closes it, returns the path.

    Raises:
        ValueError: an unknown suffix (nothing is written; the figure is closed).
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        fmt = figure_format(path)
    except ValueError:
        plt.close(fig)
        raise
    path.parent.mkdir(parents=True, exist_ok=True)
    # A fixed date in SVG and PDF metadata, so that the same figure gives the same bytes.
    metadata = {"Date": None} if fmt in ("svg", "pdf") else None
    fig.savefig(path, dpi=dpi, format=fmt, metadata=metadata)
    plt.close(fig)
    return path
