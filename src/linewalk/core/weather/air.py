"""The weather on the robot's motors over a mission: what the plant, the observer and the planners
take from a ``[weather]`` table (:mod:`linewalk.core.models.housing` gives the physics).

The twin keeps the datasheet's constant R_th2 (times the mounting factor) as the housing's
still-air resistance, as without weather, and per step and motor

* multiplies it by :func:`~linewalk.core.models.housing.resistance_factor_to_still_air`: the wind
  (its component across the motor axis and along it, TB 601's angle of attack) plus the robot's
  own velocity along the wire, at the present housing temperature;
* puts the absorbed sunshine α_s·I_T·D·L into the housing node, by stepping the network with the
  sol-air ambient T_a + R_th2,eff·P_sun (:func:`~linewalk.core.models.housing.sol_air_temperature_c`).

Calm air, no sun and ``robot_speed_cooling = false`` therefore give today's network exactly.
The factor is evaluated at the housing rise rounded to ``RISE_QUANTUM_K``, the ambient to
``AMBIENT_QUANTUM_K`` and the air's speed and angle to ``SPEED_QUANTUM_M_PER_S`` and
``ANGLE_QUANTUM_RAD`` and remembered (at most 0.8 % from the rounding at rises above 2 K, 2.3 %
below, over 600 random operating points), which makes a step cost microseconds, not ≈ 0.3 ms.

Controllers built once per mission (the derated ratings, the supervisor's envelope, the
allocator's tables and networks, the offline optimum's network) take :meth:`MotorAir.design`:
the drivetrain with the largest factor (weakest wind, the robot at rest) and the highest sol-air
ambient over the mission's expected time, a conservative constant; the plans propagate the
forecast's ambient over time on it (:class:`~linewalk.core.weather.forecast.PlanForecast`); the
observer follows the same weather as the plant step by step
(:class:`~linewalk.control.estimation.observer.WindingObserver`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.line.section import LineSection
from linewalk.core.models.housing import (
    AirFlow,
    HousingSurface,
    air_flow,
    datasheet_housing_rise_k,
    resistance_factor_to_still_air,
    sol_air_temperature_c,
    solar_gain_w_per_m,
)
from linewalk.core.models.thermal import ThermalNetwork
from linewalk.core.params.records import RobotParams
from linewalk.core.weather.series import Weather, WeatherSample

__all__ = ["DESIGN_RISE_K", "MotorAir", "expected_duration_s"]

RISE_QUANTUM_K = 0.25
AMBIENT_QUANTUM_K = 0.25
SPEED_QUANTUM_M_PER_S = 0.01
ANGLE_QUANTUM_RAD = 0.01
MAX_RISE_K = 300.0
DESIGN_RISE_K = 40.0
"""Housing rise [K] at which :meth:`MotorAir.design` evaluates the wind's factor (a braking
descent's housing; the factor changes little with the rise, docs/models.md)."""

STOP_ALLOWANCE = 1.5
"""How much longer than driving the whole line at the reference speeds a mission is expected to
take (thermal stops, starts): the design point's horizon, :func:`expected_duration_s`."""


def expected_duration_s(line: LineSection, robot: RobotParams) -> float:
    """The time over which the controllers' design point is taken [s]: the line's length at the
    slower reference speed, times ``STOP_ALLOWANCE``."""
    speed = min(robot.descent_speed_m_per_s, robot.servo_speed_m_per_s)
    return STOP_ALLOWANCE * line.total_arc_length_m / speed


