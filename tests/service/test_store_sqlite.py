"""The SQLite store against the Store contract (service/store/base.py)."""

from __future__ import annotations

import sqlite3
import threading
import time

import orjson
import pytest

from service.store.base import JobRecord, Store, StoredMotion
from service.store.sqlite import SCHEMA_VERSION, SQLiteStore


@pytest.fixture
def store(tmp_path):
    s = SQLiteStore(tmp_path / "s.sqlite3")
    yield s
    s.close()


def _job(i: int, **kw) -> JobRecord:
    return JobRecord(job_id=f"j{i}", operation="cycles", params={"i": i}, created_at=1000.0 + i, **kw)


def test_protocol_wal_and_schema_version(store, tmp_path):
    assert isinstance(store, Store)
    assert store.schema_version() == SCHEMA_VERSION
    mode = sqlite3.connect(tmp_path / "s.sqlite3").execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"


def test_newer_schema_is_refused(tmp_path):
    path = tmp_path / "s.sqlite3"
    SQLiteStore(path).close()
    db = sqlite3.connect(path)
    db.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 1,))
    db.commit()
    db.close()
    with pytest.raises(RuntimeError, match="schema version"):
        SQLiteStore(path)


def test_motions_put_get_list_delete(store):
    m = StoredMotion("a", b'{"x":1}', {"id": "a", "n_frames": 3}, created_at=1.0)
    assert store.put_motion(m)
    assert not store.put_motion(StoredMotion("a", b"other", {}, 2.0))  # no overwrite
    assert store.get_motion("a").payload == b'{"x":1}'
    assert store.get_motion_summary("a") == {"id": "a", "n_frames": 3} and store.get_motion_summary("z") is None
    store.put_motion(StoredMotion("b", b"{}", {"id": "b"}, created_at=2.0))
    page, total = store.list_motions(limit=1, offset=0)
    assert total == 2 and [p.motion_id for p in page] == ["b"] and page[0].payload == b""
    assert store.delete_motion("a") and not store.delete_motion("a")
    assert store.get_motion("a") is None and store.count_motions() == 1


def test_create_job_bound_and_claim_order(store):
    assert store.create_job(_job(2), max_queued=2)
    assert store.create_job(_job(1), max_queued=2)
    assert not store.create_job(_job(3), max_queued=2)  # full
    assert store.get_job("j3") is None
    first = store.claim_job("w1")
    assert first.job_id == "j1" and first.status == "running" and first.worker == "w1" and first.attempts == 1
    assert store.claim_job("w1", "j1") is None  # already running
    assert store.claim_job("w2").job_id == "j2"
    assert store.claim_job("w2") is None


