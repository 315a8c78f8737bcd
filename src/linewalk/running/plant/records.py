"""The plant's records: its true state, what one step did, and the energy audit's terms
(re-exported by :mod:`linewalk.running.plant.simulated`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from linewalk.core.interface import Mode


@dataclass(slots=True)
class EnergyFlows:
    """Energy [J] per audit term, accumulated over a run (or a span)."""

    potential_released_j: float = 0.0  # descending
    kinetic_released_j: float = 0.0  # signed: > 0 when the robot slowed down
    battery_discharged_j: float = 0.0  # chemical energy drawn (servo driving, auxiliaries)
    rolling_j: float = 0.0
    drag_j: float = 0.0
    gear_loss_j: float = 0.0
    no_load_loss_j: float = 0.0  # motor friction + iron
    copper_loss_front_j: float = 0.0
    copper_loss_rear_j: float = 0.0
    brake_resistor_j: float = 0.0
    snubber_j: float = 0.0
    converter_loss_j: float = 0.0
    amplifier_loss_j: float = 0.0
    battery_internal_loss_j: float = 0.0
    auxiliary_j: float = 0.0
    clamp_j: float = 0.0
    potential_gained_j: float = 0.0  # climbing
    battery_stored_j: float = 0.0  # chemical energy put into the battery
    wire_stored_j: float = 0.0  # signed: energy the robot's weight stored in a loaded wire

    def add(self, other: EnergyFlows) -> None:
        for name in _FLOW_NAMES:
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def sources_j(self) -> float:
        return self.potential_released_j + self.kinetic_released_j + self.battery_discharged_j

    def sinks_j(self) -> float:
        return sum(getattr(self, f.name) for f in fields(self)) - self.sources_j()


_FLOW_NAMES = tuple(f.name for f in fields(EnergyFlows))


@dataclass(slots=True)
class PlantState:
    """True state of the robot (the controller never sees this)."""

    position_m: float
    speed_m_per_s: float
    clamped: bool
    winding_front_c: float
    housing_front_c: float
    winding_rear_c: float
    housing_rear_c: float
    state_of_charge: float
    sensor_lag_front_c: float
    sensor_lag_rear_c: float
    sample_front_c: float = math.nan
    sample_rear_c: float = math.nan
    sample_time_front_s: float = -math.inf
    sample_time_rear_s: float = -math.inf
    next_sample_s: float = 0.0
    # winding thermometer (linewalk.core.models.thermometer), read while clamped
    winding_reading_front_c: float = math.nan
    winding_reading_rear_c: float = math.nan
    winding_reading_time_s: float = -math.inf
    next_winding_reading_s: float = -math.inf
    #: the rear chopper's brake resistor R_Z (linewalk.core.models.brake_resistor)
    brake_resistor_c: float = math.nan


@dataclass(slots=True)
class StepFlows:
    """What happened during the last step, for the record (true values)."""

    mode: Mode = Mode.HOLD
    current_front_a: float = 0.0  # mean magnitude
    current_rear_a: float = 0.0
    current_rms_front_a: float = 0.0
    current_rms_rear_a: float = 0.0
    rear_duty: float = 0.0
    power_to_battery_w: float = 0.0  # chemical, > 0 charging
    recovered_j: float = 0.0  # braking energy delivered to the battery bus this step
    power_brake_resistor_w: float = 0.0
    wheel_force_front_n: float = 0.0
    wheel_force_rear_n: float = 0.0
    front_current_limited: bool = False  # the plant clamped the commanded front current
    drive_limited: bool = False
    stalled: bool = False
    span_index: int = 0
    flows: EnergyFlows = field(default_factory=EnergyFlows)
