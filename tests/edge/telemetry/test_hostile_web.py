"""What a robot (or a peer) can make the dashboard serve: a refused command's non-finite value
is audited as null and no page fails on any stored value; a robot's thousands of boots leave the
history page bounded."""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from linewalk.edge.ground.service import DashboardServer
from linewalk.edge.ground.station import CommandRefused, GroundStation
from linewalk.edge.ground.store import GroundStore
from linewalk.edge.ground.web_live import SafeJSONResponse, snapshot, web_json

from . import test_hostile_robots as hostile
from .conftest import Broker, Https, started_dashboard

offline = hostile.offline  # the fixture: a station not started, with a fake MQTT client
record = hostile.record

# ---------------------------------------------------------------- F5: non-finite numbers


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan"), 10**400])
def test_a_refused_non_finite_value_is_audited_as_null_and_pages_still_serve(
    offline: GroundStation, value: Any
) -> None:
    with pytest.raises(CommandRefused):
        offline.send_command("r1", "set_temperature_difference_limit", value)
    (row,) = offline.store.commands("r1")
    assert row["temperature_difference_limit_k"] is None
    assert "temperature_difference_limit_k" in row["reason"]
    for robot_id in ("r1", "r2"):
        text = web_json(snapshot(offline, robot_id))
        assert "Infinity" not in text and "NaN" not in text
        json.loads(text)


def test_the_web_layer_writes_any_non_finite_float_as_null(offline: GroundStation) -> None:
    # a row stored before this fix (or by any other path): the snapshot still serves
    with sqlite3.connect(offline.store.path) as db:
        db.execute(
            "INSERT INTO commands (robot_id, command, temperature_difference_limit_k, user, role,"
            " source, address, sent_unix_s, outcome) VALUES ('r2', 'x', ?, 'u', 'admin', 'cli',"
            " 'local', ?, 'refused_at_ground')",
            (float("inf"), time.time()),
        )
    text = web_json(snapshot(offline, "r2"))
    assert "Infinity" not in text and json.loads(text)
    body = SafeJSONResponse({"a": [float("inf"), float("nan"), 1.5]}).body
    assert json.loads(body) == {"a": [None, None, 1.5]}


@pytest.fixture
def web(broker: Broker, ground: GroundStation) -> Iterator[tuple[DashboardServer, Https]]:
    """The HTTPS dashboard on the in-process station, and a client logged in as an operator."""
    server = started_dashboard(broker, ground)
    client = Https(server.port, broker.ca_file)
    assert client.login("op") == 303
    yield server, client
    server.stop()


def test_non_finite_commands_over_http_leave_every_page_working(
    web: tuple[DashboardServer, Https],
) -> None:
    _, client = web
    page = client.request("/")[2].decode()
    csrf = page.split('data-csrf="')[1].split('"')[0]
    headers = {"Content-Type": "application/json", "X-Linewalk-Csrf": csrf}
    for raw in (b"1e999", b"-1e999", b"NaN", b"Infinity", b"9" * 400):
        body = b'{"robot_id":"r1","command":"set_temperature_difference_limit",'
        body += b'"temperature_difference_limit_k":' + raw + b',"confirmed":true}'
        status, _, text = client.request("/api/command", body, headers, "POST")
        assert status == 400 and json.loads(text)["message"].startswith("not sent:"), raw
    for robot_id in ("r1", "r2"):
        status, _, text = client.request(f"/api/snapshot?robot={robot_id}")
        assert status == 200, text[:300]
        assert b"Infinity" not in text and b"NaN" not in text
        json.loads(text)
    csv_text = client.request("/export/commands.csv?robot=r1")[2].decode()
    assert "inf" not in csv_text.split("reason")[0]  # no inf stored in the value column


def test_the_history_page_of_a_robot_with_thousands_of_boots_stays_small(
    web: tuple[DashboardServer, Https], ground: GroundStation
) -> None:
    from linewalk.edge.ground.web_pages import BOOTS_PER_PAGE

    _, client = web
    boots = [f"{i:032x}" for i in range(1000)]
    ground.store.insert_batch([("r1", b, record(0)) for b in boots])
    status, _, page = client.request("/history?robot=r1")
    assert status == 200 and len(page) < 30_000
    text = page.decode()
    assert text.count("&amp;boot=") == BOOTS_PER_PAGE
    assert f"of {len(boots)}" in text and 'id="boots-older"' in text
    assert boots[-1] in text and boots[0] not in text  # the newest first
    last = client.request(f"/history?robot=r1&boots_from={len(boots) - 10}")[2].decode()
    assert last.count("&amp;boot=") == 10 and 'id="boots-older"' not in last
    one = client.request(f"/history?robot=r1&boot={boots[0]}")[2].decode()
    assert f'data-boot="{boots[0]}"' in one  # an old boot is still reachable by its link
    for bad in ("-5", "x", "9" * 30):
        assert client.request(f"/history?robot=r1&boots_from={bad}")[0] == 200


# ---------------------------------------------------------------- F11: boots


def test_the_history_page_lists_a_bounded_page_of_boots(tmp_path: Path) -> None:
    from linewalk.edge.ground.web_pages import BOOTS_PER_PAGE

    store = GroundStore(tmp_path / "ground.db")
    boots = [f"{i:032x}" for i in range(BOOTS_PER_PAGE * 2 + 5)]
    for b in boots:
        store.insert_batch([("r1", b, record(0))])
    page, total = store.boots_page("r1", BOOTS_PER_PAGE)
    assert total == len(boots) and len(page) == BOOTS_PER_PAGE
    assert page[0] == boots[-1]  # the newest first
    older, _ = store.boots_page("r1", BOOTS_PER_PAGE, 2 * BOOTS_PER_PAGE)
    assert older == list(reversed(boots[:5]))
    assert store.has_boot("r1", boots[0]) and not store.has_boot("r1", "f" * 32)
    store.close()
