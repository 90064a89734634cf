"""bench/loop_lengths.py: the loop lengths it asks for, the bars it reads, and
the cycle pace it prints (a loop's period over the cycles it repeats)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from motioncore import ParameterError, retime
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
    assert bench.failures(_cell(), 1.0) == ([], [], [])
    issue, ours, unscored = bench.failures(_cell(nov_p99=1.92, seam=1.2), 0.6)
    assert issue == ["nov p99 ≤ 1.5", "seam ≤ 1.1"] and ours == [] and unscored == []
    # the loop pace bar reads loops at least the clip's length; the bench's own pace at any length
    assert bench.failures(_cell(loop_pace=1.3, pace=1.3), 0.6) == ([], ["pace 0.8–1.25"], [])
    assert bench.failures(_cell(loop_pace=1.3, pace=1.3), 2.0) == (["lpace 0.8–1.25"], ["pace 0.8–1.25"], [])
    # speed 0.78 of a loop that plays its cycles 1.24× slower keeps its travel per cycle
    assert bench.failures(_cell(speed=0.78, pace=1.24, travel=0.97), 0.25) == ([], [], [])
    assert bench.failures(_cell(speed=0.80, travel=0.80), 0.4) == ([], ["travel ±10%"], [])


def test_a_nan_figure_passes_no_bar_it_is_unscored(bench) -> None:
    nan = float("nan")
    assert bench.failures(_cell(nov_p99=nan), 1.0) == ([], [], ["nov p99 ≤ 1.5"])
    assert bench.failures(_cell(slide=nan, seam=1.2), 1.0) == (["seam ≤ 1.1"], [], ["slide ≤ 2"])
    # the loop pace is not read under the clip's length, so a NaN there is not unscored
    assert bench.failures(_cell(loop_pace=nan), 0.6) == ([], [], [])
    assert bench.failures(_cell(loop_pace=nan), 2.0) == ([], [], ["lpace 0.8–1.25"])
    # no cycle: the bench's own bars are unscored, in brackets
    assert bench.failures(_cell(pace=nan, travel=nan), 1.0) == ([], [], ["(pace 0.8–1.25)", "(travel ±10%)"])


def test_the_closing_lines_count_failing_unscored_and_refused_cells(bench) -> None:
    out = bench.Outcomes()
    out.add("a 1 s", ["seam ≤ 1.1"], [], [])
    out.add("b 2 s", [], ["pace 0.8–1.25"], ["slide ≤ 2"])
    out.add("c 3 s", [], [], [])
    out.add("d 4 s", [], [], ["nov med ≤ 0.5"])
    out.refused.append("e 0.1 s: ParameterError: too short")
    lines = out.closing_lines("ours")
    assert lines[0] == ("  ours: 1 cells fail the issue's bars, 1 more only the bench's own; 2 unscored on a bar "
                        "(a NaN figure, neither passed nor failed); 1 refused (ParameterError)")
    assert lines[1:] == ["    a 1 s: seam ≤ 1.1", "    b 2 s: (pace 0.8–1.25)", "    unscored b 2 s: slide ≤ 2",
                         "    unscored d 4 s: nov med ≤ 0.5", "    refused e 0.1 s: ParameterError: too short"]


def test_only_a_parameter_error_is_a_refusal_any_other_exception_raises(bench) -> None:
    def core(exc: Exception) -> SimpleNamespace:
        def retime(*args, **kwargs):
            raise exc
        return SimpleNamespace(ParameterError=ParameterError, retime=retime)

    answer, refusal = bench.try_cell(core(ParameterError("duration_s too short", parameter="duration_s")),
                                     None, None, 0.1)
    assert answer is None and refusal == "ParameterError: duration_s too short"
    for fault in (ValueError("shapes"), IndexError("index 5"), FloatingPointError("nan")):
        with pytest.raises(type(fault)):
            bench.try_cell(core(fault), None, None, 0.1)
    motion = _walker(np.full(600, 50.0))
    import motioncore
    (y, report, cold_ms, warm_ms), refusal = bench.try_cell(motioncore, motion, None, 2.0)
    assert refusal is None and report.loop_cycles >= 1 and y.shape[1] == round(2.0 * motion.fps)


def test_the_cycle_pace_is_the_loop_period_over_the_cycle_it_repeats(bench) -> None:
    motion = _walker(np.full(600, 50.0))
    # 4.2 strides asked: 4 whole strides, each played 1.05× as long as captured
    report = retime(motion, frames=210, loop=True).report
    assert report.loop_cycles == 4
    assert bench.cycle_pace(report) == pytest.approx(210 / 4 / report.period_frames)
    assert bench.cycle_pace(report) == pytest.approx(1.05, abs=0.02)
    assert math.isnan(bench.cycle_pace(retime(motion, factor=2.0).report))
