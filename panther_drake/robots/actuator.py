"""Panther's actuator: compound planetary gearbox (Section 2.2) and joint friction (2.20)-(2.21).

Contents

- :class:`GearboxParams` / :data:`PANTHER_GEARBOX`: the physical parameters of Table 2.2.
- :data:`GEAR_RATIO` and :data:`J_OUT`: the single source of the gear ratio and of the
  reflected (output-side) gearbox inertia used elsewhere in the package (the URDF generator
  writes ``J_OUT[joint] / GEAR_RATIO**2`` as Drake's rotor inertia with ``GEAR_RATIO`` as the
  gear ratio).
- The gear ratio (2.6) from teeth numbers or pitch radii, and the lumped gearbox inertia
  (2.9)-(2.12).
- The gear-teeth integer program (2.8), solved globally with SCIP, and a brute-force
  enumeration of the same problem for comparison.
- The friction model (2.20) with the relaxed sign function (2.21).

Conventions

- SI units throughout: radii and the gear module in m, inertia in kg m^2, angular velocity in
  rad/s, torque in N m.
- Gears (Fig. 2.4): ``s`` sun, ``p1`` first planet stage (meshes with the sun), ``p2`` second
  planet stage (meshes with the fixed ring), ``c`` carrier (the output), ``r`` ring.  All gears
  have the same module ``m`` so a pitch radius is ``r = m N / 2`` and the carrier radius is
  ``r_c = r_s + r_p1`` (below (2.7)).  The ring meshes with ``p2`` at ``r_c + r_p2``, so
  ``N_ring = N_s + N_p1 + N_p2``.
- The thesis writes the planet as "16/53" (Section 2.2.3); with Table 2.2's radii
  (``r_p1 = 10.6 mm``, ``r_p2 = 3.2 mm``) that is ``N_p1 = 53`` (stage 1, meshing with the
  12-tooth sun) and ``N_p2 = 16`` (stage 2, meshing with the 81-tooth ring).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from types import MappingProxyType
from typing import Any

import numpy as np

from panther_drake.jit import all_finite, njit

# ---------------------------------------------------------------------------------------------
# Thesis constants
# ---------------------------------------------------------------------------------------------

#: Gear ratio found by the stage-two NLP, ``GR_2 = 23.36 : 1`` (Section 2.2.2).  The realised
#: teeth 12/53/16 give 23.359375 (2.6), which the thesis also reports as 23.36 (Section 2.2.3).
GEAR_RATIO: float = 23.36  # Section 2.2.2, GR_2

#: Reflected gearbox inertia on the output side per joint, kg m^2.
J_OUT: Mapping[str, float] = MappingProxyType(
    {"abad": 1.40e-3, "hip": 1.19e-3, "knee": 1.06e-3}  # Table 2.2, J_out A/H/K
)

#: Module names used as keys; the thesis' abbreviations A/H/K are accepted as aliases.
MODULES: tuple[str, ...] = ("abad", "hip", "knee")
_MODULE_ALIASES = {"a": "abad", "h": "hip", "k": "knee"}


def _module_key(module: str) -> str:
    key = str(module).strip().lower()
    key = _MODULE_ALIASES.get(key, key)
    if key not in MODULES:
        raise ValueError(f"unknown motor module {module!r}; expected one of {MODULES} or A/H/K")
    return key


def _readonly(d: Mapping[str, float]) -> Mapping[str, float]:
    out = {_module_key(k): float(v) for k, v in d.items()}
    missing = set(MODULES) - set(out)
    if missing:
        raise ValueError(f"per-module values missing for {sorted(missing)}")
    return MappingProxyType(out)


# ---------------------------------------------------------------------------------------------
# Gearbox parameters (Table 2.2)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GearboxParams:
    """Physical parameters of the two-stage compound planetary gearbox (Table 2.2).

    Attributes:
        r_s: Sun pitch radius, m.
        r_p1: Planet stage-1 pitch radius (meshes with the sun), m.
        r_p2: Planet stage-2 pitch radius (meshes with the ring), m.
        r_c: Carrier radius (sun axis to planet axis), m; equals ``r_s + r_p1``.
        n_p: Number of planet gears.
        m_p: Mass of one (compound) planet gear, kg.
        J_p: Inertia of one planet gear about its own axis, kg m^2.
        J_s: Sun-side rotor inertia per module (``abad``/``hip``/``knee``), kg m^2.
        J_c: Carrier-side (output) inertia per module, kg m^2.
        J_out_table: The tabulated reflected output inertia per module, kg m^2 (for comparison
            with :func:`output_inertia`).
        module: Gear module (pitch diameter per tooth), m.  Not printed in the thesis; inferred
            as 0.4 mm because Table 2.2's radii are then exactly the 12/53/16 teeth of
            Section 2.2.3 (``r = m N / 2``).

    The per-module mappings are read-only; the instance is therefore immutable but not
    hashable.
    """

    r_s: float = 2.40e-3  # Table 2.2
    r_p1: float = 1.06e-2  # Table 2.2
    r_p2: float = 3.20e-3  # Table 2.2
    r_c: float = 1.30e-2  # Table 2.2
    n_p: int = 3  # Table 2.2
    m_p: float = 4.94e-3  # Table 2.2
    J_p: float = 2.63e-7  # Table 2.2
    J_s: Mapping[str, float] = field(
        default_factory=lambda: {"abad": 1.17e-6, "hip": 1.81e-6, "knee": 1.81e-6}  # Table 2.2
    )
    J_c: Mapping[str, float] = field(
        default_factory=lambda: {"abad": 7.43e-4, "hip": 1.87e-4, "knee": 5.86e-5}  # Table 2.2
    )
    J_out_table: Mapping[str, float] = field(default_factory=lambda: dict(J_OUT))  # Table 2.2
    module: float = 0.4e-3  # inferred from Table 2.2 radii and the Section 2.2.3 teeth

    def __post_init__(self) -> None:
        for name in ("r_s", "r_p1", "r_p2", "r_c", "m_p", "J_p", "module"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"GearboxParams.{name} must be positive and finite, got {value}")
        if int(self.n_p) != self.n_p or self.n_p < 1:
            raise ValueError(f"GearboxParams.n_p must be a positive integer, got {self.n_p}")
        for name in ("J_s", "J_c", "J_out_table"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def gear_ratio(self) -> float:
        """Gear ratio (2.6) from the pitch radii ``r_s, r_p1, r_p2`` (dimensionless)."""
        return gear_ratio_from_radii(self.r_s, self.r_p1, self.r_p2)

    def teeth(self) -> tuple[int, int, int, int]:
        """Teeth ``(N_s, N_p1, N_p2, N_ring)`` implied by the radii and :attr:`module`."""
        n = [round(2.0 * r / self.module) for r in (self.r_s, self.r_p1, self.r_p2)]
        return n[0], n[1], n[2], n[0] + n[1] + n[2]


#: Panther's gearbox, Table 2.2.
PANTHER_GEARBOX = GearboxParams()


# ---------------------------------------------------------------------------------------------
# Gear ratio (2.6) and inertia (2.12)
# ---------------------------------------------------------------------------------------------


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be a positive integer teeth number, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be a positive integer teeth number, got {value}")
    return int(value)


def gear_ratio_from_teeth(n_s: int, n_p1: int, n_p2: int) -> float:
    """Gear ratio ``omega_s / omega_c`` of the compound planetary gearbox, (2.6).

    ``GR = (N_c / N_s) (N_p1 + N_p2) / N_p2`` with ``N_c = N_s + N_p1`` (``r_c = r_s + r_p1``
    at equal module).

    Args:
        n_s: Sun teeth.
        n_p1: Planet stage-1 teeth (meshes with the sun).
        n_p2: Planet stage-2 teeth (meshes with the ring).

    Returns:
        The dimensionless gear ratio (always > 1), e.g. 23.359375 for 12/53/16.
    """
    n_s = _positive_int("n_s", n_s)
    n_p1 = _positive_int("n_p1", n_p1)
    n_p2 = _positive_int("n_p2", n_p2)
    return float(Fraction((n_s + n_p1) * (n_p1 + n_p2), n_s * n_p2))


def gear_ratio_from_radii(r_s: float, r_p1: float, r_p2: float) -> float:
    """Gear ratio (2.6) from pitch radii (m): ``GR = (r_c / r_s) (r_p1 + r_p2) / r_p2``.

    ``r_c = r_s + r_p1`` (below (2.7)).
    """
    for name, value in (("r_s", r_s), ("r_p1", r_p1), ("r_p2", r_p2)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite radius in m, got {value}")
    r_c = r_s + r_p1
    return (r_c / r_s) * (r_p1 + r_p2) / r_p2


def input_inertia(params: GearboxParams, module: str) -> float:
    """Lumped gearbox inertia felt at the sun (motor) side, ``J_in`` of (2.12), kg m^2.

    ``J_in = J_s + n_p r_s^2 (m_p r_p2^2 + J_p) / (r_p1 + r_p2)^2
    + J_c r_p2^2 r_s^2 / ((r_p1 + r_p2)^2 r_c^2)``, from the kinetic energies (2.9) and the
    Euler-Lagrange equation (2.10)-(2.11) with ``v_p = omega_p r_p2``.

    Args:
        params: Gearbox parameters (Table 2.2 in :data:`PANTHER_GEARBOX`).
        module: ``"abad"``, ``"hip"`` or ``"knee"`` (or ``"A"``, ``"H"``, ``"K"``).
    """
    key = _module_key(module)
    p = params
    s = p.r_p1 + p.r_p2
    planets = p.n_p * p.r_s**2 * (p.m_p * p.r_p2**2 + p.J_p) / s**2
    carrier = p.J_c[key] * p.r_p2**2 * p.r_s**2 / (s**2 * p.r_c**2)
    return p.J_s[key] + planets + carrier


def output_inertia(params: GearboxParams, module: str) -> float:
    """Reflected gearbox inertia at the output (carrier), ``J_out = GR^2 J_in``, kg m^2.

    ``GR`` is (2.6) from the radii of ``params``.  With Table 2.2 this gives
    1.397e-3 / 1.190e-3 / 1.062e-3 kg m^2 for A/H/K against the tabulated 1.40e-3 / 1.19e-3 /
    1.06e-3 (Table 2.2).
    """
    return params.gear_ratio**2 * input_inertia(params, module)


# ---------------------------------------------------------------------------------------------
# Gear-teeth integer program (2.8)
# ---------------------------------------------------------------------------------------------

_TEETH_TOL = 1e-9  # slack when converting a radius bound to a teeth bound (float round-off)
_TIE_TOL = 1e-12  # errors within this are re-ranked exactly with rational arithmetic


def _radius_interval(name: str, interval: tuple[float, float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in interval)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a pair (r_lo, r_hi) in m, got {interval!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name} bounds must be finite, got [{lo}, {hi}]")
    if lo <= 0.0:
        raise ValueError(f"{name} lower bound must be positive, got {lo}")
    if lo > hi:
        raise ValueError(f"{name} bounds are empty: lower {lo} > upper {hi}")
    return lo, hi


@dataclass(frozen=True)
class GearTeethBounds:
    """Constraints of the gear-teeth integer program (2.8).

    Attributes:
        r_sun: ``[r_lo, r_hi]`` bounds on the sun pitch radius, m.
        r_planet1: Bounds on the stage-1 planet pitch radius (meshes with the sun), m.
        r_planet2: Bounds on the stage-2 planet pitch radius (meshes with the ring), m.
        r_max: Gearbox-cover limit on ``r_s + 2 r_p1`` (farthest point of a planet), m.
        module: Common gear module ``m`` (pitch radius ``r = m N / 2``), m.
    """

    r_sun: tuple[float, float]
    r_planet1: tuple[float, float]
    r_planet2: tuple[float, float]
    r_max: float
    module: float

    def __post_init__(self) -> None:
        for name in ("r_sun", "r_planet1", "r_planet2"):
            object.__setattr__(self, name, _radius_interval(name, getattr(self, name)))
        for name in ("r_max", "module"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite (m), got {value}")
            object.__setattr__(self, name, value)

    def teeth_range(self, name: str) -> tuple[int, int]:
        """Inclusive teeth range ``[N_lo, N_hi]`` for ``r_sun``/``r_planet1``/``r_planet2``.

        Raises:
            ValueError: if no integer teeth number fits inside the radius bounds.
        """
        lo, hi = getattr(self, name)
        n_lo = max(1, math.ceil(2.0 * lo / self.module - _TEETH_TOL))
        n_hi = math.floor(2.0 * hi / self.module + _TEETH_TOL)
        if n_lo > n_hi:
            raise ValueError(
                f"{name} bounds [{lo}, {hi}] m admit no integer teeth number at module "
                f"{self.module} m"
            )
        return n_lo, n_hi

    def max_outer_teeth(self) -> int:
        """Largest admissible ``N_s + 2 N_p1`` from ``r_s + 2 r_p1 <= r_max``."""
        return math.floor(2.0 * self.r_max / self.module + _TEETH_TOL)

    def teeth_ranges(self) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int], int]:
        """Teeth ranges for sun, planet 1, planet 2 and the ``N_s + 2 N_p1`` limit.

        Raises:
            ValueError: if a range is empty or the ``r_max`` constraint excludes every choice.
        """
        s, p1, p2 = (self.teeth_range(n) for n in ("r_sun", "r_planet1", "r_planet2"))
        outer = self.max_outer_teeth()
        if s[0] + 2 * p1[0] > outer:
            raise ValueError(
                f"infeasible bounds: r_max = {self.r_max} m is smaller than the smallest "
                f"r_s + 2 r_p1 = {(s[0] + 2 * p1[0]) * self.module / 2.0} m"
            )
        return s, p1, p2, outer

    def ratio_range(self) -> tuple[float, float]:
        """The smallest and largest gear ratio (2.6) that admissible teeth make.

        ``GR = (N_s + N_p1)(N_p1 + N_p2) / (N_s N_p2)`` grows with ``N_p1`` and falls with
        ``N_s`` and ``N_p2``; every admissible triple is evaluated, so the ``N_s + 2 N_p1``
        limit is respected exactly.
        """
        (s_lo, s_hi), (a_lo, a_hi), (b_lo, b_hi), outer = self.teeth_ranges()
        ns, n1, n2 = np.meshgrid(np.arange(s_lo, s_hi + 1), np.arange(a_lo, a_hi + 1),
                                 np.arange(b_lo, b_hi + 1), indexing="ij")
        feasible = (ns + 2 * n1) <= outer
        gr = ((ns + n1) * (n1 + n2) / (ns * n2))[feasible]
        return float(gr.min()), float(gr.max())

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable view (m)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def thesis_bounds() -> GearTeethBounds:
    """Bounds admitting the thesis design, under which it is the unique optimum at 23.36.

    The thesis does not print its bounds.  These are chosen around Table 2.2: module 0.4 mm
    (inferred, see :class:`GearboxParams`), ``r_s`` in [2.0, 4.0] mm (10-20 teeth), ``r_p1``
    in [6, 12] mm (30-60 teeth), ``r_p2`` in [2.4, 6] mm (12-30 teeth) and
    ``r_s + 2 r_p1 <= 24 mm`` (the thesis design has 23.6 mm).  Enumeration of the 4864
    feasible triples gives 12/53/16 (error 6.25e-4) uniquely; the runner-up 12/46/12 has
    error 1.11e-3.
    """
    return GearTeethBounds(
        r_sun=(2.0e-3, 4.0e-3),
        r_planet1=(6.0e-3, 12.0e-3),
        r_planet2=(2.4e-3, 6.0e-3),
        r_max=24.0e-3,
        module=0.4e-3,
    )


@dataclass(frozen=True)
class GearTeethDesign:
    """Result of the gear-teeth program (2.8).

    Attributes:
        n_sun: Sun teeth ``N_s``.
        n_planet1: Stage-1 planet teeth ``N_p1`` (meshes with the sun).
        n_planet2: Stage-2 planet teeth ``N_p2`` (meshes with the ring).
        n_ring: Ring teeth ``N_s + N_p1 + N_p2``.
        gear_ratio: ``GR`` of (2.6) evaluated exactly from the teeth.
        error: ``|GR - GR_d|``, evaluated exactly (rationally) from the teeth, then rounded.
        ratio_desired: ``GR_d``.
        solve_time_s: Wall time of the whole call (model build + solve), s.
        solver: ``"scip"`` or ``"enumeration"``.
        status: Solver status (``"optimal"`` when proven globally optimal).
        n_candidates: Number of feasible triples (enumeration) or B&B nodes (SCIP).
    """

    n_sun: int
    n_planet1: int
    n_planet2: int
    n_ring: int
    gear_ratio: float
    error: float
    ratio_desired: float
    solve_time_s: float
    solver: str
    status: str
    n_candidates: int = 0

    @property
    def teeth(self) -> tuple[int, int, int, int]:
        """``(N_s, N_p1, N_p2, N_ring)``."""
        return self.n_sun, self.n_planet1, self.n_planet2, self.n_ring

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable view."""
        return asdict(self)


