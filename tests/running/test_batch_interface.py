"""The batch interface (issue 12): scenarios with overrides, results with summary and span
rows, failures as results; a scenario run by the batch equals simulate() on its mission."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from linewalk.core.mission import load_mission
from linewalk.core.params.base import ParameterError
from linewalk.running.batch import Scenario, run_batch, scenario_mission
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mission():
    return load_mission(ROOT / "examples" / "reference-114-119.toml")


def test_overrides_merge_and_validate(mission):
    s = Scenario(
        mission,
        robot={"mass_kg": 45.0, "battery": {"capacity_ah": 12.0}},
        gearhead={"ratio": 15.0},
        bound_k=5.0,
    )
    m = scenario_mission(s)
    assert m.robot.mass_kg == 45.0
    assert m.robot.battery.capacity_ah == 12.0
    assert m.robot.battery.cells_in_series == mission.robot.battery.cells_in_series
    assert m.gearhead.ratio == 15.0
    assert m.config.paper.temperature_difference_limit_k == 5.0
    assert m.config.paper.temperature_difference_release_k == 3.0  # the mission's 2 K gap kept
    assert m.config.optimal.temperature_difference_bound_k == 5.0
    with pytest.raises(ParameterError, match="mass_kg"):
        scenario_mission(Scenario(mission, robot={"masss": 45.0}))
    with pytest.raises(ParameterError, match="mass_kg"):
        scenario_mission(Scenario(mission, robot={"mass_kg": -1.0}))


def _short_mission():
    from linewalk.core.line.generate import SpanDraw
    from linewalk.core.mission import generated_mission
    from linewalk.core.params import presets

    return generated_mission(
        [SpanDraw(120.0, -20.0, 1500.0), SpanDraw(100.0, 15.0, 1500.0)],
        presets.load("robot", "default"),
        30.0,
        "paper",
        line_model="unloaded",
    )


def test_batch_result_is_the_reference_run():
    """On the reference engine, a scenario's summary is simulate()'s on the merged mission."""
    mission = _short_mission()
    spans = mission.line.tower_ids
    short = Scenario(mission, "baseline", ambient_c=20.0, robot={"mass_kg": 35.0})
    bad = Scenario(mission, "paper", robot={"masss": 3.0}, name="typo")
    results = run_batch([short, bad], engine="reference")
    assert [r.index for r in results] == [0, 1]
    ok, failed = results
    ref = simulate(scenario_mission(short), "baseline", ambient_c=20.0)
    want = ref.summary()
    for key in ("peak_winding_temperature_rear_c", "energy_to_battery_wh", "mission_time_s"):
        assert ok.summary[key] == want[key]
    assert ok.engine == "reference" and ok.ok
    assert [e["kind"] for e in ok.summary["events"]] == [str(e.kind) for e in ref.events]
    assert ok.summary["events"][-1]["step"] == round(ref.signals["time_s"][-1] / 0.5)
    assert ok.summary["completed"]
    assert len(ok.spans) == len(spans) - 1
    total = sum(row["recovered_to_battery_wh"] for row in ok.spans)
    assert total == pytest.approx(ok.summary["energy_to_battery_wh"], rel=1e-12)
    assert sum(row["time_in_span_s"] for row in ok.spans) == pytest.approx(
        ok.summary["mission_time_s"]
    )
    assert not failed.ok and "mass_kg" in failed.error and failed.name == "typo"


def test_unknown_engine_named(mission):
    with pytest.raises(ParameterError, match="engine = 'fast'"):
        run_batch([Scenario(mission)], engine="fast")


def test_kernel_and_reference_results_have_the_same_keys():
    """A sweep writes both engines' results into one table: the same summary and span keys,
    the same kinds of values."""
    pytest.importorskip("numba")
    s = Scenario(_short_mission(), "paper")
    kernel, reference = run_batch([s])[0], run_batch([s], engine="reference")[0]
    assert kernel.engine == "kernel" and reference.engine == "reference"
    assert set(kernel.summary) == set(reference.summary)
    assert [set(r) for r in kernel.spans] == [set(r) for r in reference.spans]
    for key, value in reference.summary.items():
        assert type(kernel.summary[key]) is type(value), key
    assert [set(e) for e in kernel.summary["events"]] == [
        set(e) for e in reference.summary["events"]
    ]
    assert kernel.summary["mission_time_s"] == reference.summary["mission_time_s"]


def test_weather_missions_go_to_the_reference_simulator():
    """The kernel runs one constant ambient in still air: a mission with [weather] is handed
    back with the reason, never run with the weather left out."""
    from pathlib import Path

    from linewalk.core.mission import load_mission
    from linewalk.running.batch.pack import kernel_reason

    root = Path(__file__).resolve().parents[2]
    hot = load_mission(root / "examples" / "reference-hot-day.toml")
    for line_model in ("unloaded", "loaded"):
        config = hot.config.model_copy(update={"line_model": line_model})
        assert "weather" in kernel_reason(SimpleNamespace(config=config), "paper")
    plain = load_mission(root / "examples" / "reference-114-119.toml")
    assert kernel_reason(plain, "paper") == ""  # the reference example rides the unloaded wire
    loaded = _short_mission().config.model_copy(update={"line_model": "loaded"})
    assert kernel_reason(SimpleNamespace(config=loaded), "paper") == ""  # both wires
