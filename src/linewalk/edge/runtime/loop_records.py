"""The robot runtime's records: the telemetry record of a step, the alarms of its edges and
events, the profile message (:class:`linewalk.edge.runtime.loop.RobotRuntime` inherits the
builders; :mod:`linewalk.edge.runtime.loop` re-exports the functions)."""

from __future__ import annotations

import logging
import math
from typing import Any, Protocol

import numpy as np

from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervised import Supervised
from linewalk.control.strategies import PaperPolicy
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.mission import Mission
from linewalk.core.vocabulary import ALARM_KINDS, Binding, EventKind
from linewalk.edge.runtime.fault_log import FaultLog
from linewalk.edge.telemetry.schema import SCHEMA_VERSION

log = logging.getLogger("linewalk.edge.runtime")


def line_profile(mission: Mission, robot_id: str, points: int = 400) -> dict[str, Any]:
    """The profile message for the dashboard: elevation against horizontal chainage."""
    line = mission.line
    prof = line.profile(np.linspace(0.0, line.total_arc_length_m, points))
    towers = [s.start_horizontal_m for s in line.spans]
    towers.append(line.spans[-1].start_horizontal_m + line.spans[-1].horizontal_length_m)
    return {
        "schema_version": SCHEMA_VERSION,
        "robot_id": robot_id,
        "mission": mission.config.name,
        "horizontal_chainage_m": [round(float(x), 2) for x in prof.horizontal_m],
        "elevation_m": [round(float(y), 2) for y in prof.elevation_m],
        "tower_horizontal_chainage_m": [round(float(x), 2) for x in towers],
        "tower_ids": list(line.tower_ids),
    }


def _opt(value: float) -> float | None:
    return value if math.isfinite(value) else None


def alarm_item(
    kind: EventKind, reason: str, position_m: float | None, time_s: float
) -> tuple[str, dict[str, Any], float]:
    """One alarm record for the outbox (kind from the shared vocabulary, reason bounded)."""
    if kind not in ALARM_KINDS:
        raise ValueError(f"{kind!r} is an event the telemetry schema does not carry as an alarm")
    return (
        "alarm",
        {"alarm": kind.value, "reason": reason[:200], "position_m": position_m},
        time_s,
    )


class StopState(Protocol):
    """Whether an operator stop is in force (:class:`linewalk.edge.runtime.operator.OperatorGate`)."""

    stopped: bool


