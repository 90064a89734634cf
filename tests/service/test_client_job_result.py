"""``get_job_result`` is typed by what the job ran (issue 14 leftover: it
returned ``Any``): ``operation=`` picks the result's TypedDict and is checked
against the server's ``Cadence-Operation``, which every job result carries."""

from __future__ import annotations

from typing import Any, get_type_hints

import pytest
from fastapi.testclient import TestClient

from motioncore import motion_to_json
from service.app import create_app
from service.client import (BatchItem, BatchResult, CadenceClient, CadenceError, CyclesResult, OperationName,
                            RetimeResult)
from service.settings import Settings
from tests.service.conftest import walk_motion


@pytest.fixture(scope="module")
def jobs(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A client over the app (one worker thread) and three finished jobs: retime, cycles, batch."""
    settings = Settings(data_dir=tmp_path_factory.mktemp("results") / "data", workers=1, job_worker_mode="thread")
    with TestClient(create_app(settings)) as http, CadenceClient(http_client=http) as cadence:
        motion_id = cadence.upload_motion(motion_to_json(walk_motion(120)))["id"]
        submitted = {
            "retime": cadence.retime(motion_id=motion_id, factor=2.0, respond_async=True),
            "cycles": cadence.cycles(motion_id=motion_id, respond_async=True),
            "batch": cadence.submit_batch("retime", [motion_id, "no-such-motion"], {"factor": 1.5}),
        }
        done = {op: cadence.wait_for_job(job["id"], timeout=60) for op, job in submitted.items()}
        assert all(job["status"] == "succeeded" for job in done.values()), done
        yield http, cadence, {op: job["id"] for op, job in done.items()}


def test_the_operation_types_and_checks_the_result(jobs):
    http, cadence, ids = jobs
    retimed: RetimeResult = cadence.get_job_result(ids["retime"], operation="retime")
    assert retimed["report"]["n_frames_out"] == 240 and len(retimed["motion"]["data"][0]) == 240
    cycles: CyclesResult = cadence.get_job_result(ids["cycles"], operation="cycles")
    assert cycles["period_frames"] == pytest.approx(30, rel=0.05)
    # Without operation: the same answer, typed as the union JobResult.
    assert cadence.get_job_result(ids["retime"]) == retimed


def test_a_job_that_ran_something_else_raises_naming_both(jobs):
    _, cadence, ids = jobs
    with pytest.raises(CadenceError, match=f"job {ids['cycles']} ran cycles, not retime"):
        cadence.get_job_result(ids["cycles"], operation="retime")
    with pytest.raises(ValueError, match="operation must be one of"):
        cadence.get_job_result(ids["cycles"], operation="cycle")  # type: ignore[call-overload]


def test_every_job_result_says_its_operation(jobs):
    http, _, ids = jobs
    for op, job_id in ids.items():
        r = http.get(f"/v1/jobs/{job_id}/result")
        assert r.status_code == 200 and r.headers["cadence-operation"] == op
    bvh = http.get(f"/v1/jobs/{ids['retime']}/result", headers={"Accept": "application/x-bvh"})
    assert bvh.headers["content-type"].startswith("application/x-bvh")
    assert bvh.headers["cadence-operation"] == "retime"
    assert bvh.text == CadenceClient(http_client=http).get_job_result(ids["retime"], operation="retime",
                                                                       accept="bvh")


def test_the_batch_result_is_the_typed_dict_it_is_said_to_be(jobs):
    _, cadence, ids = jobs
    batch: BatchResult = cadence.get_job_result(ids["batch"], operation="batch")
    assert set(batch) == set(get_type_hints(BatchResult))
    assert (batch["n_items"], batch["n_succeeded"], batch["n_failed"]) == (2, 1, 1)
    item_keys = set(get_type_hints(BatchItem))
    ok, failed = batch["items"]
    assert ok["ok"] and set(ok) <= item_keys and {"result", "output_motion_id"} <= set(ok)
    assert not failed["ok"] and set(failed) <= item_keys and failed["error"]["status"] == 404


def test_the_operation_names_are_the_servers(jobs):
    http, _, _ = jobs
    assert set(http.get("/v1/jobs/operations").json()) == set(OperationName.__args__)  # type: ignore[attr-defined]
