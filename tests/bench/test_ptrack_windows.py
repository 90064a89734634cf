"""bench/ptrack_windows.py: the (coordinate, window) pairs it lists are the ones
the skeleton period track reads, so a cell's figure can be traced to them."""

from __future__ import annotations

import numpy as np

from motioncore.pose_quality import pose_clip, pose_figures
from tests.bench.bench_module import load_bench
from tests.bench.test_pose_ptrack_reference import _walker


def _load():
    return load_bench("ptrack_windows")


def _figure_from_pairs(pairs) -> float:
    per: dict[int, list[float]] = {}
    for row, _, _, p_out, p_in in pairs:
        per.setdefault(row, []).append(abs(p_out / p_in - 1.0))
    return float(np.median([np.median(v) for v in per.values()]))


def test_the_listed_pairs_give_the_figure_and_a_quicker_cadence_reads_as_one() -> None:
    windows = _load()
    periods = 60.0 + 8.0 * np.sin(np.arange(1500) / 300.0)  # a walker whose pace drifts
    motion = _walker(periods)
    x = pose_clip(motion)
    borders = windows.left_foot_cycles(x.kin)
    for factor, frames in ((1.0, np.arange(1500)), (2.0, windows.whole_cycle_frames(borders, 2.0))):
        y = pose_clip(motion, motion.data[:, frames])
        pairs = windows.scored_pairs(x, y, factor)
        assert len(pairs) > 20
        figure = pose_figures(x, y, factor, with_novelty=False)["ptrack_skel"]
        assert _figure_from_pairs(pairs) == figure
    # played 10% quicker, on the same time map (every 11th frame skipped): each pair reads about 1/1.1
    quick = np.round(np.arange(0, 1500, 1.1)).astype(np.intp)
    y = pose_clip(motion, motion.data[:, quick])
    ratios = np.array([p_out / p_in for _, _, _, p_out, p_in in
                       windows.scored_pairs(x, y, len(quick) / 1500)])
    assert ratios.size > 20 and np.all(np.abs(ratios - 1 / 1.1) < 0.04)
    names = windows.coordinate_names(x)
    assert len(names) == len(set(names)) and all(n.split()[-1] in "xyz" for n in names)


def test_the_nearest_input_frame_of_a_copied_frame_has_its_pose() -> None:
    windows = _load()
    motion = _walker(np.full(600, 50.0))
    x = pose_clip(motion)
    y = pose_clip(motion, motion.data[:, 100:400])
    frame = windows.nearest_input_frame(x, y, 37)
    np.testing.assert_allclose(x.local[frame], y.local[37], atol=1e-9)
    assert abs(windows.foot_stride(x, 300.0) - 50.0) < 1.0  # the left foot swings every 50 frames
