"""Dashboard users, roles, sessions and login throttling.

Users file: one ``name:role:hash`` a line (``#`` comments), the hash as made by
:func:`hash_password` (``scrypt$n$r$p$salt_hex$key_hex``), mode 0600. ``linewalk ground user
list|add|remove|passwd`` edits it (atomically, under a lock); the running station re-reads it
when it changes, so a change takes effect at the next request without a restart: a removed
user's sessions end, a changed password ends the sessions opened with the old one, a new role
applies at once.

Roles, each with the rights of the one before: ``viewer`` (live view, history, CSV exports),
``operator`` (+ commands), ``admin`` (+ the admin page: users, lockouts, logins, rejections).

Sessions live in memory (a restart logs everyone out), expire after the configured lifetime,
and are carried by an HttpOnly, Secure, SameSite=Strict cookie; every state-changing request
must also carry the session's CSRF token. A user has at most a configured number of sessions
(a further login ends that user's oldest one, never another user's); logout ends the session on
the server. Logins are throttled per user and address (:mod:`linewalk.edge.ground.throttle`).
"""

from __future__ import annotations

import fcntl
import hashlib
import hmac
import os
import re
import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from linewalk.edge.telemetry.private import private_file, write_private

SCRYPT_N, SCRYPT_R, SCRYPT_P = 2**14, 8, 1
COOKIE = "__Host-linewalk_session"
USER_NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
MIN_PASSWORD_LENGTH = 10
MAX_PASSWORD_LENGTH = 1024


class Role(StrEnum):
    VIEWER = "viewer"
    OPERATOR = "operator"
    ADMIN = "admin"

    @property
    def rank(self) -> int:
        return list(Role).index(self)

    def allows(self, needed: Role) -> bool:
        return self.rank >= needed.rank


class UsersError(ValueError):
    """A users file or a user change that is not valid; the message says what and where."""


@dataclass(frozen=True, slots=True)
class User:
    name: str
    role: Role
    password_hash: str


def hash_password(password: str, salt: bytes | None = None) -> str:
    salt = salt or secrets.token_bytes(16)
    key = hashlib.scrypt(password.encode(), salt=salt, n=SCRYPT_N, r=SCRYPT_R, p=SCRYPT_P, dklen=32)
    return f"scrypt${SCRYPT_N}${SCRYPT_R}${SCRYPT_P}${salt.hex()}${key.hex()}"


def verify_password(password: str, stored: str) -> bool:
    try:
        scheme, n, r, p, salt, key = stored.split("$")
        if scheme != "scrypt" or int(n) > 2**20 or int(r) > 32 or int(p) > 16:
            return False
        got = hashlib.scrypt(
            password.encode(),
            salt=bytes.fromhex(salt),
            n=int(n),
            r=int(r),
            p=int(p),
            dklen=len(key) // 2,
            maxmem=128 * 1024 * 1024,
        )
    except (ValueError, TypeError):
        return False
    return hmac.compare_digest(got.hex(), key)


def check_password(password: str) -> None:
    if not MIN_PASSWORD_LENGTH <= len(password) <= MAX_PASSWORD_LENGTH:
        raise UsersError(
            f"password of {len(password)} characters: expected "
            f"{MIN_PASSWORD_LENGTH} to {MAX_PASSWORD_LENGTH}"
        )


def parse_role(text: str) -> Role:
    try:
        return Role(text)
    except ValueError:
        raise UsersError(
            f"role = {text!r}: expected one of {', '.join(r.value for r in Role)}"
        ) from None


def parse_users(text: str, source: str) -> dict[str, User]:
    users: dict[str, User] = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split(":")
        if len(parts) != 3:
            raise UsersError(
                f"{source} line {number}: expected name:role:hash, got {len(parts)} field(s)"
            )
        name, role, stored = parts
        if not USER_NAME_PATTERN.match(name):
            raise UsersError(
                f"{source} line {number}: user name {name[:70]!r}: expected "
                f"{USER_NAME_PATTERN.pattern}"
            )
        if not stored.startswith("scrypt$") or stored.count("$") != 5:
            raise UsersError(
                f"{source} line {number}: the hash of {name!r} is not scrypt$n$r$p$salt$key"
            )
        if name in users:
            raise UsersError(f"{source} line {number}: user {name!r} is listed twice")
        try:
            users[name] = User(name, parse_role(role), stored)
        except UsersError as error:
            raise UsersError(f"{source} line {number}: {error}") from None
    return users


