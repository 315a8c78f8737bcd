"""Every example runs (plots off) and says what it claims to say."""

from __future__ import annotations

import importlib.util
import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_every_example_is_covered():
    assert {p.name for p in EXAMPLES.glob("*.py")} == {"quickstart.py", "api_tour.py"}
    # a robot and a motor file are parts of the mission that names them, not examples
    parts = {p.name for p in EXAMPLES.glob("*.toml") if p.stem.endswith(("-robot", "-motor"))}
    assert parts == {"paper-field-114-119-robot.toml", "paper-field-114-119-motor.toml"}
    assert {p.name for p in EXAMPLES.glob("*.toml")} - parts == {
        "network-sweep.toml",
        "paper-field-114-119.toml",
        "paper-field-hot-day.toml",
        "reference-114-119.toml",
        "reference-hot-day.toml",
        "steep-spur.toml",
    }


@pytest.mark.slow
def test_quickstart_answers_the_planners_questions(capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["quickstart.py", "--ambient-c", "57"])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(EXAMPLES / "quickstart.py"), run_name="__main__")
    assert done.value.code == 0
    out = capsys.readouterr().out
    for strategy in ("servo", "baseline", "paper"):
        assert out.count(f"\n{strategy} ") + out.startswith(strategy) == 1
    assert "thermal_stop at" in out and "#118-#119" in out  # where it must pause at 57 °C


@pytest.mark.slow
def test_api_tour_reads_the_trace_and_the_comparison_as_tables(capsys, monkeypatch):
    """The tour's promises: the check's stretches, the time in each drive mode by name and
    span, the two strategies in one table, and (with CasADi) the plan's figures."""
    monkeypatch.setattr(sys, "argv", ["api_tour.py", "--ambient-c", "38"])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(EXAMPLES / "api_tour.py"), run_name="__main__")
    assert done.value.code == 0
    out = capsys.readouterr().out
    # 38 °C: the windings' bound at the top of #115-#116 stays below the temperature from
    # which it needs powered braking (issue 24 item 2): the rating is lifted there, no more
    assert "verdict: feasible\n" in out
    assert "kinds: ['above_rating']" in out
    assert "\n  brake " in out and "\n  servo " in out  # the codes by their names
    assert "mode_code   brake  servo" in out  # minutes per span and mode
    assert "\nbaseline " in out and "\npaper " in out
    assert "energy_to_battery_wh" in out and "max_abs_winding_temperature_difference_k" in out
    if importlib.util.find_spec("casadi") is not None:
        assert "plan: optimal" in out and "offline optimum" in out


def test_steep_spur_shows_what_the_robot_does_when_physics_says_no(tmp_path):
    """The steep spur's comments promise: the check says not feasible (exit 4); the run brakes
    with the servo amplifiers on the 14° and 19° descents, lifts the rating at their feet,
    stops to cool on the climb and halts, clamped, before the climb beyond the drives."""
    import json

    from linewalk.edge.cli.main import main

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


@pytest.mark.slow
def test_reference_hot_day_runs_in_the_forecasts_weather(tmp_path):
    """The hot-day example: the run starts at 14:00 in the Seville forecast (38.8 °C) with the
    clear sky's sun; the sun heats the flanges above the reference run's at 38 °C."""
    from linewalk.core.mission import load_mission
    from linewalk.running.sim.simulator import simulate

    mission = load_mission(EXAMPLES / "reference-hot-day.toml")
    assert mission.config.ambient_temperature_c == 38.8
    run = simulate(mission)
    assert run.events_of("mission_complete") and not run.events_of("thermal_stop")
    assert run.metadata["weather"].endswith("seville-july-forecast.csv")
    assert run.metadata["model_ambient_c"] > 40.0  # the sun on the controllers' design point


def test_paper_field_example_runs_and_stops_at_the_papers_80_c(tmp_path):
    """The field example's comments promise: in servo drive the flange reaches the 80 °C stop
    (the four numbers themselves: tests/running/test_paper_field.py, benchmarks/paper_field.py)."""
    import json

    from linewalk.edge.cli.main import main

    out = tmp_path / "servo"
    argv = ["simulate", str(EXAMPLES / "paper-field-114-119.toml"), "--strategy", "servo"]
    assert main([*argv, "--out", str(out), "--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))["summary"]
    assert summary["completed"] is True and summary["thermal_stop_count"] >= 1


@pytest.mark.slow
def test_network_sweep_is_the_utilitys_question_and_runs(tmp_path):
    """The network sweep's comments promise a 100-span line in ten sections × 12 months × 3
    designs × 2 strategies; CI runs its first two scenarios on two workers (the whole sweep's
    time is in the README) and draws the report of them."""
    pytest.importorskip("distributed")
    from linewalk.core.line.ledger import parse_ledger
    from linewalk.core.params.sweep import load_sweep
    from linewalk.running.sweep.scenarios import expand
    from linewalk.running.sweep.store import SweepStore

    path = EXAMPLES / "network-sweep.toml"
    config = load_sweep(path)
    specs = expand(config, EXAMPLES)
    assert len(specs) == 10 * 12 * 3 * 2 == len({s.scenario_id for s in specs})
    assert config.ambient_labels[6] == "Jul"
    assert {s.design for s in specs} == {"light", "standard", "heavy"}
    assert {s.strategy for s in specs} == {"paper", "baseline"}
    sections = {s.section: parse_ledger(s.ledger_csv) for s in specs}
    assert sorted(sections) == list(range(10))
    assert sum(len(line.spans) for line in sections.values()) == 100
    from linewalk.edge.cli.main import main

    out = tmp_path / "network"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "2", "--limit", "2"]
    assert main([*argv, "--no-progress"]) == 0
    scenarios = SweepStore(out).read("scenarios")
    assert len(scenarios) == 2 and set(scenarios["status"]) == {"ok"}
    assert main(["sweep-report", str(out)]) == 0
    assert "2 of 720 scenarios" in (out / "report" / "summary.md").read_text()
