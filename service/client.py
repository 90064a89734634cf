"""A typed httpx client for the Cadence API, sync and async.

::

    from service.client import CadenceClient

    with CadenceClient("http://127.0.0.1:8000") as cadence:
        stored = cadence.upload_motion("walk.bvh")                 # POST /v1/motions
        bvh = cadence.retime(motion_id=stored["id"], duration_s=3.7, loop=True, accept="bvh")
        job = cadence.submit_job("batch", {"operation": "retime", "motion_ids": [stored["id"]],
                                           "params": {"factor": 2.0}})
        done = cadence.wait_for_job(job["id"], timeout=60)         # GET /v1/jobs/{id}, Prefer: wait
        result = cadence.get_job_result(done["id"])

``AsyncCadenceClient`` has the same methods, to be awaited. One method per
endpoint. **Every answer is the server's JSON, typed**: a ``TypedDict`` with
the API's own keys (``MotionSummary``, ``Job``, ``Page[Job]``, ``RetimeResult``,
...), or ``str`` for BVH text; nothing is converted, so what the API docs show
is what you index. ``mypy`` checks the keys.

Operation methods take the motion in one of three ways: ``motion=`` (the JSON
form as a dict, or a ``motioncore.Motion``), ``motion_id=`` (a stored motion),
or ``bvh=`` (a path, ``bytes`` or ``str`` of BVH text, sent as a multipart
upload). ``accept="bvh"`` asks for a motion result as BVH text;
``respond_async=True`` sends ``Prefer: respond-async`` and returns a ``Job``.

**Retries.** A 429 (queue full) or 503 (starting, stopping) is retried up to
``retries`` times (3 by default; ``retries=0`` turns it off), waiting the
answer's ``Retry-After`` when it has one, else ``backoff_s`` doubled each
time; an answer that asks for more than ``max_retry_wait_s`` is not waited for
(it raises at once, with ``retry_after_s``). Both refusals come before the
server does any work, so a retried POST is not done twice.

Exceptions::

    Exception
    └── CadenceError
        ├── CadenceAPIError         the server answered an error status (has .problem)
        ├── CadenceConnectionError  no answer at all: the URL is wrong or the server down
        └── JobTimeoutError         wait_for_job ran out of time (has .job, the last state)
"""

from __future__ import annotations

import asyncio
import importlib
import os
import time
from dataclasses import dataclass, field
from email.utils import parsedate_to_datetime
from pathlib import Path
from typing import (Any, Callable, Generic, Literal, NotRequired, Protocol, Sequence, TypeAlias, TypedDict, TypeVar,
                    cast, overload)

import httpx
import orjson

from .version import __version__

__all__ = [
    "__version__",
    "CadenceClient",
    "AsyncCadenceClient",
    "CadenceError",
    "CadenceAPIError",
    "CadenceConnectionError",
    "JobTimeoutError",
    "RetryPolicy",
    "Accept",
    "JobStatus",
    "RetimeMethod",
    "OperationName",
    "TERMINAL_STATUSES",
    "Health",
    "Ready",
    "MotionJSON",
    "MotionSummary",
    "MotionRelease",
    "MotionAnalysis",
    "Page",
    "Job",
    "CyclesResult",
    "LctResult",
    "HarmonicsResult",
    "HarmonicGroup",
    "MotionResult",
    "RetimeResult",
    "FrameRate",
    "BatchItem",
    "BatchResult",
    "JobResult",
    "is_done",
]

BVH_MEDIA_TYPE = "application/x-bvh"
Accept = Literal["json", "bvh"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]
TERMINAL_STATUSES: frozenset[JobStatus] = frozenset({"succeeded", "failed", "cancelled", "interrupted"})
RetimeMethod = Literal["auto", "lct", "lct-coefficients", "harmonic", "resample", "reparam"]
#: What a job runs (``GET /v1/jobs/operations``): it says the shape of its result.
OperationName = Literal["cycles", "lct", "lct_inverse", "harmonics", "retime", "filter", "batch"]
BVHArg: TypeAlias = "str | bytes | os.PathLike[str]"  # a path, or BVH text/bytes


class MotionObject(Protocol):
    """What the client reads of a ``motioncore.Motion`` it is given (typed by
    shape, so a user's mypy checks this module without reading the core,
    which ships no ``py.typed``)."""

    @property
    def channels(self) -> Sequence[str]: ...
    @property
    def frame_time(self) -> float: ...


MotionArg: TypeAlias = "MotionJSON | dict[str, Any] | MotionObject"  # the JSON form, or a motioncore.Motion

T = TypeVar("T")


# -- the answers, as the API sends them ---------------------------------------------


class Health(TypedDict):
    status: Literal["ok"]


class Ready(TypedDict):
    status: Literal["ready"]
    store: str
    queue: str | None


class MotionJSON(TypedDict):
    """A motion's JSON form: ``data[i][t]`` is channel ``channels[i]`` at frame ``t``."""

    fps: float
    channels: list[str]
    data: list[list[float]]
    frame_time: NotRequired[float | None]
    skeleton: NotRequired[dict[str, Any] | None]


class MotionAnalysis(TypedDict):
    """What ``upload_motion(..., analyse=True)`` built: the motion's retime plan,
    ``kept`` for later retimes of any length (else ``reason`` says why)."""

    method: str
    kept: bool
    plan_bytes: int | None
    reason: NotRequired[str | None]


class MotionSummary(TypedDict):
    """A stored motion (``POST /v1/motions``, ``GET /v1/motions`` items)."""

    id: str
    n_channels: int
    n_frames: int
    fps: float
    frame_time: float
    duration_s: float
    channels: list[str]
    skeleton: dict[str, Any] | None
    name: str | None
    warnings: list[str]
    holder: NotRequired[str]  # an upload's answer only: whom it holds the motion for
    analysis: NotRequired[MotionAnalysis]  # an upload with analyse=True only


class MotionRelease(TypedDict):
    """What ``POST /v1/motions/{id}/release`` did: ``released`` when ``holder`` held
    the motion (false: it released before, nothing changed), ``deleted`` when
    that was the last hold."""

    id: str
    holder: str
    released: bool
    deleted: bool
    holds_left: int


class Page(TypedDict, Generic[T]):
    """One page of a listing."""

    items: list[T]
    total: int
    limit: int
    offset: int


