"""Gaits: the finite state machine of Section 3.4.1 (Fig. 3.8) and the time-based schedule
of the SRB simulations (Section 3.3.1).

**The FSM.**  Every leg ``i`` (FL, FR, HL, HR) is in one of two modes, stance (1) or swing
(0), with a dwell time ``t_bar_i`` (s) spent in the current mode.  The phase variable is the
percentile completion of the mode, ``s_i = t_bar_i / T_j`` with ``j in {st, sw}``; the guard
set of a mode is ``G = {t_bar = T_j}`` and the reset map ``Delta_j(t_bar) = 0`` starts the
next mode.  A gait is any set of per-leg stance/swing times and offsets (:class:`GaitParams`);
the period of leg ``i`` is ``T_i = T_st,i + T_sw,i``.

Event-based mode (Section 3.4.1, last paragraph; the bound of Section 3.5.3): a touchdown
detected by the contact observer ends a swing early once its phase is past
``early_touchdown_phase``; a swing whose time is up without a detection is extended until
one arrives or its phase reaches ``late_touchdown_phase``.

Phase locking (chosen; ``phase_lock`` > 0): with event-based swings each leg's period
drifts (a pair that lands a few ms early every cycle walks half a period in a few dozen
cycles), so the pairs of a bound slide into a pronk.  The gait clock (time since the gait
started) gives every leg its nominal cycle position ``c_i = (clock + offset_i) mod T_i``;
when a leg lifts off ``e`` seconds late against the clock (``e < 0``: early), its swing is
stretched by ``-phase_lock * e`` (clipped to ``+-max_swing_stretch T_sw``), so that its next
touchdown is aimed at the nominal time again.  The stance keeps ``T_st``.

The FSM state is a vector of 12, ``[mode (4), dwell (4), stretch (4)]`` (the stretch is the
phase-lock correction of the current mode's duration: the mode lasts ``T_j + stretch``); the
functions on it are compiled (:func:`fsm_step`, :func:`timeline`, :func:`phase`), so that
:class:`~panther_drake.systems.gait.GaitScheduler` runs them at 1 kHz.

**The time-based schedule** (:class:`GaitSchedule`) is a pure function of time, the gait
clock of the SRB-only simulations.
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from panther_drake.jit import njit

#: Mode values of a leg.
SWING = 0.0
STANCE = 1.0
FSM_STATE_SIZE = 12
_EPS = 1e-9  # s: tolerance of the guard t_bar = T_j against float round-off


class GaitTiming(NamedTuple):
    """The numbers of a :class:`GaitParams`, for the compiled FSM functions."""

    t_stance: np.ndarray
    t_swing: np.ndarray
    offset: np.ndarray
    is_stand: bool
    event_based: bool
    early_touchdown_phase: float
    late_touchdown_phase: float
    phase_lock: float
    max_swing_stretch: float


@dataclass
class GaitParams:
    """Timing of a gait, per leg in the order FL, FR, HL, HR (s).

    Attributes:
        name: label of the gait.
        t_stance: stance times ``T_st`` (4), > 0.
        t_swing: swing times ``T_sw`` (4), >= 0; all zero means the stand (all legs in
            stance forever).
        offset: where each leg starts in its cycle at the gait's start (s): a leg with
            offset ``c`` (taken modulo its period) starts in stance with dwell ``c`` if
            ``c < T_st`` and otherwise in swing with dwell ``c - T_st``.
        event_based: end swings on detected touchdowns (early and late touchdown).
        early_touchdown_phase: smallest swing phase at which a detected touchdown ends the
            swing (chosen 0.5: the foot is near the ground only in the second half of the
            swing trajectory, see :mod:`panther_drake.control.swing`).
        late_touchdown_phase: largest swing phase a swing is extended to when no touchdown
            is detected (chosen 1.5: the foot keeps moving down for half a swing time more,
            then the leg is put in stance anyway).
        phase_lock: gain (0..1) of the swing-time correction towards the gait clock (module
            docstring); 0 (default) lets the event-based legs drift freely.
        max_swing_stretch: bound of that correction as a fraction of ``T_sw`` (chosen 0.5).
    """

    name: str = "stand"
    t_stance: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0, 1.0])
    t_swing: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    event_based: bool = False
    early_touchdown_phase: float = 0.5  # chosen, see docstring
    late_touchdown_phase: float = 1.5  # chosen, see docstring
    phase_lock: float = 0.0  # chosen, see docstring
    max_swing_stretch: float = 0.5  # chosen, see docstring

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "GaitParams":
        for name in ("t_stance", "t_swing", "offset"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.isfinite(v).all():
                raise ValueError(f"GaitParams.{name} must be 4 finite numbers (s), got {v}")
        if np.any(np.asarray(self.t_stance) <= 0.0):
            raise ValueError(f"GaitParams.t_stance must be positive, got {self.t_stance}")
        if np.any(np.asarray(self.t_swing) < 0.0):
            raise ValueError(f"GaitParams.t_swing must be >= 0, got {self.t_swing}")
        if not 0.0 <= self.early_touchdown_phase <= 1.0 <= self.late_touchdown_phase:
            raise ValueError("GaitParams: need 0 <= early_touchdown_phase <= 1 <= "
                             "late_touchdown_phase")
        if not 0.0 <= self.phase_lock <= 1.0:
            raise ValueError(f"GaitParams.phase_lock must be in [0, 1], got {self.phase_lock}")
        if not 0.0 <= self.max_swing_stretch < 1.0:
            raise ValueError(f"GaitParams.max_swing_stretch must be in [0, 1), got "
                             f"{self.max_swing_stretch}")
        return self

    @property
    def is_stand(self) -> bool:
        """True when no leg ever swings."""
        return all(t == 0.0 for t in self.t_swing)

    @property
    def period(self) -> np.ndarray:
        """Per-leg period ``T = T_st + T_sw`` (s)."""
        return np.asarray(self.t_stance, dtype=float) + np.asarray(self.t_swing, dtype=float)

    def timing(self) -> "GaitTiming":
        """The gait's numbers for the compiled functions (validated)."""
        self.validate()
        return GaitTiming(np.asarray(self.t_stance, dtype=float),
                          np.asarray(self.t_swing, dtype=float),
                          np.asarray(self.offset, dtype=float), self.is_stand,
                          bool(self.event_based), float(self.early_touchdown_phase),
                          float(self.late_touchdown_phase), float(self.phase_lock),
                          float(self.max_swing_stretch))


