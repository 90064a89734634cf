"""Every error the API answers, as RFC 9457 ``application/problem+json``, in one place.

``install_error_handlers(app)`` maps:

=====================================  ======  =====================================
exception                              status  extra members
=====================================  ======  =====================================
ProblemException (and subclasses)      any     whatever it carries
starlette/FastAPI HTTPException        its     —
RequestValidationError, pydantic       422     ``errors`` [{loc, msg, type}]
motioncore BVHParseError               422     ``line``, ``column``, ``expected``
motioncore MotionValidationError       422     ``field``
motioncore ParameterError              422     ``parameter``
other motioncore MotionError           422     —
service.jobs.base.QueueFullError       429     a ProblemException; ``Retry-After``
anything else                          500     (logged with its traceback)
=====================================  ======  =====================================

Bad input must never reach the last row; a 500 here is a bug. The same mapping
is offered to the job runner as ``problem_from_exception(exc) -> dict`` so a
failed job's ``error`` reads exactly like the synchronous answer would have.
Problem ``type`` URIs are ``urn:cadence:problem:<slug>`` (or ``about:blank``
for plain HTTP errors, whose ``title`` is then the status phrase).
"""

from __future__ import annotations

import logging
from http import HTTPStatus
from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response

from motioncore.errors import BVHParseError, MotionError, MotionValidationError, ParameterError

__all__ = [
    "PROBLEM_MEDIA_TYPE",
    "ProblemException",
    "NotFound",
    "PayloadTooLarge",
    "UnsupportedMediaType",
    "NotAcceptable",
    "LimitExceeded",
    "malformed_json",
    "text_place",
    "problem_from_exception",
    "problem_response",
    "install_error_handlers",
    "PROBLEM_RESPONSES",
    "bounded",
]

log = logging.getLogger("cadence.api")

PROBLEM_MEDIA_TYPE = "application/problem+json"


def _type_uri(slug: str) -> str:
    return f"urn:cadence:problem:{slug}"


