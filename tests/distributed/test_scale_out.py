"""Scale-out end to end: 2 API replicas + 2 Celery workers on redis + PostgreSQL.

A batch job over the corpus-style fixtures (and one job per motion) is
submitted to API A and watched through API B; the worker running the batch is
SIGKILLed (its whole process group) mid-job. Every job must end ``succeeded``
with results equal to the in-process backend's for the same jobs, the killed
job must have been re-run (attempts 2) by the other worker, and nothing may be
lost or duplicated: exactly the submitted jobs exist, each with one result.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Iterator

import httpx
import orjson
import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings
from tests.conftest import FIXTURES
from tests.distributed import servers
from tests.distributed.workload import synthetic_walk

pytestmark = [pytest.mark.distributed, pytest.mark.slow, pytest.mark.timeout(240)]

TERMINAL = {"succeeded", "failed", "cancelled", "interrupted"}


# Enough distinct walks that the batch over them lasts seconds (each item is a
# 24-partial harmonic analysis of 500-660 frames, ~0.2 s here), so the kill
# lands mid-batch whatever the warm-up of a fresh worker.
N_WALKS = 24


def corpus_style_files() -> list[tuple[str, bytes]]:
    """tests/fixtures/*.bvh (parser edge cases and a CMU walk) plus synthetic walks."""
    files = [(p.name, p.read_bytes()) for p in sorted(FIXTURES.glob("*.bvh"))]
    for i in range(N_WALKS):
        n_frames, period = 500 + 40 * (i % 5), 28.0 + 1.5 * (i % 11)
        files.append((f"synthetic_walk_{i}.bvh", synthetic_walk(n_frames, period, seed=i)))
    return files


def upload_all(post: Any) -> tuple[list[str], list[str]]:
    """Upload every file; the ids the service accepts (in order, no repeats), and
    those of the synthetic walks (motions every operation can process)."""
    ids: list[str] = []
    walks: list[str] = []
    for name, payload in corpus_style_files():
        response = post("/v1/motions", files={"file": (name, payload, "application/octet-stream")})
        assert response.status_code in (201, 200, 413, 422), response.text[:300]
        if response.status_code in (200, 201) and response.json()["id"] not in ids:
            ids.append(response.json()["id"])
            if name.startswith("synthetic_walk_"):
                walks.append(ids[-1])
    return ids, walks


def pick_operation(names: list[str]) -> tuple[str, dict[str, Any]]:
    """The single jobs' operation: retime, the scale-out workload of the issue
    (harmonics while retime is not registered)."""
    if "retime" in names:
        return "retime", {"factor": 1.5, "method": "auto"}
    return "harmonics", {}


# The batch analyses every motion (harmonics: a few tenths of a second per
# walk), so it is reliably still running when the test kills its worker; a
# retime of these clips takes milliseconds.
BATCH_OPERATION = "harmonics"
BATCH_PARAMS = {"n_partials": 24, "include_series": False}


def job_specs(motion_ids: list[str], walk_ids: list[str], operation: str,
              params: dict[str, Any]) -> list[dict[str, Any]]:
    """The batch over every motion first (the job the test kills; its items may
    fail, e.g. a 2-frame parser fixture, and the batch still succeeds), then
    one single job per synthetic walk."""
    specs = [{"operation": "batch", "params": {"operation": BATCH_OPERATION, "motion_ids": motion_ids,
                                               "params": BATCH_PARAMS}}]
    specs += [{"operation": operation, "params": {**params, "motion_id": mid}} for mid in walk_ids]
    return specs


def describe_difference(a: Any, b: Any, path: str = "") -> str:
    """The first place two JSON values differ, for a readable failure."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(a.keys() ^ b.keys())}"
        for k in a:
            if a[k] != b[k]:
                return describe_difference(a[k], b[k], f"{path}.{k}")
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: lengths {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return describe_difference(x, y, f"{path}[{i}]")
    return f"{path}: {a!r} != {b!r}"


def wait_all(get: Any, job_ids: list[str], *, timeout_s: float) -> dict[str, dict[str, Any]]:
    deadline = time.monotonic() + timeout_s
    states: dict[str, dict[str, Any]] = {}
    while time.monotonic() < deadline:
        states = {jid: get(f"/v1/jobs/{jid}").json() for jid in job_ids}
        if all(s["status"] in TERMINAL for s in states.values()):
            return states
        time.sleep(0.2)
    pytest.fail(f"jobs not finished after {timeout_s} s: "
                f"{ {j: (s['status'], s['progress']) for j, s in states.items()} }")


@pytest.fixture(scope="module")
def inprocess_results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The same jobs on the embedded default (SQLite + in-process queue): results by spec."""
    data_dir = tmp_path_factory.mktemp("embedded")
    with TestClient(create_app(Settings(data_dir=data_dir, workers=1))) as client:
        ids, walks = upload_all(client.post)
        names = client.get("/v1/jobs/operations").json()
        operation, params = pick_operation(names)
        specs = job_specs(ids, walks, operation, params)
        job_ids = [client.post("/v1/jobs", json=spec).json()["id"] for spec in specs]
        states = wait_all(client.get, job_ids, timeout_s=120)
        assert all(s["status"] == "succeeded" for s in states.values()), states
        results = {orjson.dumps(spec, option=orjson.OPT_SORT_KEYS).decode(): client.get(f"/v1/jobs/{jid}/result").json()
                   for spec, jid in zip(specs, job_ids)}
    return {"ids": ids, "walks": walks, "operation": operation, "params": params, "results": results}


@pytest.fixture
def cluster(redis_server: servers.RedisServer, postgres_server: servers.PostgresServer,
            tmp_path: Path) -> Iterator[dict[str, Any]]:
    postgres_server.truncate()
    redis_server.flush()
    env = servers.scale_env(redis_server, postgres_server, lease_s=2.0, visibility_timeout_s=30.0)
    procs: list[Any] = []
    try:
        workers = []
        for i in range(2):
            log = tmp_path / f"worker{i}.log"
            proc = servers.start_worker(env, log=log)
            procs.append(proc)
            workers.append((proc, log))
        apis = []
        for i in range(2):
            proc, url = servers.start_api(env, log=tmp_path / f"api{i}.log")
            procs.append(proc)
            apis.append(url)
        for proc, log in workers:
            servers.wait_worker_ready(log, process=proc)
        yield {"apis": apis, "workers": workers, "env": env, "logs": tmp_path}
    finally:
        for proc in procs:
            servers.stop_process(proc, timeout_s=5)


def test_two_apis_two_workers_survive_a_sigkilled_worker(
    cluster: dict[str, Any], postgres_server: servers.PostgresServer, inprocess_results: dict[str, Any]
) -> None:
    from service.store.postgres import PostgresStore

    api_a = httpx.Client(base_url=cluster["apis"][0], timeout=30)
    api_b = httpx.Client(base_url=cluster["apis"][1], timeout=30)
    store = PostgresStore(postgres_server.url, pool_size=2)
    try:
        ids, walks = upload_all(api_a.post)
        # Content-addressed ids: the same files give the same ids on both backends.
        assert (ids, walks) == (inprocess_results["ids"], inprocess_results["walks"])
        assert len(walks) == N_WALKS
        operation, params = inprocess_results["operation"], inprocess_results["params"]
        specs = job_specs(ids, walks, operation, params)
        job_ids = []
        for spec in specs:
            response = api_a.post("/v1/jobs", json=spec)
            assert response.status_code == 202, response.text[:300]
            job_ids.append(response.json()["id"])
        batch_id = job_ids[0]

        # Any replica answers for any job: watch the batch through B until it is mid-way.
        deadline = time.monotonic() + 60
        while True:
            state = api_b.get(f"/v1/jobs/{batch_id}").json()
            if state["status"] == "running" and state["progress"] < 0.5:
                break
            assert state["status"] not in TERMINAL, f"batch finished before it could be killed: {state}"
            assert time.monotonic() < deadline, f"batch never ran: {state}"
            time.sleep(0.02)
        row = store.get_job(batch_id)
        assert row is not None and row.worker is not None
        victim_pid = int(row.worker.rsplit(":", 1)[1])
        victims = [(p, log) for p, log in cluster["workers"] if p.pid == victim_pid]
        assert len(victims) == 1, (row.worker, [p.pid for p, _ in cluster["workers"]])
        victim, _ = victims[0]
        servers.kill_process_group(victim)  # SIGKILL: no ack, no cleanup, no goodbye
        victim.wait(timeout=10)

        states = wait_all(api_b.get, job_ids, timeout_s=90)
        assert {s["status"] for s in states.values()} == {"succeeded"}, states
        # The killed job was claimed again by the surviving worker, and only once more.
        assert states[batch_id]["attempts"] == 2, states[batch_id]
        survivor = next(p for p, _ in cluster["workers"] if p.pid != victim_pid)
        assert store.get_job(batch_id).worker.endswith(f":{survivor.pid}")

        # Results equal the in-process backend's, read through either replica.
        for spec, jid in zip(specs, job_ids):
            key = orjson.dumps(spec, option=orjson.OPT_SORT_KEYS).decode()
            for api in (api_a, api_b):
                response = api.get(f"/v1/jobs/{jid}/result")
                assert response.status_code == 200, response.text[:300]
                got, want = response.json(), inprocess_results["results"][key]
                assert got == want, (spec["operation"], jid, describe_difference(got, want))
        batch = api_b.get(f"/v1/jobs/{batch_id}/result").json()
        assert [item["motion_id"] for item in batch["items"]] == ids

        # Nothing lost, nothing duplicated: exactly the submitted jobs, one result each.
        page = api_b.get("/v1/jobs", params={"limit": 100}).json()
        assert page["total"] == len(job_ids)
        assert sorted(item["id"] for item in page["items"]) == sorted(job_ids)
        with store._tx() as cur:  # noqa: SLF001 - a test may look at the table itself
            cur.execute("SELECT count(*), count(DISTINCT job_id) FROM results")
            assert cur.fetchone() == (len(job_ids), len(job_ids))
        # Each single job was claimed once (the victim ran only the batch).
        assert [states[j]["attempts"] for j in job_ids[1:]] == [1] * (len(job_ids) - 1)
    finally:
        store.close()
        api_a.close()
        api_b.close()
