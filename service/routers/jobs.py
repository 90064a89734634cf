"""``/v1/jobs``: submit any operation as a job, poll it, fetch its result, cancel it.

Thin by design: each handler translates HTTP to one call on the job queue
(``request.app.state.queue``, whichever backend runs) or the store, which is
the single source of truth for a job's status, so any API replica can answer
for any job. Handlers are plain ``def``: FastAPI runs them in its thread pool,
so store calls and params validation never block the event loop.
"""

from __future__ import annotations

import re
import time
from datetime import datetime, timezone
from typing import Annotated, Any, Literal, Sequence

import anyio
import orjson
from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from motioncore.errors import MotionError
from motioncore.motion_json import motion_from_json
from service.dependencies import QueueDep, SettingsDep, StoreDep
from service.http_conventions import refuse_shadowed_methods
from service.errors import (PROBLEM_MEDIA_TYPE, PROBLEM_RESPONSES, NotAcceptable, NotFound, ProblemException,
                            UnsupportedMediaType)
from service.jobs.base import JobQueue
from service.motion_input import JSON_TYPES, _is_json, _loads, _media_type
from service.jobs.runner import UnknownOperationError, operation_names, output_file_name, stored_name, validate_job
from service.negotiation import (BVH, JSON, OPERATION_HEADER, REPORT_HEADERS, WARNINGS_HEADER, bvh_text, choose,
                                 content_disposition, report_headers, vary_on_accept, warnings_header)
from service.store.base import JOB_STATUSES, TERMINAL_STATUSES, JobRecord, Store

__all__ = ["router", "JobSubmit", "JobOut", "JobPage"]

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]
assert set(JobStatus.__args__) == set(JOB_STATUSES)  # type: ignore[attr-defined]


class JobSubmit(BaseModel):
    """A job: any operation's name and the same params its endpoint takes as JSON."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"operation": "retime", "params": {"motion_id": "…", "duration_s": 3.7, "loop": True}},
                {"operation": "batch", "params": {"operation": "retime", "motion_ids": ["…", "…"],
                                                   "params": {"factor": 2.0}}},
            ]
        },
    )

    operation: str = Field(min_length=1, max_length=64, description="cycles, lct, lct_inverse, harmonics, "
                           "retime, filter, or batch (one operation over many stored motions).")
    params: dict[str, Any] = Field(default_factory=dict, description="The operation's JSON params.")


class JobOut(BaseModel):
    """A job's state. ``progress`` runs from 0 to 1; ``error`` is a problem+json
    object when the job failed or was interrupted; ``warnings`` what parsing its
    uploaded file warned about, only when it did (the 202's list, kept with the job)."""

    id: str
    operation: str
    status: JobStatus
    progress: float = Field(ge=0.0, le=1.0)
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    cancel_requested: bool = False
    attempts: int = 0
    error: dict[str, Any] | None = None
    links: dict[str, str]
    # Absent, not [], without warnings: every answer carries `warnings` only when parsing warned.
    warnings: list[str] = Field(default_factory=list, exclude_if=lambda w: not w,
                                description="What parsing the job's uploaded file warned about (a BVH "
                                "`Frames:` count the rows disagree with: the rows win); absent when it did not.")


class JobPage(BaseModel):
    items: list[JobOut]
    total: int
    limit: int
    offset: int


def _when(t: float | None) -> datetime | None:
    return None if t is None else datetime.fromtimestamp(t, tz=timezone.utc)


def job_out(job: JobRecord) -> JobOut:
    href = f"/v1/jobs/{job.job_id}"
    links = {"self": href}
    if job.status == "succeeded":
        links["result"] = f"{href}/result"
    return JobOut(
        id=job.job_id,
        operation=job.operation,
        status=job.status,  # type: ignore[arg-type]
        progress=min(max(job.progress, 0.0), 1.0),
        created_at=_when(job.created_at) or datetime.now(timezone.utc),
        started_at=_when(job.started_at),
        finished_at=_when(job.finished_at),
        cancel_requested=job.cancel_requested,
        attempts=job.attempts,
        error=job.error,
        links=links,
        warnings=job_warnings(job),
    )


def job_warnings(job: JobRecord) -> list[str]:
    """The upload's parser warnings the job was submitted with (``extra``; a job
    stored before they were kept, or of no upload, has none)."""
    return [str(w) for w in job.extra.get("warnings") or []]


def _get(store: Store, job_id: str) -> JobRecord:
    job = store.get_job(job_id)
    if job is None:
        raise NotFound(f"no job with id {job_id!r}", job_id=job_id)
    return job


_JOB_RESPONSES: dict[int | str, dict[str, Any]] = {k: v for k, v in PROBLEM_RESPONSES.items() if k in (404,)}
_PROBLEM_CONTENT = {PROBLEM_MEDIA_TYPE: {"schema": {"type": "object"}}}


async def read_job_submit(request: Request) -> JobSubmit:
    """The body read as every route reads JSON (``service.motion_input._loads``): a
    syntax error is a 400 ``malformed-json`` naming its line and column (FastAPI's
    own body parsing answered 422 "JSON decode error"); then the model's 422."""
    media = _media_type(request)
    if not _is_json(media):
        raise UnsupportedMediaType(media, list(JSON_TYPES))
    obj = _loads(await request.body())
    if not isinstance(obj, dict):  # as every route answers a JSON body that is no object
        raise ProblemException(400, "Malformed request", "the JSON body must be an object",
                               type="malformed-request")
    return JobSubmit.model_validate(obj)


@router.post(
    "",
    operation_id="submitJob",
    status_code=202,
    response_model=JobOut,
    summary="Run an operation as a job",
    responses={
        202: {"description": "Queued; poll the Location.", "headers": {"Location": {"schema": {"type": "string"}}}},
        400: PROBLEM_RESPONSES[400],  # a body that is not JSON
        404: PROBLEM_RESPONSES[404],  # params.motion_id names no stored motion (checked before queueing)
        415: PROBLEM_RESPONSES[415],  # a Content-Type other than JSON
        422: PROBLEM_RESPONSES[422],
        429: {"description": "The queue is full; retry after Retry-After seconds.",
              "headers": {"Retry-After": {"schema": {"type": "integer"}}}, "content": _PROBLEM_CONTENT},
    },
    # Read by hand (read_job_submit): the schema is stated here, the model added by service.app.
    openapi_extra={"requestBody": {"required": True, "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/JobSubmit"}}}}},
)
def submit_job(body: Annotated[JobSubmit, Depends(read_job_submit)], queue: QueueDep, store: StoreDep, settings: SettingsDep,
               response: Response) -> JobOut:
    try:
        validate_job(body.operation, body.params, store=store, settings=settings)
    except UnknownOperationError as exc:
        raise ProblemException(422, "Unknown operation", str(exc), type="unknown-operation",
                               known=exc.known) from None
    # pydantic.ValidationError / motioncore errors propagate to the API's handlers (422).
    job = queue.submit(body.operation, body.params)  # QueueFullError → 429 + Retry-After
    response.headers["Location"] = f"/v1/jobs/{job.job_id}"
    return job_out(job)


