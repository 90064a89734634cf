"""How every endpoint receives a motion: one mechanism, three forms.

1. ``application/json`` body ``{"motion": {...JSON form...}, <fields>}``
2. ``application/json`` body ``{"motion_id": "...", <fields>}`` (a stored motion)
3. ``multipart/form-data`` with a ``file`` part (BVH text, or the JSON form)
   and the other fields as form fields (``-F duration_s=3.7 -F loop=true``);
   a field whose value starts with ``[`` or ``{`` is read as JSON.

``read_motion_request`` returns the fields and, for forms 1 and 3, the parsed
``Motion``; forms 2 is resolved against the store by ``load_motion``. The
request body is read with the upload limit enforced while it streams
(``BodyLimitMiddleware``), and BVH/JSON parsing runs in the thread pool, so a
big upload never blocks the event loop.

It is two steps: ``receive_request`` reads the bytes on the event loop (I/O
only) and ``ReceivedRequest.parse`` decodes them (CPU). The operation
endpoints run ``parse`` in the same worker-thread hop as the operation, so a
request costs one hop (each hop is a wake-up of the loop and a GIL hand-off),
not one per stage.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import orjson
import anyio.to_thread
from starlette.datastructures import UploadFile
from python_multipart.multipart import parse_options_header
from starlette.formparsers import MultiPartException, MultiPartParser
from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from motioncore import Motion, motion_from_json, motion_to_json, parse_bvh
from motioncore.errors import MotionValidationError

from .errors import (LimitExceeded, NotFound, PayloadTooLarge, ProblemException, UnsupportedMediaType, malformed_json,
                     problem_response)
from .operations import Limits
from .settings import Settings
from .store.base import Store, StoredMotion

__all__ = [
    "BodyLimitMiddleware",
    "MotionRequest",
    "ReceivedRequest",
    "receive_request",
    "read_motion_request",
    "parse_motion_bytes",
    "load_motion",
    "check_motion_limits",
    "canonical_payload",
    "motion_id_of",
    "summarize",
    "stored_motion",
    "JSON_TYPES",
    "MULTIPART",
    "BVH_TYPES",
]

JSON_TYPES = ("application/json",)
MULTIPART = "multipart/form-data"
BVH_TYPES = ("application/x-bvh", "text/plain")


class BodyLimitMiddleware:
    """Answers 413 for a body over ``max_bytes``: at once when Content-Length says
    so, else as soon as the streamed body passes the limit."""

    def __init__(self, app: ASGIApp, *, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for key, value in scope.get("headers", ()):
            if key == b"content-length":
                try:
                    length = int(value)
                except ValueError:
                    length = -1
                if length > self.max_bytes:
                    response = problem_response(
                        PayloadTooLarge(self.max_bytes, received=length).to_problem(),
                        instance=scope.get("path"),
                    )
                    await response(scope, receive, send)
                    return
        received = 0
        limit = self.max_bytes

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    # Raised inside the endpoint's body read, so the error
                    # handlers turn it into a 413 problem.
                    raise PayloadTooLarge(limit)
            return message

        await self.app(scope, limited_receive, send)


@dataclass
class MotionRequest:
    """What an operation request carried: its fields, and the motion when it
    came inline or as a file (``motion``), or by reference (``motion_id``)."""

    fields: dict[str, Any] = field(default_factory=dict)
    motion: Motion | None = None
    motion_id: str | None = None
    filename: str | None = None
    # What the parser warned about (e.g. a BVH Frames: count the rows disagree with).
    warnings: list[str] = field(default_factory=list)

    @property
    def has_motion(self) -> bool:
        return self.motion is not None or self.motion_id is not None


async def _off_loop(request: Request, fn: Any, *args: Any) -> Any:
    """``fn(*args)`` in a worker thread, under the app's compute limiter (parsing
    a big upload is CPU work like any operation)."""
    limiter = getattr(request.app.state, "compute_limiter", None)
    return await anyio.to_thread.run_sync(fn, *args, limiter=limiter)


def _media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


def _is_json(media: str) -> bool:
    return media in JSON_TYPES or (media.startswith("application/") and media.endswith("+json"))


def parse_motion_bytes(raw: bytes, *, filename: str | None = None, content_type: str | None = None,
                       on_warning: Callable[[str], None] | None = None) -> Motion:
    """A motion from uploaded bytes: the JSON form, or BVH text (sniffed).
    BVH warnings go to ``on_warning`` when given (thread-safe), else to ``warnings``."""
    name = (filename or "").lower()
    ctype = (content_type or "").lower()
    head = raw[:64].lstrip(b"\xef\xbb\xbf \t\r\n")
    if name.endswith(".json") or "json" in ctype or head.startswith(b"{"):
        return motion_from_json(_loads(raw, what=f"file {filename or ''}".strip()))
    return parse_bvh(raw, on_warning=on_warning)  # (the BVH parser bounds OFFSETs, naming the line)


def _loads(raw: bytes, *, what: str = "request body") -> Any:
    try:
        return orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        error = exc
    # orjson refuses NaN and Infinity, which Python's json reads. Read them here
    # too (POST /v1/jobs reads its body here as well), so that the motion's own check
    # answers 422 naming the channel and frame, the same answer on every route;
    # anything else orjson refused (bad UTF-8, nesting past its limit) stays a 400.
    constants: list[str] = []

    def constant(name: str) -> float:
        constants.append(name)
        return float(name)

    try:
        value = json.loads(raw.decode("utf-8"), parse_constant=constant)
    except (UnicodeDecodeError, ValueError, RecursionError):
        constants.clear()
    if constants:
        return value
    raise malformed_json(raw, error, what=what) from None


def check_motion_limits(motion: Motion, settings: Settings) -> Motion:
    """The server's frame and channel limits (one definition: ``operations.Limits``)."""
    Limits.from_settings(settings).check_motion(motion)
    return motion


