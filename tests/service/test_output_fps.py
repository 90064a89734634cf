"""``fps``: the output frame rate of every operation that returns a motion.

Through HTTP: /v1/retime (JSON and multipart, JSON and BVH out), /v1/filter,
/v1/lct/inverse (``output_fps``: its ``fps`` is the image's own rate), a job
(Prefer: respond-async) and a batch job. The answer is the operation's motion
resampled by ``motioncore.frame_rate.resample_frame_rate``: the same duration,
``Frame Time`` = 1/fps, and a ``frame_rate`` member saying what changed. A bad
fps is a 422 problem+json naming ``fps``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import orjson
import pytest

from motioncore import Motion, format_bvh, motion_from_json, motion_to_json, parse_bvh
from motioncore.frame_rate import resample_frame_rate
from tests.service.conftest import assert_problem, walk_motion


def capture_120fps(n_frames: int = 480) -> Motion:
    """The service tests' walk (one cycle per 30 frames), as a 120 fps capture."""
    walk = walk_motion(n_frames)
    return Motion(walk.data, walk.channels, 0.0083333, walk.skeleton)  # as CMU writes 1/120


@pytest.fixture
def capture() -> Motion:
    return capture_120fps()


def _frame_time_line(bvh: str) -> float:
    line = next(s for s in bvh.splitlines() if s.startswith("Frame Time:"))
    return float(line.split(":", 1)[1])


@pytest.mark.parametrize("fps", [30.0, 60.0, 24.0])
def test_retime_json_at_another_rate_is_the_retime_resampled(client, capture, fps):
    body = {"motion": motion_to_json(capture), "factor": 2.0}
    alone = client.post("/v1/retime", json=body)
    r = client.post("/v1/retime", json={**body, "fps": fps})
    assert alone.status_code == 200 and r.status_code == 200, r.text[:500]
    retimed = motion_from_json(alone.json()["motion"])
    out = r.json()["motion"]
    assert out["fps"] == fps and out["frame_time"] == 1.0 / fps
    expected = resample_frame_rate(retimed, fps=fps)
    np.testing.assert_array_equal(np.array(out["data"]), expected.data)
    # The same duration (within half an output frame), the same report, and what changed.
    n_out = len(out["data"][0])
    assert abs(n_out / fps - retimed.duration_s) <= 0.5 / fps
    assert r.json()["report"] == alone.json()["report"]
    change = r.json()["frame_rate"]
    assert change["nominal_input_fps"] == 120.0 and change["fps"] == fps
    assert change["input_fps"] == r.json()["report"]["fps"] == 1 / 0.0083333  # the Frame Time as read
    assert change["n_frames_in"] == retimed.n_frames and change["n_frames"] == n_out
    assert "frame_rate" not in alone.json()  # without fps, the answer is as before


def test_retime_multipart_bvh_out_has_the_frame_time_of_the_rate(client, capture):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(capture))},
                    data={"duration_s": "6", "fps": "30"}, headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:500]
    assert r.headers["content-type"].startswith("application/x-bvh")
    assert _frame_time_line(r.text) == 1.0 / 30
    out = parse_bvh(r.text)
    assert out.n_frames == 180 and out.channels == capture.channels


def test_the_first_pose_and_the_root_speed_survive(client, capture):
    r = client.post("/v1/retime", json={"motion": motion_to_json(capture), "factor": 1.5, "fps": 60})
    out = motion_from_json(r.json()["motion"])
    np.testing.assert_allclose(out.data[:, 0], capture.data[:, 0], atol=1e-6)
    x_in, x_out = capture.data[0], out.data[0]  # Hips.Xposition drifts at a constant speed
    speed_in = np.diff(x_in).mean() * 120.0
    assert np.diff(x_out).mean() * 60.0 == pytest.approx(speed_in, rel=0.02)


@pytest.mark.parametrize("bad", [0, -30, 0.5, 1001, 1e9])
def test_a_bad_fps_is_a_422_naming_fps_json(client, capture, bad):
    r = client.post("/v1/retime", json={"motion": motion_to_json(capture), "factor": 2.0, "fps": bad})
    problem = assert_problem(r, 422)
    assert problem["detail"].startswith("fps")
    assert problem["errors"][0]["loc"][-1] == "fps"


@pytest.mark.parametrize("bad", ["0", "nan", "inf", "fast", "-1"])
def test_a_bad_fps_is_a_422_naming_fps_multipart(client, capture, bad):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(capture))},
                    data={"factor": "2", "fps": bad}, headers={"accept": "application/x-bvh"})
    problem = assert_problem(r, 422)
    assert "fps" in problem["detail"]
    assert problem["errors"][0]["loc"][-1] == "fps"


