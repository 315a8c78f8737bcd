"""Issue 24 items 2 and 7: the speed envelope's temperature schedule (unpowered braking judged at
a bound on the windings, not at their 155 °C limit everywhere) and the worst load over a
driving segment (both wheels' contact slopes, while they straddle a tower too)."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from linewalk.control.assemble import build_controller, controller_setup
from linewalk.control.safety.envelope import Means
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.line import generate as gen
from linewalk.core.mission import generated_mission, load_mission
from linewalk.core.params.base import build
from linewalk.running.planning.check import EXIT_FEASIBLE, EXIT_NEEDS_HELP, check_mission
from linewalk.running.planning.verify import violations
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"


@pytest.fixture(scope="module")
def reference():
    return load_mission(REFERENCE)


@pytest.fixture(scope="module")
def supervisor(reference):
    setup = controller_setup(reference, 38.0, None, None, "test")
    return build_controller("paper", setup).supervisor


def _top_of_115(env) -> int:
    """The segment at the 11.5° top of #115-#116 (the reference's steepest braking need)."""
    return int(np.argmax(np.where(env.braking, env.need_n, -np.inf)))


def test_unpowered_capacity_is_larger_with_cooler_windings_by_the_copper(supervisor):
    """Hand values: the copper's resistance R(T) = 1.13 Ω·(1 + 0.0039/K·(T − 25 °C)) is
    1.284 Ω at 60 °C and 1.703 Ω at the 155 °C limit; the EMF-limited currents, and so the
    unrated capacity at 0.33 m/s (1.1 × the descent speed), fall with it: 78.3 N at 60 °C
    against 65.2 N at the limit, and never rise with the temperature (the schedule's
    bisection relies on it)."""
    unit = supervisor.model.dt.rear
    assert unit.resistance_ohm(60.0) == pytest.approx(1.13 * (1 + 0.0039 * 35.0))
    assert unit.resistance_ohm(155.0) == pytest.approx(1.13 * (1 + 0.0039 * 130.0))
    unrated = supervisor.unrated
    env = supervisor.envelope
    k = _top_of_115(env)
    v = float(env.speed_m_per_s[k]) * 1.1
    assert v == pytest.approx(0.33)
    cool, hot = unrated.capacity_n(v, 60.0), unrated.capacity_n(v, 155.0)
    assert cool == pytest.approx(78.3, abs=0.1) and hot == pytest.approx(65.2, abs=0.1)
    assert hot == pytest.approx(float(env.unpowered_n[k]))  # the map's limit value
    grid = [unrated.capacity_n(v, t) for t in np.linspace(-20.0, 155.0, 36)]
    assert all(a >= b for a, b in itertools.pairwise(grid))


def test_the_segment_needs_powered_braking_only_from_its_threshold(supervisor):
    """The top of #115-#116 needs 70 N: unpowered braking holds it below the winding
    temperature recorded (where the capacity crosses the need), not above."""
    env = supervisor.envelope
    k = _top_of_115(env)
    need, v = float(env.need_n[k]), float(env.speed_m_per_s[k]) * 1.1
    threshold = float(env.powered_from_c[k])
    assert 60.0 < threshold < 155.0  # measured: 113 °C
    unrated = supervisor.unrated
    assert unrated.capacity_n(v, threshold) >= need > unrated.capacity_n(v, threshold + 0.05)
    assert env.limit_means[k] == Means.POWERED_BRAKING
    assert env.means_at(k, 60.0) == Means.ABOVE_RATING
    assert env.means_at(k, threshold + 0.01) == Means.POWERED_BRAKING
    assert env.means_at(k, math.nan) == Means.POWERED_BRAKING  # no bound: the limit
    cool = env.scheduled(np.full(len(env.start_m), 60.0))
    assert cool.means[k] == Means.ABOVE_RATING and not (cool.means == Means.POWERED_BRAKING).any()


def _measurement(position_m: float, flange_c: float) -> Measurement:
    return Measurement(
        time_s=100.0,
        position_m=position_m,
        speed_m_per_s=0.3,
        slope_angle_rad=math.radians(-11.0),
        flange_temperature_front_c=flange_c,
        flange_temperature_rear_c=flange_c,
        flange_sample_time_front_s=99.0,
        flange_sample_time_rear_s=99.0,
        armature_current_front_a=2.0,
        armature_current_rear_a=2.0,
        battery_voltage_v=24.0,
        state_of_charge=0.8,
        ambient_temperature_c=38.0,
        clamped=False,
    )


