"""The windowed circular autocorrelation estimator (paper §5.1.2, Fig. 7).

Per channel: unwrap rotations (degrees), remove the least-squares line, taper
with a Hann window, autocorrelate through the zero-padded FFT (``a``, 1 at lag
0), divide out the window's own autocorrelation (``c``, unbiased), and take the
period from the maxima of ``a`` and ``c`` (:func:`_estimate`). Arrays are
(n_channels, n_frames), lags in frames. The design and its reasons:
``docs/notes/cycles.md``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.fft
import scipy.signal

from .rotations import is_rotation_channel, rotation_rows

__all__ = ["CYCLIC_CONFIDENCE", "windowed_autocorrelation"]

#: ``is_cyclic`` threshold on the confidence (the unbiased correlation at the period).
CYCLIC_CONFIDENCE = 0.5
# A maximum of the correlation must stand this far above its surroundings.
_MIN_PROMINENCE = 0.1
# A maximum at twice the chosen lag wins when it correlates this much better
# (or by half the chosen one's shortfall from 1, when that is less, but never
# by less than _OCTAVE_MARGIN_MIN: noise alone moves c by a few hundredths).
_OCTAVE_MARGIN = 0.15
_OCTAVE_MARGIN_MIN = 0.05
# A maximum at a sub-multiple of the chosen lag wins when it correlates at
# least this nearly as well (or within a quarter of the chosen one's shortfall).
_SUBMULTIPLE_SLACK = 0.02
# A maximum whose shape matches lag 0 this well (or better) is not penalised.
_SHAPE_FULL = 0.5


def _json_float(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class _ChannelMeta:
    """What the estimator reads from the channel names alone (:func:`_channel_meta`).

    The arrays are shared between calls, hence read-only.
    """

    is_rot: np.ndarray  # bool (n_channels,): Euler rotations (degrees)
    rot_rows: np.ndarray | slice  # their rows; a slice when contiguous (a view, no gather)
    kind_rows: tuple[tuple[str, np.ndarray], ...]  # (kind, its rows), kinds in sorted order
    # Each position channel (channel order) with the position rows of its
    # joint: the root's travel candidates (:func:`_root_position_rows`).
    position_joints: tuple[tuple[int, np.ndarray], ...]


@functools.lru_cache(maxsize=64)
def _channel_meta(names: tuple[str, ...]) -> _ChannelMeta:
    """:class:`_ChannelMeta` of ``names``, computed once per distinct names tuple.

    A service retimes clip after clip of the same skeleton: the rotation
    rows, the channel kinds and the root candidates are string work (tens of
    µs per call on 96 channels) that only the names decide.
    """
    kinds = [_kind(c) for c in names]
    rot = rotation_rows(names)  # the rotations module's own (cached, read-only) rows
    is_rot = np.zeros(len(names), dtype=bool)
    is_rot[rot] = True
    rot_rows: np.ndarray | slice = rot
    if rot.size and int(rot[-1]) - int(rot[0]) == rot.size - 1:
        rot_rows = slice(int(rot[0]), int(rot[-1]) + 1)
    kind_rows = tuple(
        (kind, _readonly(np.array([i for i, k in enumerate(kinds) if k == kind], dtype=np.intp)))
        for kind in sorted(set(kinds))  # np.unique's order
    )
    position_joints = []
    for i, name in enumerate(names):
        if kinds[i] != "position":
            continue
        joint, dot, _ = name.rpartition(".")
        rows = [i] if not dot else [
            j for j, other in enumerate(names)
            if other.rpartition(".")[0] == joint and kinds[j] == "position"]
        position_joints.append((i, _readonly(np.array(rows, dtype=np.intp))))
    return _ChannelMeta(_readonly(is_rot), rot_rows, kind_rows, tuple(position_joints))


def _unwrapped(data: np.ndarray, rot: np.ndarray | slice) -> np.ndarray:
    """``data`` with the rows ``rot`` (indices or a slice) unwrapped, the same
    values as :func:`motioncore.rotations.unwrap_rotations` (``np.unwrap(period=360)``).

    ``data`` itself (no copy) when no step of those rows exceeds 180°: there
    np.unwrap adds exactly nothing, and a caller that unwrapped already (retime)
    should not pay for it twice.
    """
    if data.shape[1] < 2:
        return data
    sub = data[rot]
    if sub.shape[0] == 0:
        return data
    # The data is finite (checked by detect_cycles), so the largest |step|
    # decides exactly as "any step > 180", row by row: only the rows with
    # such a step are unwrapped (retime's pose signals have one, the root's
    # turning rate in deg/s, among 90-odd log-map rows np.unwrap would copy).
    wraps = np.abs(np.diff(sub, axis=-1)).max(axis=-1) > 180.0
    if not wraps.any():
        return data
    rows = np.arange(data.shape[0])[rot][wraps]
    out = np.array(data, dtype=np.float64, copy=True)
    out[rows] = np.unwrap(data[rows], period=360.0, axis=-1)
    return out


def _prepare(
    data: np.ndarray, channels: Sequence[str], rot: np.ndarray | slice | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped, linearly detrended copy of ``data`` (n_channels, n_frames),
    and its rows' standard deviations (the detrended rows have zero mean).

    ``rot``: the rotation rows among ``channels`` when the caller knows them.
    """
    work = np.asarray(data, dtype=np.float64)
    if rot is None:
        rot = _channel_meta(tuple(channels)).rot_rows
    # Degrees; a ±360° wrap in an Euler channel is not motion.
    work = _unwrapped(work, rot)
    n = work.shape[1]
    mean = work.mean(axis=1)
    # One fresh array for the result (each new large array costs page faults).
    if n > 1:
        t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
        slope = (work @ t) / float(t @ t)
        out = slope[:, None] * t
        size = np.abs(mean) + np.abs(slope) * (n / 2.0)
    else:
        out = np.zeros_like(work)
        size = np.abs(mean)
    out += mean[:, None]
    np.subtract(work, out, out=out)
    # A constant (or exactly linear) channel leaves only rounding noise, which
    # normalisation would blow up into a fake correlation: make it exactly flat.
    rms = np.sqrt(np.einsum("ij,ij->i", out, out) / n)
    flat = rms <= 1e-9 * size
    out[flat] = 0.0
    rms[flat] = 0.0
    return out, rms


