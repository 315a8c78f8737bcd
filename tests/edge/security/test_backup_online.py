"""Issue 25 row 13: a backup while robots published cut ingest from 1,740 to 1,046–1,191
records/s (one step: a single read of the whole database at full speed, holding one snapshot).
Now the station's own backups copy in steps from the writer connection, releasing the writer
between steps: ingest commits between them, and what it commits meanwhile is in the copy."""

from __future__ import annotations

import logging
import sqlite3
import threading
from pathlib import Path

from telemetry.test_schema import telemetry

from linewalk.edge.ground.config import BackupSettings, RetentionSettings
from linewalk.edge.ground.service import Maintenance
from linewalk.edge.ground.store import GroundStore

from .conftest import probe

BOOT = "boot-1"


def test_ingest_commits_between_the_steps_of_a_backup_and_is_in_the_copy(
    tmp_path: Path,
) -> None:
    store = GroundStore(tmp_path / "ground.db")
    for start in range(0, 4000, 1000):
        store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(start, start + 1000)])
    steps = 0
    committed_meanwhile: list[int] = []

    def ingest_meanwhile() -> None:  # a batch from a robot, committed on another thread
        nonlocal steps
        steps += 1
        if steps > 3:
            return
        first = 4000 + 100 * (steps - 1)
        worker = threading.Thread(
            target=store.insert_batch,
            args=([("r1", BOOT, telemetry(i)) for i in range(first, first + 100)],),
        )
        worker.start()
        worker.join(30)  # would never end if the backup held the writer throughout
        assert not worker.is_alive(), "ingest was held up by the backup"
        committed_meanwhile.append(100)

    copy = store.backup(tmp_path / "copy.db", 32, 0.0, ingest_meanwhile)
    with sqlite3.connect(str(copy)) as db:
        rows = db.execute("SELECT COUNT(*) FROM records").fetchone()[0]
        integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
    probe(
        "backup_online",
        "a backup in steps of 32 pages of 4,000 records, 3 batches of 100 committed meanwhile",
        f"{steps} steps; the copy holds {rows} records ({integrity})",
    )
    assert steps > 3 and committed_meanwhile == [100, 100, 100]
    assert rows == 4300 and integrity == "ok"
    store.close()


def test_the_station_backs_up_in_steps(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(50)])
    calls: list[tuple[int, float]] = []
    original = GroundStore.backup

    def spy(self, target, step_pages=0, pause_s=0.0, between_steps=None):  # type: ignore[no-untyped-def]
        calls.append((step_pages, pause_s))
        return original(self, target, step_pages, pause_s, between_steps)

    monkeypatch.setattr(GroundStore, "backup", spy)
    maintenance = Maintenance(store, RetentionSettings(), BackupSettings(), tmp_path / "backups")
    path = maintenance.back_up()
    with sqlite3.connect(str(path)) as db:
        assert db.execute("SELECT COUNT(*) FROM records").fetchone()[0] == 50
    assert calls and calls[0][0] > 0 and calls[0][1] > 0
    store.close()


def test_a_copy_from_another_process_falls_back_to_one_step(tmp_path: Path, caplog) -> None:  # type: ignore[no-untyped-def]
    caplog.set_level(logging.INFO, "linewalk.edge.ground")
    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(2000)])
    other = sqlite3.connect(str(tmp_path / "ground.db"), isolation_level=None)
    n = 0

    def other_writer() -> None:  # another connection writes at every step: the copy restarts
        nonlocal n
        n += 1
        other.execute(
            "INSERT INTO logins (time_unix_s, user, address, outcome) VALUES (?, 'x', 'y', 'ok')",
            (float(n),),
        )

    copy = store.backup(tmp_path / "copy.db", 8, 0.0, other_writer)
    with sqlite3.connect(str(copy)) as db:
        assert db.execute("SELECT COUNT(*) FROM records").fetchone()[0] == 2000
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert "copying in one step" in caplog.text
    other.close()
    store.close()
