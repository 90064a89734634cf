"""The embedded job queue: persisted in the Store, bounded, run by worker processes.

Why processes, and why each one claims from the store
-----------------------------------------------------
Operations are CPU-bound NumPy/SciPy work with long pure-Python stretches; in a
thread of the API process they would hold the GIL and stall the event loop.
So ``workers`` *spawned* processes (spawn, not fork: the API process has
threads and open SQLite connections that must not be copied) each open their
own Store and loop on ``store.claim_job`` — an atomic UPDATE, so no two take the
same job — then call ``service.jobs.runner.run_job``, the same task function
the Celery backend runs. The API process only inserts rows and reads them.
Workers run at a lower CPU priority (``nice`` +10: a weight of about a tenth
of the API's), so when both cores are busy with jobs, a request to the API
still gets the CPU at once, while jobs lose almost nothing when the API idles.

The queue *is* the ``jobs`` table: ``submit`` inserts a queued row (bounded by
``max_queued``: past it ``QueueFullError`` → 429 + Retry-After) and wakes a
worker through a semaphore; idle workers also poll every ``poll_s``, so a
restart loses no queued job — the new workers simply claim it.

A job running when the process died
-----------------------------------
It becomes ``interrupted`` at the next ``start`` (a job whose cancel was
requested becomes ``cancelled``), and is *not* re-run: the job itself may be
what killed the process (a huge input, out of memory), and re-running it at
every start would be a crash loop. Its error says to submit it again. A worker
process that dies while the API lives is noticed by the supervisor thread
within a second: its job becomes ``interrupted`` and a fresh worker replaces it.
A worker whose API process was killed ends itself within a second (it watches
its parent's pid), so no orphan goes on claiming jobs for nobody.
Worker names carry the host and the API's pid, so a second ``cadence serve``
on the same data directory does not interrupt the jobs of a first one that is
still alive.
(The Celery backend, by contrast, re-runs such a job on another worker:
at-least-once delivery is what a distributed queue is for.)

Cancel: a queued job becomes ``cancelled`` at once in the store; a running one
gets ``cancel_requested`` and its runner stops at the next progress report.

``mode="thread"`` runs the same loop in threads of this process instead; it is
for stores that cannot be reopened from another process (test doubles).
"""

from __future__ import annotations

import functools
import logging
import math
import multiprocessing
import os
import signal
import socket
import threading
import time
import uuid
from typing import Any, Callable, Literal

from service.fields import attributes
from service.settings import Settings
from service.store.base import JobRecord, Store, worker_died_error

from .base import persist_queued_job
from .runner import run_job

__all__ = ["InProcessQueue", "open_store_from_settings"]

log = logging.getLogger("cadence.jobs")

StoreOpener = Callable[[], Store]


def open_store_from_settings(settings: Settings) -> Store:
    """Open the store the settings describe (in a worker process)."""
    from service.store import create_store

    return create_store(settings)


def _worker_loop(
    store: Store,
    name: str,
    wake: Any,
    stop: Any,
    poll_s: float,
    settings: Settings | None = None,
) -> None:
    failures = 0
    while not stop.is_set():
        try:
            job = store.claim_job(name)
            failures = 0
        except Exception as exc:  # the store failing (locked, read-only, full, gone): retry later
            failures += 1
            if failures == 1 or failures % 100 == 0:  # once, then now and then: not a log line per poll
                log.warning("worker %s: claim failed (%d time(s) in a row): %s", name, failures, exc)
            # Back off up to 30 s while it keeps failing; queued jobs stay queued meanwhile.
            wake.acquire(timeout=min(30.0, poll_s * 2 ** min(failures, 6)))
            continue
        if job is None:
            wake.acquire(timeout=poll_s)
            continue
        try:
            run_job(store, job.job_id, worker=name, settings=settings)
        except Exception:  # the runner stores failures itself; this is the store failing
            log.exception("worker %s: job %s crashed the runner", name, job.job_id)


def _process_main(opener: StoreOpener, name: str, wake: Any, stop: Any, poll_s: float, niceness: int,
                  settings: Settings | None = None, parent_pid: int | None = None) -> None:
    """Entry point of one spawned worker process."""
    # Ctrl-C in a terminal reaches the whole process group; the parent stops us
    # through ``stop`` instead, so a job is never torn in half by SIGINT.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if niceness:
        try:
            os.nice(niceness)
        except OSError:
            pass
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {name} %(levelname)s %(message)s")
    # The pid comes from the parent: if it died while we were starting, our
    # getppid() would already be the reaper's.
    _exit_with_parent(parent_pid if parent_pid is not None else os.getppid())
    store = opener()
    try:
        _worker_loop(store, name, wake, stop, poll_s, settings)
    finally:
        store.close()