def stand() -> "GaitParams":
    """All four legs in stance (pose and balance experiments, Section 3.5.1)."""
    return GaitParams(name="stand")


def trot_walk(t_stance: float = 0.3, t_swing: float = 0.15) -> "GaitParams":
    """Walking trot, T_st = 0.3 s, T_sw = 0.15 s (Table B.2, Exp. TrotWalk).

    Diagonal pairs FL-HR and FR-HL half a period apart: a four-leg support of
    ``(T_st - T_sw)/2`` between the swings of the pairs.
    """
    half = 0.5 * (t_stance + t_swing)
    return GaitParams(name="trot-walk", t_stance=[t_stance] * 4, t_swing=[t_swing] * 4,
                      offset=[0.0, half, half, 0.0])


def trot_run(t_stance: float = 0.12, t_swing: float = 0.2) -> "GaitParams":
    """Running trot, T_st = 0.12 s, T_sw = 0.2 s (Table B.2, Exp. TrotRun, first pair).

    Pairs half a period (0.16 s) apart: every 0.16 s a pair's 0.12 s stance is followed by
    a 40 ms aerial phase, the "40 ms free fall" of Fig. 3.12 (a).
    """
    half = 0.5 * (t_stance + t_swing)
    return GaitParams(name="trot-run", t_stance=[t_stance] * 4, t_swing=[t_swing] * 4,
                      offset=[0.0, half, half, 0.0])


def bound(t_stance: float = 0.1, t_swing: float = 0.2, event_based: bool = True) -> "GaitParams":
    """Bound, T_st = 0.1 s, T_sw = 0.2 s (Table B.2, Exp. Bound): front and hind pairs half
    a period apart; touchdowns from the contact observer by default (Section 3.5.3)."""
    half = 0.5 * (t_stance + t_swing)
    return GaitParams(name="bound", t_stance=[t_stance] * 4, t_swing=[t_swing] * 4,
                      offset=[0.0, 0.0, half, half], event_based=event_based)


def bound_short_swing() -> "GaitParams":
    """The bound with T_sw = 0.16 s of Table B.1, Sim. Bound (stance 0.1 s, Tables B.1 and
    B.2), event-based and phase-locked to the gait clock (``phase_lock`` 1, chosen: see the
    module docstring); the ``bound`` scenario's gait."""
    g = bound(t_stance=0.1, t_swing=0.16)
    g.name = "bound-short-swing"
    g.phase_lock = 1.0
    return g


