"""Operations: the store's files are private, retention deletes by age, an online backup is a
consistent copy while the station writes, old backups are pruned."""

from __future__ import annotations

import os
import sqlite3
import stat
import threading
import time
from pathlib import Path

from linewalk.edge.ground.config import BackupSettings, RetentionSettings
from linewalk.edge.ground.service import Maintenance
from linewalk.edge.ground.store import GroundStore
from linewalk.edge.telemetry.schema import AlarmKind

from .conftest import ROOT, python_cli
from .test_schema import telemetry

BOOT = "d" * 32


def _alarm(seq: int) -> dict[str, object]:
    return {
        "sequence": seq,
        "kind": "alarm",
        "time_s": 1.0,
        "wall_time_unix_s": 1.8e9,
        "alarm": AlarmKind.OVERSPEED.value,
        "reason": "test",
        "position_m": 1.0,
    }


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_store_files_are_private_and_retention_deletes_by_age(tmp_path: Path) -> None:
    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(10)] + [("r1", BOOT, _alarm(10))])
    store.record_login("op", "127.0.0.1", "ok")
    for name in ("ground.db", "ground.db-wal", "ground.db-shm"):
        assert _mode(tmp_path / name) == 0o600, name
    now = time.time()
    assert store.prune(3600.0, 7200.0, now=now) == {
        "telemetry": 0,
        "events": 0,
        "rejections": 0,
        "refused_records": 0,
        "logins": 0,
        "commands": 0,
        "station_alarms": 0,
    }
    later = now + 5000.0  # telemetry older than an hour, events younger than two
    assert store.prune(3600.0, 7200.0, now=later)["telemetry"] == 10
    assert store.count("telemetry") == 0 and store.count("alarm") == 1
    assert store.prune(3600.0, 7200.0, now=now + 8000.0)["events"] == 1
    assert store.logins() == [] and store.count() == 0
    assert store.prune(0.0, 0.0, now=now + 1e9) == {}  # 0 keeps forever
    store.close()


def test_online_backup_while_writing(tmp_path: Path) -> None:
    store = GroundStore(tmp_path / "ground.db")
    stop = threading.Event()

    def write() -> None:
        seq = 0
        while not stop.is_set():
            store.insert_batch([("r1", BOOT, telemetry(seq + i)) for i in range(50)])
            seq += 50

    writer = threading.Thread(target=write)
    writer.start()
    time.sleep(0.3)
    maintenance = Maintenance(
        store, RetentionSettings(), BackupSettings(keep=2), tmp_path / "backups"
    )
    copies = [maintenance.back_up() for _ in range(3)]
    time.sleep(1.1)  # a new name each second
    copies.append(maintenance.back_up())
    stop.set()
    writer.join()
    kept = sorted((tmp_path / "backups").glob("ground-*.db"))
    assert len(kept) == 2 and copies[-1] in kept
    with sqlite3.connect(str(copies[-1])) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        n, distinct, high = db.execute(
            "SELECT COUNT(*), COUNT(DISTINCT sequence), MAX(sequence) FROM records"
        ).fetchone()
    assert n == distinct == high + 1 and n % 50 == 0  # whole transactions only
    assert 0 < n <= store.count()
    assert _mode(copies[-1]) == 0o600
    store.close()


def test_backup_command(tmp_path: Path) -> None:
    from linewalk.edge.ground.config import render_config

    (tmp_path / "ground.toml").write_text(render_config(8883, 8443))
    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(7)])
    proc = python_cli(
        "ground",
        "backup",
        "--config",
        str(tmp_path / "ground.toml"),
        "--out",
        str(tmp_path / "copy.db"),
    )
    assert proc.wait(60) == 0
    with sqlite3.connect(str(tmp_path / "copy.db")) as db:
        assert db.execute("SELECT COUNT(*) FROM records").fetchone()[0] == 7
    store.close()


