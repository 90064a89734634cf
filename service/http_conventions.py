"""The HTTP conventions every route shares: 405 + ``Allow``, CORS, gzip, API keys.

``install_http_conventions(app, settings)`` adds, from the outside in:

1. CORS (Starlette's ``CORSMiddleware``) for ``settings.cors_origins``, only when
   some are configured. Outermost, so a preflight is answered before the key
   check (a browser sends no ``Authorization`` on it) and a 401 carries the
   CORS headers the page needs to read it. A preflight allows the methods of
   the path it asks about (its 405's ``Allow``).
2. API keys (``APIKeyMiddleware``) for ``settings.api_keys``, only when some
   are configured: ``/v1/*`` needs ``Authorization: Bearer <key>``; the health
   probes, the page, ``/docs`` and ``/openapi.json`` stay open.
3. ``HEAD`` as ``GET`` (``service.head``).
4. gzip (``CompressionMiddleware``) inside ``HEAD``, so a ``HEAD`` answers the
   compressed ``GET``'s ``Content-Length`` and ``Content-Encoding``.

The 405 is not a middleware: ``PageFiles`` (the page, mounted at ``/``) is
what the router reaches when no route matched path *and* method, so only
those requests pay for the question "does an API route have this path?".
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import os
from typing import Iterable

from fastapi import APIRouter, FastAPI, Request
from starlette.datastructures import Headers, MutableHeaders
from starlette.exceptions import HTTPException
from starlette.responses import Response
from starlette.middleware.cors import CORSMiddleware
from starlette.middleware.gzip import GZipMiddleware
from starlette.routing import BaseRoute, Match, Mount, Router
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import problem_response
from .head import HeadAsGetMiddleware
from .settings import Settings

__all__ = [
    "install_http_conventions",
    "PageFiles",
    "APIKeyMiddleware",
    "ExposureWarningMiddleware",
    "CompressionMiddleware",
    "allowed_methods",
    "refuse_shadowed_methods",
    "network_exposure_warning",
    "PROTECTED_PREFIX",
    "CORS_EXPOSED_HEADERS",
]

log = logging.getLogger("cadence.api")

PROTECTED_PREFIX = "/v1/"
# What a page on another origin may read of an answer (beyond the CORS-safelisted ones).
CORS_EXPOSED_HEADERS = ["Location", "Retry-After", "ETag", "Preference-Applied", "Content-Disposition",
                        "Accept-Post", "Cadence-Warnings", "Cadence-Method", "Cadence-Path", "Cadence-Cadence",
                        "Cadence-Operation"]
CORS_ALLOWED_HEADERS = ["Authorization", "Content-Type", "Accept", "Prefer", "If-None-Match"]


# -- 405 Method Not Allowed ---------------------------------------------------------


_METHODS = ("GET", "POST", "PUT", "PATCH", "DELETE")


def allowed_methods(router: Router, scope: Scope) -> set[str]:
    """The methods some route (not mount) answers at ``scope``'s path.

    Starlette's router answers 405 only when a route matches the path and no
    other route matches at all; the page mounted at ``/`` matches everything,
    so without this every wrong method fell through to it. Each method is
    asked of the routes as they match a request (FastAPI may nest included
    routers, so their ``methods`` are not all in ``router.routes``). ``HEAD``
    goes with ``GET`` (``service.head`` answers it for every ``GET``).
    """
    routes = [route for route in router.routes if not isinstance(route, Mount)]
    methods = {method for method in _METHODS if _answers(routes, {**scope, "method": method})}
    if "GET" in methods:
        methods.add("HEAD")
    return methods


_REFUSES = "_cadence_refuses_method"


def refuse_shadowed_methods(router: APIRouter, path: str, methods: list[str]) -> None:
    """Answer ``methods`` at the literal ``path`` with 405 and its own ``Allow``.

    Add it before the parameter route that would take them (``DELETE
    /v1/jobs/{job_id}`` would take ``DELETE /v1/jobs/operations`` and say "no
    job with id 'operations'", where the 405 to a ``POST`` there says ``Allow:
    GET, HEAD``). :func:`allowed_methods` does not count what these routes take."""

    async def method_not_allowed(request: Request) -> None:
        raise HTTPException(405, headers={"Allow": _allow_header(allowed_methods(request.app.router,
                                                                                 request.scope))})

    setattr(method_not_allowed, _REFUSES, True)
    router.add_api_route(path, method_not_allowed, methods=methods, include_in_schema=False)


def _answers(routes: list[BaseRoute], scope: Scope) -> bool:
    """Whether the route the router would give ``scope`` to (the first that
    matches it fully) answers it, not one of :func:`refuse_shadowed_methods`'s."""
    route = _first_full_match(routes, scope)
    return route is not None and not getattr(getattr(route, "endpoint", None), _REFUSES, False)


