"""A typed httpx client for the Cadence API, sync and async.

::

    from service.client import CadenceClient

    with CadenceClient("http://127.0.0.1:8000") as cadence:
        stored = cadence.upload_motion("walk.bvh")                 # POST /v1/motions
        bvh = cadence.retime(motion_id=stored["id"], duration_s=3.7, loop=True, accept="bvh")
        job = cadence.submit_job("batch", {"operation": "retime", "motion_ids": [stored["id"]],
                                           "params": {"factor": 2.0}})
        done = cadence.wait_for_job(job.id, timeout=60)            # polls GET /v1/jobs/{id}
        result = cadence.get_job_result(done.id)

``AsyncCadenceClient`` has the same methods, to be awaited. One method per
endpoint; every error answer raises ``CadenceAPIError`` carrying the RFC 9457
problem details (``status``, ``title``, ``detail``, ``problem``, and
``retry_after_s`` for a 429).

Operation methods take the motion in one of three ways: ``motion=`` (the JSON
form as a dict, or a ``motioncore.Motion``), ``motion_id=`` (a stored motion),
or ``bvh=`` (a path, ``bytes`` or ``str`` of BVH text, sent as a multipart
upload). ``accept="bvh"`` asks for a motion result as BVH text;
``respond_async=True`` sends ``Prefer: respond-async`` and returns a ``Job``.

Exceptions::

    Exception
    └── CadenceError
        ├── CadenceAPIError     the server answered an error status (has .problem)
        └── JobTimeoutError     wait_for_job ran out of time (has .job, the last state)
"""

from __future__ import annotations

import asyncio
import os
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Generic, Literal, TypeVar

import httpx
import orjson

__all__ = [
    "CadenceClient",
    "AsyncCadenceClient",
    "CadenceError",
    "CadenceAPIError",
    "JobTimeoutError",
    "Job",
    "Page",
    "TERMINAL_STATUSES",
]

BVH_MEDIA_TYPE = "application/x-bvh"
TERMINAL_STATUSES = frozenset({"succeeded", "failed", "cancelled", "interrupted"})
Accept = Literal["json", "bvh"]
MotionArg = Any  # dict (JSON form) | motioncore.Motion
BVHArg = str | bytes | os.PathLike  # a path, or BVH text/bytes

T = TypeVar("T")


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


class JobTimeoutError(CadenceError, TimeoutError):
    """``wait_for_job`` gave up; ``job`` is the last state it saw."""

    def __init__(self, job: "Job", timeout_s: float) -> None:
        self.job = job
        super().__init__(f"job {job.id} still {job.status} ({job.progress:.0%}) after {timeout_s} s")


def _time(value: Any) -> datetime | None:
    if value is None:
        return None
    return datetime.fromisoformat(str(value).replace("Z", "+00:00"))


@dataclass(frozen=True)
class Job:
    """A job's state as ``GET /v1/jobs/{id}`` gives it. ``progress`` is 0..1."""

    id: str
    operation: str
    status: str
    progress: float
    created_at: datetime | None = None
    started_at: datetime | None = None
    finished_at: datetime | None = None
    cancel_requested: bool = False
    attempts: int = 0
    error: dict[str, Any] | None = None
    links: dict[str, str] = field(default_factory=dict)

    @property
    def done(self) -> bool:
        return self.status in TERMINAL_STATUSES

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> "Job":
        return cls(
            id=obj["id"],
            operation=obj["operation"],
            status=obj["status"],
            progress=float(obj.get("progress", 0.0)),
            created_at=_time(obj.get("created_at")),
            started_at=_time(obj.get("started_at")),
            finished_at=_time(obj.get("finished_at")),
            cancel_requested=bool(obj.get("cancel_requested", False)),
            attempts=int(obj.get("attempts", 0)),
            error=obj.get("error"),
            links=dict(obj.get("links") or {}),
        )


@dataclass(frozen=True)
class Page(Generic[T]):
    """One page of a listing: ``items`` and the ``total`` count."""

    items: list[T]
    total: int
    limit: int
    offset: int


# -- request building (shared by both clients) ------------------------------------


@dataclass(frozen=True)
class _Call:
    method: str
    path: str
    decode: Callable[[httpx.Response], Any]
    kwargs: dict[str, Any] = field(default_factory=dict)


