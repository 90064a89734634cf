"""Storage faults (issue 15 §4): the store's file deleted, overwritten, read-only,
the disk full. Each answers 503 or 507 problem+json (never a 500), /readyz
fails, the process lives, and no write is acknowledged that did not reach the
store's file. Read-only and disk-full need root and ``mount`` (a read-only bind
mount, a small tmpfs); they skip with the reason where the machine refuses."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Iterator

import pytest

from service.jobs import runner
from service.store.base import JobRecord, StoredMotion, StoreFull, StoreUnavailable
from service.store.sqlite import SQLiteStore
from tests.service.conftest import assert_problem, walk_motion
from motioncore import format_bvh

pytestmark = pytest.mark.embedded_only


def _bvh(i: int, n_frames: int = 120) -> bytes:
    return format_bvh(walk_motion(n_frames + i)).encode()


def _upload(client, i: int, n_frames: int = 120):
    return client.post("/v1/motions", files={"file": (f"w{i}.bvh", _bvh(i, n_frames))})


def _mount(args: list[str]) -> str | None:
    """Run ``mount args``; None when it worked, else why not (the skip reason)."""
    if os.geteuid() != 0:
        return "needs root to mount"
    try:
        done = subprocess.run(["mount", *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"mount not available: {exc}"
    return None if done.returncode == 0 else f"mount refused here: {done.stderr.strip()}"


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 6 MB tmpfs (a disk that fills up fast)."""
    mount_point = tmp_path / "disk"
    mount_point.mkdir()
    why = _mount(["-t", "tmpfs", "-o", "size=6m", "tmpfs", str(mount_point)])
    if why:
        pytest.skip(f"disk-full test: {why}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], capture_output=True)


def _fill(disk: Path) -> None:
    """Fill ``disk`` to the last block with another file (as another program would)."""
    with open(disk / "filler", "wb", buffering=0) as f:
        block = b"\0" * 65536
        try:
            while True:
                f.write(block)
                f.flush()
        except OSError:
            pass
        try:
            while True:
                f.write(b"\0" * 512)
                f.flush()
        except OSError:
            pass


# -- the file deleted while the service runs ------------------------------------------


def test_deleted_store_answers_503_and_acknowledges_nothing(make_client, make_settings):
    settings = make_settings()
    with make_client(settings) as client:
        kept = _upload(client, 0).json()["id"]
        for f in Path(settings.data_dir).glob("cadence.sqlite3*"):
            f.unlink()
        body = assert_problem(_upload(client, 1), 503)
        assert body["type"] == "urn:cadence:problem:store-unavailable" and "deleted" in body["detail"]
        assert assert_problem(client.get(f"/v1/motions/{kept}"), 503)
        assert_problem(client.delete(f"/v1/motions/{kept}"), 503)
        assert_problem(client.post("/v1/retime", headers={"Prefer": "respond-async"},
                                   json={"motion_id": kept, "factor": 1.5}), 503)
        assert "deleted" in assert_problem(client.get("/readyz"), 503)["detail"]
        assert client.get("/healthz").status_code == 200
    with make_client(settings) as client:  # a restart: a new, empty store, and no write was acknowledged
        assert client.get("/v1/motions").json()["total"] == 0


def test_a_write_whose_file_goes_away_meanwhile_is_not_acknowledged(tmp_path):
    store = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)

    def insert_then_lose_the_file(db):
        db.execute("INSERT INTO motions (motion_id, payload, summary, created_at) VALUES ('m', x'00', '{}', 1.0)")
        os.unlink(tmp_path / "s.sqlite3")
        return True

    with pytest.raises(StoreUnavailable, match="deleted"):
        store._transact(insert_then_lose_the_file)
    store.close()


def test_deleted_wal_is_detected(tmp_path):
    store = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    store.put_motion(StoredMotion("a", b"{}", {"id": "a"}, 1.0), holder="t")
    os.unlink(tmp_path / "s.sqlite3-wal")
    with pytest.raises(StoreUnavailable, match="write-ahead log"):
        store.put_motion(StoredMotion("b", b"{}", {"id": "b"}, 2.0), holder="t")
    store.close()


