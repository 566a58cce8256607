"""``TeleopCommand``: velocity commands for the GaitScheduler from a person, through
Meshcat: a gamepad (left stick: planar velocity, right stick: yaw rate), keyboard keys
(W/S, A/D, Q/E step the command; Space stops) or the sliders in Meshcat's control panel.

The numerical core is :func:`gamepad_target` and :func:`rate_limit` (numpy in, numpy out);
the LeafSystem polls Meshcat at ``rate`` and keeps the rate-limited command in its
discrete state, so that the output is a pure function of the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from panther_drake.reference import gait_reference

#: ``(slider name, key that raises it, key that lowers it, command index)``.
CONTROLS: tuple[tuple[str, str, str, int], ...] = (
    ("forward v_x (m/s)", "KeyW", "KeyS", 0),
    ("left v_y (m/s)", "KeyA", "KeyD", 1),
    ("turn yaw rate (rad/s)", "KeyQ", "KeyE", 2),
)
STOP_BUTTON = "stop (Space)"


@dataclass(frozen=True)
class TeleopConfig:
    """Limits and steps of the teleoperated command (chosen: the walking-trot speeds of
    the scenarios, Section 3.5.2's 0.5 m/s forward).

    Attributes:
        max_command: largest ``[v_x (m/s), v_y (m/s), yaw rate (rad/s)]`` magnitudes.
        key_step: change per key press, same units.
        acceleration: the output follows the target at most this fast
            (``[m/s^2, m/s^2, rad/s^2]``).
        deadzone: gamepad stick values below this magnitude read as zero.
        rate: how often Meshcat is polled (Hz).
    """

    max_command: tuple[float, float, float] = (0.5, 0.3, 1.0)
    key_step: tuple[float, float, float] = (0.1, 0.1, 0.25)
    acceleration: tuple[float, float, float] = (0.5, 0.5, 1.0)
    deadzone: float = 0.1
    rate: float = 50.0

    def validate(self) -> TeleopConfig:
        for name in ("max_command", "key_step", "acceleration"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"TeleopConfig.{name} must be 3 positive numbers, got "
                                 f"{getattr(self, name)}")
        if not 0 <= self.deadzone < 1 or not self.rate > 0:
            raise ValueError("TeleopConfig: deadzone must be in [0, 1) and rate positive")
        return self


def gamepad_target(axes: np.ndarray, max_command: np.ndarray, deadzone: float) -> np.ndarray:
    """The command a gamepad asks for: standard mapping (axes 0, 1 left stick x (right +),
    y (down +); axes 2, 3 right stick), so forward is ``-axes[1]``, left ``-axes[0]`` and a
    left turn ``-axes[2]``; sticks inside ``deadzone`` read zero, the rest is rescaled to
    reach ``max_command`` at full deflection."""
    a = np.zeros(4)
    given = np.asarray(axes, dtype=float)[:4]
    a[:len(given)] = np.nan_to_num(given)
    raw = -np.array([a[1], a[0], a[2]])
    mag = np.abs(raw)
    scaled = np.where(mag > deadzone, np.sign(raw) * (mag - deadzone) / (1.0 - deadzone), 0.0)
    return np.clip(scaled, -1.0, 1.0) * np.asarray(max_command, dtype=float)


def rate_limit(current: np.ndarray, target: np.ndarray, max_rate: np.ndarray,
               dt: float) -> np.ndarray:
    """``current`` moved toward ``target`` by at most ``max_rate * dt`` per entry."""
    step = np.asarray(max_rate, dtype=float) * dt
    return current + np.clip(np.asarray(target, dtype=float) - current, -step, step)


class TeleopCommand(LeafSystem):
    """The GaitScheduler's ``command`` (7) ``[v_x, v_y, yaw_rate, height, 0, 0, 0]`` from
    Meshcat.

    Every ``1 / rate`` s the target is read: the gamepad's sticks while a gamepad is
    connected, otherwise the sliders; each key press (Meshcat buttons with key codes)
    steps a slider, Space sets all to zero.  The output follows the target within
    ``acceleration``.  Output port ``command``; no inputs.
    """

    def __init__(self, meshcat: Meshcat, height: float,
                 config: TeleopConfig | None = None) -> None:
        super().__init__()
        self._meshcat = meshcat
        self._config = (config or TeleopConfig()).validate()
        self._height = float(height)
        self._max = np.asarray(self._config.max_command, dtype=float)
        self._clicks: dict[str, int] = {}
        for name, up, down, i in CONTROLS:
            m = self._max[i]
            meshcat.AddSlider(name, min=-m, max=m, step=0.01, value=0.0)
            for label, key in ((f"{name} + ({key_label(up)})", up),
                               (f"{name} - ({key_label(down)})", down)):
                meshcat.AddButton(label, key)
                self._clicks[label] = 0
        meshcat.AddButton(STOP_BUTTON, "Space")
        self._clicks[STOP_BUTTON] = 0
        self._state = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / self._config.rate, 0.0, self._update)
        self.DeclareVectorOutputPort("command", gait_reference.COMMAND_SIZE, self._calc,
                                     {self.xd_ticket()})

    def _new_clicks(self, label: str) -> int:
        total = self._meshcat.GetButtonClicks(label)
        new = total - self._clicks[label]
        self._clicks[label] = total
        return max(new, 0)

    def target(self) -> np.ndarray:
        """Reads Meshcat (key presses move the sliders) and returns the target command
        ``[v_x, v_y, yaw_rate]``."""
        cfg = self._config
        if self._new_clicks(STOP_BUTTON):
            for name, *_ in CONTROLS:
                self._meshcat.SetSliderValue(name, 0.0)
        for name, up, down, i in CONTROLS:
            steps = (self._new_clicks(f"{name} + ({key_label(up)})")
                     - self._new_clicks(f"{name} - ({key_label(down)})"))
            if steps:
                value = self._meshcat.GetSliderValue(name) + steps * cfg.key_step[i]
                self._meshcat.SetSliderValue(name, float(np.clip(value, -self._max[i],
                                                                 self._max[i])))
        gamepad = self._meshcat.GetGamepad()
        if gamepad.index is not None:
            return gamepad_target(np.asarray(gamepad.axes), self._max, cfg.deadzone)
        return np.array([self._meshcat.GetSliderValue(name) for name, *_ in CONTROLS])

    def _update(self, context: Context, state: DiscreteValues) -> None:
        current = context.get_discrete_state(self._state).get_value()
        new = rate_limit(current, self.target(), np.asarray(self._config.acceleration),
                         1.0 / self._config.rate)
        state.get_mutable_vector(self._state).SetFromVector(new)

    def _calc(self, context: Context, output: BasicVector) -> None:
        v = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(np.r_[v, self._height, 0.0, 0.0, 0.0])


def key_label(code: str) -> str:
    """``"KeyW"`` -> ``"W"``."""
    return code[3:] if code.startswith("Key") else code
