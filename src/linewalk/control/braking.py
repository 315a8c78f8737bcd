"""Model-based pieces the strategies share: speed reference, braking demand, channel allocation.

They use the controller's own model of the robot (a :class:`Drivetrain`) and the estimated
winding temperatures, never the plant's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, Measurement, Mode
from linewalk.core.line.section import LineSection
from linewalk.core.models.channels import (
    chopper_duty_for_mean,
    chopper_duty_for_rms_a,
    chopper_waveform,
    front_current_limit_a,
    front_max_power_current_a,
)
from linewalk.core.models.derating import rated_current_a
from linewalk.core.models.gearhead import (
    braking_current_a,
    braking_force_n,
    braking_force_per_shaft_torque_per_m,
)
from linewalk.core.models.robot import required_wheel_force_n
from linewalk.core.vocabulary import Binding


@dataclass(frozen=True, slots=True)
class Allocation:
    """Front current and rear duty for a braking demand, and what limited them."""

    front_current_a: float
    rear_duty: float
    front_share: float  # λ achieved: front braking force / total
    rear_rms_a: float
    binding: str  # a linewalk.core.vocabulary.Binding: none, front_limit, rear_duty_max, ...

    def command(self, binding: str) -> Command:
        """The braking command that applies this allocation, labelled with ``binding``."""
        return Command(
            Mode.BRAKE,
            front_current_a=self.front_current_a,
            rear_duty=self.rear_duty,
            front_share=self.front_share,
            binding=binding,
        )


class BrakingModel:
    """Channel models evaluated with the controller's parameters."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        ambient_c: float,
        speed_time_constant_s: float = 1.0,
        continuous_rating: bool = True,
    ):
        """``continuous_rating=False`` lifts the derated rated-current caps (the supervisor's
        first escalation, :mod:`linewalk.control.safety.envelope`): the channels' own limits remain."""
        self.dt = drivetrain
        self.ambient_c = ambient_c
        robot = drivetrain.robot
        self.speed_time_constant_s = speed_time_constant_s
        g = drivetrain.gearhead
        # wheel braking force per unit of motor shaft braking torque, and its inverse
        self._force_per_shaft = braking_force_per_shaft_torque_per_m(
            g.ratio, g.back_driving_efficiency, robot.wheel_radius_m
        )
        self._period = 1.0 / robot.brake_chopper.pwm_frequency_hz
        self.rated_front_a = (
            self._rated(drivetrain.front_motor, ambient_c) if continuous_rating else math.inf
        )
        self.rated_rear_a = (
            self._rated(drivetrain.rear_motor, ambient_c) if continuous_rating else math.inf
        )

    def _rated(self, motor, ambient_c: float) -> float:  # type: ignore[no-untyped-def]
        robot = self.dt.robot
        speed = self.dt.motor_speed_per_speed_rad_per_m * robot.descent_speed_m_per_s
        return rated_current_a(
            ambient_c,
            motor.max_winding_temperature_c,
            motor.terminal_resistance_ohm,
            motor.thermal_resistance_winding_housing_k_per_w,
            motor.thermal_resistance_housing_ambient_k_per_w
            * robot.housing_ambient_thermal_resistance_factor
            * self.dt.housing_air_factor,
            motor.friction_torque_n_m * speed,
            motor.reference_temperature_c,
            motor.copper_temperature_coefficient_per_k,
        )

    def friction_force_n(self) -> float:
        """Braking force of both motors' no-load friction alone, at zero current [N]."""
        return braking_force_n(
            0.0,
            self._force_per_shaft,
            self.dt.front.friction_torque_n_m + self.dt.rear.friction_torque_n_m,
            1.0,
        )

    def reference_speed_m_per_s(self, slope_angle_rad: float) -> float:
        robot = self.dt.robot
        return robot.descent_speed_m_per_s if slope_angle_rad < 0.0 else robot.servo_speed_m_per_s

    def required_force_n(self, slope_angle_rad: float, speed_m_per_s: float) -> float:
        """Wheel force to hold ``speed`` on this slope [N] (> 0 drive, < 0 brake)."""
        r = self.dt.robot
        return required_wheel_force_n(
            r.mass_kg,
            slope_angle_rad,
            speed_m_per_s,
            r.rolling_resistance_coefficient,
            r.drag_area_m2,
            r.air_density_kg_per_m3,
        )

    def braking_demand_n(self, slope: float, speed: float, reference: float) -> float:
        """Braking force [N] (> 0) that holds the slope and pulls the speed to the reference."""
        correction = self.dt.effective_mass_kg * (speed - reference) / self.speed_time_constant_s
        return -self.required_force_n(slope, reference) + correction

    def emf_v(self, speed: float) -> float:
        return (
            self.dt.front.torque_constant_n_m_per_a
            * self.dt.motor_speed_per_speed_rad_per_m
            * max(speed, 0.0)
        )

    def front_limits_a(self, speed: float, winding_front_c: float) -> tuple[float, float]:
        """(hard limit, max-power current) of the front channel [A] at this speed."""
        robot = self.dt.robot
        conv = robot.regen_converter
        emf = self.emf_v(speed)
        r1 = self.dt.front.resistance_ohm(winding_front_c)
        hard = front_current_limit_a(
            emf,
            r1,
            robot.battery.internal_resistance_ohm,
            conv.forward_voltage_v,
            conv.conduction_resistance_ohm,
            conv.max_input_current_a,
        )
        mpp = front_max_power_current_a(
            emf, r1, conv.forward_voltage_v, conv.conduction_resistance_ohm
        )
        return min(hard, self.rated_front_a), min(mpp, hard, self.rated_front_a)

    def front_current_for_force_a(self, force_n: float, spinning: bool) -> float:
        tf = self.dt.front.friction_torque_n_m if spinning else 0.0
        return max(
            braking_current_a(
                force_n, self._force_per_shaft, tf, self.dt.front.torque_constant_n_m_per_a
            ),
            0.0,
        )

    def front_force_for_current_n(self, current_a: float, spinning: bool) -> float:
        tf = self.dt.front.friction_torque_n_m if spinning else 0.0
        return braking_force_n(
            current_a, self._force_per_shaft, tf, self.dt.front.torque_constant_n_m_per_a
        )

    def capacity_n(self, speed: float, winding_c: float) -> float:
        """Both channels' largest braking force together at ``speed`` with both windings at
        ``winding_c`` [N]: front at its hard limit, rear at its duty cap."""
        hard, _ = self.front_limits_a(speed, winding_c)
        return self.front_force_for_current_n(hard, speed > 0.0) + self.rear_max_force_n(
            speed, winding_c
        )

    def braking_force_n(
        self, front_current_a: float, rear_duty: float, speed: float, winding_rear_c: float
    ) -> float:
        """Both channels' braking force at a front current and rear duty [N]."""
        spinning = speed > 0.0
        front = self.front_force_for_current_n(max(front_current_a, 0.0), spinning)
        return front + self._rear_force(rear_duty, speed, winding_rear_c)

    def rear_max_force_n(self, speed: float, winding_rear_c: float) -> float:
        """Largest rear braking force [N] within the duty and rated-current limits."""
        duty, _ = self._rear_duty_cap(speed, winding_rear_c)
        return self._rear_force(duty, speed, winding_rear_c)

    def _rear_peak_a(self, speed: float, winding_rear_c: float) -> tuple[float, float]:
        loop = (
            self.dt.rear.resistance_ohm(winding_rear_c) + self.dt.robot.brake_chopper.resistance_ohm
        )
        return self.emf_v(speed) / loop, self.dt.rear.inductance_h / loop

    def _rear_duty_cap(self, speed: float, winding_rear_c: float) -> tuple[float, Binding]:
        """Largest duty allowed: the chopper's max, or where RMS current reaches the rating."""
        chop = self.dt.robot.brake_chopper
        peak, tau = self._rear_peak_a(speed, winding_rear_c)
        top = chop.max_duty
        duty = chopper_duty_for_rms_a(self.rated_rear_a, peak, tau, self._period, top)
        return duty, Binding.REAR_DUTY_MAX if duty == top else Binding.REAR_RATED_CURRENT

    def _rear_force(self, duty: float, speed: float, winding_rear_c: float) -> float:
        peak, tau = self._rear_peak_a(speed, winding_rear_c)
        mean = chopper_waveform(duty, tau, self._period).mean_per_peak * peak
        tf = self.dt.rear.friction_torque_n_m if speed > 0.0 else 0.0
        return braking_force_n(
            mean, self._force_per_shaft, tf, self.dt.rear.torque_constant_n_m_per_a
        )

    def allocate(
        self,
        demand_n: float,
        front_target_a: float,
        speed: float,
        winding_front_c: float,
        winding_rear_c: float,
    ) -> Allocation:
        """Front at ``front_target_a`` (within its hard limit), rear makes up the rest; if the
        rear cannot, the front takes more up to its hard limit."""
        spinning = speed > 0.0
        hard, _ = self.front_limits_a(speed, winding_front_c)
        i1 = min(max(front_target_a, 0.0), hard)
        binding = Binding.FRONT_LIMIT if front_target_a > hard + 1e-12 else Binding.NONE
        # never brake more than demanded: the rear motor's friction brakes even at u = 0
        rear_friction = self._rear_force(0.0, speed, winding_rear_c)
        i1 = min(i1, self.front_current_for_force_a(max(demand_n - rear_friction, 0.0), spinning))
        f1 = self.front_force_for_current_n(i1, spinning) if i1 > 0.0 else 0.0
        rest = demand_n - f1
        duty_cap, cap_reason = self._rear_duty_cap(speed, winding_rear_c)
        rear_cap = self._rear_force(duty_cap, speed, winding_rear_c)
        if rest > rear_cap:
            # rear saturated: the front takes what it still can
            i1 = min(hard, self.front_current_for_force_a(demand_n - rear_cap, spinning))
            f1 = self.front_force_for_current_n(i1, spinning)
            rest = demand_n - f1
            binding = cap_reason
            if rest > rear_cap * (1.0 + 1e-9):
                binding = Binding.CAPACITY_SHORTFALL
        duty = self._duty_for_force(min(rest, rear_cap), speed, winding_rear_c)
        peak, tau = self._rear_peak_a(speed, winding_rear_c)
        rms = peak * math.sqrt(chopper_waveform(duty, tau, self._period).rms_sq_per_peak_sq)
        # λ = T_1/T_total (eq. 17) with both motors' friction in their own torque
        f1 = self.front_force_for_current_n(i1, spinning)
        f2 = self._rear_force(duty, speed, winding_rear_c)
        total = f1 + f2
        share = f1 / total if total > 0.0 else 0.5
        return Allocation(i1, duty, share, rms, binding)

    def _duty_for_force(self, force_n: float, speed: float, winding_rear_c: float) -> float:
        if force_n <= 0.0:
            return 0.0
        peak, tau = self._rear_peak_a(speed, winding_rear_c)
        if peak <= 0.0:
            return 0.0
        tf = self.dt.rear.friction_torque_n_m if speed > 0.0 else 0.0
        mean = braking_current_a(
            force_n, self._force_per_shaft, tf, self.dt.rear.torque_constant_n_m_per_a
        )
        return chopper_duty_for_mean(
            mean / peak, tau, self._period, self.dt.robot.brake_chopper.max_duty
        )


