"""A purge of a finished job releases the holds it kept (issue 14 leftover): a
batch holds its outputs for ``job:<id>``; once the job and its result are
purged nothing names that holder any more, so its holds went on until someone
released them by hand. Now the purge gives them up, as a release does: an
output only the job held is deleted, one another holder holds stays."""

from __future__ import annotations

import time
from typing import Any

import pytest

from motioncore import format_bvh
from tests.service.conftest import assert_problem, walk_motion

BVH = {"Content-Type": "application/x-bvh"}


def _upload(client: Any, n_frames: int, holder: str) -> str:
    r = client.post("/v1/motions", params={"holder": holder}, content=format_bvh(walk_motion(n_frames)), headers=BVH)
    assert r.status_code in (200, 201), r.text[:300]
    return r.json()["id"]


def _batch(client: Any, motion_id: str) -> tuple[str, str]:
    """A finished batch retime of ``motion_id``: its job id and its stored output's id."""
    r = client.post("/v1/jobs", json={"operation": "batch",
                                      "params": {"operation": "retime", "motion_ids": [motion_id],
                                                 "params": {"factor": 2.0}}})
    assert r.status_code == 202, r.text[:300]
    job = client.get(r.headers["Location"], headers={"Prefer": "wait=60"}).json()
    assert job["status"] == "succeeded", job
    item = client.get(f"/v1/jobs/{job['id']}/result").json()["items"][0]
    assert item["ok"], item
    return job["id"], item["output_motion_id"]


def _release(client: Any, motion_id: str, holder: str) -> Any:
    return client.post(f"/v1/motions/{motion_id}/release", params={"holder": holder})


def _two_batches(client: Any) -> dict[str, str]:
    """Two finished batches: ``only``'s output is held by its job alone, ``shared``'s
    by its job and by a client that uploaded the same motion (``keeper``)."""
    sources = {name: _upload(client, n, holder="me") for name, n in (("only", 60), ("shared", 66))}
    (job_only, out_only), (job_shared, out_shared) = _batch(client, sources["only"]), _batch(client, sources["shared"])
    shared = client.get(f"/v1/motions/{out_shared}").json()  # its JSON form: the same content, the same id
    kept = client.post("/v1/motions", params={"holder": "keeper"}, json=shared)
    assert kept.status_code == 200 and kept.json()["id"] == out_shared  # the same motion: one more hold
    return {"job_only": job_only, "out_only": out_only, "job_shared": job_shared, "out_shared": out_shared,
            **{f"source_{k}": v for k, v in sources.items()}}


def _check_purged(client: Any, made: dict[str, str]) -> None:
    for job in ("job_only", "job_shared"):
        assert_problem(client.get(f"/v1/jobs/{made[job]}"), 404)
    assert_problem(client.get(f"/v1/motions/{made['out_only']}"), 404)  # its last hold went with its job
    assert client.get(f"/v1/motions/{made['out_shared']}").status_code == 200  # the keeper's hold stays
    after = _release(client, made["out_shared"], f"job:{made['job_shared']}").json()
    assert (after["released"], after["holds_left"]) == (False, 1)  # the purge had given it up already
    last = _release(client, made["out_shared"], "keeper").json()
    assert (last["released"], last["deleted"], last["holds_left"]) == (True, True, 0)
    for source in ("source_only", "source_shared"):  # the inputs are their uploader's
        assert client.get(f"/v1/motions/{made[source]}").status_code == 200


@pytest.mark.embedded_only  # the in-process queue purges as it starts
def test_the_purge_at_start_up_releases_a_purged_jobs_holds(make_client):
    with make_client(workers=1, job_worker_mode="thread") as client:
        made = _two_batches(client)
    time.sleep(0.01)
    with make_client(workers=1, job_worker_mode="thread", retention_s=0.005) as client:  # purges as it starts
        _check_purged(client, made)


def test_a_purge_of_the_store_releases_only_the_purged_jobs_holds(make_client):
    """On either store (SQLite, or PostgreSQL in the scale-out pass)."""
    with make_client(workers=1, job_worker_mode="thread") as client:
        store = client.app.state.store
        made = _two_batches(client)
        cutoff = time.time() + 0.001
        time.sleep(0.01)
        source_late = _upload(client, 72, holder="me")
        job_late, out_late = _batch(client, source_late)  # finished after the cutoff: kept
        assert store.purge(older_than=cutoff) >= 2
        _check_purged(client, made)
        assert client.get(f"/v1/jobs/{job_late}").status_code == 200
        assert client.get(f"/v1/motions/{out_late}").status_code == 200
        released = _release(client, out_late, f"job:{job_late}").json()
        assert (released["released"], released["deleted"]) == (True, True)  # its job's hold was still there
