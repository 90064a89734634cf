"""Issue 14, loose ends a user meets around jobs: a short loop's check before
the 202 shares the plan cache, the cache is re-measured off the event loop,
and a job's progress moves with its work. Through HTTP."""

from __future__ import annotations

from typing import Any

import importlib

import pytest

from motioncore import motion_to_json
from tests.service.conftest import walk_motion

# The module (``motioncore.retime`` the attribute is the function).
retime_module = importlib.import_module("motioncore.retime")


@pytest.fixture
def analyses(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The whole-motion analyses this process runs (``_prepare`` of a motion,
    not of the part between its end segments): one entry each, its frames."""
    made: list[int] = []
    prepare = retime_module._prepare

    def spy(raw: Any, *args: Any, **kwargs: Any) -> Any:
        if kwargs.get("find_ends", True):
            made.append(int(raw.shape[1]))
        return prepare(raw, *args, **kwargs)

    monkeypatch.setattr(retime_module, "_prepare", spy)
    return made


SHORT_LOOP = {"duration_s": 3.0, "loop": True}  # of a 20 s walk: a factor of 0.15, below the server's 0.25


def test_an_async_short_loop_is_analysed_once_for_its_check_and_the_retimes_after(client, analyses):
    walk = motion_to_json(walk_motion(600))
    taken = client.post("/v1/retime", json={"motion": walk, **SHORT_LOOP}, headers={"Prefer": "respond-async"})
    assert taken.status_code == 202, taken.text[:300]
    assert analyses == [600]  # the check before the 202
    # The same motion asked for synchronously, at the same and at another length: no new analysis.
    for duration_s in (3.0, 4.0):
        r = client.post("/v1/retime", json={"motion": walk, "duration_s": duration_s, "loop": True})
        assert r.status_code == 200, r.text[:300]
    assert analyses == [600]
    # A second async check of it reads the kept plan too.
    again = client.post("/v1/retime", json={"motion": walk, "duration_s": 4.0, "loop": True},
                        headers={"Prefer": "respond-async"})
    assert again.status_code == 202 and analyses == [600]


def test_a_stored_motion_analysed_on_upload_is_checked_without_a_new_analysis(client, analyses):
    walk = walk_motion(600)
    up = client.post("/v1/motions?analyse=true", json=motion_to_json(walk))
    assert up.status_code == 201 and up.json()["analysis"]["kept"] is True
    assert analyses == [600]
    taken = client.post("/v1/retime", json={"motion_id": up.json()["id"], **SHORT_LOOP},
                        headers={"Prefer": "respond-async"})
    assert taken.status_code == 202, taken.text[:300]
    assert analyses == [600]
    refused = client.post("/v1/retime", json={"motion_id": up.json()["id"], "duration_s": 0.5, "loop": True},
                          headers={"Prefer": "respond-async"})
    assert refused.status_code == 422 and "pace" in refused.json()["detail"]
    assert analyses == [600]


def test_with_the_cache_off_the_check_still_refuses_before_the_202(make_client, analyses):
    with make_client(analysis_cache_mb=0) as client:
        walk = motion_to_json(walk_motion(600))
        refused = client.post("/v1/retime", json={"motion": walk, "duration_s": 0.5, "loop": True},
                              headers={"Prefer": "respond-async"})
        assert refused.status_code == 422 and "pace" in refused.json()["detail"]
        assert analyses == [600]
        assert client.get("/v1/jobs").json()["total"] == 0


def test_the_plan_cache_is_measured_again_off_the_event_loop(client, monkeypatch):
    import asyncio
    import threading

    from service.analysis_cache import AnalysisCache

    where: list[tuple[str, bool]] = []
    remeasure = AnalysisCache.remeasure

    def spy(self: AnalysisCache, used: Any) -> None:
        try:
            asyncio.get_running_loop()
            on_loop = True
        except RuntimeError:
            on_loop = False
        where.append((threading.current_thread().name, on_loop))
        remeasure(self, used)

    monkeypatch.setattr(AnalysisCache, "remeasure", spy)
    walk = motion_to_json(walk_motion(300))
    for factor in (1.5, 2.0):
        assert client.post("/v1/retime", json={"motion": walk, "factor": factor}).status_code == 200
    assert len(where) == 2 and not any(on_loop for _, on_loop in where), where
    # the request ended after it: the table is counted at the plan's size now
    stats = client.app.state.analysis_cache.stats()
    assert stats.plans == 1 and stats.nbytes > 0


# -- job progress ------------------------------------------------------------------------

@pytest.fixture
def stored_progress(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """Every progress value a job worker (a thread of this process) writes,
    unthrottled: the runner's 0.1 s interval would make the list depend on
    the machine's speed."""
    import functools

    import service.jobs.inprocess as inprocess
    from service.jobs.runner import run_job
    from service.store.sqlite import SQLiteStore

    written: list[float] = []
    update = SQLiteStore.update_progress

    def spy(self: SQLiteStore, job_id: str, progress: float) -> bool:
        written.append(float(progress))
        return update(self, job_id, progress)

    monkeypatch.setattr(SQLiteStore, "update_progress", spy)
    monkeypatch.setattr(inprocess, "run_job", functools.partial(run_job, progress_interval_s=0.0))
    return written


def _finished(client: Any, job_id: str) -> dict[str, Any]:
    job = client.get(f"/v1/jobs/{job_id}", headers={"Prefer": "wait=60"}).json()
    assert job["status"] not in ("queued", "running"), job
    return job


@pytest.mark.embedded_only
def test_a_retime_jobs_progress_moves_with_its_stages(make_client, stored_progress):
    from motioncore.retime import PROGRESS_STAGES

    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        walk = motion_to_json(walk_motion(600))
        r = client.post("/v1/retime", json={"motion": walk, "factor": 1.5}, headers={"Prefer": "respond-async"})
        assert r.status_code == 202, r.text[:300]
        job = _finished(client, r.json()["id"])
    assert job["status"] == "succeeded" and job["progress"] == 1.0
    between = sorted({p for p in stored_progress if 0.0 < p < 1.0})
    # the operation's start, each core stage (analysis, synthesis, feet), the answer made
    assert between == pytest.approx([0.05] + [0.05 + 0.85 * f for f in PROGRESS_STAGES.values()] + [0.9])
    assert stored_progress == sorted(stored_progress)  # never backwards


@pytest.mark.embedded_only
def test_a_batch_jobs_progress_moves_per_item_and_within_each(make_client, stored_progress):
    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        ids = [client.post("/v1/motions", json=motion_to_json(walk_motion(300, phase=0.1 * k))).json()["id"]
               for k in range(3)]
        r = client.post("/v1/jobs", json={"operation": "batch", "params": {
            "operation": "retime", "motion_ids": ids, "params": {"factor": 1.5}, "store_results": False}})
        assert r.status_code == 202, r.text[:300]
        job = _finished(client, r.json()["id"])
    assert job["status"] == "succeeded" and job["progress"] == 1.0
    values = set(stored_progress)
    assert {1 / 3, 2 / 3} <= values  # each item's end
    assert len([p for p in values if 0.0 < p < 1 / 3]) >= 3  # and the first item's stages
    assert stored_progress == sorted(stored_progress)


@pytest.mark.embedded_only
def test_a_cancel_stops_a_retime_job_at_its_next_stage(make_client, monkeypatch):
    """The README: "a running one at its next progress report". Cancel is
    requested as the analysis ends; the job stops before the synthesis."""
    import functools

    import service.jobs.inprocess as inprocess
    from motioncore.retime import PROGRESS_STAGES
    from service.jobs.runner import run_job
    from service.store.sqlite import SQLiteStore

    after_analysis = 0.05 + 0.85 * PROGRESS_STAGES["analysis"]
    written: list[float] = []
    update = SQLiteStore.update_progress

    def cancel_after_analysis(self: SQLiteStore, job_id: str, progress: float) -> bool:
        written.append(float(progress))
        if progress >= after_analysis - 1e-9:
            self.request_cancel(job_id)
        return update(self, job_id, progress)

    monkeypatch.setattr(SQLiteStore, "update_progress", cancel_after_analysis)
    monkeypatch.setattr(inprocess, "run_job", functools.partial(run_job, progress_interval_s=0.0))
    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        r = client.post("/v1/retime", json={"motion": motion_to_json(walk_motion(600)), "factor": 1.5},
                        headers={"Prefer": "respond-async"})
        job = _finished(client, r.json()["id"])
    assert job["status"] == "cancelled"
    assert max(written) == pytest.approx(after_analysis)  # no stage after it reported


def test_the_cores_progress_changes_nothing_in_the_answer():
    import numpy as np

    from motioncore.retime import PROGRESS_STAGES, retime

    walk = walk_motion(300)
    seen: list[float] = []
    with_progress = retime(walk, factor=1.7, progress=seen.append)
    without = retime(walk, factor=1.7)
    assert np.array_equal(with_progress.data, without.data)
    assert seen == list(PROGRESS_STAGES.values())


@pytest.mark.embedded_only
def test_a_cancelled_batch_deletes_the_outputs_it_stored(make_client, monkeypatch):
    import functools

    import service.jobs.inprocess as inprocess
    from service.jobs.runner import run_job
    from service.store.sqlite import SQLiteStore

    update = SQLiteStore.update_progress

    def cancel_after_one_item(self: SQLiteStore, job_id: str, progress: float) -> bool:
        if progress > 0.34:  # as the second item starts
            self.request_cancel(job_id)
        return update(self, job_id, progress)

    monkeypatch.setattr(SQLiteStore, "update_progress", cancel_after_one_item)
    monkeypatch.setattr(inprocess, "run_job", functools.partial(run_job, progress_interval_s=0.0))
    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        ids = [client.post("/v1/motions", json=motion_to_json(walk_motion(300, phase=0.1 * k))).json()["id"]
               for k in range(3)]
        r = client.post("/v1/jobs", json={"operation": "batch", "params": {
            "operation": "retime", "motion_ids": ids, "params": {"factor": 1.5}}})
        job = _finished(client, r.json()["id"])
        assert job["status"] == "cancelled"
        stored = {m["id"] for m in client.get("/v1/motions").json()["items"]}
    assert stored == set(ids)  # the first item's output was stored, then deleted with the cancel


# -- words a user reads ------------------------------------------------------------------

def _with_a_bind_pose_first() -> Any:
    """A 600-frame walk whose frame 0 is a bind pose (every rotation at 80°): an end segment."""
    import numpy as np

    from motioncore import Motion

    walk = walk_motion(600)
    data = np.array(walk.data)
    data[3:, 0] = 80.0
    return Motion(data, walk.channels, walk.frame_time, walk.skeleton)


@pytest.mark.parametrize("prefer", [None, "respond-async"])
def test_the_short_loop_422_counts_the_uploads_frames_and_says_what_it_loops(client, prefer):
    from motioncore import format_bvh

    headers = {"Prefer": prefer} if prefer else {}
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(_with_a_bind_pose_first()))},
                    data={"duration_s": "0.5", "loop": "true"}, headers=headers)
    assert r.status_code == 422, r.text[:300]
    detail = r.json()["detail"]
    assert "the 599 frames of motion it loops (frames 1…599 of the clip's 600" in detail, detail
    assert "frame 0 is a bind pose outlier" in detail and "the clip's 599" not in detail


