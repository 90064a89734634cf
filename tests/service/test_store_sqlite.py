"""The SQLite store against the Store contract (service/store/base.py)."""

from __future__ import annotations

import sqlite3
import threading
import time

import orjson
import pytest

from service.store.base import JobRecord, Store, StoredMotion
from service.store.sqlite import _MIGRATIONS, SCHEMA_VERSION, SQLiteStore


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
    assert store.put_motion(m, holder="t")
    assert not store.put_motion(StoredMotion("a", b"other", {}, 2.0), holder="t")  # no overwrite
    assert store.get_motion("a").payload == b'{"x":1}'
    assert store.get_motion_summary("a") == {"id": "a", "n_frames": 3} and store.get_motion_summary("z") is None
    store.put_motion(StoredMotion("b", b"{}", {"id": "b"}, created_at=2.0), holder="t")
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


def _old_store(path, version: int, producers: dict[str, int]) -> None:
    """A store as version ``version`` of this code left it (its own migration
    steps), with motions held ``producers[id]`` times (version 2 counted them;
    version 1 could not) and one finished job with a result."""
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
    for step in _MIGRATIONS[:version]:
        db.executescript(step)
    db.execute("INSERT INTO schema_version (version) VALUES (?)", (version,))
    for k, (motion_id, n) in enumerate(producers.items()):
        db.execute("INSERT INTO motions (motion_id, payload, summary, created_at) VALUES (?, ?, ?, ?)",
                   (motion_id, f"payload-{motion_id}".encode(), '{"name": "x"}', float(k)))
        if version >= 2:
            db.execute("UPDATE motions SET producers = ? WHERE motion_id = ?", (n, motion_id))
    db.execute("INSERT INTO jobs (job_id, operation, params, status, created_at) "
               "VALUES ('j', 'cycles', '{}', 'succeeded', 1.0)")
    db.execute("INSERT INTO results (job_id, result) VALUES ('j', X'7b7d')")
    db.commit()
    db.close()


@pytest.mark.parametrize("version", [1, 2])
def test_an_older_store_is_migrated_each_counted_producer_a_legacy_holder(tmp_path, version):
    path = tmp_path / f"v{version}.db"
    counts = {"a": 1, "b": 3} if version == 2 else {"a": 1, "b": 1}
    _old_store(path, version, counts)
    store = SQLiteStore(path)
    try:
        assert store.schema_version() == SCHEMA_VERSION == 3
        # Nothing lost: every motion (payload, summary) and the job with its result.
        assert store.get_motion("b").payload == b"payload-b" and store.get_motion_summary("a") == {"name": "x"}
        assert store.get_job("j").status == "succeeded" and store.get_result("j") == b"{}"
        holders = store._read("SELECT motion_id, holder FROM motion_holds ORDER BY motion_id, holder")
        assert holders == [(m, f"legacy-{i}") for m, n in counts.items() for i in range(1, n + 1)]
        assert "producers" not in [row[1] for row in store._read("PRAGMA table_info(motions)")]
        for i in range(1, counts["b"]):
            assert store.release_motion("b", f"legacy-{i}").released and store.get_motion("b") is not None
        last = store.release_motion("b", f"legacy-{counts['b']}")
        assert (last.released, last.deleted, last.holds_left) == (True, True, 0) and store.get_motion("b") is None
        assert store.get_motion("a") is not None
    finally:
        store.close()
    SQLiteStore(path).close()  # reopening migrates nothing


def test_holds_are_per_holder_and_a_release_is_idempotent(store):
    motion = StoredMotion("a", b"{}", {"id": "a"}, 1.0)
    assert store.put_motion(motion, holder="alice")
    assert not store.put_motion(motion, holder="alice")  # found: alice holds it already, no second hold
    assert store.hold_motion("a", "bob") and store.hold_motion("a", "bob")
    assert not store.hold_motion("missing", "bob")
    first = store.release_motion("a", "alice")
    assert (first.released, first.deleted, first.holds_left) == (True, False, 1)
    again = store.release_motion("a", "alice")  # a retried release: bob's hold is not dropped
    assert (again.released, again.deleted, again.holds_left) == (False, False, 1)
    assert store.get_motion("a") is not None
    assert store.release_motion("a", "carol").released is False  # never held it: nothing changes
    last = store.release_motion("a", "bob")
    assert (last.released, last.deleted, last.holds_left) == (True, True, 0) and store.get_motion("a") is None
    assert store.release_motion("a", "bob") == type(last)(released=False, deleted=False, holds_left=0)


def test_deleting_a_motion_drops_its_holds(store):
    store.put_motion(StoredMotion("a", b"{}", {"id": "a"}, 1.0), holder="alice")
    assert store.delete_motion("a")
    assert store._read("SELECT count(*) FROM motion_holds")[0][0] == 0
    assert store.put_motion(StoredMotion("a", b"{}", {"id": "a"}, 2.0), holder="bob")  # stored anew
    assert store.release_motion("a", "alice").released is False
