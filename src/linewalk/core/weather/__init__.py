"""Weather on the motors as an input: air temperature, wind and sunshine over a mission.

A mission's ``[weather]`` table (:class:`WeatherParams`) gives it one of three ways:

* **constant**: ``ambient_temperature_c``, ``wind_speed_m_per_s``, ``wind_direction_deg`` and
  ``irradiance_w_per_m2`` hold for the whole mission;
* **csv**: a time series file (columns in :data:`WEATHER_COLUMNS`), time as seconds from the
  start (``time_s``) or as ISO 8601 timestamps with a UTC offset (``time_iso``); values are
  interpolated linearly between rows (the wind's direction along the shorter arc);
* **site**: constant air and wind, and the sun's irradiance on the housing from the site
  (latitude, longitude, altitude), the start time and the line's azimuth: solar position and
  clear-sky irradiance from pvlib, combined on the housing's cylinder by CIGRE TB 601 eq. 9
  (:func:`clear_sky_irradiance_on_housing_w_per_m2`). A csv without an irradiance column
  takes its sunshine from the site the same way.

``line_azimuth_deg`` (the direction of travel, clockwise from north) is always given: the
wind's angle to the motors and the sun's depend on it. The wind's direction is where it comes
from, clockwise from north. The irradiance is CIGRE TB 601's I_T, the sunshine the housing
receives per unit of its projected area (direct, diffuse and ground-reflected); a horizontal
pyranometer's reading is close to it for a high sun across the line and below it for a low one.

Every problem with a weather file raises one :class:`WeatherError` naming the file, the line
(every line of the file counts, comments included) and the column, the value with its unit
and what was expected. pvlib is imported only for the site.
"""

from __future__ import annotations

import math
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.core.params.weather import (
    MISSION_AMBIENT_RANGE_C,
    SiteParams,
    WeatherParams,
    parse_iso_time,
)
from linewalk.core.weather.series import WEATHER_COLUMNS, Weather, WeatherError, WeatherSample
from linewalk.core.weather.sun import clear_sky_irradiance_on_housing_w_per_m2
from linewalk.core.weather.table import WeatherTable, parse_weather_csv, read_weather_csv

__all__ = [
    "MISSION_AMBIENT_RANGE_C",
    "WEATHER_COLUMNS",
    "SiteParams",
    "Weather",
    "WeatherError",
    "WeatherParams",
    "WeatherSample",
    "WeatherTable",
    "clear_sky_irradiance_on_housing_w_per_m2",
    "load_weather",
    "parse_iso_time",
    "parse_weather_csv",
    "read_weather_csv",
]


def load_weather(
    params: WeatherParams, base_dir: Path | None = None, source: str = "[weather]"
) -> Weather:
    """The :class:`Weather` a ``[weather]`` table describes; a csv path is relative to
    ``base_dir`` (the mission file's folder)."""
    if params.csv is not None:
        path = Path(params.csv)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        return _weather_from_csv(params, path)
    assert params.ambient_temperature_c is not None  # the record's own check
    assert params.wind_speed_m_per_s is not None and params.wind_direction_deg is not None
    site = params.site
    if site is None:
        assert params.irradiance_w_per_m2 is not None
        return Weather.constant(
            params.ambient_temperature_c,
            params.wind_speed_m_per_s,
            params.wind_direction_deg,
            params.irradiance_w_per_m2,
            params.line_azimuth_deg,
            params.altitude_m,
            source,
        )
    count = math.floor(site.duration_s / site.step_s + 1e-9) + 1
    time_s = np.arange(count) * site.step_s
    if time_s[-1] < site.duration_s:
        time_s = np.append(time_s, site.duration_s)
    instants = [site.start_time + timedelta(seconds=float(t)) for t in time_s]
    irradiance = _clear_sky(params, instants)
    n = len(time_s)
    return Weather(
        time_s,
        np.full(n, params.ambient_temperature_c),
        np.full(n, params.wind_speed_m_per_s),
        np.full(n, params.wind_direction_deg),
        irradiance,
        params.line_azimuth_deg,
        params.altitude_m,
        f"{source} (clear sky at {site.latitude_deg:g}°, {site.longitude_deg:g}°)",
    )


def _clear_sky(params: WeatherParams, instants: Any) -> np.ndarray:
    """The clear-sky irradiance on the housings at the site's ``instants`` [W/m²]."""
    site = params.site
    assert site is not None
    return clear_sky_irradiance_on_housing_w_per_m2(
        site.latitude_deg,
        site.longitude_deg,
        params.altitude_m,
        instants,
        params.line_azimuth_deg,
        site.albedo,
    )


def _weather_from_csv(params: WeatherParams, path: Path) -> Weather:
    """The weather of a csv file: its sunshine from its own column or, with a
    ``[weather.site]``, the clear sky at the site (not both)."""
    site = params.site
    table = read_weather_csv(
        path,
        max_gap_s=params.max_gap_s,
        start=site.start_time if site else None,
        need_irradiance=site is None,
    )
    if "irradiance_w_per_m2" in table.values:
        if site is not None:
            raise WeatherError(
                f"{path}: column 'irradiance_w_per_m2' and a [weather.site] table both give "
                f"the sunshine: drop one"
            )
        irradiance = table.values["irradiance_w_per_m2"]
    else:
        assert site is not None  # the header check asked for the column otherwise
        if table.instants is None:  # pragma: no cover - a site always dates the rows
            raise WeatherError(f"{path}: the rows have no date for the sun")
        irradiance = _clear_sky(params, table.instants)
    return Weather(
        table.time_s,
        table.values["ambient_temperature_c"],
        table.values["wind_speed_m_per_s"],
        table.values["wind_direction_deg"],
        irradiance,
        params.line_azimuth_deg,
        params.altitude_m,
        str(path),
    )
