"""Pose-space retiming figures (motioncore.pose_quality)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from motioncore import read_bvh
from motioncore.pose_quality import cycle_spread, pose_clip, pose_figures
from tests.conftest import CORPUS, read_corpus_motion

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "cmu_12_01_walk_40frames.bvh"


def test_the_input_against_itself_scores_the_identity() -> None:
    motion = read_bvh(FIXTURE)
    x = pose_clip(motion)
    f = pose_figures(x, pose_clip(motion, motion.data), 1.0)
    np.testing.assert_allclose(f["novelty_rel"], 0.0, atol=1e-4)
    np.testing.assert_allclose(f["jump_ratio"], 1.0)
    np.testing.assert_allclose(f["overshoot"], 0.0)
    assert abs(f["root_speed_ratio"] - 1) < 1e-12 and abs(f["pace"] - 1) < 1e-12


def test_resampling_twice_as_long_halves_speed_and_pace() -> None:
    motion = read_bvh(FIXTURE)
    n = motion.n_frames
    t = np.linspace(0, n - 1, 2 * n)
    y = np.stack([np.interp(t, np.arange(n), row) for row in motion.data])
    f = pose_figures(pose_clip(motion), pose_clip(motion, y), 2.0)
    assert 0.45 < f["root_speed_ratio"] < 0.55
    assert 0.45 < f["pace"] < 0.55
    # Linear interpolation between neighbouring frames: poses close to the input's.
    assert np.median(f["novelty_rel"]) < 0.6


def test_a_broken_pose_is_novel_and_a_loop_seam_shows() -> None:
    motion = read_bvh(FIXTURE)
    motion = motion.with_data(motion.data[:, 1:])  # frame 0 is CMU's T-pose
    y = np.array(motion.data)
    knee = motion.channels.index("LeftLeg.Xrotation")
    y[knee, 20] += 120.0  # one frame with the knee bent backwards by 120°
    f = pose_figures(pose_clip(motion), pose_clip(motion, y), 1.0, loop=True)
    assert f["novelty_rel"].max() > 5
    assert f["seam_ratio"] > 1.5  # the broken frame is the loop's sharpest step


YARDSTICK = Path(__file__).resolve().parents[2].parent / "shared" / "yardstick"


@pytest.mark.parametrize("name", ["pfnn_LocomotionFlat09_000_jog_run_walk", "xia_old_13_000_run",
                                  "bandai_dataset-1_run_normal_001"])
def test_the_cycle_spread_reads_as_the_yardsticks(name: str) -> None:
    """The clips where our YIN saw no period (spread 1) and the yardstick's
    lowest-dip rule does (16.9, 4.6, 2.1): the novelty bar divides by it."""
    if not (YARDSTICK / "posemetrics.py").is_file():
        pytest.skip(f"no yardstick at {YARDSTICK}")
    motion = read_corpus_motion(name)  # skips without the corpus
    sys.path.insert(0, str(YARDSTICK))
    try:
        import posemetrics as pm
    finally:
        sys.path.remove(str(YARDSTICK))
    skel = pm.read_skeleton(str(CORPUS / f"{name}.bvh"))
    theirs = pm.cycle_spread(pm.local_positions(skel, pm.fk(skel, skel["data"])), skel["fps"])
    assert cycle_spread(pose_clip(motion)) == pytest.approx(theirs, rel=1e-6)
    assert theirs > 1.5


def _yardstick():
    if not (YARDSTICK / "posemetrics.py").is_file():
        pytest.skip(f"no yardstick at {YARDSTICK}")
    sys.path.insert(0, str(YARDSTICK))
    try:
        import posemetrics as pm
    finally:
        sys.path.remove(str(YARDSTICK))
    return pm


def test_the_envelope_and_spectral_figures_read_as_the_yardsticks() -> None:
    """On a clip of over three cycles, each coordinate's envelope error and
    spectral distance equal the yardstick's (its window: the coordinate's
    lowest YIN dip; trend: a local quadratic over four windows; Welch
    zero-padded to 1024). The old reading gave 0.057 against 0.051 here."""
    pm = _yardstick()
    motion = read_corpus_motion("cmu_12_01_walk")
    motion = motion.with_data(motion.data[:, 1:])  # frame 0 is CMU's T-pose
    n = motion.n_frames
    t = np.linspace(0, n - 1, 2 * n)
    y = np.stack([np.interp(t, np.arange(n), row) for row in motion.data])
    x = pose_clip(motion)
    ours = pose_figures(x, pose_clip(motion, y), 2.0, with_novelty=False)
    skel = pm.read_skeleton(str(CORPUS / "cmu_12_01_walk.bvh"))
    lx = x.local.reshape(n, -1)
    keep = np.argsort(-lx.std(0))[:24]
    ly = pose_clip(motion, y).local.reshape(2 * n, -1)
    mm = sys.modules["motionmetrics"]
    for k, (a, b) in enumerate(zip(lx[:, keep].T, ly[:, keep].T)):
        assert ours["envelope_err"][k] == pytest.approx(mm.envelope_error(a, b, fps=skel["fps"]), rel=1e-6)
        assert ours["spectral_dist"][k] == pytest.approx(mm.spectral_distance(a, b, skel["fps"]), rel=1e-6, abs=1e-9)


def _paced(n: int, fps: float, factor: float) -> np.ndarray:
    """Two coordinates of a gait whose period glides 0.4 → 0.55 s over the
    input's time, laid out ``factor`` times as long at the same cadence."""
    t = np.arange(int(round(n * factor))) / fps / factor  # input time at each output frame
    period_s = 0.4 + 0.15 * t / (n / fps)
    phase = 2 * np.pi * np.cumsum(1.0 / period_s) / fps
    return np.stack([np.sin(phase) + 0.3 * np.sin(2 * phase + 0.5), np.cos(phase)])


