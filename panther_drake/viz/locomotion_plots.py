"""The figure of a locomotion run's signals, like the thesis' Figs. 3.9 and 3.11-3.13.

Panels (top to bottom): planar velocity in the heading frame (commanded, true, estimated),
vertical CoM velocity (true, estimated), CoM height (the scheduler's reference, or the
command when no reference was logged; true), roll and pitch (true and reference), yaw and
yaw rate (true, estimated, commanded), and the vertical GRFs the MPC commands for the four
legs, each leg's scheduled stance shaded and its true contact drawn as a bar.  Legends sit
right of the panels, off the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.estimation.complementary import roll_pitch
from panther_drake.outputs import save_figure

LEGS = ("FL", "FR", "HL", "HR")


def _yaw(body: np.ndarray) -> np.ndarray:
    return np.arctan2(body[:, 7], body[:, 6])


def _heading_velocity(body: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Planar velocity of ``body`` (T, 18) rotated into the heading frame of ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    vx, vy = body[:, 3], body[:, 4]
    return np.stack([c * vx + s * vy, -s * vx + c * vy], axis=1)


def _shade(ax, t: np.ndarray, flags: np.ndarray, color: str, alpha: float, y0: float = 0.0,
           y1: float = 1.0) -> None:
    """Shades the intervals where ``flags`` is true (in axes-fraction height y0..y1)."""
    on = np.asarray(flags, dtype=bool)
    if not on.any():
        return
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[b - 1] + dt, ymin=y0, ymax=y1, color=color, alpha=alpha, lw=0)


def _yaw_rate(body: np.ndarray) -> np.ndarray:
    """World yaw rate ``(R w_B)_z`` (rad/s); vec(R) is column-major, so ``R[2, :]`` is
    entries 2, 5, 8."""
    return np.einsum("nj,nj->n", body[:, [8, 11, 14]], body[:, 15:18])


def commanded_yaw(t: np.ndarray, command: np.ndarray, yaw0: float) -> np.ndarray:
    """The yaw (rad) the command asks for: ``yaw0`` plus the commanded yaw rate integrated
    (trapezoids) plus the commanded yaw offset (command entries 2 and 6)."""
    rate = np.asarray(command, dtype=float)[:, 2]
    integral = np.r_[0.0, np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))]
    return yaw0 + integral + np.asarray(command, dtype=float)[:, 6]


def _legend(ax, ncol: int = 1) -> None:
    """The legend beside the panel, right of the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, ncol=ncol,
              borderaxespad=0.0, frameon=False)


