"""The simulator's record: one row of labelled signals per step, truth and estimate at the same
time, turned into the arrays of :class:`linewalk.running.sim.result.SimulationResult`."""

from __future__ import annotations

import math

import numpy as np

from linewalk.control.safety.envelope_map import MEANS_NAMES, Means
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervisor import Supervisor
from linewalk.core.interface import MODE_CODES, Command, Measurement, Mode, WindingEstimate
from linewalk.running.plant.simulated import SimulatedPlant, StepFlows

SAFETY_CODES = {SafetyState.RUN: 0, SafetyState.STOPPING: 1, SafetyState.HOLDING: 2}
#: the escalation recorded while the supervisor halts the robot, or has halted it, before a
#: stretch no means holds (:func:`escalation_code`)
HALTING_CODE = int(Means.BEYOND)

#: the names of the trace's integer codes, from the tables that define them: the drive modes
#: (linewalk.core.interface.MODE_CODES), the safety states (SAFETY_CODES) and the supervisor's
#: escalations (linewalk.control.safety.envelope_map.Means; HALTING_CODE while it halts)
CODE_NAMES: dict[str, dict[int, str]] = {
    "mode_code": {code: mode.value for mode, code in MODE_CODES.items()},
    "safety_code": {code: state.value for state, code in SAFETY_CODES.items()},
    "escalation_code": {
        **{int(m): MEANS_NAMES[m] for m in Means if m is not Means.BEYOND},
        HALTING_CODE: "halting",
    },
}


def _codes_text(signal: str) -> str:
    """'0 brake, 1 servo, 2 hold': a code signal's unit entry, from CODE_NAMES."""
    return ", ".join(f"{code} {name}" for code, name in sorted(CODE_NAMES[signal].items()))


SIGNAL_UNITS = {
    "time_s": "s",
    "position_m": "m",
    "horizontal_chainage_m": "m",
    "elevation_m": "m",
    "slope_angle_deg": "°",
    "span_index": "-",
    "mode_code": _codes_text("mode_code"),
    "safety_code": _codes_text("safety_code"),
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
    "brake_resistor_temperature_c": "°C",
    "escalation_code": _codes_text("escalation_code"),
    # the estimator's σ and its learned thermal values (NaN: none; issue 22)
    "estimated_winding_temperature_std_front_k": "K",
    "estimated_winding_temperature_std_rear_k": "K",
    "learned_winding_housing_resistance_front_k_per_w": "K/W",
    "learned_winding_housing_resistance_std_front_k_per_w": "K/W",
    "learned_winding_housing_resistance_rear_k_per_w": "K/W",
    "learned_winding_housing_resistance_std_rear_k_per_w": "K/W",
    "learned_housing_ambient_resistance_front_k_per_w": "K/W",
    "learned_housing_ambient_resistance_std_front_k_per_w": "K/W",
    "learned_housing_ambient_resistance_rear_k_per_w": "K/W",
    "learned_housing_ambient_resistance_std_rear_k_per_w": "K/W",
    "learned_housing_capacity_front_j_per_k": "J/K",
    "learned_housing_capacity_rear_j_per_k": "J/K",
    "binding": "text",
}

