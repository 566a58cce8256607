"""The SRB-only simulation path of the thesis (Section 3.3.1).

"At each sampling time, the control input is applied to the original nonlinear
model (3.8)": the MPC runs at ``f_mpc`` and its force is held (zero-order
hold) while (3.8) is integrated at a fine step ``dt_sim`` by
:func:`panther_drake.dynamics.srb.srb_step` (RKMK4).  Stance feet are fixed;
a swing foot is placed at touchdown by the foot-placement policy (2.17) of
:mod:`panther_drake.control.foot_placement`; the gait timing comes from a
time-based :class:`~panther_drake.control.gait.GaitSchedule`.  Forces on legs
the schedule says are in swing are zeroed at every fine step.  Pushes are
force profiles applied at a body point (:class:`Push`).

The MPC never raises inside the loop (a failed QP falls back on the previous
plan); the run stops early, with ``fell=True``, if the body leaves the
reference by more than ``fall_distance`` or (3.8) diverges.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from panther_drake.control.foot_placement import foot_placement
from panther_drake.control.gait import GaitSchedule
from panther_drake.control.rf_mpc import MpcReference, MpcSolution
from panther_drake.dynamics.srb import SrbParams, srb_step
from panther_drake.math.so3 import log_so3
from panther_drake.reference.trot import Reference
from panther_drake.robots.panther import LEG_NAMES, PantherParams

__all__ = ["Push", "SrbLog", "SrbRunConfig", "hips_body", "nominal_feet", "run_srb"]


class Controller(Protocol):
    config: object

    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | None = None) -> MpcSolution: ...


def hips_body(params: PantherParams | None = None) -> np.ndarray:
    """Hip positions (4, 3) in B (m): (+-L/2, +-(W/2 + d), 0), FL FR HL HR."""
    p = params or PantherParams()
    return np.array([p.hip_position(n) for n in LEG_NAMES])


def nominal_feet(p_com: np.ndarray, R: np.ndarray | None = None, height: float = 0.2,
                 params: PantherParams | None = None) -> np.ndarray:
    """Feet (4, 3) in W below the hips of a body at ``p_com`` with orientation ``R``,
    ``height`` (m) below the CoM along the body z axis."""
    R = np.eye(3) if R is None else np.asarray(R, float)
    r_B = hips_body(params) - np.array([0.0, 0.0, height])
    return np.asarray(p_com, float)[None, :] + r_B @ R.T


@dataclass(frozen=True)
class Push:
    """A half-sine force pulse ``F(t) = peak sin(pi (t - t_start) / duration)`` (N, W)
    applied at the body point ``point_B`` (m, body frame, relative to the CoM)."""

    t_start: float
    duration: float
    peak: tuple[float, float, float]
    point_B: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def force(self, t: float) -> np.ndarray:
        s = (t - self.t_start) / self.duration
        if s < 0.0 or s > 1.0:
            return np.zeros(3)
        return np.asarray(self.peak, float) * math.sin(math.pi * s)

    def wrench(self, t: float, R: np.ndarray) -> np.ndarray:
        """``[F, (R point_B) x F]`` (6,), the world wrench about the CoM."""
        F = self.force(t)
        return np.concatenate([F, np.cross(R @ np.asarray(self.point_B, float), F)])


@dataclass(frozen=True)
class SrbRunConfig:
    """Simulation settings.

    Attributes:
        t_final: simulated time (s).
        dt_sim: integration step of (3.8) (s).
        f_mpc: MPC rate (Hz) (Table B.1: 100 Hz for all simulations).
        push: optional disturbance.
        fall_distance: the run stops (fell) if ``|p - p_d|`` exceeds this (m)
            or the orientation error exceeds ``fall_angle`` (rad).
        foot_max_offset: clip of (2.17) (m).
        z0: nominal hip height for (2.17) (m).
        contact_frame: optional ground frame (3x3, rows t1, t2, n) for the
            friction pyramid of every foot (default: flat ground, world axes).
    """

    t_final: float = 1.0
    dt_sim: float = 1e-3
    f_mpc: float = 100.0  # Table B.1, f_MPC
    push: Push | None = None
    fall_distance: float = 0.5
    fall_angle: float = 1.5
    foot_max_offset: float = 0.15
    z0: float = 0.2
    contact_frame: tuple | None = None


@dataclass
class SrbLog:
    """Logs of a run.  Fine-step arrays (K+1 samples at ``dt_sim``): ``t``, ``x``
    (18, (3.6)), ``u`` (12, applied), ``contact`` (4), ``p_d``, ``v_d``, ``R_d``,
    ``w_d``.  MPC-tick arrays: ``t_mpc``, ``success``, ``step_time``,
    ``R_pred`` (N+1, 3, 3), ``status``."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    contact: np.ndarray
    p_d: np.ndarray
    v_d: np.ndarray
    R_d: np.ndarray
    w_d: np.ndarray
    t_mpc: np.ndarray
    success: np.ndarray
    step_time: np.ndarray
    R_pred: np.ndarray
    status: list[str] = field(default_factory=list)
    fell: bool = False
    fall_time: float | None = None
    wall_time: float = 0.0

    @property
    def R(self) -> np.ndarray:
        return self.x[:, 6:15].reshape(-1, 3, 3, order="F")

    def orientation_error(self) -> np.ndarray:
        """``log(R_d^T R)^vee`` (K, 3) per sample, (3.33)/(3.44)."""
        return np.array([log_so3(Rd.T @ R) for Rd, R in zip(self.R_d, self.R, strict=True)])

    def position_error(self) -> np.ndarray:
        return self.x[:, 0:3] - self.p_d

    def velocity_error(self) -> np.ndarray:
        return self.x[:, 3:6] - self.v_d


