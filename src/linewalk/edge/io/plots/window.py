"""The start-window figure (``linewalk window``): the forecast over the day and, per start time,
the energy recovered and whether the run needed a thermal stop."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from linewalk.edge.io.plots.figure import FRONT_COLOUR, REAR_COLOUR, new_figure, save_figure
from linewalk.edge.io.plots.setting import RunSetting
from linewalk.running.planning.start_window import StartWindow

CLEAR_COLOUR = "#2a9d8f"
STOP_COLOUR = "#e76f51"


def plot_start_window(window: StartWindow, path: str | Path, setting: RunSetting) -> Path:
    """Air temperature, wind and sunshine of the forecast (top) and, per start, the energy
    recovered, green where no thermal stop was needed, red where one was (bottom; the axis
    from zero, each bar's value written on it, so a small difference is read, not drawn
    large). ``setting``: the forecast and the wire, for the title."""
    fig = new_figure(9.0, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    weather = window.weather
    hours = np.asarray(weather.time_s) / 3600.0
    top.plot(hours, weather.ambient_temperature_c, color=FRONT_COLOUR, label="air [°C]")
    top.plot(hours, weather.wind_speed_m_per_s, color=REAR_COLOUR, label="wind [m/s]")
    top.set_ylabel("air [°C], wind [m/s]")
    sun = top.twinx()
    sun.fill_between(hours, weather.irradiance_w_per_m2, color="#f4a261", alpha=0.3)
    sun.set_ylabel("sun on the housing [W/m²]")
    top.legend(loc="upper left")
    origin = window.origin.isoformat(timespec="minutes") if window.origin else "time 0"
    top.set_title(
        f"{window.mission}: start times from {origin}\n{setting.text()}", fontsize="medium"
    )
    starts = np.array([o.offset_s / 3600.0 for o in window.options])
    energy = np.array([o.recovered_wh for o in window.options])
    colours = [CLEAR_COLOUR if o.clear else STOP_COLOUR for o in window.options]
    width = 0.8 * (float(np.min(np.diff(starts))) if len(starts) > 1 else 1.0)
    bottom.bar(starts, energy, width=width, color=colours, align="edge")
    for x, o in zip(starts, window.options, strict=True):
        stops = f"{o.thermal_stops} stop(s)\n" if o.thermal_stops else ""
        bottom.annotate(
            f"{stops}{o.recovered_wh:.3f}",
            (x + width / 2, o.recovered_wh),
            ha="center",
            va="bottom",
            fontsize=7,
            rotation=90 if len(starts) > 12 else 0,
        )
    high = float(energy.max()) if len(energy) else 1.0
    bottom.set_ylim(0.0, 1.25 * max(high, 1e-9))
    bottom.set_ylabel("energy recovered [Wh] (axis from zero)")
    bottom.set_xlabel(
        "start [h after the forecast's origin]; red: thermal stops (count on the bar)"
    )
    return save_figure(fig, path)
