"""The scale-out job queue: Celery workers on a Redis broker, state in the shared Store.

The broker carries only job ids. Everything else — params, status, progress,
cancel flag, result — lives in the Store (PostgreSQL when scaled out), written
*before* the task is sent. So any API replica answers ``GET /v1/jobs/{id}`` for
any job, and the task itself is the same function the in-process queue runs,
``service.jobs.runner.run_job``, idempotent by job id.

Delivery is at least once, and the Store decides who runs what
-------------------------------------------------------------------
* The task is acknowledged *late* (``task_acks_late``), after ``run_job``
  returned; a worker process that dies mid-task has its message rejected back
  to the queue (``task_reject_on_worker_lost``) or, when the whole worker is
  gone, restored by Redis after ``visibility_timeout``. Each worker reserves one
  message at a time (``worker_prefetch_multiplier=1``), so a dying worker strands
  at most the job it runs.
* A claim in the store carries a **lease** that a heartbeat thread in the task
  extends every ``lease_s / 3`` (and every progress report extends too). When a
  worker is SIGKILLed its lease runs out; then either a redelivered message finds
  the job ``running`` with an expired lease and takes it over
  (``PostgresStore.reclaim_job``, atomic), or a *lease reaper* — a thread in
  every worker and every API replica — moves it back to ``queued`` and sends a
  new task (``PostgresStore.requeue_expired``: each expired job goes to one
  reaper only). The reaper is what bounds recovery by the lease (seconds), not
  by Redis' visibility timeout (an hour by default).
* A message for a job that is terminal, or running under a live lease, is a
  duplicate: it is acknowledged and does nothing. ``finish_job`` lets only the
  first finisher store a result, so a job re-run after a takeover still has
  exactly one result.
* A job whose worker keeps dying (``job_max_attempts`` claims) becomes
  ``interrupted`` rather than killing workers forever.

Cancel: ``request_cancel`` in the store (queued → cancelled at once; running →
flag read by the runner at its next progress report, wherever it runs), plus a
``revoke`` broadcast so a queued message does not even occupy a worker.

No module-level Celery app: ``create_celery_app(settings)`` builds one (tests
build several in one process). ``cadence worker`` (``service.worker.main``)
builds its own, and ``service.worker`` offers a lazy ``app`` attribute only for
``celery -A service.worker inspect ...``.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from typing import TYPE_CHECKING, Any, Callable

from celery import Celery

from service.store.base import TERMINAL_STATUSES, JobRecord, Store

from .base import QueueFullError, persist_queued_job
from .runner import run_job

if TYPE_CHECKING:
    from service.settings import Settings

__all__ = [
    "TASK_NAME",
    "QUEUE_NAME",
    "CeleryQueue",
    "BrokerUnavailableError",
    "celery_config",
    "create_celery_app",
    "execute_task",
    "LeaseReaper",
    "open_worker_store",
]

log = logging.getLogger("cadence.jobs.celery")

TASK_NAME = "cadence.run_job"
QUEUE_NAME = "cadence"


def lease_s_of(settings: Settings) -> float:
    return settings.job_lease_s


def celery_config(settings: Settings) -> dict[str, Any]:
    """The Celery configuration the settings imply (broker, at-least-once delivery)."""
    return {
        "broker_url": settings.broker_url,
        "broker_connection_retry_on_startup": True,
        # Redis redelivers an unacknowledged message after this; the lease reaper
        # usually recovers a dead worker's job much sooner.
        "broker_transport_options": {
            "visibility_timeout": settings.broker_visibility_timeout_s,
        },
        "task_acks_late": True,
        "task_reject_on_worker_lost": True,
        "worker_prefetch_multiplier": 1,
        # Results live in the Store; Celery's result backend is not used.
        "task_ignore_result": True,
        "result_backend": None,
        "task_serializer": "json",
        "accept_content": ["json"],
        "task_default_queue": QUEUE_NAME,
        "worker_send_task_events": False,
        "worker_disable_rate_limits": True,
        "worker_hijack_root_logger": False,
    }


def open_worker_store(settings: Settings) -> Store:
    """Open the store a worker process uses (its own connections, its own lease)."""
    if settings.store_backend == "postgres":
        from service.store.postgres import PostgresStore

        return PostgresStore(
            settings.database_url,
            lease_s=lease_s_of(settings),
            pool_size=settings.database_pool_size,
        )
    from service.store import open_store

    return open_store(settings)


class _ProcessStore:
    """One store per process: a forked pool child must not use its parent's connections."""

    def __init__(self, opener: Callable[[], Store]) -> None:
        self._opener = opener
        self._lock = threading.Lock()
        self._pid: int | None = None
        self._store: Store | None = None

    def get(self) -> Store:
        if self._pid is not None and self._pid != os.getpid():
            # A forked child: the inherited store (its pool, its sockets) belongs to
            # the parent, and so may the inherited lock (held by a parent thread
            # that does not exist here). Leave both alone; open our own.
            self._lock, self._store, self._pid = threading.Lock(), None, None
        with self._lock:
            if self._store is None:
                self._store, self._pid = self._opener(), os.getpid()
            return self._store

    def close(self) -> None:
        with self._lock:
            if self._store is not None and self._pid == os.getpid():
                self._store.close()
            self._store = None


