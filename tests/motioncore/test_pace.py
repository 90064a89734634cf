"""Stride marks (motioncore.pace) and the retime of a clip whose pace changes."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import retime
from motioncore.pace import seam_cost, stride_marks, warp_from_marks
from motioncore.pose_quality import pose_clip, pose_figures

FPS = 60.0


def _walker(n: int = 1500, f0: float = 0.8, f1: float = 1.6, seed: int = 3
            ) -> tuple[np.ndarray, np.ndarray]:
    """Five 'joints' of a gait whose stride rate sweeps f0 → f1 strides/s: two
    legs in anti-phase, a step-rate bob and a third harmonic; and its phase."""
    t = np.arange(n) / FPS
    freq = f0 + (f1 - f0) * t / t[-1]
    phase = 2 * np.pi * np.cumsum(freq) / FPS
    x = np.stack([30 * np.sin(phase), -30 * np.sin(phase + 0.3), 20 * np.sin(2 * phase + 0.7),
                  25 * np.cos(phase), 10 * np.sin(3 * phase)])
    x += np.random.default_rng(seed).normal(0.0, 0.2, x.shape)
    return x, phase


def _novelty(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each output frame's distance to the nearest input frame, in median input steps."""
    d = np.sqrt(((y.T[:, None, :] - x.T[None, :, :]) ** 2).sum(-1)).min(axis=1)
    return d / np.median(np.sqrt((np.diff(x, axis=1) ** 2).sum(axis=0)))


def test_marks_fall_at_the_same_phase_as_the_pace_changes() -> None:
    x, phase = _walker()
    marks = stride_marks(x, FPS)
    assert marks is not None and marks.size >= 20
    at = np.interp(marks, np.arange(x.shape[1]), phase)
    cycles = (at - at[0]) / (2 * np.pi)
    # One stride apart each (not a step, not two strides), at the same phase.
    assert np.allclose(np.diff(cycles), 1.0, atol=0.03)
    lags = np.diff(marks)
    assert lags[-1] < 0.6 * lags[0]  # the pace did change: 0.8 → 1.6 strides/s


def test_a_step_rate_bob_does_not_halve_the_stride() -> None:
    """The bob matches half a stride on; the legs, swapped there, do not."""
    x, phase = _walker(n=900, f0=1.0, f1=1.0)
    x[2] *= 4.0
    marks = stride_marks(x, FPS)
    assert marks is not None
    assert np.allclose(np.diff(marks), FPS / 1.0, rtol=0.03)


def test_warp_from_marks_gives_every_cycle_n_samples() -> None:
    marks = np.array([10.0, 60.0, 130.0, 170.5])
    u = warp_from_marks(marks, 200, 64)
    assert u[0] == 0.0 and np.all(np.diff(u) > 0)
    at = np.interp(marks, np.arange(200), u)
    assert np.allclose(np.diff(at), 64.0)


def test_seam_cost_is_small_one_cycle_on_and_large_half_a_cycle_on() -> None:
    x, _ = _walker(n=900, f0=1.0, f1=1.0)
    whole = seam_cost(x, 100, 160, FPS)
    half = seam_cost(x, 100, 130, FPS)
    assert whole is not None and half is not None and whole < 0.01 * half
    assert seam_cost(x, 100, 899, FPS) is None  # the window does not fit


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_lct_retime_of_a_changing_pace_blends_only_same_phase_frames(factor: float) -> None:
    """Every output block border mixes two cycles at one phase: the output stays
    on the input's curve (a period track integrated into a warp drifted in
    phase and left it by 3.3 median steps at p99)."""
    x, _ = _walker()
    result = retime(x, fps=FPS, factor=factor, method="lct")
    assert any("matched pose to pose" in note for note in result.report.notes)
    assert np.percentile(_novelty(x, result.data), 99) < 0.5


def test_corpus_loop_of_a_stand_jog_run_walk_closes(corpus_dir) -> None:
    """The PFNN stand → jog → run → walk capture looped at ×2: no step of the
    loop sharper than the input's sharpest, the seam included (it was 8.1); a
    stretch of at least two cycles, feet planted, at the clip's pace (a
    one-cycle stretch tiled the whole-clip period: slide 3.4, loop pace 2.0).

    The feet are read against the frames the loop plays (its jog, 0.89): it
    no longer repeats the standing start, and the whole clip's planted feet
    are mostly its stands' (3.23 against those; 0.97 for stand + jog)."""
    import re

    from motioncore import prepare_retime
    from tests.conftest import read_corpus_motion
    from tests.motioncore.test_loop_gait_paced import frames_played

    motion = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    plan = prepare_retime(motion)
    result = retime(motion, factor=2.0, loop=True, plan=plan)
    found = re.search(r"the loop repeats source cycles (\d+)–(\d+)", " ".join(result.report.notes))
    assert found is not None and int(found[2]) > int(found[1])
    out = pose_clip(motion, result.data)
    fig = pose_figures(pose_clip(motion), out, 2.0, loop=True, with_novelty=False)
    played = pose_figures(pose_clip(motion, frames_played(motion, plan, result.data.shape[1])), out,
                          2.0, loop=True, with_novelty=False)
    assert played["foot_slide_ratio"] <= 2.0
    assert 0.8 <= fig["loop_pace"] <= 1.25
    assert fig["seam_ratio"] <= 1.1
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3
    assert np.percentile(fig["overshoot"], 90) <= 0.02


