"""The supervisor's brake-resistor guard (control/safety/resistor_guard.py), level by level, on
an estimate set by hand: more to the front, powered braking, a stop, and the hysteresis."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from linewalk.control.assemble import controller_setup
from linewalk.control.estimation.brake_resistor import BrakeResistorEstimator
from linewalk.control.safety.resistor_guard import (
    HYSTERESIS_K,
    ResistorGuard,
    ResistorLevel,
    level_for,
    thresholds_c,
)
from linewalk.core.interface import Command, EventKind, Measurement, Mode, WindingEstimate
from linewalk.core.mission import load_mission
from linewalk.core.params.safety import SupervisorParams
from linewalk.core.vocabulary import Binding

ROOT = Path(__file__).resolve().parents[2]
LIMIT_C = 200.0  # the default robot's


class SetEstimate:
    """An estimator whose temperature the test sets."""

    def __init__(self, temperature_c: float) -> None:
        self.temperature_c = temperature_c

    def start(self, m: Measurement) -> None:
        pass

    def step(self, dt_s: float, applied: Command, m: Measurement, winding_rear_c: float) -> float:
        return self.temperature_c


def measurement(speed: float = 0.3, clamped: bool = False, rear_a: float = 1.0) -> Measurement:
    return Measurement(
        100.0, 30.0, speed, -0.15, 50.0, 50.0, 99.0, 99.0, 2.0, rear_a, 48.0, 0.7, 38.0, clamped
    )


@pytest.fixture(scope="module")
def setup() -> Any:
    mission = load_mission(ROOT / "examples" / "reference-114-119.toml")
    return controller_setup(mission, 38.0, None, None, "test")


def guard_at(setup: Any, temperature_c: float) -> tuple[ResistorGuard, list[Any]]:
    events: list[Any] = []
    guard = ResistorGuard(
        SetEstimate(temperature_c), setup.braking_model(), SupervisorParams(), 0.5
    )
    guard.applied(Command(Mode.BRAKE))
    guard.observe(
        measurement(),
        WindingEstimate(60.0, 60.0, 50.0, 50.0),
        lambda *a, **k: events.append((a, k)),
    )
    return guard, events


EST = WindingEstimate(60.0, 60.0, 50.0, 50.0)


def braking(setup: Any) -> Command:
    """A braking command with the rear doing half the work at the reference speed."""
    model = setup.braking_model()
    alloc = model.allocate(60.0, 1.0, 0.3, 60.0, 60.0)
    assert alloc.rear_duty > 0.0
    return alloc.command(Binding.NONE)


def test_the_thresholds_are_the_limit_less_the_margins() -> None:
    got = thresholds_c(LIMIT_C, SupervisorParams())
    assert got == {
        ResistorLevel.FRONT: 170.0,
        ResistorLevel.POWERED: 185.0,
        ResistorLevel.STOP: 195.0,
    }


def test_levels_rise_at_once_and_fall_after_the_hysteresis() -> None:
    th = thresholds_c(LIMIT_C, SupervisorParams())
    assert level_for(150.0, ResistorLevel.NOMINAL, th) is ResistorLevel.NOMINAL
    assert level_for(186.0, ResistorLevel.NOMINAL, th) is ResistorLevel.POWERED
    # back below 185 but within 5 K: stays; below 180: the level of the temperature
    assert level_for(182.0, ResistorLevel.POWERED, th) is ResistorLevel.POWERED
    assert level_for(185.0 - HYSTERESIS_K - 0.1, ResistorLevel.POWERED, th) is ResistorLevel.FRONT
    assert level_for(160.0, ResistorLevel.FRONT, th) is ResistorLevel.NOMINAL


def test_nominal_passes_the_command(setup: Any) -> None:
    guard, events = guard_at(setup, 100.0)
    cmd = braking(setup)
    assert guard.apply(measurement(), EST, cmd, 0.3) is cmd
    assert not events


def test_front_level_moves_braking_to_the_front_with_the_same_force(setup: Any) -> None:
    guard, events = guard_at(setup, 175.0)
    cmd = braking(setup)
    out = guard.apply(measurement(), EST, cmd, 0.3)
    assert out.mode is Mode.BRAKE and out.binding == Binding.BRAKE_RESISTOR
    assert out.front_current_a > cmd.front_current_a and out.rear_duty < cmd.rear_duty
    model = setup.braking_model()
    assert model.braking_force_n(out.front_current_a, out.rear_duty, 0.3, 60.0) == pytest.approx(
        model.braking_force_n(cmd.front_current_a, cmd.rear_duty, 0.3, 60.0), rel=1e-6
    )
    ((args, data),) = events
    assert args[0] is EventKind.BRAKE_RESISTOR_HOT and data["level"] == 1
    assert "more braking to the front" in args[2] and "limit 200 °C" in args[2]


def test_powered_level_brakes_with_the_amplifiers(setup: Any) -> None:
    guard, _ = guard_at(setup, 190.0)
    out = guard.apply(measurement(), EST, braking(setup), 0.3)
    assert out.mode is Mode.SERVO and out.speed_setpoint_m_per_s == 0.3
    assert out.binding == Binding.BRAKE_RESISTOR
    servo = Command(Mode.SERVO, speed_setpoint_m_per_s=0.5)
    assert guard.apply(measurement(), EST, servo, 0.5) is servo  # no chopper: nothing to do


def test_stop_level_stops_then_holds(setup: Any) -> None:
    guard, events = guard_at(setup, 197.0)
    moving = guard.apply(measurement(0.3), EST, braking(setup), 0.3)
    assert moving.mode is Mode.SERVO and moving.speed_setpoint_m_per_s == 0.0
    held = guard.apply(measurement(0.0, clamped=True), EST, braking(setup), 0.3)
    assert held.mode is Mode.HOLD and held.binding == Binding.BRAKE_RESISTOR
    assert events[-1][1]["level"] == 3


def test_the_estimator_heats_only_while_the_chopper_brakes(setup: Any) -> None:
    est = BrakeResistorEstimator(setup.braking_model().dt)
    m = measurement(rear_a=2.0)
    est.start(m)
    assert est.temperature_c == 50.0  # the hotter flange, above the 38 °C air
    hot = est.step(0.5, braking(setup), m, 60.0)
    assert hot > 50.0 - 1e-9 and est.power_w > 0.0
    est.step(0.5, Command(Mode.SERVO, speed_setpoint_m_per_s=0.3), m, 60.0)
    assert est.power_w == 0.0 and est.temperature_c < hot
