"""The one task function every job backend executes: ``run_job``.

Both the in-process queue (``service/jobs/inprocess.py``) and the Celery
backend (``service/jobs/celery_backend.py``) call ``run_job(store, job_id,
worker=...)``; it does everything else from the job row alone:

1. reads the row; a terminal job is left as it is (idempotent by job id: a
   redelivered task, or a second worker, changes nothing);
2. claims it (queued → running, atomically in the store) unless the caller
   already did;
3. validates the params with the operation's pydantic model;
4. runs the operation with a ``progress(p) -> bool`` callback that writes to the
   store (throttled) and reads back whether a cancel was requested;
5. stores the result (orjson bytes) or a problem+json error dict with
   ``finish_job``, which only the first finisher wins.

Cancellation is cooperative and lives in the store, so it reaches a running job
whatever backend runs it: ``progress`` returns False once the cancel flag is
set, and raises ``JobCancelled`` if the operation keeps going after that.

The ``"batch"`` operation is defined here: ``{"operation": "retime",
"motion_ids": [...], "params": {...}}`` runs one operation over many stored
motions, with progress per item and a per-item result/error list.
"""

from __future__ import annotations

import logging
import math
import time
import uuid
from typing import Any, Callable, Mapping

import orjson
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from service.holders import job_holder
from service.settings import Settings
from service.store.base import TERMINAL_STATUSES, Store, StoreFull

__all__ = [
    "BATCH_OPERATION",
    "BatchParams",
    "JobCancelled",
    "UnknownOperationError",
    "run_job",
    "validate_job",
    "execute_operation",
    "job_holder",
    "operation_names",
    "problem_from_exception",
]

log = logging.getLogger("cadence.jobs")

BATCH_OPERATION = "batch"
# Store writes for progress are throttled to this interval: a chatty operation
# must not turn into a stream of SQLite write transactions that slow readers.
PROGRESS_INTERVAL_S = 0.1

Progress = Callable[[float], bool]


class JobCancelled(Exception):
    """Raised from ``progress`` when an operation ignores a cancel request."""


class UnknownOperationError(LookupError):
    """No operation of that name (the router answers 422)."""

    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.known = known
        super().__init__(f"unknown operation {name!r}; known operations: {', '.join(known)}")


class BatchParams(BaseModel):
    """Params of the ``batch`` operation: one operation over many stored motions.

    Each item runs ``operation`` with ``{**params, "motion_id": <id>}``.
    """

    model_config = ConfigDict(extra="forbid")

    operation: str = Field(description="The operation run on every motion (e.g. 'retime').")
    motion_ids: list[str] = Field(min_length=1, max_length=100_000, description="Stored motion ids.")
    params: dict[str, Any] = Field(default_factory=dict, description="The operation's params, without motion_id.")
    store_results: bool = Field(
        True,
        description="For an operation whose result is a motion (retime, filter): store each result motion "
        "(content-addressed, like an upload) and list its id as output_motion_id, instead of inlining it, "
        "with output_created: true when this batch stored it (false: the store held it already). "
        "Keeps the batch result small; fetch each one as BVH from GET /v1/motions/{id}. The job holds each "
        "output it stores or finds stored for the holder `job:<job id>` (a run of the job again, after its "
        "lease expired, holds for the same name and adds no hold): release it with "
        "POST /v1/motions/{id}/release?holder=job:<job id>. A batch cancelled or failed as a whole "
        "releases its outputs (it has no result to name them): one only it held is deleted, one another "
        "job or upload also holds stays.",
    )


# -- operations registry (service/operations.py) ----------------------------------


def _registry() -> Mapping[str, Any]:
    """``service.operations.OPERATIONS``: name → Operation (``.params_model``, ``.run``)."""
    from service.operations import OPERATIONS  # lazy: the registry imports the whole core

    return OPERATIONS


