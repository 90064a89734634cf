"""Pose-space retiming figures (motioncore.pose_quality)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motioncore import read_bvh
from motioncore.pose_quality import pose_clip, pose_figures

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "cmu_12_01_walk_40frames.bvh"


def test_the_input_against_itself_scores_the_identity() -> None:
    motion = read_bvh(FIXTURE)
    x = pose_clip(motion)
    f = pose_figures(x, pose_clip(motion, motion.data), 1.0)
    np.testing.assert_allclose(f["novelty_rel"], 0.0, atol=1e-4)
    np.testing.assert_allclose(f["jump_ratio"], 1.0)
    np.testing.assert_allclose(f["overshoot"], 0.0)
    assert abs(f["root_speed_ratio"] - 1) < 1e-12 and abs(f["pace"] - 1) < 1e-12


def test_resampling_twice_as_long_halves_speed_and_pace() -> None:
    motion = read_bvh(FIXTURE)
    n = motion.n_frames
    t = np.linspace(0, n - 1, 2 * n)
    y = np.stack([np.interp(t, np.arange(n), row) for row in motion.data])
    f = pose_figures(pose_clip(motion), pose_clip(motion, y), 2.0)
    assert 0.45 < f["root_speed_ratio"] < 0.55
    assert 0.45 < f["pace"] < 0.55
    # Linear interpolation between neighbouring frames: poses close to the input's.
    assert np.median(f["novelty_rel"]) < 0.6


def test_a_broken_pose_is_novel_and_a_loop_seam_shows() -> None:
    motion = read_bvh(FIXTURE)
    motion = motion.with_data(motion.data[:, 1:])  # frame 0 is CMU's T-pose
    y = np.array(motion.data)
    knee = motion.channels.index("LeftLeg.Xrotation")
    y[knee, 20] += 120.0  # one frame with the knee bent backwards by 120°
    f = pose_figures(pose_clip(motion), pose_clip(motion, y), 1.0, loop=True)
    assert f["novelty_rel"].max() > 5
    assert f["seam_ratio"] > 1.5  # the broken frame is the loop's sharpest step
