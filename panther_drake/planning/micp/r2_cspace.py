"""R2's stance configuration space: the regions (4.21) and their tetrahedral cells (4.22).

Frames and units: the *local configuration* ``q = [x, z, theta]`` (m, m, rad) is the torso's
CoM (the single rigid body of Table 4.1) and pitch relative to the *foothold configuration*
``q_fp = [x_fp, z_fp, 0]`` (Section 4.2.3), world axes (x forward, z up), pitch about +y (a
positive pitch turns the torso's nose down, :mod:`panther_drake.robots.biped_r2`).  By
Assumption 1 (fixed stance width) the feet are at ``x_fp +- L/2`` on the ground (``L`` the
body length of Table 2.1), so the local footholds are ``(+L/2, 0)`` (front) and ``(-L/2, 0)``
(back), and every quantity of (4.4) is a function of ``q`` alone.

One leg's C-space (4.4) depends only on its *leg vector* ``h = p_hip - p_foot`` (world):
the knee of the knee-backward branch lies on a fixed side of the hip-foot line whatever the
pitch, so the knee's height is a function of ``h``.  :func:`leg_feasible` is (4.4c), (4.4d),
(4.4f) for one leg in contact.  The three regions (4.21) follow (Assumption 2, double stance
preferred):

- ``Omega_ds``: both legs feasible;
- ``Omega_fs``: the front leg feasible, the back leg not, the back hip above the ground;
- ``Omega_bs``: the mirror.

Cells (4.22) are tetrahedra, each inside one region.  They are built in the *hip-height
coordinates* ``s = T q = [x, z - theta L/2, z + theta L/2]``: to first order in the pitch,
the front and back hips' heights above the ground.  In them each region has a large convex
inner part:

- every leg in contact has its leg vector ``(x, w)`` in a convex polygon ``A_c`` inside the
  leg's C-space (:func:`leg_polygon`: hip at least ``hip_height_min`` above the ground,
  which implies ``|h| >= r_lb``, on or inside the circle ``|h| = r_ub`` through chords, and
  between two lean angles, shrunk until its every sampled point satisfies (4.4));
- the swing hip of a single stance at least ``r_ub`` above the ground (so it cannot reach its
  foothold: not double stance);
- the box (4.4a) on ``q``.

Each such polytope (an H-polytope in ``q``) is tetrahedralized (scipy's Delaunay of its
vertices, found by ``HalfspaceIntersection``), the cells are split at the midpoint of their
longest edge (largest cell first, s-space metric) until the region has the number of cells
asked for (Section 4.4.5's ``N_ds, N_fs, N_bs``), and every cell is checked against the exact
region test (:func:`stance_region`, with the true trigonometry) on its vertices, edges, faces
and interior samples; if one fails, the region's polytope shrinks by 2 % about its Chebyshev
centre and the region is built again.  A count of 0 leaves a region out (the jumps of
Section 4.4.5 are "constrained within the double stance region").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, Delaunay, HalfspaceIntersection

from panther_drake.robots import leg as leg_kinematics
from panther_drake.robots.biped_r2 import BipedR2Params

#: Region labels (4.21), in the order ``Omega_ds, Omega_fs, Omega_bs``.
DS, FS, BS = 0, 1, 2
REGIONS: tuple[str, ...] = ("ds", "fs", "bs")
#: Label of a configuration in no region (outside the C-space).
NONE = -1


@dataclass(frozen=True)
class R2CSpaceConfig:
    """The C-space (4.4) of R2 and its discretization (chosen values unless cited).

    SI units (m, rad).
    """

    #: (4.4a) box of the local configuration ``[x, z, theta]``.
    q_lb: tuple[float, float, float] = (-0.20, 0.05, -0.80)
    q_ub: tuple[float, float, float] = (0.20, 0.40, 0.80)
    #: (4.4f) leg length range; the upper bound stays off full extension (0.28 m).
    r_lb: float = 0.08
    r_ub: float = 0.25
    #: (4.4c) with a margin: lowest hip height above the ground of the cells' legs in
    #: contact.  At least ``r_lb``, so that the lower bound of (4.4f) holds in the cells.
    hip_height_min: float = 0.11
    #: (4.4d) with a margin: lowest knee height above the ground (m).
    knee_clearance: float = 0.01
    #: Largest leans of a leg in contact from the vertical (rad), the hip behind the foot
    #: (negative) and ahead of it (positive), at the polygon's bottom (``hip_height_min``)
    #: and top (``r_ub``) corners; each shrunk until the polygon fits (4.4).
    lean_bottom: tuple[float, float] = (-0.75, 0.75)
    lean_top: tuple[float, float] = (-0.75, 0.75)
    #: Vertices of the leg polygon on the circle ``|h| = r_ub`` between its top corners.
    n_arc: int = 1
    #: Cells per region, ``(N_ds, N_fs, N_bs)``; Section 4.4.5: 21, 10, 10.
    n_cells: tuple[int, int, int] = (21, 10, 10)
    params: BipedR2Params = field(default_factory=BipedR2Params)

    def __post_init__(self) -> None:
        name = type(self).__name__
        if len(self.q_lb) != 3 or len(self.q_ub) != 3 or not all(
                np.isfinite(lo) and np.isfinite(hi) and lo < hi
                for lo, hi in zip(self.q_lb, self.q_ub, strict=True)):
            raise ValueError(f"{name}: q_lb < q_ub needed (3 finite entries each), got "
                             f"{self.q_lb}, {self.q_ub}")
        reach = self.params.reach
        if not 0.0 < self.r_lb < self.r_ub < reach:
            raise ValueError(f"{name}: need 0 < r_lb < r_ub < reach ({reach} m), got "
                             f"[{self.r_lb}, {self.r_ub}]")
        if not self.r_lb <= self.hip_height_min < self.r_ub:
            raise ValueError(f"{name}: need r_lb <= hip_height_min < r_ub, got "
                             f"{self.hip_height_min}")
        for key in ("lean_bottom", "lean_top"):
            lo, hi = getattr(self, key)
            if not -np.pi / 2 < lo < 0.0 < hi < np.pi / 2:
                raise ValueError(f"{name}.{key} must be (lo < 0 < hi) within +-pi/2, got "
                                 f"{getattr(self, key)}")
        if isinstance(self.n_arc, bool) or int(self.n_arc) != self.n_arc or self.n_arc < 0:
            raise ValueError(f"{name}.n_arc must be a non-negative integer, got "
                             f"{self.n_arc!r}")
        counts = tuple(self.n_cells)
        if len(counts) != 3 or any(isinstance(n, bool) or int(n) != n or n < 0
                                   for n in counts):
            raise ValueError(f"{name}.n_cells must be three non-negative integers "
                             f"(N_ds, N_fs, N_bs), got {self.n_cells!r}")
        if counts[DS] < 1:
            raise ValueError(f"{name}.n_cells: N_ds must be >= 1 (the start and landing "
                             f"stances are double stances), got {counts[DS]}")

    def replace(self, **changes) -> R2CSpaceConfig:
        return dataclasses.replace(self, **changes)

    @property
    def stance_width(self) -> float:
        """Distance between the feet in double stance: the body length (Assumption 1)."""
        return self.params.body_length

    def footholds(self) -> np.ndarray:
        """Local foothold positions ``[[x, z]_front, [x, z]_back]`` (Assumption 1)."""
        half = self.stance_width / 2
        return np.array([[half, 0.0], [-half, 0.0]])


# --- kinematics of the local configuration -----------------------------------------------
def _rotation(theta: np.ndarray) -> np.ndarray:
    """x-z block of the rotation about +y by ``theta`` (..., 2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)], axis=-2)


