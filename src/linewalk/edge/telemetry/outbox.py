"""The robot's durable outbox: SQLite in WAL mode, records kept until the ground confirms them.

Durability (the fsync policy):
- ``fsync="full"`` (default): ``PRAGMA synchronous=FULL``; every commit fsyncs the WAL, so an
  appended record survives a crash of the process, of the kernel and a power cut.
- ``fsync="normal"``: ``PRAGMA synchronous=NORMAL``; the WAL is fsynced only at checkpoints. A
  record survives a crash of the robot process (the kernel holds the write), but the last
  commits may be lost in a power cut. Cheaper on slow flash.

A record is deleted only when an ack from the ground station names it (by range or by the
highest contiguous sequence of its boot). It is identified by (boot_id, sequence): each open
starts a new boot (a fresh random boot id, sequence from 0); rows of earlier boots stay and are
sent too.

Drop policy when the link is down longer than the budget (``budget_records`` rows): the oldest
*telemetry* rows are deleted first to make room; alarms and command results are never dropped
(they may take the outbox above its budget). The number dropped is counted per boot, reported in
every telemetry record (``dropped_record_count``) and raised as a ``telemetry_dropped`` alarm
(at most one per :data:`DROP_ALARM_EVERY` dropped rows).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from linewalk.core.vocabulary import EventKind
from linewalk.edge.telemetry.private import private_file
from linewalk.edge.telemetry.schema import dumps

FSYNC_POLICIES = {"full": "FULL", "normal": "NORMAL"}
DROP_ALARM_EVERY = 1000

_SCHEMA = """
CREATE TABLE IF NOT EXISTS outbox (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    boot_id TEXT NOT NULL,
    sequence INTEGER NOT NULL,
    kind TEXT NOT NULL,
    body TEXT NOT NULL,
    UNIQUE (boot_id, sequence)
);
CREATE INDEX IF NOT EXISTS outbox_kind ON outbox (kind, id);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS boots (boot_id TEXT PRIMARY KEY, started_unix_s REAL NOT NULL,
                                  dropped INTEGER NOT NULL DEFAULT 0);
