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

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.mission import mission_from_dict
from linewalk.core.models import sensors, thermal
from linewalk.core.models.sensors import quantise
from linewalk.core.params import presets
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
    split,
    write_calibration,
)
from linewalk.running.calibrate import model as model_mod
from linewalk.running.calibrate.model import (
    NAMES,
    ChopperLoop,
    replay,
    replay_inputs,
    slow_time_constant_s,
    unit_for,
)
from linewalk.running.calibrate.output import load_robot
from linewalk.running.calibrate.report import AT_BOUND, USE_WITH_CARE, verdict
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
    clamped at the end of the line, is left out), through models.thermal.step itself (the plain
    Python replay; the compiled one is generated from the same source and agrees)."""
    mission, result = short
    seg = segment(_table(result), mission.drivetrain())
    loop = ChopperLoop.of(mission.drivetrain())
    for motor, datasheet in (("front", mission.front_motor), ("rear", mission.rear_motor)):
        unit = unit_for(ThermalValues.of_motor(datasheet, 1.0), datasheet, 1.0)
        inputs = replay_inputs(unit, seg, seg.motors[motor])
        for compiled in (True, False):
            run = replay(unit, loop, inputs, (25.0, 25.0, 25.0), 10.0, compiled)
            for node in ("winding", "housing"):
                true = result.signals[f"{node}_temperature_{motor}_c"]
                assert np.max(np.abs(getattr(run, f"{node}_c")[:-1] - true[:-1])) < 1e-9
    assert model_mod.lag_update is sensors.lag_update
    assert model_mod.step is thermal.step  # the plant's step, not a copy
    calls = []
    original = thermal.step

    def spy(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(model_mod, "step", spy)
    unit = unit_for(ThermalValues.of_motor(mission.front_motor, 1.0), mission.front_motor, 1.0)
    replay(unit, loop, replay_inputs(unit, seg, seg.motors["front"]), (25.0,) * 3, 10.0, False)
    assert len(calls) == len(seg.time_s) - 1


def test_the_rear_chopper_is_replayed_from_the_duty_not_inverted(short):
    """A log with only the mean currents (telemetry): on the rear chopper's rows the replay
    computes the chopper's current from the logged duty and speed at the replayed winding
    temperature, as the plant does: its mean is the logged mean and the winding temperature the
    plant's (to rounding), with no inversion of the mean (which once reached 1,671 A)."""
    mission, result = short
    cols = {k: v for k, v in result.signals.items() if not k.startswith("current_rms_")}
    seg = segment(LogTable("telemetry", cols, 25.0), mission.drivetrain())
    sig = seg.motors["rear"]
    chopped = sig.chopped_rows()
    assert chopped.sum() > 100
    unit = unit_for(ThermalValues.of_motor(mission.rear_motor, 1.0), mission.rear_motor, 1.0)
    loop = ChopperLoop.of(mission.drivetrain())
    run = replay(unit, loop, replay_inputs(unit, seg, sig), (25.0,) * 3, 10.0)
    logged = np.abs(result.signals["current_rear_a"])
    assert np.max(np.abs(run.chopper_mean_a[chopped] - logged[chopped])) < 1e-8
    true = result.signals["winding_temperature_rear_c"]
    # to rounding, and to the replay's speed taken linear between rows: the chopper now brakes
    # from the start (the scheduled envelope), while the robot accelerates from rest, where
    # that is exact to ~1e-6 K (2 s in), not the 1e-7 K of a chopper that starts at speed
    assert np.max(np.abs(run.winding_c[:-1] - true[:-1])) < 1e-6
    assert np.max(run.chopper_rms_a) < 3.0 * np.max(logged)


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
def _synthetic(
    datasheet, thermometer: bool, seed: int = 3, factors: np.ndarray = FACTORS
) -> tuple[Segment, ThermalValues]:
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
    truth = ThermalValues.from_array(ThermalValues.of_motor(datasheet, 1.0).as_array() * factors)
    blank = np.full(n, np.nan)
    signals = MotorSignals(current, speed, blank, blank)
    seg = Segment("synthetic", time, np.full(n, 30.0), {"front": signals, "rear": signals})
    unit = unit_for(truth, datasheet, 1.0)
    loop = ChopperLoop(1.0, 1e-3, 0.01, 1e-4, 0.95)  # unused: no chopped rows
    run = replay(unit, loop, replay_inputs(unit, seg, signals), (30.0,) * 3, 10.0)
    flange = np.array([quantise(v + rng.gauss(0.0, 0.1), 0.0625) for v in run.flange_c])
    flange[0] = math.nan
    winding = blank.copy()
    if thermometer:  # every 10 s while the current is off
        off = np.flatnonzero((current == 0.0) & (time % 10.0 == 0.0))
        winding[off] = run.winding_c[off] + np.array([rng.gauss(0.0, 0.3) for _ in off])
    signals = MotorSignals(current, speed, flange, winding)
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
        assert p.value == pytest.approx(p.datasheet, rel=0.05)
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


