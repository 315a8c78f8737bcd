"""Parameter records for motors, gearheads, the robot and the ground wire (SI, temperatures in °C).

Derived values (heat capacities from time constants, the back-EMF constant from the speed
constant) are properties computed from the stored inputs, never stored beside them.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from linewalk.core.params.base import Record, check
from linewalk.core.units import GRAVITY_M_PER_S2

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class MotorParams(Record):
    """A brushed DC motor as its datasheet describes it (values converted to SI)."""

    name: str
    source: str = Field(min_length=1, description="datasheet, edition and date")
    estimates: tuple[str, ...] = Field(default=(), strict=False)  # a TOML array
    nominal_voltage_v: Positive
    terminal_resistance_ohm: Positive
    reference_temperature_c: Finite = 25.0
    copper_temperature_coefficient_per_k: Positive = 0.0039
    terminal_inductance_h: Positive
    torque_constant_n_m_per_a: Positive
    speed_constant_rad_per_s_per_v: Positive
    no_load_speed_rad_per_s: Positive
    no_load_current_a: NonNegative
    nominal_speed_rad_per_s: Positive
    nominal_torque_n_m: Positive
    nominal_current_a: Positive
    rotor_inertia_kg_m2: Positive
    thermal_resistance_winding_housing_k_per_w: Positive
    thermal_resistance_housing_ambient_k_per_w: Positive
    thermal_time_constant_winding_s: Positive
    thermal_time_constant_motor_s: Positive
    max_winding_temperature_c: Finite
    max_speed_rad_per_s: Positive
    mass_kg: Positive

    @property
    def back_emf_constant_v_s_per_rad(self) -> float:
        """k_e [V·s/rad]. In SI k_e = k_t exactly (energy conservation); the sheet's speed
        constant differs from 1/k_t only by rounding and is used for a consistency check."""
        return self.torque_constant_n_m_per_a

    @property
    def winding_heat_capacity_j_per_k(self) -> float:
        """C_w = τ_w / R_th1 [J/K] (the usual datasheet approximation)."""
        return (
            self.thermal_time_constant_winding_s / self.thermal_resistance_winding_housing_k_per_w
        )

    @property
    def housing_heat_capacity_j_per_k(self) -> float:
        """C_s = τ_s / R_th2 [J/K]."""
        return self.thermal_time_constant_motor_s / self.thermal_resistance_housing_ambient_k_per_w

    @property
    def friction_torque_n_m(self) -> float:
        """No-load (friction + iron) torque k_t·I_0 [N·m], taken as independent of speed."""
        return self.torque_constant_n_m_per_a * self.no_load_current_a

    @model_validator(mode="after")
    def _consistent(self) -> MotorParams:
        k_t = self.torque_constant_n_m_per_a
        k_e = 1.0 / self.speed_constant_rad_per_s_per_v
        check(
            abs(k_t - k_e) <= 0.05 * k_t,
            "speed_constant_rad_per_s_per_v",
            self.speed_constant_rad_per_s_per_v,
            f"about 1/torque_constant = {1.0 / k_t:.4g} rad/s/V (k_t and k_e agree in SI)",
        )
        check(
            self.nominal_speed_rad_per_s <= self.no_load_speed_rad_per_s,
            "nominal_speed_rad_per_s",
            self.nominal_speed_rad_per_s,
            f"at most no_load_speed_rad_per_s = {self.no_load_speed_rad_per_s} rad/s",
        )
        check(
            self.max_winding_temperature_c > self.reference_temperature_c,
            "max_winding_temperature_c",
            self.max_winding_temperature_c,
            f"above reference_temperature_c = {self.reference_temperature_c} °C",
        )
        return self


class HousingParams(Record):
    """A motor housing as the cylinder that exchanges heat with the air and the sun
    (:mod:`linewalk.core.models.housing`): lateral surface only, axis horizontal."""

    name: str
    source: str = Field(min_length=1, description="drawing or datasheet, or what was estimated")
    estimates: tuple[str, ...] = Field(default=(), strict=False)  # a TOML array
    diameter_m: Positive
    length_m: Positive
    emissivity: Fraction
    """thermal (long-wave) emissivity ε_s of the surface, CIGRE TB 601 eq. 27"""
    solar_absorptivity: Fraction
    """solar absorptivity α_s of the surface, CIGRE TB 601 eq. 8"""


class GearheadParams(Record):
    """Planetary gearhead; efficiency is applied in the direction of power flow."""

    name: str
    source: str = Field(min_length=1)
    estimates: tuple[str, ...] = Field(default=(), strict=False)  # a TOML array
    ratio: Annotated[float, Field(ge=1.0, allow_inf_nan=False)]
    efficiency: Fraction
    back_driving_efficiency: Fraction
    max_continuous_torque_n_m: Positive
    max_input_speed_rad_per_s: Positive
    mass_kg: Positive


class BatteryParams(Record):
    """Li-ion pack: open-circuit voltage linear in SOC between two cell voltages, series R_s."""

    cells_in_series: Annotated[int, Field(ge=1)]
    capacity_ah: Positive
    cell_voltage_empty_v: Positive = 3.3
    cell_voltage_full_v: Positive = 4.15
    internal_resistance_ohm: Positive
    initial_state_of_charge: Unit = 0.8
    min_state_of_charge: Unit = 0.05
    max_state_of_charge: Unit = 0.98
    max_charge_current_a: Positive
    max_discharge_current_a: Positive

    @model_validator(mode="after")
    def _consistent(self) -> BatteryParams:
        check(
            self.cell_voltage_empty_v < self.cell_voltage_full_v,
            "cell_voltage_empty_v",
            self.cell_voltage_empty_v,
            f"below cell_voltage_full_v = {self.cell_voltage_full_v} V",
        )
        check(
            self.min_state_of_charge < self.max_state_of_charge,
            "min_state_of_charge",
            self.min_state_of_charge,
            f"below max_state_of_charge = {self.max_state_of_charge}",
        )
        check(
            self.min_state_of_charge <= self.initial_state_of_charge <= self.max_state_of_charge,
            "initial_state_of_charge",
            self.initial_state_of_charge,
            f"within [{self.min_state_of_charge}, {self.max_state_of_charge}]",
        )
        return self


class RegenConverterParams(Record):
    """Front channel: DC-DC converter that draws a controlled current from the braking motor.

    Loss model: a forward drop ``forward_voltage_v`` and a conduction resistance in series with
    the converter input, then a constant switching efficiency on the power that remains.
    """

    forward_voltage_v: NonNegative
    conduction_resistance_ohm: NonNegative
    efficiency: Fraction
    max_input_current_a: Positive


class ServoAmplifierParams(Record):
    """4-quadrant servo amplifier (speed-control mode): braking power goes back to the battery."""

    efficiency: Fraction
    max_current_a: Positive
    speed_time_constant_s: Positive
    regenerative_braking: bool = False  # False: braking energy goes to the amplifier's shunt


class BrakeChopperParams(Record):
    """Rear channel: R_Z switched in series with the motor by a plain PWM switch (no freewheel).

    The ``resistor_*`` fields are R_Z's lumped thermal node (:mod:`linewalk.core.models.brake_resistor`).
    Their defaults, which a robot file without them gets, are a 50 W aluminium-housed wirewound
    resistor (TE HSA50 / Arcol HS50 style) mounted in free air: 20 W free-air rating derating to
    zero at 200 °C gives R_th = (200 − 25)/20 = 8.75 K/W; docs/models.md lists the figures."""

    resistance_ohm: Positive
    pwm_frequency_hz: Positive
    resistor_power_rating_w: Positive
    max_duty: Fraction = 0.98
    resistor_thermal_resistance_k_per_w: Positive = 8.75
    """the resistor to the air as mounted (free air: (200 − 25 °C)/20 W)"""
    resistor_heat_capacity_j_per_k: Positive = 40.0
    """ESTIMATE: ~45 g of aluminium housing, ceramic former and wire (~0.9 J/(g·K))"""
    resistor_temperature_coefficient_per_k: Annotated[
        float, Field(ge=-1.0e-3, le=1.0e-3, allow_inf_nan=False)
    ] = 1.0e-4
    """α of R_Z(T) = R_25·(1 + α·(T − 25 °C)); Arcol HS: 100 ppm/K standard below 1 kΩ"""
    resistor_max_temperature_c: Finite = 200.0
    """the hottest the resistor may run: where its dissipation derates to zero (datasheet)"""
    resistance_follows_temperature: bool = False
    """True: the plant's chopper uses R_Z(T) (its figures change); False: R_Z = R_25"""

    @model_validator(mode="after")
    def _consistent(self) -> BrakeChopperParams:
        check(
            RESISTOR_LIMIT_RANGE_C[0]
            < self.resistor_max_temperature_c
            <= RESISTOR_LIMIT_RANGE_C[1],
            "resistor_max_temperature_c",
            self.resistor_max_temperature_c,
            f"above {RESISTOR_LIMIT_RANGE_C[0]:g} °C (the resistance's reference temperature) and"
            f" at most {RESISTOR_LIMIT_RANGE_C[1]:g} °C (aluminium-housed wirewound resistors"
            " derate to zero at 200-250 °C)",
        )
        return self


