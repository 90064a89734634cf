"""The harmonic clock on a clip whose pace changes (issue 12, PFNN Flat09: jog →
run → walk): its cycles must be the strides, wherever the pace goes.

A synthetic gait: strides of 75 frames, then a change to 200 (a run into a
walk, 120 fps), each channel a fundamental with a strong second partial and a
slow sway. A band around one whole-clip period cannot hold both paces (docs/
notes/harmonics.md, "Fifth pass"): the clock counted a third of the run's
strides there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore.harmonics import harmonic_clock, pace_track

FPS = 120.0
N = 1800


def _gait(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(x [shape=(8, N)], the true phase [shape=(N,)])."""
    t = np.arange(N, dtype=np.float64)
    ramp = np.clip((t - 800) / 300, 0.0, 1.0)
    period = np.exp(np.log(75.0) + ramp * (np.log(200.0) - np.log(75.0)))
    phase = 2 * math.pi * np.concatenate([[0.0], np.cumsum(0.5 * (1 / period[1:] + 1 / period[:-1]))])
    rng = np.random.default_rng(seed)
    rows = []
    for c in range(8):
        a, b = 1.0 + 0.3 * c, 0.8 + 0.1 * c  # a strong second partial
        sway = 0.6 * np.sin(2 * math.pi * t / 260 + c)  # a slow posture sway
        rows.append(a * np.cos(phase + 0.7 * c) + b * np.cos(2 * phase + 1.3 * c) + sway
                    + 0.05 * rng.standard_normal(N))
    return np.stack(rows), phase


def _cycles(phase: np.ndarray, lo: int, hi: int) -> float:
    return float(phase[hi] - phase[lo]) / (2 * math.pi)


def test_the_clock_counts_the_strides_of_a_run_into_a_walk():
    x, truth = _gait()
    clock = harmonic_clock(x, fps=FPS, carry_drift=False)
    # the run (strides of 75), the walk (200) and the whole clip, each within 10 %
    for lo, hi in ((60, 760), (1150, N - 60), (0, N - 1)):
        want, got = _cycles(truth, lo, hi), _cycles(clock.phase, lo, hi)
        assert got == pytest.approx(want, rel=0.10), (lo, hi, got, want)


def test_a_steady_pace_keeps_the_one_band():
    # a steady gait has no pace track: its clock is read as before
    t = np.arange(N, dtype=np.float64)
    x = np.stack([np.cos(2 * math.pi * t / 90 + c) + 0.7 * np.cos(4 * math.pi * t / 90 + 2 * c) for c in range(4)])
    assert pace_track(x, FPS) is None
    assert pace_track(_gait()[0], FPS) is not None


def test_a_paced_decomposition_says_its_ridge_is_the_gabor_one():
    # with a period track the ridge is always read off the Gabor picture: the
    # result must say so, not the "stft" asked for (say what ran)
    from motioncore.harmonics import decompose_harmonics

    x = _gait()[0]
    track = pace_track(x, FPS)
    paced = decompose_harmonics(x, fps=FPS, groups="all", unwrap=False, method="stft", period_track=track)
    assert paced.method == "gabor" and paced.to_dict()["method"] == "gabor"
    assert decompose_harmonics(x, fps=FPS, groups="all", unwrap=False, method="stft").method == "stft"