"""


@dataclass(frozen=True, slots=True)
class PendingRow:
    row_id: int
    boot_id: str
    sequence: int
    body: str  # the record as JSON


class Outbox:
    """Append records; hand pending ones to the sender in order; delete what the ground acked.

    Thread-safe (one connection behind a lock): the control loop appends while the MQTT thread
    reads and acknowledges."""

    def __init__(
        self,
        path: str,
        budget_records: int = 200_000,
        fsync: str = "full",
        boot_id: str | None = None,
    ) -> None:
        if fsync not in FSYNC_POLICIES:
            raise ValueError(f"fsync = {fsync!r}: expected one of {', '.join(FSYNC_POLICIES)}")
        if budget_records < 1:
            raise ValueError(f"budget_records = {budget_records}: expected at least 1")
        self.path = path
        self.budget_records = budget_records
        self._lock = threading.Lock()
        private_file(path)  # the command counter and the stop flag live here too
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(f"PRAGMA synchronous={FSYNC_POLICIES[fsync]}")
        self._db.executescript(_SCHEMA)
        self.boot_id = boot_id or uuid.uuid4().hex
        self._sequence = 0
        self.dropped = 0
        self._dropped_alarmed = 0
        with self._lock:
            self._db.execute(
                "INSERT INTO boots (boot_id, started_unix_s) VALUES (?, ?)",
                (self.boot_id, time.time()),
            )
            self._count = self._db.execute("SELECT COUNT(*) FROM outbox").fetchone()[0]

    # ------------------------------------------------------------ robot side
    @property
    def next_sequence(self) -> int:
        return self._sequence

    def __len__(self) -> int:
        return int(self._count)

    def append(self, kind: str, fields: Mapping[str, Any], time_s: float) -> int:
        """Append one record; its sequence number."""
        return self.append_many([(kind, fields, time_s)])[0]

    def append_many(self, items: Iterable[tuple[str, Mapping[str, Any], float]]) -> list[int]:
        """Append records in one transaction (one fsync); their sequence numbers."""
        now = time.time()
        with self._lock:
            rows = []
            seqs = []
            for kind, fields, time_s in items:
                seq = self._sequence
                self._sequence += 1
                record = {
                    "sequence": seq,
                    "kind": kind,
                    "time_s": time_s,
                    "wall_time_unix_s": now,
                    **fields,
                }
                if kind == "telemetry":
                    record["dropped_record_count"] = self.dropped
                rows.append((self.boot_id, seq, kind, dumps(record).decode()))
                seqs.append(seq)
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    "INSERT INTO outbox (boot_id, sequence, kind, body) VALUES (?, ?, ?, ?)", rows
                )
                self._count += len(rows)
                over = self._count - self.budget_records
                dropped = self._drop_oldest_telemetry(over) if over > 0 else 0
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                self._count = self._db.execute("SELECT COUNT(*) FROM outbox").fetchone()[0]
                raise
        if dropped and self.dropped - self._dropped_alarmed >= min(DROP_ALARM_EVERY, self.dropped):
            first = self._dropped_alarmed == 0
            self._dropped_alarmed = self.dropped
            self.append(
                "alarm",
                {
                    "alarm": EventKind.TELEMETRY_DROPPED.value,
                    "position_m": None,
                    "reason": f"outbox over its budget of {self.budget_records} "
                    f"records: {self.dropped} oldest telemetry records "
                    f"dropped{' (first drop)' if first else ''}",
                },
                time_s=float(items_last_time(rows)),
            )
        return seqs

    def _drop_oldest_telemetry(self, n: int) -> int:
        cur = self._db.execute(
            "DELETE FROM outbox WHERE id IN (SELECT id FROM outbox WHERE kind = 'telemetry' "
            "ORDER BY id LIMIT ?)",
            (n,),
        )
        dropped = cur.rowcount
        self._count -= dropped
        self.dropped += dropped
        self._db.execute(
            "UPDATE boots SET dropped = ? WHERE boot_id = ?", (self.dropped, self.boot_id)
        )
        return dropped

    # ------------------------------------------------------------ sender side
    def pending(self, after_row_id: int = 0, limit: int = 100) -> list[PendingRow]:
        """Unacknowledged rows after a row id, oldest first."""
        with self._lock:
            cur = self._db.execute(
                "SELECT id, boot_id, sequence, body FROM outbox WHERE id > ? ORDER BY id LIMIT ?",
                (after_row_id, limit),
            )
            return [PendingRow(*row) for row in cur.fetchall()]

    def count_upto(self, row_id: int) -> int:
        """Rows still held with an id up to ``row_id`` (sent but not acknowledged)."""
        with self._lock:
            return int(
                self._db.execute("SELECT COUNT(*) FROM outbox WHERE id <= ?", (row_id,)).fetchone()[
                    0
                ]
            )

    def oldest_row_id(self) -> int | None:
        """Id of the oldest row still held (None if empty)."""
        with self._lock:
            row = self._db.execute("SELECT MIN(id) FROM outbox").fetchone()
        return None if row[0] is None else int(row[0])

    def acknowledge(
        self, boot_id: str, ranges: Iterable[Iterable[int]], highest_contiguous: int = -1
    ) -> int:
        """Delete what the ground station stored; the number of rows deleted."""
        spans = [tuple(r) for r in ranges]
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            deleted = 0
            if highest_contiguous >= 0:
                deleted += self._db.execute(
                    "DELETE FROM outbox WHERE boot_id = ? AND sequence <= ?",
                    (boot_id, highest_contiguous),
                ).rowcount
            for first, last in spans:
                deleted += self._db.execute(
                    "DELETE FROM outbox WHERE boot_id = ? AND sequence BETWEEN ? AND ?",
                    (boot_id, first, last),
                ).rowcount
            self._db.execute("COMMIT")
            self._count -= deleted
        return deleted

    # ------------------------------------------------------------ durable counters
    def get_meta(self, key: str, default: int) -> int:
        with self._lock:
            row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else int(row[0])

    def set_meta(self, key: str, value: int) -> None:
        self.set_meta_many({key: value})

    def set_meta_many(self, values: Mapping[str, int]) -> None:
        """Set several durable values in one transaction (all or none survive a crash)."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    "INSERT INTO meta (key, value) VALUES (?, ?) ON CONFLICT(key) "
                    "DO UPDATE SET value = excluded.value",
                    list(values.items()),
                )
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise

    def all_keys(self) -> list[tuple[str, int]]:
        """(boot_id, sequence) of every row held (for tests and diagnostics)."""
        with self._lock:
            return [
                (b, s)
                for b, s in self._db.execute("SELECT boot_id, sequence FROM outbox ORDER BY id")
            ]

    def close(self) -> None:
        with self._lock:
            self._db.close()


def items_last_time(rows: list[tuple[str, int, str, str]]) -> float:
    """The time_s of the last appended row (for the drop alarm's own time)."""
    return float(json.loads(rows[-1][3]).get("time_s", 0.0)) if rows else 0.0