def hips(q: np.ndarray, config: R2CSpaceConfig) -> np.ndarray:
    """Hip positions ``[[x, z]_front, [x, z]_back]`` (..., 2, 2) relative to the foothold
    configuration, for local configurations ``q`` (..., 3)."""
    q = np.asarray(q, dtype=float)
    R = _rotation(q[..., 2])
    half = config.stance_width / 2
    offsets = np.array([[half, 0.0], [-half, 0.0]])
    return q[..., None, :2] + np.einsum("...ij,kj->...ki", R, offsets)


def leg_vectors(q: np.ndarray, config: R2CSpaceConfig) -> np.ndarray:
    """``h_i = p_hip,i - p_foot,i`` (..., 2, 2) with the feet on their local footholds."""
    return hips(q, config) - config.footholds()


def moment_arms(q: np.ndarray, config: R2CSpaceConfig) -> np.ndarray:
    """``r_i = p_foot,i - p_CoM`` (..., 2, 2): from the CoM to each local foothold (4.24)."""
    q = np.asarray(q, dtype=float)
    return config.footholds() - q[..., None, :2]


def leg_joint_angles(q: np.ndarray, config: R2CSpaceConfig,
                     legs: tuple[int, ...] = (0, 1)) -> np.ndarray:
    """``[q_hip, q_knee]`` (..., len(legs), 2) that put the feet of ``legs`` (0 front,
    1 back) on their local footholds (knee backward, the IK of Section 4.4.1).

    Raises:
        ValueError: if a foot is out of its leg's reach.
    """
    q = np.asarray(q, dtype=float)
    p = config.params
    R = _rotation(q[..., 2])
    rel_W = -leg_vectors(q, config)[..., list(legs), :]  # foot relative to hip, world
    rel_B = np.einsum("...ji,...kj->...ki", R, rel_W)  # torso frame: R^T rel_W
    return leg_kinematics.inverse_kinematics(rel_B, p.thigh_length, p.shank_length)


