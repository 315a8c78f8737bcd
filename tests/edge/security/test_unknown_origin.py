"""Issue 25, row 9 of the issue's table: a command the robot accepted that this station never
sent (a leaked ``command.key``, a second station set up from the same secrets) left no audit row
and nothing on the dashboard. Now it is an audit row of ``unknown origin`` and a station alarm,
shown on the dashboard. Real broker (TLS), the in-process station and robot."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from telemetry.conftest import (
    browser,
    browser_login,
    csp_violations,
    needs_browser,
    start_robot,
    started_dashboard,
)
from telemetry.test_schema import telemetry

from linewalk.edge.ground.station import GroundStation
from linewalk.edge.ground.store_schema import UNKNOWN_ORIGIN, UNKNOWN_ORIGIN_ALARM
from linewalk.edge.ground.web_live import snapshot
from linewalk.edge.telemetry import schema
from linewalk.edge.telemetry.commands import counter_at, sign_command

from .conftest import Broker, probe, wait_for


def test_a_command_this_station_did_not_send_is_audited_and_alarmed(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    link, runtime, worker = start_robot(broker, tmp_path / "outbox.db")
    try:
        wait_for(lambda: link.connected, 10, "the robot link")
        counter = ground.send_command("r1", "stop")  # this station's own command
        wait_for(lambda: runtime.gate.stopped, 10, "the station's stop")
        # a second sender with the robot's key and the command line's broker account
        other = broker.raw_client("ground-cli")
        other.connect("127.0.0.1", broker.port)
        other.loop_start()
        foreign = counter_at(time.time())
        payload = sign_command(broker.key("r1"), "r1", "resume", foreign)
        other.publish(schema.topic("r1", "command"), payload, qos=1).wait_for_publish(5)
        wait_for(lambda: not runtime.gate.stopped, 10, "the foreign resume at the robot")
        wait_for(
            lambda: any(c["counter"] == foreign for c in ground.store.commands("r1")),
            20,
            "the robot's answer at the station",
        )
        other.loop_stop()
    finally:
        runtime.stop()
        worker.join(10)
        link.stop()
    rows = {c["counter"]: c for c in ground.store.commands("r1")}
    alarms = ground.store.station_alarms("r1")
    page = snapshot(ground, "r1")
    probe(
        "unknown_origin",
        "a resume signed with r1's key by another sender, after the station's stop",
        f"audit: {rows[foreign]['user']} / {rows[foreign]['outcome']} / {rows[foreign]['reason']};"
        f" station alarm: {[a['reason'] for a in alarms]}",
    )
    assert rows[counter]["user"] == "station" and rows[counter]["outcome"] == "accepted"
    assert rows[foreign]["user"] == UNKNOWN_ORIGIN and rows[foreign]["source"] == UNKNOWN_ORIGIN
    assert rows[foreign]["outcome"] == "accepted" and rows[foreign]["command"] == "resume"
    assert [a["alarm"] for a in alarms] == [UNKNOWN_ORIGIN_ALARM]
    assert page["station_alarms"][0]["alarm"] == UNKNOWN_ORIGIN_ALARM
    assert any(c["user"] == UNKNOWN_ORIGIN for c in page["commands"])


@pytest.mark.slow
@needs_browser
def test_the_dashboard_shows_the_station_alarm(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    ground.store.commit_batch(
        [
            (
                "r1",
                "boot-1",
                {
                    **telemetry(0),
                    "kind": "command_result",
                    "command": "resume",
                    "counter": 12345,
                    "accepted": True,
                    "reason": "",
                },
            )
        ]
    )
    server = started_dashboard(broker, ground)
    driver = browser(broker, tmp_path)
    try:
        browser_login(driver, f"https://127.0.0.1:{server.port}")
        wait_for(
            lambda: (
                UNKNOWN_ORIGIN_ALARM
                in driver.execute_script(
                    "return document.getElementById('station-alarms').textContent"
                )
            ),
            20,
            "the station alarm on the page",
        )
        commands = driver.execute_script("return document.getElementById('commands').textContent")
        assert UNKNOWN_ORIGIN in commands
        assert not csp_violations(driver)
    finally:
        driver.quit()
        server.stop()
