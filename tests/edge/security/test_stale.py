"""Live state that tells the truth, in headless Chromium: data marked stale within three
telemetry periods of the last record; "offline" on the robot's last will and on a lost
ground ↔ broker link, each said in the detail line."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from telemetry.conftest import (
    REFERENCE,
    browser,
    browser_login,
    needs_browser,
    start_robot,
    started_dashboard,
)

from linewalk.core.mission import load_mission
from linewalk.edge.ground.station import GroundStation
from linewalk.edge.runtime.loop import line_profile

from .conftest import Broker, probe, wait_for

PERIOD_S = 0.5  # the runtime at real time: one record per 0.5 s control period
#: the page marks the data at the moment it is three periods old; this test polls every 0.05 s
TOLERANCE_S = 0.15


def _until(driver, label: str, timeout_s: float) -> float:  # type: ignore[no-untyped-def]
    from selenium.webdriver.common.by import By

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if driver.find_element(By.ID, "link").text == label:
            return time.time()
        time.sleep(0.05)
    raise AssertionError(
        f"the page never said {label!r}: {driver.find_element(By.ID, 'link').text!r}"
    )


@pytest.mark.slow
@needs_browser
def test_stale_and_offline_are_shown(broker: Broker, ground: GroundStation, tmp_path: Path) -> None:
    from selenium.webdriver.common.by import By

    mission = load_mission(REFERENCE)
    link, rt, worker = start_robot(
        broker,
        tmp_path / "r1.db",
        speedup=1.0,
        profile=line_profile(mission, "r1"),
        telemetry_period_s=PERIOD_S,
    )
    web = started_dashboard(broker, ground)
    driver = browser(broker, tmp_path)
    try:
        browser_login(driver, f"https://127.0.0.1:{web.port}")
        _until(driver, "online", 20)
        time.sleep(2 * PERIOD_S)
        assert driver.find_element(By.ID, "link").text == "online"  # not stale while live
        # 1. the robot stops sending but stays connected (no will): stale
        rt.stop()
        worker.join(10)
        stale_at = _until(driver, "stale", 10)
        last = ground.store.latest("r1", "telemetry", 1)[0]["received_unix_s"]
        stale_after = stale_at - last
        values_grey = len(driver.find_elements(By.CSS_SELECTOR, ".v.stale"))
        age_text = driver.find_element(By.ID, "age").text
        # 2. its connection drops without a goodbye: the broker publishes its last will
        link._client.loop_stop()
        cut = time.time()
        link._client.socket().close()
        will_at = _until(driver, "offline", 10)
        will_detail = driver.find_element(By.ID, "link-detail").text
        # 3. the broker dies: the ground station loses its link, the page says so
        wait_for(lambda: ground.status["r1"]["online"] is False, 5, "the will at the station")
        broker.kill()
        killed = time.time()
        wait_for(
            lambda: "LOST" in driver.find_element(By.ID, "link-detail").text,
            10,
            "the lost broker link on the page",
        )
        lost_at = time.time()
        broker_detail = driver.find_element(By.ID, "link-detail").text
        broker_label = driver.find_element(By.ID, "link").text
    finally:
        driver.quit()
        web.stop()
    probe(
        "stale",
        f"robot stopped sending (telemetry period {PERIOD_S} s, link up)",
        f"'stale' {stale_after:.2f} s after the last record was received "
        f"(3 periods = {3 * PERIOD_S:.1f} s); {values_grey} values greyed; age shown "
        f"{age_text!r}",
    )
    probe(
        "offline_will",
        "robot's TCP connection closed without DISCONNECT",
        f"'offline' after {will_at - cut:.2f} s: {will_detail!r}",
    )
    probe(
        "offline_broker",
        "broker killed (SIGKILL)",
        f"{broker_label!r} after {lost_at - killed:.2f} s: {broker_detail!r}",
    )
    assert 3 * PERIOD_S - 0.1 <= stale_after <= 3 * PERIOD_S + TOLERANCE_S
    assert values_grey >= 9 and age_text.endswith("s ago")
    assert "robot: OFFLINE (broker's last will" in will_detail and will_at - cut < 3.0
    assert broker_label == "offline" and "ground ↔ broker: LOST" in broker_detail
    assert lost_at - killed < 3.0
