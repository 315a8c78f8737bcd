"""Login throttling that cannot be turned against the operators.

Three counts of wrong passwords, each within ``failure_window_s``:

- per user name *and* address (``max_failures_per_user_address``);
- per address, whatever the user name (``max_failures_per_address``);
- per user name from the addresses it has *not* logged in from correctly within
  ``trusted_for_s`` (``max_failures_per_user``): guesses from anywhere else never delay a user
  at an address it is known at.

Once a count reaches its limit, the next try waits ``first_delay_s``, doubled at each further
wrong password, at most ``lockout_s``: a delay of that source, never a lock of the user
everywhere. An attempt is counted when it *begins*, before its password is checked, so parallel
guesses cannot all be checked before the count reaches its limit; a correct password takes its
attempt back (and clears the user's count at that address).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from linewalk.edge.ground.config import LoginPolicy

#: at most this many counted sources (the least recently used is forgotten first) and as many
#: trusted (user, address) pairs
MAX_TRACKED_SOURCES = 10_000

Key = tuple[str, str, str]  # (kind, user, address)
PAIR, ADDRESS, USER = "user at address", "address", "user from unknown addresses"


@dataclass(frozen=True, slots=True)
class Attempt:
    """A login attempt being checked: the counts it was added to, and when."""

    user: str
    address: str
    keys: tuple[Key, ...]
    time_s: float


class LoginThrottle:
    """The three counts of the module's docstring, with an injectable clock (seconds)."""

    def __init__(self, policy: LoginPolicy, clock: Callable[[], float] = time.time) -> None:
        self.policy = policy
        self.clock = clock
        self._failures: OrderedDict[Key, deque[float]] = OrderedDict()
        self._trusted: OrderedDict[tuple[str, str], float] = OrderedDict()
        self._lock = threading.Lock()

    # ------------------------------------------------------------ the counts
    def _limit(self, kind: str) -> int:
        p = self.policy
        return {
            PAIR: p.max_failures_per_user_address,
            ADDRESS: p.max_failures_per_address,
            USER: p.max_failures_per_user,
        }[kind]

    def _keys(self, user: str, address: str, now: float) -> tuple[Key, ...]:
        keys: tuple[Key, ...] = ((PAIR, user, address), (ADDRESS, "", address))
        trusted = self._trusted.get((user, address))
        if trusted is None or trusted < now - self.policy.trusted_for_s:
            keys += ((USER, user, ""),)
        return keys

    def _wait(self, key: Key, now: float) -> float:
        failures = self._failures.get(key)
        if not failures:
            return 0.0
        while failures and failures[0] < now - self.policy.failure_window_s:
            failures.popleft()
        over = len(failures) - self._limit(key[0])
        if not failures or over < 0:
            return 0.0
        delay = min(self.policy.first_delay_s * 2.0 ** min(over, 60), self.policy.lockout_s)
        return min(max(failures[-1] + delay - now, 0.0), self.policy.lockout_s)

    # ------------------------------------------------------------ one attempt
    def begin(self, user: str, address: str) -> tuple[float, Attempt | None]:
        """(seconds to wait, None) if this source must wait; else (0, the attempt), counted
        as a wrong password until :meth:`succeeded` takes it back."""
        now = self.clock()
        with self._lock:
            keys = self._keys(user, address, now)
            wait = max(self._wait(k, now) for k in keys)
            if wait > 0:
                return wait, None
            for key in keys:
                self._failures.setdefault(key, deque()).append(now)
                self._failures.move_to_end(key)
            while len(self._failures) > MAX_TRACKED_SOURCES:
                self._failures.popitem(last=False)
            return 0.0, Attempt(user, address, keys, now)

    def succeeded(self, attempt: Attempt) -> None:
        """The password was right: its user's count at that address cleared, the attempt taken
        back from the others, the address trusted for that user."""
        with self._lock:
            for key in attempt.keys:
                failures = self._failures.get(key)
                if failures is None:
                    continue
                if key[0] == PAIR:
                    del self._failures[key]
                elif attempt.time_s in failures:
                    failures.remove(attempt.time_s)
            self._trust(attempt.user, attempt.address, self.clock())

    def _trust(self, user: str, address: str, at: float) -> None:
        self._trusted[(user, address)] = max(at, self._trusted.get((user, address), at))
        self._trusted.move_to_end((user, address))
        while len(self._trusted) > MAX_TRACKED_SOURCES:
            self._trusted.popitem(last=False)

    def trust(self, logins: Iterable[tuple[str, str, float]]) -> None:
        """Addresses known for users: (user, address, time of a correct login), e.g. from the
        store's login log when the station starts."""
        with self._lock:
            for user, address, at in logins:
                self._trust(user, address, at)

    def waiting(self) -> list[tuple[str, str, float]]:
        """(what, user and/or address, seconds left) of every source that must wait now (the
        admin page)."""
        now = self.clock()
        with self._lock:
            out = []
            for key in list(self._failures):
                left = self._wait(key, now)
                if left > 0:
                    kind, user, address = key
                    out.append((kind, " from ".join(x for x in (user, address) if x), left))
            return out
