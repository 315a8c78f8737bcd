"""The look-ahead braking allocator (strategy ``optimal``): limits kept, the 2 K bound held on
the reference mission, the binding-constraint signal, its predictor against the true plant,
infeasibility reported as such, and its compute time."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import make_mission

from linewalk.control.braking import BrakingModel
from linewalk.control.optimal import AllocatorParams, OptimalController, build_optimal_controller
from linewalk.core.interface import BINDINGS, WindingEstimate
from linewalk.core.mission import Mission
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.running.plant.simulated import SimulatedPlant
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

#: the vocabulary every controller shares with the telemetry schema
KNOWN_BINDINGS = set(BINDINGS)


def run_optimal(
    mission: Mission,
    bound_k: float,
    ambient_c: float | None = None,
) -> tuple[SimulationResult, OptimalController]:
    ambient = mission.config.ambient_temperature_c if ambient_c is None else ambient_c
    controller = build_optimal_controller(mission, mission.drivetrain(), ambient, bound_k=bound_k)
    return simulate(mission, "optimal", ambient_c=ambient, controller=controller), controller


@pytest.fixture(scope="module")
def reference_optimal(reference_mission) -> tuple[SimulationResult, OptimalController]:
    return run_optimal(reference_mission, 2.0)


@pytest.mark.slow
def test_every_limit_kept_on_the_reference_mission(reference_optimal, reference_mission):
    result, _ = reference_optimal
    for kind in (
        "winding_limit_exceeded",
        "encoder_limit_exceeded",
        "thermal_runaway",
        "overspeed",
        "braking_capacity_shortfall",
        "stalled",
        "timeout",
    ):
        assert not result.events_of(kind), kind
    assert result.events_of("mission_complete")
    s = result.signals
    dt = reference_mission.drivetrain()
    model = BrakingModel(dt, reference_mission.config.ambient_temperature_c)
    brake = s["mode_code"] == 0
    # derated rated currents of both channels (RMS, what heats the winding)
    assert np.all(s["current_rms_front_a"][brake] <= model.rated_front_a * 1.001)
    assert np.all(s["current_rms_rear_a"][brake] <= model.rated_rear_a * 1.001)
    # the front current never exceeds what the back-EMF can drive through the converter
    for i in np.flatnonzero(brake)[::50]:
        hard, _ = model.front_limits_a(
            s["speed_m_per_s"][i - 1], s["winding_temperature_front_c"][i - 1]
        )
        assert s["current_front_a"][i] <= hard * 1.02 + 1e-9
    # adhesion: each braking wheel force within μ·N
    robot = dt.robot
    mu = AllocatorParams().adhesion(robot)
    g = dt.gearhead
    fps = g.ratio / (g.back_driving_efficiency * robot.wheel_radius_m)
    weight = robot.mass_kg * GRAVITY_M_PER_S2 * np.cos(np.radians(s["slope_angle_deg"]))
    f1 = (
        dt.front.torque_constant_n_m_per_a * s["current_front_a"] + dt.front.friction_torque_n_m
    ) * fps
    f2 = (
        dt.rear.torque_constant_n_m_per_a * s["current_rear_a"] + dt.rear.friction_torque_n_m
    ) * fps
    assert np.all((f1 <= mu * 0.5 * weight * 0.9)[brake])  # far inside on this section
    assert np.all((f2 <= mu * 0.5 * weight * 1.1)[brake])
    # winding and housing temperatures far from their limits
    assert s["winding_temperature_front_c"].max() < dt.front.max_winding_temperature_c
    assert s["housing_temperature_rear_c"].max() < robot.encoder_max_temperature_c


@pytest.mark.slow
def test_bound_held_at_2_k_on_the_reference_mission(reference_optimal, reference_runs):
    result, _ = reference_optimal
    diff = np.abs(result.signals["winding_temperature_difference_k"])
    assert diff.max() <= 2.0
    # what the bound is worth: the baseline drifts far beyond it on the same section
    baseline = np.abs(reference_runs["baseline"].signals["winding_temperature_difference_k"])
    assert baseline.max() > 8.0
    # and it costs energy: less than the baseline's (front at max power throughout)
    assert result.audit.recovered_j < reference_runs["baseline"].audit.recovered_j


def test_binding_constraint_signal_present(reference_optimal):
    result, _ = reference_optimal
    binding = [str(b) for b in result.signals["binding"]]
    seen = set(binding)
    assert "temperature_difference" in seen  # the bound shapes the command somewhere
    for name in seen:
        assert name in KNOWN_BINDINGS, name
    brake = result.signals["mode_code"] == 0
    shaped = np.array([b != "" for b in binding])
    assert 0.05 < np.mean(shaped[brake]) < 0.95


def test_plans_start_from_the_estimators_state(reference_optimal):
    """The allocator keeps no thermal model of its own: after the mission its plan state is the
    last estimate the controller was given (the observer's, recorded beside the truth)."""
    result, controller = reference_optimal
    s = result.signals
    tw1, _, tw2, _ = controller.allocator.state
    # the record's last estimate is the one the estimator made after the last command; the
    # controller saw the one before it
    assert tw1 == pytest.approx(s["estimated_winding_temperature_front_c"][-2], abs=1e-9)
    assert tw2 == pytest.approx(s["estimated_winding_temperature_rear_c"][-2], abs=1e-9)
    assert tw1 != pytest.approx(s["winding_temperature_front_c"][-2], abs=1e-6)  # not the truth


def test_plan_state_takes_each_estimate_and_keeps_the_last_finite_one(reference_mission):
    c = build_optimal_controller(reference_mission, reference_mission.drivetrain(), 38.0)
    m = SimulatedPlant(
        reference_mission.drivetrain(), reference_mission.line, 38.0, 0.0, 38.0, 0
    ).measure(0.0)
    c.step(0.0, m, WindingEstimate(61.0, 63.0, 52.0, 54.0))
    assert c.allocator.state == [61.0, 52.0, 63.0, 54.0]
    c.step(0.5, m, WindingEstimate(math.nan, 63.0, 52.0, 54.0))
    assert c.allocator.state == [61.0, 52.0, 63.0, 54.0]
    c.step(1.0, m, WindingEstimate(70.0, 71.0, 60.0, 62.0))
    assert c.allocator.state == [70.0, 60.0, 71.0, 62.0]


def test_prediction_is_monotone_in_the_front_offset(reference_mission):
    """The search relies on ΔT being non-decreasing in δ along the whole horizon."""
    c = build_optimal_controller(reference_mission, reference_mission.drivetrain(), 38.0)
    alloc = c.allocator
    alloc.state = [45.0, 42.0, 52.0, 46.0]
    k = alloc.route.index_at(540.0)  # top of the steep span #115-#116
    preds = [alloc.predict(k, d) for d in np.linspace(-3.0, 3.0, 13)]
    mins = [p.min_difference_k for p in preds]
    maxs = [p.max_difference_k for p in preds]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(mins))
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(maxs))


