"""A job's result keeps what its upload came with (issue 14, user walkthrough 10):
``GET /v1/jobs/{id}/result`` of a multipart upload is named after the file and
says its parser's warnings, exactly as the synchronous answer does."""

from __future__ import annotations

import re
from typing import Any

import pytest


def _lying(walk_bvh: bytes) -> bytes:
    """The walk with a ``Frames:`` count 7 over its rows: the parser warns, the rows win."""
    n_rows = int(re.search(rb"Frames:\s*(\d+)", walk_bvh).group(1))
    return re.sub(rb"Frames:\s*\d+", b"Frames: %d" % (n_rows + 7), walk_bvh)


def _finished(client: Any, submitted: Any) -> dict[str, Any]:
    assert submitted.status_code == 202, submitted.text[:300]
    job = client.get(submitted.headers["Location"], headers={"Prefer": "wait=30"}).json()
    assert job["status"] == "succeeded", job
    return job


@pytest.fixture
def worker_client(make_client: Any) -> Any:
    with make_client(workers=1, job_worker_mode="thread") as c:
        yield c


def test_an_uploads_job_result_is_named_and_warned_as_the_synchronous_answer(worker_client, walk_bvh):
    client = worker_client
    upload = {"files": {"file": ("runs/frames_claims_more.bvh", _lying(walk_bvh), "application/x-bvh")},
              "data": {"factor": "2"}}
    bvh = {"Accept": "application/x-bvh"}
    sync = client.post("/v1/retime", **upload, headers=bvh)
    assert sync.status_code == 200, sync.text[:300]
    job = _finished(client, client.post("/v1/retime", **upload, headers={"Prefer": "respond-async"}))

    result = client.get(f"/v1/jobs/{job['id']}/result", headers=bvh)
    assert result.status_code == 200, result.text[:300]
    assert result.headers["content-disposition"] == sync.headers["content-disposition"]
    assert 'filename="frames_claims_more_retimed.bvh"' in result.headers["content-disposition"]
    assert result.headers["cadence-warnings"] == sync.headers["cadence-warnings"]
    assert "Frames:" in result.headers["cadence-warnings"]
    assert result.text == sync.text

    # The JSON result has them as `warnings`, the synchronous JSON answer's list.
    sync_json = client.post("/v1/retime", **upload).json()
    job_json = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert job_json["warnings"] == sync_json["warnings"] and len(job_json["warnings"]) == 1
    assert job_json["report"]["n_frames_out"] == sync_json["report"]["n_frames_out"]


def test_a_clean_upload_names_its_result_and_sends_no_warnings(worker_client, walk_bvh):
    client = worker_client
    job = _finished(client, client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh, "application/x-bvh")},
                                        data={"factor": "2"}, headers={"Prefer": "respond-async"}))
    result = client.get(f"/v1/jobs/{job['id']}/result", headers={"Accept": "application/x-bvh"})
    assert 'filename="walk_retimed.bvh"' in result.headers["content-disposition"]
    assert "cadence-warnings" not in result.headers
    assert "warnings" not in client.get(f"/v1/jobs/{job['id']}/result").json()


def test_an_inline_motions_job_result_is_named_by_the_job(worker_client, walk_json):
    client = worker_client
    job = _finished(client, client.post("/v1/filter", json={"motion": walk_json, "filter": "texture_gain", "gain": 0.5},
                                        headers={"Prefer": "respond-async"}))
    result = client.get(f"/v1/jobs/{job['id']}/result", headers={"Accept": "application/x-bvh"})
    assert result.status_code == 200, result.text[:300]
    assert f'filename="{job["id"]}.bvh"' in result.headers["content-disposition"]
    assert "cadence-warnings" not in result.headers


def test_the_synchronous_answer_and_a_jobs_result_add_warnings_by_one_rule():
    """One function says when and how an answer carries the upload's warnings
    (review: ``_with_warnings`` was written in both routers)."""
    from service.routers import jobs, operations

    assert operations.with_warnings is jobs.with_warnings
    body = {"report": {"n_frames": 3}}
    assert jobs.with_warnings(body, []) is body  # no warnings: the result exactly
    assert jobs.with_warnings(body, ("Frames: says 4",)) == {**body, "warnings": ["Frames: says 4"]}
    assert jobs._result_with_warnings(b"[1]", ["w"]) == b"[1]"  # not an object: as stored
