"""Which rate a retime report counts frames in (issue 14, user walkthrough 10):
with ``fps`` the report counts at the input's rate (``report.fps``), the answer's
``frame_rate`` at the output's, and the contract says so; the documented
conversion, ``× frame_rate.fps / report.fps``, gives the output's own cycle."""

from __future__ import annotations

import pytest

from motioncore import Motion, motion_to_json
from tests.service.conftest import walk_motion


def test_a_loops_period_converts_to_the_outputs_own_cycle(client):
    walk = walk_motion(480, period_frames=120)
    at_120 = Motion(walk.data, walk.channels, 1.0 / 120, walk.skeleton)  # a 1 s stride at 120 fps
    r = client.post("/v1/retime", json={"motion": motion_to_json(at_120), "duration_s": 3.0, "loop": True,
                                        "fps": 60})
    assert r.status_code == 200, r.text[:300]
    answer = r.json()
    report, rate = answer["report"], answer["frame_rate"]
    assert report["fps"] == pytest.approx(120) and rate["fps"] == pytest.approx(60)
    assert report["n_frames_out"] == 360 and rate["n_frames"] == len(answer["motion"]["data"][0]) == 180
    assert report["loop_period_frames"] == pytest.approx(120, rel=0.02)
    # The output's cycle, measured on the output itself, is the converted period.
    cycles = client.post("/v1/cycles", json={"motion": answer["motion"], "track": False}).json()
    converted = report["loop_period_frames"] * rate["fps"] / report["fps"]
    assert cycles["period_frames"] == pytest.approx(converted, rel=0.03)


def test_the_contract_says_which_rate_the_report_counts_in(client):
    spec = client.get("/openapi.json").json()
    fps_doc = spec["components"]["schemas"]["RetimeParams"]["properties"]["fps"]["description"]
    assert "counts frames at the input's rate" in fps_doc and "frame_rate.fps / report.fps" in fps_doc
    ok = spec["paths"]["/v1/retime"]["post"]["responses"]["200"]["description"]
    assert "`report` counts frames at the input's rate" in ok
