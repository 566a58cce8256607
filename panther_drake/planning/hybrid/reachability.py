"""Velocity reachability map R(v_in) and its reverse R^-1(v_out) (Section 5.2.2, Fig. 5.3).

``R(v_in)`` is the set of liftoff velocities ``v_out`` for which TO^1 (5.1)
connects the touchdown velocity ``v_in`` (world frame ``[vx, vz]``, m/s) on
flat ground.  It is approximated by running TO^1 over a 4D grid of
``(v_in, v_out)`` and taking, for each grid ``v_in``, the convex hull of the
successful ``v_out`` (scipy ``ConvexHull``); ``R^-1(v_out)`` is the hull of
the ``v_in`` that reach a grid ``v_out``.  Two special "at rest" entries
extend the grid: the first jump starts at rest (``R(rest)``) and the last
stance stops (``R^-1(rest)``: the landings that can stop) (Section 5.2.1).

The sweep is one pure task per grid ``v_in`` run through
:func:`panther_drake.parallel.run_tasks` (local processes or Dask), with a
checkpoint file per task so that an interrupted build resumes.  The map is
saved as a small ``.npz`` (the success table and the grid; the hulls are
recomputed on load).  A default map for R1 (:meth:`HopperR1Params.chapter5`)
ships in ``panther_drake/data/`` so that planning needs no precomputation.

A query ``R(v)`` uses the grid ``v_in`` nearest to ``v`` (the cell of Fig. 5.3);
outside the grid (by more than half a cell) the set is empty.
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from panther_drake.parallel import run_tasks
from panther_drake.planning.hybrid.stance_to import StanceSpec, StanceTOConfig, solve_to1
from panther_drake.robots.hopper_r1 import HopperR1Params

__all__ = [
    "DEFAULT_MAP_PATH",
    "ConvexPolygon",
    "ReachabilityGrid",
    "ReachabilityMap",
    "build_reachability_map",
    "load_default_map",
    "probe_beyond_grid",
    "probe_momentum",
]

DEFAULT_MAP_PATH = Path(__file__).resolve().parents[2] / "data" / "r1_reachability.npz"


# ---------------------------------------------------------------------------
# 2D convex polygons: membership, QP projection, sampling support
# ---------------------------------------------------------------------------
@dataclass
class ConvexPolygon:
    """A convex polygon ``{v : A v <= b}`` with counter-clockwise ``vertices`` (K, 2)."""

    vertices: np.ndarray
    A: np.ndarray
    b: np.ndarray

    @staticmethod
    def hull(points: np.ndarray) -> ConvexPolygon | None:
        """Convex hull of ``points`` (K, 2); None if they span no area."""
        P = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
        if len(P) < 3:
            return None
        try:
            h = ConvexHull(P)
        except QhullError:
            return None
        if h.volume <= 1e-12:
            return None
        V = P[h.vertices]  # counter-clockwise in 2D
        A, b = h.equations[:, :2], -h.equations[:, 2]
        for a in (V, A, b):  # shared by every query of a map: never changed in place
            a.setflags(write=False)
        return ConvexPolygon(V, A, b)

    @property
    def area(self) -> float:
        x, y = self.vertices[:, 0], self.vertices[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    def contains(self, v: np.ndarray, tol: float = 1e-9) -> np.ndarray | bool:
        V = np.atleast_2d(np.asarray(v, dtype=float))
        inside = np.all(V @ self.A.T <= self.b + tol, axis=1)
        return inside if np.ndim(v) > 1 else bool(inside[0])

    def project(self, v: np.ndarray) -> np.ndarray:
        """Euclidean projection of ``v`` onto the polygon: the QP
        ``min ||u - v||^2 s.t. A u <= b`` (Section 5.3.2), solved exactly in 2D by
        taking the nearest point over the edges when ``v`` is outside."""
        v = np.asarray(v, dtype=float)
        if self.contains(v):
            return v.copy()
        P0 = self.vertices
        P1 = np.roll(self.vertices, -1, axis=0)
        d = P1 - P0
        t = np.clip(np.einsum("kd,kd->k", v - P0, d) / np.einsum("kd,kd->k", d, d), 0.0, 1.0)
        Q = P0 + t[:, None] * d
        return Q[np.argmin(np.linalg.norm(Q - v, axis=1))].copy()

    def shrunk(self, delta: float) -> ConvexPolygon | None:
        """The polygon eroded by ``delta`` (every face moved inward); None if it vanishes.

        Exact: the polygon is clipped by each shifted half-plane in turn
        (Sutherland-Hodgman, a convex polygon stays convex), chosen over a Chebyshev-centre
        LP plus a half-space intersection for speed (benchmarks/README.md, ``hybrid``)."""
        if delta <= 0:
            return self
        norms = np.linalg.norm(self.A, axis=1)
        b = self.b - delta * norms
        P = self.vertices
        for a, bk in zip(self.A, b, strict=True):
            s = P @ a - bk  # <= 0 inside the shifted half-plane
            inside = s <= 1e-12
            if inside.all():
                continue
            if not inside.any():
                return None
            s_next = np.roll(s, -1)
            P_next = np.roll(P, -1, axis=0)
            out = []
            for k in range(len(P)):
                if inside[k]:
                    out.append(P[k])
                if inside[k] != (s_next[k] <= 1e-12):  # the edge crosses the line
                    t = s[k] / (s[k] - s_next[k])
                    out.append(P[k] + t * (P_next[k] - P[k]))
            P = np.array(out)
            if len(P) < 3:
                return None
        return ConvexPolygon.hull(P)

    def farthest_vertex_distance(self, v: np.ndarray) -> float:
        return float(np.max(np.linalg.norm(self.vertices - np.asarray(v, float), axis=1)))

    def margin(self, v: np.ndarray) -> np.ndarray:
        """Signed distance to the boundary along the worst face (> 0 inside), (K,)."""
        V = np.atleast_2d(np.asarray(v, dtype=float))
        norms = np.linalg.norm(self.A, axis=1)
        return np.min((self.b - V @ self.A.T) / norms, axis=1)


# ---------------------------------------------------------------------------
# The grid and the sweep
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ReachabilityGrid:
    """The 4D grid of (v_in, v_out) (m/s); each axis is (lo, hi, count)."""

    vin_x: tuple[float, float, int] = (-3.0, 3.0, 9)
    vin_z: tuple[float, float, int] = (-4.0, -1.0, 7)
    vout_x: tuple[float, float, int] = (-3.0, 3.0, 9)
    vout_z: tuple[float, float, int] = (0.5, 3.5, 7)

    def __post_init__(self) -> None:
        for name in ("vin_x", "vin_z", "vout_x", "vout_z"):
            lo, hi, n = getattr(self, name)
            if int(n) != n or n < 2 or not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"grid axis {name} must be (lo < hi, n >= 2), got "
                                 f"{getattr(self, name)}")
        if self.vin_z[1] >= 0:
            raise ValueError("touchdown velocities must point down (vin_z < 0)")
        if self.vout_z[0] <= 0:
            raise ValueError("liftoff velocities must point up (vout_z > 0)")

    @staticmethod
    def _axis(a) -> np.ndarray:
        return np.linspace(a[0], a[1], int(a[2]))

    def vin(self) -> np.ndarray:
        """Grid touchdown velocities (n_in, 2), x fastest."""
        X, Z = np.meshgrid(self._axis(self.vin_x), self._axis(self.vin_z))
        return np.column_stack([X.ravel(), Z.ravel()])

    def vout(self) -> np.ndarray:
        X, Z = np.meshgrid(self._axis(self.vout_x), self._axis(self.vout_z))
        return np.column_stack([X.ravel(), Z.ravel()])


@dataclass(frozen=True)
class _RowTask:
    """One grid ``v_in`` (None: at rest) against every grid ``v_out`` (and rest)."""

    index: int
    v_in: tuple[float, float] | None
    v_out: tuple[tuple[float, float], ...]
    params: HopperR1Params
    config: StanceTOConfig
    seed: int = 0  # TO^1 is deterministic; kept for the parallel.py task protocol
    #: Also solve the stop at rest (the map's last column); the probes do not need it.
    stop: bool = True


def _sweep_row(task: _RowTask) -> np.ndarray:
    """Successes of TO^1 (5.1) for one ``v_in``: bool array (n_out + 1,), last = stop
    (False when ``task.stop`` is off)."""
    out = np.zeros(len(task.v_out) + 1, dtype=bool)
    for j, vo in enumerate([*task.v_out, None]):
        if vo is None and (task.v_in is None or not task.stop):
            continue
        spec = StanceSpec(foot=np.zeros(2), v_in=task.v_in, v_out=vo)
        out[j] = solve_to1(spec, task.params, task.config).success
    return out


def map_to_config() -> StanceTOConfig:
    """TO^1 settings of the map sweep: the feasibility form (existence, Section 5.2.2)."""
    return StanceTOConfig(minimize_torque=False, max_iterations=60)


@dataclass
class ReachabilityMap:
    """The success table of the sweep and the hulls derived from it.

    ``success[i, j]``: TO^1 from ``vin[i]`` to ``vout[j]``; row ``n_in`` is the
    start at rest, column ``n_out`` the stop at rest.

    Immutable once built: the table, the grid velocities and the hulls are read-only
    arrays, so one map can be shared by every planning run of a process
    (:func:`load_default_map`) without one run changing another's result.
    """

    grid: ReachabilityGrid
    success: np.ndarray
    params: HopperR1Params = field(default_factory=HopperR1Params.chapter5)
    config: StanceTOConfig = field(default_factory=map_to_config)
    build_time: float = 0.0
    workers: int = 1

    def __post_init__(self) -> None:
        self.vin = self.grid.vin()
        self.vout = self.grid.vout()
        shape = (len(self.vin) + 1, len(self.vout) + 1)
        self.success = np.array(self.success, dtype=bool)  # a copy: the caller's stays theirs
        if self.success.shape != shape:
            raise ValueError(f"success table must be {shape}, got {self.success.shape}")
        for a in (self.vin, self.vout, self.success):
            a.setflags(write=False)
        n_in, n_out = len(self.vin), len(self.vout)
        self._forward = tuple(ConvexPolygon.hull(self.vout[self.success[i, :n_out]])
                              for i in range(n_in + 1))
        self._reverse = tuple(ConvexPolygon.hull(self.vin[self.success[:n_in, j]])
                              for j in range(n_out + 1))
        self._eroded: dict[tuple[str, int, float], ConvexPolygon | None] = {}
        self._step_in = _steps(self.grid.vin_x, self.grid.vin_z)
        self._step_out = _steps(self.grid.vout_x, self.grid.vout_z)

    # --- queries ------------------------------------------------------------
    def _nearest(self, v, pts, step, lo_hi) -> int | None:
        v = np.asarray(v, dtype=float)
        (xlo, xhi), (zlo, zhi) = lo_hi
        half = 0.5 * step
        if not (xlo - half[0] <= v[0] <= xhi + half[0] and zlo - half[1] <= v[1] <= zhi + half[1]):
            return None
        return int(np.argmin(np.sum(((pts - v) / step) ** 2, axis=1)))

    def vin_index(self, v_in: np.ndarray | None) -> int | None:
        """Grid row of ``v_in`` (None: at rest -> the start row)."""
        if v_in is None:
            return len(self.vin)
        g = self.grid
        return self._nearest(v_in, self.vin, self._step_in,
                             ((g.vin_x[0], g.vin_x[1]), (g.vin_z[0], g.vin_z[1])))

    def vout_index(self, v_out: np.ndarray | None) -> int | None:
        if v_out is None:
            return len(self.vout)
        g = self.grid
        return self._nearest(v_out, self.vout, self._step_out,
                             ((g.vout_x[0], g.vout_x[1]), (g.vout_z[0], g.vout_z[1])))

    def forward(self, v_in: np.ndarray | None) -> ConvexPolygon | None:
        """``R(v_in)``: liftoff velocities reachable from touchdown velocity ``v_in``."""
        i = self.vin_index(v_in)
        return None if i is None else self._forward[i]

    def reverse(self, v_out: np.ndarray | None) -> ConvexPolygon | None:
        """``R^-1(v_out)``; ``v_out`` None: the landings that can stop."""
        j = self.vout_index(v_out)
        return None if j is None else self._reverse[j]

    def eroded(self, kind: str, index: int, margin: float) -> ConvexPolygon | None:
        """``R`` (``kind="forward"``, row ``index``) or ``R^-1`` (``"reverse"``) eroded by
        ``margin`` (m/s).

        Memoized on the map (chosen, for the planning runs' speed: benchmarks/README.md,
        ``hybrid``): the erosion is a pure function of the map's read-only hulls and the
        arguments, so a remembered polygon is the one a new computation would return; the
        memo changes how fast a run is, never what it returns."""
        key = (kind, int(index), float(margin))
        if key not in self._eroded:
            hulls = {"forward": self._forward, "reverse": self._reverse}[kind]
            h = hulls[index]
            self._eroded[key] = None if h is None else h.shrunk(margin)
        return self._eroded[key]

    def can_stop(self, v_in: np.ndarray) -> bool:
        """Whether a landing at ``v_in`` can come to rest (its grid cell's stop entry)."""
        i = self.vin_index(v_in)
        return i is not None and i < len(self.vin) and bool(self.success[i, len(self.vout)])

    def areas(self) -> np.ndarray:
        """Area of ``R(v_in)`` per grid ``v_in`` (the colour of Fig. 5.3), (n_in,)."""
        return np.array([0.0 if h is None else h.area for h in self._forward[:-1]])

    # --- files ----------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"grid": asdict(self.grid), "params": _params_dict(self.params),
                "config": asdict(self.config), "build_time": self.build_time,
                "workers": self.workers, "format": 1}
        with open(path, "wb") as f:
            np.savez_compressed(f, success=self.success, meta=np.array(json.dumps(meta)))
        return path

    @staticmethod
    def load(path: str | Path) -> ReachabilityMap:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"reachability map not found: {path}")
        with np.load(path, allow_pickle=False) as data:
            success = data["success"]
            meta = json.loads(str(data["meta"]))
        grid = ReachabilityGrid(**{k: tuple(v) for k, v in meta["grid"].items()})
        cfg = meta["config"]
        cfg = StanceTOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()})
        params = _params_from_dict(meta["params"])
        return ReachabilityMap(grid, success, params, cfg, float(meta.get("build_time", 0.0)),
                               int(meta.get("workers", 1)))


