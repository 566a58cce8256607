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

The wrench (3.7), the dynamics (3.8) and the integrator are numba kernels
(:func:`net_wrench`, :func:`rotation_of_state`, :func:`_srb_dynamics`, :func:`_rkmk4`;
the first two are shared with the MPC); the public functions validate their input at
the boundary and call them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from panther_drake.jit import njit
from panther_drake.math.so3 import cross3, exp3, hat3, mm, mv, right_jacobian_inverse3, vec
from panther_drake.robots.quadruped import GRAVITY, QuadrupedModel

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
            deliberately *not* enforced: Table 2.1's inertia (Panther's, see
            :meth:`from_model`) violates it (Ixx + Izz < Iyy), so no physical rigid body
            has it; the SRB model (3.8) only needs a symmetric positive definite matrix,
            and the MPC keeps the thesis values (a model mismatch against the plant's
            valid inertia).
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
    def from_model(cls, model: QuadrupedModel, gravity: float = GRAVITY) -> SrbParams:
        """The single rigid body of a robot: its total mass and ``srb_inertia_B`` (about
        the CoM, B axes: the composite inertia in the nominal stance, unless the robot's
        description gives one, as Panther's gives Table 2.1's)."""
        return cls(mass=model.mass, inertia_B=model.srb_inertia_B, gravity=gravity)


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
    f = np.ascontiguousarray(forces, dtype=float)
    if f.shape == (12,):
        f = f.reshape(4, 3)
    elif f.shape != (4, 3):
        raise ValueError(f"forces must have shape (12,) or (4, 3) (N), got {f.shape}")
    if not np.isfinite(f).all():
        raise ValueError("forces contain NaN or inf")
    return f


def _feet(p_feet: np.ndarray) -> np.ndarray:
    pf = np.ascontiguousarray(p_feet, dtype=float)
    if pf.shape == (12,):
        pf = pf.reshape(4, 3)
    elif pf.shape != (4, 3):
        raise ValueError(f"p_feet must have shape (4, 3) or (12,) (m), got {pf.shape}")
    if not np.isfinite(pf).all():
        raise ValueError("p_feet contains NaN or inf")
    return pf


