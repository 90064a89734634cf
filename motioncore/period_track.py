"""The period track: the local fundamental over a sliding window.

For clips whose pace changes (stand → jog → run), one :class:`TrackPoint` per
window centre, periods in frames.

Two tracks:

- the *adaptive* track (the default, :func:`_adaptive_track`): windows of
  about ``_WINDOW_CYCLES`` local periods, the period at each window picked
  among the group autocorrelation's maxima by a ridge through all windows
  (:func:`_ridge`) that pays for every change of period, after dropping the
  maxima that are multiples of an about-as-good shorter one (two strides
  correlate about as well as one; a step, half a stride, does not, because the
  legs alternate). It runs twice: once on windows sized from the whole clip,
  then on windows sized from that first track's local period.
- the *fixed* track (:func:`_fixed_track`), when the caller gives
  ``track_window_frames``: every window that long, each window's period the
  whole-clip estimator's.

Why, and what was measured: ``docs/notes/cycles.md`` and ``bench/period_track.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal

from .autocorrelation import _MIN_PROMINENCE, _group_ac, _json_float, _parabolic, _spectra
from .cycle_weights import _analyse_group, _periodicity, _weights

__all__ = ["TrackPoint"]


@dataclass(frozen=True)
class TrackPoint:
    """One point of the period track: the window centred on ``frame``."""

    frame: int
    period_frames: float
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": int(self.frame),
            "period_frames": _json_float(self.period_frames),
            "confidence": float(self.confidence),
        }


def _track(
    data: np.ndarray,
    names: tuple[str, ...],
    fps: float,
    period_frames: float,
    cyclic: bool,
    window_frames: int | None,
    min_lag: float,
    max_lag: float | None,
) -> tuple[TrackPoint, ...]:
    """The period track of ``data`` [shape=(n_channels, n_frames)]: the adaptive
    one, or the fixed one when ``window_frames`` is given."""
    if window_frames is not None:
        return _fixed_track(data, names, window_frames, min_lag, max_lag)
    return _adaptive_track(data, names, fps, period_frames, cyclic, min_lag, max_lag)


def _fixed_track(
    data: np.ndarray, names: tuple[str, ...], window_frames: int, min_lag: float,
    max_lag: float | None,
) -> tuple[TrackPoint, ...]:
    """Windows of ``window_frames``, hop a quarter window, each estimated as a whole clip."""
    n_frames = data.shape[1]
    window_frames = int(min(window_frames, n_frames))
    if window_frames < 4:
        return ()
    hop = max(1, window_frames // 4)
    starts = list(range(0, n_frames - window_frames + 1, hop))
    if starts[-1] != n_frames - window_frames:
        starts.append(n_frames - window_frames)
    window_max = window_frames / 2.0 if max_lag is None else min(max_lag, window_frames / 2.0)
    points = []
    for start in starts:
        segment = data[:, start : start + window_frames]
        sp = _spectra(segment, names)
        periodicity = _periodicity(sp, min_lag, window_max)
        est, _ = _analyse_group(
            sp, names, periodicity, None, min_lag=min_lag, max_lag=window_max
        )
        centre = start + (window_frames - 1) // 2
        points.append(TrackPoint(int(centre), est.period_frames, est.confidence))
    return tuple(points)


# Window lengths tried at every centre (seconds, a geometric ladder): a
# window sees a period when it spans _MIN_CYCLES to _MAX_CYCLES of it, so each
# local period is judged on a window of about 2.5–4.5 of its own cycles (near
# half a window, the unbiased correlation divides by a small overlap and
# chance maxima reach 0.9). A clip shorter than that is one window, searched
# up to half its length, as the whole-clip estimate is.
_SCALES_S = (1.5, 2.25, 3.4, 4.5)
_MIN_CYCLES = 2.5
_MAX_CYCLES = 4.5
# Track points this far apart (seconds); each scale's windows a sixth of their length apart.
_HOP_S = 0.25
_WINDOW_HOPS = 4
# A maximum is a multiple of a shorter one (k = 2, 3) when that one
# correlates within this of it.
_MULTIPLE_SLACK = 0.15
# Two maxima from different scales within this (relative) are one.
_SAME_PERIOD = 0.05
# The ridge pays this per unit of |log(period ratio)| between neighbouring
# points (an octave jump costs 0.69 × this, in units of correlation).
_RIDGE_COST = 1.0


def _adaptive_track(
    data: np.ndarray, names: tuple[str, ...], fps: float, period_frames: float, cyclic: bool,
    min_lag: float, max_lag: float | None,
) -> tuple[TrackPoint, ...]:
    """Candidates from every window length in ``_SCALES_S`` whose span holds
    ``_MIN_CYCLES`` to ``_MAX_CYCLES`` of them, pooled per track point, multiples
    dropped, and the ridge through the points (:func:`_ridge`).

    ``period_frames`` and ``cyclic`` (the whole clip's estimate) are not used:
    a clip whose pace changes is what the track is for.
    """
    n_frames = data.shape[1]
    hop = max(1, int(round(_HOP_S * fps)))
    frames = np.arange(0, n_frames, hop, dtype=np.float64)
    if n_frames < 8:
        return ()
    pooled: list[list[tuple[float, float]]] = [[] for _ in frames]
    for scale in _SCALES_S:
        w = int(round(scale * fps))
        if w > n_frames and scale != _SCALES_S[0]:
            w_prev = int(round(_SCALES_S[_SCALES_S.index(scale) - 1] * fps))
            if w_prev >= n_frames:
                break
        w = int(min(w, n_frames))
        if w < 8:
            continue
        lo = max(min_lag, w / _MAX_CYCLES)
        hi = w / (2.0 if w == n_frames else _MIN_CYCLES)
        hi = hi if max_lag is None else min(max_lag, hi)
        if hi < lo:
            continue
        step = max(1, w // _WINDOW_HOPS)
        starts = np.unique(np.minimum(np.arange(0, max(1, n_frames - w + 1) + step, step),
                                      n_frames - w))
        centres = starts + (w - 1) / 2.0
        # Multiples are judged within one window (one scale): a short window
        # holds a step, half a stride, that a longer one sees beside the stride.
        found = [_without_multiples(_window_candidates(data[:, a : a + w], names, lo, hi))
                 for a in starts]
        nearest = np.abs(frames[:, None] - centres[None, :]).argmin(axis=1)
        for i, j in enumerate(nearest):
            pooled[i].extend(found[j])
    candidates = [_merged(c) for c in pooled]
    chosen = _ridge(candidates)
    return tuple(
        TrackPoint(int(f), *(cands[k] if k >= 0 else (float("nan"), 0.0)))
        for f, cands, k in zip(frames, candidates, chosen))


def _merged(cands: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Candidates within _SAME_PERIOD of one another (the same maximum seen at two scales): the higher."""
    out: list[tuple[float, float]] = []
    for lag, h in sorted(cands, key=lambda c: -c[1]):
        if all(abs(math.log(lag / other)) > _SAME_PERIOD for other, _ in out):
            out.append((lag, h))
    return sorted(out)


def _without_multiples(cands: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop a maximum near 2× or 3× a shorter one that correlates within
    _MULTIPLE_SLACK of it: two strides correlate about as well as one, while a
    step (half a stride) correlates clearly worse, the legs alternating."""
    return [(lag, h) for lag, h in cands
            if not any(abs(lag / other - k) <= 0.1 * k and ho >= h - _MULTIPLE_SLACK
                       for other, ho in cands if other < lag for k in (2, 3))]


def _window_candidates(
    segment: np.ndarray, names: tuple[str, ...], min_lag: float, max_lag: float
) -> list[tuple[float, float]]:
    """(period_frames, correlation) of the group autocorrelation's maxima in one
    window, between ``min_lag`` and ``max_lag``."""
    sp = _spectra(segment, names)
    weights = _weights(sp.spread, names, sp.energy, _periodicity(sp, min_lag, max_lag))
    n = sp.n_frames
    if n < 4 or not weights.sum() > 0:
        return []
    a = _group_ac(sp, weights)
    if not a[0] > 0:
        return []
    usable = int(min(n - 1, max(2, math.floor(0.75 * n))))
    c = a[: usable + 1] / np.maximum(sp.window_ac[: usable + 1], max(sp.window_ac[usable], 1e-12))
    hi = int(min(usable, math.floor(max_lag)))
    lo = int(max(1, math.ceil(min_lag)))
    peaks, _ = scipy.signal.find_peaks(c, prominence=_MIN_PROMINENCE)
    peaks = peaks[(peaks >= lo) & (peaks <= hi) & (c[peaks] > 0)]
    return [(lag, min(1.0, height)) for lag, height in (_parabolic(c, int(i)) for i in peaks)]


def _ridge(candidates: list[list[tuple[float, float]]]) -> list[int]:
    """The index of the chosen candidate in each window (−1: none), by dynamic
    programming: the path through the windows' candidates that maximises the
    summed correlation minus ``_RIDGE_COST`` per unit of |log period ratio|
    between neighbouring windows. A window without candidates breaks the path."""
    chosen = [-1] * len(candidates)
    i = 0
    while i < len(candidates):
        if not candidates[i]:
            i += 1
            continue
        j = i
        while j < len(candidates) and candidates[j]:
            j += 1
        run = candidates[i:j]
        score = np.array([h for _, h in run[0]])
        back: list[np.ndarray] = []
        for prev, cur in zip(run[:-1], run[1:]):
            lp = np.log([p for p, _ in prev])
            lc = np.log([p for p, _ in cur])
            total = score[None, :] - _RIDGE_COST * np.abs(lc[:, None] - lp[None, :])
            back.append(np.argmax(total, axis=1))
            score = total.max(axis=1) + np.array([h for _, h in cur])
        k = int(np.argmax(score))
        for t in range(j - 1, i - 1, -1):
            chosen[t] = k
            if t > i:
                k = int(back[t - i - 1][k])
        i = j
    return chosen
