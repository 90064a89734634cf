"""Every paced loop repeats the gait, whatever its length (issue 12: a user
asking a loop of a locomotion take wants its gait). PFNN Flat09 (stand → jog →
run → walk) looped at ×0.5, ×2 and ×3.3 repeated cycles 1–3, frames 51–341:
its standing start (block 1, frames 51–157, root at 0.20 of its blocks' median
speed) and the jog. The gait rule (:func:`_gait_blocks`) held only loops
shorter than FACTOR_RANGE of the clip; it now holds every paced loop."""
from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import prepare_retime, retime
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function
FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"
STAND_ENDS = 150  # block 1, the stand before the jog, ends at frame 157


@pytest.fixture(scope="module")
def flat09(corpus_dir):
    motion = read_corpus_motion(FLAT09)
    return motion, prepare_retime(motion)


def _played(plan, n_out: int) -> tuple[object, np.ndarray, np.ndarray]:
    """The paced loop of ``n_out`` frames (its decision), the blocks it plays,
    and the gait rule's verdict on every block."""
    an = plan.analysis
    d = rt._decide(an, method="auto", loop=True, n_out=n_out)
    assert d.plan is not None and d.plan.positions.size >= 2, d.path  # a paced loop of blocks
    rows = rt._rotation_rows(an.sig)
    x = an.sig.x[rows]
    step = np.sqrt(np.square(np.diff(x, axis=1)).sum(axis=0))
    first = max(1, -(-(d.plan.offset + d.plan.block_length // 2) // d.plan.block_length))
    gait = rt._gait_blocks(d.plan, an, step, first)
    return d, np.unique(d.plan.positions.astype(int)), gait


def frames_played(motion, plan, n_out: int) -> np.ndarray:
    """The input frames [shape=(n_channels, m)] that the paced loop of
    ``n_out`` frames plays, first block's start to last block's end: the
    reference a loop's foot slide is read against where the whole clip's
    planted feet are its stands' (Flat09)."""
    d = rt._decide(plan.analysis, method="auto", loop=True, n_out=n_out)
    blocks = d.plan.positions.astype(int)
    a, b = np.round(rt._block_times(d.plan, motion.n_frames,
                                    np.array([blocks.min(), blocks.max() + 1.0]))).astype(int)
    return motion.data[:, a:b + 1]


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_a_flat09_loop_plays_no_standing_block(flat09, factor) -> None:
    motion, plan = flat09
    n_out = int(round(factor * motion.n_frames))
    d, blocks, gait = _played(plan, n_out)
    assert gait[blocks].all(), (blocks, gait)
    assert not gait[1]  # the stand is block 1: the rule can fail this loop
    times = rt._block_times(d.plan, motion.n_frames, np.array([blocks.min(), blocks.max() + 1.0]))
    assert times[0] >= STAND_ENDS, times  # before: 51 (cycles 1–3, the stand and the jog)


def test_a_flat09_loop_moves_as_the_gait_it_plays(flat09) -> None:
    """×2 looped: yardstick speed 0.785 → 0.958 of the whole clip, novelty p99
    1.40 → 0.78; its feet slide 0.89 of the frames it plays (3.23 of the whole
    clip's, whose planted feet are mostly its stands')."""
    motion, plan = flat09
    result = retime(motion, loop=True, factor=2.0, plan=plan)
    out = pose_clip(motion, result.data)
    factor = result.data.shape[1] / motion.n_frames
    whole = pose_figures(pose_clip(motion), out, factor, loop=True)
    assert whole["root_speed_ratio"] >= 0.9  # 0.785 before
    assert np.percentile(np.asarray(whole["novelty_rel"]), 99) <= 1.0  # 1.40 before
    assert whole["seam_ratio"] <= 1.1
    played = pose_figures(pose_clip(motion, frames_played(motion, plan, result.data.shape[1])), out,
                          factor, loop=True, with_novelty=False)
    assert played["foot_slide_ratio"] <= 1.3