def _json(response: httpx.Response) -> Any:
    return orjson.loads(response.content) if response.content else None


def _text(response: httpx.Response) -> str:
    return response.text


def _job(response: httpx.Response) -> Job:
    return Job.from_json(orjson.loads(response.content))


def _job_page(response: httpx.Response) -> Page[Job]:
    obj = orjson.loads(response.content)
    return Page([Job.from_json(j) for j in obj["items"]], int(obj["total"]), int(obj["limit"]), int(obj["offset"]))


def _page(response: httpx.Response) -> Page[dict[str, Any]]:
    obj = orjson.loads(response.content)
    return Page(list(obj["items"]), int(obj["total"]), int(obj.get("limit", len(obj["items"]))),
                int(obj.get("offset", 0)))


def _result(response: httpx.Response) -> Any:
    """JSON, BVH text, or a ``Job`` for a 202 (Prefer: respond-async)."""
    if response.status_code == 202:
        return _job(response)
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
    retry_after: float | None = None
    if "retry-after" in response.headers:
        try:
            retry_after = float(response.headers["retry-after"])
        except ValueError:
            retry_after = None
    raise CadenceAPIError(response.status_code, problem, method=response.request.method,
                          url=str(response.request.url), retry_after_s=retry_after)


def _bvh_bytes(bvh: BVHArg) -> tuple[str, bytes]:
    """(file name, content) of a path, BVH text or bytes."""
    if isinstance(bvh, bytes):
        return "motion.bvh", bvh
    if isinstance(bvh, str) and ("HIERARCHY" in bvh[:200] or "\n" in bvh):
        return "motion.bvh", bvh.encode()
    path = Path(bvh)
    return path.name, path.read_bytes()


def _motion_json(motion: MotionArg) -> dict[str, Any]:
    if isinstance(motion, dict):
        return motion
    from motioncore.motion_json import motion_to_json  # only when a Motion object is passed

    return motion_to_json(motion)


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


def _operation_call(
    path: str,
    params: dict[str, Any],
    *,
    motion: MotionArg | None,
    motion_id: str | None,
    bvh: BVHArg | None,
    accept: Accept,
    respond_async: bool,
) -> _Call:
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


