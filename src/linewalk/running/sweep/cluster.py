"""Run a sweep on Dask distributed: a LocalCluster of worker processes on this machine, or the
scheduler of a running cluster; results stream into the sweep's Parquet dataset as they come.

    specs   = expand(sweep file)                         (linewalk.running.sweep.scenarios)
    todo    = specs whose id is not yet in DIR           (resume)
    tasks   = chunks of todo for the batch engine        (linewalk.running.sweep.batched.run_chunk),
              one scenario each for the reference       (linewalk.running.sweep.runner.run_scenario)
    as each task completes: its rows → DIR, progress bar; flushed every few seconds

A chunk holds scenarios that share a line section, design and ambient where it can (the kernel
builds the supervisor's envelope once for them). A worker lost mid-task gives an error row of
kind "cluster" for each of its scenarios (retried on the next run); an interrupt (Ctrl-C)
writes what has finished before it stops.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from linewalk.core.params.base import ParameterError, unknown_name
from linewalk.core.params.sweep import SweepConfig, load_sweep
from linewalk.running.sweep.rows import ScenarioRows, error_rows
from linewalk.running.sweep.runner import CHUNK_ENGINES, run_scenario
from linewalk.running.sweep.scenarios import ScenarioSpec, expand

if TYPE_CHECKING:
    import pandas as pd

#: how often finished rows are written to the dataset [s]
FLUSH_PERIOD_S = 5.0


@dataclass(frozen=True)
class SweepRun:
    """What one ``run_sweep`` call did."""

    total: int  # scenarios in the sweep
    skipped: int  # already in the dataset
    ran: int  # run now (ok or error)
    failed: int  # of those, error rows
    wall_time_s: float
    ran_ids: tuple[str, ...]
    out: Path  # the sweep's Parquet dataset

    def to_dataframe(self, table: str = "scenarios") -> pd.DataFrame:
        """A table of the sweep's dataset (every scenario in it, not only those run now): one
        of ``scenarios`` (one row each, the newest), ``spans``, ``events`` or ``traces``
        (linewalk.running.sweep.store). Needs pandas and pyarrow (the ``sweep`` extra)."""
        from linewalk.running.sweep.store import TABLES, SweepStore

        if table not in TABLES:
            raise ParameterError(unknown_name("table", table, TABLES))
        return SweepStore(self.out).read(table)


@contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A client of the cluster at ``scheduler``, or of a LocalCluster of ``workers`` processes
    (default: one per core), one thread each (a reference scenario is pure Python and holds the
    GIL; a batch chunk gives the kernel one numba thread, see :func:`run_sweep`)."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            # the scheduler's HTTP server starts in any case: on a free port, so that two
            # sweeps on one machine do not fight over 8787
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.WARNING,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _manifest(config: SweepConfig, specs: list[ScenarioSpec]) -> dict[str, Any]:
    return {
        "sweep": config.model_dump(mode="json"),
        "scenario_count": len(specs),
        "scenario_ids_sha": _ids_digest(specs),
    }


def _ids_digest(specs: list[ScenarioSpec]) -> str:
    import hashlib

    text = ",".join(sorted(s.scenario_id for s in specs))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_sweep(
    sweep_file: str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    limit: int | None = None,
    retry_errors: bool = False,
    progress: bool = True,
    numba_threads: int | None = 1,
) -> SweepRun:
    """Run the scenarios of ``sweep_file`` not yet in ``out`` (at most ``limit`` of them).

    ``numba_threads``: the kernel's threads in each batch task (1: one per worker process, the
    cores shared out by Dask; None: numba's default, every core of the worker)."""
    from linewalk.running.sweep.store import SweepStore

    start = time.perf_counter()
    path = Path(sweep_file)
    config = load_sweep(path)
    specs = expand(config, path.parent)
    store = SweepStore(out)
    manifest = _manifest(config, specs)
    old = store.manifest()
    if old is not None and old.get("scenario_ids_sha") != manifest["scenario_ids_sha"]:
        raise ParameterError(
            f"{out} holds the results of another sweep ({old['sweep'].get('name')!r}, "
            f"{old.get('scenario_count')} scenarios): give another --out, or remove it"
        )
    store.write_manifest(manifest)
    done = store.done_ids(retry_errors)
    todo = [s for s in specs if s.scenario_id not in done]
    skipped = len(specs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    ran: list[str] = []
    failed = 0
    if todo:
        with dask_client(scheduler, workers) as client:
            threads = sum(client.nthreads().values())
            tasks = make_tasks(todo, config.chunk_size, threads)
            failed = _stream(client, tasks, store, progress, ran, numba_threads)
    wall_s = time.perf_counter() - start
    return SweepRun(len(specs), skipped, len(ran), failed, wall_s, tuple(ran), Path(out))


def make_tasks(
    todo: list[ScenarioSpec], chunk_size: int, threads: int = 1
) -> list[list[ScenarioSpec]]:
    """The scenarios of each task: for a chunk engine, chunks of at most ``chunk_size`` (fewer
    when there are few scenarios, so that each of the cluster's ``threads`` gets about four
    tasks), grouped by line section, design and ambient; one scenario a task for the other
    engines and for the scenarios the kernel cannot run (:func:`kernel_bound`)."""
    single = [[s] for s in todo if s.engine not in CHUNK_ENGINES or not kernel_bound(s)]
    chunked = sorted(
        (s for s in todo if s.engine in CHUNK_ENGINES and kernel_bound(s)),
        key=lambda s: (s.engine, s.line, s.section, s.design, s.ambient_c, s.scenario_id),
    )
    size = max(1, min(chunk_size, len(chunked) // (4 * max(threads, 1))))
    chunks = [chunked[i : i + size] for i in range(0, len(chunked), size)]
    return [*chunks, *single]


def kernel_bound(spec: ScenarioSpec) -> bool:
    """Whether the batch kernel may run the scenario, as far as the spec tells: a kernel
    strategy on either wire without weather (a ``[weather]`` table goes to the reference
    simulator; what else the kernel does not run it says, with the reason, when it runs the
    chunk of one)."""
    from linewalk.running.batch.pack import KERNEL_STRATEGIES

    return spec.strategy in KERNEL_STRATEGIES and spec.weather is None


def _run_task(specs: list[ScenarioSpec], numba_threads: int | None) -> list[ScenarioRows]:
    """What a Dask task runs: a chunk on its engine, or one scenario."""
    if specs[0].engine in CHUNK_ENGINES:
        from linewalk.running.sweep.batched import run_chunk

        return run_chunk(specs, numba_threads)
    return [run_scenario(specs[0])]


def _stream(
    client: Any,
    tasks: list[list[ScenarioSpec]],
    store: Any,
    progress: bool,
    ran: list[str],
    numba_threads: int | None,
) -> int:
    from dask.distributed import as_completed
    from tqdm import tqdm

    by_key = {f"linewalk-task-{t[0].scenario_id}-{len(t)}": t for t in tasks}
    futures = client.map(
        _run_task, tasks, numba_threads=numba_threads, key=list(by_key), pure=False, retries=0
    )
    failed = 0
    last_flush = time.monotonic()
    bar = tqdm(total=sum(map(len, tasks)), unit="scenario", disable=not progress, desc="sweep")
    try:
        for future in as_completed(futures):
            specs = by_key[future.key]
            try:
                results = future.result()
            except Exception as error:  # the worker died or the task was lost
                results = [error_rows(spec, error, 0.0, "cluster") for spec in specs]
            for spec, rows in zip(specs, results, strict=True):
                failed += rows.scenario["status"] != "ok"
                store.add(*rows)
                ran.append(spec.scenario_id)
            future.release()
            bar.update(len(specs))
            if failed:
                bar.set_postfix(errors=failed)
            if time.monotonic() - last_flush >= FLUSH_PERIOD_S:
                store.flush()
                last_flush = time.monotonic()
    finally:
        store.flush()  # what finished before an interrupt is kept
        bar.close()
    return failed


def describe(run: SweepRun) -> str:
    return json.dumps(
        {
            "scenarios": run.total,
            "already_done": run.skipped,
            "ran": run.ran,
            "errors": run.failed,
            "wall_time_s": round(run.wall_time_s, 1),
        }
    )
