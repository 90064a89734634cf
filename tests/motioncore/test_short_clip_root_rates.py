"""A clip too short for LCT blocks repeats one cycle (issue 12): a game then
applies that cycle's root motion again and again. It is the clip's mean over
every whole cycle it holds (under two cycles, over all its frames: every
whole-cycle window then holds the clip's middle), not the chosen cycle's own
(the Xia angry run's strides turn 9.7 to 18.8°/s by the root; the one with the
best seam 16.8–18.0; the clip, first frame to last, 6.63)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from motioncore.retime import cycle_splice
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function

_ANGRY = "xia_angry_13_000_run"


def _rates(n_frames: int, period: float) -> np.ndarray:
    """Rows: forward speed, a joint, a turning rate (deg/s) whose strides turn
    more and more, each swaying with the step."""
    t = np.arange(n_frames, dtype=np.float64)
    w = 2 * np.pi * t / period
    return np.vstack([1.5 + 0.3 * np.sin(2 * w), 20 * np.sin(w + 0.4),
                      -10.0 - 0.002 * t * t + 40 * np.sin(2 * w + 1.0)])


def test_the_mean_over_whole_cycles_reads_no_sway() -> None:
    t = np.arange(70, dtype=np.float64)
    rate = 10.0 + 30.0 * np.sin(2 * np.pi * t / 50 + 0.7)
    got = rt._whole_cycle_means(rate[None, :], 50)
    np.testing.assert_allclose(got, [10.0], rtol=1e-12)
    assert abs(rate.mean() - 10.0) > 1.0  # the plain mean reads the sway's part cycle
    assert rt._whole_cycle_means(rate[None, :], 71) is None


def test_a_repeated_cycle_keeps_the_clips_mean_rates_and_every_other_row() -> None:
    x = _rates(140, 110.0)  # 1.27 cycles
    d = rt._Decision("cycle-splice", "lct", "", None, 110.0, 1.0, True, 1.27,
                     rate_rows=np.array([0, 2]), turn_row=2)
    plain = cycle_splice(x, n_frames_out=400, period_frames=110.0)
    y = plain.copy()
    notes = rt._keep_root_rates(x, y, d, 110)
    want = x.mean(axis=1)  # under two cycles: the clip's mean over all its frames
    np.testing.assert_allclose(rt._whole_cycle_means(y, 110)[[0, 2]], want[[0, 2]], rtol=1e-12)
    # the last cycle, repeated (its fade too), turns otherwise than the clip's strides do
    assert abs(rt._whole_cycle_means(plain, 110)[2] - want[2]) > 0.1
    np.testing.assert_array_equal(y[1], plain[1])
    shift = y - plain
    np.testing.assert_allclose(shift, shift[:, :1] * np.ones((1, 400)), atol=1e-12)  # a constant
    assert len(notes) == 1 and "turning" in notes[0] and "under two 110-frame cycles" in notes[0]


def test_a_clip_of_two_cycles_or_more_carries_its_mean_over_whole_cycles() -> None:
    x = _rates(260, 110.0)  # 2.36 cycles: the whole-cycle windows' starts span a cycle
    d = rt._Decision("cycle-splice", "lct", "", None, 110.0, 1.0, True, 2.36,
                     rate_rows=np.array([0, 2]), turn_row=2)
    y = cycle_splice(x, n_frames_out=600, period_frames=110.0)
    notes = rt._keep_root_rates(x, y, d, 110)
    want = rt._whole_cycle_means(x, 110)
    np.testing.assert_allclose(rt._whole_cycle_means(y, 110)[[0, 2]], want[[0, 2]], rtol=1e-12)
    assert abs(want[2] - x[2].mean()) > 0.1  # not the plain mean
    assert "every whole 110-frame cycle it holds" in notes[0]


def _turning_per_cycle(motion, data: np.ndarray, period: int) -> float:
    """The root's turning (deg/s) over every whole cycle the output holds."""
    sig = rt._continuous_signals(np.asarray(data, dtype=np.float64), motion.channels, motion.fps)
    row = sig.pose.root.rot_row("Y")
    return float(rt._whole_cycle_means(sig.x[row : row + 1], period)[0])


def _clip_turning(motion) -> float:
    """The clip's root turning (deg/s): under two cycles, first frame to last."""
    sig = rt._continuous_signals(np.asarray(motion.data, dtype=np.float64), motion.channels,
                                 motion.fps)
    return float(sig.x[sig.pose.root.rot_row("Y")].mean())