# ----------------------------------------------------------------------------- defective logs (issue 23)
def _coverage(cal, motors) -> tuple[list[str], int, int]:
    """(identified values beyond 5 % of the truth, true values inside their 95 % interval, of
    how many values with an interval)."""
    misses, inside, total = [], 0, 0
    for motor in ("front", "rear"):
        truth = ThermalValues.of_motor(motors[motor], 1.0).as_array()
        for p, t in zip(cal.reports[motor].parameters, truth, strict=True):
            if p.status == IDENTIFIED and abs(p.value / t - 1.0) > 0.05:
                misses.append(f"{motor} {p.name} {100 * (p.value / t - 1):+.1f} %")
            if p.status != AT_BOUND:
                total += 1
                inside += p.interval95[0] <= t <= p.interval95[1]
    return misses, inside, total


def _assert_honest(cal, motors) -> None:
    misses, inside, total = _coverage(cal, motors)
    assert not misses, misses
    assert inside >= 0.9 * total, (inside, total)


@pytest.mark.slow
def test_a_telemetry_dropout_splits_the_log(true_run):
    """1,000 s of rows missing mid-log once became one 1,000 s step (R_th2 +20 % 'identified',
    the rear's R_th1 +317 %): now the gap cuts the log into two segments, the second starting
    from an estimated (not at-rest) state, and what is called identified is right."""
    _, motors, result = true_run
    t = result.signals["time_s"]
    keep = ~((t > 1000.0) & (t < 2000.0))
    cal = calibrate(
        [LogTable("dropout", {k: v[keep] for k, v in result.signals.items()}, 25.0)], "default"
    )
    assert any("1 gap(s)" in c for c in cal.cuts)
    for motor in ("front", "rear"):
        assert cal.reports[motor].fit.segments == 2
        assert cal.reports[motor].fit.starts_at_rest == (True, False)
    _assert_honest(cal, motors)


@pytest.mark.slow
def test_missing_currents_are_missing_not_zero(true_run):
    """500 s of NaN currents were read as 0 A (+22 %, an observer 112 K off): now those steps
    cut the log (no replay across them) and the fit stays right."""
    _, motors, result = true_run
    cols = dict(result.signals)
    t = cols["time_s"]
    for motor in ("front", "rear"):
        current = cols[f"current_rms_{motor}_a"].copy()
        current[(t > 1000.0) & (t < 1500.0)] = math.nan
        cols[f"current_rms_{motor}_a"] = current
    whole = segment(LogTable("nan", cols, 25.0), _default_drivetrain())
    part = split(whole)
    assert part.missing_steps == int(((t > 1000.0) & (t < 1500.0)).sum())
    assert len(part.segments) == 2
    for seg in part.segments:
        for sig in seg.motors.values():
            assert np.isfinite(sig.current_a[1:]).all()
    cal = calibrate([LogTable("nan", cols, 25.0)], "default")
    assert cal.reports["front"].fit.segments == 2
    _assert_honest(cal, motors)