def _kind(name: str) -> str:
    """A channel's kind: "rotation" (degrees), "position" or "other"; weights
    are normalised within a kind (centimetres and degrees do not compete)."""
    if is_rotation_channel(name):
        return "rotation"
    if name.lower().endswith("position"):
        return "position"
    return "other"


def _hann(n: int) -> np.ndarray:
    # A symmetric Hann of n + 2 points with its zero ends dropped, so a 2- or
    # 3-frame clip keeps every frame.
    return np.hanning(n + 2)[1:-1]


@functools.lru_cache(maxsize=16)
def _window_terms(n: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The window of an ``n``-frame clip and what is derived from it alone:
    (n_fft, window, |FFT(w)|² zero-padded to n_fft, r_w[k] / r_w[0] for k < n),
    read-only arrays computed once per clip length (two FFTs and a window,
    about a fifth of a short clip's spectra)."""
    window = _hann(n)
    # Zero-padded to ≥ 2n: the circular autocorrelation of the padded signal is
    # the linear one, with no wrap-around term at long lags.
    n_fft = scipy.fft.next_fast_len(2 * n, real=True)
    w_spec = scipy.fft.rfft(window, n=n_fft)
    w_power = w_spec.real**2 + w_spec.imag**2
    r_w = scipy.fft.irfft(w_power, n=n_fft)[:n]
    return n_fft, _readonly(window), _readonly(w_power), _readonly(r_w / r_w[0])


@functools.lru_cache(maxsize=16)
def _window_coarse_ac(n: int, half: int) -> np.ndarray:
    """The window's normalised autocorrelation on :func:`_periodicity`'s coarse
    lag grid (from the first ``half + 1`` bins of its power spectrum), floored
    at 1e-12 for division; read-only, once per (clip length, grid)."""
    r_w = scipy.fft.irfft(_window_terms(n)[2][: half + 1], n=2 * half)
    return _readonly(np.maximum(r_w / r_w[0], 1e-12))


@dataclass(frozen=True, eq=False)
class _Spectra:
    """Power spectra of the windowed channels, shared by every estimate."""

    n_frames: int
    n_fft: int
    power: np.ndarray  # (n_channels, n_fft // 2 + 1), |FFT(w·x)|²
    energy: np.ndarray  # (n_channels,), r_xw[0] = Σ (w·x)²
    spread: np.ndarray  # (n_channels,), standard deviation of the detrended channel
    window_ac: np.ndarray  # (n_frames,), r_w[k] / r_w[0] (read-only, :func:`_window_terms`)


# Channels prepared and transformed together: bounds the temporaries (float64
# rows, padded float32 rows, complex spectra) to a small slice of the input.
# At least _CHUNK_CHANNELS, or as many as fill _CHUNK_SAMPLES padded samples
# (a short clip in one pass: fewer numpy calls, the same values per row).
_CHUNK_CHANNELS = 16
_CHUNK_SAMPLES = 1 << 15


def _spectra(data: np.ndarray, channels: Sequence[str], is_rot: np.ndarray | None = None) -> _Spectra:
    """Prepare ``data`` (:func:`_prepare`) and take the power spectra of its windowed rows.

    Works through the channels in chunks; what it keeps is the float32 power
    spectra, about half the input's size.
    """
    data = np.asarray(data, dtype=np.float64)
    n_channels, n = data.shape
    n_fft, window, _, window_ac = _window_terms(n)
    power = np.empty((n_channels, n_fft // 2 + 1), dtype=np.float32)
    energy = np.empty(n_channels)
    spread = np.empty(n_channels)
    chunk = min(n_channels, max(_CHUNK_CHANNELS, _CHUNK_SAMPLES // n_fft))
    if is_rot is None:
        is_rot = _channel_meta(tuple(channels)).is_rot
    # Single precision halves the FFT time; the correlations it gives are good
    # to ~1e-6, which moves a sub-frame peak by well under 1e-3 frames. The
    # padded buffer is built here so the FFT makes no padded copy of its own.
    padded = np.zeros((chunk, n_fft), dtype=np.float32)
    for start in range(0, n_channels, chunk):
        stop = min(n_channels, start + chunk)
        rows = slice(start, stop)
        prepared, spread[rows] = _prepare(data[rows], channels[start:stop], np.flatnonzero(is_rot[rows]))
        windowed = padded[: stop - start, :n]
        np.multiply(prepared, window, out=windowed, casting="same_kind")
        energy[rows] = np.einsum("ij,ij->i", windowed, windowed, dtype=np.float64)
        spectrum = scipy.fft.rfft(padded[: stop - start], axis=-1)
        np.abs(spectrum, out=power[rows])
    power *= power
    return _Spectra(n, n_fft, power, energy, spread, window_ac)


def _channel_ac(sp: _Spectra, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
    """Normalised windowed autocorrelation ``a`` of some channels, (n_rows, n_frames)."""
    r = scipy.fft.irfft(sp.power[rows], n=sp.n_fft, axis=-1)[..., : sp.n_frames]
    r = r.astype(np.float64)
    energy = sp.energy[rows]
    scale = np.divide(1.0, energy, out=np.zeros_like(energy), where=energy > 0)
    return r * scale[:, None]


def _group_ac(sp: _Spectra, weights: np.ndarray) -> np.ndarray:
    """The weighted mean of the channels' ``a``, (n_frames,), with one inverse FFT."""
    total = weights.sum()
    if total <= 0:
        return np.zeros(sp.n_frames)
    coef = np.divide(weights, sp.energy, out=np.zeros(weights.shape, weights.dtype), where=sp.energy > 0) / total
    combined = coef.astype(np.float32) @ sp.power
    return scipy.fft.irfft(combined.astype(np.float64), n=sp.n_fft)[: sp.n_frames]


def windowed_autocorrelation(prepared: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windowed autocorrelation of each row and the window's own (paper Fig. 7 (b)).

    Parameters
    ----------
    prepared : np.ndarray [shape=(n_channels, n_frames)], detrended signals

    Returns
    -------
    a : np.ndarray [shape=(n_channels, n_frames)], ``r_xw[k] / r_xw[0]`` (0 for a flat row)
    energy : np.ndarray [shape=(n_channels,)], ``r_xw[0]``
    window_ac : np.ndarray [shape=(n_frames,)], ``r_w[k] / r_w[0]``
    """
    prepared = np.atleast_2d(np.asarray(prepared, dtype=np.float64))
    # Already detrended: preparing again (no rotation names) changes nothing.
    sp = _spectra(prepared, [str(i) for i in range(prepared.shape[0])])
    return _channel_ac(sp), sp.energy, sp.window_ac


def _parabolic(y: np.ndarray, i: int) -> tuple[float, float]:
    """Sub-sample location and height of the maximum of ``y`` near index ``i``."""
    if i <= 0 or i >= len(y) - 1:
        return float(i), float(y[i])
    y0, y1, y2 = float(y[i - 1]), float(y[i]), float(y[i + 1])
    denom = y0 - 2.0 * y1 + y2
    if denom >= 0:  # not a maximum of a parabola: keep the sample
        return float(i), y1
    delta = 0.5 * (y0 - y2) / denom
    delta = max(-0.5, min(0.5, delta))
    return i + delta, y1 - 0.25 * (y0 - y2) * delta


@dataclass(frozen=True)
class _Estimate:
    period_frames: float
    confidence: float


_NO_CYCLE = _Estimate(float("nan"), 0.0)


def _estimate(
    a: np.ndarray, window_ac: np.ndarray, *, min_lag: float, max_lag: float
) -> _Estimate:
    """The fundamental of one windowed autocorrelation ``a`` (1 at lag 0)."""
    n = a.shape[-1]
    if n < 4 or not a[0] > 0:
        return _NO_CYCLE
    # Lags where the window overlaps itself too little are too noisy to divide by.
    usable = int(min(n - 1, max(2, math.floor(0.75 * n))))
    floor = max(window_ac[usable], 1e-12)
    c = a[: usable + 1] / np.maximum(window_ac[: usable + 1], floor)
    hi = int(min(usable, math.floor(max_lag)))
    lo = int(max(1, math.ceil(min_lag)))
    if hi <= lo:
        return _NO_CYCLE
    # Peaks of the whole usable curve, so prominence sees both sides of a
    # maximum near the search limit.
    peaks, _ = scipy.signal.find_peaks(c, prominence=_MIN_PROMINENCE)
    peaks = peaks[(peaks >= lo) & (peaks <= hi) & (c[peaks] > 0)]
    if peaks.size == 0:
        return _NO_CYCLE
    chosen = _fundamental_peak(a, c, peaks, lo)
    lag0, height0 = _parabolic(c, chosen)
    period = _refined_period(c, window_ac, chosen, lag0, height0, usable)
    confidence = min(1.0, max(0.0, height0)) * min(1.0, _peak_shape(c, lag0) / _SHAPE_FULL)
    return _Estimate(period, float(confidence))


def _fundamental_peak(a: np.ndarray, c: np.ndarray, peaks: np.ndarray, lo: int) -> int:
    """The lag (frames) of the fundamental among the maxima ``peaks`` of the
    windowed ``a`` and unbiased ``c`` autocorrelations: the highest maximum of
    ``a``, moved to a sub-multiple about as high, or to a clearly better double."""
    # Heights between the samples: a short period's maximum falls between two
    # lags, and the sampled heights alone can rank a multiple above it.
    height_a = {int(i): _parabolic(a, int(i))[1] for i in peaks}
    height_c = {int(i): _parabolic(c, int(i))[1] for i in peaks}
    # The paper's choice: the highest maximum of the *windowed* curve, where
    # the taper makes the multiples k·P decrease so the first one stands out.
    chosen = max(height_a, key=height_a.__getitem__)
    # Near the origin a smooth taper hardly decreases, so a multiple can still
    # win by noise: the fundamental is the *first* of the maxima about as high
    # (the distance between consecutive maxima).
    for k in range(int(chosen // max(lo, 1)), 1, -1):
        near = [i for i in height_c if abs(i - chosen / k) <= max(1.0, 0.1 * chosen / k)]
        if not near:
            continue
        sub = max(near, key=height_c.__getitem__)
        slack = max(_SUBMULTIPLE_SLACK, 0.25 * (1.0 - height_c[chosen]))
        if height_c[sub] >= height_c[chosen] - slack:
            chosen = sub
            break
    # Octave check: the taper also favours a strong half cycle (a channel
    # whose second harmonic dominates); when a maximum near twice the lag
    # correlates clearly better, the chosen one was a sub-period.
    while True:
        near = [i for i in height_c if abs(i - 2 * chosen) <= max(1.0, 0.1 * chosen)]
        if not near:
            break
        double = max(near, key=height_c.__getitem__)
        # Better by a clear margin, or by half of what the chosen lag leaves
        # unexplained (0.88 → 0.99 for a second harmonic four times the first).
        margin = max(_OCTAVE_MARGIN_MIN, min(_OCTAVE_MARGIN, 0.5 * (1.0 - height_c[chosen])))
        if height_c[double] - height_c[chosen] < margin:
            break
        chosen = double
    return chosen


def _refined_period(
    c: np.ndarray, window_ac: np.ndarray, chosen: int, lag0: float, height0: float, usable: int
) -> float:
    """The period (frames) as the weighted slope of lag against k over the
    maxima of ``c`` near each multiple k·P, from the maximum at ``lag0``
    (sub-frame, of the sample ``chosen``) until the cycle drifts."""
    ks, lags, weights = [1.0], [lag0], [window_ac[chosen]]
    k = 2
    while k * lag0 <= usable - 1:
        centre = int(round(k * lag0))
        half = max(1, int(lag0 // 4))
        lo_k, hi_k = max(1, centre - half), min(usable - 1, centre + half)
        if hi_k <= lo_k:
            break
        i = lo_k + int(np.argmax(c[lo_k : hi_k + 1]))
        if i in (lo_k, hi_k) or c[i] < 0.5 * height0:
            break  # no clear maximum there: the cycle drifted, stop
        lag_k, _ = _parabolic(c, i)
        ks.append(float(k))
        lags.append(lag_k)
        weights.append(window_ac[i])
        k += 1
    ks_a, lags_a, w_a = np.array(ks), np.array(lags), np.array(weights)
    return float(np.sum(w_a * ks_a * lags_a) / np.sum(w_a * ks_a**2))


def _peak_shape(c: np.ndarray, lag: float) -> float:
    """How well the maximum at ``lag`` repeats the shape of the one at lag 0, in [0, 1].

    A periodic signal's autocorrelation is periodic, ``c(P ± δ) = c(δ)``: the
    drop over a quarter period around ``P`` equals the drop from lag 1 to a
    quarter period (lag 0 itself holds the white-noise spike, so it is left
    out). A drifting signal (a random walk) shows broad, chance maxima at long
    lags beside a sharp one at 0; the ratio of the two drops is then small.
    """
    quarter = max(1.0, lag / 4.0)
    lags = np.arange(c.shape[-1], dtype=np.float64)
    drop0 = float(c[1] - np.interp(1.0 + quarter, lags, c)) if c.shape[-1] > 2 else 0.0
    if drop0 <= 0:
        return 0.0
    top = float(np.interp(lag, lags, c))
    sides = [lag - quarter]
    if lag + quarter <= lags[-1]:
        sides.append(lag + quarter)
    side = np.interp(sides, lags, c)
    drop = top - float(np.mean(side))
    return float(min(1.0, max(0.0, drop / drop0)))
