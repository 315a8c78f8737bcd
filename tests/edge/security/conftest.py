"""Probes of issue 10, each against the real broker (TLS) and the real ground station (its
`linewalk ground serve` process, or in-process where only its MQTT side is probed), headless
Chromium for the page. Each probe prints what it sent and what happened (``SECURITY ...``
lines, repeated in the terminal summary)."""

from __future__ import annotations

import re
import socket
import ssl
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from telemetry.conftest import (  # noqa: F401  (fixtures re-exported for these tests)
    Broker,
    Https,
    add_test_users,
    broker,
    ground,
    python_cli,
    wait_for,
)

from linewalk.edge.ground.config import render_config
from linewalk.edge.telemetry.loopback import free_port, wait_port

PROBES: list[str] = []


def probe(name: str, sent: str, happened: str, **figures: object) -> None:
    extra = " ".join(f"{k}={v}" for k, v in figures.items())
    line = f"SECURITY {name}: sent {sent} -> {happened}" + (f" [{extra}]" if extra else "")
    PROBES.append(line)
    print(line)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if PROBES:
        terminalreporter.section("security probes: what was sent and what happened")
        for line in PROBES:
            terminalreporter.write_line(line)


def configured(broker_port: int, http_port: int, **settings: object) -> str:
    """ground.toml as `ground init` writes it, with ``section.key`` values replaced."""
    text = render_config(broker_port, http_port)
    for dotted, value in settings.items():
        section, key = dotted.split(".")
        shown = f'"{value}"' if isinstance(value, str) else str(value)
        pattern = re.compile(rf"(\[{section}\][^\[]*?^{key} = )[^\n#]*", re.MULTILINE | re.DOTALL)
        text, n = pattern.subn(rf"\g<1>{shown} ", text)
        assert n == 1, dotted
    return text


@dataclass
class Station:
    """A `linewalk ground serve` process."""

    process: subprocess.Popen[bytes]
    port: int
    log: Path
    broker: Broker

    def https(self, source: str = "") -> Https:
        return Https(self.port, self.broker.ca_file, source)

    def rss_kib(self, field: str = "VmRSS") -> int:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
        raise AssertionError(f"no {field} for {self.process.pid}")

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")


@pytest.fixture
def station_factory(broker: Broker, tmp_path: Path) -> Iterator[Any]:  # noqa: F811
    started: list[Station] = []

    def start(**settings: object) -> Station:
        http_port = free_port()
        config = broker.layout.root / "ground.toml"
        config.write_text(configured(broker.port, http_port, **settings))
        add_users = not broker.layout.users.read_text().strip()
        if add_users:
            add_test_users(broker)
        log = tmp_path / f"station-{len(started)}.log"
        with open(log, "ab") as err:  # the child keeps its own copy of the descriptor
            process = python_cli(
                "ground",
                "serve",
                "--config",
                str(config),
                "--log-level",
                "INFO",
                stdout=subprocess.DEVNULL,
                stderr=err,
            )
        wait_port(http_port, 20)
        station = Station(process, http_port, log, broker)
        started.append(station)
        return station

    yield start
    for s in started:
        if s.process.poll() is None:
            s.process.terminate()
            try:
                s.process.wait(10)
            except subprocess.TimeoutExpired:
                s.process.kill()


def elapsed(since: float) -> float:
    return time.monotonic() - since


def tls_socket(
    station: Station, source: str = "127.0.0.1", timeout_s: float = 10.0
) -> ssl.SSLSocket:
    """A TLS connection to the station's dashboard from ``source``, its certificate verified."""
    context = ssl.create_default_context(cafile=str(station.broker.ca_file))
    raw = socket.create_connection(
        ("127.0.0.1", station.port), timeout=timeout_s, source_address=(source, 0)
    )
    return context.wrap_socket(raw, server_hostname="127.0.0.1")
