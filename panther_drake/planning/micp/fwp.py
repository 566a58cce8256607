"""Feasible wrench polytopes of R2 (Section 4.4.2, (4.23)-(4.27)), per C-space cell, cached.

Units: forces N, moments N m, lengths m.  A wrench is ``u = [F_x, F_z, tau_y]`` about the
CoM (Table 4.1); ``tau_y`` is about +y (the pitch axis of
:mod:`panther_drake.robots.biped_r2`), so a force ``f`` at ``r`` from the CoM adds
``r ^ f = r_z f_x - r_x f_z`` (:func:`wedge`; the thesis' ``r_i ^ f_i`` of (4.24) in this
sign convention).

- (4.23) :func:`ffp`: one leg's feasible force polytope, ``|J^T f|_inf <= tau_max`` and the
  friction cone ``|f_t| <= mu f_n`` (flat ground), an H-polytope in ``f`` (2-D);
- (4.24) :func:`leg_fwp_vertices`: its wrenches ``[f; r ^ f]`` from the FFP's vertices, a
  2-D polygon in the 3-D wrench space (V-representation);
- (4.25) :func:`minkowski_sum`: the double-stance FWP, the Minkowski sum of both legs',
  the convex hull of the sums of their vertices (``scipy.spatial.ConvexHull``);
- (4.26) :func:`cell_polytope`: the representative polytope of a cell: the intersection of
  the double-stance FWPs at the cell's 4 vertices (thesis), or at more points of the cell
  (``samples="dense"``, chosen: also the edge midpoints, face centroids and the centroid),
  or for a single stance the FWP at the cell's Chebyshev centre (the force polygon of the
  stance leg with the moment fixed by the centre's moment arm: an equality written as two
  inequalities, as the thesis says);
- (4.27) :class:`CellPolytopes`: every cell's H-representation ``A_k u <= b_k``, computed
  once per robot, C-space discretization and friction coefficient and cached on disk
  (:func:`cell_polytopes`; ``$PANTHER_CACHE_DIR``, default ``~/.cache/panther_drake``).

Vertex enumeration is scipy's (``HalfspaceIntersection`` from a Chebyshev centre found by
``linprog``), facets are ``ConvexHull``'s (coplanar triangles merged).  ``pydrake.geometry``
(``HPolyhedron``, ``VPolytope``) would load Drake's systems framework, which the planning
core must not (docs/ARCHITECTURE.md); the tests check these polytopes against it.

:func:`check_cells` measures how far the representative polytopes are from the true
(non-convex in ``q``) constraint inside the cells, and :func:`force_distribution` is the
true check of one wrench at one configuration: the forces of both legs (an LP) with their
joint torques.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from panther_drake.planning.micp import r2_cspace as cs
from panther_drake.planning.micp.r2_cspace import DS, FS, Cell, R2CSpaceConfig
from panther_drake.planning.plan import GRAVITY

#: How the representative polytope of a double-stance cell is sampled (4.26).
SAMPLINGS = ("vertices", "dense")
#: Extra relative margin of a shrunk polytope, for the configurations between the samples
#: (chosen: 100 fresh samples per cell then violate by at most 4e-3 N without it).
SHRINK_MARGIN = 0.01
#: Bump when the computation changes (invalidates the cache).
CACHE_VERSION = 1


def wedge(r: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``tau_y = r_z f_x - r_x f_z`` (N m): the moment about +y of a force ``f`` (..., 2)
    applied at ``r`` (..., 2) from the CoM, world ``[x, z]``."""
    r, f = np.asarray(r, dtype=float), np.asarray(f, dtype=float)
    return r[..., 1] * f[..., 0] - r[..., 0] * f[..., 1]


