"""Single-rigid-body (SRB) model of the quadruped, (3.6)-(3.8), and its integrator.

State (3.6), an 18-vector ``x = [p_W, v_W, vec(R_WB), w_B]``:

- ``p_W`` (m): CoM position in the world frame W (z up);
- ``v_W`` (m/s): CoM velocity in W;
- ``vec(R_WB)``: the body-to-world rotation, column-major (``R = unvec(x[6:15])``);
- ``w_B`` (rad/s): angular velocity of B expressed in B.

Input ``u`` (N): the 12 world-frame ground reaction forces, legs FL, FR, HL, HR,
applied at the world-frame foot positions ``p_feet`` (4 x 3, m).

:func:`srb_step` integrates (3.8) with a fourth-order Runge-Kutta-Munthe-Kaas
scheme (RKMK4) that keeps ``R`` on SO(3) by construction: within a step
``R(t) = R_k exp(hat(theta(t)))`` with ``theta_dot = J_r^{-1}(theta) w_B`` (the
inverse right Jacobian, i.e. the exact ``dexp^{-1}``), and classical RK4 runs on
the Euclidean vector ``(p, v, theta, w_B)`` with ``theta(t_k) = 0``.  Forces and
foot positions are held constant over a step (zero-order hold), while the
lever arms ``r_i = p_i^f - p`` follow the CoM through the RK stages.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from panther_drake.math.so3 import hat, vec

__all__ = [
    "SrbParams",
    "simulate",
    "srb_dynamics",
    "srb_step",
    "state_from",
    "unpack",
    "wrench_from_forces",
]


@dataclass(frozen=True, eq=False)
class SrbParams:
    """Inertial parameters of the single rigid body (3.8).

    Attributes:
        mass: total mass M (kg), > 0.
        inertia_B: 3x3 rotational inertia about the CoM in the body frame B
            (kg m^2), symmetric positive definite.  The triangle inequality is
            deliberately *not* enforced (Table 2.1 violates it, see
            :meth:`panther`).
        gravity: g (m/s^2); gravity acts along -z of W, ``a_g = [0, 0, -g]``.
            Use 0 for free-flight (torque-free) studies.
    """

    mass: float
    inertia_B: np.ndarray
    gravity: float = 9.81
    inertia_B_inv: np.ndarray = field(init=False, repr=False)
    a_g: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(f"mass must be positive and finite (kg), got {self.mass}")
        inertia = np.array(self.inertia_B, dtype=float)
        if inertia.shape != (3, 3):
            raise ValueError(f"inertia_B must be 3x3 (kg m^2), got shape {inertia.shape}")
        if not np.all(np.isfinite(inertia)):
            raise ValueError("inertia_B must be finite")
        if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * np.max(np.abs(inertia))):
            raise ValueError("inertia_B must be symmetric")
        inertia = 0.5 * (inertia + inertia.T)
        if np.min(np.linalg.eigvalsh(inertia)) <= 0.0:
            raise ValueError("inertia_B must be positive definite")
        g = float(self.gravity)
        if not math.isfinite(g):
            raise ValueError(f"gravity must be finite, got {self.gravity}")
        inertia_inv = np.linalg.inv(inertia)
        a_g = np.array([0.0, 0.0, -g])
        for arr in (inertia, inertia_inv, a_g):
            arr.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "inertia_B", inertia)
        object.__setattr__(self, "gravity", g)
        object.__setattr__(self, "inertia_B_inv", inertia_inv)
        object.__setattr__(self, "a_g", a_g)

    @classmethod
    def panther(cls, gravity: float = 9.81) -> SrbParams:
        """Panther's SRB parameters from Table 2.1: 5.5 kg, I = diag(0.026, 0.112, 0.075).

        Note: Ixx + Izz = 0.101 < Iyy = 0.112 violates the triangle inequality,
        so no physical rigid body has this inertia (Drake's parser would
        replace it).  That is harmless for the SRB model (3.8), which only
        needs a symmetric positive definite matrix, and DESIGN.md lets the
        MPC model keep the thesis values (a realistic model mismatch against
        the URDF's valid inertia).
        """
        return cls(mass=5.5, inertia_B=np.diag([0.026, 0.112, 0.075]), gravity=gravity)


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------
def _finite_array(a: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def _vec3(a: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.size != 3 or arr.ndim > 2:
        raise ValueError(f"{name} must be a 3-vector, got shape {arr.shape}")
    return arr.reshape(3)


def _forces(forces: np.ndarray) -> np.ndarray:
    f = np.asarray(forces, dtype=float)
    if f.shape == (12,):
        f = f.reshape(4, 3)
    elif f.shape != (4, 3):
        raise ValueError(f"forces must have shape (12,) or (4, 3) (N), got {f.shape}")
    if not np.isfinite(f).all():
        raise ValueError("forces contain NaN or inf")
    return f


def _feet(p_feet: np.ndarray) -> np.ndarray:
    pf = np.asarray(p_feet, dtype=float)
    if pf.shape == (12,):
        pf = pf.reshape(4, 3)
    elif pf.shape != (4, 3):
        raise ValueError(f"p_feet must have shape (4, 3) or (12,) (m), got {pf.shape}")
    if not np.isfinite(pf).all():
        raise ValueError("p_feet contains NaN or inf")
    return pf


def _state(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (18,):
        raise ValueError(f"SRB state must have shape (18,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("SRB state contains NaN or inf")
    return x


def _wrench6(w: np.ndarray | None) -> np.ndarray | None:
    """Validated external wrench ``[force_W, torque_W]`` (6,), or None."""
    if w is None:
        return None
    w = np.asarray(w, dtype=float)
    if w.shape != (6,):
        raise ValueError(
            f"external_wrench must be [force_W (N), torque_W (N m)] of shape (6,), got {w.shape}"
        )
    if not np.isfinite(w).all():
        raise ValueError("external_wrench contains NaN or inf")
    return w


# --------------------------------------------------------------------------
# State packing
# --------------------------------------------------------------------------
def state_from(p: np.ndarray, v: np.ndarray, R: np.ndarray, w_B: np.ndarray) -> np.ndarray:
    """Pack ``(p_W, v_W, R_WB, w_B)`` into the 18-vector (3.6), ``vec`` column-major.

    Raises ``ValueError`` on wrong shapes, NaN/inf, or an ``R`` that is not a
    rotation matrix to 1e-6.
    """
    p, v, w_B = (_vec3(a, name) for a, name in ((p, "p"), (v, "v"), (w_B, "w_B")))
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R must be 3x3, got shape {R.shape}")
    x = np.concatenate([p, v, vec(R), w_B])
    _state(x)
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) < 0.0:
        raise ValueError("R is not a rotation matrix (R^T R != I or det < 0)")
    return x


def unpack(x18: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split the 18-vector (3.6) into copies of ``(p_W, v_W, R_WB (3x3), w_B)``."""
    x = _state(x18)
    return x[0:3].copy(), x[3:6].copy(), x[6:15].reshape(3, 3, order="F").copy(), x[15:18].copy()


# --------------------------------------------------------------------------
# Wrench (3.7) and dynamics (3.8)
# --------------------------------------------------------------------------
def wrench_from_forces(p_com: np.ndarray, p_feet: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Net wrench (3.7) of the ground reaction forces on the body.

    Args:
        p_com: CoM position p (m), world frame.
        p_feet: foot positions ``p_i^f`` (4 x 3 or 12, m), world frame.
        forces: GRFs ``u_i`` (4 x 3 or 12, N), world frame.

    Returns:
        ``[F; tau]`` (6,): total world force (N) and world torque about the
        CoM (N m), ``F = sum u_i``, ``tau = sum (p_i^f - p) x u_i``.
    """
    p = _finite_array(p_com, (3,), "p_com")
    pf = _feet(p_feet)
    f = _forces(forces)
    r = pf - p[None, :]
    return np.concatenate([f.sum(axis=0), np.cross(r, f).sum(axis=0)])


def srb_dynamics(
    x18: np.ndarray,
    u12: np.ndarray,
    p_feet: np.ndarray,
    params: SrbParams,
    external_wrench: np.ndarray | None = None,
) -> np.ndarray:
    """Continuous-time SRB dynamics ``x_dot = f(x, u)`` of (3.8).

    ``x_dot = [v, F/M + a_g, vec(R hat(w_B)), I^-1 (R^T tau - w_B x I w_B)]``
    with ``(F, tau)`` from (3.7) plus the optional ``external_wrench``
    ``[force_W, torque_W about the CoM]`` (6,).
    """
    x = _state(x18)
    f = _forces(u12)
    pf = _feet(p_feet)
    ext = _wrench6(external_wrench)
    p, v, w = x[0:3], x[3:6], x[15:18]
    R = x[6:15].reshape(3, 3, order="F")
    wrench = wrench_from_forces(p, pf, f)
    if ext is not None:
        wrench = wrench + ext
    I = params.inertia_B
    w_dot = params.inertia_B_inv @ (R.T @ wrench[3:] - np.cross(w, I @ w))
    return np.concatenate(
        [v, wrench[:3] / params.mass + params.a_g, vec(R @ hat(w)), w_dot]
    )


# --------------------------------------------------------------------------
# RKMK4 integrator
#
# The inner loop works on Python floats (3-tuples for vectors, row-major
# 9-tuples for matrices): for 3x3 algebra that is several times faster than
# numpy, whose per-call overhead dominates at this size.
# --------------------------------------------------------------------------
Vec3 = tuple[float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]


def _cr(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mv(M: Mat3, x: Vec3) -> Vec3:
    return (
        M[0] * x[0] + M[1] * x[1] + M[2] * x[2],
        M[3] * x[0] + M[4] * x[1] + M[5] * x[2],
        M[6] * x[0] + M[7] * x[1] + M[8] * x[2],
    )


def _mtv(M: Mat3, x: Vec3) -> Vec3:
    return (
        M[0] * x[0] + M[3] * x[1] + M[6] * x[2],
        M[1] * x[0] + M[4] * x[1] + M[7] * x[2],
        M[2] * x[0] + M[5] * x[1] + M[8] * x[2],
    )


def _mm(A: Mat3, B: Mat3) -> Mat3:
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (
        a0 * b0 + a1 * b3 + a2 * b6,
        a0 * b1 + a1 * b4 + a2 * b7,
        a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6,
        a3 * b1 + a4 * b4 + a5 * b7,
        a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6,
        a6 * b1 + a7 * b4 + a8 * b7,
        a6 * b2 + a7 * b5 + a8 * b8,
    )


def _axpy(x: Vec3, a: float, y: Vec3) -> Vec3:
    """``x + a y``."""
    return (x[0] + a * y[0], x[1] + a * y[1], x[2] + a * y[2])


def _scale(a: float, y: Vec3) -> Vec3:
    return (a * y[0], a * y[1], a * y[2])


def _rk_sum(x: Vec3, s: float, k1: Vec3, k2: Vec3, k3: Vec3, k4: Vec3) -> Vec3:
    """``x + s (k1 + 2 k2 + 2 k3 + k4)``."""
    return (
        x[0] + s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        x[1] + s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        x[2] + s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
    )


def _expm(th: Vec3) -> Mat3:
    """Rodrigues' formula, ``exp(hat(th))`` row-major (Taylor series below 1e-4 rad)."""
    x, y, z = th
    t2 = x * x + y * y + z * z
    if t2 < 1e-8:
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return (
        1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y,
        b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x,
        b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy),
    )  # fmt: skip


def _dexpinv(th: Vec3, w: Vec3) -> Vec3:
    """``J_r^{-1}(th) w = w + th x w / 2 + g(|th|) th x (th x w)`` (exact dexp^{-1})."""
    t2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    if t2 < 1e-6:
        g = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        t = math.sqrt(t2)
        g = 1.0 / t2 - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    c = _cr(th, w)
    d = _cr(th, c)
    return (
        w[0] + 0.5 * c[0] + g * d[0],
        w[1] + 0.5 * c[1] + g * d[1],
        w[2] + 0.5 * c[2] + g * d[2],
    )


class _StepInput:
    """Per-step constants (forces, feet and external wrench are held over a step).

    World torque about the CoM at CoM position p:
    ``tau(p) = sum (pf_i - p) x u_i + tau_ext = moment0 - p x f_feet``.
    Inputs must be validated already (see :func:`_forces`, :func:`_feet`).
    """

    __slots__ = ("acc", "f_feet", "has_torque", "moment0")

    def __init__(self, f: np.ndarray, pf: np.ndarray, ext: np.ndarray | None, params: SrbParams):
        fl = f.reshape(-1).tolist()
        pl = pf.reshape(-1).tolist()
        fx = fl[0] + fl[3] + fl[6] + fl[9]
        fy = fl[1] + fl[4] + fl[7] + fl[10]
        fz = fl[2] + fl[5] + fl[8] + fl[11]
        mx = my = mz = 0.0
        for i in range(0, 12, 3):
            a = _cr((pl[i], pl[i + 1], pl[i + 2]), (fl[i], fl[i + 1], fl[i + 2]))
            mx += a[0]
            my += a[1]
            mz += a[2]
        ex = (0.0,) * 6 if ext is None else ext.tolist()
        m = params.mass
        g = params.gravity
        self.f_feet: Vec3 = (fx, fy, fz)
        self.moment0: Vec3 = (mx + ex[3], my + ex[4], mz + ex[5])
        self.acc: Vec3 = ((fx + ex[0]) / m, (fy + ex[1]) / m, (fz + ex[2]) / m - g)
        self.has_torque = any(self.f_feet) or any(self.moment0)


def _rkmk4(
    p: Vec3, v: Vec3, R: Mat3, w: Vec3, c: _StepInput, I: Mat3, I_inv: Mat3, dt: float
) -> tuple[Vec3, Vec3, Mat3, Vec3]:
    """One RKMK4 step of (3.8) on float tuples; ``R`` row-major."""
    acc = c.acc
    has_torque = c.has_torque
    moment0, f_feet = c.moment0, c.f_feet

    def w_dot(p_s: Vec3, R_s: Mat3, w_s: Vec3) -> Vec3:
        gyro = _cr(w_s, _mv(I, w_s))
        if has_torque:
            tau = _axpy(moment0, -1.0, _cr(p_s, f_feet))  # world torque about the CoM (3.7)
            tb = _mtv(R_s, tau)  # R^T tau, body frame
            return _mv(I_inv, (tb[0] - gyro[0], tb[1] - gyro[1], tb[2] - gyro[2]))
        return _mv(I_inv, (-gyro[0], -gyro[1], -gyro[2]))

    h, h2 = dt, 0.5 * dt
    # Stage 1: theta = 0, dexp^{-1}(0) = identity.
    kp1, kt1, kw1 = v, w, w_dot(p, R, w)
    # Stage 2.
    p2, v2, t2, w2 = _axpy(p, h2, kp1), _axpy(v, h2, acc), _scale(h2, kt1), _axpy(w, h2, kw1)
    kp2, kt2 = v2, _dexpinv(t2, w2)
    kw2 = w_dot(p2, _mm(R, _expm(t2)) if has_torque else R, w2)
    # Stage 3.
    p3, v3, t3, w3 = _axpy(p, h2, kp2), _axpy(v, h2, acc), _scale(h2, kt2), _axpy(w, h2, kw2)
    kp3, kt3 = v3, _dexpinv(t3, w3)
    kw3 = w_dot(p3, _mm(R, _expm(t3)) if has_torque else R, w3)
    # Stage 4.
    p4, v4, t4, w4 = _axpy(p, h, kp3), _axpy(v, h, acc), _scale(h, kt3), _axpy(w, h, kw3)
    kp4, kt4 = v4, _dexpinv(t4, w4)
    kw4 = w_dot(p4, _mm(R, _expm(t4)) if has_torque else R, w4)

    s = dt / 6.0
    p_n = _rk_sum(p, s, kp1, kp2, kp3, kp4)
    v_n = _axpy(v, dt, acc)  # constant acceleration over the step: RK4 is exact
    th_n = _rk_sum((0.0, 0.0, 0.0), s, kt1, kt2, kt3, kt4)
    w_n = _rk_sum(w, s, kw1, kw2, kw3, kw4)
    return p_n, v_n, _mm(R, _expm(th_n)), w_n


def _split(x: np.ndarray) -> tuple[Vec3, Vec3, Mat3, Vec3]:
    xl = x.tolist()
    # vec(R) is column-major; the row-major tuple is its transpose's ravel.
    R = (xl[6], xl[9], xl[12], xl[7], xl[10], xl[13], xl[8], xl[11], xl[14])
    return tuple(xl[0:3]), tuple(xl[3:6]), R, tuple(xl[15:18])


def _join(out: np.ndarray, p: Vec3, v: Vec3, R: Mat3, w: Vec3) -> None:
    out[0:3] = p
    out[3:6] = v
    out[6:15] = (R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8])
    out[15:18] = w


