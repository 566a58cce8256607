"""The gait finite state machine of Section 3.4.1 (Fig. 3.8): per-leg phases, guards, resets.

Every leg ``i`` (FL, FR, HL, HR) is in one of two modes, stance (1) or swing (0), with a
dwell time ``t_bar_i`` (s) spent in the current mode.  The phase variable is the percentile
completion of the mode, ``s_i = t_bar_i / T_j`` with ``j in {st, sw}``; the guard set of a
mode is ``G = {t_bar = T_j}`` and the reset map ``Delta_j(t_bar) = 0`` starts the next mode
(Section 3.4.1).  A gait is any set of per-leg stance/swing times and offsets; the period
of leg ``i`` is ``T_i = T_st,i + T_sw,i``.

Event-based mode (Section 3.4.1, last paragraph; used by the bound of Section 3.5.3): a
touchdown detected by the contact observer ends a swing early once its phase is past
``early_touchdown_phase``; a swing whose time is up without a detection is extended until
one arrives or its phase reaches ``late_touchdown_phase``.

Phase locking (chosen; ``phase_lock`` > 0): without it, the event-based swings let each
leg's period drift (a pair that lands 4 ms early every cycle walks half a period in 30
cycles), so the pairs of a bound slide into each other (measured at 1 m/s: with the
generic reference the hind pair landed during the front pair's stance after 2.3 s; with
the bounding reference the hind-after-front touchdown lag shrank from 0.12 s to 4 ms in
4 s, a pronk; phase-locked it stays at 0.126-0.128 s).  The gait clock (time since the
gait started) gives every leg its nominal cycle position ``c_i = (clock + offset_i) mod
T_i``; when a leg lifts off ``e`` seconds late against the clock (``e < 0``: early), its
swing is stretched by ``-phase_lock * e`` (clipped to ``+-max_swing_stretch T_sw``), so
its next touchdown is aimed at the nominal time again.  The stance keeps ``T_st``.

Everything here is a pure function of numpy arrays: :class:`FsmState` is the value the
:class:`~panther_drake.systems.gait.GaitScheduler` keeps in its discrete state.  The
float fast paths at the end (:func:`step_floats`, :func:`timeline_floats`,
:func:`gait_state_floats`) do the same arithmetic per leg on Python floats for the 1 kHz
update; the numpy functions are their reference (tests/test_gait_fsm.py).
"""


import math
from dataclasses import dataclass, field

import numpy as np

#: Mode values of a leg.
SWING = 0.0
STANCE = 1.0
_EPS = 1e-9  # s: tolerance of the guard t_bar = T_j against float round-off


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

    Pairs half a period (0.16 s) apart: every 0.16 s a pair's 0.12 s stance is followed
    by a 40 ms aerial phase, the "40 ms free fall" of Fig. 3.12 (a).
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
    """The bound with T_sw = 0.16 s of Table B.1, Sim. Bound (stance 0.1 s, Table B.1 and
    B.2), event-based and phase-locked to the gait clock (``phase_lock`` 1, chosen: see
    the module docstring); the ``bound`` scenario's gait (see
    :func:`panther_drake.sim.scenarios._bound`)."""
    g = bound(t_stance=0.1, t_swing=0.16)
    g.name = "bound-short-swing"
    g.phase_lock = 1.0
    return g


def custom(t_stance: list[float], t_swing: list[float], offset: list[float],
           name: str = "custom", event_based: bool = False) -> "GaitParams":
    """Any gait given as per-leg stance/swing times and offsets (s)."""
    return GaitParams(name=name, t_stance=list(t_stance), t_swing=list(t_swing),
                      offset=list(offset), event_based=event_based)


GAITS = {"stand": stand, "trot-walk": trot_walk, "trot-run": trot_run, "bound": bound,
         "bound-short-swing": bound_short_swing}


@dataclass(frozen=True)
class FsmState:
    """State of the FSM: ``mode`` (4, 1 stance / 0 swing), ``dwell`` ``t_bar`` (4, s) and
    ``stretch`` (4, s), the phase-lock correction of the current mode's duration (the mode
    lasts ``T_j + stretch``; zero unless :attr:`GaitParams.phase_lock` is set)."""

    mode: np.ndarray
    dwell: np.ndarray
    stretch: np.ndarray = field(default_factory=lambda: np.zeros(4))

    #: Length of :meth:`to_vector`.
    SIZE = 12

    def to_vector(self) -> np.ndarray:
        return np.concatenate([self.mode, self.dwell, self.stretch])

    @staticmethod
    def from_vector(x: np.ndarray) -> "FsmState":
        """From 12 numbers (mode, dwell, stretch) or 8 (mode, dwell; no stretch)."""
        x = np.asarray(x, dtype=float)
        if x.shape not in ((8,), (12,)) or not np.isfinite(x).all():
            raise ValueError(f"FSM state must be 12 (or 8) finite numbers, got {x}")
        stretch = x[8:12].copy() if x.size == 12 else np.zeros(4)
        return FsmState(x[:4].copy(), x[4:8].copy(), stretch)


