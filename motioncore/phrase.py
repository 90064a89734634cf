"""A clip that repeats itself: a game asset exported as its loop played twice.

The Mixamo circle walk is one 376-frame phrase of five strides, each bending
differently, played twice. Cyclified stride by stride, its one-stride blocks
repeat each stride in place (A A B B …): every fade mixes two different
strides (pose novelty p99 1.8) and the root's rates, read in that order, bend
the path off the input's circle. :func:`repeat_lag` finds the phrase, so the
retime can lay whole phrases end to end; :func:`repeat_end` says where an open
output jumps back one phrase.

Rows are a skeleton's joint-rotation signals (log maps), [shape=(c, n_frames)].
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

__all__ = ["REPEAT_RATIO", "lag_differences", "repeat_end", "repeat_lag"]

# A clip "repeats itself" at a lag of several strides when its poses there
# match this much closer than one stride matches the next (mean squared
# difference of the joint rotations), and its strides differ by at least this
# share of what two unrelated poses do. The corpus (the 24 rows below): the
# Mixamo circle walk 3e-5 at 376 frames (five strides of different bends,
# 0.21); every capture 0.80 or more (its strides 0.08-0.9).
REPEAT_RATIO = 0.01
# The search reads this many joint-rotation rows, those that move most.
_REPEAT_ROWS = 24


def lag_differences(f: np.ndarray) -> np.ndarray:
    """Mean squared difference ``mean_t Σ_rows (f[:, t + L] − f[:, t])²`` of the
    rows f [shape=(c, n)] for every lag L = 0 … n − 1: the rows' power spectra
    summed, one inverse FFT (the autocorrelation of every row, summed)."""
    n = f.shape[1]
    n_fft = scipy.fft.next_fast_len(2 * n - 1, real=True)
    spectrum = scipy.fft.rfft(f, n_fft, axis=1)
    power = np.einsum("ck,ck->k", spectrum.real, spectrum.real)
    power += np.einsum("ck,ck->k", spectrum.imag, spectrum.imag)
    cross = scipy.fft.irfft(power, n_fft)[:n]
    energy = np.concatenate([[0.0], np.cumsum(np.einsum("ct,ct->t", f, f))])
    lags = np.arange(n)
    total = energy[n - lags] + (energy[n] - energy[lags]) - 2.0 * cross
    return np.maximum(total, 0.0) / (n - lags)


def repeat_lag(x: np.ndarray, period: float, *, step: int = 1) -> int | None:
    """The shortest lag (frames) of at least 1.5 strides of ``period`` frames and
    at most half the clip after which the rows x [shape=(c, n)] repeat
    themselves (:data:`REPEAT_RATIO`), or None. A long clip is searched every
    ``step`` frames (the cycle detection's rate), the lag then refined frame by
    frame."""
    n = x.shape[1]
    if not math.isfinite(period) or period < 2 or n // 2 <= 1.5 * period:
        return None
    g = x[:, ::step]
    g = g - g.mean(axis=1, keepdims=True)
    # the rows that move most (a repeat shows in every row; the FFTs cost per row)
    moving = np.sort(np.argsort(-np.einsum("ct,ct->c", g, g))[:_REPEAT_ROWS])
    g = g[moving]
    d = lag_differences(g)
    p = period / step
    near = d[max(1, int(0.8 * p)) : int(math.ceil(1.2 * p)) + 1].min()
    # Strides that repeat (nearly) exactly need no phrase: one-stride blocks are exact.
    unrelated = 2.0 * float(np.mean(np.einsum("ct,ct->t", g, g)))
    lo, hi = int(math.ceil(1.5 * p)), (n // 2) // step
    if near < REPEAT_RATIO * unrelated or hi <= lo:
        return None
    coarse = lo + int(np.argmin(d[lo : hi + 1]))
    if d[coarse] > REPEAT_RATIO * near:
        return None
    if step == 1:
        return coarse
    # the lag at full rate, within a step of the coarse one
    f = x[moving]
    lags = [k for k in range((coarse - 1) * step + 1, (coarse + 1) * step) if k < n]
    cost = [np.mean(np.square(f[:, k:] - f[:, :-k]).sum(axis=0)) for k in lags]
    best = int(np.argmin(cost))
    return lags[best] if cost[best] <= REPEAT_RATIO * near else None


def repeat_end(x: np.ndarray, lag: int, stride: float) -> int:
    """The last frame an open output plays of the rows x [shape=(c, n)] before it
    jumps back ``lag`` frames (and on, every ``lag`` frames): the latest frame
    of the clip's last stride whose last three frames match those ``lag``
    earlier as well as the repeat does on average (else the best match), so
    the jump's steps and accelerations are the input's own (an asset's first
    frame, repeated as its last, may be off the smooth path)."""
    n = x.shape[1]
    ends = np.arange(max(lag + 2, n - 1 - int(round(stride))), n)
    cost = np.array([np.square(x[:, e - 2 : e + 1] - x[:, e - 2 - lag : e + 1 - lag]).sum()
                     for e in ends])
    typical = 3.0 * float(np.mean(np.square(x[:, lag:] - x[:, :-lag]).sum(axis=0)))
    good = np.flatnonzero(cost <= typical)
    return int(ends[good[-1]] if good.size else ends[int(np.argmin(cost))])
