"""The job lifecycle through HTTP (TestClient with the lifespan, real worker processes).

Covers: submit → 202 + Location → poll → result; 404/409/422 problems; the 429
path with Retry-After; cancel of a queued and of a running job; a restart of the
app with a queued job that then runs; a job left running by a crash (at the
next start, and a worker process killed under a live app) → interrupted; batch.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

import orjson
import pytest

from motioncore import format_bvh, motion_to_json
from motioncore.bvh import parse_bvh
from service.store.base import JobRecord
from service.store.sqlite import SQLiteStore
from tests.service.conftest import assert_problem, walk_motion

TIMEOUT_S = 60.0


def _wait(client: Any, job_id: str, statuses: set[str], *, timeout_s: float = TIMEOUT_S) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in statuses:
            return job
        assert time.monotonic() < deadline, f"job {job_id} still {job['status']} after {timeout_s} s"
        time.sleep(0.05)


def _upload(client: Any, n_frames: int = 120) -> str:
    r = client.post("/v1/motions", content=orjson.dumps(motion_to_json(walk_motion(n_frames))),
                    headers={"Content-Type": "application/json"})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _short_stop(client: Any) -> None:
    # Tests cancel or finish their jobs; do not wait the production 10 s at shutdown.
    queue = client.app.state.queue
    if hasattr(queue, "stop_timeout_s"):
        queue.stop_timeout_s = 2.0


def _submit(client: Any, operation: str, params: dict[str, Any]) -> Any:
    return client.post("/v1/jobs", json={"operation": operation, "params": params})


def test_job_lifecycle_submit_poll_result(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        motion_id = _upload(client)
        r = _submit(client, "cycles", {"motion_id": motion_id, "track": False})
        assert r.status_code == 202, r.text
        job = r.json()
        assert r.headers["location"] == f"/v1/jobs/{job['id']}"
        assert job["status"] in ("queued", "running") and job["operation"] == "cycles"

        done = _wait(client, job["id"], {"succeeded", "failed"})
        assert done["status"] == "succeeded", done
        assert done["progress"] == 1.0 and done["error"] is None
        assert done["created_at"] <= done["started_at"] <= done["finished_at"]
        assert done["links"]["result"] == f"/v1/jobs/{job['id']}/result"

        result = client.get(done["links"]["result"])
        assert result.status_code == 200 and result.headers["content-type"].startswith("application/json")
        # The job's result is what the synchronous endpoint answers.
        sync = client.post("/v1/cycles", json={"motion_id": motion_id, "track": False})
        assert result.json() == sync.json()
        # The walk's period is 30 frames at 30 fps (the fixture's analytic value).
        assert result.json()["period_frames"] == pytest.approx(30.0, rel=0.05)

        # A cycles result is not a motion: no BVH form.
        assert_problem(client.get(done["links"]["result"], headers={"Accept": "application/x-bvh"}), 406)

        listing = client.get("/v1/jobs", params={"status": "succeeded"}).json()
        assert listing["total"] == 1 and listing["items"][0]["id"] == job["id"]
        assert client.get("/v1/jobs", params={"status": "queued"}).json()["total"] == 0


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_job_errors_are_problems(make_client: Any) -> None:
    with make_client(workers=0) as client:
        assert_problem(client.get("/v1/jobs/nope"), 404)
        assert_problem(client.get("/v1/jobs/nope/result"), 404)
        assert_problem(client.delete("/v1/jobs/nope"), 404)
        unknown = assert_problem(_submit(client, "levitate", {}), 422)
        assert "levitate" in unknown["detail"] and "cycles" in unknown["known"]
        assert_problem(_submit(client, "cycles", {}), 422)  # no motion
        assert_problem(_submit(client, "cycles", {"motion_id": "not-stored"}), 404)
        assert_problem(client.post("/v1/jobs", json={"operation": "cycles", "params": {}, "x": 1}), 422)
        broken = assert_problem(client.post("/v1/jobs", content=b"{", headers={"Content-Type": "application/json"}),
                                400)
        assert broken["type"] == "urn:cadence:problem:malformed-json" and (broken["line"], broken["column"]) == (1, 2)
        assert assert_problem(client.post("/v1/jobs", json=[{"operation": "cycles"}]),
                              400)["type"] == "urn:cadence:problem:malformed-request"
        assert assert_problem(client.post("/v1/jobs", content=b'{"operation": "cycles"}',
                                          headers={"Content-Type": "text/plain"}), 415)["supported"] == ["application/json"]
        missing = assert_problem(client.post("/v1/jobs", json={"params": {}}), 422)
        assert missing["errors"][0]["loc"] == ["operation"]
        assert_problem(client.get("/v1/jobs", params={"status": "sleeping"}), 422)
        assert_problem(client.get("/v1/jobs", params={"limit": 0}), 422)
        assert client.get("/v1/jobs").json() == {"items": [], "total": 0, "limit": 50, "offset": 0}

        queued = _submit(client, "cycles", {"motion_id": _upload(client)}).json()
        not_yet = assert_problem(client.get(f"/v1/jobs/{queued['id']}/result"), 409)
        assert not_yet["job_status"] == "queued"


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_queue_full_answers_429_with_retry_after(make_client: Any) -> None:
    with make_client(workers=0, max_queued_jobs=2) as client:
        motion_id = _upload(client)
        for _ in range(2):
            assert _submit(client, "cycles", {"motion_id": motion_id}).status_code == 202
        full = _submit(client, "cycles", {"motion_id": motion_id})
        body = assert_problem(full, 429)
        assert int(full.headers["retry-after"]) >= 1
        assert "2" in body["detail"]
        assert client.get("/v1/jobs").json()["total"] == 2  # the refused job was not stored
        # Cancelling one frees a place.
        first = client.get("/v1/jobs").json()["items"][0]["id"]
        assert client.delete(f"/v1/jobs/{first}").status_code == 200
        assert _submit(client, "cycles", {"motion_id": motion_id}).status_code == 202


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_cancel_a_queued_job_at_once(make_client: Any) -> None:
    with make_client(workers=0) as client:
        job = _submit(client, "cycles", {"motion_id": _upload(client)}).json()
        r = client.delete(f"/v1/jobs/{job['id']}")
        assert r.status_code == 200
        assert r.json()["status"] == "cancelled" and r.json()["cancel_requested"]
        assert client.get(f"/v1/jobs/{job['id']}").json()["status"] == "cancelled"
        assert assert_problem(client.get(f"/v1/jobs/{job['id']}/result"), 409)["job_status"] == "cancelled"
        # Cancelling a finished job changes nothing.
        again = client.delete(f"/v1/jobs/{job['id']}")
        assert again.status_code == 200 and again.json()["status"] == "cancelled"


def _long_batch(client: Any, n_items: int = 5000) -> dict[str, Any]:
    motion_id = _upload(client, n_frames=240)
    params = {"operation": "cycles", "motion_ids": [motion_id] * n_items, "params": {"track": False}}
    r = _submit(client, "batch", params)
    assert r.status_code == 202, r.text
    return r.json()


def test_cancel_a_running_job_stops_it(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        job = _long_batch(client)
        running = _wait(client, job["id"], {"running", "succeeded"})
        assert running["status"] == "running"
        deadline = time.monotonic() + TIMEOUT_S
        while client.get(f"/v1/jobs/{job['id']}").json()["progress"] <= 0.0:
            assert time.monotonic() < deadline
            time.sleep(0.02)
        r = client.delete(f"/v1/jobs/{job['id']}")
        assert r.status_code == 202 and r.json()["cancel_requested"]
        assert r.headers["location"] == f"/v1/jobs/{job['id']}"  # the 202 says where to poll
        done = _wait(client, job["id"], {"cancelled", "succeeded", "failed"}, timeout_s=10)
        assert done["status"] == "cancelled"
        assert done["progress"] < 1.0  # it stopped part-way, at a progress report
        assert_problem(client.get(f"/v1/jobs/{job['id']}/result"), 409)


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_restart_with_a_queued_job_runs_it(make_settings: Any, make_client: Any) -> None:
    settings = make_settings(workers=0)
    with make_client(settings) as client:
        job = _submit(client, "cycles", {"motion_id": _upload(client), "track": False}).json()
        assert client.get(f"/v1/jobs/{job['id']}").json()["status"] == "queued"
    # Same data directory, now with a worker: the queued job survives and runs.
    with make_client(settings.model_copy(update={"workers": 1})) as client:
        _short_stop(client)
        done = _wait(client, job["id"], {"succeeded", "failed"})
        assert done["status"] == "succeeded", done
        assert client.get(f"/v1/jobs/{job['id']}/result").json()["period_frames"] == pytest.approx(30.0, rel=0.05)


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_job_running_at_a_crash_is_interrupted_at_the_next_start(make_settings: Any, make_client: Any) -> None:
    settings = make_settings(workers=0)
    # A previous run died while this job ran: the row is left "running".
    store = SQLiteStore(settings.sqlite_path)
    store.create_job(JobRecord(job_id="orphan", operation="cycles", params={"motion_id": "x"},
                               created_at=time.time()))
    assert store.claim_job("worker-of-a-dead-process", "orphan") is not None
    store.close()
    with make_client(settings) as client:
        job = client.get("/v1/jobs/orphan").json()
        assert job["status"] == "interrupted"
        # A typed problem (about:blank's title would have to be the status phrase), not a 500:
        # the server lost the job, the job was not at fault, and resubmitting is the remedy.
        error = job["error"]
        assert error["type"] == "urn:cadence:problem:job-interrupted" and error["title"] == "Job interrupted"
        assert error["status"] == 503
        assert "server restarted while this job was running" in error["detail"]
        assert "submit it again" in error["detail"]
        assert_problem(client.get("/v1/jobs/orphan/result"), 409)


@pytest.mark.embedded_only  # workers=0 keeps jobs queued / in-process internals
def test_worker_killed_mid_job_interrupts_it_and_is_replaced(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        queue = client.app.state.queue
        job = _long_batch(client)
        _wait(client, job["id"], {"running"})
        (name, pid), = queue.worker_pids().items()
        os.kill(pid, signal.SIGKILL)
        done = _wait(client, job["id"], {"interrupted", "succeeded"}, timeout_s=10)
        assert done["status"] == "interrupted"
        # Its error says what happened: the worker died, the server went on.
        assert done["error"]["type"] == "urn:cadence:problem:job-interrupted" and done["error"]["status"] == 503
        assert "worker process running this job died" in done["error"]["detail"], done["error"]
        # The supervisor started a fresh worker, which runs the next job.
        deadline = time.monotonic() + 10
        while list(queue.worker_pids()) == [name]:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        follow_up = _submit(client, "cycles", {"motion_id": _upload(client), "track": False}).json()
        assert _wait(client, follow_up["id"], {"succeeded", "failed"})["status"] == "succeeded"


def test_batch_over_stored_motions_with_a_missing_one(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        ids = [_upload(client, n) for n in (120, 150)]
        params = {"operation": "cycles", "motion_ids": [ids[0], "missing", ids[1]], "params": {"track": False}}
        job = _submit(client, "batch", params).json()
        done = _wait(client, job["id"], {"succeeded", "failed"})
        assert done["status"] == "succeeded" and done["progress"] == 1.0
        result = client.get(f"/v1/jobs/{job['id']}/result").json()
        assert (result["n_items"], result["n_succeeded"], result["n_failed"]) == (3, 2, 1)
        items = result["items"]
        assert [i["motion_id"] for i in items] == [ids[0], "missing", ids[1]]
        assert items[1]["error"]["status"] == 404 and "missing" in items[1]["error"]["detail"]
        for item in (items[0], items[2]):
            assert item["result"]["period_frames"] == pytest.approx(30.0, rel=0.05)
        # Bad batches are refused before they are queued.
        assert_problem(_submit(client, "batch", {"operation": "cycles", "motion_ids": []}), 422)
        assert_problem(_submit(client, "batch", {"operation": "nope", "motion_ids": ids}), 422)
        assert_problem(_submit(client, "batch", {"operation": "cycles", "motion_ids": ids,
                                                 "params": {"track": "sometimes"}}), 422)


def test_retime_job_result_as_bvh(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        motion_id = _upload(client, 120)
        job = _submit(client, "retime", {"motion_id": motion_id, "factor": 2.0}).json()
        assert _wait(client, job["id"], {"succeeded", "failed"})["status"] == "succeeded"
        as_json = client.get(f"/v1/jobs/{job['id']}/result").json()
        assert len(as_json["motion"]["data"][0]) == 240
        r = client.get(f"/v1/jobs/{job['id']}/result", headers={"Accept": "application/x-bvh"})
        assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-bvh")
        motion = parse_bvh(r.text)
        assert motion.n_frames == 240 and motion.channels == tuple(as_json["motion"]["channels"])


def test_batch_retime_stores_result_motions_or_inlines_them(make_client: Any) -> None:
    with make_client(workers=1) as client:
        _short_stop(client)
        ids = [_upload(client, n) for n in (120, 90)]
        stored = _submit(client, "batch", {"operation": "retime", "motion_ids": ids, "params": {"factor": 2.0}})
        inline = _submit(client, "batch", {"operation": "retime", "motion_ids": ids, "params": {"factor": 2.0},
                                           "store_results": False})
        for job in (stored.json(), inline.json()):
            assert _wait(client, job["id"], {"succeeded", "failed"})["status"] == "succeeded"
        by_id = client.get(f"/v1/jobs/{stored.json()['id']}/result").json()["items"]
        inlined = client.get(f"/v1/jobs/{inline.json()['id']}/result").json()["items"]
        for n_frames, item, twin in zip((240, 180), by_id, inlined):
            assert "motion" not in item["result"] and "report" in item["result"]
            out = client.get(f"/v1/motions/{item['output_motion_id']}", headers={"Accept": "application/x-bvh"})
            assert out.status_code == 200 and parse_bvh(out.text).n_frames == n_frames
            # The stored result is the inline one, content-addressed.
            assert client.get(f"/v1/motions/{item['output_motion_id']}").json()["data"] == twin["result"]["motion"]["data"]
            assert "output_motion_id" not in twin


_ORPHAN_PARENT = """
import sys, time
from service.settings import Settings
from service.store import open_store
from service.jobs import create_queue
settings = Settings(data_dir=sys.argv[1], workers=1)
store = open_store(settings)
queue = create_queue(settings, store)
queue.start()
print(*queue.worker_pids().values(), flush=True)
time.sleep(600)
"""


def _process_gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] in ("Z", "X")  # exited, not yet reaped
    except FileNotFoundError:
        return True


@pytest.mark.embedded_only
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
def test_workers_exit_when_the_api_process_is_killed(tmp_path: Any) -> None:
    import subprocess
    import sys

    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_PARENT, str(tmp_path / "data")],
                              stdout=subprocess.PIPE, text=True)
    try:
        worker_pid = int(parent.stdout.readline())
        time.sleep(0.5)
        assert not _process_gone(worker_pid)
    finally:
        parent.kill()  # SIGKILL: no lifespan shutdown, no atexit
        parent.wait()
    deadline = time.monotonic() + 10
    try:
        while not _process_gone(worker_pid):
            assert time.monotonic() < deadline, f"worker {worker_pid} outlived its API process"
            time.sleep(0.1)
    finally:
        if not _process_gone(worker_pid):  # do not leave an orphan behind a failed test
            os.kill(worker_pid, signal.SIGKILL)


def test_batch_outputs_are_stored_under_the_input_names(make_client: Any) -> None:
    # The page lists batch outputs by name (issue 14): the server names each
    # stored result after its input, so every client sees the same names.
    with make_client(workers=1) as client:
        _short_stop(client)
        bvh = format_bvh(walk_motion(120)).encode()
        named = client.post("/v1/motions?name=left%20walk.bvh", content=bvh,
                            headers={"Content-Type": "application/x-bvh"}).json()["id"]
        unnamed = client.post("/v1/motions", json={"motion": motion_to_json(walk_motion(150))}).json()["id"]
        job = _submit(client, "batch", {"operation": "retime", "motion_ids": [named, unnamed],
                                         "params": {"factor": 2.0}}).json()
        assert _wait(client, job["id"], {"succeeded", "failed"})["status"] == "succeeded"
        items = client.get(f"/v1/jobs/{job['id']}/result").json()["items"]
        assert items[0]["output_name"] == "left walk_retimed.bvh"
        assert items[1]["output_name"] is None
        listed = {m["id"]: m.get("name") for m in client.get("/v1/motions?limit=50").json()["items"]}
        assert listed[items[0]["output_motion_id"]] == "left walk_retimed.bvh"
        download = client.get(f"/v1/motions/{items[0]['output_motion_id']}",
                              headers={"Accept": "application/x-bvh"})
        assert "left walk_retimed.bvh" in download.headers["content-disposition"]