@pytest.mark.parametrize(
    ("winding_c", "flange_c", "expected"),
    [
        (60.0, 50.0, Mode.BRAKE),  # bound 60 + 25 + 5 K: unpowered braking holds
        (90.0, 50.0, Mode.SERVO),  # bound 120 °C > 113 °C: powered braking
        (60.0, 110.0, Mode.SERVO),  # never below what the flanges measure
        (math.nan, 50.0, Mode.SERVO),  # no estimate: the limit
    ],
)
def test_the_supervisor_picks_the_means_for_its_bound_on_the_windings(
    reference, winding_c, flange_c, expected
):
    setup = controller_setup(reference, 38.0, None, None, "test")
    sup = build_controller("paper", setup).supervisor
    env = sup.envelope
    start = float(env.start_m[_top_of_115(env)])
    est = WindingEstimate(winding_c, winding_c, flange_c, flange_c)
    command = Command(Mode.BRAKE, front_current_a=1.0, rear_duty=0.5)
    out = sup.guard(100.0, _measurement(start - 0.2, flange_c), est, command, SafetyState.RUN)
    assert out.mode is expected
    assert sup.preview_heating_k == pytest.approx(5.0, abs=0.1)  # 5 A at R(155 °C), 2.5 s


@pytest.mark.slow
def test_the_reference_check_at_38_c_is_feasible_unpowered(reference):
    """The paper's robot descends #115-#116 unpowered at 38 °C: the check exits 0 (it exited 3
    with the windings at their limit) and the twin run brakes there beyond the rating, not
    powered; with a wary bound (100 K above the estimate) the check asks for powered braking
    again."""
    check = check_mission(reference)
    assert check.exit_code == EXIT_FEASIBLE
    assert not check.of_kind("powered_braking")
    (above,) = [s for s in check.of_kind("above_rating") if s.start_m < 530.0 < s.end_m]
    assert above.data["winding_bound_c"] < above.data["powered_from_winding_c"]
    run = check.run
    assert run is not None and not run.events_of("powered_braking")
    assert violations(reference, run, check) == []
    config = reference.config.model_dump()
    config["supervisor"]["winding_bound_margin_k"] = 100.0
    wary = dataclasses.replace(reference, config=build(type(reference.config), config))
    check = check_mission(wary)
    assert check.exit_code == EXIT_NEEDS_HELP and check.of_kind("powered_braking")
    assert violations(wary, check.run, check) == []


def test_the_envelope_sees_the_drives_short_where_the_wheels_straddle_a_tower():
    """Item 7. Fuzz seed 813's spans 4-5 (22 kg, −16 °C), the wire bending under the robot:
    the climb to the second tower ends at 29°; while the wheels straddle it (the front wheel
    on the next span's 12° descent, the rear still on the climb) the plant splits the drive by
    each wheel's normal load, the front drive saturates first and the robot is short of drive
    for a moment. Sampling the robot's slope at the segment's ends, middle and jumps with both
    wheels on one slope missed it (the run's drive_capacity_shortfall lay in no stretch the
    check listed); the envelope now takes the worst load with both wheels' contact slopes:
    a stretch no means holds, which the robot halts before."""
    spans, robot, ambient = gen.random_case(813)
    mission = generated_mission(spans[3:5], robot, ambient, "servo")
    line = mission.line
    tower = line.tower_arc_positions_m[1]
    half = 0.5 * robot.wheelbase_m
    front, rear = line.wheel_slopes_at(tower - 0.5 * half)
    assert front < math.radians(-10.0) and rear > math.radians(25.0)  # straddling
    result = simulate(mission)
    check = check_mission(mission, run=result)
    assert violations(mission, result, check) == []
    (beyond,) = check.of_kind("cannot_proceed")
    assert beyond.start_m <= tower - half < tower <= beyond.end_m + 1e-6
    assert "climb of" in beyond.reason
    assert result.end == "cannot_proceed"
    assert float(result.signals["position_m"][-1]) < tower - half