def operation_names() -> list[str]:
    """Every operation a job can run, ``batch`` included, sorted."""
    return sorted({*_registry(), BATCH_OPERATION})


def _operation(name: str) -> Any:
    table = _registry()
    if name not in table:
        raise UnknownOperationError(name, operation_names())
    return table[name]


def _params_model(op: Any) -> type[BaseModel]:
    return op.params_model


def _run_callable(op: Any) -> Callable[..., Any]:
    return op.run


def _validate_single(operation: str, params: dict[str, Any]) -> BaseModel:
    if operation == BATCH_OPERATION:
        raise UnknownOperationError(operation, [n for n in operation_names() if n != BATCH_OPERATION])
    return _params_model(_operation(operation)).model_validate(params)


def validate_job(operation: str, params: dict[str, Any], *, store: Store | None = None,
                 settings: Settings | None = None) -> None:
    """Check a job before it is queued, so bad params answer 422 at once.

    Raises ``UnknownOperationError``, ``pydantic.ValidationError`` or (with
    ``store`` and ``settings``: the motion is resolved and the server's limits
    checked, by ``service.operations.validate_params``) the API's problems.
    A batch is checked as a whole and through its first item's params; its
    motions are looked up when it runs (a missing one is that item's error).
    """
    if operation == BATCH_OPERATION:
        batch = BatchParams.model_validate(params)
        _validate_single(batch.operation, {**batch.params, "motion_id": batch.motion_ids[0]})
        return
    _validate_single(operation, params)
    if store is not None and settings is not None:
        from service import operations

        full_check = getattr(operations, "validate_params", None)
        if callable(full_check):
            full_check(operation, params, store=store, settings=settings)


def _limits(settings: Settings | None) -> Any:
    """The server's limits for an operation (``service.operations.Limits``), or None."""
    if settings is None:
        return None
    from service.operations import Limits

    return Limits.from_settings(settings)


def execute_operation(operation: str, params: dict[str, Any], *, store: Store, progress: Progress,
                      settings: Settings | None = None, holder: str | None = None,
                      keep_outputs: Callable[[], bool] = lambda: False) -> Any:
    """Validate and run one operation (or a batch); returns its JSON-able result.

    With ``settings``, the operation checks the server's limits (frames,
    channels, factor range) rather than the defaults. ``holder``: whom a
    batch's stored outputs are held for (a job's ``job_holder``; default a
    name of this run's own). ``keep_outputs``: see ``_run_batch``. (The
    result does not name the holder: the same work gives the same result.)
    """
    if operation == BATCH_OPERATION:
        return _run_batch(BatchParams.model_validate(params), store=store, progress=progress, settings=settings,
                          holder=holder if holder is not None else f"batch-{uuid.uuid4().hex}",
                          keep_outputs=keep_outputs)
    op = _operation(operation)
    model = _params_model(op).model_validate(params)
    limits = _limits(settings)
    if limits is not None:
        return _run_callable(op)(model, store=store, progress=progress, limits=limits)
    return _run_callable(op)(model, store=store, progress=progress)


def _run_batch(batch: BatchParams, *, store: Store, progress: Progress, settings: Settings | None,
               holder: str, keep_outputs: Callable[[], bool] = lambda: False) -> dict[str, Any]:
    """The batch's result; on an error or a cancel its outputs are released unless
    ``keep_outputs()`` (another run of the same job, holding for the same
    holder, ended it succeeded or still runs it: its result names them)."""
    items: list[dict[str, Any]] = []
    try:
        return _run_items(batch, items, store=store, progress=progress, settings=settings, holder=holder)
    except BaseException:
        if not keep_outputs():
            drop_batch_outputs(store, items, holder)
        raise


