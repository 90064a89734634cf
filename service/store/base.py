"""The storage contract: motions, jobs and job results.

Two backends implement it: SQLite in the data directory (the embedded
default, ``service/store/sqlite.py``) and PostgreSQL (``service/store/postgres.py``,
for scale-out). Nothing above this module knows which one runs.

All methods are synchronous and thread-safe; the API calls them from a thread
pool (never on the event loop) and workers call them from their own threads or
processes. Every write is one transaction: a failed call leaves nothing half
written, so bad input can never damage what is stored.

When the storage itself fails (its file deleted, overwritten or read-only, the
disk full, the database unreachable), a store raises ``StoreUnavailable`` (503)
or ``StoreFull`` (507): ``ProblemException``s, so the API answers them as
problem+json wherever they surface, and a failed job's ``error`` says the same.
A write the store cannot prove reached its storage is never acknowledged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from service.errors import ProblemException

__all__ = [
    "StoreUnavailable",
    "StoreFull",
    "StoredMotion",
    "HoldRelease",
    "JobRecord",
    "JOB_STATUSES",
    "TERMINAL_STATUSES",
    "INTERRUPTED_ERROR",
    "worker_died_error",
    "Store",
]

JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled", "interrupted")
TERMINAL_STATUSES = frozenset({"succeeded", "failed", "cancelled", "interrupted"})


# The error a job left running by a crash is finished with (problem+json, a
# typed problem: an ``about:blank`` title must be the status phrase). 503: the
# service was unavailable to finish it, for a while; the job itself was not at
# fault, and the same submission may well succeed now.
INTERRUPTED_ERROR = {
    "type": "urn:cadence:problem:job-interrupted",
    "title": "Job interrupted",
    "status": 503,
    "detail": "the server restarted while this job was running, so it never finished and kept no result; "
              "submit it again (the same operation and params)",
}


def worker_died_error(times: int = 1) -> dict[str, Any]:
    """INTERRUPTED_ERROR for a job whose worker process died under it (the
    server itself went on), ``times`` times in a row."""
    again = f"{times} time(s) " if times > 1 else ""
    return {**INTERRUPTED_ERROR,
            "detail": f"the worker process running this job died {again}while running it, so it never "
                      "finished and kept no result; submit it again (the same operation and params)"}


class StoreUnavailable(ProblemException):
    """The store cannot be trusted or reached now (503): its file deleted,
    replaced, not a database any more, read-only, locked past the busy timeout,
    or the database server down. ``Retry-After`` says when to ask again."""

    def __init__(self, detail: str, *, retry_after_s: int = 5) -> None:
        super().__init__(503, "Store unavailable", detail, type="store-unavailable",
                         headers={"Retry-After": str(int(retry_after_s))})


class StoreFull(ProblemException):
    """No space for this write (507 Insufficient Storage). Deleting motions
    (``DELETE /v1/motions/{id}``) still works and frees their space."""

    def __init__(self, detail: str) -> None:
        super().__init__(507, "Insufficient Storage", detail, type="insufficient-storage")


@dataclass(frozen=True)
class StoredMotion:
    """One stored motion.

    ``motion_id`` is content-addressed (a hash of the canonical motion), so the
    same upload twice gives the same id. ``payload`` is the canonical JSON form
    of the motion (motioncore's JSON form, skeleton included) as bytes;
    ``summary`` is the small dict the API lists (channels, n_frames, fps, ...).
    """

    motion_id: str
    payload: bytes
    summary: dict[str, Any]
    created_at: float  # unix seconds


@dataclass(frozen=True)
class HoldRelease:
    """What ``Store.release_motion(motion_id, holder)`` did.

    ``released``: ``holder`` held the motion and now does not (False: it held
    none, e.g. it released before: a release is idempotent per holder).
    ``deleted``: that was the last hold, so the motion is gone.
    ``holds_left``: how many holders still hold it (0 when deleted or absent).
    """

    released: bool
    deleted: bool
    holds_left: int


@dataclass(frozen=True)
class JobRecord:
    """One job row. ``result`` is absent here; fetch it with ``get_result``."""

    job_id: str
    operation: str
    params: dict[str, Any]
    status: str = "queued"
    progress: float = 0.0
    error: dict[str, Any] | None = None  # a problem+json dict when failed
    created_at: float = 0.0
    started_at: float | None = None
    finished_at: float | None = None
    cancel_requested: bool = False
    attempts: int = 0
    worker: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Store(Protocol):
    # -- motions -----------------------------------------------------------
    def put_motion(self, motion: StoredMotion, *, holder: str) -> bool:
        """Insert, held by ``holder``; False when the id already exists: then its
        payload, summary and name stay, and ``holder`` holds it too (once: a holder
        that holds it already adds nothing). See ``release_motion``."""

    def hold_motion(self, motion_id: str, holder: str) -> bool:
        """``holder`` holds a stored motion (as ``put_motion`` does when it finds the
        id), without sending its payload: a small write that adds no data, so a
        nearly full disk does not refuse it. Idempotent per holder. False when the
        id is absent."""

    def get_motion(self, motion_id: str) -> StoredMotion | None: ...

    def get_motion_summary(self, motion_id: str) -> dict[str, Any] | None:
        """The stored motion's ``summary`` alone (its payload is not read); None when absent."""

    def list_motions(self, *, limit: int, offset: int) -> tuple[list[StoredMotion], int]:
        """A page (newest first, payload may be empty bytes) and the total count."""

    def delete_motion(self, motion_id: str) -> bool: ...

    def release_motion(self, motion_id: str, holder: str) -> HoldRelease:
        """``holder`` gives its hold up; the motion is deleted only when that was
        the last one. Idempotent per holder: a second release by the same holder
        (a retried request, a batch re-run) changes nothing, so it can never drop
        another holder's hold. A cancelled batch's outputs are released so, never
        deleted under another client."""

    def count_motions(self) -> int: ...

    # -- jobs --------------------------------------------------------------
    def create_job(self, job: JobRecord, *, max_queued: int | None = None) -> bool:
        """Insert a queued job; False when ``max_queued`` queued jobs already wait."""

    def get_job(self, job_id: str) -> JobRecord | None: ...

    def list_jobs(self, *, limit: int, offset: int, status: str | None = None) -> tuple[list[JobRecord], int]: ...

    def claim_job(self, worker: str, job_id: str | None = None) -> JobRecord | None:
        """Atomically move one queued job (the oldest, or ``job_id``) to running."""

    def update_progress(self, job_id: str, progress: float) -> bool:
        """Set progress of a running job; False when the job is no longer running
        or its cancel was requested (the runner then stops)."""

    def finish_job(
        self,
        job_id: str,
        *,
        status: str,
        result: bytes | None = None,
        error: dict[str, Any] | None = None,
    ) -> bool:
        """Move a running job to a terminal status, storing its result atomically.
        Idempotent: finishing an already-terminal job changes nothing, returns False."""

    def request_cancel(self, job_id: str) -> JobRecord | None:
        """Queued → cancelled at once; running → cancel_requested; terminal → as is."""

    def requeue_or_interrupt_running(self, *, worker: str | None = None,
                                     error: dict[str, Any] | None = None) -> int:
        """At start-up: jobs left running by a crash become ``interrupted``, with
        ``error`` (default: the server restarted while it ran; see ``_rows``)."""

    def get_result(self, job_id: str) -> bytes | None: ...

    def count_jobs(self, status: str) -> int: ...

    def purge(self, *, older_than: float) -> int:
        """Delete terminal jobs (and results) finished before ``older_than``, and
        give up their holds (a batch's outputs, held for ``job:<id>``) as
        ``release_motion`` does: an output only the job held is deleted, one
        another holder holds stays. Returns how many jobs were deleted."""

    def close(self) -> None: ...

    # Optional (GET /readyz uses it when a store has it, else ``ping``):
    # def check_ready(self) -> dict[str, Any]:
    #     """Touch real data and check the store takes writes; raise
    #     StoreUnavailable / StoreFull otherwise."""
