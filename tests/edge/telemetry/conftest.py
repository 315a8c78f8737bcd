"""Fixtures of the telemetry tests: a real Mosquitto with TLS on a free loopback port (CA,
certificates, config, ACLs, passwords and robot bundles made in tmp_path by
``linewalk.edge.ground.provision.init``, as `linewalk ground init` does), a TCP proxy to cut the
link, and helpers to run the robot and the ground station as processes. Every test is bounded in
time; each reliability test reports sent / stored / lost / duplicates / rejected (printed in the
terminal summary)."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import paho.mqtt.client as mqtt
import pytest
from paho.mqtt.enums import CallbackAPIVersion

from linewalk.edge.ground import provision
from linewalk.edge.telemetry.schema import GROUND_USER

if TYPE_CHECKING:
    from linewalk.edge.runtime.loop import RobotRuntime
    from linewalk.edge.telemetry.link import RobotLink

import contextlib

from linewalk.edge.telemetry.loopback import free_port, wait_port

ROOT = Path(__file__).resolve().parents[3]
REFERENCE = ROOT / "examples" / "reference-114-119.toml"
ROBOTS = ("r1", "r2")

HAVE_MOSQUITTO = shutil.which("mosquitto") is not None and shutil.which("mosquitto_passwd")
needs_broker = pytest.mark.skipif(
    not HAVE_MOSQUITTO,
    reason="mosquitto/mosquitto_passwd not installed (apt-get install mosquitto); CI installs it",
)

REPORTS: list[dict[str, object]] = []


def report(
    name: str, *, sent: int, stored: int, lost: int, duplicates: int, rejected: int, **extra: object
) -> None:
    row = {
        "test": name,
        "sent": sent,
        "stored": stored,
        "lost": lost,
        "duplicates": duplicates,
        "rejected": rejected,
        **extra,
    }
    REPORTS.append(row)
    print("RELIABILITY " + " ".join(f"{k}={v}" for k, v in row.items()))


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if not REPORTS:
        return
    terminalreporter.section("telemetry reliability: sent / stored / lost / duplicates / rejected")
    for row in REPORTS:
        terminalreporter.write_line(" ".join(f"{k}={v}" for k, v in row.items()))


def wait_for(cond: Callable[[], bool], timeout_s: float, what: str, step_s: float = 0.02) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@dataclass
class Broker:
    layout: provision.Layout
    port: int
    process: subprocess.Popen[bytes] | None = None

    @property
    def directory(self) -> Path:
        return self.layout.broker

    @property
    def secrets(self) -> Path:
        """The ground station's secrets folder (its passwords and every robot's command key)."""
        return self.layout.secrets

    @property
    def ca_file(self) -> Path:
        return self.layout.tls / "ca.crt"

    def bundle(self, robot: str) -> Path:
        return self.layout.bundle(robot)

    def password(self, user: str) -> str:
        if user in ROBOTS:
            return (self.bundle(user) / "mqtt.password").read_text().strip()
        return (self.secrets / f"{user}.password").read_text().strip()

    def key(self, robot: str) -> bytes:
        return bytes.fromhex((self.secrets / f"{robot}.key").read_text().strip())

    def start(self) -> None:
        self.process = subprocess.Popen(
            ["mosquitto", "-c", str(self.directory / "mosquitto.conf")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wait_port(self.port)

    def stop(self) -> None:
        """Graceful: SIGTERM, the broker saves its persistence file."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=10)
        self.process = None

    def kill(self) -> None:
        """SIGKILL: whatever the broker held in memory is lost."""
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(timeout=10)
        self.process = None

    def address(self, user: str, port: int | None = None):  # type: ignore[no-untyped-def]
        from linewalk.edge.telemetry.link import BrokerAddress

        return BrokerAddress(
            "127.0.0.1",
            port or self.port,
            user,
            self.password(user),
            str(self.ca_file),
            keepalive_s=5,
        )

    def raw_client(
        self, user: str, password: str | None = None, client_id: str = ""
    ) -> mqtt.Client:
        """A plain paho client over TLS (verified) with a user's credentials (a test's peer)."""
        c = mqtt.Client(
            CallbackAPIVersion.VERSION2,
            client_id=client_id or f"test-{user}-{time.time_ns()}",
            protocol=mqtt.MQTTv5,
        )
        if user:
            c.username_pw_set(user, self.password(user) if password is None else password)
        c.tls_set(ca_certs=str(self.ca_file))
        return c


