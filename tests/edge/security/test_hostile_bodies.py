"""Issue 25 rows 10 and 12 (framing): an operator's command body of 3,000 nested ``[`` was
answered 500 with a RecursionError traceback; a request with both chunked encoding and a
Content-Length was accepted. Now both are refused with 400 before the body is parsed (or, for
the second, read). Against the `linewalk ground serve` process over TLS."""

from __future__ import annotations

import json

import pytest

from linewalk.edge.telemetry.fields import MAX_JSON_DEPTH, SchemaError, decode_json, json_depth

from .conftest import Station, probe, tls_socket


def test_nesting_is_measured_without_parsing() -> None:
    assert json_depth(b'{"a": [1, {"b": "[[[[{{"}], "c": "\\"["}') == 3
    assert json_depth(b"[" * 3000) == 3000
    with pytest.raises(SchemaError, match=f"nested 3000 deep, at most {MAX_JSON_DEPTH}"):
        decode_json(b"[" * 3000 + b"]" * 3000, 1 << 20, "records message")
    assert decode_json(b"[" * MAX_JSON_DEPTH + b"]" * MAX_JSON_DEPTH, 1 << 20, "x") is not None


def test_deeply_nested_command_body_is_refused_before_parsing(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory()
    client = station.https()
    assert client.login("op") == 303
    page = client.request("/")[2].decode()
    csrf = page.split('data-csrf="')[1].split('"')[0]
    headers = {"Content-Type": "application/json", "X-Linewalk-Csrf": csrf}
    answers = {}
    for name, body in {
        "3,000 nested [": b"[" * 3000,
        "1,300 nested { in a command": (
            b'{"robot_id": "r1", "command": "stop", "x": ' + b'{"a":' * 1300 + b"1" + b"}" * 1301
        ),
        "an integer of 5,000 digits": b'{"robot_id": "r1", "command": "stop", "x": '
        + b"9" * 5000
        + b"}",
    }.items():
        status, _, text = client.request("/api/command", body, headers, "POST")
        answers[name] = (status, text.decode(errors="replace")[:160])
        probe("hostile_body", name, f"{status} {answers[name][1]!r}")
    assert answers["3,000 nested ["][0] == 400
    assert "nested 3000 deep" in json.loads(answers["3,000 nested ["][1])["message"]
    assert answers["1,300 nested { in a command"][0] == 400
    assert answers["an integer of 5,000 digits"][0] == 400
    assert "RecursionError" not in station.log_text() and "Traceback" not in station.log_text()
    assert client.request("/api/snapshot")[0] == 200  # the station still serves


def test_chunked_and_content_length_together_are_refused(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory()
    body = b"user=op&password=guess"
    sock = tls_socket(station)
    sock.sendall(
        b"POST /login HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-www-form-urlencoded\r\n"
        b"Content-Length: %d\r\nTransfer-Encoding: chunked\r\n\r\n%x\r\n%s\r\n0\r\n\r\n"
        % (len(body), len(body), body)
    )
    answer = b""
    while chunk := sock.recv(4096):  # the server closes the connection after its answer
        answer += chunk
    sock.close()
    status = answer.decode("latin-1").splitlines()[0] if answer else "(closed, no answer)"
    probe("smuggling", "POST /login with Transfer-Encoding: chunked and Content-Length", status)
    assert status.startswith("HTTP/1.1 400")
    assert b"both Transfer-Encoding: chunked and Content-Length" in answer
    assert "failed login for 'op'" not in station.log_text()  # the body was never read
