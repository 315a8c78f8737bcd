"""A run whose plant is not the robot the controller believes (issue 22 item 1): the plant is
built from the ``[plant]`` robot, the estimator and controllers from the mission's."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from linewalk.core.mission import Mission, PlantRobot
from linewalk.core.params.mismatch import scaled_motor
from linewalk.running.batch.pack import kernel_reason
from linewalk.running.sim.simulator import simulate
from tests.conftest import make_mission

ROWS = [("1", 300.0, 100.0), ("2", 250.0, 40.0), ("3", None, 60.0)]
HOT = {"R_th1": 1.2, "R_th2": 1.2, "C_w": 1.1, "C_s": 1.1}


def _mission(tmp_path: Path) -> Mission:
    return make_mission(tmp_path, ROWS, strategy="paper", simulation={"step_s": 1.0})


def _with(mission: Mission, front_factors: dict[str, float], own: bool = False) -> Mission:
    """The mission with its plant's (or, ``own``, the controller's) front motor scaled."""
    front = scaled_motor(mission.front_motor, front_factors)
    if own:
        return dataclasses.replace(mission, front_motor=front)
    plant = PlantRobot(mission.robot, front, mission.rear_motor, mission.gearhead)
    return dataclasses.replace(mission, plant=plant)


def test_a_plant_that_is_the_robot_changes_nothing(tmp_path: Path) -> None:
    mission = _mission(tmp_path)
    same = _with(mission, {})
    a, b = simulate(mission), simulate(same)
    for name, values in a.signals.items():
        np.testing.assert_array_equal(values, b.signals[name], err_msg=name)
    assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]


def test_the_plant_runs_its_robot_and_the_controller_the_mission_s(tmp_path: Path) -> None:
    mission = _mission(tmp_path)
    datasheet = simulate(mission, estimator="observer")
    mismatched = simulate(_with(mission, HOT), estimator="observer")
    # the same plant, the controller knowing its true motors
    believed = simulate(_with(_with(mission, HOT), HOT, own=True), estimator="observer")
    truth = "winding_temperature_front_c"
    estimate = "estimated_winding_temperature_front_c"
    # the plant's front winding runs hotter (R_th1, R_th2 × 1.2)
    assert mismatched.signals[truth].max() > datasheet.signals[truth].max() + 1.0
    # the controller still estimates on the datasheet: its error is larger than the run that knows
    err = {
        name: float(np.abs(r.signals[estimate] - r.signals[truth]).max())
        for name, r in (("mismatched", mismatched), ("believed", believed))
    }
    assert err["mismatched"] > err["believed"] + 1.0, err
    assert mismatched.metadata["robot"] == mission.robot.name
    assert "R_th2×1.2" in str(mismatched.metadata["plant_robot"])
    assert datasheet.metadata["plant_robot"] == datasheet.metadata["robot"] == mission.robot.name


def test_the_batch_kernel_hands_a_plant_robot_to_the_reference_simulator(tmp_path: Path) -> None:
    mission = _mission(tmp_path)
    assert kernel_reason(mission, "paper") == ""
    assert "[plant]" in kernel_reason(_with(mission, HOT), "paper")
