"""Study ``singularity`` (Fig. 3.1): pose control near the Euler-angle singularity.

Setup (Section 3.1.1).  The singular pose is ``R_s = R_y(pi/2)`` (pitch +pi/2);
the desired poses are ``R_d = R_y(delta) R_s`` for ``delta`` from 0 to 1 rad
(``|log(R_s^T R_d)| = delta``; Z-Y-X extraction gives ``Theta_d = (pi, pi/2 -
delta, pi)``).  All four feet are fixed (glued), so the GRF may point in any
direction: no friction pyramid or normal-force bounds (``mu=None``).  The feet
sit where the nominal stance (the nominal CoM height below the hips along body
z) puts them for the desired pose; the CoM reference is fixed at the nominal
height.  Each pose is simulated for 0.5 s
(Section 3.1.1) on (3.8) at 1 ms with RF-MPC and two EA-MPC variants
(:mod:`panther_drake.control.ea_mpc`: the first-order Taylor linearization of
``T_Theta^{-1} w`` about the operating point, and ``T_Theta^{-1}`` frozen at
the operating point as in the convex MPC [29]), all with Table B.1's Sim. Pose
gains (N 7, T_pred 0.05 s, f_MPC 100 Hz).

Initial condition.  The thesis does not state it ("a perturbation"); we use a
deterministic one, the same for every pose and controller: CoM offset
:data:`DP0` = (1, 1, -1) cm, orientation ``R_d exp(XI0)`` with :data:`XI0` =
0.1 (1, 1, 1) rad (0.17 rad, body frame) and body angular velocity :data:`W0`
= (1, 1, 1) rad/s.  In full mode a sweep of stronger perturbations (up to 0.87
rad or 10.4 rad/s) at delta = 0.05, 0.2 and 1 rad is reported as well
(:data:`SWEEP`).

Reported: the CoM deviation ``|p - p_d|`` at 0.5 s, the orientation error
``|log(R_d^T R)|`` at 0.5 s, and ``kappa^{-1}(T_Theta(R_d))`` (3.4).

Outcome.  The thesis' EA-MPC degrades sharply for ``delta < 0.3`` rad; ours does
not (the metric ``expectation_reproduced``; the numbers are in the README's "What
reproduces").  Our reading: the ill-conditioning of ``T_Theta`` near pitch pi/2
amplifies Euler-angle errors only along the direction in which roll and yaw change
together, which is a nearly null *physical* rotation, so the QP corrects it with
small angular velocities; with the exact model and replanning at 100 Hz the
controller stays well behaved.

What we tried (scripts, not shipped), to find the thesis' degradation before settling
on this setup: other EA-MPC variants (``T_Theta^{-1}`` at the reference instead of
the operating point, the small-angle ``R_z(psi)^T`` of the convex MPC [29], MIT
Cheetah convex-MPC weights as a guess at the thesis' "[94]", the raw difference
``Theta_d - Theta`` without the 2 pi shift), initial conditions whose transient must
cross pitch pi/2, random perturbations, and a plant integrated in Euler angles.  None
degrades the EA-MPC systematically near the singularity (the raw difference fails at
every pose, the wrapping bug described in :mod:`panther_drake.control.ea_mpc`), so
the study keeps the two faithful variants and one deterministic perturbation; the
measurements are in ``benchmarks/README.md``, section ``studies``.  The thesis'
failure must come from a detail it does not state: its EA-MPC parameters are those
of its reference [94], which we could not consult.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.control.ea_mpc import EaMpc
from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.dynamics.srb import state_from
from panther_drake.math.so3 import euler_zyx_from_rotation, exp_so3, kappa_inv
from panther_drake.reference.trot import PoseReference
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.studies.common import nominal_com, pyplot, save_figure
from panther_drake.studies.srb_runner import SrbRunConfig, nominal_feet, run_srb, srb_params

__all__ = ["CONTROLLERS", "DP0", "SWEEP", "W0", "XI0", "plot", "run", "run_pose"]

DP0 = np.array([0.01, 0.01, -0.01])  # chosen initial CoM offset (m)
XI0 = np.array([0.1, 0.1, 0.1])  # chosen initial orientation offset (rad, body frame)
W0 = np.array([1.0, 1.0, 1.0])  # chosen initial body angular velocity (rad/s)
#: Stronger perturbations (orientation offset per axis (rad), angular velocity
#: per axis (rad/s)) tried in full mode, each along (1, 1, 1).
SWEEP = ((0.3, 0.0), (0.5, 0.0), (0.0, 3.0), (0.0, 6.0), (0.3, 5.0), (0.1, 10.0))
SWEEP_DELTAS = (0.05, 0.2, 1.0)

#: name -> (label, factory(config, params))
CONTROLLERS = {
    "rf_mpc": ("RF-MPC", lambda c, p: RfMpc(c, p)),
    "ea_mpc": ("EA-MPC (Taylor in Theta)", lambda c, p: EaMpc(c, p, rate_jacobian=True)),
    "ea_mpc_frozen_T": ("EA-MPC (T_Theta frozen at op.)",
                        lambda c, p: EaMpc(c, p, rate_jacobian=False)),
}
R_S = exp_so3(np.array([0.0, np.pi / 2, 0.0]))  # the singular pose, pitch +pi/2


def run_pose(name: str, delta: float, xi0: np.ndarray = XI0, w0: np.ndarray = W0,
             dp0: np.ndarray = DP0, t_final: float = 0.5,
             model: QuadrupedModel | None = None) -> dict:
    """One pose-control run of controller ``name`` at ``R_d = R_y(delta) R_s`` for
    ``model`` (default Panther), its CoM held at the nominal height.

    Returns ``com_deviation_m`` and ``orientation_error_rad`` at ``t_final`` (s),
    ``fell`` and ``mpc_success_rate``."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    model = model or panther_model()
    prm = srb_params(model)
    p_d = nominal_com(model)
    R_d = exp_so3(np.array([0.0, float(delta), 0.0])) @ R_S
    ref = PoseReference(p=p_d, R=R_d, mass=prm.mass, gravity=prm.gravity)
    feet = nominal_feet(model, p_d, R_d)
    x0 = state_from(p_d + np.asarray(dp0, float), np.zeros(3),
                    R_d @ exp_so3(np.asarray(xi0, float)), np.asarray(w0, float))
    mpc = CONTROLLERS[name][1](table_b1("pose", mu=None), prm)  # Table B.1, Sim. Pose
    log = run_srb(mpc, ref, GaitSchedule.stand(), x0, feet, model,
                  SrbRunConfig(t_final=t_final, fall_distance=2.0, fall_angle=3.0))
    return {"com_deviation_m": float(np.linalg.norm(log.x[-1, 0:3] - p_d)),
            "orientation_error_rad": float(np.linalg.norm(log.orientation_error()[-1])),
            "fell": bool(log.fell), "mpc_success_rate": float(log.success.mean())}