def plot_locomotion(logs: dict, path: str | Path, title: str = "",
                    window: tuple[float, float] | None = None) -> Path:
    """Writes the figure of a run's ``logs`` (see
    :func:`panther_drake.sim.run.simulate_locomotion`) at ``path`` (PNG, SVG or PDF by
    its suffix, :func:`panther_drake.outputs.save_figure`).

    Panels: planar velocity in the heading frame, v_z, height, roll and pitch, yaw and yaw
    rate (true, estimated, commanded: the yaw is the commanded rate integrated from the
    start's yaw plus the commanded offset), the MPC's vertical GRFs and, per leg, the
    scheduled stance and the true contact.  Legends sit right of the panels.

    Args:
        window: plot only this time span (s); the whole run when None.
    """
    if "platform" in logs:  # the balance scenario: the signals of Fig. 3.10
        return plot_balance(logs, path, title=title, window=window)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(logs["t"], dtype=float)
    n = min(len(t), *(len(logs[k]) for k in ("true_body", "estimate", "command", "forces",
                                              "schedule")))
    sel = np.arange(n)
    if window is not None:
        sel = sel[(t[:n] >= window[0]) & (t[:n] <= window[1])]
    t = t[sel]
    true, est = logs["true_body"][sel], logs["estimate"][sel]
    cmd, forces, sched = logs["command"][sel], logs["forces"][sel], logs["schedule"][sel]
    contact = logs["in_contact"][sel] if "in_contact" in logs else None
    # The MPC's reference (the bound's height and pitch orbits), on its own sample times.
    ref = t_ref = None
    if len(logs.get("reference", ())):
        t_ref = np.asarray(logs["t_reference"], dtype=float)
        ref = np.asarray(logs["reference"], dtype=float)
        # Samples before the first MPC update are zeros (no rotation): left out.
        keep = (t_ref >= t[0]) & (t_ref <= t[-1]) & np.any(ref[:, 6:15] != 0.0, axis=1)
        ref, t_ref = ref[keep], t_ref[keep]
    yaw_true = np.unwrap(_yaw(true))
    yaw_est = yaw_true[0] + np.unwrap(_yaw(est) - yaw_true[0])
    v_true = _heading_velocity(true, yaw_true)
    v_est = _heading_velocity(est, yaw_true)
    roll, pitch = roll_pitch(true)

    ratios = [2, 1.5, 1.5, 1.5, 1.5, 1.5, 2] + [0.8] * len(LEGS)
    fig, axes = plt.subplots(len(ratios), 1, figsize=(11, 17), sharex=True,
                             gridspec_kw={"height_ratios": ratios}, layout="constrained")
    ax = axes[0]
    for j, (label, color) in enumerate((("x", "tab:blue"), ("y", "tab:orange"))):
        ax.plot(t, cmd[:, j], "--", color=color, lw=1.2, label=f"v_{label} commanded")
        ax.plot(t, v_true[:, j], color=color, lw=1.0, label=f"v_{label} true")
        ax.plot(t, v_est[:, j], ":", color=color, lw=1.0, label=f"v_{label} estimated")
    ax.set_ylabel("planar velocity\n(heading, m/s)")
    _legend(ax)

    ax = axes[1]
    ax.plot(t, true[:, 5], color="tab:green", lw=1.0, label="v_z true")
    ax.plot(t, est[:, 5], ":", color="k", lw=1.0, label="v_z estimated")
    ax.set_ylabel("v_z (m/s)")
    _legend(ax)

    ax = axes[2]
    if ref is not None:
        ax.plot(t_ref, ref[:, 2], "--", color="tab:purple", lw=1.2, label="height reference")
    else:
        ax.plot(t, cmd[:, 3], "--", color="tab:purple", lw=1.2, label="height commanded")
    ax.plot(t, true[:, 2], color="tab:purple", lw=1.0, label="height true")
    ax.set_ylabel("p_z (m)")
    _legend(ax)

    ax = axes[3]
    ax.plot(t, roll, color="tab:blue", lw=1.0, label="roll true")
    ax.plot(t, pitch, color="tab:red", lw=1.0, label="pitch true")
    if ref is not None:
        roll_ref, pitch_ref = roll_pitch(ref)
        ax.plot(t_ref, roll_ref, "--", color="tab:blue", lw=1.0, label="roll reference")
        ax.plot(t_ref, pitch_ref, "--", color="tab:red", lw=1.0, label="pitch reference")
    else:
        ax.plot(t, cmd[:, 4], "--", color="tab:blue", lw=1.0, label="roll commanded")
        ax.plot(t, cmd[:, 5], "--", color="tab:red", lw=1.0, label="pitch commanded")
    ax.set_ylabel("roll, pitch\n(rad)")
    _legend(ax)

    ax = axes[4]
    ax.plot(t, commanded_yaw(t, cmd, yaw_true[0]), "--", color="tab:green", lw=1.2,
            label="yaw commanded")
    ax.plot(t, yaw_est, ":", color="0.35", lw=0.8, label="yaw estimated")
    ax.plot(t, yaw_true, color="tab:green", lw=1.2, label="yaw true")
    ax.set_ylabel("yaw\n(rad)")
    _legend(ax)

    ax = axes[5]
    ax.plot(t, cmd[:, 2], "--", color="tab:olive", lw=1.2, label="yaw rate commanded")
    ax.plot(t, _yaw_rate(est), ":", color="0.35", lw=0.8, label="yaw rate estimated")
    ax.plot(t, _yaw_rate(true), color="tab:olive", lw=1.2, label="yaw rate true")
    ax.set_ylabel("yaw rate\n(rad/s)")
    _legend(ax)

    ax = axes[6]
    for i, leg in enumerate(LEGS):
        ax.plot(t, forces[:, 3 * i + 2], lw=0.9, label=f"{leg} u_z")
    ax.set_ylabel("vertical GRF\n(MPC, N)")
    _legend(ax)

    for i, leg in enumerate(LEGS):
        ax = axes[7 + i]
        _shade(ax, t, sched[:, i] > 0.5, "tab:gray", 0.25)
        if contact is not None:
            _shade(ax, t, contact[:, i], "tab:green", 0.8, 0.0, 0.12)
        ax.plot(t, forces[:, 3 * i + 2], color="k", lw=0.9)
        ax.set_ylabel(f"{leg} u_z\n(N)")
    from matplotlib.patches import Patch

    axes[7].legend(handles=[Patch(color="tab:gray", alpha=0.25, label="scheduled stance"),
                            Patch(color="tab:green", alpha=0.8, label="true contact"),
                            plt.Line2D([], [], color="k", lw=0.9, label="u_z (MPC)")],
                   loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7,
                   borderaxespad=0.0, frameon=False)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.align_ylabels(axes)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, dpi=90)


