"""Who may talk to the dashboard: the access token, the session cookie, CSRF and Host checks.

One ASGI middleware guards every request before any route runs:

- the ``Host`` header must name this server (a DNS-rebinding page cannot reach it by another name);
- every path but ``/health``, the login page and the token exchange needs the token, as
  ``Authorization: Bearer TOKEN`` or as the HttpOnly, SameSite=Strict session cookie that
  ``POST /api/session`` (or opening ``/?token=TOKEN``, as Jupyter prints it) sets;
- a state change made through the cookie also needs the ``X-CSRF-Token`` header (double submit: the
  value is in the readable ``lcn_csrf`` cookie), and a request carrying a foreign ``Origin`` is refused;
  an Origin is this server's only when scheme, host and port all match (cookies are not separated by
  port, so a page served by any other local port has them);
- a websocket (the viser scene's) needs that same Origin and either the token or, with the session
  cookie, a one-time ticket (``POST /api/viz/ticket``, which takes the CSRF header) in its path:
  the cookie alone never opens one.

There is no CORS middleware: no other origin is ever allowed to read an answer.
"""

from __future__ import annotations

import hmac
import json
import logging
import os
import secrets
import stat
import threading
import time
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, quote, urlencode, urlsplit

from app.api.errors import CODES
from app.config import Settings

log = logging.getLogger("lcn.auth")

TOKEN_FILE = "token"
SESSION_COOKIE = "lcn_session"
CSRF_COOKIE = "lcn_csrf"
CSRF_HEADER = "x-csrf-token"
PUBLIC_ROUTES = {("GET", "/health"), ("HEAD", "/health"), ("GET", "/login"), ("POST", "/api/session")}
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
AUTH_SCOPE_KEY = "lcn.auth"  # how the request was authenticated: "bearer" or "cookie"
SESSION_SCOPE_KEY = "lcn.session"  # the cookie session's id, for logout and its CSRF value
MAX_SESSIONS = 1000
TICKET_LIFETIME_S = 60.0  # a websocket ticket is used within a second; a minute only catches a slow page
PUBLIC_BODY_LIMIT = 4096  # the token exchange's body, read before anyone is authenticated
# Any other body but a file upload (streamed to disk as it comes): JSON is parsed on the event loop,
# where 19 MiB held the e-stop back 1.9 s; 1 MiB parses in milliseconds and holds every launch.
BODY_LIMIT = 1024 * 1024
STREAMED_TYPES = ("application/octet-stream",)


def load_or_create_token(settings: Settings) -> str:
    """``LCN_TOKEN`` if given, else the token kept in ``DATA_DIR/token`` (made at first start, 0600)."""
    if settings.token is not None:
        return settings.token.get_secret_value()
    path = Path(settings.data_dir) / TOKEN_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        mode = stat.S_IMODE(path.stat().st_mode)
        if mode & 0o077:
            log.warning("%s was readable by others (mode %o); set to 0600", path, mode)
            path.chmod(0o600)
        token = path.read_text().strip()
        if len(token) < 16:
            raise ValueError(f"{path} holds no usable token; delete it to have a new one made") from None
        return token
    token = secrets.token_urlsafe(32)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(token + "\n")
    return token