#: Braking demand [N], beyond the motors' own friction, above which the controller enters
#: unpowered braking and below which it returns to servo drive (hysteresis against chattering
#: at the bottom of a span, where friction alone would stall the robot).
BRAKE_ENTER_MARGIN_N = 2.0
BRAKE_EXIT_MARGIN_N = 0.5


def brake_threshold_n(model: BrakingModel) -> float:
    """The braking force [N] above which a plan treats a segment as unpowered braking: the
    middle of the controller's enter/exit hysteresis."""
    return model.friction_force_n() + 0.5 * (BRAKE_ENTER_MARGIN_N + BRAKE_EXIT_MARGIN_N)


def previewed(m: Measurement, line: LineSection, period_s: float) -> Measurement:
    """``m`` with the slope the coming control period will see, if steeper downhill: the
    slope half a period ahead at the current speed, the mean of the coming step where it
    changes (at a tower the wire's slope jumps). On a climb ``m`` as it is: the servo drive
    holds the speed across the tower."""
    if m.slope_angle_rad >= 0.0:
        return m
    ahead = min(m.position_m + 0.5 * max(m.speed_m_per_s, 0.0) * period_s, line.total_arc_length_m)
    slope_ahead = line.geometry_at(max(ahead, 0.0))[2]
    if slope_ahead < m.slope_angle_rad - 1e-3:
        return replace(m, slope_angle_rad=slope_ahead)
    return m