def drop_batch_outputs(store: Store, items: list[dict[str, Any]], holder: str) -> None:
    """Release ``holder``'s hold on the outputs a batch stored or found stored
    when no result will name them (the batch was cancelled or failed): one the
    batch alone held would stay in the store, listed nowhere a client looks, and
    is deleted. One another job or client also holds (stored before, or found
    since: ids are content-keyed) stays (``Store.release_motion`` is per holder)."""
    for item in items:
        if item.get("output_motion_id"):
            try:
                store.release_motion(item["output_motion_id"], holder)
            except Exception:  # best effort: the job's own outcome is what matters
                log.warning("batch output %s not released", item["output_motion_id"], exc_info=True)


def _run_items(batch: BatchParams, items: list[dict[str, Any]], *, store: Store, progress: Progress,
               settings: Settings | None, holder: str) -> dict[str, Any]:
    """:func:`_run_batch`'s loop; ``items`` fills as each item ends."""
    n_items = len(batch.motion_ids)
    n_failed = 0
    for index, motion_id in enumerate(batch.motion_ids):

        def item_progress(p: float, _index: int = index) -> bool:
            return progress((_index + min(max(float(p), 0.0), 1.0)) / n_items)

        params = {**batch.params, "motion_id": motion_id}
        try:
            item = _run_item(batch, params, store=store, progress=item_progress, settings=settings, holder=holder)
        except JobCancelled:
            raise
        except Exception as exc:  # one bad item must not sink the batch
            n_failed += 1
            items.append({"motion_id": motion_id, "ok": False, "error": problem_from_exception(exc)})
        else:
            items.append({"motion_id": motion_id, "ok": True, **item})
        if not progress((index + 1) / n_items):
            # Cancel requested between items: stop here, report what was done.
            raise JobCancelled(f"cancelled after {index + 1} of {n_items} items")
    return {
        "operation": batch.operation,
        "n_items": n_items,
        "n_succeeded": n_items - n_failed,
        "n_failed": n_failed,
        "items": items,
    }


def _run_item(batch: BatchParams, params: dict[str, Any], *, store: Store, progress: Progress,
              settings: Settings | None, holder: str) -> dict[str, Any]:
    """One batch item: ``{"result": ...}``, plus ``output_motion_id`` when its
    result motion was stored (then ``result`` holds everything but the motion)."""
    op = _operation(batch.operation)
    execute = getattr(op, "execute", None)
    if not (batch.store_results and getattr(op, "returns_motion", False) and callable(execute)):
        return {"result": execute_operation(batch.operation, params, store=store, progress=progress,
                                            settings=settings)}
    model = _params_model(op).model_validate(params)
    out = execute(model, store=store, progress=progress, limits=_limits(settings))
    result = {k: v for k, v in out.result.items() if k != "motion"}
    if out.motion is None:
        return {"result": out.result}
    name = _output_name(store, params.get("motion_id"), batch.operation)
    output_id, created = _store_motion(out.motion, store=store, settings=settings, name=name, holder=holder)
    return {"result": result, "output_motion_id": output_id, "output_name": name, "output_created": created}


def _output_name(store: Store, motion_id: object, operation: str) -> str | None:
    """``<input stem>_<retimed|filtered|...>.bvh`` from the input's stored name (None without one)."""
    source = stored_name(store, motion_id)
    return output_file_name(source, operation) if source else None


def stored_name(store: Store | None, motion_id: object) -> str | None:
    """The name stored motion ``motion_id`` is listed by (None: no id, no such motion, or no name)."""
    summary = store.get_motion_summary(str(motion_id)) if motion_id and store is not None else None
    return (summary.get("name") if summary is not None else None) or None


def output_file_name(source: str, operation: str) -> str:
    """``<stem>_<retimed|filtered|...>.bvh`` for ``source`` (a file or stored
    name): the one name a result is given, in a batch, a download, the page."""
    stem = source[:-4] if source.lower().endswith(".bvh") else source.rsplit(".", 1)[0] or source
    suffix = {"retime": "retimed", "filter": "filtered"}.get(operation, operation)
    return f"{stem}_{suffix}.bvh"[-255:]


