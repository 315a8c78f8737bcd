"""The dashboard in a real headless Chromium (Debian's) over HTTPS: log in, watch live values
change, command with confirmation and see the robot's answer, history charts and CSV exports;
and the HTTP layer's access control and roles without a browser."""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from linewalk.core.mission import load_mission
from linewalk.edge.ground.auth import UsersFile
from linewalk.edge.ground.service import DashboardServer
from linewalk.edge.ground.station import GroundStation
from linewalk.edge.runtime.loop import line_profile

from .conftest import (
    REFERENCE,
    Broker,
    Https,
    browser,
    browser_login,
    csp_violations,
    needs_browser,
    start_robot,
    started_dashboard,
    wait_for,
)


@pytest.fixture
def live(broker: Broker, ground: GroundStation, tmp_path: Path) -> Iterator[DashboardServer]:
    """Ground station + HTTPS dashboard + a simulated robot runtime at 20 × real time."""
    mission = load_mission(REFERENCE)
    link, rt, worker = start_robot(
        broker, tmp_path / "robot.db", profile=line_profile(mission, "r1"), telemetry_period_s=0.025
    )
    web = started_dashboard(broker, ground)
    wait_for(lambda: ground.store.count() > 5, 20, "telemetry at the ground station")
    web.runtime = rt  # type: ignore[attr-defined]
    yield web
    web.stop()
    rt.stop()
    worker.join(10)
    link.stop()


def test_http_access_control_and_roles(live: DashboardServer, broker: Broker) -> None:
    client = Https(live.port, broker.ca_file)
    for path in (
        "/api/snapshot",
        "/export/telemetry.csv?robot=r1",
        "/api/stream",
        "/api/history.json?robot=r1",
    ):
        assert client.request(path)[0] == 401, path
    assert client.request("/")[0] == 303  # to the login page
    assert client.login("op", "wrong password") == 401
    assert client.login("op") == 303
    status, headers, _ = client.request("/")
    assert status == 200
    csp = headers["Content-Security-Policy"]
    assert "script-src 'self'" in csp and "unsafe-inline" not in csp
    assert "frame-ancestors 'none'" in csp
    cookie = client.cookie
    assert cookie.startswith("__Host-linewalk_session=")
    csv_text = client.request("/export/telemetry.csv?robot=r1")[2].decode()
    header = csv_text.splitlines()[0].split(",")
    assert "estimated_winding_temperature_front_c" in header and len(csv_text.splitlines()) > 5
    assert client.request("/export/alarms.csv?robot=r1")[2].decode().startswith("robot_id,")
    snap = json.loads(client.request("/api/snapshot?robot=r1")[2])
    assert snap["broker"]["connected"] and snap["telemetry"]["sequence"] >= 0
    history = json.loads(client.request("/api/history.json?robot=r1")[2])
    assert len(history["time_unix_s"]) > 5
    assert set(history["series"]) >= {"speed_m_per_s", "state_of_charge", "front_share"}
    body = b'{"robot_id":"r1","command":"stop"}'
    json_headers = {"Content-Type": "application/json"}
    # without the CSRF header: refused
    assert client.request("/api/command", body, json_headers, "POST")[0] == 403
    # a viewer may watch but not command; the admin page is the admin's
    viewer = Https(live.port, broker.ca_file)
    assert viewer.login("viewer") == 303
    assert viewer.request("/")[0] == 200
    assert viewer.request("/api/command", body, json_headers, "POST")[0] == 403
    assert viewer.request("/admin")[0] == 403
    boss = Https(live.port, broker.ca_file)
    assert boss.login("boss") == 303
    status, _, page = boss.request("/admin")
    assert status == 200 and b"op" in page and b"failed" in page  # the wrong password above
    # a user removed from the file loses its session at the next request, no restart
    UsersFile(broker.layout.users).remove("viewer")
    assert viewer.request("/api/snapshot")[0] == 401
    print(
        f"DASHBOARD roles: viewer 403 on commands and /admin, admin 200 on /admin, "
        f"removed user 401; cookie {cookie.split('=')[0]}"
    )


