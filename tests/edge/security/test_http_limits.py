"""The dashboard's HTTP limits against a `linewalk ground serve` process over TLS: a negative or
huge Content-Length is refused before the body is read (the station's peak memory hardly moves),
slow clients are cut off, one address cannot hold every connection, out-of-range commands are
refused at the ground."""

from __future__ import annotations

import json
import socket
import ssl
import threading
import time
from collections.abc import Callable

from .conftest import Broker, Station, elapsed, probe, tls_socket, wait_for

BODY_MIB = 200
CHUNK = b"x" * (1 << 20)


def _flood(
    station: Station, head: bytes, body: Callable[[], bytes] | None = None
) -> tuple[str, int, float]:
    """Send ``head`` and then up to BODY_MIB MiB; (status line, bytes of body the server took
    before it closed the connection, seconds)."""
    sock = tls_socket(station)
    sock.sendall(head)
    sent = 0
    t0 = time.monotonic()
    try:
        while sent < BODY_MIB << 20:
            sock.sendall(body() if body else CHUNK)
            sent += len(CHUNK)
    except (BrokenPipeError, ConnectionResetError, ssl.SSLError, TimeoutError, OSError):
        pass
    seconds = elapsed(t0)
    try:
        answer = sock.recv(4096).decode("latin-1")
    except (OSError, ssl.SSLError):
        answer = ""
    sock.close()
    return (answer.splitlines() or ["(connection closed, no answer)"])[0], sent, seconds