def _first_full_match(routes: list[BaseRoute], scope: Scope) -> BaseRoute | None:
    for route in routes:
        if hasattr(route, "original_router") and hasattr(route, "_match"):
            # FastAPI's included router (0.16x includes lazily): its own match
            # applies the prefix given at include_router, which its routes' paths lack.
            try:
                kind, _, found, _ = route._match(scope)
            except (TypeError, ValueError):  # a private API: another FastAPI's shape
                found = _first_full_match(list(route.original_router.routes), scope)
                if found is not None:
                    return found
                continue
            if kind is Match.FULL and found is not None:
                return _first_full_match([found], scope) if hasattr(found, "original_router") else found
        elif route.matches(scope)[0] is Match.FULL:
            return route
    return None


def _allow_header(methods: Iterable[str]) -> str:
    order = ["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"]
    return ", ".join(sorted(methods, key=lambda m: (order.index(m) if m in order else len(order), m)))


class PageFiles(StaticFiles):
    """The web page's files, and the answer for every request no route took.

    A path an API route has, asked with another method, is 405 with that
    path's ``Allow``; another method than ``GET``/``HEAD`` on a file of the
    page is 405 ``Allow: GET, HEAD``; on anything else it is 404 (Starlette's
    ``StaticFiles`` would say 405 for any path).
    """

    def __init__(self, *, router: Router, directory: str | os.PathLike[str], html: bool = True) -> None:
        super().__init__(directory=directory, html=html)
        self._router = router

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            methods = allowed_methods(self._router, scope)
            if methods:
                raise HTTPException(405, headers={"Allow": _allow_header(methods)})
            if scope["method"] not in ("GET", "HEAD") and not self._is_page_path(scope):
                raise HTTPException(404)
        await super().__call__(scope, receive, send)

    def _is_page_path(self, scope: Scope) -> bool:
        path = self.get_path(scope)
        if path in ("", "."):
            return True
        _, stat = self.lookup_path(path)
        return stat is not None


# -- API keys -------------------------------------------------------------------------


class APIKeyMiddleware:
    """``/v1/*`` needs ``Authorization: Bearer <key>`` with one of ``keys``.

    401 problem+json otherwise, with ``WWW-Authenticate: Bearer`` (RFC 6750:
    ``error="invalid_token"`` when a key was sent but is not one of these).
    Keys are compared in constant time, every key every time.
    """

    def __init__(self, app: ASGIApp, *, keys: Iterable[str]) -> None:
        self.app = app
        self._keys = [k.encode() for k in keys if k]
        if not self._keys:
            raise ValueError("APIKeyMiddleware needs at least one key")

    def _accepts(self, token: bytes) -> bool:
        ok = False
        for key in self._keys:
            ok |= hmac.compare_digest(token, key)
        return ok

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path = scope.get("path", "")
        if scope["type"] != "http" or not (path.startswith(PROTECTED_PREFIX) or path == PROTECTED_PREFIX[:-1]):
            await self.app(scope, receive, send)
            return
        authorization = Headers(scope=scope).get("authorization", "")
        scheme, _, token = authorization.partition(" ")
        if scheme.lower() == "bearer" and self._accepts(token.strip().encode()):
            await self.app(scope, receive, send)
            return
        if authorization:
            detail = "the API key sent is not one this server accepts"
            challenge = 'Bearer realm="cadence", error="invalid_token"'
        else:
            detail = "this server needs an API key: send Authorization: Bearer <key> (CADENCE_API_KEYS)"
            challenge = 'Bearer realm="cadence"'
        response = problem_response(
            {"type": "urn:cadence:problem:unauthorized", "title": "Unauthorized", "status": 401, "detail": detail},
            headers={"WWW-Authenticate": challenge}, instance=path)
        await response(scope, receive, send)