def _store_motion(motion: Any, *, store: Store, settings: Settings | None, holder: str,
                  name: str | None = None) -> tuple[str, bool]:
    """Store a result motion as an upload would (content-addressed), held by
    ``holder``: its id, and whether it was stored now (False: the store held it
    already). ``name`` is kept the way an upload's is: a motion stored before
    keeps its first name."""
    from service.motion_input import stored_motion

    record = stored_motion(motion, name=name)
    # A motion stored before is held by this batch too, so another's release (a
    # cancelled batch) cannot delete it. hold_motion sends no payload, so a
    # nearly full disk does not refuse a result the store already holds.
    if store.get_motion_summary(record.motion_id) is not None and store.hold_motion(record.motion_id, holder):
        return record.motion_id, False
    limit = settings.max_stored_motions if settings is not None else None
    if limit is not None and store.count_motions() >= limit:
        from service.errors import LimitExceeded

        raise LimitExceeded(f"the store already holds {limit} motions (CADENCE_MAX_STORED_MOTIONS); "
                            "this result was not stored", limit_name="max_stored_motions", limit=limit)
    # Absent (or deleted since the read): put_motion still holds it for this
    # batch if another stores it first.
    return record.motion_id, bool(store.put_motion(record, holder=holder))


# -- errors as problem+json dicts ---------------------------------------------------


def problem_from_exception(exc: BaseException) -> dict[str, Any]:
    """An RFC 9457 problem dict for a job that failed with ``exc``.

    The API's own mapping (``service.errors.problem_from_exception``) is used,
    so a failed job's ``error`` reads exactly like the synchronous answer
    would have; an unknown operation is a 422, a missing item a 404.
    """
    if isinstance(exc, UnknownOperationError):
        return {"type": "urn:cadence:problem:unknown-operation", "title": "Unknown operation",
                "status": 422, "detail": str(exc), "known": exc.known}
    from service.errors import problem_from_exception as api_problem

    problem = api_problem(exc)
    if problem.get("status") == 500 and isinstance(exc, LookupError):
        return {"type": "urn:cadence:problem:not-found", "title": "Not Found", "status": 404, "detail": str(exc)}
    return problem


# -- the task function ----------------------------------------------------------------


class _StoreProgress:
    """``progress(p) -> bool`` writing to the store at most every ``interval_s``.

    Returns False once the job's cancel was requested (or the job left
    ``running``); a second call after that raises ``JobCancelled``, so an
    operation that ignores the return value still stops at its next report.
    """

    def __init__(self, store: Store, job_id: str, *, interval_s: float) -> None:
        self.store = store
        self.job_id = job_id
        self.interval_s = interval_s
        self.cancelled = False
        self._last_write = -math.inf

    def __call__(self, p: float) -> bool:
        if self.cancelled:
            raise JobCancelled(f"job {self.job_id} was cancelled")
        now = time.monotonic()
        if now - self._last_write < self.interval_s:
            return True
        self._last_write = now
        try:
            still_running = self.store.update_progress(self.job_id, float(p))
        except Exception:  # progress is best effort: a busy store must not fail the job
            log.warning("job %s: progress %.2f not stored", self.job_id, p, exc_info=True)
            return True
        if not still_running:
            self.cancelled = True
            return False
        return True


def _encode(result: Any) -> bytes:
    return orjson.dumps(result, option=orjson.OPT_SERIALIZE_NUMPY)


def _finish(store: Store, job_id: str, *, status: str, result: bytes | None, error: dict[str, Any] | None,
            attempts: int = 3) -> bool:
    """``finish_job``, retried: a result lost to a momentarily busy store would
    leave the job ``running`` until the next start. A full disk is not retried
    (the caller stores a failure instead)."""
    for attempt in range(attempts):
        try:
            return store.finish_job(job_id, status=status, result=result, error=error)
        except StoreFull:
            raise
        except Exception:
            if attempt == attempts - 1:
                raise
            log.warning("job %s: storing the outcome failed, retrying", job_id, exc_info=True)
            time.sleep(0.5 * 2**attempt)
    return False  # pragma: no cover


