"""The dashboard in a real headless Chromium (Debian's): log in, watch live values change,
history and CSV export; and the HTTP layer's access control without a browser."""

from __future__ import annotations

import os
import shutil
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from linewalk.ground.auth import Sessions, hash_password
from linewalk.ground.station import GroundStation
from linewalk.ground.web import DashboardServer
from linewalk.mission import load_mission
from linewalk.runtime.loop import line_profile

from .conftest import REFERENCE, Broker, start_robot, wait_for

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
PASSWORD = "correct horse battery"


@pytest.fixture
def live(broker: Broker, ground: GroundStation, tmp_path: Path) -> Iterator[DashboardServer]:
    """Ground station + dashboard + a simulated robot runtime at 20 × real time."""
    mission = load_mission(REFERENCE)
    link, rt, worker = start_robot(broker, tmp_path / "robot.db", profile=line_profile(mission, "r1"))
    web = DashboardServer(ground, Sessions({"op": hash_password(PASSWORD)}), port=0)
    web.start()
    wait_for(lambda: ground.store.count() > 5, 20, "telemetry at the ground station")
    web.runtime = rt  # type: ignore[attr-defined]
    yield web
    web.stop()
    rt.stop()
    worker.join(10)
    link.stop()


def test_http_access_control(live: DashboardServer) -> None:
    base = f"http://127.0.0.1:{live.port}"
    for path in ("/api/snapshot", "/api/history.csv?robot=r1", "/api/stream"):
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(base + path, timeout=5)
        assert info.value.code == 401
    req = urllib.request.Request(base + "/login", data=b"user=op&password=wrong", method="POST")
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=5)
    assert info.value.code == 401

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            return None

    opener = urllib.request.build_opener(NoRedirect)
    body = f"user=op&password={PASSWORD.replace(' ', '+')}".encode()
    with pytest.raises(urllib.error.HTTPError) as info:  # 303 is not followed
        opener.open(urllib.request.Request(base + "/login", data=body, method="POST"), timeout=5)
    cookie = info.value.headers["Set-Cookie"].split(";")[0]
    assert "HttpOnly" in info.value.headers["Set-Cookie"]
    req = urllib.request.Request(base + "/api/history.csv?robot=r1", headers={"Cookie": cookie})
    csv_text = urllib.request.urlopen(req, timeout=5).read().decode()
    header = csv_text.splitlines()[0].split(",")
    assert "estimated_winding_temperature_front_c" in header and len(csv_text.splitlines()) > 5
    # a command without the CSRF header is refused
    req = urllib.request.Request(base + "/api/command", data=b'{"robot_id":"r1","command":"stop"}',
                                 headers={"Cookie": cookie}, method="POST")
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=5)
    assert info.value.code == 403


@pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None,
                    reason="chromium/chromium-driver not installed (apt-get install chromium "
                           "chromium-driver); CI installs them")
def test_browser_logs_in_and_sees_live_values(live: DashboardServer, tmp_path: Path) -> None:
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium not installed")
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                "--disable-dev-shm-usage", f"--user-data-dir={tmp_path / 'chromium'}",
                "--window-size=1280,1100"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    try:
        driver.set_page_load_timeout(20)
        base = f"http://127.0.0.1:{live.port}"
        driver.get(base + "/")
        assert "/login" in driver.current_url  # the dashboard is behind the login
        driver.find_element(By.ID, "user").send_keys("op")
        driver.find_element(By.ID, "password").send_keys(PASSWORD)
        driver.find_element(By.ID, "login").click()
        wait_for(lambda: (driver.execute_script("return window.lw && window.lw.updates") or 0) > 0,
                 20, "the first live update")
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
        assert driver.find_element(By.ID, "link").text == "online"
        assert driver.find_element(By.ID, "wire").get_attribute("points")  # the line profile
        latency = driver.execute_script("return window.lw.lastLatencyS")
        assert latency is not None and latency < 1.0
        # a stop from the dashboard's button reaches the robot and shows as an alarm
        driver.find_element(By.ID, "cmd-stop").click()
        runtime = live.runtime  # type: ignore[attr-defined]
        wait_for(lambda: runtime.gate.stopped, 10, "the stop at the robot")
        wait_for(lambda: "operator_stop" in driver.find_element(By.ID, "alarms").text, 10,
                 "the operator_stop alarm on screen")
        driver.save_screenshot(str(tmp_path / "dashboard.png"))
        if os.environ.get("LINEWALK_SCREENSHOT"):  # e.g. for the README's picture
            shutil.copyfile(tmp_path / "dashboard.png", os.environ["LINEWALK_SCREENSHOT"])
        driver.get(base + "/history?robot=r1")
        rows = driver.find_elements(By.CSS_SELECTOR, "#history tbody tr")
        assert len(rows) > 5
        assert "history.csv" in driver.find_element(By.ID, "csv").get_attribute("href")
    finally:
        driver.quit()
