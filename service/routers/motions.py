"""``/v1/motions``: upload (content-addressed), list, fetch (JSON or BVH), release, delete."""

from __future__ import annotations

import uuid

import anyio.to_thread
from fastapi import APIRouter, Query, Request
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

import orjson

from motioncore import motion_from_json

from ..analysis_cache import analyse_upload
from ..dependencies import AnalysisCacheDep, SettingsDep, StoreDep
from ..errors import PROBLEM_RESPONSES, LimitExceeded, NotFound, ProblemException
from ..motion_input import MAX_NAME_LENGTH, motion_name, read_motion_request, stored_motion
from ..negotiation import BVH, JSON, bvh_text, choose, content_disposition, json_response, vary_on_accept
from ..schemas import MotionJSON, MotionList, MotionSummary, motion_upload_body

router = APIRouter(prefix="/v1/motions", tags=["motions"])

# What motion_name accepts, as the schema can say it: a non-blank character
# somewhere, and no control characters (C0 and DEL).
_NAME_PATTERN = r"^[^\x00-\x1f\x7f]*[^\x00-\x1f\x7f\s][^\x00-\x1f\x7f]*$"
# A holder's name: visible ASCII, no spaces (it travels in a query string and a log line).
HOLDER_PATTERN = r"^[!-~]+$"
MAX_HOLDER_LENGTH = 200
HOLDER_DOC = ("Who holds the stored motion, for `POST /v1/motions/{id}/release?holder=…` later: any name "
              "of 1 to 200 visible ASCII characters, no spaces (e.g. one per client or per run). "
              "Default: a name of this upload's own (`upload-…`). A holder holds a motion once, so "
              "uploading it again under the same name adds no hold. The answer says it as `holder`.")


@router.post(
    "",
    operation_id="uploadMotion",
    status_code=201,
    response_model=MotionSummary,
    summary="Store a motion (BVH file, BVH body or JSON form); the same motion twice gives the same id",
    responses={200: {"description": "Already stored: the existing motion's summary", "model": MotionSummary},
               **PROBLEM_RESPONSES},
    openapi_extra={"requestBody": motion_upload_body()},
)
async def upload_motion(
    request: Request, settings: SettingsDep, store: StoreDep, cache: AnalysisCacheDep,
    # The constraints are documented here and checked by motion_name (its 422 says why).
    name: str | None = Query(None, json_schema_extra={"minLength": 1, "maxLength": MAX_NAME_LENGTH,
                                                      "pattern": _NAME_PATTERN},
                             description="A name to list the motion by (default: the uploaded "
                             "file's name). Kept from the first upload of the same motion. 1 to 255 "
                             "characters, not all blank, no control characters."),
    holder: str | None = Query(None, min_length=1, max_length=MAX_HOLDER_LENGTH, pattern=HOLDER_PATTERN,
                               description=HOLDER_DOC),
    analyse: bool = Query(False, description="Also build the motion's retime analysis now (method auto, no "
                          "groups) and keep it for later retimes of any length (CADENCE_ANALYSIS_CACHE_MB); "
                          "the answer then has `analysis`. Otherwise the first retime builds it."),
) -> Response:
    explicit = motion_name(name, None) if name is not None else None  # before parsing the upload
    incoming = await read_motion_request(request, settings, bare_motion=True)
    if incoming.motion is None:
        raise ProblemException(
            422, "Invalid request", "send a motion: a multipart 'file', a BVH body, or its JSON form",
            type="validation", field="file")
    label = explicit if explicit is not None else motion_name(None, incoming.filename)
    # No holder named: one of this upload's own, handed back (release it by that name).
    held_by = holder if holder is not None else f"upload-{uuid.uuid4().hex}"

    def save() -> tuple[dict, bool]:
        record = stored_motion(incoming.motion, name=label)
        existing = store.get_motion_summary(record.motion_id)
        # Found: held by this holder too (Store.hold_motion, which sends no payload,
        # so a nearly full disk does not refuse it), so a cancelled batch that
        # stored the same motion cannot delete it from under this client.
        if existing is not None and store.hold_motion(record.motion_id, held_by):
            return existing, False
        # Absent (or deleted since the read): stored now; put_motion still holds
        # it for this holder if another request stores it first.
        if store.count_motions() >= settings.max_stored_motions:
            raise LimitExceeded(
                f"the store already holds {settings.max_stored_motions} motions (CADENCE_MAX_STORED_MOTIONS); "
                "delete some first", limit_name="max_stored_motions", limit=settings.max_stored_motions)
        created = store.put_motion(record, holder=held_by)
        return record.summary, created

    # Analysed before it is stored: a motion the core cannot analyse is a 422 and stays out.
    extra = {"analysis": await anyio.to_thread.run_sync(
        analyse_upload, cache, incoming.motion, limiter=getattr(request.app.state, "compute_limiter", None),
    )} if analyse else {}
    summary, created = await run_in_threadpool(save)
    return json_response({**summary, "warnings": incoming.warnings, "holder": held_by, **extra},
                         status_code=201 if created else 200,
                         headers={"Location": f"/v1/motions/{summary['id']}"})