def standing_state() -> "FsmState":
    """All legs in stance, dwell 0."""
    return FsmState(np.ones(4), np.zeros(4))


def initial_state(gait: GaitParams) -> "FsmState":
    """The state at the gait's start from its offsets (see :class:`GaitParams`)."""
    if gait.is_stand:
        return standing_state()
    t_st = np.asarray(gait.t_stance, dtype=float)
    c = np.mod(np.asarray(gait.offset, dtype=float), gait.period)
    in_stance = c < t_st - _EPS
    mode = np.where(in_stance, STANCE, SWING)
    dwell = np.where(in_stance, c, c - t_st)
    return FsmState(mode, np.maximum(dwell, 0.0))


def mode_duration(gait: GaitParams, mode: np.ndarray,
                  stretch: np.ndarray | None = None) -> np.ndarray:
    """Duration ``T_j`` (s) of each leg's current mode: nominal, plus ``stretch`` (s, the
    phase-lock correction of :class:`FsmState`) when given."""
    T = np.where(np.asarray(mode) > 0.5, gait.t_stance, gait.t_swing).astype(float)
    return T if stretch is None else T + np.asarray(stretch, dtype=float)


def phase(gait: GaitParams, state: FsmState) -> np.ndarray:
    """Phase variables ``s_i = t_bar_i / T_j`` (Section 3.4.1, ``T_j`` with the state's
    stretch); 0 for the stand.  In the event-based mode a late swing has ``s > 1``."""
    T = mode_duration(gait, state.mode, state.stretch)
    return np.where(T > 0.0, state.dwell / np.where(T > 0.0, T, 1.0), 0.0)


def clock_error(gait: GaitParams, clock: float, at_cycle: np.ndarray) -> np.ndarray:
    """Per leg, how late (s, > 0; early < 0) the gait clock says ``clock`` is against the
    cycle positions ``at_cycle`` (4, s): ``(clock + offset - at_cycle)`` wrapped into
    ``[-T/2, T/2)``."""
    T = gait.period
    d = np.mod(clock + np.asarray(gait.offset, dtype=float) - at_cycle, T)
    return np.where(d >= 0.5 * T, d - T, d)