def leg_jacobians(q: np.ndarray, config: R2CSpaceConfig,
                  legs: tuple[int, ...] = (0, 1)) -> np.ndarray:
    """World foot Jacobians ``J_i = R(theta) dp_foot/dq_leg`` (..., len(legs), 2, 2) of
    ``legs`` with their feet on the local footholds: a ground reaction force ``f_i`` on
    foot ``i`` is held by the joint torques ``tau_i = -J_i^T f_i`` (massless legs,
    (4.23a))."""
    q = np.asarray(q, dtype=float)
    p = config.params
    qj = leg_joint_angles(q, config, legs)
    J = leg_kinematics.foot_jacobian(qj, p.thigh_length, p.shank_length)
    R = _rotation(q[..., 2])
    return np.einsum("...ij,...kjl->...kil", R, J)


def knee_heights(h: np.ndarray, params: BipedR2Params) -> np.ndarray:
    """Knee height above the foot (m) of legs with leg vectors ``h`` (..., 2), knee
    backward (the branch of :func:`panther_drake.robots.leg.inverse_kinematics` in a frame
    whose x is the torso's; the knee's side of the hip-foot line does not depend on the
    pitch)."""
    h = np.asarray(h, dtype=float)
    r = np.linalg.norm(h, axis=-1)
    l1, l2 = params.thigh_length, params.shank_length
    cos_k = np.clip((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    qk = -np.arccos(cos_k)
    q_hip = np.arctan2(h[..., 0], h[..., 1]) - np.arctan2(l2 * np.sin(qk), l1 + l2 * np.cos(qk))
    return h[..., 1] - l1 * np.cos(q_hip)


def leg_feasible(h: np.ndarray, config: R2CSpaceConfig, tol: float = 1e-9) -> np.ndarray:
    """(4.4c), (4.4d), (4.4f) of one leg in contact, for leg vectors ``h`` (..., 2): hip
    and knee above the ground (with :attr:`~R2CSpaceConfig.knee_clearance`), length in
    ``[r_lb, r_ub]``."""
    h = np.asarray(h, dtype=float)
    r = np.linalg.norm(h, axis=-1)
    ok = (h[..., 1] >= -tol) & (r >= config.r_lb - tol) & (r <= config.r_ub + tol)
    knee = np.where(ok, knee_heights(np.where(ok[..., None], h, [0.0, config.r_ub]),
                                     config.params), -np.inf)
    return ok & (knee >= config.knee_clearance - tol)


def stance_region(q: np.ndarray, config: R2CSpaceConfig, tol: float = 1e-9) -> np.ndarray:
    """The region (4.21) of local configurations ``q`` (K, 3) under Assumption 2:
    :data:`DS`, :data:`FS`, :data:`BS`, or :data:`NONE` outside the C-space (the box
    (4.4a), no leg feasible, or a swing hip below the ground)."""
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    H = leg_vectors(Q, config)
    ok = leg_feasible(H, config, tol)  # (K, 2)
    in_box = np.all((Q >= np.array(config.q_lb) - tol) & (Q <= np.array(config.q_ub) + tol),
                    axis=1)
    hip_up = H[..., 1] >= -tol
    out = np.full(len(Q), NONE)
    out[ok[:, 0] & ok[:, 1]] = DS
    out[ok[:, 0] & ~ok[:, 1] & hip_up[:, 1]] = FS
    out[~ok[:, 0] & ok[:, 1] & hip_up[:, 0]] = BS
    out[~in_box] = NONE
    return out


# --- the convex inner parts of the regions ------------------------------------------------
def hip_coordinates(config: R2CSpaceConfig) -> np.ndarray:
    """``T`` with ``s = T q = [x, z - theta L/2, z + theta L/2]`` (first-order hip
    heights of the front and back legs)."""
    half = config.stance_width / 2
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -half], [0.0, 1.0, half]])


