"""The simulated robot on the wire: the plant side of the step interface.

Each step holds the command constant and integrates, exactly for the model as stated:
- motion: m_eff·dv/dt = α − β·v (gravity, rolling at the step's mid-point slope, drag
  linearised about v0, constant front current, rear current ∝ v) → exponential solution;
  in servo mode the speed loop is first order with the amplifier's time constant and the
  currents are constant over the step (constant acceleration);
- electrics from the channel models in :mod:`linewalk.core.models.channels` at R(T_w) of the step's
  start;
- each motor's two-node thermal network exactly (:mod:`linewalk.core.models.thermal`);
- flange sensors with lag, sample period, noise and resolution.
Every energy flow of the step, a loaded wire's stored energy included, is in :class:`EnergyFlows`.
"""

from __future__ import annotations

__all__ = ["EnergyFlows", "PlantState", "SimulatedPlant", "StepFlows"]  # the records: records.py

import math
import random
from typing import NamedTuple

from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.interface import Command, Measurement, Mode
from linewalk.core.line.section import LineSection
from linewalk.core.models import brake_resistor
from linewalk.core.models.battery import charge_acceptance_power_w
from linewalk.core.models.channels import (
    ChopperWaveform,
    charge_limited_current_a,
    chopper_waveform,
    front_current_limit_a,
)
from linewalk.core.models.gearhead import braking_force_n, braking_force_per_shaft_torque_per_m
from linewalk.core.models.robot import normal_loads_n, rolling_resistance_n
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.running.plant import simulated_books as books
from linewalk.running.plant.motion import exp_motion, servo_current
from linewalk.running.plant.records import EnergyFlows, PlantState, StepFlows
from linewalk.running.plant.simulated_books import PlantBooks


class RearChopper(NamedTuple):
    """The rear chopper over one braking step: the duty, its waveform, the peak current per
    speed [A·s/m], the mean current per speed [A·s/m], the wheel force per speed [N·s/m] and the
    friction's force [N]."""

    duty: float
    wave: ChopperWaveform
    peak_per_speed: float
    mean_per_speed_a: float
    force_per_speed: float
    friction_n: float


