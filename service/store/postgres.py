"""The scale-out store: PostgreSQL through psycopg 3, shared by every API replica and worker.

It implements ``service.store.base.Store`` with the same semantics as the
embedded ``SQLiteStore`` (``service/store/sqlite.py``) — same tables, same
status transitions, same return values — so nothing above the contract knows
which one runs. What differs is what a *shared* database needs:

* **Atomic claim without a global lock.** ``claim_job`` is one
  ``UPDATE jobs ... WHERE job_id = (SELECT ... FOR UPDATE SKIP LOCKED) RETURNING``:
  concurrent claimers skip a row another transaction holds instead of queueing
  behind it, and no two claimers ever get the same job.
* **Leases, so a dead worker's job is re-run, not lost.** A claim sets
  ``lease_expires_at`` (the database's clock, so clock skew between machines
  does not matter) ``lease_s`` ahead; ``update_progress`` and ``heartbeat``
  extend it. ``reclaim_job`` lets a worker take over a ``running`` job whose
  lease expired (its worker was killed), and ``requeue_expired`` puts such jobs
  back to ``queued`` (or ``interrupted`` after ``max_attempts`` claims: a job
  that kills every worker must not loop). Only the first ``finish_job`` wins, so
  a job run twice still has one result.
* **Migrations under an advisory lock**, so two replicas starting at once do
  not both create the tables. ``schema_version`` holds one row, as in SQLite.
* **Large values travel in binary** (``%b`` parameters, binary result rows)
  and are stored uncompressed: a result is a megabyte of JSON, and text-format
  bytea (hex, twice the size) plus pglz compression cost more than the job.
* **Every write is one transaction** (``with pool.connection()`` commits on
  success and rolls back on any error), so bad input never leaves half a write.
* **Storage faults are answers:** a full disk (SQLSTATE 53100) is
  ``StoreFull`` (507); a database that is down, unreachable, read-only (a hot
  standby), out of pool connections or reporting corrupt data is
  ``StoreUnavailable`` (503). ``check_ready`` (GET /readyz) reads the schema
  version and the newest motion row and commits a no-op update.

JSON columns use PostgreSQL's ``json`` type, not ``jsonb``: it keeps the text
exactly as written (key order included), so a summary or params dict reads
back identical to what SQLite returns, and it is still queryable (``->>``).
Times are unix seconds (``double precision``) written by the caller's clock,
as in SQLite; only leases use the database clock.

Thread-safe: a ``psycopg_pool.ConnectionPool`` hands each call its own
connection. A pool is per *process*: a forked child must open its own store
(``service/jobs/celery_backend.py`` does so per pid).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Any, Iterator

import orjson
import psycopg
from psycopg_pool import ConnectionPool

from . import _rows
from .base import HoldRelease, JobRecord, StoredMotion, StoreFull, StoreUnavailable

__all__ = ["PostgresStore", "SCHEMA_VERSION"]

SCHEMA_VERSION = 4

# Each entry migrates from version i to i+1 (index i). Add, never edit.
_MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE motions (
        motion_id  TEXT PRIMARY KEY,
        payload    BYTEA NOT NULL,
        summary    JSON NOT NULL,
        created_at DOUBLE PRECISION NOT NULL
    );
    CREATE INDEX motions_created ON motions (created_at DESC, motion_id);
    CREATE TABLE jobs (
        seq              BIGINT GENERATED ALWAYS AS IDENTITY,
        job_id           TEXT PRIMARY KEY,
        operation        TEXT NOT NULL,
        params           JSON NOT NULL,
        status           TEXT NOT NULL CHECK (status IN
                         ('queued', 'running', 'succeeded', 'failed', 'cancelled', 'interrupted')),
        progress         DOUBLE PRECISION NOT NULL DEFAULT 0,
        error            JSON,
        created_at       DOUBLE PRECISION NOT NULL,
        started_at       DOUBLE PRECISION,
        finished_at      DOUBLE PRECISION,
        cancel_requested BOOLEAN NOT NULL DEFAULT FALSE,
        attempts         INTEGER NOT NULL DEFAULT 0,
        worker           TEXT,
        extra            JSON NOT NULL DEFAULT '{}',
        lease_expires_at DOUBLE PRECISION
    );
    CREATE INDEX jobs_status_created ON jobs (status, created_at, seq);
    CREATE TABLE results (
        job_id TEXT PRIMARY KEY REFERENCES jobs (job_id) ON DELETE CASCADE,
        result BYTEA NOT NULL
    );
    """,
    # 2: store payloads and results uncompressed. They are JSON of floats, a
    # megabyte or more; pglz compression of each on write cost more than the
    # job itself (SQLite does not compress either).
    """
    ALTER TABLE motions ALTER COLUMN payload SET STORAGE EXTERNAL;
    ALTER TABLE results ALTER COLUMN result SET STORAGE EXTERNAL;
    """,
    # 3: how many producers (uploads, batch outputs) stored or found each
    # motion: a cancelled batch releases its outputs, and only the last
    # producer's release deletes one (content-keyed ids are shared).
    """
    ALTER TABLE motions ADD COLUMN producers INTEGER NOT NULL DEFAULT 1;
    """,
    # 4: holds per holder, not a count: a release is idempotent per holder, and
    # a batch re-run (its lease expired) holds under its job's name again,
    # adding nothing. Each counted producer becomes a holder legacy-1 ... legacy-N.
    """
    CREATE TABLE motion_holds (
        motion_id  TEXT NOT NULL REFERENCES motions (motion_id) ON DELETE CASCADE,
        holder     TEXT NOT NULL,
        created_at DOUBLE PRECISION NOT NULL,
        PRIMARY KEY (motion_id, holder)
    );
    INSERT INTO motion_holds (motion_id, holder, created_at)
        SELECT m.motion_id, 'legacy-' || i, m.created_at
        FROM motions AS m, generate_series(1, greatest(m.producers, 1)) AS i;
    ALTER TABLE motions DROP COLUMN producers;
    """,
)

