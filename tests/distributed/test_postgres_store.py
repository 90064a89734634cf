"""PostgresStore: the same observable behaviour as SQLiteStore, plus leases.

The parity test runs one script of Store calls on both stores and compares
every return value (timestamps aside); the rest checks what only a shared
database needs: concurrent claims, leases, takeover, re-queueing, migrations.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Iterator

import pytest

from service.store.base import JobRecord, StoredMotion
from service.store.sqlite import SQLiteStore
from tests.distributed import servers

pytestmark = pytest.mark.distributed


@pytest.fixture
def pg_url(postgres_server: servers.PostgresServer) -> str:
    postgres_server.truncate()
    return postgres_server.url


@pytest.fixture
def pg(pg_url: str) -> Iterator[Any]:
    from service.store.postgres import PostgresStore

    store = PostgresStore(pg_url, lease_s=0.5, pool_size=4)
    yield store
    store.close()


def _normalise(value: Any) -> Any:
    """Return values with the clock-dependent fields blanked (they differ by design)."""
    if isinstance(value, JobRecord):
        d = asdict(value)
        for key in ("started_at", "finished_at"):
            d[key] = d[key] is not None
        return d
    if isinstance(value, StoredMotion):
        return asdict(value)
    if isinstance(value, tuple):
        return tuple(_normalise(v) for v in value)
    if isinstance(value, list):
        return [_normalise(v) for v in value]
    return value


def _script(store: Any) -> list[Any]:
    """Every Store method, including the edge cases, in one deterministic sequence."""
    out: list[Any] = []
    summary = {"n_frames": 120, "channels": ["Hips.Xposition", "Hips.Zrotation"], "fps": 30.0, "z": 1, "a": 2}
    out.append(store.put_motion(StoredMotion("m1", b"payload-1", summary, 100.0), holder="t"))
    out.append(store.put_motion(StoredMotion("m1", b"other", {}, 200.0), holder="t"))  # same id: no change
    out.append(store.put_motion(StoredMotion("m2", b"payload-2", {"n_frames": 3}, 101.0), holder="t"))
    out.append(store.get_motion("m1"))
    out.append(store.get_motion("missing"))
    out.append(store.get_motion_summary("m1"))
    out.append(store.get_motion_summary("missing"))
    out.append(store.put_motion(StoredMotion("m1", b"other", {}, 300.0), holder="u"))  # found: u holds it too
    out.append(store.release_motion("m1", "t"))  # u's hold is left, the motion stays
    out.append(store.release_motion("m1", "t"))  # again: idempotent, u's hold is not dropped
    out.append(store.hold_motion("m1", "v"))  # found: v holds it, without a payload
    out.append(store.hold_motion("m1", "v"))  # once
    out.append(store.hold_motion("missing", "v"))
    out.append(store.release_motion("m1", "u"))  # v's hold is still left
    out.append(store.get_motion_summary("m1") is not None)
    out.append(store.put_motion(StoredMotion("m3", b"3", {}, 102.0), holder="w"))
    out.append(store.release_motion("m3", "nobody"))  # never held: nothing changes
    out.append(store.release_motion("m3", "w"))  # the last hold: deleted
    out.append(store.release_motion("m3", "w"))  # gone
    out.append(store.list_motions(limit=1, offset=0))
    out.append(store.list_motions(limit=10, offset=1))
    out.append(store.count_motions())
    out.append(store.delete_motion("m2"))
    out.append(store.delete_motion("m2"))
    for i in range(4):
        job = JobRecord(f"j{i}", "retime", {"motion_id": "m1", "factor": 1.5 + i, "b": [1, {"c": None}]},
                        created_at=1000.0 + i)
        out.append(store.create_job(job, max_queued=3))
    out.append(store.count_jobs("queued"))
    out.append(store.get_job("j0"))
    out.append(store.claim_job("w1"))  # the oldest: j0
    out.append(store.claim_job("w2", "j0"))  # already running
    out.append(store.claim_job("w2", "j2"))
    out.append(store.update_progress("j0", 0.4))
    out.append(store.update_progress("j0", 0.2))  # progress never goes back
    out.append(store.update_progress("j0", 7.0))  # clamped
    out.append(store.get_job("j0"))
    out.append(store.update_progress("j1", 0.5))  # queued: not running
    out.append(store.request_cancel("j1"))  # queued → cancelled at once
    out.append(store.request_cancel("j2"))  # running → flag
    out.append(store.update_progress("j2", 0.5))  # cancel requested: False
    out.append(store.request_cancel("nope"))
    out.append(store.finish_job("j0", status="succeeded", result=b'{"ok":1}'))
    out.append(store.finish_job("j0", status="failed", error={"title": "late"}))  # first finisher wins
    out.append(store.get_result("j0"))
    out.append(store.get_result("j2"))
    with pytest.raises(ValueError):
        store.finish_job("j2", status="running")
    out.append(store.finish_job("j2", status="cancelled"))
    out.append(store.list_jobs(limit=10, offset=0))
    out.append(store.list_jobs(limit=1, offset=1, status="cancelled"))
    out.append(store.create_job(JobRecord("j9", "cycles", {}, created_at=2000.0)))
    out.append(store.claim_job("w3", "j9"))
    out.append(store.requeue_or_interrupt_running(worker="someone-else"))
    out.append(store.requeue_or_interrupt_running(worker="w3"))
    out.append(store.get_job("j9"))
    out.append(store.purge(older_than=0.0))
    out.append(store.purge(older_than=time.time() + 10))
    out.append(store.list_jobs(limit=10, offset=0))
    out.append(store.get_result("j0"))
    return out


def test_same_results_as_sqlite(pg: Any, tmp_path: Path) -> None:
    sqlite = SQLiteStore(tmp_path / "parity.sqlite3")
    try:
        expected = _normalise(_script(sqlite))
    finally:
        sqlite.close()
    got = _normalise(_script(pg))
    for i, (a, b) in enumerate(zip(expected, got)):
        assert a == b, f"step {i}: sqlite {a!r} != postgres {b!r}"
    assert len(expected) == len(got)


def test_concurrent_claims_take_each_job_once(pg_url: str) -> None:
    from service.store.postgres import PostgresStore

    stores = [PostgresStore(pg_url, pool_size=2) for _ in range(4)]
    try:
        n_jobs = 60
        for i in range(n_jobs):
            assert stores[0].create_job(JobRecord(f"c{i:03d}", "cycles", {}, created_at=1.0 + i))
        claimed: dict[str, list[str]] = {}
        barrier = threading.Barrier(8)

        def claim_all(store: Any, name: str) -> None:
            barrier.wait()
            mine = claimed.setdefault(name, [])
            while (job := store.claim_job(name)) is not None:
                mine.append(job.job_id)

        threads = [threading.Thread(target=claim_all, args=(stores[i % 4], f"w{i}")) for i in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        everything = [j for ids in claimed.values() for j in ids]
        assert sorted(everything) == [f"c{i:03d}" for i in range(n_jobs)]  # each exactly once
        assert stores[1].count_jobs("running") == n_jobs
    finally:
        for s in stores:
            s.close()


def test_max_queued_holds_across_replicas(pg_url: str) -> None:
    from service.store.postgres import PostgresStore

    stores = [PostgresStore(pg_url, pool_size=2) for _ in range(3)]
    try:
        results: list[bool] = []
        lock = threading.Lock()

        def submit(store: Any, k: int) -> None:
            for i in range(10):
                ok = store.create_job(JobRecord(f"q{k}-{i}", "cycles", {}, created_at=time.time()), max_queued=12)
                with lock:
                    results.append(ok)

        threads = [threading.Thread(target=submit, args=(s, k)) for k, s in enumerate(stores)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert results.count(True) == 12
        assert stores[0].count_jobs("queued") == 12
    finally:
        for s in stores:
            s.close()


def test_lease_takeover_only_after_expiry(pg: Any) -> None:
    assert pg.create_job(JobRecord("L", "cycles", {}, created_at=1.0))
    assert pg.claim_job("dead-worker", "L").attempts == 1
    assert pg.reclaim_job("L", "w2") is None  # lease still live
    assert pg.heartbeat("L", "dead-worker")
    assert not pg.heartbeat("L", "w2")  # not its job
    time.sleep(0.7)  # lease_s = 0.5
    taken = pg.reclaim_job("L", "w2")
    assert taken is not None and (taken.worker, taken.attempts, taken.status) == ("w2", 2, "running")
    assert pg.reclaim_job("L", "w3") is None  # w2 now holds a fresh lease
    assert not pg.heartbeat("L", "dead-worker")  # the old worker lost it
    assert pg.finish_job("L", status="succeeded", result=b"r")
    time.sleep(0.7)
    assert pg.reclaim_job("L", "w3") is None  # terminal jobs are never taken over


def test_requeue_expired_hands_each_job_to_one_reaper(pg: Any, pg_url: str) -> None:
    from service.store.postgres import PostgresStore

    other = PostgresStore(pg_url, pool_size=2)
    try:
        for name in ("a", "b", "c", "d"):
            assert pg.create_job(JobRecord(name, "cycles", {}, created_at=time.time()))
            assert pg.claim_job("dead", name) is not None
        pg.request_cancel("c")
        assert pg.update_progress("d", 0.5)
        time.sleep(0.7)
        # d keeps reporting: its lease is live, it is not re-queued.
        assert pg.update_progress("d", 0.6)
        got: list[list[str]] = []
        barrier = threading.Barrier(2)

        def reap(store: Any) -> None:
            barrier.wait()
            got.append(store.requeue_expired(max_attempts=3))

        threads = [threading.Thread(target=reap, args=(s,)) for s in (pg, other)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=30)
        assert sorted(got[0] + got[1]) == ["a", "b"]  # each once; c cancelled; d alive
        assert (pg.get_job("a").status, pg.get_job("a").worker) == ("queued", None)
        assert pg.get_job("c").status == "cancelled"
        assert pg.get_job("d").status == "running"
        # A job whose worker keeps dying stops coming back.
        for attempt in range(2, 4):
            assert pg.claim_job("dead", "a").attempts == attempt
            time.sleep(0.7)
            requeued = pg.requeue_expired(max_attempts=3)
            assert ("a" in requeued) == (attempt < 3)
        final = pg.get_job("a")
        assert final.status == "interrupted" and final.error["status"] == 503
        assert final.error["type"] == "urn:cadence:problem:job-interrupted" and "died 3 time(s)" in final.error["detail"]
    finally:
        other.close()


def test_migrations_are_idempotent_and_refuse_a_newer_schema(pg_url: str) -> None:
    import psycopg

    from service.store.postgres import SCHEMA_VERSION, PostgresStore

    first = PostgresStore(pg_url, pool_size=1)
    second = PostgresStore(pg_url, pool_size=1)  # reopening migrates nothing
    assert first.schema_version() == second.schema_version() == SCHEMA_VERSION
    first.close()
    second.close()
    with psycopg.connect(pg_url, autocommit=True) as conn:
        conn.execute("UPDATE schema_version SET version = %s", (SCHEMA_VERSION + 1,))
    try:
        with pytest.raises(RuntimeError, match="schema version"):
            PostgresStore(pg_url, pool_size=1)
    finally:
        with psycopg.connect(pg_url, autocommit=True) as conn:
            conn.execute("UPDATE schema_version SET version = %s", (SCHEMA_VERSION,))


def test_a_version_3_store_is_migrated_each_counted_producer_a_legacy_holder(
        postgres_server: servers.PostgresServer) -> None:
    """3 → 4: the producer counts become holders legacy-1 … legacy-N; no motion,
    job or result is lost, and a release by a legacy name is per holder."""
    import psycopg

    from service.store.postgres import _MIGRATIONS, SCHEMA_VERSION, PostgresStore

    pg_url = postgres_server.create_database(f"cadence_v3_{int(time.time() * 1000)}")
    with psycopg.connect(pg_url, autocommit=True) as conn:
        conn.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
        for step in _MIGRATIONS[:3]:
            conn.execute(step)
        conn.execute("INSERT INTO schema_version (version) VALUES (3)")
        for motion_id, producers in (("a", 1), ("b", 3)):
            conn.execute("INSERT INTO motions (motion_id, payload, summary, created_at, producers) "
                         "VALUES (%s, %s, '{\"name\": \"x\"}', 1.0, %s)",
                         (motion_id, f"payload-{motion_id}".encode(), producers))
        conn.execute("INSERT INTO jobs (job_id, operation, params, status, created_at) "
                     "VALUES ('j', 'cycles', '{}', 'succeeded', 1.0)")
        conn.execute("INSERT INTO results (job_id, result) VALUES ('j', '\\x7b7d')")
    store = PostgresStore(pg_url, pool_size=1)
    try:
        assert store.schema_version() == SCHEMA_VERSION == 4
        assert store.get_motion("b").payload == b"payload-b" and store.get_motion_summary("a") == {"name": "x"}
        assert store.get_job("j").status == "succeeded" and store.get_result("j") == b"{}"
        holders = store._read("SELECT motion_id, holder FROM motion_holds ORDER BY motion_id, holder")
        assert holders == [("a", "legacy-1"), ("b", "legacy-1"), ("b", "legacy-2"), ("b", "legacy-3")]
        assert store.release_motion("b", "legacy-2").released and store.get_motion("b") is not None
        assert not store.release_motion("b", "legacy-2").released  # idempotent
        store.release_motion("b", "legacy-1")
        last = store.release_motion("b", "legacy-3")
        assert (last.released, last.deleted, last.holds_left) == (True, True, 0) and store.get_motion("b") is None
    finally:
        store.close()


def test_failed_write_leaves_nothing(pg: Any) -> None:
    job = JobRecord("dup", "cycles", {"x": 1}, created_at=5.0)
    assert pg.create_job(job)
    import psycopg

    with pytest.raises(psycopg.IntegrityError):
        pg.create_job(replace(job, params={"x": 2}))
    assert pg.get_job("dup").params == {"x": 1}
    assert pg.count_jobs("queued") == 1


def test_check_ready_touches_data_and_lost_tables_are_a_503(postgres_server: servers.PostgresServer) -> None:
    """Issue 15 §4 on PostgreSQL: /readyz reads real rows and commits; a database
    whose data went away is StoreUnavailable (503), not a psycopg error (500)."""
    from service.store.base import StoreUnavailable
    from service.store.postgres import SCHEMA_VERSION, PostgresStore

    # Its own database: the tables are dropped below, and the session's server is shared.
    pg_url = postgres_server.create_database(f"cadence_faults_{int(time.time() * 1000)}")
    store = PostgresStore(pg_url, pool_size=1, connect_timeout_s=2)
    try:
        store.put_motion(StoredMotion("m", b"{}", {"id": "m"}, 1.0), holder="t")
        assert store.check_ready() == {"schema_version": SCHEMA_VERSION}
        import psycopg

        with psycopg.connect(pg_url, autocommit=True) as admin:  # end our connection, as a restart would
            admin.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                          "WHERE datname = current_database() AND pid <> pg_backend_pid()")
            admin.execute("DROP TABLE motions CASCADE")  # the data gone: not ready, never a 500
        with pytest.raises(StoreUnavailable):
            store.check_ready()
        with pytest.raises(StoreUnavailable):
            store.put_motion(StoredMotion("n", b"{}", {"id": "n"}, 2.0), holder="t")
    finally:
        store.close()
