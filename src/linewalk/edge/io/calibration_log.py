"""Reading robot logs for calibration: a simulator trace or the ground station's history.

The edge of :mod:`linewalk.running.calibrate`: each file becomes one or more :class:`LogTable` (named
numeric columns, one row per record) that the calibration turns into motor signals. Three
kinds of file are read:

- a simulator trace, ``trace.parquet`` or ``trace.csv`` (:mod:`linewalk.edge.io.export`); the
  ambient temperature is the run's, read from ``summary.json`` beside it if present;
- the ground station's CSV export of a robot's telemetry (``GroundStore.history_csv``: columns
  ``robot_id``, ``boot_id`` and the telemetry fields); one table per robot and boot;
- the ground station's SQLite store itself, opened read-only; one table per robot and boot.

Telemetry carries no ambient temperature: it is taken from a column ``ambient_temperature_c``
if the file has one, else it must be given (``linewalk calibrate --ambient-c``).
"""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from linewalk.running.calibrate.signals import LogError, LogTable

SQLITE_SUFFIXES = (".sqlite", ".sqlite3", ".db")
#: text columns kept as text (everything else is read as numbers, empty or null → NaN)
TEXT_COLUMNS = ("mode", "safety", "binding", "robot_id", "boot_id", "kind")
#: the most telemetry records read from one store (a mission at 2 Hz is ≈ 20 000)
MAX_STORE_RECORDS = 2_000_000


def _columns(frame: pd.DataFrame) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in frame.columns:
        if name in TEXT_COLUMNS:
            out[name] = frame[name].fillna("").astype(str).to_numpy(dtype=object)
        else:
            out[name] = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
    return out


def _non_numeric(frame: pd.DataFrame) -> dict[str, tuple[int, int, str]]:
    """Per numeric column with cells that are there but are not numbers: (how many, the
    first one's row, its text); :func:`linewalk.running.calibrate.signals.segment` refuses them in
    the columns it uses (an empty cell is no reading; "hot" is not one)."""
    out = {}
    for name in frame.columns:
        if name in TEXT_COLUMNS or pd.api.types.is_numeric_dtype(frame[name]):
            continue
        raw = frame[name]
        text = raw.astype(str).str.strip()
        bad = raw.notna() & (text != "") & pd.to_numeric(raw, errors="coerce").isna()
        if bad.any():
            first = int(np.flatnonzero(bad.to_numpy())[0])
            out[str(name)] = (int(bad.sum()), first, str(raw.iloc[first]))
    return out


def _summary_ambient_c(path: Path) -> float | None:
    summary = path.parent / "summary.json"
    if not summary.is_file():
        return None
    try:
        value = json.loads(summary.read_text(encoding="utf-8"))["summary"]["ambient_temperature_c"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def _per_boot(frame: pd.DataFrame, source: str, robot_id: str | None) -> list[LogTable]:
    """A ground-station history split into one table per robot and boot (robot_id filtered)."""
    robots = sorted(set(frame["robot_id"].astype(str)))
    if robot_id is None and len(robots) > 1:
        raise LogError(
            f"{source}: telemetry of {len(robots)} robots ({', '.join(robots[:8])}); "
            "choose one with --robot-id"
        )
    if robot_id is not None:
        frame = frame[frame["robot_id"].astype(str) == robot_id]
        if frame.empty:
            raise LogError(
                f"{source}: no telemetry of robot {robot_id!r} (robots: {', '.join(robots)})"
            )
    tables = []
    for (robot, boot), part in frame.groupby(["robot_id", "boot_id"], sort=False):
        part = part.sort_values(["sequence"] if "sequence" in part else ["time_s"])
        name = f"{source} [{robot} boot {str(boot)[:8]}]"
        part = part.reset_index(drop=True)
        tables.append(LogTable(name, _columns(part), non_numeric=_non_numeric(part)))
    return tables


def _read_store(path: Path, robot_id: str | None) -> pd.DataFrame:
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    except sqlite3.Error as error:
        raise LogError(f"{path}: not a readable SQLite file ({error})") from None
    try:
        query = "SELECT robot_id, boot_id, body FROM records WHERE kind = 'telemetry'"
        args: list[Any] = []
        if robot_id is not None:
            query += " AND robot_id = ?"
            args.append(robot_id)
        rows = db.execute(query + " ORDER BY id LIMIT ?", [*args, MAX_STORE_RECORDS]).fetchall()
    except sqlite3.Error as error:
        raise LogError(f"{path}: not a ground-station store ({error})") from None
    finally:
        db.close()
    if not rows:
        who = f" of robot {robot_id!r}" if robot_id else ""
        raise LogError(f"{path}: no telemetry records{who} in the store")
    records = [{"robot_id": r, "boot_id": b, **json.loads(body)} for r, b, body in rows]
    return pd.DataFrame.from_records(records)


def read_log(path: str | Path, robot_id: str | None = None) -> list[LogTable]:
    """The continuous records in one log file (see the module docstring for the kinds)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log not found: {path}")
    suffix = path.suffix.lower()
    if suffix in SQLITE_SUFFIXES:
        return _per_boot(_read_store(path, robot_id), str(path), robot_id)
    try:
        if suffix == ".parquet":
            frame = pd.read_parquet(path, engine="pyarrow")
        elif suffix == ".csv":
            frame = pd.read_csv(path, dtype={name: "string" for name in TEXT_COLUMNS})
        else:
            raise LogError(
                f"{path}: unknown log kind '{suffix}' (expected .parquet, .csv, "
                f"{', '.join(SQLITE_SUFFIXES)})"
            )
    except (OSError, ValueError) as error:
        if isinstance(error, LogError):
            raise
        raise LogError(f"{path}: cannot be read as {suffix[1:]} ({error})") from None
    if "time_s" not in frame:
        raise LogError(f"{path}: no column 'time_s' [s]; is it a trace or a telemetry export?")
    if "boot_id" in frame and "robot_id" in frame:
        return _per_boot(frame, str(path), robot_id)
    return [LogTable(str(path), _columns(frame), _summary_ambient_c(path), _non_numeric(frame))]