def run(fast: bool = False, deltas: np.ndarray | None = None, t_final: float = 0.5,
        model: QuadrupedModel | None = None) -> dict:
    """Run the study for ``model`` (default Panther); returns the metrics dict (with the
    per-pose data)."""
    model = model or panther_model()
    if deltas is None:
        deltas = np.array([0.0, 0.1, 0.2, 0.3, 0.6, 1.0]) if fast else np.linspace(0, 1, 21)
    deltas = np.asarray(deltas, float)
    out = {k: [] for k in CONTROLLERS}
    out_R = {k: [] for k in CONTROLLERS}
    fell = {k: [] for k in CONTROLLERS}
    kinv = [kappa_inv(euler_zyx_from_rotation(exp_so3(np.array([0.0, d, 0.0])) @ R_S))
            for d in deltas]
    for delta in deltas:
        for name in CONTROLLERS:
            r = run_pose(name, float(delta), t_final=t_final, model=model)
            out[name].append(r["com_deviation_m"])
            out_R[name].append(r["orientation_error_rad"])
            fell[name].append(r["fell"])
    near = deltas < 0.3  # Section 3.1.1: |log(R_s^T R_d)| < 0.3 rad
    dev = {k: np.asarray(v) for k, v in out.items()}
    rf_max = float(dev["rf_mpc"].max())
    ea_near = float(max(dev[k][near].max(initial=0.0) for k in ("ea_mpc", "ea_mpc_frozen_T")))
    m = {
        "study": "singularity",
        "figure": "3.1",
        "fast": fast,
        "t_final_s": t_final,
        "initial_condition": {"com_offset_m": DP0, "orientation_offset_rad_body": XI0,
                              "angular_velocity_radps_body": W0},
        "delta_rad": deltas,
        "kappa_inv": kinv,
        "com_deviation_m": out,
        "orientation_error_rad": out_R,
        "fell": fell,
        "rf_max_com_deviation_m": rf_max,
        "ea_max_com_deviation_near_m": ea_near,
        "ea_max_com_deviation_far_m": float(max(
            dev[k][~near].max(initial=0.0) for k in ("ea_mpc", "ea_mpc_frozen_T"))),
        "ea_minus_rf_max_abs_m": float(max(np.abs(dev[k] - dev["rf_mpc"]).max()
                                           for k in ("ea_mpc", "ea_mpc_frozen_T"))),
        "rf_any_fell": any(fell["rf_mpc"]),
        "ea_any_fell": any(fell["ea_mpc"]) or any(fell["ea_mpc_frozen_T"]),
        # Thesis Fig. 3.1: EA-MPC "significantly affected" for delta < 0.3 rad; we call it
        # reproduced if its CoM deviation there exceeds 10x the RF-MPC's worst.
        "expectation_reproduced": bool(ea_near > 10.0 * rf_max),
    }
    if not fast:
        sweep = []
        for s, w in SWEEP:
            for d in SWEEP_DELTAS:
                row = {"orientation_offset_rad": s * np.sqrt(3), "angular_velocity_radps":
                       w * np.sqrt(3), "delta_rad": d}
                for name in CONTROLLERS:
                    r = run_pose(name, d, xi0=s * np.ones(3), w0=w * np.ones(3),
                                 t_final=t_final, model=model)
                    row[name] = {"com_deviation_m": r["com_deviation_m"],
                                 "orientation_error_rad": r["orientation_error_rad"],
                                 "fell": r["fell"]}
                sweep.append(row)
        m["perturbation_sweep"] = sweep
    return m


