"""What passes between plant, estimator and controller: the one step interface.

    estimate = estimator.step(t, command, measurement)
    command = controller.step(t, measurement, estimate)
    measurement = plant.step(t, dt, command)

A controller sees only :class:`Measurement` (what the robot's sensors report) and the estimate;
never the plant's true state. The same controller runs against the simulated plant and a real
hardware layer.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Protocol

from linewalk.core.vocabulary import BINDINGS, Binding, EventKind


class Mode(enum.Enum):
    """Drive mode commanded to the power electronics."""

    BRAKE = "brake"  # unpowered descent: front regen converter + rear PWM resistor
    SERVO = "servo"  # both servo amplifiers in speed control (drive or brake, 4-quadrant)
    HOLD = "hold"  # motors off, clamp engaged (only possible at standstill)


MODE_CODES: dict[Mode, int] = {Mode.BRAKE: 0, Mode.SERVO: 1, Mode.HOLD: 2}


#: the run's vocabulary (events, alarms, bindings) lives in linewalk.core.vocabulary; re-exported here
__all__ = [
    "BINDINGS",
    "MAX_PENDING_EVENTS",
    "MODE_CODES",
    "Binding",
    "Command",
    "ControlEvent",
    "Controller",
    "Estimator",
    "EventKind",
    "Measurement",
    "Mode",
    "WindingEstimate",
]


@dataclass(frozen=True, slots=True)
class Command:
    """Actuator commands for one control period."""

    mode: Mode
    front_current_a: float = 0.0  # BRAKE: regen converter input-current setpoint (≥ 0)
    rear_duty: float = 0.0  # BRAKE: chopper duty u in [0, 1]
    speed_setpoint_m_per_s: float = 0.0  # SERVO: speed-loop setpoint
    front_share: float = float("nan")  # λ the controller intended (for the record)
    # SERVO: the front wheel's share of the total wheel force; NaN lets the amplifiers split
    # it in proportion to the wheels' normal loads (the plant's default)
    servo_front_share: float = float("nan")
    #: which limit shaped this command (Binding.NONE if none; a Binding, or a binding text with
    #: its detail, linewalk.core.vocabulary.BINDINGS); recorded as a signal
    binding: str = Binding.NONE


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the robot's sensors report at the end of a step."""

    time_s: float
    position_m: float  # odometry, arc length from the first tower
    speed_m_per_s: float  # wheel encoder
    slope_angle_rad: float  # inclinometer, > 0 uphill in the direction of travel
    flange_temperature_front_c: float  # latest sample (NaN if the sensor has none)
    flange_temperature_rear_c: float
    flange_sample_time_front_s: float
    flange_sample_time_rear_s: float
    armature_current_front_a: float  # mean magnitude over the step
    armature_current_rear_a: float
    battery_voltage_v: float
    state_of_charge: float
    ambient_temperature_c: float
    clamped: bool
    # the winding thermometer's latest readings while clamped (NaN: none, or no thermometer)
    winding_reading_front_c: float = float("nan")
    winding_reading_rear_c: float = float("nan")
    winding_reading_time_s: float = float("-inf")


@dataclass(frozen=True, slots=True)
class WindingEstimate:
    """Estimated winding and housing temperatures of both motors [°C]."""

    winding_front_c: float
    winding_rear_c: float
    housing_front_c: float
    housing_rear_c: float
    # the observer's adapted housing-to-ambient resistance R_th2,mod [K/W] (NaN: not adapted)
    housing_ambient_resistance_front_k_per_w: float = float("nan")
    housing_ambient_resistance_rear_k_per_w: float = float("nan")
    # σ of each winding estimate [K] (0: the estimator states none): the supervisor's thermal
    # limits hold on T̂_w + k·σ and the allocator's bound on |ΔT̂| + k·σ_ΔT (issue 22 item 3)
    winding_std_front_k: float = 0.0
    winding_std_rear_k: float = 0.0
    # the learned winding-to-housing resistance R_th1 [K/W] and the σ of both learned values
    # [K/W] (NaN: not learned; linewalk.control.estimation.learning)
    winding_housing_resistance_front_k_per_w: float = float("nan")
    winding_housing_resistance_rear_k_per_w: float = float("nan")
    winding_housing_resistance_std_front_k_per_w: float = float("nan")
    winding_housing_resistance_std_rear_k_per_w: float = float("nan")
    housing_ambient_resistance_std_front_k_per_w: float = float("nan")
    housing_ambient_resistance_std_rear_k_per_w: float = float("nan")
    # the learned housing capacity C_s [J/K] (NaN: not learned)
    housing_capacity_front_j_per_k: float = float("nan")
    housing_capacity_rear_j_per_k: float = float("nan")


class Estimator(Protocol):
    def step(self, t_s: float, command: Command, measurement: Measurement) -> WindingEstimate: ...


class Controller(Protocol):
    name: str

    def step(self, t_s: float, measurement: Measurement, estimate: WindingEstimate) -> Command: ...


#: events a controller-side component keeps until they are popped (``pop_events``; the oldest are
#: dropped beyond)
MAX_PENDING_EVENTS = 1000


@dataclass(frozen=True, slots=True)
class ControlEvent:
    """Something a controller-side component did (the supervisor escalating or halting, the
    observer adapting or falling back), where and why (``data``: numbers behind the reason);
    the simulator and the robot runtime turn it into the run's event or alarm."""

    kind: EventKind
    time_s: float
    position_m: float
    detail: str
    data: dict[str, Any] = field(default_factory=dict)
