"""Liveness and readiness. ``/healthz`` never touches the store or a thread, so it
stays fast while jobs keep every core busy (and the connection cap of
``service.limits`` lets it through); ``/readyz`` asks the store to touch real
data: ``store.check_ready()`` (the SQLite store checks that its file is still
the one it opened, reads the schema version and the newest motion row, and
commits a no-op write, so a deleted, overwritten, read-only or full store is
"not ready"), or ``ping`` for a store without it."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from ..errors import ProblemException
from ..negotiation import json_response
from ..schemas import Health, Ready

router = APIRouter(tags=["health"])


@router.get("/healthz", operation_id="healthz", response_model=Health, summary="Liveness")
async def healthz() -> Response:
    return json_response({"status": "ok"})


@router.get(
    "/readyz",
    operation_id="readyz",
    response_model=Ready,
    summary="Readiness: the store reads real data and takes a write",
    responses={503: {"description": "Not ready (problem+json)"}},
)
async def readyz(request: Request) -> Response:
    store = getattr(request.app.state, "store", None)
    if store is None:
        raise ProblemException(503, "Not ready", "the store is not open", type="not-ready")
    check = getattr(store, "check_ready", None) or getattr(store, "ping", None) or store.count_motions
    try:
        await run_in_threadpool(check)
    except ProblemException as exc:  # StoreUnavailable (503) / StoreFull (507): not ready either way
        raise ProblemException(503, "Not ready", f"the store is not ready: {exc.detail}", type="not-ready",
                               headers={"Retry-After": "5"}, cause=exc.type) from None
    except Exception as exc:  # any store failure means "not ready", never a 500
        raise ProblemException(503, "Not ready", f"the store does not answer: {type(exc).__name__}: {exc}",
                               type="not-ready", headers={"Retry-After": "5"}) from None
    queue = getattr(request.app.state, "queue", None)
    settings = request.app.state.settings
    return json_response({
        "status": "ready",
        "store": settings.store_backend,
        "queue": settings.queue_backend if queue is not None else None,
    })