class _Heartbeat:
    """A thread that extends the lease of ``job_id`` every ``period_s`` while the job runs."""

    def __init__(self, store: Store, job_id: str, worker: str, period_s: float) -> None:
        self._store, self._job_id, self._worker, self._period_s = store, job_id, worker, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"cadence-heartbeat-{job_id[:8]}", daemon=True)

    def _run(self) -> None:
        beat = getattr(self._store, "heartbeat", None)
        if beat is None:  # a store without leases (SQLite): nothing to extend
            return
        while not self._stop.wait(self._period_s):
            try:
                if not beat(self._job_id, self._worker):
                    return  # finished, cancelled, or taken over: stop beating
            except Exception:  # a database hiccup: the next beat may succeed
                log.warning("heartbeat for job %s failed", self._job_id, exc_info=True)

    def __enter__(self) -> "_Heartbeat":
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def execute_task(store: Store, job_id: str, *, worker: str, lease_s: float, settings: Settings | None = None,
                 max_attempts: int | None = None) -> str | None:
    """What one delivery of the task does; returns the status written (None: nothing to do).

    Claims the job (queued → running), or takes over a running one whose lease
    expired, then runs ``run_job`` under a heartbeat (``settings``: the worker's,
    so operations check this deployment's limits). Every other case — unknown,
    terminal, running under a live lease elsewhere — is a duplicate delivery.
    """
    # The common case first: a queued job, claimed in one UPDATE.
    if store.claim_job(worker, job_id) is not None:
        with _Heartbeat(store, job_id, worker, period_s=lease_s / 3.0):
            return run_job(store, job_id, worker=worker, settings=settings)
    job = store.get_job(job_id)
    if job is None or job.status in TERMINAL_STATUSES or job.status == "queued":
        return None  # unknown, finished, or claimed-and-requeued meanwhile (its new message runs it)
    if job.worker != worker:
        reclaim = getattr(store, "reclaim_job", None)
        if reclaim is None or reclaim(job_id, worker, max_attempts=max_attempts) is None:
            log.info("job %s is running on %s under a live lease; duplicate delivery ignored", job_id, job.worker)
            return None
        log.warning("job %s: lease of %s expired; taken over by %s", job_id, job.worker, worker)
    with _Heartbeat(store, job_id, worker, period_s=lease_s / 3.0):
        return run_job(store, job_id, worker=worker, settings=settings)


class LeaseReaper:
    """Every ``interval_s``: running jobs with an expired lease go back to the queue.

    ``requeue_expired`` hands each expired job to one caller only, so any number
    of reapers (one per worker, one per API replica) can run at once; each re-sends
    a task for the jobs it got. Also purges finished jobs past ``retention_s``.
    """

    def __init__(
        self,
        store_of: Callable[[], Store],
        send: Callable[[str], None],
        *,
        interval_s: float,
        max_attempts: int,
        retention_s: float | None = None,
        purge_every_s: float = 600.0,
    ) -> None:
        self._store_of, self._send = store_of, send
        self.interval_s, self.max_attempts = interval_s, max_attempts
        self.retention_s, self.purge_every_s = retention_s, purge_every_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def reap_once(self) -> list[str]:
        store = self._store_of()
        requeue = getattr(store, "requeue_expired", None)
        if requeue is None:
            return []
        job_ids = requeue(max_attempts=self.max_attempts)
        for job_id in job_ids:
            log.warning("job %s: its worker's lease expired; re-queued", job_id)
            try:
                self._send(job_id)
            except Exception:  # the broker is down; Redis' own redelivery still covers the job
                log.exception("could not re-send job %s", job_id)
        return job_ids

    def _run(self) -> None:
        last_purge = -float("inf")
        while not self._stop.wait(self.interval_s):
            try:
                self.reap_once()
                if self.retention_s and time.monotonic() - last_purge > self.purge_every_s:
                    last_purge = time.monotonic()
                    self._store_of().purge(older_than=time.time() - float(self.retention_s))
            except Exception:
                log.warning("lease reaper: store unavailable", exc_info=True)

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="cadence-lease-reaper", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._thread = None


