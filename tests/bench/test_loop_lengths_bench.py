"""bench/loop_lengths.py: the loop lengths it asks for, the bars it reads, and
the cycle pace it prints (a loop's period over the cycles it repeats)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime
from tests.bench.bench_module import load_bench
from tests.bench.test_pose_ptrack_reference import _walker


@pytest.fixture(scope="module")
def bench():
    return load_bench("loop_lengths")


def _cell(**figures: float) -> dict[str, float]:
    passing = {"nov_med": 0.1, "nov_p99": 0.8, "slide": 0.5, "jump_p90": 1.0, "accel_p90": 1.0,
               "over_p90": 0.0, "seam": 0.9, "loop_pace": 1.0, "speed": 1.0, "pace": 1.0, "travel": 1.0}
    return {**passing, **figures}


def test_the_lengths_spread_from_a_quarter_to_four_clips_and_keep_the_asked_ones(bench) -> None:
    motion = _walker(np.full(600, 50.0))
    clip_s = motion.n_frames / motion.fps
    lengths = bench.lengths_s(motion, 12, (7.41,))
    assert lengths[0] == pytest.approx(round(0.25 * clip_s, 2))
    assert lengths[-1] == pytest.approx(round(4 * clip_s, 2))
    assert 7.41 in lengths and len(lengths) == 13
    assert lengths == sorted(lengths)


def test_a_cell_fails_each_bar_it_crosses_and_only_those(bench) -> None:
    assert bench.failures(_cell(), 1.0) == ([], [])
    issue, ours = bench.failures(_cell(nov_p99=1.92, seam=1.2), 0.6)
    assert issue == ["nov p99 ≤ 1.5", "seam ≤ 1.1"] and ours == []
    # the loop pace bar reads loops at least the clip's length; the bench's own pace at any length
    assert bench.failures(_cell(loop_pace=1.3, pace=1.3), 0.6) == ([], ["pace 0.8–1.25"])
    assert bench.failures(_cell(loop_pace=1.3, pace=1.3), 2.0) == (["lpace 0.8–1.25"], ["pace 0.8–1.25"])
    # speed 0.78 of a loop that plays its cycles 1.24× slower keeps its travel per cycle
    assert bench.failures(_cell(speed=0.78, pace=1.24, travel=0.97), 0.25) == ([], [])
    assert bench.failures(_cell(speed=0.80, travel=0.80), 0.4) == ([], ["travel ±10%"])
    assert bench.failures(_cell(nov_p99=float("nan")), 1.0) == ([], [])


def test_the_cycle_pace_is_the_loop_period_over_the_cycle_it_repeats(bench) -> None:
    motion = _walker(np.full(600, 50.0))
    # 4.2 strides asked: 4 whole strides, each played 1.05× as long as captured
    report = retime(motion, frames=210, loop=True).report
    assert report.loop_cycles == 4
    assert bench.cycle_pace(report) == pytest.approx(210 / 4 / report.period_frames)
    assert bench.cycle_pace(report) == pytest.approx(1.05, abs=0.02)
    assert math.isnan(bench.cycle_pace(retime(motion, factor=2.0).report))