def make_broker(tmp_path: Path) -> Broker:
    port = free_port()
    layout = provision.init(
        tmp_path / "ground", list(ROBOTS), broker_port=port, http_port=free_port()
    )
    return Broker(layout, port)


@pytest.fixture
def broker(tmp_path: Path) -> Iterator[Broker]:
    if not HAVE_MOSQUITTO:
        pytest.skip("mosquitto/mosquitto_passwd not installed (apt-get install mosquitto)")
    b = make_broker(tmp_path)
    b.start()
    yield b
    b.kill()


class Proxy:
    """A TCP proxy on loopback between a client and the broker: ``cut()`` drops every
    connection and refuses new ones until ``restore()``."""

    def __init__(self, target_port: int) -> None:
        self.target = target_port
        self.server = socket.socket()
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(16)
        self.port = int(self.server.getsockname()[1])
        self.open = threading.Event()
        self.open.set()
        self._socks: list[socket.socket] = []
        self._lock = threading.Lock()
        self._closed = False
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self.server.accept()
            except OSError:
                return
            if not self.open.is_set():
                client.close()
                continue
            try:
                upstream = socket.create_connection(("127.0.0.1", self.target), timeout=2)
            except OSError:
                client.close()
                continue
            with self._lock:
                self._socks += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    def _pipe(self, a: socket.socket, b: socket.socket) -> None:
        try:
            while True:
                data = a.recv(65536)
                if not data:
                    break
                b.sendall(data)
        except OSError:
            pass
        finally:
            for s in (a, b):
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()

    def cut(self) -> None:
        self.open.clear()
        with self._lock:
            socks, self._socks = self._socks, []
        for s in socks:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()

    def restore(self) -> None:
        self.open.set()

    def close(self) -> None:
        self._closed = True
        self.cut()
        self.server.close()


@pytest.fixture
def proxy(broker: Broker) -> Iterator[Proxy]:
    p = Proxy(broker.port)
    yield p
    p.close()


def python_cli(*args: str, **popen: object) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "linewalk", *args], env=env, **popen)  # type: ignore[call-overload]


@pytest.fixture
def ground(broker: Broker, tmp_path: Path):  # type: ignore[no-untyped-def]
    """An in-process ground station on the broker (its store is the one ground.toml names, so
    `linewalk ground command --config` writes its audit rows where the station answers them)."""
    from linewalk.edge.ground.station import GroundStation
    from linewalk.edge.ground.store import GroundStore

    store = GroundStore(str(broker.layout.root / "ground.db"))  # the config's database
    station = GroundStation(store, broker.address(GROUND_USER), {r: broker.key(r) for r in ROBOTS})
    station.start()
    assert station.wait_connected(10)
    time.sleep(0.1)  # subscriptions
    yield station
    station.stop()
    store.close()


def start_robot(
    broker: Broker, outbox_path: Path, speedup: float = 20.0, **link_options: Any
) -> tuple[RobotLink, RobotRuntime, threading.Thread]:
    """An in-process robot: the runtime on the simulated plant of the reference mission at
    ``speedup`` × real time, publishing through its own outbox and link to ``broker``, running in a daemon
    thread. Returns (link, runtime, worker); the caller stops them."""
    from linewalk.core.mission import load_mission
    from linewalk.edge.runtime.hardware import SimHardware
    from linewalk.edge.runtime.loop import RobotRuntime
    from linewalk.edge.telemetry.link import RobotLink
    from linewalk.edge.telemetry.outbox import Outbox

    mission = load_mission(REFERENCE)
    box = Outbox(str(outbox_path), fsync="normal")
    link = RobotLink("r1", box, broker.address("r1"), **link_options)
    runtime = RobotRuntime(
        mission,
        SimHardware(mission),
        box,
        "r1",
        command_key=broker.key("r1"),
        speedup=speedup,
        max_time_s=100_000.0,
        on_record=link.wake,
    )
    link.on_command = runtime.on_command
    link.start()
    worker = threading.Thread(target=runtime.run, daemon=True)
    worker.start()
    return link, runtime, worker


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
needs_browser = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="chromium/chromium-driver not installed (apt-get install chromium chromium-driver); "
    "CI installs them",
)
PASSWORD = "correct horse battery"
#: the dashboard users every dashboard test has (name -> role)
TEST_USERS = {"op": "operator", "viewer": "viewer", "boss": "admin"}