def network_exposure_warning(host: str, settings: Settings) -> str | None:
    """The warning to print when ``host`` is reachable from other machines and no key is set.

    API keys are off unless configured. On a loopback address that is safe
    (only this machine can connect); on ``0.0.0.0``, ``::`` or a LAN address
    anyone who reaches the port can upload, compute and delete.
    """
    if settings.api_keys:
        return None
    name = host.strip("[]")
    if name == "localhost":
        return None
    try:
        if ipaddress.ip_address(name).is_loopback:
            return None
    except ValueError:
        pass  # a host name: assume it is reachable
    return (f"serving on {host} without API keys: anyone who can reach this port can use the API "
            "(set CADENCE_API_KEYS, or bind 127.0.0.1)")


class ExposureWarningMiddleware:
    """Without keys: warn once, at the first request that reached this server
    through a non-loopback address (``scope["server"]``, the local end of the
    connection). The start-up warning reads ``CADENCE_HOST``; this one also
    covers ``uvicorn --host 0.0.0.0`` run by hand, and says it happened."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self.warned = False

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if not self.warned and scope["type"] == "http":
            server = scope.get("server") or ("", None)
            try:
                exposed = not ipaddress.ip_address(str(server[0])).is_loopback
            except ValueError:
                exposed = False  # a name (TestClient's "testserver") or a Unix socket
            if exposed:
                self.warned = True
                client = (scope.get("client") or ("?",))[0]
                log.warning("cadence: a request from %s reached this server at %s without API keys set: "
                            "anyone who can reach it can use the API (set CADENCE_API_KEYS)", client, server[0])
        await self.app(scope, receive, send)


# -- compression -------------------------------------------------------------------------


def accepts_gzip(accept_encoding: str) -> bool:
    """Whether an ``Accept-Encoding`` value lists gzip (or x-gzip) with a
    q-value above 0 (RFC 9110 §12.5.3); a coding it does not name is not
    sent, as Starlette does (``*`` alone gets the identity)."""
    for item in accept_encoding.split(","):
        coding, _, params = item.strip().partition(";")
        if coding.strip().lower() not in ("gzip", "x-gzip"):
            continue
        q = 1.0
        for param in params.split(";"):
            key, _, value = param.strip().partition("=")
            if key.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        return q > 0
    return False


class CompressionMiddleware:
    """Starlette's ``GZipMiddleware``, with validators that stay honest.

    A gzipped answer is a different representation, so its strong ``ETag``
    becomes weak (``W/"..."``, as nginx does). ``If-None-Match`` compares
    weakly (RFC 9110 §13.1.2), so the ``W/`` of a tag sent back is dropped
    before the routes compare it with their strong tags: the 304 still
    happens for a client that cached the compressed answer.
    """

    def __init__(self, app: ASGIApp, *, minimum_size: int, compresslevel: int) -> None:
        self.app = app
        self._gzip = GZipMiddleware(app, minimum_size=minimum_size, compresslevel=compresslevel)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        if "gzip" in headers.get("accept-encoding", "").lower() and not accepts_gzip(headers["accept-encoding"]):
            # Starlette's test is the substring "gzip": "gzip;q=0" (RFC 9110
            # §12.5.3: not acceptable) would still be compressed. Answered as
            # an "identity" request is, headers and all.
            raw = [(k, v) for k, v in scope["headers"] if k != b"accept-encoding"]
            scope = {**scope, "headers": [*raw, (b"accept-encoding", b"identity")]}
        if "w/" in headers.get("if-none-match", "").lower():
            raw = [(k, v) for k, v in scope["headers"] if k != b"if-none-match"]
            tags = [t.strip() for t in headers["if-none-match"].split(",")]
            raw.append((b"if-none-match", ", ".join(t[2:] if t[:2] in ("W/", "w/") else t for t in tags).encode()))
            scope = {**scope, "headers": raw}

        async def send_with_weak_etag(message: Message) -> None:
            if message["type"] == "http.response.start":
                out = MutableHeaders(raw=message["headers"])
                etag = out.get("etag")
                if etag and not etag.startswith("W/") and "content-encoding" in out:
                    out["ETag"] = f"W/{etag}"
            await send(message)

        await self._gzip(scope, receive, send_with_weak_etag)


# -- CORS -----------------------------------------------------------------------------------


class ProblemCORSMiddleware(CORSMiddleware):
    """Starlette's CORS, with two changes to its preflight.

    - ``Access-Control-Allow-Methods`` names the methods the asked path allows
      (:func:`allowed_methods`, the set a 405's ``Allow`` gives there, within
      ``allow_methods``), not every method of the app; a path no route has is
      the page's (``GET, HEAD``).
    - A refused preflight is problem+json naming what was refused (the origin,
      the method or a header, against what is allowed), where Starlette answers
      a 400 ``text/plain`` "Disallowed CORS origin".
    """

    def __init__(self, app: ASGIApp, *, router: Router, **options: object) -> None:
        super().__init__(app, **options)  # type: ignore[arg-type]
        self._router = router

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] == "OPTIONS":
            headers = Headers(scope=scope)
            if "origin" in headers and "access-control-request-method" in headers:
                await self.path_preflight(scope, headers)(scope, receive, send)
                return
        await super().__call__(scope, receive, send)

    def path_methods(self, scope: Scope) -> list[str]:
        """The methods a preflight to ``scope``'s path may allow, in ``Allow``'s order."""
        methods = allowed_methods(self._router, scope) or {"GET", "HEAD"}
        return _allow_header(m for m in methods if m in self.allow_methods).split(", ")

    def path_preflight(self, scope: Scope, request_headers: Headers) -> Response:
        methods = self.path_methods(scope)
        answer = self.preflight_response(request_headers)  # Starlette's: origin, headers, private network
        answer.headers["Access-Control-Allow-Methods"] = ", ".join(methods)
        refused = self._refusals(request_headers, methods, scope["path"])
        if not refused and answer.status_code == 200:
            return answer
        if not refused:  # e.g. a private-network request
            refused.append(answer.body.decode("latin-1"))
        headers = {k: v for k, v in answer.headers.items() if k.lower() not in ("content-type", "content-length")}
        problem = {"type": "urn:cadence:problem:cors-refused", "title": "CORS preflight refused", "status": 400,
                   "detail": "CORS preflight refused: " + "; ".join(refused)}
        return problem_response(problem, headers=headers)

    def _refusals(self, request_headers: Headers, methods: list[str], path: str) -> list[str]:
        refused = []
        origin = request_headers["origin"]
        if not self.is_allowed_origin(origin=origin):
            refused.append(f"origin {origin!r} is not one of CADENCE_CORS_ORIGINS")
        method = request_headers["access-control-request-method"]
        if method not in methods:
            refused.append(f"method {method} is not one {path} allows ({', '.join(methods)})")
        asked = request_headers.get("access-control-request-headers")
        if asked is not None and not self.allow_all_headers:
            extra = [h.strip() for h in asked.lower().split(",") if h.strip() not in self.allow_headers]
            if extra:
                refused.append(f"header(s) {', '.join(extra)} not among {', '.join(sorted(self.allow_headers))}")
        return refused


# -- wiring ---------------------------------------------------------------------------------


def install_http_conventions(app: FastAPI, settings: Settings) -> None:
    """Add the middlewares above to ``app`` (after its inner ones: ``add_middleware`` wraps)."""
    if settings.gzip_level > 0:
        app.add_middleware(CompressionMiddleware, minimum_size=settings.gzip_min_bytes,
                           compresslevel=settings.gzip_level)
    app.add_middleware(HeadAsGetMiddleware)
    if settings.api_keys:
        app.add_middleware(APIKeyMiddleware, keys=settings.api_keys)
    else:
        app.add_middleware(ExposureWarningMiddleware)
    if settings.cors_origins:
        app.add_middleware(
            ProblemCORSMiddleware,
            router=app.router,  # a preflight allows the methods of the path it asks about
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "HEAD", "POST", "DELETE"],
            allow_headers=CORS_ALLOWED_HEADERS,
            expose_headers=CORS_EXPOSED_HEADERS,
            # A page on a named origin may call this server on loopback or a private
            # network (Chrome's Private Network Access preflight); `*` does not
            # open a private server to every public page.
            allow_private_network="*" not in settings.cors_origins,
            max_age=600,
        )