# pg_advisory_xact_lock keys (any fixed bigints unique to this schema).
_LOCK_MIGRATE = 0x43AD_0001
_LOCK_CREATE_JOB = 0x43AD_0002

# json columns are read as text (::text) and decoded with orjson: exact and fast.
_JOB_COLUMNS = _rows.job_columns("::text")
_INSERT_COLUMNS = _rows.job_columns()
# The database's clock in unix seconds; clock_timestamp() (not now()) advances
# inside a transaction.
_DB_NOW = "extract(epoch FROM clock_timestamp())::double precision"


def _hold(cur: psycopg.Cursor, motion_id: str, holder: str) -> None:
    """``holder`` holds stored motion ``motion_id`` (once: holding again adds nothing)."""
    cur.execute("INSERT INTO motion_holds (motion_id, holder, created_at) VALUES (%s, %s, %s) "
                "ON CONFLICT DO NOTHING", (motion_id, holder, time.time()))


def _release_holders(cur: psycopg.Cursor, holders: list[str]) -> None:
    """Every hold of ``holders`` given up, as ``release_motion`` gives one up: a
    motion whose last hold that was is deleted, one another holder holds stays.
    The motions are locked first (in id order: two purges never deadlock), so a
    put or hold of one waits, then inserts it again or holds it."""
    cur.execute("SELECT motion_id FROM motions WHERE motion_id IN "
                "(SELECT motion_id FROM motion_holds WHERE holder = ANY(%s)) ORDER BY motion_id FOR UPDATE",
                (holders,))
    held = [row[0] for row in cur.fetchall()]
    cur.execute("DELETE FROM motion_holds WHERE holder = ANY(%s)", (holders,))
    cur.execute("DELETE FROM motions AS m WHERE m.motion_id = ANY(%s) AND NOT EXISTS "
                "(SELECT 1 FROM motion_holds AS h WHERE h.motion_id = m.motion_id)", (held,))


