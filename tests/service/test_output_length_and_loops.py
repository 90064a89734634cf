"""Issue 14, what a user found: ``frames`` counts the output's frames at the
output rate (``fps``), and a loop may be shorter than the smallest factor of
its clip when its whole cycles keep the input's pace. Through HTTP and the CLI."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from motioncore import Motion, format_bvh, motion_to_json, read_bvh
from service.cli import app as cli_app
from tests.conftest import corpus_available
from tests.service.conftest import assert_problem, walk_motion


def capture_120fps(n_frames: int = 480) -> Motion:
    walk = walk_motion(n_frames)
    return Motion(walk.data, walk.channels, 1.0 / 120.0, walk.skeleton)


@pytest.mark.parametrize("frames, fps", [(600, 30.0), (161, 60.0), (97, 24.0)])
def test_frames_counts_the_output_frames_at_the_output_rate(client, frames, fps):
    r = client.post("/v1/retime", json={"motion": motion_to_json(capture_120fps()), "frames": frames, "fps": fps})
    assert r.status_code == 200, r.text[:500]
    out = r.json()["motion"]
    assert len(out["data"][0]) == frames and out["fps"] == fps
    assert r.json()["frame_rate"]["n_frames"] == frames
    # the retime ran at the input's rate, for the same duration
    assert abs(r.json()["report"]["n_frames_out"] / 120.0 - frames / fps) <= 0.5 / fps


def test_frames_without_fps_is_the_input_rate_count(client):
    r = client.post("/v1/retime", json={"motion": motion_to_json(capture_120fps()), "frames": 600})
    assert r.status_code == 200 and len(r.json()["motion"]["data"][0]) == 600


def test_a_count_the_rate_change_cannot_give_is_a_422_naming_the_near_ones(client):
    walk = walk_motion(200)  # 30 fps; to 120 fps every input frame gives 4
    r = client.post("/v1/retime", json={"motion": motion_to_json(walk), "frames": 601, "fps": 120})
    problem = assert_problem(r, 422)
    assert "frames=601" in problem["detail"] and "600" in problem["detail"] and "604" in problem["detail"]


def test_the_bvh_answer_and_the_cli_count_at_the_output_rate(client, tmp_path):
    capture = capture_120fps()
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(capture))},
                    data={"frames": "600", "fps": "30"}, headers={"Accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:300]
    assert "Frames: 600" in r.text
    src, dst = tmp_path / "walk.bvh", tmp_path / "out.bvh"
    src.write_text(format_bvh(capture))
    result = CliRunner().invoke(cli_app, ["retime", str(src), "--frames", "600", "--fps", "30", "-o", str(dst)])
    assert result.exit_code == 0, result.output
    assert read_bvh(dst).n_frames == 600 and "600 frames" in result.output


# -- loops shorter than the clip's smallest factor ------------------------------------------

def test_a_short_loop_of_a_long_walk_is_built_of_its_cycles(client):
    walk = walk_motion(600)  # 20 s of a 1 s cycle: a 3 s loop is a factor of 0.15
    r = client.post("/v1/retime", json={"motion": motion_to_json(walk), "duration_s": 3.0, "loop": True})
    assert r.status_code == 200, r.text[:500]
    report = r.json()["report"]
    assert report["n_frames_out"] == 90 and report["loop_cycles"] == 3
    # open, the same length is still outside the server's factors
    r = client.post("/v1/retime", json={"motion": motion_to_json(walk), "duration_s": 3.0})
    assert "factor of 0.15" in assert_problem(r, 422)["detail"]


def test_a_short_loop_whose_cycles_would_change_pace_is_a_422_saying_why(client):
    walk = walk_motion(600)  # 1.6 s: one cycle at 1.6x or two at 0.8x... refused at 0.5 s
    r = client.post("/v1/retime", json={"motion": motion_to_json(walk), "duration_s": 0.5, "loop": True})
    detail = assert_problem(r, 422)["detail"]
    assert "pace" in detail and "whole number of cycles" in detail and "1 s" in detail


needs_corpus = pytest.mark.skipif(not corpus_available(), reason="../shared/corpus absent")


@needs_corpus
@pytest.mark.slow
def test_the_users_stride_loop_of_newcaptures10(client, corpus_dir):
    text = (corpus_dir / "pfnn_NewCaptures10_000_walk.bvh").read_text()
    r = client.post("/v1/retime", files={"file": ("walk.bvh", text)},
                    data={"duration_s": "3.7", "loop": "true", "fps": "30"})
    assert r.status_code == 200, r.text[:500]
    assert len(r.json()["motion"]["data"][0]) == 111  # 3.7 s at 30 fps
    # Whole strides of the stretch whose root moves like the clip (h-looprate:
    # 4 of 111 frames; the best seam alone gave 3 of 148), within the short
    # loop's pace bounds against the clip's cycle.
    report = r.json()["report"]
    assert report["loop_cycles"] == 4
    pace = report["cycle"]["period_s"] * 120 / report["loop_period_frames"]
    assert 0.8 <= pace <= 1.25, pace


def test_a_job_for_a_short_loop_is_checked_before_the_202(client):
    walk = motion_to_json(walk_motion(600))
    refused = client.post("/v1/retime", json={"motion": walk, "duration_s": 0.5, "loop": True},
                          headers={"Prefer": "respond-async"})
    assert "pace" in assert_problem(refused, 422)["detail"]
    assert client.get("/v1/jobs").json()["total"] == 0
    taken = client.post("/v1/retime", json={"motion": walk, "duration_s": 3.0, "loop": True},
                        headers={"Prefer": "respond-async"})
    assert taken.status_code == 202, taken.text[:300]
