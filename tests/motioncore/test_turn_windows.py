"""Turning as the clip turns, where the output shows a part of it (issue 12).

A compression of a clip that repeats a phrase of strides shows one window of
the input's own frames. Any start shows a whole phrase, but its turning over
each second depends on the start: the Mixamo circle walk x0.5 from frame 0
read 1.059 of the clip's turn rate. The window is the one whose root speed
and turning are nearest the clip's (:func:`motioncore.retime._likest_window`).
"""

from __future__ import annotations

import importlib
import re

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pelvis_speed, pose_clip, turn_rate
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function

CIRCLE = "mixamo_walk_in_circle_60fps"
PHRASE = 376  # frames: five strides of about 75


def _rates(n_frames: int, fps: float) -> np.ndarray:
    """_root_rates' rows: speed, turning (deg/s), fps, the hips' swing (deg)."""
    t = np.arange(n_frames, dtype=np.float64)
    speed = 1.0 + 0.2 * np.sin(2 * np.pi * t / 37.0)
    turn = 20.0 + 15.0 * np.sin(2 * np.pi * t / 190.0)
    swing = 8.0 * np.sin(2 * np.pi * t / 75.0)
    return np.stack([speed, turn, np.full(n_frames, fps), swing])


# a window of 150 frames (its turning over whole seconds), and one shorter than a second
@pytest.mark.parametrize("n_frames,length", [(400, 150), (100, 30)])
def test_window_errors_are_the_rate_error_of_each_window(n_frames, length) -> None:
    rates = _rates(n_frames, 60.0)
    clip = rt._clip_rates(rates)
    starts = n_frames - length + 1
    got = rt._window_rate_errors(rates, clip, length, starts)
    want = [rt._rate_error(rates, np.arange(s, s + length, dtype=np.float64), clip)
            for s in range(starts)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert np.ptp(got) > 0.05  # the windows differ: the choice matters


@pytest.fixture(scope="module")
def circle():
    return read_corpus_motion(CIRCLE)


@pytest.mark.corpus
def test_half_the_circle_walk_is_the_phrase_that_turns_as_the_clip_does(circle) -> None:
    result = retime(circle, factor=0.5)
    report = result.report
    assert report.path == "tile" and f"repeats itself every {PHRASE} frames" in report.reason
    first, last = (int(v) for v in re.search(r"its frames (\d+)…(\d+) played", report.reason).groups())
    n_out = result.data.shape[1]
    assert last - first + 1 == n_out == PHRASE and first > 0
    # the input's own frames (the root's heading and path carry on from its start)
    np.testing.assert_allclose(result.data[6:], circle.data[6:, first : last + 1], atol=1e-6)
    x, y = pose_clip(circle), pose_clip(circle, result.data)
    # from frame 0 the same phrase read 1.059 (the yardstick's 1-s smoothing)
    assert turn_rate(y) / turn_rate(x) == pytest.approx(1.0, abs=0.02)
    assert pelvis_speed(y) / pelvis_speed(x) == pytest.approx(1.0, abs=0.01)


@pytest.mark.corpus
@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_a_stretch_of_the_circle_walk_still_starts_at_frame_0(circle, factor) -> None:
    result = retime(circle, factor=factor)
    assert "the clip played to frame" in result.report.reason
    np.testing.assert_allclose(result.data[6:, :700], circle.data[6:, :700], atol=1e-6)
