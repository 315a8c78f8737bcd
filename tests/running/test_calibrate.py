"""Calibration from logs (issue 13): the replay is the plant's step, the fit recovers known
parameters and says what it cannot see, bad logs are named, and the fitted robot loads."""

from __future__ import annotations

import dataclasses
import json
import math
import random

import numpy as np
import pytest
from conftest import make_mission

from linewalk.core.mission import mission_from_dict
from linewalk.core.models import sensors, thermal
from linewalk.core.models.sensors import quantise
from linewalk.edge.cli.main import main
from linewalk.running.calibrate import (
    IDENTIFIED,
    LogError,
    LogTable,
    Segment,
    ThermalValues,
    calibrate,
    fit_motor,
    motor_report,
    segment,
    write_calibration,
)
from linewalk.running.calibrate import model as model_mod
from linewalk.running.calibrate.model import NAMES, replay, slow_time_constant_s, unit_for
from linewalk.running.calibrate.signals import MotorSignals, sample_rows
from linewalk.running.sim.simulator import simulate

ROWS = [("A", 500.0, 300.0), ("B", 500.0, 250.0), ("C", None, 300.0)]
FACTORS = np.array([1.15, 0.85, 1.2, 0.8, 1.25])  # truth / datasheet, in the order of NAMES


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """A descent and a climb at 25 °C (about 2 800 s), the paper's strategy, default robot."""
    folder = tmp_path_factory.mktemp("short")
    mission = make_mission(folder, ROWS)
    return mission, simulate(mission, "paper")


def _table(result, source="trace", ambient=25.0) -> LogTable:
    return LogTable(source, dict(result.signals), ambient)


