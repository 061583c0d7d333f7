"""What a class server needs around the routes: limits, headers and logs.

:func:`install` adds, outermost first:

* a request log, one line per request: ``GET /api/health 200 1.3 ms``;
* security headers on every response: a Content-Security-Policy that allows only the app's
  own origin (``default-src 'self'``, ``frame-ancestors 'self'``), a looser one for the 3D
  scene's viser client under ``/scene/`` and ``/viser/`` (its single-file page decodes an
  inline payload with WebAssembly and runs it as an inline module, and talks over a websocket),
  one for the OpenAPI pages, plus ``X-Content-Type-Options: nosniff``, ``Referrer-Policy``
  and ``X-Frame-Options``;
* a guard against path traversal: a path with a ``..`` segment, a backslash, a NUL, or an
  encoded ``/``, ``\\``, ``.`` or ``%`` (``..%2f``, ``%2e%2e``, ``%252e``) is a 404 before any
  route or static-file handler sees it;
* a limit on the request body (``max_body_bytes``; ``too_large``);
* the CSRF rule of the class server (:class:`CsrfGuard`): a request that changes state and
  carries a session cookie (or goes to ``/api/class/`` or ``/api/instructor/``) must be
  ``application/json`` and, when it has an ``Origin`` header, come from the server's own
  origin; otherwise 403 ``csrf``;
* CORS, only when origins are configured (none by default).

(The worker pool starts and stops with the app's lifespan, ``api/lifespan.py``.)

Every refusal uses the contract's error shape ``{"detail": {"error", "message", "where"}}``.
"""

from __future__ import annotations

import json
import logging
import re
import time
from typing import Any
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from lagrangelab.app.config import Settings, get_settings

__all__ = ["CSP_APP", "CSP_DOCS", "CSP_SCENE", "SCENE_PREFIXES", "CsrfGuard", "install"]

log = logging.getLogger("lagrangelab.requests")

_COMMON = "base-uri 'self'; form-action 'self'; object-src 'none'; frame-ancestors 'self'"
#: Lesson pages and the API: own origin only. Inline ``style`` attributes are allowed because
#: KaTeX lays out formulas with them; scripts come only from the app's own files.
CSP_APP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self' ws: wss:; "
    f"worker-src 'self' blob:; frame-src 'self'; {_COMMON}"
)
#: The viser client page (one self-contained index.html).
CSP_SCENE = (
    "default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval' blob:; "
    "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
    "connect-src 'self' ws: wss: blob: data:; worker-src 'self' blob:; media-src 'self' blob: data:; "
    f"{_COMMON}"
)
#: /docs serves the vendored Swagger UI (web/vendor/swagger-ui) with FastAPI's one inline
#: start-up script; nothing is loaded from elsewhere.
CSP_DOCS = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; "
    "style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
    "font-src 'self' data:; worker-src 'self' blob:; "
    f"connect-src 'self'; {_COMMON}"
)
SCENE_PREFIXES = ("/scene", "/viser")
DOCS_PATHS = ("/docs", "/redoc", "/docs/oauth2-redirect")

_BASE_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"same-origin"),
    (b"x-frame-options", b"SAMEORIGIN"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"permissions-policy", b"camera=(), microphone=(), geolocation=()"),
]

#: Encoded characters no route needs; percent-encoding them is how traversal hides.
_ENCODED = re.compile(rb"%(2f|5c|2e|25|00)", re.IGNORECASE)


def _error_body(code: str, message: str, where: str = "") -> bytes:
    return json.dumps({"detail": {"error": code, "message": message, "where": where}}).encode()


async def _send_json(send: Send, status: int, body: bytes, extra: list | None = None) -> None:
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers + (extra or [])})
    await send({"type": "http.response.body", "body": body})


def _local_path(scope: Scope) -> str:
    path = scope.get("path", "") or "/"
    root = scope.get("root_path", "") or ""
    if root and path.startswith(root):
        path = path[len(root):] or "/"
    return path


class RequestLog:
    """Log ``METHOD path status ms`` for every HTTP request (and websocket upgrades)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 101 if scope["type"] == "websocket" else 500}

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            ms = (time.perf_counter() - start) * 1000
            method = scope.get("method", "WS")
            log.info("%s %s %s %.1f ms", method, scope.get("path", ""), status["code"], ms)


class SecurityHeaders:
    """Add the CSP and the other headers to every HTTP response (unless a route set them)."""

    def __init__(self, app: ASGIApp, scene_prefixes: tuple[str, ...] = SCENE_PREFIXES) -> None:
        self.app = app
        self.scene_prefixes = scene_prefixes

    def policy(self, path: str) -> str:
        if any(path == p or path.startswith(p + "/") for p in self.scene_prefixes):
            return CSP_SCENE
        if path in DOCS_PATHS:
            return CSP_DOCS
        return CSP_APP

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        csp = self.policy(_local_path(scope)).encode()

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {k.lower() for k, _ in headers}
                for k, v in [(b"content-security-policy", csp), *_BASE_HEADERS]:
                    if k not in present:
                        headers.append((k, v))
                message["headers"] = headers
            await send(message)

        await self.app(scope, receive, send_wrapper)


class PathGuard:
    """Refuse traversal attempts before routing: ``..`` segments and suspicious encodings."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    @staticmethod
    def suspicious(scope: Scope) -> bool:
        raw = scope.get("raw_path") or scope.get("path", "").encode("utf-8", "surrogateescape")
        raw = raw.split(b"?", 1)[0]
        if _ENCODED.search(raw) or b"\\" in raw or b"\x00" in raw:
            return True
        path = scope.get("path", "")
        segments = path.replace("\\", "/").split("/")
        return "\x00" in path or any(s in ("..", ".") for s in segments)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket") and self.suspicious(scope):
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return
            code = "unknown_lesson" if "lesson" in scope.get("path", "") else "unknown_model"
            await _send_json(send, 404, _error_body(code, "There is no such page.", ""))
            return
        await self.app(scope, receive, send)


