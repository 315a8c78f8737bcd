"""Weather in the twin (issue 14): the plant, the observer, the controllers' design point, the
check and the start window take a mission's [weather]; without it nothing changes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.estimation.observer import WindingObserver
from linewalk.core.mission import Mission
from linewalk.core.models import housing as h
from linewalk.core.params.base import ParameterError
from linewalk.core.params.estimation import LearningTuning
from linewalk.edge.cli.main import main
from linewalk.running.planning.check import check_mission
from linewalk.running.sim.result import EnergyAudit, SimulationResult
from linewalk.running.sim.simulator import simulate

#: a short section that stops to cool at 40 °C with a 48 °C flange limit (test_simulation's)
ROWS = [("A", 600.0, 300.0), ("B", 600.0, 250.0), ("C", None, 240.0)]
STOPS = {"flange_stop_c": 48.0, "flange_resume_c": 44.0}


def calm(ambient_c: float = 40.0, wind: float = 0.0, sun: float = 0.0) -> dict[str, Any]:
    return {
        "line_azimuth_deg": 0.0,
        "ambient_temperature_c": ambient_c,
        "wind_speed_m_per_s": wind,
        "wind_direction_deg": 0.0,  # from the north, the line runs north: along it, across the axis
        "irradiance_w_per_m2": sun,
    }


def mission(tmp_path: Path, weather: dict[str, Any] | None = None, **config: Any) -> Mission:
    ambient = weather["ambient_temperature_c"] if weather else 40.0
    data: dict[str, Any] = {"ambient_temperature_c": ambient, "safety": STOPS, **config}
    if weather is not None:
        data["weather"] = weather
    return make_mission(tmp_path, ROWS, **data)


def peaks(result: SimulationResult) -> tuple[float, float]:
    s = result.signals
    winding = max(s["winding_temperature_front_c"].max(), s["winding_temperature_rear_c"].max())
    flange = max(s["housing_temperature_front_c"].max(), s["housing_temperature_rear_c"].max())
    return float(winding), float(flange)


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["paper-mapping", "observer"])
def test_calm_dark_weather_without_the_robots_speed_is_todays_run_exactly(
    tmp_path: Path, estimator: str
) -> None:
    today = simulate(mission(tmp_path), "paper", estimator=estimator)
    same = simulate(
        mission(tmp_path, calm(), robot_speed_cooling=False), "paper", estimator=estimator
    )
    assert today.signals.keys() == same.signals.keys()
    for name, values in today.signals.items():
        np.testing.assert_array_equal(values, same.signals[name], err_msg=name)
    assert [e.to_dict() for e in today.events] == [e.to_dict() for e in same.events]
    assert today.audit.total == same.audit.total
    assert today.events_of("thermal_stop")  # the case exercises the thermal stop


@pytest.mark.slow
def test_wind_lowers_the_peaks_and_the_sun_raises_them(tmp_path: Path) -> None:
    # resume at 46 °C: 400 W/m² on a housing at rest in calm air holds it ≈ 4.8 K above the air
    safety = {"flange_stop_c": 48.0, "flange_resume_c": 46.0}
    still = simulate(mission(tmp_path, calm(), robot_speed_cooling=False, safety=safety), "paper")
    moving = simulate(mission(tmp_path, calm(), safety=safety), "paper")  # the robot's own speed
    windy = simulate(mission(tmp_path, calm(wind=5.0), safety=safety), "paper")
    sunny = simulate(mission(tmp_path, calm(sun=400.0), safety=safety), "paper")
    w_still, f_still = peaks(still)
    w_move, f_move = peaks(moving)
    w_wind, f_wind = peaks(windy)
    w_sun, f_sun = peaks(sunny)
    assert w_wind < w_move < w_still + 1e-9 and f_wind < f_move <= f_still + 1e-9
    assert w_sun > w_move and f_sun > f_move
    held = {
        name: r.summary()["thermal_stop_time_s"]
        for name, r in (("still", still), ("moving", moving), ("wind", windy), ("sun", sunny))
    }
    assert held["wind"] < held["moving"] <= held["still"] and held["sun"] > held["moving"], held
    # 5 m/s takes R_th2 to ≈ 1.8 K/W (docs/models.md): the housings stay near the air
    assert f_wind - 40.0 < 0.6 * (f_still - 40.0)


@pytest.mark.parametrize(
    "weather", [calm(wind=3.0), calm(30.0, sun=1000.0), calm(wind=2.0, sun=800.0)]
)
def test_energy_audit_closes_in_wind_and_sun(tmp_path: Path, weather: dict[str, Any]) -> None:
    result = simulate(mission(tmp_path, weather), "paper")
    assert result.events_of("mission_complete")
    assert abs(EnergyAudit.residual_percent(result.audit.total)) < 0.05


def test_one_step_of_the_plant_is_the_networks_step_in_the_weather(tmp_path: Path) -> None:
    """The plant's housing node: R_th2 times the TB 601 factor over still air, the sun as the
    sol-air ambient (hand-assembled from the models' functions)."""
    from linewalk.core.interface import Command, Mode
    from linewalk.core.models import thermal
    from linewalk.running.plant.simulated import SimulatedPlant

    m = mission(tmp_path, calm(wind=3.0, sun=900.0))
    air = m.motor_air()
    assert air is not None
    dt = m.drivetrain()
    plant = SimulatedPlant(dt, m.line, 0.0, 0.0, 60.0, 0, air)
    plant.step(0.0, 1.0, Command(Mode.HOLD))
    net = dt.front.thermal
    flow = h.air_flow(3.0, 0.0, 0.0, 0.0)
    factor = h.resistance_factor_to_still_air(air.surface, 60.0, 40.0, flow)
    r2 = net.housing_ambient_resistance_k_per_w * factor
    gain = 0.9 * 900.0 * 0.040 * 0.071  # α_s·I_T·D·L of the RE 40 housing preset
    expected = thermal.step(
        thermal.ThermalNetwork(
            net.resistance_ref_ohm,
            net.reference_temperature_c,
            net.temperature_coefficient_per_k,
            net.winding_housing_resistance_k_per_w,
            r2,
            net.winding_capacity_j_per_k,
            net.housing_capacity_j_per_k,
        ),
        60.0,
        60.0,
        0.0,
        40.0 + r2 * gain,
        1.0,
    )
    assert plant.state.housing_front_c == pytest.approx(expected.housing_temperature_c, abs=2e-3)
    assert factor < 0.5  # 3 m/s across the axis: well below still air at a 20 K rise


def write_forecast(folder: Path, rows: list[tuple[str, float, float, float]]) -> Path:
    lines = [
        "time_iso,ambient_temperature_c,wind_speed_m_per_s,wind_direction_deg,irradiance_w_per_m2"
    ]
    lines += [f"{t},{ta},{w},0,{sun}" for t, ta, w, sun in rows]
    path = folder / "forecast.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


#: a cool dark night, then a hot sunny calm afternoon (its sol-air ambient at rest ≈ 43.5 °C,
#: below the 44 °C resume limit)
DAY = [
    ("2025-07-15T00:00:00+02:00", 20.0, 1.0, 0.0),
    ("2025-07-15T06:00:00+02:00", 20.0, 1.0, 0.0),
    ("2025-07-15T12:00:00+02:00", 34.0, 0.0, 800.0),
    ("2025-07-15T18:00:00+02:00", 34.0, 0.0, 800.0),
    ("2025-07-16T00:00:00+02:00", 20.0, 1.0, 0.0),
]


@pytest.mark.slow
def test_the_observer_and_the_check_see_the_plants_ambient_function(tmp_path: Path) -> None:
    forecast = write_forecast(tmp_path, DAY)
    weather = {"line_azimuth_deg": 0.0, "csv": forecast.name, "max_gap_s": 21600.0}
    m = make_mission(tmp_path, ROWS, safety=STOPS, weather=weather, ambient_temperature_c=20.0)
    assert m.config.ambient_temperature_c == 20.0  # the forecast's at the start
    air = m.motor_air(ambient_c=38.0)  # shifted to start at 38 °C: 52 °C at noon
    assert air is not None and air.ambient_c(12 * 3600.0) == pytest.approx(52.0)
    air = m.motor_air()
    assert air is not None
    run = simulate(m, "paper", estimator="observer", air=air.shifted(9 * 3600.0))
    s = run.signals
    # the observer's model steps in the same weather as the plant: it follows the true winding
    error = np.abs(s["estimated_winding_temperature_front_c"] - s["winding_temperature_front_c"])
    assert float(np.max(error[s["time_s"] > 600.0])) < 3.0
    # an observer blind to the wind and sun (the measured ambient alone) is further off; the
    # flange samples keep both close
    # (both learning each motor, the "observer" estimator's default, issue 22)
    blind_observer = WindingObserver(m.drivetrain(), learning=LearningTuning())
    blind = simulate(m, "paper", estimator=blind_observer, air=air.shifted(9 * 3600.0)).signals
    blind_error = np.abs(
        blind["estimated_winding_temperature_front_c"] - blind["winding_temperature_front_c"]
    )
    # 0.057 K against 0.147 K (on the fixed model, before the learning: 0.037 K against 0.049 K)
    assert float(np.mean(error)) < float(np.mean(blind_error))
    # the check's envelope and its run use the forecast, at the controllers' design point
    # (late_s = 0: the forecast as it is; by default the twin runs in the forecast's worst
    # over the robot's allowed lateness, tests/control/test_weather_forecast.py)
    check = check_mission(m, strategy="paper", late_s=0.0)
    assert check.run is not None and check.run.metadata["weather"] == str(forecast)
    _, model_ambient, _ = m.controller_model(20.0, m.motor_air())
    assert check.run.metadata["model_ambient_c"] == model_ambient
    assert model_ambient == 20.0  # the night: 20 °C and no sun over the run's expected time
    late = check_mission(m, strategy="paper")
    assert late.run is not None and late.run.metadata["weather"].startswith(str(forecast))
    assert "worst within" in late.run.metadata["weather"]
    assert late.run.metadata["model_ambient_c"] >= model_ambient
    _, noon = air.shifted(11 * 3600.0).design(m.drivetrain(), 3600.0)
    assert noon > 34.0  # the hottest sol-air ambient of the hour after 11:00


def test_the_design_point_is_the_weakest_wind_and_the_hottest_sol_air(tmp_path: Path) -> None:
    m = mission(tmp_path, calm(wind=2.0, sun=500.0))
    air = m.motor_air()
    assert air is not None
    dt, ambient = air.design(m.drivetrain(), 3600.0)
    r2 = m.drivetrain().front.thermal.housing_ambient_resistance_k_per_w
    flow = h.air_flow(2.0, 0.0, 0.0, 0.0)
    factor = h.resistance_factor_to_still_air(air.surface, 80.0, 40.0, flow)
    assert dt.housing_air_factor == pytest.approx(factor)
    assert dt.front.thermal.housing_ambient_resistance_k_per_w == pytest.approx(r2 * factor)
    assert ambient == pytest.approx(40.0 + r2 * factor * 0.9 * 500.0 * 0.040 * 0.071)
    calm_dt, calm_ambient = (
        mission(tmp_path, calm(), robot_speed_cooling=False)
        .motor_air()
        .design(  # type: ignore[union-attr]
            m.drivetrain(), 3600.0
        )
    )
    assert calm_ambient == 40.0 and calm_dt.housing_air_factor == 1.0


@pytest.mark.slow
def test_window_end_to_end_on_a_short_mission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    forecast = write_forecast(tmp_path, DAY)
    make_mission(tmp_path, ROWS, ambient_temperature_c=20.0)
    toml = tmp_path / "mission.toml"
    toml.write_text(
        'name = "short"\nledger = "towers.csv"\nstrategy = "paper"\n'
        f"[safety]\nflange_stop_c = 48.0\nflange_resume_c = 44.0\n"
        f'[weather]\nline_azimuth_deg = 0.0\ncsv = "{forecast.name}"\nmax_gap_s = 21600.0\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    code = main(
        [
            "window",
            str(toml),
            "--weather",
            str(forecast),
            "--date",
            "2025-07-15",
            "--every-min",
            "360",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads((out / "window.json").read_text(encoding="utf-8"))
    assert (out / "window.png").stat().st_size > 0
    starts = {o["start"]: o for o in data["options"]}
    assert list(starts) == [
        "2025-07-15T00:00+02:00",
        "2025-07-15T06:00+02:00",
        "2025-07-15T12:00+02:00",
        "2025-07-15T18:00+02:00",
    ]
    for o in data["options"]:
        assert o["clear"] == (o["thermal_stops"] == 0 and o["ending"] == "mission_complete")
        assert o["recovered_wh"] > 0.0
    assert starts["2025-07-15T00:00+02:00"]["clear"]  # cool, dark, a breeze
    assert not starts["2025-07-15T12:00+02:00"]["clear"]  # 40 °C, full sun, calm
    assert (
        starts["2025-07-15T12:00+02:00"]["peak_flange_temperature_c"]
        > starts["2025-07-15T00:00+02:00"]["peak_flange_temperature_c"] + 15.0
    )
    printed = capsys.readouterr().out
    assert "starts need no thermal stop" in printed and "reference simulator" in printed


def test_window_bad_input_is_one_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    forecast = write_forecast(tmp_path, DAY)
    make_mission(tmp_path, ROWS)  # writes the ledger
    plain = tmp_path / "plain.toml"
    plain.write_text('name = "p"\nledger = "towers.csv"\nambient_temperature_c = 25.0\n')
    assert main(["window", str(plain), "--weather", str(forecast)]) == 2
    assert "needs the mission's [weather] table" in capsys.readouterr().err
    toml = tmp_path / "mission.toml"
    toml.write_text(
        'name = "w"\nledger = "towers.csv"\n[weather]\nline_azimuth_deg = 0.0\n'
        f'csv = "{forecast.name}"\nmax_gap_s = 21600.0\n'
    )
    assert main(["window", str(toml), "--weather", str(forecast), "--date", "2025-08-01"]) == 2
    assert "--date 2025-08-01 is outside the forecast" in capsys.readouterr().err
    assert main(["window", str(toml), "--weather", str(forecast), "--date", "15.7.2025"]) == 2
    assert "expected a date YYYY-MM-DD" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    text = forecast.read_text().replace("+02:00,34.0,0.0,0,800.0", "+02:00,34.0,-1.0,0,800.0", 1)
    bad.write_text(text)
    assert main(["window", str(toml), "--weather", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "line 4, column 'wind_speed_m_per_s' = '-1.0' [m/s]" in err
    assert "expected a number from 0 to 60 m/s" in err
    # a start every 1e-9 min asked numpy for 8.6e13 starts; a step of 1e-300 s ran forever:
    # both refused before any run starts
    window = ["window", str(toml), "--weather", str(forecast), "--out", str(tmp_path / "o")]
    assert main([*window, "--every-min", "1e-9"]) == 2
    assert "--every-min 1e-09: expected at least 1 minute(s) between starts" in (
        capsys.readouterr().err
    )
    assert main([*window, "--step-s", "1e-300"]) == 2
    assert "step_s = 1e-300 s: Input should be greater than or equal to 0.01" in (
        capsys.readouterr().err
    )


def test_a_mission_ambient_that_contradicts_its_weather_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"ambient_temperature_c = 25\.0 °C: expected the "):
        mission(tmp_path, calm(ambient_c=30.0), ambient_temperature_c=25.0)
    assert math.isclose(
        mission(tmp_path, calm(30.0), ambient_temperature_c=30.0).config.ambient_temperature_c, 30.0
    )


def test_the_wind_factor_is_the_ratio_of_the_documented_resistances() -> None:
    """docs/models.md's table (benchmarks/housing.py): 3 m/s across the axis gives R_th2 =
    2.22 K/W at the 91.9 K nominal rise against 4.65 K/W in still air, 2.30 against 5.77 at 40 K;
    calm air is exactly 1."""
    from linewalk.core.params import presets

    surface = h.HousingSurface.calibrated(
        presets.load("housing", "re40"), presets.load("motor", "re40-148877")
    )
    wind = h.air_flow(3.0, 0.0, 0.0, 0.0)
    assert h.resistance_factor_to_still_air(surface, 25.0 + 91.9, 25.0, wind) == pytest.approx(
        2.22 / 4.65, rel=0.01
    )
    assert h.resistance_factor_to_still_air(surface, 65.0, 25.0, wind) == pytest.approx(
        2.30 / 5.77, rel=0.01
    )
    assert h.resistance_factor_to_still_air(surface, 65.0, 25.0, h.air_flow(0, 0, 0, 0)) == 1.0


def _re40() -> tuple[Any, h.HousingSurface]:
    from linewalk.core.params import presets

    motor = presets.load("motor", "re40-148877")
    return motor, h.HousingSurface.calibrated(presets.load("housing", "re40"), motor)


def test_derating_in_wind_and_sun() -> None:
    from linewalk.core.models.derating import rated_current_a
    from linewalk.edge.io.export import derating_table

    motor, surface = _re40()
    ambients = [25.0, 40.0]
    today = derating_table(motor, [1.0], ambients)
    calm_dark = derating_table(motor, [1.0], ambients, weather=(surface, 0.0, 0.0))
    assert today.equals(calm_dark)
    windy = derating_table(motor, [1.0], ambients, weather=(surface, 3.0, 0.0))
    sunny = derating_table(motor, [1.0], ambients, weather=(surface, 0.0, 1000.0))
    assert (windy["rated_current_a"] > today["rated_current_a"] + 0.5).all()
    assert (sunny["rated_current_a"] < today["rated_current_a"]).all()
    # the sun alone: the rating at the sol-air ambient T_a + R_th2·α_s·I_T·D·L
    r1 = motor.thermal_resistance_winding_housing_k_per_w
    r2 = motor.thermal_resistance_housing_ambient_k_per_w
    p0 = float(today["no_load_loss_w"].iloc[0])
    expected = rated_current_a(
        25.0 + r2 * 0.9 * 1000.0 * 0.040 * 0.071,
        motor.max_winding_temperature_c,
        motor.terminal_resistance_ohm,
        r1,
        r2,
        p0,
        motor.reference_temperature_c,
        motor.copper_temperature_coefficient_per_k,
    )
    assert float(sunny["rated_current_a"].iloc[0]) == pytest.approx(expected, rel=1e-12)
    # the wind: the factor is the TB 601 ratio at the rated point's own housing temperature
    i_n = float(windy["rated_current_a"].iloc[0])
    r2_wind = r2
    for _ in range(20):
        rise = h.datasheet_housing_rise_k(r1, r2_wind, motor.max_winding_temperature_c, 25.0)
        r2_wind = r2 * h.resistance_factor_to_still_air(
            surface, 25.0 + rise, 25.0, h.air_flow(3.0, 0.0, 0.0, 0.0)
        )
    expected = rated_current_a(
        25.0,
        motor.max_winding_temperature_c,
        motor.terminal_resistance_ohm,
        r1,
        r2_wind,
        p0,
        motor.reference_temperature_c,
        motor.copper_temperature_coefficient_per_k,
    )
    assert i_n == pytest.approx(expected, rel=0.005)  # the factor on its rounded point


def test_heating_in_wind_and_sun(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from linewalk.edge.io.export import heating_table

    motor, surface = _re40()
    args = (motor, [3.17], 25.0, 3600.0, 10.0)
    today = heating_table(*args)
    calm_dark = heating_table(*args, weather=(surface, 0.0, 0.0))
    for column in ("winding_temperature_c", "housing_temperature_c"):
        np.testing.assert_array_equal(today[column], calm_dark[column])
    final = {
        name: float(
            heating_table(*args, weather=(surface, wind, sun))["winding_temperature_c"].iloc[-1]
        )
        for name, wind, sun in (("wind", 3.0, 0.0), ("sun", 0.0, 1000.0))
    }
    still = float(today["winding_temperature_c"].iloc[-1])
    assert final["wind"] < still - 30.0 and final["sun"] > still + 5.0
    code = main(
        [
            "derating",
            "--motor",
            "re40-148877",
            "--out",
            str(tmp_path),
            "--no-plots",
            "--wind-m-per-s",
            "3",
            "--mounting-factor",
            "1",
        ]
    )
    assert code == 0 and "wind 3 m/s across the axis" in capsys.readouterr().out