def test_without_end_segments_the_short_loop_422_names_the_clips_own_frames(client):
    r = client.post("/v1/retime", json={"motion": motion_to_json(walk_motion(600)), "duration_s": 0.5,
                                        "loop": True})
    detail = r.json()["detail"]
    assert r.status_code == 422 and "0.25× the 600 frames of motion it loops, which" in detail, detail


@pytest.mark.parametrize("path, fields", [
    ("/v1/harmonics", {}), ("/v1/retime", {"factor": 2, "method": "harmonic"}),
    ("/v1/filter", {"filter": "texture_gain", "gain": 0.5}), ("/v1/cycles", {})])
def test_cycle_starts_junk_is_a_422_on_every_route(client, path, fields):
    """``harmonics._checked_marks`` raises numpy's ValueError on junk; no route takes
    ``cycle_starts``, so it never gets there: a 422 naming the field."""
    walk = motion_to_json(walk_motion(120))
    for junk in (["a", "b"], [[1], "x"], "junk"):
        r = client.post(path, json={"motion": walk, **fields, "cycle_starts": junk})
        assert r.status_code == 422 and "cycle_starts" in r.text, r.text[:300]


# -- a user's walkthrough (h-user9): what a job must refuse before its 202 -------------------

@pytest.mark.parametrize("route, body", [
    ("/v1/retime", {"factor": 2.0, "fps": 120}),
    ("/v1/retime", {"frames": 2400, "fps": 120}),
    ("/v1/filter", {"filter": "texture_gain", "gain": 0.5, "fps": 240}),
])
def test_output_frames_at_fps_are_refused_before_any_work_and_before_a_202(make_client, route, body):
    """The 30 fps walk's 600 output frames at 120 fps are 2400, past the server's 1000:
    a 422 at once (it came after the retime, or from a job that ran first)."""
    with make_client(max_frames=1000) as client:
        walk = motion_to_json(walk_motion(300))
        for headers in ({}, {"Prefer": "respond-async"}):
            r = client.post(route, json={"motion": walk, **body}, headers=headers)
            assert r.status_code == 422, r.text[:300]
            assert "fps would have 2400 frames" in r.json()["detail"] and "at most 1000" in r.json()["detail"]
        assert client.get("/v1/jobs").json()["total"] == 0