def step(gait: GaitParams, state: FsmState, dt: float,
         touchdown: np.ndarray | None = None, clock: float | None = None) -> "FsmState":
    """Advances the FSM by ``dt`` (s): dwell grows, guards fire, resets apply.

    Args:
        gait: the gait timing.
        state: the current state.
        dt: time step (s), > 0.
        touchdown: per-leg contact detections (4, truthy = contact) for the event-based
            mode; ignored when ``gait.event_based`` is false or ``None``.
        clock: the gait clock after this step (s since the gait started), for the phase
            lock (module docstring); ``None`` or ``gait.phase_lock == 0``: no correction.

    Returns:
        The next state.  Time-based guard: ``t_bar >= T_j`` switches the mode and resets
        ``t_bar`` to 0 (``Delta_j``).  Event-based swings: a detection with
        ``s >= early_touchdown_phase`` ends the swing; without one the swing continues
        past ``s = 1`` until ``s >= late_touchdown_phase``.  A leg entering swing gets the
        phase-lock stretch of its swing time; entering stance, none.
    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"FSM time step must be positive, got {dt}")
    if gait.is_stand:
        return FsmState(np.ones(4), state.dwell + dt, np.zeros(4))
    mode = state.mode.copy()
    dwell = state.dwell + dt
    T = mode_duration(gait, mode, state.stretch)
    stance = mode > 0.5
    done = dwell >= T - _EPS
    if gait.event_based and touchdown is not None:
        td = np.asarray(touchdown, dtype=float) > 0.5
        if td.shape != (4,):
            raise ValueError(f"touchdown must have 4 entries, got {td.shape}")
        s = dwell / np.where(T > 0.0, T, 1.0)
        early = td & (s >= gait.early_touchdown_phase)
        late_limit = s >= gait.late_touchdown_phase - _EPS
        done = np.where(stance, done, early | late_limit)
    switch = done
    stretch = np.where(switch, 0.0, state.stretch)
    if clock is not None and gait.phase_lock > 0.0:
        lift_off = switch & stance
        if np.any(lift_off):
            late = clock_error(gait, float(clock), np.asarray(gait.t_stance, dtype=float))
            bound_ = gait.max_swing_stretch * np.asarray(gait.t_swing, dtype=float)
            stretch = np.where(lift_off, np.clip(-gait.phase_lock * late, -bound_, bound_),
                               stretch)
    mode = np.where(switch, 1.0 - mode, mode)
    dwell = np.where(switch, 0.0, dwell)
    return FsmState(mode, dwell, stretch)


def cycle_position(gait: GaitParams, state: FsmState) -> np.ndarray:
    """Each leg's position (s) in its predicted cycle now, stance ``[0, T_st)`` and swing
    ``[T_st, T)``, placed so that the current mode ends when it is due (its stretch
    included); a late (extended) swing is put just before its touchdown."""
    t_st = np.asarray(gait.t_stance, dtype=float)
    period = gait.period
    remaining = mode_duration(gait, state.mode, state.stretch) - state.dwell
    stance = state.mode > 0.5
    c_stance = t_st - np.clip(remaining, _EPS, t_st)
    c_swing = period - np.clip(remaining, _EPS, period - t_st)
    return np.where(stance, c_stance, c_swing)


def timeline(gait: GaitParams, state: FsmState, dt_pred: float,
             horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Predicted contact flags and cycle positions over the MPC horizon, both
    ``(horizon, 4)``.

    Row ``k`` is at ``t + k dt_pred`` (the force ``u_k`` of the MPC acts over
    ``[t + k dt, t + (k+1) dt)``): the current mode runs to its end (stretch included), the
    following ones take the nominal times; a late (extended) swing is predicted to touch
    down at once.  The prediction may span several phases (Section 3.4.1).  Cycle
    positions (s) are those of :func:`cycle_position` advanced by ``k dt_pred`` (mod
    ``T``); in stance, ``position / T_st`` is the stance phase.  For the stand: all
    contact, positions 0.
    """
    if horizon < 1 or not (np.isfinite(dt_pred) and dt_pred > 0.0):
        raise ValueError(f"need horizon >= 1 and dt_pred > 0, got {horizon}, {dt_pred}")
    if gait.is_stand:
        return np.ones((horizon, 4)), np.zeros((horizon, 4))
    t_st = np.asarray(gait.t_stance, dtype=float)
    c0 = cycle_position(gait, state)
    k = np.arange(horizon)[:, None] * dt_pred
    c = np.mod(c0[None, :] + k + _EPS, gait.period[None, :])
    contact = (c < t_st[None, :]).astype(float)
    c = np.maximum(c - _EPS, 0.0)
    contact[0] = (state.mode > 0.5).astype(float)  # now: the current mode, whatever timing
    return contact, c


def contact_schedule(gait: GaitParams, state: FsmState, dt_pred: float,
                     horizon: int) -> np.ndarray:
    """Predicted contact flags over the MPC horizon, shape ``(horizon, 4)`` (the first
    output of :func:`timeline`)."""
    return timeline(gait, state, dt_pred, horizon)[0]


# ---------------------------------------------------------------------------------------
# Float fast paths (the GaitScheduler's 1 kHz update; ``panther bench sim``)
# ---------------------------------------------------------------------------------------
# The functions above are the reference: numpy on (4,) arrays, a few microseconds per
# call each.  Below, the same arithmetic per leg on Python floats (tests/test_gait_fsm.py
# checks them against :func:`step`, :func:`phase` and :func:`timeline`).


@dataclass(frozen=True)
class GaitConstants:
    """The numbers of a :class:`GaitParams` as tuples of floats, for the fast paths."""

    t_stance: tuple[float, ...]
    t_swing: tuple[float, ...]
    period: tuple[float, ...]
    offset: tuple[float, ...]
    is_stand: bool
    event_based: bool
    early_touchdown_phase: float
    late_touchdown_phase: float
    phase_lock: float
    max_swing_stretch: float

    @staticmethod
    def of(gait: GaitParams) -> "GaitConstants":
        gait.validate()
        t_st = tuple(float(t) for t in gait.t_stance)
        t_sw = tuple(float(t) for t in gait.t_swing)
        return GaitConstants(t_st, t_sw, tuple(float(p) for p in gait.period),
                             tuple(float(c) for c in gait.offset), gait.is_stand,
                             bool(gait.event_based), float(gait.early_touchdown_phase),
                             float(gait.late_touchdown_phase), float(gait.phase_lock),
                             float(gait.max_swing_stretch))


