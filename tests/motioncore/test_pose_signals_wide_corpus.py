"""The PFNN jog → run → walk capture flips its right arm's twist for 133
frames (150.6° from the arm's mean): with the arm referred to its minimax
centre, a retime no longer turns that flip into a jump of the hand (issue 12,
pose-space jump ratio; the unwrapped-Euler fallback gave 7.4 at p90)."""

from __future__ import annotations

import numpy as np

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from motioncore.pose_signals import to_pose_signals
from tests.conftest import read_corpus_motion


def test_the_twist_flip_of_the_pfnn_run_is_no_jump_of_the_hand_when_retimed() -> None:
    m = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    result = retime(m, factor=2.0, method="auto")
    _, pose = to_pose_signals(m.data, m.channels, fps=m.fps)
    assert "RightArm" in {jr.joint for jr in pose.wide}
    figures = pose_figures(pose_clip(m), pose_clip(m, result.data), 2.0, with_novelty=False)
    jump = np.asarray(figures["jump_ratio"])
    assert np.percentile(jump, 90) < 2.0  # 7.4 with the arm as unwrapped Euler angles
    assert np.percentile(np.asarray(figures["accel_ratio"]), 90) < 2.0  # was 6.4
