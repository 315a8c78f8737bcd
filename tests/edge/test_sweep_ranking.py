"""Feasibility first (issue 24 item 1): a sweep's report ranks its choices by the share of
sections completed, then energy, then time; an incomplete plan never reaches the front."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from linewalk.edge.io.sweep_ranking import energy_time_front, feasibility, pareto
from linewalk.edge.io.sweep_report import plans, write_sweep_report

ROOT = Path(__file__).resolve().parents[2]


def _row(design, section, energy, time_s, end="mission_complete", status="ok"):
    row = {
        "scenario_id": f"{design}-{section}", "status": status, "error": "", "error_kind": "",
        "design": design, "strategy": "paper", "line": "L", "section": section,
        "section_start_m": 100.0 * section, "ambient_temperature_c": 40.0,
        "ambient_label": "Jul", "engine": "reference",
    }  # fmt: skip
    if status != "ok":
        return {**row, "error": "no valid robot", "error_kind": "scenario"}
    return {
        **row, "end": end, "completed": end == "mission_complete", "thermal_stop_count": 0,
        "thermal_stop_time_s": 0.0, "energy_to_battery_wh": energy, "mission_time_s": time_s,
        "max_abs_winding_temperature_difference_k": 5.0, "battery_charge_drawn_wh": 1.0,
        "distance_m": 100.0, "line_length_m": 100.0, "wall_time_s": 0.1, "cpu_time_s": 0.1,
        "engine_used": "reference", "engine_reason": "", "event_counts": "{}",
    }  # fmt: skip


@pytest.fixture
def scenarios() -> pd.DataFrame:
    """heavy recovers the most and is quickest but is halted before section 1; light does
    both sections; standard's section 1 is an error row (no valid robot)."""
    return pd.DataFrame(
        [
            _row("heavy", 0, 9.0, 10.0), _row("heavy", 1, 9.0, 5.0, end="cannot_proceed"),
            _row("light", 0, 4.0, 12.0), _row("light", 1, 4.0, 12.0),
            _row("standard", 0, 5.0, 11.0), _row("standard", 1, 0.0, 0.0, status="error"),
        ]
    )  # fmt: skip


def test_an_incomplete_plan_never_reaches_the_front(scenarios):
    plan = plans(scenarios)
    by_design = plan.set_index("design")
    assert by_design.loc["heavy", "completed_share"] == 0.5
    assert by_design.loc["heavy", "incomplete"] == "cannot_proceed ×1"
    assert by_design.loc["standard", "incomplete"] == "error ×1"
    points = plan[["mission_time_s", "energy_to_battery_wh"]].to_numpy(dtype=float)
    # on energy and time alone heavy (15 s, 18 Wh) beats light (24 s, 8 Wh) on both, and
    # standard (one section, 11 s) looks quicker still
    assert list(plan["design"].iloc[pareto(points)]) == ["standard", "heavy"]
    assert list(plan["design"].iloc[energy_time_front(plan)]) == ["light"]


def test_nothing_on_the_front_when_no_plan_completes(scenarios):
    plan = plans(scenarios[scenarios["design"] != "light"])
    assert energy_time_front(plan).size == 0


def test_the_recommended_design_completes_the_most_sections(scenarios):
    ranking = feasibility(scenarios, ["Jan", "Jul"])
    assert ranking["recommended_design"] == "light"
    designs = ranking["designs"]
    assert [d["design"] for d in designs] == ["light", "heavy", "standard"]
    assert designs[0] == {
        "design": "light", "completed_share": 1.0, "sections_completed": 2, "sections": 2,
        "energy_to_battery_wh": 8.0, "mission_time_s": 24.0, "incomplete": "",
    }  # fmt: skip
    assert designs[1]["incomplete"] == "cannot_proceed ×1"
    # the same per group: where every design completes, energy decides
    by_section = {g["section"]: g for g in ranking["per_section"]}
    assert by_section[0]["recommended_design"] == "heavy"
    assert by_section[1]["recommended_design"] == "light"
    assert [g["month"] for g in ranking["per_month"]] == ["Jul"]
    assert ranking["per_month"][0]["recommended_design"] == "light"
    assert ranking["months"][0]["month"] == "Jul"
    assert ranking["strategies"][0]["completed_share"] == pytest.approx(4 / 6)


def test_energy_then_time_break_a_tie_in_completed_share():
    rows = pd.DataFrame([_row("a", 0, 5.0, 20.0), _row("b", 0, 5.0, 10.0), _row("c", 0, 6.0, 30.0)])
    assert [d["design"] for d in feasibility(rows)["designs"]] == ["c", "b", "a"]


