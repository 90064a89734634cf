"""The Celery backend's delivery logic on a real PostgresStore, with a stand-in operation.

``execute_task`` is what one delivery of the Celery task does; these tests call
it directly (no broker) to pin every case of at-least-once delivery: first
delivery, duplicate while the job runs elsewhere, redelivery after the worker
died (takeover), redelivery after the job finished. The reaper and the queue's
submit/cancel are checked against a real redis where they need one.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Iterator

import orjson
import pytest
from pydantic import BaseModel

from service.jobs import runner
from service.store.base import JobRecord
from tests.distributed import servers

pytestmark = pytest.mark.distributed


class SlowParams(BaseModel):
    steps: int = 5
    step_s: float = 0.05


class _Slow:
    params_model = SlowParams

    def __init__(self) -> None:
        self.runs = 0
        self.started = threading.Event()
        self.release = threading.Event()

    def run(self, params: SlowParams, *, store: Any, progress: Any) -> dict[str, Any]:
        self.runs += 1
        self.started.set()
        for i in range(params.steps):
            time.sleep(params.step_s)
            if not progress((i + 1) / params.steps):
                return {"stopped": i + 1}
        return {"steps": params.steps}


@pytest.fixture
def slow_op(monkeypatch: pytest.MonkeyPatch) -> _Slow:
    op = _Slow()
    monkeypatch.setattr(runner, "_registry", lambda: {"slow": op})
    return op


@pytest.fixture
def pg(postgres_server: servers.PostgresServer) -> Iterator[Any]:
    from service.store.postgres import PostgresStore

    postgres_server.truncate()
    store = PostgresStore(postgres_server.url, lease_s=0.6, pool_size=4)
    yield store
    store.close()


def _queued(store: Any, job_id: str, **params: Any) -> str:
    assert store.create_job(JobRecord(job_id, "slow", params, created_at=time.time()))
    return job_id


def test_first_delivery_runs_and_redelivery_after_success_does_nothing(pg: Any, slow_op: _Slow) -> None:
    from service.jobs.celery_backend import execute_task

    jid = _queued(pg, "a", steps=2, step_s=0.0)
    assert execute_task(pg, jid, worker="w1", lease_s=0.6) == "succeeded"
    assert execute_task(pg, jid, worker="w2", lease_s=0.6) is None  # late duplicate: no-op
    assert slow_op.runs == 1
    assert orjson.loads(pg.get_result(jid)) == {"steps": 2}
    assert pg.get_job(jid).attempts == 1
    assert execute_task(pg, "unknown", worker="w1", lease_s=0.6) is None


def test_duplicate_while_running_elsewhere_is_ignored(pg: Any, slow_op: _Slow) -> None:
    from service.jobs.celery_backend import execute_task

    # Long enough that the heartbeat (every lease/3 = 0.2 s) must keep the lease alive.
    jid = _queued(pg, "b", steps=20, step_s=0.1)
    first = threading.Thread(target=execute_task, args=(pg, jid), kwargs={"worker": "w1", "lease_s": 0.6})
    first.start()
    assert slow_op.started.wait(10)
    time.sleep(1.0)  # past one lease: only the heartbeat keeps it ours
    assert execute_task(pg, jid, worker="w2", lease_s=0.6) is None
    first.join(timeout=30)
    job = pg.get_job(jid)
    assert (job.status, job.worker, job.attempts, slow_op.runs) == ("succeeded", "w1", 1, 1)


def test_redelivery_after_the_worker_died_takes_the_job_over(pg: Any, slow_op: _Slow) -> None:
    from service.jobs.celery_backend import execute_task

    jid = _queued(pg, "c", steps=2, step_s=0.0)
    assert pg.claim_job("killed-worker", jid) is not None  # it claimed, then died: no heartbeat
    assert execute_task(pg, jid, worker="w2", lease_s=0.6) is None  # lease still live
    time.sleep(0.8)
    assert execute_task(pg, jid, worker="w2", lease_s=0.6) == "succeeded"
    job = pg.get_job(jid)
    assert (job.worker, job.attempts, slow_op.runs) == ("w2", 2, 1)


def test_takeover_stops_at_max_attempts(pg: Any, slow_op: _Slow) -> None:
    from service.jobs.celery_backend import execute_task

    jid = _queued(pg, "c2", steps=1, step_s=0.0)
    assert pg.claim_job("killed-1", jid) is not None
    time.sleep(0.8)
    assert pg.reclaim_job(jid, "killed-2", max_attempts=3).attempts == 2
    time.sleep(0.8)
    # A third worker may not take a job its two predecessors died on (max 2 attempts).
    assert execute_task(pg, jid, worker="w3", lease_s=0.6, max_attempts=2) is None
    assert slow_op.runs == 0
    assert pg.requeue_expired(max_attempts=2) == []
    assert pg.get_job(jid).status == "interrupted"


def test_cancel_reaches_a_running_task(pg: Any, slow_op: _Slow) -> None:
    from service.jobs.celery_backend import execute_task

    jid = _queued(pg, "d", steps=100, step_s=0.05)
    result: list[Any] = []
    t = threading.Thread(target=lambda: result.append(execute_task(pg, jid, worker="w1", lease_s=0.6)))
    t.start()
    assert slow_op.started.wait(10)
    assert pg.request_cancel(jid).cancel_requested
    t.join(timeout=30)
    assert result == ["cancelled"]
    assert pg.get_job(jid).progress < 1.0


def test_reapers_resend_each_expired_job_once(pg: Any, postgres_server: servers.PostgresServer) -> None:
    from service.jobs.celery_backend import LeaseReaper
    from service.store.postgres import PostgresStore

    other = PostgresStore(postgres_server.url, lease_s=0.6, pool_size=2)
    try:
        for name in ("e", "f"):
            _queued(pg, name)
            pg.claim_job("dead", name)
        time.sleep(0.8)
        sent: list[str] = []
        reapers = [LeaseReaper(lambda s=s: s, sent.append, interval_s=0.1, max_attempts=3) for s in (pg, other)]
        for r in reapers:
            r.start()
        time.sleep(0.6)
        for r in reapers:
            r.stop()
        assert sorted(sent) == ["e", "f"]
        assert {pg.get_job(n).status for n in ("e", "f")} == {"queued"}
    finally:
        other.close()


@pytest.fixture
def queue_settings(postgres_server: servers.PostgresServer, redis_server: servers.RedisServer,
                   tmp_path: Any) -> Any:
    from service.settings import Settings

    return Settings(data_dir=tmp_path, queue_backend="celery", broker_url=redis_server.url,
                    store_backend="postgres", database_url=postgres_server.url, job_lease_s=0.6)


def test_submit_sends_the_job_id_and_cancel_of_a_queued_job_revokes_it(
    pg: Any, queue_settings: Any, redis_server: servers.RedisServer
) -> None:
    import redis as redis_client

    from service.jobs.celery_backend import QUEUE_NAME, CeleryQueue

    queue = CeleryQueue(queue_settings, pg)
    queue.start()
    try:
        job = queue.submit("slow", {"steps": 1})
        assert job.status == "queued" and pg.get_job(job.job_id) is not None
        r = redis_client.Redis(host="127.0.0.1", port=redis_server.port)
        messages = [orjson.loads(m) for m in r.lrange(QUEUE_NAME, 0, -1)]
        assert [m["headers"]["id"] for m in messages] == [job.job_id]  # the broker carries the id only
        assert orjson.loads(__import__("base64").b64decode(messages[0]["body"]))[0] == [job.job_id]
        cancelled = queue.cancel(job.job_id)
        assert cancelled.status == "cancelled"
        r.delete(QUEUE_NAME)
        r.close()
    finally:
        queue.stop()


def test_submit_with_the_broker_down_fails_the_job_and_says_retry(pg: Any, queue_settings: Any) -> None:
    from service.jobs.base import QueueFullError
    from service.jobs.celery_backend import CeleryQueue

    down = queue_settings.model_copy(update={"broker_url": f"redis://127.0.0.1:{servers.free_port()}/0"})
    queue = CeleryQueue(down, pg)
    started = time.monotonic()
    with pytest.raises(QueueFullError) as info:
        queue.submit("slow", {})
    assert time.monotonic() - started < 30
    assert info.value.retry_after_s > 0
    jobs, total = pg.list_jobs(limit=10, offset=0)
    assert total == 1 and jobs[0].status == "failed" and jobs[0].error["status"] == 503
    queue.stop()
