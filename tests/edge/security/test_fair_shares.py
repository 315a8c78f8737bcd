"""Issue 25 rows 4 and 5: fair shares of the station.

Row 4: one viewer opened 210 live streams from 7 addresses; 199 were granted, then every other
request, logins included, got 503. Now streams are capped per user, per address and in all,
with a reserve only operators and admins may use, well below the connection limit.
Row 5: 8 concurrent ``/api/history.json?points=50000`` grew the station from 575 to 1,417 MB
(about 105 MB a request). Now ``points`` is capped by what a screen shows, the values are taken
out of the records in SQL (memory bounded by the points, not by the records) and history
queries are capped per user."""

from __future__ import annotations

import json
import socket
import ssl
import threading

import pytest
from telemetry.conftest import PASSWORD
from telemetry.test_schema import telemetry

from linewalk.edge.ground.auth import Role, UsersFile
from linewalk.edge.ground.config import HttpSettings
from linewalk.edge.ground.store import GroundStore
from linewalk.edge.ground.web_live import HISTORY_MAX_POINTS
from linewalk.edge.ground.web_shares import Shares

from .conftest import Broker, Station, probe, tls_socket, wait_for

RECORDS = 50_000


def test_stream_shares_per_user_address_and_the_operators_reserve() -> None:
    shares = Shares(
        HttpSettings(
            max_streams=12,
            streams_reserved_for_operators=4,
            max_streams_per_user=3,
            max_streams_per_address=5,
        )
    )
    viewer, operator = Role.VIEWER, Role.OPERATOR
    granted = [shares.open_stream("v1", "10.0.0.1", viewer) for _ in range(4)]
    assert granted[:3] == ["", "", ""] and "v1 has 3 live streams" in granted[3]
    assert [shares.open_stream("v2", "10.0.0.1", viewer) for _ in range(3)][2].startswith(
        "10.0.0.1 has 5"
    )
    assert shares.open_stream("op2", "10.0.0.1", operator) == ""  # viewers do not keep it off
    shares.close_stream("op2", "10.0.0.1", operator)
    for user, address in (("v3", "10.0.0.3"), ("v4", "10.0.0.4"), ("v4", "10.0.0.4")):
        assert shares.open_stream(user, address, viewer) == ""
    assert "kept for operators" in shares.open_stream("v5", "10.0.0.5", viewer)  # 8 of 12
    assert [shares.open_stream("op", "10.0.0.9", operator) for _ in range(3)] == ["", "", ""]
    assert shares.open_stream("boss", "10.0.0.8", Role.ADMIN) == ""
    assert "at most 12" in shares.open_stream("boss", "10.0.0.8", Role.ADMIN)
    shares.close_stream("op", "10.0.0.9", operator)
    assert "kept for operators" in shares.open_stream("v5", "10.0.0.5", viewer)  # still 8
    assert shares.open_stream("op", "10.0.0.9", operator) == ""
    shares.close_stream("v1", "10.0.0.1", viewer)
    assert shares.open_stream("v5", "10.0.0.5", viewer) == ""  # a closed one is free again
    assert shares.streams == 12
    assert shares.begin_query("v1") and shares.begin_query("v1") and not shares.begin_query("v1")
    shares.end_query("v1")
    assert shares.begin_query("v1") and shares.begin_query("v2")


def _stream(station: Station, cookie: str, source: str) -> tuple[int, ssl.SSLSocket]:
    """Open a live stream; (HTTP status, the socket, left open)."""
    sock = tls_socket(station, source)
    sock.sendall(
        f"GET /api/stream?robot=r1 HTTP/1.1\r\nHost: x\r\nCookie: {cookie}\r\n\r\n".encode()
    )
    head = b""
    while b"\r\n" not in head:
        head += sock.recv(1)
    return int(head.split()[1]), sock


def test_one_viewer_cannot_take_the_station_with_live_streams(
    station_factory,  # type: ignore[no-untyped-def]
    broker: Broker,
) -> None:
    station: Station = station_factory(
        **{
            "http.max_streams": 14,
            "http.streams_reserved_for_operators": 4,
            "http.max_streams_per_user": 8,
            "http.max_streams_per_address": 8,
        }
    )
    UsersFile(broker.layout.users).add("viewer2", Role.VIEWER, PASSWORD)
    cookies = {}
    for user, source in (("viewer", "127.0.0.1"), ("viewer2", "127.0.0.2"), ("op", "127.0.0.3")):
        client = station.https(source)
        assert client.login(user) == 303
        cookies[user] = (client.cookie, source)
    opened: dict[str, list[int]] = {}
    socks: list[socket.socket] = []
    for user, wanted in (("viewer", 10), ("viewer2", 4), ("op", 6)):
        for _ in range(wanted):
            status, sock = _stream(station, *cookies[user])
            opened.setdefault(user, []).append(status)
            socks.append(sock)
    boss = station.https("127.0.0.4")
    login = boss.login("boss")
    snapshot_status = boss.request("/api/snapshot")[0]
    probe(
        "stream_shares",
        "viewer opens 10 streams, viewer2 4, op 6 (at most 14, 4 for operators, 8 a user)",
        f"granted viewer {opened['viewer'].count(200)}, viewer2 {opened['viewer2'].count(200)}, "
        f"op {opened['op'].count(200)}; then a login {login}, a snapshot {snapshot_status}",
    )
    assert opened["viewer"] == [200] * 8 + [429] * 2  # per user
    assert opened["viewer2"] == [200] * 2 + [429] * 2  # the viewers' share (14 - 4) is full
    assert opened["op"] == [200] * 4 + [429] * 2  # the operators' reserve, then the total
    assert _stream(station, *cookies["viewer2"])[0] == 429
    assert login == 303 and snapshot_status == 200
    socks[0].close()  # one of viewer's: its share comes back when the station sees it go
    wait_for(lambda: _stream(station, *cookies["viewer2"])[0] == 200, 30, "a freed stream", 0.5)
    for s in socks:
        s.close()


@pytest.mark.slow
def test_history_queries_are_bounded_in_points_and_memory(
    station_factory,  # type: ignore[no-untyped-def]
    broker: Broker,
) -> None:
    store = GroundStore(broker.layout.root / "ground.db")  # the one ground.toml names
    for start in range(0, RECORDS, 5000):
        store.insert_batch([("r1", "boot-1", telemetry(i)) for i in range(start, start + 5000)])
    store.close()
    station: Station = station_factory(**{"http.max_history_queries_per_user": 8})
    client = station.https()
    assert client.login("viewer") == 303
    client.request("/api/history.json?robot=r1&points=10")  # warm up
    peak_before = station.rss_kib("VmHWM")
    answers: list[tuple[int, int]] = []
    lock = threading.Lock()

    def flood() -> None:
        status, _, body = client.request("/api/history.json?robot=r1&points=50000")
        with lock:
            answers.append((status, len(json.loads(body)["time_unix_s"]) if status == 200 else 0))

    threads = [threading.Thread(target=flood) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    growth_mib = (station.rss_kib("VmHWM") - peak_before) / 1024
    probe(
        "history_flood",
        f"8 concurrent /api/history.json?points=50000 over {RECORDS} records",
        f"answers {sorted(answers)}",
        peak_rss_growth_mib=f"{growth_mib:.1f}",
    )
    assert all(s == 200 and HISTORY_MAX_POINTS // 2 < n <= HISTORY_MAX_POINTS for s, n in answers)
    assert len(answers) == 8
    assert growth_mib < 100  # the target: 300 MB for the whole flood
