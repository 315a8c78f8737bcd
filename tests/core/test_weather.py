"""Tests for linewalk.core.weather: the [weather] table, the CSV reader (every bad input is one
message naming the line and the column), interpolation, and the clear sky from the site
(pvlib) against hand geometry and linerate's independent CIGRE TB 601 sun."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from linewalk.core.params.base import ParameterError, build
from linewalk.core.weather import (
    WEATHER_COLUMNS,
    Weather,
    WeatherError,
    WeatherParams,
    clear_sky_irradiance_on_housing_w_per_m2,
    load_weather,
    parse_weather_csv,
    read_weather_csv,
)

HEADER = "time_s,ambient_temperature_c,wind_speed_m_per_s,wind_direction_deg,irradiance_w_per_m2"
GOOD = f"""# weather at tower 114, from the site's station (test data)
{HEADER}
0,20.0,1.0,350,0
600,22.0,3.0,10,500

1200,24.0,2.0,20,800
"""
ZURICH = {"latitude_deg": 47.37, "longitude_deg": 8.54}


def write(tmp_path: Path, text: str | bytes, name: str = "weather.csv") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def weather_from(text: str, tmp_path: Path, **extra: object) -> Weather:
    write(tmp_path, text)
    params = build(WeatherParams, {"line_azimuth_deg": 0.0, "csv": "weather.csv", **extra})
    return load_weather(params, tmp_path)


# --- the good path ------------------------------------------------------------------------------


def test_constant_weather_holds_at_every_time() -> None:
    params = build(
        WeatherParams,
        {
            "line_azimuth_deg": 45.0,
            "ambient_temperature_c": 31.0,
            "wind_speed_m_per_s": 3.0,
            "wind_direction_deg": 270.0,
            "irradiance_w_per_m2": 900.0,
        },
    )
    weather = load_weather(params)
    for t in (0.0, 1.5, 86_400.0 * 3):
        assert weather.at(t) == (31.0, 3.0, 270.0, 900.0)
    assert weather.at(10.0).irradiance_w_per_m2 == 900.0  # a named record as well
    assert weather.line_azimuth_deg == 45.0 and weather.end_s == math.inf


def test_csv_interpolates_linearly_between_rows(tmp_path: Path) -> None:
    weather = weather_from(GOOD, tmp_path)
    # at 300 s, halfway between the first two rows: (20+22)/2, (1+3)/2, 250 W/m²
    assert weather.at(300.0)[0] == pytest.approx(21.0, abs=1e-12)
    assert weather.at(300.0)[1] == pytest.approx(2.0, abs=1e-12)
    assert weather.at(300.0)[3] == pytest.approx(250.0, abs=1e-12)
    # at 900 s, halfway between rows 2 and 3: 23 °C, 2.5 m/s, 15°, 650 W/m²
    assert tuple(weather.at(900.0)) == pytest.approx((23.0, 2.5, 15.0, 650.0), abs=1e-12)
    # every row exactly
    assert tuple(weather.at(0.0)) == (20.0, 1.0, 350.0, 0.0)
    assert tuple(weather.at(1200.0)) == (24.0, 2.0, 20.0, 800.0)
    assert weather.end_s == 1200.0


def test_wind_direction_turns_the_short_way_round_north(tmp_path: Path) -> None:
    weather = weather_from(GOOD, tmp_path)
    # 350° → 10° passes north: at 300 s it is 0° (not 180°), at 150 s 355°
    assert weather.at(300.0).wind_direction_deg % 360.0 == pytest.approx(0.0, abs=1e-9)
    assert weather.at(150.0).wind_direction_deg == pytest.approx(355.0, abs=1e-9)


def test_a_time_outside_the_file_is_an_error(tmp_path: Path) -> None:
    weather = weather_from(GOOD, tmp_path)
    with pytest.raises(
        WeatherError, match=r"time 1200.5 s is outside the weather's 0.0 s to 1200.0 s"
    ):
        weather.at(1200.5)


def test_iso_timestamps_with_offsets_count_from_the_first_row(tmp_path: Path) -> None:
    text = (
        HEADER.replace("time_s", "time_iso")
        + """