def _check_ratio(ratio_desired: float) -> float:
    try:
        gd = float(ratio_desired)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"desired gear ratio must be a number, got {ratio_desired!r}") from exc
    if not math.isfinite(gd):
        raise ValueError(f"desired gear ratio must be finite, got {gd}")
    if gd <= 1.0:
        raise ValueError(f"desired gear ratio must be > 1 (a reduction), got {gd}")
    return gd


def _exact_error(n_s: int, n_p1: int, n_p2: int, gd: float) -> Fraction:
    gr = Fraction((n_s + n_p1) * (n_p1 + n_p2), n_s * n_p2)
    return abs(gr - Fraction(gd))


def _design(
    n_s: int, n_p1: int, n_p2: int, gd: float, t0: float, solver: str, status: str, count: int
) -> GearTeethDesign:
    return GearTeethDesign(
        n_sun=n_s,
        n_planet1=n_p1,
        n_planet2=n_p2,
        n_ring=n_s + n_p1 + n_p2,
        gear_ratio=gear_ratio_from_teeth(n_s, n_p1, n_p2),
        error=float(_exact_error(n_s, n_p1, n_p2, gd)),
        ratio_desired=gd,
        solve_time_s=time.perf_counter() - t0,
        solver=solver,
        status=status,
        n_candidates=count,
    )