class Job(TypedDict):
    """A job's state as ``GET /v1/jobs/{id}`` gives it. ``progress`` is 0..1;
    times are ISO 8601 strings; ``error`` is problem+json when it failed."""

    id: str
    operation: str
    status: JobStatus
    progress: float
    created_at: str
    started_at: str | None
    finished_at: str | None
    cancel_requested: bool
    attempts: int
    error: dict[str, Any] | None
    links: dict[str, str]
    warnings: NotRequired[list[str]]


class CyclesResult(TypedDict, total=False):
    """``POST /v1/cycles``: the fundamental cycle, per channel and per group."""

    period_frames: float | None
    period_s: float | None
    confidence: float
    is_cyclic: bool
    fps: float
    n_frames: int
    period_source: str
    per_channel: list[dict[str, Any]]
    groups: Any
    track: Any
    seam: Any
    autocorrelation: list[float]
    lags_frames: list[int]
    warnings: list[str]


class LctResult(TypedDict, total=False):
    """``POST /v1/lct``: coefficients [channel][block][k] and the geometry."""

    coefficients: list[list[list[float]]]
    block_length: int
    block_length_source: str
    block_times_s: list[float]
    frequencies_hz: list[float]
    channels: list[str]
    fps: float
    n_frames: int
    n_blocks: int
    window: str
    kbd_alpha: float
    warnings: list[str]


class HarmonicGroup(TypedDict):
    """One named channel group of a harmonic decomposition."""

    name: str
    channels: list[str]


class HarmonicsResult(TypedDict, total=False):
    """``POST /v1/harmonics``: partials, trend, noise and explained variance
    (``HarmonicDecomposition.to_dict``; the series keys, from ``frame_stride``
    to ``residual``, every ``frame_stride``-th frame at ``times_s``)."""

    fps: float
    method: str
    period_source: str
    n_frames: int
    n_partials: int
    channels: list[str]
    explained_variance: list[float]
    phase_offsets: list[list[float]]
    groups: list[HarmonicGroup]
    channel_group: list[int]
    mean_fundamental_hz: list[float]
    phase_relations: list[dict[str, Any]]
    frame_stride: int
    times_s: list[float]
    fundamental_hz: list[list[float]]
    amplitudes: list[list[list[float]]]
    frequencies_hz: list[list[list[float]]]
    phases: list[list[list[float]]]
    trend: list[list[float]]
    residual: list[list[float]]
    signals: str
    signal_units: list[str]
    warnings: list[str]


class FrameRate(TypedDict):
    """What ``fps`` (``output_fps`` for the LCT inverse) changed: the motion's rate,
    frames and duration before (``*_in``) and after.

    ``input_fps`` is ``1 / input_frame_time``, the Frame Time as read (the same
    figure as ``report["fps"]``: 120.00048 for ``.0083333``), and
    ``duration_s_in`` is ``n_frames_in * input_frame_time``; ``nominal_input_fps``
    is the whole rate that Frame Time was written for (120.0), at which the
    output instants count the input frames (120 → 30: every 4th frame)."""

    input_fps: float
    input_frame_time: float
    nominal_input_fps: float
    fps: float
    frame_time: float
    n_frames_in: int
    n_frames: int
    duration_s_in: float
    duration_s: float
    method: str


class MotionResult(TypedDict):
    """An operation that returns a motion (``/v1/filter``, ``/v1/lct/inverse``)."""

    motion: MotionJSON
    report: NotRequired[dict[str, Any]]
    frame_rate: NotRequired[FrameRate]
    warnings: NotRequired[list[str]]


class RetimeResult(TypedDict):
    """``POST /v1/retime``: the motion and its quality report (what ran, the figures).

    With ``fps``, ``frame_rate`` holds the output's rate and frames; the report
    counts frames at the input's rate (``report["fps"]``: ``n_frames_out``,
    ``loop_period_frames``, the frames ``report["cadence"]`` names). Multiply by
    ``frame_rate["fps"] / report["fps"]`` for output frames; seconds hold as they are.
    """

    motion: MotionJSON
    report: dict[str, Any]
    frame_rate: NotRequired[FrameRate]
    warnings: NotRequired[list[str]]


class BatchItem(TypedDict):
    """One motion of a batch: ``result`` (the operation's answer, its motion left
    out when it was stored as ``output_motion_id``) when ``ok``, else ``error``
    (problem+json)."""

    motion_id: str
    ok: bool
    result: NotRequired[dict[str, Any]]
    error: NotRequired[dict[str, Any]]
    output_motion_id: NotRequired[str]
    output_name: NotRequired[str]
    output_created: NotRequired[bool]


class BatchResult(TypedDict):
    """A ``batch`` job's result: one item per motion, in the order given."""

    operation: str
    n_items: int
    n_succeeded: int
    n_failed: int
    items: list[BatchItem]


#: A job's JSON result, by what the job ran: ``cycles`` → ``CyclesResult``, ``lct`` →
#: ``LctResult``, ``harmonics`` → ``HarmonicsResult``, ``retime`` → ``RetimeResult``,
#: ``filter`` and ``lct_inverse`` → ``MotionResult``, ``batch`` → ``BatchResult``.
#: ``get_job_result(job_id, operation=...)`` gives the one type (and checks it).
JobResult: TypeAlias = "CyclesResult | LctResult | HarmonicsResult | RetimeResult | MotionResult | BatchResult"

_OPERATION_NAMES = frozenset(OperationName.__args__)  # type: ignore[attr-defined]


def is_done(job: Job) -> bool:
    """True when ``job`` has ended (succeeded, failed, cancelled or interrupted)."""
    return job["status"] in TERMINAL_STATUSES


class CadenceError(Exception):
    """Base of the client's exceptions."""


class CadenceAPIError(CadenceError):
    """An error answer: ``status`` and the problem+json body as ``problem``."""

    def __init__(self, status: int, problem: dict[str, Any], *, method: str = "", url: str = "",
                 retry_after_s: float | None = None) -> None:
        self.status = status
        self.problem = problem
        self.title = str(problem.get("title", ""))
        self.detail = str(problem.get("detail", ""))
        self.type = str(problem.get("type", "about:blank"))
        self.retry_after_s = retry_after_s
        self.method = method
        self.url = url
        where = f"{method} {url}: " if method else ""
        super().__init__(f"{where}{status} {self.title}" + (f": {self.detail}" if self.detail else ""))


