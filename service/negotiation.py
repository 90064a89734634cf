"""Content negotiation: JSON (orjson) by default, BVH text for ``Accept: application/x-bvh``.

``choose(request, offers)`` picks the media type the client ranks highest
(RFC 9110 q-values, wildcards), JSON winning ties; nothing acceptable → 406.
Responses are encoded with orjson: motions are big float arrays, and the
stdlib encoder would be the bottleneck of every retime.
"""

from __future__ import annotations

import json
from typing import Any, Iterable
from urllib.parse import quote

import orjson
from starlette.requests import Request
from starlette.responses import Response

from motioncore import Motion, format_bvh
from motioncore.errors import MotionValidationError

from .errors import NotAcceptable

__all__ = ["JSON", "BVH", "OrjsonResponse", "json_response", "choose", "motion_response", "encode_json",
           "content_disposition", "WARNINGS_HEADER", "warnings_header", "REPORT_HEADERS", "report_headers",
           "header_words", "vary_on_accept"]

JSON = "application/json"
BVH = "application/x-bvh"
_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS

# A BVH answer's parser warnings (a JSON answer has them as its `warnings`).
WARNINGS_HEADER = "Cadence-Warnings"
#: A job result's operation (``GET /v1/jobs/{id}/result``): what the job ran, so a
#: client knows the result's shape (service.client types it by this name).
OPERATION_HEADER = "Cadence-Operation"


def warnings_header(warnings: list[str]) -> str:
    """The parser's warnings as a JSON array of strings, ASCII (``\\uXXXX`` escapes):
    one header value that neither a comma nor a non-Latin-1 letter can split or break."""
    return json.dumps([w[:2000] for w in warnings[:20]], ensure_ascii=True)


# A BVH answer of a retime: what its JSON ``report`` says of the path that ran
# and of the steps' cadence, where a BVH has no room (no X- prefix: RFC 6648).
REPORT_HEADERS = {"Cadence-Method": "method", "Cadence-Path": "path", "Cadence-Cadence": "cadence"}


def header_words(text: str) -> str:
    """``text`` as a header value: as it is when it is printable ASCII (the
    report's words are), else the RFC 8187 ext-value ``UTF-8''<percent-encoded>``,
    so a "×" or a "…" can neither break the latin-1 header nor be misread."""
    text = " ".join(text.split())[:2000]
    if text.isascii() and text.isprintable():
        return text
    return "UTF-8''" + quote(text, safe="")


def report_headers(fields: dict[str, Any]) -> dict[str, str]:
    """:data:`REPORT_HEADERS` from an operation's ``fields`` (its ``report``'s
    ``method``, ``path``, ``cadence``): empty for an operation whose report has none."""
    report = fields.get("report") if isinstance(fields, dict) else None
    if not isinstance(report, dict):
        return {}
    return {name: header_words(str(report[key])) for name, key in REPORT_HEADERS.items()
            if isinstance(report.get(key), str) and report[key]}


def vary_on_accept(headers: dict[str, str] | None = None) -> dict[str, str]:
    """``headers`` plus ``Vary: Accept``, for an answer whose form ``choose`` picked:
    a cache must then key it on ``Accept`` (the gzip middleware adds
    ``Accept-Encoding`` after it)."""
    out = dict(headers or {})
    vary = [v.strip() for v in out.get("Vary", "").split(",") if v.strip()]
    if "accept" not in (v.lower() for v in vary):
        vary.append("Accept")
    out["Vary"] = ", ".join(vary)
    return out


def encode_json(content: Any) -> bytes:
    return orjson.dumps(content, option=_ORJSON_OPTIONS)


class OrjsonResponse(Response):
    media_type = JSON

    def render(self, content: Any) -> bytes:
        return encode_json(content)


def json_response(content: Any, *, status_code: int = 200, headers: dict[str, str] | None = None) -> Response:
    return OrjsonResponse(content, status_code=status_code, headers=headers)


def _parse_accept(header: str) -> list[tuple[str, float, int]]:
    """(media range, q, position) for each entry of an Accept header."""
    ranges = []
    for position, part in enumerate(header.split(",")):
        fields = [f.strip() for f in part.split(";")]
        media = fields[0].lower()
        if not media:
            continue
        q = 1.0
        for param in fields[1:]:
            key, _, value = param.partition("=")
            if key.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0  # an unreadable weight is treated as "not acceptable"
        ranges.append((media, q, position))
    return ranges


