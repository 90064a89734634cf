"""The embedded store: one SQLite file in the data directory, in WAL mode.

Habits taken from huey's SQLite storage: WAL journal (readers never block the
writer), a busy timeout instead of immediate "database is locked" errors, and
an atomic claim (one ``UPDATE ... WHERE status='queued' ... RETURNING``), so
two workers — threads or processes — never take the same job. Unlike huey's
queue, reads are never destructive: a job row and its result stay readable
until ``purge`` removes them after the retention time.

Every public write is one ``BEGIN IMMEDIATE`` transaction: it either commits
whole or leaves nothing, so a failed request never damages stored data.
One connection per store object, guarded by a lock (calls come from the API's
thread pool and from worker threads); other processes open their own store on
the same file and SQLite's locking serialises them.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from . import _rows
from .base import JobRecord, StoredMotion

__all__ = ["SQLiteStore", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1

# Each entry migrates from version i to i+1 (index i). Add, never edit.
_MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE motions (
        motion_id  TEXT PRIMARY KEY,
        payload    BLOB NOT NULL,
        summary    TEXT NOT NULL,
        created_at REAL NOT NULL
    );
    CREATE INDEX motions_created ON motions (created_at DESC, motion_id);
    CREATE TABLE jobs (
        job_id           TEXT PRIMARY KEY,
        operation        TEXT NOT NULL,
        params           TEXT NOT NULL,
        status           TEXT NOT NULL,
        progress         REAL NOT NULL DEFAULT 0,
        error            TEXT,
        created_at       REAL NOT NULL,
        started_at       REAL,
        finished_at      REAL,
        cancel_requested INTEGER NOT NULL DEFAULT 0,
        attempts         INTEGER NOT NULL DEFAULT 0,
        worker           TEXT,
        extra            TEXT NOT NULL DEFAULT '{}'
    );
    CREATE INDEX jobs_status_created ON jobs (status, created_at);
    CREATE TABLE results (
        job_id TEXT PRIMARY KEY REFERENCES jobs (job_id) ON DELETE CASCADE,
        result BLOB NOT NULL
    );
    """,
)

_JOB_COLUMNS = _rows.job_columns()


