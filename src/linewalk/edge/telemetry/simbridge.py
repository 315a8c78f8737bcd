"""Publish a mission simulator run through the robot's telemetry path (outbox → MQTT → ground).

``simulate(mission, on_step=SimulationPublisher(outbox, ...))`` turns every step's signals into
a telemetry record with the mapping :data:`SIGNAL_MAP` (simulator signal → telemetry field), so a
simulated mission can be watched on the dashboard exactly like a robot.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from linewalk.core.mission import Mission
from linewalk.core.vocabulary import Binding, EventKind
from linewalk.edge.telemetry.outbox import Outbox

#: simulator signal (linewalk.running.sim.record.SIGNAL_UNITS) -> telemetry field (schema.FIELDS)
SIGNAL_MAP: dict[str, str] = {
    "position_m": "position_m",
    "horizontal_chainage_m": "horizontal_chainage_m",
    "elevation_m": "elevation_m",
    "speed_m_per_s": "speed_m_per_s",
    "rear_duty": "rear_duty",
    "front_share": "front_share",
    "servo_front_share": "servo_front_share",
    "current_front_a": "armature_current_front_a",
    "current_rear_a": "armature_current_rear_a",
    "estimated_winding_temperature_front_c": "estimated_winding_temperature_front_c",
    "estimated_winding_temperature_rear_c": "estimated_winding_temperature_rear_c",
    "measured_flange_temperature_front_c": "measured_flange_temperature_front_c",
    "measured_flange_temperature_rear_c": "measured_flange_temperature_rear_c",
    "state_of_charge": "state_of_charge",
    "battery_voltage_v": "battery_voltage_v",
    "brake_resistor_temperature_c": "brake_resistor_temperature_c",  # the plant's
}
MODE_NAMES = {0: "brake", 1: "servo", 2: "hold"}
SAFETY_NAMES = {0: "run", 1: "stopping", 2: "holding"}


def _opt(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class SimulationPublisher:
    """An ``on_step`` callback: appends one telemetry record per ``period_s`` of mission time,
    and paces the simulation to ``speedup`` × real time if that is > 0."""

    def __init__(
        self,
        mission: Mission,
        outbox: Outbox,
        *,
        period_s: float = 0.0,
        speedup: float = 0.0,
        on_record: Callable[[], None] | None = None,
    ) -> None:
        cfg = mission.config
        self.outbox = outbox
        self.period_s = period_s
        self.speedup = speedup
        self.on_record = on_record
        self.limits = cfg.safety
        self.dt_max = cfg.paper.temperature_difference_limit_k if cfg.strategy == "paper" else None
        self._next = 0.0
        self._start = time.monotonic()
        self._mode = "run"
        self.records = 0

    def fields(self, signals: dict[str, float]) -> dict[str, Any]:
        out: dict[str, Any] = {dst: _opt(float(signals[src])) for src, dst in SIGNAL_MAP.items()}
        for key in (
            "position_m",
            "horizontal_chainage_m",
            "elevation_m",
            "speed_m_per_s",
            "rear_duty",
            "armature_current_front_a",
            "armature_current_rear_a",
            "state_of_charge",
        ):
            out[key] = out[key] if out[key] is not None else 0.0
        mode = MODE_NAMES[int(signals["mode_code"])]
        out["mode"] = mode
        if mode != "brake":
            out["front_share"] = None
        if mode != "servo":
            out["servo_front_share"] = None
        out["span_index"] = int(signals["span_index"])
        out["safety"] = SAFETY_NAMES[int(signals["safety_code"])]
        out["binding"] = Binding.NONE.value
        front = out["estimated_winding_temperature_front_c"]
        rear = out["estimated_winding_temperature_rear_c"]
        out["winding_temperature_difference_k"] = (
            front - rear if front is not None and rear is not None else None
        )
        out["winding_stop_c"] = self.limits.winding_stop_c
        out["flange_stop_c"] = self.limits.flange_stop_c
        out["temperature_difference_limit_k"] = self.dt_max
        return out

    def __call__(self, t_s: float, signals: dict[str, float]) -> None:
        if t_s + 1e-9 < self._next:
            return
        self._next = t_s + self.period_s
        fields = self.fields(signals)
        items: list[tuple[str, dict[str, Any], float]] = [("telemetry", fields, t_s)]
        if fields["safety"] != "run" and self._mode == "run":
            items.append(
                (
                    "alarm",
                    {
                        "alarm": EventKind.THERMAL_STOP.value,
                        "reason": "simulated thermal stop",
                        "position_m": fields["position_m"],
                    },
                    t_s,
                )
            )
        self._mode = fields["safety"]
        self.outbox.append_many(items)
        self.records += len(items)
        if self.on_record is not None:
            self.on_record()
        if self.speedup > 0:
            delay = self._start + t_s / self.speedup - time.monotonic()
            if delay > 0:
                time.sleep(delay)
