"""Harmonic loops of a clip under two whole harmonic cycles, and capture glitches
that come back after a few frames (issue 12, the tenth harmonic pass).

The Xia angry run holds 1.24 strides: its one span of a whole harmonic cycle
(108 frames) was played 3 times in a ×2 loop (280 frames), whose steps the pose
bench read 1.43× the clip's median (loop pace bar 0.8–1.25). Such a loop is now
counted as ``auto``'s loop of the clip is (2 cycles of its 113-frame cycle).
PFNN Flat09's upper body turns 13° in two frames at input frame 1623 and back at
1630: drawn straight, a ×0.5 loop of its walk has seam ratio 0.98 (1.19 kept); a
lasting glitch-sized step is kept, taken over 2·GLITCH_FRAMES frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime
from motioncore.harmonic_retime import GLITCH_BACK_FRAMES, GLITCH_FRAMES, _glitch_free
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion


def _sine(n: int = 600, period: float = 100.0):
    t = np.arange(n, dtype=np.float64)
    return np.stack([np.sin(2 * math.pi * t / period), np.cos(2 * math.pi * t / period)]), \
        2 * math.pi * t / period


def test_a_glitch_that_comes_back_some_frames_later_is_drawn_straight():
    clean, phase = _sine()
    x = clean.copy()
    x[:, 290:296] += 1.5  # six frames off, then back: longer than GLITCH_FRAMES
    assert 6 > GLITCH_FRAMES and 6 < GLITCH_BACK_FRAMES
    fixed = _glitch_free(x, phase)
    assert np.abs(fixed - clean).max() < 0.03  # the line between frames 289 and 296 (a chord of 7 frames)
    # off and not back within GLITCH_BACK_FRAMES: two lasting steps, kept (each
    # taken over 2·GLITCH_FRAMES frames), the pose between them the input's
    far = clean.copy()
    far[:, 290 : 290 + GLITCH_BACK_FRAMES + 2] += 1.5
    kept = _glitch_free(far, phase)
    assert np.allclose(kept[:, 294:296], far[:, 294:296])
    assert np.abs(np.diff(kept, axis=1)).max() <= 1.5 / (2 * GLITCH_FRAMES) + 0.07
    # off and only a little of the way back: kept too
    part = clean.copy()
    part[:, 290:] += 1.5
    part[:, 296:] -= 0.3
    assert np.abs(_glitch_free(part, phase)[:, 300:] - part[:, 300:]).max() == 0.0


@pytest.mark.corpus
def test_xia_angry_x2_loop_plays_its_cycles_at_the_clips_pace(corpus_dir) -> None:
    m = read_corpus_motion("xia_angry_13_000_run")  # 140 frames, 1.24 strides
    result = retime(m, factor=2.0, method="harmonic", loop=True)
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 2.0, loop=True, with_novelty=False)
    assert result.report.loop_cycles == 2  # main: 3 (pace 1.425)
    assert 0.8 <= fig["loop_pace"] <= 1.25, fig["loop_pace"]
    assert any("counted as auto's loop counts them, on its 113-frame cycle" in n for n in result.report.notes)
    # the ×3.3 loop keeps its count (4 either way)
    assert retime(m, factor=3.3, method="harmonic", loop=True).report.loop_cycles == 4


@pytest.mark.corpus
def test_flat09_half_loop_has_no_seam_sharper_than_the_input(corpus_dir) -> None:
    m = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    result = retime(m, factor=0.5, method="harmonic", loop=True)
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 0.5, loop=True, with_novelty=False)
    # (h-harm11: the loop plays the jog and run, 541–778, no longer its stand and walk 1040–1828)
    assert fig["seam_ratio"] <= 1.1, fig["seam_ratio"]
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3
    assert np.percentile(fig["accel_ratio"], 90) <= 2.0
    # The walk alone (from frame 1173) loops frames 1452–1791, through the
    # glitches at 1504, 1599 and 1623–1631: drawn straight, seam 0.98 and
    # accel p90 1.91; kept, 1.19 and 2.97.
    walk = m.with_data(m.data[:, 1173:])
    result = retime(walk, factor=0.5, method="harmonic", loop=True)
    first, last = result.report.loop_source_frames
    assert first <= 1504 - 1173 and 1631 - 1173 <= last
    fig = pose_figures(pose_clip(walk), pose_clip(walk, result.data), 0.5, loop=True, with_novelty=False)
    assert fig["seam_ratio"] <= 1.1, fig["seam_ratio"]
    assert np.percentile(fig["accel_ratio"], 90) <= 2.0
