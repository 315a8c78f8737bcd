"""The network sweep's cost (issue 12, item 4): run examples/network-sweep.toml (or another sweep
file) into a fresh folder on a LocalCluster or a scheduler and print what it took.

    python benchmarks/network_sweep.py [--sweep FILE] [--workers 2] [--limit N] [--scheduler ADDR]

Wall time depends on what else the machine runs; the scenarios' own CPU time does not, so both
are printed, and the load average before and after. Target: the whole example under 10 minutes
on the 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default=str(ROOT / "examples" / "network-sweep.toml"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    args = parser.parse_args()
    from linewalk.io.sweep_store import SweepStore
    from linewalk.sweep.cluster import run_sweep

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        run = run_sweep(
            args.sweep,
            Path(folder) / "out",
            scheduler=args.scheduler,
            workers=None if args.scheduler else args.workers,
            limit=args.limit,
            progress=False,
        )
        wall_s = time.perf_counter() - start
        rows = SweepStore(Path(folder) / "out").read("scenarios")
    ok = rows[rows["status"] == "ok"]
    simulated_s = float(ok["mission_time_s"].sum())
    cpu_s = float(ok["cpu_time_s"].sum())
    print(f"sweep: {args.sweep}")
    print(f"scenarios run: {run.ran} of {run.total} ({run.failed} errors)")
    print(f"load average before: {load_before[0]:.1f}, after: {os.getloadavg()[0]:.1f}")
    print(f"simulated scenario-hours: {simulated_s / 3600.0:.1f}")
    print(
        f"scenario CPU time: {cpu_s:.0f} s ({simulated_s / max(cpu_s, 1e-9):,.0f}× real time a core)"
    )
    print(f"simulated scenario-seconds per wall-second: {simulated_s / wall_s:,.0f}")
    print(f"wall time: {wall_s:.0f} s")


if __name__ == "__main__":
    main()
