"""From a log's columns to what the thermal network needs, per motor and step.

Row k of a log is the state at ``time_s[k]`` after the step from row k − 1; its currents are
the ones applied over that step (the simulator's record and the runtime's telemetry both work
so). Per motor the calibration needs, for each step:

- the RMS current [A]: ``current_rms_<motor>_a`` if the log has it (a simulator trace), else the
  measured mean current (``current_<motor>_a`` or telemetry's ``armature_current_<motor>_a``);
  in brake mode with the chopper on (``rear_duty`` > 0) the rear's RMS follows from the mean
  through the chopper waveform (:func:`linewalk.core.models.channels.rear_rms_from_mean_a`, at the
  winding resistance of the flange reading: the observer's rule, with the flange for the
  winding);
- the motor speed [rad/s] for the no-load loss: the distance of the step (``position_m``) over
  its duration, as the plant computes it, or else ``speed_m_per_s``;
- the ambient temperature [°C];
- the flange readings ``measured_flange_temperature_<motor>_c``, kept once per sensor sample
  period (a held reading counted twice would count its noise twice);
- optionally, readings of the winding thermometer ``measured_winding_temperature_<motor>_c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.channels import chopper_waveform, rear_rms_from_mean_a

MOTORS = ("front", "rear")
#: the temperatures a log may hold [°C] (flange and winding readings, the ambient): beyond
#: the coldest air a line is worked in and far beyond any winding's class limit (155-180 °C);
#: a reading outside is a broken sensor or a unit mix-up, and a fit on it is garbage
TEMPERATURE_RANGE_C = (-60.0, 300.0)
BRAKE_MODE_CODE = 0  # linewalk.running.sim.record's mode_code: 0 brake, 1 servo, 2 hold


class LogError(ValueError):
    """A log that cannot be read or lacks what calibration needs; the message says which."""


@dataclass(frozen=True)
class LogTable:
    """One continuous record of a robot: columns by name (numbers as float arrays, the text
    columns (mode, safety, binding, ids) as object arrays), and the ambient temperature if the file
    states it once (a simulator run's summary)."""

    source: str
    columns: dict[str, np.ndarray] = field(repr=False)
    ambient_c: float | None = None
    non_numeric: dict[str, tuple[int, int, str]] = field(default_factory=dict, repr=False)
    """numeric columns with cells that are not numbers: (how many, the first's row, its text)"""

    @property
    def rows(self) -> int:
        return len(self.columns["time_s"]) if "time_s" in self.columns else 0


@dataclass(frozen=True)
class MotorSignals:
    """One motor's inputs per step (index k: the step ending at row k; entry 0 unused) and its
    readings at the rows (NaN where there is none)."""

    current_rms_sq_a2: np.ndarray
    motor_speed_rad_per_s: np.ndarray
    flange_c: np.ndarray
    winding_c: np.ndarray

    @property
    def flange_count(self) -> int:
        return int(np.isfinite(self.flange_c).sum())

    @property
    def winding_count(self) -> int:
        return int(np.isfinite(self.winding_c).sum())


@dataclass(frozen=True)
class Segment:
    """A continuous stretch of log: times [s], ambient [°C] per row and both motors' signals."""

    source: str
    time_s: np.ndarray
    ambient_c: np.ndarray
    motors: dict[str, MotorSignals]

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) > 1 else 0.0


def _first(cols: dict[str, np.ndarray], names: tuple[str, ...]) -> np.ndarray | None:
    for name in names:
        if name in cols:
            return cols[name]
    return None


def _brake_rows(cols: dict[str, np.ndarray]) -> np.ndarray | None:
    if "mode_code" in cols:
        return np.asarray(cols["mode_code"] == BRAKE_MODE_CODE)
    if "mode" in cols:
        return np.asarray(cols["mode"] == "brake")
    return None