def _inline_motion(obj: Any, settings: Settings) -> Motion:
    try:
        motion = motion_from_json(obj)
    except MotionValidationError as exc:
        # Name the member as the client sent it: the motion sits under "motion".
        exc.field = f"motion.{exc.field}" if exc.field else "motion"
        raise
    return check_motion_limits(motion, settings)


def _form_value(value: str) -> Any:
    text = value.strip()
    if text[:1] in ("[", "{"):
        try:
            return orjson.loads(text)
        except orjson.JSONDecodeError:
            return value  # let the params model say what is wrong with it
    return value


@dataclass
class ReceivedRequest:
    """An operation request as received: its bytes and fields, read on the event
    loop (I/O only). :meth:`parse` does the CPU part (JSON decoding, the motion's
    validation, BVH parsing), so an endpoint can run it in the same worker-thread
    hop as the operation itself: one hop per request, not one per stage."""

    kind: str  # "json", "form" (multipart or urlencoded) or "bvh" (a bare BVH body, uploads only)
    content_type: str = ""
    bare_motion: bool = False
    body: bytes | None = None  # a JSON body, or a bare BVH body
    fields: dict[str, Any] = field(default_factory=dict)  # multipart form fields
    motion_obj: Any = None  # a form's "motion" field
    motion_id: str | None = None
    upload: tuple[bytes, str | None, str | None] | None = None  # (bytes, filename, content type)

    def parse(self, settings: Settings) -> MotionRequest:
        """The fields and the parsed motion (CPU work: call it off the event loop).

        Raises the same problems, in the same order, as the request's form
        dictates: malformed JSON (400), a non-object body (400), a bad
        ``motion_id`` (422), an invalid motion or file (422/413)."""
        if self.kind == "json":
            return self._parse_json(settings)
        if self.kind == "form":
            out = MotionRequest(fields=self.fields, motion_id=self.motion_id)
            if self.upload is not None:
                raw, filename, content_type = self.upload
                out.filename = filename
                out.motion = _parse_file(raw, filename, content_type, settings, on_warning=out.warnings.append)
                if self.motion_obj is not None:
                    raise ProblemException(422, "Invalid request", "give the motion once: a file or a 'motion' field",
                                           type="validation", field="motion")
            elif self.motion_obj is not None:
                out.motion = _inline_motion(self.motion_obj, settings)
            return out
        out = MotionRequest()
        out.motion = _parse_file(self.body or b"", None, self.content_type, settings, on_warning=out.warnings.append)
        return out

    def _parse_json(self, settings: Settings) -> MotionRequest:
        obj = _loads(self.body or b"")
        if not isinstance(obj, dict):
            raise ProblemException(400, "Malformed request", "the JSON body must be an object",
                                   type="malformed-request")
        if self.bare_motion and "data" in obj:
            obj = {"motion": obj}
        fields = dict(obj)
        motion_obj = fields.pop("motion", None)
        motion_id = fields.pop("motion_id", None)
        out = MotionRequest(fields=fields, motion_id=motion_id if motion_id is not None else None)
        if motion_id is not None and not isinstance(motion_id, str):
            raise ProblemException(422, "Invalid request", "motion_id must be a string",
                                   type="validation", field="motion_id")
        if motion_obj is not None:
            out.motion = _inline_motion(motion_obj, settings)
        return out