def _build_reference(t: float, x: np.ndarray, feet: np.ndarray, stance_since: np.ndarray,
                     horizon: int, dt: float, gait: GaitSchedule, reference: Reference,
                     hips_B: np.ndarray, params: SrbParams, cfg: SrbRunConfig) -> MpcReference:
    """Sample the reference and the contact schedule over the horizon; predicted
    footholds of legs landing inside the horizon come from (2.17)."""
    states = [reference.state(t + k * dt) for k in range(horizon + 1)]
    contact = gait.contact_horizon(t, horizon, dt)
    p_feet = np.empty((horizon, 4, 3))
    v_now = x[3:6]
    for k in range(horizon):
        tk = t + k * dt
        for leg in range(4):
            start = gait.stance_start(tk, leg)
            if not contact[k, leg] or start <= t + 1e-9 or math.isinf(start):
                p_feet[k, leg] = feet[leg]  # standing foot (or swing: unused)
            else:  # lands at `start`: (2.17) about the reference hip at touchdown
                p_d, v_d, R_d, _ = reference.state(start)
                p_feet[k, leg] = foot_placement(
                    p_d + R_d @ hips_B[leg], v_now, v_d, gait.t_stance, cfg.z0,
                    params.gravity, cfg.foot_max_offset)
    u_d = np.array([reference.forces(t + k * dt, contact[k]) for k in range(horizon)])
    frames = None
    if cfg.contact_frame is not None:
        frames = np.broadcast_to(np.asarray(cfg.contact_frame, float), (horizon, 4, 3, 3))
    return MpcReference(
        p=np.array([s[0] for s in states]), v=np.array([s[1] for s in states]),
        R=np.array([s[2] for s in states]), w=np.array([s[3] for s in states]),
        u=u_d, contact=contact, p_feet=p_feet, frames=frames)


