"""The dashboard: a Starlette app served by uvicorn over HTTPS.

Routes (all but /login and /static need a session; commands need the ``operator`` role, /admin
``admin``):

    GET  /login, POST /login, POST /logout
    GET  /              live dashboard            GET /history   charts of a boot or all boots
    GET  /admin         users, lockouts, logins, rejected messages
    GET  /api/snapshot  the live state as JSON    GET /api/stream  the same as Server-Sent Events
    GET  /api/history.json                        charts' data (columns)
    GET  /export/telemetry.csv, /export/alarms.csv, /export/commands.csv
    POST /api/command   JSON, needs the session's CSRF token in ``X-Linewalk-Csrf``

Pages are Jinja2 templates with autoescaping; the only scripts are files under /static (the page
carries its data in ``data-*`` attributes), and the content-security policy allows scripts and
styles from the station itself only — no inline script, no inline style, no other origin. The
scripts write text with ``textContent`` and build SVG with ``createElementNS``, never
``innerHTML``, so markup in a tower id, a mission name or an alarm's reason shows as text.

Limits, enforced before the app reads anything (:class:`Guard` and :class:`GuardedH11`; the TLS
handshake's deadline is set in ``linewalk.edge.ground.service``): a request's line and headers must
arrive within ``header_timeout_s``; a Content-Length that is
not a non-negative integer is refused (400) and one above ``max_body_bytes`` too (413) without
reading the body; a request with both a Content-Length and chunked encoding is refused (400); a
chunked body is read only up to that size; a JSON body nested deeper than
``linewalk.edge.telemetry.fields.MAX_JSON_DEPTH`` is refused (400) before it is parsed; a body must arrive within
``body_timeout_s``; at most ``max_connections`` connections (503 beyond) and
``max_connections_per_address`` from one address (closed at once beyond).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from starlette.applications import Starlette
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp

from linewalk.edge.ground.auth import Role
from linewalk.edge.ground.web_api import (
    command_api,
    export_handler,
    history_api,
    history_points,
    snapshot_api,
    stream_api,
)
from linewalk.edge.ground.web_dashboard import (
    Dashboard,
    Denied,
    Handler,
    client_address,
    request_session,
    route,
)
from linewalk.edge.ground.web_limits import (
    CONTENT_SECURITY_POLICY,
    SECURITY_HEADERS,
    Guard,
    GuardedH11,
    Refuse,
    guarded_protocol,
)
from linewalk.edge.ground.web_live import (
    CHART_SERIES,
    DEFAULT_TELEMETRY_PERIOD_S,
    HISTORY_DEFAULT_POINTS,
    HISTORY_MAX_POINTS,
    STALE_MIN_S,
    STALE_PERIODS,
    STREAM_KEEPALIVE_S,
    STREAM_MAX_HZ,
    Hub,
    history_columns,
    snapshot,
)
from linewalk.edge.ground.web_pages import (
    admin_page,
    dashboard_page,
    history_page,
    login,
    login_page,
    logout,
)

# the names this module held before it was split, importable from here as before
__all__ = [
    "CHART_SERIES",
    "CONTENT_SECURITY_POLICY",
    "DEFAULT_TELEMETRY_PERIOD_S",
    "HISTORY_DEFAULT_POINTS",
    "HISTORY_MAX_POINTS",
    "SECURITY_HEADERS",
    "STALE_MIN_S",
    "STALE_PERIODS",
    "STREAM_KEEPALIVE_S",
    "STREAM_MAX_HZ",
    "Dashboard",
    "Denied",
    "Guard",
    "GuardedH11",
    "Handler",
    "Hub",
    "Refuse",
    "admin_page",
    "build_app",
    "client_address",
    "command_api",
    "dashboard_page",
    "export_handler",
    "guarded_protocol",
    "history_api",
    "history_columns",
    "history_page",
    "history_points",
    "login",
    "login_page",
    "logout",
    "request_session",
    "route",
    "snapshot",
    "snapshot_api",
    "stream_api",
]


def build_app(dash: Dashboard) -> ASGIApp:
    """The Starlette app behind the Guard middleware."""

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        dash.hub.attach(asyncio.get_running_loop())
        dash.stopping = asyncio.Event()
        dash.station.listeners.append(dash.hub.bump_threadsafe)
        yield
        dash.stopping.set()
        dash.hub.bump_threadsafe()
        dash.station.listeners.remove(dash.hub.bump_threadsafe)
        dash.heavy.close()

    viewer, operator, admin = Role.VIEWER, Role.OPERATOR, Role.ADMIN
    routes = [
        Route("/login", login_page, methods=["GET"]),
        Route("/login", login, methods=["POST"]),
        Route("/logout", logout, methods=["POST"]),
        Route("/", route(dash, viewer, True, dashboard_page)),
        Route("/history", route(dash, viewer, True, history_page)),
        Route("/admin", route(dash, admin, True, admin_page)),
        Route("/api/snapshot", route(dash, viewer, False, snapshot_api)),
        Route("/api/stream", route(dash, viewer, False, stream_api)),
        Route("/api/history.json", route(dash, viewer, False, history_api)),
        Route("/api/command", route(dash, operator, False, command_api), methods=["POST"]),
        *[
            Route(f"/export/{kind}.csv", route(dash, viewer, False, export_handler(kind)))
            for kind in ("telemetry", "alarms", "commands")
        ],
        Mount("/static", StaticFiles(packages=[("linewalk.edge.ground", "static")]), name="static"),
    ]
    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.dashboard = dash
    return Guard(app, dash.http.max_body_bytes, dash.http.body_timeout_s)