def _quality(media_type: str, ranges: list[tuple[str, float, int]]) -> float:
    """q of the most specific range that matches ``media_type`` (0 when none)."""
    main = media_type.split("/")[0]
    best: tuple[int, float] | None = None
    for media, q, _ in ranges:
        if media == media_type:
            specificity = 3
        elif media == f"{main}/*":
            specificity = 2
        elif media == "*/*":
            specificity = 1
        else:
            continue
        if best is None or specificity > best[0]:
            best = (specificity, q)
    return 0.0 if best is None else best[1]


def choose(request: Request, offers: Iterable[str]) -> str:
    """The offered media type the client prefers; the first offer on ties."""
    offers = list(offers)
    header = request.headers.get("accept", "").strip()
    if not header:
        return offers[0]
    ranges = _parse_accept(header)
    scored = [(_quality(o, ranges), -i, o) for i, o in enumerate(offers)]
    q, _, best = max(scored)
    if q <= 0:
        hint = ""
        if BVH not in offers and _quality(BVH, ranges) > 0:
            hint = " (this result is not a motion, so it has no BVH form)"
        raise NotAcceptable(f"cannot answer with any of Accept: {header!r}; available: {', '.join(offers)}{hint}",
                            available=offers)
    return best


def bvh_text(motion: Motion) -> str:
    """``format_bvh(motion)``, or 406 when the motion cannot be BVH (no skeleton and
    channel names that do not say which joint they belong to)."""
    try:
        return format_bvh(motion)
    except MotionValidationError as exc:
        raise NotAcceptable(
            f"this motion cannot be written as BVH: {exc}. Upload it from BVH (or give a \"skeleton\" "
            "in its JSON form), or ask for application/json",
            available=[JSON],
        ) from None


#: Longest download name kept (characters); a longer one is cut, keeping its extension.
_MAX_FILENAME = 200
_SAFE_FILENAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 ._-+,()[]")


def content_disposition(filename: str | None, *, fallback: str = "motion.bvh") -> str:
    """``Content-Disposition: attachment`` for a download named ``filename``.

    The one place a client-given name reaches a header (``POST /v1/retime``'s
    BVH answer, ``GET /v1/motions/{id}`` as BVH). RFC 6266: an ASCII
    ``filename`` (folders dropped; quotes, backslashes, control and non-ASCII
    characters and any of ``;=*%'`` made ``_``) and, when that lost anything, the exact name as
    RFC 5987 ``filename*=UTF-8''…``, percent-encoded, so nothing the client
    chose can close the quoted string, add a parameter, or make the header
    unencodable (``日本.bvh``, ``😀.bvh``, ``\x01`` answered 500 or nothing).
    """
    name = (filename or "").replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(ch for ch in name if ord(ch) >= 32 and ord(ch) != 127).strip()
    if not name or name in (".", ".."):
        name = fallback
    if len(name) > _MAX_FILENAME:
        stem, dot, ext = name.rpartition(".")
        keep = ("." + ext) if dot and len(ext) <= 16 else ""
        name = name[: _MAX_FILENAME - len(keep)] + keep
    # The fallback keeps a conservative set: not even a quoted ';' or '=' that a
    # naive parser could read as another parameter.
    ascii_name = "".join(ch if ch in _SAFE_FILENAME_CHARS else "_" for ch in name)
    header = f'attachment; filename="{ascii_name}"'
    if ascii_name != name:
        header += f"; filename*=UTF-8''{quote(name, safe='')}"
    return header


def motion_response(motion: Motion, media_type: str, *, json_body: Any = None, status_code: int = 200,
                    headers: dict[str, str] | None = None, filename: str = "motion.bvh") -> Response:
    """BVH text of ``motion`` when ``media_type`` is BVH, else ``json_body`` as JSON,
    either saying ``Vary: Accept`` (``media_type`` is what ``choose`` picked).
    ``filename`` may be anything a client sent (see :func:`content_disposition`)."""
    if media_type == BVH:
        out_headers = vary_on_accept({"Content-Disposition": content_disposition(filename), **(headers or {})})
        return Response(bvh_text(motion).encode(), status_code=status_code, media_type=BVH, headers=out_headers)
    return json_response(json_body, status_code=status_code, headers=vary_on_accept(headers))