def test_chopper_tables_follow_the_rear_winding_temperature(reference_mission):
    """The predictor's rear RMS for a mean current comes from the chopper waveform at the rear
    winding's temperature (τ = L/(R(T_w2) + R_z)), not at one nominal temperature."""
    from linewalk.control.optimal import CHOPPER_TABLE_STEP_K, OptimalAllocator
    from linewalk.core.models.channels import chopper_waveform
    from linewalk.core.params.safety import SafetyLimits

    dt = reference_mission.drivetrain()
    alloc = OptimalAllocator(
        dt, reference_mission.line, 25.0, AllocatorParams(), BrakingModel(dt, 25.0), SafetyLimits()
    )
    chop = dt.robot.brake_chopper
    period = 1.0 / chop.pwm_frequency_hz
    ratios = {}
    for winding_c in (25.0, 60.0, 100.0):
        tab = alloc._chopper(winding_c + 0.4 * CHOPPER_TABLE_STEP_K)  # nearest table: winding_c
        tau = dt.rear.inductance_h / (dt.rear.resistance_ohm(winding_c) + chop.resistance_ohm)
        for duty in (0.3, 0.6, 0.85):
            w = chopper_waveform(duty, tau, period)
            j = w.mean_per_peak / tab.mean_step
            i = int(j)
            rms_sq = tab.rms_sq_of_mean[i] + (j - i) * (
                tab.rms_sq_of_mean[i + 1] - tab.rms_sq_of_mean[i]
            )
            assert rms_sq == pytest.approx(w.rms_sq_per_peak_sq, rel=5e-3)
        w = chopper_waveform(0.6, tau, period)
        ratios[winding_c] = w.rms_sq_per_peak_sq / w.mean_per_peak**2  # heat per mean²
    # the heat a mean current makes changes with temperature by several times the tables' error
    assert abs(ratios[100.0] / ratios[25.0] - 1.0) > 0.015


