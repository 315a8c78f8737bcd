"""The air's motion relative to a motor housing, and the argument checks of the housing model
(:mod:`linewalk.core.models.housing`, which re-exports them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from linewalk.core.units import unit_of


def _check(name: str, value: float, ok: bool, expected: str) -> None:
    if not ok:
        unit = unit_of(name)
        shown = f"{value!r} {unit}".rstrip()
        raise ValueError(f"{name} = {shown}: expected {expected}")


def finite(name: str, value: float) -> None:
    _check(name, value, math.isfinite(value), "a finite number")


def non_negative(name: str, value: float) -> None:
    _check(name, value, math.isfinite(value) and value >= 0.0, "a finite number ≥ 0")


def positive(name: str, value: float) -> None:
    _check(name, value, math.isfinite(value) and value > 0.0, "a finite number > 0")


def fraction(name: str, value: float) -> None:
    _check(name, value, math.isfinite(value) and 0.0 < value <= 1.0, "a number in (0, 1]")


def temperature(name: str, value: float) -> None:
    _check(
        name,
        value,
        math.isfinite(value) and -100.0 < value < 400.0,
        "a temperature in (−100, 400) °C (TB 601's air properties hold up to 300 °C film)",
    )


# ------------------------------------------------------------------------------- air flow


@dataclass(frozen=True, slots=True)
class AirFlow:
    """The air's motion relative to the housing."""

    speed_m_per_s: float
    """|relative air velocity| [m/s]"""
    angle_of_attack_rad: float
    """δ, angle between the relative flow and the housing's axis [rad]: π/2 is cross flow"""
    cross_speed_m_per_s: float
    """the component across the axis, |v|·sin δ [m/s]"""


def air_flow(
    wind_speed_m_per_s: float,
    wind_direction_deg: float,
    line_azimuth_deg: float,
    robot_speed_m_per_s: float,
    slope_angle_rad: float = 0.0,
) -> AirFlow:
    """Air velocity relative to a housing whose axis is horizontal and across the line.

    ``wind_direction_deg`` is where the wind comes from, clockwise from north (the
    meteorological convention); ``line_azimuth_deg`` is the direction of travel, clockwise from
    north; ``robot_speed_m_per_s`` is the speed along the wire in that direction (negative when
    reversing) and ``slope_angle_rad`` the wire's slope. The wind is horizontal. A head wind adds
    to the robot's own speed, a tail wind subtracts from it; the wind's component along the
    motor axis enters through δ (TB 601's direction correction). The body's shelter is ignored.
    """
    non_negative("wind_speed_m_per_s", wind_speed_m_per_s)
    finite("wind_direction_deg", wind_direction_deg)
    finite("line_azimuth_deg", line_azimuth_deg)
    finite("robot_speed_m_per_s", robot_speed_m_per_s)
    finite("slope_angle_rad", slope_angle_rad)
    phi = math.radians(wind_direction_deg - line_azimuth_deg)
    # wind velocity (toward wind_direction + 180°) minus the robot's, in (along the line
    # horizontally, up); the axial component is the wind's across the line
    along = -wind_speed_m_per_s * math.cos(phi) - robot_speed_m_per_s * math.cos(slope_angle_rad)
    up = -robot_speed_m_per_s * math.sin(slope_angle_rad)
    axial = abs(wind_speed_m_per_s * math.sin(phi))
    cross = math.hypot(along, up)
    speed = math.hypot(cross, axial)
    angle = math.atan2(cross, axial) if speed > 0.0 else 0.5 * math.pi
    return AirFlow(speed, angle, cross)
