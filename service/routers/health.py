"""Liveness and readiness. ``/healthz`` never touches the store or a thread, so it
stays fast while jobs keep every core busy; ``/readyz`` asks the store."""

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
    summary="Readiness: the store answers",
    responses={503: {"description": "Not ready (problem+json)"}},
)
async def readyz(request: Request) -> Response:
    store = getattr(request.app.state, "store", None)
    if store is None:
        raise ProblemException(503, "Not ready", "the store is not open", type="not-ready")
    ping = getattr(store, "ping", None) or store.count_motions
    try:
        await run_in_threadpool(ping)
    except Exception as exc:  # any store failure means "not ready", never a 500
        raise ProblemException(503, "Not ready", f"the store does not answer: {type(exc).__name__}: {exc}",
                               type="not-ready") from None
    queue = getattr(request.app.state, "queue", None)
    settings = request.app.state.settings
    return json_response({
        "status": "ready",
        "store": settings.store_backend,
        "queue": settings.queue_backend if queue is not None else None,
    })
