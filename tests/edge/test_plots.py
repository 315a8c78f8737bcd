"""Plots a planner reads at a glance (issue 24 item 6): the limits on every temperature axis,
read from the motors, the robot and [safety]; flange traces beside the windings; the weather
and wire in the title; `plan` writes its figure; energy axes from zero."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import make_mission
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from linewalk.core.mission import load_mission
from linewalk.core.weather.series import Weather
from linewalk.edge.io.plots import setting as setting_mod
from linewalk.edge.io.plots.run import temperatures_figure
from linewalk.edge.io.plots.setting import RunSetting, TemperatureLimits
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "examples" / "reference-114-119.toml"
ROWS = [("A", 400.0, 300.0), ("B", 400.0, 270.0), ("C", None, 262.0)]


def _hlines(ax: Axes) -> dict[str, float]:
    """Label → y of the axis's horizontal lines (axhline: two points at the same y)."""
    out = {}
    for line in ax.get_lines():
        xs, ys = line.get_xdata(), np.asarray(line.get_ydata(), dtype=float)
        if len(ys) == 2 and ys[0] == ys[1] and list(xs) == [0, 1]:
            out[str(line.get_label())] = float(ys[0])
    return out


def _labels(ax: Axes) -> set[str]:
    return {str(line.get_label()) for line in ax.get_lines()}


def _capture(monkeypatch: pytest.MonkeyPatch, module: Any) -> list[Figure]:
    """The figures ``module`` saves (written as well)."""
    seen: list[Figure] = []
    original = module.save_figure

    def save(fig: Figure, path: Any) -> Path:
        seen.append(fig)
        return original(fig, path)

    monkeypatch.setattr(module, "save_figure", save)
    return seen


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("short")
    mission = make_mission(folder, ROWS, strategy="paper")
    return mission, simulate(mission, "paper", step_s=1.0)


def test_the_limits_come_from_the_motors_the_robot_and_safety(short_run):
    mission, _ = short_run
    hotter = mission.front_motor.model_copy(update={"max_winding_temperature_c": 140.0})
    limits = TemperatureLimits.of(dataclasses.replace(mission, front_motor=hotter))
    values = {label: value for _, _, value, label in limits.lines()}
    rear = mission.rear_motor.max_winding_temperature_c
    assert values["front winding limit 140 °C"] == 140.0
    assert values[f"rear winding limit {rear:g} °C"] == rear
    assert values[f"winding stop {mission.config.safety.winding_stop_c:g} °C"] == (
        mission.config.safety.winding_stop_c
    )
    assert values[f"encoder limit {mission.robot.encoder_max_temperature_c:g} °C"] == (
        mission.robot.encoder_max_temperature_c
    )
    assert values[f"flange stop {mission.config.safety.flange_stop_c:g} °C"] == (
        mission.config.safety.flange_stop_c
    )


def test_temperatures_draw_the_limits_and_the_flanges(short_run):
    mission, result = short_run
    setting = RunSetting.of(mission)
    fig = temperatures_figure(result, setting, 8.0, 6.0)
    for ax in fig.axes[:2]:  # against time and against position
        lines = _hlines(ax)
        for _, _, value, label in setting.limits.lines():
            assert lines[label] == value
        assert {"front flange", "rear flange", "front winding (regenerative)"} <= _labels(ax)
    title = fig.get_suptitle()
    assert "still air, no sun" in title and "wire gs-7x3.15 (loaded" in title


def test_the_title_names_the_missions_weather_and_wire(short_run):
    mission, _ = short_run
    unloaded = dataclasses.replace(
        mission, config=mission.config.model_copy(update={"line_model": "unloaded"})
    )
    assert "the ledger's catenary" in setting_mod.wire_text(unloaded)
    weather = Weather.constant(30.0, 2.0, 0.0, 500.0, 0.0, source="site/forecast.csv")
    assert setting_mod.weather_text(dataclasses.replace(mission, weather=weather)) == (
        "weather forecast.csv"
    )