def enumerate_gear_teeth(
    ratio_desired: float, bounds: GearTeethBounds | None = None
) -> GearTeethDesign:
    """Brute-force solution of (2.8): evaluate every admissible integer triple.

    ``GR`` is evaluated for all ``(N_s, N_p1, N_p2)`` in the teeth box with numpy (integer
    numerator and denominator, one correctly rounded division), infeasible
    ``N_s + 2 N_p1`` are discarded, and every candidate within 1e-12 of the float minimum is
    re-ranked with exact rational arithmetic, so the returned optimum is exact.  Exact ties
    are broken lexicographically by ``(N_s, N_p1, N_p2)``, smallest first.

    Args:
        ratio_desired: ``GR_d`` (> 1).
        bounds: Constraints; defaults to :func:`thesis_bounds`.

    Raises:
        ValueError: for a bad ratio or empty/infeasible bounds.
    """
    t0 = time.perf_counter()
    gd = _check_ratio(ratio_desired)
    bounds = thesis_bounds() if bounds is None else bounds
    (s_lo, s_hi), (a_lo, a_hi), (b_lo, b_hi), outer = bounds.teeth_ranges()
    ns, n1, n2 = np.meshgrid(
        np.arange(s_lo, s_hi + 1, dtype=np.int64),
        np.arange(a_lo, a_hi + 1, dtype=np.int64),
        np.arange(b_lo, b_hi + 1, dtype=np.int64),
        indexing="ij",
    )
    feasible = (ns + 2 * n1) <= outer
    ns, n1, n2 = ns[feasible], n1[feasible], n2[feasible]
    err = np.abs(((ns + n1) * (n1 + n2)) / (ns * n2) - gd)
    near = np.flatnonzero(err <= err.min() + _TIE_TOL * max(1.0, gd))
    best = min(near, key=lambda i: (_exact_error(int(ns[i]), int(n1[i]), int(n2[i]), gd), int(i)))
    return _design(
        int(ns[best]), int(n1[best]), int(n2[best]), gd, t0, "enumeration", "optimal", ns.size
    )


