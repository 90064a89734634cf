"""Every loop of the clip's cycles turns, per cycle, as the clip does on
average (issue 12: "Loop mode keeps the root's per-cycle travel ... That is
what a game applies"; user walkthrough defect D5).

``auto``'s paced loops had their root turning shifted by a constant to the
clip's mean (``retime._keep_loop_turning``); ``harmonic``'s loops kept
whatever the stretch they play turned (the same 3.7-s loop, per cycle: Xia
old run +0.29° against auto's −5.44°, PFNN Flat09 71.1° against 19.7°), and
so did an LCT circle of a clip whose pace is steady (CMU 12_01 3.7 s: 0.97°/s
where the clip turns 1.97). Now every loop of a clip that turns (5°/s or
more, first frame to last) takes the one rule, on the decision that was
played, where the frames it plays turn within 10°/s of the clip's mean; a
larger shift slid the feet (a harmonic loop's legs stride for its own
frames' turning), and such a loop keeps its turning and says so."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import Motion, retime
from tests.conftest import read_corpus_motion
from tests.motioncore.synthetic import walker

rt = importlib.import_module("motioncore.retime")  # the module, not the function

FPS = 120.0
STRIDE = 100  # frames


def _turning_walker() -> Motion:
    """The synthetic walker (12 s, 100-frame strides) turning ever faster:
    18°/s at its start to 32°/s at its end (25°/s on average), so a loop that
    plays a stretch of it turns as that stretch does unless it is told."""
    m = walker(1440, float(STRIDE), fps=FPS, seed=1)
    t = np.arange(m.n_frames) / FPS
    data = m.data.copy()
    data[5] += np.cumsum(18.0 + 14.0 * t / t[-1]) / FPS  # the Hips' Yrotation: its heading
    return Motion(data=data, channels=m.channels, frame_time=m.frame_time, skeleton=m.skeleton)


def _clip_turning(motion: Motion) -> np.ndarray:
    """The clip's root turning rate (deg/s per frame) as the retime reads it:
    between its end segments, where it has them."""
    plan = rt.prepare_retime(motion)
    inner = plan.inner if plan.ends is not None else plan
    sig = inner.analysis.sig
    return sig.x[sig.pose.root.rot_row("Y")]


@pytest.mark.parametrize("duration_s", [2.0, 5.0])
def test_a_harmonic_loop_of_a_turning_walk_turns_per_cycle_as_the_clip(duration_s) -> None:
    motion = _turning_walker()
    turn = _clip_turning(motion)
    report = retime(motion, duration_s=duration_s, loop=True, method="harmonic").report
    assert report.path == "harmonic"
    first, last = report.loop_source_frames
    stretch = float(turn[first:last + 1].mean())
    # The loop plays a stretch near the start, which turns far less than the clip:
    # kept as it was, its cycle would turn 16.1° where the clip turns 21.1° a stride.
    assert 5.0 < abs(stretch - turn.mean()) < rt._LOOP_TURN_SHIFT_MAX_DEG_S
    per_cycle = report.root_motion["per_cycle"]["turn_deg"]
    assert per_cycle == pytest.approx(turn.mean() * STRIDE / FPS, rel=0.01)
    note = next(n for n in report.notes if "the loop's root turning shifted by a constant" in n)
    assert (f"over all {motion.n_frames} frames of motion it loops (the loop plays their frames "
            f"{first}…{last})") in note
    assert f"→ {turn.mean():.2f}°/s" in note


def test_a_harmonic_loop_keeps_the_stretchs_speed_and_poses(monkeypatch) -> None:
    """Only the turning row moves, by a constant: the forward speed per cycle
    and every pose (read in the heading frame) are the stretch's."""
    motion = _turning_walker()
    kept = []
    real = rt._keep_loop_turning

    def spy(x, y, d):
        before = y.copy()
        notes = real(x, y, d)
        kept.append((before, y.copy(), d.turn_row))
        return notes

    monkeypatch.setattr(rt, "_keep_loop_turning", spy)
    retime(motion, duration_s=3.0, loop=True, method="harmonic")
    (before, after, row), = kept
    shift = after[row] - before[row]
    assert np.ptp(shift) < 1e-9 and abs(shift.mean()) > 5.0
    np.testing.assert_array_equal(np.delete(after, row, axis=0), np.delete(before, row, axis=0))


