"""method="harmonic" retiming a long capture (issue 12): which input cycles
it shows, and repeats, is chosen by their root rates, as ``auto`` chooses its
blocks.

Eq. (3) read output frame j around the input instant α·j, so at ×0.5 an output
second held two input seconds of PFNN Flat04's zig-zag, whose left and right
turns cancel in the yardstick's 1-s turn rate (0.78; speed 0.95). The output
now plays a sequence of whole harmonic cycles (``retime_on_cycles``), each at
its own cadence, chosen by ``auto``'s rule (``_compression_choices``,
``_best_picks``; stretching, ``_stretched``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime
from motioncore.harmonic_retime import HarmonicClock, cycle_starts, retime_on_cycles
from motioncore.pose_quality import pose_clip, pose_figures
from tests.conftest import read_corpus_motion


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["pfnn_LocomotionFlat04_000_jog", "pfnn_NewCaptures10_000_walk"])
def test_a_compressed_capture_keeps_its_speed_and_turning(corpus_dir, name: str) -> None:
    m = read_corpus_motion(name)
    if name.endswith("jog"):  # its last 102 frames are a frozen pose after a jump (the bench drops them)
        m = m.with_data(m.data[:, :2326])
    result = retime(m, factor=0.5, method="harmonic")
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 0.5)
    assert result.report.path == "harmonic"
    assert any("chosen by their root speed and turning" in n for n in result.report.notes)
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03  # around α·j: 0.951 (Flat04), 0.923
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05  # 0.782, 0.901
    assert np.median(fig["novelty_rel"]) <= 0.5


@pytest.mark.corpus
def test_a_stretched_capture_repeats_whole_cycles_without_a_jump(corpus_dir) -> None:
    m = read_corpus_motion("pfnn_LocomotionFlat04_000_jog")
    m = m.with_data(m.data[:, :2326])
    result = retime(m, factor=3.3, method="harmonic")
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 3.3)
    assert any("chosen by their root speed and turning" in n for n in result.report.notes)
    # joins faded over an eighth of a cycle each way: 1.56; eq. (3) around α·j: 1.747
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05


@pytest.mark.corpus
def test_a_clip_that_repeats_a_phrase_repeats_whole_phrases(corpus_dir) -> None:
    # Tracks a phrase apart read the same poses; strides chosen apart do not
    # (x0.5 novelty p99 0.70 -> 1.68), so compressed it keeps eq. (3) ...
    m = read_corpus_motion("mixamo_walk_in_circle_60fps")
    short = retime(m, factor=0.5, method="harmonic")
    assert not any("chosen by their root speed" in n for n in short.report.notes)
    # ... and stretched it repeats whole phrases (eq. (3): turn 0.949, novelty p99 0.78)
    result = retime(m, factor=3.3, method="harmonic")
    assert any("2 whole phrases played in order" in n for n in result.report.notes)
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), 3.3)
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05
    assert np.percentile(fig["novelty_rel"], 99) <= 0.5


def test_the_cycles_start_where_the_phase_is_a_whole_turn() -> None:
    phase = 2 * math.pi * (np.arange(100, dtype=np.float64) / 20.0) ** 1.1
    starts = cycle_starts(HarmonicClock(phase=phase, velocity=None, repeat_frames=None))
    assert starts[0] == 0.0
    assert np.allclose(np.interp(starts, np.arange(100.0), phase), 2 * math.pi * np.arange(starts.size))
    assert phase[-1] - 2 * math.pi * (starts.size - 1) < 2 * math.pi


def test_whole_cycles_played_on_their_own_tracks_are_the_input_frames() -> None:
    # Input cycles of 25 frames, each cycle's frames distinct; the output plays
    # cycles 0, 2, 3, 5: away from the joins every frame is an input frame.
    n, p = 200, 25
    t = np.arange(n, dtype=np.float64)
    x = np.stack([np.sin(2 * math.pi * t / p), t])
    clock = HarmonicClock(phase=2 * math.pi * t / p, velocity=None, repeat_frames=None)
    shown = np.array([0, 2, 3, 5])
    j = np.repeat(np.arange(shown.size), p)
    source = shown[j] * p + np.tile(np.arange(p, dtype=np.float64), shown.size)
    y = retime_on_cycles(x, clock, source, j - shown[j])
    assert y.shape == (2, shown.size * p)
    inside = np.tile(np.arange(p), shown.size)
    away = (inside >= 7) & (inside <= p - 8)
    assert np.allclose(y[:, away], x[:, source[away].astype(int)], atol=1e-9)
    # across a join the two cycles' frames are mixed, at the same phase
    assert np.allclose(y[0], np.sin(2 * math.pi * np.arange(y.shape[1]) / p), atol=1e-9)


def test_the_note_counts_the_cycles_that_get_frames(corpus_dir) -> None:
    """CMU 12_01 x0.5: of its 3 whole cycles, the layout gives one no frame (blocks
    of 151, 110 and 0 frames); the note said "3 of the clip's 3 whole cycles shown,
    chosen by their root speed and turning" where there was one layout to take."""
    motion = read_corpus_motion("cmu_12_01_walk")
    notes = [n for n in retime(motion, factor=0.5, method="harmonic").report.notes
             if n.startswith("harmonic:")]
    assert notes == ["harmonic: 2 of the clip's 3 whole cycles shown, the one layout auto's "
                     "compression rule offers, each at its own cadence"]