def test_the_memory_estimate_counts_the_output_frame_rate(make_client):
    with make_client(max_request_memory_mb=1) as client:
        walk = motion_to_json(walk_motion(300))
        assert client.post("/v1/retime", json={"motion": walk, "factor": 1.2}).status_code == 200
        r = client.post("/v1/retime", json={"motion": walk, "factor": 1.2, "fps": 1000},
                        headers={"Prefer": "respond-async"})
        assert r.status_code == 422 and r.json()["parameter"] == "fps", r.text[:300]
        assert "fps=1000" in r.json()["detail"] and "lower fps" in r.json()["detail"]


def test_a_bvh_answer_by_id_is_named_for_the_stored_motion(make_client):
    from motioncore import format_bvh

    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        up = client.post("/v1/motions", files={"file": ("cmu walk.bvh", format_bvh(walk_motion(120)))}).json()
        bvh = {"Accept": "application/x-bvh"}
        r = client.post("/v1/retime", json={"motion_id": up["id"], "factor": 2}, headers=bvh)
        assert r.status_code == 200 and 'filename="cmu walk_retimed.bvh"' in r.headers["content-disposition"]
        job = client.post("/v1/retime", json={"motion_id": up["id"], "factor": 2},
                          headers={"Prefer": "respond-async"}).json()
        assert _finished(client, job["id"])["status"] == "succeeded"
        r = client.get(f"/v1/jobs/{job['id']}/result", headers=bvh)
        assert r.status_code == 200 and 'filename="cmu walk_retimed.bvh"' in r.headers["content-disposition"]
        # an inline motion has no name: the job's id, as before
        inline = client.post("/v1/retime", json={"motion": motion_to_json(walk_motion(120)), "factor": 2},
                             headers={"Prefer": "respond-async"}).json()
        _finished(client, inline["id"])
        r = client.get(f"/v1/jobs/{inline['id']}/result", headers=bvh)
        assert f'filename="{inline["id"]}.bvh"' in r.headers["content-disposition"]
