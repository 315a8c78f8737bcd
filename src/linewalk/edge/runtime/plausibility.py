"""Plausibility of the robot's own measurements, checked where the hardware layer hands them to
the runtime (:class:`linewalk.edge.runtime.loop.RobotRuntime` runs every measurement of every
backend through :meth:`MeasurementCheck.check` before the controller, the estimator or the
telemetry sees it).

A sensor file is outside input: a wheel encoder that reads ``nan``, text, ``1e12`` or a position
that jumps is a hardware fault, never a number the loop computes with. Checked:

- ``speed_m_per_s`` (wheel encoder): finite and ``|v| ≤ SPEED_BOUND_FACTOR × max_speed_m_per_s``
  of the robot (2×: the supervisor keeps the robot below 1.05×, so a real overspeed is still
  seen as one, an absurd reading is not; never beyond the telemetry schema's ±20 m/s);
- ``position_m`` (odometry): finite, within the section ``[0, L]`` (± :data:`POSITION_SLACK_M`)
  (a reading within the slack is put onto the section) and, from one measurement to the next,
  not moving more than the plausible speed allows over the step plus :data:`POSITION_SLACK_M`
  (the encoder's resolution and rounding);
- ``armature_current_front_a`` / ``_rear_a``: finite and within ``0 … CURRENT_BOUND_A``.

A reading that fails is a fault with a message naming the sensor, the value with its unit and
what was expected; the quantity then keeps its last good value (0 before any) for the rest of
the mission — a sensor that has misbehaved is not trusted again, as the flange sensors' faults
latch (:mod:`linewalk.control.estimation.faults`). The runtime hands each new fault to the supervisor,
which halts the robot on the clamp (:meth:`linewalk.control.safety.supervisor.Supervisor.hardware_fault`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from linewalk.core.interface import Measurement
from linewalk.edge.telemetry.schema_records import FIELDS

#: a speed reading beyond this multiple of the robot's ``max_speed_m_per_s`` is not believed
SPEED_BOUND_FACTOR = 2.0
#: slack on the position's range and step [m]: the odometry's resolution and rounding
POSITION_SLACK_M = 0.05
_TELEMETRY = FIELDS["telemetry"]
#: never beyond what the telemetry schema carries, so a believed value is one the station takes
SCHEMA_SPEED_LIMIT_M_PER_S = float(_TELEMETRY["speed_m_per_s"].maximum or 0.0)
#: armature currents beyond this are not believed [A] (the telemetry schema's range)
CURRENT_BOUND_A = float(_TELEMETRY["armature_current_front_a"].maximum or 0.0)

#: field -> (the sensor in words, unit)
SENSORS = {
    "speed_m_per_s": ("speed encoder", "m/s"),
    "position_m": ("odometry", "m"),
    "armature_current_front_a": ("front armature current sensor", "A"),
    "armature_current_rear_a": ("rear armature current sensor", "A"),
}


@dataclass(frozen=True, slots=True)
class SensorFault:
    """A reading the check refused: which field, and the whole story in words."""

    field: str
    value: float
    message: str


def _number(value: object) -> float:
    """The reading as a float (NaN if it is not a real number at all)."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return math.nan


class MeasurementCheck:
    """``check(measurement, dt_s) -> (measurement with only plausible values, new faults)``."""

    def __init__(self, line_length_m: float, max_speed_m_per_s: float) -> None:
        self.line_length_m = float(line_length_m)
        self.max_speed_m_per_s = float(max_speed_m_per_s)
        self.speed_bound_m_per_s = min(
            SPEED_BOUND_FACTOR * self.max_speed_m_per_s, SCHEMA_SPEED_LIMIT_M_PER_S
        )
        #: field -> the first fault's message (latched for the mission)
        self.faulted: dict[str, str] = {}
        self.log: list[SensorFault] = []
        self._good: dict[str, float] = dict.fromkeys(SENSORS, 0.0)
        self._has_position = False

    @property
    def speed_trusted(self) -> bool:
        return "speed_m_per_s" not in self.faulted

    def _why_not(self, name: str, value: float, dt_s: float | None) -> str:
        """What is wrong with ``value`` for ``name`` ("" if it is plausible)."""
        if name == "speed_m_per_s":
            bound = self.speed_bound_m_per_s
            if not (math.isfinite(value) and abs(value) <= bound):
                return (
                    f"a finite speed within ±{bound:.3g} m/s "
                    f"({SPEED_BOUND_FACTOR:g} × max_speed_m_per_s = {self.max_speed_m_per_s:g})"
                )
            return ""
        if name == "position_m":
            low, high = -POSITION_SLACK_M, self.line_length_m + POSITION_SLACK_M
            if not (math.isfinite(value) and low <= value <= high):
                return f"a finite position within the section [0, {self.line_length_m:.2f}] m"
            if dt_s is not None and self._has_position:
                last = self._good["position_m"]
                step = self.speed_bound_m_per_s * dt_s + POSITION_SLACK_M
                if abs(value - last) > step:
                    return (
                        f"at most {step:.3g} m from the last good {last:.2f} m over "
                        f"{dt_s:g} s (the plausible speed, {self.speed_bound_m_per_s:.3g} m/s, "
                        f"+ {POSITION_SLACK_M:g} m)"
                    )
            return ""
        if not (math.isfinite(value) and 0.0 <= value <= CURRENT_BOUND_A):
            return f"a finite current within 0 … {CURRENT_BOUND_A:g} A"
        return ""

    def check(self, m: Measurement, dt_s: float | None) -> tuple[Measurement, list[SensorFault]]:
        """The measurement with each implausible (or already faulted) quantity replaced by its
        last good value, and the faults found now. ``dt_s``: time since the previous
        measurement checked (None for the first: no step test)."""
        new: list[SensorFault] = []
        values: dict[str, Any] = {}
        for name, (sensor, unit) in SENSORS.items():
            value = _number(getattr(m, name))
            if name in self.faulted:
                values[name] = self._good[name]
                continue
            expected = self._why_not(name, value, dt_s)
            if not expected:
                if name == "position_m":  # within the slack: onto the section
                    value = min(max(value, 0.0), self.line_length_m)
                    self._has_position = True
                    if value != m.position_m:
                        values[name] = value
                self._good[name] = value
                continue
            kept = self._good[name]
            unreadable = " (unreadable, not a number, or NaN)" if math.isnan(value) else ""
            message = (
                f"{sensor}: {name} = {value:.6g} {unit}{unreadable}, expected {expected}; "
                f"kept {kept:.6g} {unit}"
            )
            self.faulted[name] = message
            fault = SensorFault(name, value, message)
            self.log.append(fault)
            new.append(fault)
            values[name] = kept
        changed = {k: v for k, v in values.items() if getattr(m, k) != v}
        return (dataclasses.replace(m, **changed) if changed else m), new
