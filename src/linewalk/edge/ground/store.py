"""The ground station's store: SQLite in WAL mode, ``synchronous=FULL`` (each commit fsynced),
created 0600.

Records are keyed by (robot_id, boot_id, sequence); inserting one already held is a duplicate and
changes nothing (``INSERT OR IGNORE``). The station acknowledges a record only after the
transaction holding it has committed. A record the station permanently refuses (it does not
match the schema) is kept as its key and reason in ``refused_records`` (once: a retransmission
of it changes nothing) and a row in ``rejections``; it is acknowledged too, so that the robot's
outbox drops it instead of resending it forever. Beside the records: the command audit log (who sent what
when, and the robot's answer), dashboard logins, rejected messages, line profiles.

One connection writes (the ingest thread, commands, logins) and another reads (the dashboard),
each behind its own lock: in WAL mode a reader never waits for the writer's fsync.
Retention (:meth:`GroundStore.prune`) deletes what is older than the configured ages; an online
backup (:meth:`GroundStore.backup`) copies the database with SQLite's backup API while the
station keeps writing.
"""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from linewalk.edge.ground.store_queries import StoreQueries
from linewalk.edge.ground.store_schema import (
    ACCEPTED,
    REFUSED,
    REJECTED,
    SCHEMA,
    SENT,
    UNKNOWN_ORIGIN,
    UNKNOWN_ORIGIN_ALARM,
)
from linewalk.edge.telemetry.commands import CLOCK_SKEW_S, counter_at
from linewalk.edge.telemetry.fields import finite_float
from linewalk.edge.telemetry.private import private_file

log = logging.getLogger("linewalk.edge.ground")

#: the station's own backups: pages (4 KiB each) copied per step, the pause after each (ingest
#: commits in between), and the restarts (another process writing) before one step is taken
BACKUP_STEP_PAGES = 256
BACKUP_PAUSE_S = 0.01
BACKUP_MAX_RESTARTS = 3


class BackupRestarted(Exception):
    """A step-by-step backup given up for a copy in one step."""


@dataclass(slots=True)
class BatchResult:
    """What one committed batch changed."""

    #: (robot, boot) -> sequences now held (stored, duplicate or refused): the ones to ack
    held: dict[tuple[str, str], list[int]] = field(default_factory=dict)
    stored: int = 0
    duplicates: int = 0
    #: (robot, boot, sequence, reason) of the records refused for the first time
    new_refusals: list[tuple[str, str, int, str]] = field(default_factory=list)
    #: (robot, command, counter) of commands a robot accepted that this station never issued
    unknown_origin: list[tuple[str, str, int]] = field(default_factory=list)


