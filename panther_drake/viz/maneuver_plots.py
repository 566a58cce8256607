"""Figures of the maneuvers' runs: the squat jump's Figs. 2.11-2.12, the tumble's Fig. 3.16
and the twist jump's Fig. 3.5 on the full plant (plain data in, PNG out)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.outputs import save_figure

__all__ = ["plot_backflip_trials", "plot_squat_jump", "plot_twist_jump"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _phases(phase: np.ndarray, landing: float) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the timed phases (1 .. landing - 2) and of the landing."""
    p = np.rint(np.asarray(phase, dtype=float))
    return (p >= 1) & (p < landing - 1), p >= landing


def _shade(ax, t: np.ndarray, mask: np.ndarray, color: str, alpha: float) -> None:
    on = np.asarray(mask, dtype=bool)
    if not on.any():
        return
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=alpha, lw=0)


def _colored(ax, x: np.ndarray, y: np.ndarray, label: str) -> None:
    """``(x, y)`` drawn from red (first sample) to green (last), Fig. 2.12's coloring."""
    from matplotlib.collections import LineCollection

    pts = np.stack([x, y], axis=1)
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    s = np.linspace(0.0, 1.0, len(segs))
    colors = np.stack([1.0 - s, s, np.zeros_like(s), np.ones_like(s)], axis=1)
    ax.add_collection(LineCollection(segs, colors=colors, lw=1.5))
    ax.plot(x[0], y[0], "o", color="r", ms=4, label=f"{label}: touchdown")
    ax.plot(x[-1], y[-1], "s", color="g", ms=4, label=f"{label}: end")
    pad = 0.05 * max(np.ptp(x), np.ptp(y), 1e-3)
    ax.set_xlim(min(x.min(), 0) - pad, max(x.max(), 0) + pad)
    ax.set_ylim(min(y.min(), 0) - pad, max(y.max(), 0) + pad)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)


def plot_squat_jump(logs: dict, plan, t_start: float, path: str | Path,
                    title: str = "") -> Path:
    """Figs. 2.11 and 2.12 of a squat-jump run's ``logs``
    (:func:`panther_drake.sim.run.maneuver_logs`) and its TO ``plan``
    (:class:`~panther_drake.reference.squat_jump.SquatJumpPlan`), starting at ``t_start``
    (s): (a) the commanded total vertical GRF (the QP's) against the feed-forward (the
    TO's), (b) the vertical CoM velocity (true and estimated), with the jumping phase (1)
    and the landing phase (3) shaded as in Fig. 2.11; (c), (d) the x-y linear and angular
    velocities from the touchdown to the end, red to green, as Fig. 2.12."""
    plt = _pyplot()
    t = np.asarray(logs["t"], dtype=float)
    x, est = logs["true_body"], logs["estimate"]
    jump, landing = _phases(logs["phase"][:, 0], 3)
    fig = plt.figure(figsize=(11, 7.5))
    gs = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    ax_f, ax_v = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    ax_lin, ax_ang = fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])
    window = (t >= t_start - 0.1) & (t <= t_start + 1.6)
    tt = t[window]
    fz = logs["forces"][:, 2::3].sum(axis=1)
    ff = np.zeros_like(t)
    rel = t - t_start
    inside = (rel >= 0.0) & (rel <= plan.duration)
    ff[inside] = plan.sample(rel[inside])[2]
    ff[rel < 0.0] = plan.force[0]
    ax_f.plot(tt, fz[window], color="C0", lw=1.2, label="commanded (QP)")
    ax_f.plot(tt, ff[window], "--", color="C3", lw=1.2, label="feed-forward (TO)")
    ax_f.set_ylabel("vertical GRF (N)")
    ax_v.plot(tt, x[window, 5], color="C0", lw=1.2, label="true")
    ax_v.plot(tt, est[window, 5], ":", color="C1", lw=1.2, label="estimated")
    ax_v.set_ylabel(r"$\dot z$ of the CoM (m/s)")
    ax_v.set_xlabel("time (s)")
    for ax in (ax_f, ax_v):
        _shade(ax, tt, jump[window], "0.55", 0.35)
        _shade(ax, tt, landing[window], "0.8", 0.35)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    ax_f.set_title("(a) vertical GRF; shaded: (1) jumping, (3) landing", fontsize=9)
    ax_v.set_title("(b) vertical CoM velocity", fontsize=9)
    if landing.any():
        after = landing & (t <= t[np.argmax(landing)] + 1.0)
        _colored(ax_lin, x[after, 3], x[after, 4], "v")
        ax_lin.set_xlabel(r"$v_x$ (m/s)")
        ax_lin.set_ylabel(r"$v_y$ (m/s)")
        _colored(ax_ang, x[after, 15], x[after, 16], r"$\omega$")
        ax_ang.set_xlabel(r"$\omega_x$ (rad/s)")
        ax_ang.set_ylabel(r"$\omega_y$ (rad/s)")
    ax_lin.set_title("(c) landing: x-y velocity, 1 s from touchdown", fontsize=9)
    ax_ang.set_title("(d) landing: x-y angular velocity", fontsize=9)
    for ax in (ax_lin, ax_ang):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title or "Squat jump (Figs. 2.11-2.12)", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def _tube(ax, t: np.ndarray, runs: np.ndarray, color: str, label: str) -> None:
    """Mean (solid) and one-standard-deviation tube of ``runs`` (n, T)."""
    mean, std = runs.mean(axis=0), runs.std(axis=0)
    ax.plot(t, mean, color=color, lw=1.4, label=f"{label} (avg.)" if len(runs) > 1 else label)
    if len(runs) > 1:
        ax.fill_between(t, mean - std, mean + std, color=color, alpha=0.25, lw=0)