def _inertia_tuples(params: SrbParams) -> tuple[Mat3, Mat3]:
    return tuple(params.inertia_B.ravel().tolist()), tuple(params.inertia_B_inv.ravel().tolist())


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"time step dt must be positive and finite (s), got {dt}")
    return dt


def srb_step(
    x: np.ndarray,
    u: np.ndarray,
    p_feet: np.ndarray,
    params: SrbParams,
    dt: float,
    external_wrench: np.ndarray | None = None,
) -> np.ndarray:
    """Advance the SRB state (3.6) by ``dt`` (s) under (3.8) with RKMK4.

    ``u`` (12 or 4x3, N) and ``p_feet`` (4x3 or 12, m) are world-frame and held
    constant over the step; ``external_wrench`` is ``[force_W, torque_W about
    the CoM]`` (6,), also held.  Fourth order in ``dt`` for every state; the
    translational part is exact for constant total force (RK4 integrates a
    quadratic exactly) and ``R_{k+1} = R_k exp(hat(theta))`` stays on SO(3)
    to round-off.  Requires ``|w_B| dt < 2 pi`` (any sane step).
    """
    x = _state(x)
    dt = _check_dt(dt)
    c = _StepInput(_forces(u), _feet(p_feet), _wrench6(external_wrench), params)
    I, I_inv = _inertia_tuples(params)
    out = np.empty(18)
    _join(out, *_rkmk4(*_split(x), c, I, I_inv, dt))
    return out


