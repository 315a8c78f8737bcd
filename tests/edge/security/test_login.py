"""Login throttling against the `linewalk ground serve` process: 16 clients guessing in
parallel lock the user name out (then the address); a locked login is refused before any
password is checked, and the right password does not get in while locked."""

from __future__ import annotations

import threading
import time

import pytest

from .conftest import Station, elapsed, probe

CLIENTS = 16
ROUND_S = 4.0


@pytest.mark.slow
def test_lockout_after_repeated_wrong_passwords(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory(
        **{
            "login.max_failures_per_user": 5,
            "login.max_failures_per_address": 20,
            "login.lockout_s": 60.0,
        }
    )
    counts: dict[int, int] = {}
    lock = threading.Lock()
    t0 = time.monotonic()

    def guess(i: int) -> None:
        client = station.https()
        n = 0
        while elapsed(t0) < ROUND_S:
            status = client.login("op", f"guess-{i}-{n}")
            n += 1
            with lock:
                counts[status] = counts.get(status, 0) + 1

    threads = [threading.Thread(target=guess, args=(i,)) for i in range(CLIENTS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    seconds = elapsed(t0)
    checked = counts.get(401, 0)  # answered "wrong password": a password check ran
    right_while_locked = station.https().login("op")
    other_user_same_address = station.https().login("viewer")
    other_address = station.https(source="127.0.0.2").login("viewer")
    other_address_locked_user = station.https(source="127.0.0.2").login("op")
    probe(
        "login_lockout",
        f"{CLIENTS} parallel clients guessing op's password for {seconds:.1f} s",
        f"{checked} guesses checked ({checked / seconds:.1f}/s), "
        f"{counts.get(429, 0)} refused as locked ({counts.get(429, 0) / seconds:.0f}/s); then "
        f"the right password: {right_while_locked}; viewer from the same address: "
        f"{other_user_same_address}; viewer from 127.0.0.2: {other_address}; op from "
        f"127.0.0.2: {other_address_locked_user}",
    )
    # at most the user's limit of checks (a few more in flight when the lock fell)
    assert 5 <= checked <= 5 + CLIENTS
    assert counts.get(429, 0) > 0 and set(counts) <= {401, 429}
    assert right_while_locked == 429 and other_address_locked_user == 429
    assert other_address == 303
    log = station.log_text()
    assert "locked for" in log and "failed login for 'op'" in log