#: the band a brake resistor's temperature limit must lie in [°C]
RESISTOR_LIMIT_RANGE_C = (25.0, 350.0)


class FlangeSensorParams(Record):
    """Temperature sensor on a motor flange (e.g. a 1-Wire DS18B20 glued to the aluminium)."""

    resolution_k: NonNegative
    noise_std_k: NonNegative
    time_constant_s: NonNegative
    sample_period_s: Positive


class WindingThermometerParams(Record):
    """Resistance thermometry of the windings while clamped (:mod:`linewalk.core.models.thermometer`):
    test currents I and 2·I, terminal voltages read with a resolution and noise."""

    test_current_a: Positive = 1.0
    voltage_resolution_v: NonNegative = 1.0e-3
    voltage_noise_std_v: NonNegative = 0.5e-3
    sample_period_s: Positive = 10.0
    brush_voltage_drop_v: NonNegative = 0.3
    """graphite brushes' contact drop (ESTIMATE; it cancels in the two-current reading)"""


class SensorAccuracyParams(Record):
    """How far the robot's sensors may read off the truth, one standard deviation each: the
    priors of ``linewalk calibrate``'s nuisance parameters (:mod:`linewalk.running.calibrate`).
    A value of 0 states the sensor exactly calibrated: that nuisance parameter is not fitted.

    The ambient offset is the one of the ambient temperature the log holds (or
    ``--ambient-c``), fitted in each motor's fit; the others are per motor (its flange sensor
    and its armature-current measurement). A current reading is (1 + gain)·I + offset (+ noise).
    """

    ambient_offset_std_k: NonNegative = 1.0
    flange_offset_std_k: NonNegative = 0.25
    current_gain_std: Annotated[float, Field(ge=0.0, le=0.5, allow_inf_nan=False)] = 0.0
    """relative (0.02: 2 %). 0 (the default): the fitted values are relative to the robot's own
    current measurement; the flange cannot tell a gain from the thermal values (an exact
    scaling, docs/calibration.md), so a stated σ widens their intervals by ≈ 2σ"""
    current_offset_std_a: NonNegative = 0.01
    current_noise_std_a: Positive = 0.02
    """one current reading's noise: the weight of the rear chopper's current readings"""