def _steps(ax, az) -> np.ndarray:
    return np.array([(ax[1] - ax[0]) / (ax[2] - 1), (az[1] - az[0]) / (az[2] - 1)])


def _params_dict(p: HopperR1Params) -> dict:
    d = asdict(p)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()
            if k != "contact"}


def _params_from_dict(d: dict) -> HopperR1Params:
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
    return HopperR1Params(**kwargs)


def build_reachability_map(grid: ReachabilityGrid | None = None,
                           params: HopperR1Params | None = None,
                           config: StanceTOConfig | None = None, *, workers: int | None = 1,
                           scheduler: str | None = None, executor=None,
                           checkpoint_dir: str | Path | None = None,
                           progress: bool | None = None) -> ReachabilityMap:
    """Runs the 4D TO^1 sweep (Section 5.2.2) and returns the map.

    ``checkpoint_dir``: one ``row_NNNN.npy`` (4 digits) per finished grid ``v_in``; rows
    already there are not solved again (resume).  The checkpoints are tied to
    the grid/params/config by a fingerprint file; a mismatch raises ValueError.
    """
    grid = grid or ReachabilityGrid()
    params = params or HopperR1Params.chapter5()
    config = config or map_to_config()
    vin, vout = grid.vin(), grid.vout()
    vout_t = tuple((float(a), float(b)) for a, b in vout)
    tasks = [_RowTask(i, (float(v[0]), float(v[1])), vout_t, params, config)
             for i, v in enumerate(vin)]
    tasks.append(_RowTask(len(vin), None, vout_t, params, config))
    rows: dict[int, np.ndarray] = {}
    ckpt = None
    if checkpoint_dir is not None:
        ckpt = Path(checkpoint_dir)
        ckpt.mkdir(parents=True, exist_ok=True)
        fingerprint = json.dumps({"grid": asdict(grid), "params": _params_dict(params),
                                  "config": asdict(config)}, sort_keys=True)
        fp = ckpt / "fingerprint.json"
        if fp.is_file() and fp.read_text() != fingerprint:
            raise ValueError(f"{ckpt} holds checkpoints of a different grid/params/config")
        fp.write_text(fingerprint)
        for t in tasks:
            f = ckpt / f"row_{t.index:04d}.npy"
            if f.is_file():
                rows[t.index] = np.load(f)
    todo = [t for t in tasks if t.index not in rows]

    def save_row(k: int, result: np.ndarray) -> None:
        if ckpt is not None:
            np.save(ckpt / f"row_{todo[k].index:04d}.npy", result)

    t0 = time.perf_counter()
    results = run_tasks(_sweep_row, todo, workers=workers, scheduler=scheduler,
                        executor=executor, progress=progress, desc="reachability",
                        on_result=save_row)
    elapsed = time.perf_counter() - t0
    for t, r in zip(todo, results, strict=True):
        rows[t.index] = r
    success = np.vstack([rows[t.index] for t in tasks])
    n_workers = workers if workers is not None else 0
    return ReachabilityMap(grid, success, params, config, elapsed, int(n_workers or 0))