def design_gear_teeth(
    ratio_desired: float,
    bounds: GearTeethBounds | None = None,
    solver: str = "scip",
    time_limit_s: float = 60.0,
) -> GearTeethDesign:
    """Solve the gear-teeth integer program (2.8) to global optimality.

    Formulation (teeth ``N_s, N_p1, N_p2`` integer, ``GR`` and ``t`` continuous)::

        minimize    t
        subject to  t >= GR - GR_d,  t >= GR_d - GR          (epigraph of |GR - GR_d|)
                    GR * N_s * N_p2 = (N_s + N_p1)(N_p1 + N_p2)   (2.6), multiplied out
                    N_i in [N_i_lo, N_i_hi]                  (r_i in [r_lo, r_hi], r = m N / 2)
                    N_s + 2 N_p1 <= floor(2 r_max / m)       (r_s + 2 r_p1 <= r_max)

    The cubic equality is a nonconvex polynomial constraint, so this is a nonconvex MINLP. Why SCIP
    (via pyscipopt): the solvers in Drake's pip wheel cannot take it -- the wheel has no MINLP
    solver (Gurobi is not built in; MOSEK is built in but needs a commercial licence and only does
    convex mixed-integer conic programs; SNOPT/IPOPT are continuous and local), and Drake's
    ``MixedIntegerBranchAndBound`` only branches on convex (QP/SOCP) relaxations, which would not
    bound a nonconvex equality.  SCIP is open source and solves nonconvex MINLPs to global
    optimality by spatial branch-and-bound (McCormick-type relaxations of the products plus integer
    branching).  The optimality gap is set to zero; SCIP's default feasibility tolerance (1e-6) is
    kept on purpose -- tightening it to 1e-9 made SoPlex miss its LP tolerance and SCIP return a
    suboptimal "optimal" design in testing.  The reported ratio and error are re-evaluated exactly
    from the rounded teeth, so they are exact for the returned design; only designs whose errors
    differ by less than about the tolerance could be confused. The thesis solved (2.8) with YALMIP's
    branch and bound (Section 2.2.3).

    Args:
        ratio_desired: ``GR_d`` (> 1).
        bounds: Constraints; defaults to :func:`thesis_bounds`.
        solver: ``"scip"`` (default) or ``"enumeration"`` (delegates to
            :func:`enumerate_gear_teeth`).
        time_limit_s: SCIP time limit, s.  If hit, the incumbent is returned with SCIP's status.

    Raises:
        ValueError: for a bad ratio, empty/infeasible bounds, or an unknown solver.
        RuntimeError: if SCIP finds no solution.
    """
    if solver == "enumeration":
        return enumerate_gear_teeth(ratio_desired, bounds)
    if solver != "scip":
        raise ValueError(f"unknown solver {solver!r}; expected 'scip' or 'enumeration'")
    t0 = time.perf_counter()
    gd = _check_ratio(ratio_desired)
    bounds = thesis_bounds() if bounds is None else bounds
    (s_lo, s_hi), (a_lo, a_hi), (b_lo, b_hi), outer = bounds.teeth_ranges()

    from pyscipopt import Model  # deferred: only the integer program needs SCIP

    model = Model("gear_teeth_2_8")
    model.hideOutput()
    n_s = model.addVar("N_s", vtype="I", lb=s_lo, ub=s_hi)
    n_p1 = model.addVar("N_p1", vtype="I", lb=a_lo, ub=a_hi)
    n_p2 = model.addVar("N_p2", vtype="I", lb=b_lo, ub=b_hi)
    # GR is increasing in N_p1 and decreasing in N_s and N_p2: box bounds for spatial branching.
    gr_lo = (1.0 + a_lo / s_hi) * (1.0 + a_lo / b_hi)
    gr_hi = (1.0 + a_hi / s_lo) * (1.0 + a_hi / b_lo)
    gr = model.addVar("GR", vtype="C", lb=gr_lo, ub=gr_hi)
    t = model.addVar("t", vtype="C", lb=0.0)
    model.addCons(n_s + 2 * n_p1 <= outer, name="r_max")
    model.addCons(gr * n_s * n_p2 == (n_s + n_p1) * (n_p1 + n_p2), name="gear_ratio_2_6")
    model.addCons(t >= gr - gd, name="abs_pos")
    model.addCons(t >= gd - gr, name="abs_neg")
    model.setObjective(t, "minimize")
    model.setParam("limits/gap", 0.0)
    model.setParam("limits/absgap", 0.0)
    model.setParam("limits/time", float(time_limit_s))
    model.optimize()
    status = str(model.getStatus())
    if model.getNSols() == 0:
        if status == "infeasible":
            raise ValueError(f"infeasible bounds: SCIP proved (2.8) infeasible for {bounds}")
        raise RuntimeError(f"SCIP found no gear-teeth solution (status {status!r})")
    sol = model.getBestSol()
    teeth = [round(model.getSolVal(sol, v)) for v in (n_s, n_p1, n_p2)]
    return _design(*teeth, gd, t0, "scip", status, int(model.getNNodes()))


