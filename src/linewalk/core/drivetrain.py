"""Binds the parameter records into the plain numbers the plant and controllers use.

A thin, frozen layer: every value here is derived from the presets; nothing is stored twice.
"""

from __future__ import annotations

from dataclasses import dataclass

from linewalk.core.models.motor import winding_resistance_ohm
from linewalk.core.models.robot import effective_mass_kg
from linewalk.core.models.thermal import ThermalNetwork
from linewalk.core.params.records import GearheadParams, MotorParams, RobotParams


@dataclass(frozen=True, slots=True)
class MotorUnit:
    """One wheel drive: motor constants and its thermal network as mounted."""

    torque_constant_n_m_per_a: float  # also k_e in V·s/rad
    resistance_ref_ohm: float
    reference_temperature_c: float
    temperature_coefficient_per_k: float
    inductance_h: float
    friction_torque_n_m: float
    max_winding_temperature_c: float
    no_load_current_a: float
    thermal: ThermalNetwork

    def resistance_ohm(self, winding_temperature_c: float) -> float:
        """R(T_w) [Ω] (eq. 1)."""
        return winding_resistance_ohm(
            winding_temperature_c,
            self.resistance_ref_ohm,
            self.reference_temperature_c,
            self.temperature_coefficient_per_k,
        )


def motor_unit(
    motor: MotorParams, housing_ambient_factor: float = 1.0, thermal_scale: float = 1.0
) -> MotorUnit:
    """Build a :class:`MotorUnit`; ``housing_ambient_factor`` gives R_th2,mod = factor·R_th2.

    ``thermal_scale`` scales every thermal resistance and capacity (used to study a controller
    whose model is wrong; 1.0 for the true plant)."""
    r1 = motor.thermal_resistance_winding_housing_k_per_w * thermal_scale
    r2 = motor.thermal_resistance_housing_ambient_k_per_w * thermal_scale
    network = ThermalNetwork(
        resistance_ref_ohm=motor.terminal_resistance_ohm,
        reference_temperature_c=motor.reference_temperature_c,
        temperature_coefficient_per_k=motor.copper_temperature_coefficient_per_k,
        winding_housing_resistance_k_per_w=r1,
        housing_ambient_resistance_k_per_w=r2 * housing_ambient_factor,
        winding_capacity_j_per_k=motor.winding_heat_capacity_j_per_k * thermal_scale,
        housing_capacity_j_per_k=motor.housing_heat_capacity_j_per_k * thermal_scale,
    )
    return MotorUnit(
        torque_constant_n_m_per_a=motor.torque_constant_n_m_per_a,
        resistance_ref_ohm=motor.terminal_resistance_ohm,
        reference_temperature_c=motor.reference_temperature_c,
        temperature_coefficient_per_k=motor.copper_temperature_coefficient_per_k,
        inductance_h=motor.terminal_inductance_h,
        friction_torque_n_m=motor.friction_torque_n_m,
        max_winding_temperature_c=motor.max_winding_temperature_c,
        no_load_current_a=motor.no_load_current_a,
        thermal=network,
    )


@dataclass(frozen=True, slots=True)
class Drivetrain:
    """Robot-level constants shared by the plant and the model-based controllers."""

    robot: RobotParams
    gearhead: GearheadParams
    front: MotorUnit
    rear: MotorUnit
    front_motor: MotorParams
    rear_motor: MotorParams
    effective_mass_kg: float
    motor_speed_per_speed_rad_per_m: float  # ω_m / v = i / r
    housing_air_factor: float = 1.0
    """R_th2 of the networks over the mounted still-air value, for the derated ratings: the
    wind's factor of a ``[weather]`` table's design point (:mod:`linewalk.core.weather.air`)"""

    @classmethod
    def build(
        cls,
        robot: RobotParams,
        front_motor: MotorParams,
        rear_motor: MotorParams,
        gearhead: GearheadParams,
        thermal_scale: float = 1.0,
    ) -> Drivetrain:
        factor = robot.housing_ambient_thermal_resistance_factor
        return cls(
            robot=robot,
            gearhead=gearhead,
            front=motor_unit(front_motor, factor, thermal_scale),
            rear=motor_unit(rear_motor, factor, thermal_scale),
            front_motor=front_motor,
            rear_motor=rear_motor,
            effective_mass_kg=effective_mass_kg(
                robot.mass_kg,
                robot.wheel_radius_m,
                robot.wheel_inertia_kg_m2,
                (front_motor.rotor_inertia_kg_m2, rear_motor.rotor_inertia_kg_m2),
                gearhead.ratio,
            ),
            motor_speed_per_speed_rad_per_m=gearhead.ratio / robot.wheel_radius_m,
        )