def plot(m: dict, path: str | Path) -> Path:
    """Fig. 3.1(b): CoM deviation (log scale) and kappa^-1 against delta."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    d = np.asarray(m["delta_rad"])
    styles = {"rf_mpc": "o-", "ea_mpc": "s--", "ea_mpc_frozen_T": "^:"}
    for name, (label, _) in CONTROLLERS.items():
        y = np.maximum(np.asarray(m["com_deviation_m"][name]), 1e-9)
        ax.semilogy(d, y, styles[name], label=label)
    ax.set_xlabel(r"$|\log(R_s^T R_d)^\vee|$ (rad)")
    ax.set_ylabel(f"CoM deviation after {m['t_final_s']} s (m)")
    ax.axvline(0.3, color="grey", lw=0.8, ls=":")
    ax.set_ylim(1e-4, 1.0)
    ax.grid(True, which="both", alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(d, m["kappa_inv"], "r-", lw=1.5, label=r"$\kappa^{-1}(T_\Theta)$")
    ax2.axhline(0.15, color="r", lw=0.8, ls=":")
    ax2.set_ylabel(r"$\kappa^{-1}(T_\Theta)$", color="r")
    ax2.set_ylim(0, 1)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ic = m["initial_condition"]
    verdict = ("reproduced" if m["expectation_reproduced"] else
               "NOT reproduced: EA-MPC does not degrade near the singularity")
    ax.text(0.02, 0.03,
            f"initial condition (every pose): CoM offset {np.round(ic['com_offset_m'], 3)} m,\n"
            f"orientation R_d exp({np.round(ic['orientation_offset_rad_body'], 2)}) rad, "
            f"w_B {np.round(ic['angular_velocity_radps_body'], 2)} rad/s\n"
            f"thesis expectation (EA fails for delta < 0.3 rad): {verdict}",
            transform=ax.transAxes, fontsize=7, va="bottom",
            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    ax.set_title("Pose control near the Euler-angle singularity (Fig. 3.1)")
    fig.tight_layout()
    return save_figure(fig, path)
