"""Figures of R2's plans (Section 4.4.5, Fig. 4.11), drawn with matplotlib.

:func:`plot_r2_plan` writes a 4-panel PNG: the terrain with R2 drawn as a stick figure
(torso, thighs, shanks; the feet on the footholds in stance) at instants of the plan, the
CoM path, and the simulated one when given; the wrench ``[F_x, F_z, tau_y]`` (N, N m); the
pitch (rad); the joint torques of the force distribution at the nodes and densely, against
the limit.  matplotlib is imported when a figure is drawn (Agg backend).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.outputs import save_figure
from panther_drake.planning.micp import fwp
from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2_plan import R2Plan
from panther_drake.planning.terrain import Terrain
from panther_drake.robots import biped_r2
from panther_drake.viz.planning_plots import plot_terrain

__all__ = ["plot_r2_plan"]

_REGION_COLORS = {cs.DS: "k", cs.FS: "tab:blue", cs.BS: "tab:red"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _stick(ax, q: np.ndarray, feet: np.ndarray, params, color: str, alpha: float) -> None:
    """R2 at torso pose ``q`` with its feet at ``feet`` (2, 2) (world), legs by IK."""
    hips = biped_r2.hip_positions(q, params)
    ax.plot(hips[:, 0], hips[:, 1], "-", color=color, lw=3, alpha=alpha)
    c, s = np.cos(q[2]), np.sin(q[2])
    R = np.array([[c, s], [-s, c]])
    for i in range(2):
        rel = (feet[i] - hips[i]) @ R
        r = np.linalg.norm(rel)
        if r > 0.999 * params.reach:
            rel = rel * 0.999 * params.reach / r
        qj = biped_r2.inverse_kinematics(rel, params)
        knee_B = np.array([-params.thigh_length * np.sin(qj[0]),
                           -params.thigh_length * np.cos(qj[0])])
        knee = hips[i] + R @ knee_B
        foot = hips[i] + R @ rel
        ax.plot([hips[i, 0], knee[0], foot[0]], [hips[i, 1], knee[1], foot[1]], "-",
                color=color, lw=1.2, alpha=alpha)


def plot_r2_plan(plan: R2Plan, terrain: Terrain, config, filename: str | Path,
                 executed: dict | None = None, poses_per_stance: int = 4) -> Path:
    """Writes the PNG described in the module docstring and returns its path.

    ``config``: the plan's ``R2PlanConfig``; ``executed``: the dict of
    :func:`panther_drake.sim.r2_execute.execute_plan` (its ``times``, ``q``).  Stick
    figures are coloured by the region (4.21) of their configuration: black double
    stance, blue front stance, red back stance; grey in flight.
    """
    plt = _pyplot()
    p = config.params
    cfg_cs = config.cspace
    mu = plan.info.get("config", {}).get("mu") or min(s.mu for s in terrain.segments)
    half = p.body_length / 2
    fig, axes = plt.subplots(4, 1, figsize=(10, 12),
                             gridspec_kw={"height_ratios": [2.2, 1, 0.8, 1]})
    ax = axes[0]
    plot_terrain(ax, terrain)
    S = plan.sample(2e-3)
    ax.plot(S["q"][:, 0], S["q"][:, 1], "b-", lw=1, label="planned CoM")
    if executed is not None:
        ax.plot(executed["q"][:, 0], executed["q"][:, 1], "r--", lw=1, label="simulated CoM")
    for j, st in enumerate(plan.stances):
        feet = st.foothold + np.array([[half, 0.0], [-half, 0.0]])
        ax.plot(feet[:, 0], feet[:, 1], "o", color="tab:green", ms=4)
        ax.annotate(str(j), st.foothold, textcoords="offset points", xytext=(0, -12),
                    ha="center", fontsize=8)
        for t in np.linspace(0.0, st.duration, poses_per_stance):
            q, _ = st.state(t, plan.inertia)
            region = int(cs.stance_region(q - np.array([*st.foothold, 0.0]), cfg_cs,
                                          tol=1e-6)[0])
            _stick(ax, q, feet, p, _REGION_COLORS.get(region, "0.5"), 0.35 + 0.65 * (
                t / st.duration))
    for a, b in zip(plan.stances[:-1], plan.stances[1:], strict=True):
        t = 0.5 * (a.t_liftoff + b.t_touchdown)
        q, _ = plan.state(t)
        hips = biped_r2.hip_positions(q, p)
        _stick(ax, q, hips + np.array([0.0, -0.08]), p, "0.5", 0.6)
    ax.set_title(f"R2 on {terrain.name}: {len(plan.stances) - int(config.landing)} jump(s)"
                 f" (black: double stance, blue: front, red: back stance)")
    ax.legend(loc="upper left", fontsize=8)

    ax = axes[1]
    for d, (name, col) in enumerate((("F_x (N)", "tab:blue"), ("F_z (N)", "tab:orange"),
                                     ("tau_y (N m) x 10", "tab:green"))):
        scale = 10.0 if d == 2 else 1.0
        ax.plot(S["t"], S["u"][:, d] * scale, color=col, label=name)
    if executed is not None and "wrench" in executed:
        ax.plot(executed["times"], executed["wrench"][:, 1], ":", color="tab:orange",
                label="F_z commanded")
    ax.set_ylabel("wrench")
    ax.legend(fontsize=8, ncol=3)

    ax = axes[2]
    ax.plot(S["t"], S["q"][:, 2], "b-", label="planned pitch")
    if executed is not None:
        ax.plot(executed["times"], executed["q"][:, 2], "r--", label="simulated pitch")
    ax.set_ylabel("pitch (rad)")
    ax.legend(fontsize=8)

    ax = axes[3]
    for st in plan.stances:
        for n, style in ((41, "-"), (max(len(st.node_cells), 2), "o")):
            ts = np.linspace(0.0, st.duration, n)
            tau = np.full((n, 4), np.nan)
            for k, t in enumerate(ts):
                q, _ = st.state(t, plan.inertia)
                local = q - np.array([*st.foothold, 0.0])
                region = int(cs.stance_region(local, cfg_cs, tol=1e-6)[0])
                if region == cs.NONE:
                    continue
                legs = (0, 1) if region == cs.DS else ((0,) if region == cs.FS else (1,))
                d = fwp.force_distribution(local, st.wrench(t), cfg_cs, mu, legs)
                if d["feasible"]:
                    tau[k] = d["torques"].reshape(4)
            for i, name in enumerate(("front hip", "front knee", "back hip", "back knee")):
                ax.plot(st.t_touchdown + ts, tau[:, i], style, color=f"C{i}", ms=3,
                        label=name if (style == "-" and st is plan.stances[0]) else None)
    for sgn in (1, -1):
        ax.axhline(sgn * p.torque_limit, color="k", ls="--", lw=0.8)
    if executed is not None:
        ax.plot(executed["times"], np.abs(executed["torques"]).max(axis=1), color="0.6",
                lw=0.6, label="simulated max |tau|")
    ax.set_ylabel("joint torque (N m)")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=8, ncol=5)
    fig.tight_layout()
    return save_figure(fig, filename)