class _Endpoints:
    """One method per endpoint; ``_call`` (sync or async) sends it."""

    def _call(self, call: _Call) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    # -- health ------------------------------------------------------------------
    def health(self) -> Any:
        """GET /healthz."""
        return self._call(_Call("GET", "/healthz", _json))

    def ready(self) -> Any:
        """GET /readyz."""
        return self._call(_Call("GET", "/readyz", _json))

    # -- motions -----------------------------------------------------------------
    def upload_motion(self, source: BVHArg | MotionArg, *, name: str | None = None) -> Any:
        """POST /v1/motions: a BVH path/text/bytes (multipart) or a JSON-form motion.

        ``name`` lists it by that name; by default a path's file name (text or
        bytes go as ``motion.bvh``; a JSON-form motion has none).
        """
        if isinstance(source, (bytes, str, os.PathLike)):
            filename, content = _bvh_bytes(source)
            kwargs: dict[str, Any] = {"files": {"file": (filename, content, BVH_MEDIA_TYPE)}}
        else:
            kwargs = {"content": orjson.dumps(_motion_json(source), option=orjson.OPT_SERIALIZE_NUMPY),
                      "headers": {"Content-Type": "application/json"}}
        if name is not None:
            kwargs["params"] = {"name": name}
        return self._call(_Call("POST", "/v1/motions", _json, kwargs))

    def list_motions(self, *, limit: int = 50, offset: int = 0) -> Any:
        """GET /v1/motions → ``Page`` of motion summaries."""
        return self._call(_Call("GET", "/v1/motions", _page, {"params": {"limit": limit, "offset": offset}}))

    def get_motion(self, motion_id: str, *, accept: Accept = "json") -> Any:
        """GET /v1/motions/{id}: the JSON form (dict) or, with ``accept="bvh"``, BVH text."""
        return self._call(_Call("GET", f"/v1/motions/{motion_id}", _result, {"headers": _accept_header(accept)}))

    def delete_motion(self, motion_id: str) -> Any:
        """DELETE /v1/motions/{id}."""
        return self._call(_Call("DELETE", f"/v1/motions/{motion_id}", _json))

    # -- operations ----------------------------------------------------------------
    def cycles(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               respond_async: bool = False, **params: Any) -> Any:
        """POST /v1/cycles: fundamental, per channel/group periods and the period track."""
        return self._call(_operation_call("/v1/cycles", params, motion=motion, motion_id=motion_id, bvh=bvh,
                                          accept="json", respond_async=respond_async))

    def lct(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
            respond_async: bool = False, **params: Any) -> Any:
        """POST /v1/lct: the time × frequency image."""
        return self._call(_operation_call("/v1/lct", params, motion=motion, motion_id=motion_id, bvh=bvh,
                                          accept="json", respond_async=respond_async))

    def lct_inverse(self, image: dict[str, Any], *, accept: Accept = "json", respond_async: bool = False,
                    **params: Any) -> Any:
        """POST /v1/lct/inverse: a motion from an (edited) LCT image.

        ``image`` may be the whole answer of ``lct()``: only the members the
        inverse takes are sent (the block times and frequencies are derived).
        """
        body = {k: image[k] for k in _LCT_INVERSE_FIELDS if image.get(k) is not None}
        return self._call(_operation_call("/v1/lct/inverse", {**body, **params}, motion=None, motion_id=None,
                                          bvh=None, accept=accept, respond_async=respond_async))

    def harmonics(self, *, motion: MotionArg | None = None, motion_id: str | None = None,
                  bvh: BVHArg | None = None, respond_async: bool = False, **params: Any) -> Any:
        """POST /v1/harmonics: partials, noise and explained variance."""
        return self._call(_operation_call("/v1/harmonics", params, motion=motion, motion_id=motion_id, bvh=bvh,
                                          accept="json", respond_async=respond_async))

    def retime(
        self,
        *,
        motion: MotionArg | None = None,
        motion_id: str | None = None,
        bvh: BVHArg | None = None,
        factor: float | None = None,
        frames: int | None = None,
        duration_s: float | None = None,
        method: str | None = None,
        loop: bool | None = None,
        accept: Accept = "json",
        respond_async: bool = False,
        **params: Any,
    ) -> Any:
        """POST /v1/retime: exactly one of ``factor``, ``frames``, ``duration_s``.

        Returns ``{"motion": ..., "report": ...}``, BVH text with ``accept="bvh"``,
        or a ``Job`` with ``respond_async=True``.
        """
        params = {"factor": factor, "frames": frames, "duration_s": duration_s, "method": method,
                  "loop": loop, **params}
        return self._call(_operation_call("/v1/retime", params, motion=motion, motion_id=motion_id, bvh=bvh,
                                          accept=accept, respond_async=respond_async))

    def filter(self, *, motion: MotionArg | None = None, motion_id: str | None = None, bvh: BVHArg | None = None,
               accept: Accept = "json", respond_async: bool = False, **params: Any) -> Any:
        """POST /v1/filter: the motion filters."""
        return self._call(_operation_call("/v1/filter", params, motion=motion, motion_id=motion_id, bvh=bvh,
                                          accept=accept, respond_async=respond_async))

    # -- jobs ------------------------------------------------------------------------
    def submit_job(self, operation: str, params: dict[str, Any] | None = None) -> Any:
        """POST /v1/jobs → ``Job`` (queued)."""
        body = orjson.dumps({"operation": operation, "params": params or {}}, option=orjson.OPT_SERIALIZE_NUMPY)
        return self._call(_Call("POST", "/v1/jobs", _job,
                                {"content": body, "headers": {"Content-Type": "application/json"}}))

    def submit_batch(self, operation: str, motion_ids: list[str], params: dict[str, Any] | None = None) -> Any:
        """POST /v1/jobs with the ``batch`` operation over stored motions → ``Job``."""
        return self.submit_job("batch", {"operation": operation, "motion_ids": list(motion_ids),
                                         "params": params or {}})

    def list_jobs(self, *, limit: int = 50, offset: int = 0, status: str | None = None) -> Any:
        """GET /v1/jobs → ``Page[Job]``, newest first."""
        query: dict[str, Any] = {"limit": limit, "offset": offset}
        if status is not None:
            query["status"] = status
        return self._call(_Call("GET", "/v1/jobs", _job_page, {"params": query}))

    def get_job(self, job_id: str) -> Any:
        """GET /v1/jobs/{id} → ``Job``."""
        return self._call(_Call("GET", f"/v1/jobs/{job_id}", _job))

    def get_job_result(self, job_id: str, *, accept: Accept = "json") -> Any:
        """GET /v1/jobs/{id}/result: JSON, or BVH text for a motion result."""
        return self._call(_Call("GET", f"/v1/jobs/{job_id}/result", _result, {"headers": _accept_header(accept)}))

    def cancel_job(self, job_id: str) -> Any:
        """DELETE /v1/jobs/{id} → ``Job`` (cancelled, or running with cancel_requested)."""
        return self._call(_Call("DELETE", f"/v1/jobs/{job_id}", _job))