class _ClosedMultiPartParser(MultiPartParser):
    """Starlette's multipart parser, which also knows whether the body reached
    its close delimiter (``--boundary--``): python-multipart calls ``on_end``
    there only, and its ``finalize`` does not check (a body cut short parses as
    a form without its last part)."""

    closed = False

    def on_end(self) -> None:
        self.closed = True


def _invalid_multipart(why: str) -> ProblemException:
    return ProblemException(400, "Invalid multipart body", f"the multipart body could not be read: {why}",
                            type="invalid-multipart", field="file")


async def _read_form(request: Request, settings: Settings) -> Any:
    """The form, or a 400 problem naming why it could not be read (Starlette
    says only "Invalid multipart data."; the cause is python-multipart's, e.g.
    a part header, such as a 5000-character file name, over its size; or the
    body ends before its closing boundary, which python-multipart lets pass)."""
    limits = {"max_files": 1, "max_fields": 256, "max_part_size": settings.max_upload_bytes}
    if _media_type(request) != MULTIPART:
        return await request.form(**limits)  # urlencoded: Starlette's FormParser
    parser = _ClosedMultiPartParser(request.headers, request.stream(), **limits)
    try:
        form = await parser.parse()
    except MultiPartException as refused:
        cause = refused.__cause__
        why = str(cause) if cause is not None and str(cause) else refused.message
        if "header size" in why.lower():
            why += (" (a part's header, its file name included, may be about 4 KB: python-multipart's "
                    "limit; send a shorter file name)")
        raise _invalid_multipart(why) from None
    if not parser.closed:
        await form.close()
        boundary = parse_options_header(request.headers["content-type"])[1].get(b"boundary", b"")
        raise _invalid_multipart(
            f"it ends before its closing boundary ('--{boundary.decode('latin-1')[:70]}--'): the body was cut short, "
            f"or a part was not ended")
    return form


def _file_not_uploaded(text: str) -> ProblemException:
    """The 422 for a ``file`` form field that came as text, not as a file part
    (pydantic would say "Extra inputs are not permitted" of it)."""
    shown = repr(text[:40]) + ("..." if len(text) > 40 else "")
    return ProblemException(422, "Invalid request",
                            f"'file' must be a file upload, not a text field (it held {shown}): with curl, "
                            "-F file=@walk.bvh (the @ sends the file's content; -F file=walk.bvh sends the name)",
                            type="validation", field="file")


async def receive_request(request: Request, settings: Settings, *, bare_motion: bool = False) -> ReceivedRequest:
    """Read an operation request's body (I/O on the event loop; the upload limit
    applies while it streams). Nothing is decoded yet: see
    :meth:`ReceivedRequest.parse`. Unsupported media types are refused here."""
    media = _media_type(request)
    if _is_json(media):
        return ReceivedRequest("json", media, bare_motion=bare_motion, body=await request.body())
    if media == MULTIPART or media == "application/x-www-form-urlencoded":
        form = await _read_form(request, settings)
        try:
            fields: dict[str, Any] = {}
            upload: UploadFile | None = None
            for key, value in form.multi_items():
                if isinstance(value, UploadFile) or not isinstance(value, str):
                    if key != "file":
                        raise ProblemException(422, "Invalid request",
                                               f"the file part must be named 'file', not {key!r}",
                                               type="validation", field=key)
                    upload = value  # type: ignore[assignment]
                elif key == "file":  # `-F file=walk.bvh` (no @) sends the name as text
                    raise _file_not_uploaded(value)
                elif value.strip() != "":
                    fields[key] = _form_value(value)
            motion_id = fields.pop("motion_id", None)
            motion_obj = fields.pop("motion", None)
            if motion_id is not None and not isinstance(motion_id, str):
                raise ProblemException(422, "Invalid request", "motion_id must be a string",
                                       type="validation", field="motion_id")
            out = ReceivedRequest("form", media, bare_motion=bare_motion, fields=fields, motion_obj=motion_obj,
                                  motion_id=motion_id)
            if upload is not None:
                out.upload = (await upload.read(), upload.filename, upload.content_type)
            return out
        finally:
            await form.close()
    if media in BVH_TYPES and bare_motion:
        return ReceivedRequest("bvh", media, bare_motion=True, body=await request.body())
    supported = [*JSON_TYPES, MULTIPART] + ([BVH_TYPES[0]] if bare_motion else [])
    raise UnsupportedMediaType(media, supported)