# -- the file overwritten with garbage -------------------------------------------------


def test_garbage_store_answers_503_never_500(make_client, make_settings):
    settings = make_settings()
    with make_client(settings) as client:
        kept = _upload(client, 0).json()["id"]
        path = settings.sqlite_path
        with open(path, "r+b") as f:
            f.write(os.urandom(max(path.stat().st_size, 8192)))
        assert_problem(_upload(client, 1), 503)
        assert_problem(client.get(f"/v1/motions/{kept}"), 503)
        assert_problem(client.get("/v1/motions"), 503)
        assert_problem(client.get("/v1/jobs"), 503)
        assert "not a SQLite database" in assert_problem(client.get("/readyz"), 503)["detail"]


def test_sqlite_errors_of_the_storage_become_store_problems(tmp_path):
    """A file SQLite itself finds corrupt (header intact, pages garbage) is a 503 too."""
    path = tmp_path / "s.sqlite3"
    store = SQLiteStore(path, reserve_bytes=0)
    for i in range(50):
        store.put_motion(StoredMotion(f"m{i}", os.urandom(3000), {"id": f"m{i}"}, float(i)), holder="t")
    store._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    store.close()
    with open(path, "r+b") as f:  # keep page 1 (the header and schema), trash the rest
        f.seek(4096)
        f.write(os.urandom(path.stat().st_size - 4096))
    with pytest.raises(StoreUnavailable, match="malformed"):  # at start: a clear error, not a traceback
        SQLiteStore(path, reserve_bytes=0)


def test_no_memory_mapped_io(tmp_path):
    store = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    assert store._conn.execute("PRAGMA mmap_size").fetchone()[0] == 0
    store.close()


# -- the data dir read-only while the service runs -----------------------------------


def test_read_only_data_dir_answers_503_and_lives(make_client, make_settings):
    settings = make_settings()
    data = Path(settings.data_dir)
    data.mkdir(parents=True)
    with make_client(settings) as client:
        kept = _upload(client, 0).json()["id"]
        why = _mount(["--bind", "-o", "ro", str(data), str(data)])
        if why:
            pytest.skip(f"read-only test: {why}")
        try:
            body = assert_problem(_upload(client, 1), 503)
            assert "read-only" in body["detail"]
            assert_problem(client.delete(f"/v1/motions/{kept}"), 503)
            assert client.get(f"/v1/motions/{kept}").status_code == 200  # reads still work
            assert "read-only" in assert_problem(client.get("/readyz"), 503)["detail"]
        finally:
            subprocess.run(["umount", str(data)], check=True)
        assert client.get("/readyz").status_code == 200  # and it recovers with the disk


def test_store_file_made_read_only_by_its_permissions_answers_503(tmp_path, monkeypatch):
    """chmod a-w while running: our open fd could still write, but after a restart
    nothing could; the store says so now (as root, os.access is True: stand it in)."""
    store = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(store.path) else real_access(p, mode))
    with pytest.raises(StoreUnavailable, match="read-only"):
        store.put_motion(StoredMotion("a", b"{}", {"id": "a"}, 1.0), holder="t")
    assert store.count_motions() == 0  # reads still answer
    store.close()


# -- the disk full ------------------------------------------------------------------------


def test_disk_full_answers_507_and_delete_still_works(make_client, make_settings, small_disk):
    settings = make_settings(data_dir=small_disk / "data", store_reserve_mb=1)
    with make_client(settings) as client:
        ids = [_upload(client, i).json()["id"] for i in range(3)]
        _fill(small_disk)
        body = assert_problem(_upload(client, 10), 507)
        assert body["type"] == "urn:cadence:problem:insufficient-storage"
        # a job is refused, not accepted to sit queued forever
        assert_problem(client.post("/v1/retime", headers={"Prefer": "respond-async"},
                                   json={"motion_id": ids[0], "factor": 1.5}), 507)
        assert_problem(client.get("/readyz"), 503)
        free_before = os.statvfs(small_disk).f_bavail
        assert client.delete(f"/v1/motions/{ids[0]}").status_code == 204
        assert os.statvfs(small_disk).f_bavail > free_before  # the space came back
        assert client.get(f"/v1/motions/{ids[0]}").status_code == 404
        assert client.get(f"/v1/motions/{ids[1]}").status_code == 200
        os.unlink(small_disk / "filler")  # space again: writes work, readyz too
        assert _upload(client, 11).status_code == 201
        assert client.get("/readyz").status_code == 200