class CadenceConnectionError(CadenceError, ConnectionError):
    """No answer at all (refused, unreachable, timed out): ``url`` is the server asked."""

    def __init__(self, url: str, cause: BaseException) -> None:
        self.url = url
        reason = str(cause) or type(cause).__name__
        super().__init__(f"cannot reach the Cadence server at {url}: {reason}")


class JobTimeoutError(CadenceError, TimeoutError):
    """``wait_for_job`` gave up; ``job`` is the last state it saw."""

    def __init__(self, job: Job, timeout_s: float) -> None:
        self.job = job
        super().__init__(f"job {job['id']} still {job['status']} ({job['progress']:.0%}) after {timeout_s} s")


# -- retries ---------------------------------------------------------------------------


def _retry_after_s(response: httpx.Response) -> float | None:
    """``Retry-After`` in seconds: delta-seconds or an HTTP-date (RFC 9110 §10.2.3)."""
    value = response.headers.get("retry-after")
    if value is None:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


@dataclass(frozen=True)
class RetryPolicy:
    """Which answers are retried, how often and how long apart.

    ``retries``: retries after the first try (0: none). The wait before retry
    ``n`` (from 0) is the answer's ``Retry-After`` if it has one, else
    ``backoff_s * 2**n``, at most ``max_retry_wait_s``; an answer whose
    ``Retry-After`` is longer than that is not retried.
    """

    retries: int = 3
    backoff_s: float = 0.5
    max_retry_wait_s: float = 30.0
    statuses: frozenset[int] = frozenset({429, 503})

    def __post_init__(self) -> None:
        if self.retries < 0 or self.backoff_s < 0 or self.max_retry_wait_s < 0:
            raise ValueError(f"retries, backoff_s and max_retry_wait_s must be >= 0, got {self}")

    def delay_s(self, response: httpx.Response, attempt: int) -> float | None:
        """Seconds to wait before retrying after try ``attempt`` (from 0), or None: do not retry."""
        if attempt >= self.retries or response.status_code not in self.statuses:
            return None
        asked = _retry_after_s(response)
        if asked is not None:
            return asked if asked <= self.max_retry_wait_s else None
        return min(self.backoff_s * float(2 ** attempt), self.max_retry_wait_s)


def _policy(retries: int | RetryPolicy) -> RetryPolicy:
    return retries if isinstance(retries, RetryPolicy) else RetryPolicy(retries=retries)


# Looked up at call time, so a test can replace them.
_sleep: Callable[[float], None] = time.sleep
_async_sleep: Callable[[float], Any] = asyncio.sleep


# -- request building (shared by both clients) ------------------------------------


@dataclass(frozen=True)
class _Call(Generic[T]):
    method: str
    path: str
    decode: Callable[[httpx.Response], T]
    kwargs: dict[str, Any] = field(default_factory=dict)


def _json(response: httpx.Response) -> Any:
    return orjson.loads(response.content) if response.content else None


def _nothing(response: httpx.Response) -> None:
    return None


def _result(response: httpx.Response) -> Any:
    """JSON, BVH text, or a ``Job`` for a 202 (Prefer: respond-async)."""
    if response.headers.get("content-type", "").startswith(BVH_MEDIA_TYPE):
        return response.text
    return _json(response)


def _raise_for_problem(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    try:
        problem = orjson.loads(response.content)
        if not isinstance(problem, dict):
            raise ValueError
    except ValueError:
        problem = {"title": response.reason_phrase, "status": response.status_code,
                   "detail": response.text[:500]}
    raise CadenceAPIError(response.status_code, problem, method=response.request.method,
                          url=str(response.request.url), retry_after_s=_retry_after_s(response))


def _bvh_bytes(bvh: BVHArg) -> tuple[str, bytes]:
    """(file name, content) of a path, BVH text or bytes."""
    if isinstance(bvh, bytes):
        return "motion.bvh", bvh
    if isinstance(bvh, str) and ("HIERARCHY" in bvh[:200] or "\n" in bvh):
        return "motion.bvh", bvh.encode()
    path = Path(bvh)
    return path.name, path.read_bytes()


def _motion_json(motion: Any) -> dict[str, Any]:
    if isinstance(motion, dict):
        return motion
    # Imported by name, and only when a Motion object is passed: a type checker
    # reading this module then does not follow it into the core.
    motion_to_json = importlib.import_module("motioncore.motion_json").motion_to_json
    return cast(dict[str, Any], motion_to_json(motion))


def _accept_header(accept: Accept) -> dict[str, str]:
    if accept == "bvh":
        return {"Accept": BVH_MEDIA_TYPE}
    if accept == "json":
        return {"Accept": "application/json"}
    raise ValueError(f"accept must be 'json' or 'bvh', got {accept!r}")


def _form_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (dict, list)):
        return orjson.dumps(value).decode()
    return str(value)


def _operation_call(path: str, params: dict[str, Any], *, motion: Any, motion_id: str | None,
                    bvh: BVHArg | None, accept: Accept, respond_async: bool) -> _Call[Any]:
    given = [name for name, v in (("motion", motion), ("motion_id", motion_id), ("bvh", bvh)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"give one of motion, motion_id or bvh, not {' and '.join(given)}")
    params = {k: v for k, v in params.items() if v is not None}
    headers = _accept_header(accept)
    if respond_async:
        headers["Prefer"] = "respond-async"
    if bvh is not None:
        name, content = _bvh_bytes(bvh)
        data = {k: _form_value(v) for k, v in params.items()}
        kwargs: dict[str, Any] = {"files": {"file": (name, content, BVH_MEDIA_TYPE)}, "data": data}
    else:
        body = dict(params)
        if motion is not None:
            body["motion"] = _motion_json(motion)
        if motion_id is not None:
            body["motion_id"] = motion_id
        kwargs = {"content": orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY),
                  "headers": {"Content-Type": "application/json"}}
    kwargs.setdefault("headers", {}).update(headers)
    return _Call("POST", path, _result, kwargs)


_LCT_INVERSE_FIELDS = ("coefficients", "block_length", "fps", "n_frames", "window", "kbd_alpha", "channels")


