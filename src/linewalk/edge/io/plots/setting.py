"""What a figure states about its run: the weather and the wire it ran in (for the title) and the
temperature limits its axes are judged against — all read from the mission and its robot, never
written here as numbers."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from linewalk.core.mission import Mission


@dataclass(frozen=True)
class TemperatureLimits:
    """The limits a planner checks temperatures against [°C]."""

    winding_limit_front_c: float
    """the front motor's rated winding temperature (its datasheet's T_max)"""
    winding_limit_rear_c: float
    winding_stop_c: float
    """the supervisor stops to cool at this winding temperature (the mission's ``[safety]``)"""
    flange_limit_c: float
    """the encoder's limit on the flange (the robot's ``encoder_max_temperature_c``)"""
    flange_stop_c: float
    """the supervisor stops to cool at this flange temperature (the mission's ``[safety]``)"""

    @classmethod
    def of(cls, mission: Mission) -> TemperatureLimits:
        safety = mission.config.safety
        return cls(
            winding_limit_front_c=mission.front_motor.max_winding_temperature_c,
            winding_limit_rear_c=mission.rear_motor.max_winding_temperature_c,
            winding_stop_c=safety.winding_stop_c,
            flange_limit_c=mission.robot.encoder_max_temperature_c,
            flange_stop_c=safety.flange_stop_c,
        )

    def lines(self) -> list[tuple[str, str, float, str]]:
        """(part, ``limit`` or ``stop``, value [°C], label) of each limit, the windings' first;
        one winding limit if both motors share it."""
        front, rear = self.winding_limit_front_c, self.winding_limit_rear_c
        rated = (
            [("winding", "limit", front, f"winding limit {front:g} °C")]
            if front == rear
            else [
                ("winding", "limit", front, f"front winding limit {front:g} °C"),
                ("winding", "limit", rear, f"rear winding limit {rear:g} °C"),
            ]
        )
        return [
            *rated,
            ("winding", "stop", self.winding_stop_c, f"winding stop {self.winding_stop_c:g} °C"),
            ("flange", "limit", self.flange_limit_c, f"encoder limit {self.flange_limit_c:g} °C"),
            ("flange", "stop", self.flange_stop_c, f"flange stop {self.flange_stop_c:g} °C"),
        ]


@dataclass(frozen=True)
class RunSetting:
    """The weather and wire of a mission's runs, in words, and their temperature limits."""

    weather: str
    wire: str
    limits: TemperatureLimits

    @classmethod
    def of(cls, mission: Mission) -> RunSetting:
        return cls(weather_text(mission), wire_text(mission), TemperatureLimits.of(mission))

    def text(self) -> str:
        """``weather …, wire …``, for a title."""
        return f"{self.weather}; {self.wire}"


def weather_text(mission: Mission) -> str:
    """The weather a mission's runs are in: its ``[weather]`` source, or still air."""
    if mission.weather is None:
        return "still air, no sun (constant ambient)"
    return f"weather {Path(mission.weather.source).name}"


def wire_text(mission: Mission) -> str:
    """The wire a mission's runs ride: loaded by the robot's weight, or the ledger's catenary."""
    config = mission.config
    if config.line_model == "unloaded":
        return "wire: the ledger's catenary (unloaded)"
    return f"wire {Path(config.wire).name} (loaded: bent under the robot's weight)"
