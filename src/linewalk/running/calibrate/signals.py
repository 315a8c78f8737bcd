"""From a log's columns to what the thermal network needs, per motor and step, in segments.

Row k of a log is the state at ``time_s[k]`` after the step from row k − 1; its currents are
the ones applied over that step (the simulator's record and the runtime's telemetry both work
so). Per motor the calibration needs, for each step:

- the measured current [A]: ``current_rms_<motor>_a`` if the log has it (a simulator trace),
  else the measured mean current (``current_<motor>_a`` or telemetry's
  ``armature_current_<motor>_a``). In brake mode with the chopper on (``rear_duty`` > 0) and
  only the mean current logged, the rear's heat is not inverted from the mean: those rows are
  *chopped*, the replay computes the chopper's current from the duty and the speed
  (:func:`linewalk.running.calibrate.model.chopper_current`) and the logged mean is compared
  with it (:mod:`linewalk.running.calibrate.fit`);
- the motor speed [rad/s] for the no-load loss: the distance of the step (``position_m``) over
  its duration, as the plant computes it, or else ``speed_m_per_s``;
- the ambient temperature [°C];
- the flange readings ``measured_flange_temperature_<motor>_c``, kept once per sensor sample
  period (a held reading counted twice would count its noise twice);
- optionally, readings of the winding thermometer ``measured_winding_temperature_<motor>_c``.

Missing values stay missing (NaN), never 0: :func:`linewalk.running.calibrate.segments.split`
cuts a log into the stretches the replay can integrate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from linewalk.core.drivetrain import Drivetrain
from linewalk.running.calibrate.bridge import BRIDGED, bridge_short_runs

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
    readings at the rows (NaN where there is none).

    ``current_a`` is the measured current heating the winding (RMS, or the mean where only that
    is logged; NaN where missing). On the ``chopped`` rows (1.0: the rear chopper, only its mean
    current logged) the heat comes from the chopper waveform at ``duty`` instead, and
    ``current_a`` there is the logged mean current, to compare with the model's (NaN: none);
    ``speed_spread`` = ⟨ω²⟩/⟨ω⟩² over the step (1 at a constant speed)."""

    current_a: np.ndarray
    motor_speed_rad_per_s: np.ndarray
    flange_c: np.ndarray
    winding_c: np.ndarray
    chopped: np.ndarray | None = None
    duty: np.ndarray | None = None
    speed_spread: np.ndarray | None = None

    @property
    def flange_count(self) -> int:
        return int(np.isfinite(self.flange_c).sum())

    @property
    def winding_count(self) -> int:
        return int(np.isfinite(self.winding_c).sum())

    def chopped_rows(self) -> np.ndarray:
        """Boolean per row: the rear chopper's rows (heat from the waveform)."""
        if self.chopped is None:
            return np.zeros(len(self.current_a), dtype=bool)
        return self.chopped > 0.0

    def usable_steps(self) -> np.ndarray:
        """Boolean per row k: the step ending at row k has what the replay needs (a current or,
        chopped, a duty; a speed). Entry 0 is True (no step)."""
        chop = self.chopped_rows()
        duty = self.duty if self.duty is not None else np.full(len(chop), np.nan)
        have = np.where(chop, np.isfinite(duty), np.isfinite(self.current_a))
        have &= np.isfinite(self.motor_speed_rad_per_s)
        have[:1] = True
        return np.asarray(have)

    def rows(self, lo: int, hi: int) -> MotorSignals:
        """Rows lo … hi − 1."""

        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[lo:hi]

        return MotorSignals(
            self.current_a[lo:hi],
            self.motor_speed_rad_per_s[lo:hi],
            self.flange_c[lo:hi],
            self.winding_c[lo:hi],
            cut(self.chopped),
            cut(self.duty),
            cut(self.speed_spread),
        )


@dataclass(frozen=True)
class Segment:
    """A continuous stretch of log: times [s], ambient [°C] per row and both motors' signals.

    ``table_start``: the segment begins where its log table begins (not after a gap, a reboot
    or missing inputs): only there may the log show the robot at rest."""

    source: str
    time_s: np.ndarray
    ambient_c: np.ndarray
    motors: dict[str, MotorSignals]
    table_start: bool = True
    first_row: int = 0
    boot: np.ndarray | None = field(default=None, repr=False)
    bridged: int = 0  # input cells interpolated over short missing runs (signals.BRIDGE_ROWS)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) > 1 else 0.0

    @property
    def rows(self) -> int:
        return len(self.time_s)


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


