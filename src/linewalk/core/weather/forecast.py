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
  :meth:`~linewalk.core.weather.air.MotorAir.design`), at every point of the horizon. A wind
  forecast 2 m/s too strong would halve R_th2; an ambient forecast has no error of that size
  after its anchoring.
* **Sun.** The robot has no pyranometer either: each point takes the forecast's irradiance at
  its time, as the sol-air ambient T_a + R_th2·P_sun with the design point's R_th2
  (:func:`~linewalk.core.models.housing.sol_air_temperature_c`, the larger of the two motors'
  R_th2, as the design point). A site's clear sky is an upper bound of the sunshine.

Beyond the forecast's last row the last value holds (a plan's horizon may reach past it; the
plant's own run must end before it).

The check before departure runs its twin in :func:`worst_within`: the forecast as a robot
up to a given time late would meet it at the worst.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.housing import sol_air_temperature_c
from linewalk.core.weather.air import MotorAir
from linewalk.core.weather.series import Weather

__all__ = ["PlanForecast", "worst_within"]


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

    def along(
        self,
        durations_s: Sequence[float],
        start_s: float,
        offset_k: float = 0.0,
        first_fraction: float = 1.0,
    ) -> list[float]:
        """:meth:`ambient_c` [°C] on consecutive segments of ``durations_s`` [s] travelled
        from mission time ``start_s`` (the first one ``first_fraction`` of it), each at its
        middle's time (the held ambient's error is then second order in a segment's time)."""
        t = start_s
        out = []
        for i, full in enumerate(durations_s):
            dur = full * first_fraction if i == 0 else full
            out.append(self.ambient_c(t + 0.5 * dur, offset_k))
            t += dur
        return out


def worst_within(weather: Weather, window_s: float, grid_s: float = 60.0) -> Weather:
    """The weather a robot up to ``window_s`` [s] late meets at the worst: at each time the
    highest air temperature and irradiance and the weakest wind over [t, t + ``window_s``]
    (the wind's direction the one at t), sampled at the rows, the rows less ``window_s`` and
    every ``grid_s`` [s], linear in between (a kink of the running maximum between two samples
    is cut by at most the change over ``grid_s``). Constant weather is returned as it is."""
    if weather.is_constant or window_s <= 0.0:
        return weather
    rows = weather.time_s
    first, last = float(rows[0]), float(rows[-1])
    times = np.union1d(np.arange(first, last, grid_s), np.concatenate((rows, rows - window_s)))
    times = times[(times >= first) & (times <= last)]
    n = len(times)
    air, wind, sun, direction = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i, t in enumerate(times):
        stop = min(t + window_s, last)
        inside = rows[(rows > t) & (rows < stop)]
        samples = [weather.at(float(u)) for u in (t, stop, *inside)]
        air[i] = max(s.ambient_temperature_c for s in samples)
        sun[i] = max(s.irradiance_w_per_m2 for s in samples)
        wind[i] = min(s.wind_speed_m_per_s for s in samples)
        direction[i] = samples[0].wind_direction_deg
    return Weather(
        times,
        air,
        wind,
        direction,
        sun,
        weather.line_azimuth_deg,
        weather.altitude_m,
        f"{weather.source} (the worst within {window_s:.0f} s later)",
    )
