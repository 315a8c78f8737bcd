"""The board's fault messages (a flange sensor's CRC error, a winding probe's failed reading, a
PWM channel that cannot be written): kept bounded, and each source's first fault handed to the
runtime once, which sends it to the ground as a ``hardware_fault`` alarm.

A sensor that keeps failing appends the same message every period; the log keeps the newest
:data:`MAX_KEPT` messages (a message repeated back to back once, with a count) so that a robot
that runs for days does not grow without limit, and counts every append. The sensor thread and
the winding probe append while the control loop reads: every method takes the lock."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Iterator
from typing import Protocol

#: the newest fault messages kept
MAX_KEPT = 200
#: sources (the text before a message's first ":") alarmed at most: beyond, a board in trouble
#: has said enough
MAX_SOURCES = 50


class FaultSink(Protocol):
    """Where a board's part appends what went wrong (a plain list in a part's own tests)."""

    def append(self, text: str, /) -> None: ...


class FaultLog:
    """Bounded fault messages; ``pop_new()`` gives each source's first message once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._kept: deque[str] = deque(maxlen=MAX_KEPT)
        self._sources: set[str] = set()
        self._new: list[str] = []
        #: every message appended, repeats included
        self.count = 0

    def append(self, text: str, /) -> None:
        with self._lock:
            self.count += 1
            if not self._kept or self._kept[-1] != text:
                self._kept.append(text)
            source = text.split(":", 1)[0]
            if source not in self._sources and len(self._sources) < MAX_SOURCES:
                self._sources.add(source)
                self._new.append(text)

    def pop_new(self) -> list[str]:
        """The first message of each source not handed out yet (the runtime alarms them)."""
        with self._lock:
            new, self._new = self._new, []
            return new

    def _copy(self) -> list[str]:
        with self._lock:
            return list(self._kept)

    def __len__(self) -> int:
        with self._lock:
            return len(self._kept)

    def __getitem__(self, index: int) -> str:
        return self._copy()[index]

    def __iter__(self) -> Iterator[str]:
        return iter(self._copy())