def _outputs_kept_elsewhere(store: Store, job_id: str, worker: str) -> bool:
    """Whether another run of job ``job_id`` holds its outputs for the same
    holder (``job_holder``: one name for every run) and names them in its
    result: it ended the job succeeded, or it still runs it (a takeover after
    ``worker``'s lease expired). ``worker``'s run must not release them then."""
    job = store.get_job(job_id)
    return job is not None and (job.status == "succeeded" or (job.status == "running" and job.worker != worker))


def run_job(
    store: Store,
    job_id: str,
    *,
    worker: str,
    takeover: bool = False,
    settings: Settings | None = None,
    progress_interval_s: float = PROGRESS_INTERVAL_S,
) -> str | None:
    """Run job ``job_id`` to a terminal status; return the status it wrote.

    Returns None when it did nothing: the job is unknown, already terminal, or
    claimed by another worker. A job already ``running`` under ``worker`` (the
    caller claimed it) is run; one running under another worker is run only with
    ``takeover=True`` (an at-least-once redelivery after that worker died), and
    then ``finish_job`` lets only the first finisher store a result, so nothing
    is duplicated. ``settings`` (the server's) sets the operation's limits.
    """
    job = store.get_job(job_id)
    if job is None or job.status in TERMINAL_STATUSES:
        return None
    if job.status == "queued":
        job = store.claim_job(worker, job_id)
        if job is None:  # another worker won the claim, or it was cancelled meanwhile
            return None
    elif job.worker != worker and not takeover:
        return None
    if job.cancel_requested:
        return "cancelled" if store.finish_job(job_id, status="cancelled") else None

    progress = _StoreProgress(store, job_id, interval_s=progress_interval_s)
    started = time.monotonic()
    status, result, error, value = "succeeded", None, None, None
    try:
        progress(0.0)
        value = execute_operation(job.operation, job.params, store=store, progress=progress, settings=settings,
                                  holder=job_holder(job_id),
                                  keep_outputs=lambda: _outputs_kept_elsewhere(store, job_id, worker))
        if progress.cancelled:
            status = "cancelled"
        else:
            result = _encode(value)
    except JobCancelled:
        status = "cancelled"
    except Exception as exc:
        status, error = "failed", problem_from_exception(exc)
        if error.get("status", 500) >= 500:
            log.exception("job %s (%s) failed", job_id, job.operation)
    if status == "succeeded" and store.get_job(job_id).cancel_requested:  # type: ignore[union-attr]
        # A cancel that arrived after the last progress report still wins:
        # the client was told the job is being cancelled.
        status, result = "cancelled", None
    try:
        written = _finish(store, job_id, status=status, result=result, error=error)
    except StoreFull as exc:
        if result is None:
            raise
        # No room for the result: end the job as failed (a small write, which
        # the store makes even on a full disk), never leave it running forever.
        n_bytes, status, result = len(result), "failed", None
        error = {**exc.to_problem(), "detail": f"the job's result ({n_bytes} bytes) could not be stored: {exc.detail}"}
        written = _finish(store, job_id, status=status, result=None, error=error)
    if status != "succeeded" and job.operation == BATCH_OPERATION and isinstance(value, dict) \
            and not _outputs_kept_elsewhere(store, job_id, worker):
        # A batch that ended before its cancel was read, or whose result found no
        # room: nothing names its outputs. (Another run of this job that ended it
        # succeeded, or still runs it, holds them for the same holder, and its
        # result names them.)
        drop_batch_outputs(store, value["items"], job_holder(job_id))
    log.info("job %s (%s) %s in %.3f s on %s%s", job_id, job.operation, status,
             time.monotonic() - started, worker, "" if written else " (already finished elsewhere)")
    return status if written else None