class MotorToleranceParams(Record):
    """How far each motor's thermal values may be from the motor files' (relative, the same for
    both motors): the band of the online learning (:mod:`linewalk.control.estimation.learning`).
    The band is ±tolerance around the file's value; the learning's prior is one standard
    deviation of half the band (the band is the prior's 2σ), its learned values are clamped to
    the band, and a value at the band's edge raises ``model_mismatch``. Missing (the defaults):
    ±20 % on the housing path (R_th2), ±10 % on the winding path (R_th1), the spread of units
    and mountings issue 22 measured."""

    housing_path: Annotated[float, Field(gt=0.0, lt=1.0, allow_inf_nan=False)] = 0.2
    """R_th2, housing to ambient (mounting, wind shadow) [-]"""
    winding_path: Annotated[float, Field(gt=0.0, lt=1.0, allow_inf_nan=False)] = 0.1
    """R_th1, winding to housing (unit to unit) [-]"""


class ClampParams(Record):
    """Pressing mechanism that holds the robot at rest on the wire during a stop."""

    max_engage_speed_m_per_s: Positive


class RobotParams(Record):
    """The whole robot: body, wheels, drive train presets by name, power electronics."""

    name: str
    source: str = Field(min_length=1)
    estimates: tuple[str, ...] = Field(default=(), strict=False)  # a TOML array
    mass_kg: Positive
    wheel_radius_m: Positive
    wheel_inertia_kg_m2: NonNegative
    wheelbase_m: Positive
    centre_of_mass_below_wire_m: NonNegative
    rolling_resistance_coefficient: Annotated[float, Field(ge=0.0, lt=0.5, allow_inf_nan=False)]
    drag_area_m2: NonNegative
    air_density_kg_per_m3: NonNegative = 1.2
    auxiliary_power_w: NonNegative
    descent_speed_m_per_s: Positive
    servo_speed_m_per_s: Positive
    max_speed_m_per_s: Positive
    front_motor: str
    rear_motor: str
    gearhead: str
    encoder_max_temperature_c: Finite = 85.0
    wheel_adhesion_coefficient: Annotated[float, Field(gt=0.0, le=2.0, allow_inf_nan=False)] = 0.6
    """wheel-on-wire friction coefficient μ (ESTIMATE: polyurethane V-groove on stranded
    steel; no published figure found)"""
    housing_ambient_thermal_resistance_factor: Annotated[
        float, Field(gt=0.0, le=5.0, allow_inf_nan=False)
    ] = 1.0
    housing: str = "re40"
    """the motors' housing preset (``housing-*.toml``), the cylinder a mission's ``[weather]``
    cools and heats (:mod:`linewalk.core.models.housing`)"""
    battery: BatteryParams
    regen_converter: RegenConverterParams
    servo_amplifier: ServoAmplifierParams
    brake_chopper: BrakeChopperParams
    flange_sensor: FlangeSensorParams
    clamp: ClampParams
    winding_thermometer: WindingThermometerParams | None = None
    """optional: read the windings' resistance during clamped holds (none: no such routine)"""
    sensor_accuracy: SensorAccuracyParams = SensorAccuracyParams()
    """the sensors' accuracy, the calibration's priors (defaults: ESTIMATES, see the record)"""
    motor_tolerance: MotorToleranceParams = MotorToleranceParams()
    """``[motor_tolerance]``: the band the motors' thermal values are learned in (defaults:
    ±20 % housing path, ±10 % winding path; see the record)"""

    @model_validator(mode="after")
    def _consistent(self) -> RobotParams:
        for name in ("descent_speed_m_per_s", "servo_speed_m_per_s"):
            value = getattr(self, name)
            check(
                value <= self.max_speed_m_per_s,
                name,
                value,
                f"at most max_speed_m_per_s = {self.max_speed_m_per_s} m/s",
            )
        check(
            self.clamp.max_engage_speed_m_per_s < self.descent_speed_m_per_s,
            "clamp.max_engage_speed_m_per_s",
            self.clamp.max_engage_speed_m_per_s,
            f"below descent_speed_m_per_s = {self.descent_speed_m_per_s} m/s",
        )
        return self


