"""How good a retimed motion is: the figures of GUIDE.md "Measuring retiming quality".

For an input path ``x`` and its retimed output ``y`` (time scale
``s = n_frames(y) / n_frames(x)``), every function here works per channel on
arrays of shape (n_channels, n_frames) (a 1-D array is one channel) and
returns one value per channel, so a benchmark can take medians and 90th
percentiles over channels and clips. Rotation channels should be unwrapped
before they are measured (a ±180° wrap is not a jump of the motion).

- :func:`yin_period` — the fundamental period by YIN (de Cheveigné & Kawahara
  2002), written here so the period check does not use the estimator under
  test (:func:`motioncore.detect_cycles`).
- :func:`period_error` — period of ``y`` over period of ``x``, minus 1.
- :func:`local_period_error` — the same over time-matched windows (a clip
  whose pace changes has no single period).
- :func:`jump_ratio` — ``max|Δy| / max|Δx|``; above 1 means a discontinuity.
- :func:`acceleration_ratio` — ``max|Δ²y| / max|Δ²x|``; above 1 means a kink.
- :func:`overshoot` — how far ``y`` leaves the value range of ``x``, over that range.
- :func:`spectral_distance` — 1 − cosine similarity of Welch amplitude spectra.
- :func:`npss` — normalized power spectrum similarity (LAFAN1, Harvey et al. 2020).
- :func:`envelope_error` — sliding-RMS envelope of ``y`` at ``s·t`` against
  that of ``x`` at ``t``, relative RMS (a decaying pendulum must still decay).
- :func:`phase_lag_cycles` / :func:`phase_coupling_change` — the lag between
  two coupled channels, in cycles, and how much a retime changed it.
- :func:`loop_seam` — the step and velocity change from the last frame to the
  first, against the largest ordinary step (loop mode).
- :func:`summarize` — median and 90th percentile over finite values.

Undefined values are NaN, never invented: a constant input channel has no jump
ratio, an aperiodic one no period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.fft
import scipy.signal
from scipy.ndimage import uniform_filter1d

from ._checks import as_frames
from .errors import ParameterError

__all__ = [
    "YinEstimate",
    "LoopSeam",
    "yin_period",
    "period_error",
    "local_period_error",
    "exact_length",
    "jump_ratio",
    "acceleration_ratio",
    "overshoot",
    "spectral_distance",
    "npss",
    "spectral_figures",
    "welch_power",
    "envelope_error",
    "phase_lag_cycles",
    "phase_coupling_change",
    "loop_seam",
    "summarize",
]

# A range below this (relative to the largest |value| + 1) counts as a constant channel.
_FLAT = 1e-9


def _as_2d(a: object, name: str) -> np.ndarray:
    arr = as_frames(a, error=ParameterError, name=name)
    if arr.shape[-1] == 0:
        raise ParameterError(
            f"{name} must have shape (n_channels, n_frames) or (n_frames,), got {arr.shape}",
            parameter=name,
        )
    return arr


def _pair(x: object, y: object) -> tuple[np.ndarray, np.ndarray]:
    x2, y2 = _as_2d(x, "x"), _as_2d(y, "y")
    if x2.shape[0] != y2.shape[0]:
        raise ParameterError(
            f"x has {x2.shape[0]} channels and y has {y2.shape[0]}", parameter="y"
        )
    return x2, y2


def _ratio(num: np.ndarray, den: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """num/den, NaN where the reference is flat (0/0 says nothing)."""
    return _ratio_over(num, den, _FLAT * (scale + 1.0))


def _ratio_over(num: np.ndarray, den: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """:func:`_ratio` given its flat threshold ``floor = _FLAT · (scale + 1)``:
    a caller dividing several figures by one channel's references (the
    report: steps, second differences, range) computes it once."""
    out = np.full(num.shape, np.nan)
    np.divide(num, den, out=out, where=~(den <= floor))
    return out


# ---------------------------------------------------------------------------
# period: YIN
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class YinEstimate:
    """YIN's answer per channel.

    period_frames : ndarray [shape=(n_channels,)], fundamental period in frames
        (sub-frame, by parabolic interpolation); NaN when the channel is flat,
        too short, or its best dip is above ``max_aperiodicity``.
    aperiodicity : ndarray [shape=(n_channels,)], the cumulative mean normalized
        difference at the chosen lag, in [0, ~1]: 0 for a perfect repetition.
    """

    period_frames: np.ndarray
    aperiodicity: np.ndarray


def _detrend_linear(x: np.ndarray) -> np.ndarray:
    """Each row minus its least-squares line."""
    n = x.shape[-1]
    out = x - x.mean(axis=-1, keepdims=True)
    if n < 2:
        return out
    t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
    out -= ((x @ t) / (t @ t))[:, None] * t
    return out


def yin_period(
    x: object,
    *,
    min_period: float = 2.0,
    max_period: float | None = None,
    threshold: float = 0.15,
    max_aperiodicity: float = 0.5,
) -> YinEstimate:
    """Fundamental period of each channel by YIN (de Cheveigné & Kawahara 2002).

    One global estimate per channel over the whole clip: the difference
    function ``d(τ) = mean_j (x_j − x_{j+τ})²`` over every overlapping pair
    (YIN step 2, computed through an FFT autocorrelation), its cumulative mean
    normalized form ``d'(τ) = d(τ)·τ / Σ_{k≤τ} d(k)`` (step 3), the first dip
    below ``threshold`` followed to its local minimum, else the global minimum
    (step 4), and parabolic interpolation of ``d`` around it (step 5). Each
    channel is linearly detrended first, so a root channel walking forward is
    measured on its oscillation.

    Parameters
    ----------
    x : array_like [shape=(n_channels, n_frames) or (n_frames,)]
    min_period, max_period : float, frames; the lag range searched. The default
        ``max_period`` is ``n_frames / 2`` (two cycles must be visible).
    threshold : float, YIN's absolute threshold on ``d'``.
    max_aperiodicity : float; a best dip above it gives NaN (no period).
    """
    xs = _detrend_linear(_as_2d(x, "x"))
    n_ch, n = xs.shape
    tau_hi = math.floor(n / 2 if max_period is None else min(max_period, n - 2))
    tau_lo = max(1, math.floor(min_period))
    if tau_hi < tau_lo + 2:
        return YinEstimate(np.full(n_ch, np.nan), np.full(n_ch, np.nan))
    d, dn = _yin_difference(xs, tau_hi)
    valid = (np.abs(xs).max(axis=-1) > _FLAT) & np.isfinite(dn).all(axis=1)
    t, found = _yin_lags(dn, tau_lo, tau_hi, threshold, valid)
    rows = np.arange(n_ch)
    at = dn[rows, t]
    aper = np.where(found, at, np.nan)
    keep = found & ~(at > max_aperiodicity) & (t > tau_lo) & (t < tau_hi)
    # Step 5: a parabola through d at t − 1, t, t + 1 (d holds lags 0 … tau_hi + 1).
    a, b, cc = d[rows, t - 1], d[rows, t], d[rows, t + 1]
    denom = a - 2.0 * b + cc
    shift = np.zeros(n_ch)  # 0 where the parabola does not open upwards
    np.divide(0.5 * (a - cc), denom, out=shift, where=denom > 0)
    periods = np.where(keep, t + np.clip(shift, -1.0, 1.0), np.nan)
    return YinEstimate(periods, aper)


def _yin_difference(xs: np.ndarray, tau_hi: int) -> tuple[np.ndarray, np.ndarray]:
    """YIN steps 2 and 3 for lags 0 … tau_hi + 1: the difference function ``d``
    (through an FFT autocorrelation) and its cumulative mean normalized form
    ``d'`` (``d'(0) = 1``), each [shape=(n_channels, tau_hi + 2)]."""
    n = xs.shape[1]
    n_fft = scipy.fft.next_fast_len(n + tau_hi + 1, real=True)
    spec = scipy.fft.rfft(xs, n=n_fft, axis=-1)
    acf = scipy.fft.irfft(spec * spec.conj(), n=n_fft, axis=-1)[:, : tau_hi + 2]
    # sq[:, k] = Σ_{j<k} x_j² (sq[:, 0] = 0).
    sq = np.zeros((xs.shape[0], n + 1))
    np.cumsum(xs * xs, axis=-1, out=sq[:, 1:])
    taus = np.arange(tau_hi + 2)
    # Σ_{j<n−τ} x_j² + Σ_{j≥τ} x_j² − 2·acf(τ), then the mean over the n − τ pairs.
    head = sq[:, n - tau_hi - 1 : n + 1][:, ::-1]
    tail = sq[:, n : n + 1] - sq[:, : tau_hi + 2]
    d = np.maximum(head + tail - 2.0 * acf, 0.0) / (n - taus)
    dn = np.ones_like(d)
    with np.errstate(invalid="ignore", divide="ignore"):
        dn[:, 1:] = d[:, 1:] * taus[1:] / np.cumsum(d[:, 1:], axis=-1)
    return d, dn


def _yin_lags(dn: np.ndarray, tau_lo: int, tau_hi: int, threshold: float,
              valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """YIN step 4 for every channel at once: the lag of each row of ``dn`` and
    whether one was found. The choices are the row-by-row ones, in window
    coordinates j = τ − tau_lo: the first lag below ``threshold`` followed
    down to its local minimum, else the lowest true dip (not the rising edge
    at tau_lo), the first of equals."""
    window = dn[:, tau_lo : tau_hi + 1]  # at least 3 lags (tau_hi ≥ tau_lo + 2)
    below = window < threshold
    has_below = below.any(axis=1)
    # From the first lag below, the first whose successor is not lower, or the last lag.
    stops = np.ones(window.shape, dtype=bool)
    stops[:, :-1] = ~(window[:, 1:] < window[:, :-1])
    stops &= np.arange(window.shape[1])[None, :] >= below.argmax(axis=1)[:, None]
    j_below = stops.argmax(axis=1)
    inner = window[:, 1:-1]
    dips = (inner <= window[:, :-2]) & (inner <= window[:, 2:])
    j_dip = 1 + np.where(dips, inner, np.inf).argmin(axis=1)
    found = valid & (has_below | dips.any(axis=1))
    return tau_lo + np.where(has_below, j_below, j_dip), found


def period_error(
    x: object, y: object, *, max_period: float | None = None, **yin_kwargs: float
) -> np.ndarray:
    """``period(y) / period(x) − 1`` per channel, both by :func:`yin_period`.

    The same lag range is searched in both (``max_period`` defaults to half the
    shorter clip), so the two estimates cannot pick different multiples just
    because one clip is longer. NaN where either has no period.
    """
    x2, y2 = _pair(x, y)
    if max_period is None:
        max_period = min(x2.shape[-1], y2.shape[-1]) / 2.0
    if x2.shape == y2.shape:
        # One batched pass (YIN treats each row on its own): the same values.
        both = yin_period(np.concatenate((x2, y2)), max_period=max_period, **yin_kwargs)
        px, py = both.period_frames[: x2.shape[0]], both.period_frames[x2.shape[0] :]
    else:
        px = yin_period(x2, max_period=max_period, **yin_kwargs).period_frames
        py = yin_period(y2, max_period=max_period, **yin_kwargs).period_frames
    return py / px - 1.0


def local_period_error(
    x: object, y: object, *, window_frames: int, **yin_kwargs: float
) -> np.ndarray:
    """Median over time of ``|period(y near s·t) / period(x near t) − 1|``, per channel.

    For a clip whose pace changes (walk → jog → run), one period over the
    whole clip is not defined, and YIN over all of it returns whatever lag
    happens to repeat best (on a 20-s jog: an 8-s "period"). Here ``x`` is
    cut into windows of ``window_frames`` frames (hop half a window; one
    window, the whole clip, when it is shorter); each is compared with the
    part of ``y`` that shows the same source time: ``s`` times as long,
    centred at ``s`` times its centre (``s = n_frames(y) / n_frames(x)``,
    clamped inside ``y``) — for a short clip, the whole of ``x`` against the
    whole of ``y``, as :func:`period_error`. Both by :func:`yin_period` over
    the same lag range (up to half the shorter window). A channel's value is
    the median over the windows where both have a period; NaN when none has.

    x [shape=(n_channels, n_x)], y [shape=(n_channels, n_y)] → [shape=(n_channels,)].
    """
    x2, y2 = _pair(x, y)
    n_x, n_y = x2.shape[-1], y2.shape[-1]
    width = int(min(int(window_frames), n_x))
    if width < 8:
        return np.full(x2.shape[0], np.nan)
    s = n_y / n_x
    width_y = int(min(n_y, max(8, round(s * width))))
    hop = max(1, width // 2)
    starts = list(range(0, n_x - width + 1, hop))
    if starts[-1] != n_x - width:
        starts.append(n_x - width)
    errors = []
    for a in starts:
        centre_y = s * (a + (width - 1) / 2.0)
        b = int(np.clip(round(centre_y - (width_y - 1) / 2.0), 0, n_y - width_y))
        errors.append(np.abs(period_error(x2[:, a : a + width], y2[:, b : b + width_y],
                                          **yin_kwargs)))
    stack = np.stack(errors)
    out = np.full(x2.shape[0], np.nan)
    ok = np.isfinite(stack).any(axis=0)
    out[ok] = np.nanmedian(stack[:, ok], axis=0)
    return out


def exact_length(n_frames_in: int, n_frames_out: int, *, factor: float) -> bool:
    """Whether ``n_frames_out == round(factor · n_frames_in)``."""
    return int(n_frames_out) == int(round(float(factor) * int(n_frames_in)))


# ---------------------------------------------------------------------------
# continuity and range
# ---------------------------------------------------------------------------
def _max_abs_diff(a: np.ndarray, order: int, at: np.ndarray | None) -> np.ndarray:
    if a.shape[-1] <= order:
        return np.zeros(a.shape[0])
    d = np.abs(np.diff(a, n=order, axis=-1))
    if at is not None:
        idx = np.asarray(at, dtype=np.intp)
        idx = idx[(idx >= 0) & (idx < d.shape[-1])]
        if idx.size == 0:
            return np.zeros(a.shape[0])
        d = d[:, idx]
    return d.max(axis=-1)


def jump_ratio(x: object, y: object, *, at: object = None) -> np.ndarray:
    """``max|Δy| / max|Δx|`` per channel (above 1: a step larger than any in x).

    ``at`` (optional int array) restricts the steps of ``y`` to those indices
    (``Δy[i] = y[i+1] − y[i]``), e.g. the frames around block borders.
    NaN for a constant input channel.
    """
    x2, y2 = _pair(x, y)
    scale = np.max(np.abs(x2), axis=-1)
    return _ratio(_max_abs_diff(y2, 1, at), _max_abs_diff(x2, 1, None), scale)


def acceleration_ratio(x: object, y: object, *, at: object = None) -> np.ndarray:
    """``max|Δ²y| / max|Δ²x|`` per channel (above 1: a kink). ``at`` as in :func:`jump_ratio`."""
    x2, y2 = _pair(x, y)
    scale = np.max(np.abs(x2), axis=-1)
    return _ratio(_max_abs_diff(y2, 2, at), _max_abs_diff(x2, 2, None), scale)


def overshoot(x: object, y: object) -> np.ndarray:
    """How far ``y`` leaves ``[min x, max x]``, over ``max x − min x``, per channel (≥ 0)."""
    x2, y2 = _pair(x, y)
    return _overshoot_of_range(x2.min(axis=-1), x2.max(axis=-1), y2)


def _overshoot_of_range(lo: np.ndarray, hi: np.ndarray, y2: np.ndarray,
                        floor: np.ndarray | None = None) -> np.ndarray:
    """:func:`overshoot` from the input's per-channel ``lo``/``hi`` (a caller
    that has them; ``floor``: :func:`_ratio_over`'s threshold for the scale
    ``max(|lo|, |hi|)``, when it has that too)."""
    out = np.maximum(y2.max(axis=-1) - hi, lo - y2.min(axis=-1))
    np.maximum(0.0, out, out=out)  # 0.0 first, as before (a tie with -0.0 keeps 0.0)
    if floor is None:
        floor = _FLAT * (np.maximum(np.abs(lo), np.abs(hi)) + 1.0)
    return _ratio_over(out, hi - lo, floor)


# ---------------------------------------------------------------------------
# spectra
# ---------------------------------------------------------------------------
def _hann_periodic(n: int) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)


def welch_power(
    x: object, *, nperseg: int, max_segments: int | None = None, period_frames: int | None = None
) -> np.ndarray:
    """Welch power spectral density per channel, in (value units)² per (cycle/frame).

    The same estimate as ``scipy.signal.welch(x, nperseg=nperseg)`` (periodic
    Hann window, 50% overlap, each segment's mean removed, one-sided density),
    computed in batched FFTs over channel chunks so its memory stays a
    fraction of the input's. ``max_segments`` keeps at most that many segments,
    evenly spread over the clip (a cheaper estimate of the same spectrum).

    ``period_frames``: ``x`` is exactly periodic with this many frames
    (``x[:, t + P] == x[:, t]``: a cycle laid end to end). Segments whose
    starts differ by a multiple of it hold the same numbers, so each distinct
    one is transformed once and weighted by how often it occurs: the same
    mean, up to the rounding of the last bits.

    x [shape=(n_channels, n_frames)], n_frames ≥ nperseg ≥ 4 →
    np.ndarray [shape=(n_channels, nperseg // 2 + 1)].
    """
    x2 = _as_2d(x, "x")
    seg = int(nperseg)
    if seg < 4 or seg > x2.shape[-1]:
        raise ParameterError(f"nperseg must be in [4, {x2.shape[-1]}], got {nperseg!r}", parameter="nperseg")
    return _welch(x2, seg, max_segments, period_frames)


# Elements (channels × segments × nperseg) transformed at once: small enough
# to stay in cache (measured: 2^15 is ~1.7× faster than 2^20 on a
# 96 × (120 + 444)-frame pair), large enough to batch.
_WELCH_BATCH = 1 << 15


def _welch(x2: np.ndarray, seg: int, max_segments: int | None = None,
           period_frames: int | None = None, nfft: int | None = None) -> np.ndarray:
    """:func:`welch_power` of a checked float64 (n_channels, n_frames ≥ seg) array."""
    starts = _segment_starts(x2.shape[-1], seg, max_segments)
    counts = None
    if period_frames is not None and period_frames > 0:
        _, first, counts = np.unique(starts % int(period_frames), return_index=True,
                                          return_counts=True)
        starts = starts[first]
    n_fft = seg if nfft is None else max(seg, int(nfft))
    window, density = _welch_weights(seg, n_fft)
    view = np.lib.stride_tricks.sliding_window_view(x2, seg, axis=-1)
    out = np.empty((x2.shape[0], n_fft // 2 + 1))
    chunk = max(1, _WELCH_BATCH // (starts.size * seg))
    for lo in range(0, x2.shape[0], chunk):
        segs = view[lo : lo + chunk, starts]  # a copy: (c, n_segments, seg)
        segs -= segs.mean(axis=-1, keepdims=True)
        segs *= window
        spec = scipy.fft.rfft(segs, n=n_fft, axis=-1)
        power = spec.real**2 + spec.imag**2
        mean = power.mean(axis=1) if counts is None else np.average(power, axis=1, weights=counts)
        out[lo : lo + chunk] = mean * density
    return out


def _segment_starts(n: int, seg: int, max_segments: int | None) -> np.ndarray:
    hop = seg - seg // 2  # scipy's default overlap is nperseg // 2
    starts = hop * np.arange(1 + (n - seg) // hop)
    if max_segments is not None and starts.size > max_segments:
        starts = starts[np.round(np.linspace(0, starts.size - 1, int(max_segments))).astype(int)]
    return starts


@lru_cache(maxsize=32)
def _welch_weights(seg: int, n_fft: int) -> tuple[np.ndarray, np.ndarray]:
    """The periodic Hann window of ``seg`` samples and the one-sided density
    scale per bin of an ``n_fft``-point transform (``1 / Σ window²``, doubled
    except at 0 and at Nyquist), both read-only."""
    window = _hann_periodic(seg)
    density = np.full(n_fft // 2 + 1, 1.0 / np.sum(window**2))
    if n_fft % 2:
        density[1:] *= 2.0
    else:
        density[1:-1] *= 2.0
    window.setflags(write=False)
    density.setflags(write=False)
    return window, density


def _welch_pair(
    x2: np.ndarray, y2: np.ndarray, nperseg: int | None, max_segments: int | None = None,
    nfft: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    n = min(x2.shape[-1], y2.shape[-1])
    seg = min(n, 256) if nperseg is None else min(int(nperseg), n)
    if seg < 4:
        raise ParameterError(f"clips too short for a spectrum: {n} frames", parameter="x")
    # One segment length for both, so both spectra sit on the same frequency grid
    # (cycles per frame) whatever the clip lengths.
    return _welch(x2, seg, max_segments, nfft=nfft), _welch(y2, seg, max_segments, nfft=nfft)


def _moving(x2: np.ndarray) -> np.ndarray:
    """Whether each row's range is above the flat threshold (:func:`_ratio`'s)."""
    return np.ptp(x2, axis=-1) > _FLAT * (np.abs(x2).max(axis=-1) + 1.0)


def _distance_from_power(px: np.ndarray, py: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """:func:`spectral_distance` from the two Welch estimates; NaN where the
    input row is flat (``moving`` False) or either spectrum is zero."""
    ax, ay = np.sqrt(px), np.sqrt(py)
    nx, ny = np.linalg.norm(ax, axis=-1), np.linalg.norm(ay, axis=-1)
    ok = (nx > 0) & (ny > 0) & moving
    out = np.full(px.shape[0], np.nan)
    out[ok] = np.maximum(1.0 - np.sum(ax[ok] * ay[ok], axis=-1) / (nx[ok] * ny[ok]), 0.0)
    return out


def _npss_from_power(px: np.ndarray, py: np.ndarray) -> float:
    """:func:`npss` from the two Welch estimates."""
    tx, ty = px.sum(axis=-1), py.sum(axis=-1)
    ok = (tx > 0) & (ty > 0)
    if not ok.any():
        return float("nan")
    cx = np.cumsum(px[ok] / tx[ok, None], axis=-1)
    cy = np.cumsum(py[ok] / ty[ok, None], axis=-1)
    emd = np.abs(cx - cy).sum(axis=-1)
    return float(np.average(emd, weights=tx[ok]))


def spectral_distance(
    x: object, y: object, *, nperseg: int | None = None, max_segments: int | None = None,
    nfft: int | None = None,
) -> np.ndarray:
    """1 − cosine similarity of the Welch amplitude spectra of ``x`` and ``y``, per channel.

    Welch (:func:`welch_power`: Hann, 50% overlap, each segment's mean
    removed) with the same ``nperseg`` for both, default ``min(256, shorter
    length)``; amplitude is the square root of the power spectral density.
    0 means the same spectral shape; resampling by 2 moves every peak an
    octave down and gives a large distance. NaN for a flat channel.
    ``nfft`` zero-pads each segment to that many points (a finer frequency
    grid of the same spectrum; GUIDE's yardstick uses 1024); default ``nperseg``.
    """
    x2, y2 = _pair(x, y)
    px, py = _welch_pair(x2, y2, nperseg, max_segments, nfft)
    return _distance_from_power(px, py, _moving(x2))


def npss(
    x: object, y: object, *, nperseg: int | None = None, max_segments: int | None = None
) -> float:
    """Normalized power spectrum similarity (LAFAN1, Harvey et al. 2020); 0 is best.

    Per channel, the power spectrum is normalized to sum to 1, the earth
    mover's distance between ``x``'s and ``y``'s is the L1 norm of the
    difference of their cumulative sums, and the channels are averaged with
    ``x``'s total power as weights. LAFAN1 compares equal-length clips with one
    FFT; a retimed clip is longer or shorter, so both spectra here are Welch
    estimates with one segment length (see :func:`spectral_distance`) on one
    frequency grid. NaN when every channel is flat.
    """
    x2, y2 = _pair(x, y)
    px, py = _welch_pair(x2, y2, nperseg, max_segments)
    return _npss_from_power(px, py)


def spectral_figures(
    x: object, y: object, *, nperseg: int | None = None, max_segments: int | None = None
) -> tuple[np.ndarray, float]:
    """``(spectral_distance per channel, npss)`` from one pair of Welch estimates."""
    x2, y2 = _pair(x, y)
    px, py = _welch_pair(x2, y2, nperseg, max_segments)
    return _distance_from_power(px, py, _moving(x2)), _npss_from_power(px, py)


# ---------------------------------------------------------------------------
# envelope
# ---------------------------------------------------------------------------
def _sliding_rms(a: np.ndarray, window: int, trend: str) -> np.ndarray:
    """RMS over ``window`` frames of each row about its slow trend: the sliding
    mean over the same window (``trend="mean"``: a sliding standard deviation),
    or a local quadratic over ``4·window + 1`` frames (``trend="quadratic"``,
    a Savitzky–Golay fit; the row's mean when it is shorter than that)."""
    if trend == "mean":
        residual = a - uniform_filter1d(a, window, axis=-1, mode="nearest")
    elif a.shape[-1] > 4 * window + 2:
        residual = a - scipy.signal.savgol_filter(a, 4 * window + 1, 2, axis=-1)
    else:
        residual = a - a.mean(axis=-1, keepdims=True)
    power = uniform_filter1d(residual**2, window, axis=-1, mode="nearest")
    return np.sqrt(np.maximum(power, 0.0))


def envelope_error(x: object, y: object, *, window_frames: float | None = None,
                   trend: str = "mean") -> np.ndarray:
    """Relative RMS difference of the sliding-RMS envelopes, ``y`` at ``s·t`` against ``x`` at ``t``.

    The envelope is the RMS over ``window_frames`` (default: the YIN period
    of each ``x`` channel, else a quarter of the clip) about the channel's slow
    trend: the sliding mean over the same window (``trend="mean"``), or a
    local quadratic over four windows (``trend="quadratic"``, the reading of
    GUIDE's yardstick, which the pose-space figures use). The same window
    serves ``y`` (a good retime keeps the period, so one cycle is the same
    number of frames in both). Only times where both windows lie
    inside their clips are compared. ``s = n_frames(y) / n_frames(x)``.
    Returns ``rms(env_y(s·t) − env_x(t)) / rms(env_x)`` per channel; NaN for a
    flat channel.

    A clip shorter than two windows (a one-cycle game asset, or a clip of
    1.5 cycles compressed to half) has one envelope value, its RMS about its
    mean: then the figure is ``|rms(y) − rms(x)| / rms(x)``. (A window capped
    to fit, or edge frames filled in, would compare part of a cycle or
    padding, not amplitude.)
    """
    if trend not in ("mean", "quadratic"):
        raise ParameterError(f"trend must be 'mean' or 'quadratic', not {trend!r}", parameter="trend")
    x2, y2 = _pair(x, y)
    n_x, n_y = x2.shape[-1], y2.shape[-1]
    s = n_y / n_x
    if window_frames is None:
        per = yin_period(x2).period_frames
        windows = np.where(np.isfinite(per), per, n_x / 4.0)
    else:
        windows = np.full(x2.shape[0], float(window_frames))
    out = np.full(x2.shape[0], np.nan)
    width = np.maximum(np.round(windows), 3).astype(int)
    # Two whole windows in each clip, or the envelope has one value.
    short = 2 * width > min(n_x, n_y)
    if short.any():
        rms_x, rms_y = x2[short].std(axis=-1), y2[short].std(axis=-1)
        out[short] = _ratio(np.abs(rms_y - rms_x), rms_x, np.abs(x2[short]).max(axis=-1))
    for w in np.unique(width[~short]):
        rows = np.flatnonzero((width == w) & ~short)
        ex = _sliding_rms(x2[rows], w, trend)
        ey = _sliding_rms(y2[rows], w, trend)
        half = w / 2.0
        t = np.arange(n_x, dtype=np.float64)
        # Two whole windows in each clip leave at least two such times.
        keep = (t >= half) & (t <= n_x - 1 - half) & (s * t >= half) & (s * t <= n_y - 1 - half)
        if trend == "quadratic" and n_x > 3 * w:
            # The quadratic is fitted from one side within a window of the ends.
            keep &= (t >= w) & (t < n_x - w)
        tk = t[keep]
        ey_at = np.stack([np.interp(s * tk, np.arange(n_y), r) for r in ey])
        ex_at = ex[:, keep]
        num = np.sqrt(np.mean((ey_at - ex_at) ** 2, axis=-1))
        den = np.sqrt(np.mean(ex_at**2, axis=-1))
        scale = np.abs(x2[rows]).max(axis=-1)
        out[rows] = _ratio(num, den, scale)
    return out


# ---------------------------------------------------------------------------
# phase coupling
# ---------------------------------------------------------------------------
def phase_lag_cycles(a: object, b: object, *, period_frames: float) -> float:
    """The lag of ``b`` behind ``a``, in cycles, in [−0.5, 0.5).

    The lag maximizing the normalized cross-correlation of the detrended
    channels within half a period either way, refined by a parabola.
    """
    a1 = _detrend_linear(_as_2d(a, "a"))[0]
    b1 = _detrend_linear(_as_2d(b, "b"))[0]
    if a1.shape != b1.shape:
        raise ParameterError(f"a and b differ in length: {a1.shape} vs {b1.shape}", parameter="b")
    p = float(period_frames)
    if not np.isfinite(p) or p < 2 or p > a1.size:
        raise ParameterError(f"period_frames must be in [2, {a1.size}], got {period_frames!r}",
                             parameter="period_frames")
    n = a1.size
    max_lag = int(np.ceil(p / 2)) + 1
    n_fft = scipy.fft.next_fast_len(2 * n, real=True)
    xc = scipy.fft.irfft(
        scipy.fft.rfft(b1, n_fft) * np.conj(scipy.fft.rfft(a1, n_fft)), n_fft
    )
    lags = np.arange(-max_lag, max_lag + 1)
    vals = xc[lags % n_fft] / (n - np.abs(lags))
    i = int(np.argmax(vals))
    shift = 0.0
    if 0 < i < len(vals) - 1:
        den = vals[i - 1] - 2 * vals[i] + vals[i + 1]
        if den < 0:
            shift = 0.5 * (vals[i - 1] - vals[i + 1]) / den
    lag = (lags[i] + shift) / p
    return float((lag + 0.5) % 1.0 - 0.5)


def phase_coupling_change(
    x_a: object, x_b: object, y_a: object, y_b: object, *, period_frames_x: float,
    period_frames_y: float | None = None,
) -> float:
    """How many cycles a retime moved channel b against channel a (wrapped to [−0.5, 0.5))."""
    py = period_frames_x if period_frames_y is None else period_frames_y
    lx = phase_lag_cycles(x_a, x_b, period_frames=period_frames_x)
    ly = phase_lag_cycles(y_a, y_b, period_frames=py)
    return float((ly - lx + 0.5) % 1.0 - 0.5)


# ---------------------------------------------------------------------------
# loop seam
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopSeam:
    """The wrap from the last frame back to the first, per channel.

    step_ratio : ndarray [shape=(n_channels,)], ``|y[0] − y[−1]|`` over the
        largest ordinary step ``max|Δy|`` (≤ 1 means an ordinary step).
    velocity_change_ratio : ndarray [shape=(n_channels,)], the larger velocity
        change across the seam (from the step before it to the seam step, and
        from the seam step to the step after it) over the largest ordinary
        ``|Δ²y|``.
    """

    step_ratio: np.ndarray
    velocity_change_ratio: np.ndarray


def loop_seam(y: object) -> LoopSeam:
    """Measure how seamlessly ``y`` [shape=(n_channels, n_frames)] loops (n_frames ≥ 3)."""
    y2 = _as_2d(y, "y")
    if y2.shape[-1] < 3:
        raise ParameterError(f"a loop needs at least 3 frames, got {y2.shape[-1]}", parameter="y")
    scale = np.abs(y2).max(axis=-1)
    seam = y2[:, 0] - y2[:, -1]
    step = _ratio(np.abs(seam), np.abs(np.diff(y2, axis=-1)).max(axis=-1), scale)
    before = y2[:, -1] - y2[:, -2]
    after = y2[:, 1] - y2[:, 0]
    dv = np.maximum(np.abs(seam - before), np.abs(after - seam))
    vel = _ratio(dv, np.abs(np.diff(y2, n=2, axis=-1)).max(axis=-1), scale)
    return LoopSeam(step, vel)


def summarize(values: object) -> dict[str, float]:
    """``{"median", "p90", "max", "n"}`` over the finite values (NaN fields when none)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]  # a copy: sorted in place below
    if v.size == 0:
        return {"median": float("nan"), "p90": float("nan"), "max": float("nan"), "n": 0}
    # numpy's default ("linear") quantile by hand, after one sort: np.quantile
    # costs about 70 µs a call against 7 here, and the report summarizes seven
    # figures on every retime, 0.45 ms of a warm walk request's ~9 ms (measured
    # by the issue-13 rule, >= 5% end to end: kept).
    v.sort()
    s = v.tolist()
    n = len(s)

    def quantile(p: float) -> float:
        pos = p * (n - 1)
        lo = math.floor(pos)
        hi = min(lo + 1, n - 1)
        return s[lo] + (pos - lo) * (s[hi] - s[lo])

    return {"median": quantile(0.5), "p90": quantile(0.9), "max": s[-1], "n": n}
