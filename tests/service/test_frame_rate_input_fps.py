"""One input rate per answer (issue 14 leftover): ``frame_rate.input_fps`` read
120.0 where ``report.fps`` read 120.00048 for a ``Frame Time: .0083333``. Both
are now the Frame Time as read; ``frame_rate.nominal_input_fps`` (120) is the
whole rate it was written for, at which the output instants count the input."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import Motion, format_bvh, motion_to_json
from tests.service.conftest import walk_motion

CMU_FRAME_TIME = 0.0083333  # 1/120 as CMU writes it


def _capture(frame_time: float = CMU_FRAME_TIME) -> Motion:
    walk = walk_motion(480)
    return Motion(walk.data, walk.channels, frame_time, walk.skeleton)


@pytest.mark.parametrize("body", [{"factor": 2.0}, {"duration_s": 3.0, "loop": True}])
def test_a_retime_says_one_input_rate_the_frame_time_as_read(client, body):
    bvh = format_bvh(_capture())
    assert "Frame Time: 0.0083333" in bvh or "Frame Time: .0083333" in bvh
    data = {k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in {**body, "fps": 30}.items()}
    r = client.post("/v1/retime", files={"file": ("walk.bvh", bvh, "application/x-bvh")}, data=data)
    assert r.status_code == 200, r.text[:300]
    report, rate = r.json()["report"], r.json()["frame_rate"]
    assert rate["input_fps"] == report["fps"] == 1 / CMU_FRAME_TIME  # 120.00048…, one figure
    assert rate["input_frame_time"] == CMU_FRAME_TIME
    assert rate["nominal_input_fps"] == 120.0
    # The frame-rate change's input is the retime's output: its frames and duration, as the report counts them.
    assert rate["n_frames_in"] == report["n_frames_out"]
    assert rate["duration_s_in"] == pytest.approx(report["duration_out_s"], rel=1e-12)
    assert rate["duration_s_in"] == pytest.approx(rate["n_frames_in"] * CMU_FRAME_TIME, rel=1e-12)


def test_the_nominal_rate_is_the_one_the_output_frames_count(client):
    """120 → 30 copies every 4th frame: the instants count at the nominal 120."""
    capture = _capture()
    r = client.post("/v1/retime", json={"motion": motion_to_json(capture), "factor": 1, "fps": 30,
                                        "method": "resample"})
    assert r.status_code == 200, r.text[:300]
    rate = r.json()["frame_rate"]
    assert rate["nominal_input_fps"] == 120.0 and rate["input_fps"] != 120.0
    assert "every 4th" in rate["method"]
    np.testing.assert_array_equal(np.array(r.json()["motion"]["data"]), capture.data[:, ::4])


def test_a_filter_and_an_exact_frame_time_say_the_same(client):
    capture = _capture()
    r = client.post("/v1/filter", json={"motion": motion_to_json(capture), "filter": "texture_gain",
                                        "gain": 0.5, "fps": 60})
    assert r.status_code == 200, r.text[:300]
    rate = r.json()["frame_rate"]
    assert rate["input_fps"] == 1 / CMU_FRAME_TIME and rate["nominal_input_fps"] == 120.0
    assert rate["duration_s_in"] == pytest.approx(480 * CMU_FRAME_TIME, rel=1e-12)

    exact = _capture(1 / 30)  # a frame time that is its rate exactly: both figures agree
    r = client.post("/v1/retime", json={"motion": motion_to_json(exact), "factor": 2, "fps": 60})
    rate = r.json()["frame_rate"]
    assert rate["input_fps"] == rate["nominal_input_fps"] == r.json()["report"]["fps"] == 30.0


def test_the_openapi_fps_field_says_which_rate(client):
    doc = client.get("/openapi.json").json()
    assert "nominal_input_fps" in str(doc["components"]["schemas"]["RetimeParams"])
