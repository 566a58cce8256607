"""The named scenarios of ``panther sim NAME`` and how each one runs."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from panther_drake.sim.scenario import (
    PantherScenario,
    PlanarScenario,
    ScenarioError,
    load_scenario,
)


@dataclass(frozen=True)
class ScenarioEntry:
    """A named scenario: its default data and the function that runs it."""

    description: str
    defaults: Callable[[], object]
    run: Callable[..., tuple[dict, object]]


def _run_panther(scenario, meshcat, record, realtime_rate):
    from panther_drake.sim.run import simulate_panther

    return simulate_panther(scenario, meshcat=meshcat, record=record,
                            realtime_rate=realtime_rate)


def _run_locomotion(scenario, meshcat, record, realtime_rate):
    from panther_drake.sim.run import simulate_locomotion

    return simulate_locomotion(scenario, meshcat=meshcat, record=record,
                               realtime_rate=realtime_rate)


def _trot_walk(name: str = "trot-walk", velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)
               ) -> object:
    """Walking trot of Fig. 3.11 / Section 3.5.2 (Table B.2 timing: 0.3 s stance, 0.15 s
    swing; Table B.2 Exp. TrotWalk weights, f_MPC 250 Hz) at ``velocity`` (heading frame,
    m/s, m/s, rad/s), reached by a 0.5 m/s^2 ramp (chosen) from t = 1 s.

    The joint controller's friction compensation uses the load term ``c2 |tau|``
    (``friction_load_abs``), the form of the plant's friction model: the printed
    ``c2 tau`` of (2.20) under-compensates a braking joint by ``2 c2 |tau|``, and in
    sideways walking, where the stance ABAD joints are back-driven, that left a steady
    0.13 rad roll (measured; 0.03 rad with the matching form).
    """
    from panther_drake.control.joint import JointControllerConfig
    from panther_drake.sim.control_stack import ControlStackConfig
    from panther_drake.sim.panther_control import LocomotionScenario, VelocityCommandConfig

    return LocomotionScenario(
        name=name, duration=10.0, gait="trot-walk",
        command=VelocityCommandConfig(velocity=list(velocity), start_time=1.0,
                                      acceleration=0.5),
        stack=ControlStackConfig(joint=JointControllerConfig(friction_load_abs=True)))


def _run_planar(scenario, meshcat, record, realtime_rate):
    from panther_drake.sim.run import simulate_planar

    return simulate_planar(scenario, meshcat=meshcat, record=record,
                           realtime_rate=realtime_rate)


SCENARIOS: dict[str, ScenarioEntry] = {
    "stand": ScenarioEntry(
        "Panther drops from 5 cm in a crouch, stands up to its nominal height and holds it",
        PantherScenario, _run_panther),
    "r1-stand": ScenarioEntry(
        "R1 (one leg on a boom) drops in a crouch and stands to a 0.20 m hip height",
        lambda: PlanarScenario(name="r1-stand", robot="r1"), _run_planar),
    "r2-stand": ScenarioEntry(
        "R2 (two legs, torso pitch, on a boom) drops in a crouch and stands",
        lambda: PlanarScenario(name="r2-stand", robot="r2"), _run_planar),
    "trot-walk": ScenarioEntry(
        "Panther trots (walking trot, Table B.2) at 0.5 m/s in x on the full control stack "
        "with the RF-MPC (Fig. 3.11)", _trot_walk, _run_locomotion),
    "trot-walk-sideways": ScenarioEntry(
        "Panther trots sideways at 0.3 m/s (walking trot, Table B.2) with the RF-MPC",
        lambda: _trot_walk("trot-walk-sideways", (0.0, 0.3, 0.0)), _run_locomotion),
}


def run_scenario(name: str, config: str | Path | None = None, duration: float | None = None,
                 record: str | Path | None = None, meshcat=None,
                 realtime_rate: float = 0.0) -> dict:
    """Loads scenario ``name`` (with YAML overrides from ``config``), runs it, returns metrics.

    Args:
        meshcat: a live Meshcat to draw in (a recording makes its own when None).
        realtime_rate: 0 runs as fast as possible; 1 paces the run to the wall clock.

    Raises:
        ScenarioError: unknown name, bad config file or bad values.
    """
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    entry = SCENARIOS[name]
    scenario = load_scenario(type(entry.defaults()), config, defaults=entry.defaults())
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration).validate()
    metrics, _ = entry.run(scenario, meshcat=meshcat, record=record,
                           realtime_rate=realtime_rate)
    return metrics
