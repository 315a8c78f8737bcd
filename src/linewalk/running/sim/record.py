"""The simulator's record: one row of labelled signals per step, truth and estimate at the same
time, turned into the arrays of :class:`linewalk.running.sim.result.SimulationResult`."""

from __future__ import annotations

import math

import numpy as np

from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervisor import Supervisor
from linewalk.core.interface import MODE_CODES, Command, Measurement, Mode, WindingEstimate
from linewalk.running.plant.simulated import SimulatedPlant, StepFlows

SAFETY_CODES = {SafetyState.RUN: 0, SafetyState.STOPPING: 1, SafetyState.HOLDING: 2}

SIGNAL_UNITS = {
    "time_s": "s",
    "position_m": "m",
    "horizontal_chainage_m": "m",
    "elevation_m": "m",
    "slope_angle_deg": "°",
    "span_index": "-",
    "mode_code": "0 brake, 1 servo, 2 hold",
    "safety_code": "0 run, 1 stopping, 2 holding",
    "speed_m_per_s": "m/s",
    "current_front_a": "A",
    "current_rear_a": "A",
    "current_rms_front_a": "A",
    "current_rms_rear_a": "A",
    "rear_duty": "-",
    "front_share": "-",
    "servo_front_share": "-",
    "commanded_front_current_a": "A",
    "winding_temperature_front_c": "°C",
    "winding_temperature_rear_c": "°C",
    "housing_temperature_front_c": "°C",
    "housing_temperature_rear_c": "°C",
    "estimated_winding_temperature_front_c": "°C",
    "estimated_winding_temperature_rear_c": "°C",
    "measured_flange_temperature_front_c": "°C",
    "measured_flange_temperature_rear_c": "°C",
    # the winding thermometer's reading at the row it was taken (NaN elsewhere)
    "measured_winding_temperature_front_c": "°C",
    "measured_winding_temperature_rear_c": "°C",
    "winding_temperature_difference_k": "K",
    "state_of_charge": "-",
    "battery_voltage_v": "V",
    "power_to_battery_w": "W",
    "power_brake_resistor_w": "W",
    "escalation_code": "0 none, 1 above rating, 2 powered braking, 3 halting or halted",
    "binding": "text",
}

#: the numeric signals, in the order of a row
COLUMNS = tuple(name for name in SIGNAL_UNITS if name != "binding")


def escalation_code(sup: Supervisor) -> int:
    if sup.halt is not None or sup.halting:
        return 3
    return int(sup.escalation)


def _servo_share(last: StepFlows) -> float:
    """The front wheel's share of the total wheel force in servo mode (NaN otherwise)."""
    if last.mode is not Mode.SERVO:
        return math.nan
    total = last.wheel_force_front_n + last.wheel_force_rear_n
    return last.wheel_force_front_n / total if abs(total) > 1e-9 else math.nan


class Recorder:
    """The rows recorded so far (and each step's binding, the one text signal)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []  # one tuple per step, in the order of COLUMNS
        self.binding: list[str] = []

    def record(
        self,
        t: float,
        plant: SimulatedPlant,
        measurement: Measurement,
        cmd: Command,
        estimate: WindingEstimate,
        safety: SafetyState,
        escalation: int = 0,
    ) -> None:
        st = plant.state
        last = plant.last
        span, elev, slope, horiz = plant.geometry
        self.rows.append(
            (  # same order as COLUMNS
                t,
                st.position_m,
                horiz,
                elev,
                math.degrees(slope),
                span,
                MODE_CODES[last.mode],
                SAFETY_CODES[safety],
                st.speed_m_per_s,
                last.current_front_a,
                last.current_rear_a,
                last.current_rms_front_a,
                last.current_rms_rear_a,
                last.rear_duty,
                cmd.front_share,
                _servo_share(last),
                cmd.front_current_a,
                st.winding_front_c,
                st.winding_rear_c,
                st.housing_front_c,
                st.housing_rear_c,
                estimate.winding_front_c,
                estimate.winding_rear_c,
                st.sample_front_c,
                st.sample_rear_c,
                st.winding_reading_front_c if st.winding_reading_time_s == t else math.nan,
                st.winding_reading_rear_c if st.winding_reading_time_s == t else math.nan,
                st.winding_front_c - st.winding_rear_c,
                st.state_of_charge,
                measurement.battery_voltage_v,
                last.power_to_battery_w,
                last.power_brake_resistor_w,
                escalation,
            )
        )
        self.binding.append(cmd.binding)

    def last(self) -> dict[str, float]:
        """The latest row by signal name."""
        return dict(zip(COLUMNS, self.rows[-1], strict=True))

    def signals(self) -> dict[str, np.ndarray]:
        table = np.asarray(self.rows, dtype=float).reshape(len(self.rows), len(COLUMNS))
        signals = {name: table[:, i].copy() for i, name in enumerate(COLUMNS)}
        signals["binding"] = np.asarray(self.binding, dtype=object)
        return signals