# --- generic polytope tools ---------------------------------------------------------------
def _normalize(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(A, axis=1)
    keep = n > 1e-12
    return A[keep] / n[keep, None], b[keep] / n[keep]


def _unique_rows(A: np.ndarray, b: np.ndarray, decimals: int = 9
                 ) -> tuple[np.ndarray, np.ndarray]:
    _, idx = np.unique(np.round(np.hstack([A, b[:, None]]), decimals), axis=0,
                       return_index=True)
    idx = np.sort(idx)
    return A[idx], b[idx]


def hull_hrep(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimal ``(A, b)`` (unit rows) with ``conv(V) = {x : A x <= b}`` for a
    full-dimensional point set ``V`` (n, d) (``ConvexHull``'s facets, coplanar ones merged)."""
    hull = ConvexHull(V)
    A, b = hull.equations[:, :-1], -hull.equations[:, -1]
    return _unique_rows(*_normalize(A, b))


def hrep_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices of the bounded, full-dimensional ``{x : A x <= b}``."""
    return cs.polytope_vertices(A, b)


def intersection(hreps: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Minimal H-representation of the intersection of full-dimensional polytopes
    (stacked rows, vertices by ``HalfspaceIntersection``, facets by ``ConvexHull``)."""
    A = np.vstack([h[0] for h in hreps])
    b = np.concatenate([h[1] for h in hreps])
    return hull_hrep(hrep_vertices(*_normalize(A, b)))


def minkowski_sum(V1: np.ndarray, V2: np.ndarray) -> np.ndarray:
    """Vertices of ``conv(V1) + conv(V2)`` (4.25): the extreme points of all pairwise sums."""
    S = (V1[:, None, :] + V2[None, :, :]).reshape(-1, V1.shape[1])
    return S[ConvexHull(S).vertices]


# --- (4.23)-(4.25) ---------------------------------------------------------------------------
def ffp(J: np.ndarray, tau_max: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """(4.23) one leg's FFP ``{f : |J^T f|_inf <= tau_max, |f_x| <= mu f_z}`` as ``(A, b)``
    (6 rows) for the world foot Jacobian ``J`` (2, 2) on flat ground (normal +z)."""
    if not (tau_max > 0 and mu > 0):
        raise ValueError(f"ffp: tau_max and mu must be positive, got {tau_max}, {mu}")
    JT = np.asarray(J, dtype=float).T
    A = np.vstack([JT, -JT, [[1.0, -mu], [-1.0, -mu]]])  # (4.23a), (4.23b)
    b = np.concatenate([np.full(4, tau_max), np.zeros(2)])
    return A, b


def ffp_vertices(J: np.ndarray, tau_max: float, mu: float) -> np.ndarray:
    """Vertices (n, 2) of :func:`ffp` (N)."""
    return hrep_vertices(*_normalize(*ffp(J, tau_max, mu)))


def leg_fwp_vertices(F: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(4.24) the wrenches ``[f; r ^ f]`` (n, 3) of the FFP vertices ``F`` (n, 2) of a foot
    at ``r`` (2,) from the CoM."""
    F = np.asarray(F, dtype=float)
    return np.hstack([F, wedge(np.asarray(r)[None, :], F)[:, None]])


def _leg_data(q: np.ndarray, config: R2CSpaceConfig, legs: tuple[int, ...] = (0, 1)
              ) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians (len(legs), 2, 2) of ``legs`` and moment arms (2, 2) of both feet."""
    J = cs.leg_jacobians(np.asarray(q, dtype=float), config, legs)
    r = cs.moment_arms(np.asarray(q, dtype=float), config)
    return J, r


def fwp_ds_vertices(q: np.ndarray, config: R2CSpaceConfig, mu: float) -> np.ndarray:
    """(4.25) vertices of the double-stance FWP at local configuration ``q`` (3,)."""
    J, r = _leg_data(q, config)
    tau = config.params.torque_limit
    V = [leg_fwp_vertices(ffp_vertices(J[i], tau, mu), r[i]) for i in range(2)]
    return minkowski_sum(V[0], V[1])


def fwp_ds(q: np.ndarray, config: R2CSpaceConfig, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """(4.25) the double-stance FWP at ``q`` as a minimal ``(A, b)``."""
    return hull_hrep(fwp_ds_vertices(q, config, mu))


def fwp_ss(q: np.ndarray, leg: int, config: R2CSpaceConfig, mu: float,
           force_polytope: tuple[np.ndarray, np.ndarray] | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The single-stance FWP of ``leg`` (0 front, 1 back) at ``q``: its FFP (or the force
    polytope ``force_polytope``, ``(A_f, b_f)``) in ``[F_x, F_z]`` and ``tau_y = r ^ f``
    written as two inequalities (4.27)."""
    J, r = _leg_data(q, config, (leg,))
    Af, bf = force_polytope if force_polytope is not None else ffp(
        J[0], config.params.torque_limit, mu)
    Af, bf = _normalize(np.asarray(Af, float), np.asarray(bf, float))
    row = np.array([-r[leg, 1], r[leg, 0], 1.0])  # tau - (r_z f_x - r_x f_z) = 0
    row /= np.linalg.norm(row)
    A = np.vstack([np.hstack([Af, np.zeros((len(Af), 1))]), row, -row])
    return A, np.concatenate([bf, [0.0, 0.0]])


# --- (4.26)-(4.27) per cell ------------------------------------------------------------------
def cell_points(cell: Cell, samples: str) -> np.ndarray:
    """The configurations whose FWPs a double-stance cell's polytope intersects (4.26):
    its 4 vertices (``"vertices"``, the thesis), or also its 6 edge midpoints, 4 face
    centroids and centroid (``"dense"``)."""
    V = cell.vertices
    if samples == "vertices":
        return V.copy()
    if samples != "dense":
        raise ValueError(f"samples must be one of {SAMPLINGS}, got {samples!r}")
    mids = [0.5 * (V[i] + V[j]) for i in range(4) for j in range(i + 1, 4)]
    faces = [np.delete(V, i, axis=0).mean(axis=0) for i in range(4)]
    return np.vstack([V, mids, faces, V.mean(axis=0, keepdims=True)])


def chebyshev_center_s(cell: Cell, config: R2CSpaceConfig) -> np.ndarray:
    """The cell's Chebyshev centre [15] (4.26), found in the hip coordinates
    ``s = T q`` (:func:`~panther_drake.planning.micp.r2_cspace.hip_coordinates`), whose
    three axes are lengths, and returned in ``q``."""
    T = cs.hip_coordinates(config)
    Ti = np.linalg.inv(T)
    c_s, _ = cs.chebyshev_center(cell.A @ Ti, cell.b)
    return Ti @ c_s


def cell_polytope(cell: Cell, config: R2CSpaceConfig, mu: float, samples: str = "dense"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(4.26) the representative FWP of ``cell`` as ``(A, b)`` (4.27).

    Double stance: the intersection of the double-stance FWPs at :func:`cell_points`.
    Single stance: the stance leg's FWP at the Chebyshev centre; with ``"dense"`` its force
    polygon is also intersected with the stance leg's FFPs at :func:`cell_points`, so that
    the forces respect the torque limit there too (the moment stays the centre's).
    """
    pts = cell_points(cell, samples)
    if cell.region == DS:
        return intersection([fwp_ds(q, config, mu) for q in pts])
    leg = 0 if cell.region == FS else 1
    c = chebyshev_center_s(cell, config)
    tau = config.params.torque_limit
    forces = [ffp(cs.leg_jacobians(c, config, (leg,))[0], tau, mu)]
    if samples == "dense":
        forces += [ffp(J[0], tau, mu) for J in cs.leg_jacobians(pts, config, (leg,))]
    Af, bf = intersection([_normalize(*h) for h in forces])
    return fwp_ss(c, leg, config, mu, (Af, bf))


@dataclass(frozen=True)
class CellPolytopes:
    """The cells (4.22) with their representative FWPs (4.27): ``A[k]`` (n_k, 3),
    ``b[k]`` (n_k,) with unit rows."""

    config: R2CSpaceConfig
    mu: float
    samples: str
    #: Interior samples per cell of the shrink check (0: no shrink, the thesis).
    shrink: int
    cells: tuple[Cell, ...]
    A: tuple[np.ndarray, ...]
    b: tuple[np.ndarray, ...]
    #: The factor each polytope was scaled by (about the origin; 1 = unchanged).
    shrink_factors: np.ndarray
    #: Seconds the computation took (the original one when loaded from the cache).
    compute_time_s: float = 0.0
    from_cache: bool = False

    @property
    def regions(self) -> np.ndarray:
        return np.array([c.region for c in self.cells])

    def region_hull(self, region: int = DS) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` of the convex hull of ``region``'s cells in ``q`` (the region's
        convex inner polytope, which the cells tile)."""
        V = np.vstack([c.vertices for c in self.cells if c.region == region])
        return hull_hrep(V)

    def wrench_bound(self) -> np.ndarray:
        """Largest ``|u_d|`` over every cell's polytope, per component (N, N, N m)."""
        out = np.zeros(3)
        for c, A, b in zip(self.cells, self.A, self.b, strict=True):
            V = polytope_vertices3(A, b, c.region)
            out = np.maximum(out, np.abs(V).max(axis=0))
        return out


def polytope_vertices3(A: np.ndarray, b: np.ndarray, region: int) -> np.ndarray:
    """Vertices (n, 3) of a cell's wrench polytope: a full-dimensional one (double stance)
    by ``HalfspaceIntersection``; a single-stance one (:func:`fwp_ss`: force rows, then the
    two moment rows) from its force polygon, the moment by its equality."""
    if region == DS:
        return hrep_vertices(A, b)
    F = hrep_vertices(A[:-2, :2], b[:-2])
    row = A[-2]
    return np.hstack([F, (-(F @ row[:2]) / row[2])[:, None]])


def shrink_factor(cell: Cell, A: np.ndarray, b: np.ndarray, config: R2CSpaceConfig,
                  mu: float, n: int, rng: np.random.Generator) -> float:
    """The largest ``t <= 1`` with ``t P`` inside the true polytope at ``n`` samples of
    ``cell`` (and its edges' and faces' points), ``P = {A u <= b}`` the cell's polytope:
    the true FWP (double stance) or the stance leg's FFP for the forces (single stance).
    Scaling about the origin keeps the zero wrench, which every FWP contains."""
    V = polytope_vertices3(A, b, cell.region)
    Q = cell.check_points(rng, n)
    if cell.region == DS:
        return _ds_scale(V, Q, config, mu)
    leg = 0 if cell.region == FS else 1
    W = V[:, :2]
    t = 1.0
    for q in Q:
        J = cs.leg_jacobians(q, config, (leg,))[0]
        At, bt = _normalize(*ffp(J, config.params.torque_limit, mu))
        av = W @ At.T
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(av > 1e-12, bt[None, :] / av, np.inf)
        t = min(t, float(ratio.min()))
    return t


def _ds_scale(V: np.ndarray, Q: np.ndarray, config: R2CSpaceConfig, mu: float) -> float:
    """The largest ``t <= 1`` with ``t conv(V)`` inside the double-stance FWP at every
    configuration of ``Q``."""
    t = 1.0
    for q in Q:
        At, bt = fwp_ds(q, config, mu)
        av = V @ At.T
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(av > 1e-12, bt[None, :] / av, np.inf)
        t = min(t, float(ratio.min()))
    return t


@dataclass(frozen=True)
class BoxPolytope:
    """A box of local configurations ``lo <= q <= hi`` inside ``Omega_ds`` with one wrench
    polytope ``A u <= b`` for all of it (a single cell for a stance planned without cell
    binaries, e.g. the landing): the intersection of the double-stance FWPs (4.25) on a
    grid of the box, scaled by :attr:`shrink_factor` so that it lies in the true FWP at
    random samples of the box too."""

    lo: np.ndarray
    hi: np.ndarray
    A: np.ndarray
    b: np.ndarray
    shrink_factor: float
    from_cache: bool = False


def box_polytope(config: R2CSpaceConfig, mu: float, lo, hi, n_grid: int = 4,
                 shrink: int = 200, seed: int = 0, cache: str | Path | None = None,
                 use_cache: bool = True) -> BoxPolytope:
    """The :class:`BoxPolytope` of the box ``[lo, hi]`` (3 each, m, m, rad), cached on
    disk like :func:`cell_polytopes`.

    Raises:
        ValueError: if a grid point or sample of the box is not in ``Omega_ds``.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
        raise ValueError(f"box needs lo < hi (3 entries each), got {lo}, {hi}")
    key = json.dumps({"v": CACHE_VERSION, "config": dataclasses.asdict(config), "mu": mu,
                      "lo": lo.tolist(), "hi": hi.tolist(), "n": n_grid, "shrink": shrink,
                      "seed": seed}, sort_keys=True, default=float)
    path = (Path(cache) if cache else cache_dir()) / \
        f"r2_box_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"
    if use_cache and path.is_file():
        d = np.load(path, allow_pickle=False)
        return BoxPolytope(lo, hi, d["A"], d["b"], float(d["shrink_factor"]), True)
    rng = np.random.default_rng(seed)
    grid = np.array(np.meshgrid(*[np.linspace(a, c, n_grid) for a, c in zip(lo, hi,
                                                                             strict=True)])
                    ).reshape(3, -1).T
    samples = lo + (hi - lo) * rng.random((shrink, 3))
    if not np.all(cs.stance_region(np.vstack([grid, samples]), config) == DS):
        raise ValueError(f"the box {lo.tolist()} - {hi.tolist()} is not inside the "
                         f"double-stance region")
    A, b = intersection([fwp_ds(q, config, mu) for q in grid])
    t = min(1.0, _ds_scale(hrep_vertices(A, b), samples, config, mu)) * (1.0 - SHRINK_MARGIN)
    out = BoxPolytope(lo, hi, A, t * b, t)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, A=out.A, b=out.b, shrink_factor=t)
    except OSError:
        pass
    return out


def _compute(config: R2CSpaceConfig, mu: float, samples: str, shrink: int, seed: int
             ) -> CellPolytopes:
    t0 = time.process_time()
    rng = np.random.default_rng(seed + 1)
    cells = tuple(cs.discretize(config, seed))
    polys, factors = [], []
    for c in cells:
        A, b = cell_polytope(c, config, mu, samples)
        t = shrink_factor(c, A, b, config, mu, shrink, rng) if shrink else 1.0
        if shrink:  # a margin for the points between the samples (chosen)
            t = min(1.0, t) * (1.0 - SHRINK_MARGIN)
        if c.region == DS:
            b = t * b
        else:  # the force rows; the two moment rows keep b = 0
            b = np.concatenate([t * b[:-2], b[-2:]])
        polys.append((A, b))
        factors.append(t)
    return CellPolytopes(config, mu, samples, shrink, cells, tuple(p[0] for p in polys),
                         tuple(p[1] for p in polys), np.array(factors),
                         time.process_time() - t0)


def cache_dir() -> Path:
    """``$PANTHER_CACHE_DIR``, else ``~/.cache/panther_drake``."""
    return Path(os.environ.get("PANTHER_CACHE_DIR", Path.home() / ".cache" / "panther_drake"))


def _cache_path(config: R2CSpaceConfig, mu: float, samples: str, shrink: int, seed: int,
                root: Path) -> Path:
    key = json.dumps({"v": CACHE_VERSION, "config": dataclasses.asdict(config),
                      "mu": float(mu), "samples": samples, "shrink": int(shrink),
                      "seed": int(seed)}, sort_keys=True, default=float)
    return root / f"r2_fwp_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"


def cell_polytopes(config: R2CSpaceConfig | None = None, mu: float = 0.8,
                   samples: str = "dense", shrink: int = 100, seed: int = 0,
                   cache: str | Path | None = None, use_cache: bool = True) -> CellPolytopes:
    """The cells of ``config`` and their representative FWPs (4.26)-(4.27) for friction
    coefficient ``mu``.

    ``samples``: the points whose FWPs a cell's polytope intersects (:func:`cell_points`;
    ``"vertices"`` is the thesis).  ``shrink``: with ``n > 0`` each polytope is scaled
    about the origin by :func:`shrink_factor` over ``n`` interior samples of its cell (and
    points on its edges and faces), so that it lies in the true FWP (double stance) or its
    forces in the stance leg's FFP (single stance) at every sample; 0 keeps the thesis'
    polytopes (which the true constraint does not contain: ``benchmarks/README.md``,
    ``micp``).

    Computed once and cached on disk (``cache``: a directory, default :func:`cache_dir`;
    keyed by the configuration with the robot's parameters, ``mu``, ``samples``,
    ``shrink``, ``seed`` and :data:`CACHE_VERSION`).  ``use_cache=False`` computes anew
    (and refreshes the file).  A read-only cache is not an error.

    Raises:
        ValueError: bad ``mu``, ``samples`` or ``shrink``, or a discretization that does not
            fit (:func:`~panther_drake.planning.micp.r2_cspace.discretize`).
    """
    config = config or R2CSpaceConfig()
    if not (np.isfinite(mu) and mu > 0):
        raise ValueError(f"mu must be positive, got {mu}")
    if samples not in SAMPLINGS:
        raise ValueError(f"samples must be one of {SAMPLINGS}, got {samples!r}")
    if isinstance(shrink, bool) or int(shrink) != shrink or shrink < 0:
        raise ValueError(f"shrink must be a non-negative integer, got {shrink!r}")
    path = _cache_path(config, mu, samples, shrink, seed,
                       Path(cache) if cache else cache_dir())
    if use_cache and path.is_file():
        d = np.load(path, allow_pickle=False)
        V, regions, rows = d["vertices"], d["regions"], d["rows"]
        cells = tuple(cs.tetrahedron(v, int(r)) for v, r in zip(V, regions, strict=True))
        split = np.cumsum(rows)[:-1]
        return CellPolytopes(config, mu, samples, shrink, cells,
                             tuple(np.split(d["A"], split)), tuple(np.split(d["b"], split)),
                             d["shrink_factors"], float(d["compute_time_s"]), True)
    out = _compute(config, mu, samples, shrink, seed)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, vertices=np.array([c.vertices for c in out.cells]),
                 regions=out.regions, rows=np.array([len(b) for b in out.b]),
                 A=np.vstack(out.A), b=np.concatenate(out.b),
                 shrink_factors=out.shrink_factors, compute_time_s=out.compute_time_s)
    except OSError:
        pass
    return out


# --- the true constraint ---------------------------------------------------------------------
def force_distribution(q: np.ndarray, u: np.ndarray, config: R2CSpaceConfig, mu: float,
                       legs: tuple[int, ...] = (0, 1)) -> dict:
    """The forces of the legs in ``legs`` at local configuration ``q`` that produce the
    wrench ``u`` with the smallest largest joint torque (an LP: minimize ``t`` subject to
    ``sum_i [f_i; r_i ^ f_i] = u``, ``|J_i^T f_i|_inf <= t``, the friction cones (4.23b)).

    For one leg the force is ``u[:2]`` and the moment may not match: ``moment_error`` is
    ``u[2] - r ^ f`` (N m) and the torque is that force's.  Returns ``forces`` (2, 2) (zero
    for a leg not in ``legs``), ``torques`` (2, 2) ``-J_i^T f_i`` (N m), ``max_torque``,
    ``friction_violation`` (max ``|f_x| - mu f_z``, N), ``moment_error``, ``feasible``
    (the LP's equality met).
    """
    q, u = np.asarray(q, dtype=float), np.asarray(u, dtype=float)
    J = np.zeros((2, 2, 2))
    J[list(legs)], r = _leg_data(q, config, tuple(legs))
    forces = np.zeros((2, 2))
    if len(legs) == 1:
        i = legs[0]
        forces[i] = u[:2]
        moment_error = float(u[2] - wedge(r[i], u[:2]))
        feasible = True
    else:
        # x = [f0x, f0z, f1x, f1z, t]
        Aeq = np.zeros((3, 5))
        for i in range(2):
            Aeq[0:2, 2 * i:2 * i + 2] = np.eye(2)
            Aeq[2, 2 * i:2 * i + 2] = [r[i, 1], -r[i, 0]]
        rows, rhs = [], []
        for i in range(2):
            for s in (1.0, -1.0):
                for jnt in range(2):
                    row = np.zeros(5)
                    row[2 * i:2 * i + 2] = s * J[i][:, jnt]
                    row[4] = -1.0
                    rows.append(row)
                    rhs.append(0.0)
            for s in (1.0, -1.0):
                row = np.zeros(5)
                row[2 * i], row[2 * i + 1] = s, -mu
                rows.append(row)
                rhs.append(0.0)
        c = np.zeros(5)
        c[4] = 1.0
        res = linprog(c, A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=Aeq, b_eq=u,
                      bounds=[(None, None)] * 4 + [(0.0, None)], method="highs")
        feasible = res.status == 0
        if feasible:
            forces = res.x[:4].reshape(2, 2)
        moment_error = 0.0 if feasible else float("nan")
    torques = -np.einsum("kji,kj->ki", J, forces)
    fric = float(np.max(np.abs(forces[list(legs), 0]) - mu * forces[list(legs), 1]))
    return {"forces": forces, "torques": torques,
            "max_torque": float(np.max(np.abs(torques))) if feasible else float("inf"),
            "friction_violation": fric, "moment_error": moment_error, "feasible": feasible}


def check_cells(polys: CellPolytopes, n_samples: int = 100, seed: int = 1) -> dict:
    """How conservative the representative polytopes are inside their cells.

    For every cell, at ``n_samples`` random configurations in it: the largest violation of
    the true FWP there by the polytope's vertices (double stance: ``max(a^T v - b)`` over
    the true FWP's unit facets, N or N m; <= 0 means the polytope lies in the true FWP at
    that sample), and for single stance the largest joint torque of a vertex's force at the
    sample (N m) and the largest moment mismatch ``|tau_y - r(q) ^ f|`` (N m) of the
    vertices' forces.  Returns per-region and per-cell maxima and the fraction of violating
    samples.
    """
    rng = np.random.default_rng(seed)
    cfg, tau = polys.config, polys.config.params.torque_limit
    per_cell, frac = [], []
    torque_ss, moment_ss = 0.0, 0.0
    for cell, A, b in zip(polys.cells, polys.A, polys.b, strict=True):
        V = polytope_vertices3(A, b, cell.region)
        Q = cell.sample(n_samples, rng)
        worst, bad = -np.inf, 0
        for q in Q:
            if cell.region == DS:
                At, bt = fwp_ds(q, cfg, polys.mu)
                v = float(np.max(V @ At.T - bt))
            else:
                leg = 0 if cell.region == FS else 1
                J, r = _leg_data(q, cfg, (leg,))
                tq = np.abs(V[:, :2] @ J[0]).max()
                torque_ss = max(torque_ss, float(tq))
                moment_ss = max(moment_ss, float(np.abs(V[:, 2] - wedge(r[leg], V[:, :2])).max()))
                v = float(tq - tau)
            worst = max(worst, v)
            bad += v > 1e-6
        per_cell.append(worst)
        frac.append(bad / len(Q))
    per_cell, regions = np.array(per_cell), polys.regions
    return {"samples_per_cell": n_samples,
            "max_violation_ds": float(per_cell[regions == DS].max()),
            "max_torque_excess_ss": float(per_cell[regions != DS].max())
            if np.any(regions != DS) else None,
            "max_torque_ss": torque_ss, "max_moment_error_ss": moment_ss,
            "violating_fraction": float(np.mean(frac)),
            "max_violation_per_cell": per_cell.tolist()}


def weight_wrench(config: R2CSpaceConfig) -> np.ndarray:
    """``[0, m g, 0]``: the wrench that holds R2 at rest (N)."""
    return np.array([0.0, config.params.total_mass * GRAVITY, 0.0])
