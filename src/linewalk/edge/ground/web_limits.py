"""The dashboard's limits before the app: security headers, request bodies bounded in size and
time (:class:`Guard`), and a deadline for request headers with a cap on connections per address
(:class:`GuardedH11`). Split out of :mod:`linewalk.edge.ground.web`."""

from __future__ import annotations

import asyncio
import contextlib
import logging

import anyio
import h11
from starlette.responses import (
    PlainTextResponse,
)
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.h11_impl import H11Protocol

from linewalk.edge.ground.config import HttpSettings

log = logging.getLogger("linewalk.edge.ground.web")


CONTENT_SECURITY_POLICY = (
    "default-src 'none'; script-src 'self'; style-src 'self'; "
    "img-src 'self'; connect-src 'self'; form-action 'self'; "
    "frame-ancestors 'none'; base-uri 'none'"
)
SECURITY_HEADERS = [
    (b"content-security-policy", CONTENT_SECURITY_POLICY.encode()),
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"strict-transport-security", b"max-age=31536000"),
]


# ---------------------------------------------------------------- limits before the app


class GuardedH11(H11Protocol):
    """uvicorn's h11 protocol with a deadline for a complete request line and headers (from the
    connection's start and after every response) and a cap on connections per address.
    Configured by subclassing (:func:`guarded_protocol`)."""

    header_timeout_s: float = 10.0
    max_per_address: int = 32
    _header_timer: asyncio.TimerHandle | None = None
    _armed_cycle: object = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        host = self.client[0] if self.client else ""
        same = sum(
            1
            for c in self.connections
            if isinstance(c, H11Protocol) and c.client and c.client[0] == host
        )
        if same > self.max_per_address:
            log.warning(
                "dashboard: %d connections from %s, at most %d: closing the newest",
                same,
                host,
                self.max_per_address,
            )
            transport.close()
            return
        self._arm()

    def _arm(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
        self._armed_cycle = self.cycle
        self._header_timer = self.loop.call_later(self.header_timeout_s, self._expire)

    def _expire(self) -> None:
        idle = self.cycle is None or self.cycle.response_complete
        if self.cycle is self._armed_cycle and idle and not self.transport.is_closing():
            log.info(
                "dashboard: %s sent no complete request within %.0f s: closed",
                self.client[0] if self.client else "?",
                self.header_timeout_s,
            )
            with contextlib.suppress(h11.LocalProtocolError):
                self.conn.send(h11.ConnectionClosed())
            self.transport.close()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()

    def connection_lost(self, exc: Exception | None) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
        super().connection_lost(exc)


def guarded_protocol(http: HttpSettings) -> type[GuardedH11]:
    return type(
        "ConfiguredGuardedH11",
        (GuardedH11,),
        {
            "header_timeout_s": http.header_timeout_s,
            "max_per_address": http.max_connections_per_address,
        },
    )


class Refuse(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class Guard:
    """ASGI middleware: security headers on every response; a request body bounded in size and
    time, read here (before the app) and handed on whole."""

    def __init__(self, app: ASGIApp, max_body_bytes: int, body_timeout_s: float) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.body_timeout_s = body_timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_secured(message: Message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *SECURITY_HEADERS]}
            await send(message)

        try:
            body = await self._body(scope, receive)
        except Refuse as refused:
            log.warning(
                "dashboard: request from %s refused (%d): %s",
                (scope.get("client") or ("?",))[0],
                refused.status,
                refused.message,
            )
            response = PlainTextResponse(
                refused.message, refused.status, headers={"Connection": "close"}
            )
            await response(scope, receive, send_secured)
            return
        if body is None:
            await self.app(scope, receive, send_secured)
            return
        delivered = False

        async def replay() -> Message:
            nonlocal delivered
            if not delivered:
                delivered = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send_secured)

    def _check_length(self, length: bytes) -> None:
        """A Content-Length that is a number within the body limit."""
        if not length.isdigit():
            raise Refuse(400, f"Content-Length = {length[:40]!r}: expected a non-negative integer")
        if int(length) > self.max_body_bytes:
            raise Refuse(
                413, f"Content-Length = {int(length)} bytes: at most {self.max_body_bytes}"
            )

    async def _body(self, scope: Scope, receive: Receive) -> bytes | None:
        headers = dict(scope["headers"])
        length = headers.get(b"content-length")
        chunked = b"chunked" in headers.get(b"transfer-encoding", b"").lower()
        if length is None and not chunked:
            return None if scope["method"] in ("GET", "HEAD") else b""
        if length is not None and chunked:  # which one frames the body? (request smuggling)
            raise Refuse(400, "both Transfer-Encoding: chunked and Content-Length: expected one")
        if length is not None:
            self._check_length(length)
        body = bytearray()
        try:
            with anyio.fail_after(self.body_timeout_s):
                while True:
                    message = await receive()
                    if message["type"] == "http.disconnect":
                        raise Refuse(400, "the client went away before its body was complete")
                    body += message.get("body", b"")
                    if len(body) > self.max_body_bytes:
                        raise Refuse(413, f"request body over {self.max_body_bytes} bytes")
                    if not message.get("more_body", False):
                        return bytes(body)
        except TimeoutError:
            raise Refuse(
                408, f"request body not complete within {self.body_timeout_s:g} s"
            ) from None