class WireParams(Record):
    """A stranded ground wire (earth wire) as its vendor's table describes it (SI).

    The strand's cross-section is that of its wires, n·π·d²/4; its axial stiffness EA uses the
    table's modulus of elasticity for the whole strand (which, for stranded wire, is below the
    steel's own ≈ 200 GPa because the helical wires straighten a little under tension).
    """

    name: str
    source: str = Field(min_length=1, description="vendor table or standard, edition and date")
    estimates: tuple[str, ...] = Field(default=(), strict=False)  # a TOML array
    strand_count: Annotated[int, Field(ge=1)]
    strand_diameter_m: Positive
    mass_kg_per_m: Positive
    elastic_modulus_pa: Positive
    thermal_expansion_coefficient_per_k: NonNegative
    rated_strength_n: Positive

    @property
    def cross_section_area_m2(self) -> float:
        """Steel area of the strand n·π·d²/4 [m²]."""
        return self.strand_count * 0.25 * math.pi * self.strand_diameter_m**2

    @property
    def axial_stiffness_n(self) -> float:
        """EA [N]: tension per unit strain."""
        return self.elastic_modulus_pa * self.cross_section_area_m2

    @property
    def weight_n_per_m(self) -> float:
        """Weight per metre w = m·g [N/m]."""
        return self.mass_kg_per_m * GRAVITY_M_PER_S2

    @model_validator(mode="after")
    def _consistent(self) -> WireParams:
        density = self.mass_kg_per_m / self.cross_section_area_m2
        check(
            5000.0 <= density <= 9000.0,
            "mass_kg_per_m",
            self.mass_kg_per_m,
            f"a mass per metre that makes the strand's density 5000-9000 kg/m³ (steel ≈ 7850; "
            f"this gives {density:.0f} kg/m³ with {self.strand_count} wires of "
            f"{self.strand_diameter_m} m)",
        )
        stress = self.rated_strength_n / self.cross_section_area_m2
        check(
            stress <= 3.0e9,
            "rated_strength_n",
            self.rated_strength_n,
            f"at most 3 GPa on the strand's area ({stress / 1e9:.3g} GPa here)",
        )
        return self
