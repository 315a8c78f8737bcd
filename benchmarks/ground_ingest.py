"""Ground-station ingest benchmark on loopback over TLS (a real Mosquitto with the station's own
CA and certificates from `linewalk ground init`, the ground station as its own `linewalk ground
serve` process, a robot outbox + link in this one), and the dashboard's publish-to-screen
latency in headless Chromium over HTTPS.

    python benchmarks/ground_ingest.py [--records 60000] [--latency-samples 30]

1. Ingest: the robot's outbox is filled with N telemetry records, then the link is started; the
   rate is N / (time until the ground station has acknowledged all of them). Zero loss is checked
   in the ground's SQLite store: exactly the N (boot, sequence) keys, no duplicate.
2. Latency: the robot appends one record every 0.2 s; the dashboard page (logged in, live over
   SSE over HTTPS) reports, after the frame that shows a record, now − the record's
   wall_time_unix_s (the moment the robot made it). Needs chromium, chromium-driver and
   selenium; skipped otherwise.
Targets: ≥ 2000 records/s with zero loss; latency < 1 s. The last line is the ingest rate.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from linewalk.edge.ground import provision  # noqa: E402 - after the path to src
from linewalk.edge.ground.auth import Role, UsersFile  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.link import BrokerAddress, RobotLink  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.loopback import free_port, headless_chromium, wait_port  # noqa: E402 - after the path to src
from linewalk.edge.telemetry.outbox import Outbox  # noqa: E402 - after the path to src

FIELDS = {
    "position_m": 12.5,
    "horizontal_chainage_m": 12.4,
    "elevation_m": 31.0,
    "span_index": 0,
    "speed_m_per_s": 0.52,
    "mode": "brake",
    "safety": "run",
    "binding": "",
    "front_share": 0.41,
    "rear_duty": 0.33,
    "armature_current_front_a": 1.9,
    "armature_current_rear_a": 1.1,
    "estimated_winding_temperature_front_c": 61.2,
    "estimated_winding_temperature_rear_c": 58.7,
    "measured_flange_temperature_front_c": 52.1,
    "measured_flange_temperature_rear_c": 50.3,
    "winding_temperature_difference_k": 2.5,
    "winding_stop_c": 150.0,
    "flange_stop_c": 80.0,
    "temperature_difference_limit_k": 8.0,
    "state_of_charge": 0.77,
    "battery_voltage_v": 25.1,
}


def robot_address(layout: provision.Layout, broker_port: int) -> BrokerAddress:
    bundle = layout.bundle("r1")
    return BrokerAddress(
        "127.0.0.1",
        broker_port,
        "r1",
        (bundle / "mqtt.password").read_text().strip(),
        str(bundle / "ca.crt"),
    )


def ingest(work: Path, address: BrokerAddress, db: Path, n: int) -> tuple[float, int]:
    box = Outbox(str(work / "robot.db"), budget_records=n + 10, fsync="normal")
    chunk = 1000
    for start in range(0, n, chunk):
        box.append_many(
            [("telemetry", FIELDS, float(i)) for i in range(start, min(start + chunk, n))]
        )
    link = RobotLink("r1", box, address, batch_records=200, window_records=5000)
    t0 = time.monotonic()
    link.start()
    deadline = t0 + 300
    while len(box) and time.monotonic() < deadline:
        time.sleep(0.005)
    elapsed = time.monotonic() - t0
    link.stop()
    left = len(box)
    boot = box.boot_id
    box.close()
    with sqlite3.connect(str(db)) as g:
        keys = g.execute(
            "SELECT COUNT(*), COUNT(DISTINCT sequence), MIN(sequence), MAX(sequence) "
            "FROM records WHERE boot_id = ?",
            (boot,),
        ).fetchone()
    count, distinct, lo, hi = keys
    lost = n - distinct
    if left or count != distinct or lo != 0 or hi != n - 1:
        print(
            f"ingest check failed: left {left}, stored {count}, distinct {distinct}, "
            f"range {lo}..{hi}"
        )
    return n / elapsed, lost


def latency(
    work: Path,
    address: BrokerAddress,
    layout: provision.Layout,
    http_port: int,
    password: str,
    samples: int,
) -> list[float] | None:
    chromium, driver_path = shutil.which("chromium"), shutil.which("chromedriver")
    try:
        from selenium.webdriver.common.by import By
    except ImportError:
        return None
    if not chromium or not driver_path:
        return None
    box = Outbox(str(work / "robot-latency.db"), fsync="full")
    link = RobotLink("r1", box, address)
    link.start()
    box.append("telemetry", FIELDS, 0.0)
    link.wake()
    driver = headless_chromium(
        str(work / "chromium"), (layout.tls / "https.crt").read_bytes(), chromium, driver_path
    )
    out: list[float] = []
    try:
        base = f"https://127.0.0.1:{http_port}"
        driver.get(base + "/login")
        driver.find_element(By.ID, "user").send_keys("bench")
        driver.find_element(By.ID, "password").send_keys(password)
        driver.find_element(By.ID, "login").click()
        time.sleep(1.0)
        seen = -1
        for i in range(samples):
            seq = box.append("telemetry", FIELDS, float(i + 1))
            link.wake()
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                last = driver.execute_script(
                    "return window.lw && window.lw.last && "
                    "[window.lw.last.sequence, window.lw.lastLatencyS]"
                )
                if last and last[0] == seq and last[0] != seen:
                    seen = last[0]
                    out.append(float(last[1]))
                    break
                time.sleep(0.01)
            time.sleep(0.2)
    finally:
        driver.quit()
        link.stop()
        box.close()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=60_000)
    parser.add_argument("--latency-samples", type=int, default=30)
    args = parser.parse_args()
    if not shutil.which("mosquitto"):
        print("mosquitto is not installed (apt-get install mosquitto)")
        return 2
    with tempfile.TemporaryDirectory(prefix="linewalk-bench-") as tmp:
        work = Path(tmp)
        port, http_port = free_port(), free_port()
        layout = provision.init(work / "ground", ["r1"], broker_port=port, http_port=http_port)
        broker = subprocess.Popen(
            ["mosquitto", "-c", str(layout.broker / "mosquitto.conf")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        password = "bench-password"
        UsersFile(layout.users).add("bench", Role.VIEWER, password)
        db = layout.root / "ground.db"
        ground = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "linewalk",
                "ground",
                "serve",
                "--config",
                str(layout.config),
                "--log-level",
                "WARNING",
            ],
            env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        )
        address = robot_address(layout, port)
        try:
            wait_port(port)
            wait_port(http_port)
            time.sleep(0.5)
            lat = latency(work, address, layout, http_port, password, args.latency_samples)
            if lat:
                print(
                    f"publish-to-screen latency (TLS + HTTPS) over {len(lat)} records: median "
                    f"{statistics.median(lat) * 1000:.0f} ms, max {max(lat) * 1000:.0f} ms "
                    f"(target < 1000 ms)"
                )
            else:
                print(
                    "publish-to-screen latency: skipped (needs chromium, chromium-driver, selenium)"
                )
            rate, lost = ingest(work, address, db, args.records)
        finally:
            ground.terminate()
            ground.wait(10)
            broker.terminate()
            broker.wait(10)
        print(
            f"ground ingest over TLS: {rate:.0f} records/s sustained over {args.records} records, "
            f"{lost} lost (target >= 2000 records/s, 0 lost)"
        )
    return 0 if lost == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
