"""Turning as the clip turns, where the output shows a part of it (issue 12).

A compression of a clip that repeats a phrase of strides shows one window of
the input's own frames. Any start shows a whole phrase, but its turning over
each second depends on the start: the Mixamo circle walk x0.5 from frame 0
read 1.059 of the clip's turn rate. The window is the one whose root speed
and turning lie farthest inside the open bars (:func:`motioncore.retime._likest_window`;
its score: tests/motioncore/test_window_lengths.py).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pelvis_speed, pose_clip, turn_rate
from tests.conftest import read_corpus_motion

CIRCLE = "mixamo_walk_in_circle_60fps"
PHRASE = 376  # frames: five strides of about 75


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
