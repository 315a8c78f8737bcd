"""A batch scenario: a mission with its robot, motors and gearhead changed, an ambient, a
strategy and a bound, and what a batch returns for it.

A :class:`Scenario` mirrors :func:`linewalk.running.sim.simulator.simulate`'s inputs (mission,
strategy, ambient, step) and adds the design overrides a sweep varies: fields of the robot
preset (``{"mass_kg": 45.0, "battery": {"capacity_ah": 12.0}}``), of either motor and of the
gearhead (``{"ratio": 15.0}``), each merged into the mission's record and validated as a
preset file is (an unknown key or a value out of range is a :class:`ParameterError` naming
the field). ``bound_k`` is the paper strategy's front–rear threshold ΔT_max (its release
keeps the mission's gap below it) and the optimal strategy's bound. On a loaded wire
(``line_model = "loaded"``) the wire bends under the scenario's robot: a changed mass or
wheelbase rebuilds the line's table.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from linewalk.core.line.loaded.section import LoadedSection
from linewalk.core.line.section import LineSection
from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.mission import run_ambient_c, run_step_s
from linewalk.core.params.records import GearheadParams, MotorParams, RobotParams

__all__ = ["BatchResult", "Scenario", "scenario_mission"]


@dataclass(frozen=True)
class Scenario:
    """One run of a batch (see the module docstring). None keeps the mission's value."""

    mission: Mission
    strategy: str | None = None
    ambient_c: float | None = None
    step_s: float | None = None
    robot: dict[str, Any] = field(default_factory=dict)
    front_motor: dict[str, Any] = field(default_factory=dict)
    rear_motor: dict[str, Any] = field(default_factory=dict)
    gearhead: dict[str, Any] = field(default_factory=dict)
    bound_k: float | None = None
    name: str = ""

    @property
    def strategy_name(self) -> str:
        return self.strategy or self.mission.config.strategy

    @property
    def ambient_temperature_c(self) -> float:
        return run_ambient_c(
            self.mission.config, self.ambient_c, f"scenario {self.name!r} ambient_c"
        )

    @property
    def time_step_s(self) -> float:
        return run_step_s(self.mission.config, self.step_s, f"scenario {self.name!r} step_s")


@dataclass(frozen=True)
class BatchResult:
    """What a batch returns for one scenario.

    ``summary``: peak winding and housing temperatures [°C], largest and final |ΔT| [K],
    energy to the battery [Wh], thermal-stop count and time [s], mission time [s], how the
    run ended, and ``events`` (each with its ``step``, ``kind``, ``time_s``, ``position_m``,
    ``span`` and ``detail``). ``spans``: one row per span (energy terms [Wh], energy to the
    battery [Wh], peak temperatures [°C], time in the span [s], thermal stops). ``engine``
    says which engine ran it (``"kernel"`` or ``"reference"``), ``reference_reason`` why the
    reference simulator did, ``error`` why the scenario failed (then summary and spans are
    empty: a failed scenario is a result, not a dead batch)."""

    index: int
    name: str
    engine: str
    summary: dict[str, Any]
    spans: list[dict[str, Any]]
    reference_reason: str = ""
    error: str = ""
    signals: dict[str, Any] | None = None  # the full traces, only on request

    @property
    def ok(self) -> bool:
        return not self.error


def _merged(record: Any, overrides: dict[str, Any], cls: type, what: str) -> Any:
    if not overrides:
        return record
    data = record.model_dump()
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return build(cls, data, f"scenario's {what}")


def _ridden_line(line: LineSection, robot: RobotParams) -> LineSection:
    """The mission's line for the scenario's robot: a loaded wire bends under the robot's own
    weight on its own wheelbase, so a design that changes them rebuilds its table (cached for
    the same spans, robot and wire); the ledger's catenary is the same for every robot."""
    if not isinstance(line, LoadedSection):
        return line
    table = line.loaded
    if (table.robot_mass_kg, table.wheelbase_m) == (robot.mass_kg, robot.wheelbase_m):
        return line
    try:
        return LoadedSection.build(line.unloaded, robot.mass_kg, robot.wheelbase_m, table.wire)
    except ValueError as error:
        raise ParameterError(f"scenario's robot on the loaded wire: {error}") from error


def scenario_mission(s: Scenario) -> Mission:
    """The scenario's mission: its records with the overrides merged and validated."""
    m = s.mission
    config = m.config
    if s.bound_k is not None:
        if not s.bound_k > 0.0:
            raise ParameterError(f"bound_k = {s.bound_k} K; expected a positive bound")
        gap = (
            config.paper.temperature_difference_limit_k
            - config.paper.temperature_difference_release_k
        )
        data = config.model_dump()
        data["paper"]["temperature_difference_limit_k"] = s.bound_k
        data["paper"]["temperature_difference_release_k"] = max(s.bound_k - gap, 0.0)
        data["optimal"]["temperature_difference_bound_k"] = s.bound_k
        config = build(type(config), data, "scenario's bound")
    robot = _merged(m.robot, s.robot, RobotParams, "robot")
    return dataclasses.replace(
        m,
        config=config,
        line=_ridden_line(m.line, robot),
        robot=robot,
        front_motor=_merged(m.front_motor, s.front_motor, MotorParams, "front motor"),
        rear_motor=_merged(m.rear_motor, s.rear_motor, MotorParams, "rear motor"),
        gearhead=_merged(m.gearhead, s.gearhead, GearheadParams, "gearhead"),
    )
