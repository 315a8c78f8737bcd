"""The brake resistor in the twin, the supervisor and the check (issue 24 item 5).

The default robot's R_Z (0.5 Ω, a 50 W part in free air) cannot overheat: the rear motor's rated
current bounds its heat to ~2 W. The long descent here is a robot built so that it would: R_Z of
2 Ω in a closed box (60-80 K/W, an estimate of such a mounting), limit 150 °C, 40 kg, six 400 m
spans falling 30 m each (-7.5° at each top). Without the guard its resistor passes the limit;
with it, the supervisor keeps it below, and the check lists the stretch."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from linewalk.control.assemble import build_controller, controller_setup
from linewalk.core.line.generate import SpanDraw
from linewalk.core.mission import Mission, generated_mission, load_mission
from linewalk.core.params import presets
from linewalk.core.params.base import build
from linewalk.core.params.records import RobotParams
from linewalk.core.vocabulary import Binding, EventKind
from linewalk.running.planning.check import EXIT_NEEDS_HELP, check_mission
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

pytestmark = pytest.mark.slow  # whole missions (pyproject.toml's markers)

ROOT = Path(__file__).resolve().parents[2]
AMBIENT_C = 38.0
LIMIT_C = 150.0


def descent_mission(thermal_resistance_k_per_w: float = 80.0) -> Mission:
    data = copy.deepcopy(presets.load("robot", "default").model_dump())
    data["brake_chopper"].update(
        resistance_ohm=2.0,
        resistor_thermal_resistance_k_per_w=thermal_resistance_k_per_w,
        resistor_heat_capacity_j_per_k=10.0,
        resistor_max_temperature_c=LIMIT_C,
    )
    robot = build(RobotParams, data, "boxed resistor")
    spans = [SpanDraw(400.0, -30.0, 2500.0) for _ in range(6)]
    return generated_mission(spans, robot, AMBIENT_C, "paper", "long descent", "unloaded")


def run(mission: Mission, guarded: bool = True) -> SimulationResult:
    controller = build_controller("paper", controller_setup(mission, AMBIENT_C, None, None, "t"))
    if not guarded:
        controller.supervisor.resistor = None  # the supervisor as it was before the guard
    return simulate(mission, "paper", controller=controller)


@pytest.fixture(scope="module")
def descent() -> tuple[Mission, SimulationResult, SimulationResult]:
    mission = descent_mission()
    return mission, run(mission, guarded=False), run(mission)


def test_the_reference_missions_summary_has_the_resistors_peak() -> None:
    mission = load_mission(ROOT / "examples" / "reference-114-119.toml")
    result = simulate(mission, "paper")
    summary = result.summary()
    peak = summary["peak_brake_resistor_temperature_c"]
    trace = result["brake_resistor_temperature_c"]
    assert peak == float(np.max(trace))
    assert trace[0] == AMBIENT_C  # it starts in the air
    # warmer than the air, below air + (most power the step saw)·R_th
    r_th = mission.robot.brake_chopper.resistor_thermal_resistance_k_per_w
    assert (
        AMBIENT_C + 5.0 < peak <= AMBIENT_C + float(np.max(result["power_brake_resistor_w"])) * r_th
    )
    assert peak == pytest.approx(50.05, abs=0.05)  # docs/models.md's figure
    assert not result.events_of(EventKind.BRAKE_RESISTOR_HOT)


def test_without_the_guard_the_long_descent_overheats_the_resistor(descent) -> None:
    _, unguarded, _ = descent
    assert unguarded.summary()["peak_brake_resistor_temperature_c"] > LIMIT_C


def test_the_supervisor_keeps_the_resistor_below_its_limit(descent) -> None:
    _, unguarded, guarded = descent
    summary = guarded.summary()
    assert summary["completed"]
    assert summary["peak_brake_resistor_temperature_c"] < LIMIT_C
    events = guarded.events_of(EventKind.BRAKE_RESISTOR_HOT)
    assert events and all("limit 150 °C" in e.detail for e in events)
    assert (guarded["binding"] == Binding.BRAKE_RESISTOR).any()
    # the estimate the guard acts on is the plant's temperature within 0.5 K
    time = guarded["time_s"]
    for e in events:
        truth = guarded["brake_resistor_temperature_c"][np.searchsorted(time, e.time_s)]
        assert abs(e.data["temperature_c"] - truth) < 0.5
    # more to the front: less heat in R_Z for the same descent
    assert (
        summary["energy_dissipated_brake_resistor_wh"]
        < unguarded.summary()["energy_dissipated_brake_resistor_wh"]
    )


def test_a_hotter_box_escalates_to_powered_braking() -> None:
    """At 200 K/W the front cannot take enough: the guard brakes powered, and still holds."""
    result = run(descent_mission(200.0))
    levels = {e.data["level"] for e in result.events_of(EventKind.BRAKE_RESISTOR_HOT)}
    assert 2 in levels
    assert result.summary()["peak_brake_resistor_temperature_c"] < LIMIT_C
    assert (result["mode_code"][result["binding"] == Binding.BRAKE_RESISTOR] == 1).any()


def test_the_check_lists_the_long_descent(descent) -> None:
    mission, _, guarded = descent
    result = check_mission(mission, ambient_c=AMBIENT_C, run=guarded)
    stretches = result.of_kind("brake_resistor_limit")
    assert stretches
    assert result.exit_code == EXIT_NEEDS_HELP
    assert "the brake resistor's guard" in result.lines()[-1]
    assert any("brake_resistor_limit" in line for line in result.lines())
    # every command the guard reshaped lies in a listed stretch
    s = guarded.signals
    where = s["position_m"][s["binding"] == Binding.BRAKE_RESISTOR]
    assert all(any(st.start_m <= x <= st.end_m for st in stretches) for x in where)
    assert result.prediction["peak_brake_resistor_temperature_c"] < LIMIT_C


def test_the_reference_missions_check_has_no_resistor_stretch() -> None:
    mission = load_mission(ROOT / "examples" / "reference-114-119.toml")
    assert not check_mission(mission, ambient_c=AMBIENT_C).of_kind("brake_resistor_limit")


def test_the_batch_kernel_hands_the_long_descent_back(descent) -> None:
    """The kernel restates the plant's node but not the guard: a run whose resistor nears the
    guard goes to the reference simulator, with the reason."""
    pytest.importorskip("numba")
    from linewalk.running.batch import Scenario
    from linewalk.running.batch.engine import run_kernel

    mission, _, guarded = descent
    (result,) = run_kernel([(0, Scenario(mission, "paper", name="descent"))])
    assert result.engine != "kernel"
    assert "brake resistor" in result.reference_reason
    assert result.summary["peak_brake_resistor_temperature_c"] == pytest.approx(
        guarded.summary()["peak_brake_resistor_temperature_c"], abs=1e-9
    )


def test_the_invariants_flag_the_unguarded_resistor_and_pass_the_guarded_run(descent) -> None:
    from linewalk.running.planning.verify import violations

    mission, unguarded, guarded = descent
    found = [v for v in violations(mission, unguarded) if v.invariant == "temperatures"]
    assert found and "brake resistor" in found[0].detail and "limit 150 °C" in found[0].detail
    check = check_mission(mission, ambient_c=AMBIENT_C, run=guarded)
    assert not violations(mission, guarded, check)
