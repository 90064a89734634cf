"""A loop of a walker whose pace changes moves like the clip (issue 12: "Loop
mode keeps the root's per-cycle travel ... That is what a game applies").

Each cycle of the loop is played at its own cadence (a cycle of 80 frames is
not stretched to the loop's mean cycle while its root keeps the captured
velocity per frame), and of the stretches that close well the loop repeats
the one whose root speed and turning are nearest the clip's."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function


def test_the_loop_clock_gives_each_block_its_share_of_frames() -> None:
    lengths = np.array([80.0, 110.0, 95.0])
    n_out = 570  # 2 frames per source frame
    at = rt._loop_clock(lengths, n_out, 0.0)
    assert at[0] == 0.0
    frames_per_block = np.bincount(np.floor(at).astype(int), minlength=3)
    np.testing.assert_array_equal(frames_per_block, [160, 220, 190])
    # Within a block the clock runs evenly: one source frame per 2 output frames.
    np.testing.assert_allclose(np.diff(at[:160]), 1 / 160, rtol=1e-12)
    np.testing.assert_allclose(np.diff(at[160:380]), 1 / 220, rtol=1e-12)


def test_equal_blocks_keep_the_uniform_circle() -> None:
    # Equal cycles: the clock is _loop_plan's uniform sampling, half a block in.
    k, n_out = 5, 377
    at = rt._loop_clock(np.full(k, 90.0), n_out, 0.5)
    np.testing.assert_allclose(at, (0.5 + np.arange(n_out) * k / n_out) % k, atol=1e-12)


def _loop_figures(name: str, **kw) -> tuple[dict, object]:
    motion = read_corpus_motion(name)
    result = retime(motion, loop=True, **kw)
    fig = pose_figures(pose_clip(motion), pose_clip(motion, result.data),
                       result.data.shape[1] / motion.n_frames, loop=True)
    return fig, result.report


def test_the_circle_walk_looped_to_3_7_s_turns_as_the_clip_does(corpus_dir) -> None:
    """Three 74-frame strides of the circle walk: the best-closing stretch
    turned 47.8° a cycle where the clip turns 36° a stride (yardstick turn
    1.47, speed 0.93)."""
    fig, report = _loop_figures("mixamo_walk_in_circle_60fps", duration_s=3.7)
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.06  # 0.961
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.06  # 0.967
    assert fig["seam_ratio"] <= 1.1
    assert report.loop_cycles == 3
    per_cycle = report.root_motion["per_cycle"]["turn_deg"]
    assert 30.0 <= per_cycle <= 42.0  # the clip: 36° a stride (180° per 5.01 strides)
    assert any("root speed and turning, over each second, are nearest the clip's" in n
               for n in report.notes)


@pytest.mark.parametrize("how", [dict(factor=0.5), dict(duration_s=5.0)])
def test_the_flat04_jog_loop_moves_like_the_clip(corpus_dir, how: dict) -> None:
    """PFNN Flat04 (stand, jog on a winding path, stop), the held pose after
    the capture's reset left out of the loop: the stretch that closed best
    turned 87° a cycle (yardstick turn 1.40 / 1.41, speed 0.90 / 0.85; the
    whole file's input speed holds the reset's jump)."""
    fig, _ = _loop_figures("pfnn_LocomotionFlat04_000_jog", **how)
    # 1.133 / 0.995: the loop's net turn is now the clip's (28.8° a cycle where
    # its 1-s-matched stretch turned 0.3°: test_loop_turn.py), its sway the
    # stretch's own (0.980 / 1.052 before)
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.15
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.1  # 0.970 / 0.960 (1.025 / 0.990 before)
    assert fig["foot_slide_ratio"] <= 2.0
    assert np.percentile(np.asarray(fig["novelty_rel"]), 99) <= 1.5
