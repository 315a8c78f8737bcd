"""Fair shares of the station between the dashboard's users: live streams capped per user, per
address and in all, with a reserve only operators and admins may use; history queries capped per
user. One viewer (or a leaked viewer password) cannot take the connections every other request
needs, logins and the operator's Stop included."""

from __future__ import annotations

import asyncio
import contextlib
import os
import threading
from collections import Counter
from collections.abc import AsyncIterator, Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

from starlette.responses import StreamingResponse
from starlette.types import Receive, Scope, Send

from linewalk.edge.ground.auth import Role
from linewalk.edge.ground.config import HttpSettings

T = TypeVar("T")


class Shares:
    """Counts of the live streams (per user, per address, in all) and of the history queries
    running (per user); every method is thread-safe."""

    def __init__(self, http: HttpSettings) -> None:
        self.http = http
        self._streams_of_user: Counter[str] = Counter()
        self._streams_of_address: Counter[str] = Counter()
        self._queries_of_user: Counter[str] = Counter()
        self._viewers = 0  # streams held by viewers
        self._lock = threading.Lock()

    @property
    def streams(self) -> int:
        with self._lock:
            return sum(self._streams_of_user.values())

    def open_stream(self, user: str, address: str, role: Role) -> str:
        """Count a new live stream; "" if granted, else why not (the caller answers 429).
        Viewers' streams are at most ``max_streams - streams_reserved_for_operators``, whatever
        the operators hold, and ``max_streams_per_address`` per address (operators' are not held
        to that: viewers filling an address do not keep its operators off); all streams at most
        ``max_streams``, ``max_streams_per_user`` per user."""
        h = self.http
        operator = role.allows(Role.OPERATOR)
        with self._lock:
            total = sum(self._streams_of_user.values())
            viewers_limit = h.max_streams - h.streams_reserved_for_operators
            if self._streams_of_user[user] >= h.max_streams_per_user:
                return f"{user} has {h.max_streams_per_user} live streams open already (at most)"
            # an operator behind the same address as the viewers filling it still gets one
            if not operator and self._streams_of_address[address] >= h.max_streams_per_address:
                return (
                    f"{address} has {h.max_streams_per_address} live streams open already (at most)"
                )
            if total >= h.max_streams:
                return f"the station has {total} live streams open, at most {h.max_streams}"
            if not operator and self._viewers >= viewers_limit:
                return (
                    f"viewers hold {self._viewers} live streams, at most {viewers_limit} (the "
                    f"other {h.streams_reserved_for_operators} are kept for operators)"
                )
            self._streams_of_user[user] += 1
            self._streams_of_address[address] += 1
            self._viewers += 0 if operator else 1
            return ""

    def close_stream(self, user: str, address: str, role: Role) -> None:
        with self._lock:
            self._viewers -= 0 if role.allows(Role.OPERATOR) else 1
            for counter, key in (
                (self._streams_of_user, user),
                (self._streams_of_address, address),
            ):
                counter[key] -= 1
                if counter[key] <= 0:
                    del counter[key]

    def begin_query(self, user: str) -> bool:
        """Count a history query of ``user``; False if it has its share running already."""
        with self._lock:
            if self._queries_of_user[user] >= self.http.max_history_queries_per_user:
                return False
            self._queries_of_user[user] += 1
            return True

    def end_query(self, user: str) -> None:
        with self._lock:
            self._queries_of_user[user] -= 1
            if self._queries_of_user[user] <= 0:
                del self._queries_of_user[user]


class CountedStreamingResponse(StreamingResponse):
    """A StreamingResponse that calls ``on_close`` once it is over, however it ends (the client
    gone before the first event included, when the body's generator never runs)."""

    def __init__(self, content: Any, on_close: Callable[[], None], **kwargs: Any) -> None:
        super().__init__(content, **kwargs)
        self.on_close = on_close

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            self.on_close()


#: how much lower (in nice steps) the threads of the dashboard's heavy queries run than ingest
HEAVY_NICE = 10
#: heavy queries (the charts' data, the CSV exports' pages) running at once, station-wide
HEAVY_THREADS = 2


def _lower_priority() -> None:
    """Run this thread ``HEAVY_NICE`` steps below the process (Linux: a thread's own nice; a
    process may always lower its priority). Elsewhere, nothing."""
    with contextlib.suppress(AttributeError, OSError):
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + HEAVY_NICE)


class HeavyWork:
    """The dashboard's heavy queries on ``threads`` threads of their own at a lower priority
    than ingest (which keeps the process's), so that under load the scheduler gives the
    robots' acknowledgements the CPU first; further queries wait their turn."""

    def __init__(self, threads: int = HEAVY_THREADS) -> None:
        self._pool = ThreadPoolExecutor(threads, "dashboard-heavy", initializer=_lower_priority)

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        return await asyncio.get_running_loop().run_in_executor(self._pool, fn, *args)

    async def iterate(self, chunks: Iterator[T]) -> AsyncIterator[T]:
        """An iterator's items, each pulled on the pool (a CSV export, a page at a time)."""
        done = object()
        while (item := await self.run(next, chunks, done)) is not done:
            yield item

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
