"""Stretching a clip whose pace varies (issue 12, the PFNN clips at ×2 and
×3.3): every block is shown, in order, each repeated as a time share at the
factor says, then the repeats are changed one at a time while the root's
speed and turning, as the yardstick reads them, come nearer the clip's."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import retime
from motioncore.kinematics import hip_joints
from motioncore.pose_quality import pose_clip, pose_figures

rt = importlib.import_module("motioncore.retime")

FPS = 120.0


def _paced_clip() -> tuple[np.ndarray, np.ndarray]:
    """Block starts of cycles of 80–120 frames, and root rates: fast strides
    (speed 3) in the long blocks, slow ones (speed 1) in the short ones, and
    a slow last block (a walk after a run, as PFNN Flat09 ends)."""
    lengths = np.array([100, 100, 80, 120, 80, 120, 110, 90, 80, 120, 100, 100, 120, 100])
    starts = np.concatenate([[0.0], np.cumsum(lengths)]).astype(np.float64)
    n = int(starts[-1])
    block = np.searchsorted(starts, np.arange(n), side="right") - 1
    speed = np.where(lengths[block] >= 110, 3.0, 1.0)
    speed[block == len(lengths) - 3] = 0.5  # the last interior block
    rates = np.stack([speed, np.zeros(n), np.full(n, FPS), np.zeros(n)])
    return starts, rates


def _shows(starts: np.ndarray, rates: np.ndarray, n_out: int):
    """What _open_plan_own_cadence judges picks by, with head [0] and the
    interior blocks 1 … len − 3 (its ``shows``)."""
    s = n_out / starts[-1]
    last = len(starts) - 3
    clip = rt._clip_rates(rates)
    i = np.arange(n_out, dtype=np.float64)
    step = float(np.median(np.diff(starts)[1 : last + 1]))

    def shows(picks):
        shown, begin = rt._own_cadence_blocks(starts, [0], picks, 1, last, n_out, s)
        j = np.searchsorted(begin, i, side="right") - 1
        source = starts[shown[j]] + (i - begin[j])
        error = rt._rate_error(rates, source, clip)
        error += rt._STRETCH_MAP_WEIGHT * float(np.abs(source - i / s).mean()) / step
        return error, shown, j, source

    return shows, last


def _errors(shows):
    """The batched scorer _stretched takes (choices → their errors)."""
    return lambda picks: [shows(p)[0] for p in picks]


def _speed_ratio(rates: np.ndarray, source: np.ndarray) -> float:
    shown = np.clip(np.round(source).astype(np.intp), 0, rates.shape[1] - 1)
    return float(rates[0, shown].mean() / rates[0].mean())


def test_the_time_share_with_repeats_shows_every_block_in_order_on_the_factors_map() -> None:
    starts, _ = _paced_clip()
    last = len(starts) - 3
    for s in (2.0, 3.3):
        picks = rt._time_share(starts, 1, last, float(starts[1]), s, repeats=True)
        assert np.array_equal(np.unique(picks), np.arange(1, last + 1))  # each block, at least once
        assert np.all(np.diff(picks) >= 0)  # in order
        # after each block the output's end is within half a block of s times the source's
        lasts = np.diff(starts)
        ends = starts[1] + np.cumsum(lasts[picks])
        final = np.flatnonzero(np.diff(np.append(picks, -1)) != 0)  # the last repeat of each block
        gaps = np.abs(ends[final] - s * starts[picks[final] + 1])
        assert gaps[1:].max() <= 0.5 * lasts.max() + 1e-9
    # without repeats it is the compression's share: each block at most once
    once = rt._time_share(starts, 1, last, float(starts[1]), 0.5)
    assert np.all(np.diff(once) > 0)


def test_a_stretch_ends_in_the_first_half_of_the_block_after_the_last_interior_one() -> None:
    starts, _ = _paced_clip()
    last, lasts = len(starts) - 3, np.diff(starts)
    for s in (2.0, 3.3):
        n_out = int(s * starts[-1])
        body = rt._stretch_picks(starts, 1, last, float(starts[1]), n_out, s)
        for cut in (0, 3):  # as the time share left it, or three picks short
            picks = rt._ended(body[: body.size - cut], lasts, float(starts[1]), n_out, [last + 1])
            assert picks[-1] == last + 1 and np.count_nonzero(picks == last + 1) == 1
            begin = starts[1] + lasts[picks[:-1]].sum()  # where the clip's own end begins
            assert begin + 0.5 * lasts[last + 1] > n_out + 1.0  # the output ends in its first half
            assert begin - 0.5 * lasts[picks[-2]] <= n_out + 1.0  # and would not without it
            assert np.array_equal(picks[: body.size - cut], body[: body.size - cut])
            assert np.all(picks[body.size - cut : -1] == picks[-2])  # only the last block repeated


def test_refined_repeats_bring_the_speed_back_where_the_time_share_misses_it() -> None:
    starts, rates = _paced_clip()
    for s in (2.0, 3.3):
        n_out = int(round(s * starts[-1]))
        shows, last = _shows(starts, rates, n_out)
        nearest = shows(None)  # the block that starts nearest t / s, alone
        got = shows(rt._stretched(_errors(shows), starts, 1, last, float(starts[1]), n_out, s,
                                  float(np.median(np.diff(starts)[1 : last + 1]))))
        assert got[0] < nearest[0]
        assert abs(_speed_ratio(rates, got[3]) - 1.0) <= 0.02
        shown = got[1]
        # every block shown, in order, and the clip's own end last
        assert np.array_equal(np.unique(shown[1:]), np.arange(1, last + 2))
        assert np.all(np.diff(shown) >= 0) and np.count_nonzero(shown == last + 1) == 1
        # the slow last block is shown fewer times than the nearest start shows it
        assert np.count_nonzero(shown == last) < np.count_nonzero(nearest[1] == last)


def test_refined_repeats_move_one_repeat_at_a_time_and_keep_every_block() -> None:
    lengths = np.array([1.0, 2.0, 1.0, 2.0, 1.0])
    target = 1.6

    def error_of(p: np.ndarray) -> float:  # how far the mean length shown is from target
        return abs(float(lengths[p - 1].mean()) - target)

    def errors_of(picks: list[np.ndarray]) -> list[float]:
        return [error_of(p) for p in picks]

    start = np.repeat(np.arange(1, 6), 2)
    refined = rt._refined_repeats(start, errors_of, 1, 5)
    assert error_of(refined) <= error_of(start) - rt._STRETCH_GAIN
    assert np.array_equal(np.unique(refined), np.arange(1, 6))  # every block at least once
    assert np.all(np.diff(refined) >= 0)
    assert np.array_equal(rt._refined_repeats(refined, errors_of, 1, 5), refined)  # nothing left


@pytest.mark.parametrize(("name", "factor"), [("pfnn_LocomotionFlat09_000_jog_run_walk", 2.0),
                                              ("pfnn_LocomotionFlat09_000_jog_run_walk", 3.3),
                                              ("pfnn_NewCaptures10_000_walk", 2.0)])
def test_corpus_stretch_keeps_speed_and_turning(name: str, factor: float) -> None:
    """Flat09 ×3.3 showed its slow last walk block 7 times and never the
    clip's last frames: root speed 0.956."""
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion(name)
    result = retime(motion, factor=factor)
    assert "matched pose to pose" in " ".join(result.report.notes)
    x, y = pose_clip(motion), pose_clip(motion, result.data)
    fig = pose_figures(x, y, factor, with_novelty=False)
    assert abs(fig["root_speed_ratio"] - 1.0) <= 0.03
    assert abs(fig["turn_rate_ratio"] - 1.0) <= 0.05
    assert fig["foot_slide_ratio"] <= 2.0


