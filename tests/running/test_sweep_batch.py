"""The sweep's batch engine without a cluster: a chunk of scenarios on the numba kernel gives the
rows the reference path gives, field by field; what the kernel hands back runs on the reference
inside the chunk; a failing scenario is a row of its chunk. (On a cluster, resumed, and local vs
scheduler: tests/running/test_sweep_cluster.py.)"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import linewalk.running.sweep.batched as batched
from linewalk.core.params.sweep import load_sweep
from linewalk.running.sweep.batched import run_chunk
from linewalk.running.sweep.cluster import make_tasks
from linewalk.running.sweep.runner import run_scenario
from linewalk.running.sweep.scenarios import ScenarioSpec, expand

pytest.importorskip("numba")

#: a generated hill line of 4 spans in two sections; at 48 °C the heavy design reaches the
#: (lowered) flange limit and stops to cool on the first section
SWEEP = """
name = "batch rows"
step_s = 1.0
ambients_c = [15.0, 48.0]
strategies = ["paper", "baseline"]
[lines]
section_spans = 2
[[lines.generated]]
name = "G4"
spans = 4
seed = 11
max_tower_slope_deg = 12.0
[mission]
line_model = "{line_model}"
[mission.safety]
flange_stop_c = 56.0
flange_resume_c = 52.0
[mission.paper]
temperature_difference_limit_k = 3.0
temperature_difference_release_k = 2.0
[designs.light]
mass_kg = 32.0
[designs.heavy]
mass_kg = 60.0
gear_ratio = 15.0
"""
#: what differs between the two engines' rows of one scenario by construction: the id (the
#: engine is part of it), which engine ran it, and how long it took
ENGINE_COLUMNS = {"scenario_id", "engine", "engine_used", "engine_reason"}
RUN_COLUMNS = {"wall_time_s", "cpu_time_s"}


def specs_of(tmp_path: Path, line_model: str = "unloaded", extra: str = "") -> list[ScenarioSpec]:
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(line_model=line_model) + extra, encoding="utf-8")
    return expand(load_sweep(path), tmp_path)


def same(a: object, b: object, key: str = "") -> bool:
    """Equal; energies [Wh] (and the audit's residual) to 1e-12 relative: the kernel keeps
    the books in another order than the reference (a term that is zero up to rounding,
    R_Z's 1e-26 Wh on a span where it is off, differs in its last bits)."""
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return True
        if key.endswith(("_wh", "_percent")):
            return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


def assert_same_rows(reference, batch) -> None:
    """Every field of the scenario, span and event rows equal, the events' details too (not
    close: the kernel's arithmetic is the reference's, tests/running/test_batch_agreement.py)."""
    assert set(reference.scenario) == set(batch.scenario)
    for key, value in reference.scenario.items():
        if key not in ENGINE_COLUMNS | RUN_COLUMNS:
            assert same(value, batch.scenario[key], key), (key, value, batch.scenario[key])
    assert len(reference.spans) == len(batch.spans) == reference.scenario["spans"]
    for a, b in zip(reference.spans, batch.spans, strict=True):
        assert set(a) == set(b)
        for key, value in a.items():
            if key != "scenario_id":
                assert same(value, b[key], key), (a["span_index"], key, value, b[key])
    assert len(reference.events) == len(batch.events) > 0
    for a, b in zip(reference.events, batch.events, strict=True):
        for key, value in a.items():
            if key != "scenario_id":
                assert value == b[key], (key, value, b[key])


def test_a_chunk_on_the_kernel_gives_the_reference_paths_rows(tmp_path):
    specs = specs_of(tmp_path)
    assert len(specs) == 16 and {s.engine for s in specs} == {"batch"}
    rows = run_chunk(specs)
    assert [r.scenario["scenario_id"] for r in rows] == [s.scenario_id for s in specs]
    assert {r.scenario["engine_used"] for r in rows} == {"kernel"}
    assert {r.scenario["engine_reason"] for r in rows} == {""}
    stops = details = 0
    # field by field against the reference path (runner.run_scenario on the same scenario
    # with engine = "reference") on a few of them: both sections, designs, strategies, a stop
    picked = [r for r in rows if r.scenario["ambient_temperature_c"] == 48.0]
    for batch in picked:
        spec = next(s for s in specs if s.scenario_id == batch.scenario["scenario_id"])
        reference = run_scenario(spec.model_copy(update={"engine": "reference"}))
        assert reference.scenario["engine_used"] == "reference"
        assert_same_rows(reference, batch)
        stops += batch.scenario["thermal_stop_count"]
        details += sum(bool(e["detail"]) for e in batch.events)
    assert stops >= 1  # the comparison covers the stop-and-cool rule and its span rows
    assert details >= 1  # and the kernel's event details (a stop's resume, at least)
    # the chunk's time is shared out over its scenarios; each row has its own
    assert all(r.scenario["cpu_time_s"] > 0.0 for r in rows)


def test_what_the_kernel_hands_back_runs_on_the_reference_in_the_same_chunk(tmp_path):
    """A starting charge at the battery's reserve (the supervisor halts the robot: not in the
    kernel) runs on the reference simulator inside the chunk, with the reason, and its rows
    are the reference path's, details too; the loaded wire (issue 15) runs on the kernel, and
    its rows are the reference path's too."""
    extra = "[designs.low]\nmass_kg = 32.0\ninitial_state_of_charge = 0.08\n"
    loaded = [s for s in specs_of(tmp_path, "loaded", extra) if s.section == 0]
    low = [s for s in loaded if s.design == "low"][:2]
    wire = [s for s in loaded if s.design == "heavy"][:2]
    rows = run_chunk([low[0], wire[0], low[1], wire[1]])
    used = [(r.scenario["engine_used"], r.scenario["engine_reason"]) for r in rows]
    assert [u for u, _ in used] == ["reference", "kernel", "reference", "kernel"]
    assert "battery_reserve" in used[0][1] and used[1][1] == ""
    reference = run_scenario(low[1].model_copy(update={"engine": "reference"}))
    # distance_m of a run the supervisor halts: the chunk's row takes the ending event's
    # position (where the halt is decided), the reference path's the final one (the robot
    # comes to rest a little further on); the rest is the same
    assert rows[2].scenario["distance_m"] < reference.scenario["distance_m"]
    reference.scenario["distance_m"] = rows[2].scenario["distance_m"]
    assert_same_rows(reference, rows[2])
    reference = run_scenario(wire[1].model_copy(update={"engine": "reference"}))
    assert_same_rows(reference, rows[3])


def test_a_failing_scenario_is_a_row_of_its_chunk(tmp_path, monkeypatch):
    """Two ways to fail inside a chunk: a design that makes no valid robot (before the batch)
    and a result that cannot be read (after it); the other scenarios of the chunk are rows."""
    specs = specs_of(tmp_path, extra="[designs.too-fast]\ndescent_speed_m_per_s = 5.0\n")
    chunk = [s for s in specs if s.section == 1 and s.ambient_c == 15.0]
    assert sorted(s.design for s in chunk) == ["heavy"] * 2 + ["light"] * 2 + ["too-fast"] * 2
    broken = next(s for s in chunk if s.design == "light").scenario_id
    real = batched.batch_rows

    def fails_once(spec, mission, result):
        if spec.scenario_id == broken:
            raise ArithmeticError("a row that cannot be read")
        return real(spec, mission, result)

    monkeypatch.setattr(batched, "batch_rows", fails_once)
    rows = {r.scenario["scenario_id"]: r for r in run_chunk(chunk)}
    assert len(rows) == len(chunk)
    for spec in chunk:
        row = rows[spec.scenario_id].scenario
        if spec.design == "too-fast":
            assert row["status"] == "error" and row["error_kind"] == "scenario"
            assert "descent_speed_m_per_s" in row["error"]
            assert rows[spec.scenario_id].spans == []
        elif spec.scenario_id == broken:
            assert row["status"] == "error" and "cannot be read" in row["error"]
        else:
            assert row["status"] == "ok" and row["engine_used"] == "kernel", row["error"]


def test_chunks_keep_a_section_design_and_ambient_together(tmp_path):
    specs = specs_of(tmp_path)
    tasks = make_tasks(specs, 4)
    assert sorted(len(t) for t in tasks) == [4] * 4
    assert sorted(s.scenario_id for t in tasks for s in t) == sorted(s.scenario_id for s in specs)
    for task in tasks:  # 2 strategies × 2 ambients of one section and design
        assert len({(s.section, s.design) for s in task}) == 1
    reference = [s.model_copy(update={"engine": "reference"}) for s in specs[:3]]
    assert [len(t) for t in make_tasks(reference, 4)] == [1, 1, 1]
    # few scenarios for the cluster's threads: smaller chunks, about four tasks a thread
    assert sorted(len(t) for t in make_tasks(specs, 24, threads=2)) == [2] * 8
    # the loaded wire (the default) is chunked alike; what the kernel cannot run (another
    # strategy) goes one scenario a task
    loaded = specs_of(tmp_path, "loaded")
    assert sorted(len(t) for t in make_tasks(loaded, 4)) == [4] * 4
    optimal = [s.model_copy(update={"strategy": "optimal"}) for s in loaded]
    assert [len(t) for t in make_tasks(optimal, 4)] == [1] * len(optimal)


def test_traces_on_request_from_the_kernel(tmp_path):
    (spec,) = [
        s
        for s in specs_of(tmp_path, extra="")
        if (s.section, s.design, s.ambient_c, s.strategy) == (0, "light", 15.0, "paper")
    ]
    (rows,) = run_chunk([spec.model_copy(update={"traces": True})])
    assert rows.scenario["engine_used"] == "kernel" and rows.trace is not None
    assert rows.trace["time_s"][-1] == rows.scenario["mission_time_s"]
    assert max(rows.trace["winding_temperature_front_c"]) == pytest.approx(
        rows.scenario["peak_winding_temperature_front_c"], abs=0.0
    )


def test_a_scenario_rides_the_line_its_line_model_names(tmp_path):
    """The loaded wire bends under the design's own weight: the heavy robot's line sags more
    than the light one's, and the unloaded one is the ledger's catenary."""
    from linewalk.core.line.loaded.section import LoadedSection
    from linewalk.core.line.section import LineSection
    from linewalk.running.sweep.scenarios import build_mission

    def line(specs, design):
        spec = next(s for s in specs if (s.section, s.design) == (0, design))
        return build_mission(spec).line

    loaded, unloaded = specs_of(tmp_path, "loaded"), specs_of(tmp_path)
    assert isinstance(line(loaded, "heavy"), LoadedSection)
    assert type(line(unloaded, "heavy")) is LineSection
    towers = line(unloaded, "heavy").tower_arc_positions_m
    at_m = 0.5 * (towers[0] + towers[1])  # mid-span, where the robot's weight sags it most

    def elevation_m(section):
        return section.geometry_at(at_m)[1]

    ledger = elevation_m(line(unloaded, "heavy"))
    assert elevation_m(line(loaded, "heavy")) < elevation_m(line(loaded, "light")) < ledger


def test_a_weather_table_without_its_data_is_an_error_row_not_a_silent_constant_ambient(
    tmp_path,
):
    spec = specs_of(tmp_path)[0]
    mission = {**spec.mission, "weather": {"line_azimuth_deg": 90.0, "csv": "w.csv"}}
    (rows,) = run_chunk([spec.model_copy(update={"mission": mission})])
    assert rows.scenario["status"] == "error"
    assert "weather = None: expected the weather's data" in rows.scenario["error"]