GAITS = {"stand": stand, "trot-walk": trot_walk, "trot-run": trot_run, "bound": bound,
         "bound-short-swing": bound_short_swing}


# ---------------------------------------------------------------------------------------
# The FSM on its state vector [mode (4), dwell (4), stretch (4)]
# ---------------------------------------------------------------------------------------


def standing_state() -> np.ndarray:
    """All legs in stance, dwell 0, no stretch."""
    return np.r_[np.ones(4), np.zeros(8)]


@njit
def initial_state(timing: GaitTiming) -> np.ndarray:
    """The state at the gait's start from its offsets (see :class:`GaitParams`)."""
    x = np.zeros(FSM_STATE_SIZE)
    if timing.is_stand:
        x[0:4] = STANCE
        return x
    period = timing.t_stance + timing.t_swing
    for i in range(4):
        c = timing.offset[i] % period[i]
        if c < timing.t_stance[i] - _EPS:
            x[i], x[4 + i] = STANCE, c
        else:
            x[i], x[4 + i] = SWING, max(c - timing.t_stance[i], 0.0)
    return x


@njit
def mode_duration(timing: GaitTiming, state: np.ndarray) -> np.ndarray:
    """Duration ``T_j + stretch`` (s) of each leg's current mode."""
    T = np.where(state[0:4] > 0.5, timing.t_stance, timing.t_swing)
    return T + state[8:12]


@njit
def phase(timing: GaitTiming, state: np.ndarray) -> np.ndarray:
    """Phase variables ``s_i = t_bar_i / T_j`` (Section 3.4.1; ``T_j`` with the stretch); 0
    for the stand.  In the event-based mode a late swing has ``s > 1``."""
    s = np.zeros(4)
    if timing.is_stand:
        return s
    T = mode_duration(timing, state)
    for i in range(4):
        if T[i] > 0.0:
            s[i] = state[4 + i] / T[i]
    return s


@njit
def _clock_lateness(timing: GaitTiming, clock: float, i: int) -> float:
    """How late (s; early < 0) leg ``i`` lifts off against the gait clock: ``clock +
    offset - T_st`` wrapped into ``[-T/2, T/2)``."""
    period = timing.t_stance[i] + timing.t_swing[i]
    d = (clock + timing.offset[i] - timing.t_stance[i]) % period
    return d - period if d >= 0.5 * period else d


@njit
def fsm_step(timing: GaitTiming, state: np.ndarray, dt: float, touchdown: np.ndarray,
             use_touchdowns: bool, clock: float) -> np.ndarray:
    """Advances the FSM by ``dt`` (s): dwell grows, guards fire, resets apply.

    Time-based guard ``t_bar >= T_j`` (with the stretch): the mode switches and ``t_bar``
    resets to 0 (``Delta_j``).  Event-based swings (``timing.event_based`` and
    ``use_touchdowns``; without detections the FSM stays time-based): a detection in
    ``touchdown`` (4, 1/0) with ``s >= early_touchdown_phase`` ends the swing, and
    without one the swing continues past ``s = 1`` until ``s >= late_touchdown_phase``.
    A leg lifting off gets the phase-lock stretch of its swing from ``clock`` (the gait
    clock after this step, s; NaN: no phase lock); entering stance, none.  A leg with
    ``T_sw = 0`` stays in stance (its dwell resets every ``T_st``).
    """
    out = state.copy()
    if timing.is_stand:
        out[0:4] = STANCE
        out[4:8] += dt
        out[8:12] = 0.0
        return out
    lock = timing.phase_lock > 0.0 and not math.isnan(clock)
    for i in range(4):
        stance = state[i] > 0.5
        dwell = state[4 + i] + dt
        T = (timing.t_stance[i] if stance else timing.t_swing[i]) + state[8 + i]
        done = dwell >= T - _EPS
        if timing.event_based and use_touchdowns and not stance:
            s = dwell / (T if T > 0.0 else 1.0)
            done = ((touchdown[i] > 0.5 and s >= timing.early_touchdown_phase)
                    or s >= timing.late_touchdown_phase - _EPS)
        if done and stance and timing.t_swing[i] <= 0.0:
            out[4 + i] = 0.0  # a leg without a swing: the next stance starts at once
            out[8 + i] = 0.0
        elif done:
            stretch = 0.0
            if lock and stance:  # lift-off: aim the swing at the clock's touchdown
                bound_ = timing.max_swing_stretch * timing.t_swing[i]
                stretch = min(max(-timing.phase_lock * _clock_lateness(timing, clock, i),
                                  -bound_), bound_)
            out[i] = 1.0 - state[i]
            out[4 + i] = 0.0
            out[8 + i] = stretch
        else:
            out[4 + i] = dwell
    return out


