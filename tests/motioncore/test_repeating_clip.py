"""A clip that repeats itself after a phrase of several strides (issue 12).

The Mixamo circle walk is one 376-frame phrase of five strides, each bending
differently, played twice (its last frame is its first). One-stride LCT blocks
repeated each stride in place (A A B B ...): the blends of two different
strides scored pose novelty p99 1.8, and the root path, read stride by
stride, bent off the input's circle by up to 4x its radius at x2. Its
cyclification now lays the phrase end to end.

Also here: a loop of a 2.3-cycle walk, whose LCT blocks were all one block.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from motioncore import retime
from motioncore.kinematics import forward_kinematics, hip_joints
from tests.conftest import read_corpus_motion

from .test_pose_signals import _circle_walker

pytestmark = pytest.mark.corpus

CIRCLE = "mixamo_walk_in_circle_60fps"
PHRASE = 376  # frames: five strides of about 75


def _pelvis_xz(motion, data) -> np.ndarray:
    kin = forward_kinematics(motion, data)
    left, right = hip_joints(kin)
    return 0.5 * (kin.positions[:, left] + kin.positions[:, right])[:, [0, 2]]


@pytest.fixture(scope="module")
def circle():
    return read_corpus_motion(CIRCLE)


@pytest.mark.parametrize("factor", [2.0, 3.3])  # x0.5: tests/motioncore/test_turn_windows.py
def test_an_open_retime_plays_the_input_then_its_last_phrase_again(circle, factor) -> None:
    result = retime(circle, factor=factor)
    report = result.report
    assert report.path == "tile", report.reason
    assert f"repeats itself every {PHRASE} frames" in report.reason
    assert report.cadence.startswith("kept")
    y = np.asarray(result.data)
    n, n_out = circle.n_frames, y.shape[1]
    rot = np.array([c.endswith("rotation") for c in circle.channels])
    end = int(re.search(r"played to frame (\d+)", report.reason).group(1))
    assert n - 1 - 75 <= end <= n - 1  # within the clip's last stride
    played = min(end + 1, n_out)
    # the input's own frames (headings may wind by 360 degrees more)
    np.testing.assert_allclose(y[~rot, :played], circle.data[~rot, :played], atol=1e-6)
    wrapped = (y[rot, :played] - circle.data[rot, :played] + 180.0) % 360.0 - 180.0
    assert np.abs(wrapped).max() < 1e-6
    if n_out > n:
        # past the end: the joints replay the last phrase (the root carries on)
        joints = rot.copy()
        joints[:6] = False
        i = np.arange(end + 1, n_out)
        src = end + 1 - PHRASE + (i - end - 1) % PHRASE
        np.testing.assert_allclose(y[joints][:, i], circle.data[joints][:, src], atol=1e-6)


def test_the_root_walks_the_inputs_circle_again(circle) -> None:
    # x2: every pelvis position lies on the input's own path (main: up to 674
    # units off a circle of radius 175), and the walk ends where it started
    path_in = _pelvis_xz(circle, None)
    path_out = _pelvis_xz(circle, retime(circle, factor=2.0).data)
    off = np.sqrt(((path_out[:, None, :] - path_in[None, ::2]) ** 2).sum(-1)).min(axis=1)
    step = np.median(np.hypot(*np.diff(path_in, axis=0).T))
    assert off.max() < 2.0 * step
    assert np.hypot(*(path_out[-1] - path_out[0])) < 3.0 * step


def test_a_long_clip_is_searched_at_the_detection_rate(circle) -> None:
    # at 180 fps (2259 frames) the search runs decimated, then the lag is
    # refined frame by frame: 3 x 376
    from motioncore.frame_rate import resample_frame_rate

    report = retime(resample_frame_rate(circle, fps=180.0), factor=0.5).report
    assert report.path == "tile" and f"repeats itself every {3 * PHRASE} frames" in report.reason


@pytest.mark.parametrize("factor,cycles", [(0.5, 1), (2.0, 4), (3.3, 7)])
def test_a_loop_is_whole_phrases(circle, factor, cycles) -> None:
    report = retime(circle, factor=factor, loop=True).report
    assert report.path == "tile", report.reason
    assert report.loop_cycles == cycles
    assert report.period_frames == PHRASE


@pytest.mark.parametrize("name", ["cmu_12_01_walk", "pfnn_NewCaptures10_000_walk"])
def test_a_capture_does_not_repeat_itself(name) -> None:
    # captured strides never repeat exactly: they stay one-stride blocks
    report = retime(read_corpus_motion(name), factor=2.0).report
    assert report.path == "overlap-add", report.reason
    assert "repeats itself" not in report.reason


def test_identical_strides_need_no_phrase() -> None:
    # a perfectly periodic walker matches itself at two strides as at one
    report = retime(_circle_walker(), factor=2.0).report
    assert report.path != "tile" and "repeats itself" not in report.reason


@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_a_loop_of_one_lct_block_is_its_best_cycle_closed(factor) -> None:
    # 2.3 cycles: every block of the LCT loop was the one interior block, its
    # end faded into its start over a whole cycle (every frame a mix of two
    # cycles: novelty median 0.51 > the bar 0.5); now a quarter-cycle fade
    from motioncore.pose_quality import pose_clip, pose_figures

    motion = read_corpus_motion("cmu_08_01_walk_cgspeed_dme")
    motion = motion.with_data(motion.data[:, 1:])  # frame 0 is a T-pose
    result = retime(motion, factor=factor, loop=True)
    assert result.report.path == "tile" and "one LCT block" in result.report.reason
    fig = pose_figures(pose_clip(motion), pose_clip(motion, result.data), factor, loop=True)
    assert np.median(fig["novelty_rel"]) <= 0.47
    assert fig["seam_ratio"] <= 1.1 and 0.8 <= fig["loop_pace"] <= 1.25
