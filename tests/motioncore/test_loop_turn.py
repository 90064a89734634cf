"""A paced loop turns, per cycle, as the clip's strides do on average (issue 12:
"Loop mode keeps the root's per-cycle travel ... That is what a game applies").

A loop of a walker whose pace changes repeats a stretch of 2–4 of its cycles;
a game applies that stretch's root turn once per loop cycle. Matched only on
the 1-s turning rate, PFNN Flat04 ×0.5 looped turned 0.3° a cycle where the
clip turns 29° a stride, and NewCaptures10's 3.7-s loop 70.6° where it turns
23°. The loop's turning row is now shifted by a constant to the clip's mean
(first frame to last), the stretch chosen by its rates after that shift, and
``report.cadence`` tells the loop's steps against the clip's median stride."""

from __future__ import annotations

import importlib
import pickle

import numpy as np
import pytest

from motioncore import retime
from motioncore.errors import ParameterError
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion
from tests.motioncore.test_loop_gait_paced import frames_played

rt = importlib.import_module("motioncore.retime")  # the module, not the function


def _strides(motion) -> tuple[np.ndarray, float, float]:
    """The clip's turn per stride (deg, between its stride marks), its median
    stride (frames) and its mean root turning rate (deg/s), read from the
    motion between its end segments, as a loop reads it."""
    plan = rt.prepare_retime(motion)
    inner = plan.inner if plan.ends is not None else plan
    an = inner.analysis
    turn = an.sig.x[an.sig.pose.root.rot_row("Y")]
    marks = np.round(an.stride_marks).astype(int)
    per = np.array([turn[a:b].sum() / motion.fps for a, b in zip(marks[:-1], marks[1:])])
    return per, float(np.median(np.diff(an.stride_marks))), float(turn.mean())


# (clip, request, the loop's turn per cycle before: deg)
CASES = [
    ("pfnn_LocomotionFlat04_000_jog", dict(factor=0.5), 0.3),
    ("pfnn_LocomotionFlat04_000_jog", dict(duration_s=5.0), None),
    ("pfnn_NewCaptures10_000_walk", dict(duration_s=3.7), 70.6),
    ("pfnn_LocomotionFlat09_000_jog_run_walk", dict(factor=2.0), 0.6),
]


@pytest.mark.parametrize("name,how,before", CASES)
def test_a_paced_loop_turns_per_cycle_as_the_clips_strides(corpus_dir, name, how, before) -> None:
    motion = read_corpus_motion(name)
    per_stride, _, mean_rate = _strides(motion)
    result = retime(motion, loop=True, **how)
    report = result.report
    per_cycle = report.root_motion["per_cycle"]["turn_deg"]
    # Exactly the clip's mean rate over a cycle of the looped stretch (the loop
    # plays its cycles at its pace, and its rates with them).
    assert per_cycle == pytest.approx(mean_rate * report.period_frames / motion.fps, rel=1e-9)
    # ... which is the clip's mean turn per stride, well within its spread
    # (Flat04 28.8 against 33.7 ± 74.6; NewCaptures10 22.3 against 25.6 ± 53.4).
    assert abs(per_cycle - per_stride.mean()) <= 0.25 * per_stride.std()
    if before is not None:
        assert abs(before - per_stride.mean()) > 0.25 * per_stride.std()  # the test can fail
    assert any("the loop's root turning shifted by a constant to the clip's mean" in n
               for n in report.notes)


def test_flat09_loops_turn_and_keep_their_bars(corpus_dir) -> None:
    """PFNN Flat09 (stand, jog, run, walk) has no regular stretch that moves
    like its mean: its loops read yardstick turn 0.31 (no net turn). They now
    turn as the clip does on average; the speed stays the stretch's own (0.80:
    a constant added to it slid the circle walk's feet, and the feet stage
    takes it back on a loop that turns).

    The loop plays the jog (cycles 2–3, frames 157–341), no longer the
    standing start before it (test_loop_gait_paced.py): its speed went 0.798 →
    0.958 of the whole clip, and its feet slide is read against the frames it
    plays (0.89), since the whole clip's planted feet are mostly its stands'
    (3.23 against those; the standing start's loop read 1.10)."""
    motion = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    plan = rt.prepare_retime(motion)
    result = retime(motion, loop=True, factor=2.0, plan=plan)
    out = pose_clip(motion, result.data)
    factor = result.data.shape[1] / motion.n_frames
    fig = pose_figures(pose_clip(motion), out, factor, loop=True)
    assert fig["turn_rate_ratio"] >= 0.6  # 0.313 before; 0.718
    assert 0.9 <= fig["root_speed_ratio"] <= 1.1  # 0.778 before; 0.798 (the stand); 0.958
    assert fig["seam_ratio"] <= 1.1
    assert np.percentile(np.asarray(fig["novelty_rel"]), 99) <= 1.5
    played = pose_figures(pose_clip(motion, frames_played(motion, plan, result.data.shape[1])), out,
                          factor, loop=True, with_novelty=False)
    assert played["foot_slide_ratio"] <= 2.0