def _sender(app: Celery) -> Callable[[str], None]:
    def send(job_id: str) -> None:
        # task_id = job_id: a revoke by job id reaches every copy of the message.
        app.send_task(TASK_NAME, args=[job_id], task_id=job_id, queue=QUEUE_NAME)

    return send


def create_celery_app(settings: Settings, *, store_opener: Callable[[], Store] | None = None) -> Celery:
    """A Celery app for ``settings``, with the ``cadence.run_job`` task registered.

    ``store_opener`` opens the store a worker process runs jobs on (default:
    ``open_worker_store(settings)``); it is called once per process, lazily.
    """
    app = Celery("cadence", set_as_current=False)
    app.conf.update(celery_config(settings))
    lease_s = lease_s_of(settings)
    max_attempts = settings.job_max_attempts
    stores = _ProcessStore(store_opener or (lambda: open_worker_store(settings)))
    app.cadence_stores = stores  # type: ignore[attr-defined]  # for the worker's reaper and shutdown
    app.cadence_settings = settings  # type: ignore[attr-defined]

    @app.task(name=TASK_NAME, bind=True, acks_late=True, reject_on_worker_lost=True, ignore_result=True)
    def run_job_task(self: Any, job_id: str) -> str | None:
        # hostname:pid names the executing process; a respawned pool child gets a new name.
        worker = f"{self.request.hostname or socket.gethostname()}:{os.getpid()}"
        return execute_task(stores.get(), job_id, worker=worker, lease_s=lease_s, settings=settings,
                            max_attempts=max_attempts)

    return app


class BrokerUnavailableError(QueueFullError):
    """The broker refused the task; the job was marked failed. Retry later (a 429 with Retry-After)."""


class CeleryQueue:
    """``JobQueue`` that persists jobs in ``store`` and sends their ids to Celery workers.

    ``start`` runs a lease reaper in this process (never
    ``requeue_or_interrupt_running``: other replicas' workers are running jobs).
    """

    def __init__(self, settings: Settings, store: Store, *, app: Celery | None = None) -> None:
        self.settings = settings
        self.store = store
        self.app = app if app is not None else create_celery_app(settings)
        self.max_queued = settings.max_queued_jobs
        self.retry_after_s = settings.retry_after_s
        self._send = _sender(self.app)
        lease_s = lease_s_of(settings)
        self._reaper = LeaseReaper(
            lambda: self.store,
            self._send,
            interval_s=lease_s / 2.0,
            max_attempts=settings.job_max_attempts,
            retention_s=settings.retention_s,
        )

    # -- JobQueue ---------------------------------------------------------------
    def submit(self, operation: str, params: dict[str, Any], *,
               extra: dict[str, Any] | None = None) -> JobRecord:
        job = persist_queued_job(
            self.store, operation, params, extra=extra, max_queued=self.max_queued,
            retry_after_s=lambda: self.retry_after_s,
        )
        try:
            self._send(job.job_id)
        except Exception as exc:
            # No message, no worker will ever run it: do not leave it "queued".
            log.exception("broker refused job %s", job.job_id)
            self.store.finish_job(job.job_id, status="failed", error={
                "type": "urn:cadence:problem:broker-unavailable", "title": "Broker unavailable", "status": 503,
                "detail": f"the job could not be sent to the workers ({type(exc).__name__}); submit it again",
            })
            raise BrokerUnavailableError(
                f"the job broker is unavailable ({type(exc).__name__}); retry in {self.retry_after_s} s",
                retry_after_s=self.retry_after_s,
            ) from exc
        return self.store.get_job(job.job_id) or job

    def cancel(self, job_id: str) -> JobRecord | None:
        job = self.store.request_cancel(job_id)
        if job is not None and job.status == "cancelled" and job.started_at is None:
            # It was still queued: drop its message too, so it never takes a worker slot.
            try:
                self.app.control.revoke(job_id)
            except Exception:  # harmless: the worker would find it cancelled in the store
                log.warning("revoke of job %s failed", job_id, exc_info=True)
        return job

    def start(self) -> None:
        self._reaper.start()

    def stop(self) -> None:
        self._reaper.stop()
        self.app.close()

    # -- introspection (tests) ----------------------------------------------------
    def reap_once(self) -> list[str]:
        return self._reaper.reap_once()