def _chopper_inputs(
    cols: dict[str, np.ndarray], motor: str
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(chopped flag, duty) of the rear chopper's rows where the log has only the mean current,
    else (None, None). A row with a missing mode or duty is not known to be chopped: its duty is
    NaN (a missing input, not an idle chopper)."""
    if motor != "rear" or f"current_rms_{motor}_a" in cols:
        return None, None
    duty, brake = cols.get("rear_duty"), _brake_rows(cols)
    if duty is None or brake is None:
        return None, None
    duty = np.asarray(duty, dtype=float)
    chopped = np.where(brake & ~(duty <= 0.0), 1.0, 0.0)  # NaN duty in brake: chopped, unknown
    return chopped, np.where(chopped > 0.0, duty, 0.0)


def _current_a(cols: dict[str, np.ndarray], motor: str) -> np.ndarray | None:
    """The measured current (RMS if logged, else |mean|), NaN where missing."""
    rms = cols.get(f"current_rms_{motor}_a")
    if rms is not None:
        return np.abs(np.asarray(rms, dtype=float))
    mean = _first(cols, (f"current_{motor}_a", f"armature_current_{motor}_a"))
    return None if mean is None else np.abs(np.asarray(mean, dtype=float))


def _signed_chopper_current(
    cols: dict[str, np.ndarray], motor: str, current: np.ndarray, chopped: np.ndarray
) -> np.ndarray:
    """``current`` with the chopper's rows as logged, in the log's sign convention (the sign of
    their sum) rather than |reading|: the magnitude of a small mean with the sensor's noise is
    biased upward, the reading is not."""
    raw = _first(cols, (f"current_{motor}_a", f"armature_current_{motor}_a"))
    if raw is None or not chopped.any():
        return current
    raw = np.asarray(raw, dtype=float)
    sign = 1.0 if np.nansum(raw[chopped]) >= 0.0 else -1.0
    return np.where(chopped, sign * raw, current)


def _speed_spread(cols: dict[str, np.ndarray], n: int) -> np.ndarray:
    """⟨v²⟩/⟨v⟩² over each step for a speed linear between the rows' ``speed_m_per_s`` (1 where
    there is none or the robot stands)."""
    out = np.ones(n)
    if "speed_m_per_s" not in cols or n < 2:
        return out
    v = np.abs(np.asarray(cols["speed_m_per_s"], dtype=float))
    v0, v1 = v[:-1], v[1:]
    mean = 0.5 * (v0 + v1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (v0 * v0 + v0 * v1 + v1 * v1) / 3.0 / (mean * mean)
    out[1:] = np.where(np.isfinite(ratio) & (mean > 1e-6), ratio, 1.0)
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


def _validated_time(table: LogTable) -> np.ndarray:
    time = np.asarray(table.columns["time_s"], dtype=float)
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        raise LogError(f"{table.source}: row {bad[0]}: time_s = {time[bad[0]]} s is not finite")
    steps = np.diff(time)
    if steps.size and steps.min() <= 0.0:
        row = int(np.argmin(steps)) + 1
        raise LogError(
            f"{table.source}: row {row}: time_s = {time[row]} s after {time[row - 1]} s "
            "(expected increasing times)"
        )
    return time


def _motor_speed(cols: dict[str, np.ndarray], time: np.ndarray, per_m: float) -> np.ndarray:
    """Per step the mean motor speed [rad/s] (NaN where the position or speed is missing)."""
    speed = np.zeros(len(time))
    if len(time) < 2:
        return speed
    if "position_m" in cols:
        position = np.asarray(cols["position_m"], dtype=float)
        speed[1:] = per_m * np.abs(np.diff(position)) / np.diff(time)
    else:
        v = np.abs(np.asarray(cols["speed_m_per_s"], dtype=float))
        speed[1:] = per_m * 0.5 * (v[1:] + v[:-1])
    return speed


def _bridged_columns(cols: dict[str, np.ndarray], time: np.ndarray) -> tuple[dict, int]:
    """The inputs with their short missing runs bridged (not the readings: a missing reading is
    no residual), and the number of cells filled."""
    names = [*BRIDGED]
    for motor in MOTORS:
        names += [f"current_rms_{motor}_a", f"current_{motor}_a", f"armature_current_{motor}_a"]
    out, filled = dict(cols), 0
    for name in names:
        if name in cols:
            out[name], count = bridge_short_runs(np.asarray(cols[name], dtype=float), time)
            filled += count
    return out, filled


def segment(table: LogTable, drivetrain: Drivetrain, ambient_c: float | None = None) -> Segment:
    """The calibration inputs of one log table, whole (see :func:`split`); :class:`LogError`
    naming every missing signal, or a row whose time does not increase."""
    cols = table.columns
    given = ambient_c if ambient_c is not None else table.ambient_c
    missing = missing_signals(cols, given is not None)
    if missing:
        raise LogError(f"{table.source}: missing signals: " + "; ".join(missing))
    time = _validated_time(table)
    _check_numbers(table)
    logged = cols
    cols, bridged = _bridged_columns(cols, time)
    if "ambient_temperature_c" in cols and ambient_c is None:
        ambient = np.asarray(cols["ambient_temperature_c"], dtype=float)
    else:
        assert given is not None
        ambient = np.full(len(time), float(given))
    speed = _motor_speed(cols, time, drivetrain.motor_speed_per_speed_rad_per_m)
    spread = _speed_spread(cols, len(time))
    period = drivetrain.robot.flange_sensor.sample_period_s
    motors = {}
    for motor in MOTORS:
        raw = np.asarray(cols[f"measured_flange_temperature_{motor}_c"], dtype=float)
        current = _current_a(cols, motor)
        assert current is not None  # missing_signals checked it
        chopped, duty = _chopper_inputs(cols, motor)
        if chopped is not None:
            current = _signed_chopper_current(logged, motor, current, chopped > 0.0)
        winding = cols.get(f"measured_winding_temperature_{motor}_c")
        motors[motor] = MotorSignals(
            current_a=current,
            motor_speed_rad_per_s=speed,
            flange_c=np.where(sample_rows(time, raw, period), raw, np.nan),
            winding_c=(
                np.asarray(winding, dtype=float)
                if winding is not None
                else np.full(len(time), np.nan)
            ),
            chopped=chopped,
            duty=duty,
            speed_spread=spread if chopped is not None else None,
        )
    boot = cols.get("boot_id")
    return Segment(table.source, time, ambient, motors, boot=boot, bridged=bridged)
