"""A loop of PFNN Flat09 (jog → run → walk, its pace changing) repeats a
stretch of whole, regular cycles: its stride marks hold a 44-frame block
between 101- and 76-frame ones (a missed or doubled mark), and a stretch
holding it met its first block's phase only at the fade's centre, so the
loop's wrap faded two different poses into each other (issue 12: pose
novelty p99 1.61 at ×2, bar 1.5)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

CLIP = "pfnn_LocomotionFlat09_000_jog_run_walk"


@pytest.fixture(scope="module")
def flat09():
    return read_corpus_motion(CLIP)


def test_the_flat09_loop_wrap_fades_poses_the_input_has(flat09) -> None:
    result = retime(flat09, factor=2.0, method="auto", loop=True)
    note = next(n for n in result.report.notes if "the loop repeats source cycles" in n)
    first, last = map(int, re.search(r"source cycles (\d+)–(\d+)", note).groups())
    assert last - first + 1 <= 4
    figures = pose_figures(pose_clip(flat09), pose_clip(flat09, result.data), 2.0, loop=True)
    assert np.percentile(np.asarray(figures["novelty_rel"]), 99) <= 1.5  # 1.61 before
    assert 0.8 <= figures["loop_pace"] <= 1.25  # the gait's pace, not the run's (1.5-2.2)
    assert figures["seam_ratio"] <= 1.1