def test_an_fps_that_would_pass_the_frame_limit_is_refused(make_client, capture):
    with make_client(max_frames=2000) as client:
        r = client.post("/v1/retime", json={"motion": motion_to_json(capture), "factor": 2.0, "fps": 500})
        problem = assert_problem(r, 422)
        assert "500 fps" in problem["detail"] and "CADENCE_MAX_FRAMES" in problem["detail"]


def test_filter_at_another_rate(client, capture):
    body = {"motion": motion_to_json(capture), "filter": "texture_gain", "gain": 0.5}
    alone = client.post("/v1/filter", json=body)
    r = client.post("/v1/filter", json={**body, "fps": 30}, headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:500]
    assert _frame_time_line(r.text) == 1.0 / 30
    expected = resample_frame_rate(motion_from_json(alone.json()["motion"]), fps=30)
    np.testing.assert_allclose(parse_bvh(r.text).data, expected.data, atol=1e-5)


def test_lct_inverse_output_fps(client):
    t = np.arange(64) / 120
    motion = Motion(np.stack([np.sin(2 * np.pi * 1.875 * t)]), ("0",), 1 / 120)
    image = client.post("/v1/lct", json={"motion": motion_to_json(motion), "block_length": 16}).json()
    body = {k: image[k] for k in ("coefficients", "block_length", "fps")}
    same = client.post("/v1/lct/inverse", json=body).json()["motion"]
    r = client.post("/v1/lct/inverse", json={**body, "output_fps": 30})
    assert r.status_code == 200, r.text[:500]
    out = r.json()["motion"]
    assert same["fps"] == 120.0 and out["fps"] == 30.0 and len(out["data"][0]) == 16
    np.testing.assert_allclose(out["data"][0], np.array(same["data"][0])[::4], atol=1e-9)
    assert_problem(client.post("/v1/lct/inverse", json={**body, "output_fps": 0}), 422)


def _wait(client: Any, job_id: str) -> dict[str, Any]:
    deadline = time.monotonic() + 60
    while True:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled", "interrupted"):
            return job
        assert time.monotonic() < deadline, job
        time.sleep(0.05)


def test_a_job_and_a_batch_at_another_rate(make_client, capture):
    with make_client(workers=1) as client:
        queue = client.app.state.queue
        if hasattr(queue, "stop_timeout_s"):  # the jobs end here: no production 10 s wait at shutdown
            queue.stop_timeout_s = 2.0
        stored = client.post("/v1/motions", content=orjson.dumps(motion_to_json(capture)),
                             headers={"Content-Type": "application/json"}).json()
        sync = client.post("/v1/retime", json={"motion_id": stored["id"], "factor": 2.0, "fps": 30}).json()

        accepted = client.post("/v1/retime", json={"motion_id": stored["id"], "factor": 2.0, "fps": 30},
                               headers={"Prefer": "respond-async"})
        assert accepted.status_code == 202, accepted.text[:500]
        assert _wait(client, accepted.json()["id"])["status"] == "succeeded"
        result = client.get(f"/v1/jobs/{accepted.json()['id']}/result").json()
        assert result["motion"]["data"] == sync["motion"]["data"] and result["frame_rate"] == sync["frame_rate"]

        batch = client.post("/v1/jobs", json={"operation": "batch", "params": {
            "operation": "retime", "motion_ids": [stored["id"]], "params": {"factor": 2.0, "fps": 30}}})
        assert batch.status_code == 202, batch.text[:500]
        assert _wait(client, batch.json()["id"])["status"] == "succeeded"
        item = client.get(f"/v1/jobs/{batch.json()['id']}/result").json()["items"][0]
        assert item["ok"] and item["result"]["frame_rate"]["fps"] == 30
        bvh = client.get(f"/v1/motions/{item['output_motion_id']}", headers={"accept": "application/x-bvh"}).text
        assert _frame_time_line(bvh) == 1.0 / 30
        assert parse_bvh(bvh).n_frames == len(sync["motion"]["data"][0])

        # A bad fps in a batch is refused when it is submitted, not when it runs.
        refused = client.post("/v1/jobs", json={"operation": "batch", "params": {
            "operation": "retime", "motion_ids": [stored["id"]], "params": {"factor": 2.0, "fps": 0}}})
        assert "fps" in assert_problem(refused, 422)["detail"]