class _Calls:
    """One request per endpoint, as data; the clients send them (each client
    method is its signature, its docstring and one line that sends its call)."""

    @staticmethod
    def health() -> _Call[Health]:
        return _Call("GET", "/healthz", _json)

    @staticmethod
    def ready() -> _Call[Ready]:
        return _Call("GET", "/readyz", _json)

    @staticmethod
    def list_motions(limit: int, offset: int) -> _Call[Page[MotionSummary]]:
        return _Call("GET", "/v1/motions", _json, {"params": {"limit": limit, "offset": offset}})

    @staticmethod
    def get_motion(motion_id: str, accept: Accept) -> "_Call[MotionJSON | str]":
        return _Call("GET", f"/v1/motions/{motion_id}", _result, {"headers": _accept_header(accept)})

    @staticmethod
    def delete_motion(motion_id: str) -> _Call[None]:
        return _Call("DELETE", f"/v1/motions/{motion_id}", _nothing)

    @staticmethod
    def release_motion(motion_id: str, holder: str) -> _Call[MotionRelease]:
        return _Call("POST", f"/v1/motions/{motion_id}/release", _json, {"params": {"holder": holder}})

    @staticmethod
    def cycles(motion: Any, motion_id: str | None, bvh: BVHArg | None, params: dict[str, Any],
               respond_async: bool) -> "_Call[CyclesResult | Job]":
        return _operation_call("/v1/cycles", params, motion=motion, motion_id=motion_id, bvh=bvh,
                               accept="json", respond_async=respond_async)

    @staticmethod
    def lct(motion: Any, motion_id: str | None, bvh: BVHArg | None, params: dict[str, Any],
            respond_async: bool) -> "_Call[LctResult | Job]":
        return _operation_call("/v1/lct", params, motion=motion, motion_id=motion_id, bvh=bvh,
                               accept="json", respond_async=respond_async)

    @staticmethod
    def harmonics(motion: Any, motion_id: str | None, bvh: BVHArg | None, params: dict[str, Any],
                  respond_async: bool) -> "_Call[HarmonicsResult | Job]":
        return _operation_call("/v1/harmonics", params, motion=motion, motion_id=motion_id, bvh=bvh,
                               accept="json", respond_async=respond_async)

    @staticmethod
    def retime(motion: Any, motion_id: str | None, bvh: BVHArg | None, fields: dict[str, Any],
               accept: Accept, respond_async: bool) -> "_Call[RetimeResult | str | Job]":
        return _operation_call("/v1/retime", fields, motion=motion, motion_id=motion_id, bvh=bvh,
                               accept=accept, respond_async=respond_async)

    @staticmethod
    def filter(motion: Any, motion_id: str | None, bvh: BVHArg | None, params: dict[str, Any],
               accept: Accept, respond_async: bool) -> "_Call[MotionResult | str | Job]":
        return _operation_call("/v1/filter", params, motion=motion, motion_id=motion_id, bvh=bvh,
                               accept=accept, respond_async=respond_async)

    @staticmethod
    def lct_inverse(image: Any, output_fps: float | None, params: dict[str, Any], accept: Accept,
                    respond_async: bool) -> "_Call[MotionResult | str | Job]":
        body = {k: image[k] for k in _LCT_INVERSE_FIELDS if image.get(k) is not None}
        return _operation_call("/v1/lct/inverse", {**body, "output_fps": output_fps, **params}, motion=None,
                               motion_id=None, bvh=None, accept=accept, respond_async=respond_async)

    @staticmethod
    def submit_batch(operation: str, motion_ids: list[str], params: dict[str, Any] | None,
                     store_results: bool = True) -> _Call[Job]:
        return _Calls.submit_job("batch", {"operation": operation, "motion_ids": list(motion_ids),
                                           "params": params or {}, "store_results": store_results})

    @staticmethod
    def get_job_result(job_id: str, accept: Accept, operation: OperationName | None) -> _Call[JobResult | str]:
        """The result; with ``operation``, checked against what the job ran (the
        server's ``Cadence-Operation``; a server without it is taken at its word)."""
        if operation is not None and operation not in _OPERATION_NAMES:
            raise ValueError(f"operation must be one of {', '.join(sorted(_OPERATION_NAMES))}, got {operation!r}")

        def decode(response: httpx.Response) -> JobResult | str:
            ran = response.headers.get("cadence-operation")
            if operation is not None and ran is not None and ran != operation:
                raise CadenceError(f"job {job_id} ran {ran}, not {operation}: its result is a {ran} result")
            return cast("JobResult | str", _result(response))

        return _Call("GET", f"/v1/jobs/{job_id}/result", decode, {"headers": _accept_header(accept)})

    @staticmethod
    def cancel_job(job_id: str) -> _Call[Job]:
        return _Call("DELETE", f"/v1/jobs/{job_id}", _json)

    @staticmethod
    def upload_motion(source: Any, name: str | None, holder: str | None,
                      analyse: bool = False) -> _Call[tuple[MotionSummary, bool]]:
        """The summary, and whether this upload stored it (201; 200: already stored)."""
        if isinstance(source, (bytes, str, os.PathLike)):
            filename, content = _bvh_bytes(source)
            kwargs: dict[str, Any] = {"files": {"file": (filename, content, BVH_MEDIA_TYPE)}}
        else:
            kwargs = {"content": orjson.dumps(_motion_json(source), option=orjson.OPT_SERIALIZE_NUMPY),
                      "headers": {"Content-Type": "application/json"}}
        query = {key: value for key, value in (("name", name), ("holder", holder)) if value is not None}
        if analyse:
            query["analyse"] = "true"
        if query:
            kwargs["params"] = query

        def decode(response: httpx.Response) -> tuple[MotionSummary, bool]:
            return cast(MotionSummary, _json(response)), response.status_code == 201

        return _Call("POST", "/v1/motions", decode, kwargs)

    @staticmethod
    def submit_job(operation: str, params: dict[str, Any] | None) -> _Call[Job]:
        body = orjson.dumps({"operation": operation, "params": params or {}}, option=orjson.OPT_SERIALIZE_NUMPY)
        return _Call("POST", "/v1/jobs", _json, {"content": body, "headers": {"Content-Type": "application/json"}})

    @staticmethod
    def list_jobs(limit: int, offset: int, status: JobStatus | None) -> _Call[Page[Job]]:
        query: dict[str, Any] = {"limit": limit, "offset": offset}
        if status is not None:
            query["status"] = status
        return _Call("GET", "/v1/jobs", _json, {"params": query})

    @staticmethod
    def get_job(job_id: str, wait_s: float | None) -> _Call[tuple[Job, bool]]:
        """The job, and whether the server held the answer (``Preference-Applied: wait``)."""
        headers = {} if wait_s is None else {"Prefer": f"wait={max(0, int(wait_s))}"}

        def decode(response: httpx.Response) -> tuple[Job, bool]:
            applied = "wait=" in response.headers.get("preference-applied", "")
            return cast(Job, _json(response)), applied

        return _Call("GET", f"/v1/jobs/{job_id}", decode, {"headers": headers})