def test_deploy_files_start_what_the_docs_say() -> None:
    """The systemd unit and the compose file run `linewalk ground serve --config ...` as the
    command line parses it, and the broker with the config `ground init` writes."""
    import json
    import re
    import shlex

    from linewalk.edge.cli.main import build_parser

    unit = (ROOT / "deploy/systemd/linewalk-ground.service").read_text()
    exec_start = shlex.split(re.search(r"^ExecStart=(.*)$", unit, re.MULTILINE).group(1))  # type: ignore[union-attr]
    assert exec_start[0].endswith("/bin/linewalk")
    args = build_parser().parse_args(exec_start[1:])
    assert args.command_name == "ground" and args.action == "serve"
    assert str(args.config).endswith("/ground.toml")
    broker = (ROOT / "deploy/systemd/linewalk-broker.service").read_text()
    assert (
        "ExecStart=/usr/sbin/mosquitto -c /var/lib/linewalk/edge/ground/broker/mosquitto.conf"
        in broker
    )
    compose = (ROOT / "deploy/compose/compose.yaml").read_text()
    commands = [json.loads(m) for m in re.findall(r"^\s+command: (\[.*\])$", compose, re.MULTILINE)]
    assert [c[0] for c in commands] == ["mosquitto", "linewalk"]
    assert commands[0][2].endswith("/broker/mosquitto.conf")
    args = build_parser().parse_args(commands[1][1:])
    assert (
        args.command_name == "ground"
        and args.action == "serve"
        and str(args.config).endswith("/ground.toml")
    )


def test_charts_sample_the_whole_history_and_exports_read_in_pages(
    tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    import linewalk.edge.ground.store_queries as store_module

    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(10)])
    # at most the points asked for, spread over the whole history, the newest included
    assert [r["sequence"] for r in store.sampled("r1", "telemetry", None, 4)] == [0, 3, 6, 9]
    assert [r["sequence"] for r in store.sampled("r1", "telemetry", BOOT, 3)] == [1, 5, 9]
    assert len(store.sampled("r1", "telemetry", None, 100)) == 10
    monkeypatch.setattr(store_module, "PAGE_ROWS", 3)  # pages of 3 rows: 4 reads for 10
    lines = "".join(store.history_csv("r1")).splitlines()
    assert len(lines) == 11 and [int(x.split(",")[2]) for x in lines[1:]] == list(range(10))
    store.close()


def test_the_history_says_how_many_records_are_stored_and_how_many_it_charts(
    tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """Issue 26: the history page called the charted sample "N telemetry records"; the data
    carries the stored counts beside the points and alarms it sends."""
    from types import SimpleNamespace

    import linewalk.edge.ground.web_live as web_live

    store = GroundStore(tmp_path / "ground.db")
    store.insert_batch([("r1", BOOT, telemetry(i)) for i in range(640)])
    store.insert_batch([("r1", BOOT, _alarm(1000 + i)) for i in range(7)])
    store.insert_batch([("r2", BOOT, telemetry(i)) for i in range(5)])
    monkeypatch.setattr(web_live, "HISTORY_MAX_ALARMS", 3)
    data = web_live.history_columns(SimpleNamespace(store=store), "r1", None, 100)  # type: ignore[arg-type]
    assert data["telemetry_stored"] == 640 and len(data["time_unix_s"]) <= 100
    assert data["alarms_stored"] == 7 and len(data["alarms"]) == 3
    assert store.records_of("r1", "telemetry", BOOT) == 640
    assert store.records_of("r1", "telemetry", "e" * 32) == 0
    assert (
        web_live.history_columns(SimpleNamespace(store=store), "r2", None, 100)[  # type: ignore[arg-type]
            "telemetry_stored"
        ]
        == 5
    )
    store.close()


def test_the_history_page_says_stored_and_charted_apart() -> None:
    """The page's status line (static/history.js's historyStatus, run in node)."""
    import json
    import re
    import shutil
    import subprocess

    import pytest

    node = shutil.which("node")
    if node is None:
        pytest.skip(
            "needs node (the browser test, tests/edge/telemetry/test_dashboard.py, runs it)"
        )
    source = (ROOT / "src/linewalk/edge/ground/static/history.js").read_text()
    found = re.search(r"^const historyStatus = .*?^};$", source, re.DOTALL | re.MULTILINE)
    assert found, "history.js has no historyStatus"

    def status(data: dict[str, object]) -> str:
        script = f"const clock = t => 't' + t;\n{found.group(0)}\n"
        script += f"console.log(historyStatus({json.dumps(data)}));\n"
        return subprocess.run(
            [node, "-e", script], capture_output=True, text=True, check=True
        ).stdout.strip()

    sampled = {
        "time_unix_s": [1, 2, 3],
        "telemetry_stored": 6400,
        "alarms": [{}],
        "alarms_stored": 1,
    }
    assert status(sampled) == (
        "6400 telemetry records stored, 3 of them charted (evenly spaced, the newest included), "
        "1 alarms from t1 to t3 UTC"
    )
    every = {"time_unix_s": [1, 2], "telemetry_stored": 2, "alarms": [{}], "alarms_stored": 9}
    assert status(every) == "2 telemetry records, 9 alarms, the last 1 listed from t1 to t2 UTC"
