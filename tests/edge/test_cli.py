"""End-to-end tests of the command line, run in-process on the reference mission (no mocks).

Each mission run uses a 1 s step to stay quick; the checks are on the files written, the exit
codes and the messages a user sees for bad input.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from linewalk.core.drivetrain import motor_unit
from linewalk.core.models import thermal
from linewalk.core.params import presets
from linewalk.core.params.mission import STRATEGIES
from linewalk.edge.cli.main import main

EXAMPLES = Path(__file__).parents[2] / "examples"
MISSION = EXAMPLES / "reference-114-119.toml"
FAST = ["--step-s", "1.0", "--no-progress"]
REQUIRED_SUMMARY_KEYS = (
    "peak_winding_temperature_front_c",
    "peak_winding_temperature_rear_c",
    "max_abs_winding_temperature_difference_k",
    "final_abs_winding_temperature_difference_k",
    "energy_to_battery_wh",
    "energy_dissipated_brake_resistor_wh",
    "thermal_stop_count",
    "thermal_stop_time_s",
    "mission_time_s",
    "energy_audit_residual_percent",
)


def _mission_copy(tmp_path: Path, old: str = "", new: str = "") -> Path:
    """A copy of the reference mission (and its ledger) with one text replacement."""
    text = MISSION.read_text(encoding="utf-8")
    if old:
        assert old in text
        text = text.replace(old, new, 1)
    shutil.copy(EXAMPLES / "reference-114-119-towers.csv", tmp_path)
    path = tmp_path / "mission.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _assert_clean_error(capsys: pytest.CaptureFixture[str], *fragments: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    return err


# ---------------------------------------------------------------- simulate / compare


@pytest.mark.slow
def test_simulate_writes_run_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["simulate", str(MISSION), "--strategy", "paper", "--out", str(out), *FAST]) == 0
    for name in (
        "trace.csv",
        "trace.parquet",
        "summary.json",
        "events.json",
        "audit.json",
        "temperatures.png",
        "controls.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert (out / "temperatures.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    summary = doc["summary"]
    for key in REQUIRED_SUMMARY_KEYS:
        assert math.isfinite(summary[key]), key
    assert summary["strategy"] == "paper" and summary["step_s"] == 1.0
    assert summary["completed"] is True
    csv = pd.read_csv(out / "trace.csv")
    parquet = pd.read_parquet(out / "trace.parquet")
    assert csv.shape == parquet.shape
    assert list(csv.columns) == list(parquet.columns)
    assert csv["time_s"].iloc[-1] == pytest.approx(summary["mission_time_s"])
    printed = capsys.readouterr().out
    assert "strategy 'paper'" in printed and "completed" in printed


def test_simulate_no_plots_and_ambient_override(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                str(MISSION),
                "--strategy",
                "servo",
                "--out",
                str(out),
                "--ambient-c",
                "10",
                "--no-plots",
                *FAST,
            ]
        )
        == 0
    )
    assert not (out / "temperatures.png").exists()
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))["summary"]
    assert summary["ambient_temperature_c"] == 10.0


@pytest.mark.slow
def test_compare_writes_a_row_per_strategy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", str(MISSION), "--out", str(out), *FAST]) == 0
    for strategy in STRATEGIES:
        assert (out / strategy / "summary.json").exists()
        assert (out / strategy / "temperatures.png").exists()
    assert (out / "compare.png").stat().st_size > 0
    table = (out / "comparison.md").read_text(encoding="utf-8")
    rows = [line for line in table.splitlines() if line.startswith("| ")]
    assert [r.split("|")[1].strip() for r in rows[1:]] == list(STRATEGIES)
    doc = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    assert len(doc["strategies"]) == len(STRATEGIES) == 5
    # the paper's strategy keeps the difference below the unbalanced baseline's
    by_name = {row["strategy"]: row for row in doc["strategies"]}
    assert (
        by_name["paper"]["max_abs_winding_temperature_difference_k"]
        < by_name["baseline"]["max_abs_winding_temperature_difference_k"]
    )
    printed = capsys.readouterr().out
    assert (
        sum(line.startswith("| ") for line in printed.splitlines()) == len(STRATEGIES) + 1
    )  # header + a row each


# ---------------------------------------------------------------- motor curves


def test_derating_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "der"
    assert (
        main(
            [
                "derating",
                "--motor",
                "re40-148877",
                "--out",
                str(out),
                "--mounting-factor",
                "1.0",
                "--mounting-factor",
                "0.5",
            ]
        )
        == 0
    )
    assert (out / "derating.png").stat().st_size > 0
    table = pd.read_csv(out / "derating.csv")
    for column in (
        "ambient_temperature_c",
        "rated_current_a",
        "rated_torque_n_m",
        "k_a",
        "k_m",
        "housing_ambient_thermal_resistance_factor",
    ):
        assert column in table
    ref = table[table["housing_ambient_thermal_resistance_factor"] == 1.0]
    assert (
        ref["ambient_temperature_c"].min() == -30.0 and ref["ambient_temperature_c"].max() == 140.0
    )
    at25 = ref[ref["ambient_temperature_c"] == 25.0]
    assert abs(float(at25["k_a"].iloc[0]) - 1.0) < 1e-9
    k_a = ref["k_a"].to_numpy()
    assert np.all(np.diff(k_a[k_a > 0.0]) < 0.0)
    assert set(table["housing_ambient_thermal_resistance_factor"]) == {1.0, 0.5}
    printed = capsys.readouterr().out
    assert "datasheet residual" in printed and "3.1700 A" in printed


def test_heating_csv_approaches_steady_state(tmp_path: Path) -> None:
    out = tmp_path / "heat"
    current, ambient = 3.0, 25.0
    assert (
        main(
            [
                "heating",
                "--motor",
                "re40-148877",
                "--out",
                str(out),
                "--current-a",
                str(current),
                "--current-a",
                "7",
                "--ambient-c",
                str(ambient),
                "--duration-s",
                "20000",
                "--step-s",
                "10",
            ]
        )
        == 0
    )
    assert (out / "heating.png").stat().st_size > 0
    table = pd.read_csv(out / "heating.csv")
    motor = presets.load("motor", "re40-148877")
    net = motor_unit(motor).thermal
    p0 = motor.friction_torque_n_m * motor.nominal_speed_rad_per_s
    steady = thermal.steady_state(net, current, ambient, p0)
    assert steady is not None
    rows = table[table["current_a"] == current]
    assert rows["time_s"].iloc[-1] == 20000.0
    assert abs(rows["winding_temperature_c"].iloc[-1] - steady[0]) < 0.5
    runaway = table[table["current_a"] == 7.0]
    assert net.runaway_current_a() < 7.0
    assert runaway["runaway"].all()


def test_heating_above_the_runaway_current_stops_where_the_winding_reaches_its_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """20 A and 42 A (beyond the 5.9 A runaway current) once printed NaN or a 190-digit
    temperature: the curve now ends at the time the winding reaches T_max, every value finite."""
    out = tmp_path / "heat"
    args = ["heating", "--motor", "re40-148877", "--out", str(out), "--no-plots"]
    assert main([*args, "--current-a", "20", "42", "3"]) == 0
    printed = capsys.readouterr().out
    assert "nan" not in printed and "runaway (no steady state), T_max 155 °C after" in printed
    table = pd.read_csv(out / "heating.csv")
    assert np.isfinite(table[["winding_temperature_c", "housing_temperature_c"]]).all().all()
    for current in (20.0, 42.0):
        rows = table[table["current_a"] == current]
        assert rows["runaway"].all() and rows["time_s"].iloc[-1] < 60.0
        assert rows["winding_temperature_c"].iloc[-1] == pytest.approx(155.0, abs=1e-6)
        assert rows["winding_temperature_c"].iloc[:-1].max() < 155.0
    assert table[table["current_a"] == 3.0]["time_s"].iloc[-1] == 7200.0  # not runaway: whole


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--current-a", "1e6"], "--current-a 1e+06 A: expected at most"),
        (["--current-a", "50"], "starting current U_N/R = 48 V / 1.13 Ω = 42.5 A"),
        (["--duration-s", "1e12"], "--duration-s 1e+12 s: expected at most 1e+06 s"),
        (["--step-s", "1e-9"], "--step-s 1e-09 s: expected at least 0.01 s"),
        (["--duration-s", "1e6", "--step-s", "1"], "1,000,000 samples per current"),
    ],
)
def test_heating_input_beyond_its_bounds_is_a_clear_error(tmp_path, capsys, flags, named):
    """Not an OverflowError in expm1 or a 3.6 TiB array: exit 2, one message."""
    args = ["heating", "--motor", "re40-148877", "--out", str(tmp_path / "h"), "--no-plots"]
    assert main([*args, *flags]) == 2
    _assert_clean_error(capsys, named)
    assert not (tmp_path / "h").exists()


@pytest.mark.parametrize(
    ("flag", "named"),
    [
        ("--irradiance-w-per-m2", "'1e9' W/m²: expected at most 1500 W/m²"),
        ("--wind-m-per-s", "'1e9' m/s: expected at most 60 m/s"),
    ],
)
@pytest.mark.parametrize("command", ["derating", "heating"])
def test_weather_flags_beyond_the_plausible_are_refused(tmp_path, capsys, command, flag, named):
    """--irradiance-w-per-m2 1e9 once gave exit 0 and every rating 0.00 A."""
    args = [command, "--motor", "re40-148877", "--out", str(tmp_path / "o"), "--no-plots"]
    assert main([*args, flag, "1e9"]) == 2
    _assert_clean_error(capsys, named)


def test_presets_lists_the_bundled_presets(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["presets"]) == 0
    printed = capsys.readouterr().out
    for name in presets.available("motor"):
        assert name in printed
    assert "robot:" in printed


# ---------------------------------------------------------------- bad input


def test_python_dash_m_linewalk_runs_the_command_line() -> None:
    import subprocess
    import sys

    import linewalk

    src = Path(linewalk.__file__).resolve().parents[1]  # the package under test
    done = subprocess.run(
        [sys.executable, "-m", "linewalk", "presets"],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": ""},
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "robot:" in done.stdout


def test_a_path_that_is_a_directory_or_an_output_in_the_way_is_one_clear_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Not "file not found" for a directory, nor a raw [Errno …]."""
    folder = tmp_path / "m.toml"
    folder.mkdir()
    assert main(["check", str(folder), "--out", str(tmp_path / "o")]) == 2
    err = _assert_clean_error(capsys, f"{folder}: is a directory (expected a file)")
    assert "Errno" not in err
    path = _mission_copy(tmp_path, 'ledger = "reference-114-119-towers.csv"', 'ledger = "."')
    assert main(["check", str(path), "--out", str(tmp_path / "o")]) == 2
    _assert_clean_error(capsys, "ledger = '.': is a directory: ")
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    args = ["heating", "--motor", "re40-148877", "--no-plots", "--out"]
    assert main([*args, str(blocker)]) == 2
    err = _assert_clean_error(
        capsys, f"--out {blocker}: cannot write the output there: {blocker}: a file is in the way"
    )
    assert "Errno" not in err
    assert main([*args, str(blocker / "sub")]) == 2
    _assert_clean_error(capsys, "a part of the path is a file, not a directory")


