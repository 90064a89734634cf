"""A loop of a clip that repeats a phrase of strides, at lengths that hold no
whole number of phrases.

The Mixamo circle walk repeats a 376-frame phrase of five strides. Looped to
3.7 s (222 frames) as one whole phrase, its steps were 69% quicker: the
yardstick read root speed 1.62 and turning 1.98. Where whole phrases would
change the cadence by more than 10% and whole strides keep it closer, the
strides are looped, as any walker's (the stretch of consecutive strides that
closes best).
"""

from __future__ import annotations

import pytest

from motioncore import retime
from motioncore.retime import _phrase_loop_keeps_cadence
from tests.conftest import read_corpus_motion

CIRCLE = "mixamo_walk_in_circle_60fps"


@pytest.mark.parametrize("n_out, keeps", [
    (376, True),     # one phrase exactly
    (2485, True),    # 7 phrases, steps 5.9% quicker: within 10%
    (222, False),    # one phrase in 222 frames: 69% quicker; 3 strides: 1%
    (300, False),    # 25% against 4 strides at 0.0%
])
def test_phrase_loop_is_kept_while_it_keeps_the_cadence(n_out: int, keeps: bool) -> None:
    k = max(1, round(n_out / 376))
    assert _phrase_loop_keeps_cadence(n_out, 376, k, 75.01) is keeps


def test_phrase_loop_is_kept_when_strides_do_no_better() -> None:
    # 1.2 phrases: 20% off, but strides of 300 frames would be 33% off
    assert _phrase_loop_keeps_cadence(451, 376, 1, 300.0)
    assert _phrase_loop_keeps_cadence(451, 376, 1, float("nan"))


@pytest.mark.corpus
def test_a_short_loop_of_the_circle_walk_loops_its_strides() -> None:
    m = read_corpus_motion(CIRCLE)
    r = retime(m, duration_s=3.7, loop=True)
    rep = r.report
    assert rep.path != "tile"
    assert "so its strides are looped" in rep.reason
    # whole strides of about 75 frames, the cadence within 5% (a phrase: 69%)
    assert rep.loop_period_frames == pytest.approx(75.0, rel=0.05)
    assert r.data.shape[1] == 222


@pytest.mark.corpus
def test_a_long_loop_of_the_circle_walk_stays_whole_phrases() -> None:
    r = retime(read_corpus_motion(CIRCLE), factor=3.3, loop=True)
    assert r.report.path == "tile"
    assert "7 whole phrases on a circle" in r.report.reason