def _check_wait_args(timeout: float, poll_s: float) -> None:
    if not timeout > 0 or not poll_s > 0:
        raise ValueError(f"timeout and poll_s must be > 0 s, got timeout={timeout}, poll_s={poll_s}")


class CadenceClient(_Endpoints):
    """Synchronous client. ``base_url`` like ``http://127.0.0.1:8000``; or pass
    ``http_client`` (an ``httpx.Client``, e.g. FastAPI's ``TestClient``)."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, timeout_s: float = 60.0,
                 http_client: httpx.Client | None = None) -> None:
        self._owns = http_client is None
        self._http = http_client or httpx.Client(base_url=base_url, timeout=timeout_s)

    def _call(self, call: _Call) -> Any:
        response = self._http.request(call.method, call.path, **call.kwargs)
        _raise_for_problem(response)
        return call.decode(response)

    def wait_for_job(self, job_id: str, *, timeout: float = 300.0, poll_s: float = 0.25,
                     on_progress: Callable[[Job], None] | None = None) -> Job:
        """Poll ``GET /v1/jobs/{id}`` until the job is terminal; return its last state.

        Raises ``JobTimeoutError`` after ``timeout`` s. ``on_progress`` sees every poll.
        """
        _check_wait_args(timeout, poll_s)
        deadline = time.monotonic() + timeout
        while True:
            job = self.get_job(job_id)
            if on_progress is not None:
                on_progress(job)
            if job.done:
                return job
            if time.monotonic() >= deadline:
                raise JobTimeoutError(job, timeout)
            time.sleep(min(poll_s, max(0.0, deadline - time.monotonic())))

    def close(self) -> None:
        if self._owns:
            self._http.close()

    def __enter__(self) -> "CadenceClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AsyncCadenceClient(_Endpoints):
    """Asynchronous client: the same methods as ``CadenceClient``, awaited."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, timeout_s: float = 60.0,
                 http_client: httpx.AsyncClient | None = None) -> None:
        self._owns = http_client is None
        self._http = http_client or httpx.AsyncClient(base_url=base_url, timeout=timeout_s)

    async def _send(self, call: _Call) -> Any:
        response = await self._http.request(call.method, call.path, **call.kwargs)
        _raise_for_problem(response)
        return call.decode(response)

    def _call(self, call: _Call) -> Any:
        return self._send(call)  # a coroutine: every endpoint method is awaited

    async def wait_for_job(self, job_id: str, *, timeout: float = 300.0, poll_s: float = 0.25,
                           on_progress: Callable[[Job], None] | None = None) -> Job:
        """Poll ``GET /v1/jobs/{id}`` until the job is terminal (see ``CadenceClient.wait_for_job``)."""
        _check_wait_args(timeout, poll_s)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while True:
            job = await self.get_job(job_id)
            if on_progress is not None:
                on_progress(job)
            if job.done:
                return job
            if loop.time() >= deadline:
                raise JobTimeoutError(job, timeout)
            await asyncio.sleep(min(poll_s, max(0.0, deadline - loop.time())))

    async def aclose(self) -> None:
        if self._owns:
            await self._http.aclose()

    async def __aenter__(self) -> "AsyncCadenceClient":
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()