# ---------------------------------------------------------------------------------------------
# Friction model (2.20)-(2.21)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FrictionParams:
    """Constants of the friction model (2.20).

    The thesis gives no values ("tunable constants that are motor-specific", Section 2.5.3);
    the defaults below are plausible placeholders, NOT from the thesis.

    Attributes:
        c1: Coulomb-like friction torque, N m (default 0.05, not from the thesis).
        c2: Load-dependent friction fraction of the motor torque, dimensionless (default 0.05,
            not from the thesis).
        omega_thr: Velocity threshold of the relaxed sign function (2.21), rad/s (default 0.5,
            not from the thesis).
    """

    c1: float = 0.05
    c2: float = 0.05
    omega_thr: float = 0.5

    def __post_init__(self) -> None:
        _check_friction(self.c1, self.c2, self.omega_thr)

    def compensation(
        self, omega: np.ndarray | float, tau_motor: np.ndarray | float
    ) -> np.ndarray | float:
        """Friction compensation torque ``tau_f`` (N m) of (2.20) with these constants."""
        return friction_compensation(omega, tau_motor, self.c1, self.c2, self.omega_thr)


def _check_friction(c1: float, c2: float, omega_thr: float) -> None:
    if not (math.isfinite(c1) and math.isfinite(c2)):
        raise ValueError(f"friction constants must be finite, got c1={c1}, c2={c2}")
    if not (math.isfinite(omega_thr) and omega_thr > 0.0):
        raise ValueError(f"omega_thr must be positive and finite (rad/s), got {omega_thr}")


