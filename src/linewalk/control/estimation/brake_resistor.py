"""The controller's estimate of the brake resistor's temperature: the plant's lumped node
(:mod:`linewalk.core.models.brake_resistor`) run on what the robot knows.

The heat of a step is R_Z·I_rms² of the rear chopper: the duty the controller applied, the mean
rear current it measured and the chopper's waveform (its time constant L/(R(T_w) + R_Z) at the
estimated rear winding) give the RMS current, as the paper's mapping estimator does for the
winding. Outside unpowered braking (servo, hold) R_Z carries no current. The ambient is the
measured air; the node starts at the first measurement's air (or the hotter flange reading: a
robot that starts warm starts its resistor warm too).
"""

from __future__ import annotations

import math

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, Measurement, Mode
from linewalk.core.models import brake_resistor
from linewalk.core.models.channels import chopper_waveform, rear_rms_from_mean_a


class BrakeResistorEstimator:
    """``step(dt, applied, measurement, winding_rear_c) -> temperature [°C]``."""

    def __init__(self, drivetrain: Drivetrain) -> None:
        self.dt = drivetrain
        chop = drivetrain.robot.brake_chopper
        self.node = brake_resistor.node_of(chop)
        self._period = 1.0 / chop.pwm_frequency_hz
        self.temperature_c = math.nan
        self.power_w = 0.0

    def start(self, m: Measurement) -> None:
        """Begin at the measured air (or the hotter flange) unless begun already."""
        if math.isfinite(self.temperature_c):
            return
        readings = (m.flange_temperature_front_c, m.flange_temperature_rear_c)
        self.temperature_c = max(
            [m.ambient_temperature_c, *(r for r in readings if math.isfinite(r))]
        )

    def power_w_of(self, applied: Command, m: Measurement, winding_rear_c: float) -> float:
        """R_Z·I_rms² [W] of the step that ``applied`` drove and ``m`` measured."""
        if applied.mode is not Mode.BRAKE or applied.rear_duty <= 0.0:
            return 0.0
        chop = self.dt.robot.brake_chopper
        loop = self.dt.rear.resistance_ohm(winding_rear_c) + chop.resistance_ohm
        duty = min(applied.rear_duty, chop.max_duty)  # what the plant applies
        wave = chopper_waveform(duty, self.dt.rear.inductance_h / loop, self._period)
        rms = rear_rms_from_mean_a(abs(m.armature_current_rear_a), wave)
        return chop.resistance_ohm * rms * rms

    def step(self, dt_s: float, applied: Command, m: Measurement, winding_rear_c: float) -> float:
        """Advance the node over the step ``applied`` drove (ending at ``m``); its temperature."""
        self.start(m)
        self.power_w = self.power_w_of(applied, m, winding_rear_c)
        self.temperature_c = brake_resistor.step_power_c(
            self.node, self.temperature_c, self.power_w, m.ambient_temperature_c, dt_s
        )
        return self.temperature_c
