"""Learn each motor online (issue 22 items 2, 3 and 5): the joint state-and-parameter filter
(:mod:`linewalk.control.estimation.learning`) recovers a motor's R_th1 and R_th2, starts from the
robot file with its tolerance, clamps and falls back on bad input; the plans and the stop rule
hold on the estimate's uncertainty."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from linewalk.control.estimation.learning import PARAMETERS, MotorLearner, MotorLearning
from linewalk.control.optimal import AllocatorParams, build_optimal_controller
from linewalk.control.optimal.search import bound_target_k
from linewalk.control.safety.stop_and_cool import SafetyState, SafetySupervisor
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.mission import Mission, PlantRobot
from linewalk.core.models.thermal import system_matrices, transition
from linewalk.core.params.base import ParameterError, build
from linewalk.core.params.mismatch import scaled_motor
from linewalk.core.params.records import MotorToleranceParams, RobotParams
from linewalk.core.params.safety import SafetyLimits
from linewalk.core.vocabulary import EventKind
from linewalk.running.sim.simulator import simulate

TOLERANCE = (0.1, 0.2)  # the defaults: winding path, housing path


def _synthetic(
    mission: Mission, k1: float, k2: float, kc: float = 1.0, hours: float = 2.0
) -> MotorLearner:
    """A learner on the datasheet front motor fed with a motor whose R_th1, R_th2 and C_s are
    ``k1``, ``k2``, ``kc`` × the datasheet's, through a duty cycle of 20 min at 2 A and 10 min
    at rest, flange samples every second with 0.05 K noise."""
    dt = mission.drivetrain()
    net = dt.front.thermal
    true = dataclasses.replace(
        net,
        winding_housing_resistance_k_per_w=net.winding_housing_resistance_k_per_w * k1,
        housing_ambient_resistance_k_per_w=net.housing_ambient_resistance_k_per_w * k2,
        housing_capacity_j_per_k=net.housing_capacity_j_per_k * kc,
    )
    lag = dt.robot.flange_sensor.time_constant_s
    learner = MotorLearner(dt.front, (25.0, 25.0, 25.0), lag, TOLERANCE)
    tw = ts = tf = 25.0
    h = 0.5
    rng = np.random.default_rng(7)
    for i in range(int(hours * 3600 / h)):
        current = 2.0 if (i * h) % 1800 < 1200 else 0.0
        f11, f12, f21, f22, g1, g2 = transition(
            *system_matrices(true, current * current, 1.0, 25.0), h
        )
        tw, ts = f11 * tw + f12 * ts + g1, f21 * tw + f22 * ts + g2
        tf = ts + (tf - ts) * math.exp(-h / lag)
        learner.predict(h, current, 1.0, 25.0)
        if i % 2 == 0:
            learner.update(2, tf + float(rng.normal(0.0, 0.05)), 0.05**2)
    return learner


def test_recovers_a_known_motor_from_its_flange(reference_mission: Mission) -> None:
    learner = _synthetic(reference_mission, 1.07, 1.15, 0.9)
    r1, r2, cs = learner.file_values
    assert learner.value(0) == pytest.approx(1.07 * r1, rel=0.02)
    assert learner.value(1) == pytest.approx(1.15 * r2, rel=0.01)
    assert learner.value(2) == pytest.approx(0.9 * cs, rel=0.03)
    # and knows it has learned: σ well under the prior's
    assert learner.relative_std(0) < 0.5 * learner.prior_std[0]
    assert learner.relative_std(1) < 0.2 * learner.prior_std[1]
    assert not learner.diverged and not any(learner.at_edge)


def test_the_prior_is_the_robot_file_and_its_tolerance(reference_mission: Mission) -> None:
    dt = reference_mission.drivetrain()
    assert dt.robot.motor_tolerance == MotorToleranceParams()  # missing: the defaults
    learning = MotorLearning(dt)
    learning.start({"front": (25.0, 25.0, 25.0), "rear": (25.0, 25.0, 25.0)})
    front = learning.learners["front"]
    net = dt.front.thermal
    # nothing learned yet: the file's values, σ half the band (the band is the prior's 2σ)
    assert front.value(0) == net.winding_housing_resistance_k_per_w
    assert front.value(1) == net.housing_ambient_resistance_k_per_w
    assert front.relative_std(0) == pytest.approx(0.05)
    assert front.relative_std(1) == pytest.approx(0.10)
    # a robot file's [motor_tolerance] is the band
    data = dt.robot.model_dump()
    data["motor_tolerance"] = {"housing_path": 0.3, "winding_path": 0.04}
    robot = build(RobotParams, data, "robot")
    tight = MotorLearning(dataclasses.replace(dt, robot=robot))
    tight.start({"front": (25.0, 25.0, 25.0), "rear": (25.0, 25.0, 25.0)})
    assert tight.learners["rear"].relative_std(0) == pytest.approx(0.02)
    assert tight.learners["rear"].relative_std(1) == pytest.approx(0.15)
    data["motor_tolerance"] = {"housing_path": 1.5}
    with pytest.raises(ParameterError, match="housing_path"):
        build(RobotParams, data, "robot")


def _measurement(t: float, flange_c: float) -> Measurement:
    return Measurement(t, 0.0, 0.0, 0.0, flange_c, flange_c, t, t, 0.0, 0.0, 48.0, 0.8, 25.0, False)


def test_a_motor_outside_its_band_is_clamped_and_named(reference_mission: Mission) -> None:
    learner = _synthetic(reference_mission, 1.0, 1.3, hours=1.0)  # R_th2 30 % above the file
    _low, high = learner.bounds[1]
    assert learner.value(1) == pytest.approx(learner.file_values[1] * math.exp(high))
    assert learner.value(1) == pytest.approx(1.2 * learner.file_values[1])
    assert learner.at_edge[1]
    assert all(math.isfinite(learner.value(k)) for k in range(len(PARAMETERS)))
    learning = MotorLearning(reference_mission.drivetrain())
    learning.learners = {"front": learner, "rear": _synthetic(reference_mission, 1.0, 1.0, 1.0)}
    learning.observe(_measurement(3600.0, math.nan), 0.01, 0.25, set())
    events = learning.pop_events()
    assert [e.kind for e in events] == [EventKind.MODEL_MISMATCH]
    assert events[0].data == {"motor": "front", "parameter": "R_th2"}
    assert "front motor R_th2" in events[0].detail and "±20%" in events[0].detail
    learning.observe(_measurement(3601.0, math.nan), 0.01, 0.25, set())
    assert learning.pop_events() == []  # once per motor and parameter


def test_time_constants_stay_within_1_s_and_10_h(reference_mission: Mission) -> None:
    dt = reference_mission.drivetrain()
    net = dt.front.thermal
    # a file whose housing time constant is already 9.5 h: R_th2 may not grow past 10 h
    slow = dataclasses.replace(
        net, housing_capacity_j_per_k=9.5 * 3600 / net.housing_ambient_resistance_k_per_w
    )
    learner = MotorLearner(dataclasses.replace(dt.front, thermal=slow), (25.0,) * 3, 0.0, TOLERANCE)
    assert math.exp(learner.bounds[1][1]) == pytest.approx(10.0 / 9.5)
    learner.x[4] = 5.0  # an impossible update
    learner._clamp()
    tau = learner.value(1) * slow.housing_capacity_j_per_k
    assert tau == pytest.approx(36000.0)


def test_nan_input_and_divergence_fall_back_to_the_fixed_model(reference_mission: Mission) -> None:
    dt = reference_mission.drivetrain()
    learner = MotorLearner(dt.front, (25.0,) * 3, 2.0, TOLERANCE)
    assert learner.update(2, math.nan, 0.01) is False  # a missing sample is not used
    assert np.isfinite(learner.x).all()
    learner.predict(0.5, math.nan, 1.0, 25.0)  # a NaN current: the state is no longer finite
    assert learner.diverged
    assert learner.value(0) == dt.front.thermal.winding_housing_resistance_k_per_w
    assert learner.value(1) == dt.front.thermal.housing_ambient_resistance_k_per_w
    assert math.isnan(learner.winding_std_k)
    # innovations far beyond the filter's σ, sample after sample: inconsistent, it stops
    wild = MotorLearner(dt.rear, (25.0,) * 3, 2.0, TOLERANCE)
    rng = np.random.default_rng(1)
    for _ in range(400):
        wild.predict(1.0, 0.0, 0.0, 25.0)
        wild.update(2, 25.0 + 30.0 * float(rng.choice((-1.0, 1.0))), 0.01)
        if wild.diverged:
            break
    assert "inconsistent" in wild.diverged
    learning = MotorLearning(dt)
    learning.learners = {"front": learner, "rear": wild}
    learning.observe(_measurement(10.0, 25.0), 0.01, 0.25, set())
    events = learning.pop_events()
    assert sorted(e.data["motor"] for e in events) == ["front", "rear"]
    assert all(e.kind is EventKind.MODEL_MISMATCH for e in events)
    assert all("robot file's values" in e.detail for e in events)


def test_the_observer_learns_a_mismatched_robot_on_the_reference_mission(
    reference_mission: Mission,
) -> None:
    """The plant's motors 15 % / 8 % off the datasheet in opposite directions: by the end of
    the mission the trace's learned R_th2 is within 5 % and R_th1 within 10 % of the plant's."""
    front = {"R_th1": 1.08, "R_th2": 1.15, "C_s": 1.1}
    rear = {"R_th1": 0.92, "R_th2": 0.85, "C_s": 0.9}
    plant = PlantRobot(
        reference_mission.robot,
        scaled_motor(reference_mission.front_motor, front),
        scaled_motor(reference_mission.rear_motor, rear),
        reference_mission.gearhead,
    )
    mission = dataclasses.replace(reference_mission, plant=plant)
    s = simulate(mission, "paper", ambient_c=25.0, estimator="observer").signals
    net = reference_mission.drivetrain().front.thermal
    r1, r2 = net.winding_housing_resistance_k_per_w, net.housing_ambient_resistance_k_per_w
    for motor, k in (("front", front), ("rear", rear)):
        learned_r1 = s[f"learned_winding_housing_resistance_{motor}_k_per_w"][-1]
        learned_r2 = s[f"learned_housing_ambient_resistance_{motor}_k_per_w"][-1]
        assert learned_r2 == pytest.approx(k["R_th2"] * r2, rel=0.05), motor
        assert learned_r1 == pytest.approx(k["R_th1"] * r1, rel=0.10), motor
        assert s[f"learned_housing_ambient_resistance_std_{motor}_k_per_w"][-1] < 0.05 * r2
        assert np.all(s[f"estimated_winding_temperature_std_{motor}_k"][10:] > 0.0)


def test_the_fixed_observer_learns_nothing(reference_mission: Mission) -> None:
    from linewalk.control.assemble import build_estimator

    fixed = build_estimator("observer-fixed", reference_mission.drivetrain())
    learning = build_estimator("observer", reference_mission.drivetrain())
    assert getattr(fixed, "learning", None) is None
    assert getattr(learning, "learning", None) is not None  # on by default


def test_a_large_sigma_makes_the_plans_more_cautious(reference_mission: Mission) -> None:
    params = AllocatorParams()
    assert bound_target_k(params) == pytest.approx(1.8)
    assert bound_target_k(params, 0.2) == pytest.approx(1.8 - 2.0 * 0.2)
    assert bound_target_k(params, 5.0) == pytest.approx(1.0)  # never below half the bound
    assert bound_target_k(params, math.nan) == pytest.approx(1.0)
    c = build_optimal_controller(reference_mission, reference_mission.drivetrain(), 38.0)
    alloc = c.allocator
    plans = {}
    for std in (0.0, 0.5):
        alloc.state = [60.0, 50.0, 58.0, 49.0]
        alloc.start.difference_std_k = std
        plans[std] = alloc.plan(300.0)
    assert plans[0.0].prediction.max_difference_k == pytest.approx(1.8, abs=0.05)
    assert plans[0.5].prediction.max_difference_k < plans[0.0].prediction.max_difference_k - 0.2
    assert plans[0.5].offset_a < plans[0.0].offset_a  # less front current: the front is hotter
    # the σ reaches the plans through the one estimate record
    m = Measurement(0.0, 300.0, 0.5, 0.0, 50.0, 49.0, 0.0, 0.0, 0.0, 0.0, 48.0, 0.8, 38.0, False)
    alloc.update(
        m, WindingEstimate(60.0, 58.0, 50.0, 49.0, winding_std_front_k=0.3, winding_std_rear_k=0.4)
    )
    assert alloc.start.difference_std_k == pytest.approx(0.5)


def test_the_stop_rule_holds_on_the_upper_confidence_bound() -> None:
    limits = SafetyLimits()
    assert limits.winding_confidence_k == 2.0
    m = Measurement(0.0, 0.0, 0.5, 0.0, 60.0, 60.0, 0.0, 0.0, 1.0, 1.0, 48.0, 0.8, 25.0, False)
    sure = SafetySupervisor(limits, 0.05)
    assert sure.update(m, WindingEstimate(146.0, 100.0, 60.0, 60.0)) is SafetyState.RUN
    unsure = SafetySupervisor(limits, 0.05)
    est = WindingEstimate(146.0, 100.0, 60.0, 60.0, winding_std_front_k=2.5)
    assert unsure.update(m, est) is SafetyState.STOPPING  # 146 + 2·2.5 ≥ 150
    with pytest.raises(ParameterError, match="winding_confidence_k"):
        build(SafetyLimits, {"winding_confidence_k": -1.0}, "safety")