class MotorAir:
    """Weather ``weather`` on housings ``surface``, in mission time (``offset_s`` into the
    weather's own time: the window command's start times)."""

    def __init__(
        self,
        weather: Weather,
        surface: HousingSurface,
        *,
        robot_speed_cooling: bool = True,
        offset_s: float = 0.0,
    ) -> None:
        self.weather = weather
        self.surface = surface
        self.robot_speed_cooling = robot_speed_cooling
        self.offset_s = offset_s
        self._factors: dict[tuple[int, int, int, int], float] = {}
        self._last: tuple[float, WeatherSample] | None = None  # both motors ask at one time

    def shifted(self, offset_s: float) -> MotorAir:
        """The same weather with mission time 0 at ``offset_s`` of the weather's time."""
        other = MotorAir(
            self.weather,
            self.surface,
            robot_speed_cooling=self.robot_speed_cooling,
            offset_s=offset_s,
        )
        other._factors = self._factors  # the factor does not depend on the time
        return other

    @property
    def end_s(self) -> float:
        """Mission time at which the weather ends [s] (inf for constant weather)."""
        return self.weather.end_s - self.offset_s

    def at(self, time_s: float) -> WeatherSample:
        """The weather at mission time ``time_s`` [s]."""
        last = self._last
        if last is not None and last[0] == time_s:
            return last[1]
        sample = self.weather.at(self.offset_s + time_s)
        self._last = (time_s, sample)
        return sample

    def ambient_c(self, time_s: float) -> float:
        """The air temperature at mission time ``time_s`` [°C]."""
        return self.at(time_s).ambient_temperature_c

    def solar_gain_w(self, irradiance_w_per_m2: float) -> float:
        """Sunshine absorbed by one housing [W]."""
        s = self.surface
        return (
            solar_gain_w_per_m(s.diameter_m, s.solar_absorptivity, irradiance_w_per_m2) * s.length_m
        )

    def flow(self, sample: WeatherSample, speed_m_per_s: float, slope_angle_rad: float) -> AirFlow:
        """The air relative to the housings for the robot at ``speed_m_per_s`` along the wire."""
        own = speed_m_per_s if self.robot_speed_cooling else 0.0
        return air_flow(
            sample.wind_speed_m_per_s,
            sample.wind_direction_deg,
            self.weather.line_azimuth_deg,
            own,
            slope_angle_rad,
        )

    def resistance_factor(self, housing_c: float, ambient_c: float, flow: AirFlow) -> float:
        """R_th2 in ``flow`` over R_th2 in still air [-], at the rounded operating point; a
        housing more than ``MAX_RISE_K`` above the air (a runaway, far beyond any motor's limit)
        takes the factor at that rise (TB 601's air properties end at a 300 °C film)."""
        if flow.speed_m_per_s == 0.0:
            return 1.0
        housing_c = min(housing_c, ambient_c + MAX_RISE_K)
        key = (
            round(ambient_c / AMBIENT_QUANTUM_K),
            round((housing_c - ambient_c) / RISE_QUANTUM_K),
            round(flow.speed_m_per_s / SPEED_QUANTUM_M_PER_S),
            round(flow.angle_of_attack_rad / ANGLE_QUANTUM_RAD),
        )
        factor = self._factors.get(key)
        if factor is None:
            ta = key[0] * AMBIENT_QUANTUM_K
            speed = key[2] * SPEED_QUANTUM_M_PER_S
            angle = key[3] * ANGLE_QUANTUM_RAD
            rounded = AirFlow(speed, angle, speed * math.sin(angle))
            factor = 1.0
            if speed > 0.0:
                factor = resistance_factor_to_still_air(
                    self.surface, ta + key[1] * RISE_QUANTUM_K, ta, rounded
                )
            self._factors[key] = factor
        return factor

    def network(
        self,
        time_s: float,
        net: ThermalNetwork,
        housing_c: float,
        speed_m_per_s: float,
        slope_angle_rad: float,
    ) -> tuple[ThermalNetwork, float]:
        """``net`` with R_th2 for the wind and the ambient to step it with (sol-air) [°C]:
        the weather at ``time_s`` with the housing at ``housing_c``. Calm air and no sun give
        ``net`` itself and the air temperature."""
        sample = self.at(time_s)
        ta = sample.ambient_temperature_c
        factor = self.resistance_factor(
            housing_c, ta, self.flow(sample, speed_m_per_s, slope_angle_rad)
        )
        if factor != 1.0:
            net = dataclasses.replace(
                net,
                housing_ambient_resistance_k_per_w=net.housing_ambient_resistance_k_per_w * factor,
            )
        gain = self.solar_gain_w(sample.irradiance_w_per_m2)
        if gain == 0.0:
            return net, ta
        return net, sol_air_temperature_c(ta, net.housing_ambient_resistance_k_per_w, gain)

    def rated_point(
        self,
        time_s: float,
        winding_housing_resistance_k_per_w: float,
        housing_ambient_resistance_k_per_w: float,
        max_winding_temperature_c: float,
        iterations: int = 8,
    ) -> tuple[float, float]:
        """(R_th2's factor, sol-air ambient [°C]) at the continuous rating in this weather, the
        robot at rest: the housing at T_a' + R2'/(R1 + R2')·(T_max − T_a') with R2' = factor·R2
        and T_a' the sol-air ambient, by fixed point (the factor changes by a few % per 10 K)."""
        sample = self.at(time_s)
        ta = sample.ambient_temperature_c
        gain = self.solar_gain_w(sample.irradiance_w_per_m2)
        flow = self.flow(sample, 0.0, 0.0)
        r1 = winding_housing_resistance_k_per_w
        factor = 1.0
        for _ in range(iterations):
            r2 = housing_ambient_resistance_k_per_w * factor
            ambient = sol_air_temperature_c(ta, r2, gain)
            rise = datasheet_housing_rise_k(r1, r2, max_winding_temperature_c, ambient)
            factor = self.resistance_factor(ambient + rise, ta, flow)
        r2 = housing_ambient_resistance_k_per_w * factor
        return factor, sol_air_temperature_c(ta, r2, gain)

    @classmethod
    def constant(
        cls,
        surface: HousingSurface,
        ambient_c: float,
        wind_across_axis_m_per_s: float,
        irradiance_w_per_m2: float,
    ) -> MotorAir:
        """Constant weather with the wind across the motor axis (along the line), for the motor
        commands (derating, heating); the robot at rest."""
        weather = Weather.constant(
            ambient_c, wind_across_axis_m_per_s, 0.0, irradiance_w_per_m2, 0.0
        )
        return cls(weather, surface, robot_speed_cooling=False)

    # ----------------------------------------------------------------- the planners' constant
    def design(self, drivetrain: Drivetrain, duration_s: float) -> tuple[Drivetrain, float]:
        """(drivetrain, ambient [°C]) for the controllers built once per mission: R_th2 times
        the largest factor (the weakest wind, the robot at rest, at a housing rise of
        ``DESIGN_RISE_K``) and the highest sol-air ambient over mission time 0 to
        ``duration_s`` (or the weather's end), sampled every minute and at the rows."""
        end = min(duration_s, self.end_s)
        times = np.arange(0.0, end, 60.0) if end > 0.0 else np.array([0.0])
        weather = self.weather
        if not weather.is_constant:
            rows = weather.time_s - self.offset_s
            times = np.union1d(times, rows[(rows > 0.0) & (rows < end)])
            times = np.append(times, end) if math.isfinite(end) else times
        factor = 0.0
        ambient = -math.inf
        r2 = max(
            drivetrain.front.thermal.housing_ambient_resistance_k_per_w,
            drivetrain.rear.thermal.housing_ambient_resistance_k_per_w,
        )
        for t in times:
            sample = self.at(float(t))
            ta = sample.ambient_temperature_c
            k = self.resistance_factor(ta + DESIGN_RISE_K, ta, self.flow(sample, 0.0, 0.0))
            factor = max(factor, k)
            gain = self.solar_gain_w(sample.irradiance_w_per_m2)
            ambient = max(ambient, ta if gain == 0.0 else sol_air_temperature_c(ta, r2 * k, gain))
        if factor == 1.0:
            return drivetrain, ambient

        def scaled(unit: MotorUnit) -> MotorUnit:
            net = unit.thermal
            return dataclasses.replace(
                unit,
                thermal=dataclasses.replace(
                    net,
                    housing_ambient_resistance_k_per_w=net.housing_ambient_resistance_k_per_w
                    * factor,
                ),
            )

        return (
            dataclasses.replace(
                drivetrain,
                front=scaled(drivetrain.front),
                rear=scaled(drivetrain.rear),
                housing_air_factor=drivetrain.housing_air_factor * factor,
            ),
            ambient,
        )
