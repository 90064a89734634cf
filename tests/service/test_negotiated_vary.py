"""A motion operation's answer is JSON or BVH by ``Accept``, so it says ``Vary:
Accept`` (h-user11: a ``POST /v1/retime`` JSON answer said ``Vary:
Accept-Encoding`` only, where ``GET /v1/motions/{id}`` says both)."""

from __future__ import annotations

import pytest

from motioncore import format_bvh, motion_to_json
from service.jobs import runner
from tests.service.conftest import walk_motion

WALK = walk_motion(120)


def _vary(response) -> list[str]:
    return [v.strip().lower() for v in response.headers.get("vary", "").split(",") if v.strip()]


@pytest.mark.parametrize("accept", ["application/json", "application/x-bvh"])
@pytest.mark.parametrize("path, body", [("/v1/retime", {"factor": 2.0}), ("/v1/filter", {"filter": "texture_gain",
                                                                                          "gain": 0.5})])
def test_a_motion_answer_varies_on_accept_and_on_accept_encoding(client, accept, path, body):
    r = client.post(path, json={"motion": motion_to_json(WALK), **body},
                    headers={"Accept": accept, "Accept-Encoding": "gzip"})
    assert r.status_code == 200, r.text[:300]
    assert r.headers["content-type"].startswith(accept)
    assert "accept" in _vary(r) and "accept-encoding" in _vary(r), r.headers.get("vary")
    assert len(_vary(r)) == len(set(_vary(r)))  # each once


def test_a_multipart_retime_says_vary_accept_too(client):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(WALK))}, data={"factor": "2"})
    assert r.status_code == 200 and "accept" in _vary(r)


def _finished_job(client, path: str, body: dict) -> str:
    r = client.post(path, json={"motion": motion_to_json(WALK), **body}, headers={"Prefer": "respond-async"})
    assert r.status_code == 202, r.text[:300]
    job_id = r.json()["id"]
    # The embedded pass has no workers (workers=0): run it in this thread. In
    # the Celery pass a worker may claim it first (run_job: None); wait for it.
    outcome = runner.run_job(client.app.state.store, job_id, worker="w1")
    for _ in range(60):
        if outcome is not None:
            break
        job = client.get(f"/v1/jobs/{job_id}", headers={"Prefer": "wait=5"}).json()
        outcome = job["status"] if job["status"] in ("succeeded", "failed", "cancelled") else None
    assert outcome == "succeeded"
    return job_id


@pytest.mark.parametrize("accept", ["application/json", "application/x-bvh"])
def test_a_job_result_varies_on_accept(client, accept):
    """``GET /v1/jobs/{id}/result`` is JSON or BVH by ``Accept`` too (it said
    ``Vary: Accept-Encoding`` only)."""
    job_id = _finished_job(client, "/v1/retime", {"factor": 2.0})
    r = client.get(f"/v1/jobs/{job_id}/result", headers={"Accept": accept, "Accept-Encoding": "gzip"})
    assert r.status_code == 200 and r.headers["content-type"].startswith(accept), r.text[:300]
    assert "accept" in _vary(r) and "accept-encoding" in _vary(r), r.headers.get("vary")
    assert len(_vary(r)) == len(set(_vary(r)))


def test_a_job_result_without_a_motion_says_vary_accept_too(client):
    job_id = _finished_job(client, "/v1/cycles", {})
    r = client.get(f"/v1/jobs/{job_id}/result", headers={"Accept": "application/json, application/x-bvh;q=0.5"})
    assert r.status_code == 200 and "accept" in _vary(r), r.headers.get("vary")


def test_a_stored_motion_says_vary_accept_once(client):
    motion_id = client.post("/v1/motions", json=motion_to_json(WALK)).json()["id"]
    r = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "gzip"})
    assert r.status_code == 200 and _vary(r).count("accept") == 1, r.headers.get("vary")