def _csrf(driver) -> str:  # type: ignore[no-untyped-def]
    return str(driver.execute_script("return document.body.dataset.csrf"))


@pytest.mark.slow
@needs_browser
def test_browser_logs_in_and_sees_live_values(
    live: DashboardServer, broker: Broker, tmp_path: Path
) -> None:
    from selenium.webdriver.common.by import By

    driver = browser(broker, tmp_path)
    try:
        base = f"https://127.0.0.1:{live.port}"
        driver.set_page_load_timeout(20)
        driver.get(base + "/")
        assert "/login" in driver.current_url  # the dashboard is behind the login
        browser_login(driver, base)
        wait_for(
            lambda: (driver.execute_script("return window.lw && window.lw.updates") or 0) > 0,
            20,
            "the first live update",
        )
        seen_seq: set[str] = set()
        seen_time: set[str] = set()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and (len(seen_seq) < 4 or len(seen_time) < 4):
            seen_seq.add(driver.find_element(By.ID, "seq").text)
            seen_time.add(driver.find_element(By.ID, "time").text)
            time.sleep(0.2)
        assert len(seen_seq) >= 4 and len(seen_time) >= 4, (seen_seq, seen_time)
        for element in ("wf", "wr", "ff", "fr"):
            assert driver.find_element(By.ID, element).text.endswith("°C")
        assert driver.find_element(By.ID, "wlim").text == "150"
        assert driver.find_element(By.ID, "flim").text == "80"
        assert driver.find_element(By.ID, "mode").text in ("brake", "servo", "hold")
        # the paper strategy leaves the servo split to the amplifiers: nothing shown for it
        assert driver.find_element(By.ID, "servoshare").text == ""
        assert driver.find_element(By.ID, "soc").text.endswith("%")
        wait_for(lambda: driver.find_element(By.ID, "link").text == "online", 5, "online")
        assert "ground ↔ broker: up" in driver.find_element(By.ID, "link-detail").text
        assert driver.find_element(By.ID, "age").text.endswith("s ago")
        assert driver.find_element(By.ID, "wire").get_attribute("points")  # the line profile
        assert len(driver.find_elements(By.CSS_SELECTOR, "#towers text")) == 6
        latency = driver.execute_script("return window.lw.lastLatencyS")
        assert latency is not None and latency < 1.0
        runtime = live.runtime  # type: ignore[attr-defined]
        # ΔT_max: asks first; cancel sends nothing, confirm sends; the answer shows beside it
        driver.find_element(By.ID, "dtmax-in").clear()
        driver.find_element(By.ID, "dtmax-in").send_keys("11")
        driver.find_element(By.ID, "cmd-dt").click()
        assert "Set ΔT_max of r1 to 11 K?" in driver.find_element(By.ID, "confirm").text
        driver.find_element(By.ID, "confirm-no").click()
        time.sleep(0.5)
        assert live.dashboard.station.store.commands("r1") == []
        driver.find_element(By.ID, "cmd-dt").click()
        driver.find_element(By.ID, "confirm-yes").click()
        wait_for(
            lambda: runtime.controller.policy.params.temperature_difference_limit_k == 11.0,
            10,
            "ΔT_max = 11 K at the robot",
        )
        wait_for(
            lambda: "accepted" in driver.find_element(By.ID, "commands").text,
            10,
            "the robot's answer beside the command",
        )
        # out of range: refused at the ground with a message, never sent
        driver.find_element(By.ID, "dtmax-in").clear()
        driver.find_element(By.ID, "dtmax-in").send_keys("1000000000")
        driver.find_element(By.ID, "cmd-dt").click()
        driver.find_element(By.ID, "confirm-yes").click()
        wait_for(
            lambda: "expected a number from 2 to 20 K" in driver.find_element(By.ID, "cmdmsg").text,
            10,
            "the refusal",
        )
        # stop: at once, no confirmation
        driver.find_element(By.ID, "cmd-stop").click()
        wait_for(lambda: runtime.gate.stopped, 10, "the stop at the robot")
        wait_for(
            lambda: "operator_stop" in driver.find_element(By.ID, "alarms").text,
            10,
            "the operator_stop alarm on screen",
        )
        wait_for(
            lambda: driver.find_element(By.ID, "commands").text.count("accepted") >= 2,
            10,
            "the stop's answer",
        )
        audit = live.dashboard.station.store.commands("r1")
        assert [(c["command"], c["outcome"], c["user"]) for c in audit] == [
            ("stop", "accepted", "op"),
            ("set_temperature_difference_limit", "refused_at_ground", "op"),
            ("set_temperature_difference_limit", "accepted", "op"),
        ]
        # resume needs the confirmation at the API too
        status = driver.execute_script(
            "return fetch('/api/command', {method: 'POST', headers: {'Content-Type': "
            "'application/json', 'X-Linewalk-Csrf': arguments[0]}, body: JSON.stringify("
            "{robot_id: 'r1', command: 'resume'})}).then(r => r.status)",
            _csrf(driver),
        )
        assert status == 400 and runtime.gate.stopped
        assert csp_violations(driver) == []
        driver.save_screenshot(str(tmp_path / "dashboard.png"))
        if os.environ.get("LINEWALK_SCREENSHOT"):  # e.g. docs/figures/dashboard.png
            shutil.copyfile(tmp_path / "dashboard.png", os.environ["LINEWALK_SCREENSHOT"])
        driver.get(base + "/history?robot=r1")
        wait_for(
            lambda: driver.execute_script("return window.lw.historyReady === true"),
            20,
            "the history charts",
        )
        assert len(driver.find_elements(By.CSS_SELECTOR, ".uplot canvas")) == 5
        status = driver.find_element(By.ID, "history-status").text  # the counts, issue 26
        assert re.match(r"\d+ telemetry records(, | stored, \d+ of them charted)", status), status
        assert "operator_stop" in driver.find_element(By.ID, "alarms").text
        assert "telemetry.csv" in driver.find_element(By.ID, "csv").get_attribute("href")
        assert "commands.csv" in driver.find_element(By.ID, "csv-commands").get_attribute("href")
        assert csp_violations(driver) == []
        driver.save_screenshot(str(tmp_path / "history.png"))
        if os.environ.get("LINEWALK_SCREENSHOT_HISTORY"):  # e.g. docs/figures/history.png
            shutil.copyfile(tmp_path / "history.png", os.environ["LINEWALK_SCREENSHOT_HISTORY"])
        print(f"DASHBOARD latency {latency * 1000:.0f} ms; commands: {audit}")
    finally:
        driver.quit()