def test_corpus_jog_compressed_keeps_its_speed_and_turning(corpus_dir) -> None:
    """PFNN jog ×0.5 (stand, jog on a turning path, stop): every k-th stride is
    shown, at its own cadence, so the root keeps its speed and turning rate
    (it was 0.94 / 0.84 when the shown cycle followed the source time)."""
    from tests.conftest import read_corpus_motion

    # The file's last 96 frames are a pose held after the capture was reset:
    # a whole-file retime keeps them as they were and compresses the motion
    # before them (clip_ends, tests/motioncore/test_clip_ends.py); here that
    # motion is compressed x0.5 itself.
    motion = read_corpus_motion("pfnn_LocomotionFlat04_000_jog")
    motion = motion.with_data(motion.data[:, :-96])
    result = retime(motion, factor=0.5)
    assert "matched pose to pose" in " ".join(result.report.notes)
    fig = pose_figures(pose_clip(motion), pose_clip(motion, result.data), 0.5,
                       with_novelty=False)
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05


def test_a_glitch_beside_regular_strides_leaves_the_marks_a_stride_apart() -> None:
    """A one-frame jump of the whole body near a mark of a steady gait moves the
    mark a little; it stays (dropping it would make a block of two strides)."""
    x, _ = _walker(n=900, f0=1.0, f1=1.0)
    clean = stride_marks(x, FPS)
    assert clean is not None and clean.size >= 10
    glitched = x.copy()
    glitched[:, int(round(clean[6])) + 3] += 3.0 * np.std(x, axis=1)  # 15x the median step
    marks = stride_marks(glitched, FPS)
    assert marks is not None and marks.size == clean.size
    assert np.allclose(np.diff(marks), FPS, rtol=0.1)


def test_off_glitches_joins_the_intervals_a_glitch_mark_split() -> None:
    """Flat09's pattern (222, 160, 54, 197 frames, a glitch by the mark between
    160 and 54); not a glitch mark between regular strides, nor the ends."""
    from motioncore.pace import _off_glitches

    marks = np.cumsum([0.0, 222, 160, 54, 197])  # 0, 222, 382, 436, 633
    assert np.array_equal(_off_glitches(marks, np.array([380]), 12), np.delete(marks, 2))
    assert np.array_equal(_off_glitches(marks, np.array([100, 500]), 12), marks)  # no mark near
    assert np.array_equal(_off_glitches(marks, np.array([2, 630]), 12), marks)  # the ends stay
    steady = np.cumsum([0.0, 129, 134, 135, 58, 112])
    assert np.array_equal(_off_glitches(steady, np.array([steady[2] - 5]), 12), steady)
    three = marks[:3]
    assert np.array_equal(_off_glitches(three, np.array([222]), 12), three)  # 3 marks stay


def test_refined_picks_lower_the_rate_error_one_block_at_a_time() -> None:
    """Strides alternate slow and fast (2 and 6 units/s): the time share's every
    other block shows only the slow ones; a few changes bring the mean speed
    back, the picks staying increasing, distinct and in range."""
    from motioncore.retime import _refined_picks

    speeds = np.array([2.0, 6.0] * 8)
    want = float(speeds[1:].mean())

    def error_of(picks: np.ndarray) -> float:
        return abs(float(np.log(speeds[picks].mean() / want)))

    start = np.arange(2, 16, 2)  # the slow blocks only: mean 2 against 4.1
    refined = _refined_picks(start, error_of, 1, 15)
    assert error_of(refined) < 0.1 * error_of(start)
    assert np.all(np.diff(refined) > 0) and refined.min() >= 1 and refined.max() <= 15
    assert np.array_equal(_refined_picks(refined, error_of, 1, 15), refined)  # nothing left to gain


def test_corpus_jog_run_walk_compressed_keeps_its_speed_and_turning(corpus_dir) -> None:
    """PFNN Flat09 ×0.5 (jog, run, walk; strides of 56–219 frames whose root
    speeds differ 2–4× stride to stride): the refined picks keep speed and
    turning (the five time maps alone: 0.94 / 1.26)."""
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    result = retime(motion, factor=0.5)
    fig = pose_figures(pose_clip(motion), pose_clip(motion, result.data), 0.5,
                       with_novelty=False)
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05
