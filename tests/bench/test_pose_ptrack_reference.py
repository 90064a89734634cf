"""The pose bench's period-track reference (bench/pose_ptrack_reference.py): a
retime by the input's own whole cycles, which keeps every step's duration, and
what the period track reads of it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from motioncore import Joint, Motion, Skeleton
from motioncore.pose_quality import pose_clip, pose_figures

# Loaded from its file: bench/ on sys.path would shadow the service package
# with bench/service.py for every test that runs after this one.
_SPEC = importlib.util.spec_from_file_location(
    "pose_ptrack_reference", Path(__file__).resolve().parents[2] / "bench" / "pose_ptrack_reference.py")
_reference = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_reference)
left_foot_cycles, whole_cycle_frames = _reference.left_foot_cycles, _reference.whole_cycle_frames
period_track_coverage, period_track_references = _reference.period_track_coverage, _reference.period_track_references

FPS = 60.0
LEG = 90.0


def _walker(periods: np.ndarray) -> Motion:
    """A walker along +Z whose stride at frame t lasts ``periods[t]`` frames: the
    legs swing about X in anti-phase, the swing foot lifts, the stance foot
    stays on the ground and the root advances by what it sweeps back."""
    phi = 2 * np.pi * np.cumsum(1.0 / periods)
    theta = np.radians(25.0) * np.sin(phi)
    planted_left = np.cos(phi) > 0
    sweep = np.where(planted_left, LEG * np.tan(theta), -LEG * np.tan(theta))
    step = np.zeros(len(periods))
    step[1:] = np.where(planted_left[1:] == planted_left[:-1], np.abs(np.diff(sweep)), 0.0)
    rot = ("Zrotation", "Xrotation", "Yrotation")
    skeleton = Skeleton((
        Joint("Hips", None, (0.0, 0.0, 0.0), ("Xposition", "Yposition", "Zposition") + rot),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), rot),
        Joint("LeftFoot", 1, (0.0, -LEG, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
        Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), rot),
        Joint("RightFoot", 3, (0.0, -LEG, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
    ))
    data = np.zeros((20, len(periods)))
    data[1], data[2] = LEG, np.cumsum(step)
    data[7], data[14] = np.degrees(theta), np.degrees(-theta)
    data[9] = -LEG / np.cos(theta) + 8.0 * np.maximum(0.0, -np.cos(phi))
    data[16] = -LEG / np.cos(theta) + 8.0 * np.maximum(0.0, np.cos(phi))
    return Motion(data, skeleton.channel_names(), 1.0 / FPS, skeleton)


def test_whole_cycles_are_played_whole_repeated_or_skipped() -> None:
    borders = np.array([0, 10, 30, 45, 70, 100])
    np.testing.assert_array_equal(whole_cycle_frames(borders, 1.0), np.arange(100))
    twice = whole_cycle_frames(borders, 2.0)
    expected = np.concatenate([np.tile(np.arange(a, b), 2) for a, b in zip(borders[:-1], borders[1:])])
    np.testing.assert_array_equal(twice, expected)
    half = whole_cycle_frames(borders, 0.5)
    starts = set(np.flatnonzero(np.diff(half, prepend=-10) != 1))
    assert all(half[i] in borders for i in starts)  # every run starts on a border ...
    assert abs(len(half) - 50) <= 15  # ... and the output is about half as long
    with pytest.raises(ValueError, match="factor"):
        whole_cycle_frames(borders, 0.0)


def test_the_left_foot_cycles_are_the_strides() -> None:
    motion = _walker(np.full(600, 50.0))
    borders = left_foot_cycles(pose_clip(motion).kin)
    assert borders is not None and borders[0] == 0 and borders[-1] == 600
    np.testing.assert_allclose(np.diff(borders)[1:-1], 50, atol=1)


def test_a_steady_walk_retimed_by_whole_cycles_scores_zero_and_uneven_strides_do_not() -> None:
    """The reference has no cadence fault by construction. On a steady walk the
    period track reads it as about 0 (each window's line removal moves YIN's
    lag by a little); with strides that differ from one another by up to ±12%,
    as a capture's do, it reads about 0.01: the output's window holds fewer
    different strides (×2) or strides from further apart (×0.5) than the
    input's window at t / s. That is the measurement's reading, not a fault."""
    steady = _walker(np.full(900, 50.0))
    refs = period_track_references(steady, pose_clip(steady), (0.5, 2.0))
    assert max(refs.values()) < 0.003
    strides = np.random.default_rng(0).uniform(44, 56, size=30).round()
    uneven = _walker(np.concatenate([np.full(int(n), n) for n in strides])[:900])
    refs = period_track_references(uneven, pose_clip(uneven), (0.5, 2.0))
    assert refs["×2"] > 0.008 and refs["×0.5"] > 0.008
    assert refs["shift"] < refs["×2"]


def test_a_doubled_period_is_not_scored_and_coverage_says_so() -> None:
    """Resampled ×2, a 50-frame stride lasts 100 frames, past the 75 lags of a
    2.5-s window: the period track has nothing to score (the bench lists the cell
    as not scored where the reference is), however wrong the cadence."""
    motion = _walker(np.full(900, 50.0))
    x = pose_clip(motion)
    t = np.linspace(0, motion.n_frames - 1, 2 * motion.n_frames)
    y = pose_clip(motion, np.stack([np.interp(t, np.arange(motion.n_frames), r) for r in motion.data]))
    assert np.isnan(pose_figures(x, y, 2.0, with_novelty=False)["ptrack_skel"])
    scored, total = period_track_coverage(x, y, 2.0)
    assert scored == 0 and total > 0
    assert period_track_coverage(x, x, 1.0)[0] > 0