def test_the_period_track_follows_a_changing_pace_and_reads_as_the_yardsticks() -> None:
    from motioncore.pose_quality import period_track_errors

    fps, n = 120.0, 1800
    x, y = _paced(n, fps, 1.0), _paced(n, fps, 2.0)
    ours = period_track_errors(x, y, fps, 2.0)
    assert all(len(e) > 20 and np.median(e) < 0.01 for e in ours)
    plain = np.stack([np.interp(np.linspace(0, n - 1, 2 * n), np.arange(n), r) for r in x])  # resampled
    assert all(np.median(e) > 0.9 for e in period_track_errors(x, plain, fps, 2.0))
    pm = _yardstick()
    for mine, a, b in zip(ours, x, y):
        np.testing.assert_allclose(mine, pm.period_track_error(a, b, fps, 2.0), rtol=1e-9, atol=1e-12)


def test_a_cycle_beyond_the_windows_lags_shows_no_period() -> None:
    """A 1.3-s cycle in 2.5-s windows searched to 1.25 s: YIN's lowest lag is
    the last one in every window, in both clips. That is no period (the
    yardstick scores it 0, a ratio of two equal search limits)."""
    from motioncore.pose_quality import period_track_errors

    fps = 120.0
    t = np.arange(1200) / fps
    x = np.sin(2 * np.pi * t / 1.3)[None, :]
    y = np.sin(2 * np.pi * np.arange(2400) / fps / 1.3)[None, :]
    assert period_track_errors(x, y, fps, 2.0)[0].size == 0
    pm = _yardstick()
    theirs = pm.period_track_error(x[0], y[0], fps, 2.0)
    assert theirs.size > 0 and np.all(theirs == 0)


def test_the_envelope_self_reference_is_zero_for_repeated_cycles_only() -> None:
    from motioncore.pose_quality import envelope_self_reference

    motion = read_corpus_motion("cmu_12_01_walk")
    real = motion.with_data(motion.data[:, 1:])  # frame 0 is CMU's T-pose
    tiled = motion.with_data(np.tile(motion.data[:, 1:155], 4))  # one 154-frame cycle, four times
    assert np.nanmax(envelope_self_reference(pose_clip(tiled), 1.0)) < 1e-9
    assert np.nanmedian(envelope_self_reference(pose_clip(real), 1.0)) > 0.03
