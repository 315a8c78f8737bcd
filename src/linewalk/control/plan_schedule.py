"""Plans off the control step: a solve is requested, runs elsewhere, and its plan is used when
it is ready; the control step never waits for one.

Two clocks, one set of rules (:class:`PlanScheduler`):

* ``threaded`` (the robot): the solve runs on one worker thread; its plan is usable from the
  first control step after it finished, in wall-clock time (never in the step that requested
  it, however fast it was).
* ``simulated`` (the twin): the solve runs at once in the caller's thread, so that a simulation
  is reproducible, but its plan becomes usable only ``latency_s`` of *simulated* time after the
  request — what the robot would see if each solve took that long. Its wall time is recorded
  (``solve_times_s``), never charged to the control step.

Either way a request made while a solve is still running is skipped (at most one in flight),
a solve that raises leaves the last plan in force, and a plan older than ``max_age_s`` (from
the state it was solved on) is no longer served: :meth:`PlanScheduler.current` then returns
None and the caller falls back to its own rule (the allocator: the paper's strategy) and
reports a ``planner_fallback`` event. In ``threaded`` mode a solve that has run longer than
``deadline_s`` counts as late the same way.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Generic, TypeVar

P = TypeVar("P")


class Clock(enum.StrEnum):
    SIMULATED = "simulated"
    THREADED = "threaded"


@dataclass(frozen=True)
class Scheduled(Generic[P]):
    """A finished plan: what it is, the time of the state it was solved on, and when it became
    usable (both on the controller's clock [s])."""

    plan: P
    requested_s: float
    ready_s: float


@dataclass
class PlanScheduler(Generic[P]):
    """Run solves off the control step and serve the newest finished plan.

    ``latency_s``: simulated clock, the delay from request to use (one control period by
    default — the earliest a worker's plan can reach the next step). ``max_age_s``: a plan older
    than this (from its request) is not served. ``deadline_s``: threaded clock, a solve running
    longer than this is reported late (its plan is still taken if it arrives in time)."""

    clock: Clock = Clock.SIMULATED
    latency_s: float = 0.5
    max_age_s: float = 6.0
    deadline_s: float = 2.0
    solve_times_s: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    _ready: Scheduled[P] | None = None
    _pending: Scheduled[P] | None = None  # simulated: solved, not yet usable
    _future: Future[Scheduled[P]] | None = None
    _future_started_wall_s: float = 0.0
    _future_requested_s: float = -math.inf
    _pool: ThreadPoolExecutor | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        for name in ("latency_s", "max_age_s", "deadline_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value!r} s: expected a finite number ≥ 0")
        self.clock = Clock(self.clock)

    # ------------------------------------------------------------------ requests

    def busy(self) -> bool:
        """A solve is in flight (threaded) or solved but not yet usable (simulated)."""
        if self.clock is Clock.SIMULATED:
            return self._pending is not None
        return self._future is not None and not self._future.done()

    def request(self, t_s: float, solve: Callable[[], P]) -> bool:
        """Start a solve of the state at ``t_s`` (``solve`` must hold its own snapshot of that
        state: it may run on another thread). False if one is still in flight, or finished
        but not yet usable (skipped)."""
        self._collect(t_s)
        if self.busy() or self._future is not None:
            return False
        if self.clock is Clock.SIMULATED:
            start = time.perf_counter()
            try:
                plan = solve()
            except Exception as error:  # a failed solve keeps the last plan
                self.failures.append(f"{t_s:.1f} s: {error!r}")
                return True
            finally:
                self.solve_times_s.append(time.perf_counter() - start)
            self._pending = Scheduled(plan, t_s, t_s + self.latency_s)
            self._collect(t_s)
            return True
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="linewalk-plan")
        self._future_started_wall_s = time.monotonic()
        self._future_requested_s = t_s
        self._future = self._pool.submit(self._timed, solve, t_s)
        return True

    def _timed(self, solve: Callable[[], P], t_s: float) -> Scheduled[P]:
        start = time.perf_counter()
        try:
            plan = solve()
        finally:
            with self._lock:
                self.solve_times_s.append(time.perf_counter() - start)
        return Scheduled(plan, t_s, math.nan)  # ready_s: set when collected

    # ------------------------------------------------------------------ what the step uses

    def _collect(self, t_s: float) -> None:
        if self._pending is not None and t_s + 1e-9 >= self._pending.ready_s:
            self._ready, self._pending = self._pending, None
        future = self._future
        # a solve requested in this very step is not used in it, however fast it finished (on
        # a loaded machine the worker may finish before the step asks): from the next step on,
        # as the simulated clock's latency has it, so that the two clocks agree
        if future is not None and future.done() and t_s > self._future_requested_s + 1e-9:
            self._future = None
            error = future.exception()
            if error is not None:
                self.failures.append(f"{t_s:.1f} s: {error!r}")
            else:
                done = future.result()
                self._ready = Scheduled(done.plan, done.requested_s, t_s)

    def late(self) -> bool:
        """Threaded: the solve in flight has run past ``deadline_s``."""
        return (
            self._future is not None
            and not self._future.done()
            and time.monotonic() - self._future_started_wall_s > self.deadline_s
        )

    def current(self, t_s: float) -> Scheduled[P] | None:
        """The newest usable plan at ``t_s``, or None (none yet, or too old: fall back)."""
        self._collect(t_s)
        ready = self._ready
        if ready is None or t_s - ready.requested_s > self.max_age_s + 1e-9:
            return None
        return ready

    def reset(self) -> None:
        """Forget every plan (a new start: the state they were solved on is gone)."""
        self._ready = self._pending = None
        self._future = None  # a solve in flight finishes into nothing

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