def test_corpus_stretch_ends_on_the_clips_own_last_frames() -> None:
    """Whole-file PFNN Flat04 ×2: the held pose after its capture reset
    (clip_ends) follows the stretched jog; ended a block and a half short of
    the clip's end, the stretch met it with another jump (jump p90 1.81).
    Repeating every stride's turn, it jogged out of the input's box."""
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion("pfnn_LocomotionFlat04_000_jog")
    result = retime(motion, factor=2.0)
    assert "held pose" in result.report.notes[0]
    x, y = pose_clip(motion), pose_clip(motion, result.data)
    fig = pose_figures(x, y, 2.0, with_novelty=False)
    assert np.percentile(fig["jump_ratio"], 90) <= 1.3
    # and its route stays about the 30 × 60 box the input jogs in (it went 175 units out)
    def pelvis(clip):
        left, right = hip_joints(clip.kin)
        return 0.5 * (clip.kin.positions[:, left] + clip.kin.positions[:, right])[:, [0, 2]]

    p_in, p_out = pelvis(x), pelvis(y)
    outside = np.maximum(np.maximum(p_in.min(axis=0) - p_out, p_out - p_in.max(axis=0)), 0.0)
    assert outside.max() <= 60.0


def _walked(side: np.ndarray, fwd: np.ndarray, turn: np.ndarray, start: float) -> np.ndarray:
    """The ground path frame by frame, as from_pose_signals lays it."""
    mid = start + np.cumsum(turn) - 0.5 * turn
    c, s = np.cos(mid), np.sin(mid)
    return np.cumsum(np.stack([c * side + s * fwd, c * fwd - s * side], axis=1), axis=0)


