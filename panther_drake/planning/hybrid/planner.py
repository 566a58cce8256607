"""The hybrid sampling/optimization planner (Algorithm 1, Section 5.3).

``plan_hybrid(terrain)`` grows the kinodynamic RRT (:mod:`.rrt`) until a
node in the goal region can stop, extracts the path, shortcuts it
(Algorithm 3, :mod:`.shortcut`), solves TO^1 (5.1) at every stance
(independent given the path, so optionally in parallel through
:mod:`panther_drake.parallel`), falls back to TO^2 (5.3) over a failed stance
and its neighbour, and on a TO^2 failure trims the failed node's sub-tree and
resumes sampling (Section 5.3.4).  The result is a
:class:`~panther_drake.planning.plan.JumpPlan` plus a :class:`HybridResult`
with the tree, the paths and the time split RRT / shortcut / TO (Fig. 5.6).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from panther_drake.parallel import persistent_pool, run_tasks
from panther_drake.planning.hybrid.reachability import (
    ConvexPolygon,
    ReachabilityMap,
    load_default_map,
)
from panther_drake.planning.hybrid.rrt import RRTConfig, Tree, random_sample, steer
from panther_drake.planning.hybrid.shortcut import PathNode, ShortcutConfig, shortcut
from panther_drake.planning.hybrid.stance_to import (
    StanceSolution,
    StanceSpec,
    StanceTOConfig,
    check_stance,
    solve_to1,
    solve_to2,
)
from panther_drake.planning.plan import A_G, GRAVITY, JumpPlan, StancePhase
from panther_drake.planning.terrain import Terrain
from panther_drake.robots.hopper_r1 import HopperR1Params

__all__ = ["HybridConfig", "HybridResult", "plan_hybrid", "verify_plan"]


@dataclass(frozen=True)
class HybridConfig:
    rrt: RRTConfig = field(default_factory=RRTConfig)
    #: TO^1 of the planner: the feasibility form (chosen: it is enough to certify a stance,
    #: and faster, benchmarks/README.md ``hybrid``); ``minimize_torque=True`` for the
    #: torque-optimal (5.1a).
    to: StanceTOConfig = field(default_factory=lambda: StanceTOConfig(minimize_torque=False))
    shortcut: ShortcutConfig = field(default_factory=ShortcutConfig)
    #: Budget of one planning run (s); chosen.
    max_time: float = 30.0
    #: "wall" (default) or "cpu": the process' CPU time, for benchmarks on a loaded machine.
    budget_clock: str = "wall"
    #: Processes for the per-stance TO^1 (1: in this process); > 1 uses the persistent
    #: pool of :func:`panther_drake.parallel.persistent_pool` (started once per process).
    to_workers: int = 1
    #: Solve TO^2 when TO^1 fails (Section 5.3.4).
    use_to2: bool = True
    #: Erosion of the map's polygons used for sampling and shortcuts (m/s); chosen.
    map_margin: float = 0.2
    #: Iteration limit of TO^2 (a rescue: it gives up early rather than stall the loop).
    to2_max_iterations: int = 80
    #: Margin kept between a stance's parabola shifts and half the adjacent flight (s).
    flight_margin: float = 0.03


@dataclass
class HybridResult:
    success: bool
    plan: JumpPlan | None
    tree: Tree
    path: list[PathNode]
    path_shortcut: list[PathNode]
    stances: list[StanceSolution]
    timings: dict
    samples: int
    to1_failures: int = 0
    to2_uses: int = 0
    trims: int = 0
    message: str = ""
    verification: dict = field(default_factory=dict)

    def metrics(self) -> dict:
        """What ``--metrics`` writes: timings, tree size, jumps, TO^2 uses (Fig. 5.6)."""
        return {
            "success": self.success, "message": self.message,
            "time_total_s": self.timings.get("total", 0.0),
            "time_rrt_s": self.timings.get("rrt", 0.0),
            "time_shortcut_s": self.timings.get("shortcut", 0.0),
            "time_to_s": self.timings.get("to", 0.0),
            "cpu_time_s": self.timings.get("cpu", 0.0),
            "cpu_rrt_s": self.timings.get("rrt_cpu", 0.0),
            "cpu_shortcut_s": self.timings.get("shortcut_cpu", 0.0),
            "cpu_to_s": self.timings.get("to_cpu", 0.0),
            #: CPU time of TO^1 solves run in worker processes (``to_workers > 1``).
            "cpu_to_workers_s": self.timings.get("to_cpu_workers", 0.0),
            "tree_nodes": int(self.tree.n), "tree_alive": int(self.tree.size),
            "samples": self.samples, "path_jumps": max(len(self.path) - 1, 0),
            "jumps": max(len(self.path_shortcut) - 1, 0),
            "to1_failures": self.to1_failures, "to2_uses": self.to2_uses, "trims": self.trims,
            "verification": {k: v for k, v in self.verification.items()
                             if isinstance(v, bool | int | float)},
        }


def _start_point(terrain: Terrain, h0: float) -> tuple[np.ndarray, int]:
    if terrain.start is not None:
        x = float(terrain.start[0])
    else:
        s = terrain.segments[0]
        x = s.x_lo + min(0.2, 0.5 * (s.x_hi - s.x_lo))
    k = terrain.segment_index(x)
    if k is None:
        raise ValueError(f"terrain {terrain.name!r}: the start x = {x} is not over a segment")
    return np.array([x, float(terrain.segments[k].height(x)) + h0]), k


class _Maps:
    """Forward/reverse control sets of the hybrid planner: the map's hulls eroded by
    ``margin`` (m/s), because the hull of a grid cell over-approximates the true set
    at its border and the query snaps to the nearest cell (Section 5.2.2)."""

    def __init__(self, rmap: ReachabilityMap, margin: float = 0.0):
        self.rmap = rmap
        self.margin = margin

    def forward(self, v_in: np.ndarray | None) -> ConvexPolygon | None:
        i = self.rmap.vin_index(v_in)
        return None if i is None else self.rmap.eroded("forward", i, self.margin)

    def reverse(self, v_out: np.ndarray | None) -> ConvexPolygon | None:
        j = self.rmap.vout_index(v_out)
        return None if j is None else self.rmap.eroded("reverse", j, self.margin)

    def can_stop(self, v_in: np.ndarray) -> bool:
        return self.rmap.can_stop(v_in)


def _path_nodes(tree: Tree, ids: list[int]) -> list[PathNode]:
    nodes = []
    for a, i in enumerate(ids):
        nxt = ids[a + 1] if a + 1 < len(ids) else None
        nodes.append(PathNode(
            p=tree.X[i, :2].copy(), v_in=None if i == 0 else tree.X[i, 2:].copy(),
            v_out=None if nxt is None else tree.v_out[nxt].copy(),
            t_air=0.0 if nxt is None else tree.t_air[nxt], segment=tree.segment[i],
            tree_id=i, flight=None if nxt is None else tree.flights[nxt]))
    return nodes


def _specs(path: list[PathNode], terrain: Terrain, cfg: HybridConfig) -> list[StanceSpec]:
    specs = []
    h0 = cfg.to.h_nominal
    for k, node in enumerate(path):
        seg = terrain.segments[node.segment] if node.segment is not None else None
        foot = node.p - np.array([0.0, h0])
        if seg is None:
            kk = terrain.segment_index(float(node.p[0]))
            seg = terrain.segments[kk]
        s_td = s_lo = None
        if node.v_in is not None:
            lo, hi = cfg.to.s_touchdown
            t_prev = path[k - 1].t_air
            s_td = (max(lo, -0.5 * t_prev + cfg.flight_margin), hi)
        if node.v_out is not None:
            lo, hi = cfg.to.s_liftoff
            s_lo = (lo, min(hi, 0.5 * node.t_air - cfg.flight_margin))
        specs.append(StanceSpec(foot=foot, v_in=node.v_in, v_out=node.v_out, normal=seg.normal,
                                mu=min(seg.mu, cfg.to.mu), s_touchdown=s_td, s_liftoff=s_lo))
    return specs


def _dense_ok(sol: StanceSolution, spec: StanceSpec, params: HopperR1Params,
              cfg: StanceTOConfig) -> bool:
    mu = cfg.mu if spec.mu is None else spec.mu
    return check_stance(sol.phase(0.0), params.total_mass, params, mu=mu, normal=spec.normal,
                        leg_length=cfg.leg_length, check_speed=cfg.joint_speed_limit)["ok"]


def _to1_task(args) -> StanceSolution:
    """TO^1 and the dense re-check; a stance that passes the nodes but not the dense
    check (limits exceeded between nodes) is solved again with more nodes and margin."""
    spec, params, cfg = args
    cpu0 = time.process_time()
    sol = solve_to1(spec, params, cfg)
    if sol.success and not _dense_ok(sol, spec, params, cfg):
        fine = replace(cfg, n_nodes=2 * cfg.n_nodes, torque_margin=cfg.torque_margin - 0.05)
        sol = solve_to1(spec, params, fine)
        sol.success = bool(sol.success and _dense_ok(sol, spec, params, cfg))
    sol.cpu_time = time.process_time() - cpu0
    return sol


def _spec_key(spec: StanceSpec) -> tuple:
    """Hashable identity of a stance spec (the inputs of TO^1)."""
    def arr(v):
        return None if v is None else tuple(np.asarray(v, float).tolist())
    return (arr(spec.foot), arr(spec.v_in), arr(spec.v_out), arr(spec.normal), arr(spec.c),
            spec.mu, spec.s_touchdown, spec.s_liftoff)


def _flight_ok(p0, v0, p1, terrain: Terrain, clearance: float = 0.01, n: int = 60) -> bool:
    """A flight from ``p0`` with ``v0`` to ``p1`` clears the ground and forbidden regions."""
    T = (p1[0] - p0[0]) / v0[0] if abs(v0[0]) > 1e-9 else None
    if T is None or T <= 0:
        disc = v0[1] ** 2 - 2 * GRAVITY * (p1[1] - p0[1])
        T = (v0[1] + np.sqrt(max(disc, 0.0))) / GRAVITY
    ts = np.linspace(0.0, T, n)[1:-1]
    P = p0 + np.outer(ts, v0) + 0.5 * np.outer(ts * ts, A_G)
    return not bool(terrain.collides(P, clearance).any())


def _trajopt(path: list[PathNode], terrain: Terrain, params: HopperR1Params,
             cfg: HybridConfig, stats: dict):
    """TrajOpt of Algorithm 1: TO^1 per stance, TO^2 on failures.

    Returns ``(fail_index, solutions)``: ``fail_index`` is None on success, else the
    index in ``path`` of the stance that caused the failure.
    """
    specs = _specs(path, terrain, cfg)
    # TO^1 is a pure function of its spec: after a trim the new path usually shares
    # stances with the old one, whose solutions are reused (``memo``, per planning run).
    memo = stats.setdefault("to1_memo", {})
    keys = [_spec_key(s) for s in specs]
    todo = [k for k, key in enumerate(keys) if key not in memo]
    tasks = [(specs[k], params, cfg.to) for k in todo]
    if cfg.to_workers > 1 and len(tasks) > 1:  # a persistent pool: no start-up per run
        new = run_tasks(_to1_task, tasks, executor=persistent_pool(cfg.to_workers))
        stats["to_cpu_workers"] = stats.get("to_cpu_workers", 0.0) + sum(
            s.cpu_time for s in new)
    else:
        new = [_to1_task(t) for t in tasks]
    for k, sol in zip(todo, new, strict=True):
        memo[keys[k]] = sol
    sols = [replace(memo[key]) for key in keys]
    k = 0
    while k < len(sols):
        if sols[k].success:
            k += 1
            continue
        stats["to1_failures"] += 1
        if not cfg.use_to2:
            return k, sols
        pair = (k, k + 1) if k + 1 < len(sols) else (k - 1, k)
        if pair[0] < 0:
            return k, sols
        a, b = pair
        memo2 = stats.setdefault("to2_memo", {})
        key2 = (keys[a], keys[b])
        if key2 not in memo2:
            res = solve_to2(specs[a], specs[b], params,
                            replace(cfg.to, max_iterations=cfg.to2_max_iterations))
            stats["to2_uses"] += 1
            ok = bool(res.success and _dense_ok(res.first, specs[a], params, cfg.to)
                      and _dense_ok(res.second, specs[b], params, cfg.to)
                      and _flight_ok(res.first.com_liftoff, res.first.vel_liftoff,
                                     res.second.com_touchdown, terrain))
            memo2[key2] = (ok, res)
        ok, res = memo2[key2]
        if ok:
            sols[a], sols[b] = replace(res.first), replace(res.second)
            k = b + 1
            continue
        return k, sols
    return None, sols


def _trajopt_quasi_static(path: list[PathNode], terrain: Terrain, params: HopperR1Params,
                          cfg: HybridConfig, stats: dict):
    """TrajOpt of the quasi-static baseline: at every foothold the robot lands and comes
    to rest (TO^1 with ``v_out = None``), then jumps from rest (``v_in = None``).

    Returns ``(fail_index, solutions)`` like :func:`_trajopt` (index into ``path``).
    """
    memo = stats.setdefault("to1_memo", {})
    sols: list[StanceSolution] = []
    for k, spec in enumerate(_specs(path, terrain, cfg)):
        parts = []
        if spec.v_in is not None:
            parts.append(replace(spec, v_out=None, s_liftoff=None))
        if spec.v_out is not None:
            parts.append(replace(spec, v_in=None, s_touchdown=None))
        for part in parts:
            key = _spec_key(part)
            if key not in memo:
                memo[key] = _to1_task((part, params, cfg.to))
            sols.append(memo[key])
            if not memo[key].success:
                stats["to1_failures"] += 1
                return k, sols
    return None, sols


def _to_plan(sols: list[StanceSolution], mass: float, info: dict) -> JumpPlan:
    stances: list[StancePhase] = []
    t = 0.0
    for k, s in enumerate(sols):
        if k > 0:
            prev = sols[k - 1]
            t += (prev.vel_liftoff[1] - s.vel_touchdown[1]) / GRAVITY  # ballistic (4.5)
        stances.append(s.phase(t))
        t += s.duration
    return JumpPlan(mass=mass, stances=stances, final_flight=0.0, info=info)


def verify_plan(plan: JumpPlan, terrain: Terrain, params: HopperR1Params | None = None,
                to_config: StanceTOConfig | None = None) -> dict:
    """Independent re-verification of a plan against the true constraints.

    Per stance: :func:`check_stance` (torques from the leg's own IK and Jacobian,
    friction with the segment's mu, workspace), foothold on a segment; between
    stances: ballistic continuity (4.5) and a collision-free CoM flight (hip
    above the ground, outside forbidden regions); at the end: rest, CoM in the goal.
    """
    params = params or HopperR1Params.chapter5()
    cfg = to_config or StanceTOConfig()
    out: dict = {"stances": [], "max_torque": 0.0, "max_friction_ratio": 0.0}
    ok = True
    for s in plan.stances:
        k = terrain.segment_index(float(s.foot[0]))
        on_ground = k is not None and abs(terrain.segments[k].height(s.foot[0]) - s.foot[1]) < 1e-6
        seg = terrain.segments[k] if k is not None else None
        mu = min(seg.mu, cfg.mu) if seg is not None else cfg.mu
        chk = check_stance(s, plan.mass, params, mu=mu,
                           normal=None if seg is None else seg.normal, leg_length=cfg.leg_length)
        chk["foot_on_segment"] = bool(on_ground)
        out["stances"].append(chk)
        out["max_torque"] = max(out["max_torque"], chk["max_torque"])
        out["max_friction_ratio"] = max(out["max_friction_ratio"], chk["max_friction_ratio"])
        ok &= chk["ok"] and on_ground
    out["continuity_error"] = plan.continuity_error()
    flights_ok = True
    min_clear = np.inf
    for a, b in zip(plan.stances[:-1], plan.stances[1:], strict=True):
        T = b.t_touchdown - a.t_liftoff
        if T <= 0:
            flights_ok = False
            continue
        p0, v0 = a.liftoff_state(plan.mass)
        ts = np.linspace(0.0, T, 80)
        P = p0 + np.outer(ts, v0) + 0.5 * np.outer(ts * ts, A_G)
        h = terrain.height(P[:, 0])
        gaps = np.where(np.isnan(h), np.inf, P[:, 1] - h)
        min_clear = min(min_clear, float(gaps.min()))
        if terrain.collides(P, clearance=cfg.clearance).any():
            flights_ok = False
    out["flights_clear"] = flights_ok
    out["min_flight_clearance"] = float(min_clear)
    last = plan.stances[-1]
    p_end, v_end = last.liftoff_state(plan.mass)
    out["final_speed"] = float(np.linalg.norm(v_end))
    out["ends_in_goal"] = bool(terrain.in_goal(p_end, tol=1e-6))
    out["starts_at_rest"] = bool(np.linalg.norm(plan.stances[0].vel_touchdown) < 1e-9)
    out["ok"] = bool(ok and flights_ok and out["continuity_error"] < 1e-4
                     and out["ends_in_goal"] and out["final_speed"] < 1e-3
                     and out["starts_at_rest"])
    return out


def plan_hybrid(terrain: Terrain, rmap: ReachabilityMap | None = None,
                params: HopperR1Params | None = None, config: HybridConfig | None = None,
                seed: int = 0) -> HybridResult:
    """Algorithm 1 on ``terrain`` with the reachability map ``rmap`` (default: the shipped one).

    Deterministic for a given seed (wall-clock budget aside).
    """
    terrain.validate()
    if terrain.goal is None:
        raise ValueError(f"terrain {terrain.name!r} has no goal region")
    cfg = config or HybridConfig()
    if cfg.budget_clock not in ("wall", "cpu"):
        raise ValueError(f"budget_clock must be 'wall' or 'cpu', got {cfg.budget_clock!r}")
    params = params or HopperR1Params.chapter5()
    rmap = rmap or load_default_map()
    maps = _Maps(rmap, cfg.map_margin)
    return _run(terrain, maps, params, cfg, seed, v_box=_vin_box(rmap), trajopt=True)


def _vin_box(rmap: ReachabilityMap) -> np.ndarray:
    g = rmap.grid
    return np.array([[g.vin_x[0], g.vin_z[0]], [g.vin_x[1], g.vin_z[1]]])


def _now() -> tuple[float, float]:
    """(wall, this process' CPU) time stamps (s)."""
    return time.perf_counter(), time.process_time()


def _add(timings: dict, phase: str, since: tuple[float, float]) -> None:
    """Adds the wall and CPU time since ``since`` to ``phase`` and ``phase + "_cpu"``."""
    wall, cpu = _now()
    timings[phase] += wall - since[0]
    timings[phase + "_cpu"] += cpu - since[1]


def _run(terrain: Terrain, maps, params: HopperR1Params, cfg: HybridConfig, seed: int,
         v_box: np.ndarray, trajopt: bool | str) -> HybridResult:
    """The loop of Algorithm 1, shared with the quasi-static baseline.

    ``trajopt``: True (the hybrid planner: TO^1 per stance, TO^2 rescue, verified plan),
    ``"quasi_static"`` (TO^1 of a landing to rest and a jump from rest per foothold) or
    False (the kinematic path only)."""
    t_start = time.perf_counter()
    cpu_start = time.process_time()  # this process' CPU time: robust to a loaded machine
    rng = np.random.default_rng(seed)
    rc = cfg.rrt
    c0, seg0 = _start_point(terrain, rc.h_nominal)
    tree = Tree(c0)
    tree.segment[0] = seg0
    expandable = np.zeros(tree.capacity, dtype=bool)
    expandable[0] = maps.forward(None) is not None
    timings = {"rrt": 0.0, "shortcut": 0.0, "to": 0.0,
               "rrt_cpu": 0.0, "shortcut_cpu": 0.0, "to_cpu": 0.0}
    stats = {"to1_failures": 0, "to2_uses": 0}
    trims = 0
    samples = 0
    path: list[PathNode] = []
    path_sc: list[PathNode] = []
    sols: list[StanceSolution] = []
    message = "sample budget exhausted"
    t_rrt = _now()
    while samples < rc.max_samples:
        used = (time.process_time() - cpu_start if cfg.budget_clock == "cpu"
                else time.perf_counter() - t_start)
        if used > cfg.max_time:
            message = "time budget exhausted"
            break
        samples += 1
        x_rand = random_sample(rng, terrain, v_box, rc)
        i_par = tree.nearest(x_rand, expandable, rc.weights)
        if i_par is None:
            message = "the tree has no expandable node"
            break
        v_par = None if i_par == 0 else tree.X[i_par, 2:]
        region = maps.forward(v_par)
        res = steer(rng, x_rand, tree.X[i_par, :2], region, terrain, rc)
        if res is None:
            continue
        fl, v = res
        goal = terrain.in_goal(fl.p_land) and maps.can_stop(fl.v_land)
        fwd = maps.forward(fl.v_land) is not None
        if not (goal or fwd):
            continue
        i_new = tree.add(i_par, fl.p_land, fl.v_land, v, fl.t_flight, fl.segment, fl.points)
        if len(expandable) < len(tree.X):
            expandable = np.concatenate([expandable, np.zeros(len(tree.X) - len(expandable),
                                                              dtype=bool)])
        expandable[i_new] = fwd
        if not goal:
            continue
        _add(timings, "rrt", t_rrt)
        ids = tree.path_to(i_new)
        path = _path_nodes(tree, ids)
        t0 = _now()
        path_sc = shortcut(path, maps.forward, maps.reverse, terrain, rc, cfg.shortcut)
        _add(timings, "shortcut", t0)
        if trajopt == "quasi_static":  # every stance from rest / to rest (Section 5.4.3)
            t0 = _now()
            fail, sols = _trajopt_quasi_static(path_sc, terrain, params, cfg, stats)
            _add(timings, "to", t0)
            if fail is None:
                timings["total"] = time.perf_counter() - t_start
                timings["cpu"] = time.process_time() - cpu_start
                return HybridResult(True, None, tree, path, path_sc, sols, timings, samples,
                                    stats["to1_failures"], 0, trims,
                                    "solved (every stance from and to rest)")
            node = path_sc[fail].tree_id if fail > 0 else path_sc[1].tree_id
            tree.trim(node)
            trims += 1
            t_rrt = _now()
            continue
        if not trajopt:
            message = "reached the goal (kinematic plan)"
            timings["total"] = time.perf_counter() - t_start
            timings["cpu"] = time.process_time() - cpu_start
            return HybridResult(True, None, tree, path, path_sc, [], timings, samples,
                                message=message)
        t0 = _now()
        fail, sols = _trajopt(path_sc, terrain, params, cfg, stats)
        _add(timings, "to", t0)
        timings["to_cpu_workers"] = stats.get("to_cpu_workers", 0.0)
        if fail is None:
            info = {"planner": "hybrid", "seed": seed, "terrain": terrain.name,
                    "solver": cfg.to.solver, "to2_uses": stats["to2_uses"]}
            plan = _to_plan(sols, params.total_mass, info)
            ver = verify_plan(plan, terrain, params, cfg.to)
            if ver["ok"]:
                timings["total"] = time.perf_counter() - t_start
                timings["cpu"] = time.process_time() - cpu_start
                return HybridResult(True, plan, tree, path, path_sc, sols, timings, samples,
                                    stats["to1_failures"], stats["to2_uses"], trims, "solved",
                                    ver)
            # A plan that fails the independent check counts as a TrajOpt failure at
            # its first bad stance (or the last one: it does not end in the goal).
            stats["verification_failures"] = stats.get("verification_failures", 0) + 1
            bad = [k for k, c in enumerate(ver["stances"]) if not c["ok"]]
            fail = bad[0] if bad else len(path_sc) - 1
        node = path_sc[fail].tree_id if fail > 0 else path_sc[1].tree_id
        tree.trim(node)
        trims += 1
        t_rrt = _now()
    _add(timings, "rrt", t_rrt)
    timings["total"] = time.perf_counter() - t_start
    timings["cpu"] = time.process_time() - cpu_start
    return HybridResult(False, None, tree, path, path_sc, sols, timings, samples,
                        stats["to1_failures"], stats["to2_uses"], trims, message)
