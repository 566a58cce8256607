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

The robot is a :class:`~panther_drake.robots.quadruped.QuadrupedModel`: the single
rigid body is :func:`srb_params` (its mass and ``srb_inertia_B``, Table 2.1's inertia
for Panther), the hips of (2.17) are :func:`hips_body` and the nominal stance is
:func:`nominal_com_height` / :func:`nominal_feet` (with :func:`hip_height` the
``z0^h`` of (2.17)).  The body frame of the SRB state (3.6) is the model's base frame
B, as everywhere in the control stack: a robot's URDF puts B at the CoM of the nominal
stance (Panther's does, see :mod:`panther_drake.robots.panther`), and
:func:`hips_body` refuses a model whose ``com_B`` is off by more than
:data:`COM_TOLERANCE`.

Why here, beside the studies: the path is pure numpy (no Drake system), so it is not
part of :mod:`panther_drake.sim`, whose runs are Drake diagrams; it is the test bench of
the Chapter 3 studies and of ``panther bench mpc``, both in the top layer.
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
from panther_drake.robots.quadruped import QuadrupedModel

__all__ = ["COM_TOLERANCE", "Push", "SrbLog", "SrbRunConfig", "hip_height", "hips_body",
           "nominal_com_height", "nominal_feet", "run_srb", "srb_params"]


class Controller(Protocol):
    config: object

    def solve(self, x18: np.ndarray, u_op: np.ndarray, ref: MpcReference,
              previous: MpcSolution | None = None) -> MpcSolution: ...


def srb_params(model: QuadrupedModel) -> SrbParams:
    """The single rigid body (3.8) of ``model``: its mass (kg) and ``srb_inertia_B``
    (kg m^2, about the CoM, B axes)."""
    return SrbParams.from_model(model)


#: How far (m) the nominal-stance CoM may sit from the base frame's origin for the SRB
#: path, which takes them as one point (chosen: far below any effect on (3.8), far above
#: the rounding of the model's derivation).
COM_TOLERANCE = 1e-6


def hips_body(model: QuadrupedModel) -> np.ndarray:
    """Hip positions (4, 3) in B (m), FL FR HL HR: the model's ``hip_positions_B`` (for
    Panther ``(+-L/2, +-(W/2 + d), 0)``), relative to the CoM since B sits there.

    Raises:
        ValueError: the model's CoM is more than :data:`COM_TOLERANCE` from B's origin.
    """
    off = float(np.linalg.norm(model.com_B))
    if off > COM_TOLERANCE:
        raise ValueError(f"{model.name}: the nominal-stance CoM is {off:.3g} m from the base "
                         "frame's origin; the SRB path needs the base frame at the CoM")
    return np.array(model.hip_positions_B, dtype=float)


def nominal_com_height(model: QuadrupedModel) -> float:
    """Height (m) of the CoM (= B's origin) above flat ground in the nominal stance."""
    return float(model.nominal_height)


def hip_height(model: QuadrupedModel) -> float:
    """Mean height (m) of the hips above flat ground in the nominal stance: the
    ``z0^h`` of (2.17)."""
    return float(model.nominal_height + np.mean(hips_body(model)[:, 2]))


def nominal_feet(model: QuadrupedModel, p_com: np.ndarray, R: np.ndarray | None = None,
                 height: float | None = None) -> np.ndarray:
    """Feet (4, 3) in W straight below the hips of a body at ``p_com`` (m, W) with
    orientation ``R`` (``R_WB``), ``height`` (m; default :func:`nominal_com_height`)
    below the CoM along the body z axis."""
    R = np.eye(3) if R is None else np.asarray(R, float)
    h = nominal_com_height(model) if height is None else float(height)
    r_B = hips_body(model) - np.array([0.0, 0.0, h])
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
        foot_max_offset: clip of (2.17) (m) (chosen: the author's public RF-MPC code
            clips at 0.15 m).
        z0: nominal hip height ``z0^h`` of (2.17) (m); ``None``: the model's
            (:func:`hip_height`).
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
    z0: float | None = None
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
                     hips_B: np.ndarray, z0: float, params: SrbParams,
                     cfg: SrbRunConfig) -> MpcReference:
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
                    p_d + R_d @ hips_B[leg], v_now, v_d, gait.t_stance, z0,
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
    model: QuadrupedModel,
    config: SrbRunConfig | None = None,
    u0: np.ndarray | None = None,
    params: SrbParams | None = None,
) -> SrbLog:
    """Simulate the SRB model (3.8) under the MPC; see the module docstring.

    Args:
        controller: an MPC (:class:`~panther_drake.control.rf_mpc.RfMpc` or
            :class:`~panther_drake.control.ea_mpc.EaMpc`).
        reference: desired state and forces.
        gait: contact schedule.
        x0: initial SRB state (18,).
        feet0: initial foot positions (4, 3) in W (m).
        model: the robot: its hips for (2.17) and, unless ``params`` is given, its
            single rigid body (:func:`srb_params`).
        config: run settings.
        u0: initial ``u_op`` (12,); default: the reference forces at t = 0.
        params: the simulated body's inertial parameters, to simulate a body other than
            the one the controller assumes (a model mismatch); default
            ``srb_params(model)``.
    """
    params = srb_params(model) if params is None else params
    cfg = config or SrbRunConfig()
    hips_B = hips_body(model)
    z0 = hip_height(model) if cfg.z0 is None else float(cfg.z0)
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
                                       gait.t_stance, z0, params.gravity,
                                       cfg.foot_max_offset)
            stance_since[leg] = t
        contact = new_contact
        if i % n_sub == 0:  # MPC tick
            ref = _build_reference(t, x, feet, stance_since, N, dt_mpc, gait, reference,
                                   hips_B, z0, params, cfg)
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
