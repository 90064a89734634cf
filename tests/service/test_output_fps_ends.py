"""Through HTTP: ``fps`` keeps a clip's end segments apart (a bind pose frame 0,
a pose held after a jump), where the retime kept them and, at factor 1, where
the core finds them; and a stored motion whose ends would leave the motion a
factor outside the range (the whole clip is retimed) builds that plan once,
not on every warm request."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import motion_from_json, motion_to_json, retime
from motioncore.frame_rate import resample_frame_rate
from tests.motioncore.test_clip_ends import TAIL, _defective

core_retime = importlib.import_module("motioncore.retime")  # the module (the package's retime is the function)
JSON_OUT = {"Accept-Encoding": "identity", "Accept": "application/json"}


@pytest.fixture
def defective():
    return _defective()


def test_retime_at_another_rate_keeps_the_ends_where_the_retime_put_them(client, defective):
    body = {"motion": motion_to_json(defective), "factor": 2.0}
    alone = client.post("/v1/retime", json=body, headers=JSON_OUT)
    r = client.post("/v1/retime", json={**body, "fps": 70.0}, headers=JSON_OUT)
    assert alone.status_code == 200 and r.status_code == 200, r.text[:500]
    retimed = motion_from_json(alone.json()["motion"])
    out = np.array(r.json()["motion"]["data"])
    core = retime(defective, factor=2.0)
    np.testing.assert_array_equal(out, resample_frame_rate(retimed, fps=70.0, ends=core.ends).data)
    # Not what a whole resample gives: that blends the bind pose and the held pose into the walk.
    assert not np.array_equal(out, resample_frame_rate(retimed, fps=70.0, ends=None).data)
    assert np.array_equal(out[:, 0], retimed.data[:, 0])
    kept_tail = retimed.n_frames - core.ends.stop  # about 2 * TAIL (the retime's hand-over, clip_ends)
    held = retimed.data[:, -kept_tail:]
    tail = round(out.shape[1] / retimed.n_frames * kept_tail)
    assert all(any(np.array_equal(col, h) for h in held.T) for col in out[:, -tail:].T)
    method = r.json()["frame_rate"]["method"]
    assert "frame 0 is a bind pose outlier" in method and "kept as the first frame" in method
    assert f"held for the last {tail} frames" in method


def test_factor_one_at_another_rate_finds_the_ends(client, defective):
    body = {"motion": motion_to_json(defective), "factor": 1.0, "fps": 75.0}
    r = client.post("/v1/retime", json=body, headers=JSON_OUT)
    assert r.status_code == 200, r.text[:500]
    out = np.array(r.json()["motion"]["data"])
    np.testing.assert_array_equal(out, resample_frame_rate(defective, fps=75.0).data)
    assert not np.array_equal(out, resample_frame_rate(defective, fps=75.0, ends=None).data)
    assert "frames 601…640 are a held pose after a jump" in r.json()["frame_rate"]["method"]


def test_a_warm_fallback_request_does_not_rebuild_its_plan(make_client, defective, monkeypatch):
    builds = []
    prepare = core_retime._prepare

    def counted(*args, **kwargs):
        builds.append(kwargs.get("find_ends", True))
        return prepare(*args, **kwargs)

    motion_json = motion_to_json(defective)
    # Of 641 frames (600 of motion): x0.25 is 160, the ends take 1 + 10, leaving
    # 149 (< 0.25 x 600); 5127 or 5128 frames leave 4806 or 4807 (> 8 x 600).
    lengths = ({"factor": 0.25}, {"frames": 5127}, {"frames": 5128})
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        expected = [cold.post("/v1/retime", json={"motion": motion_json, **n}, headers=JSON_OUT)
                    for n in lengths]
        assert all(e.status_code == 200 for e in expected), expected[0].text[:300]
        assert all("the whole clip is retimed" in e.json()["report"]["notes"][0] for e in expected)
        stored = warm.post("/v1/motions?analyse=true", json=motion_json)
        assert stored.json()["analysis"]["kept"] is True
        monkeypatch.setattr(core_retime, "_prepare", counted)
        got = [warm.post("/v1/retime", json={"motion_id": stored.json()["id"], **n}, headers=JSON_OUT)
               for n in lengths]
        assert [g.content for g in got] == [e.content for e in expected]
        # The whole clip's plan, made on the first such request and kept: one build in all.
        assert builds == [False]