class Credentials:
    """The token, and the server-side sessions made from it: a session id (the HttpOnly cookie)
    maps to its own CSRF value; logging out forgets the id, so the cookie is dead at once, and a
    server restart ends every session (open the printed URL or /login again)."""

    def __init__(self, token: str) -> None:
        self.token = token
        self._sessions: dict[str, str] = {}  # session id -> its CSRF value
        self._tickets: dict[str, tuple[str, float]] = {}  # ticket -> (session id, expires at)
        self._lock = threading.Lock()

    def token_ok(self, candidate: str | None) -> bool:
        return candidate is not None and hmac.compare_digest(candidate.encode(), self.token.encode())

    def session_ok(self, candidate: str | None) -> bool:
        with self._lock:
            return candidate is not None and candidate in self._sessions

    def csrf_for(self, session_id: str | None) -> str | None:
        with self._lock:
            return self._sessions.get(session_id or "")

    def csrf_ok(self, session_id: str | None, candidate: str | None) -> bool:
        expected = self.csrf_for(session_id)
        return (
            expected is not None
            and candidate is not None
            and hmac.compare_digest(candidate.encode(), expected.encode())
        )

    def new_session(self) -> list[tuple[bytes, bytes]]:
        """A fresh session; its Set-Cookie headers."""
        session_id, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
        with self._lock:
            self._sessions[session_id] = csrf
            while len(self._sessions) > MAX_SESSIONS:  # the oldest go first
                self._sessions.pop(next(iter(self._sessions)))
        session = f"{SESSION_COOKIE}={session_id}; Path=/; HttpOnly; SameSite=Strict"
        csrf_cookie = f"{CSRF_COOKIE}={csrf}; Path=/; SameSite=Strict"
        return [(b"set-cookie", session.encode()), (b"set-cookie", csrf_cookie.encode())]

    def end_session(self, session_id: str | None) -> None:
        with self._lock:
            self._sessions.pop(session_id or "", None)
            self._tickets = {t: v for t, v in self._tickets.items() if v[0] != session_id}

    def new_ticket(self, session_id: str) -> str:
        """A one-time ticket that opens one websocket for this session, within TICKET_LIFETIME_S."""
        ticket, now = secrets.token_urlsafe(24), time.monotonic()
        with self._lock:
            self._tickets = {t: v for t, v in self._tickets.items() if v[1] > now}
            self._tickets[ticket] = (session_id, now + TICKET_LIFETIME_S)
        return ticket

    def take_ticket(self, ticket: str, session_id: str | None) -> bool:
        """True once for a live ticket of this live session; the ticket is spent either way."""
        with self._lock:
            owner, expires_at = self._tickets.pop(ticket, ("", 0.0))
            return (
                session_id is not None
                and hmac.compare_digest(owner.encode(), session_id.encode())
                and time.monotonic() < expires_at
                and session_id in self._sessions
            )


def safe_next(target: str | None) -> str:
    """A same-origin path to go to after login, else ``/`` (``//host`` and ``/\\host`` are other
    origins to a browser)."""
    target = target or "/"
    if not target.startswith("/") or target[1:2] in ("/", "\\") or any(c in target for c in "\r\n"):
        return "/"
    return target


def clear_cookie_headers() -> list[tuple[bytes, bytes]]:
    return [
        (b"set-cookie", f"{name}=; Path=/; Max-Age=0; SameSite=Strict".encode())
        for name in (SESSION_COOKIE, CSRF_COOKIE)
    ]


def host_name(value: str) -> str:
    """``example.org:8000`` -> ``example.org``; ``[::1]:8000`` -> ``::1``."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


DEFAULT_PORTS = {"http": 80, "https": 443}


def same_origin(origin: str, scheme: str, host_header: str) -> bool:
    """Whether ``origin`` is this server as the request reached it: scheme, host and port alike
    (``ws``/``wss`` count as ``http``/``https``)."""
    scheme = {"ws": "http", "wss": "https"}.get(scheme, scheme)
    try:
        theirs, ours = urlsplit(origin.strip().lower()), urlsplit(f"{scheme}://{host_header.strip().lower()}")
        their_port = theirs.port or DEFAULT_PORTS.get(theirs.scheme)
        our_port = ours.port or DEFAULT_PORTS.get(scheme)
    except ValueError:  # a malformed port
        return False
    return (theirs.scheme, theirs.hostname, their_port) == (scheme, ours.hostname, our_port) and bool(
        ours.hostname
    )


def session_cookie(headers: dict[str, str]) -> Any:
    """The session cookie's morsel, or None (a malformed Cookie header is the same as none)."""
    cookies = SimpleCookie()
    try:
        cookies.load(headers.get("cookie", ""))
    except Exception:
        return None
    return cookies.get(SESSION_COOKIE)


TICKET_PATH = "/viser/t/"


def ticket_in(path: str) -> str | None:
    """The ticket of a ``/viser/t/TICKET`` websocket path, else None."""
    if not path.startswith(TICKET_PATH):
        return None
    ticket = path[len(TICKET_PATH) :].strip("/")
    return ticket if ticket and "/" not in ticket else None


