"""Issue 25 row 6: two history loops while a robot published cut ingest from 2,400 to 586
records/s, and the robot waited 33 s for an acknowledgement: the dashboard's queries took the
CPU (and the interpreter) from ingest. Now the heavy queries (the charts' data, the CSV exports'
pages) run on two threads of their own below ingest's priority, station-wide, and the live
streams of a robot share one snapshot per change instead of one each. (Ingest keeps its own
thread in the station's process; the rates are the benchmark's business, not a test's.)"""

from __future__ import annotations

import asyncio
import os
import sys
import threading
from typing import Any

import pytest
from telemetry.conftest import started_dashboard

from linewalk.edge.ground import web_api
from linewalk.edge.ground.station import GroundStation
from linewalk.edge.ground.web_live import SharedSnapshots
from linewalk.edge.ground.web_shares import HEAVY_NICE, HEAVY_THREADS, HeavyWork

from .conftest import Broker, Https, probe

linux_only = pytest.mark.skipif(sys.platform != "linux", reason="per-thread nice is Linux's")


def _nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


@linux_only
def test_heavy_queries_run_below_ingest_two_at_a_time() -> None:
    heavy = HeavyWork()
    release = threading.Event()
    active, most = 0, 0
    lock = threading.Lock()

    def query() -> int:
        nonlocal active, most
        with lock:
            active += 1
            most = max(most, active)
        release.wait(30)
        with lock:
            active -= 1
        return _nice()

    async def flood() -> list[int]:
        tasks = [asyncio.ensure_future(heavy.run(query)) for _ in range(6)]
        await asyncio.sleep(0.3)  # all six submitted; two may run
        release.set()
        return list(await asyncio.gather(*tasks))

    nices = asyncio.run(flood())
    heavy.close()
    assert most == HEAVY_THREADS == 2
    assert set(nices) == {min(_nice() + HEAVY_NICE, 19)}


@linux_only
def test_the_history_api_runs_on_the_low_priority_threads(
    broker: Broker, ground: GroundStation, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[tuple[str, int]] = []
    original = web_api.history_columns

    def spy(*args: Any) -> Any:
        seen.append((threading.current_thread().name, _nice()))
        return original(*args)

    monkeypatch.setattr(web_api, "history_columns", spy)
    server = started_dashboard(broker, ground)
    try:
        client = Https(server.port, broker.ca_file)
        assert client.login("viewer") == 303
        status = client.request("/api/history.json?robot=r1")[0]
        export = client.request("/export/telemetry.csv?robot=r1")[0]
    finally:
        server.stop()
    writer = next(t for t in threading.enumerate() if t.name == "ground-writer")
    writer_nice = os.getpriority(os.PRIO_PROCESS, writer.native_id or 0)
    probe(
        "ingest_priority",
        "GET /api/history.json as a viewer",
        f"{status}, run on {seen[0][0]} at nice {seen[0][1]} (ingest's writer: nice "
        f"{writer_nice}); the CSV export {export}",
    )
    assert status == 200 and export == 200
    assert seen[0][0].startswith("dashboard-heavy") and seen[0][1] >= writer_nice + 1


def test_the_live_streams_of_a_robot_share_one_snapshot_per_change(
    broker: Broker, ground: GroundStation
) -> None:
    shared = SharedSnapshots(ground)

    async def thirty_streams() -> list[dict[str, Any]]:
        first = await asyncio.gather(*(shared.get("r1", 7) for _ in range(30)))
        await asyncio.gather(*(shared.get("r1", 8) for _ in range(30)))  # the next change
        return list(first)

    pages = asyncio.run(thirty_streams())
    assert shared.computed == 2  # not 60
    pages[0]["profile"] = "changed by one stream"
    assert pages[1]["profile"] != "changed by one stream"  # each stream has its own copy
