"""The paper's field numbers (issue 13, item 4): how they are read, and the fitted example.

The readings' pieces are tested on hand-computed values; the example
``examples/paper-field-114-119.toml`` is tested as what it is: values FITTED to the paper's
four numbers (``benchmarks/paper_field.py``), so its test is a regression guard on a fitted
example, not a validation of the model against a measurement.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from linewalk.core.mission import load_mission
from linewalk.core.vocabulary import EventKind
from linewalk.running.calibrate import paper_field as pf
from linewalk.running.calibrate import paper_field_fit as pff

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
EXAMPLE = EXAMPLES / "paper-field-114-119.toml"
REFERENCE = EXAMPLES / "reference-114-119.toml"
TOLERANCE_K = 0.5  # the issue's ±0.5 °C


def test_running_mean_is_trailing_and_hand_computed():
    t = np.arange(6) * 0.5
    x = np.array([0.0, 0.0, 3.0, 3.0, 3.0, 9.0])
    # 1 s window at 0.5 s steps: the mean of this sample and the one before (edge held)
    got = pf._running_mean(x, t, 1.0)
    assert got == pytest.approx([0.0, 0.0, 1.5, 3.0, 3.0, 6.0], abs=1e-12)


def test_ledger_elevation_is_read_and_replaced_by_tower_id():
    text = (EXAMPLES / "reference-114-119-towers.csv").read_text(encoding="utf-8")
    assert pff.elevation_of(text, "117") == 130.0
    moved = pff.set_elevation(text, "117", 121.25)
    assert pff.elevation_of(moved, "117") == 121.25
    assert pff.elevation_of(moved, "116") == 160.0  # only that row
    with pytest.raises(KeyError, match="'120'"):
        pff.elevation_of(text, "120")


def test_field_values_invert_field_mission_and_name_unknown_keys():
    base = load_mission(REFERENCE)
    text = (EXAMPLES / "reference-114-119-towers.csv").read_text(encoding="utf-8")
    assert pff.field_values(base, text) == {p.name: p.reference for p in pff.FIELD_PARAMETERS}
    values = {
        "ambient_temperature_c": 31.0,
        "housing_ambient_thermal_resistance_factor": 2.0,
        "thermal_time_constant_motor_s": 1000.0,
        "centre_of_mass_below_wire_m": 0.03,
        "regen_conduction_resistance_ohm": 1.5,
        "descent_speed_m_per_s": 0.4,
        "brake_resistance_ohm": 0.4,
        "tower_117_elevation_m": 120.0,
        "tower_118_elevation_m": 140.0,
    }
    moved = pff.field_mission(base, text, values)
    moved_text = pff.set_elevation(pff.set_elevation(text, "117", 120.0), "118", 140.0)
    assert pff.field_values(moved, moved_text) == pytest.approx(values)
    assert moved.line.spans[2].end_elevation_m == 120.0 == moved.line.spans[3].start_elevation_m
    assert moved.line.spans[3].end_elevation_m == 140.0
    assert moved.robot.brake_chopper.resistance_ohm == 0.4  # and the rest of the robot kept
    assert moved.robot.mass_kg == base.robot.mass_kg
    with pytest.raises(KeyError, match="ambient_c"):
        pff.field_mission(base, text, {"ambient_c": 30.0})


def test_every_reference_value_is_inside_its_plausible_range():
    for p in pff.FIELD_PARAMETERS:
        assert p.low <= p.reference <= p.high, p.name
    assert [n.value_c for n in pf.PUBLISHED] == [80.0, 1.2, 8.8, 6.0]


@pytest.fixture(scope="module")
def example_runs():
    return pf.run_pair(load_mission(EXAMPLE))


@pytest.mark.slow
def test_the_fitted_example_stays_within_half_a_kelvin_of_the_paper(example_runs):
    """Regression guard on a FITTED example: its estimated values were fitted to these four
    numbers (benchmarks/paper_field.py --fit), so agreement here is by construction; the test
    keeps a change elsewhere from silently moving the example off the paper."""
    readings = pf.field_readings(example_runs["servo"], example_runs["paper"])
    for key, deviation in pf.deviations_c(readings).items():
        assert abs(deviation) <= TOLERANCE_K, (key, readings[key])


def test_the_fitted_example_does_what_the_paper_says(example_runs):
    """Beyond the four numbers: servo drive stops on the flange at 80 °C and resumes; the rear
    runs hotter than the front in the descents; the example keeps datasheet motors apart from
    the fitted τ_s and marks every fitted value as fitted."""
    servo, paper = example_runs["servo"], example_runs["paper"]
    stops = servo.events_of(EventKind.THERMAL_STOP)
    assert stops and servo.events_of(EventKind.THERMAL_RESUME)
    assert servo.events_of(EventKind.MISSION_COMPLETE)
    difference = pf.estimated_difference_k(paper)
    span = np.asarray(paper.signals["span_index"])
    assert difference[span == 2].min() < -pf.PUBLISHED[2].value_c + TOLERANCE_K  # rear hotter
    mission = load_mission(EXAMPLE)
    for motor in (mission.front_motor, mission.rear_motor):
        assert motor.thermal_resistance_housing_ambient_k_per_w == 4.65  # datasheet kept
        assert "thermal_time_constant_motor_s" in motor.estimates
        assert "FITTED" in motor.source
    assert "FITTED" in mission.robot.source


def test_the_fit_recovers_a_known_point_of_a_linear_stand_in(monkeypatch):
    """The fit's machinery (bounds, scaling, prior rows, budget, best point) on a stand-in
    whose readings are linear in two values with a known solution (solved here by numpy's
    lstsq as the independent answer): the simulator is replaced, the mission building is not."""
    truth = {"housing_ambient_thermal_resistance_factor": 2.2, "centre_of_mass_below_wire_m": 0.03}
    keys = [n.key for n in pf.PUBLISHED]
    paper = np.array([n.value_c for n in pf.PUBLISHED])
    a = np.array([[4.0, 100.0], [0.5, 40.0], [3.0, -20.0], [1.5, 10.0]])  # K per unit

    def stand_in(mission, step_s=None):
        x = np.array(
            [
                mission.robot.housing_ambient_thermal_resistance_factor,
                mission.robot.centre_of_mass_below_wire_m,
            ]
        )
        values = paper + a @ (x - np.array(list(truth.values())))
        return {"servo": values, "paper": values}

    monkeypatch.setattr(pff, "run_pair", stand_in)
    monkeypatch.setattr(pff, "field_readings", lambda s, p: dict(zip(keys, s, strict=True)))
    base = load_mission(REFERENCE)
    text = (EXAMPLES / "reference-114-119-towers.csv").read_text(encoding="utf-8")
    fit = pff.fit_field(base, text, list(truth), max_evaluations=60, target_k=1e-4)
    x0 = np.array([1.0, 0.015])
    solved, *_ = np.linalg.lstsq(a, a @ (np.array(list(truth.values())) - x0), rcond=None)
    assert x0 + solved == pytest.approx(list(truth.values()), rel=1e-9)  # the stand-in's answer
    assert fit.values["housing_ambient_thermal_resistance_factor"] == pytest.approx(2.2, abs=2e-3)
    assert fit.values["centre_of_mass_below_wire_m"] == pytest.approx(0.03, abs=1e-4)
    assert fit.worst_deviation_k <= 0.01 and fit.evaluations <= 60
    budget = pff.fit_field(base, text, list(truth), max_evaluations=3, target_k=1e-9)
    assert budget.evaluations == 3 and not budget.success
    assert budget.message == "evaluation budget spent"