def test_the_route_error_reads_the_path_the_shown_frames_walk() -> None:
    rng = np.random.default_rng(7)
    n = 1200
    side = rng.normal(0.0, 0.05, n)
    fwd = 0.3 + 0.1 * np.sin(np.arange(n) / 40.0)
    turn = np.radians(np.where((np.arange(n) // 150) % 2 == 0, 0.6, -0.4))
    route = rt._route_of(side, fwd, turn, 0.3)
    assert route is not None
    world = _walked(side, fwd, turn, 0.3)
    # the input walks its own path (within the grid's rounding: 1/48 of the path's radius)
    assert rt._route_error(route, np.arange(n, dtype=np.float64)) < 1.0 / rt._ROUTE_CELLS
    # repeats, a skip and the clamped ends, as a stretch's blocks lay them
    source = np.concatenate([np.arange(-4, 300), np.arange(150, 450), np.arange(150, 300),
                             np.arange(600, 1200), np.arange(1100, 1210)]) + 0.2
    shown = np.clip(np.round(source).astype(np.intp), 0, n - 1)
    path = _walked(side[shown], fwd[shown], turn[shown], 0.3)[:: rt._ROUTE_STEP]
    nearest = np.sqrt(((path[:, None] - world[None, :: rt._ROUTE_STEP]) ** 2).sum(-1)).min(axis=1)
    # (read on a distance grid of 1/48 of the path's radius)
    assert rt._route_error(route, source) == pytest.approx(nearest.mean() / route.scale, rel=0.03)
    assert rt._route_error(route, source) > 0.1
    assert rt._route_of(np.zeros(n), np.zeros(n), turn, 0.0) is None  # turning on the spot: no route


def test_choices_scored_at_once_get_the_floats_each_gets_alone() -> None:
    """_rate_errors/_route_errors score a stretch's options as rows: each row's
    error is the one it gets scored alone, bit for bit, whatever its
    neighbours' runs (rows of 1 to 40 runs share one padded layout)."""
    rng = np.random.default_rng(3)
    n = 1200
    side, fwd = rng.normal(0.0, 0.05, n), 0.3 + 0.1 * np.sin(np.arange(n) / 40.0)
    turn = np.radians(np.where((np.arange(n) // 150) % 2 == 0, 0.6, -0.4))
    route = rt._route_of(side, fwd, turn, 0.3)
    rates = np.stack([np.hypot(side, fwd) * FPS, np.degrees(turn) * FPS, np.full(n, FPS),
                      rng.normal(0.0, 2.0, n)])
    clip = rt._clip_rates(rates)
    n_out = 2500
    rows = [np.arange(n_out) * (n / n_out) + 0.3]  # one run of frames, each nearly twice
    for runs in (1, 7, 40):
        begin = np.sort(rng.choice(np.arange(1, n_out), runs - 1, replace=False))
        piece = np.diff(np.concatenate([[0], begin, [n_out]]))
        rows.append(np.concatenate([a + np.arange(k) for a, k in
                                    zip(rng.uniform(-5.0, n - 100.0, runs), piece)]))
    sources = np.stack(rows)
    shown = rt._shown_frames(sources, n)
    rate, route_errors = rt._rate_errors(rates, shown, clip), rt._route_errors(route, shown)
    for k, source in enumerate(rows):
        assert rate[k] == rt._rate_error(rates, source, clip)
        assert route_errors[k] == rt._route_error(route, source)
        assert rt._rate_errors(rates, shown[[k, 0]], clip)[0] == rate[k]
        assert rt._route_errors(route, shown[[k, 0]])[0] == route_errors[k]
    assert len(set(route_errors)) == len(rows)  # (rows that differ score differently)