def test_compare_draws_the_limits_beside_each_strategy(short_run, tmp_path, monkeypatch):
    from linewalk.edge.io.plots import compare

    mission, result = short_run
    figures = _capture(monkeypatch, compare)
    baseline = simulate(mission, "baseline", step_s=1.0)
    compare.plot_compare(
        {"paper": result, "baseline": baseline}, tmp_path / "c.png", RunSetting.of(mission), 8.0
    )
    (fig,) = figures
    temperature_axes = [ax for ax in fig.axes if ax.get_title().startswith(("paper", "baseline"))]
    assert len(temperature_axes) == 2
    limit = mission.front_motor.max_winding_temperature_c
    for ax in temperature_axes:
        assert _hlines(ax)[f"winding limit {limit:g} °C"] == limit
        assert {"front flange", "rear flange"} <= _labels(ax)
    assert RunSetting.of(mission).text() in fig.get_suptitle()
    resistor = [ax for ax in fig.axes if "brake resistor energy" in ax.get_ylabel()]
    assert resistor and resistor[0].get_ylim()[0] == 0.0


def test_the_window_energy_axis_starts_at_zero(tmp_path, monkeypatch, short_run):
    from linewalk.edge.io.plots import window as window_mod
    from linewalk.running.planning.start_window import StartOption, StartWindow

    mission, _ = short_run
    figures = _capture(monkeypatch, window_mod)
    options = tuple(
        StartOption(
            3600.0 * k, None, 0, 1.40 + 0.01 * k, 60.0, 50.0, 900.0, "mission_complete", 20.0
        )
        for k in range(4)
    )
    weather = Weather.constant(20.0, 1.0, 0.0, 0.0, 0.0)
    window = StartWindow("short", "paper", "f.csv", weather, None, options, 1.0)
    setting = RunSetting(
        "forecast f.csv", setting_mod.wire_text(mission), TemperatureLimits.of(mission)
    )
    window_mod.plot_start_window(window, tmp_path / "w.png", setting)
    (fig,) = figures
    energy = next(ax for ax in fig.axes if "energy recovered" in ax.get_ylabel())
    assert energy.get_ylim()[0] == 0.0
    assert "1.430" in {t.get_text().split("\n")[-1] for t in energy.texts}
    assert "forecast f.csv" in fig.axes[0].get_title()


def test_derating_names_its_wind_and_sun(tmp_path, monkeypatch):
    from linewalk.edge.cli.main import main
    from linewalk.edge.io.plots import motor as motor_mod

    figures = _capture(monkeypatch, motor_mod)
    base = ["derating", "--motor", "re40-148877", "--out", str(tmp_path)]
    assert main(base) == 0
    assert main([*base, "--wind-m-per-s", "3", "--irradiance-w-per-m2", "600"]) == 0
    still, windy = (fig.get_suptitle() for fig in figures)
    assert still.endswith(motor_mod.STILL_AIR)
    assert "wind 3 m/s across the axis, sun 600 W/m²" in windy


@pytest.mark.slow
def test_plan_writes_its_plot(tmp_path, monkeypatch):
    pytest.importorskip("casadi")
    from linewalk.edge.cli.main import main
    from linewalk.edge.io.plots import plan as plan_mod

    figures = _capture(monkeypatch, plan_mod)
    assert main(["plan", str(MISSION), "--out", str(tmp_path), "--grid-m", "20"]) == 0
    assert (tmp_path / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = figures
    mission = load_mission(MISSION)
    temperatures = next(ax for ax in fig.axes if ax.get_ylabel() == "temperature [°C]")
    for _, _, value, label in TemperatureLimits.of(mission).lines():
        assert _hlines(temperatures)[label] == value
    assert RunSetting.of(mission).text() in fig.get_suptitle()
    assert main(["plan", str(MISSION), "--out", str(tmp_path / "n"), "--no-plots"]) == 0
    assert not (tmp_path / "n" / "plan.png").exists()
