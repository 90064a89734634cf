"""A harmonic loop keeps the pace, and the short-loop check sees what it plays (issue 12).

``method="harmonic"`` loops whole phrases of a clip that repeats itself only
when they keep the cadence as ``auto``'s loops do (else strides); its span is
one its whole cycles play near their own length; a loop shorter than
FACTOR_RANGE allows is judged on the cycles harmonic plays, and the report's
cadence is told against the cycle it read."""

from __future__ import annotations

import re

import pytest

from motioncore import ParameterError, prepare_retime, retime
from motioncore.retime import SHORT_LOOP_PACE, check_loop_length
from tests.conftest import read_corpus_motion

CIRCLE = "mixamo_walk_in_circle_60fps"  # 753 frames at 60 fps, strides of 75, a 376-frame phrase of 5
FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"  # 1850 frames at 120 fps, cadence changing


def _played(notes) -> tuple[int, int, int]:
    """(span length in frames, span cycles, loop cycles) from the harmonic note."""
    note = next(n for n in notes if n.startswith("harmonic: input frames"))
    a, last = (int(v) for v in note.split("input frames ")[1].split(" ")[0].split("…"))
    return last + 1 - a, int(note.split("(")[1].split(" ")[0]), int(note.split("into ")[1].split(" ")[0])


def _pace(result) -> float:
    span, span_cycles, loop_cycles = _played(result.report.notes)
    return span * loop_cycles / (span_cycles * result.report.n_frames_out)


@pytest.fixture(scope="module")
def circle():
    motion = read_corpus_motion(CIRCLE)
    return motion, prepare_retime(motion, method="harmonic")


@pytest.fixture(scope="module")
def flat09():
    motion = read_corpus_motion(FLAT09)
    return motion, prepare_retime(motion, method="harmonic")


@pytest.mark.parametrize("seconds", [3.7, 7.5])
def test_circle_walk_loop_plays_strides_at_their_pace(circle, seconds):
    # whole 5-stride phrases: 1 phrase in 222 frames (steps 69% quicker), 1 in
    # 450 (17% slower); whole strides of 75 keep the cadence
    motion, plan = circle
    r = retime(motion, duration_s=seconds, loop=True, method="harmonic", plan=plan)
    rep = r.report
    assert rep.path == "harmonic"
    assert abs(rep.loop_period_frames / rep.period_frames - 1.0) <= 0.10
    assert abs(_pace(r) - 1.0) <= 0.10
    assert rep.loop_cycles == round(rep.n_frames_out / rep.period_frames)


def test_cadence_words_read_the_cycle_played(circle):
    # the report's cadence is told against the span's cycle, not the clip's period
    motion, plan = circle
    r = retime(motion, frames=300, loop=True, method="harmonic", plan=plan)
    span, span_cycles, loop_cycles = _played(r.report.notes)
    words = r.report.cadence
    if words.startswith("fitted"):
        against = float(re.search(r"against the input's ([0-9.]+)", words).group(1))
        assert against == pytest.approx(span / span_cycles, abs=0.05)
        change = float(re.search(r"steps are (\d+)%", words).group(1)) / 100
        assert change == pytest.approx(abs(span_cycles * 300 / (span * loop_cycles) - 1.0), abs=0.006)
    else:
        assert abs(_pace(r) - 1.0) <= 0.01


def test_flat09_short_loop_plays_a_span_that_fits(flat09):
    # 3.7 s of a 15.4 s take (under 0.25x): it read one 360-frame walk cycle into
    # 444 frames (pace 0.81 by its own cycle, 0.46 by the yardstick); a jog span fits
    motion, plan = flat09
    check_loop_length(motion, n_out=444, method="harmonic", plan=plan)
    r = retime(motion, frames=444, loop=True, method="harmonic", plan=plan)
    assert abs(_pace(r) - 1.0) <= 0.10
    # its cycles are strides of the jog/run (69-113 frames), not the ~230-frame
    # ridge cycles of about 2.6 strides the clock read before h-harm5 (2 of them)
    assert r.report.loop_period_frames < 120 and r.report.loop_cycles >= 4


def test_check_refuses_what_harmonic_would_play_out_of_range(circle):
    # the circle walk in 110 frames (1.47 strides). (Flat09 in 185 was refused
    # too while its clock's cycle was ~2.6 strides; with stride cycles a walk
    # stride fits: test_check_passes_what_harmonic_plays_in_range.)
    for (motion, plan), n_out in ((circle, 110),):
        with pytest.raises(ParameterError) as caught:
            check_loop_length(motion, n_out=n_out, method="harmonic", plan=plan)
        assert caught.value.parameter == "loop"
        message = str(caught.value)
        assert "its cycle is" in message and "outside [0.8, 1.25]" in message
        pace = float(re.search(r"at ([0-9.]+)× the input's pace", message).group(1))
        assert not SHORT_LOOP_PACE[0] <= pace <= SHORT_LOOP_PACE[1]
        # retime refuses the same loop with the same words
        with pytest.raises(ParameterError) as again:
            retime(motion, frames=n_out, loop=True, method="harmonic", plan=plan)
        assert str(again.value) == message


def test_check_passes_what_harmonic_plays_in_range(flat09):
    # Flat09 in 200 frames: by the clip's period (231) one cycle at 1.16, but the
    # span harmonic chose played 1.80; now the check and the loop agree
    motion, plan = flat09
    for n_out in (185, 200):
        check_loop_length(motion, n_out=n_out, method="harmonic", plan=plan)
        r = retime(motion, frames=n_out, loop=True, method="harmonic", plan=plan)
        assert SHORT_LOOP_PACE[0] <= _pace(r) <= SHORT_LOOP_PACE[1]