def test_content_length_negative_or_huge_is_refused_before_reading(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory()
    station.https().login("op")  # warm up: templates, hashing, TLS
    peak_before = station.rss_kib("VmHWM")
    rss_before = station.rss_kib()
    cases = {
        "Content-Length: -1": b"POST /login HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n",
        "Content-Length: 10^12": (
            b"POST /login HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000000000\r\n\r\n"
        ),
        "Content-Length: 9000 (over max_body_bytes)": (
            b"POST /login HTTP/1.1\r\nHost: x\r\nContent-Length: 9000\r\n\r\n"
        ),
        "chunked, 200 MiB": b"POST /login HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n",
    }
    chunk = b"100000\r\n" + CHUNK + b"\r\n"  # 1 MiB chunks
    results = {}
    for name, head in cases.items():
        results[name] = _flood(station, head, (lambda: chunk) if "chunked" in name else None)
    growth_mib = (station.rss_kib("VmHWM") - peak_before) / 1024
    for name, (status, taken, seconds) in results.items():
        probe(
            "content_length",
            f"{name} then up to {BODY_MIB} MiB",
            f"{status!r} after {taken >> 20} MiB were written into the socket",
            seconds=f"{seconds:.2f}",
            peak_rss_growth_mib=f"{growth_mib:.1f}",
            rss_mib=f"{rss_before / 1024:.0f}->{station.rss_kib() / 1024:.0f}",
        )
        assert status.startswith(("HTTP/1.1 400", "HTTP/1.1 413")), (name, status)
        assert taken < 32 << 20, (name, taken)  # the socket buffers, not the body
    assert growth_mib < 50
    assert station.https().login("op") == 303  # still serving


#: the station's header and body deadlines in test_slow_clients_time_out [s]
DEADLINE_S = 2.0
#: a connection closed within this of its own opening was refused, not timed out [s]: half the
#: deadline, so that on a loaded machine the station's refusal may take up to 1 s and a timed-out
#: connection's handshake tail up to 1 s without a wrong count
REFUSED_WITHIN_S = DEADLINE_S / 2
#: how late after its deadline a connection may close on a loaded machine [s] (generous: the
#: check is that the station closes it at all, not how punctually)
LATE_S = 8.0


class _Watched:
    """A connection watched from the moment it is open: how long after its own opening it was
    closed (on a shared machine the openings of 100 TLS connections spread over seconds, so
    one start time for all of them would count early timeouts as refusals)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.opened = time.monotonic()
        self.closed_after_s = 0.0
        self.thread = threading.Thread(target=self._watch, daemon=True)
        self.thread.start()

    def _watch(self) -> None:
        try:
            while self.sock.recv(4096):
                pass
        except (OSError, ssl.SSLError):
            pass
        self.closed_after_s = elapsed(self.opened)


def _half_request(station: Station) -> _Watched:
    sock = tls_socket(station, timeout_s=DEADLINE_S + LATE_S + 5)
    sock.sendall(b"GET /login HTTP/1.1\r\nHost: x\r\n")  # never finishes its headers
    return _Watched(sock)


def test_slow_clients_time_out(station_factory) -> None:  # type: ignore[no-untyped-def]
    """100 connections from one address that never finish their headers (50 allowed): 50 are
    refused at once, the others closed at the header deadline; TCP connections that never start
    TLS are closed at the handshake deadline, a slow body gets a 408, and another address is
    served meanwhile. Each close is timed from its own connection's opening, with the margins
    above (REFUSED_WITHIN_S, LATE_S), so that a loaded machine does not change the counts."""
    station: Station = station_factory(
        **{
            "http.header_timeout_s": DEADLINE_S,
            "http.body_timeout_s": DEADLINE_S,
            "http.max_connections_per_address": 50,
        }
    )
    n = 100
    watched = [_half_request(station) for _ in range(n)]
    silent = [  # connections that never even start the TLS handshake
        _Watched(
            socket.create_connection(
                ("127.0.0.1", station.port),
                timeout=DEADLINE_S + LATE_S + 5,
                source_address=("127.0.0.4", 0),
            )
        )
        for _ in range(20)
    ]
    slow_body = tls_socket(station, source="127.0.0.3", timeout_s=DEADLINE_S + LATE_S + 5)
    slow_body.sendall(b"POST /login HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\nuser=op")
    t0 = time.monotonic()
    served_meanwhile = station.https(source="127.0.0.2").request("/login")[0]
    answer = slow_body.recv(4096).decode("latin-1").splitlines()[0]
    body_s = elapsed(t0)
    for w in [*watched, *silent]:
        w.thread.join(DEADLINE_S + LATE_S + 5)
    closed = [w.closed_after_s for w in watched]
    refused = [c for c in closed if c < REFUSED_WITHIN_S]
    timed_out = [c for c in closed if c >= REFUSED_WITHIN_S]
    silent_closed = [w.closed_after_s for w in silent]
    probe(
        "slow_clients",
        f"{n} TLS connections sending half a request line and headers, "
        f"one body of 7 of 100 bytes, {len(silent)} TCP connections silent",
        f"{len(refused)} closed at once (over 50 from one address), "
        f"{len(timed_out)} closed {min(timed_out, default=0):.1f}-{max(timed_out, default=0):.1f} s "
        f"after opening, the slow body answered {answer!r} after {body_s:.1f} s; "
        f"{len(silent)} TCP connections that never started TLS closed "
        f"{min(silent_closed):.1f}-{max(silent_closed):.1f} s after opening; a request from "
        f"another address meanwhile: {served_meanwhile}",
    )
    assert all(0 < c < DEADLINE_S + LATE_S for c in closed)
    # 50 may stay, the 50 beyond are refused (one more or less: the count is at accept time)
    assert len(refused) >= n - 50 - 1 and len(timed_out) >= 49
    assert all(c >= REFUSED_WITHIN_S for c in timed_out)
    assert answer.startswith("HTTP/1.1 408") and body_s < DEADLINE_S + LATE_S
    assert served_meanwhile == 200
    assert all(REFUSED_WITHIN_S <= c < DEADLINE_S + LATE_S for c in silent_closed)
    for w in [*watched, *silent]:
        w.sock.close()
    slow_body.close()
    assert "sent no complete request within 2 s" in station.log_text()


def test_out_of_range_commands_are_refused_at_the_ground(
    station_factory,  # type: ignore[no-untyped-def]
    broker: Broker,
) -> None:
    station: Station = station_factory()
    client = station.https()
    assert client.login("op") == 303
    page = client.request("/")[2].decode()
    csrf = page.split('data-csrf="')[1].split('"')[0]
    headers = {"Content-Type": "application/json", "X-Linewalk-Csrf": csrf}
    wait_for(
        lambda: json.loads(client.request("/api/snapshot?robot=r1")[2])["broker"]["connected"],
        10,
        "the station's broker link",
    )
    answers = {}
    for value in (-5, 1e9, "abc", True, None, float("nan"), 1.0, 20.5):
        body = json.dumps(
            {
                "robot_id": "r1",
                "command": "set_temperature_difference_limit",
                "temperature_difference_limit_k": value,
                "confirmed": True,
            }
        ).encode()
        status, _, text = client.request("/api/command", body, headers, "POST")
        answers[f"ΔT_max = {value!r}"] = (status, json.loads(text)["message"])
    status, _, text = client.request(
        "/api/command", json.dumps({"robot_id": "r9", "command": "stop"}).encode(), headers, "POST"
    )
    answers["stop to r9"] = (status, json.loads(text)["message"])
    for value, (status, message) in answers.items():
        probe("command_range", value, f"{status} {message!r}")
        assert status == 400 and message.startswith("not sent:"), (value, message)
    assert "expected a number from 2 to 20 K" in answers["ΔT_max = -5"][1]
    assert "no command key for robot 'r9'" in answers["stop to r9"][1]
    status, _, csv_text = client.request("/export/commands.csv?robot=r1")
    rows = csv_text.decode().splitlines()
    assert len(rows) == 1 + 8 and all(",refused_at_ground," in r for r in rows[1:])