class UsersFile:
    """The users file on disk: read, and change under an exclusive lock with atomic writes."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def read(self) -> dict[str, User]:
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise UsersError(
                f"users file {self.path} does not exist (`linewalk ground init` makes it)"
            ) from None
        except UnicodeDecodeError:
            raise UsersError(f"users file {self.path}: not UTF-8 text") from None
        return parse_users(text, str(self.path))

    @contextmanager
    def _locked(self) -> Iterator[dict[str, User]]:
        lock = private_file(self.path.with_name(self.path.name + ".lock"))
        with open(lock, "r+") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield self.read() if self.path.exists() else {}
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def _write(self, users: dict[str, User]) -> None:
        lines = ["# linewalk dashboard users: name:role:scrypt hash (`linewalk ground user ...`)"]
        lines += [f"{u.name}:{u.role.value}:{u.password_hash}" for u in users.values()]
        write_private(self.path, "\n".join(lines) + "\n")

    def add(self, name: str, role: Role, password: str) -> None:
        if not USER_NAME_PATTERN.match(name):
            raise UsersError(f"--user {name[:70]!r}: expected {USER_NAME_PATTERN.pattern}")
        check_password(password)
        with self._locked() as users:
            if name in users:
                raise UsersError(
                    f"user {name!r} exists already (change its password with "
                    "`linewalk ground user passwd`)"
                )
            users[name] = User(name, role, hash_password(password))
            self._write(users)

    def remove(self, name: str) -> None:
        with self._locked() as users:
            if name not in users:
                raise UsersError(f"no user {name[:70]!r} in {self.path}")
            del users[name]
            self._write(users)

    def passwd(self, name: str, password: str) -> None:
        check_password(password)
        with self._locked() as users:
            if name not in users:
                raise UsersError(f"no user {name[:70]!r} in {self.path}")
            users[name] = User(name, users[name].role, hash_password(password))
            self._write(users)


class UserDirectory:
    """The users as the running station sees them: re-read whenever the file changes. A file
    made invalid by hand keeps the last valid users in force (and says so once)."""

    def __init__(self, users_file: UsersFile) -> None:
        self.file = users_file
        self._stamp: tuple[int, int, int] | None = None
        self._users: dict[str, User] = {}
        self._lock = threading.Lock()
        self.error = ""
        self.refresh()

    def refresh(self) -> dict[str, User]:
        try:
            st = os.stat(self.file.path)
            stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        except OSError as error:
            self.error = f"users file {self.file.path}: {error.strerror}"
            return self._users
        with self._lock:
            if stamp != self._stamp:
                try:
                    self._users = self.file.read()
                    self.error = ""
                except UsersError as error:
                    self.error = str(error)
                self._stamp = stamp
            return self._users

    def get(self, name: str) -> User | None:
        return self.refresh().get(name)


@dataclass(frozen=True, slots=True)
class Session:
    user: str
    role: Role
    csrf: str
    expires_monotonic_s: float
    password_hash: str  # a new password ends this session


class Sessions:
    """Open sessions, at most ``max_per_user`` per user (a further login ends that user's
    oldest one); expired ones are dropped as new ones open."""

    def __init__(self, users: UserDirectory, lifetime_s: float, max_per_user: int = 10) -> None:
        self.users = users
        self.lifetime_s = lifetime_s
        self.max_per_user = max_per_user
        self._sessions: OrderedDict[str, Session] = OrderedDict()
        self._lock = threading.Lock()

    def open(self, user: User) -> str:
        token = secrets.token_urlsafe(32)
        now = time.monotonic()
        with self._lock:
            for old in [t for t, s in self._sessions.items() if s.expires_monotonic_s < now]:
                del self._sessions[old]
            own = [t for t, s in self._sessions.items() if s.user == user.name]
            for old in own[: max(len(own) - self.max_per_user + 1, 0)]:
                del self._sessions[old]  # the oldest first (insertion order)
            self._sessions[token] = Session(
                user.name,
                user.role,
                secrets.token_urlsafe(24),
                now + self.lifetime_s,
                user.password_hash,
            )
        return token

    def count(self, user: str | None = None) -> int:
        """Open sessions (of ``user``, or all)."""
        with self._lock:
            return sum(1 for s in self._sessions.values() if user is None or s.user == user)

    def get(self, token: str | None) -> Session | None:
        if not token:
            return None
        with self._lock:
            session = self._sessions.get(token)
        if session is None:
            return None
        user = self.users.get(session.user)
        if (
            session.expires_monotonic_s < time.monotonic()
            or user is None
            or user.password_hash != session.password_hash
        ):
            self.close(token)
            return None
        if user.role is not session.role:  # a changed role applies at once
            session = Session(
                session.user,
                user.role,
                session.csrf,
                session.expires_monotonic_s,
                session.password_hash,
            )
        return session

    def close(self, token: str | None) -> None:
        with self._lock:
            self._sessions.pop(token or "", None)