def plot_backflip_trials(trials: list[dict], perturbed: dict | None, path: str | Path,
                         title: str = "") -> Path:
    """Fig. 3.16 from the series of tumble runs (:func:`panther_drake.sim.run.
    backflip_series`): the mean and one-standard-deviation tube of ``trials`` and, dash-dot,
    the ``perturbed`` run (the 130 mm stage) in (a) and (c): (a) the CoM height, (b) the
    knee torques of FL and HL, (c) the pitch angle against ``log(R)_y``, (d)
    ``kappa^-1`` (3.4).  Deep shade: four feet in contact; light: the hind feet; none:
    the impedance phase."""
    plt = _pyplot()
    n = min(len(s["t"]) for s in trials)
    t = trials[0]["t"][:n]

    def stack(key):
        return np.array([s[key][:n] for s in trials])

    fig, axes = plt.subplots(4, 1, figsize=(7.5, 10), sharex=True)
    _tube(axes[0], t, stack("com_height"), "C0", "CoM height")
    _tube(axes[1], t, stack("knee_FL"), "C0", "knee FL")
    _tube(axes[1], t, stack("knee_HL"), "C3", "knee HL")
    _tube(axes[2], t, stack("pitch"), "C1", r"pitch $\theta$")
    _tube(axes[2], t, stack("rotation_y"), "C2", r"$\log(R)^\vee_y$")
    _tube(axes[3], t, stack("kappa_inv"), "C3", r"$\kappa^{-1}(T_\Theta)$")
    if perturbed is not None:
        m = min(len(perturbed["t"]), n)
        kw = {"color": "k", "ls": "-.", "lw": 1.1}
        axes[0].plot(perturbed["t"][:m], perturbed["com_height"][:m], label="pert. (130 mm)",
                     **kw)
        axes[2].plot(perturbed["t"][:m], perturbed["pitch"][:m], label=r"pert. $\theta$", **kw)
        axes[2].plot(perturbed["t"][:m], perturbed["rotation_y"][:m],
                     label=r"pert. $\log(R)_y$", **{**kw, "color": "0.35"})
    axes[3].axhline(0.1, color="r", ls=":", lw=0.8)
    axes[3].set_yscale("log")
    axes[3].set_ylim(1e-3, 1.5)
    end = trials[0]["phase_end"]
    for ax in axes:
        ax.axvspan(0.0, end[0], color="0.55", alpha=0.35, lw=0)
        ax.axvspan(end[0], end[1], color="0.82", alpha=0.35, lw=0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0].set_ylabel("CoM height (m)")
    axes[1].set_ylabel("knee torque (N m)")
    axes[2].set_ylabel("angle (rad)")
    axes[3].set_ylabel(r"$\kappa^{-1}$")
    axes[3].set_xlabel("time from the tumble's start (s)")
    fig.suptitle(title or f"Controlled tumble, {len(trials)} trial(s) (Fig. 3.16)",
                 fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_twist_jump(runs: dict[str, dict], t_start: float, maneuver, path: str | Path,
                    title: str = "") -> Path:
    """Fig. 3.5 (c)-(e) on the full plant for the runs' logs (label -> logs of
    :func:`panther_drake.sim.run.simulate_twist_jump`): ``|e_R|`` and ``|e_p|`` of (3.44)
    and ``kappa^-1`` (3.4) against time from the jump's start, the reference's
    ``kappa^-1`` red; deep shade: four feet in contact, light: the hind feet."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    for j, (label, logs) in enumerate(runs.items()):
        t = np.asarray(logs["t"]) - t_start
        color = f"C{j}"
        axes[0].plot(t, logs["e_R"], color=color,
                     label=f"{label}: stance peak "
                           f"{np.max(logs['e_R'][_stance(logs)]):.3f} rad")
        axes[1].plot(t, logs["e_p"], color=color,
                     label=f"{label}: stance peak "
                           f"{np.max(logs['e_p'][_stance(logs)]):.3f} m")
        axes[2].semilogy(t, np.maximum(logs["kappa_inv"], 1e-4), color=color, label=label)
        if j == 0:
            axes[2].semilogy(t, np.maximum(logs["kappa_inv_reference"], 1e-4), "r--",
                             lw=0.9, label="reference")
    axes[0].axhline(0.3, color="k", ls=":", lw=0.8)
    axes[2].axhline(0.1, color="r", ls=":", lw=0.8)
    end = maneuver.phase_end
    for ax in axes:
        ax.axvspan(0.0, end[0], color="0.55", alpha=0.35, lw=0)
        ax.axvspan(end[0], end[1], color="0.82", alpha=0.35, lw=0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel(r"$|e_R|$ (rad)")
    axes[1].set_ylabel(r"$|e_p|$ (m)")
    axes[2].set_ylabel(r"$\kappa^{-1}(T_\Theta)$")
    axes[2].set_xlabel("time from the jump's start (s)")
    fig.suptitle(title or "Twist jump off a slope on the full plant (Fig. 3.5)", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def _stance(logs: dict) -> np.ndarray:
    p = np.rint(np.asarray(logs["phase"])[:, 0])
    return (p == 1) | (p == 2)
