"""A job's status keeps the parser warnings its 202 carried (issue 14 leftover):
``GET /v1/jobs/{id}`` and the job listing say them while the job waits, runs and
after it ended, and say nothing (no ``warnings`` key) for a clean upload."""

from __future__ import annotations

import re
from typing import Any

import pytest

from service.store.base import JobRecord


def _lying(walk_bvh: bytes) -> tuple[bytes, int]:
    """The walk with a ``Frames:`` count 7 over its rows: the parser warns, the rows win."""
    n_rows = int(re.search(rb"Frames:\s*(\d+)", walk_bvh).group(1))
    return re.sub(rb"Frames:\s*\d+", b"Frames: %d" % (n_rows + 7), walk_bvh), n_rows


def _submit(client: Any, bvh: bytes) -> Any:
    r = client.post("/v1/retime", files={"file": ("walk.bvh", bvh, "application/x-bvh")},
                    data={"factor": "2"}, headers={"Prefer": "respond-async"})
    assert r.status_code == 202, r.text[:300]
    return r


@pytest.mark.embedded_only  # workers=0 keeps the job queued
def test_a_queued_jobs_status_says_the_warnings_of_its_202(client, walk_bvh):
    lying, n_rows = _lying(walk_bvh)
    accepted = _submit(client, lying).json()  # workers=0: the job stays queued
    assert len(accepted["warnings"]) == 1 and f"Frames: {n_rows + 7}" in accepted["warnings"][0]
    status = client.get(f"/v1/jobs/{accepted['id']}")
    assert status.status_code == 200 and status.json()["status"] == "queued"
    assert status.json()["warnings"] == accepted["warnings"]
    listed = {job["id"]: job for job in client.get("/v1/jobs").json()["items"]}
    assert listed[accepted["id"]]["warnings"] == accepted["warnings"]


def test_a_clean_uploads_job_status_has_no_warnings_key(client, walk_bvh):
    accepted = _submit(client, walk_bvh).json()
    assert "warnings" not in accepted
    assert "warnings" not in client.get(f"/v1/jobs/{accepted['id']}").json()
    assert all("warnings" not in job for job in client.get("/v1/jobs").json()["items"])


def test_a_finished_job_keeps_its_warnings_in_status_result_and_cancel(make_client, walk_bvh):
    lying, _ = _lying(walk_bvh)
    with make_client(workers=1, job_worker_mode="thread") as client:
        accepted = _submit(client, lying).json()
        done = client.get(f"/v1/jobs/{accepted['id']}", headers={"Prefer": "wait=30"}).json()
        assert done["status"] == "succeeded", done
        assert done["warnings"] == accepted["warnings"]
        assert client.get(f"/v1/jobs/{accepted['id']}/result").json()["warnings"] == accepted["warnings"]
        # DELETE of a finished job answers its state as it is: the warnings included.
        assert client.delete(f"/v1/jobs/{accepted['id']}").json()["warnings"] == accepted["warnings"]


@pytest.mark.embedded_only  # workers=0 keeps the row queued
def test_a_job_stored_without_warnings_still_reads(client):
    """A row from before (``extra`` without ``warnings``, or empty) answers as it did."""
    store = client.app.state.store
    for job_id, extra in (("old0", {}), ("old1", {"source_name": "walk.bvh"})):
        store.create_job(JobRecord(job_id=job_id, operation="cycles", params={"motion_id": "x"}, extra=extra))
        r = client.get(f"/v1/jobs/{job_id}")
        assert r.status_code == 200, r.text[:300]
        assert r.json()["status"] == "queued" and "warnings" not in r.json()


def test_the_openapi_document_declares_a_jobs_warnings(client):
    schema = client.get("/openapi.json").json()["components"]["schemas"]["JobOut"]
    assert schema["properties"]["warnings"]["type"] == "array"
    assert "warnings" not in schema.get("required", [])
