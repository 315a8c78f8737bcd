"""When to start: the mission run from every start time over a day of forecast weather.

For each candidate start the whole mission is simulated (the reference simulator, the mission's
strategy or the one asked for) with the forecast shifted so that the run begins there: the
plant, the observer and the controllers' design point all see the forecast's air, wind and sun
from that hour on (:mod:`linewalk.core.weather.air`). A start is *clear* when the run completes
without a thermal stop. Reported per start: thermal stops, energy recovered, peak winding and
flange (housing) temperatures, the run's duration and how it ended.

The forecast is a weather CSV (:mod:`linewalk.core.weather`); the mission's ``[weather]`` table gives
the line's azimuth, the altitude and, where the file has no irradiance column, the site whose
clear sky gives the sunshine. With ISO timestamps, ``date`` restricts the starts to that day
(in the file's UTC offset).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from datetime import date, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError
from linewalk.core.params.mission import run_step_s
from linewalk.core.params.weather import WeatherParams
from linewalk.core.units import joules_to_wh
from linewalk.core.vocabulary import EventKind
from linewalk.core.weather import load_weather, read_weather_csv
from linewalk.core.weather.series import Weather, WeatherError

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir


@dataclass(frozen=True)
class StartOption:
    """One start time and what the run from it did."""

    offset_s: float
    """start in the forecast's time [s from its origin]"""
    start: datetime | None
    thermal_stops: int
    recovered_wh: float
    peak_winding_c: float
    peak_flange_c: float
    duration_s: float
    ending: str
    """the run's last event (``mission_complete`` when it got there)"""
    ambient_at_start_c: float

    @property
    def clear(self) -> bool:
        """Completed without a thermal stop."""
        return self.thermal_stops == 0 and self.ending == EventKind.MISSION_COMPLETE.value

    def label(self) -> str:
        if self.start is not None:
            return self.start.isoformat(timespec="minutes")
        return f"{self.offset_s:g} s"

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": self.label(),
            "offset_s": self.offset_s,
            "clear": self.clear,
            "thermal_stops": self.thermal_stops,
            "recovered_wh": self.recovered_wh,
            "peak_winding_temperature_c": self.peak_winding_c,
            "peak_flange_temperature_c": self.peak_flange_c,
            "duration_s": self.duration_s,
            "ending": self.ending,
            "ambient_at_start_c": self.ambient_at_start_c,
        }


@dataclass(frozen=True)
class StartWindow:
    """The start times over the forecast and the weather they were run in."""

    mission: str
    strategy: str
    forecast: str
    weather: Weather
    origin: datetime | None
    options: tuple[StartOption, ...]
    elapsed_s: float

    @property
    def clear(self) -> tuple[StartOption, ...]:
        return tuple(o for o in self.options if o.clear)

    jobs: int = 1

    def lines(self) -> list[str]:
        out = [
            f"{'start':>22} {'clear':>5} {'stops':>5} {'recovered':>10} {'winding':>8} "
            f"{'flange':>7} {'ambient':>8}  ending"
        ]
        for o in self.options:
            out.append(
                f"{o.label():>22} {'yes' if o.clear else 'no':>5} {o.thermal_stops:>5d} "
                f"{o.recovered_wh:>7.3f} Wh {o.peak_winding_c:>6.1f} °C {o.peak_flange_c:>5.1f} °C "
                f"{o.ambient_at_start_c:>5.1f} °C  {o.ending}"
            )
        best = max(self.clear, key=lambda o: o.recovered_wh, default=None)
        out.append(
            f"{len(self.clear)} of {len(self.options)} starts need no thermal stop"
            + (f"; most energy from {best.label()} ({best.recovered_wh:.3f} Wh)" if best else "")
            + f" ({self.elapsed_s:.1f} s, strategy '{self.strategy}', reference simulator, "
            f"{self.jobs} process{'es' if self.jobs > 1 else ''})"
        )
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "strategy": self.strategy,
            "forecast": self.forecast,
            "engine": "reference simulator (linewalk.running.sim.simulator.simulate), one run per start",
            "elapsed_s": self.elapsed_s,
            "jobs": self.jobs,
            "options": [o.to_dict() for o in self.options],
        }