def add_test_users(broker: Broker) -> None:
    from linewalk.edge.ground.auth import Role, UsersFile

    users = UsersFile(broker.layout.users)
    for name, role in TEST_USERS.items():
        users.add(name, Role(role), PASSWORD)


def started_dashboard(broker: Broker, ground):  # type: ignore[no-untyped-def]
    """The HTTPS dashboard on ``ground`` with the test users (started; the caller stops it)."""
    from linewalk.edge.ground.auth import UserDirectory, UsersFile
    from linewalk.edge.ground.config import HttpSettings, LoginPolicy
    from linewalk.edge.ground.service import DashboardServer

    add_test_users(broker)
    server = DashboardServer(
        ground,
        UserDirectory(UsersFile(broker.layout.users)),
        HttpSettings(port=0),
        LoginPolicy(),
        broker.layout.tls / "https.crt",
        broker.layout.tls / "https.key",
    )
    server.start()
    return server


def browser(broker: Broker, tmp_path: Path):  # type: ignore[no-untyped-def]
    """Headless Chromium trusting the station's HTTPS certificate (skips without selenium)."""
    pytest.importorskip("selenium.webdriver", reason="selenium not installed")
    from linewalk.edge.telemetry.loopback import headless_chromium

    assert CHROMIUM and CHROMEDRIVER
    return headless_chromium(
        str(tmp_path / "chromium"),
        (broker.layout.tls / "https.crt").read_bytes(),
        CHROMIUM,
        CHROMEDRIVER,
    )


def browser_login(driver: Any, base: str, user: str = "op") -> None:
    from selenium.webdriver.common.by import By

    driver.set_page_load_timeout(20)
    driver.get(base + "/login")
    driver.find_element(By.ID, "user").send_keys(user)
    driver.find_element(By.ID, "password").send_keys(PASSWORD)
    driver.find_element(By.ID, "login").click()


def csp_violations(driver: Any) -> list[str]:
    """Console messages about the content-security policy (none expected)."""
    return [
        e["message"]
        for e in driver.get_log("browser")
        if "Content Security Policy" in e["message"] or "Refused to" in e["message"]
    ]


class Https:
    """A small HTTPS client for the dashboard, verifying its certificate against the CA."""

    def __init__(self, port: int, ca_file: Path, source: str = "") -> None:
        import ssl

        self.base = f"https://127.0.0.1:{port}"
        self.context = ssl.create_default_context(cafile=str(ca_file))
        self.cookie = ""
        self.source = source  # another loopback address to send from, e.g. 127.0.0.2

    def request(
        self,
        path: str,
        data: bytes | None = None,
        headers: dict[str, str] | None = None,
        method: str | None = None,
    ) -> tuple[int, Any, bytes]:
        import urllib.error
        import urllib.request

        class NoRedirect(urllib.request.HTTPRedirectHandler):
            def redirect_request(self, *args, **kwargs):  # type: ignore[no-untyped-def]
                return None

        handler = urllib.request.HTTPSHandler(context=self.context)
        if self.source:
            import http.client

            source, context = self.source, self.context

            class FromSource(urllib.request.HTTPSHandler):
                def https_open(self, req):  # type: ignore[no-untyped-def]
                    return self.do_open(
                        lambda host, **kw: http.client.HTTPSConnection(
                            host,
                            source_address=(source, 0),
                            context=context,
                            timeout=kw.get("timeout", 10),
                        ),
                        req,
                    )

            handler = FromSource()
        opener = urllib.request.build_opener(handler, NoRedirect)
        all_headers = {**({"Cookie": self.cookie} if self.cookie else {}), **(headers or {})}
        req = urllib.request.Request(
            self.base + path, data=data, headers=all_headers, method=method
        )
        try:
            with opener.open(req, timeout=10) as response:
                return response.status, response.headers, response.read()
        except urllib.error.HTTPError as error:
            return error.code, error.headers, error.read()

    def login(self, user: str, password: str = PASSWORD) -> int:
        from urllib.parse import urlencode

        status, headers, _ = self.request(
            "/login", urlencode({"user": user, "password": password}).encode(), method="POST"
        )
        if status == 303:
            self.cookie = headers["Set-Cookie"].split(";")[0]
        return status
