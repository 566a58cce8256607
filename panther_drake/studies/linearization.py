"""Study ``linearization`` (Fig. 3.6): the two linearization schemes under a push.

Bounding at a constant 1.0 m/s (Section 3.3.4; the run starts on the periodic
orbit at full speed), Table B.1, Sim. Bound gains.  A half-sine push peaking
at 27 N in +y is applied at the FR shoulder (the FR hip, body frame) from
1.0 s to 1.5 s (the thesis shows it at 1.0 s and 1.5 s; its exact profile is
not given).  Scheme 1 linearizes about the reference (LTV), scheme 2 about the
operating point (LTI); everything else is identical.  The prediction error
of the rotations Psi(t) (3.45) is evaluated for every MPC step against the
rotations actually reached ``k`` MPC periods later (``T_pred = 1 / f_MPC =
0.01 s`` here, so ``t + k dt`` falls on MPC ticks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import RfMpc, psi_prediction_error, table_b1
from panther_drake.dynamics.srb import state_from
from panther_drake.robots.loading import panther_model
from panther_drake.robots.quadruped import QuadrupedModel
from panther_drake.studies.common import bounding_reference, pyplot, save_figure
from panther_drake.studies.srb_runner import (
    Push,
    SrbLog,
    SrbRunConfig,
    hips_body,
    nominal_feet,
    run_srb,
    srb_params,
)

__all__ = ["SCHEME_LABELS", "plot", "psi_series", "run", "simulate"]

SCHEME_LABELS = {"reference": "scheme 1 (about the reference, LTV)",
                 "operating_point": "scheme 2 (operating point, LTI)"}
PUSH_PEAK_N = 27.0  # Section 3.3.4


def simulate(scheme: str, t_final: float = 3.0, push: Push | None = None,
             model: QuadrupedModel | None = None) -> SrbLog:
    """One run of ``model`` (default Panther) with linearization ``scheme``
    (``"reference"`` or ``"operating_point"``) for ``t_final`` (s); ``push`` defaults to
    the study's push at the FR hip."""
    model = model or panther_model()
    prm = srb_params(model)
    gait = GaitSchedule.bound(t_stance=0.1, t_swing=0.16)  # Table B.1, Sim. Bound
    ref = bounding_reference(model, t_stance=gait.t_stance, t_swing=gait.t_swing,
                             v_target=1.0, accel=1e6)
    p, v, R, w = ref.state(0.0)
    feet = nominal_feet(model, p, R)
    feet[:, 2] = 0.0
    if push is None:  # at the FR shoulder
        push = Push(1.0, 0.5, (0.0, PUSH_PEAK_N, 0.0), tuple(hips_body(model)[1]))
    mpc = RfMpc(table_b1("bound", scheme=scheme), prm)  # Table B.1, Sim. Bound
    return run_srb(mpc, ref, gait, state_from(p, v, R, w), feet, model,
                   SrbRunConfig(t_final=t_final, push=push))


def psi_series(log: SrbLog) -> tuple[np.ndarray, np.ndarray]:
    """``(t, Psi)`` of (3.45) at the MPC ticks whose horizon ends inside the run."""
    idx = np.searchsorted(log.t, log.t_mpc - 1e-9)
    R_ticks = log.R[np.minimum(idx, len(log.t) - 1)]
    n = log.R_pred.shape[1] - 1 if log.R_pred.ndim == 4 else 0
    ts, psi = [], []
    for j in range(len(log.t_mpc) - n):
        Rp = log.R_pred[j]
        if not np.all(np.isfinite(Rp)):
            continue
        ts.append(log.t_mpc[j])
        psi.append(psi_prediction_error(Rp, R_ticks[j:j + n + 1]))
    return np.array(ts), np.array(psi)


def run(fast: bool = False,
        model: QuadrupedModel | None = None) -> tuple[dict, dict[str, SrbLog]]:
    """The study's metrics and the two logs by scheme (``fast``: 2 s instead of 3 s)."""
    t_final = 2.0 if fast else 3.0
    logs = {s: simulate(s, t_final, model=model) for s in ("reference", "operating_point")}
    m = {"study": "linearization", "figure": "3.6", "fast": fast, "t_final_s": t_final,
         "push_peak_N": PUSH_PEAK_N, "push_window_s": [1.0, 1.5]}
    for s, log in logs.items():
        t_psi, psi = psi_series(log)
        before = t_psi < 1.0
        m[s] = {
            "fell": log.fell,
            "fall_time_s": log.fall_time,
            "max_abs_vy_error_mps": float(np.abs(log.velocity_error()[:, 1]).max()),
            "final_abs_vy_error_mps": float(abs(log.velocity_error()[-1, 1])),
            "max_abs_orientation_error_rad": np.abs(log.orientation_error()).max(axis=0),
            "final_orientation_error_rad": float(np.linalg.norm(log.orientation_error()[-1])),
            "psi_max": float(psi.max()) if psi.size else None,
            "psi_median_before_push": float(np.median(psi[before])) if before.any() else None,
        }
    return m, logs


def plot(logs: dict[str, SrbLog], path: str | Path) -> Path:
    """Fig. 3.6: (b) push, (c) v_y deviation, (d) orientation deviation, (e) Psi."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    log0 = next(iter(logs.values()))
    push = Push(1.0, 0.5, (0.0, PUSH_PEAK_N, 0.0))
    axes[0].plot(log0.t, [push.force(t)[1] for t in log0.t], "c")
    axes[0].set_ylabel("push $F_y$ (N)")
    for s, log in logs.items():
        label = SCHEME_LABELS[s] + (f", fell at {log.fall_time:.2f} s" if log.fell else "")
        axes[1].plot(log.t, log.velocity_error()[:, 1], label=label)
        axes[2].plot(log.t, log.orientation_error()[:, 1], label="y " + s)
        axes[2].plot(log.t, log.orientation_error()[:, 2], ls="--", label="z " + s)
        t_psi, psi = psi_series(log)
        axes[3].semilogy(t_psi, np.maximum(psi, 1e-8), label=SCHEME_LABELS[s])
    axes[1].set_ylabel(r"$v_y - v_{y,d}$ (m/s)")
    axes[1].legend(fontsize=7)
    axes[2].set_ylabel(r"$\log(R_d^T R)^\vee$ (rad)")
    axes[2].legend(fontsize=7, ncol=2)
    axes[3].set_ylabel(r"$\Psi$ (3.45)")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(fontsize=7)
    for a in axes:
        a.grid(True, alpha=0.3)
    axes[0].set_title("Linearization schemes under a 27 N push (Fig. 3.6)")
    fig.tight_layout()
    return save_figure(fig, path)
