"""Study ``twist-jump`` (Fig. 3.5): a backflip with a twist off a slope.

The reference and feed-forward forces come from the offline TO of
:mod:`panther_drake.reference.twist_jump` (slope 45 deg; 24 force variables,
exact AutoDiffXd gradients, SNOPT by default; the result is cached on disk,
so only the first run pays the solve).  Tracked on the SRB model (3.8) at 1 ms
by RF-MPC and EA-MPC (Table B.1, Acro. Mnvr.: N 7, T_pred 0.01 s, gamma 0.9,
f_MPC 100 Hz) and played open loop; then the slope is changed to 53.6 deg --
the initial pose (parallel to the slope), CoM and feet are perturbed, the
reference is not -- for RF-MPC and open loop (Section 3.3.3).
Reported: the peak deviations ``|e_p|`` and ``|e_R|`` of (3.44) per case, the
distance to the Euler singularity ``kappa^-1`` (3.4) along the reference, and
the TO's status, time and constraint violation.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from panther_drake.control.ea_mpc import EaMpc
from panther_drake.control.rf_mpc import MpcReference, MpcSolution, RfMpc, table_b1
from panther_drake.math.so3 import euler_zyx_from_rotation, kappa_inv
from panther_drake.reference.twist_jump import (
    TwistJumpPlan,
    TwistJumpSetup,
    optimize_twist_jump,
)
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.studies.common import pyplot, save_figure
from panther_drake.studies.srb_runner import (
    SrbLog,
    SrbRunConfig,
    hips_body,
    nominal_com_height,
    run_srb,
    srb_params,
)

__all__ = ["DIVERGED_E_P", "DIVERGED_E_R", "OpenLoop", "jump_setup", "plan", "plot", "run"]

#: A run "diverged" (chosen thresholds) if its peak |e_R| or |e_p| of (3.44)
#: exceeds these (rad, m): far beyond what a tracking controller leaves.
DIVERGED_E_R, DIVERGED_E_P = 0.5, 0.1


class OpenLoop:
    """Plays the reference forces (no feedback); the MPC interface."""

    def __init__(self, config) -> None:
        self.config = config

    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | None = None) -> MpcSolution:
        N = ref.horizon
        return MpcSolution(u=ref.u[0].copy(), u_plan=ref.u.copy(),
                           x_pred=np.full((N + 1, 12), np.nan),
                           R_pred=np.full((N + 1, 3, 3), np.nan), success=True,
                           status="open loop", solver="none")


def jump_setup(model: QuadrupedModel, slope_deg: float = 45.0) -> TwistJumpSetup:
    """The jump of Section 3.3.3 for ``model`` on a ``slope_deg`` slope: its hips
    (:func:`~panther_drake.studies.srb_runner.hips_body`), its shortest thigh + shank as
    the leg reach and its nominal CoM height."""
    return TwistJumpSetup(
        hips_B=tuple(tuple(float(c) for c in h) for h in hips_body(model)),
        leg_reach=float(np.min(model.thigh_lengths + model.shank_lengths)),
        height=nominal_com_height(model), slope_deg=slope_deg)


@lru_cache(maxsize=4)
def plan(model: QuadrupedModel, slope_deg: float = 45.0, solver: str = "snopt") -> TwistJumpPlan:
    """The TO result for ``model`` on a slope (cached in-process and on disk, see
    :func:`~panther_drake.reference.twist_jump.optimize_twist_jump`)."""
    return optimize_twist_jump(jump_setup(model, slope_deg), srb_params(model), solver=solver)


def _track(controller_name: str, jump: TwistJumpPlan, setup: TwistJumpSetup,
           model: QuadrupedModel) -> SrbLog:
    prm = srb_params(model)
    cfg = table_b1("acro", mu=setup.mu, fz_max=setup.fz_max)  # Table B.1, Acro. Mnvr.
    ctrl = {"rf_mpc": lambda: RfMpc(cfg, prm), "ea_mpc": lambda: EaMpc(cfg, prm),
            "ea_mpc_frozen_T": lambda: EaMpc(cfg, prm, rate_jacobian=False),
            "open_loop": lambda: OpenLoop(cfg)}[controller_name]()
    x0, feet, _ = setup.initial_state()
    return run_srb(ctrl, jump.reference, setup.schedule(), x0, feet, model,
                   SrbRunConfig(t_final=setup.t_final, fall_distance=10.0, fall_angle=10.0,
                                contact_frame=tuple(map(tuple, setup.frame))))


def _deviations(log: SrbLog) -> tuple[np.ndarray, np.ndarray]:
    return (np.linalg.norm(log.position_error(), axis=1),
            np.linalg.norm(log.orientation_error(), axis=1))


def run(fast: bool = False, solver: str = "snopt",
        model: QuadrupedModel | None = None) -> tuple[dict, dict]:
    """Run the six cases for ``model`` (default Panther; ``fast`` is accepted for the
    CLI; the study is the same).

    Returns ``(metrics, data)``; the TO is solved once and then read from the
    on-disk cache."""
    model = model or panther_model()
    jump = plan(model, 45.0, solver)
    base = jump_setup(model, 45.0)  # Section 3.3.3
    perturbed = jump_setup(model, 53.6)  # Section 3.3.3
    cases = {"rf_mpc_45": ("rf_mpc", base), "ea_mpc_45": ("ea_mpc", base),
             "ea_mpc_frozen_T_45": ("ea_mpc_frozen_T", base),
             "open_loop_45": ("open_loop", base), "rf_mpc_53.6": ("rf_mpc", perturbed),
             "open_loop_53.6": ("open_loop", perturbed)}
    logs = {k: _track(c, jump, s, model) for k, (c, s) in cases.items()}
    ref = jump.reference
    kinv = np.array([kappa_inv(euler_zyx_from_rotation(x[6:15].reshape(3, 3, order="F")))
                     for x in ref.X])
    m = {"study": "twist-jump", "figure": "3.5", "fast": fast,
         "to_success": jump.success, "to_solver": jump.solver, "to_status": jump.status,
         "to_cost": jump.cost, "to_solve_time_s": jump.solve_time,
         "to_function_evaluations": jump.iterations, "to_max_violation": jump.max_violation,
         "to_from_cache": jump.from_cache,
         "to_forces_slope_frame_N": jump.z.reshape(2, 4, 3),
         "to_landing_orientation_error_rad": jump.landing_orientation_error_rad,
         "reference_min_kappa_inv": float(kinv.min()),
         "reference_time_kappa_inv_below_0.1_s": float((kinv < 0.1).sum() * 1e-3)}
    for k, log in logs.items():
        e_p, e_R = _deviations(log)
        m[k] = {"peak_e_p_m": float(e_p.max()), "peak_e_R_rad": float(e_R.max()),
                "final_e_p_m": float(e_p[-1]), "final_e_R_rad": float(e_R[-1]),
                "mpc_success_rate": float(log.success.mean()),
                "diverged": bool(e_R.max() > DIVERGED_E_R or e_p.max() > DIVERGED_E_P)}
    to = {"solver": jump.solver, "time": jump.solve_time, "violation": jump.max_violation}
    return m, {"logs": logs, "kappa_inv": kinv, "t_ref": ref.t, "to": to}


def plot(data: dict, path: str | Path) -> Path:
    """Fig. 3.5 (c)-(e): |e_R|, |e_p| and kappa^-1 with the contact phases shaded;
    the peaks of (3.44) per case are in the legend, the TO report in the title."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    styles = {"open_loop_45": ("k", "open loop (45 deg)"), "rf_mpc_45": ("b", "RF-MPC (45 deg)"),
              "ea_mpc_45": ("m", "EA-MPC (45 deg)"),
              "ea_mpc_frozen_T_45": ("tab:orange", "EA-MPC, T frozen (45 deg)"),
              "rf_mpc_53.6": ("c--", "RF-MPC (53.6 deg)"),
              "open_loop_53.6": ("0.5", "open loop (53.6 deg)")}
    for k, log in data["logs"].items():
        e_p, e_R = _deviations(log)
        style, label = styles[k]
        fmt = {"color": style} if not style.endswith("--") else {"color": style[0], "ls": "--"}
        axes[0].plot(log.t, e_R, label=f"{label}: peak {e_R.max():.3f} rad", **fmt)
        axes[1].plot(log.t, e_p, label=f"{label}: peak {e_p.max():.3f} m", **fmt)
    kinv = np.asarray(data["kappa_inv"])
    axes[2].semilogy(data["t_ref"], np.maximum(kinv, 1e-4), "r",
                     label=f"reference, min {kinv.min():.3f}")
    axes[2].axhline(0.1, color="r", ls=":", lw=0.8)
    for a in axes:
        a.axvspan(0.0, 0.1, color="0.6", alpha=0.4)
        a.axvspan(0.1, 0.2, color="0.85", alpha=0.4)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    axes[0].set_ylabel(r"$|e_R|$ (rad)")
    axes[1].set_ylabel(r"$|e_p|$ (m)")
    axes[2].set_ylabel(r"$\kappa^{-1}(T_\Theta)$")
    axes[2].set_xlabel("time (s)")
    to = data.get("to", {})
    axes[0].set_title("Twisting jump off a slope (Fig. 3.5)\n"
                      f"TO: {to.get('solver', '?')}, {to.get('time', float('nan')):.0f} s, "
                      f"max violation {to.get('violation', float('nan')):.1e}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
