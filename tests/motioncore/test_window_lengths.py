"""A short open retime of a clip that repeats itself keeps its speed and turning (issue 12, D4).

Shorter than the clip, the Mixamo circle walk plays one window of its own
frames. Over 240 frames (4 s, 3.2 strides) the pelvis's mean speed differs by
0.92-1.07 of the clip's from start to start, and its 1-s turning by 0.75-1.18.
Scored on the root's speed rows as a sum of the two log ratios, 4 s played
frames 165…404: the yardstick read speed 1.038 (bar: within 3%). The window is
now the one whose pelvis speed and turning lie farthest inside the bars
(:func:`motioncore.retime._window_rate_errors`).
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


def _rates(n_frames: int, fps: float) -> np.ndarray:
    """_root_rates' rows: speed, turning (deg/s), fps, the hips' swing (deg)."""
    t = np.arange(n_frames, dtype=np.float64)
    speed = 1.0 + 0.2 * np.sin(2 * np.pi * t / 37.0)
    turn = 20.0 + 15.0 * np.sin(2 * np.pi * t / 190.0)
    swing = 8.0 * np.sin(2 * np.pi * t / 75.0)
    return np.stack([speed, turn, np.full(n_frames, fps), swing])


def _window_error(rates: np.ndarray, steps: np.ndarray | None, s: int, length: int) -> float:
    """One window's error, read directly: the larger of its speed's and its
    1-s turning's |log ratio| to the clip's, each over its bar (3%, 5%)."""
    fps = rates[2, 0]
    heading = np.cumsum(rates[1]) / fps + rates[3]
    if steps is None:
        speed, clip_speed = rates[0, s : s + length].mean(), rates[0].mean()
    else:
        speed, clip_speed = steps[s : s + length - 1].mean(), steps.mean()
    error = abs(np.log(speed / clip_speed)) / 0.03
    if length > int(fps) + 1:  # the yardstick reads no turn rate under a second
        turning, clip_turning = rt._turning(heading[s : s + length], fps), rt._turning(heading, fps)
        error = max(error, abs(np.log(turning / clip_turning)) / 0.05)
    return error


# a window of 150 frames (its turning over whole seconds), and one shorter than a second (speed alone)
@pytest.mark.parametrize("n_frames,length", [(400, 150), (100, 30)])
@pytest.mark.parametrize("with_steps", [False, True])
def test_window_errors_are_each_windows_distance_from_the_bars(n_frames, length, with_steps) -> None:
    rates = _rates(n_frames, 60.0)
    t = np.arange(n_frames - 1, dtype=np.float64)
    steps = 1.0 + 0.3 * np.sin(2 * np.pi * t / 23.0) if with_steps else None
    starts = n_frames - length + 1
    got = rt._window_rate_errors(rates, rt._clip_rates(rates), length, starts, steps=steps)
    want = [_window_error(rates, steps, s, length) for s in range(starts)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert np.ptp(got) > 0.2  # the windows differ: the choice matters


def test_a_clip_that_hardly_turns_is_scored_on_its_speed_alone() -> None:
    # 2 deg/s is under the yardstick's 5 deg/s floor: its turn ratio is not read
    rates = _rates(400, 60.0)
    rates[1] = 2.0 + 1.5 * np.sin(2 * np.pi * np.arange(400) / 190.0)
    rates[3] = 0.0
    got = rt._window_rate_errors(rates, rt._clip_rates(rates), 150, 251)
    speed = np.array([rates[0, s : s + 150].mean() for s in range(251)])
    np.testing.assert_allclose(got, np.abs(np.log(speed / rates[0].mean())) / 0.03, rtol=1e-9)


@pytest.fixture(scope="module")
def circle():
    return read_corpus_motion(CIRCLE)


@pytest.mark.corpus
@pytest.mark.parametrize("duration_s", [3.9, 4.0, 4.1])
def test_four_seconds_of_the_circle_walk_keep_its_speed_and_turning(circle, duration_s) -> None:
    result = retime(circle, duration_s=duration_s, method="auto")
    report = result.report
    assert report.path == "tile" and "farthest inside 3% and 5% of the clip's" in report.reason
    first, last = (int(v) for v in re.search(r"its frames (\d+)…(\d+) played", report.reason).groups())
    assert last - first + 1 == result.data.shape[1]
    # the input's own frames (the root's heading and path carry on from its start)
    np.testing.assert_allclose(result.data[6:], circle.data[6:, first : last + 1], atol=1e-6)
    x, y = pose_clip(circle), pose_clip(circle, result.data)
    # main played 165…404 at 4 s: speed 1.038
    assert pelvis_speed(y) / pelvis_speed(x) == pytest.approx(1.0, abs=0.03)
    assert turn_rate(y) / turn_rate(x) == pytest.approx(1.0, abs=0.05)
