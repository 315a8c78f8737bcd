"""Markup from a robot or a tower ledger renders as text and sends nothing (headless Chromium
against the `linewalk ground serve` process, a robot process whose ledger's tower ids, mission
name and alarms carry markup, then a retained profile and an alarm published with the robot's
own broker password)."""

from __future__ import annotations

import csv
import json
import subprocess
import time
from pathlib import Path

import pytest
from telemetry.conftest import REFERENCE, browser, browser_login, csp_violations, needs_browser

from linewalk.edge.telemetry import schema

from .conftest import Broker, Station, probe, python_cli, wait_for

# short enough for the schema's 40-character tower ids
TOWER_MARKUP = [
    "<img src=x onerror=lw.pwned=1>",
    "<script>lw.pwned=2</script>",
    '"><svg onload=lw.pwned=3>',
    "<b>115</b>",
    "</text><text>x",
    "&lt;116&gt;",
]
# what the attacker sent: a stop (an ΔT_max needs confirmation now) from the page
COMMAND_MARKUP = (
    "<img src=x onerror=\"fetch('/api/command',{method:'POST',headers:"
    '{\'X-Linewalk-Csrf\':document.body.dataset.csrf},body:\'{"robot_id":"r1",'
    '"command":"stop"}\'})">'
)


def _hostile_mission(tmp_path: Path) -> Path:
    rows = [
        r
        for r in csv.reader(
            REFERENCE.with_name("reference-114-119-towers.csv").read_text().splitlines()
        )
        if r and not r[0].startswith("#")
    ]
    ledger = tmp_path / "towers.csv"
    with open(ledger, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(rows[0])
        for markup, row in zip(TOWER_MARKUP, rows[1:], strict=True):
            writer.writerow([markup, *row[1:]])
    mission = REFERENCE.read_text().replace(
        'ledger = "reference-114-119-towers.csv"', 'ledger = "towers.csv"'
    )
    name = COMMAND_MARKUP[:200].replace("\\", "\\\\").replace('"', '\\"')
    mission = mission.replace('name = "reference #114-#119"', f'name = "{name}"')
    path = tmp_path / "hostile.toml"
    path.write_text(mission)
    return path


def _page_state(driver) -> dict[str, object]:  # type: ignore[no-untyped-def]
    return driver.execute_script("""return {
      pwned: window.lw.pwned === undefined ? null : window.lw.pwned,
      towerText: [...document.querySelectorAll('#towers text')].map(e => e.textContent),
      towerElements: [...document.querySelectorAll('#towers *')].map(e => e.tagName),
      injected: document.querySelectorAll(
        'main img, main script, main svg svg, main b, main iframe, main text text').length,
      mission: document.getElementById('mission').textContent,
      alarms: document.getElementById('alarms').textContent,
    }""")


@pytest.mark.slow
@needs_browser
def test_markup_from_a_ledger_or_a_robot_renders_as_text_and_sends_nothing(
    station_factory, broker: Broker, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory()
    driver = browser(broker, tmp_path)
    robot: subprocess.Popen[bytes] | None = None
    robot_log = tmp_path / "robot.log"
    try:
        base = f"https://127.0.0.1:{station.port}"
        # the page is open before the robot starts: its 60 s mission lasts 3 s at 20x, less
        # than a cold browser's start on a fresh machine (CI timed out when the robot came first)
        browser_login(driver, base)
        with open(robot_log, "wb") as log:
            robot = python_cli(
                "robot",
                "--backend",
                "sim",
                "--mission",
                str(_hostile_mission(tmp_path)),
                "--speedup",
                "20",
                "--max-time-s",
                "60",
                "--bundle",
                str(broker.bundle("r1")),
                "--broker-port",
                str(broker.port),
                "--outbox",
                str(tmp_path / "r1.db"),
                "--log-level",
                "WARNING",
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        try:
            wait_for(
                lambda: (driver.execute_script("return window.lw.updates") or 0) > 2,
                30,
                "live updates with the hostile profile",
            )
        except AssertionError as err:
            raise AssertionError(
                f"{err} (robot exit {robot.poll()}, its log: {robot_log.read_text()[-2000:]!r})"
            ) from None
        wait_for(lambda: len(_page_state(driver)["towerText"]) == 6, 10, "the towers")
        first = _page_state(driver)
        assert robot.wait(60) == 0
        # phase 2: with r1's own broker password, a retained profile and an alarm with markup
        peer = broker.raw_client("r1")
        peer.connect("127.0.0.1", broker.port)
        peer.loop_start()
        profile = {
            "schema_version": 1,
            "robot_id": "r1",
            "mission": COMMAND_MARKUP[:200],
            "horizontal_chainage_m": [0.0, 100.0],
            "elevation_m": [10.0, 0.0],
            "tower_horizontal_chainage_m": [0.0, 100.0],
            "tower_ids": ["<iframe src=/api/command>", "<img src=x onerror=lw.pwned=4>"],
        }
        alarm = {
            "sequence": 0,
            "kind": "alarm",
            "time_s": 1.0,
            "wall_time_unix_s": time.time(),
            "alarm": "hardware_fault",
            "reason": COMMAND_MARKUP[:200],
            "position_m": 5.0,
        }
        peer.publish(
            schema.topic("r1", "profile"), json.dumps(profile), qos=1, retain=True
        ).wait_for_publish(5)
        peer.publish(
            schema.topic("r1", "records"), schema.encode_records("r1", "c" * 32, [alarm]), qos=1
        ).wait_for_publish(5)
        peer.loop_stop()
        peer.disconnect()
        time.sleep(1.0)
        driver.refresh()  # the page draws the (new) profile on its first update
        wait_for(
            lambda: "<iframe" in " ".join(_page_state(driver)["towerText"]),
            20,  # type: ignore[arg-type]
            "the retained profile",
        )
        wait_for(lambda: "onerror" in str(_page_state(driver)["alarms"]), 20, "the alarm")
        second = _page_state(driver)
        time.sleep(1.0)
        commands = station.https()
        assert commands.login("boss") == 303
        audit = commands.request("/export/commands.csv?robot=r1")[2].decode().splitlines()
        violations = csp_violations(driver)
    finally:
        driver.quit()
        if robot is not None and robot.poll() is None:
            robot.kill()
    for name, state in (("ledger", first), ("retained profile + alarm", second)):
        probe(
            "markup",
            f"{name}: tower ids {state['towerText']}, mission/alarm text with "
            "an onerror fetch of /api/command",
            f"shown as text; page elements under "
            f"#towers {sorted(set(state['towerElements']))}, injected elements "  # type: ignore[arg-type]
            f"{state['injected']}, script ran: {state['pwned'] is not None}, commands in the "
            f"audit log {len(audit) - 1}, CSP violations {len(violations)}",
        )
        assert state["pwned"] is None and state["injected"] == 0
        assert set(state["towerElements"]) == {"g", "line", "text"}  # type: ignore[arg-type]
    assert first["towerText"] == ["#" + t for t in TOWER_MARKUP]
    assert first["mission"] == COMMAND_MARKUP[:200]
    assert second["towerText"] == ["#<iframe src=/api/command>", "#<img src=x onerror=lw.pwned=4>"]
    assert COMMAND_MARKUP[:100] in str(second["alarms"])
    assert audit == [audit[0]]  # nothing was sent: the audit log has its header only
    assert violations == []  # nothing even tried to run inline