def error_body(status: int, code: str, message: str) -> bytes:
    """The service's one error format (see :mod:`app.api.errors`)."""
    return json.dumps({"status": status, "error": code, "message": message, "fields": []}).encode()


# What a page of ours may load and who may frame it: this origin only, nothing from elsewhere (the
# panel and the API docs are vendored). Inline scripts: the login page and viser's own client page
# (one self-contained file); viser decodes its bundle at run time and fetches its own wasm and
# images from data: URLs, hence eval and data: on its page only.
CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'{eval}; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; font-src 'self' data:; worker-src 'self' blob: data:; "
    "connect-src 'self'{data}; frame-ancestors 'self'; object-src 'none'; base-uri 'self'; form-action 'self'"
)
VISER_PAGES = "/viser/"


class SecurityHeaders:
    """``Content-Security-Policy``, ``X-Frame-Options`` and ``X-Content-Type-Options`` on every
    HTTP answer: no page of the dashboard may be framed by another site, nor load code from one."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        viser = scope["path"].startswith(VISER_PAGES)
        policy = CSP.format(
            eval=" 'unsafe-eval' 'wasm-unsafe-eval'" if viser else "", data=" data: blob:" if viser else ""
        ).encode()

        async def with_headers(message: dict) -> None:
            if message["type"] == "http.response.start":
                headers = [
                    (k, v)
                    for k, v in message.get("headers", [])
                    if k.lower() not in (b"content-security-policy", b"x-frame-options")
                ]
                headers += [
                    (b"content-security-policy", policy),
                    (b"x-frame-options", b"SAMEORIGIN"),
                    (b"x-content-type-options", b"nosniff"),
                ]
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, with_headers)


class AccessGuard:
    """The ASGI middleware described in the module docstring."""

    def __init__(self, app: Any, credentials: Credentials, allowed_hosts: set[str]) -> None:
        self.app = app
        self.credentials = credentials
        self.allowed_hosts = allowed_hosts

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] == "websocket":
            await self._websocket(scope, receive, send)
            return
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        method, path = scope["method"], scope["path"]
        host = host_name(headers.get("host", ""))
        if host not in self.allowed_hosts:
            await self._reply(send, 400, "bad_host", f"Host {host!r} is not served here (LCN_ALLOWED_HOSTS)")
            return
        origin = headers.get("origin")
        if (
            origin
            and method not in SAFE_METHODS
            and not same_origin(origin, scope.get("scheme", "http"), headers.get("host", ""))
        ):
            await self._reply(send, 403, "forbidden", f"requests from origin {origin!r} are not accepted")
            return
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if method == "GET" and not path.startswith("/api/") and "token" in query:
            await self._token_login(send, path, query)
            return
        if (method, path) in PUBLIC_ROUTES:
            if method == "POST":  # before authentication, a body is read only up to a small limit
                receive = await self._small_body(receive, headers)
                if receive is None:
                    message = f"the body is larger than {PUBLIC_BODY_LIMIT} bytes"
                    await self._reply(send, 413, CODES[413], message)
                    return
            await self.app(scope, receive, send)
            return
        authorization = headers.get("authorization", "")
        scheme, _, bearer = authorization.partition(" ")
        if not headers.get("content-type", "").startswith(STREAMED_TYPES):
            declared = headers.get("content-length")
            if declared is not None and (not declared.isdigit() or int(declared) > BODY_LIMIT):
                message = f"the body is larger than {BODY_LIMIT // 1024} KiB (only an upload may be)"
                await self._reply(send, 413, CODES[413], message)
                return
            receive = self._capped(receive)
        if scheme.lower() == "bearer" and self.credentials.token_ok(bearer.strip()):
            scope[AUTH_SCOPE_KEY] = "bearer"
            await self.app(scope, receive, send)
            return
        session = session_cookie(headers)
        if session is not None and self.credentials.session_ok(session.value):
            if method not in SAFE_METHODS and not self.credentials.csrf_ok(
                session.value, headers.get(CSRF_HEADER)
            ):
                await self._reply(
                    send,
                    403,
                    "csrf",
                    "a change made through the session cookie needs the X-CSRF-Token header",
                )
                return
            scope[AUTH_SCOPE_KEY] = "cookie"
            scope[SESSION_SCOPE_KEY] = session.value
            await self.app(scope, receive, send)
            return
        if method == "GET" and not path.startswith("/api/") and "text/html" in headers.get("accept", ""):
            target = "/login?" + urlencode({"next": path})
            await self._redirect(send, target, [])
            return
        message = "wrong token" if authorization or session is not None else "authentication required"
        await self._reply(
            send,
            401,
            "unauthorized",
            f"{message}: send 'Authorization: Bearer TOKEN' or log in at /login",
            [(b"www-authenticate", b'Bearer realm="lcn-lab"')],
        )

    @staticmethod
    def _capped(receive: Any) -> Any:
        """A receive that ends the request (as a disconnect) once a body without a declared length
        passes BODY_LIMIT, so the route never parses it."""
        size = 0

        async def capped() -> Any:
            nonlocal size
            message = await receive()
            size += len(message.get("body", b""))
            if size > BODY_LIMIT:
                return {"type": "http.disconnect"}
            return message

        return capped

    @staticmethod
    async def _small_body(receive: Any, headers: dict[str, str]) -> Any:
        """A receive that replays the body, once it is known to fit PUBLIC_BODY_LIMIT; else None."""
        declared = headers.get("content-length", "0")
        if not declared.isdigit() or int(declared) > PUBLIC_BODY_LIMIT:
            return None
        messages, size = [], 0
        while True:
            message = await receive()
            messages.append(message)
            size += len(message.get("body", b""))
            if size > PUBLIC_BODY_LIMIT:
                return None
            if message["type"] != "http.request" or not message.get("more_body"):
                break

        async def replay() -> Any:
            return messages.pop(0) if messages else await receive()

        return replay

    async def _websocket(self, scope: dict, receive: Any, send: Any) -> None:
        """A websocket (the viser scene's) needs this Host, no Origin but this server's exact one
        (browsers always send one), and the token, or the session cookie with a one-time ticket
        in the path (``/viser/t/TICKET``); a refusal closes before the handshake, which the browser
        sees as HTTP 403."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        origin = headers.get("origin")
        allowed = host_name(headers.get("host", "")) in self.allowed_hosts and (
            not origin or same_origin(origin, scope.get("scheme", "ws"), headers.get("host", ""))
        )
        scheme, _, bearer = headers.get("authorization", "").partition(" ")
        session = session_cookie(headers)
        ticket = ticket_in(scope["path"])
        if allowed and scheme.lower() == "bearer" and self.credentials.token_ok(bearer.strip()):
            scope[AUTH_SCOPE_KEY] = "bearer"
        elif (
            allowed
            and session is not None
            and ticket is not None
            and self.credentials.take_ticket(ticket, session.value)
        ):
            scope[AUTH_SCOPE_KEY] = "cookie"
        else:
            log.warning("websocket %s refused (host, origin or credentials)", scope.get("path"))
            message = await receive()
            if message["type"] == "websocket.connect":
                await send({"type": "websocket.close", "code": 1008})
            return
        await self.app(scope, receive, send)

    async def _token_login(self, send: Any, path: str, query: dict[str, list[str]]) -> None:
        """``/?token=...`` (the URL ``lcn serve`` prints): set the cookie, drop the token from the URL."""
        if self.credentials.token_ok(query["token"][0]):
            rest = {k: v for k, v in query.items() if k != "token"}
            target = safe_next(path + ("?" + urlencode(rest, doseq=True) if rest else ""))
            await self._redirect(send, target, self.credentials.new_session())
        else:
            await self._redirect(send, "/login?error=1&next=" + quote(path), [])

    @staticmethod
    async def _redirect(send: Any, location: str, extra: list[tuple[bytes, bytes]]) -> None:
        headers = [(b"location", location.encode()), (b"content-length", b"0"), *extra]
        headers.append((b"cache-control", b"no-store"))
        await send({"type": "http.response.start", "status": 303, "headers": headers})
        await send({"type": "http.response.body", "body": b""})

    @staticmethod
    async def _reply(
        send: Any, status: int, code: str, message: str, extra: list[tuple[bytes, bytes]] | None = None
    ) -> None:
        body = error_body(status, code, message)
        headers = [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            *(extra or []),
        ]
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
