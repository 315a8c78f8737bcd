"""Whole missions end to end: energy audit, step-size convergence, the paper's qualitative
results (Fig. 14-16) and the physical impossibilities that must become events."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.controller import MissionController
from linewalk.control.estimation.estimators import PaperMappingEstimator
from linewalk.control.strategies import PaperPolicy
from linewalk.core.interface import Command, Measurement, Mode
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.running.sim.result import EnergyAudit, SimulationResult
from linewalk.running.sim.simulator import simulate

STRATEGIES = ("servo", "baseline", "paper")


def span_mask(result: SimulationResult, name: str) -> np.ndarray:
    index = result.metadata["span_names"].index(name)
    return result.signals["span_index"] == index


# --------------------------------------------------------------------------- energy audit
@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_energy_audit_closes_within_half_a_percent(reference_runs, strategy):
    result = reference_runs[strategy]
    audit = result.audit
    total = audit.total
    assert total.potential_released_j > 30_000.0  # ~14 Wh of descent on this section
    assert abs(EnergyAudit.residual_percent(total)) < 0.5
    # against the potential energy released alone too (a descending line: it dominates)
    assert abs(total.sources_j() - total.sinks_j()) < 0.005 * total.potential_released_j
    for name, flows in audit.per_span:
        # per span against the energy it exchanged (a climbing span releases little potential)
        assert abs(EnergyAudit.residual_percent(flows)) < 0.5, name
    # the sum over spans is the total (nothing lost between spans)
    summed = sum(f.potential_released_j for _, f in audit.per_span)
    assert summed == pytest.approx(total.potential_released_j, rel=1e-12)


def test_audit_residual_detects_a_missing_term(reference_runs):
    """The check can fail: dropping the brake-resistor heat breaks the balance."""
    from dataclasses import replace

    total = reference_runs["baseline"].audit.total
    broken = replace(total, brake_resistor_j=0.0)
    assert total.brake_resistor_j > 0.01 * total.potential_released_j
    assert abs(EnergyAudit.residual_percent(broken)) > 0.5


def test_energy_flows_have_the_right_signs(reference_runs):
    base = reference_runs["baseline"].audit.total
    servo = reference_runs["servo"].audit.total
    assert base.brake_resistor_j > 0.0 and base.converter_loss_j > 0.0
    assert servo.brake_resistor_j == 0.0  # servo mode never uses the chopper
    assert reference_runs["baseline"].audit.recovered_j > 0.0
    for flows in (base, servo):
        for value in (
            flows.rolling_j,
            flows.copper_loss_front_j,
            flows.copper_loss_rear_j,
            flows.gear_loss_j,
            flows.no_load_loss_j,
            flows.auxiliary_j,
        ):
            assert value > 0.0


def test_mission_completes_without_nan(reference_runs):
    for result in reference_runs.values():
        assert result.events_of("mission_complete")
        for name, values in result.signals.items():
            if name in (
                "binding",
                "front_share",
                "servo_front_share",
                "measured_flange_temperature_front_c",
                "measured_flange_temperature_rear_c",
                "measured_winding_temperature_front_c",
                "measured_winding_temperature_rear_c",
            ):
                continue
            if name.startswith("learned_"):  # NaN: the paper's mapping learns nothing
                assert np.all(np.isnan(values)), name
                continue
            assert np.all(np.isfinite(values)), name
        # no winding thermometer on the default robot: no readings
        for motor in ("front", "rear"):
            assert np.all(np.isnan(result.signals[f"measured_winding_temperature_{motor}_c"]))
        # the two shares are NaN exactly outside their own mode (λ: brake; split: servo)
        s = result.signals
        moving_servo = (s["mode_code"] == 1) & (s["speed_m_per_s"] > 0.0)
        assert np.all(np.isfinite(s["servo_front_share"][moving_servo]))
        assert np.all(np.isnan(s["servo_front_share"][s["mode_code"] != 1]))
        assert np.all(np.isfinite(s["front_share"][s["mode_code"] == 0]))


# --------------------------------------------------------------------------- convergence
@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_results_invariant_to_the_step(reference_mission, reference_runs, strategy):
    """Halving the default step (0.5 s) changes the figures by less than the stated tolerances."""
    fine = simulate(reference_mission, strategy, step_s=0.25).summary()
    default = reference_runs[strategy].summary()
    for key, tol in (
        ("peak_winding_temperature_front_c", 0.2),
        ("peak_winding_temperature_rear_c", 0.2),
        ("max_abs_winding_temperature_difference_k", 0.3),
        ("final_abs_winding_temperature_difference_k", 0.2),
    ):
        assert default[key] == pytest.approx(fine[key], abs=tol), key
    assert default["mission_time_s"] == pytest.approx(fine["mission_time_s"], rel=0.002)
    for key in ("energy_to_battery_wh", "energy_dissipated_brake_resistor_wh"):
        assert default[key] == pytest.approx(fine[key], rel=0.02, abs=0.01), key


# --------------------------------------------------------------------------- paper, Fig. 14-16
def test_servo_mode_keeps_the_difference_around_a_degree(reference_runs):
    """Fig. 14: servo drive, largest front-rear difference 1.2 °C; rear slightly hotter on the
    descents, front hotter on the climbs."""
    result = reference_runs["servo"]
    diff = result.signals["winding_temperature_difference_k"]
    assert np.max(np.abs(diff)) < 2.0
    descent = span_mask(result, "#115-#116") & (result.signals["slope_angle_deg"] < -3.0)
    climb = span_mask(result, "#118-#119") & (result.signals["slope_angle_deg"] > 3.0)
    assert np.min(diff[descent]) < 0.0  # rear hotter downhill
    assert np.max(diff[climb]) > 0.0  # front hotter uphill


def test_unpowered_downhill_makes_the_rear_hotter(reference_runs):
    """Fig. 15: the rear heats faster downhill; the difference grows on descents and shrinks
    on climbs."""
    result = reference_runs["baseline"]
    s = result.signals
    diff = s["winding_temperature_difference_k"]
    assert np.min(diff) < -8.0  # rear far hotter at some point of a descent
    assert np.min(diff) < -3.0 * np.max(diff)
    for name in ("#114-#115", "#115-#116", "#116-#117"):
        mask = span_mask(result, name)
        span_diff = diff[mask]
        assert np.min(span_diff) < -4.0, name  # grows on the descent
        assert abs(span_diff[-1]) < 0.5 * abs(np.min(span_diff)), name  # shrinks on the climb


def test_paper_strategy_pulls_the_difference_back(reference_runs):
    """Fig. 16: once |ΔT| exceeds 8 K the strategy raises λ and pulls it back under 8 K."""
    base = reference_runs["baseline"].signals
    paper = reference_runs["paper"]
    s = paper.signals
    est = s["estimated_winding_temperature_front_c"] - s["estimated_winding_temperature_rear_c"]
    over = np.abs(est) > 8.0
    assert over.any()
    active = s["binding"] == "temperature_difference"
    assert active.any()
    # λ was raised above the baseline's λ at the same places (rear hotter → front takes more)
    braking = base["mode_code"] == 0
    base_lambda = np.interp(
        s["position_m"][active], base["position_m"][braking], base["front_share"][braking]
    )
    assert np.mean(s["front_share"][active] - base_lambda) > 0.05
    # every excursion above 8 K ends within a few minutes
    starts = np.flatnonzero(over[1:] & ~over[:-1]) + 1
    ends = np.flatnonzero(~over[1:] & over[:-1]) + 1
    assert len(ends) == len(starts)
    step = paper.metadata["step_s"]
    assert np.all((ends - starts) * step < 300.0)
    true_max = np.max(np.abs(s["winding_temperature_difference_k"]))
    assert true_max < np.max(np.abs(base["winding_temperature_difference_k"])) - 2.0
    assert true_max < 10.0


def test_paper_strategy_trades_energy_for_balance(reference_runs):
    base = reference_runs["baseline"].summary()
    paper = reference_runs["paper"].summary()
    # raising λ past the maximum-power current returns (slightly) less energy
    assert paper["energy_to_battery_wh"] <= base["energy_to_battery_wh"] + 1e-9
    assert paper["energy_to_battery_wh"] > 0.9 * base["energy_to_battery_wh"]


# --------------------------------------------------------------------------- the controller
def test_controller_runs_from_sensor_readings_alone(reference_mission):
    """The same controller object takes a hand-made measurement (as from real sensors)."""
    drivetrain = reference_mission.drivetrain()
    controller = MissionController(
        "paper",
        drivetrain,
        38.0,
        PaperPolicy(PaperStrategyParams()),
        reference_mission.config.safety,
        0.5,
    )
    m = Measurement(
        time_s=10.0,
        position_m=50.0,
        speed_m_per_s=0.3,
        slope_angle_rad=math.radians(-8.0),
        flange_temperature_front_c=45.0,
        flange_temperature_rear_c=46.0,
        flange_sample_time_front_s=9.5,
        flange_sample_time_rear_s=9.5,
        armature_current_front_a=1.0,
        armature_current_rear_a=1.0,
        battery_voltage_v=50.0,
        state_of_charge=0.8,
        ambient_temperature_c=38.0,
        clamped=False,
    )
    est = PaperMappingEstimator(drivetrain).step(10.0, Command(Mode.BRAKE, 1.0, 0.5), m)
    command = controller.step(10.0, m, est)
    assert command.mode is Mode.BRAKE
    assert command.front_current_a > 0.0 and 0.0 < command.rear_duty <= 1.0
    # on a climb it drives in servo mode
    climb = controller.step(10.5, _with_slope(m, 5.0), est)
    assert climb.mode is Mode.SERVO and climb.speed_setpoint_m_per_s > 0.0


def _with_slope(m: Measurement, degrees: float) -> Measurement:
    from dataclasses import replace

    return replace(m, slope_angle_rad=math.radians(degrees))


def test_estimator_keeps_the_last_valid_sample_on_nan(reference_mission):
    drivetrain = reference_mission.drivetrain()
    est = PaperMappingEstimator(drivetrain)
    base = {
        "time_s": 0.0,
        "position_m": 0.0,
        "speed_m_per_s": 0.0,
        "slope_angle_rad": 0.0,
        "flange_sample_time_front_s": 0.0,
        "flange_sample_time_rear_s": 0.0,
        "armature_current_front_a": 0.0,
        "armature_current_rear_a": 0.0,
        "battery_voltage_v": 50.0,
        "state_of_charge": 0.8,
        "ambient_temperature_c": 25.0,
        "clamped": True,
    }
    first = est.step(
        0.0,
        Command(Mode.HOLD),
        Measurement(flange_temperature_front_c=50.0, flange_temperature_rear_c=60.0, **base),
    )
    second = est.step(
        1.0,
        Command(Mode.HOLD),
        Measurement(
            flange_temperature_front_c=math.nan, flange_temperature_rear_c=math.nan, **base
        ),
    )
    assert (second.housing_front_c, second.housing_rear_c) == (50.0, 60.0)
    assert second.winding_front_c == pytest.approx(first.winding_front_c)


# --------------------------------------------------------------------------- impossibilities as events
def test_too_steep_for_the_brakes_is_powered_braking_with_its_location(tmp_path: Path):
    # a 600 m span falling 160 m: slopes of about 20° at the top, beyond both unpowered channels
    # at 0.3 m/s: the supervisor brakes with the servo amplifiers there and says so (issue 9;
    # before, the robot ran away and only a capacity-shortfall event said anything)
    mission = make_mission(tmp_path, [("1", 600.0, 300.0), ("2", 300.0, 140.0), ("3", None, 150.0)])
    result = simulate(mission, "baseline")
    powered = result.events_of("powered_braking")
    assert powered, [e.kind for e in result.events]
    assert powered[0].span == "#1-#2"
    assert 0.0 <= powered[0].position_m < 300.0
    assert (
        "descent of" in powered[0].detail and "unpowered braking gives at most" in powered[0].detail
    )
    assert powered[0].data["force_needed_n"] > powered[0].data["unpowered_capacity_n"]
    assert powered[0].data["duration_s"] > 0.0  # its cost is booked once it has ended
    assert not result.events_of("braking_capacity_shortfall")
    assert not result.events_of("overspeed")
    s = result.signals
    assert np.all(np.isfinite(s["speed_m_per_s"]))
    reference = mission.robot.descent_speed_m_per_s
    assert s["speed_m_per_s"][s["slope_angle_deg"] < -15.0].max() <= reference * 1.1 + 0.02
    assert result.events_of("mission_complete")


def test_thermal_stop_brakes_to_standstill_clamps_and_resumes(tmp_path: Path):
    rows = [("A", 600.0, 300.0), ("B", 600.0, 250.0), ("C", None, 240.0)]
    mission = make_mission(
        tmp_path,
        rows,
        ambient_temperature_c=40.0,
        safety={"flange_stop_c": 48.0, "flange_resume_c": 44.0},
    )
    result = simulate(mission, "paper")
    stops, resumes = result.events_of("thermal_stop"), result.events_of("thermal_resume")
    assert stops and resumes and result.events_of("mission_complete")
    s = result.signals
    holding = s["safety_code"] == 2
    assert holding.any()
    assert np.all(s["speed_m_per_s"][holding] == 0.0)  # clamped: at rest
    assert np.all(s["current_front_a"][holding] == 0.0)
    # while holding the flanges cool; the robot resumes once below the resume limit
    assert result.summary()["thermal_stop_time_s"] > 60.0
    assert resumes[0].time_s > stops[0].time_s
    assert result.audit.total.clamp_j >= 0.0
    assert abs(EnergyAudit.residual_percent(result.audit.total)) < 0.5


def test_thermal_runaway_is_an_event(tmp_path: Path):
    """A poorly cooled motor (R_th2,mod = 2.5·R_th2: runaway current 1/√(α·R·ΣR_th) ≈ 4.09 A)
    climbing at 10-12° with 46 kg (≈ 4.2-4.5 A per motor): no steady state exists for that
    current. It must be an event with its location, then the supervisor stops the robot."""
    robot = tmp_path / "robot.toml"
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    robot.write_text(
        base.replace(
            "housing_ambient_thermal_resistance_factor = 1.0",
            "housing_ambient_thermal_resistance_factor = 2.5",
        ).replace("mass_kg = 40.0", "mass_kg = 46.0")
    )
    rows = [("A", 500.0, 100.0), ("B", None, 160.0)]
    mission = make_mission(tmp_path, rows, robot="robot.toml", ambient_temperature_c=30.0)
    assert mission.drivetrain().front.thermal.runaway_current_a() == pytest.approx(4.09, abs=0.01)
    result = simulate(mission, "servo")
    runaway = result.events_of("thermal_runaway")
    assert runaway and runaway[0].span == "#A-#B"
    assert "runaway current 4.09 A" in runaway[0].detail
    assert runaway[0].position_m > 100.0  # not at the start, where the slope is gentle
    assert not result.events_of("drive_capacity_shortfall")
    assert np.all(np.isfinite(result.signals["winding_temperature_front_c"]))


def test_climb_beyond_the_drives_ends_before_it_clamped(tmp_path: Path):
    """55 kg up 6° to 16.5° needs more than the amplifiers' 5 A per motor near the top: the robot
    drives up as far as it can and stops, clamped, before the stretch (issue 9: before, it
    stalled at 5 A and cycled through thermal stops)."""
    robot = tmp_path / "robot.toml"
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    robot.write_text(base.replace("mass_kg = 40.0", "mass_kg = 55.0"))
    mission = make_mission(tmp_path, [("A", 500.0, 100.0), ("B", None, 200.0)], robot="robot.toml")
    result = simulate(mission, "servo")
    halt = result.events_of("cannot_proceed")
    assert len(halt) == 1 and halt[0].span == "#A-#B"
    assert "climb of" in halt[0].detail and "the servo amplifiers give at most" in halt[0].detail
    stretch = halt[0].data["stretch_start_m"]
    margin = mission.config.supervisor.stop_margin_m
    assert stretch - margin - 1.0 <= halt[0].position_m <= stretch - margin + 0.1
    assert result.events[-1].kind == "cannot_proceed"  # the run ends there, clamped
    assert result.signals["mode_code"][-1] == 2 and result.signals["speed_m_per_s"][-1] == 0.0
    assert not result.events_of("drive_capacity_shortfall") and not result.events_of("stalled")
    assert not result.events_of("mission_complete")
    assert np.max(result.signals["current_front_a"]) <= 5.0 + 1e-9


def test_battery_reserve_stops_the_robot_before_the_battery_is_empty(tmp_path: Path):
    robot = tmp_path / "robot.toml"
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    robot.write_text(
        base.replace("initial_state_of_charge = 0.8", "initial_state_of_charge = 0.09")
    )
    rows = [("A", 500.0, 100.0), ("B", None, 130.0)]
    mission = make_mission(tmp_path, rows, robot="robot.toml")
    result = simulate(mission, "servo")
    reserve = result.events_of("battery_reserve")
    assert len(reserve) == 1 and result.events[-1].kind == "battery_reserve"
    assert reserve[0].position_m > 10.0  # it got going first: the reserve grows along the span
    assert reserve[0].data["energy_left_j"] <= reserve[0].data["reserve_j"]
    assert not result.events_of("battery_empty") and not result.events_of("mission_complete")
    assert result.signals["state_of_charge"][-1] > mission.robot.battery.min_state_of_charge
    assert result.signals["mode_code"][-1] == 2  # clamped, waiting
    assert result.summary()["completed"] is False


def test_mission_with_only_a_climb_uses_servo_only(tmp_path: Path):
    # a monotonic uphill span (x0 outside the span): never brakes
    mission = make_mission(tmp_path, [("A", 400.0, 100.0), ("B", None, 160.0)])
    result = simulate(mission, "paper")
    assert result.events_of("mission_complete")
    assert np.all(result.signals["mode_code"][1:] != 0)
    assert result.summary()["energy_dissipated_brake_resistor_wh"] == 0.0


def test_user_files_for_robot_and_motor_resolve_relative_to_each_other(tmp_path: Path):
    """A user's own datasheet: the mission names a robot file, the robot names a motor file."""
    from linewalk.core.params import presets

    folder = Path(presets.__file__).parent / "presets"
    hardware = tmp_path / "hardware"
    hardware.mkdir()
    motor = (
        (folder / "motor-re40-148877.toml")
        .read_text()
        .replace('name = "maxon RE 40 148877 (48 V)"', 'name = "my motor"')
    )
    (hardware / "my-motor.toml").write_text(motor)
    robot = (
        (folder / "robot-default.toml")
        .read_text()
        .replace('rear_motor = "re40-148877"', 'rear_motor = "my-motor.toml"')
    )
    (hardware / "my-robot.toml").write_text(robot)
    mission = make_mission(
        tmp_path, [("A", 300.0, 100.0), ("B", None, 95.0)], robot="hardware/my-robot.toml"
    )
    assert mission.rear_motor.name == "my motor"
    assert mission.front_motor.name.startswith("maxon")
    assert simulate(mission, "baseline").events_of("mission_complete")


