"""run_job (the task function both backends run) and the in-process queue, on a
real SQLite store, with stand-in operations (threads: monkeypatching does not
reach spawned processes; the HTTP tests in test_jobs_http.py use real ones)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import orjson
import pytest
from pydantic import BaseModel, Field

from motioncore.errors import ParameterError
from service.jobs import runner
from service.jobs.base import QueueFullError
from service.jobs.inprocess import InProcessQueue
from service.store.base import JobRecord
from service.store.sqlite import SQLiteStore


class CountParams(BaseModel):
    n: int = Field(ge=1)
    step_s: float = 0.0
    motion_id: str | None = None
    ignore_cancel: bool = False


class _Count:
    """Counts to n, reporting progress each step; optionally ignores the answer."""

    params_model = CountParams

    def __init__(self) -> None:
        self.steps = 0
        self.started = threading.Event()

    def run(self, params: CountParams, *, store: Any, progress: Any) -> dict[str, Any]:
        self.started.set()
        for i in range(params.n):
            time.sleep(params.step_s)
            self.steps += 1
            if not progress((i + 1) / params.n) and not params.ignore_cancel:
                return {"stopped_at": i + 1}
        if params.motion_id == "bad":
            raise ParameterError("motion 'bad' has a bad factor 0.0", parameter="factor")
        if params.motion_id == "crash":
            raise RuntimeError("boom")
        return {"n": params.n, "motion_id": params.motion_id}


@pytest.fixture
def count_op(monkeypatch: pytest.MonkeyPatch) -> _Count:
    op = _Count()
    monkeypatch.setattr(runner, "_registry", lambda: {"count": op})
    return op


@pytest.fixture
def store(tmp_path: Path) -> Any:
    s = SQLiteStore(tmp_path / "jobs.sqlite3")
    yield s
    s.close()


def _queued(store: Any, operation: str, params: dict[str, Any]) -> str:
    job = JobRecord(job_id=f"job-{time.monotonic_ns()}", operation=operation, params=params,
                    created_at=time.time())
    assert store.create_job(job)
    return job.job_id


def test_run_job_succeeds_and_stores_orjson_result(store: Any, count_op: _Count) -> None:
    job_id = _queued(store, "count", {"n": 3})
    assert runner.run_job(store, job_id, worker="w1") == "succeeded"
    job = store.get_job(job_id)
    assert (job.status, job.progress, job.worker, job.attempts) == ("succeeded", 1.0, "w1", 1)
    assert job.started_at is not None and job.finished_at >= job.started_at
    assert orjson.loads(store.get_result(job_id)) == {"n": 3, "motion_id": None}


def test_run_job_is_idempotent_by_job_id(store: Any, count_op: _Count) -> None:
    job_id = _queued(store, "count", {"n": 2})
    assert runner.run_job(store, job_id, worker="w1") == "succeeded"
    before = (store.get_job(job_id), store.get_result(job_id))
    # A redelivered task, on the same or another worker, changes nothing.
    assert runner.run_job(store, job_id, worker="w1") is None
    assert runner.run_job(store, job_id, worker="w2", takeover=True) is None
    assert (store.get_job(job_id), store.get_result(job_id)) == before
    assert count_op.steps == 2


def test_run_job_leaves_another_workers_running_job_unless_takeover(store: Any, count_op: _Count) -> None:
    job_id = _queued(store, "count", {"n": 1})
    assert store.claim_job("dead-worker", job_id) is not None
    assert runner.run_job(store, job_id, worker="w2") is None
    assert store.get_job(job_id).status == "running"
    assert runner.run_job(store, job_id, worker="w2", takeover=True) == "succeeded"


def test_invalid_params_fail_with_a_422_problem(store: Any, count_op: _Count) -> None:
    job_id = _queued(store, "count", {"n": 0})
    assert runner.run_job(store, job_id, worker="w") == "failed"
    error = store.get_job(job_id).error
    assert error["status"] == 422 and "n" in error["detail"]
    assert store.get_result(job_id) is None


def test_core_error_and_crash_become_problems(store: Any, count_op: _Count) -> None:
    bad = _queued(store, "count", {"n": 1, "motion_id": "bad"})
    crash = _queued(store, "count", {"n": 1, "motion_id": "crash"})
    assert runner.run_job(store, bad, worker="w") == "failed"
    assert runner.run_job(store, crash, worker="w") == "failed"
    bad_error, crash_error = store.get_job(bad).error, store.get_job(crash).error
    assert bad_error["status"] == 422 and "0.0" in bad_error["detail"] and bad_error["parameter"] == "factor"
    assert crash_error["status"] == 500 and "RuntimeError" in crash_error["detail"]
    assert "boom" not in crash_error["detail"]  # internals stay in the log


def test_unknown_operation_fails_with_422(store: Any, count_op: _Count) -> None:
    job_id = _queued(store, "nope", {})
    assert runner.run_job(store, job_id, worker="w") == "failed"
    assert store.get_job(job_id).error["status"] == 422
    with pytest.raises(runner.UnknownOperationError):
        runner.validate_job("nope", {})


@pytest.mark.parametrize("ignore_cancel", [False, True])
def test_cancel_of_a_running_job_stops_it_at_the_next_progress_report(
    store: Any, count_op: _Count, ignore_cancel: bool
) -> None:
    job_id = _queued(store, "count", {"n": 1000, "step_s": 0.005, "ignore_cancel": ignore_cancel})
    outcome: list[Any] = []
    thread = threading.Thread(
        target=lambda: outcome.append(runner.run_job(store, job_id, worker="w", progress_interval_s=0.0)))
    thread.start()
    assert count_op.started.wait(5)
    time.sleep(0.05)
    assert store.request_cancel(job_id).cancel_requested
    thread.join(10)
    assert outcome == ["cancelled"]
    job = store.get_job(job_id)
    assert job.status == "cancelled" and store.get_result(job_id) is None
    # It stopped at the report after the cancel (or the one after, when ignored), not at the end.
    assert count_op.steps < 500


def test_batch_runs_every_item_with_per_item_errors_and_progress(store: Any, count_op: _Count) -> None:
    params = {"operation": "count", "motion_ids": ["a", "bad", "c"], "params": {"n": 2}}
    runner.validate_job("batch", params)
    job_id = _queued(store, "batch", params)
    assert runner.run_job(store, job_id, worker="w") == "succeeded"
    result = orjson.loads(store.get_result(job_id))
    assert (result["n_items"], result["n_succeeded"], result["n_failed"]) == (3, 2, 1)
    assert [i["motion_id"] for i in result["items"]] == ["a", "bad", "c"]
    assert [i["ok"] for i in result["items"]] == [True, False, True]
    assert result["items"][0]["result"] == {"n": 2, "motion_id": "a"}
    assert result["items"][1]["error"]["status"] == 422
    assert store.get_job(job_id).progress == 1.0


def test_batch_validation_rejects_bad_shapes(count_op: _Count) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        runner.validate_job("batch", {"operation": "count", "motion_ids": [], "params": {"n": 1}})
    with pytest.raises(ValidationError):  # the item params are checked through the first item
        runner.validate_job("batch", {"operation": "count", "motion_ids": ["a"], "params": {"n": 0}})
    with pytest.raises(runner.UnknownOperationError):  # no batch of batches
        runner.validate_job("batch", {"operation": "batch", "motion_ids": ["a"], "params": {}})


def test_thread_queue_bounded_persisted_and_runs(store: Any, count_op: _Count) -> None:
    queue = InProcessQueue(store, workers=0, max_queued=2, retry_after_s=7, mode="thread")
    queue.start()
    first = queue.submit("count", {"n": 1})
    queue.submit("count", {"n": 1})
    with pytest.raises(QueueFullError) as full:
        queue.submit("count", {"n": 1})
    assert full.value.retry_after_s == 7
    queue.stop()
    assert store.count_jobs("queued") == 2
    # A new queue on the same store (a restart) runs what was queued.
    queue = InProcessQueue(store, workers=1, poll_s=0.05, mode="thread")
    queue.start()
    try:
        deadline = time.monotonic() + 10
        while store.count_jobs("succeeded") < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        queue.stop()
    assert store.get_job(first.job_id).status == "succeeded"


def test_start_marks_jobs_left_running_interrupted(store: Any, count_op: _Count) -> None:
    orphan = _queued(store, "count", {"n": 1})
    cancelled = _queued(store, "count", {"n": 1})
    store.claim_job("crashed-worker", orphan)
    store.claim_job("crashed-worker", cancelled)
    store.request_cancel(cancelled)
    queue = InProcessQueue(store, workers=0, mode="thread")
    queue.start()
    queue.stop()
    job = store.get_job(orphan)
    assert job.status == "interrupted" and job.error["status"] == 503
    assert job.error["type"] == "urn:cadence:problem:job-interrupted"
    assert store.get_job(cancelled).status == "cancelled"


def test_start_leaves_jobs_of_another_live_server_on_this_host(store: Any, count_op: _Count) -> None:
    import os
    import socket

    host = socket.gethostname()
    other = _queued(store, "count", {"n": 1})
    ours = _queued(store, "count", {"n": 1})
    gone = _queued(store, "count", {"n": 1})
    store.claim_job(f"inproc-{host}-{os.getppid()}-abc123-w1", other)  # a live process that is not us
    store.claim_job(f"inproc-{host}-{os.getpid()}-abc123-w1", ours)   # a previous life of this pid (pid 1 in docker)
    store.claim_job(f"inproc-{host}-999999999-abc123-w1", gone)       # no such process
    queue = InProcessQueue(store, workers=0, mode="thread")
    queue.start()
    queue.stop()
    assert store.get_job(other).status == "running"
    assert store.get_job(ours).status == "interrupted"
    assert store.get_job(gone).status == "interrupted"


def test_retry_after_follows_recent_job_durations(store: Any) -> None:
    now = time.time()
    for i, duration_s in enumerate((8.0, 10.0, 30.0)):  # finished jobs: median 10 s
        store.create_job(JobRecord(job_id=f"done{i}", operation="count", params={}, status="succeeded",
                                   created_at=now - 100, started_at=now - 50, finished_at=now - 50 + duration_s))
    queue = InProcessQueue(store, workers=0, max_queued=1, retry_after_s=9, mode="thread")
    queue.submit("count", {"n": 1})
    with pytest.raises(QueueFullError) as no_workers:
        queue.submit("count", {"n": 1})
    assert no_workers.value.retry_after_s == 9  # nothing runs: the configured value
    queue.n_workers = 2  # as if two workers ran: a place frees in about 10 s / 2
    with pytest.raises(QueueFullError) as full:
        queue.submit("count", {"n": 1})
    assert full.value.retry_after_s == 5


def test_a_busy_store_does_not_fail_the_job(store: Any, count_op: _Count, monkeypatch: pytest.MonkeyPatch) -> None:
    import sqlite3

    job_id = _queued(store, "count", {"n": 3})
    real_finish = store.finish_job
    calls = {"progress": 0, "finish": 0}

    def locked_progress(*args: Any, **kwargs: Any) -> bool:
        calls["progress"] += 1
        raise sqlite3.OperationalError("database is locked")

    def flaky_finish(*args: Any, **kwargs: Any) -> bool:
        calls["finish"] += 1
        if calls["finish"] == 1:
            raise sqlite3.OperationalError("database is locked")
        return real_finish(*args, **kwargs)

    monkeypatch.setattr(store, "update_progress", locked_progress)
    monkeypatch.setattr(store, "finish_job", flaky_finish)
    assert runner.run_job(store, job_id, worker="w", progress_interval_s=0.0) == "succeeded"
    assert calls["progress"] >= 3 and calls["finish"] == 2
    assert orjson.loads(store.get_result(job_id))["n"] == 3
