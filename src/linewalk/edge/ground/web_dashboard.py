"""The dashboard's shared state (:class:`Dashboard`) and the session check around every route
but /login. Split out of :mod:`linewalk.edge.ground.web`."""

from __future__ import annotations

import asyncio
import secrets
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import anyio
from jinja2 import Environment, PackageLoader, select_autoescape
from starlette.requests import Request
from starlette.responses import (
    HTMLResponse,
    PlainTextResponse,
    RedirectResponse,
    Response,
)

from linewalk.edge.ground.auth import (
    COOKIE,
    Role,
    Session,
    Sessions,
    UserDirectory,
    hash_password,
)
from linewalk.edge.ground.config import HttpSettings, LoginPolicy
from linewalk.edge.ground.station import GroundStation
from linewalk.edge.ground.throttle import LoginThrottle
from linewalk.edge.ground.web_live import Hub, SafeJSONResponse, SharedSnapshots
from linewalk.edge.ground.web_shares import HeavyWork, Shares

# ---------------------------------------------------------------- the app


@dataclass
class Dashboard:
    """Everything the routes use."""

    station: GroundStation
    users: UserDirectory
    http: HttpSettings
    login: LoginPolicy
    sessions: Sessions = field(init=False)
    throttle: LoginThrottle = field(init=False)
    shares: Shares = field(init=False)
    snapshots: SharedSnapshots = field(init=False)
    heavy: HeavyWork = field(init=False)
    hub: Hub = field(default_factory=Hub)
    stopping: asyncio.Event | None = None

    def __post_init__(self) -> None:
        self.sessions = Sessions(
            self.users, self.login.session_lifetime_s, self.login.max_sessions_per_user
        )
        self.throttle = LoginThrottle(self.login)
        self.shares = Shares(self.http)
        self.snapshots = SharedSnapshots(self.station)
        self.heavy = HeavyWork()
        # the addresses each user logged in from correctly (before a restart too)
        since = time.time() - self.login.trusted_for_s
        self.throttle.trust(self.station.store.correct_logins(since))
        self.hash_limiter = anyio.CapacityLimiter(self.login.concurrent_checks)
        #: checked for an unknown user name, so the time taken does not tell which names exist
        self.dummy_hash = hash_password(secrets.token_hex(16))
        self.templates = Environment(
            loader=PackageLoader("linewalk.edge.ground", "templates"),
            autoescape=select_autoescape(["html"]),
            trim_blocks=True,
            lstrip_blocks=True,
        )
        self.templates.filters["utc"] = lambda t: time.strftime(
            "%Y-%m-%d %H:%M:%S", time.gmtime(float(t))
        )

    def render(
        self, name: str, status: int = 200, headers: dict[str, str] | None = None, **context: Any
    ) -> HTMLResponse:
        page = self.templates.get_template(name).render(**context)
        return HTMLResponse(page, status, headers={"Cache-Control": "no-store", **(headers or {})})

    def robots(self) -> list[str]:
        return sorted(set(self.station.store.robots()) | set(self.station.keys))

    def robot(self, request: Request) -> str:
        robots = self.robots()
        wanted = request.query_params.get("robot", "")
        return wanted if wanted in robots else (robots[0] if robots else "")


class Denied(Exception):
    def __init__(self, response: Response) -> None:
        super().__init__("denied")
        self.response = response


def request_session(dash: Dashboard, request: Request, needed: Role, page: bool) -> Session:
    session = dash.sessions.get(request.cookies.get(COOKIE))
    if session is None:
        raise Denied(
            RedirectResponse("/login", 303)
            if page
            else SafeJSONResponse({"message": "log in first"}, 401)
        )
    if not session.role.allows(needed):
        message = f"the {needed.value} role is needed (you are {session.role.value})"
        raise Denied(
            PlainTextResponse(message, 403) if page else SafeJSONResponse({"message": message}, 403)
        )
    return session


def client_address(request: Request) -> str:
    return request.client.host if request.client else "?"


Handler = Callable[[Dashboard, Request, Session], Awaitable[Response]]


def route(
    dash: Dashboard, needed: Role, page: bool, handler: Handler
) -> Callable[[Request], Awaitable[Response]]:
    async def endpoint(request: Request) -> Response:
        try:
            session = request_session(dash, request, needed, page)
        except Denied as denied:
            return denied.response
        return await handler(dash, request, session)

    return endpoint