def test_mission_names_its_estimator(tmp_path: Path):
    from linewalk.core.params.base import ParameterError

    mission = make_mission(tmp_path, [("A", 300.0, 100.0), ("B", None, 95.0)], estimator="observer")
    result = simulate(mission, "paper")
    assert result.metadata["estimator"] == "WindingObserver"
    with pytest.raises(ParameterError, match="did you mean 'observer'"):
        make_mission(tmp_path, [("A", 300.0, 100.0), ("B", None, 95.0)], estimator="observr")


# --------------------------------------------------------------------------- estimator per strategy
def test_each_strategy_runs_with_its_own_estimator_under_auto(reference_mission):
    import dataclasses

    from linewalk.control.assemble import estimator_name
    from linewalk.control.estimation.observer import WindingObserver

    assert estimator_name("paper", "auto") == "paper-mapping"
    assert estimator_name("baseline", "auto") == "paper-mapping"
    assert estimator_name("optimal", "auto") == "observer"
    assert estimator_name("offline-optimum", "auto") == "observer"
    assert estimator_name("paper", "observer") == "observer"  # a named one is used as named
    assert reference_mission.config.estimator == "auto"
    sim = reference_mission.config.simulation.model_copy(update={"max_time_s": 5.0})
    mission = dataclasses.replace(
        reference_mission, config=reference_mission.config.model_copy(update={"simulation": sim})
    )
    for strategy, kind in (("paper", PaperMappingEstimator), ("optimal", WindingObserver)):
        assert simulate(mission, strategy).metadata["estimator"] == kind.__name__
    assert (
        simulate(mission, "optimal", estimator="paper-mapping").metadata["estimator"]
        == "PaperMappingEstimator"
    )


def test_a_run_says_what_it_assumed(reference_runs, tmp_path: Path):
    """The metadata (and so summary.json) names the wire, the weather, the housing model and
    the robot a run used (issue 24 item 4): the reference mission rides its ledger's catenary
    in a constant ambient with the datasheet's housing resistance; a generated mission on the
    default wire model rides the loaded wire."""
    assumed = reference_runs["paper"].metadata["assumed"]
    assert set(assumed) == {"wire_model", "weather", "housing_model", "robot_file", "plant_robot"}
    assert "unloaded" in assumed["wire_model"]
    assert assumed["weather"].startswith("constant ambient 38 °C, still air")
    assert "datasheet's R_th2" in assumed["housing_model"]
    assert assumed["robot_file"].startswith("default (")
    mission = make_mission(tmp_path, [("1", 300.0, 300.0), ("2", None, 290.0)])
    loaded = simulate(mission, "servo").metadata["assumed"]
    assert mission.config.line_model == "loaded" and "loaded" in loaded["wire_model"]
    assert loaded["weather"].startswith("constant ambient 25 °C")