def test_a_paced_loops_cadence_is_told_against_the_clips_median_stride(corpus_dir) -> None:
    """NewCaptures10 looped to 3.7 s repeats cycles of 112.5 frames where the
    clip's median stride is 128.6: its steps are 16% quicker, which the report
    said was "kept" (it compared the loop with the stretch's own cycles)."""
    motion = read_corpus_motion("pfnn_NewCaptures10_000_walk")
    _, stride, _ = _strides(motion)
    report = retime(motion, loop=True, duration_s=3.7).report
    change = stride / report.loop_period_frames - 1.0
    assert change > 0.1
    assert (f"steps are {change:.0%} quicker than the clip's median stride ({stride:.1f} frames"
            in report.cadence), report.cadence
    assert f"captured ({report.period_frames:.1f} frames on average)" in report.cadence


def test_cadence_words_of_a_paced_loop() -> None:
    words = rt._cadence_words("overlap-add", 2.0, period=97.4, loop_cycles=38, loop_period=97.4,
                              stride=88.2)
    assert "steps are 9% slower than the clip's median stride (88.2 frames" in words
    assert "the looped cycles play as captured (97.4 frames" in words
    # the clip's cadence, but the stretch's slower cycles played 14% quicker
    # (PFNN Flat09 looped to 3.7 s: "kept" when told against the stride alone)
    quick = rt._cadence_words("overlap-add", 2.0, period=100.9, loop_cycles=5, loop_period=88.8,
                              stride=88.2)
    assert "each step lasts as long as the clip's median stride (88.2 frames" in quick
    assert "the looped cycles play 14% quicker than captured (100.9 frames" in quick
    kept = rt._cadence_words("overlap-add", 2.0, period=88.9, loop_cycles=38, loop_period=88.5,
                             stride=88.2)
    assert kept.startswith("kept:")
    # not a paced loop: against the period, as before
    plain = rt._cadence_words("overlap-add", 2.0, period=100.0, loop_cycles=3, loop_period=90.0)
    assert "against the input's 100.0, so steps are 11% quicker" in plain


def _decision(turn_row: int, stride: float | None) -> object:
    return rt._Decision("overlap-add", "lct", "test", None, 90.0, 0.5, False, 10.0,
                        rate_rows=np.array([0, 1, 2]), turn_row=turn_row, stride=stride)


def test_the_loop_turning_shift_is_a_constant_on_the_turning_row_only() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(5, 400))
    x[2] += 30.0  # the clip turns 30°/s on average
    y = rng.normal(size=(5, 240))
    y[2] += 4.0
    before = y.copy()
    notes = rt._keep_loop_turning(x, y, _decision(2, 90.0))
    assert y[2].mean() == pytest.approx(x[2].mean(), abs=1e-12)
    np.testing.assert_allclose(np.diff(y[2]), np.diff(before[2]), atol=1e-12)  # the sway kept
    np.testing.assert_array_equal(np.delete(y, 2, axis=0), np.delete(before, 2, axis=0))
    assert len(notes) == 1 and f"→ {x[2].mean():.2f}°/s" in notes[0]
    # not a paced loop, or no turning row: untouched
    for d in (_decision(2, None), _decision(-1, 90.0)):
        z = before.copy()
        assert rt._keep_loop_turning(x, z, d) == []
        np.testing.assert_array_equal(z, before)


def test_each_candidate_loop_is_built_once(corpus_dir, monkeypatch) -> None:
    """The chosen stretch's loop plan was built once to score it, then again."""
    built: list[tuple[int, int]] = []
    real = rt._stretch_loop

    def counting(an, marks, stretch, n_out, nearest):
        built.append((stretch.first, stretch.count))
        return real(an, marks, stretch, n_out, nearest)

    monkeypatch.setattr(rt, "_stretch_loop", counting)
    report = retime(read_corpus_motion("pfnn_LocomotionFlat04_000_jog"), loop=True,
                    duration_s=5.0).report
    assert built and len(built) == len(set(built)), built
    assert "the loop repeats source cycles" in " ".join(report.notes)


def test_the_short_loop_refusal_is_built_from_its_parts() -> None:
    exc = rt._ShortLoop(40, 30.0, 600, "here the reparam path changes the cadence (no cycle)")
    assert isinstance(exc, ParameterError) and exc.parameter == "loop"
    assert "shorter than 0.25× the 600 frames of motion it loops, which a loop may be" in str(exc)
    again = pickle.loads(pickle.dumps(exc))  # a worker process's refusal
    assert type(again) is rt._ShortLoop and str(again) == str(exc) and again.parameter == "loop"