class GroundStore(StoreQueries):
    """Thread-safe: the writer connection and the reader connection each behind a lock."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        private_file(self.path)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(SCHEMA)
        self._rlock = threading.Lock()
        self._rdb = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)

    def close(self) -> None:
        with self._lock, self._rlock:
            self._rdb.close()
            self._db.close()

    # ------------------------------------------------------------ writing
    def insert_batch(
        self,
        items: Iterable[tuple[str, str, dict[str, Any]]],
        rejections: Iterable[tuple[str, str]] = (),
    ) -> tuple[dict[tuple[str, str], list[int]], int, int]:
        """Store (robot_id, boot_id, record) items in one committed transaction; a new
        command_result record answers its command in the audit log in the same transaction.

        Returns ({(robot, boot): sequences now held (new or duplicate)}, stored, duplicates)."""
        result = self.commit_batch(items, rejections)
        return result.held, result.stored, result.duplicates

    def commit_batch(
        self,
        items: Iterable[tuple[str, str, dict[str, Any]]],
        rejections: Iterable[tuple[str, str]] = (),
        refused: Iterable[tuple[str, str, int, str, str]] = (),
    ) -> BatchResult:
        """:meth:`insert_batch`, and ``refused`` (robot_id, boot_id, sequence, topic, reason)
        records: each one's key is kept (and a rejection row written the first time only) and
        its sequence counts as held (acknowledged)."""
        result = BatchResult()
        held = result.held
        now = time.time()
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                for robot_id, boot_id, rec in items:
                    key = (robot_id, boot_id)
                    if key not in held:
                        held[key] = []
                        self._db.execute(
                            "INSERT OR IGNORE INTO boots (robot_id, boot_id, first_seen_unix_s) "
                            "VALUES (?, ?, ?)",
                            (robot_id, boot_id, now),
                        )
                    cur = self._db.execute(
                        "INSERT OR IGNORE INTO records (robot_id, boot_id, sequence, kind, time_s,"
                        " received_unix_s, body) VALUES (?, ?, ?, ?, ?, ?, ?)",
                        (
                            robot_id,
                            boot_id,
                            rec["sequence"],
                            rec["kind"],
                            rec["time_s"],
                            now,
                            json.dumps(rec, separators=(",", ":"), allow_nan=False),
                        ),
                    )
                    if cur.rowcount:
                        result.stored += 1
                        if rec["kind"] == "command_result" and not self._answer(robot_id, rec, now):
                            result.unknown_origin.append((robot_id, rec["command"], rec["counter"]))
                    else:
                        result.duplicates += 1
                    held[key].append(rec["sequence"])
                for robot_id, boot_id, seq, topic, reason in refused:
                    cur = self._db.execute(
                        "INSERT OR IGNORE INTO refused_records (robot_id, boot_id, sequence, "
                        "received_unix_s, reason) VALUES (?, ?, ?, ?, ?)",
                        (robot_id, boot_id, seq, now, reason[:500]),
                    )
                    if cur.rowcount:
                        result.new_refusals.append((robot_id, boot_id, seq, reason))
                        self._db.execute(
                            "INSERT INTO rejections (received_unix_s, topic, reason) "
                            "VALUES (?, ?, ?)",
                            (now, topic[:200], reason[:500]),
                        )
                    held.setdefault((robot_id, boot_id), []).append(seq)
                for topic, reason in rejections:
                    self._db.execute(
                        "INSERT INTO rejections (received_unix_s, topic, reason) VALUES (?, ?, ?)",
                        (now, topic[:200], reason[:500]),
                    )
                self._db.execute("COMMIT")  # durable before anything is acknowledged
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        return result

    def _answer(self, robot_id: str, rec: dict[str, Any], now: float) -> bool:
        """Complete the audit row of the command a robot answered; False if this station never
        issued a command with that counter and the robot accepted it: then the audit log gets
        a row of unknown origin and the station an alarm (inside the caller's transaction)."""
        outcome = ACCEPTED if rec["accepted"] else REJECTED
        cur = self._db.execute(
            "UPDATE commands SET outcome = ?, reason = ?, answered_unix_s = ? WHERE robot_id = ? "
            "AND counter = ? AND outcome = ?",
            (outcome, rec["reason"], now, robot_id, rec["counter"], SENT),
        )
        if cur.rowcount or not rec["accepted"]:
            return True
        known = self._db.execute(
            "SELECT 1 FROM commands WHERE robot_id = ? AND counter = ? LIMIT 1",
            (robot_id, rec["counter"]),
        ).fetchone()
        if known:  # answered before: a stop the robot honoured again
            return True
        reason = "accepted by the robot; this station never issued it (a leaked key?)"
        self._db.execute(
            "INSERT INTO commands (robot_id, command, counter, user, role, source, address, "
            "sent_unix_s, outcome, reason, answered_unix_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, "
            "?, ?)",
            (
                robot_id,
                rec["command"],
                rec["counter"],
                UNKNOWN_ORIGIN,
                UNKNOWN_ORIGIN,
                UNKNOWN_ORIGIN,
                UNKNOWN_ORIGIN,
                now,
                outcome,
                reason,
                now,
            ),
        )
        self._db.execute(
            "INSERT INTO station_alarms (robot_id, time_unix_s, alarm, reason) VALUES (?, ?, ?, ?)",
            (
                robot_id,
                now,
                UNKNOWN_ORIGIN_ALARM,
                f"{robot_id} accepted {rec['command']} (counter {rec['counter']}), which this "
                "station never sent: someone else holds its command key",
            ),
        )
        return False

    def advance_contiguous(self, robot_id: str, boot_id: str) -> int:
        """Highest n such that sequences 0..n of the boot are all stored or refused (-1 if 0
        is missing)."""
        with self._lock:
            row = self._db.execute(
                "SELECT highest_contiguous FROM boots WHERE robot_id = ? AND boot_id = ?",
                (robot_id, boot_id),
            ).fetchone()
            high = -1 if row is None else int(row[0])
            while True:
                seqs = [
                    s
                    for (s,) in self._db.execute(
                        "SELECT sequence FROM records WHERE robot_id = ? AND boot_id = ? AND "
                        "sequence > ? UNION SELECT sequence FROM refused_records WHERE "
                        "robot_id = ? AND boot_id = ? AND sequence > ? ORDER BY sequence "
                        "LIMIT 2000",
                        (robot_id, boot_id, high, robot_id, boot_id, high),
                    )
                ]
                moved = False
                for s in seqs:
                    if s != high + 1:
                        break
                    high = s
                    moved = True
                if not moved or len(seqs) < 2000:
                    break
            self._db.execute(
                "UPDATE boots SET highest_contiguous = ? WHERE robot_id = ? AND boot_id = ?",
                (high, robot_id, boot_id),
            )
        return high

    def put_profile(self, robot_id: str, profile: dict[str, Any]) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO profiles (robot_id, body) VALUES (?, ?) ON CONFLICT"
                "(robot_id) DO UPDATE SET body = excluded.body",
                (robot_id, json.dumps(profile)),
            )

    def issue_command(
        self,
        robot_id: str,
        command: str,
        value: float | None,
        *,
        user: str,
        role: str,
        source: str,
        address: str,
        lifetime_s: float,
    ) -> int:
        """Reserve the next counter and write the audit row (outcome ``sent``) in one
        transaction; the counter. The counter is above every one issued before, even if this
        store was lost (it is at least the wall clock in milliseconds)."""
        now = time.time()
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                row = self._db.execute(
                    "SELECT counter FROM command_counters WHERE robot_id = ?", (robot_id,)
                ).fetchone()
                counter = self._next_counter(robot_id, row[0] if row else -1, now)
                self._db.execute(
                    "INSERT INTO command_counters (robot_id, counter) VALUES (?, ?) "
                    "ON CONFLICT(robot_id) DO UPDATE SET counter = excluded.counter",
                    (robot_id, counter),
                )
                self._db.execute(
                    "INSERT INTO commands (robot_id, command, temperature_difference_limit_k, "
                    "counter, user, role, source, address, sent_unix_s, expires_unix_s, outcome)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        robot_id,
                        command,
                        value,
                        counter,
                        user,
                        role,
                        source,
                        address,
                        now,
                        now + lifetime_s,
                        SENT,
                    ),
                )
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        return counter

    @staticmethod
    def _next_counter(robot_id: str, last: int, now: float) -> int:
        """Above the last one and at least the clock in milliseconds; the clock's own if the last
        is ahead of the clock by more than the robots allow (this clock went back: the robots
        take this station's commands again once their last counter is passed, at most that
        allowance later)."""
        counter = max(last + 1, counter_at(now))
        if counter > counter_at(now + CLOCK_SKEW_S):
            log.warning(
                "ground: the command counter of %s (%d) is ahead of this station's clock; "
                "counting from the clock again (%d)",
                robot_id,
                last,
                counter_at(now),
            )
            counter = counter_at(now)
        return counter

    def refuse_command(
        self,
        robot_id: str,
        command: str,
        value: Any,
        *,
        user: str,
        role: str,
        source: str,
        address: str,
        reason: str,
    ) -> None:
        """Audit a command the ground station refused to send (never reached the robot). The
        value is stored only if it is a finite number (else null, and its text in the reason:
        a stored inf/NaN would reach every page that shows the audit log)."""
        shown = finite_float(value)
        if value is not None and shown is None:
            reason = f"{reason} [temperature_difference_limit_k given: {str(value)[:40]}]"
        with self._lock:
            self._db.execute(
                "INSERT INTO commands (robot_id, command, temperature_difference_limit_k, user, "
                "role, source, address, sent_unix_s, outcome, reason) VALUES "
                "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    robot_id[:64],
                    command[:64],
                    shown,
                    user,
                    role,
                    source,
                    address,
                    time.time(),
                    REFUSED,
                    reason[:500],
                ),
            )

    def record_login(self, user: str, address: str, outcome: str) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO logins (time_unix_s, user, address, outcome) VALUES (?, ?, ?, ?)",
                (time.time(), user[:64], address[:64], outcome),
            )

    # ------------------------------------------------------------ operations
    def prune(
        self, telemetry_older_than_s: float, events_older_than_s: float, now: float | None = None
    ) -> dict[str, int]:
        """Delete telemetry received more than ``telemetry_older_than_s`` ago and alarms,
        command results, rejections, logins and audit rows older than ``events_older_than_s``
        (0: keep). The number deleted per table."""
        t = time.time() if now is None else now
        out: dict[str, int] = {}
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                if telemetry_older_than_s > 0:
                    out["telemetry"] = self._db.execute(
                        "DELETE FROM records WHERE kind = 'telemetry' AND received_unix_s < ?",
                        (t - telemetry_older_than_s,),
                    ).rowcount
                if events_older_than_s > 0:
                    cut = t - events_older_than_s
                    out["events"] = self._db.execute(
                        "DELETE FROM records WHERE kind != 'telemetry' AND received_unix_s < ?",
                        (cut,),
                    ).rowcount
                    for table, column in (
                        ("rejections", "received_unix_s"),
                        ("refused_records", "received_unix_s"),
                        ("logins", "time_unix_s"),
                        ("commands", "sent_unix_s"),
                        ("station_alarms", "time_unix_s"),
                    ):
                        out[table] = self._db.execute(
                            f"DELETE FROM {table} WHERE {column} < ?", (cut,)
                        ).rowcount
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        return out

    def backup(
        self,
        target: str | os.PathLike[str],
        step_pages: int = 0,
        pause_s: float = 0.0,
        between_steps: Callable[[], None] | None = None,
    ) -> Path:
        """An online copy of the whole database (a consistent snapshot while the station keeps
        writing), written 0600 under a temporary name, then renamed.

        ``step_pages`` > 0 (the station's own backups): copied from the writer connection
        ``step_pages`` at a time, the writer's lock held only during a step and released for
        ``pause_s`` (and ``between_steps``, a test's hook) between steps, so ingest commits
        between steps and is never held up longer than one step; what it commits meanwhile is
        in the copy (SQLite updates a backup for writes on its source connection). If another
        process writes meanwhile (``ground command``'s audit rows), the copy restarts; after
        :data:`BACKUP_MAX_RESTARTS` it is made in one step instead. ``step_pages`` 0 (another
        process's copy, ``ground backup``): one step, a single read transaction on a
        connection of its own (a step-by-step backup restarts on every write of the station)."""
        final = Path(target)
        tmp = final.with_name(f".{final.name}.partial")
        tmp.unlink(missing_ok=True)
        private_file(tmp)
        dest = sqlite3.connect(str(tmp))
        try:
            try:
                if step_pages <= 0:
                    raise BackupRestarted("one step asked for")
                self._stepped_backup(dest, step_pages, pause_s, between_steps)
            except BackupRestarted:
                source = sqlite3.connect(self.path)
                try:
                    source.backup(dest, pages=-1)
                finally:
                    source.close()
        finally:
            dest.close()
        os.replace(tmp, final)
        return final

    def _stepped_backup(
        self,
        dest: sqlite3.Connection,
        step_pages: int,
        pause_s: float,
        between_steps: Callable[[], None] | None,
    ) -> None:
        restarts = 0
        last_remaining: int | None = None

        def progress(status: int, remaining: int, total: int) -> None:
            nonlocal restarts, last_remaining
            if last_remaining is not None and remaining > last_remaining:
                restarts += 1  # another connection wrote: SQLite started the copy again
                if restarts > BACKUP_MAX_RESTARTS:
                    log.info("ground: the backup restarted %d times; copying in one step", restarts)
                    raise BackupRestarted(f"restarted {restarts} times")
            last_remaining = remaining
            if remaining == 0:
                return
            self._lock.release()  # ingest commits now
            try:
                if between_steps is not None:
                    between_steps()
                time.sleep(pause_s)
            finally:
                self._lock.acquire()

        with self._lock:
            self._db.backup(dest, pages=step_pages, progress=progress)