def sample_rows(time_s: np.ndarray, readings: np.ndarray, period_s: float) -> np.ndarray:
    """Rows whose reading is kept: at most one per sample period, on the plant's schedule (a
    sample at the first row at or after each instant; next = max(next + period, t), from the
    log's first time), and finite. Row 0 is the state before any step."""
    keep = np.zeros(len(time_s), dtype=bool)
    if len(time_s) == 0:
        return keep
    next_s = float(time_s[0])
    for k in range(1, len(time_s)):
        t = float(time_s[k])
        if t + 1e-9 >= next_s:
            keep[k] = math.isfinite(readings[k])
            next_s = max(next_s + period_s, t)
    return keep


def _rms_sq(
    cols: dict[str, np.ndarray], motor: str, drivetrain: Drivetrain, flange: np.ndarray
) -> np.ndarray | None:
    rms = cols.get(f"current_rms_{motor}_a")
    if rms is not None:
        return np.nan_to_num(rms) ** 2
    mean = _first(cols, (f"current_{motor}_a", f"armature_current_{motor}_a"))
    if mean is None:
        return None
    mean = np.abs(np.nan_to_num(mean))
    if motor == "front":
        return mean**2
    duty, brake = cols.get("rear_duty"), _brake_rows(cols)
    if duty is None or brake is None:
        return None
    chop = drivetrain.robot.brake_chopper
    unit = drivetrain.rear
    period = 1.0 / chop.pwm_frequency_hz
    out = mean**2
    # the latest flange reading at each row (forward filled), for R(T) of the chopper loop
    seen = np.isfinite(flange)
    latest = np.maximum.accumulate(np.where(seen, np.arange(len(flange)), -1))
    for k in np.flatnonzero(brake & (np.nan_to_num(duty) > 0.0) & (mean > 0.0)):
        u = min(float(duty[k]), chop.max_duty)
        winding = float(flange[latest[k]]) if latest[k] >= 0 else unit.reference_temperature_c
        loop = unit.resistance_ohm(winding) + chop.resistance_ohm
        wave = chopper_waveform(u, unit.inductance_h / loop, period)
        out[k] = rear_rms_from_mean_a(float(mean[k]), wave) ** 2
    return out


def missing_signals(cols: dict[str, np.ndarray], ambient_known: bool) -> list[str]:
    """The signals a log lacks for calibration, each with its unit and alternatives."""
    missing = []
    if "time_s" not in cols:
        missing.append("time_s [s]")
    for motor in MOTORS:
        flange = f"measured_flange_temperature_{motor}_c"
        if flange not in cols:
            missing.append(f"{flange} [°C]")
        if f"current_rms_{motor}_a" not in cols:
            mean = _first(cols, (f"current_{motor}_a", f"armature_current_{motor}_a"))
            if mean is None:
                missing.append(
                    f"current_rms_{motor}_a [A] (or the mean current current_{motor}_a / "
                    f"armature_current_{motor}_a [A])"
                )
            elif motor == "rear" and ("rear_duty" not in cols or _brake_rows(cols) is None):
                missing.append(
                    "rear_duty [-] and mode (or mode_code) for the rear chopper's RMS current "
                    "(the log has only the mean current)"
                )
    if "position_m" not in cols and "speed_m_per_s" not in cols:
        missing.append("position_m [m] or speed_m_per_s [m/s] (for the no-load loss)")
    if not ambient_known and "ambient_temperature_c" not in cols:
        missing.append("ambient_temperature_c [°C] (or give it: --ambient-c)")
    return missing


def _used_columns(cols: dict[str, np.ndarray]) -> list[str]:
    names = ["time_s", "position_m", "speed_m_per_s", "rear_duty", "ambient_temperature_c"]
    for motor in MOTORS:
        names += [
            f"measured_flange_temperature_{motor}_c",
            f"measured_winding_temperature_{motor}_c",
            f"current_rms_{motor}_a",
            f"current_{motor}_a",
            f"armature_current_{motor}_a",
        ]
    return [name for name in names if name in cols]


