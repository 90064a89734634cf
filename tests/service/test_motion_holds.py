"""Holds per holder (review item, issue 14): a stored motion is held by named
holders, not by a bare count. Releasing twice (a retried request) never drops
another holder's hold, and a batch job run again after its lease expired holds
its outputs for the same holder (``job:<id>``), so one release per output
still deletes what only it produced. Before, both left the count wrong: the
second release deleted a motion another client held, and the re-run's extra
hold was one ``cadence batch --clean-up`` never gave up."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from motioncore import format_bvh
from service.jobs import runner
from service.store.base import JobRecord
from tests.service.conftest import assert_problem, walk_motion

BVH = {"Content-Type": "application/x-bvh"}


def _upload(client: Any, n_frames: int = 90, **params: str) -> Any:
    return client.post("/v1/motions", params=params, content=format_bvh(walk_motion(n_frames)), headers=BVH)


def _release(client: Any, motion_id: str, holder: str) -> Any:
    return client.post(f"/v1/motions/{motion_id}/release", params={"holder": holder})


def test_a_second_release_by_the_same_holder_keeps_the_other_holders_motion(client):
    alice, bob = _upload(client, holder="alice"), _upload(client, holder="bob")
    assert (alice.status_code, bob.status_code) == (201, 200)
    assert (alice.json()["holder"], bob.json()["holder"]) == ("alice", "bob")
    motion_id = alice.json()["id"]
    first = _release(client, motion_id, "alice")
    assert first.status_code == 200
    assert first.json() == {"id": motion_id, "holder": "alice", "released": True, "deleted": False, "holds_left": 1}
    again = _release(client, motion_id, "alice")  # a retried request: idempotent
    assert again.json() == {"id": motion_id, "holder": "alice", "released": False, "deleted": False,
                            "holds_left": 1}
    assert client.get(f"/v1/motions/{motion_id}").status_code == 200, "bob's motion was deleted"
    last = _release(client, motion_id, "bob").json()
    assert (last["released"], last["deleted"], last["holds_left"]) == (True, True, 0)
    assert_problem(client.get(f"/v1/motions/{motion_id}"), 404)
    assert_problem(_release(client, motion_id, "bob"), 404)


def test_an_upload_without_a_holder_is_handed_one_and_a_named_holder_holds_once(client):
    first, second = _upload(client), _upload(client)
    assert first.json()["holder"].startswith("upload-") and second.json()["holder"].startswith("upload-")
    assert first.json()["holder"] != second.json()["holder"]  # two uploads, two holds
    motion_id = first.json()["id"]
    assert _release(client, motion_id, first.json()["holder"]).json()["holds_left"] == 1
    for _ in range(3):  # a client retrying its upload under its own name
        assert _upload(client, holder="game-server-7").status_code == 200
    assert _release(client, motion_id, second.json()["holder"]).json()["holds_left"] == 1
    last = _release(client, motion_id, "game-server-7").json()
    assert last["deleted"] and last["holds_left"] == 0


@pytest.mark.parametrize("query, field", [({}, "holder"), ({"holder": "two words"}, "holder"),
                                          ({"holder": "x" * 201}, "holder")])
def test_a_release_must_name_a_valid_holder(client, query, field):
    motion_id = _upload(client).json()["id"]
    body = assert_problem(client.post(f"/v1/motions/{motion_id}/release", params=query), 422)
    assert field in str(body)
    assert client.get(f"/v1/motions/{motion_id}").status_code == 200


def test_an_upload_with_a_bad_holder_is_a_422_and_stores_nothing(client):
    body = assert_problem(_upload(client, holder="tab\there"), 422)
    assert "holder" in str(body)
    assert client.get("/v1/motions").json()["total"] == 0


class _Died(BaseException):
    """A worker killed after its batch stored its outputs, before it ended the job."""


def test_a_batch_run_again_after_its_lease_expired_adds_no_hold(client, monkeypatch):
    """The first run stores the outputs and dies; a second worker takes the job
    over (as after an expired lease) and runs it again. One release per output,
    by the batch job's holder, ``job:<job id>`` (what ``cadence batch
    --clean-up`` does), deletes them: the re-run held them for the same holder."""
    store = client.app.state.store
    source = _upload(client, holder="cli").json()["id"]
    params = {"operation": "retime", "motion_ids": [source], "params": {"factor": 1.5, "method": "resample"}}
    assert store.create_job(JobRecord("batch-1", runner.BATCH_OPERATION, params))
    store.claim_job("w1", "batch-1")

    real_finish = store.finish_job

    def die(*args: Any, **kwargs: Any) -> bool:
        raise _Died

    monkeypatch.setattr(store, "finish_job", die)
    with pytest.raises(_Died):
        runner.run_job(store, "batch-1", worker="w1")
    monkeypatch.setattr(store, "finish_job", real_finish)
    assert store.count_motions() == 2  # the input and w1's output, named by no result yet
    assert runner.run_job(store, "batch-1", worker="w2", takeover=True) == "succeeded"

    result = client.get("/v1/jobs/batch-1/result").json()
    output = result["items"][0]["output_motion_id"]
    released = _release(client, output, "job:batch-1").json()  # a batch job holds for job:<id>
    assert (released["released"], released["deleted"], released["holds_left"]) == (True, True, 0)
    assert client.get("/v1/motions").json()["total"] == 1  # the input alone, still held by its uploader


def test_a_slow_first_run_that_finds_the_job_ended_keeps_the_outputs_its_result_names(client, monkeypatch):
    """Two runs of one job hold for one holder, so the slow first run, told by
    its progress report that the job is no longer running (the second run ended
    it succeeded meanwhile), must not release the outputs the result names."""
    store = client.app.state.store
    sources = [_upload(client, n, holder="cli").json()["id"] for n in (90, 120)]
    params = {"operation": "retime", "motion_ids": sources, "params": {"factor": 1.5, "method": "resample"}}
    assert store.create_job(JobRecord("batch-2", runner.BATCH_OPERATION, params))
    store.claim_job("w1", "batch-2")
    real_update, second = store.update_progress, []

    def update(job_id: str, p: float) -> bool:
        if store.count_motions() == 3 and not second:  # w1 stored its first output: w2 takes over, ends it
            second.append("running")
            second[0] = runner.run_job(store, job_id, worker="w2", takeover=True, progress_interval_s=0)
        return real_update(job_id, p)

    monkeypatch.setattr(store, "update_progress", update)
    assert runner.run_job(store, "batch-2", worker="w1", progress_interval_s=0) is None  # finished elsewhere
    assert second == ["succeeded"]
    result = client.get("/v1/jobs/batch-2/result").json()
    for item in result["items"]:
        assert client.get(f"/v1/motions/{item['output_motion_id']}").status_code == 200


@pytest.mark.parametrize("taken_over", [True, False])
def test_a_first_run_that_dies_while_a_takeover_runs_keeps_the_outputs(client, monkeypatch, taken_over):
    """Two runs of one job hold for one holder (``job:<job id>``). The first
    run, its lease expired and the job taken over (running under w2), dies
    after storing an output: the takeover found it stored and will name it, so
    the dying run must not release it. Without a takeover (the job still
    w1's) nothing will name it, and it is released (deleted)."""
    store = client.app.state.store
    sources = [_upload(client, n, holder="cli").json()["id"] for n in (90, 120)]
    params = {"operation": "retime", "motion_ids": sources, "params": {"factor": 1.5, "method": "resample"}}
    assert store.create_job(JobRecord("batch-3", runner.BATCH_OPERATION, params))
    store.claim_job("w1", "batch-3")
    real_get, real_update = store.get_job, store.update_progress

    def get_job(job_id: str) -> Any:  # as a takeover shows the job (PostgresStore.reclaim_job)
        job = real_get(job_id)
        return dataclasses.replace(job, worker="w2") if taken_over and job is not None else job

    def update(job_id: str, p: float) -> bool:
        if store.count_motions() == 3:  # w1 stored its first output (held for job:batch-3), then dies
            monkeypatch.setattr(store, "get_job", get_job)
            raise _Died
        return real_update(job_id, p)

    monkeypatch.setattr(store, "update_progress", update)
    with pytest.raises(_Died):
        runner.run_job(store, "batch-3", worker="w1", progress_interval_s=0)
    assert store.count_motions() == (3 if taken_over else 2)


def test_the_clients_hold_and_release_per_holder(tmp_path):
    """``upload_motion(holder=, analyse=)`` and ``release_motion(id, holder)``
    (sync and async), over real HTTP: the answer says the holder, the plan built
    (h-user11: the typed client could not ask for it), and what the release did."""
    import asyncio

    from service.client import AsyncCadenceClient, CadenceClient
    from service.settings import Settings
    from tests.service.test_client import live_server

    bvh = format_bvh(walk_motion(90))
    with live_server(Settings(data_dir=tmp_path / "data", workers=0)) as url:
        with CadenceClient(url) as cadence:
            mine = cadence.upload_motion(bvh, holder="run-1", analyse=True)
            assert mine["analysis"]["method"] == "auto" and mine["analysis"]["kept"] is True
            theirs = cadence.upload_motion(bvh)  # a holder of its own
            assert mine["holder"] == "run-1" and theirs["holder"].startswith("upload-")
            assert cadence.release_motion(mine["id"], "run-1") == {
                "id": mine["id"], "holder": "run-1", "released": True, "deleted": False, "holds_left": 1}
            assert cadence.release_motion(mine["id"], "run-1")["released"] is False

        async def release_theirs() -> dict:
            async with AsyncCadenceClient(url) as cadence:
                return dict(await cadence.release_motion(theirs["id"], theirs["holder"]))

        assert asyncio.run(release_theirs())["deleted"] is True


def test_the_runner_and_the_cli_name_a_batch_jobs_holder_with_one_light_function():
    """``job:<job id>`` is spelled once (service/holders.py), imported by the
    runner and by ``cadence batch --url``, which must not load the core."""
    import subprocess
    import sys

    from service import cli, holders

    assert runner.job_holder is holders.job_holder and holders.job_holder("b-1") == "job:b-1"
    assert not hasattr(cli, "_batch_holder")
    from pathlib import Path

    script = ("import sys, service.holders\n"
              "print(sorted(m for m in ('motioncore', 'numpy', 'fastapi') if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", script], cwd=Path(__file__).resolve().parents[2],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and run.stdout.strip() == "[]", (run.stdout, run.stderr)