def test_a_loop_of_a_walk_that_does_not_turn_is_left_as_it_plays() -> None:
    """A straight walker swaying ±5° about its heading, 12.3 strides: its mean
    turning first frame to last is the sway's phase at its last frame, not a
    turn, and its loop of whole cycles is not shifted (under
    ``_LOOP_TURNS_DEG_S``)."""
    motion = walker(1230, float(STRIDE), fps=FPS, seed=2)
    turn = _clip_turning(motion)
    assert 0.2 < abs(turn.mean()) < rt._LOOP_TURNS_DEG_S
    report = retime(motion, duration_s=3.0, loop=True, method="harmonic").report
    assert not any("root turning shifted" in n for n in report.notes)
    # (shifted, each cycle would turn 0.38°; it turns 0.09)
    assert abs(report.root_motion["per_cycle"]["turn_deg"]) < 0.5 * abs(turn.mean()) * STRIDE / FPS


# (clip, request, the loop's turning before the rule, deg/s before its pace)
CORPUS = [("pfnn_NewCaptures10_000_walk", dict(factor=2.0), 31.6),
          ("xia_old_13_000_run", dict(duration_s=3.7), 0.29)]


def _looped(motion: Motion, monkeypatch, **how) -> tuple[object, float]:
    """A harmonic loop's report and the pace its rates took (``_rate_scale``)."""
    scales = []
    real = rt._rate_scale

    def spy(*args):
        scales.append(real(*args))
        return scales[-1]

    monkeypatch.setattr(rt, "_rate_scale", spy)
    report = retime(motion, loop=True, method="harmonic", **how).report
    assert report.path == "harmonic"
    return report, scales[-1]


@pytest.mark.parametrize("name,how,before", CORPUS)
def test_corpus_harmonic_loops_turn_at_the_clips_mean(corpus_dir, monkeypatch, name, how, before) -> None:
    """The loop's turning before its pace is the clip's mean, first frame to
    last, whichever stretch it plays."""
    motion = read_corpus_motion(name)
    turn = _clip_turning(motion)
    report, pace = _looped(motion, monkeypatch, **how)
    rate = report.root_motion["turn_rate_deg_per_s"] / pace
    assert rate == pytest.approx(turn.mean(), rel=1e-9)
    assert abs(before - turn.mean()) > 5.0  # the test can fail
    per_cycle = report.root_motion["per_cycle"]["turn_deg"]
    assert per_cycle == pytest.approx(rate * pace * report.loop_period_frames / motion.fps, rel=1e-9)
    assert any("the loop's root turning shifted by a constant to the clip's mean" in n
               for n in report.notes)


def test_a_harmonic_loop_far_from_the_clips_turning_keeps_its_own(corpus_dir, monkeypatch) -> None:
    """PFNN Flat09's 3.7-s harmonic loop plays a span turning 107.6°/s where
    the clip turns 24.8: shifted, its legs would stride for a turn the root no
    longer makes (foot slide 4.06 → 4.62 of the input's; ×0.5: 0.43 → 1.17).
    It keeps its span's turning, and the note says so and by how much it
    differs."""
    motion = read_corpus_motion("pfnn_LocomotionFlat09_000_jog_run_walk")
    turn = _clip_turning(motion)
    report, pace = _looped(motion, monkeypatch, duration_s=3.7)
    rate = report.root_motion["turn_rate_deg_per_s"] / pace
    first, last = report.loop_source_frames
    assert rate - turn.mean() > rt._LOOP_TURN_SHIFT_MAX_DEG_S
    assert rate == pytest.approx(turn[first:last + 1].mean(), rel=0.1)  # the span's own
    note = next(n for n in report.notes if "the loop's root turning kept as the frames it plays turn" in n)
    assert f"({turn.mean():.2f}°/s)" in note and f"({rate:.2f}°/s, before" in note
