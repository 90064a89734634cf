"""The adaptive period track of detect_cycles (motioncore.period_track)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import detect_cycles, read_bvh
from motioncore.kinematics import forward_kinematics, stride_labels
from motioncore.period_track import _ridge, _without_multiples


def _chirp(n: int, p0: float, p1: float, fps: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A sine whose period sweeps linearly from p0 to p1 frames, with its local period."""
    period = np.linspace(p0, p1, n)
    phase = 2 * np.pi * np.cumsum(1.0 / period)
    rng = np.random.default_rng(seed)
    x = np.sin(phase) + 0.3 * np.sin(2 * phase + 0.7) + 0.02 * rng.standard_normal(n)
    return x, period


@pytest.mark.parametrize("p0,p1", [(60.0, 120.0), (150.0, 70.0)])
def test_track_follows_a_chirp(p0: float, p1: float) -> None:
    fps = 120.0
    x, period = _chirp(3000, p0, p1, fps)
    track = detect_cycles(x, fps=fps, per_channel=False).track
    frames = np.array([p.frame for p in track])
    periods = np.array([p.period_frames for p in track])
    inner = (frames > 300) & (frames < 2700)
    err = np.abs(periods[inner] / period[frames[inner]] - 1.0)
    assert np.isfinite(err).all()
    assert np.median(err) < 0.03 and err.max() < 0.08


def test_track_of_a_stride_with_a_strong_step_keeps_the_stride() -> None:
    """Two 'legs' in anti-phase (each a stride) and a 'hip bob' at the step: the
    track must give the stride, not the step and not two strides."""
    fps, stride = 120.0, 100.0
    t = np.arange(2400)
    rng = np.random.default_rng(5)
    left = np.sin(2 * np.pi * t / stride)
    right = -left
    bob = 1.5 * np.sin(4 * np.pi * t / stride)
    x = np.stack([left, right, bob]) + 0.05 * rng.standard_normal((3, t.size))
    track = detect_cycles(x, fps=fps, per_channel=False).track
    periods = np.array([p.period_frames for p in track])
    np.testing.assert_allclose(periods, stride, rtol=0.02)


def test_multiples_of_an_about_as_good_period_are_dropped() -> None:
    cands = [(50.0, 0.3), (100.0, 0.8), (200.0, 0.85), (300.0, 0.9)]
    kept = _without_multiples(cands)
    assert (100.0, 0.8) in kept and (50.0, 0.3) in kept
    assert (200.0, 0.85) not in kept and (300.0, 0.9) not in kept


def test_ridge_pays_for_octave_jumps() -> None:
    # One window prefers the double by a little: the ridge stays on the period.
    steady = [(100.0, 0.8), (200.0, 0.7)]
    wobble = [(100.0, 0.6), (200.0, 0.75)]
    chosen = _ridge([steady, steady, wobble, steady, []])
    assert chosen == [0, 0, 0, 0, -1]


def test_fixed_window_track_is_unchanged_when_asked_for() -> None:
    x, _ = _chirp(1200, 60.0, 60.0, 60.0)
    track = detect_cycles(x, fps=60.0, track_window_frames=240).track
    assert [p.frame for p in track][:3] == [119, 179, 239]


@pytest.mark.corpus
@pytest.mark.parametrize("name,median_bar,p90_bar", [
    ("pfnn_LocomotionFlat04_000_jog", 0.08, 0.25),
    ("pfnn_NewCaptures10_000_walk", 0.06, 0.2),
    ("mixamo_walk_in_circle_60fps", 0.03, 0.06),
])
def test_corpus_track_against_foot_contact_strides(corpus_dir, name, median_bar, p90_bar) -> None:
    motion = read_bvh(corpus_dir / f"{name}.bvh")
    labels = stride_labels(forward_kinematics(motion))
    track = detect_cycles(motion, per_channel=False).track
    frames = np.array([p.frame for p in track], dtype=float)
    periods = np.array([p.period_frames for p in track])
    ok = np.isfinite(periods)
    err = np.abs(np.interp(labels[:, 0], frames[ok], periods[ok]) / labels[:, 1] - 1.0)
    assert len(labels) >= 10
    assert np.median(err) <= median_bar and np.percentile(err, 90) <= p90_bar
    assert math.isfinite(np.median(periods[ok]))
