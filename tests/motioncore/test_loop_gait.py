"""A paced loop repeats the gait: PFNN Flat09 (stand, jog, run, walk) looped
its standing start (cycles 1–3, frames 51–341, root at 0.20 of its blocks'
median speed), and a loop too short for two blocks took 206 frames of its
mid-clip stand as "its cycle" (the short-loop 422 then asked for 1.72 s)."""
from __future__ import annotations

import importlib
import re

import numpy as np
import pytest

from motioncore import prepare_retime, retime
from motioncore.retime import check_loop_length
from motioncore.errors import ParameterError
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function
FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"


@pytest.fixture(scope="module")
def flat09(corpus_dir):
    motion = read_corpus_motion(FLAT09)
    return motion, prepare_retime(motion)


def _loop_note(report) -> str:
    return next(n for n in report.notes if "the loop " in n and "pace changes" in n)


def test_the_standing_start_is_not_a_cycle_to_loop(flat09) -> None:
    motion, plan = flat09
    n_out = int(round(1.72 * motion.fps))
    d = rt._decide(plan.analysis, method="auto", loop=True, n_out=n_out)
    blocks = d.plan.positions.astype(int)
    # Block 1 is frames 51–157: the stand before the jog (input root ~4 units/s
    # over frames 90–160 where the jog moves at 13–20).
    times = rt._block_times(d.plan, motion.n_frames, np.array([blocks.min(), blocks.max() + 1.0]))
    assert times[0] >= 150, times  # before: 51 (cycles 1–3)
    result = retime(motion, loop=True, duration_s=1.72, plan=plan)
    fig = pose_figures(pose_clip(motion), pose_clip(motion, result.data),
                       result.data.shape[1] / motion.n_frames, loop=True)
    assert fig["root_speed_ratio"] >= 0.8  # 0.749 before; 0.852
    assert np.percentile(np.asarray(fig["novelty_rel"]), 99) <= 1.0  # 1.49 before; 0.76


def test_the_note_and_the_cadence_tell_the_same_cycles(flat09) -> None:
    """The note named the stretch (3 of 96.8 frames) where the 1.72-s loop
    played 2 of its cycles (report.cadence: 107.0 frames on average)."""
    motion, plan = flat09
    for seconds in (1.72, 3.43):
        report = retime(motion, loop=True, duration_s=seconds, plan=plan).report
        played = re.search(r"repeats source cycles (\d+)–(\d+) \((\d+) of ([\d.]+) frames on average",
                           _loop_note(report))
        assert played is not None, _loop_note(report)
        first, last, count, mean = (int(played[1]), int(played[2]), int(played[3]), played[4])
        assert last - first + 1 == count <= report.loop_cycles
        assert f"captured ({mean} frames on average)" in report.cadence, (report.cadence, mean)


def test_a_one_second_loop_plays_a_jog_cycle_within_the_pace_rule(flat09) -> None:
    """Cycles of 76–108 frames: a 120-frame loop fits one within SHORT_LOOP_PACE."""
    motion, plan = flat09
    n_out = int(round(1.0 * motion.fps))
    check_loop_length(motion, n_out=n_out, plan=plan)  # was a 422 naming a 206-frame cycle
    d = rt._decide(plan.analysis, method="auto", loop=True, n_out=n_out)
    assert d.path == "tile"
    assert 150 <= d.loop_start and d.loop_start + d.seam_period <= 345  # cycles 2–3, not the stand
    lo, hi = rt.SHORT_LOOP_PACE
    assert lo <= d.seam_period / n_out <= hi
    w = max(2, int(round(rt._CLOSURE_WINDOW_S * motion.fps)))
    assert rt.cycle_closure(plan.analysis.closure_features, d.loop_start, d.seam_period,
                            window=w) <= rt.CYCLE_CLOSURE
    result = retime(motion, loop=True, duration_s=1.0, plan=plan)
    assert "the loop is one cycle of source cycles 2–3" in _loop_note(result.report)
    assert f"against the input's {d.seam_period:.1f}" in result.report.cadence


def test_a_refused_short_loop_names_the_cycle_it_would_play(flat09) -> None:
    motion, plan = flat09
    n_out = int(round(0.5 * motion.fps))
    with pytest.raises(ParameterError) as err:
        check_loop_length(motion, n_out=n_out, plan=plan)
    d = rt._decide(plan.analysis, method="auto", loop=True, n_out=n_out)
    assert f"its cycle is {d.seam_period:.1f} frames" in str(err.value)
    assert d.seam_period < 150 and d.loop_start >= 150  # a jog cycle, not 2 × 103 of the stand
    n_out = int(round(1.2 * motion.fps))  # two blocks of 108 + 76 frames: 1.28×
    with pytest.raises(ParameterError) as err:
        check_loop_length(motion, n_out=n_out, plan=plan)
    assert "the 2 cycles it would play (of the stretch it loops) last 92.3 frames" in str(err.value)
