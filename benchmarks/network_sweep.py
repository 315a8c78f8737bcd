"""The network sweep's cost (issue 12, item 4): run examples/network-sweep.toml (or another sweep
file) into a fresh folder on a LocalCluster, then (``--loopback``) the same sweep against a
`dask scheduler` with two `dask worker` processes started here on 127.0.0.1, and compare the two
datasets row by row; or measure what pinning the unloaded wire changes: ``--line-models`` on a
few scenarios, ``--loaded-month Jul`` the example's month swept again on the loaded wire (every
scenario on the reference simulator), design by design.

    python benchmarks/network_sweep.py [--sweep FILE] [--workers 2] [--numba-threads 1]
                                       [--limit N] [--loopback] [--keep DIR]
    python benchmarks/network_sweep.py --line-models
    python benchmarks/network_sweep.py --loaded-month Jul [--keep DIR]

Wall time depends on what else the machine runs; the scenarios' own CPU time does not, so both
are printed, and the load average before and after. Target: the whole example under 10 minutes
on the 2-core machine, and the same rows from a scheduler address.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: columns that say when and how fast a scenario ran, not what it gave
RUN_COLUMNS = ["wall_time_s", "cpu_time_s", "written_ns"]
#: --line-models: (section, design, ambient label, strategy) run on the reference simulator with
#: the loaded and the unloaded wire: July's three designs on sections where the heavy one stops
#: to cool and where it does not, and the baseline beside the paper's rule once
LINE_MODEL_CASES = [
    *[(k, d, "Jul", "paper") for k in (0, 3, 7) for d in ("light", "standard", "heavy")],
    (7, "heavy", "Jul", "baseline"),
]


def _sweep(
    args: argparse.Namespace, out: Path, scheduler: str | None, sweep: Path | None = None
) -> tuple[Any, float]:
    from linewalk.running.sweep.cluster import run_sweep

    start = time.perf_counter()
    run = run_sweep(
        sweep or args.sweep,
        out,
        scheduler=scheduler,
        workers=None if scheduler else args.workers,
        limit=args.limit,
        progress=False,
        numba_threads=args.numba_threads or None,
    )
    return run, time.perf_counter() - start


def _report(label: str, run: Any, wall_s: float, out: Path, load_before: float) -> None:
    from linewalk.running.sweep.store import SweepStore

    rows = SweepStore(out).read("scenarios")
    ok = rows[rows["status"] == "ok"]
    simulated_s = float(ok["mission_time_s"].sum())
    cpu_s = float(ok["cpu_time_s"].sum())
    used = ", ".join(f"{k or 'none'} {n}" for k, n in rows["engine_used"].value_counts().items())
    print(f"[{label}] scenarios run: {run.ran} of {run.total} ({run.failed} errors)")
    print(f"[{label}] engines: {used}")
    print(f"[{label}] load average before: {load_before:.1f}, after: {os.getloadavg()[0]:.1f}")
    print(f"[{label}] simulated scenario-hours: {simulated_s / 3600.0:.1f}")
    print(
        f"[{label}] scenario CPU time: {cpu_s:.1f} s "
        f"({simulated_s / max(cpu_s, 1e-9):,.0f}× real time a core)"
    )
    print(f"[{label}] simulated scenario-seconds per wall-second: {simulated_s / wall_s:,.0f}")
    print(f"[{label}] wall time: {wall_s:.1f} s")


def compare(a: Path, b: Path) -> list[str]:
    """The differences between two datasets of one sweep, table by table ([] if none): every
    row and column but those of RUN_COLUMNS, values equal (NaN equal to NaN)."""
    import pandas as pd

    from linewalk.running.sweep.store import SweepStore

    found = []
    for table in ("scenarios", "spans", "events"):
        frames = []
        for folder in (a, b):
            frame = SweepStore(folder).read(table)
            frame = frame.drop(columns=[c for c in RUN_COLUMNS if c in frame])
            keys = [c for c in ("scenario_id", "span_index", "time_s", "kind") if c in frame]
            frames.append(frame.sort_values(keys).reset_index(drop=True)[sorted(frame.columns)])
        try:
            pd.testing.assert_frame_equal(frames[0], frames[1], check_exact=True)
        except AssertionError as error:
            found.append(f"{table}: {str(error).splitlines()[0]}")
        else:
            print(f"{table}: {len(frames[0])} rows × {frames[0].shape[1]} columns identical")
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def loopback_cluster(folder: Path, workers: int = 2) -> Iterator[str]:
    """`dask scheduler` and ``workers`` `dask worker` processes (one thread each) on loopback,
    as tests/running/test_sweep_cluster.py starts them; stopped on exit."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    worker = [dask, "worker", address, "--host", "127.0.0.1", "--nworkers", "1"]
    commands = [
        [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        *[
            [*worker, "--nthreads", "1", "--name", f"w{i}", "--no-dashboard"]
            for i in range(workers)
        ],
    ]
    processes = []
    log = open(folder / "cluster.log", "w")  # noqa: SIM115
    try:
        for command in commands:
            processes.append(
                subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
            )
            time.sleep(2.0 if len(processes) == 1 else 0.0)
        from dask.distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            process.wait(timeout=30)
        log.close()


def line_models(sweep: str) -> None:
    """What pinning the unloaded wire changes, on the reference simulator (LINE_MODEL_CASES)."""
    from linewalk.core.params.sweep import load_sweep
    from linewalk.running.sweep.runner import run_scenario
    from linewalk.running.sweep.scenarios import expand

    specs = expand(load_sweep(sweep), Path(sweep).parent)
    keys = {(s.section, s.design, s.ambient_label, s.strategy): s for s in specs}
    print(
        "| section | design | ambient | strategy | end loaded / unloaded |"
        " max abs dT loaded / unloaded [K] | energy to battery [Wh] | thermal stop time [s] |"
        " mission time [s] |"
    )
    print("|--:|:--|:--|:--|:--|--:|--:|--:|--:|")
    worst = {"dT": 0.0, "energy": 0.0, "stop": 0.0, "time": 0.0}
    other_end = 0
    for case in LINE_MODEL_CASES:
        got = {}
        for model in ("loaded", "unloaded"):
            spec = keys[case]
            mission = {**spec.mission, "line_model": model}
            rows = run_scenario(spec.model_copy(update={"engine": "reference", "mission": mission}))
            if rows.scenario["status"] != "ok":
                raise RuntimeError(f"{case} {model}: {rows.scenario['error']}")
            got[model] = rows.scenario
        a, b = got["loaded"], got["unloaded"]
        cells = [f"{a['end']} / {b['end']}"]
        for key, name in (
            ("max_abs_winding_temperature_difference_k", "dT"),
            ("energy_to_battery_wh", "energy"),
            ("thermal_stop_time_s", "stop"),
            ("mission_time_s", "time"),
        ):
            cells.append(f"{a[key]:.3f} / {b[key]:.3f}")
            if a["end"] != b["end"]:
                continue  # a run that ends otherwise is counted apart
            change = abs(a[key] - b[key])
            if name == "energy":
                change = change / max(abs(b[key]), 1e-9) * 100.0  # percent of the unloaded
            worst[name] = max(worst[name], change)
        other_end += a["end"] != b["end"]
        print(f"| {case[0]} | {case[1]} | {case[2]} | {case[3]} | " + " | ".join(cells) + " |")
    print(
        f"runs that end otherwise on the loaded wire: {other_end} of {len(LINE_MODEL_CASES)}; "
        f"largest change of the others: max abs dT {worst['dT']:.3f} K, energy to battery "
        f"{worst['energy']:.1f} %, thermal stop time {worst['stop']:.0f} s, mission time "
        f"{worst['time']:.0f} s"
    )


def loaded_month(args: argparse.Namespace, folder: Path) -> None:
    """The sweep's month ``args.loaded_month`` on the loaded wire and on the pinned unloaded one:
    sections done, stops and energy to the battery per design and strategy."""
    import re

    from linewalk.core.params.sweep import load_sweep
    from linewalk.running.sweep.store import SweepStore

    config = load_sweep(args.sweep)
    month = config.ambient_labels.index(args.loaded_month)
    text = Path(args.sweep).read_text(encoding="utf-8")
    text = re.sub(
        r"^ambients_c = .*$", f"ambients_c = [{config.ambients_c[month]}]", text, flags=re.M
    )
    text = re.sub(
        r"^ambient_labels = .*$", f'ambient_labels = ["{args.loaded_month}"]', text, flags=re.M
    )
    totals = {}
    for model in ("loaded", "unloaded"):
        variant = re.sub(r'^line_model = ".*"$', f'line_model = "{model}"', text, flags=re.M)
        path = folder / f"{model}.toml"
        path.write_text(variant, encoding="utf-8")
        load = os.getloadavg()[0]
        run, wall_s = _sweep(args, folder / model, None, path)
        _report(model, run, wall_s, folder / model, load)
        rows = SweepStore(folder / model).read("scenarios")
        totals[model] = rows.groupby(["design", "strategy"]).agg(
            done=("completed", "sum"),
            sections=("completed", "size"),
            stops=("thermal_stop_count", "sum"),
            stop_min=("thermal_stop_time_s", lambda s: s.sum() / 60.0),
            energy_wh=("energy_to_battery_wh", "sum"),
        )
    print(
        f"| design | strategy | {args.loaded_month}, loaded: sections done | stops (min) | "
        "energy to battery [Wh] | unloaded: sections done | stops (min) | energy [Wh] |"
    )
    print("|:--|:--|--:|--:|--:|--:|--:|--:|")
    for key, a in totals["loaded"].iterrows():
        b = totals["unloaded"].loc[key]
        cells = [
            f"{int(r.done)} of {int(r.sections)} | {int(r.stops)} ({r.stop_min:.0f}) | "
            f"{r.energy_wh:.2f}"
            for r in (a, b)
        ]
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default=str(ROOT / "examples" / "network-sweep.toml"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--numba-threads", type=int, default=1, help="kernel threads a task (0: numba's default)"
    )
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--loopback", action="store_true", help="then the same on a scheduler")
    parser.add_argument("--keep", default=None, help="write the datasets here (else a temp dir)")
    parser.add_argument("--line-models", action="store_true", help="loaded vs unloaded wire")
    parser.add_argument("--loaded-month", default=None, help="a month swept on both wires")
    args = parser.parse_args()
    if args.line_models:
        line_models(args.sweep)
        return
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(args.keep or temporary)
        folder.mkdir(parents=True, exist_ok=True)
        if args.loaded_month is not None:
            loaded_month(args, folder)
            return
        print(f"sweep: {args.sweep}")
        print(f"workers: {args.workers}, numba threads a task: {args.numba_threads or 'default'}")
        load = os.getloadavg()[0]
        run, wall_s = _sweep(args, folder / "local", None)
        _report("local", run, wall_s, folder / "local", load)
        if not args.loopback:
            return
        with loopback_cluster(folder) as address:
            load = os.getloadavg()[0]
            run, wall_s = _sweep(args, folder / "scheduler", address)
            _report("scheduler", run, wall_s, folder / "scheduler", load)
        found = compare(folder / "local", folder / "scheduler")
        print("local vs scheduler: " + ("identical" if not found else "; ".join(found)))


if __name__ == "__main__":
    main()