2024-06-21T10:00:00+02:00,20,1,90,100
2024-06-21T08:30:00Z,26,4,90,400
"""
    )
    weather = weather_from(text, tmp_path)
    # the second row is 10:30 at +02:00: 1800 s later
    assert weather.end_s == 1800.0
    assert weather.at(900.0).ambient_temperature_c == pytest.approx(23.0, abs=1e-12)


def test_a_bom_and_comment_lines_are_accepted(tmp_path: Path) -> None:
    path = write(tmp_path, ("\ufeff" + GOOD).encode("utf-8"))
    table = read_weather_csv(path)
    assert table.lines == (3, 4, 6)  # every line of the file counts, comments included


def test_a_csv_without_irradiance_takes_the_clear_sky_of_the_site(tmp_path: Path) -> None:
    text = """time_s,ambient_temperature_c,wind_speed_m_per_s,wind_direction_deg
0,20,1,90
3600,21,1,90
"""
    weather = weather_from(text, tmp_path, site={**ZURICH, "start": "2024-06-21T12:00:00+02:00"})
    expected = clear_sky_irradiance_on_housing_w_per_m2(
        47.37,
        8.54,
        0.0,
        [datetime(2024, 6, 21, 10, tzinfo=UTC), datetime(2024, 6, 21, 11, tzinfo=UTC)],
        0.0,
        0.2,
    )
    assert weather.at(0.0).irradiance_w_per_m2 == pytest.approx(expected[0], rel=1e-12)
    assert weather.at(3600.0).irradiance_w_per_m2 == pytest.approx(expected[1], rel=1e-12)
    assert 800.0 < expected[0] < 1300.0


def test_site_weather_covers_its_duration_on_a_grid() -> None:
    params = build(
        WeatherParams,
        {
            "line_azimuth_deg": 0.0,
            "ambient_temperature_c": 25.0,
            "wind_speed_m_per_s": 2.0,
            "wind_direction_deg": 180.0,
            "altitude_m": 450.0,
            "site": {
                **ZURICH,
                "start": "2024-12-21T20:00:00+01:00",
                "duration_s": 7200.0,
                "step_s": 300.0,
            },
        },
    )
    weather = load_weather(params)
    assert weather.end_s == 7200.0 and len(weather.time_s) == 25
    assert weather.at(3600.0).irradiance_w_per_m2 == 0.0  # night
    assert weather.at(3600.0)[:3] == (25.0, 2.0, 180.0)
    assert weather.altitude_m == 450.0


def test_a_site_step_below_a_second_is_refused() -> None:
    """The sun's spacing over up to a week: 1e-9 s would ask for 6e14 samples."""
    data = {
        "line_azimuth_deg": 0.0,
        "ambient_temperature_c": 25.0,
        "wind_speed_m_per_s": 2.0,
        "wind_direction_deg": 180.0,
        "site": {**ZURICH, "start": "2024-12-21T20:00:00+01:00", "step_s": 1e-9},
    }
    with pytest.raises(ParameterError) as error:
        build(WeatherParams, data)
    assert "site.step_s = 1e-09 s: Input should be greater than or equal to 1" in str(error.value)


# --- the clear sky ------------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:.*dayofyear is deprecated")
def test_sun_overhead_gives_the_global_irradiance_with_ground_reflection() -> None:
    """Sun near the zenith (equator, equinox, local noon): sin η = 1 and sin H_s ≈ 1, so TB 601
    eq. 9 reads I_T = (DNI + DHI)·(1 + F·π/2) ≈ GHI·(1 + F·π/2), whatever the line's azimuth."""
    import pandas as pd
    import pvlib

    noon = datetime(2024, 3, 20, 12, 7, tzinfo=UTC)  # solar noon at longitude 0 that day
    ghi = float(
        pvlib.location.Location(0.0, 0.0).get_clearsky(pd.DatetimeIndex([noon]))["ghi"].iloc[0]
    )
    for azimuth in (0.0, 45.0, 90.0):
        value = clear_sky_irradiance_on_housing_w_per_m2(0.0, 0.0, 0.0, [noon], azimuth, 0.2)[0]
        assert value == pytest.approx(ghi * (1.0 + 0.2 * math.pi / 2.0), rel=0.01)