def step_floats(g: GaitConstants, mode: list[float], dwell: list[float],
                stretch: list[float], dt: float, touchdown: list[float] | None = None,
                clock: float | None = None) -> tuple[list[float], list[float], list[float]]:
    """:func:`step` on per-leg lists of floats: returns the next ``(mode, dwell,
    stretch)``.  Guard ``t_bar >= T_j`` (``T_j`` with the stretch), reset ``t_bar = 0``;
    event-based swings end on a detection past ``early_touchdown_phase`` or at
    ``late_touchdown_phase``; a lift-off gets the phase-lock stretch (module docstring)."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"FSM time step must be positive, got {dt}")
    if g.is_stand:
        return [1.0] * 4, [d + dt for d in dwell], [0.0] * 4
    events = g.event_based and touchdown is not None
    if events and len(touchdown) != 4:
        raise ValueError(f"touchdown must have 4 entries, got {len(touchdown)}")
    lock = clock is not None and g.phase_lock > 0.0
    new_mode, new_dwell, new_stretch = [], [], []
    for i in range(4):
        m, d = mode[i], dwell[i] + dt
        stance = m > 0.5
        T = (g.t_stance[i] if stance else g.t_swing[i]) + stretch[i]
        done = d >= T - _EPS
        if events and not stance:
            s = d / (T if T > 0.0 else 1.0)
            done = (touchdown[i] > 0.5 and s >= g.early_touchdown_phase) or \
                s >= g.late_touchdown_phase - _EPS
        if done:
            st = 0.0
            if lock and stance:  # lift-off: stretch the swing towards the gait clock
                period = g.period[i]
                c = (clock + g.offset[i] - g.t_stance[i]) % period
                late = c - period if c >= 0.5 * period else c
                bound_ = g.max_swing_stretch * g.t_swing[i]
                st = min(max(-g.phase_lock * late, -bound_), bound_)
            new_mode.append(1.0 - m)
            new_dwell.append(0.0)
            new_stretch.append(st)
        else:
            new_mode.append(m)
            new_dwell.append(d)
            new_stretch.append(stretch[i])
    return new_mode, new_dwell, new_stretch


def timeline_floats(g: GaitConstants, mode: list[float], dwell: list[float],
                    stretch: list[float], dt_pred: float,
                    horizon: int) -> tuple[list[float], list[float]]:
    """:func:`timeline` on floats: the contact flags and cycle positions, each a flat
    row-major ``(horizon, 4)`` list (row ``k`` at ``t + k dt_pred``)."""
    if g.is_stand:
        return [1.0] * (4 * horizon), [0.0] * (4 * horizon)
    c0 = []
    for i in range(4):  # cycle_position
        t_st, period = g.t_stance[i], g.period[i]
        stance = mode[i] > 0.5
        remaining = (t_st if stance else g.t_swing[i]) + stretch[i] - dwell[i]
        if stance:
            c0.append(t_st - min(max(remaining, _EPS), t_st))
        else:
            c0.append(period - min(max(remaining, _EPS), period - t_st))
    contact = [1.0 if m > 0.5 else 0.0 for m in mode]
    cycle = []
    for k in range(horizon):
        t = k * dt_pred
        for i in range(4):
            c = (c0[i] + t + _EPS) % g.period[i]
            if k > 0:
                contact.append(1.0 if c < g.t_stance[i] else 0.0)
            cycle.append(max(c - _EPS, 0.0))
    return contact, cycle


def gait_state_floats(g: GaitConstants, mode: list[float], dwell: list[float],
                      stretch: list[float], started: bool) -> list[float]:
    """``[mode (4), phase s (4), mode duration T_j (4)]``: :func:`phase` and
    :func:`mode_duration` (with the stretch) on floats; while standing (or not started)
    phase 0 and duration 1 s."""
    if not started or g.is_stand:
        return list(mode) + [0.0] * 4 + [1.0] * 4
    T = [(g.t_stance[i] if mode[i] > 0.5 else g.t_swing[i]) + stretch[i] for i in range(4)]
    s = [dwell[i] / T[i] if T[i] > 0.0 else 0.0 for i in range(4)]
    return list(mode) + s + T