def test_the_report_writes_the_ranking_and_marks_what_is_incomplete(
    tmp_path, scenarios, monkeypatch
):
    from linewalk.edge.io.plots import sweep as sweep_plots
    from linewalk.running.sweep.store import SweepStore

    store = SweepStore(tmp_path)
    for row in scenarios.to_dict("records"):
        halt = {
            "scenario_id": row["scenario_id"], "kind": "cannot_proceed", "time_s": 3.0,
            "position_m": 40.0, "line_position_m": 140.0, "span": "#B-#C", "detail": "",
            "strategy": "paper",
        }  # fmt: skip
        events = [halt] if row.get("end") == "cannot_proceed" else []
        store.add({k: v for k, v in row.items() if not pd.isna(v)}, [], events, None)
    store.flush()
    figures = {}
    original = sweep_plots.save_figure

    def save(fig, path):
        figures[Path(path).name] = fig
        return original(fig, path)

    monkeypatch.setattr(sweep_plots, "save_figure", save)
    written = write_sweep_report(tmp_path)
    doc = json.loads((tmp_path / "report" / "summary.json").read_text(encoding="utf-8"))
    assert doc["recommended_design"] == "light"
    assert {"designs", "strategies", "months", "per_month", "per_section"} <= set(doc)
    text = (tmp_path / "report" / "summary.md").read_text(encoding="utf-8")
    assert "## Recommended design: **light**" in text
    assert "cannot_proceed ×1" in text
    assert {p.name for p in written} >= {"energy-time-front.png", "heatmap-design.png"}
    (front,) = figures["energy-time-front.png"].axes
    labels = [str(c.get_label()) for c in front.collections]
    assert "heavy, paper: NOT every section done (cannot_proceed ×1)" in labels
    assert "still air, no sun (each ambient constant); wire gs-7x3.15 (loaded" in front.get_title()
    (stops,) = figures["thermal-stops-along-line.png"].axes
    (halt,) = [c for c in stops.collections if c.get_label() == "halted: section not completed"]
    # 140 m along the line, in July's row (0), heavy the first of three designs side by side
    assert halt.get_offsets().tolist() == [[0.14, -0.25]]


def test_heat_map_labels_are_fixed_notation():
    from linewalk.edge.io.plots.sweep import HEAT_METRICS, cell_text

    assert cell_text("thermal_stop_time_s", 12_345.0) == "206"  # minutes, not 1.23e+04 s
    assert cell_text("energy_to_battery_wh", 214.23) == "214.2"
    assert cell_text("completed_share", 0.5) == "50"
    for metric in HEAT_METRICS:
        assert "e" not in cell_text(metric, 123_456.7).lower()
        assert "e" not in cell_text(metric, 0.000_12).lower()


@pytest.mark.slow
def test_the_network_example_recommends_light(tmp_path):
    """examples/network-sweep.toml in July with the paper's strategy, on a section every
    design completes (0) and one where heavy is halted before a climb beyond its drive (2):
    light is recommended, heavy ranks last although it recovers energy on what it did."""
    pytest.importorskip("numba")
    from linewalk.core.params.sweep import load_sweep
    from linewalk.running.sweep.batched import run_chunk
    from linewalk.running.sweep.scenarios import expand
    from linewalk.running.sweep.store import SweepStore

    path = ROOT / "examples" / "network-sweep.toml"
    specs = [
        s
        for s in expand(load_sweep(path), path.parent)
        if s.ambient_label == "Jul" and s.strategy == "paper" and s.section in (0, 2)
    ]
    assert len(specs) == 6
    store = SweepStore(tmp_path)
    for rows in run_chunk(specs):
        store.add(*rows)
    store.flush()
    write_sweep_report(tmp_path, plots=False)
    doc = json.loads((tmp_path / "report" / "summary.json").read_text(encoding="utf-8"))
    designs = {d["design"]: d for d in doc["designs"]}
    assert doc["recommended_design"] == "light", doc["designs"]
    assert designs["light"]["completed_share"] == 1.0
    assert designs["heavy"]["completed_share"] == 0.5
    assert "cannot_proceed" in designs["heavy"]["incomplete"]
    assert doc["designs"][-1]["design"] == "heavy"
    assert np.isfinite(designs["heavy"]["energy_to_battery_wh"])


def test_the_sweeps_figures_name_its_weather_and_wire():
    from linewalk.edge.io.sweep_report import setting_text

    unloaded = {"sweep": {"mission": {"line_model": "unloaded"}}}
    assert setting_text(unloaded).endswith("wire: the ledger's catenary (unloaded)")
    windy = {"sweep": {"mission": {"wire": "my-wire.toml", "weather": {"csv": "f.csv"}}}}
    assert setting_text(windy) == (
        "the [mission.weather] table's wind and sun; wire my-wire.toml (loaded: bent under each "
        "design)"
    )