class RuntimeRecords:
    """The record builders of :class:`~linewalk.edge.runtime.loop.RobotRuntime`, on its mission,
    controller, operator gate, edge memory and mission time (set by the runtime)."""

    mission: Mission
    controller: Supervised
    gate: StopState
    _edges: dict[str, bool]
    t_s: float
    _winding_reading_sent_s: float = -math.inf  # the winding thermometer's last reading sent

    def _safety_name(self) -> str:
        if self.gate.stopped:
            return "operator_stop"
        return self.controller.safety_state.value

    def telemetry(self, m: Measurement, est: WindingEstimate, command: Command) -> dict[str, Any]:
        line = self.mission.line
        span, elevation, _, horizontal = line.geometry_at(
            min(max(m.position_m, 0.0), line.total_arc_length_m)
        )
        limits = self.controller.safety.limits
        policy = getattr(self.controller, "policy", None)
        dt_max = (
            policy.params.temperature_difference_limit_k
            if isinstance(policy, PaperPolicy)
            else None
        )
        difference = est.winding_front_c - est.winding_rear_c
        return {
            "position_m": m.position_m,
            "horizontal_chainage_m": horizontal,
            "elevation_m": elevation,
            "span_index": int(span),
            "speed_m_per_s": m.speed_m_per_s,
            "mode": command.mode.value,
            "safety": self._safety_name(),
            "binding": command.binding,
            "front_share": _opt(command.front_share) if command.mode is Mode.BRAKE else None,
            "rear_duty": command.rear_duty if command.mode is Mode.BRAKE else 0.0,
            "servo_front_share": (
                _opt(command.servo_front_share) if command.mode is Mode.SERVO else None
            ),
            "armature_current_front_a": m.armature_current_front_a,
            "armature_current_rear_a": m.armature_current_rear_a,
            "estimated_winding_temperature_front_c": _opt(est.winding_front_c),
            "estimated_winding_temperature_rear_c": _opt(est.winding_rear_c),
            "measured_flange_temperature_front_c": _opt(m.flange_temperature_front_c),
            "measured_flange_temperature_rear_c": _opt(m.flange_temperature_rear_c),
            "winding_temperature_difference_k": _opt(difference),
            "brake_resistor_temperature_c": self._brake_resistor_c(),
            "winding_stop_c": limits.winding_stop_c,
            "flange_stop_c": limits.flange_stop_c,
            "temperature_difference_limit_k": dt_max,
            "state_of_charge": m.state_of_charge,
            "battery_voltage_v": _opt(m.battery_voltage_v),
            **self._winding_readings(m),
            **learned_fields(est),
        }

    def _brake_resistor_c(self) -> float | None:
        """The supervisor's estimate of the brake resistor's temperature (None: not guarded)."""
        guard = self.controller.supervisor.resistor
        return None if guard is None else _opt(guard.temperature_c)

    def _winding_readings(self, m: Measurement) -> dict[str, float | None]:
        """The winding thermometer's readings, once: in the first record after they were taken."""
        if not m.winding_reading_time_s > self._winding_reading_sent_s:
            return {}
        self._winding_reading_sent_s = m.winding_reading_time_s
        return {
            "measured_winding_temperature_front_c": _opt(m.winding_reading_front_c),
            "measured_winding_temperature_rear_c": _opt(m.winding_reading_rear_c),
        }

    def _edge(self, key: str, active: bool) -> bool:
        rising = active and not self._edges.get(key, False)
        self._edges[key] = active
        return rising

    def _alarms(
        self, m: Measurement, command: Command, prev_safety: SafetyState
    ) -> list[tuple[str, dict[str, Any], float]]:
        out = []
        safety = self.controller.safety_state
        pos = m.position_m

        def alarm(kind: EventKind, reason: str) -> None:
            out.append(alarm_item(kind, reason, pos, self.t_s))

        if safety is not SafetyState.RUN and prev_safety is SafetyState.RUN:
            alarm(EventKind.THERMAL_STOP, self.controller.safety.reason or "thermal limit")
        if safety is SafetyState.RUN and prev_safety is not SafetyState.RUN:
            why = self.controller.safety.resume_reason
            alarm(
                EventKind.THERMAL_RESUME,
                "cooled below the resume limits" if why in ("", "cooled") else why,
            )
        if self._edge("shortfall", command.binding == Binding.CAPACITY_SHORTFALL):
            alarm(
                EventKind.BRAKING_CAPACITY_SHORTFALL,
                f"slope {math.degrees(m.slope_angle_rad):.1f}°, speed {m.speed_m_per_s:.2f} m/s",
            )
        robot = self.mission.robot
        if self._edge("overspeed", m.speed_m_per_s > robot.max_speed_m_per_s):
            alarm(EventKind.OVERSPEED, f"{m.speed_m_per_s:.2f} m/s > {robot.max_speed_m_per_s} m/s")
        out += self._pending_alarms(pos)
        return out

    def _pending_alarms(self, pos: float) -> list[tuple[str, dict[str, Any], float]]:
        """What the supervisor, the board (at ``pos``), the estimator and the strategy reported
        since the last step: alarms where the telemetry carries them, logged otherwise."""
        out = []

        def alarm(kind: EventKind, reason: str, position_m: float) -> None:
            out.append(alarm_item(kind, reason, position_m, self.t_s))

        for ev in self.controller.supervisor.pop_events():  # escalations and halts
            alarm(ev.kind, ev.detail, ev.position_m)
        board = getattr(getattr(self, "hardware", None), "faults", None)
        for text in board.pop_new() if isinstance(board, FaultLog) else ():
            # the board's own faults (a flange sensor's CRC, a winding probe's reading): the
            # controller handles the missing values; the ground is told once per source
            alarm(EventKind.HARDWARE_FAULT, text, pos)
        estimated = getattr(getattr(self, "estimator", None), "pop_events", None)
        for ev in estimated() if estimated is not None else ():
            # the estimator's own: a model mismatch is an alarm (the robot is not its model),
            # the rest (the housing adaptation's range) is logged
            if ev.kind in ALARM_KINDS:
                alarm(ev.kind, ev.detail, ev.position_m)
            else:
                log.warning("%s at %.1f m: %s", ev.kind, ev.position_m, ev.detail)
        own = getattr(self.controller.inner, "pop_events", None)
        for ev in own() if own is not None else ():
            # a strategy's own events (planner_fallback) are not alarms of the v1 schema: logged
            log.warning("%s at %.1f m: %s", ev.kind, ev.position_m, ev.detail)
        return out


def learned_fields(est: WindingEstimate) -> dict[str, float]:
    """The estimate's σ and learned thermal values for the telemetry record: only those the
    estimator states (finite; the optional fields of version 1, issue 22)."""
    out: dict[str, float] = {}
    for motor in ("front", "rear"):
        values = {
            f"estimated_winding_temperature_std_{motor}_k": getattr(est, f"winding_std_{motor}_k"),
            **{
                f"learned_{name}_{motor}_k_per_w": getattr(est, f"{name}_{motor}_k_per_w")
                for name in (
                    "winding_housing_resistance",
                    "winding_housing_resistance_std",
                    "housing_ambient_resistance",
                    "housing_ambient_resistance_std",
                )
            },
        }
        out.update({k: float(v) for k, v in values.items() if math.isfinite(v) and v > 0.0})
    return out