@router.get("", operation_id="listJobs", response_model=JobPage, summary="List jobs, newest first",
            responses={422: PROBLEM_RESPONSES[422]})
def list_jobs(
    store: StoreDep,
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=10**9),
    status: JobStatus | None = Query(None, description="Only jobs in this status."),
) -> JobPage:
    jobs, total = store.list_jobs(limit=limit, offset=offset, status=status)
    return JobPage(items=[job_out(j) for j in jobs], total=total, limit=limit, offset=offset)


@router.get("/operations", operation_id="listJobOperations", response_model=list[str],
            summary="The operations a job can run")
def list_job_operations() -> list[str]:
    return operation_names()


refuse_shadowed_methods(router, "/operations", ["DELETE"])  # not cancel_job's: no job is called that


_WAIT = re.compile(r"(?:^|,)\s*wait\s*=\s*\"?(\d+(?:\.\d+)?)\"?\s*(?:;[^,]*)?(?=,|$)", re.IGNORECASE)


def requested_wait_s(prefer: str | None) -> float | None:
    """The seconds of a ``wait=N`` preference (RFC 7240 §4.3) in a Prefer header, or None."""
    if not prefer:
        return None
    match = _WAIT.search(prefer)
    return float(match.group(1)) if match else None


# The hold re-reads the store: often at first (a short job ends within a few
# polls), then at most every half second.
_FIRST_POLL_S, _MAX_POLL_S = 0.02, 0.5


@router.get(
    "/{job_id}",
    operation_id="getJob",
    response_model=JobOut,
    summary="A job's status and progress",
    description="With `Prefer: wait=N` (RFC 7240) the answer is held until the job ends or N seconds "
    "pass (at most CADENCE_MAX_WAIT_S), then says `Preference-Applied: wait=<seconds held at most>`: "
    "one request instead of a polling loop.",
    responses={200: {"headers": {"Preference-Applied": {
        "description": "`wait=<s>` when a wait preference was honoured", "schema": {"type": "string"}}}},
        **_JOB_RESPONSES},
)
async def get_job(
    job_id: str,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
    prefer: str | None = Header(None, description="'wait=N' (RFC 7240): hold the answer until the job "
                                                  "ends or N seconds pass."),
) -> JobOut:
    # The store is blocking I/O: every read goes to the thread pool, and the hold
    # itself sleeps on the event loop, so a held request costs no thread.
    job = await anyio.to_thread.run_sync(_get, store, job_id)
    wait_s = requested_wait_s(prefer)
    if wait_s is None:
        return job_out(job)
    wait_s = min(wait_s, settings.max_wait_s)
    response.headers["Preference-Applied"] = f"wait={wait_s:g}"
    deadline = time.monotonic() + wait_s
    poll_s = _FIRST_POLL_S
    while job.status not in TERMINAL_STATUSES:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        await anyio.sleep(min(poll_s, left))
        poll_s = min(poll_s * 2, _MAX_POLL_S)
        job = await anyio.to_thread.run_sync(_get, store, job_id)
    return job_out(job)


