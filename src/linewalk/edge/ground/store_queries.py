"""The ground store's reading side: the dashboard's and the exports' queries on the reader
connection (:class:`linewalk.edge.ground.store.GroundStore` inherits them)."""

from __future__ import annotations

import json
import re
import sqlite3
import threading
from collections.abc import Iterator, Sequence
from typing import Any

from linewalk.edge.ground.store_csv import csv_chunks
from linewalk.edge.ground.store_schema import (
    ALARM_COLUMNS,
    COMMAND_COLUMNS,
    STATION_ALARM_COLUMNS,
    TELEMETRY_COLUMNS,
)

#: rows read from the database at a time by the exports (memory stays bounded)
PAGE_ROWS = 5000
#: what a field name taken out of a record's body in SQL must look like
FIELD_NAME = re.compile(r"^[a-z][a-z0-9_]{0,80}$")


class StoreQueries:
    """The queries of :class:`~linewalk.edge.ground.store.GroundStore`, on its reader connection
    ``_rdb`` behind ``_rlock`` (set by the store)."""

    _rdb: sqlite3.Connection
    _rlock: threading.Lock

    def _read(self, query: str, args: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        with self._rlock:
            return self._rdb.execute(query, args).fetchall()

    # ------------------------------------------------------------ reading
    def robots(self) -> list[str]:
        return [r for (r,) in self._read("SELECT DISTINCT robot_id FROM boots ORDER BY robot_id")]

    def boots(self, robot_id: str) -> list[str]:
        return [
            b
            for (b,) in self._read(
                "SELECT boot_id FROM boots WHERE robot_id = ? ORDER BY first_seen_unix_s",
                (robot_id,),
            )
        ]

    def boots_page(self, robot_id: str, limit: int, offset: int = 0) -> tuple[list[str], int]:
        """A page of a robot's boots, the newest first (``offset`` of them skipped), and how
        many it has in all."""
        total = self._read("SELECT COUNT(*) FROM boots WHERE robot_id = ?", (robot_id,))[0][0]
        page = [
            b
            for (b,) in self._read(
                "SELECT boot_id FROM boots WHERE robot_id = ? "
                "ORDER BY first_seen_unix_s DESC, boot_id DESC LIMIT ? OFFSET ?",
                (robot_id, limit, offset),
            )
        ]
        return page, int(total)

    def has_boot(self, robot_id: str, boot_id: str) -> bool:
        return bool(
            self._read(
                "SELECT 1 FROM boots WHERE robot_id = ? AND boot_id = ?", (robot_id, boot_id)
            )
        )

    def profile(self, robot_id: str) -> dict[str, Any] | None:
        rows = self._read("SELECT body FROM profiles WHERE robot_id = ?", (robot_id,))
        return json.loads(rows[0][0]) if rows else None

    def latest(
        self, robot_id: str, kind: str = "telemetry", limit: int = 1
    ) -> list[dict[str, Any]]:
        """The last ``limit`` records of a kind as received (newest first), each with the
        ground's ``received_unix_s``."""
        rows = self._read(
            "SELECT boot_id, received_unix_s, body FROM records WHERE robot_id = ? "
            "AND kind = ? ORDER BY id DESC LIMIT ?",
            (robot_id, kind, limit),
        )
        return [{"boot_id": b, "received_unix_s": r, **json.loads(body)} for b, r, body in rows]

    def keys(self, robot_id: str | None = None) -> list[tuple[str, str, int]]:
        q = "SELECT robot_id, boot_id, sequence FROM records"
        args: tuple[Any, ...] = ()
        if robot_id is not None:
            q += " WHERE robot_id = ?"
            args = (robot_id,)
        return [(r, b, int(s)) for r, b, s in self._read(q, args)]

    def count(self, kind: str | None = None) -> int:
        if kind is None:
            return int(self._read("SELECT COUNT(*) FROM records")[0][0])
        return int(self._read("SELECT COUNT(*) FROM records WHERE kind = ?", (kind,))[0][0])

    def rejections(self, limit: int = 100) -> list[tuple[float, str, str]]:
        return [
            (float(t), str(tp), str(r))
            for t, tp, r in self._read(
                "SELECT received_unix_s, topic, reason FROM rejections ORDER BY id DESC LIMIT ?",
                (limit,),
            )
        ]

    def logins(self, limit: int = 100) -> list[dict[str, Any]]:
        return [
            {"time_unix_s": t, "user": u, "address": a, "outcome": o}
            for t, u, a, o in self._read(
                "SELECT time_unix_s, user, address, outcome FROM logins ORDER BY id DESC LIMIT ?",
                (limit,),
            )
        ]

    def correct_logins(
        self, since_unix_s: float, limit: int = 10_000
    ) -> list[tuple[str, str, float]]:
        """(user, address, time of the last correct login) of the pairs that logged in since."""
        rows = self._read(
            "SELECT user, address, MAX(time_unix_s) AS t FROM logins WHERE outcome = 'ok' "
            "AND time_unix_s >= ? GROUP BY user, address ORDER BY t DESC LIMIT ?",
            (since_unix_s, limit),
        )
        return [(u, a, float(t)) for u, a, t in rows]

    def commands(self, robot_id: str | None = None, limit: int = 20) -> list[dict[str, Any]]:
        """The audit log, newest first."""
        q = f"SELECT {', '.join(COMMAND_COLUMNS)} FROM commands"
        args: list[Any] = []
        if robot_id is not None:
            q += " WHERE robot_id = ?"
            args.append(robot_id)
        q += " ORDER BY id DESC LIMIT ?"
        args.append(limit)
        return [dict(zip(COMMAND_COLUMNS, row, strict=False)) for row in self._read(q, args)]

    def station_alarms(self, robot_id: str, limit: int = 20) -> list[dict[str, Any]]:
        """The station's own alarms about a robot (a command of unknown origin), newest first."""
        q = f"SELECT {', '.join(STATION_ALARM_COLUMNS)} FROM station_alarms WHERE robot_id = ?"
        rows = self._read(q + " ORDER BY id DESC LIMIT ?", (robot_id, limit))
        return [dict(zip(STATION_ALARM_COLUMNS, row, strict=True)) for row in rows]

    def history(
        self,
        robot_id: str,
        kind: str = "telemetry",
        boot_id: str | None = None,
        limit: int = 100_000,
    ) -> list[dict[str, Any]]:
        """Records of a robot in the order received (oldest first): the last ``limit``."""
        q = "SELECT boot_id, body FROM records WHERE robot_id = ? AND kind = ?"
        args: list[Any] = [robot_id, kind]
        if boot_id:
            q += " AND boot_id = ?"
            args.append(boot_id)
        q += " ORDER BY id DESC LIMIT ?"
        args.append(limit)
        rows = self._read(q, args)
        return [
            {"robot_id": robot_id, "boot_id": b, **json.loads(body)} for b, body in reversed(rows)
        ]

    def records_of(self, robot_id: str, kind: str, boot_id: str | None = None) -> int:
        """How many records of a kind the store holds for a robot (or one of its boots)."""
        where = "robot_id = ? AND kind = ?" + (" AND boot_id = ?" if boot_id else "")
        args: list[Any] = [robot_id, kind, *([boot_id] if boot_id else [])]
        return int(self._read(f"SELECT COUNT(*) FROM records WHERE {where}", args)[0][0])

    def sampled(
        self, robot_id: str, kind: str, boot_id: str | None, points: int
    ) -> list[dict[str, Any]]:
        """At most ``points`` records spread evenly over all of a robot's (or a boot's)
        records of a kind, oldest first, the last one always included (for the charts)."""
        where = "robot_id = ? AND kind = ?" + (" AND boot_id = ?" if boot_id else "")
        args: list[Any] = [robot_id, kind, *([boot_id] if boot_id else [])]
        total = int(self._read(f"SELECT COUNT(*) FROM records WHERE {where}", args)[0][0])
        step = max(1, -(-total // max(points, 1)))
        rows = self._read(
            f"SELECT boot_id, body FROM (SELECT boot_id, body, ROW_NUMBER() OVER (ORDER BY id) "
            f"AS n FROM records WHERE {where}) WHERE (? - n) % ? = 0 ORDER BY n",
            [*args, total, step],
        )
        return [{"robot_id": robot_id, "boot_id": b, **json.loads(body)} for b, body in rows]

    def sampled_columns(
        self, robot_id: str, kind: str, boot_id: str | None, fields: Sequence[str], points: int
    ) -> dict[str, list[Any]]:
        """The records :meth:`sampled` picks, as one list per field (None where a record has
        none), taken out of the bodies by SQLite: only those values reach Python, so memory
        is bounded by ``points`` × ``len(fields)``, not by the records' size."""
        for name in fields:
            if not FIELD_NAME.match(name):
                raise ValueError(
                    f"field {name[:60]!r}: expected a name matching {FIELD_NAME.pattern}"
                )
        where = "robot_id = ? AND kind = ?" + (" AND boot_id = ?" if boot_id else "")
        args: list[Any] = [robot_id, kind, *([boot_id] if boot_id else [])]
        total = int(self._read(f"SELECT COUNT(*) FROM records WHERE {where}", args)[0][0])
        step = max(1, -(-total // max(points, 1)))
        values = ", ".join(f"json_extract(body, '$.{name}')" for name in fields) or "NULL"
        rows = self._read(
            f"SELECT {values} FROM records WHERE id IN (SELECT id FROM (SELECT id, ROW_NUMBER() "
            f"OVER (ORDER BY id) AS n FROM records WHERE {where}) WHERE (? - n) % ? = 0) "
            "ORDER BY id",
            [*args, total, step],
        )
        return {name: [row[i] for row in rows] for i, name in enumerate(fields)}

    def _pages(self, robot_id: str, kind: str, boot_id: str | None) -> Iterator[dict[str, Any]]:
        """Every record of a kind, oldest first, read PAGE_ROWS at a time."""
        last = 0
        while True:
            q = (
                "SELECT id, boot_id, body FROM records WHERE robot_id = ? AND kind = ? AND "
                "id > ?" + (" AND boot_id = ?" if boot_id else "") + " ORDER BY id LIMIT ?"
            )
            rows = self._read(q, [robot_id, kind, last, *([boot_id] if boot_id else []), PAGE_ROWS])
            for row_id, boot, body in rows:
                yield {"robot_id": robot_id, "boot_id": boot, **json.loads(body)}
                last = row_id
            if len(rows) < PAGE_ROWS:
                return

    def history_csv(self, robot_id: str, boot_id: str | None = None) -> Iterator[str]:
        """All telemetry of a robot (or a boot) as CSV text chunks, read a page at a time
        (header: the schema's field names)."""
        return csv_chunks(TELEMETRY_COLUMNS, self._pages(robot_id, "telemetry", boot_id))

    def alarms_csv(self, robot_id: str, boot_id: str | None = None) -> Iterator[str]:
        return csv_chunks(ALARM_COLUMNS, self._pages(robot_id, "alarm", boot_id))

    def commands_csv(self, robot_id: str | None = None, limit: int = 100_000) -> Iterator[str]:
        return csv_chunks(COMMAND_COLUMNS, reversed(self.commands(robot_id, limit)))
