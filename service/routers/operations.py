"""The operation endpoints: POST /v1/cycles, /v1/lct, /v1/lct/inverse,
/v1/harmonics, /v1/retime, /v1/filter.

Each one is the same thin handler: read the motion and fields
(``service.motion_input``), validate them with the operation's params model,
run ``Operation.execute`` in the thread pool (CPU work never runs on the event
loop), and answer JSON or BVH (``service.negotiation``); a JSON answer to an
uploaded file also says what its parser warned about (``warnings``, only when
it did). With ``Prefer:
respond-async`` (RFC 7240) the same params become a job instead: 202 and
``Location: /v1/jobs/{id}``.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

import anyio.to_thread
from fastapi import APIRouter, Header, Request
from pydantic import BaseModel
from starlette.responses import Response

from motioncore import motion_to_json

from ..dependencies import get_queue, get_settings, get_store
from ..errors import PROBLEM_RESPONSES, ProblemException
from ..jobs.runner import output_file_name, stored_name
from ..motion_input import MotionRequest, receive_request
from ..negotiation import (BVH, JSON, REPORT_HEADERS, WARNINGS_HEADER, choose, json_response, motion_response,
                           report_headers, warnings_header)
from ..operations import MOTION_ATTACHED, OPERATIONS, Limits, Operation, check_request
from ..schemas import operation_body
from .jobs import JobOut, job_out, with_warnings

__all__ = ["router", "ROUTES", "body_models", "prefers_async", "upload_name"]

# (path, operation name, operation id)
ROUTES: tuple[tuple[str, str, str], ...] = (
    ("/cycles", "cycles", "cycles"),
    ("/lct", "lct", "lct"),
    ("/lct/inverse", "lct_inverse", "lctInverse"),
    ("/harmonics", "harmonics", "harmonics"),
    ("/retime", "retime", "retime"),
    ("/filter", "filter", "filter"),
)

router = APIRouter(prefix="/v1", tags=["operations"])


def prefers_async(prefer: str | None) -> bool:
    """True when a Prefer header (RFC 7240) holds the ``respond-async`` preference."""
    if not prefer:
        return False
    for preference in prefer.split(","):
        token = preference.split(";")[0].split("=")[0].strip().lower()
        if token == "respond-async":
            return True
    return False


def _validate(op: Operation, incoming: MotionRequest) -> BaseModel:
    fields = dict(incoming.fields)
    if op.takes_motion:
        if incoming.motion_id is not None:
            fields["motion_id"] = incoming.motion_id
    elif incoming.has_motion:
        raise ProblemException(422, "Invalid request", f"{op.name} takes no motion (it takes an LCT image)",
                               type="validation", field="motion")
    context = {MOTION_ATTACHED: incoming.motion is not None}
    return op.params_model.model_validate(fields, context=context)


def _job_params(op: Operation, incoming: MotionRequest) -> dict[str, Any]:
    params = dict(incoming.fields)
    if incoming.motion is not None:
        params["motion"] = motion_to_json(incoming.motion)
    elif incoming.motion_id is not None:
        params["motion_id"] = incoming.motion_id
    return params


def upload_name(filename: str | None) -> str | None:
    """The client's file name with its folders dropped (``content_disposition``
    makes it safe to send back), or None without one."""
    return (filename or "").replace("\\", "/").rsplit("/", 1)[-1] or None


def _job_extra(incoming: MotionRequest) -> dict[str, Any]:
    """What the job's answers need of the upload and the job itself does not
    (``source_name``, ``warnings``: :meth:`service.jobs.base.JobQueue.submit`): its file name, to name the result
    as the synchronous answer does, and its parser's warnings, to say them again
    with the result."""
    extra: dict[str, Any] = {}
    name = upload_name(incoming.filename)
    if name:
        extra["source_name"] = name
    if incoming.warnings:
        extra["warnings"] = list(incoming.warnings)
    return extra


def _job_body(job: Any) -> dict[str, Any]:
    return job_out(job).model_dump(mode="json")


async def _handle(op: Operation, request: Request, prefer: str | None) -> Response:
    settings = get_settings(request)
    store = get_store(request)
    # The body is read here, on the event loop; everything after it (decoding,
    # validation, the operation, encoding the answer) runs in ONE worker-thread
    # hop, in the order the checks always had.
    received = await receive_request(request, settings)
    limits = Limits.from_settings(settings)
    # CPU-bound: in a worker thread, and no more at once than the limiter allows.
    limiter = getattr(request.app.state, "compute_limiter", None)

    if prefers_async(prefer):
        def submit() -> Response:
            incoming = received.parse(settings)
            queue = get_queue(request)
            params = _job_params(op, incoming)
            # Every check the synchronous call makes, before the 202: bad params,
            # limits, "lct needs a cycle" are 422 now, not a failed job later.
            check_request(op, _validate(op, incoming), store=store, limits=limits, motion=incoming.motion)
            job = queue.submit(op.name, params, extra=_job_extra(incoming))
            location = f"/v1/jobs/{job.job_id}"
            # The job keeps the parsed motion, not the file: its parser's warnings are kept with
            # the job (``extra``), said now and by every status and result of it.
            return json_response(_job_body(job), status_code=202,
                                 headers={"Location": location, "Preference-Applied": "respond-async"})

        return await anyio.to_thread.run_sync(submit, limiter=limiter)

    def work() -> Response:
        incoming = received.parse(settings)
        media = choose(request, [JSON, BVH] if op.returns_motion else [JSON])
        params = _validate(op, incoming)
        out = op.execute(params, store=store, progress=lambda p: True, motion=incoming.motion, limits=limits)
        if out.motion is not None:
            # The client's file name (folders dropped; content_disposition makes it safe), else
            # the stored motion's name when it came by id (asked only for a BVH answer).
            base = upload_name(incoming.filename) or \
                (stored_name(store, incoming.motion_id) if media == BVH else None) or "motion"
            body = with_warnings(out.to_json(numpy=True), incoming.warnings) if media == JSON else None
            response = motion_response(out.motion, media, json_body=body,
                                       filename=output_file_name(base, op.name),
                                       # the report's method, path and cadence, where a BVH has no room
                                       headers=report_headers(out.fields) if media == BVH else None)
            if media == BVH and incoming.warnings:  # the JSON answer's `warnings`, where a BVH has no room
                response.headers[WARNINGS_HEADER] = warnings_header(incoming.warnings)
            return response
        return json_response(with_warnings(out.fields, incoming.warnings))

    return await anyio.to_thread.run_sync(work, limiter=limiter)


def _endpoint(op: Operation) -> Callable[..., Any]:
    async def endpoint(
        request: Request,
        prefer: str | None = Header(None, description="'respond-async' (RFC 7240): run as a job, answer 202."),
    ) -> Response:
        return await _handle(op, request, prefer)

    endpoint.__name__ = f"post_{op.name}"
    note = _TRY_IT_NOTE if op.returns_motion and op.takes_motion else ""
    endpoint.__doc__ = inspect.cleandoc(op.params_model.__doc__ or "") + note
    return endpoint


# What Swagger UI shows above "Try it out" (h-user11 defect 10: the README's walk x2 as
# JSON, 1.6 MB, took Swagger UI about 80 s to draw, the page frozen meanwhile).
_TRY_IT_NOTE = (
    "\n\n**In /docs, \"Try it out\" with a real clip:** first set the 200 response's media type to "
    "`application/x-bvh` (the select under Responses sets the `Accept` header): the answer is then a "
    "\"Download file\" link. Its JSON form is the whole motion as numbers (1.6 MB for a 4 s, 96-channel "
    "walk retimed x2), which Swagger UI takes a minute or more to draw, the page frozen meanwhile; "
    "or try a short clip (a few dozen frames).")


_WARNINGS_NOTE = ("; its JSON has `warnings` (a list of strings) when parsing an uploaded file warned (a BVH "
                  "answer: the `Cadence-Warnings` header, the same list as a JSON array), "
                  "e.g. a BVH `Frames:` count the rows disagree with (the rows win)")
_ACCEPTED_NOTE = ("Accepted as a job (Prefer: respond-async); poll Location. With `warnings` when parsing "
                  "an uploaded file warned (the job itself works on the parsed motion)")


def _bvh_headers(op: Operation) -> dict[str, Any]:
    """The headers a BVH answer of ``op`` may carry (OpenAPI ``headers``)."""
    headers: dict[str, Any] = {}
    if op.takes_motion:
        headers[WARNINGS_HEADER] = {"description": "BVH answers: the upload's parser warnings, a JSON array of "
                                                   "strings (only when parsing warned)", "schema": {"type": "string"}}
    if op.name == "retime":
        words = {"method": "`report.method`, the method that ran (lct, harmonic, reparam, resample, identity)",
                 "path": "`report.path`, the path that ran (tile, overlap-add, lct-coefficients, ...)",
                 "cadence": "`report.cadence`: whether steps keep their duration, in words; it starts "
                            "`changed:` when they slow down or speed up (reparam, resample: feet slide)"}
        for name, key in REPORT_HEADERS.items():
            headers[name] = {"description": f"BVH answers: {words[key]}. Printable ASCII, or an RFC 8187 "
                                            "`UTF-8''...` value", "schema": {"type": "string"}}
    return headers


def _responses(op: Operation) -> dict[int | str, dict[str, Any]]:
    note = _WARNINGS_NOTE if op.takes_motion else ""
    ok: dict[str, Any] = {"description": "The result (JSON)" + note}
    if op.name == "retime":
        note += ("; `report` counts frames at the input's rate (`report.fps`: `n_frames_out`, "
                 "`cycle.period_frames`, `loop_period_frames`, the frames `report.cadence` names), "
                 "`frame_rate` (with `fps`) the output's")
    if op.returns_motion:
        ok = {"description": "The result: JSON, or the motion as BVH with Accept: application/x-bvh" + note,
              "content": {JSON: {"schema": {"type": "object"}}, BVH: {"schema": {"type": "string"}}},
              "headers": _bvh_headers(op)}
    else:
        ok["content"] = {JSON: {"schema": {"type": "object"}}}
    return {
        200: ok,
        202: {"description": _ACCEPTED_NOTE if op.takes_motion else
              "Accepted as a job (Prefer: respond-async); poll Location", "model": JobOut},
        429: {"description": "Too many queued jobs (Retry-After)"},
        **PROBLEM_RESPONSES,
    }


for _path, _name, _operation_id in ROUTES:
    _op = OPERATIONS[_name]
    router.add_api_route(
        _path,
        _endpoint(_op),
        methods=["POST"],
        operation_id=_operation_id,
        summary=_op.summary,
        responses=_responses(_op),
        openapi_extra={"requestBody": operation_body(_op.params_model, takes_motion=_op.takes_motion)},
    )


def body_models() -> list[type[BaseModel]]:
    """The params models, read by hand, whose schemas the app adds to the OpenAPI document."""
    return [OPERATIONS[name].params_model for _, name, _ in ROUTES]
