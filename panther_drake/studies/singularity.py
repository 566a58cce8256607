"""Study ``singularity`` (Fig. 3.1): pose control near the Euler-angle singularity.

Setup (Section 3.1.1).  The singular pose is ``R_s = R_y(pi/2)`` (pitch +pi/2);
the desired poses are ``R_d = R_y(delta) R_s`` for ``delta`` from 0 to 1 rad
(``|log(R_s^T R_d)| = delta``).  All four feet are fixed (glued), so the GRF may
point in any direction: no friction pyramid or normal-force bounds
(``mu=None``).  The feet sit where a nominal stance (0.2 m below the hips
along body z) puts them for the desired pose; the CoM reference is fixed.
Each pose is simulated for 0.5 s with RF-MPC and EA-MPC (Table B.1, Sim. Pose
gains, f_MPC 100 Hz) from the same perturbed initial state -- the thesis does
not state the initial condition, so a deterministic perturbation is chosen:
CoM offset (1, 1, -1) cm, orientation ``R_d exp(0.1 (1, 1, 1))`` and angular
velocity (1, 1, 1) rad/s -- and the CoM deviation ``|p - p_d|`` at 0.5 s is
reported with ``kappa^{-1}(T_Theta(R_d))`` (3.4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.control.ea_mpc import EaMpc
from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.dynamics.srb import SrbParams, state_from
from panther_drake.math.so3 import euler_zyx_from_rotation, exp_so3, kappa_inv
from panther_drake.reference.trot import PoseReference
from panther_drake.sim.srb_runner import SrbRunConfig, nominal_feet, run_srb
from panther_drake.studies.common import pyplot, save_figure

__all__ = ["plot", "run"]

P_D = np.array([0.0, 0.0, 0.2])  # nominal CoM height (DESIGN.md, RF-MPC code)
DP0 = np.array([0.01, 0.01, -0.01])  # chosen initial CoM offset (m)
XI0 = np.array([0.1, 0.1, 0.1])  # chosen initial orientation offset (rad)
W0 = np.array([1.0, 1.0, 1.0])  # chosen initial angular velocity (rad/s)


def run(fast: bool = False, deltas: np.ndarray | None = None, t_final: float = 0.5) -> dict:
    """Run the study; returns the metrics dict (with the per-pose data)."""
    if deltas is None:
        deltas = np.array([0.0, 0.1, 0.2, 0.3, 0.6, 1.0]) if fast else np.linspace(0, 1, 21)
    prm = SrbParams.panther()
    R_s = exp_so3(np.array([0.0, np.pi / 2, 0.0]))
    out = {"rf_mpc": [], "ea_mpc": []}
    out_R = {"rf_mpc": [], "ea_mpc": []}
    fell = {"rf_mpc": [], "ea_mpc": []}
    kinv = []
    for delta in deltas:
        R_d = exp_so3(np.array([0.0, float(delta), 0.0])) @ R_s
        kinv.append(kappa_inv(euler_zyx_from_rotation(R_d)))
        ref = PoseReference(p=P_D, R=R_d, mass=prm.mass, gravity=prm.gravity)
        feet = nominal_feet(P_D, R_d)
        x0 = state_from(P_D + DP0, np.zeros(3), R_d @ exp_so3(XI0), W0)
        for name, cls in (("rf_mpc", RfMpc), ("ea_mpc", EaMpc)):
            mpc = cls(table_b1("pose", mu=None), prm)  # Table B.1, Sim. Pose; feet glued
            log = run_srb(mpc, ref, GaitSchedule.stand(), x0, feet, prm,
                          SrbRunConfig(t_final=t_final, fall_distance=2.0, fall_angle=3.0))
            out[name].append(float(np.linalg.norm(log.x[-1, 0:3] - P_D)))
            out_R[name].append(float(np.linalg.norm(log.orientation_error()[-1])))
            fell[name].append(bool(log.fell))
    deltas = np.asarray(deltas, float)
    near = deltas < 0.3
    m = {
        "study": "singularity",
        "figure": "3.1",
        "fast": fast,
        "t_final_s": t_final,
        "delta_rad": deltas,
        "kappa_inv": kinv,
        "com_deviation_m": out,
        "orientation_error_rad": out_R,
        "fell": fell,
        "rf_max_com_deviation_m": max(out["rf_mpc"]),
        "ea_max_com_deviation_near_m": max(np.asarray(out["ea_mpc"])[near], default=0.0),
        "ea_max_com_deviation_far_m": max(np.asarray(out["ea_mpc"])[~near], default=0.0),
        "rf_any_fell": any(fell["rf_mpc"]),
        "ea_any_fell": any(fell["ea_mpc"]),
    }
    return m


def plot(m: dict, path: str | Path) -> Path:
    """Fig. 3.1(b): CoM deviation (log scale) and kappa^-1 against delta."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    d = np.asarray(m["delta_rad"])
    for name, style, label in (("rf_mpc", "o-", "RF-MPC"), ("ea_mpc", "s--", "EA-MPC")):
        y = np.maximum(np.asarray(m["com_deviation_m"][name]), 1e-9)
        ax.semilogy(d, y, style, label=label)
    ax.set_xlabel(r"$|\log(R_s^T R_d)^\vee|$ (rad)")
    ax.set_ylabel(f"CoM deviation after {m['t_final_s']} s (m)")
    ax.axvline(0.3, color="grey", lw=0.8, ls=":")
    ax.grid(True, which="both", alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(d, m["kappa_inv"], "r-", lw=1.5, label=r"$\kappa^{-1}(T_\Theta)$")
    ax2.axhline(0.15, color="r", lw=0.8, ls=":")
    ax2.set_ylabel(r"$\kappa^{-1}(T_\Theta)$", color="r")
    ax2.set_ylim(0, 1)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right")
    ax.set_title("Pose control near the Euler-angle singularity (Fig. 3.1)")
    fig.tight_layout()
    return save_figure(fig, path)
