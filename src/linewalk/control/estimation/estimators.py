"""Winding-temperature estimators that run on the robot from its sensors."""

from __future__ import annotations

import math

from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.models.channels import chopper_waveform, rear_rms_from_mean_a
from linewalk.core.models.motor import winding_resistance_coefficients


def steady_winding_from_flange_c(
    unit: MotorUnit, flange_c: float, current_rms_a: float, no_load_loss_w: float
) -> float:
    """The paper's mapping: winding temperature from the flange one in steady state [°C].

    T_w − T_f = R_th1·(R(T_w)·I² + P_0), solved exactly for the affine R(T_w).
    """
    net = unit.thermal
    r1 = net.winding_housing_resistance_k_per_w
    r_0, r_per_k = winding_resistance_coefficients(
        net.resistance_ref_ohm, net.reference_temperature_c, net.temperature_coefficient_per_k
    )
    i2 = current_rms_a * current_rms_a
    slope = r1 * r_per_k * i2
    if slope >= 1.0:
        return math.inf
    offset = r_0 * i2
    return (flange_c + r1 * (offset + no_load_loss_w)) / (1.0 - slope)


class PaperMappingEstimator:
    """Section 5 of the paper: flange sensors → winding temperatures by the steady-state mapping.

    The rear channel's RMS current follows from the measured mean current and the commanded
    duty through the chopper waveform model. A missing (NaN) sample keeps the last valid one.
    """

    def __init__(self, drivetrain: Drivetrain) -> None:
        self.dt = drivetrain
        self._flange = [math.nan, math.nan]
        chop = drivetrain.robot.brake_chopper
        self._period = 1.0 / chop.pwm_frequency_hz

    def _rms_rear(self, command: Command, mean_a: float, winding_c: float) -> float:
        if command.mode is not Mode.BRAKE or command.rear_duty <= 0.0:
            return mean_a
        loop = self.dt.rear.resistance_ohm(winding_c) + self.dt.robot.brake_chopper.resistance_ohm
        duty = min(
            command.rear_duty, self.dt.robot.brake_chopper.max_duty
        )  # what the plant applies
        wave = chopper_waveform(duty, self.dt.rear.inductance_h / loop, self._period)
        return rear_rms_from_mean_a(mean_a, wave)

    def step(self, t_s: float, command: Command, m: Measurement) -> WindingEstimate:
        for idx, value in enumerate((m.flange_temperature_front_c, m.flange_temperature_rear_c)):
            if math.isfinite(value):
                self._flange[idx] = value
        ff, fr = self._flange
        if not math.isfinite(ff):
            ff = m.ambient_temperature_c
        if not math.isfinite(fr):
            fr = m.ambient_temperature_c
        omega = self.dt.motor_speed_per_speed_rad_per_m * abs(m.speed_m_per_s)
        p0f = self.dt.front.friction_torque_n_m * omega
        p0r = self.dt.rear.friction_torque_n_m * omega
        tw_front = steady_winding_from_flange_c(self.dt.front, ff, m.armature_current_front_a, p0f)
        rms_rear = self._rms_rear(command, m.armature_current_rear_a, fr)
        tw_rear = steady_winding_from_flange_c(self.dt.rear, fr, rms_rear, p0r)
        return WindingEstimate(tw_front, tw_rear, ff, fr)
