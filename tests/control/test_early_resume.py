"""Ending a thermal stop early (strategy ``optimal``, ``AllocatorParams.early_resume``) and the
estimator each strategy runs with ("auto", tests/running/test_simulation.py).

The supervisor's stop rule never changes; a stop may end before the hysteresis only when the
allocator predicts the rest of the section below its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.optimal import AllocatorParams, build_optimal_controller
from linewalk.control.safety.stop_and_cool import SafetyState, SafetySupervisor
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.params.safety import SafetyLimits
from linewalk.running.sim.simulator import simulate

# a 60 m descent whose housings peak half-way down (the slope eases below), then a gentle span:
# with the stop set just below that peak the robot stops there with most of the heat behind it
SHORT_REST = [("A", 600.0, 300.0), ("B", 300.0, 240.0), ("C", None, 250.0)]
# one 70 m descent: the stop comes early, the rest could not be done below the limits
LONG_REST = [("A", 800.0, 300.0), ("B", None, 230.0)]
# small margins: the rises above the 40 °C ambient in these short missions are ≈ 10 K
MARGINS = {"resume_margin_k": 0.5, "housing_margin_k": 0.5}


def _measurement(t_s: float) -> Measurement:
    return Measurement(
        time_s=t_s,
        position_m=0.0,
        speed_m_per_s=0.0,
        slope_angle_rad=0.0,
        armature_current_front_a=0.0,
        armature_current_rear_a=0.0,
        flange_temperature_front_c=70.0,
        flange_temperature_rear_c=70.0,
        flange_sample_time_front_s=t_s,
        flange_sample_time_rear_s=t_s,
        battery_voltage_v=24.0,
        state_of_charge=0.5,
        ambient_temperature_c=25.0,
        clamped=True,
    )


def test_supervisor_asks_only_while_holding_and_keeps_the_stop_rule():
    asked: list[float] = []

    def release(m: Measurement, est: WindingEstimate) -> str:
        asked.append(m.time_s)
        return "rest is cool" if m.time_s >= 3.0 else ""

    sup = SafetySupervisor(SafetyLimits(), 0.05, early_resume=release)
    hot = WindingEstimate(100.0, 100.0, 81.0, 75.0)
    warm = WindingEstimate(90.0, 90.0, 70.0, 70.0)
    assert sup.update(_measurement(0.0), warm) is SafetyState.RUN
    assert asked == []  # running: never asked
    assert sup.update(_measurement(1.0), hot) is SafetyState.STOPPING
    assert sup.update(_measurement(1.5), hot) is SafetyState.HOLDING
    assert asked == []  # stopping: not yet
    # at or above a stop level, or with a non-finite estimate, it is not asked
    sup.update(_measurement(2.0), hot)
    sup.update(_measurement(2.5), WindingEstimate(math.nan, 90.0, 70.0, 70.0))
    assert asked == []
    assert sup.update(_measurement(2.8), warm) is SafetyState.HOLDING
    assert asked == [2.8]
    assert sup.update(_measurement(3.0), warm) is SafetyState.RUN
    assert sup.resume_reason == "rest is cool"
    # the stop rule is unchanged after an early release
    assert sup.update(_measurement(4.0), hot) is SafetyState.STOPPING


def test_supervisor_hysteresis_resume_is_named_cooled():
    sup = SafetySupervisor(SafetyLimits(), 0.05)
    sup.update(_measurement(0.0), WindingEstimate(100.0, 100.0, 81.0, 75.0))
    sup.update(_measurement(1.0), WindingEstimate(100.0, 100.0, 81.0, 75.0))
    assert sup.state is SafetyState.HOLDING
    assert sup.update(_measurement(2.0), WindingEstimate(90.0, 90.0, 64.0, 64.0)) is SafetyState.RUN
    assert sup.resume_reason == "cooled"


def _run(tmp_path, rows, early: bool, stop_c: float, resume_c: float):
    mission = make_mission(
        tmp_path,
        rows,
        ambient_temperature_c=40.0,
        safety={"flange_stop_c": stop_c, "flange_resume_c": resume_c},
    )
    params = AllocatorParams(early_resume=early, **MARGINS)
    c = build_optimal_controller(mission, mission.drivetrain(), 40.0, params=params)
    return simulate(mission, "optimal", ambient_c=40.0, controller=c), c


@pytest.mark.slow
def test_stop_ends_early_when_the_rest_of_the_section_stays_cool(tmp_path):
    late, _ = _run(tmp_path, SHORT_REST, False, 50.3, 44.0)
    early, _ = _run(tmp_path, SHORT_REST, True, 50.3, 44.0)
    stops, resumes = early.events_of("thermal_stop"), early.events_of("thermal_resume")
    assert len(stops) == len(late.events_of("thermal_stop")) == 1 and len(resumes) == 1
    assert (
        "predicted" in resumes[0].detail and "cooled" in late.events_of("thermal_resume")[0].detail
    )
    t_early = early.summary()["thermal_stop_time_s"]
    t_late = late.summary()["thermal_stop_time_s"]
    assert t_early < 0.5 * t_late
    assert (
        early.summary()["mission_time_s"]
        < late.summary()["mission_time_s"] - (t_late - t_early) + 5.0
    )
    # released at a housing above the hysteresis level, and the rest stays below the stop:
    # the prediction it was released on (the housings' peak, from the hotter of model and
    # estimate) is not exceeded and is conservative by less than 1 K
    s = early.signals
    after = s["time_s"] >= resumes[0].time_s
    housing = np.maximum(s["housing_temperature_front_c"], s["housing_temperature_rear_c"])
    assert housing[after][0] > 44.0
    predicted = float(resumes[0].detail.split("peak at ")[1].split(" °C")[0])
    assert predicted <= 50.3 - 0.5 - 0.5 + 0.05
    assert predicted - 1.0 <= housing[after].max() <= predicted + 0.05
    assert housing[after].max() < 50.3
    assert early.events_of("mission_complete")


@pytest.mark.slow
def test_stop_is_not_ended_early_when_the_rest_would_overheat(tmp_path):
    result, _ = _run(tmp_path, LONG_REST, True, 50.0, 43.0)
    resumes = result.events_of("thermal_resume")
    assert resumes and all("cooled" in e.detail for e in resumes)
