"""Every example runs (plots off) and says what it claims to say."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_every_example_is_covered():
    assert {p.name for p in EXAMPLES.glob("*.py")} == {"quickstart.py"}
    assert {p.name for p in EXAMPLES.glob("*.toml")} == {
        "reference-114-119.toml",
        "reference-hot-day.toml",
        "steep-spur.toml",
    }


def test_quickstart_answers_the_planners_questions(capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["quickstart.py", "--ambient-c", "57"])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(EXAMPLES / "quickstart.py"), run_name="__main__")
    assert done.value.code == 0
    out = capsys.readouterr().out
    for strategy in ("servo", "baseline", "paper"):
        assert out.count(f"\n{strategy} ") + out.startswith(strategy) == 1
    assert "thermal_stop at" in out and "#118-#119" in out  # where it must pause at 57 °C


def test_steep_spur_shows_what_the_robot_does_when_physics_says_no(tmp_path):
    """The steep spur's comments promise: the check says not feasible (exit 4); the run brakes
    with the servo amplifiers on the 14° and 19° descents, lifts the rating at their feet,
    stops to cool on the climb and halts, clamped, before the climb beyond the drives."""
    import json

    from linewalk.cli import main

    assert (
        main(["check", str(EXAMPLES / "steep-spur.toml"), "--out", str(tmp_path), "--no-plots"])
        == 4
    )
    data = json.loads((tmp_path / "check.json").read_text())
    kinds = [(s["kind"], s["span"]) for s in data["stretches"] if s["reached"]]
    assert ("powered_braking", "#S2-#S3") in kinds and ("powered_braking", "#S3-#S4") in kinds
    assert ("above_rating", "#S2-#S3") in kinds
    assert ("thermal_stop", "#S4-#S5") in kinds
    assert kinds[-1] == ("cannot_proceed", "#S5-#S6")
    assert data["prediction"]["end"] == "cannot_proceed"
    assert data["prediction"]["peak_winding_temperature_front_c"] < 155.0


def test_reference_hot_day_runs_in_the_forecasts_weather(tmp_path):
    """The hot-day example: the run starts at 14:00 in the Seville forecast (38.8 °C) with the
    clear sky's sun; the sun heats the flanges above the reference run's at 38 °C."""
    from linewalk.mission import load_mission
    from linewalk.sim.simulator import simulate

    mission = load_mission(EXAMPLES / "reference-hot-day.toml")
    assert mission.config.ambient_temperature_c == 38.8
    run = simulate(mission)
    assert run.events_of("mission_complete") and not run.events_of("thermal_stop")
    assert run.metadata["weather"].endswith("seville-july-forecast.csv")
    assert run.metadata["model_ambient_c"] > 40.0  # the sun on the controllers' design point