@pytest.mark.corpus
@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_a_short_run_repeated_turns_as_the_clip_does_per_stride(corpus_dir, factor) -> None:
    m = read_corpus_motion(_ANGRY)
    result = retime(m, factor=factor)
    report = result.report
    assert report.path == "cycle-splice"
    period = int(round(report.period_frames))
    # The clip's root turns -6.63°/s first frame to last (-16.0 over its whole
    # strides, all of which hold its middle); the last stride, repeated, -16.84.
    want = _clip_turning(m)
    assert want == pytest.approx(-6.63, abs=0.01)
    assert _turning_per_cycle(m, result.data, period) == pytest.approx(want, rel=0.005)
    assert any("the output's root rates shifted by constants" in note for note in report.notes)
    fig = pose_figures(pose_clip(m), pose_clip(m, result.data), factor, loop=False)
    assert np.median(fig["novelty_rel"]) <= 0.05  # its own poses
    assert fig["foot_slide_ratio"] <= 0.5
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03


@pytest.mark.corpus
def test_a_short_runs_loop_turns_per_cycle_as_the_clip_does(corpus_dir) -> None:
    m = read_corpus_motion(_ANGRY)
    report = retime(m, factor=2.0, loop=True).report
    assert report.path == "tile" and report.loop_period_frames is not None
    per_cycle = report.root_motion["per_cycle"]["turn_deg"]
    # Its cycle is played at the loop's pace, its travel and turn per cycle kept.
    # Before h-xia: 113 frames of the most-turning stride, -18.0°/s; now the
    # clip's -6.63°/s first frame to last.
    seam = int(report.period_frames)
    want = _clip_turning(m)
    assert per_cycle == pytest.approx(want * seam / m.fps, rel=0.01)


@pytest.mark.corpus
@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_an_open_short_runs_turn_per_cycle_is_its_repeated_cycles(corpus_dir, factor) -> None:
    # Open, the output ends in part of a stride: the plain mean reads that
    # part's sway (x2: -7.96 deg per cycle, where every repeated cycle turns
    # -15.07). per_cycle is the mean over the whole cycles the output holds:
    # the loop's per-cycle turn, which repeats the same cycle.
    m = read_corpus_motion(_ANGRY)
    open_report = retime(m, factor=factor).report
    loop_report = retime(m, factor=factor, loop=True).report
    assert open_report.path == "cycle-splice"
    got = open_report.root_motion["per_cycle"]["turn_deg"]
    assert got == pytest.approx(loop_report.root_motion["per_cycle"]["turn_deg"], rel=0.01)


def test_a_long_cycles_search_steps_then_refines(monkeypatch) -> None:
    # A 1.3-cycle clip of 1500-frame cycles (12.5 s at 120 fps): frame by frame
    # the loop's cycle search would try every length within 15% over every start (a
    # 3700-frame cycle took a minute). It steps cycle // 256 frames, then refines within
    # a step of the best, and finds the cycle the full search finds.
    period, fps = 1500, 120.0
    t = np.arange(int(1.3 * period))
    w = 2 * np.pi * t / period
    x = np.vstack([np.sin(w), 0.5 * np.sin(2 * w + 0.3), np.cos(w) + 0.01 * np.sin(37 * w)])
    calls: list[int] = []
    real = rt.seam_costs

    def counting(*args, **kwargs):
        calls.append(len(args[1]))
        return real(*args, **kwargs)

    monkeypatch.setattr(rt, "seam_costs", counting)
    an = rt.prepare_retime(x, fps=fps).analysis
    start, length = rt._short_cycle(an, an.period)
    assert len(calls) < 150  # frame by frame: one call per length, hundreds
    # the full search's answer (every length, every start), for the same cost
    lo = int(np.ceil((1 - rt._SHORT_CYCLE_SLACK) * an.period))
    hi = min(x.shape[1] - 2, int(np.floor((1 + rt._SHORT_CYCLE_SLACK) * an.period)))
    full = rt._best_seam(an, range(lo, hi + 1), 1, (np.inf, 0, 0))
    stepped = rt._best_seam(an, range(length, length + 1), 1, (np.inf, 0, 0),
                            around=(start, start))
    assert stepped[0] <= full[0] * 1.05 + 1e-12
