"""Channel weights of a group's common fundamental, and the group estimate.

A channel's weight is its standard deviation, capped at the 75th percentile of
its kind (rotations, positions, other), normalised within the kind and scaled
by the kind's share of the channels (centimetres and degrees do not compete),
times its periodicity (:func:`_periodicity`). The group's autocorrelation is
the weighted mean of its channels' (:func:`_analyse_group`). See
``docs/notes/cycles.md``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.fft

from .autocorrelation import (
    _NO_CYCLE,
    _Estimate,
    _Spectra,
    _channel_meta,
    _estimate,
    _group_ac,
    _window_coarse_ac,
)

# The top quarter of a kind's channels (by standard deviation) weigh the same.
_WEIGHT_CAP_QUANTILE = 0.75
# Below this, a channel is treated as constant (relative to the largest channel of its kind).
_FLAT_RELATIVE = 1e-10
# A channel's lag-0 correlation (float32 spectra) below this is treated as silent.
_TINY_LAG0 = 1e3 * np.finfo(np.float32).tiny


def _weights(
    spread: np.ndarray, channels: tuple[str, ...], energy: np.ndarray,
    periodicity: np.ndarray | None, *, static: float = 0.0,
) -> np.ndarray:
    """Per-channel weights of the group mean (the rule is in the module docstring).

    ``periodicity``: None for none (the seam test's weights); ``static``: a
    channel whose spread is below this share of its kind's largest weighs
    nothing (:func:`_seam_weights`).
    """
    weights = np.zeros(len(channels))
    has_energy = energy > 0
    for _kind_name, rows in _channel_meta(channels).kind_rows:
        s = spread[rows]
        if static > 0:
            s = np.where(s >= static * s.max(), s, 0.0)
        v = np.where(has_energy[rows], s, 0.0)
        top = v.max()
        if top <= 0:
            continue
        v = np.where(v > _FLAT_RELATIVE * top, v, 0.0)
        # Capped: one channel with Euler flips (a thumb swinging ±180°) must
        # not outweigh the legs.
        v = np.minimum(v, np.quantile(v[v > 0], _WEIGHT_CAP_QUANTILE))
        weights[rows] = v / v.sum() * rows.size / len(channels)
    return weights if periodicity is None else weights * periodicity


def _periodicity(sp: _Spectra, min_lag: float, max_lag: float) -> np.ndarray:
    """How much each channel repeats at all: shape (n_channels,), in [0, 1].

    The largest unbiased correlation ``c`` at a lag in [min_lag, max_lag] past
    the channel's first negative value (a channel that never turns negative
    does not oscillate and gets 0). Channels that only drift (a root heading
    turning through an Euler gimbal) then do not dilute the group's mean.
    It only weighs channels, so it is computed on a coarse lag grid (a step of
    about a third of ``min_lag``) from the low-frequency part of the spectra:
    one short inverse FFT per channel instead of a full one.
    """
    n = sp.n_frames
    hi_lag = min(n - 1, max_lag, 0.75 * n)
    if hi_lag <= max(1.0, min_lag):
        return np.zeros(sp.power.shape[0])
    step = max(1, int(min_lag // 3))
    half = max(2, (sp.n_fft // 2) // step)  # bins kept; the lag step is n_fft / (2·half)
    lag_step = sp.n_fft / (2.0 * half)
    low = sp.power[:, : half + 1]
    r = scipy.fft.irfft(low, n=2 * half, axis=-1)
    n_lags = min(half, int(hi_lag // lag_step) + 1)
    r = r[:, :n_lags]
    lag0 = r[:, :1]
    # float32 spectra: a near-silent channel can leave a denormal lag 0.
    scale = np.divide(1.0, lag0, out=np.zeros(lag0.shape, lag0.dtype), where=lag0 > _TINY_LAG0)
    c = (r * scale) / _window_coarse_ac(n, half)[:n_lags]
    # Lags allowed: from the first negative value (never: none) and from the
    # first lag i·lag_step ≥ min_lag (the products np.arange(n_lags) * lag_step).
    negative = c < 0
    first_negative = np.where(np.logical_or.reduce(negative, axis=1), negative.argmax(axis=1), n_lags)
    first_long = next((i for i in range(n_lags) if i * lag_step >= min_lag), n_lags)
    allowed = np.arange(n_lags)[None, :] >= np.maximum(first_negative, first_long)[:, None]
    best = np.where(allowed, c, 0.0).max(axis=1, initial=0.0)
    return np.minimum(best, 1.0)  # best ≥ 0 (its initial)


def _median(v: np.ndarray) -> float:
    """``np.median`` of a 1-D array, as a float (the seam test reads it)."""
    return float(np.median(v))


def _upper_decile(v: np.ndarray) -> float:
    """``np.quantile(v, 0.9)`` of a 1-D array, as a float."""
    return float(np.quantile(v, 0.9))


def _analyse_group(
    sp: _Spectra,
    names: tuple[str, ...],
    periodicity: np.ndarray,
    rows: Sequence[int] | None,
    *,
    min_lag: float,
    max_lag: float,
) -> tuple[_Estimate, np.ndarray]:
    """One common fundamental for the channels ``rows`` (None: all of them)."""
    if rows is None:
        weights = _weights(sp.spread, names, sp.energy, periodicity)
    else:
        idx = np.asarray(rows, dtype=np.intp)
        weights = np.zeros(len(names))
        weights[idx] = _weights(
            sp.spread[idx], tuple(names[i] for i in idx), sp.energy[idx], periodicity[idx])
    if weights.sum() <= 0:
        return _NO_CYCLE, np.zeros(sp.n_frames)
    combined = _group_ac(sp, weights)
    return _estimate(combined, sp.window_ac, min_lag=min_lag, max_lag=max_lag), combined
