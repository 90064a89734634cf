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

Storage faults (issue 15) are answered, never a crash or a silent loss:

* **The file deleted or replaced while we run.** An open SQLite connection
  goes on reading and writing the unlinked inode, so every write would be
  acknowledged and lost at the next start. Each call first checks that the
  path still names the inode we opened (and the ``-wal`` file, once it
  exists, too) and that the file still begins with SQLite's header; a write
  checks again after ``COMMIT``, and a write whose file went away meanwhile is
  not acknowledged. Otherwise: ``StoreUnavailable`` (503).
* **Garbage in the file, I/O errors, locks past the busy timeout, a read-only
  file system:** every ``sqlite3`` error of the storage becomes
  ``StoreUnavailable`` (503); ``SQLITE_FULL`` becomes ``StoreFull`` (507).
* **Memory-mapped I/O is off** (``PRAGMA mmap_size = 0``). With it, an I/O
  error on a mapped page is a SIGBUS that kills the process instead of an
  error SQLite can return (SQLite's "Memory-Mapped I/O" page says so); this
  build defaults to 0, others need not. Only the WAL index (``-shm``) is
  mapped, and SQLite writes each of its pages before mapping it.
* **Disk full.** A write that adds data first checks the free space (twice
  its size: the WAL frames, then their checkpoint into the database file) and
  answers 507 without trying. ``reserve_bytes`` of the disk are held in a
  ``-reserve`` file beside the database: when a write that frees space
  (a delete, a purge, a cancel, a job's end) hits ``SQLITE_FULL``, the reserve
  is given up and the write retried, so ``DELETE`` works on a full disk; the
  WAL is then checkpointed and truncated, which hands the space back. Writes
  that add data wait (507) until the reserve can be taken again.
  ``secure_delete = FAST``: the build's default (ON) overwrites every freed
  page, which makes a delete write as much as it frees.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, TypeVar

import orjson

from . import _rows
from .base import HoldRelease, JobRecord, StoredMotion, StoreFull, StoreUnavailable

__all__ = ["SQLiteStore", "SCHEMA_VERSION", "DEFAULT_RESERVE_BYTES"]

log = logging.getLogger("cadence.store")

SCHEMA_VERSION = 3
SQLITE_HEADER = b"SQLite format 3\x00"
DEFAULT_RESERVE_BYTES = 8 * 1024 * 1024
# What a small write (a job row, a progress update) may need on top of its data, bytes.
_WRITE_MARGIN_BYTES = 256 * 1024
# The WAL is truncated back to this after a checkpoint (a 60 MB upload must not
# leave a 60 MB WAL file behind forever).
_JOURNAL_SIZE_LIMIT_BYTES = 8 * 1024 * 1024
_FULL = 13  # SQLITE_FULL (primary result code)
_BUSY = (5, 6)  # SQLITE_BUSY, SQLITE_LOCKED
_READONLY = 8

T = TypeVar("T")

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
    # 2: how many producers (uploads, batch outputs) stored or found each
    # motion: a cancelled batch releases its outputs, and only the last
    # producer's release deletes one (content-keyed ids are shared).
    """
    ALTER TABLE motions ADD COLUMN producers INTEGER NOT NULL DEFAULT 1;
    """,
    # 3: holds per holder, not a count: a release is idempotent per holder, and
    # a batch re-run (its lease expired) holds under its job's name again,
    # adding nothing. Each counted producer becomes a holder legacy-1 ... legacy-N.
    """
    CREATE TABLE motion_holds (
        motion_id  TEXT NOT NULL REFERENCES motions (motion_id) ON DELETE CASCADE,
        holder     TEXT NOT NULL,
        created_at REAL NOT NULL,
        PRIMARY KEY (motion_id, holder)
    ) WITHOUT ROWID;
    INSERT INTO motion_holds (motion_id, holder, created_at)
        WITH RECURSIVE n (i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n
                                 WHERE i < (SELECT coalesce(max(producers), 1) FROM motions))
        SELECT m.motion_id, 'legacy-' || n.i, m.created_at FROM motions AS m JOIN n ON n.i <= max(m.producers, 1);
    ALTER TABLE motions DROP COLUMN producers;
    """,
)

_JOB_COLUMNS = _rows.job_columns()


def _identity(path: str | Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


def _fault(exc: sqlite3.Error, path: Path) -> Exception:
    """The store error for a ``sqlite3`` error of the storage (not of our SQL)."""
    code = getattr(exc, "sqlite_errorcode", None)
    primary = code & 0xFF if isinstance(code, int) else None
    name = getattr(exc, "sqlite_errorname", None) or type(exc).__name__
    if primary == _FULL:
        return StoreFull(f"the disk holding the store ({path.parent}) is full ({name}); "
                         "delete motions (DELETE /v1/motions/{id}) or free disk space")
    if primary in _BUSY:
        return StoreUnavailable(f"the store {path} is locked by another process past the busy timeout ({name})",
                                retry_after_s=1)
    if primary == _READONLY:
        return StoreUnavailable(f"the store {path} cannot be written: read-only ({name}: {exc})")
    return StoreUnavailable(f"the store {path} failed: {name}: {exc}")


def _hold(db: sqlite3.Connection, motion_id: str, holder: str) -> None:
    """``holder`` holds stored motion ``motion_id`` (once: holding again adds nothing)."""
    db.execute("INSERT OR IGNORE INTO motion_holds (motion_id, holder, created_at) VALUES (?, ?, ?)",
               (motion_id, holder, time.time()))


def _release_holders(db: sqlite3.Connection, holders: list[str]) -> None:
    """Every hold of ``holders`` given up, as ``release_motion`` gives one up: a
    motion whose last hold that was is deleted, one another holder holds stays.
    (``holders`` go as one JSON array: one pass over the holds, however many.)"""
    among = "holder IN (SELECT value FROM json_each(?))"
    names = (_rows.dumps(holders),)
    held = [row[0] for row in db.execute(f"SELECT DISTINCT motion_id FROM motion_holds WHERE {among}", names)]
    db.execute(f"DELETE FROM motion_holds WHERE {among}", names)
    db.executemany("DELETE FROM motions WHERE motion_id = ? AND NOT EXISTS "
                   "(SELECT 1 FROM motion_holds WHERE motion_id = ?)", [(m, m) for m in held])


class SQLiteStore:
    """``Store`` on one SQLite file (``path``); created and migrated on open.

    ``reserve_bytes`` of disk are held in ``<path>-reserve`` so that deletes
    still work on a full disk (0: no reserve).
    """

    def __init__(self, path: str | Path, *, busy_timeout_s: float = 10.0,
                 reserve_bytes: int = DEFAULT_RESERVE_BYTES) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.reserve_path = self.path.with_name(self.path.name + "-reserve")
        self.wal_path = self.path.with_name(self.path.name + "-wal")
        self._path_str, self._wal_str = str(self.path), str(self.wal_path)
        self.reserve_bytes = max(0, int(reserve_bytes))
        self._lock = threading.RLock()
        # isolation_level=None: we issue BEGIN/COMMIT ourselves, so each public
        # write is exactly one transaction and reads see committed data only.
        self._conn = sqlite3.connect(
            str(self.path), timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
        )
        self._header_fd: int | None = None
        try:
            with self._sqlite_errors():
                self._open(busy_timeout_s)
        except BaseException:
            self._conn.close()
            raise
        self._take_reserve()

    def _open(self, busy_timeout_s: float) -> None:
        self._conn.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":  # e.g. a file system without shared memory
            raise RuntimeError(f"SQLite store {self.path}: WAL mode refused (journal_mode={mode})")
        # NORMAL is durable across application crashes in WAL mode (only an OS
        # crash may lose the last commits) and much faster than FULL.
        self._conn.execute("PRAGMA synchronous = NORMAL")
        self._conn.execute("PRAGMA foreign_keys = ON")
        self._conn.execute("PRAGMA mmap_size = 0")
        self._conn.execute("PRAGMA secure_delete = FAST")
        self._conn.execute(f"PRAGMA journal_size_limit = {_JOURNAL_SIZE_LIMIT_BYTES}")
        self._migrate()
        # What "our file" is: the inode opened, and an fd of our own on it to
        # read its header (never closed before the connection: closing any fd
        # of a file drops the process's POSIX locks on it).
        self._identity = _identity(self.path)
        self._header_fd = os.open(self.path, os.O_RDONLY)
        self._wal_identity = _identity(self.wal_path)

    # -- plumbing -----------------------------------------------------------
    def _check_file(self) -> None:
        """Raise ``StoreUnavailable`` unless the path still names the file we
        opened (same device and inode), and it still reads as a SQLite database.

        Three system calls (two stats, one pread: about 25 µs here), on every
        call: a store that answers from an unlinked file would lose every write."""
        if self._header_fd is None:
            raise StoreUnavailable(f"the store {self.path} is closed")
        try:
            st = os.stat(self._path_str)
        except FileNotFoundError:
            raise StoreUnavailable(f"the store file {self.path} was deleted while the service ran; nothing is "
                                   "written to it any more: restart the service (a new, empty store)") from None
        if (st.st_dev, st.st_ino) != self._identity:
            raise StoreUnavailable(f"the store file {self.path} was replaced while the service ran; "
                                   "restart the service")
        if os.pread(self._header_fd, len(SQLITE_HEADER), 0) != SQLITE_HEADER:
            raise StoreUnavailable(f"the store file {self.path} is not a SQLite database any more "
                                   "(overwritten?); restore it from a backup")
        wal = _identity(self._wal_str)
        if self._wal_identity is None:
            self._wal_identity = wal
        elif wal != self._wal_identity:
            raise StoreUnavailable(f"the store's write-ahead log {self.wal_path} was deleted or replaced while "
                                   "the service ran; restart the service")

    @contextmanager
    def _sqlite_errors(self) -> Iterator[None]:
        try:
            yield
        except (sqlite3.IntegrityError, sqlite3.ProgrammingError, sqlite3.InterfaceError):
            raise  # our SQL or our use of it: a bug, not the storage
        except sqlite3.DatabaseError as exc:
            raise _fault(exc, self.path) from exc

    def _check_writable(self, adds_bytes: int | None) -> None:
        """Refuse a write before it starts: read-only file system (503), or, for
        a write adding ``adds_bytes``, too little free space (507)."""
        try:
            fs = os.statvfs(self.path.parent)
        except OSError as exc:
            raise StoreUnavailable(f"the store's folder {self.path.parent} cannot be read: {exc}") from None
        if fs.f_flag & os.ST_RDONLY:
            raise StoreUnavailable(f"the store's folder {self.path.parent} is on a read-only file system")
        if not os.access(self._path_str, os.W_OK):  # permissions taken away (our open fd would still write)
            raise StoreUnavailable(f"the store file {self.path} is read-only (its permissions); "
                                   "nothing can be written to it")
        if adds_bytes is None:
            return
        need = 2 * int(adds_bytes) + _WRITE_MARGIN_BYTES
        free = fs.f_bavail * fs.f_frsize
        if self.reserve_bytes and not self.reserve_path.exists() and not self._take_reserve(free - need):
            raise StoreFull(f"the disk holding the store ({self.path.parent}) has {free} bytes free, too few to "
                            f"keep the store's {self.reserve_bytes}-byte reserve; delete motions or free disk space")
        if free < need:
            raise StoreFull(f"the disk holding the store ({self.path.parent}) has {free} bytes free; this write "
                            f"needs about {need}; delete motions (DELETE /v1/motions/{{id}}) or free disk space")

    def _take_reserve(self, free_bytes: int | None = None) -> bool:
        """Hold ``reserve_bytes`` of disk in the reserve file; False when there is no room."""
        if not self.reserve_bytes:
            return True
        try:
            if self.reserve_path.exists() and self.reserve_path.stat().st_size >= self.reserve_bytes:
                return True
            if free_bytes is not None and free_bytes < self.reserve_bytes:
                return False
            fd = os.open(self.reserve_path, os.O_WRONLY | os.O_CREAT, 0o600)
            try:
                os.posix_fallocate(fd, 0, self.reserve_bytes)  # real blocks, not a sparse file
            finally:
                os.close(fd)
            return True
        except OSError as exc:
            log.warning("store reserve %s not taken: %s", self.reserve_path, exc)
            try:
                self.reserve_path.unlink(missing_ok=True)
            except OSError:
                pass
            return False

    def _give_up_reserve(self) -> bool:
        try:
            self.reserve_path.unlink()
        except FileNotFoundError:
            return False
        except OSError as exc:
            log.warning("store reserve %s not given up: %s", self.reserve_path, exc)
            return False
        log.warning("disk full: gave up the store reserve %s (%d bytes) for a write that frees space",
                    self.reserve_path, self.reserve_bytes)
        return True

    def _transact(self, body: Callable[[sqlite3.Connection], T], *, adds_bytes: int | None = None) -> T:
        """Run ``body(conn)`` in one ``BEGIN IMMEDIATE`` transaction and return its value.

        ``adds_bytes``: the write stores about this much new data (space is
        checked first, 507); None: a write that frees space or is small, which
        on a full disk gives up the reserve and is retried once.
        """
        with self._lock:
            self._check_file()
            self._check_writable(adds_bytes)
            try:
                value = self._transact_once(body)
            except StoreFull:
                if adds_bytes is not None or not self._give_up_reserve():
                    raise
                value = self._transact_once(body)
                self._checkpoint_truncate()
            # A write to a file that went away meanwhile never reached the store.
            self._check_file()
            return value

    def _transact_once(self, body: Callable[[sqlite3.Connection], T]) -> T:
        with self._sqlite_errors():
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                value = body(self._conn)
                self._conn.execute("COMMIT")
            except BaseException:
                if self._conn.in_transaction:  # SQLite may have rolled back already (SQLITE_FULL)
                    try:
                        self._conn.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
                raise
            return value

    def _checkpoint_truncate(self) -> None:
        """Fold the WAL into the database and truncate it (after a delete on a full disk)."""
        try:
            self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        except sqlite3.Error as exc:
            log.warning("checkpoint of %s after a delete on a full disk failed: %s", self.path, exc)

    def _read(self, sql: str, args: tuple = ()) -> list[tuple]:
        with self._lock:
            self._check_file()
            with self._sqlite_errors():
                return self._conn.execute(sql, args).fetchall()

    def _migrate(self) -> None:
        # Read first: a store already at this version is opened without a write,
        # so a worker can still open (and read) a store on a read-only disk.
        try:
            row = self._conn.execute("SELECT version FROM schema_version").fetchone()
        except sqlite3.OperationalError:  # no such table: a new store
            row = None
        if row is not None and int(row[0]) == SCHEMA_VERSION:
            return
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            db = self._conn
            db.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            row = db.execute("SELECT version FROM schema_version").fetchone()

            def run_script(step: str) -> None:
                for statement in step.split(";"):
                    if statement.strip():
                        db.execute(statement)

            _rows.migrate(row, _MIGRATIONS, target=SCHEMA_VERSION, store=f"SQLite store {self.path}",
                          run_script=run_script, execute=db.execute, mark="?")
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        self._conn.execute("COMMIT")

    def schema_version(self) -> int:
        return int(self._read("SELECT version FROM schema_version")[0][0])

    def ping(self) -> bool:
        """True when the file answers a query."""
        return self._read("SELECT 1")[0][0] == 1

    def check_ready(self) -> dict[str, Any]:
        """What GET /readyz asks: our file is still ours (inode, header), its
        schema version and newest motion row read, and it takes a write (a
        no-op UPDATE committed to the WAL, a read-only or full disk refuses
        it). Raises ``StoreUnavailable`` or ``StoreFull``; returns figures."""
        rows = self._read("SELECT version FROM schema_version")
        if not rows or int(rows[0][0]) != SCHEMA_VERSION:
            raise StoreUnavailable(f"the store {self.path} has schema version "
                                   f"{rows[0][0] if rows else None}, expected {SCHEMA_VERSION}")
        self._read("SELECT motion_id, length(payload) FROM motions ORDER BY created_at DESC, motion_id LIMIT 1")
        # adds_bytes=0: the free-space check of a write that adds data, without
        # giving up the reserve if the write itself hits a full disk.
        self._transact(lambda db: db.execute("UPDATE schema_version SET version = version"), adds_bytes=0)
        fs = os.statvfs(self.path.parent)
        return {"schema_version": SCHEMA_VERSION, "free_bytes": fs.f_bavail * fs.f_frsize,
                "reserve_bytes": self.reserve_path.stat().st_size if self.reserve_path.exists() else 0}

    # -- motions --------------------------------------------------------------
    def put_motion(self, motion: StoredMotion, *, holder: str) -> bool:
        def insert(db: sqlite3.Connection) -> bool:
            created = db.execute(
                "INSERT OR IGNORE INTO motions (motion_id, payload, summary, created_at) VALUES (?, ?, ?, ?)",
                (motion.motion_id, motion.payload, _rows.dumps(motion.summary), motion.created_at),
            ).rowcount == 1
            _hold(db, motion.motion_id, holder)
            return created

        return self._transact(insert, adds_bytes=len(motion.payload))

    def hold_motion(self, motion_id: str, holder: str) -> bool:
        def hold(db: sqlite3.Connection) -> bool:
            if db.execute("SELECT 1 FROM motions WHERE motion_id = ?", (motion_id,)).fetchone() is None:
                return False
            _hold(db, motion_id, holder)
            return True

        # No adds_bytes: the free-space check is for writes that store data.
        return self._transact(hold)

    def release_motion(self, motion_id: str, holder: str) -> HoldRelease:
        def release(db: sqlite3.Connection) -> HoldRelease:
            released = db.execute("DELETE FROM motion_holds WHERE motion_id = ? AND holder = ?",
                                  (motion_id, holder)).rowcount == 1
            left = db.execute("SELECT count(*) FROM motion_holds WHERE motion_id = ?", (motion_id,)).fetchone()[0]
            # Only the release of the last hold deletes: one by a non-holder never does.
            deleted = released and left == 0 and db.execute(
                "DELETE FROM motions WHERE motion_id = ?", (motion_id,)).rowcount == 1
            return HoldRelease(released=released, deleted=deleted, holds_left=int(left))

        return self._transact(release)

    def get_motion(self, motion_id: str) -> StoredMotion | None:
        rows = self._read(
            "SELECT motion_id, payload, summary, created_at FROM motions WHERE motion_id = ?", (motion_id,)
        )
        if not rows:
            return None
        return _rows.motion_from_row(*rows[0])

    def get_motion_summary(self, motion_id: str) -> dict[str, Any] | None:
        rows = self._read("SELECT summary FROM motions WHERE motion_id = ?", (motion_id,))
        return orjson.loads(rows[0][0]) if rows else None

    def list_motions(self, *, limit: int, offset: int) -> tuple[list[StoredMotion], int]:
        with self._lock:
            rows = self._read(
                "SELECT motion_id, summary, created_at FROM motions "
                "ORDER BY created_at DESC, motion_id LIMIT ? OFFSET ?",
                (int(limit), int(offset)),
            )
            total = self._read("SELECT count(*) FROM motions")[0][0]
        page = [_rows.motion_from_row(mid, b"", summary, t) for mid, summary, t in rows]
        return page, int(total)

    def delete_motion(self, motion_id: str) -> bool:
        return self._transact(
            lambda db: db.execute("DELETE FROM motions WHERE motion_id = ?", (motion_id,)).rowcount == 1)

    def count_motions(self) -> int:
        return int(self._read("SELECT count(*) FROM motions")[0][0])

    # -- jobs -----------------------------------------------------------------
    def create_job(self, job: JobRecord, *, max_queued: int | None = None) -> bool:
        def insert(db: sqlite3.Connection) -> bool:
            if max_queued is not None:
                queued = db.execute("SELECT count(*) FROM jobs WHERE status = 'queued'").fetchone()[0]
                if queued >= max_queued:
                    return False
            db.execute(
                f"INSERT INTO jobs ({_JOB_COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                values,
            )
            return True

        values = _rows.job_values(job, now=time.time())
        # A job adds its params now and its result later: refusing it here (507)
        # is better than a job that can never store what it computed.
        return self._transact(insert, adds_bytes=len(values[2]))

    def get_job(self, job_id: str) -> JobRecord | None:
        rows = self._read(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = ?", (job_id,))
        return _rows.job_from_row(rows[0]) if rows else None

    def list_jobs(self, *, limit: int, offset: int, status: str | None = None) -> tuple[list[JobRecord], int]:
        where, args = ("WHERE status = ?", (status,)) if status else ("", ())
        with self._lock:
            rows = self._read(
                f"SELECT {_JOB_COLUMNS} FROM jobs {where} ORDER BY created_at DESC, job_id LIMIT ? OFFSET ?",
                (*args, int(limit), int(offset)),
            )
            total = self._read(f"SELECT count(*) FROM jobs {where}", args)[0][0]
        return [_rows.job_from_row(r) for r in rows], int(total)

    def claim_job(self, worker: str, job_id: str | None = None) -> JobRecord | None:
        now = time.time()
        if job_id is None:
            target = "(SELECT job_id FROM jobs WHERE status = 'queued' ORDER BY created_at, rowid LIMIT 1)"
            args: tuple = (now, worker)
        else:
            target = "?"
            args = (now, worker, job_id)
        row = self._transact(lambda db: db.execute(
            "UPDATE jobs SET status = 'running', started_at = ?, worker = ?, attempts = attempts + 1 "
            f"WHERE job_id = {target} AND status = 'queued' RETURNING {_JOB_COLUMNS}",
            args,
        ).fetchone())
        return _rows.job_from_row(row) if row else None

    def update_progress(self, job_id: str, progress: float) -> bool:
        progress = _rows.clamp_progress(progress)
        return self._transact(lambda db: db.execute(
            "UPDATE jobs SET progress = max(progress, ?) "
            "WHERE job_id = ? AND status = 'running' AND cancel_requested = 0",
            (progress, job_id),
        ).rowcount == 1)

    def finish_job(
        self,
        job_id: str,
        *,
        status: str,
        result: bytes | None = None,
        error: dict[str, Any] | None = None,
    ) -> bool:
        _rows.check_terminal(status)

        def finish(db: sqlite3.Connection) -> bool:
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

        # Ending a job without a result must work on a full disk (it may give up
        # the reserve); storing a result adds data and is checked first.
        return self._transact(finish, adds_bytes=len(result) if result is not None else None)

    def request_cancel(self, job_id: str) -> JobRecord | None:
        def cancel(db: sqlite3.Connection) -> tuple | None:
            db.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = ?, cancel_requested = 1 "
                "WHERE job_id = ? AND status = 'queued'",
                (time.time(), job_id),
            )
            db.execute(
                "UPDATE jobs SET cancel_requested = 1 WHERE job_id = ? AND status = 'running'", (job_id,)
            )
            return db.execute(f"SELECT {_JOB_COLUMNS} FROM jobs WHERE job_id = ?", (job_id,)).fetchone()

        row = self._transact(cancel)
        return _rows.job_from_row(row) if row else None

    def requeue_or_interrupt_running(self, *, worker: str | None = None,
                                     error: dict[str, Any] | None = None) -> int:
        """Jobs left ``running`` (by a crash) become ``interrupted`` — or
        ``cancelled`` when their cancel had been requested. They are not re-run:
        an operation may have been the cause of the crash."""
        where, args = ("AND worker = ?", (worker,)) if worker is not None else ("", ())
        now = time.time()

        def end(db: sqlite3.Connection) -> int:
            n_cancelled = db.execute(
                f"UPDATE jobs SET status = 'cancelled', finished_at = ? "
                f"WHERE status = 'running' AND cancel_requested = 1 {where}",
                (now, *args),
            ).rowcount
            n_interrupted = db.execute(
                f"UPDATE jobs SET status = 'interrupted', finished_at = ?, error = ? "
                f"WHERE status = 'running' {where}",
                (now, _rows.dumps(error or _rows.INTERRUPTED_ERROR), *args),
            ).rowcount
            return n_cancelled + n_interrupted

        return self._transact(end)

    def get_result(self, job_id: str) -> bytes | None:
        rows = self._read("SELECT result FROM results WHERE job_id = ?", (job_id,))
        return bytes(rows[0][0]) if rows else None

    def count_jobs(self, status: str) -> int:
        return int(self._read("SELECT count(*) FROM jobs WHERE status = ?", (status,))[0][0])

    def purge(self, *, older_than: float) -> int:
        def delete(db: sqlite3.Connection) -> int:
            ids = [row[0] for row in db.execute(
                f"SELECT job_id FROM jobs WHERE status IN {_rows.TERMINAL_SQL} AND finished_at < ?", (older_than,))]
            _release_holders(db, _rows.job_holders(ids))
            db.executemany("DELETE FROM results WHERE job_id = ?", [(job_id,) for job_id in ids])
            db.executemany("DELETE FROM jobs WHERE job_id = ?", [(job_id,) for job_id in ids])
            return len(ids)

        return self._transact(delete)

    def close(self) -> None:
        with self._lock:
            try:
                self._conn.close()
            except sqlite3.ProgrammingError:
                pass
            if self._header_fd is not None:  # after the connection: see __init__
                os.close(self._header_fd)
                self._header_fd = None
