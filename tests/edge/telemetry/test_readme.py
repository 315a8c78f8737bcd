"""The README's telemetry section, word for word: its shell block is parsed out of README.md
and run line by line, in order, in a copy of this work tree (the project's files as a fresh
clone has them, with this checkout's virtualenv), then the dashboard is checked over HTTPS with
the user the README adds and the robot's telemetry in it."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from .conftest import HAVE_MOSQUITTO, ROOT, Https, wait_for

SECTION = "## Telemetry and the ground station"
#: the ports the README's commands use (make broker's and ground init's defaults)
PORTS = (8883, 8443)


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index(SECTION) :]
    section = section[: section.index("\n## ", len(SECTION))]
    block = re.search(r"```sh\n(.*?)```", section, re.DOTALL)
    assert block, "the telemetry section has no sh block"
    return [line for line in block.group(1).splitlines() if line.strip()]


def _copy_tree(target: Path) -> None:
    """The files a clone of this work tree has (tracked and new, not ignored), times kept."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout
    for name in filter(None, listed.decode().split("\0")):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    venv = target / ".venv"
    venv.mkdir()
    (venv / "bin").symlink_to(ROOT / ".venv" / "bin")
    (venv / ".installed").touch()  # newer than the copied pyproject.toml: make installs nothing


@pytest.fixture
def readme_ports() -> Iterator[None]:
    """The README's fixed ports: one README test at a time on this machine."""
    lock_path = Path(tempfile.gettempdir()) / "linewalk-readme-ports.lock"
    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        for port in PORTS:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    pytest.fail(
                        f"port {port} is in use on this machine: the README's commands "
                        "need it (stop what listens there, e.g. `make broker-stop`)"
                    )
        yield
        fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.mark.slow
@pytest.mark.skipif(
    not HAVE_MOSQUITTO or not (ROOT / ".venv" / "bin" / "linewalk").exists(),
    reason="needs mosquitto and this checkout's .venv (make test makes it)",
)
def test_the_readme_telemetry_commands_work_as_written(readme_ports: None, tmp_path: Path) -> None:
    commands = readme_commands()
    assert len(commands) == 4 and commands[0] == "make broker"
    clone = tmp_path / "clone"
    _copy_tree(clone)
    script = "set -e\n" + "\n".join(commands) + "\njobs -p > .readme-pids\n"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    with open(tmp_path / "readme.log", "wb") as log:
        done = subprocess.run(
            ["bash", "-c", script],
            cwd=clone,
            stdout=log,
            stderr=log,
            env=env,
            timeout=300,
            check=False,
        )
    pids = (
        [int(p) for p in (clone / ".readme-pids").read_text().split()]
        if (clone / ".readme-pids").exists()
        else []
    )
    try:
        assert done.returncode == 0, (tmp_path / "readme.log").read_text()[-3000:]
        assert len(pids) == 2
        ca = clone / "run" / "ground" / "tls" / "ca.crt"
        client = Https(8443, ca)
        wait_for(lambda: _answers(client), 30, "the dashboard on https://127.0.0.1:8443/")
        assert client.login("op", "a-long-password") == 303
        wait_for(lambda: _telemetry(client) > 20, 60, "r1's telemetry on the dashboard")
        status, _, page = client.request("/?robot=r1")
        assert status == 200 and b'data-robot="r1"' in page
        print(
            f"README: {len(commands)} commands ran as written; dashboard at "
            f"https://127.0.0.1:8443/ shows r1 at sequence {_telemetry(client)}"
        )
    finally:
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGTERM)
        for pid in pids:
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline and _alive(pid):
                time.sleep(0.1)
        subprocess.run(
            ["make", "broker-stop"], cwd=clone, capture_output=True, timeout=60, check=False
        )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return (
        Path(f"/proc/{pid}").exists()
        and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    )


def _answers(client: Https) -> bool:
    try:
        return client.request("/login")[0] == 200
    except OSError:
        return False


def _telemetry(client: Https) -> int:
    status, _, body = client.request("/api/snapshot?robot=r1")
    if status != 200:
        return -1
    telemetry = json.loads(body)["telemetry"]
    return -1 if telemetry is None else int(telemetry["sequence"])
