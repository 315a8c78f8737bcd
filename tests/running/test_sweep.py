"""The sweep file, its scenarios and one scenario's rows (no cluster: see test_sweep_cluster.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from linewalk.core.line import generate
from linewalk.core.line.ledger import parse_ledger
from linewalk.core.mission import load_mission
from linewalk.core.params.base import ParameterError
from linewalk.core.params.sweep import load_sweep
from linewalk.edge.cli.main import main
from linewalk.running.sim.simulator import simulate
from linewalk.running.sweep.runner import run_scenario
from linewalk.running.sweep.scenarios import build_mission, expand

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"


def write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


GENERATED = """
name = "generated"
ambients_c = [10.0, 30.0]
ambient_labels = ["cold", "warm"]
strategies = ["paper", "baseline"]
[lines]
section_spans = 2
[[lines.generated]]
name = "G5"
spans = 5
seed = 4
max_tower_slope_deg = 12.0
[designs.light]
mass_kg = 35.0
[designs.heavy]
mass_kg = 50.0
gear_ratio = 15.0
[parameters]
brake_resistance_ohm = [0.5, 0.8]
"""


# ------------------------------------------------------------------ a bad sweep file


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (
            'name = "x"\nambient_c = [1.0]\n[lines]\nmissions = ["m.toml"]\n',
            "'ambient_c'; did you mean 'ambients_c'?",
        ),
        (
            'name = "x"\n[lines]\nmissions = ["m.toml"]\n[designs.a]\nmass_kgg = 3.0\n',
            # said once: "designs.a = 'mass_kgg': expected designs.a = 'mass_kgg': unknown" before
            "designs.a = 'mass_kgg': expected a parameter a sweep sets; did you mean 'mass_kg'?"
            " (one of mass_kg, ",
        ),
        (
            'name = "x"\n[lines]\nmissions = ["m.toml"]\n[parameters]\ngear_ratio = {low = 10.0, high = 20.0}\n',
            "parameters.gear_ratio",
        ),
        (
            'name = "x"\nstrategies = ["papr"]\n[lines]\nmissions = ["m.toml"]\n',
            "did you mean 'paper'?",
        ),
        ('name = "x"\n[lines]\nmissions = ["m.toml"]\n[sampling]\nmethod = "random"\n', "samples"),
        ('name = "x"\n[lines]\n', "at least one line"),
        (
            'name = "x"\nengine = "numba"\n[lines]\nmissions = ["m.toml"]\n',
            "engine = 'numba': unknown",
        ),
        (
            'name = "x"\n[lines]\nledgers = "l"\n[mission.safety]\nwinding_stop = 150.0\n',
            "[mission] table",
        ),
        # a value no mission file would take is refused before a cluster starts
        ('name = "x"\nambients_c = [nan]\n[lines]\nledgers = "l"\n', "ambients_c.0 = nan"),
        (
            'name = "x"\nambients_c = [20.0, 75.0]\n[lines]\nledgers = "l"\n',
            "ambients_c[1]:\n  - ambient_temperature_c = 75.0 °C: Input should be less than or equal to 60",
        ),
        (
            'name = "x"\n[lines]\nledgers = "l"\n[parameters]\nmass_kg = [40.0, inf]\n',
            "parameters.mass_kg.values.1 = inf",
        ),
        (
            'name = "x"\n[lines]\nledgers = "l"\n[designs.a]\nmass_kg = nan\n',
            "designs.a.mass_kg = nan",
        ),
        (
            'name = "x"\nstep_s = 1e-300\n[lines]\nledgers = "l"\n',
            "step_s = 1e-300 s: Input should be greater than or equal to 0.01",
        ),
    ],
)
def test_a_bad_sweep_file_is_an_error_naming_the_key(tmp_path, text, named):
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as error:
        load_sweep(path)
    assert named in str(error.value)


def test_the_command_reports_a_bad_sweep_file_without_a_traceback(tmp_path, capsys):
    path = write(tmp_path, 'name = "x"\nambient_c = [1.0]\n[lines]\nmissions = ["m.toml"]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'ambient_c'" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ scenarios


def test_a_grid_has_every_combination_once_with_stable_ids(tmp_path):
    path = write(tmp_path, GENERATED)
    specs = expand(load_sweep(path), tmp_path)
    # 3 sections (2 + 2 + 1 spans) × 2 designs × 2 resistances × 2 ambients × 2 strategies
    assert len(specs) == 3 * 2 * 2 * 2 * 2
    ids = [s.scenario_id for s in specs]
    assert len(set(ids)) == len(ids)
    assert ids == [s.scenario_id for s in expand(load_sweep(path), tmp_path)]
    heavy = [s for s in specs if s.design == "heavy"]
    assert {s.parameters["brake_resistance_ohm"] for s in heavy} == {0.5, 0.8}
    assert all(s.parameters["gear_ratio"] == 15.0 for s in heavy)
    assert {(s.ambient_c, s.ambient_label) for s in specs} == {(10.0, "cold"), (30.0, "warm")}


def test_sections_cut_the_generated_line_and_add_up_to_it(tmp_path):
    specs = expand(load_sweep(write(tmp_path, GENERATED)), tmp_path)
    whole = generate.line_from_spans(generate.random_spans(np.random.default_rng(4), 5, 12.0))
    sections = {s.section: s for s in specs}
    assert sorted(sections) == [0, 1, 2]
    lines = [parse_ledger(sections[k].ledger_csv) for k in range(3)]
    assert [len(line.spans) for line in lines] == [2, 2, 1]
    assert math.isclose(
        sum(line.total_arc_length_m for line in lines), whole.total_arc_length_m, rel_tol=1e-12
    )
    for k in range(3):
        assert math.isclose(
            sections[k].section_start_m, whole.tower_arc_positions_m[2 * k], rel_tol=1e-12
        )
        assert lines[k].tower_ids[0] == whole.tower_ids[2 * k]


def test_a_changed_line_or_setting_is_a_new_scenario(tmp_path):
    ids = {s.scenario_id for s in expand(load_sweep(write(tmp_path, GENERATED)), tmp_path)}
    other = {
        s.scenario_id
        for s in expand(
            load_sweep(write(tmp_path, GENERATED.replace("seed = 4", "seed = 5"))), tmp_path
        )
    }
    stepped = GENERATED.replace('name = "generated"', 'name = "generated"\nstep_s = 0.25')
    finer = {s.scenario_id for s in expand(load_sweep(write(tmp_path, stepped)), tmp_path)}
    assert not ids & other and not ids & finer


def test_random_sampling_is_reproducible_from_its_seed(tmp_path):
    text = GENERATED.replace(
        "brake_resistance_ohm = [0.5, 0.8]", "brake_resistance_ohm = {low = 0.4, high = 1.2}"
    )
    text += '[sampling]\nmethod = "random"\nsamples = 7\nseed = 3\n'
    first = expand(load_sweep(write(tmp_path, text)), tmp_path)
    again = expand(load_sweep(write(tmp_path, text)), tmp_path)
    other = expand(load_sweep(write(tmp_path, text.replace("seed = 3", "seed = 9"))), tmp_path)
    assert len(first) == 7 and [s.scenario_id for s in first] == [s.scenario_id for s in again]
    assert [s.scenario_id for s in first] != [s.scenario_id for s in other]
    assert all(0.4 <= s.parameters["brake_resistance_ohm"] <= 1.2 for s in first)


# ------------------------------------------------------------------ one scenario


def reference_sweep(tmp_path: Path, extra: str = "") -> Path:
    return write(
        tmp_path,
        f'name = "reference"\nstep_s = 1.0\nambients_c = [57.0]\nstrategies = ["paper"]\n'
        f'[lines]\nmissions = ["{REFERENCE.as_posix()}"]\n[designs.heavier]\nmass_kg = 48.0\n{extra}',
    )


def test_a_scenario_is_the_reference_run_of_its_mission_with_its_design(tmp_path):
    """The row against an independent path to the same run: the mission file loaded as
    `linewalk simulate` does and the robot changed by linewalk.core.line.generate.robot_variant."""
    (spec,) = expand(load_sweep(reference_sweep(tmp_path)), tmp_path)
    rows = run_scenario(spec)
    assert rows.scenario["status"] == "ok", rows.scenario.get("error")
    mission = load_mission(REFERENCE)
    robot = generate.robot_variant(mission.robot, mass_kg=48.0)
    assert build_mission(spec).robot.model_dump(exclude={"name"}) == robot.model_dump(
        exclude={"name"}
    )
    import dataclasses

    expected = simulate(
        dataclasses.replace(mission, robot=robot), "paper", ambient_c=57.0, step_s=1.0
    ).summary()
    for key in (
        "energy_to_battery_wh",
        "max_abs_winding_temperature_difference_k",
        "mission_time_s",
        "thermal_stop_count",
        "thermal_stop_time_s",
        "peak_winding_temperature_front_c",
    ):
        assert rows.scenario[key] == expected[key], key
    assert rows.scenario["thermal_stop_count"] >= 1  # 57 °C: the paper's rule must stop to cool
    # the span rows add up to the scenario's totals
    spans = rows.spans
    assert [s["span"] for s in spans] == [
        "#114-#115",
        "#115-#116",
        "#116-#117",
        "#117-#118",
        "#118-#119",
    ]
    assert math.isclose(
        sum(s["energy_to_battery_wh"] for s in spans),
        rows.scenario["energy_to_battery_wh"],
        rel_tol=1e-9,
    )
    assert math.isclose(
        sum(s["time_in_span_s"] for s in spans), rows.scenario["mission_time_s"], rel_tol=1e-9
    )
    assert sum(s["thermal_stop_count"] for s in spans) == rows.scenario["thermal_stop_count"]
    assert math.isclose(
        sum(s["thermal_stop_time_s"] for s in spans),
        rows.scenario["thermal_stop_time_s"],
        rel_tol=1e-9,
    )
    assert (
        max(s["max_abs_winding_temperature_difference_k"] for s in spans)
        == rows.scenario["max_abs_winding_temperature_difference_k"]
    )
    stops = [e for e in rows.events if e["kind"] == "thermal_stop"]
    assert stops and all(e["line_position_m"] == e["position_m"] for e in stops)  # one section
    assert rows.trace is None


def test_a_scenario_that_makes_no_valid_robot_is_an_error_row(tmp_path):
    path = reference_sweep(tmp_path, "[designs.too-fast]\ndescent_speed_m_per_s = 5.0\n")
    specs = {s.design: s for s in expand(load_sweep(path), tmp_path)}
    rows = run_scenario(specs["too-fast"])
    assert rows.scenario["status"] == "error" and rows.scenario["error_kind"] == "scenario"
    assert "descent_speed_m_per_s" in rows.scenario["error"]
    assert rows.spans == [] and rows.events == []


def test_traces_on_request(tmp_path):
    text = reference_sweep(tmp_path).read_text()
    text = text.replace("step_s = 1.0", "step_s = 2.0\ntraces = true")
    (spec,) = expand(load_sweep(write(tmp_path, text)), tmp_path)
    rows = run_scenario(spec)
    assert rows.trace is not None
    assert len(rows.trace["time_s"]) == len(rows.trace["winding_temperature_front_c"]) > 100
    assert rows.trace["time_s"][-1] == rows.scenario["mission_time_s"]


def test_an_interrupted_sweep_command_says_how_to_resume(tmp_path, capsys, monkeypatch):
    import linewalk.running.sweep.cluster as cluster

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cluster, "run_sweep", interrupted)
    path = reference_sweep(tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 130
    assert "run the same command again to resume" in capsys.readouterr().err


# ------------------------------------------------------------------ the report's logic


def test_the_front_keeps_the_plans_nothing_beats_on_time_and_energy():
    from linewalk.edge.io.sweep_ranking import pareto

    # (time, energy): 1 beats 3 (faster, more energy); 0 and 1 trade; 2 is beaten by 1
    points = np.array([[10.0, 5.0], [12.0, 8.0], [13.0, 7.0], [14.0, 7.5], [12.0, 6.0]])
    assert list(pareto(points)) == [0, 1]


def test_the_answer_is_the_design_without_stops_that_recovers_most():
    import pandas as pd

    from linewalk.edge.io.sweep_report import answer, plans

    def row(design, ambient, section, stops, energy):
        return {
            "status": "ok", "design": design, "strategy": "paper", "line": "L",
            "ambient_temperature_c": ambient, "ambient_label": "Jul" if ambient > 30 else "Jan",
            "section": section, "completed": True, "thermal_stop_count": stops,
            "thermal_stop_time_s": 100.0 * stops, "energy_to_battery_wh": energy,
            "max_abs_winding_temperature_difference_k": 5.0, "battery_charge_drawn_wh": 1.0,
            "mission_time_s": 10.0, "distance_m": 1.0, "line_length_m": 1.0,
        }  # fmt: skip

    scenarios = pd.DataFrame(
        [
            row("big", 40.0, 0, 0, 9.0), row("big", 40.0, 1, 1, 9.0),  # stops in July
            row("mid", 40.0, 0, 0, 4.0), row("mid", 40.0, 1, 0, 4.5),
            row("small", 40.0, 0, 0, 4.0), row("small", 40.0, 1, 0, 4.0),
            row("big", 10.0, 0, 0, 1.0), row("mid", 10.0, 0, 0, 1.0),
        ]
    )  # fmt: skip
    plan = plans(scenarios)
    big = plan[(plan["design"] == "big") & (plan["ambient_temperature_c"] == 40.0)]
    assert big["energy_to_battery_wh"].item() == 18.0 and big["thermal_stop_count"].item() == 1
    (line,) = answer(plan)
    assert "**'mid'**, 8.5 Wh" in line and "Jul (40 °C)" in line and "'big'" not in line


# ------------------------------------------------------------------ the wire as data

WIRE_SWEEP = """
name = "wire"
engine = "reference"
step_s = 1.0
ambients_c = [30.0]
[[lines.generated]]
name = "G2"
spans = 2
seed = 3
max_tower_slope_deg = 10.0
[mission]
line_model = "loaded"
{wire}
"""


def test_a_wire_file_named_by_the_sweep_travels_as_its_parameters(tmp_path, monkeypatch):
    """The wire a file path names is read by the driver: a worker elsewhere (another working
    directory, no sweep file) runs the same loaded line as with the preset's name."""
    from linewalk.core.params import presets

    folder = tmp_path / "sweep"
    (folder / "wires").mkdir(parents=True)
    preset = presets.resources.files("linewalk.core.params") / "presets" / "wire-gs-7x3.15.toml"
    (folder / "wires" / "gs-7x3.15.toml").write_text(preset.read_text("utf-8"), "utf-8")
    by_file = expand(
        load_sweep(write(folder, WIRE_SWEEP.format(wire='wire = "wires/gs-7x3.15.toml"'))), folder
    )
    by_name = expand(load_sweep(write(folder, WIRE_SWEEP.format(wire=""), "named.toml")), folder)
    elsewhere = tmp_path / "worker"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    (file_rows,) = [run_scenario(s) for s in by_file]
    (name_rows,) = [run_scenario(s) for s in by_name]
    assert file_rows.scenario["status"] == "ok", file_rows.scenario["error"]
    assert name_rows.scenario["status"] == "ok", name_rows.scenario["error"]
    from linewalk.core.line.loaded.section import LoadedSection

    assert isinstance(build_mission(by_file[0]).line, LoadedSection)
    for key in (
        "end",
        "energy_to_battery_wh",
        "max_abs_winding_temperature_difference_k",
        "mission_time_s",
        "peak_winding_temperature_front_c",
        "peak_winding_temperature_rear_c",
        "distance_m",
    ):
        assert file_rows.scenario[key] == name_rows.scenario[key], key

    def without_id(rows):
        return [{k: v for k, v in r.items() if k != "scenario_id"} for r in rows]

    assert without_id(file_rows.spans) == without_id(name_rows.spans)
    assert without_id(file_rows.events) == without_id(name_rows.events)
    # the wire's content, not its name, is the scenario: a changed file is a new scenario
    (folder / "wires" / "gs-7x3.15.toml").write_text(
        preset.read_text("utf-8").replace("rated_strength_n = 56000.0", "rated_strength_n = 6e4"),
        "utf-8",
    )
    changed = expand(load_sweep(folder / "sweep.toml"), folder)
    assert changed[0].wire is not None and changed[0].wire["rated_strength_n"] == 6e4
    assert changed[0].scenario_id != by_file[0].scenario_id


