"""Figure of an R1 plan: terrain, CoM path, footholds, GRF profiles, torques vs limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.outputs import save_figure
from panther_drake.planning.micp.cspace import joint_torques
from panther_drake.planning.plan import JumpPlan
from panther_drake.planning.terrain import Terrain


def plot_plan(plan: JumpPlan, terrain: Terrain, config, filename: str | Path,
              executed: dict | None = None) -> Path:
    """Writes a 3-panel PNG; ``executed`` (from ``execute_plan``) adds the simulated CoM."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    par = config.params
    fig, axes = plt.subplots(3, 1, figsize=(9, 10), gridspec_kw={"height_ratios": [2, 1, 1]})
    ax = axes[0]
    terrain.plot(ax)
    S = plan.sample(2e-3)
    ax.plot(S["com"][:, 0], S["com"][:, 1], "b-", label="planned CoM")
    if executed is not None:
        c = executed["com"] - np.array([0.0, par.foot_radius])
        ax.plot(c[:, 0], c[:, 1], "r--", label="simulated CoM")
    for j, s in enumerate(plan.stances):
        ax.plot(*s.foot, "ko")
        ax.annotate(f"{j}", s.foot, textcoords="offset points", xytext=(4, -12))
    # Frame the terrain and the plan (a fallen simulation would otherwise squash the view).
    x_lo, x_hi = terrain.x_range
    z_lo = min(min(s.z_lo, s.z_hi) for s in terrain.segments) - 0.2
    ax.set_xlim(min(x_lo, S["com"][:, 0].min()) - 0.05, max(x_hi, S["com"][:, 0].max()) + 0.05)
    ax.set_ylim(z_lo, S["com"][:, 1].max() + 0.15)
    ax.legend(loc="upper left")
    ax.set_title(f"{terrain.name}: {len(plan.stances) - 1} jump(s)")
    t = S["t"]
    axes[1].plot(t, np.where(S["stance"], S["grf"][:, 0], np.nan), label="Fx")
    axes[1].plot(t, np.where(S["stance"], S["grf"][:, 1], np.nan), label="Fz")
    axes[1].set_ylabel("GRF (N)")
    axes[1].legend()
    for s in plan.stances:
        tl = np.linspace(0.0, s.duration, 60)
        q, _ = s.state(tl, plan.mass)
        tau = joint_torques(q - s.foot, s.grf(tl), par)
        axes[2].plot(s.t_touchdown + tl, tau[:, 0], "C0")
        axes[2].plot(s.t_touchdown + tl, tau[:, 1], "C1")
        tn = np.linspace(0.0, s.duration, config.n_nodes)
        qn, _ = s.state(tn, plan.mass)
        taun = joint_torques(qn - s.foot, s.grf(tn), par)
        axes[2].plot(s.t_touchdown + tn, taun, "k.", ms=4)
    for sign in (1, -1):
        axes[2].axhline(sign * par.torque_limit, color="r", ls=":")
    axes[2].plot([], [], "C0", label="hip")
    axes[2].plot([], [], "C1", label="knee")
    axes[2].plot([], [], "k.", label="nodes")
    axes[2].set_ylabel("torque (N m)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend()
    fig.tight_layout()
    return save_figure(fig, filename, dpi=90)
