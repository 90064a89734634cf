"""The jump into a held tail is the input's own (issue 12, motioncore.clip_ends):
a retime of the motion before a held tail ends on another phase than the
input's last frame (and a cycle's retime never shows a stop that is no
cycle's pose), so the retimed motion hands over to the input's own last
frames and the step into the tail, per joint coordinate in the root's
heading frame, is the input's."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import Motion, retime
from motioncore.pose_quality import pose_clip
from tests.motioncore.synthetic import walker

FPS = 60.0
PERIOD = 47.0
TAIL = 60


def _stopping_walker(n_walk: int = 700, n_stop: int = 50) -> Motion:
    """The synthetic walker, its swing dying out over its last ``n_stop`` frames
    into legs held apart (a stop, no pose of its cycle), then a jump into a pose
    held for TAIL frames (a capture reset)."""
    m = walker(n_walk + n_stop, PERIOD, fps=FPS, seed=3)
    x = m.data.copy()
    fade = np.clip((np.arange(x.shape[1]) - n_walk) / n_stop, 0.0, 1.0)
    mean = x[6:].mean(axis=1, keepdims=True)
    x[6:] = (1 - fade) * x[6:] + fade * (mean + np.array([[0], [12], [0], [0], [-12], [0]]))
    held = np.repeat(x[:, -1:], TAIL, axis=1)
    held[6:] += np.array([[35], [-60], [20], [-35], [60], [-20]])
    return m.with_data(np.concatenate([x, held], axis=1))


def _join_ratio(m: Motion, out: np.ndarray, stop_in: int, stop_out: int) -> tuple[float, float]:
    """The step into the tail over the input's jump: RMS over the points, and the
    largest ratio over the coordinates that move (the yardstick's jump ratio, at the join)."""
    x, y = pose_clip(m), pose_clip(m, out)
    dx = x.local[stop_in] - x.local[stop_in - 1]
    dy = y.local[stop_out] - y.local[stop_out - 1]
    largest = np.abs(np.diff(x.local, axis=0)).max(axis=0)
    moving = largest > 0.05 * largest.max()
    return (float(y.steps[stop_out - 1] / x.steps[stop_in - 1]),
            float((np.abs(dy)[moving] / largest[moving]).max()))


@pytest.mark.parametrize("method", ["auto", "lct", "harmonic"])
@pytest.mark.parametrize("factor", [0.7, 1.3, 2.0, 3.3])
def test_the_join_into_a_held_tail_is_the_inputs(method: str, factor: float) -> None:
    m = _stopping_walker()
    res = retime(m, factor=factor, method=method)
    assert res.ends is not None and res.ends.tail == "held"
    stop_in = m.n_frames - TAIL
    rms, coordinate = _join_ratio(m, res.data, stop_in, res.ends.stop)
    assert 0.9 <= rms <= 1.1, (rms, res.report.notes[0])
    assert coordinate <= 1.1, (coordinate, res.report.notes[0])
    # the tail keeps about the factor's share of its frames, and the note says what ran
    assert abs((res.data.shape[1] - res.ends.stop) - factor * TAIL) <= PERIOD
    assert "so the jump into the held tail is the input's" in res.report.notes[0]
    # the output is the requested length
    assert res.data.shape[1] == round(factor * m.n_frames)


def test_a_loop_leaves_the_held_tail_out() -> None:
    m = _stopping_walker()
    res = retime(m, factor=2.0, method="auto", loop=True)
    assert "left out of the loop" in res.report.notes[0]
    assert "the jump into the held tail" not in res.report.notes[0]
