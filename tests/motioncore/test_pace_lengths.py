"""A pace-changing take compressed to a length the bench does not score
(issue 12, a user's walkthrough, defect D1): where the chosen cycles fall
short of the output's end by less than half the clip's own last cycle (the
block after the last interior one), the output ends on that cycle, not on
its last interior cycle played again: that join was judged by no rule and
jumped (PFNN Flat09 at 9.5 s: pose-space jump p90 2.17 at output frame 1110
of 1140)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")


def test_a_short_choice_ends_on_the_clip_own_last_cycle() -> None:
    # 8 blocks of 100 frames; head [0]; picks 1, 3, 6 (the last interior block is 6)
    # end at frame 400 of 440, which stands for source time 727: the output ends
    # within the next block's first half, so that block is the clip's own last one.
    starts = np.arange(0.0, 900.0, 100.0)
    shown, begins = rt._own_cadence_blocks(starts, [0], np.array([1, 3, 6]), 1, 6, 440, 440 / 800)
    assert shown.tolist() == [0, 1, 3, 6, 7]  # main: [0, 1, 3, 6, 6]
    assert begins[-1] + 50 > 441  # the output's end is covered
    # farther from the end, the last interior block is still the one repeated
    shown, _ = rt._own_cadence_blocks(starts, [0], np.array([1, 3, 6]), 1, 6, 520, 520 / 800)
    assert shown.tolist() == [0, 1, 3, 6, 6, 7]


def test_flat09_at_9_5_s_has_no_jump() -> None:
    motion = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    res = retime(motion, duration_s=9.5, method="auto")
    assert res.report.method == "lct"
    fig = pose_figures(pose_clip(motion), pose_clip(motion, res.data), res.report.factor, with_novelty=False)
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3  # main: 2.17
    assert np.percentile(fig["accel_ratio"], 90) <= 2.0
    assert abs(fig["root_speed_ratio"] - 1) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1) <= 0.05  # main: 0.948
