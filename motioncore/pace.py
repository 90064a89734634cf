"""Stride marks: where each gait cycle of a clip whose pace changes begins.

The LCT dilation replicates and skips whole blocks; where one output block
follows another that was not its neighbour in the source, their overlap mixes
the end of one cycle with the start of another. That mix is a pose the input
had only when both are at the same *phase* of the gait. A warp built from a
period track, ``u(t) = ∫ N / P(t) dt``, keeps the block one cycle long on
average, but its phase drifts with every error of ``P(t)``: on the PFNN
stand → jog → run → walk capture the blend then mixed a swing with a stance
(pose novelty 50 at p99).

:func:`stride_marks` instead finds the cycles in the poses themselves: from a
mark ``t_k``, the next mark is where the skeleton's pose and motion (a short
window of frames) come back closest to those at ``t_k``, searched around the
local period of the period track. Each mark is matched to the previous pose,
so errors do not accumulate into a phase drift. :func:`warp_from_marks` makes
the warp piecewise linear between marks, ``u(t_k) = k·N``: every block border
falls at the same phase, and every blend mixes same-phase poses.

Shapes: signals ``[shape=(n_channels, n_frames)]``; marks are fractional frames.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["seam_cost", "seam_costs", "seam_features", "stride_marks", "warp_from_marks"]

# A stride lasts between these (seconds): a fast run's is about 0.6 s, a slow walk's 1.6 s.
_STRIDE_S = (0.3, 2.5)
# The window compared around each mark (seconds each side).
_WINDOW_S = 0.1
# A dip of the match cost counts when it comes within this share of the way
# from the cost's mean down to its deepest (two strides match about as well
# as one; a step, the legs swapped, clearly worse).
_DIP_SHARE = 0.5
# A cycle is looked for up to this many of the period track's local periods.
_PRIOR_REACH = 1.6
# The search must reach this many local periods past a mark, or the clip ends there.
_END_REACH = 1.3
# Rows whose spread is below this share of the median spread are left out
# (their noise, scaled up, would decide the match).
_FLAT_SHARE = 0.1
# A frame whose step (the compared rows' distance to the next frame) is over
# this many times the median step is a capture glitch (PFNN Flat09's frames
# 1504→1505: 15×; an ordinary stride's sharpest step is under 5×).
_GLITCH_STEP = 10.0


def _features(x: np.ndarray, rows: np.ndarray | None) -> np.ndarray:
    """The rows compared, about their means. ``rows`` (the joints' rotations,
    all in one unit) are compared as they are, so the joints that move most
    (the legs, whose left/right alternation tells a stride from a step) weigh
    most; without them every row that moves counts over its own spread."""
    if rows is not None and len(rows):
        sel = x[rows]
        return sel - sel.mean(axis=1, keepdims=True)
    spread = x.std(axis=1)
    moving = spread > _FLAT_SHARE * max(float(np.median(spread)), 1e-12)
    sel = x[moving]
    return (sel - sel.mean(axis=1, keepdims=True)) / spread[moving][:, None]


def _match_costs(f: np.ndarray, t: int, lags: np.ndarray, w: int) -> np.ndarray:
    """Mean squared distance between the window ``t − w … t + w`` and the same
    window ``lag`` frames later, for each lag (all windows inside the clip)."""
    offsets = np.arange(-w, w + 1)
    ref = f[:, t + offsets]  # (c, 2w + 1)
    later = f[:, (t + offsets)[None, :] + lags[:, None]]  # (c, n_lags, 2w + 1)
    d = later - ref[:, None, :]
    return np.einsum("cij,cij->i", d, d) / (f.shape[0] * offsets.size)


def _next_mark(f: np.ndarray, t: int, lo: int, hi: int, w: int, prior: float | None,
               last: float | None = None) -> float | None:
    """The lag (frames, sub-frame) from ``t`` to the next frame at the same
    phase: among lags lo … hi, the dips of the match cost nearly as deep as
    its deepest (``_DIP_SHARE``), and of those the nearest to ``prior`` (the
    period track's local period; None: the first); None past the clip's end
    (within ``_END_REACH`` of ``prior``, else of the ``last`` lag)."""
    top = min(hi, f.shape[1] - 1 - w - t)
    expected = prior if prior is not None else last
    if top < lo + 2 or (expected is not None and top < _END_REACH * expected):
        # The clip ends before the next cycle would: no partial cycle is marked.
        return None
    lags = np.arange(lo, top + 1)
    cost = _match_costs(f, t, lags, w)
    inner = (cost[1:-1] <= cost[:-2]) & (cost[1:-1] <= cost[2:])
    dips = np.flatnonzero(inner) + 1
    if dips.size == 0:
        # Nothing comes back (a stand drifting, a turn): one local period on,
        # or the best match where there is no period to go by.
        if prior is not None:
            return float(np.clip(prior, lo, top))
        return float(lags[np.argmin(cost)])
    deepest = float(cost[dips].min())
    reach = deepest + (1.0 - _DIP_SHARE) * max(float(cost.mean()) - deepest, 0.0)
    good = dips[cost[dips] <= reach]
    if prior is None or not prior > 0:
        i = int(good[0])
    else:
        i = int(good[np.argmin(np.abs(np.log(lags[good] / prior)))])
    a, b, c = cost[i - 1], cost[i], cost[i + 1]
    den = a - 2.0 * b + c
    return float(lags[i]) + (0.5 * (a - c) / den if den > 0 else 0.0)


def _glitch_frames(f: np.ndarray) -> np.ndarray:
    """The frames t whose step t → t + 1 is over ``_GLITCH_STEP`` times the
    median step of the rows ``f`` [shape=(c, n_frames)] compares."""
    step = np.sqrt(np.square(np.diff(f, axis=1)).sum(axis=0))
    return np.flatnonzero(step > _GLITCH_STEP * max(float(np.median(step)), 1e-12))


def _off_glitches(marks: np.ndarray, glitches: np.ndarray, w: int) -> np.ndarray:
    """``marks`` without the inner ones that a capture glitch placed: the mark's
    window (``t − w … t + w``, the frames matched to place it) holds or ends on
    a glitch step, and its two intervals joined are nearer (log) the stride
    either side of them (the geometric mean of the neighbouring intervals) than
    the farther of the two is. Flat09's 160 and 54 frames around its frame-1504
    glitch, among 222 and 197, become 214; NewCaptures10's 134 and 135 beside a
    glitch, among 129 and 58, stay (joined they would be a double stride)."""
    marks = marks.copy()
    k = 1
    while k < marks.size - 1 and marks.size > 3:
        t = int(round(marks[k]))
        g = np.searchsorted(glitches, t - w)
        d = np.diff(marks)
        outer = [d[i] for i in (k - 2, k + 1) if 0 <= i < d.size]
        if g < glitches.size and glitches[g] <= t + w and outer:
            ref = math.exp(float(np.mean(np.log(outer))))
            parts = max(abs(math.log(d[k - 1] / ref)), abs(math.log(d[k] / ref)))
            if abs(math.log((d[k - 1] + d[k]) / ref)) < parts:
                marks = np.delete(marks, k)
                continue
        k += 1
    return marks


def stride_marks(x: np.ndarray, fps: float, *, rows: np.ndarray | None = None,
                 period_at: np.ndarray | None = None) -> np.ndarray | None:
    """The frames where successive gait cycles start at the same phase.

    x : np.ndarray [shape=(n_channels, n_frames)], continuous signals
    fps : float, frames per second (a stride lasts 0.3–2.5 s)
    rows : the rows compared (a skeleton's joint rotations, one unit); None: every
        row that moves, each over its spread
    period_at : np.ndarray [shape=(n_frames,)], the period track's local period
        (frames), or None: of the dips deep enough, the one nearest it is taken
        (the track has dropped the multiples of a stride; a dip is the pose
        coming back, so a track that locked on a step finds no dip there)

    From the first frame a window fits, each next mark is a dip of the match
    cost (:func:`_match_costs`) nearly as deep as the deepest (the nearest
    to the local period, or the first), searched up to ``_PRIOR_REACH`` local
    periods on; where nothing comes back (no dip), one local period on.
    An inner mark whose window holds a capture glitch is dropped
    (:func:`_off_glitches`).
    Returns the marks (fractional frames, increasing, at least three) or None.
    """
    f = _features(x, rows)
    if f.shape[0] == 0:
        return None
    w = max(2, int(round(_WINDOW_S * fps)))
    lo = max(2, int(round(_STRIDE_S[0] * fps)))
    hi = int(round(_STRIDE_S[1] * fps))
    marks = [float(w)]
    while True:
        t = int(round(marks[-1]))
        prior = None if period_at is None else float(period_at[min(t, len(period_at) - 1)])
        # No cycle longer than _PRIOR_REACH local periods: where nothing repeats
        # (a stand), any lag matches about as well, and a long block would be
        # kept whole where the output is shorter than the clip.
        top = hi if prior is None else max(lo + 3, min(hi, int(_PRIOR_REACH * prior)))
        lag = _next_mark(f, t, lo, top, w, prior,
                         marks[-1] - marks[-2] if len(marks) > 1 else None)
        if lag is None:
            break
        marks.append(marks[-1] + lag)
    if len(marks) < 3:
        return None
    return _off_glitches(np.array(marks), _glitch_frames(f), w)


def warp_from_marks(marks: np.ndarray, n_frames: int, n_block: int) -> np.ndarray:
    """u at each frame [shape=(n_frames,)], ``u(marks[k]) = u(marks[0]) + k·N``,
    linear between marks, continued past the first and last at their cycles'
    rates, shifted so that ``u(0) = 0``."""
    k = np.arange(marks.size, dtype=np.float64) * n_block
    t = np.arange(n_frames, dtype=np.float64)
    u = np.interp(t, marks, k)
    before, after = t < marks[0], t > marks[-1]
    u[before] = (t[before] - marks[0]) * (n_block / (marks[1] - marks[0]))
    u[after] = k[-1] + (t[after] - marks[-1]) * (n_block / (marks[-1] - marks[-2]))
    return u - u[0]


def seam_features(x: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """The rows :func:`seam_cost` compares (about their means; see
    :func:`stride_marks`): made once, passed as ``features=`` to many seam tests."""
    return _features(x, rows)


def seam_cost(x: np.ndarray, a: int, b: int, fps: float, *, rows: np.ndarray | None = None,
              features: np.ndarray | None = None) -> float | None:
    """How far the pose and motion around frame ``b`` are from those around
    ``a`` (the window of :func:`stride_marks`, the same rows): the cost of
    playing ``b`` where ``a`` was, a loop's seam. None when a window does not fit."""
    cost = float(seam_costs(x, np.array([a]), b - a, fps, rows=rows, features=features)[0])
    return None if math.isnan(cost) else cost


def seam_costs(x: np.ndarray, starts: np.ndarray, lag: int, fps: float, *,
               rows: np.ndarray | None = None, features: np.ndarray | None = None) -> np.ndarray:
    """:func:`seam_cost` ``(x, a, a + lag)`` for every ``a`` in ``starts`` at
    once [shape=starts.shape]; NaN where a window does not fit. ``features``:
    :func:`seam_features` ``(x, rows)``, made once by the caller.

    The windows of neighbouring starts share all but one frame pair: the
    squared distance ``D(t)`` between frames ``t`` and ``t + lag`` is made once
    per frame of the span the starts cover, and each start's cost is the sum
    of ``D`` over its window (:func:`_window_sums`), where forming every
    window's differences apart cost ``2w + 1`` times as much (the short-clip
    cycle search: 2.4 s of a PFNN take's first short loop).
    """
    f = _features(x, rows) if features is None else features
    w = max(2, int(round(_WINDOW_S * fps)))
    a = np.asarray(starts, dtype=np.intp)
    out = np.full(a.shape, np.nan)
    fits = (a - w >= 0) & (a + lag + w < x.shape[1])
    if f.shape[0] == 0 or lag <= 0 or not fits.any():
        return out
    inside = a[fits]
    first, last = int(inside.min()) - w, int(inside.max()) + w  # frames t whose D is read
    d = f[:, first + lag : last + lag + 1] - f[:, first : last + 1]
    sums = _window_sums(np.square(d).sum(axis=0), 2 * w + 1)  # sums[i]: the window from first + i
    out[fits] = sums[inside - w - first] / (f.shape[0] * (2 * w + 1))
    return out


def _window_sums(v: np.ndarray, width: int) -> np.ndarray:
    """``out[i] = v[i : i + width].sum()`` for every window inside ``v``
    [shape=(v.size − width + 1,)], in about log2(width) passes: sums of 1, 2,
    4, … entries are doubled, and each window is the sum of those its width's
    binary digits name. Every window is summed by the same tree, so equal
    windows give equal sums, and (``v ≥ 0``) each sum is within a few
    rounding steps of the exact one (a running sum's differences are not:
    they cancel down to a small window from the whole clip's total)."""
    n_out = v.size - width + 1
    out = np.zeros(n_out)
    block, size, offset = v, 1, 0  # block[j] = v[j : j + size].sum()
    while True:
        if width & size:
            out += block[offset : offset + n_out]
            offset += size
        if 2 * size > width:
            return out
        block = block[: block.size - size] + block[size:]
        size *= 2
