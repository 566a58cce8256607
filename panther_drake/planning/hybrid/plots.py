"""Figures of the hybrid planner: a planning result (as Figs. 5.4-5.5) and the map (Fig. 5.3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.planning.hybrid.planner import HybridResult
from panther_drake.planning.hybrid.reachability import ReachabilityMap
from panther_drake.planning.plan import A_G
from panther_drake.planning.terrain import Terrain

__all__ = ["plot_map", "plot_result"]


def _figure(figsize):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt, plt.figure(figsize=figsize)


def plot_result(result: HybridResult, terrain: Terrain, filename: str | Path | None = None,
                ax=None, arrow_scale: float = 0.06):
    """Terrain, tree (grey), RRT path (dashed), shortcut path, stances with touchdown (blue)
    and liftoff (red) velocities, planned flights (black).  Returns the axes."""
    plt = None
    if ax is None:
        plt, fig = _figure((10, 4.5))
        ax = fig.add_subplot(111)
    terrain.plot(ax)
    tree = result.tree
    for i in range(1, tree.n):
        pts = tree.flights[i]
        if pts is not None:
            ax.plot(pts[:, 0], pts[:, 1], color="0.75", lw=0.5,
                    alpha=1.0 if tree.alive[i] else 0.3, zorder=2)
    if result.path:
        P = np.array([n.p for n in result.path])
        ax.plot(P[:, 0], P[:, 1], "o--", color="tab:orange", ms=3, lw=0.8, zorder=3,
                label=f"RRT path ({len(P) - 1} jumps)")
    ax.plot(*tree.X[0, :2], "o", color="tab:green", ms=8, zorder=5, label="start")
    plan = result.plan
    if plan is not None:
        m = plan.mass
        for k, s in enumerate(plan.stances):
            ts = np.linspace(0, s.duration, 40)
            P, _ = s.state(ts, m)
            ax.plot(P[:, 0], P[:, 1], color="tab:purple", lw=2, zorder=4)
            ax.plot(*s.foot, "k^", ms=5, zorder=5)
            p_lo, v_lo = s.liftoff_state(m)
            if k > 0:
                ax.arrow(*s.com_touchdown, *(arrow_scale * s.vel_touchdown), color="tab:blue",
                         width=0.006, zorder=6)
            if np.linalg.norm(v_lo) > 1e-2:
                ax.arrow(*p_lo, *(arrow_scale * v_lo), color="tab:red", width=0.006, zorder=6)
            if k + 1 < len(plan.stances):
                T = plan.stances[k + 1].t_touchdown - s.t_liftoff
                tf = np.linspace(0, T, 50)
                F = p_lo + np.outer(tf, v_lo) + 0.5 * np.outer(tf * tf, A_G)
                ax.plot(F[:, 0], F[:, 1], "k-", lw=1.2, zorder=4)
        ax.plot([], [], "k-", label=f"plan ({len(plan.stances) - 1} jumps)")
        ax.plot([], [], color="tab:blue", label="touchdown velocity")
        ax.plot([], [], color="tab:red", label="liftoff velocity")
    elif result.path_shortcut:
        P = np.array([n.p for n in result.path_shortcut])
        ax.plot(P[:, 0], P[:, 1], "k-", lw=1.2, label="shortcut path")
    t = result.timings
    ax.set_title(f"{terrain.name}: {'solved' if result.success else result.message}, "
                 f"{t.get('total', 0):.2f} s (RRT {t.get('rrt', 0):.2f}, shortcut "
                 f"{t.get('shortcut', 0):.3f}, TO {t.get('to', 0):.2f}), tree {tree.n}, "
                 f"TO2 {result.to2_uses}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    if plt is not None and filename is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(filename, dpi=120)
        plt.close(ax.figure)
    return ax


def plot_map(rmap: ReachabilityMap, filename: str | Path | None = None,
             samples: tuple[tuple[float, float], ...] = ((1.5, -2.33), (-1.5, -3.0))):
    """Fig. 5.3: area of R(v_in) per grid v_in (bottom) and two sample sets (top)."""
    plt, fig = _figure((10, 7))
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
        fig.savefig(filename, dpi=110)
        plt.close(fig)
    return fig
