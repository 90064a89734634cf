"""A part of a stride is not a cycle (issue 12): ``auto`` never tiles or
splices it, and real cycles keep their path."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import motioncore as mc
from motioncore.cycle_seam import CYCLE_CLOSURE, cycle_closure

from tests.conftest import read_corpus_motion
from .synthetic import walker


@functools.lru_cache(maxsize=None)
def _clip(name: str) -> mc.Motion:
    return read_corpus_motion(name)


def _auto(motion: mc.Motion, factor: float = 2.0, *, loop: bool = False) -> mc.RetimeReport:
    return mc.retime(motion, factor=factor, loop=loop, measure=False).report


def test_closure_of_a_ramp_is_analytic() -> None:
    # A ramp's end is its farthest pose: seam P², twice the variance (P² − 1)/6.
    p = 40
    ramp = np.arange(2 * p, dtype=np.float64)[None, :]
    assert cycle_closure(ramp, 0, p) == pytest.approx(6.0 * p * p / (p * p - 1), rel=1e-12)
    assert cycle_closure(ramp, 0, p, window=3) == pytest.approx(6.0 * p * p / (p * p - 1), rel=1e-12)


def test_closure_of_a_sine_is_zero_at_its_period_and_large_at_half() -> None:
    t = np.arange(300)
    x = np.stack([np.sin(2 * np.pi * t / 50), np.cos(2 * np.pi * t / 50)])
    assert cycle_closure(x, 10, 50, window=6) < 1e-20
    # Half a period of (sin, cos): the end is the diametrically opposite pose,
    # 4 against twice the spread of a half circle.
    assert cycle_closure(x, 10, 25) > 3 * CYCLE_CLOSURE


def test_closure_of_a_one_cycle_clip_compares_its_last_frame_with_its_first() -> None:
    # A clip that is one cycle of n frames (its last frame a step before its first).
    t = np.arange(60)
    x = np.sin(2 * np.pi * t / 60)[None, :]
    assert cycle_closure(x, 0, 60) < 0.02
    assert cycle_closure(x[:, :20], 0, 20) > 1.0  # a third of it: its end far from its start


def test_still_candidate_has_infinite_closure() -> None:
    assert cycle_closure(np.ones((2, 30)), 0, 10) == np.inf


def test_a_synthetic_walker_keeps_its_strides() -> None:
    # (Its parts of a stride show no cycle to the detector at all: reparam before the test too.)
    assert _auto(walker(60, 100.0)).path == "reparam"
    assert _auto(walker(110, 100.0)).path == "cycle-splice"
    assert _auto(walker(130, 100.0)).path == "cycle-splice"
    assert _auto(walker(600, 100.0)).path == "overlap-add"


# (clip, first frame, frames): 3 clips × 4 lengths under one stride (CMU 153
# frames, circle 76, PFNN NewCaptures10 about 129). Each took a cycle path
# before the closure test: tile, cycle-splice or LCT blocks.
FRAGMENTS = [
    ("cmu_12_01_walk", 0, 15), ("cmu_12_01_walk", 100, 40), ("cmu_12_01_walk", 100, 60),
    ("cmu_12_01_walk", 100, 120),
    ("mixamo_walk_in_circle_60fps", 150, 38), ("mixamo_walk_in_circle_60fps", 0, 46),
    ("mixamo_walk_in_circle_60fps", 150, 61), ("mixamo_walk_in_circle_60fps", 150, 68),
    ("pfnn_NewCaptures10_000_walk", 1000, 39), ("pfnn_NewCaptures10_000_walk", 1000, 64),
    ("pfnn_NewCaptures10_000_walk", 1000, 103), ("pfnn_NewCaptures10_000_walk", 1000, 116),
]


@pytest.mark.parametrize(("name", "first", "frames"), FRAGMENTS)
def test_a_part_of_a_stride_is_not_tiled_or_spliced(name: str, first: int, frames: int) -> None:
    m = _clip(name)
    part = m.with_data(m.data[:, first : first + frames])
    report = _auto(part)
    assert report.path == "reparam", report.reason
    assert "under one stride" in report.reason or "no stride repeats" in report.reason
    assert "changed" in report.cadence
    assert _auto(part, loop=True).path == "reparam"


# (clip, first frame, frames or None for the whole clip, the path it keeps).
CYCLES = [
    ("cmu_12_01_walk", 0, None, "overlap-add"),
    ("mixamo_walk_in_circle_60fps", 0, None, "tile"),
    ("mixamo_walking_inplace_mixed6ch_30fps", 0, None, "tile"),
    ("bandai_dataset-1_run_normal_001", 0, None, "tile"),
    ("xia_angry_13_000_run", 0, None, "cycle-splice"),  # 1.24 strides
    ("xia_old_13_000_run", 0, None, "cycle-splice"),
    ("xia_neutral_01_000_walk", 0, None, "overlap-add"),
    ("cmu_12_01_walk", 0, 305, "overlap-add"),  # 2 strides
    ("mixamo_walk_in_circle_60fps", 400, 99, "cycle-splice"),  # 1.3 strides
    ("pfnn_NewCaptures10_000_walk", 1700, 155, "cycle-splice"),  # 1.2 strides
    ("pfnn_LocomotionFlat04_000_jog", 300, 117, "cycle-splice"),  # 1.3 strides
    ("xia_neutral_01_000_walk", 100, 172, "cycle-splice"),  # 1.1 strides
]


@pytest.mark.parametrize(("name", "first", "frames", "path"), CYCLES)
def test_whole_strides_keep_their_path(name: str, first: int, frames: int | None, path: str) -> None:
    m = _clip(name)
    if frames is not None:
        m = m.with_data(m.data[:, first : first + frames])
    report = _auto(m)
    assert report.path == path, report.reason


# Excerpts of more than a stride whose detected period is a part of one: the
# stride that comes back is found and spliced (it was the part before).
@pytest.mark.parametrize(("name", "first", "frames", "stride"), [
    ("mixamo_walk_in_circle_60fps", 400, 91, 76.0),  # 1.2 strides, period 44 (LCT blocks)
    ("pfnn_NewCaptures10_000_walk", 1000, 168, 129.0),  # 1.3 strides, the seam search's 109
])
def test_a_stride_is_spliced_where_the_period_is_part_of_one(name: str, first: int, frames: int,
                                                              stride: float) -> None:
    m = _clip(name)
    report = _auto(m.with_data(m.data[:, first : first + frames]))
    assert report.path == "cycle-splice", report.reason
    assert report.period_frames == pytest.approx(stride, rel=0.05)
    assert any("does (closure" in note for note in report.notes), report.notes


@pytest.mark.parametrize("source", ["walker", "cmu_12_01_walk", "mixamo_walk_in_circle_60fps"])
def test_best_closure_is_cycle_closure_of_each_start_bit_for_bit(source: str) -> None:
    # best_closure gathers its 64 starts' frames at once (a cold retime's decision
    # step); each closure must be cycle_closure's own value for that start.
    from motioncore.retime import prepare_retime

    motion = walker(600, 97.0, seed=3) if source == "walker" else _clip(source)
    an = prepare_retime(motion).analysis
    n = an.sig.x.shape[1]
    for period in (7, 41, int(round(an.period)), n // 2, n - 1):
        starts = np.unique(np.linspace(0, max(0, n - 1 - period), 64).astype(np.intp))
        one_by_one = [cycle_closure(an.closure_frames(int(s), int(s) + period + 1), 0, period) for s in starts]
        assert an._closures(starts, period) == one_by_one
        i = int(np.argmin(one_by_one))
        an._best_closure.pop(period, None)
        assert an.best_closure(period) == (one_by_one[i], int(starts[i]))
