"""The ``[weather]`` table of a mission: constant, csv or site, and the site itself."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from pydantic import Field, model_validator

from linewalk.core.params.base import Record, check

#: the strongest wind a weather input may give [m/s]: beyond the reference wind any overhead
#: line is designed for (IEC 60826's, some 20-50 m/s, 10 min mean) and a hurricane's sustained
#: wind; no robot works a line in it (the housing's TB 601 cooling is not defined beyond)
MAX_WIND_SPEED_M_PER_S = 60.0
#: the most sunshine a weather input may give on the housing [W/m²]: above the solar
#: constant (1,361 W/m² outside the atmosphere) that clear-sky irradiance at the ground stays
#: under, with room for the ground's reflection (CIGRE TB 601 eq. 9)
MAX_IRRADIANCE_W_PER_M2 = 1500.0

#: air temperatures accepted [°C], the mission's own range
MISSION_AMBIENT_RANGE_C = (-40.0, 60.0)


def parse_iso_time(text: str) -> datetime | None:
    """A timestamp with a UTC offset, or None if ``text`` is not one."""
    try:
        value = datetime.fromisoformat(text)
    except ValueError:
        return None
    return value if value.utcoffset() is not None else None


class SiteParams(Record):
    """Where and when: the sun's irradiance on the housing from pvlib's clear sky."""

    latitude_deg: float = Field(ge=-90.0, le=90.0, allow_inf_nan=False)
    longitude_deg: float = Field(ge=-180.0, le=180.0, allow_inf_nan=False)
    start: str = Field(min_length=1, description="mission start, ISO 8601 with a UTC offset")
    albedo: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] = 0.2
    """ground albedo F of TB 601 eq. 9 (its table: 0.2 for soil, grass and crops)"""
    duration_s: Annotated[float, Field(gt=0.0, le=7 * 86_400.0, allow_inf_nan=False)] = 86_400.0
    """how long after the start the sun is computed"""
    step_s: Annotated[float, Field(ge=1.0, le=3600.0, allow_inf_nan=False)] = 60.0
    """spacing of the computed irradiance (interpolated linearly between), at least 1 s: the
    sun moves 0.004° a second and clear-sky irradiance changes over minutes, and a shorter
    spacing over a week's ``duration_s`` only fills memory"""

    @model_validator(mode="after")
    def _start_has_offset(self) -> SiteParams:
        check(
            parse_iso_time(self.start) is not None,
            "start",
            self.start,
            "an ISO 8601 date and time with a UTC offset, e.g. '2024-06-21T10:00:00+02:00'",
        )
        check(
            self.step_s <= self.duration_s,
            "step_s",
            self.step_s,
            f"at most duration_s = {self.duration_s} s",
        )
        return self

    @property
    def start_time(self) -> datetime:
        value = parse_iso_time(self.start)
        assert value is not None  # checked on construction
        return value


class WeatherParams(Record):
    """A mission's ``[weather]`` table: constant values, a csv file, or a site (module doc)."""

    line_azimuth_deg: float = Field(ge=0.0, lt=360.0, allow_inf_nan=False)
    altitude_m: float = Field(default=0.0, ge=-500.0, le=9000.0, allow_inf_nan=False)
    ambient_temperature_c: float | None = Field(
        default=None,
        ge=MISSION_AMBIENT_RANGE_C[0],
        le=MISSION_AMBIENT_RANGE_C[1],
        allow_inf_nan=False,
    )
    wind_speed_m_per_s: float | None = Field(
        default=None, ge=0.0, le=MAX_WIND_SPEED_M_PER_S, allow_inf_nan=False
    )
    wind_direction_deg: float | None = Field(default=None, ge=0.0, le=360.0, allow_inf_nan=False)
    irradiance_w_per_m2: float | None = Field(
        default=None, ge=0.0, le=MAX_IRRADIANCE_W_PER_M2, allow_inf_nan=False
    )
    csv: str | None = Field(
        default=None, min_length=1, description="weather time series, relative to the mission file"
    )
    max_gap_s: float = Field(default=3600.0, gt=0.0, allow_inf_nan=False)
    """largest time step between two rows of the csv; a larger one is a gap"""
    site: SiteParams | None = None

    @model_validator(mode="after")
    def _one_source_per_value(self) -> WeatherParams:
        constants = {
            "ambient_temperature_c": self.ambient_temperature_c,
            "wind_speed_m_per_s": self.wind_speed_m_per_s,
            "wind_direction_deg": self.wind_direction_deg,
            "irradiance_w_per_m2": self.irradiance_w_per_m2,
        }
        if self.csv is not None:
            for name, value in constants.items():
                check(
                    value is None,
                    name,
                    value,
                    f"no value: with csv = {self.csv!r} the weather comes from the file",
                )
            return self
        for name in ("ambient_temperature_c", "wind_speed_m_per_s", "wind_direction_deg"):
            check(
                constants[name] is not None,
                name,
                None,
                "a value (or give csv = 'file' with a time series)",
            )
        if self.site is None:
            check(
                self.irradiance_w_per_m2 is not None,
                "irradiance_w_per_m2",
                None,
                "a value (or a [weather.site] table to compute it, or a csv file)",
            )
        else:
            check(
                self.irradiance_w_per_m2 is None,
                "irradiance_w_per_m2",
                self.irradiance_w_per_m2,
                "no value: the [weather.site] table computes it",
            )
        return self
