"""method="harmonic" on clips of one or two cycles, open (issue 12).

Such a clip's open output is read off its best cycle as a circle (eq. (3)
along one track), from the part of that circle whose amplitude and speed are
the whole's: the tile path's choice (``_likest_start``) made on the harmonic
read itself. From the cycle's first frame, a part cycle showed a fixed part
of the gait: the in-place walk x0.5 swung its legs at half the clip's
amplitude (envelope error 0.475), and the Xia angry run x0.5 held no stance
of one foot (foot slide ratio 10.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime
from motioncore.harmonic_retime import HarmonicClock, retime_on_clock
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion


def _figures(name: str, factor: float):
    m = read_corpus_motion(name)
    result = retime(m, factor=factor, method="harmonic")
    return pose_figures(pose_clip(m), pose_clip(m, result.data), factor), result


@pytest.mark.corpus
def test_a_one_cycle_walk_compressed_keeps_its_swing(corpus_dir) -> None:
    fig, result = _figures("mixamo_walking_inplace_mixed6ch_30fps", 0.5)
    assert result.report.path == "harmonic"
    assert np.median(fig["envelope_err"]) <= 0.15  # from the cycle's frame 0: 0.475
    assert np.median(fig["novelty_rel"]) <= 0.5


@pytest.mark.corpus
def test_a_run_of_one_stride_and_a_bit_compressed_keeps_both_feet_planted(corpus_dir) -> None:
    fig, result = _figures("xia_angry_13_000_run", 0.5)
    assert any("read as a circle" in n for n in result.report.notes)
    assert fig["foot_slide_ratio"] <= 2.0  # the open tracks: 10.6
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03


def test_the_start_picks_a_frame_of_the_circle_read_one_cycle_longer() -> None:
    n = 40
    t = np.arange(n, dtype=np.float64)
    x = np.stack([np.sin(2 * math.pi * t / n), np.cos(4 * math.pi * t / n)])
    clock = HarmonicClock(phase=2 * math.pi * t / n, velocity=None, repeat_frames=None)
    seen: list[tuple[int, int]] = []

    def start(read: np.ndarray, length: int) -> int:
        seen.append((read.shape[1], length))
        return 7

    out, layout = retime_on_clock(x, clock, 90, start=start)
    assert seen == [(90 + 39, 90)]  # the span is the cycle: 39 frames to the frame after the last
    assert np.allclose(out, retime_on_clock(x, clock, 90 + 39, start=lambda r, k: 0)[0][:, 7:97], atol=0.05)
    assert layout.first == 7 and layout.span == (0, 39)
    short, _ = retime_on_clock(x, clock, 20, start=lambda read, length: 11)
    assert short.shape == (2, 20)