#: what each signal is, one line each (the API reference's trace page is built from these,
#: SIGNAL_UNITS and CODE_NAMES)
SIGNAL_DESCRIPTIONS = {
    "time_s": "mission time since the start",
    "position_m": "arc length along the wire from the first tower",
    "horizontal_chainage_m": "horizontal distance from the first tower",
    "elevation_m": "the wire's elevation at the robot's position",
    "slope_angle_deg": "the wire's slope in the direction of travel (positive rising)",
    "span_index": "the span the robot is on, 0 for the first tower's",
    "mode_code": "the drive mode the power electronics ran",
    "safety_code": "the thermal supervisor's state",
    "speed_m_per_s": "speed along the wire",
    "current_front_a": "front motor current, mean magnitude over the step",
    "current_rear_a": "rear motor current, mean magnitude over the step",
    "current_rms_front_a": "front motor current, RMS over the PWM waveform",
    "current_rms_rear_a": "rear motor current, RMS over the PWM waveform",
    "rear_duty": "u, duty of the rear chopper",
    "front_share": "λ the controller intended: front braking force / total (NaN outside brake mode)",
    "servo_front_share": "front wheel force / total wheel force achieved in servo mode (NaN outside it)",
    "commanded_front_current_a": "the front regenerative converter's current set-point",
    "winding_temperature_front_c": "true front winding temperature (the plant's)",
    "winding_temperature_rear_c": "true rear winding temperature (the plant's)",
    "housing_temperature_front_c": "true front housing temperature (the plant's)",
    "housing_temperature_rear_c": "true rear housing temperature (the plant's)",
    "estimated_winding_temperature_front_c": "the estimator's front winding temperature",
    "estimated_winding_temperature_rear_c": "the estimator's rear winding temperature",
    "measured_flange_temperature_front_c": "what the front flange sensor reads",
    "measured_flange_temperature_rear_c": "what the rear flange sensor reads",
    "measured_winding_temperature_front_c": "the front winding thermometer's reading (NaN between readings)",
    "measured_winding_temperature_rear_c": "the rear winding thermometer's reading (NaN between readings)",
    "winding_temperature_difference_k": "true winding temperature front − rear",
    "state_of_charge": "the battery's state of charge, 0 to 1",
    "battery_voltage_v": "the battery's terminal voltage as measured",
    "power_to_battery_w": "chemical power into the battery (> 0 charging)",
    "power_brake_resistor_w": "power dissipated in the rear brake resistor",
    "brake_resistor_temperature_c": "true temperature of the rear brake resistor R_Z (the plant's)",
    "escalation_code": "the supervisor's escalation beyond unpowered braking within rating",
    "estimated_winding_temperature_std_front_k": "σ of the front winding estimate (0: the estimator states none)",
    "estimated_winding_temperature_std_rear_k": "σ of the rear winding estimate (0: the estimator states none)",
    "learned_winding_housing_resistance_front_k_per_w": "the observer's learned front R_th1 (NaN: not learned)",
    "learned_winding_housing_resistance_std_front_k_per_w": "σ of the learned front R_th1",
    "learned_winding_housing_resistance_rear_k_per_w": "the observer's learned rear R_th1 (NaN: not learned)",
    "learned_winding_housing_resistance_std_rear_k_per_w": "σ of the learned rear R_th1",
    "learned_housing_ambient_resistance_front_k_per_w": "the observer's learned (or adapted) front R_th2 in still air",
    "learned_housing_ambient_resistance_std_front_k_per_w": "σ of the learned front R_th2",
    "learned_housing_ambient_resistance_rear_k_per_w": "the observer's learned (or adapted) rear R_th2 in still air",
    "learned_housing_ambient_resistance_std_rear_k_per_w": "σ of the learned rear R_th2",
    "learned_housing_capacity_front_j_per_k": "the observer's learned front housing capacity C_s",
    "learned_housing_capacity_rear_j_per_k": "the observer's learned rear housing capacity C_s",
    "binding": "which limit shaped the command (docs/glossary.md), empty if none",
}

#: the numeric signals, in the order of a row
COLUMNS = tuple(name for name in SIGNAL_UNITS if name != "binding")


def escalation_code(sup: Supervisor) -> int:
    """The supervisor's escalation as the trace records it (CODE_NAMES["escalation_code"])."""
    if sup.halt is not None or sup.halting:
        return HALTING_CODE
    return int(sup.escalation)


def _servo_share(last: StepFlows) -> float:
    """The front wheel's share of the total wheel force in servo mode (NaN otherwise)."""
    if last.mode is not Mode.SERVO:
        return math.nan
    total = last.wheel_force_front_n + last.wheel_force_rear_n
    return last.wheel_force_front_n / total if abs(total) > 1e-9 else math.nan


def learned_row(est: WindingEstimate) -> tuple[float, ...]:
    """The estimate's σ and learned values, in the order of the trace's last columns."""
    return (
        est.winding_std_front_k,
        est.winding_std_rear_k,
        est.winding_housing_resistance_front_k_per_w,
        est.winding_housing_resistance_std_front_k_per_w,
        est.winding_housing_resistance_rear_k_per_w,
        est.winding_housing_resistance_std_rear_k_per_w,
        est.housing_ambient_resistance_front_k_per_w,
        est.housing_ambient_resistance_std_front_k_per_w,
        est.housing_ambient_resistance_rear_k_per_w,
        est.housing_ambient_resistance_std_rear_k_per_w,
        est.housing_capacity_front_j_per_k,
        est.housing_capacity_rear_j_per_k,
    )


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
                st.brake_resistor_c,
                escalation,
                *learned_row(estimate),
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