def test_impossible_bound_is_reported_not_hidden(tmp_path):
    """A steep span with a bound of 0.3 K: the rear cannot be kept within it at the top of the
    descent; the allocator says so with a bound_infeasible:<reason> signal."""
    mission = make_mission(
        tmp_path, [("A", 400.0, 300.0), ("B", None, 250.0)], ambient_temperature_c=25.0
    )
    result, _ = run_optimal(mission, 0.3)
    binding = [str(b) for b in result.signals["binding"]]
    infeasible = [b for b in binding if b.startswith("bound_infeasible:")]
    assert infeasible
    assert {b.split(":", 1)[1] for b in infeasible} <= {
        "front_saturated",
        "rear_saturated",
        "servo_split_limited",
    }
    diff = np.abs(result.signals["winding_temperature_difference_k"])
    # the supervisor's escalations (powered braking, braking above the rating on the steep top)
    # override the allocator there and say so in the binding instead
    flagged = np.array(
        [
            b.startswith("bound_infeasible:") or b in ("powered_braking", "above_rating")
            for b in binding
        ]
    )
    # wherever the true difference is beyond the bound, a flag was raised within the last minute
    beyond = np.flatnonzero(diff > 0.3)
    window = int(60.0 / result.metadata["step_s"])
    for i in beyond[::25]:
        assert flagged[max(i - window, 0) : i + 1].any(), result.signals["time_s"][i]


def test_compute_time_recorded_for_every_control_step(reference_optimal):
    """The benchmark's compute figure (benchmarks/control_suite.py reports the median per
    step; no timing is asserted here): one finite wall time per controller step."""
    result, controller = reference_optimal
    times = np.asarray(controller.compute_times_s)
    assert times.size == result.signals["time_s"].size - 1
    assert np.all(np.isfinite(times)) and np.all(times >= 0.0)


def test_route_segments_end_at_every_tower(reference_mission):
    """A tower, where the wire's slope jumps, is always a segment edge (a segment across it
    would brake for one slope on both sides)."""
    c = build_optimal_controller(reference_mission, reference_mission.drivetrain(), 25.0)
    route = c.allocator.route
    edges = np.concatenate((route.start_m, [route.start_m[-1] + route.length_m[-1]]))
    for tower in reference_mission.line.tower_arc_positions_m:
        assert np.min(np.abs(edges - tower)) < 1e-6, tower
    assert route.length_m.max() <= c.params.segment_m + 1e-9
    # next_tower points at the first segment of the next span
    towers = np.asarray(reference_mission.line.tower_arc_positions_m)
    for k in range(0, len(route.start_m), 7):
        j = int(route.next_tower[k])
        if j < len(route.start_m):
            assert np.min(np.abs(towers - route.start_m[j])) < 1e-6
            assert route.start_m[j] > route.start_m[k]


@pytest.mark.slow
def test_descent_speed_choice_buys_capacity_and_time(tmp_path):
    """A steep span (60 m drop over 400 m, 12.6° at the top): at the 0.3 m/s inspection speed
    the two channels have little spare capacity there. With a configured maximum of 0.5 m/s the allocator descends
    faster there, never beyond the maximum; the mission takes less time and the bound holds."""
    mission = make_mission(
        tmp_path,
        [("A", 400.0, 400.0), ("B", 300.0, 340.0), ("C", None, 360.0)],
        ambient_temperature_c=25.0,
    )
    base = AllocatorParams()
    fast = AllocatorParams(max_descent_speed_m_per_s=0.5)
    runs = {}
    for name, params in (("fixed", base), ("fast", fast)):
        c = build_optimal_controller(mission, mission.drivetrain(), 25.0, params=params)
        runs[name] = (simulate(mission, "optimal", ambient_c=25.0, controller=c), c)
    robot = mission.drivetrain().robot
    route_fixed = runs["fixed"][1].allocator.route
    route_fast = runs["fast"][1].allocator.route
    b = route_fast.braking
    assert np.all(route_fast.speed_m_per_s[b] <= 0.5 + 1e-9)
    assert np.all(route_fast.speed_m_per_s[b] >= robot.descent_speed_m_per_s - 1e-9)
    faster = b & (route_fast.speed_m_per_s > robot.descent_speed_m_per_s + 1e-6)
    assert faster.any()  # the steep top of the span
    assert (b & ~faster).any()  # and not everywhere
    # elsewhere both routes keep the inspection speed
    same = route_fixed.braking & ~faster
    assert route_fixed.speed_m_per_s[same] == pytest.approx(robot.descent_speed_m_per_s)
    fixed_run, fast_run = runs["fixed"][0], runs["fast"][0]
    s = fast_run.signals
    assert s["speed_m_per_s"].max() <= 0.5 * 1.05
    assert s["speed_m_per_s"][s["mode_code"] == 0].max() > robot.descent_speed_m_per_s + 0.05
    assert fast_run.summary()["mission_time_s"] < fixed_run.summary()["mission_time_s"]
    assert not fast_run.events_of("overspeed")
    assert np.abs(s["winding_temperature_difference_k"]).max() <= 2.0


