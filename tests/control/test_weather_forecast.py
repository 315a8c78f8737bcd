"""The forecast over time in the planners (issue 14, item 3): the allocator's plans propagate
the forecast's ambient over their horizon, anchored to the measured ambient; the offline
optimum takes it per segment; the check runs its twin in the forecast's worst over the
robot's allowed lateness. Without weather nothing changes."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.optimal import build_optimal_controller
from linewalk.control.optimal import predictor as predictor_module
from linewalk.core.mission import Mission
from linewalk.core.models.thermal import held_loss_coefficients
from linewalk.core.weather import Weather
from linewalk.core.weather.air import MotorAir
from linewalk.core.weather.forecast import PlanForecast, worst_within
from linewalk.running.planning.check import check_mission, forecast_lateness_s
from linewalk.running.sim.simulator import simulate

ROWS = [("A", 600.0, 300.0), ("B", 600.0, 250.0), ("C", None, 240.0)]
DESCENT = [("A", 900.0, 400.0), ("B", None, 310.0)]


def calm(ambient_c: float) -> dict[str, Any]:
    return {
        "line_azimuth_deg": 0.0,
        "ambient_temperature_c": ambient_c,
        "wind_speed_m_per_s": 0.0,
        "wind_direction_deg": 0.0,
        "irradiance_w_per_m2": 0.0,
    }


def series(times: list[float], ambient: list[float], sun: list[float] | None = None) -> Weather:
    n = len(times)
    return Weather(
        np.array(times),
        np.array(ambient),
        np.zeros(n),
        np.zeros(n),
        np.array(sun if sun is not None else [0.0] * n),
        0.0,
    )


@pytest.fixture(scope="module")
def descent(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    """One span falling 90 m (braking down to the sag, a climb after it) in calm, dark weather
    at 25 °C (the mission gives MotorAir its housing surface)."""
    folder = tmp_path_factory.mktemp("forecast-descent")
    return make_mission(folder, DESCENT, ambient_temperature_c=25.0, weather=calm(25.0))


# ----------------------------------------------------------------------- the forecast itself


def test_the_anchor_is_carried_forward_and_the_sun_enters_as_the_sol_air(
    descent: Mission,
) -> None:
    base = descent.motor_air()
    assert base is not None
    weather = series([0.0, 1000.0], [20.0, 30.0], [0.0, 1000.0])
    dt = descent.drivetrain()
    fc = PlanForecast(MotorAir(weather, base.surface), dt)
    r2 = max(
        dt.front.thermal.housing_ambient_resistance_k_per_w,
        dt.rear.thermal.housing_ambient_resistance_k_per_w,
    )
    assert fc.housing_ambient_resistance_k_per_w == r2
    # measured 22 °C at t = 0 where the forecast says 20 °C: +2 K from then on
    offset = fc.offset_k(0.0, 22.0)
    assert offset == pytest.approx(2.0, abs=1e-12)
    assert fc.offset_k(0.0, float("nan")) == 0.0
    # at 500 s: air 25 °C + 2 K, 500 W/m² → α·I·D·L on the housing, T_a + R_th2·P_sun
    s = base.surface
    gain = s.solar_absorptivity * 500.0 * s.diameter_m * s.length_m
    assert gain == pytest.approx(0.9 * 500.0 * 0.040 * 0.071, rel=1e-9)  # housing-re40
    assert fc.ambient_c(500.0, offset) == pytest.approx(27.0 + r2 * gain, rel=1e-9)
    assert fc.air_temperature_c(500.0) == pytest.approx(25.0, abs=1e-12)
    # beyond the forecast's last row its last value holds
    assert fc.ambient_c(5000.0) == fc.ambient_c(1000.0)


def test_segments_take_the_forecast_at_their_middles(descent: Mission) -> None:
    base = descent.motor_air()
    assert base is not None
    ramp = series([0.0, 10_000.0], [20.0, 40.0])  # +0.002 K/s
    fc = PlanForecast(MotorAir(ramp, base.surface), descent.drivetrain())
    # from t = 100 s, the first segment half ahead: 5 s, 10 s and 30 s ahead, middles at 102.5, 110 and 130 s
    got = fc.along([10.0, 10.0, 30.0], 100.0, offset_k=1.0, first_fraction=0.5)
    assert got == pytest.approx([21.205, 21.22, 21.26], abs=1e-9)


def test_the_worst_within_a_lateness_is_the_running_extreme() -> None:
    w = Weather(
        np.array([0.0, 3600.0, 7200.0]),
        np.array([30.0, 45.0, 40.0]),
        np.array([4.0, 1.0, 3.0]),
        np.array([90.0, 90.0, 90.0]),
        np.array([0.0, 800.0, 200.0]),
        0.0,
    )
    late = worst_within(w, 600.0)
    assert late.at(0.0).ambient_temperature_c == pytest.approx(32.5, abs=1e-9)  # f(600 s)
    assert late.at(3300.0).ambient_temperature_c == pytest.approx(45.0, abs=1e-9)  # the row
    assert late.at(3300.0).wind_speed_m_per_s == pytest.approx(1.0, abs=1e-9)
    assert late.at(3300.0).irradiance_w_per_m2 == pytest.approx(800.0, abs=1e-9)
    assert late.at(7200.0).ambient_temperature_c == pytest.approx(40.0, abs=1e-9)
    for t in np.linspace(0.0, 7200.0, 97):  # never below the forecast at any lateness
        for d in (0.0, 300.0, 600.0):
            now, later = late.at(float(t)), w.at(min(float(t) + d, 7200.0))
            assert now.ambient_temperature_c >= later.ambient_temperature_c - 1e-9
            assert now.wind_speed_m_per_s <= later.wind_speed_m_per_s + 1e-9
    constant = Weather.constant(30.0, 1.0, 0.0, 0.0, 0.0)
    assert worst_within(constant, 600.0) is constant


# ----------------------------------------------------------------- the allocator's propagation


def _states(
    mission: Mission, weather: Weather, monkeypatch: pytest.MonkeyPatch, alpha_per_k: float | None
) -> tuple[list[Any], Any]:
    """The front motor's (T_w, T_s) after each segment of a rollout over the whole span from
    25 °C at t = 0 with ``weather`` as the forecast (a spy on the predictor's thermal step);
    ``alpha_per_k``: the windings' temperature coefficient instead of the motor's."""
    base = mission.motor_air()
    assert base is not None
    dt = mission.drivetrain()
    if alpha_per_k is not None:
        dt = dataclasses.replace(
            dt,
            front=dataclasses.replace(dt.front, temperature_coefficient_per_k=alpha_per_k),
            rear=dataclasses.replace(dt.rear, temperature_coefficient_per_k=alpha_per_k),
        )
    c = build_optimal_controller(
        mission, dt, 25.0, forecast=PlanForecast(MotorAir(weather, base.surface), dt)
    )
    alloc = c.allocator
    alloc.state = [25.0, 25.0, 25.0, 25.0]
    seen: list[tuple[float, float]] = []
    real = predictor_module.held_loss_step

    def spy(cf: Any, tw: float, ts: float, p: float, ta: float) -> tuple[float, float]:
        out = real(cf, tw, ts, p, ta)
        seen.append(out)
        return out

    monkeypatch.setattr(predictor_module, "held_loss_step", spy)
    n = len(alloc.route.start_m)
    alloc.predictor.rollout(0, [0, n], [0.0], 1.0, end=n)
    monkeypatch.undo()
    return [seen[i] for i in range(0, len(seen), 2)], alloc  # front, rear alternate


@pytest.mark.parametrize(("alpha_per_k", "rel"), [(0.0, 1e-9), (None, 0.05)])
def test_a_step_in_the_forecast_changes_the_plan_by_the_networks_response(
    descent: Mission, monkeypatch: pytest.MonkeyPatch, alpha_per_k: float | None, rel: float
) -> None:
    flat, alloc = _states(descent, series([0.0, 1e6], [25.0, 25.0]), monkeypatch, alpha_per_k)
    durations = alloc.route.duration_s
    assert 0 < alloc.route.braking.sum() < len(durations)  # a sagging span: down, then up
    n = len(durations)
    middles = np.cumsum(durations) - 0.5 * durations
    j = n // 3  # the step falls between the middles of segments j - 1 and j
    at = 0.5 * (middles[j - 1] + middles[j])
    step, _ = _states(
        descent,
        series([0.0, at, at + 1e-3, 1e6], [25.0, 25.0, 30.0, 30.0]),
        monkeypatch,
        alpha_per_k,
    )
    assert step[:j] == flat[:j]  # before the step nothing changes, to the bit
    # after it: the linear network's response to a 5 K step in its ambient over the time from
    # segment j's start, (I − Φ(t))·(5, 5): exactly with R independent of T (the currents and
    # losses are then the same in both plans); with the motor's α the warmer winding's larger
    # R(T_w) adds its own heating (+3.3 % here)
    net = alloc.dt.front.thermal
    after = float(durations[j:].sum())
    f11, f12, f21, f22, _, _ = held_loss_coefficients(net, after)
    want_w = 5.0 * (1.0 - f11 - f12)
    want_s = 5.0 * (1.0 - f21 - f22)
    got_w = step[-1][0] - flat[-1][0]
    got_s = step[-1][1] - flat[-1][1]
    assert want_w > 1.0  # a response worth checking
    assert got_w == pytest.approx(want_w, rel=rel, abs=1e-9)
    assert got_s == pytest.approx(want_s, rel=rel, abs=1e-9)


def test_the_plan_is_anchored_to_the_measured_ambient(descent: Mission) -> None:
    from linewalk.core.interface import Measurement

    base = descent.motor_air()
    assert base is not None
    dt = descent.drivetrain()
    weather = series([0.0, 1e6], [25.0, 25.0])
    c = build_optimal_controller(
        descent, dt, 25.0, forecast=PlanForecast(MotorAir(weather, base.surface), dt)
    )
    nan = float("nan")
    m = Measurement(
        time_s=120.0,
        position_m=30.0,
        speed_m_per_s=0.3,
        slope_angle_rad=-0.1,
        flange_temperature_front_c=nan,
        flange_temperature_rear_c=nan,
        flange_sample_time_front_s=nan,
        flange_sample_time_rear_s=nan,
        armature_current_front_a=0.0,
        armature_current_rear_a=0.0,
        battery_voltage_v=48.0,
        state_of_charge=0.8,
        ambient_temperature_c=27.5,
        clamped=False,
    )
    start = c.allocator.start
    start.update(m, _estimate(27.5))
    assert start.time_s == 120.0
    assert start.offset_k == pytest.approx(2.5)
    assert start.ambient_c == pytest.approx(27.5)
    assert start.ambient_at(5000.0) == pytest.approx(27.5)  # the offset carried forward


def _estimate(temperature_c: float) -> Any:
    from linewalk.core.interface import WindingEstimate

    return WindingEstimate(temperature_c, temperature_c, temperature_c, temperature_c)


@pytest.mark.slow
def test_constant_weather_plans_as_the_measured_ambient_bit_for_bit(tmp_path: Path) -> None:
    m = make_mission(tmp_path, ROWS, ambient_temperature_c=38.0, weather=calm(38.0))
    air = m.motor_air()
    dt, ambient, forecast = m.controller_model(38.0, air)
    assert forecast is not None
    runs = [
        simulate(
            m,
            "optimal",
            controller=build_optimal_controller(m, dt, ambient, forecast=fc),
        )
        for fc in (forecast, None)
    ]
    a, b = runs[0].signals, runs[1].signals
    assert sorted(a) == sorted(b) and "winding_temperature_front_c" in a
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def test_without_weather_the_planners_get_no_forecast(tmp_path: Path) -> None:
    m = make_mission(tmp_path, ROWS, ambient_temperature_c=38.0)
    assert m.motor_air() is None
    assert m.controller_model(38.0, None) == (m.drivetrain(), 38.0, None)


# --------------------------------------------------------------------------- the check


def _hot_afternoon(folder: Path) -> Mission:
    """ROWS under an hourly forecast warming 30 → 45 °C over three hours and cooling back by
    the evening, with a 40.5 °C flange stop: the on-time robot passes without a stop (38.9 °C),
    one leaving 2,000 s late does not."""
    lines = [
        "time_s,ambient_temperature_c,wind_speed_m_per_s,wind_direction_deg,irradiance_w_per_m2"
    ]
    for t in range(0, 86401, 3600):
        air = float(np.interp(t, [0, 10800, 32400, 86400], [30.0, 45.0, 30.0, 25.0]))
        lines.append(f"{t},{air},1.0,0,0")
    (folder / "afternoon.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    weather = {"line_azimuth_deg": 0.0, "csv": "afternoon.csv"}
    return make_mission(
        folder,
        ROWS,
        ambient_temperature_c=30.0,
        safety={"flange_stop_c": 40.5, "flange_resume_c": 36.5},
        weather=weather,
    )


def _peak_flange_c(run: Any) -> float:
    s = run.signals
    return float(max(s["housing_temperature_front_c"].max(), s["housing_temperature_rear_c"].max()))


@pytest.mark.slow
def test_the_check_is_not_optimistic_for_a_robot_late_into_a_hotter_afternoon(
    tmp_path: Path,
) -> None:
    m = _hot_afternoon(tmp_path)
    late = forecast_lateness_s(m)
    # the expected time's allowance beyond driving the line at the slower reference speed
    assert late == pytest.approx(0.5 * m.line.total_arc_length_m / 0.3, rel=1e-9)
    on_time = check_mission(m, strategy="paper", late_s=0.0)
    checked = check_mission(m, strategy="paper")
    assert checked.prediction["forecast_lateness_s"] == late
    assert not on_time.of_kind("thermal_stop")  # the forecast as it is: a clear passage
    assert checked.of_kind("thermal_stop")  # up to `late` s late: a stop to cool
    air = m.motor_air()
    assert air is not None
    for delay in (0.5 * late, late):
        outcome = simulate(m, "paper", air=air.shifted(delay))
        assert _peak_flange_c(outcome) <= _peak_flange_c(checked.run) + 0.05
        assert _peak_flange_c(outcome) > _peak_flange_c(on_time.run)  # on time: optimistic
    assert outcome.events_of("thermal_stop")  # the latest robot does stop, as checked


# ------------------------------------------------------- the window NLP and the offline optimum


@pytest.mark.slow
def test_the_nlp_window_over_the_mission_is_the_offline_optimum_in_the_same_forecast(
    tmp_path: Path,
) -> None:
    """The receding planner's window over the whole mission from t = 0 and the offline optimum
    take the same forecast per segment (test_receding_nlp's agreement, with a forecast warming
    10 K over the run): they agree, and both differ from the plan at a constant 25 °C."""
    from linewalk.control.optimal.nlp import RecedingPlanner
    from linewalk.control.optimal.offline import offline_optimum

    m = make_mission(
        tmp_path,
        [("A", 550.0, 200.0), ("B", None, 155.0)],
        ambient_temperature_c=25.0,
        line_model="unloaded",
        weather=calm(25.0),
    )
    base = m.motor_air()
    assert base is not None
    dt = m.drivetrain()
    fc = PlanForecast(MotorAir(series([0.0, 2000.0, 1e5], [25.0, 35.0, 35.0]), base.surface), dt)
    params = m.config.optimal.model_copy(
        update={"planner": "nlp", "bound_margin_k": 0.0, "nlp_horizon_m": 5000.0}
    )
    res = offline_optimum(m, 25.0, 2.0, grid_m=10.0, params=params, forecast=fc)
    flat = offline_optimum(m, 25.0, 2.0, grid_m=10.0, params=params, use_forecast=False)
    controller = build_optimal_controller(m, dt, 25.0, params=params, forecast=fc)
    k, sol = RecedingPlanner(controller.allocator).solve(0.0)
    n = len(res.front_current_a)
    assert k == 0 and sol.success and sol.used == n
    np.testing.assert_allclose(sol.front_current_a[:n], res.front_current_a, atol=1e-3)
    np.testing.assert_allclose(sol.state[1, : n + 1], res.housing_temperature_front_c, atol=1e-3)
    warmer = res.housing_temperature_front_c[-1] - flat.housing_temperature_front_c[-1]
    assert warmer > 1.0  # the forecast's 10 K reach the housing over the run
