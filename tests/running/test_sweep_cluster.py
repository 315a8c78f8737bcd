"""Sweeps end to end on Dask with the batch engine (chunks of scenarios per task): a LocalCluster
of two worker processes, resuming, error rows inside chunks, and a real `dask scheduler` with two
`dask worker` processes on loopback giving the same rows."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from linewalk.core.params.base import ParameterError
from linewalk.core.params.sweep import load_sweep
from linewalk.edge.cli.main import main
from linewalk.running.sweep.cluster import run_sweep
from linewalk.running.sweep.scenarios import expand
from linewalk.running.sweep.store import SweepStore

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[2]
#: columns that differ between two runs of the same scenario (when and how fast it ran)
RUN_COLUMNS = ["wall_time_s", "cpu_time_s", "written_ns"]

SWEEP = """
name = "cluster test"
step_s = 1.0
ambients_c = [20.0, 45.0]
strategies = ["paper", "baseline"]
chunk_size = 5                  # five tasks: chunks mixing ok and error rows
[lines]
ledgers = "lines"
section_spans = 1
[mission]
line_model = "unloaded"         # the ledger's catenary (no wire table to build: quicker)
[designs.light]
mass_kg = 35.0
[designs.heavy]
mass_kg = 50.0
[designs.too-fast]
descent_speed_m_per_s = 5.0     # above max_speed_m_per_s: no valid robot, an error row
"""
#: 2 sections × 3 designs × 2 ambients × 2 strategies
SCENARIOS = 24


def sweep_file(folder: Path) -> Path:
    lines = folder / "lines"
    lines.mkdir(parents=True, exist_ok=True)
    (lines / "spur.csv").write_text(
        "tower_id,span_length_m,attachment_elevation_m,catenary_constant_m\n"
        "S1,160,500,2600\nS2,140,480,2600\nS3,,492,\n",
        encoding="utf-8",
    )
    path = folder / "sweep.toml"
    path.write_text(SWEEP, encoding="utf-8")
    return path


def rows(out: Path, table: str) -> pd.DataFrame:
    frame = SweepStore(out).read(table)
    frame = frame.drop(columns=[c for c in RUN_COLUMNS if c in frame])
    keys = [c for c in ("scenario_id", "span_index", "time_s", "kind") if c in frame]
    return frame.sort_values(keys).reset_index(drop=True)[sorted(frame.columns)]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The test sweep on a LocalCluster of 2 worker processes (run once for the module)."""
    folder = tmp_path_factory.mktemp("local")
    path = sweep_file(folder)
    run = run_sweep(path, folder / "out", workers=2, progress=False)
    return path, folder / "out", run


@pytest.mark.slow
def test_a_small_sweep_end_to_end_on_a_local_cluster(local_run, tmp_path):
    path, out, run = local_run
    assert (run.total, run.skipped, run.ran, run.failed) == (SCENARIOS, 0, SCENARIOS, 8)
    scenarios = SweepStore(out).read("scenarios")
    expected = {s.scenario_id for s in expand(load_sweep(path), path.parent)}
    assert set(scenarios["scenario_id"]) == expected and len(scenarios) == SCENARIOS
    ok = scenarios[scenarios["status"] == "ok"]
    assert len(ok) == 16 and set(ok["end"]) == {"mission_complete"}
    # the default engine, the kernel ran every valid scenario
    assert set(scenarios["engine"]) == {"batch"} and set(ok["engine_used"]) == {"kernel"}
    # partitioned by strategy, one row per span of every ok scenario
    assert {p.name for p in (out / "scenarios").iterdir()} == {
        "strategy=paper",
        "strategy=baseline",
    }
    spans = SweepStore(out).read("spans")
    assert len(spans) == int(ok["spans"].sum()) == 16
    assert set(spans["scenario_id"]) == set(ok["scenario_id"])
    # sections of one span each: the second starts where the first ends
    starts = sorted(set(spans["start_m"].round(6)))
    assert len(starts) == 2 and starts[0] == 0.0
    # the failed design is a row with its error, the rest of the sweep ran
    errors = scenarios[scenarios["status"] == "error"]
    assert set(errors["design"]) == {"too-fast"} and len(errors) == 8
    assert errors["error"].str.contains("descent_speed_m_per_s").all()
    # the report of it
    assert main(["sweep-report", str(out)]) == 0
    report = out / "report"
    for name in ("summary.md", "plans.csv", "heatmap-design.png", "energy-time-front.png"):
        assert (report / name).stat().st_size > 0, name
    summary = (report / "summary.md").read_text()
    assert "24 of 24 scenarios" in summary
    assert "8 of them errors" in summary and "At the hottest ambient, 45 °C" in summary
    assert "Run on: kernel 16." in summary