def _as_output(x: np.ndarray) -> np.ndarray | float:
    return float(x) if x.ndim == 0 else x


@njit
def friction_torque(omega: float, load: float, c1: float, c2: float, omega_thr: float) -> float:
    """The friction torque (N m) of (2.20) at the output speed ``omega`` (rad/s) with the
    motor torque ``load`` (N m): ``(c1 + c2 load) sat(omega)``, ``sat`` the relaxed sign
    function (2.21), ``omega / omega_thr`` clipped to [-1, 1].

    The printed (2.21) has ``1/omega_thr`` in the middle branch, a typo: it is neither
    dimensionless nor continuous.  The continuous relaxed sign function the text describes
    is ``omega / omega_thr``, which is implemented here.
    """
    return (c1 + c2 * load) * min(max(omega / omega_thr, -1.0), 1.0)


@njit
def _friction_flat(omega: np.ndarray, load: np.ndarray, c1: float, c2: float,
                   omega_thr: float) -> np.ndarray:
    out = np.empty(omega.shape[0])
    for k in range(omega.shape[0]):
        out[k] = friction_torque(omega[k], load[k], c1, c2, omega_thr)
    return out


def saturation(omega: np.ndarray | float, omega_thr: float) -> np.ndarray | float:
    """Relaxed sign function ``sat(omega)`` of (2.21), dimensionless, vectorized: the
    factor of :func:`friction_torque` with ``c1 = 1, c2 = 0``."""
    return friction_compensation(omega, 0.0, 1.0, 0.0, omega_thr)