ForceInput = Callable[[float, np.ndarray], np.ndarray] | np.ndarray | None


def simulate(
    x0: np.ndarray,
    u_fn: ForceInput,
    p_feet_fn: ForceInput,
    params: SrbParams,
    dt: float,
    t_final: float,
    external_wrench_fn: ForceInput = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate (3.8) from ``x0`` with fixed-step RKMK4 (:func:`srb_step`).

    Args:
        x0: initial state (18,), (3.6).
        u_fn: ``u_fn(t, x) -> u`` (12 or 4x3, N, world), sampled at the start
            of each step and held (zero-order hold).  A constant array, or
            ``None`` for no contact forces, is accepted too.
        p_feet_fn: ``p_feet_fn(t, x) -> p_feet`` (4x3 or 12, m, world); same rules.
        params: :class:`SrbParams`.
        dt: step (s); the last step is shortened to land exactly on ``t_final``.
        t_final: final time (s), >= 0.
        external_wrench_fn: optional ``(t, x) -> [force_W, torque_W about CoM]``
            (6,), or a constant 6-vector.

    Returns:
        ``(t, X)``: times (K+1,) and states (K+1, 18), ``X[0] = x0``.

    Raises:
        ValueError: bad inputs, or a non-finite state (divergence).
    """
    x = _state(x0)
    dt = _check_dt(dt)
    t_final = float(t_final)
    if not (math.isfinite(t_final) and t_final >= 0.0):
        raise ValueError(f"t_final must be finite and >= 0 (s), got {t_final}")
    n_steps = max(0, math.ceil(t_final / dt - 1e-9))
    times = np.minimum(np.arange(n_steps + 1) * dt, t_final)
    times[-1] = t_final if n_steps > 0 else 0.0
    X = np.empty((n_steps + 1, 18))
    X[0] = x
    I, I_inv = _inertia_tuples(params)

    inputs = (u_fn, p_feet_fn, external_wrench_fn)
    if not any(callable(a) for a in inputs):
        const = _StepInput(
            _forces(np.zeros(12) if u_fn is None else u_fn),
            _feet(np.zeros((4, 3)) if p_feet_fn is None else p_feet_fn),
            _wrench6(external_wrench_fn),
            params,
        )
    else:
        const = None

    def sample(fn: ForceInput, t: float, xk: np.ndarray, default: np.ndarray) -> np.ndarray:
        if fn is None:
            return default
        return fn(t, xk) if callable(fn) else fn

    zeros12, zeros43 = np.zeros(12), np.zeros((4, 3))
    state = _split(x)
    k = 0
    try:
        for k in range(n_steps):
            t = float(times[k])
            if const is None:
                xk = X[k].copy()
                c = _StepInput(
                    _forces(sample(u_fn, t, xk, zeros12)),
                    _feet(sample(p_feet_fn, t, xk, zeros43)),
                    _wrench6(sample(external_wrench_fn, t, xk, None)),
                    params,
                )
            else:
                c = const
            state = _rkmk4(*state, c, I, I_inv, float(times[k + 1]) - t)
            _join(X[k + 1], *state)
    except (ArithmeticError, ValueError) as e:
        if np.all(np.isfinite(X[: k + 1])):
            raise
        raise ValueError(f"simulation diverged (non-finite state) near t = {times[k]:.6g} s") from e
    if not np.all(np.isfinite(X[-1])):
        bad = int(np.argmax(~np.all(np.isfinite(X), axis=1)))
        raise ValueError(f"simulation diverged (non-finite state) at t = {times[bad]:.6g} s")
    return times, X
