"""Clips too short for LCT blocks (issue 12): a run of 1.2–1.6 strides, and a
one-cycle game asset looped. They still come out with valid poses, planted
feet and their cadence; a one-cycle loop's closed seam stays in the input's range."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from motioncore.retime import cycle_splice
from tests.conftest import read_corpus_motion


def _smooth_rows(n_frames: int, period: float) -> np.ndarray:
    t = np.arange(n_frames)
    w = 2 * np.pi * t / period
    return np.vstack([np.sin(w) + 0.3 * np.sin(2 * w + 1.0), np.cos(w) + 0.01 * t, 0.5 * np.sin(3 * w)])


def test_a_splice_shorter_than_the_clip_is_its_middle_at_its_own_rate() -> None:
    x = _smooth_rows(140, 104.0)
    # Each output frame stands for source time i/s: the window whose middle is
    # the clip's middle errs least against it (a start at frame 0 errs by up
    # to n − n_out frames at the end).
    for n_out in (70, 35, 139, 140):
        first = (140 - n_out) // 2
        np.testing.assert_array_equal(cycle_splice(x, n_frames_out=n_out, period_frames=104.0),
                                      x[:, first : first + n_out])
    # longer: from the first frame, a cycle back where the clip runs out
    y = cycle_splice(x, n_frames_out=280, period_frames=104.0)
    np.testing.assert_array_equal(y[:, :100], x[:, :100])
    assert y.shape == (3, 280)


def _figures(name: str, factor: float, loop: bool) -> tuple[dict, object]:
    m = read_corpus_motion(name)
    result = retime(m, factor=factor, loop=loop)
    return pose_figures(pose_clip(m), pose_clip(m, result.data), factor, loop=loop), result.report


@pytest.mark.corpus
def test_a_run_of_one_stride_and_a_bit_compressed_keeps_both_feet_planted(corpus_dir) -> None:
    # xia_angry ×0.5: 70 of 140 frames. From frame 0 they hold no stance of
    # one foot, whose lowest frames are then its swing (slide ratio 10.8).
    fig, report = _figures("xia_angry_13_000_run", 0.5, False)
    assert report.path == "cycle-splice" and "its middle 70 frames" in report.reason
    assert fig["foot_slide_ratio"] <= 2.0
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert np.median(fig["novelty_rel"]) <= 0.5


@pytest.mark.corpus
@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_a_short_runs_cycle_is_its_stride_not_the_longest_that_fits_a_fixed_fade(
        corpus_dir, factor: float) -> None:
    # xia_angry's stride is about 113–117 frames (FK foot contacts) in 140:
    # with a quarter-cycle fade only lengths ≤ 102 fitted, and its steps came
    # out 15% quicker (loop pace 1.51, accel p90 2.0–2.4 open).
    fig, report = _figures("xia_angry_13_000_run", factor, True)
    assert report.path == "tile" and report.loop_period_frames is not None
    assert report.period_frames >= 108
    assert 0.8 <= fig["loop_pace"] <= 1.25
    fig, _ = _figures("xia_angry_13_000_run", factor, False)
    assert np.percentile(fig["accel_ratio"], 90) <= 2.0
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3


@pytest.mark.corpus
@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_a_one_cycle_assets_closed_seam_stays_in_its_range(corpus_dir, factor: float) -> None:
    # The Bandai run (24 frames, one cycle) looped: its seam's excess step was
    # spread over the whole cycle, the last frames moved by all of it (overshoot
    # p90 0.028–0.032); near the seam, half on each side, it stays in range.
    fig, report = _figures("bandai_dataset-1_run_normal_001", factor, True)
    assert report.path == "tile"
    assert np.percentile(fig["overshoot"], 90) <= 0.02
    assert fig["seam_ratio"] <= 1.1
    assert np.median(fig["novelty_rel"]) <= 0.15


def test_a_plan_searches_a_short_clips_cycle_once(monkeypatch: pytest.MonkeyPatch) -> None:
    # Issue 14's warm retime: the seam search (~1,500 seam tests on the Xia run)
    # does not depend on the output's length, so a plan runs it once; the answers
    # stay those of a retime without a plan.
    import importlib

    rt = importlib.import_module("motioncore.retime")  # the module, not the function

    m = read_corpus_motion("xia_old_13_000_run")
    calls: list[float] = []
    search = rt._short_cycle

    def counted(an: object, period: float) -> tuple[int, int]:
        calls.append(period)
        return search(an, period)  # type: ignore[arg-type]

    monkeypatch.setattr(rt, "_short_cycle", counted)
    plan = rt.prepare_retime(m)
    warm = [retime(m, frames=n, plan=plan) for n in (230, 260, 300)]
    warm.append(retime(m, factor=2.0, loop=True, plan=plan))
    assert len(calls) == 1
    assert all(r.report.method == "lct" for r in warm)
    cold = retime(m, frames=260)
    np.testing.assert_array_equal(warm[1].data, cold.data)
    assert len(calls) == 2


@pytest.mark.corpus
@pytest.mark.parametrize("name,factor", [("mixamo_walking_inplace_mixed6ch_30fps", 0.5),
                                         ("mixamo_walking_inplace_mixed6ch_30fps", 3.3),
                                         ("bandai_dataset-1_run_normal_001", 0.5)])
def test_a_part_cycle_is_the_one_that_keeps_the_amplitude_and_speed(
        corpus_dir, name: str, factor: float) -> None:
    # From the cycle's frame 0, the in-place walk ×0.5 (16 of 31 frames) swung
    # its legs at half the clip's RMS (envelope error 0.475), Bandai's ×0.5 0.393,
    # and ×3.3 the walk's 9 frames past 3 cycles were its hip sway's slow phase
    # (root speed 0.965).
    fig, report = _figures(name, factor, False)
    assert report.path == "tile" and "from the cycle's frame" in report.reason
    assert np.median(fig["envelope_err"]) <= 0.15
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert np.percentile(fig["accel_ratio"], 90) <= 1.3  # no step across the asset's seam


def test_whole_cycles_start_at_the_first_frame_and_a_half_cycle_where_it_swings_fully() -> None:
    rt = importlib.import_module("motioncore.retime")
    t = np.arange(40)
    x = np.vstack([np.sin(2 * np.pi * t / 40), 0.2 * np.cos(4 * np.pi * t / 40)])
    sig = rt._continuous_signals(x, None, 30.0)
    assert rt._likest_start(sig, 40, 80, circular=True) == 0
    # Half a sine cycle keeps its RMS only centred on a zero crossing (the
    # window from frame 10); centred on a crest (from 0, as a fixed start
    # played it) it keeps 0.44 of it.
    first = rt._likest_start(sig, 40, 20, circular=False)
    assert abs(first - 10) <= 1
    assert x[0, first : first + 20].std() >= 0.95 * x[0].std()
    assert x[0, :20].std() <= 0.5 * x[0].std()