def _default_drivetrain() -> Drivetrain:
    params, motors, gear, _ = load_robot("default")
    return Drivetrain.build(params, motors["front"], motors["rear"], gear)


def test_a_reboot_splits_the_log(short):
    """A new boot_id in a log (a reboot) starts a new segment."""
    mission, result = short
    cols = dict(result.signals)
    n = len(cols["time_s"])
    cols["boot_id"] = np.array(["a" * 32] * (n // 2) + ["b" * 32] * (n - n // 2), dtype=object)
    part = split(segment(LogTable("boots", cols, 25.0), mission.drivetrain()))
    assert part.reboots == 1 and part.gaps == 0 and part.missing_steps == 0
    assert [s.first_row for s in part.segments] == [0, n // 2]
    assert [s.table_start for s in part.segments] == [True, False]


def _telemetry_frame(result, noise_a: float, gain: float = 1.0):
    """The run as the ground station exports it: mean currents with the sensor's noise (and a
    gain), the duty, mode, speed, position and flange readings; no RMS current, no ambient."""
    pd = pytest.importorskip("pandas")
    rng = np.random.default_rng(7)
    s = result.signals
    n = len(s["time_s"])
    modes = np.array(["brake", "servo", "hold"], dtype=object)
    frame = {
        "time_s": s["time_s"],
        "position_m": s["position_m"],
        "speed_m_per_s": s["speed_m_per_s"],
        "mode": modes[s["mode_code"].astype(int)],
        "rear_duty": s["rear_duty"],
        "measured_flange_temperature_front_c": s["measured_flange_temperature_front_c"],
        "measured_flange_temperature_rear_c": s["measured_flange_temperature_rear_c"],
    }
    for motor in ("front", "rear"):
        mean = np.abs(s[f"current_{motor}_a"]) * gain
        frame[f"armature_current_{motor}_a"] = mean + rng.normal(0.0, noise_a, n)
    return pd.DataFrame(frame)


@pytest.mark.slow
def test_noisy_mean_currents_fit_without_a_traceback(true_run, tmp_path, capsys):
    """The ground station's export, mean currents with 20 mA of noise: the rear RMS was inverted
    from the mean (1,671 A at a duty of 1e-9) and least_squares raised, a Python traceback.
    Now the rear chopper's heat is computed from the duty: exit 0 (use) or 3 (use with care),
    the identified values right, the intervals covering."""
    _, motors, result = true_run
    log = tmp_path / "history.csv"
    _telemetry_frame(result, 0.02).to_csv(log, index=False)
    out = tmp_path / "fitted.toml"
    code = main(
        ["calibrate", str(log), "--robot", "default", "--out", str(out), "--ambient-c", "25"]
    )
    captured = capsys.readouterr()
    assert code in (0, 3), captured.err
    assert "Traceback" not in captured.err and out.is_file()
    assert "## Verdict: " in captured.out
    from linewalk.edge.io.calibration_log import read_log

    cal = calibrate(read_log(log), "default", ambient_c=25.0)
    _assert_honest(cal, motors)
    assert cal.reports["rear"].fit.current_count > 100  # the chopper's currents were compared
    assert "housing_ambient_resistance_k_per_w" in cal.reports["rear"].identified


@pytest.mark.slow
def test_an_ambient_offset_moves_its_nuisance_not_the_motor(true_run):
    """The ambient 0.5 K off (I_0 −35 % 'identified' once, χ² 1.18, no word): the ambient offset
    is estimated within 30 % of the −0.5 K, the motor values stay right."""
    _, motors, result = true_run
    cal = calibrate([_table(result, "ambient", 25.5)], "default")
    for motor in ("front", "rear"):
        offset = {n.name: n for n in cal.reports[motor].fit.nuisances}["ambient_offset_k"]
        assert -0.65 <= offset.value <= -0.35, (motor, offset)
    _assert_honest(cal, motors)
    assert "ambient offset" in cal.text()
    assert "current measurement's gain is taken as exact" in cal.text()  # and said so


def _robot_with(tmp_path, **accuracy: float):
    data = presets.load("robot", "default").model_dump()
    data["sensor_accuracy"].update(accuracy)
    path = tmp_path / "robot.toml"
    path.write_text(presets.dump_toml(data, "test robot"), encoding="utf-8")
    return path


def test_a_current_gain_stated_in_the_robot_file_widens_the_intervals(true_run, tmp_path):
    """Currents 2 % high: R_th2 came out −4 % 'identified' at 22–34 σ. The flange cannot tell a
    current gain from the thermal values (an exact scaling); with the robot file stating its
    current sensors' gain accuracy (2 %), that uncertainty is in the intervals: nothing wrong is
    called identified and the truths are inside."""
    _, motors, result = true_run
    cols = dict(result.signals)
    for motor in ("front", "rear"):
        cols[f"current_rms_{motor}_a"] = cols[f"current_rms_{motor}_a"] * 1.02
    cal = calibrate([LogTable("gain", cols, 25.0)], _robot_with(tmp_path, current_gain_std=0.02))
    assert "current_gain" in {n.name for n in cal.reports["front"].fit.nuisances}
    assert "gain is taken as exact" not in cal.text()
    _assert_honest(cal, motors)


def test_the_rear_current_gain_is_recovered_from_the_chopper(true_run, tmp_path):
    """In a mean-current log the rear chopper's logged mean is compared with the model's: a
    rear current sensor 2 % high is estimated within 30 %, the motor values stay right."""
    _, motors, result = true_run
    frame = _telemetry_frame(result, 0.02, gain=1.02)
    cols = {c: frame[c].to_numpy() for c in frame.columns}
    robot = _robot_with(tmp_path, current_gain_std=0.02)
    cal = calibrate([LogTable("telemetry", cols, 25.0)], robot)
    gain = {n.name: n for n in cal.reports["rear"].fit.nuisances}["current_gain"]
    assert 0.014 <= gain.value <= 0.026, gain
    _assert_honest(cal, motors)


def test_a_log_that_does_not_start_at_rest_is_said(true_run):
    """The log cut 600 s into the run: the start is not taken as at rest (the 'not pinned'
    values once came out 61–68 % off); the report says so and the verdict is 'use with care'."""
    _, motors, result = true_run
    keep = result.signals["time_s"] >= 600.0
    cal = calibrate(
        [LogTable("late", {k: v[keep] for k, v in result.signals.items()}, 25.0)], "default"
    )
    for motor in ("front", "rear"):
        assert cal.reports[motor].fit.starts_at_rest == (False,)
        assert any("does not start at rest" in w for w in cal.reports[motor].warnings)
    assert cal.verdict.verdict == USE_WITH_CARE
    _assert_honest(cal, motors)


def test_a_value_at_its_bound_is_flagged_without_an_interval(short):
    """A no-load current 6× the datasheet's, beyond the fit's bound of 4×: reported 'at bound',
    no σ and no interval (it was given an interior σ), named in the warnings and the verdict."""
    mission, _ = short
    datasheet = mission.front_motor
    factors = FACTORS.copy()
    factors[4] = 6.0
    seg, _ = _synthetic(datasheet, thermometer=False, factors=factors)
    fit = fit_motor("front", [seg], datasheet, 1.0, mission.robot.flange_sensor, 0.3)
    report = motor_report(fit, slow_time_constant_s(unit_for(fit.prior, datasheet, 1.0)))
    i0 = report.parameters[4]
    assert i0.status == AT_BOUND and math.isnan(i0.relative_std)
    assert i0.to_dict()["interval95"] is None and i0.to_dict()["relative_std"] is None
    assert any("at a fit bound" in w and "no_load_current_a" in w for w in report.warnings)
    v = verdict([report])
    assert v.verdict != "use" and any("no_load_current_a" in r for r in v.reasons)


def test_a_do_not_use_verdict_writes_no_robot_file(true_run, tmp_path, capsys):
    """400 s of log (too short, too flat for the housing): exit 4, the reasons on stderr, the
    report written but no robot file; with --force the file is written (still exit 4)."""
    pd = pytest.importorskip("pandas")
    _, _, result = true_run
    frame = pd.DataFrame({k: v for k, v in result.signals.items() if k != "binding"})
    log = tmp_path / "short.csv"
    frame[frame["time_s"] <= 400.0].to_csv(log, index=False)
    out = tmp_path / "fitted.toml"
    args = ["calibrate", str(log), "--robot", "default", "--out", str(out), "--ambient-c", "25"]
    assert main(args) == 4
    captured = capsys.readouterr()
    assert "## Verdict: do not use" in captured.out
    assert "verdict 'do not use'" in captured.err and "too short" in captured.err
    assert not out.exists() and (tmp_path / "fitted-report.json").is_file()
    document = json.loads((tmp_path / "fitted-report.json").read_text())
    assert document["verdict"]["verdict"] == "do not use"
    assert main([*args, "--force"]) == 4
    assert out.is_file()


def test_the_chopper_rows_keep_the_reading_not_its_magnitude(short):
    """On the rear chopper's rows the logged mean is compared as read (in the log's sign
    convention), not as |reading|: the magnitude of a small mean plus the sensor's noise is
    biased upward (it moved the rear's R_th2,mod by 2 σ and the observer from 1.2 K to 2 K)."""
    mission, result = short
    cols = {k: v for k, v in result.signals.items() if not k.startswith("current_rms_")}
    noise = np.random.default_rng(3).normal(0.0, 0.02, len(cols["time_s"]))
    for sign in (1.0, -1.0):
        cols["current_rear_a"] = sign * (np.abs(result.signals["current_rear_a"]) + noise)
        sig = segment(LogTable("t", cols, 25.0), mission.drivetrain()).motors["rear"]
        chopped = sig.chopped_rows()
        reading = np.abs(result.signals["current_rear_a"]) + noise
        assert np.array_equal(sig.current_a[chopped], reading[chopped])
        assert (sig.current_a[chopped] < 0.0).any()  # a noisy small mean, kept as read


def test_single_missing_cells_are_bridged_not_cut(true_run):
    """Single rows that lost a position or a current cell (2 % of the rows, none adjacent) are
    interpolated in time, said in the report, and do not cut the log into pieces (which at this
    rate left no segment of 120 s: no fit at all); the fit stays right."""
    _, motors, result = true_run
    cols = dict(result.signals)
    n = len(cols["time_s"])
    rows = np.arange(5, n - 20, 50)  # inner rows only: the last row + 14 stays inside the log
    for name in ("position_m", "current_rms_front_a", "current_rms_rear_a"):
        cols[name] = cols[name].copy()
        cols[name][rows] = math.nan
        rows = rows + 7
    part = split(segment(LogTable("cells", cols, 25.0), _default_drivetrain()))
    assert len(part.segments) == 1 and part.missing_steps == 0
    assert part.bridged == 3 * len(np.arange(5, n - 20, 50))
    cal = calibrate([LogTable("cells", cols, 25.0)], "default")
    assert any("interpolated over runs of at most 2 missing rows" in c for c in cal.cuts)
    assert "interpolated" in cal.text()
    _assert_honest(cal, motors)


def test_bridging_fills_only_short_inner_runs():
    """A run of up to 2 missing rows between two known ones is interpolated in time; a longer
    run, or one at an end, stays missing."""
    from linewalk.running.calibrate.bridge import bridge_short_runs

    t = np.array([0.0, 1.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    v = np.array([1.0, math.nan, 4.0, math.nan, math.nan, math.nan, 8.0, 9.0, math.nan])
    out, filled = bridge_short_runs(v, t)
    assert filled == 1 and out[1] == pytest.approx(2.0)
    assert np.isnan(out[3:6]).all() and np.isnan(out[8])
    v2 = np.array([0.0, math.nan, math.nan, 3.0])
    out2, filled2 = bridge_short_runs(v2, np.arange(4.0))
    assert filled2 == 2 and list(out2) == [0.0, 1.0, 2.0, 3.0]