def test_night_gives_no_sunshine() -> None:
    night = [datetime(2024, 6, 21, 23, 30, tzinfo=UTC), datetime(2024, 12, 21, 2, tzinfo=UTC)]
    assert np.all(
        clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 0.0, night, 0.0, 0.2) == 0.0
    )


def test_clear_sky_agrees_with_lineraters_own_tb601_sun() -> None:
    """An independent model: linerate's Cigre601 (TB 601 eq. 9-13, its own solar position and
    clear-sky beam) on a 'conductor' along the housing's axis. The clear-sky models differ
    (Ineichen vs TB 601's Sharma fit), so: within 15 % when the sun is above 30°, and both see
    the same geometry (a morning sun from the east shines more on an axis running north)."""
    import linerate

    conductor = linerate.Conductor(
        core_diameter=0.0,
        conductor_diameter=0.04,
        outer_layer_strand_diameter=0.0,
        emissivity=0.9,
        solar_absorptivity=0.9,
        temperature1=20.0,
        temperature2=80.0,
        resistance_at_temperature1=1e-4,
        resistance_at_temperature2=1.2e-4,
        aluminium_cross_section_area=float("nan"),
        constant_magnetic_effect=1.0,
        current_density_proportional_magnetic_effect=0.0,
        max_magnetic_core_relative_resistance_increase=1.0,
    )
    air = linerate.Weather(
        air_temperature=25.0, wind_direction=0.0, wind_speed=0.0, ground_albedo=0.2
    )

    def theirs(when: datetime, axis_to_east: bool) -> float:
        end = (47.37, 8.55) if axis_to_east else (47.38, 8.54)
        span = linerate.Span(
            conductor, linerate.Tower(8.54, 47.37, 0.0), linerate.Tower(end[1], end[0], 0.0), 1
        )
        model = linerate.Cigre601(span, air, np.datetime64(when.replace(tzinfo=None)))
        return float(model.compute_global_radiation_intensity())

    times = [datetime(2024, 6, 21, hour, tzinfo=UTC) for hour in (8, 10, 12, 14)]
    # line toward north: the axis runs east-west; line toward east: the axis runs north-south
    ours_ew = clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 0.0, times, 0.0, 0.2)
    ours_ns = clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 0.0, times, 90.0, 0.2)
    for k, when in enumerate(times):
        assert ours_ew[k] == pytest.approx(theirs(when, True), rel=0.15)
        assert ours_ns[k] == pytest.approx(theirs(when, False), rel=0.15)
    morning = datetime(2024, 6, 21, 6, tzinfo=UTC)
    ew, ns = (
        clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 0.0, [morning], 0.0, 0.2)[0],
        clear_sky_irradiance_on_housing_w_per_m2(47.37, 8.54, 0.0, [morning], 90.0, 0.2)[0],
    )
    assert ns > ew
    assert theirs(morning, False) > theirs(morning, True)


