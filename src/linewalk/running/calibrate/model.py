"""The motor's thermal parameters as calibration sees them, and the log replayed through the plant's
own equations.

A candidate set of parameters becomes a :class:`~linewalk.core.params.records.MotorParams` record
(the form a robot file stores) and from it the :class:`~linewalk.core.drivetrain.MotorUnit` the
simulator builds (:func:`linewalk.core.drivetrain.motor_unit`); the log's steps then go through
:func:`linewalk.core.models.thermal.step` and the flange sensor's lag
:func:`linewalk.core.models.sensors.lag_update`, the plant's two functions: the calibrated model is
the simulator's model, not a copy of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from linewalk.core.drivetrain import MotorUnit, motor_unit
from linewalk.core.models import thermal
from linewalk.core.models.sensors import lag_update
from linewalk.core.params.base import ParameterError
from linewalk.core.params.records import MotorParams
from linewalk.running.calibrate.signals import MotorSignals, Segment

#: the fitted parameters: name, unit, what it is
PARAMETERS: tuple[tuple[str, str, str], ...] = (
    ("winding_housing_resistance_k_per_w", "K/W", "R_th1, winding to housing"),
    ("housing_ambient_resistance_k_per_w", "K/W", "R_th2,mod, housing to ambient as mounted"),
    ("winding_capacity_j_per_k", "J/K", "C_w, winding"),
    ("housing_capacity_j_per_k", "J/K", "C_s, stator, housing and flange"),
    ("no_load_current_a", "A", "I_0, no-load loss k_t·I_0·|ω|"),
)
NAMES = tuple(name for name, _, _ in PARAMETERS)


@dataclass(frozen=True)
class ThermalValues:
    """One motor's fitted quantities (SI). R_th2,mod includes the mounting factor."""

    winding_housing_resistance_k_per_w: float
    housing_ambient_resistance_k_per_w: float
    winding_capacity_j_per_k: float
    housing_capacity_j_per_k: float
    no_load_current_a: float

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in NAMES])

    @classmethod
    def from_array(cls, values: np.ndarray) -> ThermalValues:
        return cls(*(float(v) for v in values))

    @classmethod
    def of_motor(cls, motor: MotorParams, housing_ambient_factor: float) -> ThermalValues:
        """The values a motor record and the robot's mounting factor give (the simulator's)."""
        return cls(
            motor.thermal_resistance_winding_housing_k_per_w,
            motor.thermal_resistance_housing_ambient_k_per_w * housing_ambient_factor,
            motor.winding_heat_capacity_j_per_k,
            motor.housing_heat_capacity_j_per_k,
            motor.no_load_current_a,
        )

    def motor(self, datasheet: MotorParams, housing_ambient_factor: float) -> MotorParams:
        """``datasheet`` with these thermal values, stored as the record stores them (R_th2 of
        the motor alone, time constants τ = C·R), validated like any motor file."""
        r2 = self.housing_ambient_resistance_k_per_w / housing_ambient_factor
        data = datasheet.model_dump()
        data.update(
            thermal_resistance_winding_housing_k_per_w=self.winding_housing_resistance_k_per_w,
            thermal_resistance_housing_ambient_k_per_w=r2,
            thermal_time_constant_winding_s=self.winding_capacity_j_per_k
            * self.winding_housing_resistance_k_per_w,
            thermal_time_constant_motor_s=self.housing_capacity_j_per_k * r2,
            no_load_current_a=self.no_load_current_a,
        )
        try:
            return MotorParams.model_validate(data)
        except ValueError as error:
            raise ParameterError(f"fitted {datasheet.name}: {error}") from None


@dataclass(frozen=True)
class Replay:
    """The model's flange reading (sensor lag included) and winding temperature at each row."""

    flange_c: np.ndarray
    winding_c: np.ndarray
    housing_c: np.ndarray


def replay(
    unit: MotorUnit,
    segment: Segment,
    signals: MotorSignals,
    initial_c: float,
    sensor_time_constant_s: float,
) -> Replay:
    """Run the log's steps through the plant's thermal step and sensor lag, from rest at
    ``initial_c`` (winding, housing and sensor alike)."""
    n = len(segment.time_s)
    flange = np.empty(n)
    winding = np.empty(n)
    housing = np.empty(n)
    tw = ts = lag = initial_c
    flange[0] = winding[0] = housing[0] = initial_c
    times = segment.time_s.tolist()
    ambient = segment.ambient_c.tolist()
    rms = np.sqrt(signals.current_rms_sq_a2).tolist()
    loss = (unit.friction_torque_n_m * signals.motor_speed_rad_per_s).tolist()
    net = unit.thermal
    for k in range(1, n):
        h = times[k] - times[k - 1]
        res = thermal.step(net, tw, ts, rms[k], ambient[k], h, loss[k])
        tw, ts = res.winding_temperature_c, res.housing_temperature_c
        lag = lag_update(lag, ts, h, sensor_time_constant_s)
        flange[k], winding[k], housing[k] = lag, tw, ts
    return Replay(flange, winding, housing)


def unit_for(values: ThermalValues, datasheet: MotorParams, factor: float) -> MotorUnit:
    """The simulator's motor unit for these values (through the motor record)."""
    return motor_unit(values.motor(datasheet, factor), factor)


def first_reading_c(signals: MotorSignals, segment: Segment) -> float:
    """The first flange reading (the start temperature's prior), else the ambient."""
    finite = signals.flange_c[np.isfinite(signals.flange_c)]
    return float(finite[0]) if finite.size else float(segment.ambient_c[0])


def slow_time_constant_s(unit: MotorUnit) -> float:
    """The network's slow time constant at rest [s] (the housing mode)."""
    slow = thermal.time_constants_s(unit.thermal)[1]
    return slow if math.isfinite(slow) else math.inf
