"""Harmonic retiming reads every part of the model at the same input instants
(issue 12): each output frame is a mix of input frames in phase with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime_harmonic
from motioncore.errors import ParameterError
from motioncore.harmonic_retime import phase_from_marks

FPS = 60.0


def _nearest(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """For each frame of y (C, M), the distance to the nearest frame of x (C, N)."""
    d2 = (y * y).sum(0)[:, None] + (x * x).sum(0)[None, :] - 2.0 * y.T @ x
    return np.sqrt(np.maximum(d2.min(axis=1), 0.0))


def _phrase(n_strides: int = 5, period: int = 60, copies: int = 2) -> np.ndarray:
    """An asset's phrase of strides, each bending differently, played ``copies``
    times (the Mixamo circle walk's layout), 4 channels."""
    t = np.arange(n_strides * period)
    phi = 2 * np.pi * t / period
    bend = 1.0 + 0.6 * np.sin(2 * np.pi * t / (n_strides * period))  # stride to stride
    one = np.stack([bend * np.sin(phi), np.cos(phi) + 0.3 * bend * np.cos(2 * phi),
                    0.5 * bend * np.sin(phi + 1.0), 0.2 * np.sin(3 * phi) * bend])
    return np.tile(one, copies)


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_a_repeated_phrase_is_read_a_phrase_apart(factor):
    # Tracks one stride apart mixed two strides that bend differently: a pose
    # the clip never has. One phrase apart, the frames mixed are the same pose.
    x = _phrase()
    n_out = int(round(factor * x.shape[1]))
    y = retime_harmonic(x, fps=FPS, n_frames_out=n_out)
    step = np.median(np.sqrt((np.diff(x, axis=1) ** 2).sum(0)))
    stride_apart = np.median(np.sqrt(((x[:, 60:] - x[:, :-60]) ** 2).sum(0)))
    assert stride_apart > 2.5 * step  # the strides differ: a mid-way mix is ~1.4 steps off
    # within half a frame's step of an input pose (linear reading between frames)
    assert np.percentile(_nearest(x, y), 99) < 0.6 * step


def test_each_output_frame_is_a_mix_of_input_frames_in_phase():
    # A steady gait whose strides differ a little (texture): stretched, each
    # output frame stays near an input pose, and the texture keeps its own
    # frequency (the partials and the texture read at the same instants).
    rng = np.random.default_rng(5)
    n = 1200
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.0 * t
    tex = np.convolve(rng.standard_normal(n), np.ones(9) / 9, mode="same")
    x = np.stack([np.sin(phi) + 0.1 * tex, np.cos(2 * phi) + 0.1 * np.roll(tex, 17)])
    y = retime_harmonic(x, fps=FPS, n_frames_out=2 * n)
    spread = np.median(np.sqrt(((x[:, 60:] - x[:, :-60]) ** 2).sum(0)))  # one cycle apart
    assert np.median(_nearest(x, y)) < 0.35 * spread


def test_the_cycles_follow_given_cycle_starts():
    # A capture whose pace changes: 40-frame strides, then 70-frame ones. Given
    # where the strides start, ×2 keeps each stride's own length in order.
    lengths = [40] * 8 + [70] * 6
    marks = np.concatenate([[0], np.cumsum(lengths)]).astype(float)
    n = int(marks[-1]) + 1
    phase = np.interp(np.arange(n), marks, 2 * np.pi * np.arange(marks.size))
    x = np.stack([np.sin(phase), np.cos(phase)])
    y = retime_harmonic(x, fps=FPS, n_frames_out=2 * n, cycle_starts=marks[1:-1])
    ups = np.flatnonzero((y[0, :-1] < 0) & (y[0, 1:] >= 0))
    periods = np.diff(ups)
    first, last = periods[: len(periods) // 3], periods[-len(periods) // 3:]
    assert np.all(np.abs(first - 40) <= 2) and np.all(np.abs(last - 70) <= 2)


def test_phase_from_marks_turns_once_between_marks():
    marks = np.array([10.0, 50.0, 100.0, 130.0])
    phase = phase_from_marks(marks, 160)
    assert phase[0] == 0.0 and np.all(np.diff(phase) > 0)
    at = np.interp(marks, np.arange(160), phase)
    np.testing.assert_allclose(np.diff(at), 2 * math.pi, atol=1e-9)


@pytest.mark.parametrize("bad", [[5.0], [10.0, 5.0, 20.0], [0.0, 10.0, 1e6], [0.0, np.nan, 30.0]])
def test_bad_cycle_starts_are_refused(bad):
    x = np.sin(np.arange(200) / 5.0)[None]
    with pytest.raises(ParameterError):
        retime_harmonic(x, fps=FPS, n_frames_out=400, cycle_starts=bad)


def test_a_one_cycle_clip_repeats_its_cycle_without_a_seam():
    # One cycle and a little (a game asset's run cycle): tracks one cycle apart
    # have almost no frame in common; the clip is read as a circle instead, so
    # stretched it steps no more sharply than the input does.
    n = 66
    t = np.arange(n)
    phi = 2 * np.pi * t / 60.0
    x = np.stack([np.sin(phi) + 0.3 * np.sin(2 * phi + 0.4), np.cos(phi)])
    y = retime_harmonic(x, fps=FPS, n_frames_out=200, period_frames=60.0)
    assert np.abs(np.diff(y, axis=1)).max() <= 1.1 * np.abs(np.diff(x, axis=1)).max()
    assert np.abs(np.diff(y, n=2, axis=1)).max() <= 2.0 * np.abs(np.diff(x, n=2, axis=1)).max()