class PostgresStore:
    """``Store`` on a PostgreSQL database; tables are created and migrated on open.

    Parameters
    ----------
    database_url : a libpq URL or DSN, e.g. ``postgresql://cadence@db:5432/cadence``.
    lease_s : how long a claim (or a heartbeat, or a progress report) keeps a
        running job ours, s. Past it, another worker may take the job over.
    pool_size : most open connections of this process.
    connect_timeout_s : how long opening waits for the first connection, s.
    """

    def __init__(
        self,
        database_url: str,
        *,
        lease_s: float = 30.0,
        pool_size: int = 8,
        connect_timeout_s: float = 30.0,
    ) -> None:
        if lease_s <= 0:
            raise ValueError(f"lease_s must be > 0, got {lease_s}")
        if pool_size < 1:
            raise ValueError(f"pool_size must be ≥ 1, got {pool_size}")
        self.database_url = database_url
        self.lease_s = float(lease_s)
        self._pool = ConnectionPool(
            database_url,
            min_size=1,
            max_size=int(pool_size),
            timeout=connect_timeout_s,
            open=False,
            name="cadence-store",
        )
        # wait=True: a wrong URL or a database that is down fails here, at start-up,
        # with psycopg's message, not at the first request.
        self._pool.open(wait=True, timeout=connect_timeout_s)
        try:
            self._migrate()
        except BaseException:
            self._pool.close()
            raise

    # -- plumbing -----------------------------------------------------------
    @contextmanager
    def _tx(self) -> Iterator[psycopg.Cursor]:
        """One transaction: commits when the block ends, rolls back on any error."""
        try:
            with self._pool.connection() as conn:
                with conn.transaction():
                    with conn.cursor() as cur:
                        yield cur
        except psycopg.errors.UndefinedTable as exc:  # our tables dropped under us: the data is gone
            raise StoreUnavailable(f"the PostgreSQL store lost its tables: {exc}") from exc
        except (psycopg.IntegrityError, psycopg.ProgrammingError, psycopg.DataError, psycopg.NotSupportedError):
            raise  # our SQL or our data: a bug, not the storage
        except psycopg.errors.DiskFull as exc:
            raise StoreFull(f"the PostgreSQL server's disk is full ({exc.sqlstate}: {exc}); "
                            "delete motions (DELETE /v1/motions/{id}) or free disk space") from exc
        except psycopg.Error as exc:
            raise StoreUnavailable(f"the PostgreSQL store failed: {type(exc).__name__}: {exc}") from exc

    def _read(self, sql: str, args: tuple = (), *, binary: bool = False) -> list[tuple]:
        with self._tx() as cur:
            cur.execute(sql, args, binary=binary)
            return cur.fetchall()

    def _migrate(self) -> None:
        with self._tx() as cur:
            cur.execute("SELECT pg_advisory_xact_lock(%s)", (_LOCK_MIGRATE,))
            cur.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            cur.execute("SELECT version FROM schema_version")
            # No parameters in a step: psycopg sends the whole script at once.
            _rows.migrate(cur.fetchone(), _MIGRATIONS, target=SCHEMA_VERSION, store="PostgreSQL store",
                          run_script=cur.execute, execute=cur.execute, mark="%s")

    def schema_version(self) -> int:
        return int(self._read("SELECT version FROM schema_version")[0][0])

    def ping(self) -> bool:
        """True when the database answers a query."""
        return self._read("SELECT 1")[0][0] == 1

    def check_ready(self) -> dict[str, Any]:
        """What GET /readyz asks: the schema version and the newest motion row
        read, the server not read-only, and a no-op update committed. Raises
        ``StoreUnavailable`` / ``StoreFull``."""
        with self._tx() as cur:
            cur.execute("SELECT version FROM schema_version")
            row = cur.fetchone()
            if row is None or int(row[0]) != SCHEMA_VERSION:
                raise StoreUnavailable(f"the PostgreSQL store has schema version {row[0] if row else None}, "
                                       f"expected {SCHEMA_VERSION}")
            cur.execute("SELECT motion_id FROM motions ORDER BY created_at DESC, motion_id LIMIT 1")
            cur.fetchall()
            cur.execute("SELECT pg_is_in_recovery(), current_setting('transaction_read_only')")
            in_recovery, read_only = cur.fetchone()
            if in_recovery or read_only == "on":
                raise StoreUnavailable("the PostgreSQL store is read-only "
                                       "(a standby, or default_transaction_read_only)")
            cur.execute("UPDATE schema_version SET version = version")
        return {"schema_version": SCHEMA_VERSION}

    # -- motions --------------------------------------------------------------
    def put_motion(self, motion: StoredMotion, *, holder: str) -> bool:
        with self._tx() as cur:
            # DO UPDATE (a no-op), not DO NOTHING: it locks the motion's row, so a
            # concurrent release either ends before (then this inserts) or waits
            # for this hold and then sees it.
            cur.execute(
                "INSERT INTO motions (motion_id, payload, summary, created_at) VALUES (%s, %b, %s, %s) "
                "ON CONFLICT (motion_id) DO UPDATE SET created_at = motions.created_at "
                "RETURNING (xmax = 0)",
                (motion.motion_id, motion.payload, _rows.dumps(motion.summary), motion.created_at),
            )
            created = bool(cur.fetchone()[0])
            _hold(cur, motion.motion_id, holder)
            return created

    def hold_motion(self, motion_id: str, holder: str) -> bool:
        with self._tx() as cur:
            # FOR SHARE: a release deleting the row waits for this hold, or ends
            # first and the row is gone (False: the caller stores it again).
            cur.execute("SELECT 1 FROM motions WHERE motion_id = %s FOR SHARE", (motion_id,))
            if cur.fetchone() is None:
                return False
            _hold(cur, motion_id, holder)
            return True

    def get_motion(self, motion_id: str) -> StoredMotion | None:
        rows = self._read(
            "SELECT motion_id, payload, summary::text, created_at FROM motions WHERE motion_id = %s", (motion_id,),
            binary=True,
        )
        if not rows:
            return None
        return _rows.motion_from_row(*rows[0])

    def get_motion_summary(self, motion_id: str) -> dict[str, Any] | None:
        rows = self._read("SELECT summary::text FROM motions WHERE motion_id = %s", (motion_id,))
        return orjson.loads(rows[0][0]) if rows else None

    def list_motions(self, *, limit: int, offset: int) -> tuple[list[StoredMotion], int]:
        with self._tx() as cur:
            # REPEATABLE READ is not needed for a page: SQLite's version reads
            # the page and the count under one lock, and so do we, in one transaction.
            cur.execute(
                "SELECT motion_id, summary::text, created_at FROM motions "
                "ORDER BY created_at DESC, motion_id LIMIT %s OFFSET %s",
                (int(limit), int(offset)),
            )
            rows = cur.fetchall()
            cur.execute("SELECT count(*) FROM motions")
            total = cur.fetchone()[0]
        page = [_rows.motion_from_row(mid, b"", summary, t) for mid, summary, t in rows]
        return page, int(total)

    def delete_motion(self, motion_id: str) -> bool:
        with self._tx() as cur:
            cur.execute("DELETE FROM motions WHERE motion_id = %s", (motion_id,))
            return cur.rowcount == 1

    def release_motion(self, motion_id: str, holder: str) -> HoldRelease:
        with self._tx() as cur:
            # The row lock until commit: a put or hold of the same motion waits,
            # then inserts it again or holds it; each later statement here reads
            # every hold committed before the lock was granted.
            cur.execute("SELECT 1 FROM motions WHERE motion_id = %s FOR UPDATE", (motion_id,))
            if cur.fetchone() is None:
                return HoldRelease(released=False, deleted=False, holds_left=0)
            cur.execute("DELETE FROM motion_holds WHERE motion_id = %s AND holder = %s", (motion_id, holder))
            released = cur.rowcount == 1
            cur.execute("SELECT count(*) FROM motion_holds WHERE motion_id = %s", (motion_id,))
            left = int(cur.fetchone()[0])
            deleted = False
            if released and left == 0:  # only the last hold's release deletes
                cur.execute("DELETE FROM motions WHERE motion_id = %s", (motion_id,))
                deleted = cur.rowcount == 1
            return HoldRelease(released=released, deleted=deleted, holds_left=left)

    def count_motions(self) -> int:
        return int(self._read("SELECT count(*) FROM motions")[0][0])

    # -- jobs -----------------------------------------------------------------
    def create_job(self, job: JobRecord, *, max_queued: int | None = None) -> bool:
        with self._tx() as cur:
            if max_queued is not None:
                # Several API replicas insert at once; without the lock two of
                # them could both see max_queued - 1 and both insert.
                cur.execute("SELECT pg_advisory_xact_lock(%s)", (_LOCK_CREATE_JOB,))
                cur.execute("SELECT count(*) FROM jobs WHERE status = 'queued'")
                if cur.fetchone()[0] >= max_queued:
                    return False
            cur.execute(
                f"INSERT INTO jobs ({_INSERT_COLUMNS}) VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s)",
                _rows.job_values(job, now=time.time()),
            )
            return True

    def get_job(self, job_id: str) -> JobRecord | None:
        rows = self._read(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = %s", (job_id,))
        return _rows.job_from_row(rows[0]) if rows else None

    def list_jobs(self, *, limit: int, offset: int, status: str | None = None) -> tuple[list[JobRecord], int]:
        where, args = ("WHERE status = %s", (status,)) if status else ("", ())
        with self._tx() as cur:
            cur.execute(
                f"SELECT {_JOB_COLUMNS} FROM jobs {where} ORDER BY created_at DESC, job_id LIMIT %s OFFSET %s",
                (*args, int(limit), int(offset)),
            )
            rows = cur.fetchall()
            cur.execute(f"SELECT count(*) FROM jobs {where}", args)
            total = cur.fetchone()[0]
        return [_rows.job_from_row(r) for r in rows], int(total)

    def claim_job(self, worker: str, job_id: str | None = None) -> JobRecord | None:
        """Atomically move one queued job (the oldest, or ``job_id``) to running.

        As in SQLite, only a *queued* job is claimed here; taking over a running
        job whose worker died is ``reclaim_job``.
        """
        if job_id is None:
            pick, args = "status = 'queued' ORDER BY created_at, seq LIMIT 1", ()
        else:
            pick, args = "job_id = %s AND status = 'queued'", (job_id,)
        with self._tx() as cur:
            cur.execute(
                "UPDATE jobs SET status = 'running', started_at = %s, worker = %s, attempts = attempts + 1, "
                f"lease_expires_at = {_DB_NOW} + %s "
                f"WHERE job_id = (SELECT job_id FROM jobs WHERE {pick} FOR UPDATE SKIP LOCKED) "
                f"AND status = 'queued' RETURNING {_JOB_COLUMNS}",
                (time.time(), worker, self.lease_s, *args),
            )
            row = cur.fetchone()
        return _rows.job_from_row(row) if row else None

    def reclaim_job(self, job_id: str, worker: str, *, max_attempts: int | None = None) -> JobRecord | None:
        """Take over ``job_id`` if it is ``running`` and its lease expired (its worker is dead).

        One transaction with the row locked (``SKIP LOCKED``: a row another
        claimer holds is theirs), so of several workers that get the same
        redelivered task only one takes the job. ``attempts`` is bumped, as a claim does;
        a job already claimed ``max_attempts`` times is not taken (``requeue_expired``
        then ends it as ``interrupted``). Returns the job now running under ``worker``, or None.
        """
        with self._tx() as cur:
            cur.execute(
                "UPDATE jobs SET worker = %s, attempts = attempts + 1, started_at = %s, "
                f"lease_expires_at = {_DB_NOW} + %s "
                "WHERE job_id = (SELECT job_id FROM jobs WHERE job_id = %s AND status = 'running' "
                f"AND (lease_expires_at IS NULL OR lease_expires_at < {_DB_NOW}) "
                "AND attempts < %s FOR UPDATE SKIP LOCKED) "
                f"RETURNING {_JOB_COLUMNS}",
                (worker, time.time(), self.lease_s, job_id, max_attempts if max_attempts is not None else 2**31 - 1),
            )
            row = cur.fetchone()
        return _rows.job_from_row(row) if row else None

    def heartbeat(self, job_id: str, worker: str) -> bool:
        """Extend the lease of ``job_id`` while ``worker`` runs it; False when it is no longer ours."""
        with self._tx() as cur:
            cur.execute(
                f"UPDATE jobs SET lease_expires_at = {_DB_NOW} + %s "
                "WHERE job_id = %s AND status = 'running' AND worker = %s",
                (self.lease_s, job_id, worker),
            )
            return cur.rowcount == 1

    def requeue_expired(self, *, max_attempts: int = 3) -> list[str]:
        """Running jobs whose lease expired go back to ``queued``; return their ids.

        The caller re-sends a task for each id it gets (several callers may run
        this at once: each expired job is returned to exactly one of them).
        A job already claimed ``max_attempts`` times becomes ``interrupted``
        instead, and one whose cancel was requested becomes ``cancelled``.
        """
        now = time.time()
        with self._tx() as cur:
            expired = (
                "SELECT job_id FROM jobs WHERE status = 'running' AND lease_expires_at IS NOT NULL "
                f"AND lease_expires_at < {_DB_NOW} FOR UPDATE SKIP LOCKED"
            )
            cur.execute(
                f"UPDATE jobs SET status = 'cancelled', finished_at = %s, lease_expires_at = NULL "
                f"WHERE job_id IN ({expired}) AND cancel_requested",
                (now,),
            )
            error = _rows.worker_died_error(int(max_attempts))
            cur.execute(
                f"UPDATE jobs SET status = 'interrupted', finished_at = %s, error = %s, lease_expires_at = NULL "
                f"WHERE job_id IN ({expired}) AND attempts >= %s",
                (now, _rows.dumps(error), int(max_attempts)),
            )
            cur.execute(
                "UPDATE jobs SET status = 'queued', worker = NULL, lease_expires_at = NULL "
                f"WHERE job_id IN ({expired}) RETURNING job_id"
            )
            return [r[0] for r in cur.fetchall()]

    def update_progress(self, job_id: str, progress: float) -> bool:
        progress = _rows.clamp_progress(progress)
        with self._tx() as cur:
            # A progress report is proof of life: it extends the lease too.
            cur.execute(
                f"UPDATE jobs SET progress = GREATEST(progress, %s), lease_expires_at = {_DB_NOW} + %s "
                "WHERE job_id = %s AND status = 'running' AND NOT cancel_requested",
                (progress, self.lease_s, job_id),
            )
            return cur.rowcount == 1

    def finish_job(
        self,
        job_id: str,
        *,
        status: str,
        result: bytes | None = None,
        error: dict[str, Any] | None = None,
    ) -> bool:
        _rows.check_terminal(status)
        with self._tx() as cur:
            cur.execute(
                "UPDATE jobs SET status = %s, finished_at = %s, error = %s, lease_expires_at = NULL, "
                "progress = CASE WHEN %s = 'succeeded' THEN 1.0 ELSE progress END "
                f"WHERE job_id = %s AND status NOT IN {_rows.TERMINAL_SQL}",
                (status, time.time(), _rows.dumps_or_none(error), status, job_id),
            )
            if cur.rowcount != 1:
                return False
            if result is not None:
                cur.execute(
                    "INSERT INTO results (job_id, result) VALUES (%s, %b) "
                    "ON CONFLICT (job_id) DO UPDATE SET result = EXCLUDED.result",
                    (job_id, result),
                )
            return True

    def request_cancel(self, job_id: str) -> JobRecord | None:
        with self._tx() as cur:
            cur.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = %s, cancel_requested = TRUE "
                "WHERE job_id = %s AND status = 'queued'",
                (time.time(), job_id),
            )
            cur.execute(
                "UPDATE jobs SET cancel_requested = TRUE WHERE job_id = %s AND status = 'running'", (job_id,)
            )
            cur.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = %s", (job_id,))
            row = cur.fetchone()
        return _rows.job_from_row(row) if row else None

    def requeue_or_interrupt_running(self, *, worker: str | None = None,
                                     error: dict[str, Any] | None = None) -> int:
        """Jobs left ``running`` (of ``worker``, or all) become ``interrupted`` —
        ``cancelled`` when their cancel had been requested — exactly as in SQLite.

        With a shared database, ``worker=None`` also ends jobs that live workers
        of *other* processes run, so the Celery backend never calls it; it
        recovers through leases instead (``requeue_expired``).
        """
        where, args = ("AND worker = %s", (worker,)) if worker is not None else ("", ())
        now = time.time()
        with self._tx() as cur:
            cur.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = %s, lease_expires_at = NULL "
                f"WHERE status = 'running' AND cancel_requested {where}",
                (now, *args),
            )
            n_cancelled = cur.rowcount
            cur.execute(
                "UPDATE jobs SET status = 'interrupted', finished_at = %s, error = %s, lease_expires_at = NULL "
                f"WHERE status = 'running' {where}",
                (now, _rows.dumps(error or _rows.INTERRUPTED_ERROR), *args),
            )
            n_interrupted = cur.rowcount
        return n_cancelled + n_interrupted

    def get_result(self, job_id: str) -> bytes | None:
        rows = self._read("SELECT result FROM results WHERE job_id = %s", (job_id,), binary=True)
        return bytes(rows[0][0]) if rows else None

    def count_jobs(self, status: str) -> int:
        return int(self._read("SELECT count(*) FROM jobs WHERE status = %s", (status,))[0][0])

    def purge(self, *, older_than: float) -> int:
        with self._tx() as cur:
            # results go with their job (ON DELETE CASCADE).
            cur.execute(f"DELETE FROM jobs WHERE status IN {_rows.TERMINAL_SQL} AND finished_at < %s "
                        "RETURNING job_id", (older_than,))
            ids = [row[0] for row in cur.fetchall()]
            if ids:
                _release_holders(cur, _rows.job_holders(ids))
            return len(ids)

    def close(self) -> None:
        self._pool.close()