async def read_motion_request(request: Request, settings: Settings, *, bare_motion: bool = False) -> MotionRequest:
    """Read an operation request (or, with ``bare_motion``, an upload whose JSON
    body is the motion itself, as ``POST /v1/motions`` takes it): the body on the
    event loop, then all its decoding in one worker-thread hop."""
    received = await receive_request(request, settings, bare_motion=bare_motion)
    return await _off_loop(request, received.parse, settings)


def _parse_file(raw: bytes, filename: str | None, content_type: str | None, settings: Settings,
                *, on_warning: Callable[[str], None]) -> Motion:
    if not raw.strip():
        raise ProblemException(422, "Empty upload", "the uploaded file is empty", type="empty-upload", field="file")
    return check_motion_limits(
        parse_motion_bytes(raw, filename=filename, content_type=content_type, on_warning=on_warning), settings)


# -- the content-addressed store -------------------------------------------------


def canonical_payload(motion: Motion) -> bytes:
    """The stored form: motioncore's JSON form, keys sorted, so equal motions
    give equal bytes (and so equal ids)."""
    return orjson.dumps(motion_to_json(motion), option=orjson.OPT_SORT_KEYS | orjson.OPT_SERIALIZE_NUMPY)


def motion_id_of(payload: bytes) -> str:
    """``m`` + the first 32 hex digits of SHA-256 of the canonical payload."""
    return "m" + hashlib.sha256(payload).hexdigest()[:32]


def summarize(motion: Motion, motion_id: str) -> dict[str, Any]:
    skeleton = None
    if motion.skeleton is not None:
        sk = motion.skeleton
        skeleton = {
            "n_joints": sk.n_joints,
            "n_end_sites": sk.n_end_sites,
            "roots": [sk.joints[i].name for i in sk.roots],
            "joints": [j.name for j in sk.joints],
        }
    return {
        "id": motion_id,
        "n_channels": motion.n_channels,
        "n_frames": motion.n_frames,
        "fps": motion.fps,
        "frame_time": motion.frame_time,
        "duration_s": motion.duration_s,
        "channels": list(motion.channels),
        "skeleton": skeleton,
    }


def stored_motion(motion: Motion, *, name: str | None = None) -> StoredMotion:
    """The record to store: content-addressed id, canonical payload, summary.

    ``name`` (the uploaded file's name, or the caller's ``name``) goes in the
    summary only: the id hashes the motion, so the same motion under another
    name is the same stored motion, and keeps the name it was first stored with.
    """
    payload = canonical_payload(motion)
    motion_id = motion_id_of(payload)
    return StoredMotion(motion_id=motion_id, payload=payload,
                        summary={**summarize(motion, motion_id), "name": name},
                        created_at=time.time())


#: Longest motion name kept (a file name; longer ones are refused, not cut).
MAX_NAME_LENGTH = 255


def motion_name(explicit: str | None, filename: str | None) -> str | None:
    """The name to store: ``explicit`` (the ``name`` query parameter) or the
    upload's file name without its folders; None for neither.

    Raises a 422 problem for a name that is empty, too long, or holds control
    characters (it is shown in lists and used in download file names).
    """
    if explicit is not None:
        name, field = explicit.strip(), "name"
    elif filename:
        name, field = filename.replace("\\", "/").rsplit("/", 1)[-1].strip(), "file"
    else:
        return None
    if not name or len(name) > MAX_NAME_LENGTH or any(ord(ch) < 32 or ord(ch) == 127 for ch in name):
        raise ProblemException(
            422, "Invalid request",
            f"a motion name must be 1 to {MAX_NAME_LENGTH} characters without control characters, "
            f"got {name[:40]!r}{'…' if len(name) > 40 else ''} ({len(name)} characters)",
            type="validation", field=field)
    return name


def load_motion(store: Store, motion_id: str) -> Motion:
    """The stored motion ``motion_id``, or a 404 problem."""
    stored = store.get_motion(motion_id)
    if stored is None:
        raise NotFound(f"no stored motion with id {motion_id!r}", motion_id=motion_id)
    return motion_from_json(orjson.loads(stored.payload))