class SimulatedPlant(PlantBooks):
    """Robot + line + ambient. ``step(t, dt, command)`` returns the sensors' measurement."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        line: LineSection,
        ambient_temperature_c: float,
        initial_speed_m_per_s: float = 0.0,
        initial_temperature_c: float | None = None,
        seed: int = 0,
        air: books.MotorAir | None = None,
    ) -> None:
        self.dt = drivetrain
        self.line = line
        self.air = air  # weather on the motors over time; None: the constant ambient, still air
        self.ambient_c = ambient_temperature_c if air is None else air.ambient_c(0.0)
        robot = drivetrain.robot
        t0 = self.ambient_c if initial_temperature_c is None else initial_temperature_c
        self.state = PlantState(
            position_m=0.0,
            speed_m_per_s=initial_speed_m_per_s,
            clamped=initial_speed_m_per_s == 0.0,
            winding_front_c=t0,
            housing_front_c=t0,
            winding_rear_c=t0,
            housing_rear_c=t0,
            state_of_charge=robot.battery.initial_state_of_charge,
            sensor_lag_front_c=t0,
            sensor_lag_rear_c=t0,
            brake_resistor_c=t0,
        )
        self._resistor = brake_resistor.node_of(robot.brake_chopper)
        self.last = StepFlows()
        self._rng = random.Random(seed)
        g = drivetrain.gearhead
        self._eta_back = g.back_driving_efficiency
        self._r = robot.wheel_radius_m
        self._fps = braking_force_per_shaft_torque_per_m(
            g.ratio, g.back_driving_efficiency, robot.wheel_radius_m
        )
        self._w_per_v = drivetrain.motor_speed_per_speed_rad_per_m
        self._m = robot.mass_kg
        self._pitch_arm_m = (robot.wheelbase_m, robot.centre_of_mass_below_wire_m)
        self._weight = robot.mass_kg * GRAVITY_M_PER_S2
        self._m_eff = drivetrain.effective_mass_kg
        self._k_drag = 0.5 * robot.air_density_kg_per_m3 * robot.drag_area_m2
        self._total_m = line.total_arc_length_m
        self._last_voltage_v = self._battery_ocv()
        self.geometry = line.geometry_at(0.0)  # (span, elevation, slope, horizontal) now
        self._wire_j = line.wire_energy_at(0.0)  # energy the robot has stored in the wire now
        self._pending_battery_j = 0.0  # energy the mode step delivers to the battery terminals

    # ------------------------------------------------------------------ step
    def step(self, t_s: float, dt_s: float, command: Command) -> Measurement:
        s = self.state
        out = StepFlows(mode=command.mode)
        v0 = s.speed_m_per_s
        y0 = self.geometry[1]
        mid = min(s.position_m + 0.5 * max(v0, 0.0) * dt_s, self._total_m)
        span_index, _, slope, _ = self.line.geometry_at(mid)
        out.span_index = span_index
        r_front = self.dt.front.resistance_ohm(s.winding_front_c)
        r_rear = self.dt.rear.resistance_ohm(s.winding_rear_c)

        # the robot clamps when slow enough, and at the last tower (its end stop) at any speed
        if command.mode is Mode.HOLD and (
            s.clamped
            or abs(v0) <= self.dt.robot.clamp.max_engage_speed_m_per_s
            or s.position_m >= self._total_m
        ):
            distance, v1 = self._hold(out, v0)
        elif command.mode is Mode.SERVO:
            s.clamped = False
            wheels = self.line.wheel_slopes_at(mid)
            distance, v1 = self._servo(out, command, v0, slope, wheels, r_front, r_rear, dt_s)
        else:
            s.clamped = False
            distance, v1 = self._brake(out, command, v0, slope, r_front, r_rear, dt_s)

        flows = out.flows
        s.position_m = min(s.position_m + distance, self._total_m)
        s.speed_m_per_s = v1
        self.geometry = self.line.geometry_at(s.position_m)
        y1 = self.geometry[1]
        self._wire(flows, s.position_m)
        drop_j = self._weight * (y0 - y1)
        if drop_j >= 0.0:
            flows.potential_released_j += drop_j
        else:
            flows.potential_gained_j -= drop_j
        flows.kinetic_released_j += 0.5 * self._m_eff * (v0 * v0 - v1 * v1)
        self._battery(out, dt_s)
        self._thermal(out, dt_s, distance, slope, t_s)
        self._sensors(t_s + dt_s, dt_s)
        self.last = out
        return self.measure(t_s + dt_s)

    def _hold(self, out: StepFlows, v0: float) -> tuple[float, float]:
        if not self.state.clamped:
            out.flows.clamp_j += 0.5 * self._m_eff * v0 * v0
        self.state.clamped = True
        out.mode = Mode.HOLD
        return 0.0, 0.0

    def _brake(
        self,
        out: StepFlows,
        command: Command,
        v0: float,
        slope: float,
        r_front: float,
        r_rear: float,
        h: float,
    ) -> tuple[float, float]:
        """Unpowered braking over the step: the front's controlled current into the converter,
        the rear's chopper waveform (mean current ∝ speed), the motion m dv/dt = a0 − β·v in
        closed form; books every loss."""
        front, rear = self.dt.front, self.dt.rear
        robot = self.dt.robot
        spinning = v0 > 0.0
        i1 = self._front_brake_current_a(out, command, v0, r_front)
        tf1 = front.friction_torque_n_m if spinning else 0.0
        tf2 = rear.friction_torque_n_m if spinning else 0.0
        f1 = -braking_force_n(i1, self._fps, tf1, front.torque_constant_n_m_per_a)
        chopper = self._rear_chopper(command, r_rear, tf2)
        # motion: m dv/dt = a0 − beta·v
        rolling = rolling_resistance_n(robot.rolling_resistance_coefficient, self._weight, slope)
        gravity = self._weight * math.sin(slope)
        kd = self._k_drag
        a0 = (-gravity - rolling + kd * v0 * v0 + f1 - chopper.friction_n) / self._m_eff
        beta = (2.0 * kd * v0 + chopper.force_per_speed) / self._m_eff
        if not spinning and a0 <= 0.0:
            # at rest and nothing pulls it forward: electrical braking has nothing to act on
            out.stalled = True
            return 0.0, 0.0
        tt, distance, v1, int_v2 = exp_motion(v0, a0, beta, h)
        if tt < h:
            out.stalled = True
        fl = out.flows
        fl.rolling_j += rolling * distance
        fl.drag_j += 2.0 * kd * v0 * int_v2 - kd * v0 * v0 * distance
        conv_out_j = self._book_front_brake(fl, i1, f1, tf1, r_front, distance, tt)
        rms_sq_int, resistor_j = self._book_rear_brake(fl, chopper, r_rear, tf2, distance, int_v2)
        out.current_front_a = i1 * tt / h
        out.current_rms_front_a = i1 * math.sqrt(tt / h)
        out.current_rear_a = chopper.mean_per_speed_a * distance / h
        out.current_rms_rear_a = math.sqrt(rms_sq_int / h)
        out.rear_duty, out.power_brake_resistor_w = chopper.duty, resistor_j / h
        out.wheel_force_front_n = f1
        out.wheel_force_rear_n = -(chopper.force_per_speed * (distance / h) + chopper.friction_n)
        self._pending_battery_j = conv_out_j
        out.recovered_j = conv_out_j
        return distance, v1

    def _front_brake_current_a(
        self, out: StepFlows, command: Command, v0: float, r_front: float
    ) -> float:
        """The front's braking current: the command, bounded by eq. 13, the converter and the
        battery's charge acceptance (flagged in ``out`` when it bounds)."""
        front, robot = self.dt.front, self.dt.robot
        conv = robot.regen_converter
        emf0 = front.torque_constant_n_m_per_a * self._w_per_v * max(v0, 0.0)
        limit = front_current_limit_a(
            emf0,
            r_front,
            robot.battery.internal_resistance_ohm,
            conv.forward_voltage_v,
            conv.conduction_resistance_ohm,
            conv.max_input_current_a,
        )
        limit = min(limit, self._charge_limited_current_a(emf0, r_front))
        out.front_current_limited = command.front_current_a > limit + 1e-9
        return min(max(command.front_current_a, 0.0), limit)

    def _rear_chopper(self, command: Command, r_rear: float, tf2: float) -> RearChopper:
        """The rear's chopper at the commanded duty u: its waveform sets the mean current per
        speed (current ∝ v) and so the force per speed; the friction adds its own."""
        rear, chop = self.dt.rear, self.dt.robot.brake_chopper
        duty = min(max(command.rear_duty, 0.0), chop.max_duty)
        loop = r_rear + self._resistance_z_ohm()
        wave = chopper_waveform(duty, rear.inductance_h / loop, 1.0 / chop.pwm_frequency_hz)
        k2 = rear.torque_constant_n_m_per_a
        peak_per_v = k2 * self._w_per_v / loop
        c2 = wave.mean_per_peak * peak_per_v
        return RearChopper(
            duty,
            wave,
            peak_per_v,
            c2,
            braking_force_n(c2, self._fps, 0.0, k2),
            braking_force_n(0.0, self._fps, tf2, k2),
        )

    def _book_front_brake(
        self,
        fl: EnergyFlows,
        i1: float,
        f1: float,
        tf1: float,
        r_front: float,
        distance: float,
        tt: float,
    ) -> float:
        """Book the front chain (gear, no-load, copper, converter); the energy [J] it delivers
        to the battery."""
        front, conv, wv = self.dt.front, self.dt.robot.regen_converter, self._w_per_v
        wheel_front_j = -f1 * distance
        shaft_front_j = wheel_front_j * self._eta_back
        fl.gear_loss_j += wheel_front_j - shaft_front_j
        fl.no_load_loss_j += tf1 * wv * distance
        emf_front_j = front.torque_constant_n_m_per_a * i1 * wv * distance
        copper_front_j = r_front * i1 * i1 * tt
        conv_drop_j = (conv.forward_voltage_v * i1 + conv.conduction_resistance_ohm * i1 * i1) * tt
        conv_in_j = emf_front_j - copper_front_j - conv_drop_j
        if conv_in_j < 0.0:  # speed fell within the step below what the current needs
            conv_drop_j += conv_in_j
            conv_in_j = 0.0
        conv_out_j = conv.efficiency * conv_in_j
        fl.converter_loss_j += conv_drop_j + conv_in_j - conv_out_j
        fl.copper_loss_front_j += copper_front_j
        return conv_out_j

    def _book_rear_brake(
        self,
        fl: EnergyFlows,
        chopper: RearChopper,
        r_rear: float,
        tf2: float,
        distance: float,
        int_v2: float,
    ) -> tuple[float, float]:
        """Book the rear chain (gear, no-load, copper, resistor, snubber); (∫I_rms² dt [A²s],
        the resistor's energy [J])."""
        rear, chop, wv = self.dt.rear, self.dt.robot.brake_chopper, self._w_per_v
        wheel_rear_j = chopper.force_per_speed * int_v2 + chopper.friction_n * distance
        shaft_rear_j = wheel_rear_j * self._eta_back
        fl.gear_loss_j += wheel_rear_j - shaft_rear_j
        fl.no_load_loss_j += tf2 * wv * distance
        wave, peak_per_v = chopper.wave, chopper.peak_per_speed
        rms_sq_int = wave.rms_sq_per_peak_sq * peak_per_v * peak_per_v * int_v2  # ∫I_rms² dt
        fl.copper_loss_rear_j += r_rear * rms_sq_int
        resistor_j = self._resistance_z_ohm() * rms_sq_int
        fl.brake_resistor_j += resistor_j
        fl.snubber_j += (
            0.5
            * rear.inductance_h
            * chop.pwm_frequency_hz
            * (wave.turn_off_per_peak * peak_per_v) ** 2
            * int_v2
        )
        return rms_sq_int, resistor_j

    def _resistance_z_ohm(self) -> float:
        """R_Z at the step's start: R_Z(T) where the robot says it follows its temperature,
        else R_25."""
        chop = self.dt.robot.brake_chopper
        if not chop.resistance_follows_temperature:
            return chop.resistance_ohm
        return brake_resistor.resistance_ohm(self._resistor, self.state.brake_resistor_c)

    def _charge_limited_current_a(self, emf: float, r_front: float) -> float:
        """Front current at which the battery's charge acceptance is reached [A]."""
        b = self.dt.robot.battery
        conv = self.dt.robot.regen_converter
        if self.state.state_of_charge >= b.max_state_of_charge:
            return 0.0
        p_max = charge_acceptance_power_w(
            self._battery_ocv(),
            b.max_charge_current_a,
            b.internal_resistance_ohm,
            self.dt.robot.auxiliary_power_w,
        )
        return charge_limited_current_a(
            emf,
            r_front,
            conv.forward_voltage_v,
            conv.conduction_resistance_ohm,
            conv.efficiency,
            p_max,
        )

    def _servo(
        self,
        out: StepFlows,
        command: Command,
        v0: float,
        slope: float,
        wheel_slopes: tuple[float, float],
        r_front: float,
        r_rear: float,
        h: float,
    ) -> tuple[float, float]:
        """Servo drive (or powered braking) over the step: the speed loop's first-order answer
        sets the force, split between the drives (their currents within the amplifiers' and the
        bus's limits), the motion at constant acceleration; books every loss."""
        robot = self.dt.robot
        amp = robot.servo_amplifier
        vset = max(command.speed_setpoint_m_per_s, 0.0)
        v_goal = vset + (v0 - vset) * math.exp(-h / amp.speed_time_constant_s)
        v_mid = 0.5 * (v0 + v_goal)
        moving = v_mid > 0.0
        rolling = (
            rolling_resistance_n(robot.rolling_resistance_coefficient, self._weight, slope)
            if moving
            else 0.0
        )
        gravity = self._weight * math.sin(slope)
        drag = self._k_drag * v_mid * v_mid
        resist = gravity + rolling + drag
        if not moving and gravity + rolling <= 0.0 and vset == 0.0:
            out.stalled = True
        force = self._m_eff * (v_goal - v0) / h + resist
        currents, forces = self._servo_split(
            command, force, force - rolling, wheel_slopes, (r_front, r_rear), v_mid, moving
        )
        total = forces[0] + forces[1]
        accel = (total - resist) / self._m_eff
        # saturated so far that the drives cannot even hold the speed (not just accelerate)
        out.drive_limited = total < force - 1e-9 and accel < 0.0 and vset > 0.0
        v1 = v0 + accel * h
        tt = h
        if v1 < 0.0:
            out.stalled = True
            tt = v0 / -accel if accel < 0.0 else 0.0
            v1 = 0.0
        distance = 0.5 * (v0 + v1) * tt
        out.flows.rolling_j += rolling * distance
        out.flows.drag_j += drag * distance
        self._book_servo(out, currents, forces, (r_front, r_rear), distance, moving, h)
        return distance, v1

    def _servo_split(
        self,
        command: Command,
        force: float,
        pitch_force: float,
        wheel_slopes: tuple[float, float],
        resistances: tuple[float, float],
        v_mid: float,
        moving: bool,
    ) -> tuple[list[float], list[float]]:
        """(currents [A], wheel forces [N]) of the two drives for the total ``force``: split as
        commanded, else by the normal loads (each wheel on its own slope, shifted by
        ``pitch_force``)."""
        normal_front, normal_rear = normal_loads_n(
            self._m, wheel_slopes[0], pitch_force, *self._pitch_arm_m, wheel_slopes[1]
        )
        commanded = command.servo_front_share
        split = math.isfinite(commanded)
        share = (
            min(max(commanded, 0.0), 1.0) if split else normal_front / (normal_front + normal_rear)
        )
        v_bus = (
            self._battery_ocv()
        )  # amplifier supply; its internal drop is small beside the margin
        units = ((self.dt.front, resistances[0]), (self.dt.rear, resistances[1]))
        forces = []
        currents = []
        for (unit, r_w), part in zip(units, (share, 1.0 - share), strict=True):
            i, achieved = self._servo_current(unit, r_w, force * part, v_mid, v_bus, moving)
            forces.append(achieved)
            currents.append(i)
        if split:
            # a commanded split is a torque distribution behind one speed loop: what a
            # saturated drive cannot deliver the other one takes, within its own limits
            wanted = (force * share, force * (1.0 - share))
            missing = force - forces[0] - forces[1]
            if abs(missing) > 1e-9:
                for idx, (unit, r_w) in enumerate(units):
                    if abs(forces[idx] - wanted[idx]) <= 1e-9:  # not saturated: take the rest
                        currents[idx], forces[idx] = self._servo_current(
                            unit, r_w, wanted[idx] + missing, v_mid, v_bus, moving
                        )
                        break
        return currents, forces

    def _book_servo(
        self,
        out: StepFlows,
        currents: list[float],
        forces: list[float],
        resistances: tuple[float, float],
        distance: float,
        moving: bool,
        h: float,
    ) -> None:
        """Book both servo drives' losses (no-load, gear, copper, amplifier) and the battery's
        energy of the step."""
        fl, wv, amp = out.flows, self._w_per_v, self.dt.robot.servo_amplifier
        electrical_j = 0.0
        copper = [0.0, 0.0]
        for idx, unit in enumerate((self.dt.front, self.dt.rear)):
            i, r_w = currents[idx], resistances[idx]
            wheel_j = forces[idx] * distance  # > 0 driving
            tf = unit.friction_torque_n_m if moving else 0.0
            em_j = unit.torque_constant_n_m_per_a * i * wv * distance  # E·I integrated
            shaft_j = em_j - tf * wv * distance
            fl.no_load_loss_j += tf * wv * distance
            fl.gear_loss_j += shaft_j - wheel_j
            copper[idx] = r_w * i * i * h  # a stalled drive keeps its current
            motor_elec_j = em_j + copper[idx]
            electrical_j += motor_elec_j
        fl.copper_loss_front_j += copper[0]
        fl.copper_loss_rear_j += copper[1]
        if electrical_j >= 0.0:
            bus_j = electrical_j / amp.efficiency
        elif amp.regenerative_braking:
            bus_j = electrical_j * amp.efficiency
            out.recovered_j = -bus_j
        else:  # braking energy burnt in the amplifier's shunt regulator
            bus_j = 0.0
        fl.amplifier_loss_j += bus_j - electrical_j
        self._pending_battery_j = -bus_j
        out.current_front_a = out.current_rms_front_a = abs(currents[0])
        out.current_rear_a = out.current_rms_rear_a = abs(currents[1])
        out.wheel_force_front_n = forces[0]
        out.wheel_force_rear_n = forces[1]

    def _servo_current(
        self, unit: MotorUnit, r_w: float, wheel_force: float, v: float, v_bus: float, moving: bool
    ) -> tuple[float, float]:
        """Armature current for a wheel force, saturated by the amplifier; (current, force)."""
        return servo_current(
            unit,
            self.dt.gearhead,
            self.dt.robot.servo_amplifier.max_current_a,
            self._r,
            self._w_per_v,
            r_w,
            wheel_force,
            v,
            v_bus,
            moving,
        )
