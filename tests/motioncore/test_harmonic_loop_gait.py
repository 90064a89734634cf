"""A harmonic loop of a clip that stands plays only its gait (issue 12, h-harm11).

PFNN Flat09 (stand → jog 178 → run 673 → stand 1005 → walk 1173, MANIFEST)
looped ×2 / ×3.3 / 10 s by ``method="harmonic"`` played its frames 122–1213:
the end of the first stand, the jog, the run, the second stand and the start of
the walk. Its span now lies within one gait section of the clock's cycles: the
cycles that pass ``auto``'s gait rule (``_gait_blocks``) and move as the clip
does (179–1033, the jog and the run). The loop's read of the clip (its capture
glitches drawn straight) is kept on the plan, so the service's loop check and
the run make it once."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from motioncore import prepare_retime, retime
from motioncore.retime import check_loop_length
from motioncore.harmonic_retime import cycle_starts
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion

FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"
JOG, STAND_AGAIN = 178, 1005  # MANIFEST: the jog starts at 178, the second stand at 1005


@pytest.mark.corpus
def test_flat09_harmonic_loops_play_no_standing_cycle(corpus_dir) -> None:
    m = read_corpus_motion(FLAT09)
    retime_mod = sys.modules["motioncore.retime"]
    plan = prepare_retime(m, method="harmonic")
    for factor in (2.0, 3.3):
        result = retime(m, factor=factor, method="harmonic", loop=True, plan=plan)
        first, last = result.report.loop_source_frames
        # main: 122-1213, the stands at both ends included
        assert JOG <= first and last < STAND_AGAIN, (factor, first, last)
        assert any("its stands left out" in n for n in result.report.notes)  # the report says so
    # ... and no cycle the gait rule rejects: the section is made of gait cycles only
    d = retime_mod._decide(plan.analysis, method="harmonic", loop=True, n_out=3700)
    x = plan.analysis.sig.x
    clock = retime_mod._harmonic_loop_clock(x, d, 3700, True, plan.fps)
    sections = retime_mod._harmonic_gait_sections(plan.analysis, clock)
    assert sections is not None and len(sections) == 1
    cycles = retime_mod._harmonic_cycle_plan(clock)
    rows = retime_mod._rotation_rows(plan.analysis.sig)
    step = np.sqrt(np.square(np.diff(x[rows], axis=1)).sum(axis=0))
    gait = retime_mod._gait_blocks(cycles, plan.analysis, step, 1)
    assert not gait[0]  # the standing start is a cycle the rule rejects, so the test can fail
    lo, hi = sections[0]
    assert JOG - 5 <= lo and hi <= STAND_AGAIN + 40
    starts = cycle_starts(clock)
    inside = (starts[:-1] >= lo - 1) & (starts[1:] <= hi + 1)
    assert inside.sum() >= 2 and gait[inside].all()


@pytest.mark.corpus
def test_flat09_harmonic_loop_keeps_the_feet_it_plays(corpus_dir) -> None:
    m = read_corpus_motion(FLAT09)
    result = retime(m, factor=2.0, method="harmonic", loop=True)
    first, last = result.report.loop_source_frames
    crop = dataclasses.replace(m, data=m.data[:, first : last + 1].copy())
    out = pose_clip(m, result.data)
    fig = pose_figures(pose_clip(crop), out, out.n_frames / crop.n_frames, loop=True, with_novelty=False)
    assert fig["foot_slide_ratio"] <= 1.3, fig["foot_slide_ratio"]  # 0.42
    assert fig["seam_ratio"] <= 1.1, fig["seam_ratio"]  # 1.02
    assert 0.8 <= fig["loop_pace"] <= 1.25, fig["loop_pace"]  # 1.04


@pytest.mark.corpus
def test_a_kept_plan_reads_the_loop_once_and_answers_the_same(corpus_dir) -> None:
    m = read_corpus_motion(FLAT09)
    plan = prepare_retime(m, method="harmonic")
    n_out = 444  # 3.7 s: under FACTOR_RANGE[0] of the clip, so the check reads the layout
    check_loop_length(m, n_out=n_out, method="harmonic", plan=plan)
    an = plan.analysis
    kept = an.__dict__.get("_harmonic_loop_reads")
    assert kept and len(kept) == 1
    (_, cols, frames), = kept.values()
    assert 0 < cols.size < 200  # the glitches' frames, not a copy of the clip
    warm = retime(m, frames=n_out, method="harmonic", loop=True, plan=plan)
    assert len(an.__dict__["_harmonic_loop_reads"]) == 1  # the run read the kept one
    cold = retime(m, frames=n_out, method="harmonic", loop=True)
    assert np.array_equal(warm.data, cold.data)
    assert warm.report.loop_source_frames == cold.report.loop_source_frames