def _grid_frame(grid: ReachabilityGrid) -> tuple[np.ndarray, np.ndarray]:
    """The liftoff velocities on the boundary of ``grid``'s v_out rectangle and those one
    grid step outside it (above the top row, beyond both side columns, the two upper
    corners), each (n, 2) in m/s."""
    xs, zs = grid._axis(grid.vout_x), grid._axis(grid.vout_z)
    dx, dz = _steps(grid.vout_x, grid.vout_z)
    edge = {(x, zs[-1]) for x in xs} | {(x, z) for x in (xs[0], xs[-1]) for z in zs}
    xs_out = np.concatenate([[xs[0] - dx], xs, [xs[-1] + dx]])
    out = {(x, zs[-1] + dz) for x in xs_out} | {(x, z) for x in (xs[0] - dx, xs[-1] + dx)
                                                 for z in zs}
    return np.array(sorted(edge)), np.array(sorted(out))


def probe_beyond_grid(grid: ReachabilityGrid | None = None,
                      v_ins: list[tuple[float, float] | None] | None = None,
                      params: HopperR1Params | None = None,
                      config: StanceTOConfig | None = None) -> dict:
    """Does the grid truncate R(v_in)?  TO^1 at the liftoff velocities on the grid's
    top/side boundary and one grid step outside it, for each ``v_in`` (None: at rest;
    default: rest and four touchdown velocities of the grid).

    Returns ``{"v_in": [...], "edge_v_out": (n_e, 2), "edge_success": (n_vin, n_e),
    "outside_v_out": (n_o, 2), "outside_success": (n_vin, n_o)}`` (bool arrays).  If
    successes on the edge are common but none occur outside, the grid holds what TO^1
    can do (at this resolution); successes outside mean the grid cuts R(v_in) off.
    """
    grid = grid or ReachabilityGrid()
    params = params or HopperR1Params.chapter5()
    config = config or map_to_config()
    if v_ins is None:
        v_ins = [None, (0.0, -2.0), (0.0, -3.0), (grid.vin_x[0], -2.0), (grid.vin_x[1], -2.0)]
    edge, outside = _grid_frame(grid)

    def solve(v_in, pts) -> np.ndarray:
        return np.array([solve_to1(StanceSpec(foot=np.zeros(2), v_in=v_in, v_out=v),
                                   params, config).success for v in pts], dtype=bool)

    return {"v_in": list(v_ins), "edge_v_out": edge, "outside_v_out": outside,
            "edge_success": np.array([solve(v, edge) for v in v_ins]),
            "outside_success": np.array([solve(v, outside) for v in v_ins])}