def forecast_weather(
    mission: Mission, forecast: str | Path, day: date | None = None
) -> tuple[Weather, datetime | None, float]:
    """The forecast as mission weather: (weather, its origin's date and time or None, the
    time [s from the origin] where the starts end: the day's end or the forecast's)."""
    params = mission.config.weather
    if params is None:
        raise ParameterError(
            f"{mission.source}: the window needs the mission's [weather] table (line_azimuth_deg "
            f"at least; a [weather.site] gives the sun where the forecast has no irradiance)"
        )
    site = params.site
    table = read_weather_csv(forecast, max_gap_s=params.max_gap_s, need_irradiance=site is None)
    origin: datetime | None = None
    stop_s = math.inf
    if table.instants is not None:
        first, last = table.instants[0], table.instants[-1]
        origin = first
        if day is not None:
            midnight = datetime(day.year, day.month, day.day, tzinfo=first.tzinfo)
            if not first <= midnight + timedelta(days=1) or last < midnight:
                raise WeatherError(
                    f"{forecast}: --date {day.isoformat()} is outside the forecast "
                    f"({first.isoformat()} to {last.isoformat()})"
                )
            origin = max(first, midnight)
            stop_s = (midnight + timedelta(days=1) - origin).total_seconds()
    elif day is not None:
        raise WeatherError(
            f"{forecast}: --date needs ISO timestamps (column 'time_iso'), the file has 'time_s'"
        )
    update: dict[str, Any] = {
        "csv": str(Path(forecast).resolve()),
        "ambient_temperature_c": None,
        "wind_speed_m_per_s": None,
        "wind_direction_deg": None,
        "irradiance_w_per_m2": None,
    }
    if site is not None and origin is not None:
        update["site"] = site.model_copy(update={"start": origin.isoformat()})
    weather = load_weather(WeatherParams.model_validate({**params.model_dump(), **update}))
    return weather, origin, min(stop_s, weather.end_s)


def _run_from(
    run: tuple[Mission, str, float | None, MotorAir, datetime | None],
) -> StartOption | None:
    """One start: the mission in the weather ``air`` (shifted to the start); None if the run
    outlasted the forecast."""
    from linewalk.running.sim.simulator import simulate

    mission, strategy, step_s, air, origin = run
    try:
        result = simulate(mission, strategy, step_s=step_s, air=air)
    except WeatherError:
        return None
    s = result.signals
    return StartOption(
        offset_s=air.offset_s,
        start=None if origin is None else origin + timedelta(seconds=air.offset_s),
        thermal_stops=len(result.events_of(EventKind.THERMAL_STOP)),
        recovered_wh=joules_to_wh(result.audit.recovered_j),
        peak_winding_c=float(
            max(s["winding_temperature_front_c"].max(), s["winding_temperature_rear_c"].max())
        ),
        peak_flange_c=float(
            max(s["housing_temperature_front_c"].max(), s["housing_temperature_rear_c"].max())
        ),
        duration_s=float(s["time_s"][-1]),
        ending=result.events[-1].kind.value if result.events else "none",
        ambient_at_start_c=air.ambient_c(0.0),
    )


#: the shortest time between two starts tried [s]: a forecast's rows are some minutes to an
#: hour apart and each start is a whole mission run (a day at 1 min is 1,440 runs already)
MIN_START_EVERY_S = 60.0


def start_window(
    mission: Mission,
    forecast: str | Path,
    day: date | None = None,
    every_s: float = 3600.0,
    strategy: str | None = None,
    step_s: float | None = None,
    jobs: int = 1,
) -> StartWindow:
    """Run the mission from every ``every_s`` of the forecast (of ``day``) and report each,
    ``jobs`` runs at a time (processes)."""
    from linewalk.core.weather.air import MotorAir, expected_duration_s

    run_step_s(mission.config, step_s, "start_window(step_s=...)")  # before any run starts
    if not every_s >= MIN_START_EVERY_S:
        raise ParameterError(
            f"every_s = {every_s:g} s: expected at least {MIN_START_EVERY_S:g} s between starts "
            "(a forecast's rows are some minutes to an hour apart; each start is a whole run)"
        )
    began = time.perf_counter()
    weather, origin, stop_s = forecast_weather(mission, forecast, day)
    base = mission.motor_air()
    assert base is not None  # the forecast needs [weather], checked above
    air = MotorAir(weather, base.surface, robot_speed_cooling=base.robot_speed_cooling)
    strategy = strategy or mission.config.strategy
    # the last start leaves the run the mission's expected time within the forecast
    last = min(stop_s, weather.end_s - expected_duration_s(mission.line, mission.robot))
    offsets = [float(t) for t in np.arange(0.0, max(last, 0.0) + 1e-9, every_s)]
    runs = [(mission, strategy, step_s, air.shifted(t), origin) for t in offsets]
    if jobs > 1 and len(runs) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            found = list(pool.map(_run_from, runs))
    else:
        found = [_run_from(run) for run in runs]
    options = [o for o in found if o is not None]
    return StartWindow(
        mission.config.name,
        strategy,
        str(forecast),
        weather,
        origin,
        tuple(options),
        time.perf_counter() - began,
        jobs,
    )