def friction_compensation(
    omega: np.ndarray | float,
    tau_motor: np.ndarray | float,
    c1: float,
    c2: float,
    omega_thr: float,
) -> np.ndarray | float:
    """Friction compensation term ``tau_f`` of (2.20), N m, vectorized (broadcasting):
    :func:`friction_torque` with the commanded motor torque as the load; the output torque
    is ``tau_output = tau_motor + tau_f`` (Section 2.5.3).

    Args:
        omega: Output angular velocity, rad/s.
        tau_motor: Commanded motor torque, N m.
        c1: Constant friction torque, N m.
        c2: Load-dependent coefficient, dimensionless.
        omega_thr: Threshold of (2.21), rad/s.

    Returns:
        A float for scalar inputs, else an array of the broadcast shape.
    """
    _check_friction(c1, c2, omega_thr)
    w, tau = np.broadcast_arrays(np.asarray(omega, dtype=float),
                                 np.asarray(tau_motor, dtype=float))
    out = _friction_flat(np.ascontiguousarray(w).ravel(), np.ascontiguousarray(tau).ravel(),
                         float(c1), float(c2), float(omega_thr)).reshape(w.shape)
    return _as_output(out)


@njit
def actuator_output_into(tau_cmd: np.ndarray, omega: np.ndarray, c1: float, c2: float,
                         omega_thr: float, out: np.ndarray) -> None:
    """What joints with friction deliver for the commands ``tau_cmd`` (N m) at the speeds
    ``omega`` (rad/s), into ``out``: ``tau_cmd - (c1 + c2 |tau_cmd|) sat(omega)``, the
    friction of (2.20) in its dissipative form (the load term uses ``|tau|``, so that
    friction always opposes the motion and is odd in ``(tau, omega)``; it equals the
    printed (2.20) where ``tau >= 0``: for ``tau < 0`` the printed ``c2 tau sat`` has the
    other sign, even while the motor drives).  The plant side of the friction that the
    joint controller compensates.

    Raises:
        ValueError: NaN or inf in the commands or speeds.
    """
    if not (all_finite(tau_cmd) and all_finite(omega)):
        raise ValueError("actuator: joint torques or joint speeds contain NaN or inf")
    for k in range(tau_cmd.shape[0]):
        out[k] = tau_cmd[k] - friction_torque(omega[k], abs(tau_cmd[k]), c1, c2, omega_thr)


@njit
def actuator_output(tau_cmd: np.ndarray, omega: np.ndarray, c1: float, c2: float,
                    omega_thr: float) -> np.ndarray:
    """:func:`actuator_output_into` a new array."""
    out = np.empty(tau_cmd.shape[0])
    actuator_output_into(tau_cmd, omega, c1, c2, omega_thr, out)
    return out


# ---------------------------------------------------------------------------------------------
# The motor's torque-speed line
# ---------------------------------------------------------------------------------------------


