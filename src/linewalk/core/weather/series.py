"""The weather as a time series over a mission: its columns, samples and interpolation."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

#: Accepted column -> (quantity, unit as written in messages, meaning).
WEATHER_COLUMNS: dict[str, tuple[str, str, str]] = {
    "time_s": ("time", "s", "seconds from the mission start, strictly increasing"),
    "time_iso": (
        "time",
        "ISO 8601",
        (
            "date and time with a UTC offset (2024-06-21T10:00:00+02:00, or Z for UTC), "
            "strictly increasing"
        ),
    ),
    "ambient_temperature_c": ("ambient_temperature", "°C", "air temperature, −40 to 60 °C"),
    "wind_speed_m_per_s": ("wind_speed", "m/s", "wind speed, 0 to 60 m/s"),
    "wind_direction_deg": (
        "wind_direction",
        "°",
        "where the wind comes from, clockwise from north, 0 to 360",
    ),
    "irradiance_w_per_m2": (
        "irradiance",
        "W/m²",
        "sunshine on the housing (CIGRE TB 601's I_T), 0 to 1500 W/m²",
    ),
}
VALUE_COLUMNS = (
    "ambient_temperature_c",
    "wind_speed_m_per_s",
    "wind_direction_deg",
    "irradiance_w_per_m2",
)


class WeatherError(ValueError):
    """A weather input that cannot be used: one message naming file, line and column."""


class WeatherSample(NamedTuple):
    """The weather at one instant."""

    ambient_temperature_c: float
    wind_speed_m_per_s: float
    wind_direction_deg: float
    irradiance_w_per_m2: float


# ------------------------------------------------------------------------- the series


@dataclass(frozen=True, eq=False)
class Weather:
    """Weather over a mission: samples at ``time_s`` [s from the start], linear in between.

    A single sample is constant weather and holds at every time."""

    time_s: np.ndarray
    ambient_temperature_c: np.ndarray
    wind_speed_m_per_s: np.ndarray
    wind_direction_deg: np.ndarray
    irradiance_w_per_m2: np.ndarray
    line_azimuth_deg: float
    altitude_m: float = 0.0
    source: str = "<weather>"
    _direction_unwrapped: np.ndarray = field(init=False, repr=False)
    _times: list[float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.time_s)
        for name in (
            "ambient_temperature_c",
            "wind_speed_m_per_s",
            "wind_direction_deg",
            "irradiance_w_per_m2",
        ):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name}: {len(getattr(self, name))} samples for {n} times")
        if n == 0:
            raise ValueError("weather needs at least one sample")
        if n > 1 and not bool(np.all(np.diff(self.time_s) > 0.0)):
            raise ValueError("time_s must increase strictly")
        unwrapped = np.unwrap(np.asarray(self.wind_direction_deg, dtype=float), period=360.0)
        object.__setattr__(self, "_direction_unwrapped", unwrapped)
        object.__setattr__(self, "_times", [float(t) for t in self.time_s])

    @classmethod
    def constant(
        cls,
        ambient_temperature_c: float,
        wind_speed_m_per_s: float,
        wind_direction_deg: float,
        irradiance_w_per_m2: float,
        line_azimuth_deg: float,
        altitude_m: float = 0.0,
        source: str = "<constant weather>",
    ) -> Weather:
        """Weather that holds for the whole mission."""
        one = [0.0]
        return cls(
            np.array(one),
            np.array([ambient_temperature_c]),
            np.array([wind_speed_m_per_s]),
            np.array([wind_direction_deg]),
            np.array([irradiance_w_per_m2]),
            line_azimuth_deg,
            altitude_m,
            source,
        )

    @property
    def is_constant(self) -> bool:
        return len(self._times) == 1

    @property
    def start_s(self) -> float:
        """First time covered [s] (−inf for constant weather)."""
        return -math.inf if self.is_constant else self._times[0]

    @property
    def end_s(self) -> float:
        """Last time covered [s] (inf for constant weather): a run must end before it."""
        return math.inf if self.is_constant else self._times[-1]

    def at(self, time_s: float) -> WeatherSample:
        """(ambient [°C], wind speed [m/s], wind direction [°], irradiance [W/m²]) at time_s."""
        if self.is_constant:
            return WeatherSample(
                float(self.ambient_temperature_c[0]),
                float(self.wind_speed_m_per_s[0]),
                float(self.wind_direction_deg[0]),
                float(self.irradiance_w_per_m2[0]),
            )
        times = self._times
        if not times[0] <= time_s <= times[-1]:
            raise WeatherError(
                f"{self.source}: time {time_s!r} s is outside the weather's "
                f"{times[0]!r} s to {times[-1]!r} s"
            )
        k = min(max(bisect.bisect_right(times, time_s) - 1, 0), len(times) - 2)
        w = (time_s - times[k]) / (times[k + 1] - times[k])

        def lerp(values: np.ndarray) -> float:
            return float(values[k] + w * (values[k + 1] - values[k]))

        return WeatherSample(
            lerp(self.ambient_temperature_c),
            lerp(self.wind_speed_m_per_s),
            lerp(self._direction_unwrapped) % 360.0,
            lerp(self.irradiance_w_per_m2),
        )
