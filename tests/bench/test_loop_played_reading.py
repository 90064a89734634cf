"""bench/retime_quality_pose.py's second loop reading: a loop cell scored against
the input frames it played (``report.loop_source_frames``), beside the whole clip."""

from __future__ import annotations

import re

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from tests.bench.bench_module import load_bench
from tests.bench.test_pose_ptrack_reference import _walker


def _load():
    # its own module name: the ptrack test drops "retime_quality_pose" after loading its neighbour
    return load_bench("retime_quality_pose", "retime_quality_pose_played")


def _stand_then_walk():
    """400 frames standing in the walk's first pose, then 600 frames of a
    50-frame walk (12 strides): Flat09's shape, a stand before the gait."""
    walk = _walker(np.full(600, 50.0))
    stand = np.repeat(walk.data[:, :1], 400, axis=1)
    return walk.with_data(np.concatenate([stand, walk.data], axis=1))


def test_the_played_input_is_those_frames_of_the_clip() -> None:
    bench = _load()
    motion = _stand_then_walk()
    crop = bench.played_input(motion, (400, 599))
    assert crop.n_frames == 200 and crop.channels == motion.channels and crop.skeleton == motion.skeleton
    np.testing.assert_array_equal(crop.data, motion.data[:, 400:600])
    assert bench.played_input(motion, (0, 999)).n_frames == motion.n_frames
    for bad in ((-1, 10), (10, 1000), (20, 10)):
        with pytest.raises(ValueError, match="span"):
            bench.played_input(motion, bad)


def test_a_loop_of_the_walk_reads_true_against_its_frames_and_stalled_against_the_stand() -> None:
    bench = _load()
    motion = _stand_then_walk()
    played = motion.data[:, 400:600]  # four whole strides
    posed = pose_clip(motion, np.concatenate([played, played], axis=1))
    whole = {**bench.cell_summary(pose_figures(pose_clip(motion), posed, 1.0, loop=True)), "factor": 1.0}
    mine, fig, crop = bench.read_against_played(motion, posed, (400, 599))
    # The stand's zero steps halve the whole clip's median step: the loop reads
    # twice the input's pace there, and its own pace (1) against the walk.
    assert whole["loop_pace"] > 1.6 and mine["loop_pace"] == pytest.approx(1.0, abs=1e-6)
    assert mine["seam"] == pytest.approx(1.0, abs=0.02)  # its seam is one of the walk's own steps
    assert mine["nov_med"] < 1e-6 and mine["nov_p99"] < 1e-3  # every pose is a played frame's
    assert crop.n_frames == 200 and fig["pace"] == pytest.approx(mine["loop_pace"])
    assert bench.loop_cell_failures(whole) == [f"lpace {whole['loop_pace']:.3f}"]
    assert bench.loop_cell_failures({**mine, "factor": 1.0}) == []


def test_the_report_names_the_frames_the_harmonic_loop_read() -> None:
    motion = _walker(np.full(600, 50.0))
    report = retime(motion, factor=2.0, method="harmonic", loop=True).report
    first, last = report.loop_source_frames
    said = re.search(r"input frames (\d+)…(\d+)", " ".join(report.notes))
    assert said is not None and (first, last) == (int(said[1]), int(said[2]))
    assert 0 <= first < last < motion.n_frames and last - first + 1 >= 3 * 50 - 2  # whole cycles
    assert report.to_dict()["loop_source_frames"] == [first, last]
    assert retime(motion, factor=2.0, method="harmonic").report.loop_source_frames is None  # open