def test_a_wire_file_that_is_not_there_is_an_error_naming_it(tmp_path):
    path = write(tmp_path, WIRE_SWEEP.format(wire='wire = "wires/none.toml"'))
    with pytest.raises(ParameterError) as error:
        expand(load_sweep(path), tmp_path)
    text = str(error.value)
    assert "wire = 'wires/none.toml'" in text and "file not found" in text
    assert "expected a wire preset name or a TOML file" in text


def test_the_unloaded_line_carries_no_wire(tmp_path):
    text = WIRE_SWEEP.format(wire='wire = "wires/none.toml"').replace("loaded", "unloaded")
    (spec,) = expand(load_sweep(write(tmp_path, text)), tmp_path)
    assert spec.wire is None


# ------------------------------------------------------------------ weather as data

HOT_DAY = ROOT / "examples" / "reference-hot-day.toml"


def hot_day_sweep(tmp_path: Path, ambients: str) -> tuple[Path, Path]:
    """A sweep of the hot-day example on the unloaded wire, its files in a folder of their own:
    (the sweep file, the mission file)."""
    folder = tmp_path / "sweep"
    (folder / "lines").mkdir(parents=True)
    for name in ("reference-114-119-towers.csv", "seville-july-forecast.csv"):
        (folder / "lines" / name).write_bytes((ROOT / "examples" / name).read_bytes())
    text = HOT_DAY.read_text("utf-8").replace(
        'strategy = "paper"', 'strategy = "paper"\nline_model = "unloaded"'
    )
    mission = write(folder / "lines", text, "hot-day.toml")
    sweep = write(
        folder,
        f'name = "hot day"\nstep_s = 1.0\n{ambients}strategies = ["paper"]\n'
        '[lines]\nmissions = ["lines/hot-day.toml"]\n',
    )
    return sweep, mission


