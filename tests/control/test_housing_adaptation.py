"""Online adaptation of R_th2,mod (issue 13): the observer's augmented filter follows a housing
resistance the model does not know, flags an implausible one, and the planner plans with it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.estimation.housing_adaptation import (
    AdaptationTuning,
    HousingResistanceTracker,
)
from linewalk.control.estimation.observer import WindingObserver
from linewalk.control.optimal import build_optimal_controller
from linewalk.core.models.thermal import held_loss_coefficients
from linewalk.core.vocabulary import EventKind
from linewalk.running.sim.simulator import simulate

ROWS = [("A", 500.0, 300.0), ("B", 500.0, 250.0), ("C", None, 300.0)]
DATASHEET_R2 = 4.65  # RE 40 148877, K/W


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    return make_mission(tmp_path_factory.mktemp("adapt"), ROWS)


def _mounted(mission, factor):
    robot = mission.robot.model_copy(update={"housing_ambient_thermal_resistance_factor": factor})
    return dataclasses.replace(mission, robot=robot)


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.7, 1.0, 1.4])
def test_adapted_resistance_follows_the_true_one(mission, factor):
    """The model says 4.65 K/W; the plant's housing loses heat through factor × that. After
    the descent and the climb the adapted value is within 5 % of the truth, and σ < 10 %; the
    observer stepping with it is no worse than without it, and where the plain observer's
    fault monitor reads the wrong resistance as a drifting sensor, the adapting one does not."""
    truth = _mounted(mission, factor)
    observer = WindingObserver(mission.drivetrain(), adaptation=AdaptationTuning())
    result = simulate(truth, "paper", estimator=observer)
    for motor in ("front", "rear"):
        tracker = observer.adaptation.trackers[motor]
        assert tracker.resistance_k_per_w == pytest.approx(DATASHEET_R2 * factor, rel=0.05)
        assert tracker.relative_std < 0.1
    assert not result.events_of(EventKind.HOUSING_RESISTANCE_OUT_OF_RANGE)
    plain_observer = WindingObserver(mission.drivetrain())
    plain = simulate(truth, "paper", estimator=plain_observer)
    worst = {}
    for label, run in (("adapting", result), ("plain", plain)):
        s = run.signals
        worst[label] = max(
            float(
                np.max(
                    np.abs(
                        s[f"estimated_winding_temperature_{m}_c"] - s[f"winding_temperature_{m}_c"]
                    )
                )
            )
            for m in ("front", "rear")
        )
    assert worst["adapting"] <= worst["plain"] + 0.1
    assert not any(observer.faults.values())
    if factor == 1.4:
        assert any(plain_observer.faults.values())


def test_an_implausible_resistance_is_an_event(mission):
    """2.5 × the model's (outside the plausible 0.5-2 ×): one event per motor, naming it."""
    observer = WindingObserver(mission.drivetrain(), adaptation=AdaptationTuning())
    result = simulate(_mounted(mission, 2.5), "paper", estimator=observer)
    events = result.events_of(EventKind.HOUSING_RESISTANCE_OUT_OF_RANGE)
    assert sorted(e.data["motor"] for e in events) == ["front", "rear"]
    for event in events:
        assert "× the model's 4.65 K/W (plausible 0.5-2 ×" in event.detail
        assert event.data["resistance_k_per_w"] > 2.0 * DATASHEET_R2


def test_retune_gives_the_new_networks_steps(mission):
    """The allocator's propagators after a retune step exactly as held_loss_coefficients on the
    retuned network, and its own model carries the new value."""
    ctrl = build_optimal_controller(mission, mission.drivetrain(), 25.0, bound_k=2.0)
    allocator = ctrl.allocator
    allocator.retune_housing(6.0, 7.0)
    assert allocator.dt.front.thermal.housing_ambient_resistance_k_per_w == 6.0
    assert allocator.start.dt.rear.thermal.housing_ambient_resistance_k_per_w == 7.0
    assert allocator.predictor.dt is allocator.dt
    for dt_s in (0.5, 12.0, 300.0):
        assert tuple(allocator._prop_f.coefficients(dt_s)) == held_loss_coefficients(
            allocator.dt.front.thermal, dt_s
        )
    seg = allocator.predictor.segment_duration_s[0]
    assert tuple(allocator.predictor._l_step_r[0]) == held_loss_coefficients(
        allocator.dt.rear.thermal, seg
    )


def test_the_planner_plans_with_the_adapted_value(mission):
    """optimal with an adapting observer on a plant mounted at 1.4 ×: by the end its plans use
    R_th2,mod within 5 % of the truth, and it holds its bound."""
    truth = _mounted(mission, 1.4)
    model = mission.drivetrain()
    ctrl = build_optimal_controller(truth, model, 25.0, bound_k=2.0)
    observer = WindingObserver(model, adaptation=AdaptationTuning())
    result = simulate(truth, "optimal", controller=ctrl, estimator=observer)
    for motor in ("front", "rear"):
        planned = getattr(ctrl.allocator.dt, motor).thermal.housing_ambient_resistance_k_per_w
        assert planned == pytest.approx(1.4 * DATASHEET_R2, rel=0.05)
    assert result.summary()["max_abs_winding_temperature_difference_k"] <= 2.1


def test_a_value_hovering_at_the_band_edge_is_one_event(mission):
    """The flag clears only once the value is back inside by the clear margin: a value that
    hovers about 2 × (2.10, 1.99, 2.02, 1.98, 2.01) raises one event, and one below the
    margin (1.85 ×) clears it so that the next exit is a new event."""
    unit = mission.drivetrain().rear
    tracker = HousingResistanceTracker(unit, (25.0, 25.0, 25.0), 10.0)
    tracker.p[3, 3] = 0.01**2  # settled
    entered = []
    for ratio in (2.10, 1.99, 2.02, 1.98, 2.01, 1.85, 2.05):
        tracker.x[3] = math.log(ratio)
        entered.append(tracker.check_range() is not None)
    assert entered == [True, False, False, False, False, False, True]
