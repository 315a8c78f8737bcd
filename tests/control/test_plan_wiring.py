"""The look-ahead strategy's plans through the PlanScheduler: used one control period after
their request, never waited for, a failed or stale plan handed to the paper's rule with a
``planner_fallback`` event, the threaded clock end to end."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.optimal import AllocatorParams, build_optimal_controller
from linewalk.control.plan_schedule import Clock
from linewalk.core.mission import Mission
from linewalk.running.sim.simulator import simulate


@pytest.fixture(scope="module")
def descent(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    """Two descents with a short climb between: plans on both, a re-plan on entering each."""
    return make_mission(
        tmp_path_factory.mktemp("plan-wiring"),
        [("A", 400.0, 400.0), ("B", 300.0, 350.0), ("C", 350.0, 360.0), ("D", None, 320.0)],
        ambient_temperature_c=25.0,
    )


def _run(mission: Mission, **settings: object):  # type: ignore[no-untyped-def]
    params = AllocatorParams(**settings)  # type: ignore[arg-type]
    c = build_optimal_controller(mission, mission.drivetrain(), 25.0, params=params)
    return simulate(mission, "optimal", ambient_c=25.0, controller=c), c


@pytest.mark.slow
def test_plans_are_solved_beside_the_step_and_used_a_period_later(descent: Mission) -> None:
    result, c = _run(descent)
    assert c.scheduler.clock is Clock.SIMULATED and c.scheduler.latency_s == 0.5
    assert len(c.plan_times_s) > 10
    # a solve is booked to the plans, not to the control step it ran beside
    assert len(c.compute_times_s) == result.signals["time_s"].size - 1
    assert min(c.compute_times_s) >= -1e-4
    assert not result.events_of("planner_fallback")
    assert result.events_of("mission_complete")
    assert result.summary()["max_abs_winding_temperature_difference_k"] <= 2.0 + 0.05


def test_a_failing_planner_falls_back_to_the_papers_rule_with_an_event(
    descent: Mission, monkeypatch: pytest.MonkeyPatch
) -> None:
    from linewalk.control.optimal.core import OptimalAllocator

    calls = {"n": 0}
    real = OptimalAllocator.plan

    def flaky(self, position_m, previous_a=0.0):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] > 3:  # the first plans work, then the solver breaks for good
            raise RuntimeError("solver diverged")
        return real(self, position_m, previous_a)

    monkeypatch.setattr(OptimalAllocator, "plan", flaky)
    result, c = _run(descent, plan_max_age_s=4.0)
    falls = result.events_of("planner_fallback")
    assert falls, "no planner_fallback event"
    assert "solver diverged" in falls[0].detail or "older than" in falls[0].detail
    assert c.scheduler.failures and "solver diverged" in c.scheduler.failures[0]
    # the run goes on under the paper's rule and ends well
    assert result.events_of("mission_complete")
    for kind in ("winding_limit_exceeded", "encoder_limit_exceeded", "overspeed"):
        assert not result.events_of(kind), kind


def test_a_stale_plan_is_not_used(descent: Mission) -> None:
    """Plans every 20 s but too old after 2 s: between plans the paper's rule brakes."""
    result, _ = _run(descent, replan_period_s=20.0, plan_max_age_s=2.0)
    falls = result.events_of("planner_fallback")
    assert falls and all("older than" in e.detail for e in falls)
    assert result.events_of("mission_complete")


@pytest.mark.slow
def test_the_threaded_clock_paced_as_on_the_robot_gives_the_simulated_clocks_run(
    descent: Mission,
) -> None:
    """On the robot a solve (milliseconds) ends long before the next control step (0.5 s).
    Paced so (each step waits until the worker is idle), the worker's plans, solved on a
    snapshot of the state at the request, reach the same steps as the simulated clock's: the
    two runs agree exactly."""
    reference, _ = _run(descent)
    params = AllocatorParams(plan_clock="threaded")
    c = build_optimal_controller(descent, descent.drivetrain(), 25.0, params=params)

    def pace(t_s: float, values: dict[str, float]) -> None:
        while c.scheduler.busy():
            time.sleep(0.0005)

    try:
        result = simulate(descent, "optimal", ambient_c=25.0, controller=c, on_step=pace)
    finally:
        c.scheduler.close()
    assert c.scheduler.clock is Clock.THREADED and len(c.plan_times_s) > 10
    assert not c.scheduler.failures
    for name in ("current_front_a", "winding_temperature_front_c", "speed_m_per_s"):
        np.testing.assert_array_equal(result.signals[name], reference.signals[name], name)


@pytest.mark.parametrize(
    ("field", "value"),
    [("plan_max_age_s", 0.0), ("plan_latency_s", -1.0), ("plan_clock", "later")],
)
def test_bad_schedule_settings_name_the_field(field: str, value: object, tmp_path: Path) -> None:
    from linewalk.core.params.base import ParameterError, build

    with pytest.raises(ParameterError, match=field):
        build(AllocatorParams, {field: value}, "mission.toml [optimal]")