def _exit_with_parent(parent_pid: int, check_s: float = 1.0) -> None:
    """End this worker process when the API process that spawned it is gone.

    A SIGKILLed (or crashed) API does not take its children with it; an orphan
    worker would go on claiming jobs for nobody. A watchdog thread checks the
    parent pid every ``check_s`` and exits at once: the job it was running
    stays ``running`` under this worker's name and becomes ``interrupted`` at
    the next start, like any job running at a crash.
    """

    def watch() -> None:
        if os.getppid() != parent_pid:
            os._exit(3)
        while True:
            time.sleep(check_s)
            if os.getppid() != parent_pid:
                os._exit(3)

    threading.Thread(target=watch, name="cadence-parent-watchdog", daemon=True).start()


def _owner_alive(worker: str) -> bool:
    """Whether ``worker`` (``inproc-<host>-<api pid>-<tag>-w<n>``) belongs to a
    live API process on this host other than this one."""
    prefix = f"inproc-{socket.gethostname()}-"
    if not worker.startswith(prefix):
        return False
    pid_text = worker[len(prefix):].split("-", 1)[0]
    if not pid_text.isdigit() or int(pid_text) == os.getpid():
        return False
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


class InProcessQueue:
    """``JobQueue`` on the Store, with ``workers`` worker processes (or threads).

    Parameters
    ----------
    store : the API's Store (submit, cancel and start-up recovery use it).
    store_opener : a picklable zero-argument callable opening the same store in
        a worker process (required for ``mode="process"``).
    workers : worker count; 0 queues jobs that never run (useful in tests).
    max_queued : queued jobs past which ``submit`` raises ``QueueFullError``.
    retry_after_s : the Retry-After the 429 suggests before any job finished
        (then: the median run time of recent jobs over the worker count), s.
    poll_s : how often an idle worker looks for work without being woken, s.
    stop_timeout_s : how long ``stop`` waits for running jobs before it ends
        the workers (their jobs then become ``interrupted``), s.
    niceness : CPU priority offset of worker processes (higher = lower priority).
    settings : the server's Settings (picklable), handed to ``run_job`` for the
        operations' limits.
    """

    def __init__(
        self,
        store: Store,
        *,
        store_opener: StoreOpener | None = None,
        workers: int = 2,
        max_queued: int | None = 1000,
        retry_after_s: int = 5,
        poll_s: float = 0.5,
        stop_timeout_s: float = 10.0,
        niceness: int = 10,
        mode: Literal["process", "thread"] = "process",
        retention_s: float | None = None,
        settings: Settings | None = None,
    ) -> None:
        if workers < 0:
            raise ValueError(f"workers must be ≥ 0, got {workers}")
        if mode not in ("process", "thread"):
            raise ValueError(f"mode must be 'process' or 'thread', got {mode!r}")
        if mode == "process" and workers > 0 and store_opener is None:
            raise ValueError("mode='process' needs a store_opener to open the store in each worker")
        self.store = store
        self.store_opener = store_opener
        self.n_workers = workers
        self.max_queued = max_queued
        self.retry_after_s = retry_after_s
        self.poll_s = poll_s
        self.stop_timeout_s = stop_timeout_s
        self.niceness = niceness
        self.mode = mode
        self.retention_s = retention_s
        self.settings = settings
        self._prefix = f"inproc-{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self._ctx = multiprocessing.get_context("spawn")
        self._wake: Any = None
        self._stop: Any = None
        self._workers: dict[str, Any] = {}  # name -> Process | Thread
        self._supervisor: threading.Thread | None = None
        self._supervisor_stop = threading.Event()
        self._serial = 0
        self._lock = threading.Lock()

    @classmethod
    def from_settings(cls, settings: Settings, store: Store) -> "InProcessQueue":
        return cls(
            store,
            store_opener=functools.partial(open_store_from_settings, settings),
            settings=settings,
            **attributes(settings, "workers", "retry_after_s", "retention_s", max_queued="max_queued_jobs",
                         poll_s="job_poll_s", stop_timeout_s="job_stop_timeout_s", mode="job_worker_mode"),
        )

    # -- JobQueue ---------------------------------------------------------------
    def submit(self, operation: str, params: dict[str, Any], *,
               extra: dict[str, Any] | None = None) -> JobRecord:
        job = persist_queued_job(
            self.store, operation, params, extra=extra, max_queued=self.max_queued,
            retry_after_s=self._retry_after_s,
        )
        if self._wake is not None:
            self._wake.release()
        return self.store.get_job(job.job_id) or job

    def cancel(self, job_id: str) -> JobRecord | None:
        # Queued: cancelled at once. Running: the flag is read by the worker's
        # next progress report (update_progress returns False), wherever it runs.
        return self.store.request_cancel(job_id)

    def start(self) -> None:
        recovered = self._recover_orphans()
        if recovered:
            log.warning("%d job(s) left running by a previous run are now interrupted", recovered)
        if self.retention_s:
            self._purge()
        if self.mode == "process":
            self._wake, self._stop = self._ctx.Semaphore(0), self._ctx.Event()
        else:
            self._wake, self._stop = threading.Semaphore(0), threading.Event()
        for _ in range(self.n_workers):
            self._spawn()
        self._supervisor_stop.clear()
        self._supervisor = threading.Thread(target=self._supervise, name="cadence-jobs-supervisor", daemon=True)
        self._supervisor.start()

    def stop(self) -> None:
        if self._stop is None:
            return
        self._supervisor_stop.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout=5)
        self._stop.set()
        for _ in self._workers:
            self._wake.release()
        deadline = time.monotonic() + self.stop_timeout_s
        for worker in self._workers.values():
            worker.join(timeout=max(0.0, deadline - time.monotonic()))
        for name, worker in self._workers.items():
            if worker.is_alive() and self.mode == "process":
                log.warning("worker %s still busy after %.1f s; ending it", name, self.stop_timeout_s)
                worker.terminate()
                worker.join(timeout=5)
                if worker.is_alive():
                    worker.kill()
                    worker.join(timeout=5)
            if not worker.is_alive():
                self.store.requeue_or_interrupt_running(worker=name)
        self._workers.clear()
        self._stop = self._wake = None

    def _retry_after_s(self) -> int:
        """When a queue place should free up: the median run time of the last
        finished jobs over the worker count (1–60 s); ``retry_after_s`` when
        there is no history (or no worker)."""
        if self.n_workers == 0:
            return self.retry_after_s
        try:
            recent, _ = self.store.list_jobs(limit=20, offset=0, status="succeeded")
        except Exception:
            return self.retry_after_s
        durations = sorted(j.finished_at - j.started_at for j in recent
                           if j.finished_at is not None and j.started_at is not None)
        if not durations:
            return self.retry_after_s
        median_s = durations[len(durations) // 2]
        return int(min(60, max(1, math.ceil(median_s / self.n_workers))))

    def _recover_orphans(self) -> int:
        """Mark the jobs of dead workers interrupted; return how many.

        A job is left alone only when its worker belongs to another API process
        that is alive on this host (two ``cadence serve`` on one data dir). Our
        own pid counts as dead: in a container the restarted server is pid 1
        again.
        """
        running, _ = self.store.list_jobs(limit=100_000, offset=0, status="running")
        n_recovered = 0
        for worker in sorted({j.worker for j in running if j.worker is not None}):
            if not _owner_alive(worker):
                n_recovered += self.store.requeue_or_interrupt_running(worker=worker)
        return n_recovered

    # -- introspection (tests, /readyz) -----------------------------------------
    @property
    def worker_names(self) -> list[str]:
        return list(self._workers)

    def worker_pids(self) -> dict[str, int | None]:
        return {n: getattr(w, "pid", None) for n, w in self._workers.items()}

    # -- internals ----------------------------------------------------------------
    def _spawn(self) -> None:
        with self._lock:
            self._serial += 1
            name = f"{self._prefix}-w{self._serial}"
        if self.mode == "process":
            worker: Any = self._ctx.Process(
                target=_process_main,
                args=(self.store_opener, name, self._wake, self._stop, self.poll_s, self.niceness, self.settings,
                      os.getpid()),
                name=name,
                daemon=True,
            )
        else:
            worker = threading.Thread(
                target=_worker_loop,
                args=(self.store, name, self._wake, self._stop, self.poll_s, self.settings),
                name=name,
                daemon=True,
            )
        worker.start()
        self._workers[name] = worker

    def _supervise(self) -> None:
        last_purge = time.monotonic()
        while not self._supervisor_stop.wait(1.0):
            for name, worker in list(self._workers.items()):
                if worker.is_alive():
                    continue
                log.error("worker %s died (exit code %s); its job is interrupted, starting a new worker",
                          name, getattr(worker, "exitcode", None))
                try:
                    self.store.requeue_or_interrupt_running(worker=name, error=worker_died_error())
                except Exception:
                    log.exception("could not mark the jobs of %s interrupted", name)
                del self._workers[name]
                if not self._supervisor_stop.is_set():
                    self._spawn()
            if self.retention_s and time.monotonic() - last_purge > 600:
                last_purge = time.monotonic()
                self._purge()

    def _purge(self) -> None:
        try:
            n = self.store.purge(older_than=time.time() - float(self.retention_s or 0))
            if n:
                log.info("purged %d finished job(s) older than %.0f s", n, self.retention_s)
        except Exception:
            log.exception("purge failed")