# --- the [weather] table ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"ambient_temperature_c": 25.0, "wind_speed_m_per_s": 2.0, "wind_direction_deg": 90.0},
            "irradiance_w_per_m2 = None W/m²: expected a value",
        ),
        (
            {"csv": "w.csv", "wind_speed_m_per_s": 2.0},
            "wind_speed_m_per_s = 2.0 m/s: expected no value: with csv = 'w.csv'",
        ),
        (
            {
                "ambient_temperature_c": 25.0,
                "wind_speed_m_per_s": 2.0,
                "wind_direction_deg": 90.0,
                "irradiance_w_per_m2": 500.0,
                "site": {**ZURICH, "start": "2024-06-21T10:00:00Z"},
            },
            "irradiance_w_per_m2 = 500.0 W/m²: expected no value: the \\[weather.site\\] table",
        ),
        (
            {
                "ambient_temperature_c": 25.0,
                "wind_speed_m_per_s": -2.0,
                "wind_direction_deg": 90.0,
                "irradiance_w_per_m2": 0.0,
            },
            "wind_speed_m_per_s = -2.0 m/s: Input should be greater",
        ),
        (
            {
                "ambient_temperature_c": 25.0,
                "wind_speed_m_per_s": 2.0,
                "wind_direction_deg": 90.0,
                "irradiance_w_per_m2": -1.0,
            },
            "irradiance_w_per_m2 = -1.0 W/m²: Input should be greater",
        ),
        (
            {"csv": "w.csv", "site": {**ZURICH, "start": "2024-06-21T10:00:00"}},
            "site.start = '2024-06-21T10:00:00': expected an ISO 8601 date and time with a UTC",
        ),
        ({"csv": "w.csv", "wind_speed": 2.0}, "unknown key 'wind_speed'; did you mean"),
    ],
)
def test_bad_weather_table_names_the_field(data: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        build(WeatherParams, {"line_azimuth_deg": 10.0, **data}, "mission.toml")


def test_line_azimuth_is_required() -> None:
    with pytest.raises(ParameterError, match=r"missing required key 'line_azimuth_deg' \[°\]"):
        build(WeatherParams, {"csv": "w.csv"}, "mission.toml")


def test_irradiance_from_both_the_file_and_the_site_is_refused(tmp_path: Path) -> None:
    with pytest.raises(WeatherError, match=r"column 'irradiance_w_per_m2' and a \[weather\.site\]"):
        weather_from(GOOD, tmp_path, site={**ZURICH, "start": "2024-06-21T10:00:00Z"})


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    params = build(WeatherParams, {"line_azimuth_deg": 0.0, "csv": "nowhere.csv"})
    with pytest.raises(WeatherError, match=r"nowhere.csv: file not found"):
        load_weather(params, tmp_path)


# --- every bad input of the file: one message naming the line and the column --------------------


def row_file(*rows: str, header: str = HEADER) -> str:
    return "\n".join([header, *rows]) + "\n"


BAD_FILES = {
    # gaps
    "empty cell": (
        row_file("0,20,1,90,0", "600,21,,90,0"),
        (
            "line 3, column 'wind_speed_m_per_s' = '' [m/s]: expected a number from 0 to 60 m/s, "
            "found an empty cell (a gap"
        ),
    ),
    "empty time": (
        row_file("0,20,1,90,0", ",21,1,90,0"),
        ("line 3, column 'time_s' = '' [s]: expected a finite number [s], found an empty cell"),
    ),
    "missing rows": (
        row_file("0,20,1,90,0", "3600,21,1,90,0", "10800,22,1,90,0"),
        (
            "line 4, column 'time_s' = '10800' [s]: expected at most max_gap_s = 3600 s "
            "after line 3 ('3600'), found 7200 s: a gap"
        ),
    ),
    "short row": (
        row_file("0,20,1,90,0", "600,21,1,90"),
        "line 3: expected 5 cells (time_s, ambient_temperature_c, ",
    ),
    # order
    "unsorted": (
        row_file("0,20,1,90,0", "1200,21,1,90,0", "600,22,1,90,0"),
        (
            "line 4, column 'time_s' = '600' [s]: expected a time after line 3 ('1200'): "
            "rows must be in increasing time order"
        ),
    ),
    "repeated time": (
        row_file("0,20,1,90,0", "0,21,1,90,0"),
        "line 3, column 'time_s' = '0' [s]: expected a time after line 2",
    ),
    "unsorted iso": (
        row_file(
            "2024-06-21T10:00:00+02:00,20,1,90,0",
            "2024-06-21T07:59:00Z,21,1,90,0",
            header=HEADER.replace("time_s", "time_iso"),
        ),
        (
            "line 3, column 'time_iso' = '2024-06-21T07:59:00Z' [ISO 8601]: expected a "
            "time after line 2 ('2024-06-21T10:00:00+02:00')"
        ),
    ),
    "late start": (
        row_file("60,20,1,90,0", "600,21,1,90,0"),
        ("line 2, column 'time_s' = '60' [s]: expected a time at or before the mission's start"),
    ),
    # signs and ranges
    "negative wind": (
        row_file("0,20,1,90,0", "600,21,-0.5,90,0"),
        ("line 3, column 'wind_speed_m_per_s' = '-0.5' [m/s]: expected a number from 0 to 60 m/s"),
    ),
    "negative irradiance": (
        row_file("0,20,1,90,0", "600,21,1,90,-3"),
        (
            "line 3, column 'irradiance_w_per_m2' = '-3' [W/m²]: expected a number from 0 to 1500 W/m²"
        ),
    ),
    "direction beyond 360": (
        row_file("0,20,1,90,0", "600,21,1,400,0"),
        ("line 3, column 'wind_direction_deg' = '400' [°]: expected a number from 0 to 360 °"),
    ),
    "ambient out of range": (
        row_file("0,20,1,90,0", "600,75,1,90,0"),
        ("line 3, column 'ambient_temperature_c' = '75' [°C]: expected a number from -40 to 60 °C"),
    ),
    "nan": (
        row_file("0,20,1,90,0", "600,nan,1,90,0"),
        (
            "line 3, column 'ambient_temperature_c' = 'nan' [°C]: expected a number from -40 "
            "to 60 °C, not nan"
        ),
    ),
    "inf": (
        row_file("0,20,1,90,0", "600,21,inf,90,0"),
        (
            "line 3, column 'wind_speed_m_per_s' = 'inf' [m/s]: expected a number from 0 to 60 m/s, not inf"
        ),
    ),
    "text": (
        row_file("0,20,1,90,0", "600,21,1,NNE,0"),
        "line 3, column 'wind_direction_deg' = 'NNE' [°]: expected a number from 0 to 360",
    ),
    "naive timestamp": (
        row_file(
            "2024-06-21T10:00:00,20,1,90,0",
            "2024-06-21T11:00:00,20,1,90,0",
            header=HEADER.replace("time_s", "time_iso"),
        ),
        (
            "line 2, column 'time_iso' = '2024-06-21T10:00:00' [ISO 8601]: expected "
            "an ISO 8601 date and time with a UTC offset"
        ),
    ),
    # the header
    "no unit": (
        row_file("0,20,1,90,0", header=HEADER.replace("wind_speed_m_per_s", "wind_speed")),
        ("line 1 (header): column 3 'wind_speed' names no unit: write 'wind_speed_m_per_s' [m/s]"),
    ),
    "no unit on time": (
        row_file("0,20,1,90,0", header=HEADER.replace("time_s", "time")),
        "line 1 (header): column 1 'time' names no unit: write 'time_s' [s]",
    ),
    "wrong unit": (
        row_file("0,20,1,90,0", header=HEADER.replace("wind_speed_m_per_s", "wind_speed_km_per_h")),
        (
            "line 1 (header): column 3 'wind_speed_km_per_h': unit 'km_per_h' not "
            "accepted for wind_speed; expected 'wind_speed_m_per_s' [m/s]"
        ),
    ),
    "unknown column": (
        row_file("0,20,1,90,0,5", header=HEADER + ",humidity_percent"),
        "line 1 (header): column 6 'humidity_percent': unknown column",
    ),
    "misspelt column": (
        row_file("0,20,1,90,0", header=HEADER.replace("irradiance", "irradiance_")),
        "column 5 'irradiance__w_per_m2': unit '_w_per_m2' not accepted",
    ),
    "duplicate column": (
        row_file("0,20,1,90,0,1", header=HEADER + ",wind_speed_m_per_s"),
        "line 1 (header): column 'wind_speed_m_per_s' appears more than once",
    ),
    "two time columns": (
        row_file("0,20,1,90,0,x", header=HEADER + ",time_iso"),
        ("give the time as exactly one of 'time_s' [s] or 'time_iso' [ISO 8601], not both"),
    ),
    "missing column": (
        row_file("0,20,1,0", header=HEADER.replace(",wind_direction_deg", "")),
        "line 1 (header): missing column(s) 'wind_direction_deg'",
    ),
    "only a header": (row_file(), "found 0 data row(s); a time series needs at least 2"),
    # a forecast's wind of 1e6 m/s or sun of 1e9 W/m² was accepted
    "hurricane beyond": (
        row_file("0,20,1e6,90,0", "600,20,1,90,0"),
        "line 2, column 'wind_speed_m_per_s' = '1e6' [m/s]: expected a number from 0 to 60 m/s",
    ),
    "sun beyond": (
        row_file("0,20,1,90,0", "600,20,1,90,1e9"),
        "line 3, column 'irradiance_w_per_m2' = '1e9' [W/m²]: expected a number from 0 to 1500",
    ),
    "empty": ("# nothing here\n\n", "no header line found"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_weather_file_is_one_message_naming_line_and_column(tmp_path: Path, case: str) -> None:
    text, message = BAD_FILES[case]
    path = write(tmp_path, text)
    with pytest.raises(WeatherError) as raised:
        read_weather_csv(path)
    shown = str(raised.value)
    assert shown.startswith(f"{path}: ")
    assert message in shown, shown
    assert "\n" not in shown  # one message


def test_a_file_that_is_not_utf8_names_the_byte_line_and_column(tmp_path: Path) -> None:
    # 'ü' is fine UTF-8 in the comment; a Latin-1 degree sign (0xb0) in a cell is not
    raw = (f"# Zürich\n{HEADER}\n0,20,1,90,0\n").encode() + b"600,21\xb0,1,90,0\n"
    path = write(tmp_path, raw)
    with pytest.raises(WeatherError) as raised:
        read_weather_csv(path)
    shown = str(raised.value)
    assert shown.startswith(
        f"{path}: line 4, column 'ambient_temperature_c': not UTF-8 text: byte 0xb0"
    )
    assert "save the file as UTF-8" in shown and "\n" not in shown


def test_a_larger_max_gap_accepts_sparse_rows(tmp_path: Path) -> None:
    text = row_file("0,20,1,90,0", "7200,21,1,90,0")
    weather = weather_from(text, tmp_path, max_gap_s=7200.0)
    assert weather.at(3600.0).ambient_temperature_c == pytest.approx(20.5, abs=1e-12)
    with pytest.raises(WeatherError, match="max_gap_s = 3600 s"):
        parse_weather_csv(text, "w.csv")


def test_an_iso_file_with_a_site_counts_from_the_site_start(tmp_path: Path) -> None:
    text = """time_iso,ambient_temperature_c,wind_speed_m_per_s,wind_direction_deg
2024-06-21T09:50:00+02:00,20,1,90
2024-06-21T10:50:00+02:00,21,1,90
"""
    weather = weather_from(text, tmp_path, site={**ZURICH, "start": "2024-06-21T10:00:00+02:00"})
    assert weather.time_s[0] == -600.0 and weather.end_s == 3000.0
    assert weather.at(0.0).ambient_temperature_c == pytest.approx(20.0 + 1.0 / 6.0, abs=1e-12)


def test_every_column_spells_its_unit() -> None:
    """The unit grammar: each accepted column ends in its unit (time_iso names its format)."""
    from linewalk.core.units import unit_of

    for column, (_quantity, unit, _meaning) in WEATHER_COLUMNS.items():
        assert column == "time_iso" or unit_of(column) == unit, column


def test_timestamps_in_other_zones_are_the_same_instant(tmp_path: Path) -> None:
    tz = timezone(timedelta(hours=-5))
    start = datetime(2024, 6, 21, 5, 0, tzinfo=tz)  # 10:00 UTC
    text = row_file("0,20,1,90,0", "600,21,1,90,0")
    table = parse_weather_csv(text, "w.csv", start=start)
    assert table.instants is not None
    assert table.instants[1] == datetime(2024, 6, 21, 10, 10, tzinfo=UTC)