def _check_wait_args(timeout: float, poll_s: float) -> None:
    if not timeout > 0 or not poll_s > 0:
        raise ValueError(f"timeout and poll_s must be > 0 s, got timeout={timeout}, poll_s={poll_s}")


# The longest single hold wait_for_job asks for (a proxy may cut longer requests).
_MAX_HOLD_S = 30.0


class _ClientBase:
    """What both clients hold: the httpx client (``Client`` or ``AsyncClient``,
    as httpx's own two classes share theirs), its base URL and the retry policy."""

    def __init__(self, http: Any, owns: bool, base_url: str, api_key: str | None,
                 retries: int | RetryPolicy, compress: bool = True) -> None:
        self._owns = owns
        self._http = http
        if api_key:
            self._http.headers.update({"Authorization": f"Bearer {api_key}"})
        if not compress:
            # httpx asks for "gzip, deflate" by default; on loopback inflating a
            # motion's JSON costs more than the bytes it saves (bench/client_encoding.py).
            self._http.headers["Accept-Encoding"] = "identity"
        self.base_url = str(self._http.base_url) or base_url
        self.retry = _policy(retries)


class CadenceClient(_ClientBase):
    """Synchronous client. ``base_url`` like ``http://127.0.0.1:8000``; or pass
    ``http_client`` (an ``httpx.Client``, e.g. FastAPI's ``TestClient``).
    ``api_key`` is sent as ``Authorization: Bearer <key>``; ``retries`` is a
    count or a ``RetryPolicy`` (0: no retries). ``compress=False`` asks for
    uncompressed answers (``Accept-Encoding: identity``): faster for a game
    server on the same host as its Cadence; the default (httpx's ``gzip,
    deflate``) halves the bytes over a network."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, timeout_s: float = 60.0,
                 http_client: httpx.Client | None = None, api_key: str | None = None,
                 retries: int | RetryPolicy = 3, compress: bool = True) -> None:
        http = http_client or httpx.Client(base_url=base_url, timeout=timeout_s)
        super().__init__(http, http_client is None, base_url, api_key, retries, compress)
        self._http: httpx.Client

    def _call(self, call: _Call[T]) -> T:
        attempt = 0
        while True:
            try:
                response = self._http.request(call.method, call.path, **call.kwargs)
            except httpx.TransportError as exc:
                raise CadenceConnectionError(self.base_url, exc) from None
            delay = self.retry.delay_s(response, attempt)
            if delay is None:
                break
            attempt += 1
            _sleep(delay)
        _raise_for_problem(response)
        return call.decode(response)

    # -- health ------------------------------------------------------------------
    def health(self) -> Health:
        """GET /healthz."""
        return self._call(_Calls.health())

    def ready(self) -> Ready:
        """GET /readyz."""
        return self._call(_Calls.ready())

    # -- motions -----------------------------------------------------------------
    def upload_motion(self, source: BVHArg | MotionArg, *, name: str | None = None,
                      holder: str | None = None, analyse: bool = False) -> MotionSummary:
        """POST /v1/motions: a BVH path/text/bytes (multipart) or a JSON-form motion.

        ``name`` lists it by that name; by default a path's file name (text or
        bytes go as ``motion.bvh``; a JSON-form motion has none). ``holder``:
        whom the upload holds it for (default: a name of the upload's own);
        the answer's ``holder`` is what ``release_motion`` takes. ``analyse``:
        build its retime plan now (the answer's ``analysis``), so the first
        retime of it is warm too.
        """
        summary, _ = self._call(_Calls.upload_motion(source, name, holder, analyse))
        return summary

    def upload_motion_created(self, source: BVHArg | MotionArg, *, name: str | None = None,
                              holder: str | None = None, analyse: bool = False) -> tuple[MotionSummary, bool]:
        """``upload_motion``, and whether this upload stored the motion (201)
        rather than finding it stored already (200)."""
        return self._call(_Calls.upload_motion(source, name, holder, analyse))

    def list_motions(self, *, limit: int = 50, offset: int = 0) -> Page[MotionSummary]:
        """GET /v1/motions."""
        return self._call(_Calls.list_motions(limit, offset))

    @overload
    def get_motion(self, motion_id: str, *, accept: Literal["json"] = ...) -> MotionJSON: ...
    @overload
    def get_motion(self, motion_id: str, *, accept: Literal["bvh"]) -> str: ...
    def get_motion(self, motion_id: str, *, accept: Accept = "json") -> MotionJSON | str:
        """GET /v1/motions/{id}: the JSON form or, with ``accept="bvh"``, BVH text."""
        return self._call(_Calls.get_motion(motion_id, accept))

    def delete_motion(self, motion_id: str) -> None:
        """DELETE /v1/motions/{id}."""
        return self._call(_Calls.delete_motion(motion_id))

    def release_motion(self, motion_id: str, holder: str) -> MotionRelease:
        """POST /v1/motions/{id}/release: give up ``holder``'s hold (an upload's
        ``holder``, or the batch job's holder, ``job:<job id>``); ``deleted`` when that was the
        last hold. Idempotent: a second release by the same holder changes nothing."""
        return self._call(_Calls.release_motion(motion_id, holder))

    # -- operations ----------------------------------------------------------------
    @overload
    def cycles(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               respond_async: Literal[False] = ..., **params: Any) -> CyclesResult: ...
    @overload
    def cycles(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               respond_async: Literal[True], **params: Any) -> Job: ...
    def cycles(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               respond_async: bool = False, **params: Any) -> CyclesResult | Job:
        """POST /v1/cycles: fundamental, per channel/group periods and the period track."""
        return self._call(_Calls.cycles(motion, motion_id, bvh, params, respond_async))

    @overload
    def lct(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
            respond_async: Literal[False] = ..., **params: Any) -> LctResult: ...
    @overload
    def lct(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
            respond_async: Literal[True], **params: Any) -> Job: ...
    def lct(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
            respond_async: bool = False, **params: Any) -> LctResult | Job:
        """POST /v1/lct: the time × frequency image."""
        return self._call(_Calls.lct(motion, motion_id, bvh, params, respond_async))

    @overload
    def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Literal["json"] = ...,
                    respond_async: Literal[False] = ..., **params: Any) -> MotionResult: ...
    @overload
    def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Literal["bvh"],
                    respond_async: Literal[False] = ..., **params: Any) -> str: ...
    @overload
    def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Accept = ...,
                    respond_async: Literal[True], **params: Any) -> Job: ...
    def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = None,
                    accept: Accept = "json",
                    respond_async: bool = False, **params: Any) -> MotionResult | str | Job:
        """POST /v1/lct/inverse: a motion from an (edited) LCT image.

        ``image`` may be the whole answer of ``lct()``: only the members the
        inverse takes are sent (the block times and frequencies are derived).
        ``output_fps`` resamples the motion to that frame rate (the image's
        own ``fps`` is the rate of its frames).
        """
        return self._call(_Calls.lct_inverse(image, output_fps, params, accept, respond_async))

    @overload
    def harmonics(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
                  respond_async: Literal[False] = ..., **params: Any) -> HarmonicsResult: ...
    @overload
    def harmonics(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
                  respond_async: Literal[True], **params: Any) -> Job: ...
    def harmonics(self, *, motion: MotionArg | None = None, motion_id: str | None = None,
                  bvh: BVHArg | None = None, respond_async: bool = False, **params: Any) -> HarmonicsResult | Job:
        """POST /v1/harmonics: partials, noise and explained variance."""
        return self._call(_Calls.harmonics(motion, motion_id, bvh, params, respond_async))

    @overload
    def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Literal["json"] = ...,
               respond_async: Literal[False] = ..., **params: Any) -> RetimeResult: ...
    @overload
    def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Literal["bvh"],
               respond_async: Literal[False] = ..., **params: Any) -> str: ...
    @overload
    def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Accept = ...,
               respond_async: Literal[True], **params: Any) -> Job: ...
    def retime(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               factor: float | None = None, frames: int | None = None, duration_s: float | None = None,
               method: RetimeMethod | None = None, loop: bool | None = None, fps: float | None = None,
               accept: Accept = "json",
               respond_async: bool = False, **params: Any) -> RetimeResult | str | Job:
        """POST /v1/retime: exactly one of ``factor``, ``frames``, ``duration_s``.

        ``fps`` resamples the result to that frame rate (same duration; the
        answer's ``frame_rate`` says what changed). Returns ``{"motion": ...,
        "report": ...}``, BVH text with ``accept="bvh"``, or a ``Job`` with
        ``respond_async=True``.
        """
        fields = {"factor": factor, "frames": frames, "duration_s": duration_s, "method": method,
                  "loop": loop, "fps": fps, **params}
        return self._call(_Calls.retime(motion, motion_id, bvh, fields, accept, respond_async))

    @overload
    def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Literal["json"] = ..., respond_async: Literal[False] = ...,
               **params: Any) -> MotionResult: ...
    @overload
    def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Literal["bvh"], respond_async: Literal[False] = ...,
               **params: Any) -> str: ...
    @overload
    def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Accept = ..., respond_async: Literal[True], **params: Any) -> Job: ...
    def filter(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               fps: float | None = None, accept: Accept = "json", respond_async: bool = False,
               **params: Any) -> MotionResult | str | Job:
        """POST /v1/filter: the motion filters; ``fps`` resamples the result to that frame rate."""
        return self._call(_Calls.filter(motion, motion_id, bvh, {**params, "fps": fps}, accept, respond_async))

    # -- jobs ------------------------------------------------------------------------
    def submit_job(self, operation: str, params: dict[str, Any] | None = None) -> Job:
        """POST /v1/jobs → the queued ``Job``."""
        return self._call(_Calls.submit_job(operation, params))

    def submit_batch(self, operation: str, motion_ids: list[str], params: dict[str, Any] | None = None,
                    *, store_results: bool = True) -> Job:
        """POST /v1/jobs with the ``batch`` operation over stored motions. With
        ``store_results=False`` each result motion comes inline in the job's
        result instead of being stored (a pipeline's outputs do not fill the store)."""
        return self._call(_Calls.submit_batch(operation, motion_ids, params, store_results))

    def list_jobs(self, *, limit: int = 50, offset: int = 0, status: JobStatus | None = None) -> Page[Job]:
        """GET /v1/jobs, newest first."""
        return self._call(_Calls.list_jobs(limit, offset, status))

    def get_job(self, job_id: str, *, wait_s: float | None = None) -> Job:
        """GET /v1/jobs/{id}; with ``wait_s``, ``Prefer: wait`` (the server holds the answer
        until the job ends or that many seconds pass)."""
        job, _ = self._call(_Calls.get_job(job_id, wait_s))
        return job

    @overload
    def get_job_result(self, job_id: str, *, operation: None = ..., accept: Literal["json"] = ...) -> JobResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["cycles"],
                       accept: Literal["json"] = ...) -> CyclesResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["lct"],
                       accept: Literal["json"] = ...) -> LctResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["harmonics"],
                       accept: Literal["json"] = ...) -> HarmonicsResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["retime"],
                       accept: Literal["json"] = ...) -> RetimeResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["filter", "lct_inverse"],
                       accept: Literal["json"] = ...) -> MotionResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["batch"],
                       accept: Literal["json"] = ...) -> BatchResult: ...
    @overload
    def get_job_result(self, job_id: str, *, operation: Literal["retime", "filter", "lct_inverse"] | None = ...,
                       accept: Literal["bvh"]) -> str: ...
    def get_job_result(self, job_id: str, *, operation: OperationName | None = None,
                       accept: Accept = "json") -> JobResult | str:
        """GET /v1/jobs/{id}/result: the operation's JSON answer (``JobResult``), or
        BVH text for a motion result (``accept="bvh"``).

        ``operation`` (what the job ran) types the answer: ``operation="retime"``
        gives a ``RetimeResult``, ``"batch"`` a ``BatchResult`` (``JobResult`` says
        which is which); the answer's ``Cadence-Operation`` is checked against it,
        so a job that ran something else raises ``CadenceError`` rather than being
        read as the wrong shape.
        """
        return self._call(_Calls.get_job_result(job_id, accept, operation))

    def cancel_job(self, job_id: str) -> Job:
        """DELETE /v1/jobs/{id} → the ``Job`` (cancelled, or running with cancel_requested)."""
        return self._call(_Calls.cancel_job(job_id))

    def wait_for_job(self, job_id: str, *, timeout: float = 300.0, poll_s: float = 0.25,
                     on_progress: Callable[[Job], None] | None = None) -> Job:
        """``GET /v1/jobs/{id}`` until the job has ended; return its last state.

        Each request asks the server to hold it (``Prefer: wait``, up to the
        time left); a server that does not hold is polled every ``poll_s``.
        Raises ``JobTimeoutError`` after ``timeout`` s. ``on_progress`` sees every answer.
        """
        _check_wait_args(timeout, poll_s)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            job, held = self._call(_Calls.get_job(job_id, min(left, _MAX_HOLD_S) if left >= 1 else None))
            if on_progress is not None:
                on_progress(job)
            if is_done(job):
                return job
            if time.monotonic() >= deadline:
                raise JobTimeoutError(job, timeout)
            if not held:
                _sleep(min(poll_s, max(0.0, deadline - time.monotonic())))

    def close(self) -> None:
        if self._owns:
            self._http.close()

    def __enter__(self) -> "CadenceClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AsyncCadenceClient(_ClientBase):
    """Asynchronous client: the same methods and options as ``CadenceClient``, awaited."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, timeout_s: float = 60.0,
                 http_client: httpx.AsyncClient | None = None, api_key: str | None = None,
                 retries: int | RetryPolicy = 3, compress: bool = True) -> None:
        http = http_client or httpx.AsyncClient(base_url=base_url, timeout=timeout_s)
        super().__init__(http, http_client is None, base_url, api_key, retries, compress)
        self._http: httpx.AsyncClient

    async def _send(self, call: _Call[T]) -> T:
        attempt = 0
        while True:
            try:
                response = await self._http.request(call.method, call.path, **call.kwargs)
            except httpx.TransportError as exc:
                raise CadenceConnectionError(self.base_url, exc) from None
            delay = self.retry.delay_s(response, attempt)
            if delay is None:
                break
            attempt += 1
            await _async_sleep(delay)
        _raise_for_problem(response)
        return call.decode(response)

    # -- health ------------------------------------------------------------------
    async def health(self) -> Health:
        """GET /healthz."""
        return await self._send(_Calls.health())

    async def ready(self) -> Ready:
        """GET /readyz."""
        return await self._send(_Calls.ready())

    # -- motions -----------------------------------------------------------------
    async def upload_motion(self, source: BVHArg | MotionArg, *, name: str | None = None,
                            holder: str | None = None, analyse: bool = False) -> MotionSummary:
        """POST /v1/motions (see ``CadenceClient.upload_motion``)."""
        summary, _ = await self._send(_Calls.upload_motion(source, name, holder, analyse))
        return summary

    async def upload_motion_created(self, source: BVHArg | MotionArg, *, name: str | None = None,
                                    holder: str | None = None, analyse: bool = False) -> tuple[MotionSummary, bool]:
        """POST /v1/motions (see ``CadenceClient.upload_motion_created``)."""
        return await self._send(_Calls.upload_motion(source, name, holder, analyse))

    async def list_motions(self, *, limit: int = 50, offset: int = 0) -> Page[MotionSummary]:
        """GET /v1/motions."""
        return await self._send(_Calls.list_motions(limit, offset))

    @overload
    async def get_motion(self, motion_id: str, *, accept: Literal["json"] = ...) -> MotionJSON: ...
    @overload
    async def get_motion(self, motion_id: str, *, accept: Literal["bvh"]) -> str: ...
    async def get_motion(self, motion_id: str, *, accept: Accept = "json") -> MotionJSON | str:
        """GET /v1/motions/{id}: the JSON form or, with ``accept="bvh"``, BVH text."""
        return await self._send(_Calls.get_motion(motion_id, accept))

    async def delete_motion(self, motion_id: str) -> None:
        """DELETE /v1/motions/{id}."""
        return await self._send(_Calls.delete_motion(motion_id))

    async def release_motion(self, motion_id: str, holder: str) -> MotionRelease:
        """POST /v1/motions/{id}/release (see ``CadenceClient.release_motion``)."""
        return await self._send(_Calls.release_motion(motion_id, holder))

    # -- operations ----------------------------------------------------------------
    @overload
    async def cycles(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               respond_async: Literal[False] = ..., **params: Any) -> CyclesResult: ...
    @overload
    async def cycles(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               respond_async: Literal[True], **params: Any) -> Job: ...
    async def cycles(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               respond_async: bool = False, **params: Any) -> CyclesResult | Job:
        """POST /v1/cycles: fundamental, per channel/group periods and the period track."""
        return await self._send(_Calls.cycles(motion, motion_id, bvh, params, respond_async))

    @overload
    async def lct(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
            respond_async: Literal[False] = ..., **params: Any) -> LctResult: ...
    @overload
    async def lct(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
            respond_async: Literal[True], **params: Any) -> Job: ...
    async def lct(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
            respond_async: bool = False, **params: Any) -> LctResult | Job:
        """POST /v1/lct: the time × frequency image."""
        return await self._send(_Calls.lct(motion, motion_id, bvh, params, respond_async))

    @overload
    async def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Literal["json"] = ...,
                    respond_async: Literal[False] = ..., **params: Any) -> MotionResult: ...
    @overload
    async def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Literal["bvh"],
                    respond_async: Literal[False] = ..., **params: Any) -> str: ...
    @overload
    async def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = ...,
                    accept: Accept = ...,
                    respond_async: Literal[True], **params: Any) -> Job: ...
    async def lct_inverse(self, image: LctResult | dict[str, Any], *, output_fps: float | None = None,
                    accept: Accept = "json",
                    respond_async: bool = False, **params: Any) -> MotionResult | str | Job:
        """POST /v1/lct/inverse (see ``CadenceClient.lct_inverse``)."""
        return await self._send(_Calls.lct_inverse(image, output_fps, params, accept, respond_async))

    @overload
    async def harmonics(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
                  respond_async: Literal[False] = ..., **params: Any) -> HarmonicsResult: ...
    @overload
    async def harmonics(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
                  respond_async: Literal[True], **params: Any) -> Job: ...
    async def harmonics(self, *, motion: MotionArg | None = None, motion_id: str | None = None,
                  bvh: BVHArg | None = None, respond_async: bool = False, **params: Any) -> HarmonicsResult | Job:
        """POST /v1/harmonics: partials, noise and explained variance."""
        return await self._send(_Calls.harmonics(motion, motion_id, bvh, params, respond_async))

    @overload
    async def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Literal["json"] = ...,
               respond_async: Literal[False] = ..., **params: Any) -> RetimeResult: ...
    @overload
    async def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Literal["bvh"],
               respond_async: Literal[False] = ..., **params: Any) -> str: ...
    @overload
    async def retime(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               factor: float | None = ..., frames: int | None = ..., duration_s: float | None = ...,
               method: RetimeMethod | None = ..., loop: bool | None = ..., fps: float | None = ...,
               accept: Accept = ...,
               respond_async: Literal[True], **params: Any) -> Job: ...
    async def retime(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               factor: float | None = None, frames: int | None = None, duration_s: float | None = None,
               method: RetimeMethod | None = None, loop: bool | None = None, fps: float | None = None,
               accept: Accept = "json",
               respond_async: bool = False, **params: Any) -> RetimeResult | str | Job:
        """POST /v1/retime (see ``CadenceClient.retime``)."""
        fields = {"factor": factor, "frames": frames, "duration_s": duration_s, "method": method,
                  "loop": loop, "fps": fps, **params}
        return await self._send(_Calls.retime(motion, motion_id, bvh, fields, accept, respond_async))

    @overload
    async def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Literal["json"] = ..., respond_async: Literal[False] = ...,
               **params: Any) -> MotionResult: ...
    @overload
    async def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Literal["bvh"], respond_async: Literal[False] = ...,
               **params: Any) -> str: ...
    @overload
    async def filter(self, *, motion: MotionArg | None = ..., motion_id: str | None = ..., bvh: BVHArg | None = ...,
               fps: float | None = ..., accept: Accept = ..., respond_async: Literal[True], **params: Any) -> Job: ...
    async def filter(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               fps: float | None = None, accept: Accept = "json", respond_async: bool = False,
               **params: Any) -> MotionResult | str | Job:
        """POST /v1/filter: the motion filters; ``fps`` resamples the result to that frame rate."""
        return await self._send(_Calls.filter(motion, motion_id, bvh, {**params, "fps": fps}, accept, respond_async))

    # -- jobs ------------------------------------------------------------------------
    async def submit_job(self, operation: str, params: dict[str, Any] | None = None) -> Job:
        """POST /v1/jobs → the queued ``Job``."""
        return await self._send(_Calls.submit_job(operation, params))

    async def submit_batch(self, operation: str, motion_ids: list[str], params: dict[str, Any] | None = None,
                          *, store_results: bool = True) -> Job:
        """POST /v1/jobs with the ``batch`` operation over stored motions. With
        ``store_results=False`` each result motion comes inline in the job's
        result instead of being stored (a pipeline's outputs do not fill the store)."""
        return await self._send(_Calls.submit_batch(operation, motion_ids, params, store_results))

    async def list_jobs(self, *, limit: int = 50, offset: int = 0, status: JobStatus | None = None) -> Page[Job]:
        """GET /v1/jobs, newest first."""
        return await self._send(_Calls.list_jobs(limit, offset, status))

    async def get_job(self, job_id: str, *, wait_s: float | None = None) -> Job:
        """GET /v1/jobs/{id} (see ``CadenceClient.get_job``)."""
        job, _ = await self._send(_Calls.get_job(job_id, wait_s))
        return job

    @overload
    async def get_job_result(self, job_id: str, *, operation: None = ...,
                             accept: Literal["json"] = ...) -> JobResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["cycles"],
                             accept: Literal["json"] = ...) -> CyclesResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["lct"],
                             accept: Literal["json"] = ...) -> LctResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["harmonics"],
                             accept: Literal["json"] = ...) -> HarmonicsResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["retime"],
                             accept: Literal["json"] = ...) -> RetimeResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["filter", "lct_inverse"],
                             accept: Literal["json"] = ...) -> MotionResult: ...
    @overload
    async def get_job_result(self, job_id: str, *, operation: Literal["batch"],
                             accept: Literal["json"] = ...) -> BatchResult: ...
    @overload
    async def get_job_result(self, job_id: str, *,
                             operation: Literal["retime", "filter", "lct_inverse"] | None = ...,
                             accept: Literal["bvh"]) -> str: ...
    async def get_job_result(self, job_id: str, *, operation: OperationName | None = None,
                             accept: Accept = "json") -> JobResult | str:
        """GET /v1/jobs/{id}/result (see ``CadenceClient.get_job_result``: ``operation``
        types the answer and is checked against what the job ran)."""
        return await self._send(_Calls.get_job_result(job_id, accept, operation))

    async def cancel_job(self, job_id: str) -> Job:
        """DELETE /v1/jobs/{id} → the ``Job`` (cancelled, or running with cancel_requested)."""
        return await self._send(_Calls.cancel_job(job_id))

    async def wait_for_job(self, job_id: str, *, timeout: float = 300.0, poll_s: float = 0.25,
                           on_progress: Callable[[Job], None] | None = None) -> Job:
        """``GET /v1/jobs/{id}`` until the job has ended (see ``CadenceClient.wait_for_job``)."""
        _check_wait_args(timeout, poll_s)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while True:
            left = deadline - loop.time()
            job, held = await self._send(_Calls.get_job(job_id, min(left, _MAX_HOLD_S) if left >= 1 else None))
            if on_progress is not None:
                on_progress(job)
            if is_done(job):
                return job
            if loop.time() >= deadline:
                raise JobTimeoutError(job, timeout)
            if not held:
                await _async_sleep(min(poll_s, max(0.0, deadline - loop.time())))

    async def aclose(self) -> None:
        if self._owns:
            await self._http.aclose()

    async def __aenter__(self) -> "AsyncCadenceClient":
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()
