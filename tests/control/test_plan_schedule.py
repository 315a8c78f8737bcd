"""PlanScheduler: plans are used when ready, never waited for; failures and age fall back."""

from __future__ import annotations

import threading
import time

import pytest

from linewalk.control.plan_schedule import Clock, PlanScheduler


def test_simulated_plan_is_usable_one_latency_after_its_request() -> None:
    s: PlanScheduler[str] = PlanScheduler(Clock.SIMULATED, latency_s=0.5, max_age_s=6.0)
    assert s.request(0.0, lambda: "a")
    assert s.current(0.0) is None and s.current(0.49) is None
    got = s.current(0.5)
    assert got is not None and (got.plan, got.requested_s, got.ready_s) == ("a", 0.0, 0.5)
    assert len(s.solve_times_s) == 1


def test_simulated_request_while_pending_is_skipped_and_the_last_plan_stays() -> None:
    s: PlanScheduler[str] = PlanScheduler(Clock.SIMULATED, latency_s=1.0)
    assert s.request(0.0, lambda: "a")
    assert not s.request(0.5, lambda: "b")  # "a" not yet usable: one in flight
    assert s.current(1.0).plan == "a"  # type: ignore[union-attr]
    assert s.request(1.0, lambda: "b")
    assert s.current(1.5).plan == "a"  # type: ignore[union-attr]
    assert s.current(2.0).plan == "b"  # type: ignore[union-attr]


def test_zero_latency_serves_the_plan_in_the_same_step() -> None:
    s: PlanScheduler[int] = PlanScheduler(Clock.SIMULATED, latency_s=0.0)
    s.request(3.0, lambda: 7)
    assert s.current(3.0).plan == 7  # type: ignore[union-attr]


def test_a_failed_solve_keeps_the_last_plan_and_is_recorded() -> None:
    s: PlanScheduler[str] = PlanScheduler(Clock.SIMULATED, latency_s=0.0)
    s.request(0.0, lambda: "a")

    def broken() -> str:
        raise RuntimeError("solver diverged")

    assert s.request(1.0, broken)
    assert s.current(1.0).plan == "a"  # type: ignore[union-attr]
    assert len(s.failures) == 1 and "solver diverged" in s.failures[0]


def test_a_plan_older_than_max_age_is_not_served() -> None:
    s: PlanScheduler[str] = PlanScheduler(Clock.SIMULATED, latency_s=0.5, max_age_s=3.0)
    s.request(0.0, lambda: "a")
    assert s.current(3.0).plan == "a"  # type: ignore[union-attr]
    assert s.current(3.01) is None
    s.reset()
    assert s.current(0.5) is None


def test_threaded_request_returns_before_the_solve_finishes() -> None:
    release = threading.Event()
    started = threading.Event()

    def slow() -> str:
        started.set()
        # if request() waited for the solve, nothing would set `release`: fail, not hang
        assert release.wait(10.0), "request() blocked on the solve"
        return "slow"

    s: PlanScheduler[str] = PlanScheduler(Clock.THREADED, max_age_s=1e6)
    try:
        assert s.request(0.0, slow)
        assert started.wait(10.0)
        assert s.busy() and s.current(0.1) is None
        assert not s.request(0.2, lambda: "other")  # one in flight
        release.set()
        deadline = time.monotonic() + 10.0
        while s.current(0.3) is None and time.monotonic() < deadline:
            time.sleep(0.01)
        got = s.current(0.3)
        assert got is not None and got.plan == "slow" and got.requested_s == 0.0
        assert got.ready_s == 0.3  # the first step that saw it finished
    finally:
        s.close()


def test_a_threaded_plan_is_not_used_in_the_step_that_requested_it() -> None:
    """However fast the worker (here: finished before the step asks, as on a loaded machine
    where the control thread is descheduled), the plan is used from the next step on, as on
    the simulated clock (test_plan_wiring's threaded run agrees with the simulated one)."""
    s: PlanScheduler[str] = PlanScheduler(Clock.THREADED, max_age_s=1e6)
    try:
        assert s.request(1.0, lambda: "fast")
        while s.busy():  # the worker is done before the step's own current()
            time.sleep(0.001)
        assert s.current(1.0) is None
        assert not s.request(1.0, lambda: "again")  # still this step's: one in flight
        got = s.current(1.5)
        assert got is not None and got.plan == "fast" and got.ready_s == 1.5
    finally:
        s.close()


def test_threaded_failure_keeps_the_last_plan() -> None:
    s: PlanScheduler[str] = PlanScheduler(Clock.THREADED, max_age_s=1e6)

    def broken() -> str:
        raise ValueError("infeasible")

    try:
        s.request(0.0, lambda: "a")
        while s.busy():
            time.sleep(0.01)
        assert s.current(0.5).plan == "a"  # type: ignore[union-attr]
        s.request(1.0, broken)
        while s.busy():
            time.sleep(0.01)
        assert s.current(1.5).plan == "a"  # type: ignore[union-attr]
        assert "infeasible" in s.failures[0]
    finally:
        s.close()


def test_late_is_reported_while_a_threaded_solve_overruns_its_deadline() -> None:
    release = threading.Event()
    s: PlanScheduler[str] = PlanScheduler(Clock.THREADED, deadline_s=0.0)
    try:
        s.request(0.0, lambda: "x" if release.wait(10.0) else "timeout")
        time.sleep(0.01)
        assert s.late()
        release.set()
        while s.busy():
            time.sleep(0.01)
        assert not s.late()
    finally:
        s.close()


@pytest.mark.parametrize("name", ["latency_s", "max_age_s", "deadline_s"])
@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_bad_settings_name_the_field(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        PlanScheduler(**{name: value})  # type: ignore[arg-type]