# ----------------------------------------------------------------------------- replay
def test_replay_is_the_plants_step_and_lag(short, monkeypatch):
    """Replayed with the simulator's own parameters, the log's currents and speeds give the
    plant's winding and housing temperatures (to rounding; the last step, where the position is
    clamped at the end of the line, is left out), through models.thermal.step itself."""
    mission, result = short
    seg = segment(_table(result), mission.drivetrain())
    for motor, datasheet in (("front", mission.front_motor), ("rear", mission.rear_motor)):
        unit = unit_for(ThermalValues.of_motor(datasheet, 1.0), datasheet, 1.0)
        run = replay(unit, seg, seg.motors[motor], 25.0, 10.0)
        for node in ("winding", "housing"):
            true = result.signals[f"{node}_temperature_{motor}_c"]
            assert np.max(np.abs(getattr(run, f"{node}_c")[:-1] - true[:-1])) < 1e-9
    assert model_mod.lag_update is sensors.lag_update
    assert model_mod.thermal is thermal
    calls = []
    original = thermal.step

    def spy(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(thermal, "step", spy)
    replay(unit, seg, seg.motors["front"], 25.0, 10.0)
    assert len(calls) == len(seg.time_s) - 1


def test_sample_rows_follow_the_plants_schedule():
    """0.5 s steps, 1 s period, from t = 0: the plant samples at 0.5 s (next = max(0 + 1, 0.5)
    = 1 s), then at 1, 2, 3 and 4 s."""
    t = np.arange(0.0, 4.01, 0.5)
    keep = sample_rows(t, np.ones_like(t), 1.0)
    assert list(t[keep]) == [0.5, 1.0, 2.0, 3.0, 4.0]
    readings = np.ones_like(t)
    readings[2] = math.nan  # a missing reading is not kept, and does not shift the schedule
    assert list(t[sample_rows(t, readings, 1.0)]) == [0.5, 2.0, 3.0, 4.0]


# ----------------------------------------------------------------------------- fit
def _synthetic(datasheet, thermometer: bool, seed: int = 3) -> tuple[Segment, ThermalValues]:
    """A 6 000 s log at 1 s steps: current steps of 0-5 A, speeds of 0-150 rad/s and holds;
    readings from the true network with the default sensor's noise and resolution."""
    rng = random.Random(seed)
    n = 6001
    time = np.arange(n, dtype=float)
    current = np.zeros(n)
    speed = np.zeros(n)
    for start in range(0, n, 500):
        level = (0.0, 3.0, 1.0, 5.0, 0.5, 4.0)[(start // 500) % 6]
        current[start : start + 400] = level
        speed[start : start + 400] = (0.0, 60.0, 150.0, 80.0, 120.0, 40.0)[(start // 500) % 6]
    truth = ThermalValues.from_array(ThermalValues.of_motor(datasheet, 1.0).as_array() * FACTORS)
    blank = np.full(n, np.nan)
    signals = MotorSignals(current**2, speed, blank, blank)
    seg = Segment("synthetic", time, np.full(n, 30.0), {"front": signals, "rear": signals})
    run = replay(unit_for(truth, datasheet, 1.0), seg, signals, 30.0, 10.0)
    flange = np.array([quantise(v + rng.gauss(0.0, 0.1), 0.0625) for v in run.flange_c])
    flange[0] = math.nan
    winding = blank.copy()
    if thermometer:  # every 10 s while the current is off
        off = np.flatnonzero((current == 0.0) & (time % 10.0 == 0.0))
        winding[off] = run.winding_c[off] + np.array([rng.gauss(0.0, 0.3) for _ in off])
    signals = MotorSignals(current**2, speed, flange, winding)
    return Segment("synthetic", time, seg.ambient_c, {"front": signals, "rear": signals}), truth


@pytest.mark.slow
@pytest.mark.parametrize("thermometer", [False, True])
def test_fit_recovers_known_parameters(short, thermometer):
    """Known parameters 15-25 % off the datasheet: every parameter the report calls identified
    is within 3 % of the truth and inside its 95 % interval; the flange alone pins R_th2, C_s and
    I_0; the winding thermometer in the holds pins R_th1 and C_w too."""
    mission, _ = short
    datasheet = mission.front_motor
    seg, truth = _synthetic(datasheet, thermometer)
    fit = fit_motor("front", [seg], datasheet, 1.0, mission.robot.flange_sensor, 0.3)
    report = motor_report(fit, slow_time_constant_s(unit_for(fit.prior, datasheet, 1.0)))
    assert 0.8 < fit.chi2_reduced < 1.2
    for p, t in zip(report.parameters, truth.as_array(), strict=True):
        if p.status == IDENTIFIED:
            assert p.value == pytest.approx(t, rel=0.03), p.name
            assert p.interval95[0] <= t <= p.interval95[1], p.name
    pinned = set(report.identified)
    assert {"housing_ambient_resistance_k_per_w", "housing_capacity_j_per_k"} <= pinned
    assert "no_load_current_a" in pinned
    if thermometer:
        assert set(NAMES) == pinned


def test_a_flat_short_log_says_so(short):
    """Ten minutes at rest: the report warns 'too flat' and 'too short' and calls nothing
    identified; the values stay at the datasheet's (the prior), not a confident number."""
    mission, _ = short
    n = 601
    blank = np.full(n, np.nan)
    rng = random.Random(1)
    flange = np.array([quantise(25.0 + rng.gauss(0.0, 0.1), 0.0625) for _ in range(n)])
    signals = MotorSignals(np.zeros(n), np.zeros(n), flange, blank)
    seg = Segment("flat", np.arange(n, dtype=float), np.full(n, 25.0), {"front": signals})
    fit = fit_motor("front", [seg], mission.front_motor, 1.0, mission.robot.flange_sensor)
    report = motor_report(fit, 900.0)
    text = " ".join(report.warnings)
    assert "too flat" in text and "too short" in text
    assert report.identified == ()
    for p in report.parameters:
        assert p.value == pytest.approx(p.datasheet, rel=0.02)
        assert p.interval95[1] / p.interval95[0] > 1.5  # a wide interval, not a number


# ----------------------------------------------------------------------------- bad input
def test_missing_signals_are_named(short):
    mission, result = short
    cols = dict(result.signals)
    for name in ("measured_flange_temperature_rear_c", "current_rms_front_a", "current_front_a"):
        cols.pop(name)
    with pytest.raises(LogError) as error:
        segment(LogTable("log.csv", cols, None), mission.drivetrain())
    text = str(error.value)
    assert "log.csv: missing signals" in text
    assert "measured_flange_temperature_rear_c [°C]" in text
    assert "current_rms_front_a [A]" in text
    assert "ambient_temperature_c [°C] (or give it: --ambient-c)" in text
    assert "rear" not in text.split("current_rms_front_a")[1].split(";")[0]


def test_times_must_increase(short):
    mission, result = short
    cols = dict(result.signals)
    cols["time_s"] = cols["time_s"].copy()
    cols["time_s"][5] = cols["time_s"][4]
    with pytest.raises(LogError, match=r"row 5: time_s = 2.0 s after 2.0 s"):
        segment(LogTable("x", cols, 25.0), mission.drivetrain())


@pytest.mark.parametrize(
    ("value", "named"),
    [
        (math.inf, "measured_flange_temperature_front_c = inf: expected a temperature"),
        (1e300, "measured_flange_temperature_front_c = 1e+300: expected a temperature within"),
        (-80.0, "= -80.0: expected a temperature within -60…300 °C or an empty cell"),
    ],
)
def test_a_non_finite_or_implausible_reading_is_refused(short, value, named):
    """inf was fitted silently, 1e300 ended in a traceback from the least-squares fit."""
    mission, result = short
    cols = dict(result.signals)
    cols["measured_flange_temperature_front_c"] = cols["measured_flange_temperature_front_c"].copy()
    cols["measured_flange_temperature_front_c"][7:] = value
    with pytest.raises(LogError) as error:
        segment(LogTable("log.csv", cols, None), mission.drivetrain(), 25.0)
    assert "log.csv: row 7: " in str(error.value) and named in str(error.value)


def test_an_infinite_current_is_refused(short):
    mission, result = short
    cols = dict(result.signals)
    cols["current_rms_rear_a"] = np.full_like(cols["current_rms_rear_a"], math.inf)
    with pytest.raises(LogError, match=r"row 0: current_rms_rear_a = inf: expected a finite"):
        segment(LogTable("log.csv", cols, None), mission.drivetrain(), 25.0)


def test_a_column_of_text_is_refused_not_read_as_no_readings(short, tmp_path, capsys):
    """A flange column all text once became all-empty: exit 0 and a robot file fitted to the
    other motor's readings. Now: exit 2 naming the column, the row and the text; no file."""
    pd = pytest.importorskip("pandas")
    _, result = short
    frame = pd.DataFrame({k: v for k, v in result.signals.items() if k != "binding"})
    frame["measured_flange_temperature_front_c"] = "hot"
    log = tmp_path / "text.csv"
    frame.to_csv(log, index=False)
    out = tmp_path / "fitted.toml"
    args = ["calibrate", str(log), "--robot", "default", "--out", str(out), "--ambient-c", "25"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "row 0: measured_flange_temperature_front_c = 'hot': expected a number" in err
    assert "Traceback" not in err and not out.exists()


def test_too_few_flange_readings_are_an_error_not_a_robot_file(short):
    _, result = short
    cols = {k: v[:8] for k, v in result.signals.items()}
    with pytest.raises(LogError) as error:
        calibrate([LogTable("log.csv", cols, 25.0)], "default")
    text = str(error.value)
    assert "usable measured_flange_temperature_front_c reading(s)" in text
    assert "expected at least 10 to fit the front motor; no robot file written" in text


# ----------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def true_run(tmp_path_factory):
    """The short mission on a robot whose motors are FACTORS off the datasheet."""
    folder = tmp_path_factory.mktemp("truth")
    mission = make_mission(folder, ROWS)
    motors = {
        m: ThermalValues.from_array(ThermalValues.of_motor(p, 1.0).as_array() * FACTORS).motor(
            p, 1.0
        )
        for m, p in (("front", mission.front_motor), ("rear", mission.rear_motor))
    }
    truth = dataclasses.replace(mission, front_motor=motors["front"], rear_motor=motors["rear"])
    result = simulate(truth, "paper")
    return folder, motors, result


@pytest.mark.slow
def test_calibrated_robot_from_a_simulator_log_loads_and_matches(true_run):
    """The simulator's log of a robot unlike its datasheet: the fitted robot file loads in a
    mission, its motors carry the fitted values, and what the report calls identified is within
    5 % of the truth."""
    folder, motors, result = true_run
    cal = calibrate([_table(result)], "default")
    paths = write_calibration(cal, folder / "fit" / "fitted.toml")
    mission = mission_from_dict(
        {
            "name": "m",
            "ledger": "../towers.csv",
            "robot": "fitted.toml",
            "ambient_temperature_c": 25.0,
        },
        folder / "fit",
    )
    for motor in ("front", "rear"):
        net = getattr(mission.drivetrain(), motor).thermal
        values = cal.reports[motor].fit.values
        assert net.winding_housing_resistance_k_per_w == pytest.approx(
            values.winding_housing_resistance_k_per_w, rel=1e-12
        )
        assert net.housing_capacity_j_per_k == pytest.approx(
            values.housing_capacity_j_per_k, rel=1e-12
        )
        truth = ThermalValues.of_motor(motors[motor], 1.0).as_array()
        report = cal.reports[motor]
        assert "housing_ambient_resistance_k_per_w" in report.identified
        for p, t in zip(report.parameters, truth, strict=True):
            if p.status == IDENTIFIED:
                assert p.value == pytest.approx(t, rel=0.05), (motor, p.name)
    document = json.loads(paths["report_json"].read_text())
    assert set(document["motors"]) == {"front", "rear"}
    assert "95 % interval" in paths["report"].read_text()
    header = paths["front_motor"].read_text().splitlines()[0]
    assert "FITTED" in header


@pytest.mark.slow
def test_ground_history_gives_the_traces_fit(true_run, tmp_path):
    """The same run as the ground station stores it (telemetry records: mean currents, the mode
    as text, no RMS and no ambient) through its SQLite store and its CSV export: the fitted
    values agree with the trace's within 1 % where identified; without --ambient-c it says so."""
    pytest.importorskip("starlette")
    from linewalk.edge.ground.store import GroundStore

    _, _, result = true_run
    s = result.signals
    modes = ("brake", "servo", "hold")
    records = []
    for k in range(len(s["time_s"])):
        flange = {
            f"measured_flange_temperature_{m}_c": (
                None
                if math.isnan(s[f"measured_flange_temperature_{m}_c"][k])
                else float(s[f"measured_flange_temperature_{m}_c"][k])
            )
            for m in ("front", "rear")
        }
        records.append(
            {
                "sequence": k,
                "kind": "telemetry",
                "time_s": float(s["time_s"][k]),
                "position_m": float(s["position_m"][k]),
                "speed_m_per_s": float(s["speed_m_per_s"][k]),
                "mode": modes[int(s["mode_code"][k])],
                "rear_duty": float(s["rear_duty"][k]),
                "armature_current_front_a": abs(float(s["current_front_a"][k])),
                "armature_current_rear_a": abs(float(s["current_rear_a"][k])),
                **flange,
            }
        )
    store = GroundStore(tmp_path / "ground.sqlite")
    store.insert_batch(("r1", "0" * 32, rec) for rec in records)
    export = tmp_path / "history.csv"
    export.write_text("".join(store.history_csv("r1")), encoding="utf-8")
    store.close()
    from linewalk.edge.io.calibration_log import read_log

    reference = calibrate([_table(result)], "default")
    for path in (tmp_path / "ground.sqlite", export):
        tables = read_log(path)
        assert len(tables) == 1
        with pytest.raises(LogError, match="ambient_temperature_c"):
            calibrate(tables, "default")
        cal = calibrate(tables, "default", ambient_c=25.0)
        for motor in ("front", "rear"):
            for p, q in zip(
                cal.reports[motor].parameters, reference.reports[motor].parameters, strict=True
            ):
                if q.status == IDENTIFIED:
                    assert p.value == pytest.approx(q.value, rel=0.01), (path.suffix, motor, p.name)


@pytest.mark.slow
def test_cli_calibrate(true_run, tmp_path, capsys):
    """`linewalk calibrate` writes the robot, motors and report (exit 0); a log without the
    flange readings is bad input naming them (exit 2)."""
    pd = pytest.importorskip("pandas")
    _, _, result = true_run
    frame = pd.DataFrame({k: v for k, v in result.signals.items() if k != "binding"})
    good = tmp_path / "run" / "trace.csv"
    good.parent.mkdir()
    frame.to_csv(good, index=False)
    (good.parent / "summary.json").write_text(
        json.dumps({"summary": {"ambient_temperature_c": 25.0}})
    )
    out = tmp_path / "fitted.toml"
    assert main(["calibrate", str(good), "--robot", "default", "--out", str(out)]) == 0
    assert "# Calibration report" in capsys.readouterr().out
    assert out.is_file() and (tmp_path / "fitted-rear-motor.toml").is_file()
    bad = tmp_path / "bad.csv"
    frame.drop(columns=["measured_flange_temperature_front_c"]).to_csv(bad, index=False)
    code = main(
        ["calibrate", str(bad), "--robot", "default", "--out", str(out), "--ambient-c", "25"]
    )
    assert code == 2
    assert "missing signals: measured_flange_temperature_front_c [°C]" in capsys.readouterr().err


def test_a_history_of_several_robots_needs_a_robot_id(tmp_path):
    """A ground export with two robots: without --robot-id it names them; with one, one table
    per boot of that robot; an unknown id names the robots there are."""
    pytest.importorskip("pandas")
    from linewalk.edge.io.calibration_log import read_log

    path = tmp_path / "history.csv"
    rows = ["robot_id,boot_id,sequence,time_s,measured_flange_temperature_front_c"]
    for robot, boot in (("r1", "a" * 32), ("r1", "b" * 32), ("r2", "c" * 32)):
        rows += [f"{robot},{boot},{k},{float(k)},30.0" for k in range(3)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    with pytest.raises(LogError, match=r"telemetry of 2 robots \(r1, r2\); choose one with"):
        read_log(path)
    tables = read_log(path, "r1")
    assert [t.rows for t in tables] == [3, 3]
    assert "boot aaaaaaaa" in tables[0].source
    with pytest.raises(LogError, match=r"no telemetry of robot 'r9' \(robots: r1, r2\)"):
        read_log(path, "r9")