@router.get(
    "/{job_id}/result",
    operation_id="getJobResult",
    summary="A finished job's result (JSON, or BVH for a motion result)",
    responses={
        200: {"description": "The result. A BVH answer is named `<input name>_retimed.bvh` (`_filtered`, "
              "...) after the uploaded file or the stored motion, `<job id>.bvh` for an inline motion. When "
              "parsing the uploaded file warned, the JSON has `warnings` and a BVH answer the "
              "`Cadence-Warnings` header, as the synchronous answer does.",
              "content": {"application/json": {"schema": {"type": "object"}}, BVH: {"schema": {"type": "string"}}},
              "headers": {OPERATION_HEADER: {"description": "What the job ran (`cycles`, `lct`, `lct_inverse`, "
                                                            "`harmonics`, `retime`, `filter`, `batch`): the "
                                                            "result's shape", "schema": {"type": "string"}},
                          WARNINGS_HEADER: {"description": "The upload's parser warnings, a JSON array of "
                                                           "strings (BVH answers)", "schema": {"type": "string"}},
                          **{name: {"description": f"BVH answers of a retime: its `report.{key}`",
                                    "schema": {"type": "string"}} for name, key in REPORT_HEADERS.items()}}},
        404: PROBLEM_RESPONSES[404],
        406: PROBLEM_RESPONSES[406],
        409: {"description": "The job has not succeeded (yet)", "content": _PROBLEM_CONTENT},
    },
)
def get_job_result(job_id: str, request: Request, store: StoreDep) -> Response:
    job = _get(store, job_id)
    if job.status != "succeeded":
        still = "has not finished yet" if job.status not in TERMINAL_STATUSES else f"ended {job.status}"
        raise ProblemException(409, "Job not succeeded", f"job {job_id} {still}; it has no result",
                               type="job-not-finished", job_status=job.status, job_error=job.error)
    raw = store.get_result(job_id)
    if raw is None:  # a purge raced this request
        raise NotFound(f"the result of job {job_id!r} is no longer stored", job_id=job_id)
    # The upload's parser warnings, said again as the synchronous answer says them.
    warned = job_warnings(job)
    # Only a result that carries a motion has a BVH form; peek at it only then.
    media = choose(request, [JSON, BVH])
    ran = {OPERATION_HEADER: job.operation}
    if media == JSON:
        return Response(_result_with_warnings(raw, warned), media_type=JSON, headers=vary_on_accept(ran))
    result = orjson.loads(raw)
    motion_json = result.get("motion") if isinstance(result, dict) else None
    if not isinstance(motion_json, dict):
        choose(request, [JSON])  # raises 406, saying this result has no BVH form
        return Response(_result_with_warnings(raw, warned), media_type=JSON, headers=vary_on_accept(ran))
    try:
        motion = motion_from_json(motion_json)
    except MotionError as exc:
        raise NotAcceptable(f"the result motion cannot be written as BVH: {exc}", available=[JSON]) from None
    # Named as the synchronous answer is (<input name>_retimed.bvh): by the uploaded
    # file's name, else the stored motion's; an inline motion has none: by the job.
    source = job.extra.get("source_name") or stored_name(store, job.params.get("motion_id"))
    name = output_file_name(str(source), job.operation) if source else f"{job_id}.bvh"
    headers = vary_on_accept({"Content-Disposition": content_disposition(name), **ran, **report_headers(result)})
    if warned:
        headers[WARNINGS_HEADER] = warnings_header(warned)
    return Response(bvh_text(motion).encode(), media_type=BVH, headers=headers)


def with_warnings(body: dict[str, Any], warnings: Sequence[str]) -> dict[str, Any]:
    """An answer plus ``warnings`` when parsing the uploaded file warned (a BVH
    ``Frames:`` count the rows disagree with: the rows win). Only then: an
    answer without warnings stays exactly the operation's result. The one rule
    for a synchronous answer (routers/operations.py) and a job's result."""
    return {**body, "warnings": list(warnings)} if warnings else body


def _result_with_warnings(raw: bytes, warnings: list[str]) -> bytes:
    """A stored JSON result with the upload's ``warnings`` (``with_warnings``);
    the stored bytes as they are when parsing did not warn."""
    if not warnings:
        return raw
    result = orjson.loads(raw)
    return orjson.dumps(with_warnings(result, warnings)) if isinstance(result, dict) else raw


@router.delete(
    "/{job_id}",
    operation_id="cancelJob",
    response_model=JobOut,
    summary="Cancel a job",
    description="A queued job is cancelled at once (200); a running one stops at its next progress "
    "report (202, poll it); a finished job is left as it is (200).",
    responses={202: {"description": "Cancel requested; the job stops at its next progress report",
                     "model": JobOut}, **_JOB_RESPONSES},
)
def cancel_job(job_id: str, queue: QueueDep, response: Response) -> JobOut:
    job = queue.cancel(job_id)
    if job is None:
        raise NotFound(f"no job with id {job_id!r}", job_id=job_id)
    if job.status == "running":
        response.status_code = 202
        response.headers["Location"] = f"/v1/jobs/{job.job_id}"
    return job_out(job)
