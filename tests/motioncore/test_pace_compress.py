"""Compressing a clip whose pace and turning vary (issue 12, the PFNN clips
at ×0.5): the blocks kept follow the source's running sums of time, heading
change and travel, turning is predicted as the yardstick reads it (the hips'
heading over a second), and no join is taken whose fade puts a foot through
the floor."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.kinematics import heading
from motioncore.pose_quality import pose_clip, pose_figures

rt = importlib.import_module("motioncore.retime")

FPS = 120.0
BLOCK = 100.0


def _turning_clip(n_blocks: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Block starts of 100-frame cycles, and root rates (speed 1, a turn of
    60°/s in every odd block, none in the even ones): every other block
    by count shows all of the turning or none of it."""
    starts = np.arange(n_blocks + 1) * BLOCK
    n = int(starts[-1])
    block = (np.arange(n) // int(BLOCK)).astype(int)
    turn = np.where(block % 2 == 1, 60.0, 0.0)
    rates = np.stack([np.ones(n), turn, np.full(n, FPS), np.zeros(n)])
    return starts, rates


def _shown_source(starts: np.ndarray, picks: np.ndarray | None, last: int, n_out: int
                  ) -> np.ndarray:
    """The source frame time of each output frame (as _open_plan_own_cadence lays them)."""
    s = n_out / starts[-1]
    shown, begin = rt._own_cadence_blocks(starts, [0], picks, 1, last, n_out, s)
    i = np.arange(n_out, dtype=np.float64)
    j = np.searchsorted(begin, i, side="right") - 1
    return starts[shown[j]] + (i - begin[j])


def test_turning_is_read_over_whole_seconds_as_the_yardstick_does() -> None:
    rng = np.random.default_rng(4)
    heading = np.cumsum(rng.normal(0.2, 1.0, 900))
    k = int(FPS)
    smooth = np.convolve(heading, np.ones(k) / k, mode="valid")  # the yardstick's 1-s mean
    assert rt._turning(heading, FPS) == pytest.approx(np.abs(np.diff(smooth)).mean(), rel=1e-12)
    assert rt._turning(0.5 * np.arange(900.0), FPS) == pytest.approx(0.5, rel=1e-12)
    # a sway of exactly one second turns nowhere, however wide
    sway = 40.0 * np.sin(2 * np.pi * np.arange(900) / FPS)
    assert rt._turning(sway, FPS) < 1e-9


def _heading_lag(picks: np.ndarray, last: int) -> float:
    """The largest gap, over the block borders, between the heading the kept
    blocks turn through and half the source's (degrees)."""
    turn = np.where(np.arange(last + 1) % 2 == 1, 60.0 * BLOCK / FPS, 0.0)
    kept = np.isin(np.arange(last + 1), picks)
    return float(np.abs(np.cumsum(turn * kept)[1:] - 0.5 * np.cumsum(turn)[1:]).max())


def test_running_sums_keep_the_heading_that_every_other_block_loses() -> None:
    starts, rates = _turning_clip()
    last, n_out = len(starts) - 3, int(0.5 * starts[-1])
    per_turn = 60.0 * BLOCK / FPS  # what one turning block turns
    every_other = rt._even_picks(starts, 1, last, 0, float(starts[1]), n_out)
    assert every_other is not None
    picks = rt._running_sum_picks(starts, 1, last, 0, float(starts[1]), n_out, rates,
                                  np.ones((last + 1, last + 1), dtype=bool))
    assert picks
    # every other block by count falls behind by whole stretches of turning
    assert _heading_lag(every_other, last) > 3 * per_turn
    assert _heading_lag(picks[0], last) <= 1.0 * per_turn
    for p in picks:
        assert np.all(np.diff(p) >= 1) and p[0] >= 1 and p[-1] <= last
        # each stretch keeps its share of time: within a block and a half of half
        kept = np.isin(np.arange(p[-1] + 1), p)
        played = BLOCK + np.cumsum(np.where(kept, BLOCK, 0.0))[1:]
        assert np.abs(played - 0.5 * starts[2 : p[-1] + 2]).max() <= 1.5 * BLOCK
    # and the turning it shows, as the yardstick reads it, is the input's
    got = min(rt._rate_error(rates, _shown_source(starts, p, last, n_out)) for p in picks)
    assert got < 0.1


def test_no_join_whose_fade_puts_a_foot_through_the_floor() -> None:
    starts, rates = _turning_clip()
    last, n_out = len(starts) - 3, int(0.5 * starts[-1])

    def dips(ends: np.ndarray, begins: np.ndarray, cycles: np.ndarray) -> np.ndarray:
        # a fade into an odd block (but from its neighbour) dips a foot
        return np.where((begins / BLOCK).round() % 2 == 1, 1.0, 0.0)

    choices, joins = rt._compression_choices(starts, 1, last, 0, float(starts[1]), n_out,
                                             rt._Compression(rates, dips))
    assert choices
    a = np.arange(last)
    assert joins[a, a + 1].all()  # neighbours always join
    even = a[(a % 2 == 0) & (a + 3 <= last)]
    assert not joins[even, even + 3].any()  # into an odd block: refused
    assert joins[even, even + 2].all()  # into an even one: taken
    assert not joins[0, rt._PICK_GAP + 1 :].any()  # too far
    for p in choices:
        for a, b in zip([0, *p[:-1]], p):
            assert b == a + 1 or b % 2 == 0, (a, b)
            assert b - a <= rt._PICK_GAP


@pytest.mark.parametrize("name", ["pfnn_LocomotionFlat09_000_jog_run_walk",
                                  "pfnn_NewCaptures10_000_walk", "pfnn_LocomotionFlat04_000_jog"])
def test_corpus_compression_keeps_speed_turning_route_and_planted_feet(name: str) -> None:
    """×0.5 (turn 1.21 on Flat09 and 0.93 on NewCaptures10 when five time
    maps started early or late were the only choices). Flat04 without the
    pose it holds after its capture reset (a whole-file retime keeps that
    apart: clip_ends)."""
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion(name)
    if name.startswith("pfnn_LocomotionFlat04"):
        motion = motion.with_data(motion.data[:, :-96])
    result = retime(motion, factor=0.5)
    assert "matched pose to pose" in " ".join(result.report.notes)
    x, y = pose_clip(motion), pose_clip(motion, result.data)
    fig = pose_figures(x, y, 0.5, with_novelty=False)
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05
    assert fig["foot_slide_ratio"] <= 2.0
    # the route: it ends facing about where half the clip's turning takes it
    hx, hy = heading(x.kin), heading(y.kin)
    assert abs((hy[-1] - hy[0]) / (0.5 * (hx[-1] - hx[0])) - 1.0) <= 0.2
