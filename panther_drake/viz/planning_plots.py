"""Figures of the jumping planners (Chapters 4-5), drawn with matplotlib.

- :func:`plot_terrain`: a :class:`~panther_drake.planning.terrain.Terrain` in the world x-z
  plane (m): segments, the ground below them, the goal (purple), forbidden regions (red).
- :func:`plot_micp_plan`: an R1 plan of the MICP planner (as Figs. 4.5-4.6): CoM path and
  footholds, GRF profiles, joint torques against the limit.
- :func:`plot_hybrid_result`: a run of the hybrid planner (as Figs. 5.4-5.5): tree, paths,
  stances with touchdown and liftoff velocities, flights.
- :func:`plot_reachability_map`: the velocity reachability map (Fig. 5.3).
- :func:`plot_sweeps`: the Fig. 5.7 (b)-(c) sweeps of ``panther bench hybrid``.

matplotlib is imported when a figure is drawn (the Agg backend when the figure is written
to a file), so importing this module costs nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.outputs import save_figure
from panther_drake.planning.hybrid.planner import HybridResult
from panther_drake.planning.hybrid.reachability import ReachabilityMap
from panther_drake.planning.micp.cspace import joint_torques
from panther_drake.planning.plan import A_G, JumpPlan
from panther_drake.planning.terrain import Terrain

__all__ = ["plot_hybrid_result", "plot_micp_plan", "plot_reachability_map", "plot_sweeps",
           "plot_terrain"]


def _pyplot():
    """pyplot on the Agg backend (figures go to files; no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_terrain(ax, terrain: Terrain, color: str = "0.35") -> None:
    """Draws ``terrain`` on ``ax`` (x-z plane, m, equal axes): segments, the ground below
    them (0.2 m deep), the goal (purple) and forbidden regions (red, hatched), each kind
    labelled once for the legend."""
    z_floor = min(min(s.z_lo, s.z_hi) for s in terrain.segments) - 0.2
    for k, s in enumerate(terrain.segments):
        ax.fill([s.x_lo, s.x_hi, s.x_hi, s.x_lo], [s.z_lo, s.z_hi, z_floor, z_floor],
                color="0.85", zorder=0, label="ground" if k == 0 else None)
        ax.plot([s.x_lo, s.x_hi], [s.z_lo, s.z_hi], color=color, lw=2, zorder=1,
                label="terrain segment (footholds allowed)" if k == 0 else None)
    if terrain.goal is not None:
        V = terrain.goal.array()
        ax.fill(V[:, 0], V[:, 1], color="tab:purple", alpha=0.3, label="goal", zorder=1)
    for k, region in enumerate(terrain.forbidden):
        V = region.array()
        ax.fill(V[:, 0], V[:, 1], color="tab:red", alpha=0.3, hatch="//", zorder=1,
                label="forbidden region" if k == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")


def _legend_outside(ax, fontsize: int = 7) -> None:
    """The legend right of the axes, off the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=fontsize,
              borderaxespad=0.0)


def plot_micp_plan(plan: JumpPlan, terrain: Terrain, config, filename: str | Path,
                   executed: dict | None = None) -> Path:
    """Writes a 3-panel figure of an R1 plan and returns its path: terrain, planned CoM and
    footholds (numbered); GRF ``[Fx, Fz]`` (N) in stance; hip and knee torques
    ``-J(q)^T u`` (N m, (4.11)) densely and at the ``config.n_nodes`` nodes, against
    ``+-torque_limit``.  ``config`` is the plan's ``R1PlanConfig``; ``executed`` (from
    ``sim.r1_execute.execute_plan``) adds the simulated whole-robot CoM, less the foot
    radius by which the simulation lifts it.  Every drawn element is in a legend, right of
    its panel."""
    plt = _pyplot()
    par = config.params
    fig, axes = plt.subplots(3, 1, figsize=(11, 10), gridspec_kw={"height_ratios": [2, 1, 1]},
                             layout="constrained")
    ax = axes[0]
    plot_terrain(ax, terrain)
    S = plan.sample(2e-3)
    ax.plot(S["com"][:, 0], S["com"][:, 1], "b-", label="planned CoM")
    if executed is not None:
        c = executed["com"] - np.array([0.0, par.foot_radius])
        ax.plot(c[:, 0], c[:, 1], "r--", label="simulated CoM")
    for j, s in enumerate(plan.stances):
        ax.plot(*s.foot, "ko", label="foothold (stance number)" if j == 0 else None)
        ax.annotate(f"{j}", s.foot, textcoords="offset points", xytext=(4, -12))
    # Frame the terrain and the plan (a fallen simulation would otherwise squash the view).
    x_lo, x_hi = terrain.x_range
    z_lo = min(min(s.z_lo, s.z_hi) for s in terrain.segments) - 0.2
    ax.set_xlim(min(x_lo, S["com"][:, 0].min()) - 0.05, max(x_hi, S["com"][:, 0].max()) + 0.05)
    ax.set_ylim(z_lo, S["com"][:, 1].max() + 0.15)
    _legend_outside(ax, 8)
    ax.set_title(f"{terrain.name}: {len(plan.stances) - 1} jump(s)")
    t = S["t"]
    axes[1].plot(t, np.where(S["stance"], S["grf"][:, 0], np.nan), label="Fx")
    axes[1].plot(t, np.where(S["stance"], S["grf"][:, 1], np.nan), label="Fz")
    axes[1].set_ylabel("GRF in stance (N)")
    _legend_outside(axes[1], 8)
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
        axes[2].axhline(sign * par.torque_limit, color="r", ls=":",
                        label="torque limit" if sign > 0 else None)
    axes[2].plot([], [], "C0", label="hip")
    axes[2].plot([], [], "C1", label="knee")
    axes[2].plot([], [], "k.", label="at the MICP's nodes")
    axes[2].set_ylabel("torque (N m)")
    axes[2].set_xlabel("t (s)")
    _legend_outside(axes[2], 8)
    return save_figure(fig, filename, dpi=90)


#: The ``gid`` of each planned flight's line in :func:`plot_hybrid_result` (one per jump).
FLIGHT_GID = "planned_flight"


def plot_hybrid_result(result: HybridResult, terrain: Terrain,
                       filename: str | Path | None = None, ax=None,
                       arrow_scale: float = 0.06):
    """Terrain, the RRT's tree (its explored flights, grey), the RRT path (dashed), the
    shortcut path, and the plan: each stance's CoM path (purple) over its foothold (black
    triangle) with its touchdown (blue) and liftoff (red) velocities (arrows
    ``arrow_scale`` s long: m per m/s), and one flight (black, numbered) per jump.  Every
    drawn element is in the legend, right of the axes.  Draws on ``ax``, or on a new figure
    written to ``filename``.  Returns the axes."""
    own = ax is None
    if own:
        fig = _pyplot().figure(figsize=(13, 4.8), layout="constrained")
        ax = fig.add_subplot(111)
    plot_terrain(ax, terrain)
    tree = result.tree
    explored = 0
    for i in range(1, tree.n):
        pts = tree.flights[i]
        if pts is not None:
            ax.plot(pts[:, 0], pts[:, 1], color="0.75", lw=0.5,
                    alpha=1.0 if tree.alive[i] else 0.3, zorder=2,
                    label="RRT tree: explored flights (faint: pruned)" if explored == 0
                    else None)
            explored += 1
    if result.path:
        P = np.array([n.p for n in result.path])
        ax.plot(P[:, 0], P[:, 1], "o--", color="tab:orange", ms=3, lw=0.8, zorder=3,
                label=f"RRT path ({len(P) - 1} jumps)")
    ax.plot(*tree.X[0, :2], "o", color="tab:green", ms=8, zorder=5, label="start")
    plan = result.plan
    if plan is not None:
        m = plan.mass
        jumps = len(plan.stances) - 1
        for k, s in enumerate(plan.stances):
            ts = np.linspace(0, s.duration, 40)
            P, _ = s.state(ts, m)
            ax.plot(P[:, 0], P[:, 1], color="tab:purple", lw=2, zorder=4,
                    label="stance: CoM path (TO)" if k == 0 else None)
            ax.plot(*s.foot, "k^", ms=5, zorder=5, label="foothold" if k == 0 else None)
            p_lo, v_lo = s.liftoff_state(m)
            if k > 0:
                ax.arrow(*s.com_touchdown, *(arrow_scale * s.vel_touchdown), color="tab:blue",
                         width=0.006, zorder=6)
            if np.linalg.norm(v_lo) > 1e-2:
                ax.arrow(*p_lo, *(arrow_scale * v_lo), color="tab:red", width=0.006, zorder=6)
            if k + 1 < len(plan.stances):
                T = plan.stances[k + 1].t_touchdown - s.t_liftoff
                tf = np.linspace(0, T, 50)
                F = p_lo + np.outer(tf, v_lo) + 0.5 * np.outer(tf * tf, A_G)  # (4.5)
                ax.plot(F[:, 0], F[:, 1], "k-", lw=1.2, zorder=4, gid=FLIGHT_GID,
                        label=f"planned flight ({jumps} jumps, numbered)" if k == 0
                        else None)
                top = int(np.argmax(F[:, 1]))
                ax.annotate(f"{k + 1}", F[top], textcoords="offset points", xytext=(0, 4),
                            ha="center", fontsize=8, zorder=7)
        ax.plot([], [], color="tab:blue", label="touchdown velocity")
        ax.plot([], [], color="tab:red", label="liftoff velocity")
    elif result.path_shortcut:
        P = np.array([n.p for n in result.path_shortcut])
        ax.plot(P[:, 0], P[:, 1], "k-", lw=1.2, label="shortcut path")
    t = result.timings
    ax.set_title(f"{terrain.name}: {'solved' if result.success else result.message}, "
                 f"{t.get('total', 0):.2f} s (RRT {t.get('rrt', 0):.2f}, shortcut "
                 f"{t.get('shortcut', 0):.3f}, trajectory optimization {t.get('to', 0):.2f}); "
                 f"tree {tree.n} nodes; two-stance TO^2 used {result.to2_uses} time(s)",
                 fontsize=9)
    _legend_outside(ax)
    if own and filename is not None:
        save_figure(ax.figure, filename, dpi=120)
    return ax


def plot_reachability_map(rmap: ReachabilityMap, filename: str | Path | None = None,
                          samples: tuple[tuple[float, float], ...] = ((1.5, -2.33),
                                                                      (-1.5, -3.0))):
    """Fig. 5.3: the area of R(v_in) ((m/s)^2) per grid touchdown velocity v_in (bottom) and,
    for the grid cells nearest to the ``samples`` v_in (m/s), the liftoff velocities TO^1
    solves and fails with their convex hull R(v_in) (top).  Returns the figure (written to
    ``filename`` and closed if given)."""
    fig = _pyplot().figure(figsize=(10, 7))
    g = rmap.grid
    nx, nz = int(g.vin_x[2]), int(g.vin_z[2])
    areas = rmap.areas().reshape(nz, nx)
    ax = fig.add_subplot(2, 1, 2)
    im = ax.imshow(areas, origin="lower", aspect="auto", cmap="viridis",
                   extent=[g.vin_x[0], g.vin_x[1], g.vin_z[0], g.vin_z[1]])
    fig.colorbar(im, ax=ax, label="area of R(v_in) (m^2/s^2)")
    ax.set_xlabel("v_in,x (m/s)")
    ax.set_ylabel("v_in,z (m/s)")
    n_out = len(rmap.vout)
    for a, v in enumerate(samples):
        i = rmap.vin_index(np.array(v))
        if i is None:
            continue
        vin = rmap.vin[i]
        ax.plot(*vin, "r*", ms=12)
        top = fig.add_subplot(2, 2, a + 1)
        ok = rmap.success[i, :n_out]
        top.plot(rmap.vout[~ok, 0], rmap.vout[~ok, 1], ".", color="0.7", label="TO^1 fails")
        top.plot(rmap.vout[ok, 0], rmap.vout[ok, 1], "x", color="tab:blue", label="TO^1 solves")
        hull = rmap.forward(vin)
        if hull is not None:
            V = np.vstack([hull.vertices, hull.vertices[:1]])
            top.plot(V[:, 0], V[:, 1], "r-", lw=1, label="convex hull R(v_in)")
        top.set_title(f"R(v_in = [{vin[0]:.2f}, {vin[1]:.2f}])", fontsize=9)
        top.set_xlabel("v_out,x (m/s)")
        top.set_ylabel("v_out,z (m/s)")
        top.legend(fontsize=7)
    fig.tight_layout()
    if filename is not None:
        save_figure(fig, filename, dpi=110)
    return fig


#: Legend labels of the planners of the Fig. 5.7 sweeps (``benchmarks.hybrid``).
SWEEP_LABELS = {"hybrid": "hybrid", "quasi_static": "quasi-static R(rest)",
                "quasi_static_envelope": "quasi-static v_max envelope",
                "micp": "MICP (2 jumps)"}


def plot_sweeps(sweeps: dict, path: str) -> str:
    """Fig. 5.7 (b)-(c): success rate and CPU time (s) of the successful trials (mean,
    shaded +- one standard deviation clipped at zero, as the thesis' figure) vs h
    (w = 0.4 m) and vs w (h = 0.5 m), from ``benchmarks.hybrid.run_sweeps``; writes
    ``path`` (PNG) and returns it."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col")
    colors = {"hybrid": "tab:blue", "quasi_static": "tab:orange",
              "quasi_static_envelope": "tab:green", "micp": "tab:red"}
    for col, (label, var) in enumerate((("sweep_h_w0.4", "h"), ("sweep_w_h0.5", "w"))):
        sec = sweeps.get(label, {})
        for p, rows in sec.items():
            x = np.array([r[var] for r in rows])
            if p == "micp":
                rate = np.array([1.0 if r["success"] else 0.0 for r in rows])
                t = np.array([r.get("cpu_time_s", r["time_total_s"]) if r["success"] else np.nan
                              for r in rows])
                sd = np.zeros_like(t)
            else:
                rate = np.array([r["successes"] / r["trials"] for r in rows])
                t = np.array([r.get("cpu_time_ok_mean_s", np.nan) for r in rows], float)
                sd = np.array([r.get("cpu_time_ok_std_s", np.nan) for r in rows], float)
            c = colors[p]
            n = "" if p == "micp" else f" ({rows[0]['trials']} seeds)"
            axes[0, col].plot(x, rate, "o-", color=c, label=SWEEP_LABELS[p] + n)
            axes[1, col].plot(x, t, "o-", color=c, label=SWEEP_LABELS[p] + n)
            if p != "micp":
                axes[1, col].fill_between(x, np.maximum(t - sd, 0.0), t + sd, color=c,
                                          alpha=0.2)
        axes[0, col].set_ylabel("success rate")
        axes[0, col].set_ylim(-0.05, 1.05)
        axes[1, col].set_ylim(bottom=0.0)
        axes[1, col].set_ylabel("CPU time of successful runs (s)")
        axes[1, col].set_xlabel(f"{var} (m)" + ("  (w = 0.4 m)" if var == "h" else
                                                "  (h = 0.5 m)"))
        axes[0, col].set_title("Fig. 5.7 (b): vary h" if var == "h" else
                               "Fig. 5.7 (c): vary w")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return path