def test_claim_is_atomic_across_threads(store, tmp_path):
    for i in range(40):
        store.create_job(_job(i))
    claimed: list[str] = []
    lock = threading.Lock()

    def worker(name: str) -> None:
        own = SQLiteStore(tmp_path / "s.sqlite3")  # its own connection, as a worker process has
        try:
            while (job := own.claim_job(name)) is not None:
                with lock:
                    claimed.append(job.job_id)
        finally:
            own.close()

    threads = [threading.Thread(target=worker, args=(f"w{i}",)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(claimed) == sorted(f"j{i}" for i in range(40))  # each exactly once


def test_progress_cancel_finish(store):
    store.create_job(_job(1))
    store.create_job(_job(2))
    assert not store.update_progress("j1", 0.5)  # not running yet
    store.claim_job("w", "j1")
    assert store.update_progress("j1", 0.5) and store.get_job("j1").progress == 0.5
    assert store.request_cancel("j2").status == "cancelled"  # queued: at once
    running = store.request_cancel("j1")
    assert running.status == "running" and running.cancel_requested
    assert not store.update_progress("j1", 0.7)  # the runner now stops
    assert store.finish_job("j1", status="cancelled")
    assert not store.finish_job("j1", status="succeeded", result=b"late")  # terminal stays
    assert store.get_result("j1") is None
    with pytest.raises(ValueError):
        store.finish_job("j1", status="running")


def test_result_and_error_round_trip(store):
    store.create_job(_job(1))
    store.create_job(_job(2))
    store.claim_job("w", "j1")
    store.claim_job("w", "j2")
    assert store.finish_job("j1", status="succeeded", result=orjson.dumps({"ok": True}))
    assert orjson.loads(store.get_result("j1")) == {"ok": True}
    job = store.get_job("j1")
    assert job.status == "succeeded" and job.progress == 1.0 and job.finished_at is not None
    error = {"type": "about:blank", "title": "Invalid input", "status": 422, "detail": "x"}
    assert store.finish_job("j2", status="failed", error=error)
    assert store.get_job("j2").error == error
    jobs, total = store.list_jobs(limit=10, offset=0, status="succeeded")
    assert total == 1 and jobs[0].job_id == "j1"


def test_crash_recovery_and_purge(store):
    for i in (1, 2, 3):
        store.create_job(_job(i))
    store.claim_job("w", "j1")
    store.claim_job("w", "j2")
    store.request_cancel("j2")
    assert store.requeue_or_interrupt_running() == 2
    assert store.get_job("j1").status == "interrupted" and store.get_job("j1").error["detail"]
    assert store.get_job("j2").status == "cancelled"
    assert store.get_job("j3").status == "queued"  # a queued job survives as is
    assert store.count_jobs("queued") == 1
    assert store.purge(older_than=time.time() + 1) == 2
    assert store.get_job("j1") is None and store.get_job("j3") is not None


def test_failed_write_leaves_nothing(store):
    store.create_job(_job(1))
    with pytest.raises(sqlite3.IntegrityError):
        store.create_job(_job(1))  # duplicate id: the transaction rolls back
    assert store.list_jobs(limit=10, offset=0)[1] == 1
    assert store.create_job(_job(2))  # and the store is still usable


def test_reopening_a_current_store_writes_nothing(tmp_path):
    """A store at this schema version opens without a write transaction, so a
    worker can still open (and read) it on a disk that became read-only."""
    SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0).close()
    again = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    assert again._conn.total_changes == 0 and again.schema_version() == SCHEMA_VERSION
    again.close()


def test_the_disk_reserve_is_held_in_real_blocks(tmp_path):
    s = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=1 << 20)
    st = s.reserve_path.stat()
    assert st.st_size == 1 << 20 and st.st_blocks * 512 >= 1 << 20  # not a sparse file
    assert s.check_ready()["reserve_bytes"] == 1 << 20
    s.close()


@pytest.mark.parametrize(("code", "status"), [(13, 507), (5, 503), (8, 503), (10, 503), (11, 503), (26, 503)])
def test_sqlite_storage_errors_map_to_store_problems(tmp_path, code, status):
    from service.store.sqlite import _fault

    exc = sqlite3.OperationalError("x")
    exc.sqlite_errorcode = code
    exc.sqlite_errorname = f"SQLITE_{code}"
    assert _fault(exc, tmp_path / "s.sqlite3").status == status


def test_constraint_errors_stay_bugs(store):
    """An IntegrityError is our SQL's fault, not the storage's: it is not hidden as a 503."""
    with pytest.raises(sqlite3.IntegrityError):
        store._transact(lambda db: db.execute("INSERT INTO jobs (job_id) VALUES (NULL)"))


def test_a_version_1_store_is_migrated_and_counts_producers(tmp_path):
    path = tmp_path / "v1.db"
    first = SQLiteStore(path)
    first.put_motion(StoredMotion("a", b"{}", {"id": "a"}, created_at=1.0))
    first.close()
    db = sqlite3.connect(path)
    db.execute("ALTER TABLE motions DROP COLUMN producers")  # the version-1 table
    db.execute("UPDATE schema_version SET version = 1")
    db.commit()
    db.close()
    store = SQLiteStore(path)
    try:
        assert store.schema_version() == SCHEMA_VERSION == 2
        assert not store.put_motion(StoredMotion("a", b"other", {}, created_at=2.0))  # a second producer
        assert not store.release_motion("a") and store.get_motion("a").payload == b"{}"
        assert store.release_motion("a") and store.get_motion("a") is None
        assert not store.release_motion("a")
    finally:
        store.close()