def test_misspelt_mission_key_exits_2_with_suggestion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _mission_copy(tmp_path, "ambient_temperature_c =", "ambient_temprature_c =")
    code = main(["simulate", str(path), "--out", str(tmp_path / "out"), *FAST])
    assert code == 2
    _assert_clean_error(capsys, "ambient_temprature_c", "did you mean 'ambient_temperature_c'")
    assert not (tmp_path / "out").exists()


def test_unknown_strategy_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["simulate", str(MISSION), "--strategy", "papr", "--out", str(tmp_path), *FAST]) == 2
    )
    _assert_clean_error(capsys, "did you mean 'paper'")
    assert (
        main(
            [
                "compare",
                str(MISSION),
                "--strategies",
                "servo,basline",
                "--out",
                str(tmp_path / "c"),
                *FAST,
            ]
        )
        == 2
    )
    _assert_clean_error(capsys, "did you mean 'baseline'")
    assert not (tmp_path / "c" / "servo").exists()  # refused before running anything


def test_missing_file_and_broken_ledger_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", str(tmp_path / "nope.toml"), "--out", str(tmp_path), *FAST]) == 2
    _assert_clean_error(capsys, "nope.toml")
    path = _mission_copy(tmp_path)
    ledger = tmp_path / "reference-114-119-towers.csv"
    ledger.write_text(
        ledger.read_text(encoding="utf-8").replace("tower_id,", "towr_id,"), encoding="utf-8"
    )
    assert main(["simulate", str(path), "--out", str(tmp_path / "o"), *FAST]) == 2
    _assert_clean_error(capsys, "tower_id")


