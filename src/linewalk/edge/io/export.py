"""Export of simulation results and motor curves to files (CSV, Parquet, JSON).

The edge of the package: pandas is imported here (and in :mod:`linewalk.edge.io.plots`), never in
the core. Column and key names are the signal names, which already spell their unit
(``time_s``, ``winding_temperature_front_c``; grammar in :mod:`linewalk.core.units`).

Files written by :func:`write_run`:

- ``trace.csv``, ``trace.parquet``: one row per recorded step, one column per signal (the
  Parquet file where pyarrow is installed: the ``report`` extra has it, the lean ``demo`` extra
  does not);
- ``summary.json``: ``{"summary", "events", "audit", "metadata"}`` (the metadata's ``assumed``:
  the wire, weather, housing model and robots the run used);
- ``events.json``: the events alone; ``audit.json``: the energy audit alone [Wh].

JSON never contains NaN or infinity: non-finite numbers are written as ``null``.
"""

from __future__ import annotations

import importlib.util
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from linewalk.core.drivetrain import motor_unit
from linewalk.core.models import thermal
from linewalk.core.models.derating import (
    DatasheetResidual,
    datasheet_residual,
    paper_rated_current_a,
    rated_current_a,
    rated_torque_n_m,
)
from linewalk.core.params.records import MotorParams
from linewalk.edge.io.heating_curve import heating_curve
from linewalk.running.sim.record import CODE_NAMES
from linewalk.running.sim.result import SimulationResult

if TYPE_CHECKING:
    from linewalk.core.models.housing import HousingSurface

#: Signals that hold integers: the span and the codes (CODE_NAMES), written as integers.
INTEGER_SIGNALS = ("span_index", *CODE_NAMES)
#: Signals that hold text.
TEXT_SIGNALS = ("binding",)
#: Metadata entries with more elements than this are left out of the JSON (bulky arrays).
MAX_METADATA_ITEMS = 1000
#: Float format of the CSV trace: 10 significant digits keep mm over 100 km and µs over days.
CSV_FLOAT_FORMAT = "%.10g"


# ---------------------------------------------------------------- JSON


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types; NaN and ±inf become None, numpy scalars Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Path):
        return str(value)
    return str(value)