class SQLiteStore:
    """``Store`` on one SQLite file (``path``); created and migrated on open."""

    def __init__(self, path: str | Path, *, busy_timeout_s: float = 10.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        # isolation_level=None: we issue BEGIN/COMMIT ourselves, so each public
        # write is exactly one transaction and reads see committed data only.
        self._conn = sqlite3.connect(
            str(self.path), timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
        )
        self._conn.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":  # e.g. a file system without shared memory
            raise RuntimeError(f"SQLite store {self.path}: WAL mode refused (journal_mode={mode})")
        # NORMAL is durable across application crashes in WAL mode (only an OS
        # crash may lose the last commits) and much faster than FULL.
        self._conn.execute("PRAGMA synchronous = NORMAL")
        self._conn.execute("PRAGMA foreign_keys = ON")
        self._migrate()

    # -- plumbing -----------------------------------------------------------
    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            else:
                self._conn.execute("COMMIT")

    def _read(self, sql: str, args: tuple = ()) -> list[tuple]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    def _migrate(self) -> None:
        with self._write() as db:
            db.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            row = db.execute("SELECT version FROM schema_version").fetchone()

            def run_script(step: str) -> None:
                for statement in step.split(";"):
                    if statement.strip():
                        db.execute(statement)

            _rows.migrate(row, _MIGRATIONS, target=SCHEMA_VERSION, store=f"SQLite store {self.path}",
                          run_script=run_script, execute=db.execute, mark="?")

    def schema_version(self) -> int:
        return int(self._read("SELECT version FROM schema_version")[0][0])

    def ping(self) -> bool:
        """True when the file answers a query (used by GET /readyz)."""
        return self._read("SELECT 1")[0][0] == 1

    # -- motions --------------------------------------------------------------
    def put_motion(self, motion: StoredMotion) -> bool:
        with self._write() as db:
            cur = db.execute(
                "INSERT OR IGNORE INTO motions (motion_id, payload, summary, created_at) VALUES (?, ?, ?, ?)",
                (motion.motion_id, motion.payload, _rows.dumps(motion.summary), motion.created_at),
            )
            return cur.rowcount == 1

    def get_motion(self, motion_id: str) -> StoredMotion | None:
        rows = self._read(
            "SELECT motion_id, payload, summary, created_at FROM motions WHERE motion_id = ?", (motion_id,)
        )
        if not rows:
            return None
        return _rows.motion_from_row(*rows[0])

    def list_motions(self, *, limit: int, offset: int) -> tuple[list[StoredMotion], int]:
        with self._lock:
            rows = self._conn.execute(
                "SELECT motion_id, summary, created_at FROM motions "
                "ORDER BY created_at DESC, motion_id LIMIT ? OFFSET ?",
                (int(limit), int(offset)),
            ).fetchall()
            total = self._conn.execute("SELECT count(*) FROM motions").fetchone()[0]
        page = [_rows.motion_from_row(mid, b"", summary, t) for mid, summary, t in rows]
        return page, int(total)

    def delete_motion(self, motion_id: str) -> bool:
        with self._write() as db:
            return db.execute("DELETE FROM motions WHERE motion_id = ?", (motion_id,)).rowcount == 1

    def count_motions(self) -> int:
        return int(self._read("SELECT count(*) FROM motions")[0][0])

    # -- jobs -----------------------------------------------------------------
    def create_job(self, job: JobRecord, *, max_queued: int | None = None) -> bool:
        with self._write() as db:
            if max_queued is not None:
                queued = db.execute("SELECT count(*) FROM jobs WHERE status = 'queued'").fetchone()[0]
                if queued >= max_queued:
                    return False
            db.execute(
                f"INSERT INTO jobs ({_JOB_COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                _rows.job_values(job, now=time.time()),
            )
            return True

    def get_job(self, job_id: str) -> JobRecord | None:
        rows = self._read(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = ?", (job_id,))
        return _rows.job_from_row(rows[0]) if rows else None

    def list_jobs(self, *, limit: int, offset: int, status: str | None = None) -> tuple[list[JobRecord], int]:
        where, args = ("WHERE status = ?", (status,)) if status else ("", ())
        with self._lock:
            rows = self._conn.execute(
                f"SELECT {_JOB_COLUMNS} FROM jobs {where} ORDER BY created_at DESC, job_id LIMIT ? OFFSET ?",
                (*args, int(limit), int(offset)),
            ).fetchall()
            total = self._conn.execute(f"SELECT count(*) FROM jobs {where}", args).fetchone()[0]
        return [_rows.job_from_row(r) for r in rows], int(total)

    def claim_job(self, worker: str, job_id: str | None = None) -> JobRecord | None:
        now = time.time()
        if job_id is None:
            target = "(SELECT job_id FROM jobs WHERE status = 'queued' ORDER BY created_at, rowid LIMIT 1)"
            args: tuple = (now, worker)
        else:
            target = "?"
            args = (now, worker, job_id)
        with self._write() as db:
            row = db.execute(
                "UPDATE jobs SET status = 'running', started_at = ?, worker = ?, attempts = attempts + 1 "
                f"WHERE job_id = {target} AND status = 'queued' RETURNING {_JOB_COLUMNS}",
                args,
            ).fetchone()
        return _rows.job_from_row(row) if row else None

    def update_progress(self, job_id: str, progress: float) -> bool:
        progress = _rows.clamp_progress(progress)
        with self._write() as db:
            cur = db.execute(
                "UPDATE jobs SET progress = max(progress, ?) "
                "WHERE job_id = ? AND status = 'running' AND cancel_requested = 0",
                (progress, job_id),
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
        with self._write() as db:
            cur = db.execute(
                "UPDATE jobs SET status = ?, finished_at = ?, error = ?, "
                "progress = CASE WHEN ? = 'succeeded' THEN 1.0 ELSE progress END "
                f"WHERE job_id = ? AND status NOT IN {_rows.TERMINAL_SQL}",
                (status, time.time(), _rows.dumps_or_none(error), status, job_id),
            )
            if cur.rowcount != 1:
                return False
            if result is not None:
                db.execute("INSERT OR REPLACE INTO results (job_id, result) VALUES (?, ?)", (job_id, result))
            return True

    def request_cancel(self, job_id: str) -> JobRecord | None:
        with self._write() as db:
            db.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = ?, cancel_requested = 1 "
                "WHERE job_id = ? AND status = 'queued'",
                (time.time(), job_id),
            )
            db.execute(
                "UPDATE jobs SET cancel_requested = 1 WHERE job_id = ? AND status = 'running'", (job_id,)
            )
            row = db.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = ?", (job_id,)).fetchone()
        return _rows.job_from_row(row) if row else None

    def requeue_or_interrupt_running(self, *, worker: str | None = None) -> int:
        """Jobs left ``running`` (by a crash) become ``interrupted`` — or
        ``cancelled`` when their cancel had been requested. They are not re-run:
        an operation may have been the cause of the crash."""
        where, args = ("AND worker = ?", (worker,)) if worker is not None else ("", ())
        now = time.time()
        with self._write() as db:
            n_cancelled = db.execute(
                f"UPDATE jobs SET status = 'cancelled', finished_at = ? "
                f"WHERE status = 'running' AND cancel_requested = 1 {where}",
                (now, *args),
            ).rowcount
            n_interrupted = db.execute(
                f"UPDATE jobs SET status = 'interrupted', finished_at = ?, error = ? "
                f"WHERE status = 'running' {where}",
                (now, _rows.dumps(_rows.INTERRUPTED_ERROR), *args),
            ).rowcount
        return n_cancelled + n_interrupted

    def get_result(self, job_id: str) -> bytes | None:
        rows = self._read("SELECT result FROM results WHERE job_id = ?", (job_id,))
        return bytes(rows[0][0]) if rows else None

    def count_jobs(self, status: str) -> int:
        return int(self._read("SELECT count(*) FROM jobs WHERE status = ?", (status,))[0][0])

    def purge(self, *, older_than: float) -> int:
        with self._write() as db:
            select = f"SELECT job_id FROM jobs WHERE status IN {_rows.TERMINAL_SQL} AND finished_at < ?"
            db.execute(f"DELETE FROM results WHERE job_id IN ({select})", (older_than,))
            return db.execute(
                f"DELETE FROM jobs WHERE status IN {_rows.TERMINAL_SQL} AND finished_at < ?", (older_than,)
            ).rowcount

    def close(self) -> None:
        with self._lock:
            try:
                self._conn.close()
            except sqlite3.ProgrammingError:
                pass