@njit
def cycle_position(timing: GaitTiming, state: np.ndarray) -> np.ndarray:
    """Each leg's position (s) in its predicted cycle now, stance ``[0, T_st)`` and swing
    ``[T_st, T)``, placed so that the current mode ends when it is due (its stretch
    included); a late (extended) swing is put just before its touchdown."""
    out = np.empty(4)
    remaining = mode_duration(timing, state) - state[4:8]
    for i in range(4):
        t_st = timing.t_stance[i]
        period = t_st + timing.t_swing[i]
        if state[i] > 0.5:
            out[i] = t_st - min(max(remaining[i], _EPS), t_st)
        else:
            out[i] = period - min(max(remaining[i], _EPS), period - t_st)
    return out


@njit
def timeline(timing: GaitTiming, state: np.ndarray, dt_pred: float,
             horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Predicted contact flags and cycle positions over the MPC horizon, both
    ``(horizon, 4)``.

    Row ``k`` is at ``t + k dt_pred`` (the force ``u_k`` of the MPC acts over
    ``[t + k dt, t + (k+1) dt)``): the current mode runs to its end (stretch included), the
    following ones take the nominal times; a late (extended) swing is predicted to touch
    down at once.  The prediction may span several phases (Section 3.4.1).  Cycle
    positions (s) are those of :func:`cycle_position` advanced by ``k dt_pred`` (mod
    ``T``; within a swing stretched beyond ``T_sw`` they stop short of its end); in
    stance, ``position / T_st`` is the stance phase.  The stand: all contact, positions 0.
    """
    contact = np.ones((horizon, 4))
    cycle = np.zeros((horizon, 4))
    if timing.is_stand:
        return contact, cycle
    c0 = cycle_position(timing, state)
    left = mode_duration(timing, state) - state[4:8]  # of the current mode, stretch included
    for k in range(horizon):
        t = k * dt_pred
        for i in range(4):
            t_st = timing.t_stance[i]
            period = t_st + timing.t_swing[i]
            stance = state[i] > 0.5
            if t + _EPS < left[i]:  # still in the current mode
                contact[k, i] = 1.0 if stance else 0.0
                cycle[k, i] = min(c0[i] + t, (t_st if stance else period) - _EPS)
                continue
            # The following modes take the nominal times from the current mode's end
            # (now, for a late swing).
            start = t_st if stance else 0.0  # where the next mode starts in the cycle
            c = (start + t - max(left[i], _EPS) + _EPS) % period
            if k == 0:  # now: the current mode, whatever the timing says
                contact[k, i] = 1.0 if stance else 0.0
            else:
                contact[k, i] = 1.0 if c < t_st else 0.0
            cycle[k, i] = max(c - _EPS, 0.0)
    return contact, cycle


def check_state(state: np.ndarray) -> np.ndarray:
    """``state`` as a finite FSM state vector (12); ValueError otherwise."""
    x = np.asarray(state, dtype=float)
    if x.shape != (FSM_STATE_SIZE,) or not np.isfinite(x).all():
        raise ValueError(f"FSM state must be {FSM_STATE_SIZE} finite numbers [mode, dwell, "
                         f"stretch], got {x}")
    return x


def step(gait: GaitParams, state: np.ndarray, dt: float,
         touchdown: np.ndarray | None = None, clock: float | None = None) -> np.ndarray:
    """:func:`fsm_step` with its inputs checked (``touchdown`` None: no detections;
    ``clock`` None: no phase lock)."""
    x = check_state(state)
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"FSM time step must be positive, got {dt}")
    td = np.zeros(4) if touchdown is None else np.asarray(touchdown, dtype=float)
    if td.shape != (4,):
        raise ValueError(f"touchdown must have 4 entries, got {td.shape}")
    return fsm_step(gait.timing(), x, float(dt), td, touchdown is not None,
                    math.nan if clock is None else clock)


def predict(gait: GaitParams, state: np.ndarray, dt_pred: float,
            horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`timeline` with its inputs checked."""
    x = check_state(state)
    if int(horizon) != horizon or horizon < 1 or not (np.isfinite(dt_pred) and dt_pred > 0.0):
        raise ValueError(f"need horizon >= 1 and dt_pred > 0, got {horizon}, {dt_pred}")
    return timeline(gait.timing(), x, float(dt_pred), int(horizon))


# ---------------------------------------------------------------------------------------
# The time-based schedule of the SRB simulations
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GaitSchedule:
    """A periodic gait as a function of time (Section 3.3.1: "the gait pattern ... is
    executed using a time-based schedule"); times in s, offsets as fractions of the period.

    Each leg (FL, FR, HL, HR) repeats a stance of ``t_stance`` followed by a swing of
    ``t_swing``; leg ``i`` starts its stance at ``t_start + offset_i * period`` (mod the
    period).  Before ``t_start`` every leg stands.

    Attributes:
        t_stance: stance duration T_st (s); ``inf`` for a permanent stance.
        t_swing: swing duration T_sw (s).
        offsets: phase offsets (fraction of the period) of FL, FR, HL, HR.
        t_start: all legs stand before this time (s).
        name: label.
    """

    t_stance: float
    t_swing: float
    offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)
    t_start: float = 0.0
    name: str = "gait"

    def __post_init__(self) -> None:
        if not self.t_stance > 0 or not self.t_swing >= 0:
            raise ValueError(f"gait: need t_stance > 0 and t_swing >= 0 (s), got "
                             f"{self.t_stance}, {self.t_swing}")
        if len(self.offsets) != 4:
            raise ValueError("gait: four phase offsets (FL, FR, HL, HR) are required")

    @classmethod
    def stand(cls) -> "GaitSchedule":
        return cls(t_stance=math.inf, t_swing=0.0, offsets=(0, 0, 0, 0), name="stand")

    @classmethod
    def trot(cls, t_stance: float = 0.3, t_swing: float = 0.15, t_start: float = 0.0
             ) -> "GaitSchedule":
        """Trot: diagonal pairs FL+HR and FR+HL half a period apart.  Defaults: Table B.1,
        Sim. TrotWalk (T_st 0.3 s, T_sw 0.15 s)."""
        return cls(t_stance, t_swing, (0.0, 0.5, 0.5, 0.0), t_start, "trot")

    @classmethod
    def bound(cls, t_stance: float = 0.1, t_swing: float = 0.16, t_start: float = 0.0
              ) -> "GaitSchedule":
        """Bound: front pair, then hind pair half a period later.  Defaults: Table B.1,
        Sim. Bound (T_st 0.1 s, T_sw 0.16 s): two 0.03 s aerial phases."""
        return cls(t_stance, t_swing, (0.0, 0.0, 0.5, 0.5), t_start, "bound")

    @property
    def period(self) -> float:
        return self.t_stance + self.t_swing

    def _phase_time(self, t: float, leg: int) -> float:
        """Time since the start of leg's current cycle (s), in [0, period)."""
        s = t - self.t_start - self.offsets[leg] * self.period
        return s - math.floor(s / self.period) * self.period

    def leg_in_stance(self, t: float, leg: int) -> bool:
        if math.isinf(self.t_stance) or t < self.t_start:
            return True
        return self._phase_time(t, leg) < self.t_stance - 1e-12

    def contact(self, t: float) -> np.ndarray:
        """Contact flags (4,) bool at time ``t`` (True = stance)."""
        return np.array([self.leg_in_stance(t, i) for i in range(4)])

    def contact_horizon(self, t: float, horizon: int, dt: float) -> np.ndarray:
        """Contact flags (N, 4) of the MPC steps starting at ``t + k dt``."""
        return np.array([self.contact(t + k * dt) for k in range(horizon)])

    def stance_start(self, t: float, leg: int) -> float:
        """Start time of the stance containing ``t`` (``-inf`` for the initial stand or a
        permanent stance); only meaningful while in stance."""
        if math.isinf(self.t_stance) or t < self.t_start:
            return -math.inf
        start = t - self._phase_time(t, leg)
        if start < self.t_start:  # the first cycle of a leg with an offset
            return -math.inf
        return start