def _check_numbers(table: LogTable) -> None:
    """Refuse the columns calibration uses where a cell is not a number, not finite, or (a
    temperature) outside :data:`TEMPERATURE_RANGE_C`: a LogError naming the column, the row and
    the value. An empty cell is no reading and stays so."""
    lo, hi = TEMPERATURE_RANGE_C
    for name in _used_columns(table.columns):
        if name in table.non_numeric:
            count, row, text = table.non_numeric[name]
            raise LogError(
                f"{table.source}: row {row}: {name} = {text!r}: expected a number "
                f"({count} cell(s) of the column are not numbers)"
            )
        values = np.asarray(table.columns[name], dtype=float)
        bad = np.isinf(values)
        kind = "a finite number"
        if name.endswith("_c"):
            bad |= np.isfinite(values) & ((values < lo) | (values > hi))
            kind = f"a temperature within {lo:g}…{hi:g} °C"
        if bad.any():
            rows = np.flatnonzero(bad)
            raise LogError(
                f"{table.source}: row {rows[0]}: {name} = {float(values[rows[0]])!r}: expected {kind} "
                f"or an empty cell ({rows.size} row(s) are not)"
            )


def segment(table: LogTable, drivetrain: Drivetrain, ambient_c: float | None = None) -> Segment:
    """The calibration inputs of one log table; :class:`LogError` naming every missing signal,
    or a row whose time does not increase."""
    cols = table.columns
    given = ambient_c if ambient_c is not None else table.ambient_c
    missing = missing_signals(cols, given is not None)
    if missing:
        raise LogError(f"{table.source}: missing signals: " + "; ".join(missing))
    time = np.asarray(cols["time_s"], dtype=float)
    steps = np.diff(time)
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        raise LogError(f"{table.source}: row {bad[0]}: time_s = {time[bad[0]]} s is not finite")
    if steps.size and steps.min() <= 0.0:
        row = int(np.argmin(steps)) + 1
        raise LogError(
            f"{table.source}: row {row}: time_s = {time[row]} s after {time[row - 1]} s "
            "(expected increasing times)"
        )
    _check_numbers(table)
    if "ambient_temperature_c" in cols and ambient_c is None:
        ambient = np.asarray(cols["ambient_temperature_c"], dtype=float)
        if not np.isfinite(ambient).all():
            row = int(np.flatnonzero(~np.isfinite(ambient))[0])
            raise LogError(f"{table.source}: row {row}: ambient_temperature_c is not finite")
    else:
        assert given is not None
        ambient = np.full(len(time), float(given))
    per_m = drivetrain.motor_speed_per_speed_rad_per_m
    speed = np.zeros(len(time))
    if "position_m" in cols and len(time) > 1:
        speed[1:] = per_m * np.abs(np.diff(np.nan_to_num(cols["position_m"]))) / steps
    elif len(time) > 1:
        v = np.abs(np.nan_to_num(cols["speed_m_per_s"]))
        speed[1:] = per_m * 0.5 * (v[1:] + v[:-1])
    period = drivetrain.robot.flange_sensor.sample_period_s
    motors = {}
    for motor in MOTORS:
        raw = np.asarray(cols[f"measured_flange_temperature_{motor}_c"], dtype=float)
        rms_sq = _rms_sq(cols, motor, drivetrain, raw)
        assert rms_sq is not None  # missing_signals checked it
        flange = np.where(sample_rows(time, raw, period), raw, np.nan)
        winding = cols.get(f"measured_winding_temperature_{motor}_c")
        motors[motor] = MotorSignals(
            current_rms_sq_a2=rms_sq,
            motor_speed_rad_per_s=speed,
            flange_c=flange,
            winding_c=(
                np.asarray(winding, dtype=float)
                if winding is not None
                else np.full(len(time), np.nan)
            ),
        )
    return Segment(table.source, time, ambient, motors)
