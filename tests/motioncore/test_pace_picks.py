"""A compression of a clip whose cycles vary in length (issue 12, the PFNN
stand → jog → run → walk at ×0.5): the blocks kept carry each stretch's share
of time, and where two blocks that were not neighbours meet the fade is short
and still a convex mix."""

from __future__ import annotations

import importlib

import numpy as np

rt = importlib.import_module("motioncore.retime")


def _sections() -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Block starts (frames) of three stretches: 6 blocks of 110, 20 of 40, 5 of 220."""
    lasts = np.array([110.0] * 6 + [40.0] * 20 + [220.0] * 5)
    starts = np.concatenate([[0.0], np.cumsum(lasts)])
    return starts, [(0, 6), (6, 26), (26, 31)]


def test_compressing_keeps_each_stretchs_share_of_time() -> None:
    starts, sections = _sections()
    n_frames = float(starts[-1])
    n_out = int(0.5 * n_frames)
    picks = rt._even_picks(starts, 1, len(starts) - 2, 0, float(starts[1]), n_out)
    assert picks is not None and np.all(np.diff(picks) > 0)
    kept = np.zeros(len(starts) - 1, dtype=bool)
    kept[0] = True  # block 0 is always played
    kept[picks] = True
    lasts = np.diff(starts)
    for lo, hi in sections:
        share = lasts[lo:hi][kept[lo:hi]].sum() / lasts[lo:hi].sum()
        # within one of the stretch's blocks of a half (every k-th block by
        # count gives the 40-frame run far more than half its time)
        assert abs(share - 0.5) <= lasts[lo:hi].max() / lasts[lo:hi].sum() + 1e-9, (lo, share)
    played = lasts[0] + lasts[picks[:-1]].sum() + 0.5 * lasts[picks[-1]]
    assert played > n_out + 1.0  # it reaches the output's end


def test_compressing_cannot_reach_the_end_gives_none() -> None:
    starts, _ = _sections()
    assert rt._even_picks(starts, 1, 3, 0, float(starts[1]), int(starts[-1])) is None


def test_short_fades_only_where_blocks_jump_and_still_sum_to_one() -> None:
    n_block, m = 64, 32
    ext = n_block + 2 * m
    positions = np.array([0.0, 1.0, 3.0, 4.0, 4.0, 5.0])
    bell = np.sin(np.pi * (np.arange(2 * m) + 0.5) / (4 * m))
    weight = np.ones((positions.size, ext))
    weight[1:, : 2 * m] = bell * bell
    weight[:-1, ext - 2 * m:] = bell[::-1] ** 2
    before = weight.copy()
    rt._short_jump_fades(weight, positions, n_block, m)
    jumps = [1, 3]  # 1 → 3 and 4 → 4 are not neighbours; 0 → 1, 3 → 4, 4 → 5 are
    for j in range(positions.size - 1):
        total = weight[j, n_block:] + weight[j + 1, : 2 * m]
        np.testing.assert_allclose(total, 1.0, atol=1e-12)
        changed = not np.allclose(weight[j, n_block:], before[j, n_block:])
        assert changed == (j in jumps), j
        if j in jumps:
            fading = (weight[j, n_block:] > 1e-12) & (weight[j, n_block:] < 1 - 1e-12)
            assert fading.sum() < 2 * m  # a shorter fade, about the border
            assert np.all(np.diff(weight[j, n_block:]) <= 1e-12)  # monotone