def _is_bulky(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return value.size > MAX_METADATA_ITEMS
    if isinstance(value, (list, tuple)):
        return len(value) > MAX_METADATA_ITEMS
    return False


def light_metadata(result: SimulationResult) -> dict[str, Any]:
    """The result's metadata without bulky arrays, as plain JSON types."""
    light: dict[str, Any] = jsonable({k: v for k, v in result.metadata.items() if not _is_bulky(v)})
    return light


def _write_json(data: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    # allow_nan=False: a NaN that slipped past jsonable() is a bug, not silent invalid JSON
    path.write_text(
        json.dumps(jsonable(data), indent=2, ensure_ascii=False, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    return path


def summary_document(result: SimulationResult) -> dict[str, Any]:
    """What ``summary.json`` holds: summary, events, audit [Wh] and light metadata."""
    return {
        "summary": jsonable(result.summary()),
        "events": [jsonable(e.to_dict()) for e in result.events],
        "audit": jsonable(result.audit.to_dict()),
        "metadata": light_metadata(result),
    }


def write_summary_json(result: SimulationResult, path: str | Path) -> Path:
    """Write :func:`summary_document` to ``path``; return the path."""
    return _write_json(summary_document(result), Path(path))


def write_events_json(result: SimulationResult, path: str | Path) -> Path:
    """Write the list of events (kind, time_s, position_m, span, detail) to ``path``."""
    return _write_json([e.to_dict() for e in result.events], Path(path))


def write_audit_json(result: SimulationResult, path: str | Path) -> Path:
    """Write the energy audit (total and per span) [Wh] to ``path``."""
    return _write_json(result.audit.to_dict(), Path(path))


# ---------------------------------------------------------------- traces


def to_dataframe(result: SimulationResult) -> pd.DataFrame:
    """The signals as the trace files hold them: :meth:`SimulationResult.to_dataframe` with the
    integer codes as integers, the light metadata in ``DataFrame.attrs`` beside the units."""
    frame = result.to_dataframe(code_names=False)
    frame.attrs["signal_units"] = jsonable(result.metadata.get("signal_units", {}))
    frame.attrs["metadata"] = light_metadata(result)
    return frame


def write_trace_csv(result: SimulationResult, path: str | Path) -> Path:
    """Write the trace as CSV (header = signal names with units; NaN as an empty field)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    to_dataframe(result).to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT)
    return path


def write_trace_parquet(result: SimulationResult, path: str | Path) -> Path:
    """Write the trace as Parquet (pyarrow); units and metadata travel in the file's attrs."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    to_dataframe(result).to_parquet(path, engine="pyarrow", index=False)
    return path


def read_trace(path: str | Path) -> pd.DataFrame:
    """Read a trace written by :func:`write_trace_csv` or :func:`write_trace_parquet`."""
    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path, engine="pyarrow")
    frame = pd.read_csv(path, dtype={name: "string" for name in TEXT_SIGNALS})
    # an empty text field is "", not missing
    for name in TEXT_SIGNALS:
        if name in frame:
            frame[name] = frame[name].fillna("")
    return frame


def parquet_available() -> bool:
    """Whether pyarrow, the Parquet engine, is installed (the ``report`` extra)."""
    return importlib.util.find_spec("pyarrow") is not None


def write_run(result: SimulationResult, out_dir: str | Path) -> dict[str, Path]:
    """Write trace (CSV, and Parquet where pyarrow is installed), summary, events and audit
    into ``out_dir``.

    Returns the written paths by file name (``"trace.csv"`` → path, ...).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {"trace.csv": write_trace_csv(result, out / "trace.csv")}
    if parquet_available():
        written["trace.parquet"] = write_trace_parquet(result, out / "trace.parquet")
    written["summary.json"] = write_summary_json(result, out / "summary.json")
    written["events.json"] = write_events_json(result, out / "events.json")
    written["audit.json"] = write_audit_json(result, out / "audit.json")
    return written


# ---------------------------------------------------------------- motor curves


def no_load_loss_at_w(motor: MotorParams, motor_speed_rad_per_s: float | None) -> float:
    """No-load (friction + iron) loss k_t·I_0·|ω| [W]; ω defaults to the nominal speed."""
    speed = (
        motor.nominal_speed_rad_per_s if motor_speed_rad_per_s is None else motor_speed_rad_per_s
    )
    return motor.friction_torque_n_m * abs(speed)


def _rated_a(motor: MotorParams, ambient_c: float, factor: float, no_load_w: float) -> float:
    return rated_current_a(
        ambient_c,
        motor.max_winding_temperature_c,
        motor.terminal_resistance_ohm,
        motor.thermal_resistance_winding_housing_k_per_w,
        motor.thermal_resistance_housing_ambient_k_per_w * factor,
        no_load_w,
        motor.reference_temperature_c,
        motor.copper_temperature_coefficient_per_k,
    )


def _in_weather(
    motor: MotorParams,
    ambient_c: float,
    factor: float,
    weather: tuple[HousingSurface, float, float] | None,
) -> tuple[float, float]:
    """(R_th2's wind factor, the ambient to rate at) for a derating row (1 and the air without
    weather)."""
    if weather is None:
        return 1.0, ambient_c
    from linewalk.core.weather.air import MotorAir

    surface, wind, sun = weather
    return MotorAir.constant(surface, ambient_c, wind, sun).rated_point(
        0.0,
        motor.thermal_resistance_winding_housing_k_per_w,
        motor.thermal_resistance_housing_ambient_k_per_w * factor,
        motor.max_winding_temperature_c,
    )


def motor_datasheet_residual(
    motor: MotorParams, motor_speed_rad_per_s: float | None = None
) -> DatasheetResidual:
    """Modelled vs datasheet nominal current at 25 °C, datasheet mounting, P_0 at ω [A]."""
    return datasheet_residual(
        motor.nominal_current_a,
        motor.max_winding_temperature_c,
        motor.terminal_resistance_ohm,
        motor.thermal_resistance_winding_housing_k_per_w,
        motor.thermal_resistance_housing_ambient_k_per_w,
        no_load_loss_at_w(motor, motor_speed_rad_per_s),
        motor.reference_temperature_c,
        motor.copper_temperature_coefficient_per_k,
    )


def derating_table(
    motor: MotorParams,
    mounting_factors: Sequence[float],
    ambients_c: Iterable[float],
    motor_speed_rad_per_s: float | None = None,
    weather: tuple[HousingSurface, float, float] | None = None,
) -> pd.DataFrame:
    """Rated current and torque against ambient for several mountings (paper eq. 5-10, Fig. 7).

    ``weather`` = (housing, wind across the motor axis [m/s], sun on the housing [W/m²]): R_th2
    and the ambient at each row's rating in that wind and sun
    (:meth:`linewalk.core.weather.air.MotorAir.rated_point`); k_a and k_m stay relative to the
    datasheet's still air at 25 °C.

    A mounting factor f gives R_th2,mod = f·R_th2. k_a = I_N(T_A)/I_N(25 °C) and
    k_m = M_N(T_A)/M_N(25 °C), both relative to the datasheet mounting (f = 1) at 25 °C, so
    a better heat sink (f < 1) shows k > 1. ``paper_eq9_rated_current_a`` is the paper's
    printed eq. 9 (no P_0, scaled from the datasheet's I_N) for comparison. Long format: one
    row per (factor, ambient).
    """
    p0 = no_load_loss_at_w(motor, motor_speed_rad_per_s)
    kt, i0 = motor.torque_constant_n_m_per_a, motor.no_load_current_a
    ref_current = _rated_a(motor, 25.0, 1.0, p0)
    ref_torque = rated_torque_n_m(ref_current, kt, i0)
    if ref_current <= 0.0 or ref_torque <= 0.0:
        raise ValueError(
            f"{motor.name}: rated current at 25 °C is {ref_current} A; cannot normalise"
        )
    ambients = [float(a) for a in ambients_c]
    rows = []
    for factor in mounting_factors:
        if not (factor > 0.0 and math.isfinite(factor)):
            raise ValueError(f"mounting factor = {factor}: expected a positive number")
        for ambient in ambients:
            wind_factor, air_c = _in_weather(motor, ambient, factor, weather)
            current = _rated_a(motor, air_c, factor * wind_factor, p0)
            torque = rated_torque_n_m(current, kt, i0)
            rows.append(
                {
                    "housing_ambient_thermal_resistance_factor": float(factor),
                    "ambient_temperature_c": ambient,
                    "rated_current_a": current,
                    "rated_torque_n_m": torque,
                    "k_a": current / ref_current,
                    "k_m": torque / ref_torque,
                    "paper_eq9_rated_current_a": paper_rated_current_a(
                        ambient,
                        motor.nominal_current_a,
                        motor.max_winding_temperature_c,
                        motor.thermal_resistance_winding_housing_k_per_w,
                        motor.thermal_resistance_housing_ambient_k_per_w,
                        motor.thermal_resistance_housing_ambient_k_per_w * factor,
                    ),
                    "no_load_loss_w": p0,
                }
            )
    return pd.DataFrame(rows)


def heating_table(
    motor: MotorParams,
    currents_a: Sequence[float],
    ambient_c: float,
    duration_s: float,
    step_s: float,
    mounting_factor: float = 1.0,
    motor_speed_rad_per_s: float | None = None,
    initial_temperature_c: float | None = None,
    weather: tuple[HousingSurface, float, float] | None = None,
) -> pd.DataFrame:
    """Winding and housing temperature against time for constant RMS currents (paper Fig. 5).

    ``weather`` = (housing, wind across the motor axis [m/s], sun [W/m²]): each step with R_th2
    for that wind at the housing's temperature and the sun in the housing node
    (:meth:`linewalk.core.weather.air.MotorAir.network`); the steady state is then left empty.

    Exact steps of the two-node network (:func:`linewalk.core.models.thermal.step`) from the ambient
    (or ``initial_temperature_c``), with the no-load loss P_0 at ``motor_speed_rad_per_s``
    (nominal speed if None; 0 for a locked rotor). ``runaway`` marks currents above the runaway
    current, which have no steady state: their curve ends at the time the winding reaches its
    ``max_winding_temperature_c`` (found within the step; with ``weather``, every current above
    the still air's runaway current ends there); ``steady_winding_temperature_c`` is the steady
    state (:func:`linewalk.core.models.thermal.steady_state`; empty for runaway). Long format: one
    row per (current, time).
    """
    if not (duration_s > 0.0 and step_s > 0.0):
        raise ValueError(f"duration_s = {duration_s} s and step_s = {step_s} s must be positive")
    net = motor_unit(motor, mounting_factor).thermal
    p0 = no_load_loss_at_w(motor, motor_speed_rad_per_s)
    runaway_a = net.runaway_current_a()
    n = math.ceil(duration_s / step_s - 1e-9)
    times = np.minimum(np.arange(n + 1) * step_s, duration_s)
    start = ambient_c if initial_temperature_c is None else initial_temperature_c
    air = None
    if weather is not None:
        from linewalk.core.weather.air import MotorAir

        air = MotorAir.constant(weather[0], ambient_c, weather[1], weather[2])
    frames = []
    t_max = motor.max_winding_temperature_c
    for current in currents_a:
        steady = thermal.steady_state(net, current, ambient_c, p0) if air is None else None
        runaway = steady is None and air is None
        # above the runaway current the winding grows without bound (R rises with T): the
        # curve stops where it reaches the winding's limit, at the exact time it does; every
        # curve stops where the network has no finite answer any more
        stop_c = t_max if runaway or (air is not None and current > runaway_a) else math.inf
        tt, tw, ts = heating_curve(net, current, start, ambient_c, times, p0, air, stop_c)
        frames.append(
            pd.DataFrame(
                {
                    "current_a": float(current),
                    "time_s": tt,
                    "winding_temperature_c": tw,
                    "housing_temperature_c": ts,
                    "ambient_temperature_c": float(ambient_c),
                    "no_load_loss_w": p0,
                    "runaway_current_a": runaway_a,
                    "runaway": runaway,
                    "steady_winding_temperature_c": float("nan") if steady is None else steady[0],
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def write_table_csv(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a table (e.g. :func:`derating_table`) as CSV without index."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT)
    return path
