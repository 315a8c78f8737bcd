"""Issue 25 rows 2, 3, 7 and 12 (logout): login throttling and sessions that cannot be turned
against the operators.

Row 2: five wrong passwords for ``op`` from any address locked ``op`` out everywhere for 900 s.
Row 3: 32 parallel wrong guesses were all checked before the lock answered (the limit is 5).
Row 7: a viewer logging in 1,001 times ended the operator's open session.
Row 12: a logout without the CSRF token answered as a logout while the session stayed valid.

The throttle's own rules are tested with an injected clock; the race and the logout against
the `linewalk ground serve` process over TLS."""

from __future__ import annotations

import threading
from pathlib import Path

from telemetry.conftest import PASSWORD

from linewalk.edge.ground.auth import Role, Sessions, UserDirectory, UsersFile
from linewalk.edge.ground.config import LoginPolicy
from linewalk.edge.ground.throttle import LoginThrottle

from .conftest import Station, probe


class Clock:
    def __init__(self) -> None:
        self.t = 1_000_000.0

    def __call__(self) -> float:
        return self.t


def _wrong(throttle: LoginThrottle, user: str, address: str) -> float:
    """One try with a wrong password: the wait it was answered with (0: it was checked)."""
    wait, attempt = throttle.begin(user, address)
    return wait if attempt is None else 0.0


def _right(throttle: LoginThrottle, user: str, address: str) -> float:
    wait, attempt = throttle.begin(user, address)
    if attempt is None:
        return wait
    throttle.succeeded(attempt)
    return 0.0


def test_wrong_passwords_delay_their_address_with_a_growing_wait_not_the_user() -> None:
    clock = Clock()
    policy = LoginPolicy(max_failures_per_user_address=5, first_delay_s=1.0, lockout_s=900.0)
    throttle = LoginThrottle(policy, clock)
    assert _right(throttle, "op", "10.0.0.1") == 0  # the control room: op is known there
    waits = []
    for _ in range(5):
        waits.append(_wrong(throttle, "op", "192.0.2.66"))
    assert waits == [0.0] * 5  # five checked
    assert _wrong(throttle, "op", "192.0.2.66") == 1.0  # the sixth waits
    # the right password from op's own address, and from a new one, gets in at once
    assert _right(throttle, "op", "10.0.0.1") == 0
    assert _right(throttle, "op", "198.51.100.7") == 0
    # from the guessing address, the wait doubles at each further wrong password
    seen = []
    for _ in range(4):
        clock.t += 1.0  # let the wait pass, then guess again
        wait = _wrong(throttle, "op", "192.0.2.66")
        while wait > 0:
            clock.t += wait
            wait = _wrong(throttle, "op", "192.0.2.66")
        seen.append(throttle.waiting()[0][2])
    probe(
        "login_delay",
        "five wrong passwords for op from 192.0.2.66, then four more as soon as allowed",
        f"op from 10.0.0.1 and from 198.51.100.7: in at once; the guessing address waits {seen} s",
    )
    assert seen == [2.0, 4.0, 8.0, 16.0]
    assert throttle.waiting()[0][:2] == ("user at address", "op from 192.0.2.66")


def test_guesses_from_many_addresses_do_not_delay_the_user_where_it_is_known() -> None:
    clock = Clock()
    policy = LoginPolicy(max_failures_per_user=10, max_failures_per_user_address=5)
    throttle = LoginThrottle(policy, clock)
    throttle.trust([("op", "10.0.0.1", clock.t - 3600.0)])  # as the store's login log says
    for i in range(40):  # a botnet: two guesses each from 20 addresses
        _wrong(throttle, "op", f"203.0.113.{i // 2}")
    assert _wrong(throttle, "op", "203.0.113.200") > 0  # a new address waits
    assert _right(throttle, "op", "10.0.0.1") == 0  # op where it is known does not


def test_a_viewer_logging_in_1001_times_ends_only_its_own_oldest_sessions(tmp_path: Path) -> None:
    users_file = UsersFile(tmp_path / "users")
    users_file.add("op", Role.OPERATOR, PASSWORD)
    users_file.add("viewer", Role.VIEWER, PASSWORD)
    users = UserDirectory(users_file)
    sessions = Sessions(users, 3600.0)
    op = sessions.open(users.get("op"))  # type: ignore[arg-type]
    viewer = [sessions.open(users.get("viewer")) for _ in range(1001)]  # type: ignore[arg-type]
    probe(
        "session_cap",
        "op logs in, then viewer logs in 1,001 times",
        f"op's session {'open' if sessions.get(op) else 'ENDED'}; viewer holds "
        f"{sessions.count('viewer')} sessions",
    )
    assert sessions.get(op) is not None
    assert sessions.count("viewer") == LoginPolicy().max_sessions_per_user
    assert sessions.get(viewer[-1]) is not None and sessions.get(viewer[0]) is None


def test_parallel_guesses_are_counted_before_the_check(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory(
        **{
            "login.max_failures_per_user_address": 5,
            "login.first_delay_s": 120.0,
            "http.max_connections_per_address": 64,  # 32 at once, with room to spare
        }
    )
    statuses: list[int] = []
    lock = threading.Lock()
    go = threading.Barrier(32)

    def guess(i: int) -> None:
        client = station.https()
        go.wait(30)
        status = client.login("op", f"guess-{i}")
        with lock:
            statuses.append(status)

    threads = [threading.Thread(target=guess, args=(i,)) for i in range(32)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    checked = statuses.count(401)  # answered "wrong password": a password check ran
    same_address_right = station.https().login("op")
    elsewhere_right = station.https(source="127.0.0.2").login("op")
    probe(
        "login_race",
        "32 parallel wrong guesses for op from 127.0.0.1 (limit 5)",
        f"{checked} checked, {statuses.count(429)} told to wait; then the right password from "
        f"127.0.0.1: {same_address_right}, from 127.0.0.2: {elsewhere_right}",
    )
    assert checked == 5 and statuses.count(429) == 27
    assert same_address_right == 429  # that address waits (the password is not checked)
    assert elsewhere_right == 303  # op is not locked out everywhere
    log = station.log_text()
    assert "waits" in log and "failed login for 'op'" in log


def test_logout_needs_the_csrf_token_and_ends_the_server_session(station_factory) -> None:  # type: ignore[no-untyped-def]
    station: Station = station_factory()
    client = station.https()
    assert client.login("op") == 303
    page = client.request("/")[2].decode()
    csrf = page.split('name="csrf" value="')[1].split('"')[0]
    without, _, _ = client.request("/logout", b"", method="POST")
    after_without = client.request("/api/snapshot")[0]
    with_token, _, _ = client.request("/logout", f"csrf={csrf}".encode(), method="POST")
    after = client.request("/api/snapshot")[0]
    probe(
        "logout",
        "POST /logout without the CSRF token, then with it; the old cookie after each",
        f"{without} (snapshot {after_without}); {with_token} (snapshot {after})",
    )
    assert (without, after_without) == (403, 200)  # refused, and it says so
    assert (with_token, after) == (303, 401)  # the server session is gone
