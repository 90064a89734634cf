"""`auto`'s loops at lengths a game asks for, beyond ×0.5 / ×2 / ×3.3
(bench/loop_lengths.py, issue 12).

- A paced loop repeats the gait: PFNN NewCaptures10's start block (frames
  53–158, its root at 0.33 of the median block's speed) was looped at 5.0,
  7.41, 8.31 and 17.7 s (novelty p99 1.63–2.04, speed 0.80–0.89).
- A clip that repeats a phrase loops whole phrases wherever they play within
  the loop pace bar (0.8–1.25): the circle walk's stride loops join strides
  that differ (novelty p99 1.60–2.00 at every length tried).
- The stretches a paced loop may repeat are found once per clip (kept on
  the plan's analysis): a warm loop gives the cold loop's answer.
"""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import prepare_retime, retime
from motioncore.pose_quality import pose_clip, pose_figures
from motioncore.retime import _phrase_loop_plays_the_pace
from tests.conftest import read_corpus_motion

NC10 = "pfnn_NewCaptures10_000_walk"
CIRCLE = "mixamo_walk_in_circle_60fps"


@pytest.mark.parametrize("n_out, keeps", [
    (450, True),    # the 7.5-s loop: one phrase played 1.20× as long (strides: p99 1.92)
    (311, True),    # 5.19 s: 0.83×
    (664, True),    # 11.06 s: two phrases, 0.88×
    (516, False),   # 8.6 s: one phrase 1.37×, two 0.69×; 7 strides keep it within 1%
    (222, False),   # 3.7 s: one phrase 0.59×
])
def test_whole_phrases_are_looped_within_the_loop_pace_bar(n_out: int, keeps: bool) -> None:
    k = max(1, round(n_out / 376))
    assert _phrase_loop_plays_the_pace(n_out, 376, k, 75.01) is keeps


@pytest.mark.corpus
def test_the_circle_walks_7_5_s_loop_is_one_phrase_and_new_poses_stay_under_the_bar() -> None:
    m = read_corpus_motion(CIRCLE)
    r = retime(m, duration_s=7.5, loop=True)
    assert r.report.path == "tile" and "1 whole phrases on a circle" in r.report.reason
    # what it gave up, said: whole strides would keep the cadence closer
    assert "played 1.20× as long as captured; whole strides (6 of 75.0 frames)" in r.report.reason
    fig = pose_figures(pose_clip(m), pose_clip(m, r.data), r.data.shape[1] / m.n_frames, loop=True)
    # strides (main): p99 1.92; the phrase: 0.8
    assert np.percentile(fig["novelty_rel"], 99) <= 1.2
    assert fig["seam_ratio"] <= 1.1


@pytest.mark.corpus
@pytest.mark.parametrize("duration_s", [7.41, 5.02])
def test_a_newcaptures10_loop_repeats_no_block_of_its_start(duration_s: float) -> None:
    m = read_corpus_motion(NC10)
    r = retime(m, duration_s=duration_s, loop=True)
    first, _ = r.report.loop_source_frames
    assert first >= 150  # main's loops played blocks 1–4 from frame 53
    fig = pose_figures(pose_clip(m), pose_clip(m, r.data), r.data.shape[1] / m.n_frames, loop=True)
    assert np.percentile(fig["novelty_rel"], 99) <= 1.45  # main: 2.04 / 1.63


@pytest.mark.corpus
def test_a_warm_paced_loop_answers_as_a_cold_one_and_finds_its_stretches_once() -> None:
    m = read_corpus_motion(NC10)
    plan = prepare_retime(m)
    retime(m, duration_s=7.41, loop=True, plan=plan)  # finds the stretches
    warm = retime(m, duration_s=10.2, loop=True, plan=plan)  # reads them
    cold = retime(m, duration_s=10.2, loop=True)
    assert np.array_equal(warm.data, cold.data)
    assert warm.report.notes == cold.report.notes
    # one block grid for every loop length: one set of stretches, kept
    assert len(plan.analysis.__dict__["_loop_stretch_cache"]) == 1
