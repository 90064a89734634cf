"""Job queues: one contract (``service.jobs.base.JobQueue``), two backends.

``create_queue(settings, store)`` picks the backend from
``settings.queue_backend``: ``"inprocess"`` (the embedded default,
``service/jobs/inprocess.py``) or ``"celery"`` (scale-out,
``service/jobs/celery_backend.py``, imported only when chosen, so the default
never needs Celery installed). Both persist jobs in the Store and run the same
task function, ``service.jobs.runner.run_job``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from service.store.base import Store

from .base import JobQueue, QueueFullError

if TYPE_CHECKING:
    from service.settings import Settings

__all__ = ["create_queue", "JobQueue", "QueueFullError"]


def create_queue(settings: Settings, store: Store) -> JobQueue:
    """The job queue ``settings.queue_backend`` names, on ``store`` (not started)."""
    backend = settings.queue_backend
    if backend == "inprocess":
        from .inprocess import InProcessQueue

        return InProcessQueue.from_settings(settings, store)
    if backend == "celery":
        try:
            from .celery_backend import CeleryQueue
        except ImportError as exc:
            raise RuntimeError(
                f"queue_backend 'celery' needs the scale extra (pip install 'cadence[scale]'): {exc}"
            ) from exc
        return CeleryQueue(settings, store)
    raise ValueError(f"unknown queue_backend {backend!r}; expected 'inprocess' or 'celery'")