def test_disk_filled_by_uploads_refuses_before_the_last_byte(make_client, make_settings, small_disk):
    settings = make_settings(data_dir=small_disk / "data", store_reserve_mb=1)
    with make_client(settings) as client:
        statuses = [_upload(client, i, 1200).status_code for i in range(40)]
        assert 507 in statuses and 500 not in statuses, statuses
        stored = client.get("/v1/motions").json()["items"]
        assert client.delete(f"/v1/motions/{stored[0]['id']}").status_code == 204


def test_a_result_that_cannot_be_stored_fails_the_job(tmp_path, monkeypatch):
    class FullStore(SQLiteStore):
        def finish_job(self, job_id, *, status, result=None, error=None):
            if result is not None:
                raise StoreFull("the disk is full")
            return super().finish_job(job_id, status=status, result=result, error=error)

    store = FullStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    monkeypatch.setattr(runner, "execute_operation", lambda *a, **k: {"big": "result"})
    store.create_job(JobRecord(job_id="j", operation="cycles", params={}, created_at=1.0))
    assert runner.run_job(store, "j", worker="w") == "failed"
    job = store.get_job("j")
    assert job.status == "failed" and job.error["status"] == 507 and "could not be stored" in job.error["detail"]
    store.close()


def _report_no_free_space(monkeypatch, folder: Path) -> None:
    """Stand in a full disk under ``folder``: statvfs says 0 bytes are free there."""
    real_statvfs = os.statvfs

    class Full:
        def __init__(self, real):
            self.f_flag, self.f_frsize, self.f_bavail = real.f_flag, real.f_frsize, 0

    monkeypatch.setattr(os, "statvfs", lambda p: Full(real_statvfs(p)) if Path(p) == folder else real_statvfs(p))


def test_a_re_upload_on_a_full_disk_answers_200_and_counts_its_producer(make_client, make_settings, monkeypatch):
    """A motion the store holds already is found, not written again: no free-space
    check for its payload (before, the second put_motion ran it and answered 507)."""
    settings = make_settings()
    with make_client(settings) as client:
        first = _upload(client, 0)
        assert first.status_code == 201
        motion_id = first.json()["id"]
        _report_no_free_space(monkeypatch, settings.sqlite_path.parent)
        assert_problem(_upload(client, 1), 507)  # a new motion is refused: the stand-in works
        again = _upload(client, 0)
        assert again.status_code == 200 and again.json()["id"] == motion_id
        store = client.app.state.store
        released = store.release_motion(motion_id, first.json()["holder"])
        assert released.released and not released.deleted  # the re-upload held it too: one hold is left
        assert released.holds_left == 1 and again.json()["holder"] != first.json()["holder"]
        assert client.get(f"/v1/motions/{motion_id}").status_code == 200


def test_a_batch_result_the_store_holds_is_kept_on_a_full_disk(tmp_path, monkeypatch):
    from service.motion_input import stored_motion

    store = SQLiteStore(tmp_path / "s.sqlite3", reserve_bytes=0)
    motion = walk_motion(90)
    record = stored_motion(motion, name="w.bvh")
    assert store.put_motion(record, holder="t")
    _report_no_free_space(monkeypatch, tmp_path)
    with pytest.raises(StoreFull):
        store.put_motion(StoredMotion("other", record.payload, {"id": "other"}, 2.0), holder="t")
    assert runner._store_motion(motion, store=store, settings=None, name="w.bvh",
                                holder="job:j") == (record.motion_id, False)
    released = store.release_motion(record.motion_id, "t")
    assert released.released and not released.deleted and store.get_motion_summary(record.motion_id)
    assert not store.hold_motion("missing", "t")
    store.close()
