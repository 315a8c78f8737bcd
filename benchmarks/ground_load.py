"""The ground station under a hostile load (issue 25), on loopback over TLS: a real Mosquitto,
the station as its own `linewalk ground serve` process over a store of 50,000 records, a robot
link in this process, HTTPS clients in threads.

    python benchmarks/ground_load.py [--records 20000] [--tries 10]

1. Hostile: one viewer asks for 210 live streams from 7 addresses and runs 8 history floods
   (``points=50000``) while the station backs itself up every few seconds; meanwhile, ten times,
   an operator logs in, fetches the snapshot and sends a stop, timed to the robot's link.
   Targets: the snapshot within 1 s and the stop within 2 s, 10 of 10; the station's peak
   memory grows ≤ 300 MB.
2. Ingest: with 2 history loops and 30 streams open (4 viewers, 4 addresses), the robot's link
   sends N records; the rate and the longest wait for an acknowledgement. Targets ≥ 2000
   records/s, no wait > 5 s.

The machine's other load moves these figures: run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import ssl
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlencode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from ground_ingest import FIELDS, robot_address  # noqa: E402 - after the path to src

from linewalk.edge.ground import provision  # noqa: E402 - after the path to src
from linewalk.edge.ground.auth import Role, UsersFile  # noqa: E402 - after the path to src
from linewalk.edge.ground.store import GroundStore  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.link import RobotLink  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.loopback import free_port, wait_port  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.outbox import Outbox  # noqa: E402 - after the path to src

PASSWORD = "bench-password-1"
STORED = 50_000


class Client:
    """HTTPS to the dashboard from one loopback address, one connection a request."""

    def __init__(self, port: int, ca: Path, source: str = "127.0.0.1") -> None:
        self.port, self.source, self.cookie = port, source, ""
        self.context = ssl.create_default_context(cafile=str(ca))

    def connect(self, timeout_s: float = 30.0) -> ssl.SSLSocket:
        raw = socket.create_connection(
            ("127.0.0.1", self.port), timeout=timeout_s, source_address=(self.source, 0)
        )
        return self.context.wrap_socket(raw, server_hostname="127.0.0.1")

    def request(
        self, method: str, path: str, body: bytes = b"", headers: dict[str, str] | None = None
    ) -> tuple[int, bytes, bytes]:
        """(status, head, body) of one request (Connection: close)."""
        lines = [f"{method} {path} HTTP/1.1", "Host: x", "Connection: close"]
        lines += [f"Cookie: {self.cookie}"] * bool(self.cookie)
        lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
        lines += [f"Content-Length: {len(body)}"] * (method == "POST")
        with self.connect() as sock:
            sock.sendall("\r\n".join(lines).encode() + b"\r\n\r\n" + body)
            data = b""
            while chunk := sock.recv(1 << 16):
                data += chunk
        head, _, rest = data.partition(b"\r\n\r\n")
        return int(head.split()[1]), head, rest

    def login(self, user: str) -> int:
        body = urlencode({"user": user, "password": PASSWORD}).encode()
        form = {"Content-Type": "application/x-www-form-urlencoded"}
        status, head, _ = self.request("POST", "/login", body, form)
        for line in head.split(b"\r\n"):
            if line.lower().startswith(b"set-cookie:"):
                self.cookie = line.split(b":", 1)[1].split(b";")[0].strip().decode()
        return status


def open_stream(client: Client, stop: threading.Event, granted: list[int]) -> None:
    """A live stream held open (and read) until ``stop``; its status appended to ``granted``."""
    try:
        with client.connect() as sock:
            sock.sendall(
                f"GET /api/stream?robot=r1 HTTP/1.1\r\nHost: x\r\nCookie: {client.cookie}\r\n\r\n".encode()
            )
            granted.append(int(sock.recv(64).split()[1]))
            sock.settimeout(1.0)
            while not stop.is_set():
                try:
                    if not sock.recv(1 << 16):
                        return
                except TimeoutError:
                    continue
    except (OSError, ValueError, IndexError):
        granted.append(0)


def history_loop(client: Client, stop: threading.Event, counts: dict[int, int]) -> None:
    while not stop.is_set():
        try:
            status = client.request("GET", "/api/history.json?robot=r1&points=50000")[0]
        except OSError:
            status = 0
        counts[status] = counts.get(status, 0) + 1


def rss_kib(pid: int, field: str = "VmHWM") -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def start_load(port: int, ca: Path, users: list[str], streams: int, floods: int) -> tuple:  # type: ignore[type-arg]
    """``streams`` live streams spread over ``users`` and 7 addresses, ``floods`` history loops
    (of the first user); (stop event, stream statuses, history status counts)."""
    stop, granted, counts = threading.Event(), [], {}  # type: ignore[var-annotated]
    sessions = []
    for i, user in enumerate(users):
        client = Client(port, ca, f"127.0.0.{2 + i}")
        client.login(user)
        sessions.append(client)
    for i in range(streams):
        owner = sessions[i % len(sessions)]
        client = Client(port, ca, f"127.0.0.{10 + i % 7}")
        client.cookie = owner.cookie
        threading.Thread(target=open_stream, args=(client, stop, granted), daemon=True).start()
    for _ in range(floods):
        threading.Thread(target=history_loop, args=(sessions[0], stop, counts), daemon=True).start()
    return stop, granted, counts


def operator_tries(
    port: int, ca: Path, link: RobotLink, tries: int
) -> list[tuple[float, float, float]]:
    """(login, snapshot, stop-to-robot) seconds of each try (inf: not within 10 s)."""
    arrived: list[float] = []
    link.on_command = lambda payload: arrived.append(time.monotonic())
    out = []
    for i in range(tries):
        op = Client(port, ca, f"127.0.1.{1 + i}")
        t0 = time.monotonic()
        op.login("op")
        t1 = time.monotonic()
        status, _, _ = op.request("GET", "/api/snapshot?robot=r1")
        t2 = time.monotonic()
        page = op.request("GET", "/?robot=r1")[2].decode(errors="replace")
        csrf = re.search(r'data-csrf="([^"]+)"', page)
        before = len(arrived)
        sent = time.monotonic()
        op.request(
            "POST",
            "/api/command",
            json.dumps({"robot_id": "r1", "command": "stop"}).encode(),
            {"Content-Type": "application/json", "X-Linewalk-Csrf": csrf.group(1) if csrf else ""},
        )
        while len(arrived) == before and time.monotonic() - sent < 10:
            time.sleep(0.005)
        stop_s = arrived[before] - sent if len(arrived) > before else float("inf")
        out.append((t1 - t0, t2 - t1 if status == 200 else float("inf"), stop_s))
        time.sleep(0.5)
    return out


def ingest(work: Path, link_address, n: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """(records/s, the longest wait for an acknowledgement while records were outstanding)."""
    box = Outbox(str(work / "robot-ingest.db"), budget_records=n + 10, fsync="normal")
    for start in range(0, n, 1000):
        box.append_many(
            [("telemetry", FIELDS, float(i)) for i in range(start, min(start + 1000, n))]
        )
    link = RobotLink("r1", box, link_address, batch_records=200, window_records=5000)
    t0 = time.monotonic()
    link.start()
    acked, last_change, longest = 0, t0, 0.0
    while len(box) and time.monotonic() - t0 < 300:
        time.sleep(0.02)
        now = time.monotonic()
        if link.stats.acked_records != acked:
            acked, last_change = link.stats.acked_records, now
        longest = max(longest, now - last_change)
    elapsed = time.monotonic() - t0
    link.stop()
    box.close()
    return n / elapsed, longest


def configure(config: Path) -> None:
    """Backups every 5 s (the hostile phase runs one meanwhile)."""
    text = config.read_text()
    config.write_text(re.sub(r"^interval_s = .*$", "interval_s = 5", text, flags=re.MULTILINE))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=20_000)
    parser.add_argument("--tries", type=int, default=10)
    args = parser.parse_args()
    if not shutil.which("mosquitto"):
        print("mosquitto is not installed (apt-get install mosquitto)")
        return 2
    with tempfile.TemporaryDirectory(prefix="linewalk-load-") as tmp:
        work = Path(tmp)
        port, http_port = free_port(), free_port()
        layout = provision.init(work / "ground", ["r1"], broker_port=port, http_port=http_port)
        configure(layout.config)
        users = UsersFile(layout.users)
        for name, role in (("op", Role.OPERATOR), *((f"v{i}", Role.VIEWER) for i in range(4))):
            users.add(name, role, PASSWORD)
        store = GroundStore(layout.root / "ground.db")
        for start in range(0, STORED, 5000):
            rows = [
                {
                    **FIELDS,
                    "sequence": i,
                    "kind": "telemetry",
                    "time_s": float(i),
                    "wall_time_unix_s": 1.8e9 + i,
                }
                for i in range(start, start + 5000)
            ]
            store.insert_batch([("r1", "stored", r) for r in rows])
        store.close()
        broker = subprocess.Popen(
            ["mosquitto", "-c", str(layout.broker / "mosquitto.conf")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        ground = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "linewalk.edge.cli.runtime",
                "ground",
                "serve",
                "--config",
                str(layout.config),
                "--log-level",
                "WARNING",
            ],
            env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
            stderr=subprocess.DEVNULL,
        )
        try:
            wait_port(port)
            wait_port(http_port, 30)
            return run(args, work, layout, port, http_port, ground.pid)
        finally:
            ground.terminate()
            ground.wait(20)
            broker.terminate()
            broker.wait(10)


def run(args, work: Path, layout, port: int, http_port: int, pid: int) -> int:  # type: ignore[no-untyped-def]
    ca = layout.tls / "ca.crt"
    address = robot_address(layout, port)
    box = Outbox(str(work / "robot-commands.db"), fsync="normal")
    link = RobotLink("r1", box, address)
    link.start()
    time.sleep(1.0)
    peak_before = rss_kib(pid)
    stop, granted, counts = start_load(http_port, ca, ["v0"], 210, 8)
    time.sleep(5.0)
    tries = operator_tries(http_port, ca, link, args.tries)
    growth_mb = (rss_kib(pid) - peak_before) / 1024
    stop.set()
    link.stop()
    box.close()
    ok = sum(1 for _, snap, stop_s in tries if snap < 1.0 and stop_s < 2.0)
    print(
        f"hostile: streams granted {granted.count(200)} of 210 (refused {granted.count(429)}); history answers {counts}"
    )
    for i, (login_s, snap_s, stop_s) in enumerate(tries):
        print(
            f"  try {i + 1}: login {login_s:.2f} s, snapshot {snap_s:.2f} s, stop at the robot {stop_s:.2f} s"
        )
    print(f"operator under load: {ok} of {len(tries)} within target (snapshot < 1 s, stop < 2 s)")
    print(f"station peak memory growth under the flood: {growth_mb:.0f} MB (target <= 300 MB)")
    time.sleep(2.0)
    stop, granted, counts = start_load(http_port, ca, ["v0", "v1", "v2", "v3"], 30, 2)
    time.sleep(3.0)
    rate, longest = ingest(work, address, args.records)
    stop.set()
    print(
        f"ingest over TLS with 2 history loops and {granted.count(200)} streams: {rate:.0f} "
        f"records/s, longest wait for an acknowledgement {longest:.1f} s (targets >= 2000 "
        "records/s, <= 5 s)"
    )
    return 0 if ok == len(tries) and growth_mb <= 300 and rate >= 2000 and longest <= 5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