@njit
def available_torque_into(tau: np.ndarray, qdot: np.ndarray, tau_max: np.ndarray,
                          w_max: np.ndarray, out: np.ndarray) -> None:
    """What the DC motors deliver for the commands ``tau`` (N m) at the joint speeds
    ``qdot`` (rad/s), into ``out``: the torque-speed line of a DC motor at its supply
    voltage.  Motoring (``tau`` and ``qdot`` of the same sign), the torque available falls
    linearly from the stall (peak) torque ``tau_max`` at rest to zero at the no-load speed
    ``w_max``: ``|tau| <= tau_max max(0, 1 - |qdot| / w_max)``; braking (opposite signs, or
    either zero) the full ``tau_max`` is available.  ``tau_max``, ``w_max`` (N m, rad/s, >
    0; ``inf``: no limit) per joint.

    Raises:
        ValueError: NaN or inf in the commands or speeds.
    """
    if not (all_finite(tau) and all_finite(qdot)):
        raise ValueError("motor: joint torques or joint speeds contain NaN or inf")
    for k in range(tau.shape[0]):
        limit = tau_max[k]
        if tau[k] * qdot[k] > 0.0:
            limit = tau_max[k] * max(0.0, 1.0 - abs(qdot[k]) / w_max[k])
        out[k] = min(max(tau[k], -limit), limit)


def available_torque(tau: np.ndarray | float, qdot: np.ndarray | float,
                     tau_max: np.ndarray | float, w_max: np.ndarray | float,
                     ) -> np.ndarray | float:
    """:func:`available_torque_into` for arrays or scalars (broadcast; N m, rad/s): the
    commands ``tau`` clipped to the motor's torque-speed line.

    Raises:
        ValueError: ``tau_max`` or ``w_max`` not positive, or NaN/inf commands or speeds.
    """
    t, w, tm, wm = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                         for a in (tau, qdot, tau_max, w_max)))
    if not (np.all(tm > 0) and np.all(wm > 0)):
        raise ValueError("motor: tau_max and w_max must be positive (inf: no limit)")
    flat = [np.ascontiguousarray(a).ravel() for a in (t, w, tm, wm)]
    out = np.empty(flat[0].shape[0])
    available_torque_into(*flat, out)
    return _as_output(out.reshape(t.shape))


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------


def gearbox_report(
    ratio_desired: float = GEAR_RATIO,
    bounds: GearTeethBounds | None = None,
    params: GearboxParams = PANTHER_GEARBOX,
) -> dict[str, Any]:
    """Gearbox summary for ``panther design gearbox`` (JSON-serializable).

    Contains the gear ratio (2.6) from Table 2.2's radii and from the teeth, ``J_in`` (2.12)
    and ``J_out`` per module against Table 2.2 with relative errors, and the integer program
    (2.8) solved by SCIP against brute-force enumeration (teeth, ratio, error, wall times).

    Raises:
        ValueError: for a ratio outside :meth:`GearTeethBounds.ratio_range` (the integer
            program would return the nearest end of the range).
    """
    bounds = thesis_bounds() if bounds is None else bounds
    lo, hi = bounds.ratio_range()
    if not lo <= _check_ratio(ratio_desired) <= hi:
        raise ValueError(f"desired gear ratio {ratio_desired:g} is outside the range the "
                         f"teeth bounds can make, {lo:.4g} to {hi:.4g} (2.6)")
    n_s, n_p1, n_p2, n_r = params.teeth()
    inertia: dict[str, dict[str, float]] = {}
    for key in MODULES:
        j_out = output_inertia(params, key)
        table = params.J_out_table[key]
        inertia[key] = {
            "J_s": params.J_s[key],
            "J_c": params.J_c[key],
            "J_in": input_inertia(params, key),
            "J_out": j_out,
            "J_out_table": table,
            "rel_error": (j_out - table) / table,
        }
    ip = design_gear_teeth(ratio_desired, bounds)
    enum = enumerate_gear_teeth(ratio_desired, bounds)
    return {
        "ratio_desired": float(ratio_desired),
        "gear_ratio_nlp": GEAR_RATIO,
        "gear_ratio_from_radii": params.gear_ratio,
        "teeth_from_radii": {"sun": n_s, "planet1": n_p1, "planet2": n_p2, "ring": n_r},
        "gear_ratio_from_teeth": gear_ratio_from_teeth(n_s, n_p1, n_p2),
        "module_m": params.module,
        "inertia": inertia,
        "bounds": bounds.to_dict(),
        "integer_program": ip.to_dict(),
        "enumeration": enum.to_dict(),
        "same_optimum_error": abs(ip.error - enum.error) <= 1e-9,
        "enumeration_over_ip_time": enum.solve_time_s / ip.solve_time_s,
    }
