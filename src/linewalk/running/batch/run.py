"""Running a batch: each scenario on the compiled kernel where it can, on the reference
simulator otherwise, in worker processes if asked; a scenario that fails is a result with its
error."""

from __future__ import annotations

import importlib.util
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from linewalk.core.params.base import ParameterError
from linewalk.running.batch.reference import run_reference
from linewalk.running.batch.scenario import BatchResult, Scenario

__all__ = ["ENGINES", "run_batch"]

#: "auto": the kernel where it covers the scenario, else the reference simulator
ENGINES = ("auto", "kernel", "reference")


def _failed(index: int, scenario: Scenario, error: BaseException) -> BatchResult:
    if isinstance(error, ParameterError):
        text = str(error)
    else:
        text = "".join(traceback.format_exception_only(type(error), error)).strip()
    return BatchResult(index, scenario.name, "", {}, [], error=text)


def _kernel_missing() -> str:
    """Why the kernel cannot run here ("" if it can)."""
    return "" if importlib.util.find_spec("numba") else "numba is not installed (linewalk[batch])"


def _one(args: tuple[int, Scenario, str, bool]) -> BatchResult:
    index, scenario, engine, traces = args
    try:
        if engine == "reference":
            return run_reference(index, scenario, traces, "asked for")
        missing = _kernel_missing()
        if missing and engine == "auto":
            return run_reference(index, scenario, traces, missing)
        from linewalk.running.batch.engine import run_kernel

        return run_kernel([(index, scenario)], traces, strict=engine == "kernel")[0]
    except Exception as error:
        return _failed(index, scenario, error)


def run_batch(
    scenarios: Sequence[Scenario],
    *,
    engine: str = "auto",
    workers: int = 1,
    traces: bool = False,
    on_result: Callable[[BatchResult], None] | None = None,
) -> list[BatchResult]:
    """Run every scenario; results in the order of ``scenarios``.

    ``engine``: one of :data:`ENGINES`. ``workers`` > 1 runs the scenarios in that many
    processes (with the kernel, one process advances many scenarios on all cores already:
    keep 1). ``traces``: keep each run's full signals. ``on_result`` is called as each result
    arrives (a progress bar, a writer)."""
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r}: unknown (expected one of {', '.join(ENGINES)})")
    if workers < 1:
        raise ParameterError(f"workers = {workers}; expected at least 1")
    jobs = [(i, s, engine, traces) for i, s in enumerate(scenarios)]
    if engine != "reference" and workers == 1 and not _kernel_missing():
        from linewalk.running.batch.engine import run_kernel

        try:
            results = run_kernel(list(enumerate(scenarios)), traces, strict=engine == "kernel")
        except Exception:
            results = [_one(job) for job in jobs]
        for r in results:
            if on_result is not None:
                on_result(r)
        return results
    return _run_each(jobs, workers, on_result)


def _run_each(
    jobs: list[tuple[int, Scenario, str, bool]],
    workers: int,
    on_result: Callable[[BatchResult], None] | None,
) -> list[BatchResult]:
    """Each job on its own, in ``workers`` processes (1: in this one), in order."""
    results: list[BatchResult] = []
    if workers == 1:
        mapped: Any = map(_one, jobs)
    else:
        pool = ProcessPoolExecutor(max_workers=workers)
        mapped = pool.map(_one, jobs, chunksize=max(1, len(jobs) // (4 * workers)))
    try:
        for r in mapped:
            results.append(r)
            if on_result is not None:
                on_result(r)
    finally:
        if workers > 1:
            pool.shutdown()
    return results