@router.get("", operation_id="listMotions", response_model=MotionList, summary="Stored motions, newest first",
            responses={422: PROBLEM_RESPONSES[422]})
def list_motions(
    store: StoreDep,
    limit: int = Query(50, ge=1, le=1000),
    offset: int = Query(0, ge=0, le=10**9),
) -> Response:
    page, total = store.list_motions(limit=limit, offset=offset)
    return json_response({"items": [m.summary for m in page], "total": total, "limit": limit, "offset": offset})


@router.get(
    "/{motion_id}",
    operation_id="getMotion",
    summary="One stored motion: its JSON form, or BVH with Accept: application/x-bvh",
    response_model=MotionJSON,
    responses={200: {"content": {BVH: {"schema": {"type": "string"}}}}, **PROBLEM_RESPONSES},
)
def get_motion(motion_id: str, request: Request, store: StoreDep) -> Response:
    media = choose(request, [JSON, BVH])
    stored = store.get_motion(motion_id)
    if stored is None:
        raise NotFound(f"no stored motion with id {motion_id!r}", motion_id=motion_id)
    # The id is a hash of the content, so it is a strong validator of each form.
    etag = f'"{motion_id}-{"bvh" if media == BVH else "json"}"'
    headers = vary_on_accept({"ETag": etag})
    if etag in [t.strip() for t in request.headers.get("if-none-match", "").split(",")]:
        return Response(status_code=304, headers=headers)
    if media == BVH:
        motion = motion_from_json(orjson.loads(stored.payload))
        return Response(bvh_text(motion).encode(), media_type=BVH,
                        headers={**headers, "Content-Disposition": _attachment(stored.summary, motion_id)})
    # The stored payload is already the canonical JSON form: send it as it is.
    return Response(stored.payload, media_type=JSON, headers=headers)


@router.delete("/{motion_id}", operation_id="deleteMotion", status_code=204, summary="Delete a stored motion",
               responses={404: PROBLEM_RESPONSES[404]})
def delete_motion(motion_id: str, store: StoreDep) -> Response:
    if not store.delete_motion(motion_id):
        raise NotFound(f"no stored motion with id {motion_id!r}", motion_id=motion_id)
    return Response(status_code=204)


class MotionRelease(BaseModel):
    """What a release did: ``released`` when the holder held the motion, ``deleted``
    when that was the last hold."""

    id: str
    holder: str = Field(description="The holder that released.")
    released: bool = Field(description="True: this holder held the motion and now does not; false: it held "
                           "none (it released before, or never held it), and nothing changed.")
    deleted: bool = Field(description="True: this was the last hold and the motion is gone; false: "
                          "another holder (an upload or a batch job) still holds it, and it stays.")
    holds_left: int = Field(description="How many holders still hold the motion.")


@router.post(
    "/{motion_id}/release",
    operation_id="releaseMotion",
    response_model=MotionRelease,
    summary="Give up a holder's hold on a stored motion; deleted only when nothing else holds it",
    description="A stored motion is held by named holders. An upload holds it for its `holder` "
    "parameter (or for a name of its own, `upload-…`, when none is given); the upload's answer says "
    "which, as `holder`. A batch job holds each output it stores or finds stored for `job:<job id>`. "
    "A holder holds a motion once however often it uploads or stores "
    "it (the store is keyed by content), so a retried upload or a batch job run again after its lease "
    "expired adds no hold.\n\n"
    "A release gives up `holder`'s hold, and the motion is deleted only with the last hold, so a client "
    "that cleans up after itself never deletes what another client holds. It is idempotent: releasing "
    "again (a retried request) changes nothing and answers `released: false`. A store migrated from a "
    "version that counted holds names each counted hold `legacy-1`, `legacy-2`, …. "
    "`DELETE /v1/motions/{id}` deletes the motion whoever holds it.",
    responses={404: PROBLEM_RESPONSES[404], 422: PROBLEM_RESPONSES[422]},
)
def release_motion(
    motion_id: str, store: StoreDep,
    holder: str = Query(..., min_length=1, max_length=MAX_HOLDER_LENGTH, pattern=HOLDER_PATTERN,
                        description="Whose hold to give up: the `holder` an upload answered, or a batch "
                        "job's `job:<job id>`."),
) -> MotionRelease:
    if store.get_motion_summary(motion_id) is None:
        raise NotFound(f"no stored motion with id {motion_id!r}", motion_id=motion_id)
    outcome = store.release_motion(motion_id, holder)
    return MotionRelease(id=motion_id, holder=holder, released=outcome.released, deleted=outcome.deleted,
                         holds_left=outcome.holds_left)


def _attachment(summary: dict, motion_id: str) -> str:
    """``Content-Disposition`` for a BVH download: the stored name's stem, else the id."""
    name = summary.get("name") or ""
    stem = name[:-4] if name.lower().endswith(".bvh") else name
    return content_disposition(f"{stem}.bvh" if stem else None, fallback=f"{motion_id}.bvh")
