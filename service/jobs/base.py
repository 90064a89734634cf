"""The job contract: one interface, two backends.

``InProcessQueue`` (``service/jobs/inprocess.py``, the default) runs jobs in a
pool of worker processes/threads started and stopped in the app's lifespan.
``CeleryQueue`` (``service/jobs/celery_backend.py``, scale-out) sends them to
Celery workers. Both persist every job in the ``Store`` *before* anything runs,
and both execute the same task function, ``service.jobs.runner.run_job``, which
reads the job row, runs the operation, reports progress through the store and
writes the result. So nothing above this module knows which backend runs, and
``GET /v1/jobs/{id}`` can be answered by any API replica from the store alone.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from service.store.base import JobRecord

__all__ = ["JobQueue", "QueueFullError"]


class QueueFullError(RuntimeError):
    """Too many queued jobs; the API answers 429 with ``Retry-After``."""

    def __init__(self, message: str, *, retry_after_s: int = 5) -> None:
        self.retry_after_s = retry_after_s
        super().__init__(message)


@runtime_checkable
class JobQueue(Protocol):
    def submit(self, operation: str, params: dict[str, Any]) -> JobRecord:
        """Persist a queued job and hand it to the workers. Raises QueueFullError."""

    def cancel(self, job_id: str) -> JobRecord | None:
        """Request cancellation; a running job stops at its next progress report."""

    def start(self) -> None:
        """Start workers (lifespan start-up). Marks crash-orphaned jobs interrupted."""

    def stop(self) -> None:
        """Stop workers (lifespan shut-down); queued jobs stay queued in the store."""
