"""R1's stance configuration space (4.4) and its inner triangulation into cells (4.9)-(4.10).

Frames: the *local configuration* ``q = p_hip - p_foot`` (m) is the hip (= CoM of the
point-mass model, Table 4.1) relative to the foothold, world axes (x forward, z up); the
world configuration is ``q_bar = q_fp + q`` (Section 4.2.3).

The C-space (4.4) for a flat ground (normal ``n = [0, 1]``):

- (4.4a) box ``q_lb <= q <= q_ub``;
- (4.4c) the hip above the ground, ``n^T q >= 0``;
- (4.4d) the knee above the ground, ``n^T (p_knee - p_foot) >= 0`` (knee-backward IK);
- (4.4f) leg length ``|q| in [r_lb, r_ub]``.

Its inner approximation (Fig. 4.2(b)) is a polar grid: ``n_angle`` sectors of leg angle
``phi`` (from vertical, positive with the hip ahead of the foot) times ``n_radius`` rings,
each quadrilateral split in two triangles, so ``N_d = 2 n_angle n_radius`` (24 as in
Fig. 4.2 with 6 x 2).  Inner ring vertices are pushed out to ``r_lb / cos(dphi / 2)`` so
that chords stay outside the inner circle, outer vertices are on ``r_ub`` (chords inside),
and the angular range is shrunk until every sampled point of every cell satisfies (4.4).
On a sloped segment the hip condition (4.4c) with the segment's normal is imposed by the
planner per segment (it is linear); the knee condition keeps the flat-ground form (chosen).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panther_drake.robots import hopper_r1
from panther_drake.robots.hopper_r1 import HopperR1Params


@dataclass(frozen=True)
class CSpaceConfig:
    """Bounds of (4.4) and the grid of the triangulation (chosen values, m and rad)."""

    #: (4.4a) box of the local configuration ``[x, z]`` (m).
    q_lb: tuple[float, float] = (-0.22, 0.04)
    q_ub: tuple[float, float] = (0.22, 0.27)
    #: (4.4f) leg length range (m); the upper bound stays off full extension 0.28 m.
    r_lb: float = 0.10
    r_ub: float = 0.26
    #: Grid: N_d = 2 * n_angle * n_radius cells (Fig. 4.2(b): 24).
    n_angle: int = 6
    n_radius: int = 2
    #: Largest leg angle from vertical to try (rad); shrunk until the cells fit (4.4).
    phi_max: float = 0.9
    #: Minimum knee height above the ground (m), (4.4d) with a margin.
    knee_clearance: float = 0.0
    params: HopperR1Params = field(default_factory=HopperR1Params)

    def __post_init__(self) -> None:
        if not 0.0 < self.r_lb < self.r_ub < self.params.reach:
            raise ValueError(f"CSpaceConfig: need 0 < r_lb < r_ub < reach "
                             f"({self.params.reach} m), got [{self.r_lb}, {self.r_ub}]")
        if not all(lo < hi for lo, hi in zip(self.q_lb, self.q_ub, strict=True)):
            raise ValueError(f"CSpaceConfig: q_lb must be below q_ub, got {self.q_lb}, "
                             f"{self.q_ub}")
        for name in ("n_angle", "n_radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"CSpaceConfig.{name} must be a positive integer, got {v!r}")
        if not 0.0 < self.phi_max < np.pi / 2:
            raise ValueError(f"CSpaceConfig.phi_max must be in (0, pi/2), got {self.phi_max}")

    @property
    def n_cells(self) -> int:
        return 2 * self.n_angle * self.n_radius


def joint_angles(q: np.ndarray, params: HopperR1Params | None = None) -> np.ndarray:
    """``[q_hip, q_knee]`` (rad) of local configurations ``q`` (..., 2), knee backward."""
    return hopper_r1.inverse_kinematics(-np.asarray(q, dtype=float), params)


def jacobian(q: np.ndarray, params: HopperR1Params | None = None) -> np.ndarray:
    """Foot Jacobian ``J(q)`` (..., 2, 2) at local configurations ``q``; joint torques
    holding a ground reaction force ``u`` are ``tau = -J^T u`` (so ``|tau| = |J^T u|``,
    (4.11))."""
    return hopper_r1.foot_jacobian(joint_angles(q, params), params)


def joint_torques(q: np.ndarray, u: np.ndarray, params: HopperR1Params | None = None
                  ) -> np.ndarray:
    """Stance joint torques ``-J(q)^T u`` (N m) for GRFs ``u`` (N, world ``[Fx, Fz]``)."""
    J = jacobian(q, params)
    return -np.einsum("...ji,...j->...i", J, np.asarray(u, dtype=float))


def in_cspace(q: np.ndarray, config: CSpaceConfig, tol: float = 1e-9) -> np.ndarray:
    """Whether local configurations ``q`` (K, 2) satisfy (4.4) on flat ground."""
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    r = np.linalg.norm(Q, axis=1)
    ok = np.all(Q >= np.array(config.q_lb) - tol, axis=1) & np.all(
        Q <= np.array(config.q_ub) + tol, axis=1)
    ok &= (Q[:, 1] >= -tol) & (r >= config.r_lb - tol) & (r <= config.r_ub + tol)  # (4.4c,f)
    reach = ok.copy()
    if np.any(reach):
        p = config.params
        qj = joint_angles(Q[reach], p)
        knee = Q[reach] + hopper_r1.knee_position(qj, p)  # knee relative to the foot
        ok[np.flatnonzero(reach)] = knee[:, 1] >= config.knee_clearance - tol  # (4.4d)
    return ok


@dataclass(frozen=True)
class Cell:
    """A triangle ``c_k`` of the triangulation: vertices (3, 2) and H-rep ``A q <= b`` (4.9)."""

    vertices: np.ndarray
    A: np.ndarray
    b: np.ndarray

    def contains(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        Q = np.atleast_2d(q)
        return np.all(Q @ self.A.T <= self.b + tol, axis=1)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points uniformly in the triangle, vertices included first."""
        w = rng.dirichlet(np.ones(3), size=max(n - 3, 0))
        return np.vstack([self.vertices, w @ self.vertices])


