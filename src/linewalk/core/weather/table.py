"""The weather CSV reader: every problem one :class:`WeatherError` naming file, line, column,
the value with its unit and what was expected."""

from __future__ import annotations

import csv as _csv
import difflib
import math
import os
from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np

from linewalk.core.params.weather import (
    MAX_IRRADIANCE_W_PER_M2,
    MAX_WIND_SPEED_M_PER_S,
    MISSION_AMBIENT_RANGE_C,
    parse_iso_time,
)
from linewalk.core.weather.series import VALUE_COLUMNS, WEATHER_COLUMNS, WeatherError


@dataclass(frozen=True)
class _Cell:
    source: str
    line: int
    column: str
    text: str

    def fail(self, expected: str) -> WeatherError:
        unit = WEATHER_COLUMNS[self.column][1]
        return WeatherError(
            f"{self.source}: line {self.line}, column {self.column!r} = "
            f"{self.text!r} [{unit}]: expected {expected}"
        )

    def number(self, low: float | None = None, high: float | None = None) -> float:
        unit = WEATHER_COLUMNS[self.column][1]
        if low is not None and high is not None:
            kind = f"a number from {low:g} to {high:g} {unit}"
        elif low is not None:
            kind = f"a number ≥ {low:g} {unit}"
        else:
            kind = f"a finite number [{unit}]"
        if self.text == "":
            raise self.fail(f"{kind}, found an empty cell (a gap: every row needs every column)")
        try:
            value = float(self.text)
        except ValueError:
            raise self.fail(kind) from None
        if not math.isfinite(value):
            raise self.fail(f"{kind}, not {self.text}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise self.fail(kind)
        return value


def _header_problem(names: list[str], need_irradiance: bool) -> str | None:
    quantities = {q: col for col, (q, _, _) in WEATHER_COLUMNS.items() if col != "time_iso"}
    for position, name in enumerate(names, start=1):
        if name in WEATHER_COLUMNS:
            continue
        where = f"column {position} {name!r}"
        if name in quantities:
            col = quantities[name]
            return (
                f"{where} names no unit: write {col!r} [{WEATHER_COLUMNS[col][1]}] "
                f"(every column spells its unit)"
            )
        for quantity, col in quantities.items():
            if name.startswith(quantity + "_"):
                return (
                    f"{where}: unit {name[len(quantity) + 1 :]!r} not accepted for "
                    f"{quantity}; expected {col!r} [{WEATHER_COLUMNS[col][1]}]"
                )
        close = difflib.get_close_matches(name, list(WEATHER_COLUMNS), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return f"{where}: unknown column{hint}"
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        return f"column {dupes[0]!r} appears more than once"
    times = [n for n in ("time_s", "time_iso") if n in names]
    if len(times) != 1:
        return "give the time as exactly one of 'time_s' [s] or 'time_iso' [ISO 8601]" + (
            ", not both" if times else ", none found"
        )
    required = [c for c in VALUE_COLUMNS if c != "irradiance_w_per_m2" or need_irradiance]
    missing = [c for c in required if c not in names]
    if missing:
        extra = (
            " (or a [weather.site] table to compute the irradiance)"
            if missing == ["irradiance_w_per_m2"]
            else ""
        )
        return f"missing column(s) {', '.join(map(repr, missing))}{extra}"
    return None


@dataclass(frozen=True)
class WeatherTable:
    """The rows of a weather file, validated: times [s from the start] and their values."""

    time_s: np.ndarray
    values: dict[str, np.ndarray]
    instants: tuple[datetime, ...] | None
    """the rows' absolute times, where the file gives them (or the site's start does)"""
    lines: tuple[int, ...]


def _decode(raw: bytes, source: str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        before = raw[: error.start]
        line = before.count(b"\n") + 1
        line_start = before.rfind(b"\n") + 1
        field_index = raw[line_start : error.start].count(b",")
        header = None
        for candidate in raw.splitlines():
            text = candidate.decode("utf-8", errors="replace").strip()
            if text and not text.lstrip().startswith("#"):
                header = next(_csv.reader([text.lstrip("\ufeff")]))
                break
        column = (
            f"column {header[field_index].strip()!r}"
            if header and field_index < len(header)
            else f"field {field_index + 1}"
        )
        raise WeatherError(
            f"{source}: line {line}, {column}: not UTF-8 text: byte 0x{raw[error.start]:02x} "
            f"(byte {error.start} of the file); save the file as UTF-8"
        ) from None


#: value column -> (lowest, highest) accepted, in its unit (None: unbounded)
_LIMITS: dict[str, tuple[float | None, float | None]] = {
    "ambient_temperature_c": MISSION_AMBIENT_RANGE_C,
    "wind_speed_m_per_s": (0.0, MAX_WIND_SPEED_M_PER_S),
    "wind_direction_deg": (0.0, 360.0),
    "irradiance_w_per_m2": (0.0, MAX_IRRADIANCE_W_PER_M2),
}


def _timestamp(cell: _Cell) -> datetime:
    """A ``time_iso`` cell's instant."""
    if cell.text == "":
        raise cell.fail("a timestamp, found an empty cell (a gap: every row needs every column)")
    when = parse_iso_time(cell.text)
    if when is None:
        raise cell.fail(
            "an ISO 8601 date and time with a UTC offset, e.g. "
            "'2024-06-21T10:00:00+02:00' or '2024-06-21T08:00:00Z'"
        )
    return when


def _check_order(
    cell: _Cell, t: float, previous: float | None, previous_row: str, max_gap_s: float
) -> None:
    """A row's time ``t`` [s] after the previous row's (``previous_row``: its line and text),
    at most ``max_gap_s`` later; the first row at or before time 0."""
    if previous is None:
        if t > 0.0:
            raise cell.fail(
                "a time at or before the mission's start (time 0): the series must cover it"
            )
        return
    if not t > previous:
        raise cell.fail(f"a time after line {previous_row}: rows must be in increasing time order")
    if t - previous > max_gap_s:
        raise cell.fail(
            f"at most max_gap_s = {max_gap_s:g} s after line {previous_row}, found "
            f"{t - previous:g} s: a gap (rows missing?); fill it or raise max_gap_s"
        )


def parse_weather_csv(
    text: str,
    source: str = "<weather>",
    *,
    max_gap_s: float = 3600.0,
    start: datetime | None = None,
    need_irradiance: bool = True,
) -> WeatherTable:
    """Validate a weather CSV (text) into a :class:`WeatherTable`.

    Lines whose first non-blank character is ``#`` are comments, blank lines are skipped. With
    ``time_iso`` the mission's time 0 is ``start`` if given, else the first row; with
    ``time_s`` it is 0 s, and ``start`` (if given) dates the rows. The rows must cover time 0
    and may not be further apart than ``max_gap_s``."""
    lines = [
        (n, ln)
        for n, ln in enumerate(text.splitlines(), start=1)
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise WeatherError(f"{source}: no header line found (the file is empty or all comments)")
    header_line, header_text = lines[0]
    names = [c.strip() for c in next(_csv.reader([header_text]))]
    problem = _header_problem(names, need_irradiance)
    if problem:
        raise WeatherError(
            f"{source}: line {header_line} (header): {problem}; accepted columns: "
            f"{', '.join(WEATHER_COLUMNS)}"
        )
    if len(lines) < 3:
        raise WeatherError(
            f"{source}: found {len(lines) - 1} data row(s); a time series needs at "
            f"least 2 (give constant weather in the [weather] table instead)"
        )
    time_column = "time_s" if "time_s" in names else "time_iso"
    value_columns = [c for c in VALUE_COLUMNS if c in names]
    times: list[float] = []
    instants: list[datetime] = []
    values: dict[str, list[float]] = {c: [] for c in value_columns}
    numbers: list[int] = []
    previous_text = ""
    origin = start
    for n, ln in lines[1:]:
        cells = [c.strip() for c in next(_csv.reader([ln]))]
        if len(cells) != len(names):
            raise WeatherError(
                f"{source}: line {n}: expected {len(names)} cells "
                f"({', '.join(names)}), found {len(cells)}: {ln!r}"
            )
        row = dict(zip(names, cells, strict=True))
        cell = _Cell(source, n, time_column, row[time_column])
        if time_column == "time_s":
            t = cell.number()
            if start is not None:
                instants.append(start + timedelta(seconds=t))
        else:
            when = _timestamp(cell)
            if origin is None:
                origin = when
            instants.append(when)
            t = (when - origin).total_seconds()
        _check_order(
            cell,
            t,
            times[-1] if times else None,
            f"{numbers[-1]} ({previous_text!r})" if numbers else "",
            max_gap_s,
        )
        times.append(t)
        numbers.append(n)
        previous_text = cell.text
        for column in value_columns:
            low, high = _LIMITS[column]
            values[column].append(_Cell(source, n, column, row[column]).number(low, high))
    return WeatherTable(
        np.array(times),
        {c: np.array(v) for c, v in values.items()},
        tuple(instants) if instants else None,
        tuple(numbers),
    )


def read_weather_csv(
    path: str | os.PathLike[str],
    *,
    max_gap_s: float = 3600.0,
    start: datetime | None = None,
    need_irradiance: bool = True,
) -> WeatherTable:
    """:func:`parse_weather_csv` on the file at ``path`` (UTF-8, optional BOM)."""
    source = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except FileNotFoundError:
        raise WeatherError(f"{source}: file not found (expected a weather CSV)") from None
    return parse_weather_csv(
        _decode(raw, source),
        source,
        max_gap_s=max_gap_s,
        start=start,
        need_irradiance=need_irradiance,
    )
