"""What the SQLite and PostgreSQL stores share: row ↔ record mapping and JSON columns.

Both stores have the same ``jobs`` and ``motions`` columns in the same order
and keep dicts as JSON text, so turning a record into bind values and a row
back into a record is one piece of code. The SQL itself stays in each store:
placeholders (``?`` / ``%s``), upserts, locks and leases differ by dialect.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import orjson

from .base import INTERRUPTED_ERROR, TERMINAL_STATUSES, JobRecord, StoredMotion, worker_died_error  # noqa: F401

# The jobs columns, in the order ``job_from_row`` and ``job_values`` use.
JOB_FIELDS = (
    "job_id", "operation", "params", "status", "progress", "error", "created_at", "started_at",
    "finished_at", "cancel_requested", "attempts", "worker", "extra",
)
_JSON_FIELDS = frozenset({"params", "error", "extra"})

# ``status IN (...)`` over the terminal statuses, a literal list both dialects read.
TERMINAL_SQL = "(" + ",".join(f"'{s}'" for s in sorted(TERMINAL_STATUSES)) + ")"

def job_columns(json_suffix: str = "") -> str:
    """The jobs column list for SELECT/RETURNING; ``json_suffix`` (e.g. ``"::text"``)
    is appended to the JSON columns so a dialect can read them as text."""
    return ", ".join(f"{name}{json_suffix}" if name in _JSON_FIELDS else name for name in JOB_FIELDS)


def dumps(value: Any) -> str:
    """A JSON column's text (orjson: compact, key order kept)."""
    return orjson.dumps(value).decode()


def dumps_or_none(value: Any | None) -> str | None:
    return dumps(value) if value is not None else None


def job_values(job: JobRecord, *, now: float) -> tuple:
    """Bind values for ``INSERT INTO jobs (JOB_FIELDS)``; ``now`` stands in for a
    missing ``created_at``. ``cancel_requested`` is a bool (SQLite binds it as 0/1)."""
    return (
        job.job_id, job.operation, dumps(job.params), job.status, float(job.progress),
        dumps_or_none(job.error),
        job.created_at or now, job.started_at, job.finished_at,
        bool(job.cancel_requested), int(job.attempts), job.worker, dumps(job.extra),
    )


def job_from_row(row: tuple) -> JobRecord:
    """A ``JobRecord`` from a row of ``job_columns()`` (JSON columns as text)."""
    (job_id, operation, params, status, progress, error, created_at, started_at,
     finished_at, cancel_requested, attempts, worker, extra) = row
    return JobRecord(
        job_id=job_id,
        operation=operation,
        params=orjson.loads(params),
        status=status,
        progress=float(progress),
        error=orjson.loads(error) if error else None,
        created_at=float(created_at),
        started_at=started_at,
        finished_at=finished_at,
        cancel_requested=bool(cancel_requested),
        attempts=int(attempts),
        worker=worker,
        extra=orjson.loads(extra) if extra else {},
    )


def motion_from_row(motion_id: str, payload: Any, summary: str, created_at: float) -> StoredMotion:
    """A ``StoredMotion`` from ``motion_id, payload, summary (JSON text), created_at``;
    a listing passes ``b""`` as the payload."""
    return StoredMotion(motion_id, bytes(payload), orjson.loads(summary), float(created_at))


def job_holders(job_ids: Sequence[str]) -> list[str]:
    """The holder each job holds its batch outputs for (``service.holders.job_holder``):
    what a purge of those jobs releases."""
    from service.holders import job_holder

    return [job_holder(job_id) for job_id in job_ids]


def clamp_progress(progress: float) -> float:
    """Progress as stored: a float in [0, 1]."""
    return min(max(float(progress), 0.0), 1.0)


def check_terminal(status: str) -> None:
    """``finish_job`` accepts only a terminal status; anything else is a caller bug."""
    if status not in TERMINAL_STATUSES:
        raise ValueError(f"finish_job: {status!r} is not a terminal status {sorted(TERMINAL_STATUSES)}")


def migrate(row: tuple | None, migrations: Sequence[str], *, target: int, store: str,
            run_script: Callable[[str], Any], execute: Callable[[str, tuple], Any], mark: str) -> None:
    """Bring a store from the version in ``row`` (``SELECT version FROM
    schema_version``; None for a new store) to ``target``, in the caller's transaction.

    ``run_script`` runs one migration step (dialects differ in how a
    multi-statement script is sent); ``execute`` runs one statement with
    ``mark`` as its parameter placeholder (``?`` or ``%s``). A store newer than
    this code is refused, untouched.
    """
    version = 0 if row is None else int(row[0])
    if version > target:
        raise RuntimeError(f"{store} has schema version {version}; this code knows up to {target}")
    for step in migrations[version:]:
        run_script(step)
    if row is None:
        execute(f"INSERT INTO schema_version (version) VALUES ({mark})", (target,))
    else:
        execute(f"UPDATE schema_version SET version = {mark}", (target,))