def _state(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    if x.shape != (18,):
        raise ValueError(f"SRB state must have shape (18,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("SRB state contains NaN or inf")
    return x


def _wrench6(w: np.ndarray | None) -> np.ndarray:
    """Validated external wrench ``[force_W, torque_W]`` (6,); zeros for None."""
    if w is None:
        return np.zeros(6)
    w = np.ascontiguousarray(w, dtype=float)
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
@njit
def net_wrench(p: np.ndarray, feet: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3.7): total force ``F = sum u_i`` (N) and torque ``tau = sum r_i x u_i`` (N m)
    about the CoM ``p``, ``r_i = p_i^f - p``; all world frame, ``feet`` and ``u`` (4, 3)."""
    F = np.zeros(3)
    tau = np.zeros(3)
    for i in range(4):  # component by component: numba allocates every small array
        rx, ry, rz = feet[i, 0] - p[0], feet[i, 1] - p[1], feet[i, 2] - p[2]
        ux, uy, uz = u[i, 0], u[i, 1], u[i, 2]
        F[0] += ux
        F[1] += uy
        F[2] += uz
        tau[0] += ry * uz - rz * uy
        tau[1] += rz * ux - rx * uz
        tau[2] += rx * uy - ry * ux
    return F, tau


@njit
def rotation_of_state(x: np.ndarray) -> np.ndarray:
    """``R_WB`` from the column-major ``vec(R)`` in ``x[6:15]`` of the state (3.6)."""
    return np.ascontiguousarray(x[6:15].reshape((3, 3)).T)


@njit
def _angular_acceleration(R: np.ndarray, w: np.ndarray, tau: np.ndarray, inertia: np.ndarray,
                          inertia_inv: np.ndarray) -> np.ndarray:
    """Last row of (3.8): ``I^-1 (R^T tau - w x I w)`` (rad/s^2, body frame), ``tau`` the
    world torque about the CoM."""
    return mv(inertia_inv, mv(R.T, tau) - cross3(w, mv(inertia, w)))


@njit
def _srb_dynamics(x: np.ndarray, u: np.ndarray, feet: np.ndarray, ext: np.ndarray,
                  inertia: np.ndarray, inertia_inv: np.ndarray, mass: float,
                  a_g: np.ndarray) -> np.ndarray:
    """(3.8): ``x_dot`` of the state (3.6) under the foot forces ``u`` (4, 3) at ``feet``
    (4, 3) and the external wrench ``ext = [force_W, torque_W about the CoM]``."""
    R, w = rotation_of_state(x), x[15:18]
    F, tau = net_wrench(x[0:3], feet, u)
    R_dot = mm(R, hat3(w))
    xdot = np.empty(18)
    xdot[0:3] = x[3:6]
    xdot[3:6] = (F + ext[0:3]) / mass + a_g
    for j in range(3):  # vec(R hat(w)), column-major
        xdot[6 + 3 * j:9 + 3 * j] = R_dot[:, j]
    xdot[15:18] = _angular_acceleration(R, w, tau + ext[3:6], inertia, inertia_inv)
    return xdot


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
    p = np.ascontiguousarray(_finite_array(p_com, (3,), "p_com"))
    F, tau = net_wrench(p, _feet(p_feet), _forces(forces))
    return np.concatenate([F, tau])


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
    return _srb_dynamics(_state(x18), _forces(u12), _feet(p_feet), _wrench6(external_wrench),
                         params.inertia_B, params.inertia_B_inv, params.mass, params.a_g)


# --------------------------------------------------------------------------
# RKMK4 integrator
# --------------------------------------------------------------------------
@njit
def _chart_rates(y: np.ndarray, R0: np.ndarray, acc: np.ndarray, u: np.ndarray,
                 feet: np.ndarray, ext_torque: np.ndarray, inertia: np.ndarray,
                 inertia_inv: np.ndarray) -> np.ndarray:
    """(3.8) in the chart ``R = R0 exp(hat(theta))`` of one step: the rates of
    ``y = [p, v, theta, w_B]``, with ``theta_dot = J_r^{-1}(theta) w_B`` (exact
    ``dexp^{-1}``) and the linear acceleration ``acc`` held (constant forces)."""
    p, theta, w = y[0:3], y[6:9], y[9:12]
    _, tau = net_wrench(p, feet, u)  # the lever arms follow the CoM
    dy = np.empty(12)
    dy[0:3] = y[3:6]
    dy[3:6] = acc
    dy[6:9] = mv(right_jacobian_inverse3(theta), w)
    dy[9:12] = _angular_acceleration(mm(R0, exp3(theta)), w, tau + ext_torque, inertia,
                                     inertia_inv)
    return dy


@njit
def _rkmk4(x: np.ndarray, u: np.ndarray, feet: np.ndarray, ext: np.ndarray,
           inertia: np.ndarray, inertia_inv: np.ndarray, mass: float, a_g: np.ndarray,
           dt: float) -> np.ndarray:
    """One RKMK4 step of (3.8): classical RK4 on ``y = [p, v, theta, w_B]`` with
    ``theta(t_k) = 0``, then ``R_{k+1} = R_k exp(hat(theta(t_k + dt)))``."""
    R0 = rotation_of_state(x)
    F, _ = net_wrench(x[0:3], feet, u)
    acc = (F + ext[0:3]) / mass + a_g
    tau_ext = ext[3:6]
    y = np.zeros(12)
    y[0:6] = x[0:6]
    y[9:12] = x[15:18]
    k1 = _chart_rates(y, R0, acc, u, feet, tau_ext, inertia, inertia_inv)
    k2 = _chart_rates(y + 0.5 * dt * k1, R0, acc, u, feet, tau_ext, inertia, inertia_inv)
    k3 = _chart_rates(y + 0.5 * dt * k2, R0, acc, u, feet, tau_ext, inertia, inertia_inv)
    k4 = _chart_rates(y + dt * k3, R0, acc, u, feet, tau_ext, inertia, inertia_inv)
    y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    R1 = mm(R0, exp3(y[6:9]))
    out = np.empty(18)
    out[0:6] = y[0:6]
    for j in range(3):  # vec(R), column-major
        out[6 + 3 * j:9 + 3 * j] = R1[:, j]
    out[15:18] = y[9:12]
    return out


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
    return _rkmk4(_state(x), _forces(u), _feet(p_feet), _wrench6(external_wrench),
                  params.inertia_B, params.inertia_B_inv, params.mass, params.a_g,
                  _check_dt(dt))


ForceInput = Callable[[float, np.ndarray], np.ndarray] | np.ndarray | None


def _sampler(fn: ForceInput, check: Callable[[np.ndarray], np.ndarray],
             default: np.ndarray | None) -> Callable[[float, np.ndarray], np.ndarray]:
    """``(t, x) -> validated input``: ``fn`` sampled if callable, else held constant."""
    if callable(fn):
        return lambda t, x: check(fn(t, x))
    held = check(default if fn is None else fn)
    return lambda t, x: held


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
    u_at = _sampler(u_fn, _forces, np.zeros(12))
    feet_at = _sampler(p_feet_fn, _feet, np.zeros((4, 3)))
    ext_at = _sampler(external_wrench_fn, _wrench6, None)
    model = (params.inertia_B, params.inertia_B_inv, params.mass, params.a_g)
    k = 0
    try:
        for k in range(n_steps):
            t = float(times[k])
            xk = X[k].copy()  # the callbacks get a copy they may keep
            X[k + 1] = _rkmk4(xk, u_at(t, xk), feet_at(t, xk), ext_at(t, xk), *model,
                              float(times[k + 1]) - t)
    except ValueError as e:
        if np.all(np.isfinite(X[: k + 1])):
            raise
        raise ValueError(f"simulation diverged (non-finite state) near t = {times[k]:.6g} s") from e
    if not np.all(np.isfinite(X[-1])):
        bad = int(np.argmax(~np.all(np.isfinite(X), axis=1)))
        raise ValueError(f"simulation diverged (non-finite state) at t = {times[bad]:.6g} s")
    return times, X