def _triangle(V: np.ndarray) -> Cell:
    center = V.mean(axis=0)
    A, b = [], []
    for i in range(3):
        e = V[(i + 1) % 3] - V[i]
        n = np.array([e[1], -e[0]])
        n /= np.linalg.norm(n)
        if n @ (center - V[i]) > 0:
            n = -n
        A.append(n)
        b.append(n @ V[i])
    return Cell(V.copy(), np.array(A), np.array(b))


def _grid_cells(config: CSpaceConfig, phi_lo: float, phi_hi: float) -> list[Cell]:
    phis = np.linspace(phi_lo, phi_hi, config.n_angle + 1)
    dphi = (phi_hi - phi_lo) / config.n_angle
    r_in = config.r_lb / np.cos(dphi / 2)  # chords of the inner ring stay outside r_lb
    radii = np.linspace(r_in, config.r_ub, config.n_radius + 1)
    cells = []
    for i in range(config.n_angle):
        for j in range(config.n_radius):
            def pt(a, r):
                return np.array([r * np.sin(a), r * np.cos(a)])
            p00, p10 = pt(phis[i], radii[j]), pt(phis[i + 1], radii[j])
            p01, p11 = pt(phis[i], radii[j + 1]), pt(phis[i + 1], radii[j + 1])
            cells.append(_triangle(np.array([p00, p10, p11])))
            cells.append(_triangle(np.array([p00, p11, p01])))
    return cells


def _cells_fit(cells: list[Cell], config: CSpaceConfig, rng: np.random.Generator) -> bool:
    pts = np.vstack([c.sample(60, rng) for c in cells])
    # Edges too: the triangles' sides are where the non-convex (4.4d) bites first.
    for c in cells:
        s = np.linspace(0.0, 1.0, 15)[:, None]
        for a in range(3):
            pts = np.vstack([pts, c.vertices[a] + s * (c.vertices[(a + 1) % 3] - c.vertices[a])])
    return bool(np.all(in_cspace(pts, config)))


def triangulate(config: CSpaceConfig | None = None, seed: int = 0) -> list[Cell]:
    """The N_d triangle cells (4.9) of an inner approximation of the C-space (Fig. 4.2(b)).

    Each side's angular limit starts at ``phi_max`` and shrinks by 2 % until every cell
    lies in (4.4) (checked on vertices, edges and 60 interior samples per cell).

    Raises:
        ValueError: if no angular range fits.
    """
    config = config or CSpaceConfig()
    rng = np.random.default_rng(seed)
    lo, hi = -config.phi_max, config.phi_max
    for _ in range(200):
        cells = _grid_cells(config, lo, hi)
        if _cells_fit(cells, config, rng):
            return cells
        # Shrink the side whose outermost cells fail.
        n_side = 2 * config.n_radius
        left_ok = _cells_fit(cells[:n_side], config, rng)
        right_ok = _cells_fit(cells[-n_side:], config, rng)
        if not left_ok:
            lo *= 0.98
        if not right_ok:
            hi *= 0.98
        if left_ok and right_ok:  # an inner cell fails (box bounds): shrink both
            lo, hi = lo * 0.98, hi * 0.98
    raise ValueError(f"no triangulation of the C-space fits (4.4) for {config}")