def test_bad_motor_and_bad_numbers_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["derating", "--motor", "re40-14887", "--out", str(tmp_path)]) == 2
    _assert_clean_error(capsys, "did you mean 're40-148877'")
    assert (
        main(["heating", "--motor", "re40-148877", "--out", str(tmp_path), "--duration-s", "-5"])
        == 2
    )
    _assert_clean_error(capsys, "--duration-s")
    assert main(["simulate", str(MISSION), "--out", str(tmp_path), "--step-s", "nan"]) == 2
    _assert_clean_error(capsys, "--step-s")


def test_help_and_missing_command() -> None:
    assert main(["--help"]) == 0
    assert main([]) == 2


def test_simulate_with_the_observer(tmp_path):
    """--estimator observer runs the same mission with the Kalman observer."""
    out = tmp_path / "obs"
    code = main(
        [
            "simulate",
            str(MISSION),
            "--strategy",
            "paper",
            "--out",
            str(out),
            "--step-s",
            "1.0",
            "--estimator",
            "observer",
            "--no-plots",
            "--no-progress",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metadata"]["estimator"] == "WindingObserver"
    assert main(["simulate", str(MISSION), "--out", str(out), "--estimator", "kalman"]) == 2


@pytest.mark.slow
def test_plan_prints_the_offline_optimum(tmp_path, capsys):
    code = main(["plan", str(MISSION), "--out", str(tmp_path), "--grid-m", "20"])
    assert code == 0
    summary = json.loads((tmp_path / "plan.json").read_text())
    assert summary["solver_status"] == "Solve_Succeeded"
    assert 0.0 < summary["energy_to_battery_wh"] < 5.0
    assert summary["max_abs_winding_temperature_difference_k"] <= 2.0 + 1e-3
    assert (tmp_path / "plan.csv").read_text().startswith("position_m")
    assert "energy_to_battery_wh" in capsys.readouterr().out


def test_plan_names_the_stretches_beyond_the_robot(tmp_path, capsys):
    """A 160 m drop over 300 m (about 31° at the top): no braking means of the default robot
    holds it. `plan` says where and why (the check before departure) and that nothing can be
    planned: the robot cannot leave the first tower (exit 4)."""
    from conftest import make_mission

    make_mission(tmp_path, [("A", 300.0, 400.0), ("B", None, 240.0)])  # writes towers.csv
    path = tmp_path / "steep.toml"
    path.write_text(
        'name = "steep"\nledger = "towers.csv"\nambient_temperature_c = 25.0\n'
        'line_model = "unloaded"\n',  # the figures below are the ledger catenary's
        encoding="utf-8",
    )
    code = main(["plan", str(path), "--out", str(tmp_path / "plan"), "--grid-m", "20"])
    captured = capsys.readouterr()
    assert code == 4
    line = next(x for x in captured.out.splitlines() if "cannot_proceed" in x)
    # the whole span: even its 25.6° foot needs more than the amplifiers' 176 N with their
    # own split (in proportion to the normal loads, braking loads the rear: it saturates first)
    assert "0-340 m" in line and "#A-#B" in line and "descent of 30.8°" in line
    assert "the servo amplifiers (or adhesion) give at most 176 N" in line
    assert "cannot leave the first tower" in captured.err


def test_plan_with_a_slack_on_a_hard_limit_is_infeasible(tmp_path, capsys):
    """A climb the amplifiers can do but whose winding heats beyond its limit before the top:
    the optimum can only hold it with a slack on the thermal limit. `plan` reports the plan as
    infeasible with where and by how much, and exits 4 (before, it said Solve_Succeeded)."""
    from conftest import make_mission

    robot = tmp_path / "robot.toml"
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    robot.write_text(base.replace("mass_kg = 40.0", "mass_kg = 52.0"))
    make_mission(tmp_path, [("A", 1200.0, 100.0), ("B", None, 300.0)])
    path = tmp_path / "hot.toml"
    path.write_text(
        'name = "hot climb"\nledger = "towers.csv"\nrobot = "robot.toml"\n'
        "ambient_temperature_c = 45.0\n",
        encoding="utf-8",
    )
    code = main(["plan", str(path), "--out", str(tmp_path / "plan"), "--grid-m", "20"])
    captured = capsys.readouterr()
    plan = json.loads((tmp_path / "plan" / "plan.json").read_text())
    assert code == 4 and plan["feasible"] is False
    assert plan["status"].startswith("infeasible: ")
    assert any(
        "a winding or housing limit exceeded by up to" in x and "#A-#B" in x
        for x in plan["infeasible"]
    )
    assert "the plan is not feasible" in captured.err


def test_bad_input_gaps_are_one_message_and_exit_2(tmp_path, capsys):
    """A quoted number is an error, not silently a number; a mission or ledger that is not
    UTF-8 is one message naming the file and the byte, exit 2, no traceback (issue 9)."""
    shutil.copy(EXAMPLES / "reference-114-119-towers.csv", tmp_path / "towers.csv")
    quoted = tmp_path / "quoted.toml"
    quoted.write_text(
        'name = "q"\nledger = "towers.csv"\nambient_temperature_c = "25"\n', encoding="utf-8"
    )
    assert main(["check", str(quoted)]) == 2
    err = capsys.readouterr().err
    assert "ambient_temperature_c = '25' °C" in err and "without quotes" in err
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'name = "caf\xe9"\nledger = "towers.csv"\nambient_temperature_c = 25\n')
    assert main(["simulate", str(latin), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{latin}: not UTF-8 text: byte 0xe9 at line 1" in err and "Traceback" not in err
    raw = (tmp_path / "towers.csv").read_bytes().replace(b"Tower ledger", b"Tower ledger \xe9", 1)
    (tmp_path / "latin-towers.csv").write_bytes(raw)
    mission = tmp_path / "m.toml"
    mission.write_text(
        'name = "m"\nledger = "latin-towers.csv"\nambient_temperature_c = 25\n', encoding="utf-8"
    )
    assert main(["check", str(mission)]) == 2
    assert "latin-towers.csv: not UTF-8 text: byte 0xe9 at line 1" in capsys.readouterr().err


@pytest.mark.slow
def test_check_exit_codes_and_json(tmp_path, capsys):
    """`linewalk check`: 0 on the reference mission (the top of #115-#116 needs unpowered
    braking beyond the rating: the windings' bound there stays below the temperature from which
    it would need powered braking), 4 where a climb is beyond the drives, check.json with the
    stretches."""
    assert (
        main(["check", str(EXAMPLES / "reference-114-119.toml"), "--out", str(tmp_path / "ref")])
        == 0
    )
    data = json.loads((tmp_path / "ref" / "check.json").read_text())
    assert data["feasible"] is True and data["exit_code"] == 0
    kinds = {s["kind"] for s in data["stretches"]}
    assert kinds == {"above_rating"}
    (top,) = data["stretches"]
    assert top["winding_bound_c"] < top["powered_from_winding_c"] < 155.0
    for s in data["stretches"]:
        assert {"start_m", "end_m", "span", "kind", "reason"} <= set(s)
    from conftest import make_mission

    make_mission(tmp_path, [("A", 500.0, 100.0), ("B", None, 200.0)])
    robot = tmp_path / "robot.toml"
    from linewalk.core.params import presets

    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    robot.write_text(base.replace("mass_kg = 40.0", "mass_kg = 55.0"))
    steep = tmp_path / "steep.toml"
    steep.write_text(
        'name = "s"\nledger = "towers.csv"\nrobot = "robot.toml"\nambient_temperature_c = 25.0\n',
        encoding="utf-8",
    )
    assert main(["check", str(steep), "--out", str(tmp_path / "steep")]) == 4
    out = capsys.readouterr().out
    assert "cannot_proceed" in out and "climb of" in out and "verdict: not feasible" in out
    data = json.loads((tmp_path / "steep" / "check.json").read_text())
    assert data["feasible"] is False


@pytest.mark.slow
def test_check_late_s_sets_how_late_the_forecast_allows(tmp_path, capsys):
    """`linewalk check --late-s`: with a [weather] forecast the twin runs in the worst over the
    given lateness (0: the forecast as it is), which can only make it hotter; a negative value
    is refused naming the flag."""
    hot = str(EXAMPLES / "reference-hot-day.toml")
    runs = {}
    for late in ("0", None):
        out = tmp_path / f"late-{late}"
        argv = ["check", hot, "--out", str(out), "--no-plots"]
        main([*argv, "--late-s", late] if late is not None else argv)
        runs[late] = json.loads((out / "check.json").read_text())["prediction"]
    printed = capsys.readouterr().out
    assert runs["0"]["forecast_lateness_s"] == 0.0
    assert runs[None]["forecast_lateness_s"] > 1000.0  # the expected time's stop allowance
    assert "up to 0 s later (--late-s)" in printed
    for side in ("front", "rear"):
        key = f"peak_housing_temperature_{side}_c"
        assert runs[None][key] >= runs["0"][key]
    assert main(["check", hot, "--late-s", "-5"]) == 2
    assert "argument --late-s: '-5' must not be negative" in capsys.readouterr().err


def test_check_an_ambient_at_the_encoder_limit_is_not_feasible(tmp_path, capsys):
    """Air at or above the robot's encoder limit: the flanges cannot be kept below it, whatever
    the supervisor does; `check` says so (exit 4), naming the ambient and the limit."""
    from conftest import write_ledger

    write_ledger(tmp_path, [("A", 300.0, 100.0), ("B", None, 110.0)])
    base = (Path(presets.__file__).parent / "presets" / "robot-default.toml").read_text()
    old = "encoder_max_temperature_c = 85.0"
    assert old in base
    (tmp_path / "robot.toml").write_text(base.replace(old, "encoder_max_temperature_c = 55.0"))
    mission = tmp_path / "hot.toml"
    mission.write_text(
        'name = "hot"\nledger = "towers.csv"\nrobot = "robot.toml"\nambient_temperature_c = 56.0\n'
        'line_model = "unloaded"\n[simulation]\nmax_time_s = 600.0\n'
        "[safety]\nflange_stop_c = 50.0\nflange_resume_c = 45.0\n",
        encoding="utf-8",
    )
    assert main(["check", str(mission), "--out", str(tmp_path / "o")]) == 4
    out = capsys.readouterr().out
    assert "encoder_limit" in out and "verdict: not feasible" in out
    assert "ambient 56 °C is at or above the robot's encoder limit" in out
    assert "encoder_max_temperature_c = 55 °C" in out


def test_check_calls_a_twin_run_past_the_encoder_limit_not_feasible(tmp_path):
    """Whatever lets the flanges pass the encoder (here a robot record changed after the
    mission was built, as a programmatic override may), the check does not pass it: the twin
    run's encoder_limit_exceeded is an "encoder_limit" stretch and the verdict is 4."""
    import dataclasses

    from conftest import make_mission

    from linewalk.running.planning.check import EXIT_NOT_FEASIBLE, check_mission

    mission = make_mission(tmp_path, [("A", 500.0, 300.0), ("B", 500.0, 250.0), ("C", None, 300.0)])
    robot = mission.robot.model_copy(update={"encoder_max_temperature_c": 30.0})
    result = check_mission(dataclasses.replace(mission, robot=robot))
    (stretch,) = result.of_kind("encoder_limit")
    assert "reaches the robot's encoder limit (encoder_max_temperature_c = 30 °C)" in stretch.reason
    assert stretch.reason.startswith(("front flange", "rear flange"))
    assert result.exit_code == EXIT_NOT_FEASIBLE and not result.feasible


def test_simulate_with_plant_robot_names_both_robots(tmp_path: Path) -> None:
    """``--plant-robot FILE``: the twin's plant is that robot, the controller the mission's."""
    robot = presets.load("robot", "default").model_dump(exclude_none=True)
    robot["name"] = "the robot as it is"
    robot["estimates"] = list(robot["estimates"])
    path = tmp_path / "real-robot.toml"
    path.write_text(presets.dump_toml(robot), encoding="utf-8")
    out = tmp_path / "run"
    argv = ["simulate", str(MISSION), "--out", str(out), "--plant-robot", str(path), "--no-plots"]
    assert main([*argv, *FAST]) == 0
    metadata = json.loads((out / "summary.json").read_text(encoding="utf-8"))["metadata"]
    assert metadata["plant_robot"].startswith("the robot as it is")
    assert metadata["robot"] == "default two-wheel ground-wire robot"
    assert main(["check", str(MISSION), "--plant-robot", str(tmp_path / "none.toml")]) != 0