@pytest.mark.slow
def test_a_weather_sweep_is_the_reference_run_of_its_mission_shifted_to_each_ambient(
    tmp_path, monkeypatch
):
    """The driver loads the weather (csv and the site's sun); a worker elsewhere reads no file,
    and each ambient shifts the weather's air to start there, as simulate(ambient_c=...) does.
    The kernel has no weather: the batch engine hands it to the reference, saying why."""
    from linewalk.running.sweep.batched import run_chunk
    from linewalk.running.sweep.cluster import kernel_bound

    sweep, mission_file = hot_day_sweep(tmp_path, "ambients_c = [30.0, 42.0]\n")
    specs = expand(load_sweep(sweep), sweep.parent)
    assert [s.ambient_c for s in specs] == [30.0, 42.0] and not any(map(kernel_bound, specs))
    assert specs[0].weather is not None and specs[0].housing is not None
    elsewhere = tmp_path / "worker"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    mission = load_mission(mission_file)
    for spec in specs:
        (rows,) = run_chunk([spec])
        row = rows.scenario
        assert row["status"] == "ok", row["error"]
        assert row["engine_used"] == "reference" and "[weather]" in row["engine_reason"]
        expected = simulate(mission, "paper", ambient_c=spec.ambient_c, step_s=1.0).summary()
        for key in (
            "energy_to_battery_wh",
            "max_abs_winding_temperature_difference_k",
            "peak_winding_temperature_front_c",
            "peak_winding_temperature_rear_c",
            "peak_housing_temperature_front_c",
            "peak_housing_temperature_rear_c",
            "mission_time_s",
            "thermal_stop_count",
        ):
            assert row[key] == pytest.approx(expected[key], rel=1e-9, abs=1e-9), key
    assert specs[0].scenario_id != specs[1].scenario_id