class ProblemException(Exception):
    """An HTTP problem raised anywhere in the service: ``status``, ``title``,
    ``detail``, an optional ``type`` slug, response ``headers`` and extension
    members (``**extra``, e.g. ``field="duration_s"``)."""

    def __init__(
        self,
        status: int,
        title: str,
        detail: str = "",
        *,
        type: str | None = None,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        self.status = int(status)
        self.title = title
        self.detail = detail
        self.type = _type_uri(type) if type and ":" not in type else (type or "about:blank")
        self.headers = headers or {}
        self.extra = extra
        super().__init__(f"{status} {title}: {detail}")

    def to_problem(self) -> dict[str, Any]:
        body: dict[str, Any] = {"type": self.type, "title": self.title, "status": self.status}
        if self.detail:
            body["detail"] = self.detail
        body.update({k: v for k, v in self.extra.items() if v is not None})
        return body


class NotFound(ProblemException):
    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(404, "Not Found", detail, type="not-found", **extra)


class PayloadTooLarge(ProblemException):
    def __init__(self, limit_bytes: int, *, received: int | None = None) -> None:
        what = f"{received} bytes" if received is not None else "the request body"
        super().__init__(
            413,
            "Content Too Large",
            f"{what} exceeds the upload limit of {limit_bytes} bytes (CADENCE_MAX_UPLOAD_BYTES)",
            type="payload-too-large",
            limit=limit_bytes,
        )


class UnsupportedMediaType(ProblemException):
    def __init__(self, content_type: str, supported: list[str]) -> None:
        super().__init__(
            415,
            "Unsupported Media Type",
            f"Content-Type {content_type or '(none)'!s} is not accepted here; send one of {', '.join(supported)}",
            type="unsupported-media-type",
            headers={"Accept-Post": ", ".join(supported)},
            supported=supported,
        )


class NotAcceptable(ProblemException):
    def __init__(self, detail: str, available: list[str]) -> None:
        super().__init__(406, "Not Acceptable", detail, type="not-acceptable", available=available)


class LimitExceeded(ProblemException):
    """A configured limit (frames, channels, factor, stored motions): 422 by default."""

    def __init__(self, detail: str, *, limit_name: str, limit: Any, status: int = 422, **extra: Any) -> None:
        super().__init__(status, "Limit exceeded", detail, type="limit-exceeded",
                         limit_name=limit_name, limit=limit, **extra)


def text_place(raw: bytes, offset: int) -> tuple[int, int]:
    """The 1-based (line, column) of byte ``offset`` of ``raw``: lines end at
    ``\\n``, and the column counts the characters before it on its line (the
    bytes before ``offset`` are valid UTF-8; any undecodable one counts as one)."""
    line_start = raw.rfind(b"\n", 0, offset) + 1
    before = raw[line_start:offset].decode("utf-8", errors="replace")
    return raw.count(b"\n", 0, offset) + 1, len(before) + 1


def malformed_json(raw: bytes, error: Any, *, what: str = "request body") -> ProblemException:
    """The 400 for JSON bytes that do not parse, naming the place as a BVH parse
    error does (``line``, ``column``, 1-based): the first byte that is not UTF-8
    (RFC 8259 §8.1: JSON text is UTF-8), else where the parser (``error``, a
    ``json.JSONDecodeError``) stopped."""
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError as bad:
        line, column = text_place(raw, bad.start)
        return ProblemException(
            400, "Malformed JSON",
            f"the {what} is not valid JSON: line {line}, column {column}: byte 0x{raw[bad.start]:02X} "
            f"(byte offset {bad.start}) is not UTF-8 (JSON text must be UTF-8)",
            type="malformed-json", line=line, column=column, byte_offset=bad.start)
    if error is None or getattr(error, "lineno", None) is None:
        return ProblemException(400, "Malformed JSON", f"the {what} is not valid JSON: {error}",
                                type="malformed-json")
    return ProblemException(
        400, "Malformed JSON", f"the {what} is not valid JSON: line {error.lineno}, column {error.colno}: "
        f"{error.msg}", type="malformed-json", line=error.lineno, column=error.colno)


# What a problem echoes of the request is cut to these sizes: a 5 MB unknown
# JSON key came back as a 10 MB 422 (in ``detail`` and ``errors[].loc``).
MAX_ECHO_CHARS = 1000  # any string member (detail, msg, ...)
MAX_LOC_CHARS = 100  # one element of errors[].loc (a key the client chose)
MAX_ITEMS = 50  # errors[] entries, and the items of any list member


def _cut(text: str, limit: int) -> str:
    if len(text) <= limit:
        return text
    return f"{text[: limit - 30]}… ({len(text)} characters)"


def bounded(value: Any, *, limit: int = MAX_ECHO_CHARS, depth: int = 0) -> Any:
    """``value`` (a problem, or a member of one) with every string cut to
    ``limit`` characters and every list to ``MAX_ITEMS`` items."""
    if isinstance(value, str):
        return _cut(value, limit)
    if depth > 8:
        return "…"
    if isinstance(value, dict):
        return {_cut(str(k), MAX_LOC_CHARS): bounded(v, limit=limit, depth=depth + 1) for k, v in
                list(value.items())[:MAX_ITEMS]}
    if isinstance(value, (list, tuple)):
        return [bounded(v, limit=limit, depth=depth + 1) for v in list(value)[:MAX_ITEMS]]
    return value


def _validation_items(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    # Only loc/msg/type: "input" may echo megabytes of motion data back, and
    # "ctx" may hold exception objects that are not JSON. A loc element is a
    # key the client chose: cut short.
    return [{"loc": [_cut(str(p), MAX_LOC_CHARS) for p in list(e.get("loc", ()))[:MAX_ITEMS]],
             "msg": _cut(str(e.get("msg", "")).removeprefix("Value error, "), MAX_ECHO_CHARS),
             "type": str(e.get("type", ""))} for e in errors[:MAX_ITEMS]]


def _validation_problem(errors: list[dict[str, Any]]) -> dict[str, Any]:
    items = _validation_items(errors)
    first = items[0] if items else {"loc": [], "msg": "invalid request"}
    where = ".".join(p for p in first["loc"] if p not in ("body",))
    detail = f"{where}: {first['msg']}" if where else first["msg"]
    if len(errors) > 1:
        detail += f" (and {len(errors) - 1} more)"
    return {"type": _type_uri("validation"), "title": "Invalid request", "status": 422,
            "detail": detail, "errors": items}


def problem_from_exception(exc: BaseException) -> dict[str, Any]:
    """The problem dict (``status`` included) for any exception, every string
    in it cut to a sane length (see :func:`bounded`)."""
    return bounded(_problem_of(exc))


def _problem_of(exc: BaseException) -> dict[str, Any]:
    if isinstance(exc, ProblemException):
        return exc.to_problem()
    if isinstance(exc, RequestValidationError):
        return _validation_problem(list(exc.errors()))
    if isinstance(exc, ValidationError):
        return _validation_problem(exc.errors(include_url=False, include_context=False, include_input=False))
    if isinstance(exc, BVHParseError):
        body = {"type": _type_uri("bvh-parse-error"), "title": "BVH parse error", "status": 422,
                "detail": str(exc), "line": exc.line, "column": exc.column}
        if exc.expected:
            body["expected"] = exc.expected
        return body
    if isinstance(exc, MotionValidationError):
        return {"type": _type_uri("invalid-motion"), "title": "Invalid motion", "status": 422,
                "detail": str(exc), "field": exc.field}
    if isinstance(exc, ParameterError):
        return {"type": _type_uri("invalid-parameter"), "title": "Invalid parameter", "status": 422,
                "detail": str(exc), "parameter": exc.parameter}
    if isinstance(exc, MotionError):
        return {"type": _type_uri("invalid-input"), "title": "Invalid input", "status": 422, "detail": str(exc)}
    if isinstance(exc, StarletteHTTPException):
        phrase = _phrase(exc.status_code)
        detail = exc.detail if isinstance(exc.detail, str) else orjson.dumps(exc.detail, default=str).decode()
        body = {"type": "about:blank", "title": phrase, "status": exc.status_code}
        if detail and detail != phrase:
            body["detail"] = detail
        return body
    return {"type": "about:blank", "title": "Internal Server Error", "status": 500,
            "detail": f"unexpected {type(exc).__name__}; the server log has the details"}


def _phrase(status: int) -> str:
    try:
        return HTTPStatus(status).phrase
    except ValueError:
        return "Error"


def problem_response(problem: dict[str, Any], *, headers: dict[str, str] | None = None,
                     instance: str | None = None) -> Response:
    if instance and "instance" not in problem:
        problem = {**problem, "instance": instance}
    problem = bounded(problem)
    return Response(
        orjson.dumps(problem, default=str),
        status_code=int(problem.get("status", 500)),
        media_type=PROBLEM_MEDIA_TYPE,
        headers=headers,
    )


def _headers_for(exc: BaseException, problem: dict[str, Any]) -> dict[str, str] | None:
    headers: dict[str, str] = {}
    if isinstance(exc, ProblemException):
        headers.update(exc.headers)
    elif isinstance(exc, StarletteHTTPException) and exc.headers:
        headers.update(exc.headers)
    if problem.get("status") == 429:
        headers.setdefault("Retry-After", str(int(problem.get("retry_after_s") or 5)))
    return headers or None


async def _handle(request: Request, exc: Exception) -> Response:
    problem = problem_from_exception(exc)
    if problem["status"] >= 500:
        log.error("unhandled %s on %s %s", type(exc).__name__, request.method, request.url.path,
                  exc_info=(type(exc), exc, exc.__traceback__))
    return problem_response(problem, headers=_headers_for(exc, problem), instance=request.url.path)


# The error statuses every operation documents (the bodies are problem+json).
_PROBLEM_SCHEMA = {
    "type": "object",
    "properties": {
        "type": {"type": "string"},
        "title": {"type": "string"},
        "status": {"type": "integer"},
        "detail": {"type": "string"},
        "instance": {"type": "string"},
    },
    "required": ["type", "title", "status"],
}
PROBLEM_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"description": _phrase(status), "content": {PROBLEM_MEDIA_TYPE: {"schema": _PROBLEM_SCHEMA}}}
    for status in (400, 404, 406, 413, 415, 422)
}


def install_error_handlers(app: FastAPI) -> None:
    """Register the mapping above on ``app``."""
    for exc_class in (ProblemException, StarletteHTTPException, RequestValidationError, ValidationError,
                      MotionError, Exception):
        app.add_exception_handler(exc_class, _handle)
