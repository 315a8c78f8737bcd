"""The forecast as the allocator's plans see it: the ambient a plan's network relaxes to at the
expected time of each point of its horizon, anchored to the robot's own air-temperature
reading at plan time.

Choices (docs/models.md, "The forecast in the plans"):

* **Anchor.** At plan time the robot's measured air temperature replaces the forecast's; the
  difference (measured − forecast) is carried forward unchanged over the horizon. A
  forecast's error on a site is mostly a bias (the grid cell's mean against the line's
  valley or ridge, the sensor's position on the robot) that persists for hours, and a
  horizon is minutes long; a decay would need a time constant nothing here can justify.
* **Wind.** The robot has no anemometer (no preset gives one), so nothing anchors the
  forecast's wind to the line: R_th2 stays the design point's, the largest factor over the
  mission's expected time (the weakest forecast wind, the robot at rest,
  :meth:`~linewalk.weather.air.MotorAir.design`), at every point of the horizon. A wind
  forecast 2 m/s too strong would halve R_th2; an ambient forecast has no error of that size
  after its anchoring.
* **Sun.** The robot has no pyranometer either: each point takes the forecast's irradiance at
  its time, as the sol-air ambient T_a + R_th2·P_sun with the design point's R_th2
  (:func:`~linewalk.models.housing.sol_air_temperature_c`, the larger of the two motors'
  R_th2, as the design point). A site's clear sky is an upper bound of the sunshine.

Beyond the forecast's last row the last value holds (a plan's horizon may reach past it; the
plant's own run must end before it).
"""

from __future__ import annotations

import math

from linewalk.drivetrain import Drivetrain
from linewalk.models.housing import sol_air_temperature_c
from linewalk.weather.air import MotorAir

__all__ = ["PlanForecast"]


class PlanForecast:
    """The weather ``air`` (mission time) for plans on the design point's ``drivetrain``."""

    def __init__(self, air: MotorAir, drivetrain: Drivetrain) -> None:
        self.air = air
        self.housing_ambient_resistance_k_per_w = max(
            drivetrain.front.thermal.housing_ambient_resistance_k_per_w,
            drivetrain.rear.thermal.housing_ambient_resistance_k_per_w,
        )
        w = air.weather
        self._first_s = w.start_s - air.offset_s
        self._last_s = w.end_s - air.offset_s

    def _clamped(self, time_s: float) -> float:
        return min(max(time_s, self._first_s), self._last_s)

    def air_temperature_c(self, time_s: float) -> float:
        """The forecast's air temperature at mission time ``time_s`` [°C]."""
        return self.air.ambient_c(self._clamped(time_s))

    def offset_k(self, time_s: float, measured_c: float) -> float:
        """Measured minus forecast air temperature at ``time_s`` [K] (0 for a non-finite
        reading)."""
        if not math.isfinite(measured_c):
            return 0.0
        return measured_c - self.air_temperature_c(time_s)

    def ambient_c(self, time_s: float, offset_k: float = 0.0) -> float:
        """The sol-air ambient at mission time ``time_s`` with the air temperature moved by
        ``offset_k`` (the anchor) [°C]."""
        sample = self.air.at(self._clamped(time_s))
        ta = sample.ambient_temperature_c + offset_k
        gain = self.air.solar_gain_w(sample.irradiance_w_per_m2)
        if gain == 0.0:
            return ta
        return sol_air_temperature_c(ta, self.housing_ambient_resistance_k_per_w, gain)
