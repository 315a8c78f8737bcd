"""The Python API (issue 26): ``import linewalk as lw`` gives what the command line does, the
results turn into DataFrames and Datasets, and the top-level package stays light."""

from __future__ import annotations

import ast
import importlib.metadata
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import linewalk as lw
from linewalk.core.params.base import ParameterError
from linewalk.core.units import UNIT_SUFFIXES
from linewalk.running.sim.record import CODE_NAMES, SIGNAL_DESCRIPTIONS, SIGNAL_UNITS

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "linewalk"
EXAMPLES = ROOT / "examples"
#: the columns without a unit suffix: dimensionless, the codes and the text
UNITLESS = {"span_index", "rear_duty", "front_share", "servo_front_share", "state_of_charge"}


def _python(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return done.stdout.strip()


# ---------------------------------------------------------------- the package


def test_version_is_the_installed_one_and_the_command_line_prints_it(capsys):
    from linewalk.edge.cli.main import main

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert lw.__version__ == importlib.metadata.version("linewalk") == project["version"]
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"linewalk {lw.__version__}\n"


def test_every_name_of_the_api_is_the_function_it_stands_for():
    from linewalk.core.mission import load_mission
    from linewalk.running.planning.check import check_mission
    from linewalk.running.planning.plan import plan_mission
    from linewalk.running.sim.compare import compare
    from linewalk.running.sim.simulator import simulate
    from linewalk.running.sweep.cluster import run_sweep

    assert lw.load_mission is load_mission and lw.simulate is simulate
    assert lw.compare is compare and lw.check is check_mission
    assert lw.plan is plan_mission and lw.sweep is run_sweep
    assert dir(lw) == sorted(lw.__all__)
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        _ = lw.simulat  # type: ignore[attr-defined]


def test_import_linewalk_imports_nothing_but_itself_and_its_version():
    code = (
        "import sys, linewalk; "
        "print(sorted(m for m in sys.modules if m.startswith('linewalk')), 'numpy' in sys.modules)"
    )
    assert _python(code) == "['linewalk', 'linewalk.core', 'linewalk.core.version'] False"


def test_the_robot_runtime_loads_none_of_the_api_and_none_of_its_libraries():
    """The runtime imports what it runs; the API's modules and the libraries of the results'
    exports (pandas, xarray, matplotlib) and of the planners and sweeps stay out."""
    heavy = [
        "linewalk.running.sim.compare",
        "linewalk.running.planning.plan",
        "linewalk.running.sweep.cluster",
        "pandas",
        "xarray",
        "matplotlib",
        "casadi",
        "dask",
    ]
    code = (
        f"import sys, linewalk.edge.runtime.loop; print([m for m in {heavy!r} if m in sys.modules])"
    )
    assert _python(code) == "[]"


def _imports(path: Path) -> set[str]:
    """Every linewalk module ``path`` imports, at any level (functions, TYPE_CHECKING)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("linewalk"):
            found.add(node.module or "")
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("linewalk")}
    return found


def _module(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _reaches(graph: dict[str, set[str]], start: str, goal: str) -> bool:
    seen, todo = set(), [start]
    while todo:
        module = todo.pop()
        if module == goal:
            return True
        if module not in seen:
            seen.add(module)
            todo.extend(graph.get(module, ()))
    return False


def test_the_top_package_is_the_top_layer_and_in_no_import_cycle():
    """No module the top package names (its TYPE_CHECKING imports, the API) imports it back,
    directly or through others, and no module imports it at all: it is the layer above the
    command line, which takes the version from linewalk.core.version as the package does."""
    graph = {_module(p): _imports(p) for p in SRC.rglob("*.py")}
    api = graph["linewalk"]
    assert {"linewalk.running.sim.simulator", "linewalk.running.sweep.cluster"} <= api
    assert [m for m in api if _reaches(graph, m, "linewalk")] == []
    assert sorted(m for m, names in graph.items() if "linewalk" in names) == []
    assert "linewalk.core.version" in graph["linewalk.edge.cli.main"]


def test_the_cycle_check_sees_one():
    graph = {"linewalk": {"linewalk.a"}, "linewalk.a": {"linewalk.b"}, "linewalk.b": {"linewalk"}}
    assert _reaches(graph, "linewalk.a", "linewalk")
    assert not _reaches({"linewalk.a": {"linewalk.b"}}, "linewalk.a", "linewalk")


# ---------------------------------------------------------------- the trace's tables


def test_every_trace_column_has_a_unit_and_a_description_and_every_code_a_name():
    assert list(SIGNAL_DESCRIPTIONS) == list(SIGNAL_UNITS)
    assert all(text.strip() for text in SIGNAL_DESCRIPTIONS.values())
    for name in SIGNAL_UNITS:
        spelt = any(name.endswith(suffix) for suffix in UNIT_SUFFIXES)
        assert spelt or name in UNITLESS | set(CODE_NAMES) | {"binding"}, name
    for signal, names in CODE_NAMES.items():
        assert sorted(names) == list(range(len(names))), signal  # codes 0, 1, … in order
        assert SIGNAL_UNITS[signal] == ", ".join(f"{k} {v}" for k, v in sorted(names.items()))
    assert CODE_NAMES["mode_code"] == {0: "brake", 1: "servo", 2: "hold"}
    assert CODE_NAMES["escalation_code"][3] == "halting"


def test_the_docs_trace_page_holds_the_tables_the_code_has():
    """docs/api/trace.md's tables are what trace_tables.py generates from the code's tables
    (a drift fails here: `PYTHONPATH=src python docs/api/trace_tables.py` writes them again)."""
    import runpy

    tables = runpy.run_path(str(ROOT / "docs" / "api" / "trace_tables.py"))
    page = (ROOT / "docs" / "api" / "trace.md").read_text(encoding="utf-8")
    assert tables["with_tables"](page) == page
    for name, text in SIGNAL_DESCRIPTIONS.items():
        assert f"| `{name}` |" in page and text in page
    for signal, names in CODE_NAMES.items():
        for code, name in names.items():
            assert f"| `{signal}` | {code} | `{name}` |" in page
    drifted = page.replace("| `mode_code` | 1 | `servo` |", "| `mode_code` | 1 | `serv` |")
    assert tables["with_tables"](drifted) != drifted  # the check sees a drift


# ---------------------------------------------------------------- a run as a DataFrame


@pytest.fixture(scope="module")
def spur_run():
    """The steep spur: powered braking, a thermal stop and a halt, so every code shows."""
    return lw.simulate(lw.load_mission(EXAMPLES / "steep-spur.toml"), strategy="paper")


def test_simulate_to_dataframe_as_documented(spur_run):
    frame = spur_run.to_dataframe()
    assert list(frame.columns) == list(spur_run.signals)
    assert len(frame) == len(spur_run.signals["time_s"])
    np.testing.assert_array_equal(frame["time_s"], spur_run.signals["time_s"])
    assert pd.api.types.is_integer_dtype(frame["span_index"])
    assert pd.api.types.is_string_dtype(frame["binding"])
    assert frame.attrs["signal_units"]["winding_temperature_front_c"] == "°C"
    for signal, names in CODE_NAMES.items():
        column = frame[signal]
        assert isinstance(column.dtype, pd.CategoricalDtype), signal
        assert list(column.cat.categories) == [names[k] for k in sorted(names)]
        # each name stands where its code was recorded
        np.testing.assert_array_equal(column.cat.codes, spur_run.signals[signal].astype(int))
    seen = {signal: set(frame[signal].astype(str)) for signal in CODE_NAMES}
    assert {"brake", "servo", "hold"} <= seen["mode_code"]
    assert {"run", "stopping", "holding"} <= seen["safety_code"]
    assert {"nominal", "powered_braking", "halting"} <= seen["escalation_code"]
    # the escalation is ordered mildest first
    assert (frame["escalation_code"] >= "powered_braking").sum() == np.sum(
        spur_run.signals["escalation_code"] >= 2
    )
    codes = spur_run.to_dataframe(code_names=False)
    assert all(pd.api.types.is_integer_dtype(codes[s]) for s in CODE_NAMES)


def test_simulate_to_xarray_along_time_and_position(spur_run):
    pytest.importorskip("xarray")
    data = spur_run.to_xarray()
    assert data.sizes == {"time_s": len(spur_run.signals["time_s"])}
    assert set(data.data_vars) | set(data.coords) == set(spur_run.signals)
    assert data["winding_temperature_rear_c"].attrs["units"] == "°C"
    assert data["state_of_charge"].attrs["units"] == "1"
    flags = data["escalation_code"].attrs
    assert flags["flag_values"] == [0, 1, 2, 3]
    assert flags["flag_meanings"] == "nominal above_rating powered_braking halting"
    along = data.swap_dims(time_s="position_m")
    assert along["speed_m_per_s"].dims == ("position_m",)
    assert data.attrs["strategy"] == "paper"
    np.testing.assert_array_equal(data["position_m"], spur_run.signals["position_m"])


# ---------------------------------------------------------------- compare, check, plan, sweep


@pytest.fixture(scope="module")
def small_mission(tmp_path_factory):
    """Two spans, down 40 m and up 10 m: a few minutes of mission time."""
    from conftest import make_mission

    folder = tmp_path_factory.mktemp("small")
    return make_mission(folder, [("A", 400.0, 300.0), ("B", 300.0, 260.0), ("C", None, 270.0)])


def test_compare_runs_each_strategy_and_tabulates_them(small_mission):
    runs = lw.compare(small_mission, ["baseline", "paper"], step_s=1.0)
    assert list(runs) == ["baseline", "paper"] and len(runs) == 2
    assert runs.ambient_c == 25.0 and runs.mission == "test"
    frame = runs.to_dataframe()
    assert list(frame.index) == ["baseline", "paper"] and frame.index.name == "strategy"
    for name in runs:
        summary = runs[name].summary()
        assert runs[name].metadata["strategy"] == name
        assert frame.loc[name, "energy_to_battery_wh"] == summary["energy_to_battery_wh"]
        assert frame.loc[name, "mission_time_s"] == summary["mission_time_s"]
    assert frame["completed"].all()


def test_compare_refuses_a_misspelt_or_repeated_strategy_before_it_runs(small_mission, monkeypatch):
    import linewalk.running.sim.compare as module

    def no_run(*args, **kwargs):
        raise AssertionError("ran a strategy before checking the names")

    monkeypatch.setattr(module, "simulate", no_run)
    with pytest.raises(ParameterError, match="did you mean 'baseline'"):
        lw.compare(small_mission, ["servo", "basline"])
    with pytest.raises(ParameterError, match="paper named twice"):
        lw.compare(small_mission, ["paper", "servo", "paper"])
    with pytest.raises(ParameterError, match="at least one strategy"):
        lw.compare(small_mission, [])
    with pytest.raises(ParameterError, match="ambient_temperature_c"):
        lw.compare(small_mission, ["paper"], ambient_c=300.0)
    # a strategy whose library is not installed (the lean demo install has no CasADi)
    find_spec = module.importlib.util.find_spec
    monkeypatch.setattr(
        module.importlib.util,
        "find_spec",
        lambda name, *args: None if name == "casadi" else find_spec(name, *args),
    )
    with pytest.raises(ParameterError, match=r"needs casadi.*\[planning\].*--strategies paper"):
        lw.compare(small_mission, ["paper", "offline-optimum"])


def test_check_to_dataframe_lists_the_stretches():
    check = lw.check(lw.load_mission(EXAMPLES / "steep-spur.toml"))
    frame = check.to_dataframe()
    assert len(frame) == len(check.stretches)
    assert list(frame["kind"].astype(str)) == [s.kind for s in check.stretches]
    assert isinstance(frame["kind"].dtype, pd.CategoricalDtype)
    assert list(frame["start_m"]) == [s.start_m for s in check.stretches]
    assert {"start_m", "end_m", "span", "reason", "reached", "force_needed_n"} <= set(frame)
    assert check.exit_code == 4 and frame["kind"].astype(str).iloc[-1] == "cannot_proceed"


def test_plan_to_dataframe_is_the_plans_csv(small_mission):
    pytest.importorskip("casadi")
    plan = lw.plan(small_mission, grid_m=25.0)
    assert plan.feasible and plan.status.startswith("optimal")
    assert plan.optimum is not None
    frame = plan.to_dataframe()
    assert list(frame.columns) == list(plan.optimum.to_columns())
    np.testing.assert_array_equal(frame["position_m"], plan.optimum.position_m)
    summary = plan.summary()
    assert summary["feasible"] is True and summary["energy_to_battery_wh"] > 0.0
    assert plan.to_dict()["check"]["strategy"] == "offline-optimum"
    if importlib.util.find_spec("xarray") is not None:
        data = plan.to_xarray()
        assert data["winding_temperature_front_c"].dims == ("position_m",)


def test_plan_checks_its_arguments_as_the_mission_file_is_checked(small_mission):
    with pytest.raises(ParameterError, match="temperature_difference_bound_k"):
        lw.plan(small_mission, bound_k=-1.0)
    with pytest.raises(ParameterError, match="grid_m"):
        lw.plan(small_mission, grid_m=0.0)


def test_plan_with_nothing_to_plan_says_so(tmp_path):
    from conftest import make_mission

    steep = make_mission(tmp_path, [("A", 300.0, 400.0), ("B", None, 240.0)], line_model="unloaded")
    plan = lw.plan(steep, grid_m=20.0)
    assert plan.optimum is None and not plan.feasible
    assert plan.summary() == {"status": plan.status, "feasible": False}
    with pytest.raises(ValueError, match="cannot leave the first tower"):
        plan.to_dataframe()


def test_a_sweeps_result_reads_its_dataset(tmp_path):
    pytest.importorskip("pyarrow")
    from linewalk.running.sweep.cluster import SweepRun
    from linewalk.running.sweep.store import SweepStore

    store = SweepStore(tmp_path)
    for i, strategy in enumerate(("paper", "baseline")):
        scenario = {"scenario_id": f"s{i}", "strategy": strategy, "status": "ok"}
        store.add(scenario, [{"scenario_id": f"s{i}", "strategy": strategy, "span": 0}], [], None)
    store.flush()
    run = SweepRun(2, 0, 2, 0, 1.0, ("s0", "s1"), tmp_path)
    scenarios = run.to_dataframe()
    assert sorted(scenarios["scenario_id"]) == ["s0", "s1"]
    assert len(run.to_dataframe("spans")) == 2
    with pytest.raises(ParameterError, match="did you mean 'spans'"):
        run.to_dataframe("span")