def _polygon(config: R2CSpaceConfig, bottom: list[float], top: list[float]) -> np.ndarray:
    w0, r = config.hip_height_min, config.r_ub
    arc = np.linspace(top[1], top[0], config.n_arc + 2)
    upper = np.stack([r * np.sin(arc), r * np.cos(arc)], axis=1)
    lower = np.array([[w0 * np.tan(bottom[0]), w0], [w0 * np.tan(bottom[1]), w0]])
    return np.vstack([lower, upper])  # counter-clockwise from the bottom left


def _polygon_samples(V: np.ndarray, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    tri = Delaunay(V)
    pts = [V]
    for simplex in tri.simplices:
        w = rng.dirichlet(np.ones(3), size=n // len(tri.simplices) + 1)
        pts.append(w @ V[simplex])
    s = np.linspace(0.0, 1.0, 25)[:, None]
    for i in range(len(V)):
        pts.append(V[i] + s * (V[(i + 1) % len(V)] - V[i]))
    return np.vstack(pts)


def leg_polygon(config: R2CSpaceConfig, seed: int = 0) -> np.ndarray:
    """The convex polygon ``A_c`` (vertices (n, 2), counter-clockwise) of leg vectors
    ``(x, w)`` inside one leg's C-space (4.4): the bottom edge at ``hip_height_min``, the
    top on the circle ``r_ub`` (chords, inside it), the sides on the lean limits, the
    limit of the corner nearest a failing sample shrunk by 2 % until every sample of the
    polygon satisfies :func:`leg_feasible`.

    Raises:
        ValueError: if no lean range fits.
    """
    rng = np.random.default_rng(seed)
    bottom, top = list(config.lean_bottom), list(config.lean_top)
    w_mid = 0.5 * (config.hip_height_min + config.r_ub * np.cos(max(np.abs(top))))
    for _ in range(600):
        V = _polygon(config, bottom, top)
        P = _polygon_samples(V, rng)
        ok = leg_feasible(P, config)
        if np.all(ok):
            return V
        # Shrink the lean of the corner nearest the failures (left/right, bottom/top).
        for bad in P[~ok][:1]:
            side = 0 if bad[0] < 0 else 1
            corner = bottom if bad[1] < w_mid else top
            corner[side] *= 0.98
    raise ValueError(f"no leg polygon fits the C-space (4.4) for {config}")


def _halfplanes(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)``, ``A p <= b`` of a convex polygon (vertices counter-clockwise)."""
    E = np.roll(V, -1, axis=0) - V
    A = np.stack([E[:, 1], -E[:, 0]], axis=1)
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return A, np.einsum("ij,ij->i", A, V)


def region_polytope(config: R2CSpaceConfig, region: int, polygon: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The convex inner part of ``region`` as ``(A, b)`` with ``A q <= b`` (q-space):
    the legs in contact with leg vectors ``(x, w)`` in the polygon, the swing hip at least
    ``r_ub`` high (single stance), the box (4.4a); in the hip coordinates of
    :func:`hip_coordinates`."""
    T = hip_coordinates(config)
    Ap, bp = _halfplanes(polygon)
    rows, rhs = [], []

    def leg_in_polygon(k):  # (x, s_k) in the polygon, s_k the k-th hip height
        for a, c in zip(Ap, bp, strict=True):
            rows.append(a[0] * T[0] + a[1] * T[k])
            rhs.append(c)

    def swing_up(k):  # s_k >= r_ub
        rows.append(-T[k])
        rhs.append(-config.r_ub)

    if region == DS:
        leg_in_polygon(1)
        leg_in_polygon(2)
    elif region == FS:
        leg_in_polygon(1)
        swing_up(2)
    elif region == BS:
        leg_in_polygon(2)
        swing_up(1)
    else:
        raise ValueError(f"unknown region {region!r}")
    for d in range(3):
        e = np.zeros(3)
        e[d] = 1.0
        rows += [e, -e]
        rhs += [config.q_ub[d], -config.q_lb[d]]
    return np.array(rows), np.array(rhs)


def chebyshev_center(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the largest ball in ``{x : A x <= b}`` (an LP, HiGHS).

    Raises:
        ValueError: if the polytope is empty or unbounded.
    """
    norms = np.linalg.norm(A, axis=1)
    n = A.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.hstack([A, norms[:, None]]), b_ub=b,
                  bounds=[(None, None)] * n + [(0.0, None)], method="highs")
    if res.status != 0 or res.x[-1] <= 0.0:
        raise ValueError(f"polytope is empty or unbounded ({res.message})")
    return res.x[:n], float(res.x[-1])


def polytope_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices of the bounded, full-dimensional polytope ``{x : A x <= b}``
    (scipy's ``HalfspaceIntersection`` from its Chebyshev centre, reduced to the extreme
    points by a ``ConvexHull``)."""
    center, _ = chebyshev_center(A, b)
    hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), center)
    pts = hs.intersections
    return pts[ConvexHull(pts).vertices]


@dataclass(frozen=True)
class Cell:
    """A tetrahedron ``c_k`` (4.22): vertices (4, 3) in ``q``, H-rep ``A q <= b`` (4, 3),
    (4,) with unit-norm rows, and its region (:data:`DS`, :data:`FS`, :data:`BS`)."""

    vertices: np.ndarray
    A: np.ndarray
    b: np.ndarray
    region: int

    def contains(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        Q = np.atleast_2d(q)
        return np.all(Q @ self.A.T <= self.b + tol, axis=1)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """The 4 vertices, then ``n - 4`` points uniformly in the tetrahedron."""
        w = rng.dirichlet(np.ones(4), size=max(n - 4, 0))
        return np.vstack([self.vertices, w @ self.vertices])

    def check_points(self, rng: np.random.Generator, n_interior: int = 60) -> np.ndarray:
        """Vertices, 12 points per edge, face centroids and interior samples."""
        V = self.vertices
        s = np.linspace(0.0, 1.0, 12)[:, None]
        pts = [self.sample(n_interior, rng)]
        for i in range(4):
            for j in range(i + 1, 4):
                pts.append(V[i] + s * (V[j] - V[i]))
        for i in range(4):
            pts.append(np.delete(V, i, axis=0).mean(axis=0, keepdims=True))
        return np.vstack(pts)


def tetrahedron(V: np.ndarray, region: int) -> Cell:
    """The :class:`Cell` with vertices ``V`` (4, 3)."""
    V = np.asarray(V, dtype=float)
    center = V.mean(axis=0)
    A, b = [], []
    for i in range(4):
        F = np.delete(V, i, axis=0)
        n = np.cross(F[1] - F[0], F[2] - F[0])
        n /= np.linalg.norm(n)
        if n @ (center - F[0]) > 0:
            n = -n
        A.append(n)
        b.append(n @ F[0])
    return Cell(V.copy(), np.array(A), np.array(b), region)


def _volume(V: np.ndarray) -> float:
    return abs(np.linalg.det(V[1:] - V[0])) / 6.0


def _tetrahedralize(A: np.ndarray, b: np.ndarray, T: np.ndarray, n: int) -> list[np.ndarray]:
    """``n`` tetrahedra (vertex arrays in q) covering ``{A q <= b}``: Delaunay in the
    s-space, then longest-edge bisection of the largest cell (s-space) until ``n``.

    Raises:
        ValueError: if the polytope needs more than ``n`` tetrahedra.
    """
    Vq = polytope_vertices(A, b)
    Vs = Vq @ T.T
    tri = Delaunay(Vs)
    simplices = [Vs[s] for s in tri.simplices if _volume(Vs[s]) > 1e-12]
    if len(simplices) > n:
        raise ValueError(f"{len(simplices)}")
    while len(simplices) < n:
        k = int(np.argmax([_volume(S) for S in simplices]))
        S = simplices.pop(k)
        edges = [(i, j) for i in range(4) for j in range(i + 1, 4)]
        i, j = max(edges, key=lambda e: np.linalg.norm(S[e[0]] - S[e[1]]))
        mid = 0.5 * (S[i] + S[j])
        a, c = S.copy(), S.copy()
        a[j], c[i] = mid, mid
        simplices += [a, c]
    Tinv = np.linalg.inv(T)
    return [S @ Tinv.T for S in simplices]


def min_cells(config: R2CSpaceConfig, region: int, seed: int = 0) -> int:
    """The fewest cells :func:`cells_of_region` can cut ``region``'s polytope into."""
    T = hip_coordinates(config)
    A, b = region_polytope(config, region, leg_polygon(config, seed))
    Vs = polytope_vertices(A, b) @ T.T
    tri = Delaunay(Vs)
    return sum(_volume(Vs[s]) > 1e-12 for s in tri.simplices)


def cells_of_region(config: R2CSpaceConfig, region: int, seed: int = 0) -> list[Cell]:
    """``config.n_cells[region]`` tetrahedra inside ``region`` (see the module docstring).

    Raises:
        ValueError: if the count is below the fewest tetrahedra of the region's polytope,
            or no shrinking of the polytope fits the region.
    """
    n = int(config.n_cells[region])
    if n == 0:
        return []
    rng = np.random.default_rng(seed)
    T = hip_coordinates(config)
    A, b = region_polytope(config, region, leg_polygon(config, seed))
    center, _ = chebyshev_center(A, b)
    scale = 1.0
    for _ in range(100):
        bs = center @ A.T + scale * (b - center @ A.T)
        try:
            tets = _tetrahedralize(A, bs, T, n)
        except ValueError as e:
            raise ValueError(
                f"N_{REGIONS[region]} = {n} cells is too few: the region's polytope needs "
                f"at least {e} tetrahedra") from None
        cells = [tetrahedron(V, region) for V in tets]
        if all(np.all(stance_region(c.check_points(rng), config) == region) for c in cells):
            return cells
        scale *= 0.98
    raise ValueError(f"no cells of region {REGIONS[region]} fit the C-space for {config}")


def discretize(config: R2CSpaceConfig | None = None, seed: int = 0) -> list[Cell]:
    """The cells (4.22) of all three regions: ``N_ds`` double-stance cells first, then
    ``N_fs`` front-stance and ``N_bs`` back-stance cells.  Deterministic for ``seed``."""
    config = config or R2CSpaceConfig()
    out: list[Cell] = []
    for region in (DS, FS, BS):
        out += cells_of_region(config, region, seed)
    return out
