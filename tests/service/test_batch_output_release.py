"""A cancelled batch never deletes an output another job or client also produced.

Stored ids are content-keyed: two batches of the same retime, or a client
uploading what a batch produced, share one id. A cancelled (or failed) batch
releases its outputs; only the last producer's release deletes one. Before,
the cancelled batch deleted every output it had created, under the other
job's result (or the client's upload) that named it.

The interleavings are forced (a progress callback runs the other producer
between the first batch storing its output and seeing its cancel), on a real
SQLite store; the last test runs the same through the HTTP API.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from motioncore import format_bvh
from service.jobs import runner
from service.jobs.runner import JobCancelled
from service.motion_input import stored_motion
from service.store.sqlite import SQLiteStore
from tests.service.conftest import walk_motion

PARAMS = {"factor": 1.5, "method": "resample"}


@pytest.fixture
def store(tmp_path: Path) -> Any:
    s = SQLiteStore(tmp_path / "store.db")
    yield s
    s.close()


def _input(store: Any) -> str:
    record = stored_motion(walk_motion(120), name="walk.bvh")
    store.put_motion(record, holder="upload")
    return record.motion_id


def _batch(store: Any, motion_id: str, progress: Any = lambda p: True, holder: str | None = None) -> dict[str, Any]:
    return runner.execute_operation(runner.BATCH_OPERATION,
                                    {"operation": "retime", "motion_ids": [motion_id], "params": PARAMS},
                                    store=store, progress=progress, holder=holder)


def _cancelled_after_storing(store: Any, motion_id: str, meanwhile: Any) -> list[Any]:
    """Run a batch whose cancel is seen after its output is stored; ``meanwhile()``
    runs in between (the other producer). Returns ``[meanwhile()]``."""
    ran = []

    def progress(p: float) -> bool:
        if store.count_motions() == 2 and not ran:  # the input and this batch's output
            ran.append(meanwhile())
            return False  # the cancel
        return True

    with pytest.raises(JobCancelled):
        _batch(store, motion_id, progress)
    assert ran, "the other producer ran"
    return ran


def test_a_cancelled_batch_keeps_an_output_a_concurrent_batch_found_stored(store):
    source = _input(store)
    other: list[dict[str, Any]] = []
    _cancelled_after_storing(store, source, lambda: other.append(_batch(store, source)))
    item = other[0]["items"][0]
    assert item["ok"] and item["output_created"] is False  # it found the cancelled batch's output
    kept = store.get_motion(item["output_motion_id"])
    assert kept is not None, "the other batch's result names a motion that is gone"
    assert kept.summary["name"] == "walk_retimed.bvh"


def test_a_cancelled_batch_keeps_an_output_a_client_uploaded_meanwhile(store):
    source = _input(store)
    out_id: list[str] = []

    def upload() -> bool:
        # The client uploads what the batch produced: the same content, so the same id.
        record = stored_motion(runner._operation("retime").execute(
            {**PARAMS, "motion_id": source}, store=store, progress=lambda p: True).motion, name="mine.bvh")
        out_id.append(record.motion_id)
        return store.put_motion(record, holder="client")  # False: "already stored", as POST /v1/motions says 200

    ran = _cancelled_after_storing(store, source, upload)
    assert ran == [False], "the client's upload did not find the batch's output (the ids differ)"
    assert store.get_motion(out_id[0]) is not None


def test_an_output_only_the_cancelled_batch_produced_is_deleted(store):
    source = _input(store)
    with pytest.raises(JobCancelled):
        _batch(store, source, lambda p: store.count_motions() < 2)
    assert store.count_motions() == 1  # the input alone


def test_the_last_producers_release_deletes(store):
    source = _input(store)
    first = _batch(store, source, holder="job:1")["items"][0]
    second = _batch(store, source, holder="job:2")["items"][0]
    assert first["output_motion_id"] == second["output_motion_id"]
    assert (first["output_created"], second["output_created"]) == (True, False)
    runner.drop_batch_outputs(store, [first], "job:1")
    runner.drop_batch_outputs(store, [first], "job:1")  # twice: still only its own hold
    assert store.get_motion(first["output_motion_id"]) is not None
    runner.drop_batch_outputs(store, [second], "job:2")
    assert store.get_motion(first["output_motion_id"]) is None
    assert store.get_motion(source) is not None


def test_an_upload_after_a_batch_output_survives_the_batchs_cancel_over_http(make_client, tmp_path):
    """The same through the API: the batch's output is uploaded by a client
    (200, already stored); the batch is then cancelled (its release runs as a
    cancelled job's does); the client's motion is still there."""
    with make_client() as client:
        source = client.post("/v1/motions", files={"file": ("walk.bvh", format_bvh(walk_motion(120)))}).json()
        store = client.app.state.store
        item = _batch(store, source["id"], holder="job:1")["items"][0]
        out = client.get(f"/v1/motions/{item['output_motion_id']}")
        assert out.status_code == 200
        again = client.post("/v1/motions", params={"name": "mine.bvh"}, json=out.json())
        assert again.status_code == 200 and again.json()["id"] == item["output_motion_id"], again.text[:200]
        runner.drop_batch_outputs(store, [item], "job:1")  # what a cancelled or failed batch does
        assert client.get(f"/v1/motions/{item['output_motion_id']}").status_code == 200
