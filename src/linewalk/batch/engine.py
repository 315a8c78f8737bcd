"""Which scenarios the compiled kernel covers, and running them on it (the others on the
reference simulator, with the reason)."""

from __future__ import annotations

from linewalk.batch.run import run_reference
from linewalk.batch.scenario import BatchResult, Scenario

__all__ = ["kernel_reason", "run_kernel"]


def kernel_reason(scenario: Scenario) -> str:
    """Why the kernel does not cover ``scenario`` ("" if it does)."""
    return "the closed-loop kernel is not built yet"


def run_kernel(
    items: list[tuple[int, Scenario]], traces: bool = False, strict: bool = False
) -> list[BatchResult]:
    """Run ``(index, scenario)`` pairs; those the kernel does not cover on the reference
    simulator (``strict``: raise instead)."""
    out = []
    for index, scenario in items:
        why = kernel_reason(scenario)
        if why and strict:
            raise ValueError(f"scenario {index} ({scenario.name!r}): {why}")
        out.append(run_reference(index, scenario, traces, why))
    return out
