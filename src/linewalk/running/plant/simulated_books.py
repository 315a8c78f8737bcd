"""The simulated plant's books after each step's mechanics and electrics: the battery, the
motors' thermal networks, the flange sensors and the battery's open-circuit voltage
(:class:`linewalk.running.plant.simulated.SimulatedPlant` inherits them)."""

from __future__ import annotations

import random
from typing import TYPE_CHECKING

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Measurement
from linewalk.core.line.section import LineSection
from linewalk.core.models import brake_resistor, thermal, thermometer
from linewalk.core.models.battery import (
    open_circuit_voltage_v,
    state_of_charge_after,
)
from linewalk.core.models.channels import (
    battery_current_for_power_a,
)
from linewalk.core.models.sensors import lag_update, quantise
from linewalk.running.plant.records import EnergyFlows, PlantState, StepFlows

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir


class PlantBooks:
    """The battery, heat and sensor updates of :class:`~linewalk.running.plant.simulated.SimulatedPlant`,
    on its drivetrain, state and step results (set by the plant)."""

    dt: Drivetrain
    state: PlantState
    ambient_c: float
    air: MotorAir | None
    _rng: random.Random
    _resistor: brake_resistor.ResistorNode
    _w_per_v: float
    _pending_battery_j: float
    _last_voltage_v: float
    _wire_j: float
    line: LineSection
    geometry: tuple[int, float, float, float]
    last: StepFlows

    def _battery_ocv(self) -> float:
        b = self.dt.robot.battery
        return open_circuit_voltage_v(
            self.state.state_of_charge,
            b.cells_in_series,
            b.cell_voltage_empty_v,
            b.cell_voltage_full_v,
        )

    def _wire(self, flows: EnergyFlows, position_m: float) -> None:
        """Book the change of the energy the robot's weight stores in the wire (0 unloaded)."""
        wire_j = self.line.wire_energy_at(position_m)
        flows.wire_stored_j += wire_j - self._wire_j
        self._wire_j = wire_j

    def measure(self, t_s: float) -> Measurement:
        """Sensor readings now (also used for the initial measurement)."""
        s = self.state
        slope = self.geometry[2]
        return Measurement(
            time_s=t_s,
            position_m=s.position_m,
            speed_m_per_s=s.speed_m_per_s,
            slope_angle_rad=slope,
            flange_temperature_front_c=s.sample_front_c,
            flange_temperature_rear_c=s.sample_rear_c,
            flange_sample_time_front_s=s.sample_time_front_s,
            flange_sample_time_rear_s=s.sample_time_rear_s,
            armature_current_front_a=self.last.current_front_a,
            armature_current_rear_a=self.last.current_rear_a,
            battery_voltage_v=self._last_voltage_v,
            state_of_charge=s.state_of_charge,
            ambient_temperature_c=self.ambient_c if self.air is None else self.air.ambient_c(t_s),
            clamped=s.clamped,
            winding_reading_front_c=s.winding_reading_front_c,
            winding_reading_rear_c=s.winding_reading_rear_c,
            winding_reading_time_s=s.winding_reading_time_s,
        )

    # ------------------------------------------------------------------ battery, heat, sensors
    def _battery(self, out: StepFlows, h: float) -> None:
        b = self.dt.robot.battery
        aux_j = self.dt.robot.auxiliary_power_w * h
        out.flows.auxiliary_j += aux_j
        terminal_j = self._pending_battery_j - aux_j  # > 0 charging
        self._pending_battery_j = 0.0
        ocv = self._battery_ocv()
        current = battery_current_for_power_a(terminal_j / h, ocv, b.internal_resistance_ohm)
        chemical_j = ocv * current * h
        out.flows.battery_internal_loss_j += b.internal_resistance_ohm * current * current * h
        if chemical_j >= 0.0:
            out.flows.battery_stored_j += chemical_j
        else:
            out.flows.battery_discharged_j -= chemical_j
        out.power_to_battery_w = chemical_j / h
        self._last_voltage_v = ocv + b.internal_resistance_ohm * current
        self.state.state_of_charge = state_of_charge_after(
            self.state.state_of_charge, current, h, b.capacity_ah
        )

    def _thermal(
        self, out: StepFlows, h: float, distance: float, slope: float = 0.0, t_s: float = 0.0
    ) -> None:
        s = self.state
        w = self._w_per_v * distance / h  # mean motor speed over the step
        front, rear = self.dt.front, self.dt.rear
        # the electrical side used R at the step's start; the thermal side integrates R(T(t))
        net_front, ambient_front = self._network(
            front.thermal, s.housing_front_c, distance, h, slope, t_s
        )
        res = thermal.step(
            net_front,
            s.winding_front_c,
            s.housing_front_c,
            out.current_rms_front_a,
            ambient_front,
            h,
            front.friction_torque_n_m * w,
        )
        s.winding_front_c, s.housing_front_c = res.winding_temperature_c, res.housing_temperature_c
        out.flows.copper_loss_front_j = res.copper_loss_j
        net_rear, ambient_rear = self._network(
            rear.thermal, s.housing_rear_c, distance, h, slope, t_s
        )
        res = thermal.step(
            net_rear,
            s.winding_rear_c,
            s.housing_rear_c,
            out.current_rms_rear_a,
            ambient_rear,
            h,
            rear.friction_torque_n_m * w,
        )
        s.winding_rear_c, s.housing_rear_c = res.winding_temperature_c, res.housing_temperature_c
        out.flows.copper_loss_rear_j = res.copper_loss_j
        self._resistor_heat(out, h, t_s)

    def _resistor_heat(self, out: StepFlows, h: float, t_s: float) -> None:
        """The brake resistor's node over the step: the chopper's dissipation of the step held,
        the air's temperature at its start as ambient (no sun, no wind: the part sits inside
        the robot's body)."""
        air_c = self.ambient_c if self.air is None else self.air.ambient_c(t_s)
        self.state.brake_resistor_c = brake_resistor.step_power_c(
            self._resistor, self.state.brake_resistor_c, out.power_brake_resistor_w, air_c, h
        )

    def _network(
        self,
        net: thermal.ThermalNetwork,
        housing_c: float,
        distance: float,
        h: float,
        slope: float,
        t_s: float,
    ) -> tuple[thermal.ThermalNetwork, float]:
        """The network and the ambient of this step: the weather at its start (wind on the
        housing at the step's mean speed, sun as the sol-air ambient), or today's constants."""
        if self.air is None:
            return net, self.ambient_c
        return self.air.network(t_s, net, housing_c, distance / h, slope)

    def _sensors(self, t_s: float, h: float) -> None:
        s = self.state
        p = self.dt.robot.flange_sensor
        s.sensor_lag_front_c = lag_update(
            s.sensor_lag_front_c, s.housing_front_c, h, p.time_constant_s
        )
        s.sensor_lag_rear_c = lag_update(
            s.sensor_lag_rear_c, s.housing_rear_c, h, p.time_constant_s
        )
        if t_s + 1e-9 >= s.next_sample_s:
            noise = p.noise_std_k
            s.sample_front_c = quantise(
                s.sensor_lag_front_c + self._rng.gauss(0.0, noise), p.resolution_k
            )
            s.sample_rear_c = quantise(
                s.sensor_lag_rear_c + self._rng.gauss(0.0, noise), p.resolution_k
            )
            s.sample_time_front_s = t_s
            s.sample_time_rear_s = t_s
            s.next_sample_s = max(s.next_sample_s + p.sample_period_s, t_s)
        if self.dt.robot.winding_thermometer is not None:
            self._winding_thermometer(t_s)

    def _winding_thermometer(self, t_s: float) -> None:
        """Readings of both windings every sample period while clamped (at rest, no EMF)."""
        s = self.state
        p = self.dt.robot.winding_thermometer
        assert p is not None
        if not s.clamped:
            s.next_winding_reading_s = -float("inf")
            return
        if t_s + 1e-9 < s.next_winding_reading_s:
            return
        noise = p.voltage_noise_std_v
        readings = []
        for unit, winding in ((self.dt.front, s.winding_front_c), (self.dt.rear, s.winding_rear_c)):
            readings.append(
                thermometer.reading_c(
                    winding,
                    p.test_current_a,
                    p.brush_voltage_drop_v,
                    p.voltage_resolution_v,
                    self._rng.gauss(0.0, noise),
                    self._rng.gauss(0.0, noise),
                    unit.resistance_ref_ohm,
                    unit.reference_temperature_c,
                    unit.temperature_coefficient_per_k,
                )
            )
        s.winding_reading_front_c, s.winding_reading_rear_c = readings
        s.winding_reading_time_s = t_s
        s.next_winding_reading_s = t_s + p.sample_period_s
