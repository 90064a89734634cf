"""Harmonic whole cycles on a clip whose pace changes (issue 12, PFNN Flat09:
jog → run → walk, with the stride-true clock of ``pace_track``).

Two things the paced clock left: the joins of repeated cycles were faded over a
reach set by the output's *median* cycle (a run's: a sixth of a walk cycle), and
the capture's one-frame glitches, read in the middle of a fade, stepped the
glitch plus the fade's slope (Flat09 ×2 / ×3.3 open jump p90 1.80 / 2.24)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime
from motioncore.harmonic_retime import (GLITCH_FRAMES, GLITCH_STEP, HarmonicClock, _glitch_free, _track_weights,
                                        retime_on_clock, retime_on_cycles)
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion


def _run_into_walk(run: float = 60.0, walk: float = 180.0, n_run: int = 6, n_walk: int = 4):
    """A phase of ``n_run`` cycles of ``run`` frames, then ``n_walk`` of ``walk``."""
    rate = np.concatenate([np.full(int(n_run * run), 2 * math.pi / run),
                           np.full(int(n_walk * walk), 2 * math.pi / walk)])
    return np.concatenate([[0.0], np.cumsum(rate)[:-1]])


def _ramp(w: np.ndarray, lo: int, hi: int) -> int:
    """Frames of [lo, hi) over which a track's weight w is strictly between 1% and 99%."""
    part = w[lo:hi]
    return int(((part > 0.01) & (part < 0.99)).sum())


def test_a_join_fades_over_a_quarter_of_the_cycle_it_plays():
    # The whole clip played once, its tracks stepping one ahead at frame 150
    # (inside the run, cycles of 60) and at 900 (inside the walk, 180).
    phase = _run_into_walk()
    source = np.arange(phase.size, dtype=np.float64)
    lag = (source >= 150).astype(np.float64) + (source >= 900)
    psi = phase + 2 * math.pi * lag
    weight, _ = _track_weights(phase, psi, source, lag=lag, fade=0.25)
    assert np.allclose(weight.sum(axis=0), 1.0)
    # a quarter cycle each way, as two running means: the ramp spans about half the cycle
    run, walk = _ramp(weight[0], 0, 500), _ramp(weight[2], 500, 1000)  # (the last frame's rounding aside)
    assert 0.35 * 60 <= run <= 0.55 * 60, run
    assert 0.35 * 180 <= walk <= 0.55 * 180, walk
    # (one reach from the median step, the walk's here, faded the run's join over 86 frames)


def _sine_with_glitch(n: int = 600, period: float = 100.0, at: int = 290):
    t = np.arange(n, dtype=np.float64)
    clean = np.stack([np.sin(2 * math.pi * t / period), np.cos(2 * math.pi * t / period)])
    x = clean.copy()
    x[:, at] += 1.5  # one frame off and back: 1.5 against steps of 0.06
    return clean, x, HarmonicClock(phase=2 * math.pi * t / period, velocity=None, repeat_frames=None)


def test_a_glitch_off_and_back_is_drawn_straight_and_a_lasting_step_is_kept():
    clean, x, clock = _sine_with_glitch()
    fixed = _glitch_free(x, clock.phase)
    assert np.abs(fixed - clean).max() < 2e-3  # the line between its neighbours
    assert fixed is not x and np.abs(x[:, 290] - clean[:, 290]).max() == 1.5  # the input is not modified
    stepped = clean.copy()
    stepped[:, 290:] += 1.5  # a step that stays is kept, taken over 2·GLITCH_FRAMES frames
    kept = _glitch_free(stepped, clock.phase)
    near = np.abs(np.arange(600) - 289.5) < GLITCH_FRAMES
    assert np.array_equal(kept[:, ~near], stepped[:, ~near])  # the poses either side are the input's
    assert np.abs(np.diff(kept, axis=1)).max() <= 1.5 / (2 * GLITCH_FRAMES) + 0.07
    assert _glitch_free(clean, clock.phase) is clean
    # the root's rates (rows given) are left as they are
    assert np.array_equal(_glitch_free(x, clock.phase, np.array([1]))[1], x[1])
    assert GLITCH_STEP > 1


def test_a_join_over_a_glitch_steps_no_more_than_the_input():
    clean, x, clock = _sine_with_glitch()
    # cycle 2 (frames 200…300, the glitch near its end) played twice, then the rest
    source = np.concatenate([np.arange(0, 300), np.arange(200, 600)]).astype(np.float64)
    lag = np.concatenate([np.zeros(300), np.ones(400)])
    y = retime_on_cycles(x, clock, source, lag)
    largest = np.abs(np.diff(clean, axis=1)).max()
    assert np.abs(np.diff(y, axis=1)).max() <= 1.05 * largest
    # the same glitch inside a loop's span
    loop, _ = retime_on_clock(x, clock, 900, loop=True)
    assert np.abs(np.diff(loop, axis=1)).max() <= 1.3 * largest


FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"  # 1850 frames at 120 fps: jog, run, walk


@pytest.mark.corpus
def test_flat09_stretched_plays_its_strides_without_a_jump(corpus_dir) -> None:
    m = read_corpus_motion(FLAT09)
    result = retime(m, factor=2.0, method="harmonic")
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 2.0, with_novelty=False)
    assert any("16 of the clip's 16 whole cycles" in n for n in result.report.notes)  # 16 strides
    # the median reach and glitches read in a fade: 1.80 (main's 6.8-cycle clock: 1.33)
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
