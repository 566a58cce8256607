"""Study ``trot`` (Fig. 3.3): walking trot from rest, 0.5 m/s^2 to 0.5 m/s in x.

RF-MPC with Table B.1, Sim. TrotWalk (N 6, T_pred 0.08 s, f_MPC 100 Hz, T_st
0.3 s, T_sw 0.15 s) on the SRB model (3.8) integrated at 1 ms; the reference
is (3.46) with constant acceleration (Section 3.3.5); swing feet land where
(2.17) says.  The robot starts at rest in its nominal stance.  Expectations
(Section 3.3.1): velocity deviation within +-0.1 m/s, orientation deviation within
+-0.02 rad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, table_b1
from panther_drake.reference.trot import TrotReference
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import LEG_NAMES, QuadrupedModel
from panther_drake.studies.common import nominal_com, pyplot, rest_state, save_figure
from panther_drake.studies.srb_runner import (
    SrbLog,
    SrbRunConfig,
    nominal_feet,
    run_srb,
    srb_params,
)

__all__ = ["plot", "run", "simulate"]


def simulate(t_final: float = 3.0, solver: str = "daqp", horizon: int | None = None,
             model: QuadrupedModel | None = None) -> SrbLog:
    """The trot of ``model`` (default Panther) for ``t_final`` (s) with the QP back end
    ``solver`` and, if given, another MPC ``horizon``."""
    model = model or panther_model()
    prm = srb_params(model)
    p0 = nominal_com(model)
    ref = TrotReference(v_target=(0.5, 0.0, 0.0), accel=0.5, p0=tuple(p0), mass=prm.mass,
                        gravity=prm.gravity)  # Section 3.3.1
    over = {"solver": solver}
    if horizon is not None:
        over["horizon"] = horizon
    mpc = RfMpc(table_b1("trot", **over), prm)  # Table B.1, Sim. TrotWalk
    gait = GaitSchedule.trot(t_stance=0.3, t_swing=0.15)  # Table B.1, Sim. TrotWalk
    return run_srb(mpc, ref, gait, rest_state(p0), nominal_feet(model, p0), model,
                   SrbRunConfig(t_final=t_final))


def run(fast: bool = False, model: QuadrupedModel | None = None) -> tuple[dict, SrbLog]:
    """The study's metrics and log (``fast``: 1.6 s instead of 3 s)."""
    t_final = 1.6 if fast else 3.0
    log = simulate(t_final, model=model)
    ramp_end = 1.0  # 0.5 m/s at 0.5 m/s^2
    ev = log.velocity_error()
    eR = log.orientation_error()
    after = log.t >= ramp_end
    m = {
        "study": "trot",
        "figure": "3.3",
        "fast": fast,
        "t_final_s": t_final,
        "fell": log.fell,
        "final_velocity_mps": log.x[-1, 3:6],
        "max_abs_velocity_error_mps": np.abs(ev).max(axis=0),
        "max_abs_velocity_error_after_ramp_mps": np.abs(ev[after]).max(axis=0),
        "max_abs_orientation_error_rad": np.abs(eR).max(axis=0),
        "max_abs_orientation_error_after_ramp_rad": np.abs(eR[after]).max(axis=0),
        "max_abs_position_error_m": np.abs(log.position_error()).max(axis=0),
        "mpc_success_rate": float(log.success.mean()),
        "mpc_step_time_median_ms": float(np.median(log.step_time) * 1e3),
        "wall_time_s": log.wall_time,
    }
    return m, log


def plot(log: SrbLog, path: str | Path) -> Path:
    """Fig. 3.3: (a) CoM velocity, (b) orientation log map, (c) vertical GRFs; the legends
    right of the panels, off the data."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 8), sharex=True, layout="constrained")
    for j, c in enumerate("xyz"):
        axes[0].plot(log.t, log.x[:, 3 + j], label=f"$v_{c}$")
    axes[0].plot(log.t, log.v_d[:, 0], "k--", lw=1, label="$v_{x,d}$ (commanded)")
    axes[0].set_ylabel("CoM velocity (m/s)")
    eR = np.array([np.asarray(v) for v in log.orientation_error()])
    R_log = eR  # R_d = I for trotting: the log map of R itself
    for j, c in enumerate("xyz"):
        axes[1].plot(log.t, R_log[:, j], label=rf"$\log(R)^\vee_{c}$")
    axes[1].axhline(0.02, color="grey", ls=":", lw=0.8, label=r"$\pm$0.02 rad")
    axes[1].axhline(-0.02, color="grey", ls=":", lw=0.8)
    axes[1].set_ylabel("orientation (rad)")
    for i, name in enumerate(LEG_NAMES):
        axes[2].plot(log.t, log.u[:, 3 * i + 2], lw=1, label=name)
    axes[2].set_ylabel("vertical GRF (N)")
    axes[2].set_xlabel("time (s)")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    axes[0].set_title("Walking trot, RF-MPC on the SRB model (Fig. 3.3)")
    return save_figure(fig, path)