def test_the_new_alarm_kinds_reach_the_dashboard(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    from linewalk.edge.runtime.loop import alarm_item
    from linewalk.edge.telemetry.link import RobotLink
    from linewalk.edge.telemetry.outbox import Outbox
    from linewalk.edge.telemetry.schema import AlarmKind

    new = (AlarmKind.CANNOT_PROCEED, AlarmKind.BATTERY_RESERVE, AlarmKind.POWERED_BRAKING)
    box = Outbox(str(tmp_path / "r1.db"), fsync="normal")
    box.append_many(
        [
            alarm_item(kind, f"{kind.value}: test reason", 100.0 + i, float(i))
            for i, kind in enumerate(new)
        ]
    )
    link = RobotLink("r1", box, broker.address("r1"))
    link.start()
    wait_for(lambda: len(box) == 0, 20, "the alarms acknowledged")
    link.stop()
    web = started_dashboard(broker, ground)
    try:
        client = Https(web.port, broker.ca_file)
        assert client.login("viewer") == 303
        shown = json.loads(client.request("/api/snapshot?robot=r1")[2])["alarms"]
    finally:
        web.stop()
    assert [(a["alarm"], a["position_m"]) for a in reversed(shown)] == [
        (k.value, 100.0 + i) for i, k in enumerate(new)
    ]
