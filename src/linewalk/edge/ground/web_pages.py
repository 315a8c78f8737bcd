"""The dashboard's pages: login and logout, the live dashboard, the history and the admin page.
Split out of :mod:`linewalk.edge.ground.web`."""

from __future__ import annotations

import logging
import math
import secrets
from urllib.parse import parse_qs, quote

import anyio
from starlette.requests import Request
from starlette.responses import (
    PlainTextResponse,
    RedirectResponse,
    Response,
)

from linewalk.edge.ground.auth import (
    COOKIE,
    MAX_PASSWORD_LENGTH,
    Role,
    Session,
    verify_password,
)
from linewalk.edge.ground.web_dashboard import Dashboard, client_address

#: boots listed on a history page (the newest first; older ones a page further): a robot that
#: rebooted (or claimed to) thousands of times must not make the page grow without bound
BOOTS_PER_PAGE = 50

log = logging.getLogger("linewalk.edge.ground.web")


async def login_page(request: Request) -> Response:
    dash: Dashboard = request.app.state.dashboard
    return dash.render("login.html", message="")


async def login(request: Request) -> Response:
    """A login, counted by the throttle before its password is checked; a source that must
    wait is answered 429 with the wait, its password unchecked."""
    dash: Dashboard = request.app.state.dashboard
    form = parse_qs((await request.body()).decode("utf-8", "replace"), max_num_fields=10)
    user = form.get("user", [""])[0][:64]
    password = form.get("password", [""])[0]
    address = client_address(request)
    store = dash.station.store
    wait_s, attempt = dash.throttle.begin(user, address)
    if attempt is None:
        await anyio.to_thread.run_sync(store.record_login, user, address, "delayed")
        log.warning(
            "dashboard: login for %r from %s refused: that source waits %.0f s more after "
            "wrong passwords",
            user,
            address,
            wait_s,
        )
        return dash.render(
            "login.html",
            429,
            message=f"Too many wrong passwords from here: try again in {math.ceil(wait_s)} s.",
            headers={"Retry-After": str(math.ceil(wait_s)), "Connection": "close"},
        )
    record = dash.users.get(user)
    stored = record.password_hash if record is not None else dash.dummy_hash
    ok = await anyio.to_thread.run_sync(
        verify_password, password[:MAX_PASSWORD_LENGTH], stored, limiter=dash.hash_limiter
    )
    if not ok or record is None:  # counted already
        await anyio.to_thread.run_sync(store.record_login, user, address, "failed")
        log.warning("dashboard: failed login for %r from %s", user, address)
        return dash.render("login.html", 401, message="Wrong user or password.")
    dash.throttle.succeeded(attempt)
    await anyio.to_thread.run_sync(store.record_login, user, address, "ok")
    log.info("dashboard: %s (%s) logged in from %s", user, record.role.value, address)
    response = RedirectResponse("/", 303)
    response.set_cookie(
        COOKIE, dash.sessions.open(record), httponly=True, secure=True, samesite="strict", path="/"
    )
    return response


async def logout(request: Request) -> Response:
    """End the session on the server (and its cookie); without the session's CSRF token the
    logout is refused (403) and the session stays open, as the answer says."""
    dash: Dashboard = request.app.state.dashboard
    token = request.cookies.get(COOKIE)
    session = dash.sessions.get(token)
    form = parse_qs((await request.body()).decode("utf-8", "replace"), max_num_fields=10)
    if session is not None:
        if not secrets.compare_digest(form.get("csrf", [""])[0], session.csrf):
            log.warning(
                "dashboard: logout of %s from %s without its CSRF token refused",
                session.user,
                client_address(request),
            )
            return PlainTextResponse(
                "logout refused: the form's CSRF token is missing or wrong; the session is "
                "still open (log out from the dashboard's own button)",
                403,
            )
        dash.sessions.close(token)
    response = RedirectResponse("/login", 303)
    response.delete_cookie(COOKIE, path="/", secure=True, httponly=True, samesite="strict")
    return response


async def dashboard_page(dash: Dashboard, request: Request, session: Session) -> Response:
    limits = dash.station.limits
    return dash.render(
        "dashboard.html",
        robot=dash.robot(request),
        robots=dash.robots(),
        session=session,
        can_command=session.role.allows(Role.OPERATOR),
        limits=limits,
    )


async def history_page(dash: Dashboard, request: Request, session: Session) -> Response:
    robot = dash.robot(request)
    store = dash.station.store
    try:
        offset = max(int(request.query_params.get("boots_from", "0")), 0)
    except ValueError:
        offset = 0
    offset = min(offset, 10**9)
    boots, total = await anyio.to_thread.run_sync(store.boots_page, robot, BOOTS_PER_PAGE, offset)
    boot = request.query_params.get("boot", "")[:64]
    known = bool(boot) and await anyio.to_thread.run_sync(store.has_boot, robot, boot)
    return dash.render(
        "history.html",
        robot=robot,
        robots=dash.robots(),
        session=session,
        boots=boots,
        boots_total=total,
        boots_from=offset,
        boots_per_page=BOOTS_PER_PAGE,
        boot=boot if known else "",
        quote=quote,
    )


async def admin_page(dash: Dashboard, request: Request, session: Session) -> Response:
    store = dash.station.store
    return dash.render(
        "admin.html",
        session=session,
        users=list(dash.users.refresh().values()),
        users_error=dash.users.error,
        locked=dash.throttle.waiting(),
        logins=await anyio.to_thread.run_sync(store.logins, 50),
        rejections=await anyio.to_thread.run_sync(store.rejections, 50),
        robots=dash.robots(),
        robot=dash.robot(request),
    )