def test_descent_speed_is_reached_at_the_tower_not_after_it():
    """Where a faster segment follows (the steep top after a gentle foot), the speed command
    ramps up before it so the robot arrives at that speed; never faster than the ramp allows,
    and unchanged far from such a step."""
    from dataclasses import replace as dc_replace
    from pathlib import Path

    from linewalk.control.optimal import DESCENT_SPEED_RAMP_M_PER_S2, route_speed_at
    from linewalk.core.interface import Measurement
    from linewalk.core.mission import mission_from_dict
    from linewalk.core.params import presets

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "missions" / "long-descent.toml"
    data = presets.read_toml(path)
    data["robot"] = "robot-heavy.toml"
    mission = mission_from_dict(data, path.parent, str(path))
    route = build_optimal_controller(mission, mission.drivetrain(), 0.0).allocator.route
    v, b = route.speed_m_per_s, route.braking
    steps = [j for j in range(1, len(v)) if b[j] and b[j - 1] and v[j] > v[j - 1] + 0.05]
    assert steps, "the heavy robot's long descent has faster tops after slower feet"
    j = steps[0]
    reference = mission.drivetrain().robot.descent_speed_m_per_s
    period, lead = 0.5, 2.0
    m = Measurement(
        time_s=0.0,
        position_m=0.0,
        speed_m_per_s=float(v[j - 1]),
        slope_angle_rad=-0.15,
        flange_temperature_front_c=20.0,
        flange_temperature_rear_c=20.0,
        flange_sample_time_front_s=0.0,
        flange_sample_time_rear_s=0.0,
        armature_current_front_a=1.0,
        armature_current_rear_a=1.0,
        battery_voltage_v=48.0,
        state_of_charge=0.8,
        ambient_temperature_c=0.0,
        clamped=False,
    )
    a = DESCENT_SPEED_RAMP_M_PER_S2

    def command(distance_before_m: float) -> float:
        at = float(route.start_m[j]) - float(v[j - 1]) * lead - distance_before_m
        return route_speed_at(route, dc_replace(m, position_m=at), lead, reference, 0.5, period)

    ramp_m = float(v[j - 1]) * (float(v[j]) - float(v[j - 1])) / a  # where the ramp must start
    assert command(0.5 * ramp_m) == pytest.approx(float(v[j - 1]) + a * period)  # ramping up
    assert command(2.0 * ramp_m) == pytest.approx(float(v[j - 1]))  # too early: the foot's own


@pytest.mark.slow
def test_two_offsets_across_a_tower_on_the_long_descent():
    """The heavy robot's long descent (benchmark mission, 0 °C, 0.5 m/s allowed): one offset
    cannot hold the bound across a tower (gentle foot, steep top of the next span), so the
    single-offset plan balances two violations and pre-heats the front at every foot. Two
    offsets, before and after the tower, hold the bound, for more energy."""
    from pathlib import Path

    from linewalk.core.mission import mission_from_dict
    from linewalk.core.params import presets

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "missions" / "long-descent.toml"
    data = presets.read_toml(path)
    data["robot"] = "robot-heavy.toml"
    mission = mission_from_dict(data, path.parent, str(path))
    runs = {}
    for split in (False, True):
        params = mission.config.optimal.model_copy(update={"split_at_towers": split})
        c = build_optimal_controller(mission, mission.drivetrain(), 0.0, params=params)
        runs[split] = simulate(mission, "optimal", ambient_c=0.0, controller=c).summary()
    # two offsets hold the bound (one, with the default 0.2 K margin, reaches ≈ 2.1 K) and
    # recover more energy
    assert runs[True]["max_abs_winding_temperature_difference_k"] <= 2.0
    assert runs[True]["energy_to_battery_wh"] > 1.02 * runs[False]["energy_to_battery_wh"]