class BodyLimit:
    """Refuse request bodies larger than ``max_bytes`` (422 ``too_large``), read or announced."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        message = f"The request body is larger than this server accepts ({self.max_bytes} bytes)."
        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_bytes
            except ValueError:
                too_big = True
            if too_big:
                await _send_json(send, 422, _error_body("too_large", message), [(b"connection", b"close")])
                return
            await self.app(scope, receive, send)
            return
        # No length announced (chunked): read up to the limit, then replay the body.
        chunks: list[bytes] = []
        size = 0
        while True:
            msg = await receive()
            if msg["type"] != "http.request":
                await self.app(scope, _replay([msg]), send)
                return
            chunk = msg.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await _send_json(send, 422, _error_body("too_large", message), [(b"connection", b"close")])
                return
            chunks.append(chunk)
            if not msg.get("more_body", False):
                break
        await self.app(scope, _replay([{"type": "http.request", "body": b"".join(chunks), "more_body": False}], receive), send)


class CsrfGuard:
    """Refuse a cross-site request that would act with a student's or an instructor's session.

    A form or an ``<img>`` on another site can make the browser send the cookies, but not a
    JSON body (that takes a CORS preflight, which the app never grants to another site), and a
    browser names the page's origin in ``Origin`` on every cross-site POST. So a state-changing
    request with a session cookie, or to the class endpoints (a sign-in planted by another site
    is refused too), needs ``Content-Type: application/json`` and, if it has an ``Origin``, the
    app's own (scheme, host and port of the request, as the proxy forwarded them).
    """

    METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
    PREFIXES = ("/api/class/", "/api/instructor/")
    COOKIE = re.compile(rb"(?:^|;)\s*lagrangelab_(?:student|instructor)=")

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    @staticmethod
    def _origin(scheme: str, netloc: str) -> tuple[str, str, int]:
        """(scheme, host, port) with the scheme's default port filled in."""
        parts = urlsplit(f"{scheme.lower()}://{netloc}")
        try:
            port = parts.port
        except ValueError:
            return "", "", -1
        return parts.scheme, parts.hostname or "", port or (443 if parts.scheme == "https" else 80)

    def refuses(self, scope: Scope) -> str | None:
        """Why ``scope`` is refused (None: it is not)."""
        if scope["type"] != "http" or scope.get("method") not in self.METHODS:
            return None
        headers: dict[bytes, bytes] = {}
        for k, v in scope.get("headers", []):
            headers[k] = headers[k] + b";" + v if k == b"cookie" and k in headers else v
        if not (self.COOKIE.search(headers.get(b"cookie", b"")) or _local_path(scope).startswith(self.PREFIXES)):
            return None
        media = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        if media != b"application/json":
            return "A request that acts for a signed-in user must send JSON (Content-Type: application/json)."
        origin = headers.get(b"origin")
        if origin is not None:
            server = scope.get("server") or ("", None)
            host = headers.get(b"host", b"").decode("latin-1") or f"{server[0]}:{server[1]}"
            scheme_, _, rest = origin.decode("latin-1").partition("://")
            if not rest or self._origin(scheme_, rest) != self._origin(scope.get("scheme", "http"), host):
                return "This request came from another site; the class endpoints answer only this server's own pages."
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        reason = self.refuses(scope)
        if reason is not None:
            await _send_json(send, 403, _error_body("csrf", reason))
            return
        await self.app(scope, receive, send)


def _replay(messages: list[Message], then: Receive | None = None) -> Receive:
    pending = list(messages)

    async def receive() -> Message:
        if pending:
            return pending.pop(0)
        if then is not None:
            return await then()
        return {"type": "http.disconnect"}

    return receive


def install(app: Any, settings: Settings | None = None) -> None:
    """Add the middlewares to ``app`` (see the module doc); ``settings`` defaults to
    :func:`~lagrangelab.app.config.get_settings`."""
    s = settings or get_settings()
    if s.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=list(s.cors_origins), allow_methods=["GET", "POST"],
                           allow_headers=["content-type"], max_age=600)
    app.add_middleware(CsrfGuard)
    app.add_middleware(BodyLimit, max_bytes=s.max_body_bytes)
    app.add_middleware(PathGuard)
    app.add_middleware(SecurityHeaders)
    if s.log_requests:
        app.add_middleware(RequestLog)