def test_without_ambients_a_weather_sweep_runs_the_weathers_own_start(tmp_path):
    sweep, mission_file = hot_day_sweep(tmp_path, "")
    (spec,) = expand(load_sweep(sweep), sweep.parent)
    assert spec.ambient_c == load_mission(mission_file).config.ambient_temperature_c == 38.8


def test_a_sweep_without_weather_keeps_its_scenario_ids(tmp_path):
    """The weather's, housing's and wire's fields are left out of the id while None: the ids
    of examples/network-sweep.toml as it was then (unloaded wire, no weather) are those its
    specs had before the fields were added (computed with the code of the commit before the
    wire's field, 4fae475, and copied here)."""
    text = (ROOT / "examples" / "network-sweep.toml").read_text(encoding="utf-8")
    pinned = text.replace('robot = "default"\n', 'robot = "default"\nline_model = "unloaded"\n', 1)
    assert pinned != text
    path = write(tmp_path, pinned)
    specs = expand(load_sweep(path), path.parent)
    assert len(specs) == 720
    assert [s.scenario_id for s in specs[:4]] == [
        "1730ea289cc5680c",
        "9d045953335649f9",
        "4464e7986a797962",
        "ec5da7e8c1c19084",
    ]
    assert specs[-1].scenario_id == "f25b235ace2684bb"


def test_a_sweep_file_names_exactly_the_engines_the_runner_has():
    """The sweep file's record (core/params) lists its engines as data; the runner (running/)
    must run every one of them and no other."""
    from linewalk.core.params.sweep import SWEEP_ENGINES
    from linewalk.running.sweep.runner import engine_names

    assert sorted(engine_names()) == sorted(SWEEP_ENGINES)
