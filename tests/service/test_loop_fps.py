"""A loop delivered at an output ``fps`` is as seamless as at the input rate, and keeps its duration.

Through HTTP (``POST /v1/retime`` with ``loop`` and ``fps``), a job, and the
CLI's ``--loop --fps``. The figure is written here: forward kinematics,
joint positions relative to the root in its heading frame, and each step as
the mean joint displacement between consecutive frames, the last frame to the
first included (the seam). Before, a 120 fps loop was decimated as an open
clip: the seam covered 5 or 2 input steps where the others cover 4 (the CMU
walk's 3.71 s loop at 30 fps: seam step 1.50 median steps, 3.72 s: 0.60).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from motioncore import Motion, format_bvh, motion_from_json, motion_to_json, read_bvh
from motioncore.kinematics import forward_kinematics, heading_frame_positions
from service.cli import app
from tests.conftest import read_corpus_motion
from tests.service.conftest import walk_motion


def loop_steps(motion: Motion) -> np.ndarray:
    """Pose steps [shape=(n_frames,)] of a loop played as a circle: step j from
    frame j to j+1, the last (the seam) from the last frame to the first."""
    pose = heading_frame_positions(forward_kinematics(motion))
    return np.sqrt(((np.roll(pose, -1, axis=0) - pose) ** 2).sum(axis=-1)).mean(axis=-1)


def seam_ratio(motion: Motion) -> float:
    """The seam step over the median step."""
    steps = loop_steps(motion)
    return float(steps[-1] / np.median(steps))


def capture_120fps(n_frames: int = 960) -> Motion:
    """The service tests' walk (a cycle per 30 frames) written as a 120 fps capture."""
    walk = walk_motion(n_frames)
    return Motion(walk.data, walk.channels, 1.0 / 120.0, walk.skeleton)


def _loop(client: Any, motion: Motion, **params: Any) -> tuple[Motion, dict[str, Any]]:
    r = client.post("/v1/retime", json={"motion": motion_to_json(motion), "loop": True, **params})
    assert r.status_code == 200, r.text[:500]
    return motion_from_json(r.json()["motion"]), r.json()


def _check_seam_and_duration(client: Any, motion: Motion, duration_s: float, fps: float) -> None:
    at_input_rate, _ = _loop(client, motion, duration_s=duration_s)
    out, answer = _loop(client, motion, duration_s=duration_s, fps=fps)
    # As seamless as the loop at the input rate: neither a longer step (a hitch)
    # nor a shorter one (a stall) at the seam, against the median step.
    ratio = seam_ratio(out) / seam_ratio(at_input_rate)
    assert 0.9 <= ratio <= 1.1, (duration_s, fps, seam_ratio(out), seam_ratio(at_input_rate))
    # Its duration: the frames asked for at fps, and its period is that long
    # (exactly where the rate ratio divides a length: the loop is made in it).
    n_out = round(duration_s * fps)
    change = answer["frame_rate"]
    assert out.n_frames == n_out and out.frame_time == 1.0 / fps
    assert change["duration_s"] == pytest.approx(n_out / fps)
    divides = (n_out * 120 / fps).is_integer()
    # At the nominal rate the output instants count (120 for the CMU walk's .0083333);
    # duration_s_in is the Frame Time as read (n_frames_in × .0083333, 4e-6 shorter).
    at_nominal_s = change["n_frames_in"] / change["nominal_input_fps"]
    assert abs(at_nominal_s - change["duration_s"]) <= (1e-9 if divides else 0.5 / 120)
    assert change["duration_s_in"] == pytest.approx(change["n_frames_in"] * change["input_frame_time"], rel=1e-12)
    assert change["method"].startswith("a loop: ") and "equal steps around its period" in change["method"]
    assert ("every output frame is an input frame" in change["method"]
            and "copied: nothing interpolated" in change["method"]) == divides


@pytest.mark.parametrize("duration_s", [3.70, 3.71, 3.72, 5.49])
def test_a_30fps_loop_of_the_cmu_walk_closes_and_keeps_its_duration(client, duration_s):
    walk = read_corpus_motion("cmu_12_01_walk")  # skips without the corpus
    _check_seam_and_duration(client, walk, duration_s, 30.0)


@pytest.mark.parametrize(("duration_s", "fps"), [(2.01, 30.0), (1.99, 60.0), (2.02, 30.0), (2.02, 50.0)])
def test_a_loop_at_another_rate_closes_and_keeps_its_duration(client, duration_s, fps):
    _check_seam_and_duration(client, capture_120fps(), duration_s, fps)


def test_the_frames_at_fps_are_the_loop_s_own_made_in_a_length_the_ratio_divides(client):
    capture = capture_120fps()
    out, answer = _loop(client, capture, duration_s=2.01, fps=30.0)  # 60.3 frames at 30 fps → 60
    made, _ = _loop(client, capture, frames=240)  # the loop 4 × 60 frames long, at 120 fps
    assert answer["frame_rate"]["n_frames_in"] == 240
    np.testing.assert_array_equal(out.data, made.data[:, ::4])
    assert "every output frame is an input frame (every 4th), copied" in answer["frame_rate"]["method"]


def test_a_loop_upsampled_heads_for_its_first_frame_after_its_last(client):
    walk = walk_motion(480)  # 30 fps: to 120, three output frames stand between the last frame and the first
    out, answer = _loop(client, walk, duration_s=4.0, fps=120.0)
    assert out.n_frames == 480 and answer["frame_rate"]["duration_s"] == 4.0
    steps = loop_steps(out)
    assert steps[-4:].max() <= 1.25 * np.median(steps[-12:-4])  # no jump back at the seam
    assert "towards the loop's first frame after its last" in answer["frame_rate"]["method"]


def test_a_loop_job_at_fps_is_the_synchronous_answer(make_client):
    params = {"motion": motion_to_json(capture_120fps()), "loop": True, "duration_s": 2.01, "fps": 30.0}
    with make_client(workers=1) as client:
        sync = client.post("/v1/retime", json=params).json()
        r = client.post("/v1/jobs", json={"operation": "retime", "params": params})
        assert r.status_code == 202, r.text[:300]
        job = client.get(r.headers["location"], headers={"Prefer": "wait=30"}).json()
        assert job["status"] == "succeeded", job
        result = client.get(job["links"]["result"]).json()
    assert result["motion"]["data"] == sync["motion"]["data"]
    assert result["frame_rate"] == sync["frame_rate"] and result["frame_rate"]["n_frames_in"] == 240


def test_the_cli_loop_at_fps_closes(tmp_path: Path):
    source = tmp_path / "walk.bvh"
    source.write_text(format_bvh(capture_120fps()))
    runner = CliRunner()
    outputs = {}
    for name, extra in (("at_fps", ["--fps", "30"]), ("at_input_rate", [])):
        outputs[name] = tmp_path / f"{name}.bvh"
        result = runner.invoke(app, ["retime", str(source), "--duration", "2.01", "--loop", *extra,
                                     "-o", str(outputs[name])])
        assert result.exit_code == 0, result.output
    looped, made = read_bvh(outputs["at_fps"]), read_bvh(outputs["at_input_rate"])
    assert looped.n_frames == 60 and made.n_frames == 241
    assert 0.9 <= seam_ratio(looped) / seam_ratio(made) <= 1.1
