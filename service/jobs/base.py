"""The job contract: one interface, two backends.

``InProcessQueue`` (``service/jobs/inprocess.py``, the default) runs jobs in a
pool of worker processes/threads started and stopped in the app's lifespan.
``CeleryQueue`` (``service/jobs/celery_backend.py``, scale-out) sends them to
Celery workers. Both persist every job in the ``Store`` *before* anything runs,
and both execute the same task function, ``service.jobs.runner.run_job``, which
reads the job row, runs the operation, reports progress through the store and
writes the result. So nothing above this module knows which backend runs, and
``GET /v1/jobs/{id}`` can be answered by any API replica from the store alone.

``persist_queued_job`` (added, not part of the protocol) is the first half of
``submit`` that both backends share: the new job row, written or refused.
"""

from __future__ import annotations

import time
import uuid
from typing import Any, Callable, Protocol, runtime_checkable

from service.errors import ProblemException
from service.store.base import JobRecord, Store

__all__ = ["JobQueue", "QueueFullError", "persist_queued_job"]


class QueueFullError(ProblemException):
    """Too many queued jobs: a 429 problem with ``Retry-After`` (a ``ProblemException``,
    so ``service.errors`` answers it like any other problem without importing the jobs)."""

    def __init__(self, message: str, *, retry_after_s: int = 5) -> None:
        self.retry_after_s = retry_after_s
        super().__init__(429, "Too Many Requests", message, type="queue-full",
                         headers={"Retry-After": str(int(retry_after_s))},
                         retry_after_s=retry_after_s)


@runtime_checkable
class JobQueue(Protocol):
    def submit(self, operation: str, params: dict[str, Any], *, extra: dict[str, Any] | None = None) -> JobRecord:
        """Persist a queued job and hand it to the workers. Raises QueueFullError.
        ``extra`` is kept in the row for the API, never read by the runner
        (``source_name``: an upload's file name, folders dropped; ``warnings``: what its
        parser warned about; the job itself runs on its params alone)."""

    def cancel(self, job_id: str) -> JobRecord | None:
        """Request cancellation; a running job stops at its next progress report."""

    def start(self) -> None:
        """Start workers (lifespan start-up). Marks crash-orphaned jobs interrupted."""

    def stop(self) -> None:
        """Stop workers (lifespan shut-down); queued jobs stay queued in the store."""


def persist_queued_job(
    store: Store,
    operation: str,
    params: dict[str, Any],
    *,
    max_queued: int | None,
    retry_after_s: Callable[[], int],
    extra: dict[str, Any] | None = None,
) -> JobRecord:
    """Write a new ``queued`` job (a fresh id, created now) to ``store``.

    Raises ``QueueFullError`` when ``max_queued`` jobs already wait; its
    ``Retry-After`` is ``retry_after_s()``, asked only then (a backend may
    estimate it from recent run times).
    """
    job = JobRecord(
        job_id=uuid.uuid4().hex,
        operation=operation,
        params=params,
        status="queued",
        created_at=time.time(),
        extra=dict(extra or {}),
    )
    if not store.create_job(job, max_queued=max_queued):
        wait_s = retry_after_s()
        raise QueueFullError(
            f"{max_queued} jobs are already queued; retry in {wait_s} s",
            retry_after_s=wait_s,
        )
    return job