def plot_balance(logs: dict, path: str | Path, title: str = "",
                 window: tuple[float, float] | None = None) -> Path:
    """The signals of Fig. 3.10 for a ``balance`` run's ``logs`` (with ``"platform"``,
    and ``"platform_angular_velocity"``, see
    :func:`panther_drake.sim.balance.balance_logs_and_metrics`), at ``path`` (PNG, SVG or
    PDF by its suffix).

    Panels: (b) roll and pitch (rad) of the platform {P} (blue) and the body {B} (red,
    true; dotted: estimated); (c) angular velocity x and y of each in its own frame
    (rad/s); then the CoM height (m) and the MPC's vertical GRFs (N).  Legends sit right
    of the panels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(logs["t"], dtype=float)
    n = min(len(t), *(len(logs[k]) for k in ("true_body", "estimate", "platform", "forces")))
    sel = np.arange(n)
    if window is not None:
        sel = sel[(t[:n] >= window[0]) & (t[:n] <= window[1])]
    t = t[sel]
    true, est = logs["true_body"][sel], logs["estimate"][sel]
    plat, forces = logs["platform"][sel], logs["forces"][sel]
    roll, pitch = roll_pitch(true)
    roll_est, pitch_est = roll_pitch(est)
    w_P = logs["platform_angular_velocity"][sel]

    fig, axes = plt.subplots(6, 1, figsize=(11, 12), sharex=True,
                             gridspec_kw={"height_ratios": [2, 2, 2, 2, 1.2, 1.5]},
                             layout="constrained")
    for ax, label, p_sig, b_sig, b_est in (
            (axes[0], "roll (x)\n(rad)", plat[:, 1], roll, roll_est),
            (axes[1], "pitch (y)\n(rad)", plat[:, 0], pitch, pitch_est),
            (axes[2], "w_x\n(rad/s)", w_P[:, 0], true[:, 15], est[:, 15]),
            (axes[3], "w_y\n(rad/s)", w_P[:, 1], true[:, 16], est[:, 16])):
        ax.plot(t, p_sig, color="tab:blue", lw=1.2, label="platform {P}")
        ax.plot(t, b_sig, color="tab:red", lw=1.2, label="body {B} (true)")
        ax.plot(t, b_est, ":", color="k", lw=0.8, label="body {B} (estimated)")
        ax.axhline(0.0, color="gray", lw=0.5)
        ax.set_ylabel(label)
        _legend(ax)
    axes[0].set_title("(b) orientation deviation", fontsize=9, loc="right")
    axes[2].set_title("(c) angular velocity (each in its own frame)", fontsize=9,
                      loc="right")
    axes[4].plot(t, true[:, 2], color="tab:purple", lw=1.0, label="true")
    axes[4].plot(t, est[:, 2], ":", color="k", lw=0.8, label="estimated")
    axes[4].set_ylabel("p_z (m)")
    _legend(axes[4])
    for i, leg in enumerate(LEGS):
        axes[5].plot(t, forces[:, 3 * i + 2], lw=0.9, label=f"{leg} u_z")
    axes[5].set_ylabel("vertical GRF\n(MPC, N)")
    _legend(axes[5])
    axes[-1].set_xlabel("time (s)")
    fig.align_ylabels(axes)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, dpi=90)