def run_srb(
    controller: Controller,
    reference: Reference,
    gait: GaitSchedule,
    x0: np.ndarray,
    feet0: np.ndarray,
    params: SrbParams | None = None,
    config: SrbRunConfig | None = None,
    u0: np.ndarray | None = None,
    hips_B: np.ndarray | None = None,
) -> SrbLog:
    """Simulate the SRB model (3.8) under the MPC; see the module docstring.

    Args:
        controller: an MPC (:class:`~panther_drake.control.rf_mpc.RfMpc` or
            :class:`~panther_drake.control.ea_mpc.EaMpc`).
        reference: desired state and forces.
        gait: contact schedule.
        x0: initial SRB state (18,).
        feet0: initial foot positions (4, 3) in W (m).
        u0: initial ``u_op`` (12,); default: the reference forces at t = 0.
        hips_B: hip positions in B (4, 3) for (2.17); default Panther's.
    """
    params = params or SrbParams.panther()
    cfg = config or SrbRunConfig()
    hips_B = hips_body() if hips_B is None else np.asarray(hips_B, float)
    mpc_cfg = controller.config
    N, dt_mpc = int(mpc_cfg.horizon), float(mpc_cfg.dt)
    n_sub = max(1, round(1.0 / (cfg.f_mpc * cfg.dt_sim)))
    n_steps = round(cfg.t_final / cfg.dt_sim)
    x = np.asarray(x0, float).copy()
    feet = np.asarray(feet0, float).reshape(4, 3).copy()
    contact = gait.contact(0.0)
    u_op = reference.forces(0.0, contact) if u0 is None else np.asarray(u0, float).copy()
    stance_since = np.zeros(4)

    K = n_steps + 1
    T = np.arange(K) * cfg.dt_sim
    X = np.full((K, 18), np.nan)
    U = np.zeros((K, 12))
    C = np.zeros((K, 4), bool)
    Pd, Vd, Wd = np.zeros((K, 3)), np.zeros((K, 3)), np.zeros((K, 3))
    Rd = np.zeros((K, 3, 3))
    t_mpc, ok, st_time, R_pred, status = [], [], [], [], []
    sol: MpcSolution | None = None
    fell, fall_time = False, None
    wall0 = time.perf_counter()
    last = n_steps
    for i in range(n_steps + 1):
        t = float(T[i])
        p_d, v_d, R_d, w_d = reference.state(t)
        X[i], Pd[i], Vd[i], Rd[i], Wd[i] = x, p_d, v_d, R_d, w_d
        R = x[6:15].reshape(3, 3, order="F")
        if i % n_sub == 0 and (np.linalg.norm(x[0:3] - p_d) > cfg.fall_distance
                               or np.linalg.norm(log_so3(R_d.T @ R)) > cfg.fall_angle):
            fell, fall_time, last = True, t, i
            break
        if i == n_steps:
            break
        # Touchdowns: place the landing feet by (2.17) with the measured state.
        new_contact = gait.contact(t)
        for leg in np.nonzero(new_contact & ~contact)[0]:
            w_W = R @ x[15:18]
            r_hip = R @ hips_B[leg]
            feet[leg] = foot_placement(x[0:3] + r_hip, x[3:6] + np.cross(w_W, r_hip), v_d,
                                       gait.t_stance, cfg.z0, params.gravity,
                                       cfg.foot_max_offset)
            stance_since[leg] = t
        contact = new_contact
        if i % n_sub == 0:  # MPC tick
            ref = _build_reference(t, x, feet, stance_since, N, dt_mpc, gait, reference,
                                   hips_B, params, cfg)
            sol = controller.solve(x, u_op, ref, previous=sol)
            u_op = sol.u.copy()
            t_mpc.append(t)
            ok.append(sol.success)
            st_time.append(sol.step_time)
            R_pred.append(sol.R_pred)
            status.append(sol.status)
        u = u_op * np.repeat(contact, 3)
        U[i], C[i] = u, contact
        ext = cfg.push.wrench(t, R) if cfg.push is not None else None
        try:
            x = srb_step(x, u, feet, params, cfg.dt_sim, external_wrench=ext)
        except ValueError:
            fell, fall_time, last = True, t, i
            break
        if not np.all(np.isfinite(x)):
            fell, fall_time, last = True, t, i
            break
    sl = slice(0, last + 1)
    return SrbLog(
        t=T[sl], x=X[sl], u=U[sl], contact=C[sl], p_d=Pd[sl], v_d=Vd[sl], R_d=Rd[sl],
        w_d=Wd[sl], t_mpc=np.array(t_mpc), success=np.array(ok, bool),
        step_time=np.array(st_time), R_pred=np.array(R_pred) if R_pred else np.zeros((0,)),
        status=status, fell=fell, fall_time=fall_time, wall_time=time.perf_counter() - wall0)
