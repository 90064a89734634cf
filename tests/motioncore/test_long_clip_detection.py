"""Long captures keep their cycle in ``auto`` (issue 12, item 3).

Cycle detection analyses a long clip at a lower rate; it used to pick that rate
from the clip's length alone, so a 40 000-frame walk at 120 fps was read at 4.6
samples a stride, found no cycle and went to reparametrization (its cadence
changed), and a 150 000-frame sine was read at under one sample a period.
"""

from __future__ import annotations

import numpy as np
import pytest

import motioncore
from motioncore import quality, retime
from motioncore.retime import _detection_step
from tests.conftest import read_corpus_motion
from tests.motioncore.synthetic import two_joint_sine, walker

STRIDE = 123.4  # frames, at 120 fps: a 1.03-s stride


def _yin(row: np.ndarray, width: int = 2048) -> float:
    """YIN period (frames) of a centred window of one row: an estimator that is
    not the one under test."""
    start = (row.size - width) // 2
    return float(quality.yin_period(row[start : start + width], max_period=width / 2).period_frames[0])


@pytest.mark.parametrize("legs", [1, 2])
def test_long_walker_keeps_its_cadence(legs: int) -> None:
    m = walker(48_000, STRIDE, legs=legs)
    res = retime(m, factor=1.5)
    rep = res.report
    assert rep.path not in ("reparam", "resample"), rep.reason
    # The whole-clip cycle is the stride, as reliable as at full rate (before:
    # one leg, "no reliable cycle (confidence 0.00)"; two legs, 858.66 frames).
    assert rep.period_frames == pytest.approx(STRIDE, rel=0.02), rep.reason
    assert rep.cycle_confidence >= 0.9, rep.reason
    assert rep.reason.startswith("cyclic"), rep.reason
    thigh = list(m.channels).index("LeftUpLeg.Xrotation")
    assert _yin(res.data[thigh]) == pytest.approx(_yin(m.data[thigh]), rel=0.02)


def test_long_sine_keeps_its_amplitude() -> None:
    # Two joints at 100 fps, a period of 20π = 62.83 frames over 80 000 frames:
    # read at 0.98 samples a period it reported 3442 frames, and overlap-add
    # blended cycles out of phase (the swing's range dipped from 60 to 47).
    n, fps = 80_000, 100.0
    data = two_joint_sine(n, hips_height=1.0)
    names = ["Hips.Xposition", "Hips.Yposition", "Hips.Zposition", "Hips.Zrotation",
             "Hips.Yrotation", "Hips.Xrotation", "Leg.Zrotation", "Leg.Yrotation", "Leg.Xrotation"]
    res = retime(data, fps=fps, channels=names, factor=1.3)
    assert res.report.period_frames == pytest.approx(20 * np.pi, rel=1e-3)
    y = res.data[6]
    w = 63
    ranges = np.array([np.ptp(y[i : i + w]) for i in range(0, y.size - w, w)])
    assert ranges.min() >= 0.98 * 60.0


def test_detection_rate_keeps_a_short_stride_sampled() -> None:
    # A 0.4-s stride keeps 16 samples: at 120 fps the step stops at 2 (a 60-Hz
    # rate) however long the clip; a 30-fps clip is never decimated. Clips up
    # to 2047 frames are read at full rate, and the corpus's 2409–2752-frame
    # 120-fps captures at step 2, as before.
    assert _detection_step(150_000, 120.0) == 2
    assert _detection_step(150_000, 240.0) == 4
    assert _detection_step(150_000, 30.0) == 1
    assert _detection_step(2047, 120.0) == 1
    assert _detection_step(2409, 120.0) == 2
    assert _detection_step(10**6, 1.0) == 1


def test_long_loop_of_a_real_walk_keeps_its_cycle() -> None:
    # The user's case: the CMU walk's seamless 444-frame loop (3 strides of 148),
    # tiled to 40 000 frames with the root's travel continued. It went to
    # reparam ("no reliable cycle (confidence 0.00 < 0.5)") from 20 000 frames on.
    walk = read_corpus_motion("cmu_12_01_walk")
    loop = retime(walk, duration_s=3.7, loop=True)
    d, names = loop.data, list(loop.motion.channels)
    k = 40_000 // d.shape[1] + 1
    tiled = np.tile(d, (1, k))[:, :40_000]
    for r in (names.index("Hips.Xposition"), names.index("Hips.Zposition")):
        per_loop = d[r, -1] - d[r, 0] + (d[r, 1] - d[r, 0])
        tiled[r] = (d[r][None, :] + per_loop * np.arange(k)[:, None]).ravel()[:40_000]
    m = motioncore.Motion(data=tiled, channels=loop.motion.channels,
                          frame_time=loop.motion.frame_time, skeleton=loop.motion.skeleton)
    rep = retime(m, factor=1.5, measure=False).report
    full = motioncore.detect_cycles(m, track=False, per_channel=False)
    assert rep.path not in ("reparam", "resample"), rep.reason
    assert full.confidence >= 0.9
    assert rep.cycle_confidence >= full.confidence - 0.05, rep.reason
    # The cycle is a whole number of the loop's strides (the loop's phrase repeats exactly).
    assert rep.period_frames / (d.shape[1] / 3) == pytest.approx(
        round(rep.period_frames / (d.shape[1] / 3)), abs=0.02)


def test_explicit_method_says_requested_once() -> None:
    # A weak 60-frame cycle under a random walk: a period, of low confidence.
    rng = np.random.default_rng(0)
    n = 900
    drift = np.cumsum(rng.standard_normal((3, n)), axis=1)
    data = 5 * np.sin(2 * np.pi * np.arange(n) / 60)[None] * rng.uniform(0.5, 1, (3, 1)) + 2 * drift
    rep = retime(data, fps=60.0, factor=1.5, method="lct").report
    assert rep.method == "lct"
    assert rep.reason.startswith("requested; the cycle is unreliable (confidence "), rep.reason
    assert rep.reason.count("requested") == 1, rep.reason


@pytest.mark.xfail(strict=True, reason=(
    "known, not mended here: with 0.2° of noise on the root's heading its turning-rate row "
    "(the noise times the frame rate) weighs in once the clip is read at step 2, the whole-clip "
    "confidence drops from 0.998 to 0.91 (< 0.95: the paced plan), the period track reads the "
    "walker's step (61.7 frames, half its stride) and the stride marks follow it: the thigh's "
    "period comes out 1.5 times the input's"))
def test_noisy_heading_walker_keeps_its_cadence() -> None:
    m = walker(3000, STRIDE, root_noise_deg=0.2)
    res = retime(m, factor=1.5)
    thigh = list(m.channels).index("LeftUpLeg.Xrotation")
    assert _yin(res.data[thigh]) == pytest.approx(_yin(m.data[thigh]), rel=0.02), res.report.reason
