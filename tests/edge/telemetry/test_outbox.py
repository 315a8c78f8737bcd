"""The durable outbox: order, acks, crash survival, the drop policy (alarms never dropped)."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
from pathlib import Path

from linewalk.edge.telemetry.outbox import Outbox

ALARM = {"alarm": "overspeed", "reason": "test", "position_m": 1.0}


def test_append_pending_ack(tmp_path: Path) -> None:
    box = Outbox(str(tmp_path / "o.db"))
    seqs = box.append_many([("telemetry", {"position_m": float(i)}, float(i)) for i in range(10)])
    assert seqs == list(range(10)) and len(box) == 10
    rows = box.pending(0, 4)
    assert [r.sequence for r in rows] == [0, 1, 2, 3]
    body = json.loads(rows[1].body)
    assert (
        body["sequence"] == 1 and body["kind"] == "telemetry" and body["dropped_record_count"] == 0
    )
    assert box.acknowledge(box.boot_id, [[2, 3], [7, 7]], highest_contiguous=0) == 4
    assert [s for _, s in box.all_keys()] == [1, 4, 5, 6, 8, 9]
    assert box.acknowledge("f" * 32, [[0, 100]]) == 0  # another boot's ack deletes nothing
    box.close()


def _writer(path: str, ready: multiprocessing.synchronize.Event) -> None:  # type: ignore[name-defined]
    box = Outbox(path)
    box.append_many([("telemetry", {"i": i}, 0.0) for i in range(100)])
    ready.set()
    while True:
        box.append("telemetry", {}, 0.0)


def test_records_survive_a_killed_process(tmp_path: Path) -> None:
    path = str(tmp_path / "o.db")
    ready = multiprocessing.get_context("fork").Event()
    proc = multiprocessing.get_context("fork").Process(target=_writer, args=(path, ready))
    proc.start()
    assert ready.wait(20)
    os.kill(proc.pid, signal.SIGKILL)
    proc.join()
    box = Outbox(path)  # a new boot; the old boot's rows are all there, contiguous from 0
    keys = box.all_keys()
    old = [s for b, s in keys if b != box.boot_id]
    assert len(old) >= 100 and old == list(range(len(old)))
    assert box.append("telemetry", {}, 0.0) == 0  # the new boot counts from 0
    box.close()


def test_drop_policy_oldest_telemetry_first_never_alarms(tmp_path: Path) -> None:
    box = Outbox(str(tmp_path / "o.db"), budget_records=50)
    box.append_many([("alarm", ALARM, 0.0) for _ in range(5)])
    for i in range(200):
        box.append("telemetry", {"i": i}, float(i))
    kinds = [json.loads(r.body) for r in box.pending(0, 1000)]
    alarms = [r for r in kinds if r["kind"] == "alarm"]
    telemetry = [r for r in kinds if r["kind"] == "telemetry"]
    assert len(alarms) == 6  # the five, plus the telemetry_dropped alarm
    assert any(a["alarm"] == "telemetry_dropped" for a in alarms)
    assert len(box) <= 51 and box.dropped == 200 - len(telemetry)
    assert [r["i"] for r in telemetry] == list(range(200 - len(telemetry), 200))  # newest kept
    # alarms alone may take it over budget: they are never dropped
    box.append_many([("alarm", ALARM, 0.0) for _ in range(100)])
    assert sum(json.loads(r.body)["kind"] == "alarm" for r in box.pending(0, 1000)) == 106
    box.close()


def test_meta_counter_is_durable(tmp_path: Path) -> None:
    box = Outbox(str(tmp_path / "o.db"))
    box.set_meta("last_command_counter", 42)
    box.close()
    assert Outbox(str(tmp_path / "o.db")).get_meta("last_command_counter", -1) == 42