@pytest.mark.slow
def test_a_rerun_runs_nothing_and_another_sweep_is_refused(local_run):
    path, out, _ = local_run
    again = run_sweep(path, out, workers=2, progress=False)
    assert (again.skipped, again.ran) == (SCENARIOS, 0)
    other = path.parent / "other.toml"
    other.write_text(SWEEP.replace("45.0", "44.0"), encoding="utf-8")
    with pytest.raises(ParameterError, match="another sweep"):
        run_sweep(other, out, progress=False)


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_where_it_stopped(local_run, tmp_path, monkeypatch):
    """Interrupted twice: after half (--limit) and by Ctrl-C in the middle of the stream; each
    rerun runs only what is missing and the dataset ends equal to the uninterrupted one."""
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    first = run_sweep(path, out, workers=2, limit=SCENARIOS // 2, progress=False)
    assert first.ran == SCENARIOS // 2
    add = SweepStore.add
    calls = []

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt
        add(self, *args)

    monkeypatch.setattr(SweepStore, "add", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(path, out, workers=2, progress=False)
    monkeypatch.setattr(SweepStore, "add", add)
    kept = set(SweepStore(out).read("scenarios")["scenario_id"])
    assert len(kept) == SCENARIOS // 2 + 3  # what finished before the interrupt was written
    last = run_sweep(path, out, workers=2, progress=False)
    assert last.skipped == len(kept) and last.ran == SCENARIOS - len(kept)
    assert not set(last.ran_ids) & kept and not set(last.ran_ids) & set(first.ran_ids)
    raw = pd.concat(pd.read_parquet(p) for p in (out / "scenarios").rglob("*.parquet"))
    assert len(raw) == SCENARIOS and raw["scenario_id"].is_unique  # nothing ran twice
    for table in ("scenarios", "spans", "events"):
        pd.testing.assert_frame_equal(rows(out, table), rows(local_run[1], table))


# ------------------------------------------------------------------ a real cluster on loopback


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def loopback_cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1; stopped afterwards."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this Python")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker1", "worker2")]  # noqa: SIM115
    common = ["--no-dashboard"]
    commands = [
        [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), *common],
        *[
            [
                str(dask),
                "worker",
                address,
                "--host",
                "127.0.0.1",
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--name",
                f"w{i}",
                *common,
            ]
            for i in (1, 2)
        ],
    ]
    processes: list[subprocess.Popen[bytes]] = []
    try:
        for command, log in zip(commands, logs, strict=True):
            processes.append(
                subprocess.Popen(
                    command, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path
                )
            )
            if len(processes) == 1:
                wait_for_port(port, processes[0])
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)
        for log in logs:
            log.close()


def wait_for_port(port: int, process: subprocess.Popen[bytes], timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {process.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise RuntimeError(f"dask scheduler not listening on 127.0.0.1:{port} after {timeout_s} s")


@pytest.mark.slow
def test_a_running_cluster_gives_the_local_clusters_rows(local_run, loopback_cluster, tmp_path):
    from dask.distributed import Client

    with Client(loopback_cluster, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        assert len(client.scheduler_info()["workers"]) == 2
    path, local_out, _ = local_run
    out = tmp_path / "remote"
    code = main(
        ["sweep", str(path), "--out", str(out), "--scheduler", loopback_cluster, "--no-progress"]
    )
    assert code == 0
    for table in ("scenarios", "spans", "events"):
        pd.testing.assert_frame_equal(rows(out, table), rows(local_out, table))
    assert len(SweepStore(out).read("scenarios")) == SCENARIOS