#: Touchdown velocities of :func:`probe_momentum` (m/s): rest, two fast forward
#: (toward -x, the benchmark scenes' direction) and one steep landing.
MOMENTUM_PROBE_VIN: tuple[tuple[float, float] | None, ...] = (
    None, (-2.0, -1.5), (-3.0, -1.5), (-1.0, -2.5))


def probe_momentum(v_ins: tuple[tuple[float, float] | None, ...] = MOMENTUM_PROBE_VIN,
                   vx: tuple[float, ...] = (0.0, -1.0, -2.0, -3.0),
                   vz: np.ndarray | None = None,
                   params: HopperR1Params | None = None,
                   config: StanceTOConfig | None = None, *,
                   workers: int | None = 1) -> dict:
    """Does touchdown momentum let R1 leave the ground faster than a start at rest?

    For each ``v_in`` (None: at rest) and each liftoff ``v_x``, the largest liftoff
    ``v_z`` (m/s) on the ``vz`` ladder (default 1.0 to 6.0 in 0.25 steps) for which
    TO^1 (5.1) succeeds; NaN where none does.  This is the premise of the thesis'
    Fig. 5.7 result (the hybrid planner "utilizes the velocity reachability map to
    reason about the momentum"): if no ``v_in`` beats rest, a stop-and-go planner
    loses nothing.  One :func:`_sweep_row` task per ``v_in`` through
    :func:`panther_drake.parallel.run_tasks`.

    Returns ``{"v_in": [...], "vx": (n_x,), "vz": (n_z,), "max_vz": (n_vin, n_x),
    "success": (n_vin, n_x, n_z)}``.
    """
    params = params or HopperR1Params.chapter5()
    config = config or map_to_config()
    vx_a = np.asarray(vx, dtype=float)
    vz_a = np.arange(1.0, 6.0 + 1e-9, 0.25) if vz is None else np.asarray(vz, dtype=float)
    if vx_a.ndim != 1 or vz_a.ndim != 1 or not (vz_a > 0).all():
        raise ValueError("vx and vz must be 1D, vz > 0 (liftoff points up)")
    pts = tuple((float(a), float(b)) for a in vx_a for b in vz_a)
    tasks = [_RowTask(k, None if v is None else (float(v[0]), float(v[1])), pts, params, config,
                      stop=False) for k, v in enumerate(v_ins)]
    rows = run_tasks(_sweep_row, tasks, workers=workers, desc="momentum probe")
    # The last entry of a row is the stop at rest, not solved here.
    success = np.array([r[:-1] for r in rows], dtype=bool).reshape(
        len(v_ins), len(vx_a), len(vz_a))
    max_vz = np.where(success.any(axis=2),
                      np.max(np.where(success, vz_a, -np.inf), axis=2), np.nan)
    return {"v_in": list(v_ins), "vx": vx_a, "vz": vz_a, "max_vz": max_vz,
            "success": success}


@functools.cache
def load_default_map() -> ReachabilityMap:
    """The shipped map for R1 of Chapter 5 (:data:`DEFAULT_MAP_PATH`).

    Read once per process: the file is package data that does not change while the
    process runs, and the map is immutable (:class:`ReachabilityMap`), so every caller
    gets the same map and the same results as from a fresh ``ReachabilityMap.load``.
    """
    if not DEFAULT_MAP_PATH.is_file():
        raise FileNotFoundError(
            f"the default reachability map {DEFAULT_MAP_PATH} is missing; build it with "
            "`panther plan reachability --build`")
    return ReachabilityMap.load(DEFAULT_MAP_PATH)
