"""Study ``bound`` (Fig. 3.4): bounding from rest, 1.0 m/s^2 to 2.5 m/s.

RF-MPC with Table B.1, Sim. Bound (N 6, T_pred 0.01 s, gamma 0.9, f_MPC
100 Hz, T_st 0.1 s, T_sw 0.16 s) on the SRB model (3.8); reference from the
planar model with Bezier force profiles and impulse scaling
(:class:`~panther_drake.reference.bounding.BoundingReference`).

Periodic-orbit measure: the Poincare section at each front touchdown (the
start of every gait cycle, period 0.26 s) samples ``(theta_y, w_y)`` (pitch
from ``log(R)``, body pitch rate); the orbit has converged when consecutive
section points agree, ``|s_{n+1} - s_n|`` (rad and rad/s, Euclidean) small.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.math.so3 import log_so3
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.studies.common import (
    bounding_reference,
    nominal_com,
    pyplot,
    rest_state,
    save_figure,
)
from panther_drake.studies.srb_runner import (
    SrbLog,
    SrbRunConfig,
    nominal_feet,
    run_srb,
    srb_params,
)

__all__ = ["plot", "poincare_section", "run", "simulate"]


def simulate(t_final: float = 4.0, v_target: float = 2.5, accel: float = 1.0,
             model: QuadrupedModel | None = None) -> SrbLog:
    """The bound of ``model`` (default Panther) from rest in its nominal stance, ramping
    at ``accel`` (m/s^2) to ``v_target`` (m/s), for ``t_final`` (s)."""
    model = model or panther_model()
    prm = srb_params(model)
    gait = GaitSchedule.bound(t_stance=0.1, t_swing=0.16)  # Table B.1, Sim. Bound
    ref = bounding_reference(model, t_stance=gait.t_stance, t_swing=gait.t_swing,
                             v_target=v_target, accel=accel)
    mpc = RfMpc(table_b1("bound"), prm)  # Table B.1, Sim. Bound
    p0 = nominal_com(model)
    return run_srb(mpc, ref, gait, rest_state(p0), nominal_feet(model, p0), model,
                   SrbRunConfig(t_final=t_final))


def poincare_section(log: SrbLog, period: float = 0.26) -> np.ndarray:
    """``(t, theta_y, w_y)`` at each cycle start (front touchdown), (n, 3)."""
    out = []
    n_cycles = int(log.t[-1] / period)
    for n in range(1, n_cycles + 1):
        i = int(np.argmin(np.abs(log.t - n * period)))
        R = log.x[i, 6:15].reshape(3, 3, order="F")
        out.append((log.t[i], log_so3(R)[1], log.x[i, 16]))
    return np.array(out)


def run(fast: bool = False, model: QuadrupedModel | None = None) -> tuple[dict, SrbLog]:
    """The study's metrics and log (``fast``: 3.4 s instead of 5 s)."""
    t_final = 3.4 if fast else 5.0
    log = simulate(t_final, model=model)
    sec = poincare_section(log)
    steps = np.linalg.norm(np.diff(sec[:, 1:], axis=0), axis=1)
    last = log.t >= log.t[-1] - 0.52  # the last two cycles
    m = {
        "study": "bound",
        "figure": "3.4",
        "fast": fast,
        "t_final_s": t_final,
        "fell": log.fell,
        "mean_vx_last_two_cycles_mps": float(log.x[last, 3].mean()),
        "vx_target_mps": 2.5,
        "poincare_theta_w": sec[:, 1:],
        "poincare_step_norms": steps,
        "poincare_step_last": float(steps[-1]) if steps.size else None,
        "pitch_amplitude_rad": float(np.ptp([log_so3(R)[1] for R in log.R[last]])),
        "max_abs_orientation_error_rad": np.abs(log.orientation_error()).max(axis=0),
        "mpc_success_rate": float(log.success.mean()),
        "wall_time_s": log.wall_time,
    }
    return m, log


def plot(log: SrbLog, path: str | Path) -> Path:
    """Fig. 3.4: (a) phase portrait (theta_y, w_y), (b) v_x, (c) vertical GRF FL, HL."""
    plt = pyplot()
    fig = plt.figure(figsize=(7, 8))
    ax_a = fig.add_subplot(3, 1, 1)
    th = np.array([log_so3(R)[1] for R in log.R])
    wy = log.x[:, 16]
    late = log.t >= log.t[-1] - 1.0
    ax_a.plot(th[~late], wy[~late], color="0.75", lw=0.8, label="transient")
    ax_a.plot(th[late], wy[late], "b", lw=1.2, label="last 1 s")
    sec = poincare_section(log)
    ax_a.plot(sec[:, 1], sec[:, 2], "r.", ms=6, label="front touchdowns")
    ax_a.set_xlabel(r"$\theta_y$ (rad)")
    ax_a.set_ylabel(r"$\omega_y$ (rad/s)")
    ax_a.legend(fontsize=8)
    ax_b = fig.add_subplot(3, 1, 2)
    ax_b.plot(log.t, log.x[:, 3], label="$v_x$")
    ax_b.plot(log.t, log.v_d[:, 0], "k--", lw=1, label="$v_{x,d}$")
    ax_b.set_ylabel("velocity (m/s)")
    ax_b.legend(fontsize=8)
    ax_c = fig.add_subplot(3, 1, 3)
    ax_c.plot(log.t, log.u[:, 2], lw=1, label="FL")
    ax_c.plot(log.t, log.u[:, 8], lw=1, label="HL")
    ax_c.set_ylabel("vertical GRF (N)")
    ax_c.set_xlabel("time (s)")
    ax_c.set_xlim(log.t[-1] - 1.0, log.t[-1])
    ax_c.legend(fontsize=8)
    for a in (ax_a, ax_b, ax_c):
        a.grid(True, alpha=0.3)
    ax_a.set_title("Bounding, RF-MPC on the SRB model (Fig. 3.4)")
    fig.tight_layout()
    return save_figure(fig, path)
