"""Harmonic decomposition of motion paths (paper §4.2, eqs. (1)–(2)) and
harmonic retiming (paper §5.1.1, eq. (3)).

A motion path is modelled as ::

    f(t) = trend(t) + Σ_k a_k(t) cos φ_k(t) + noise(t)            (eq. (2))

with a slowly varying trend (mean posture, root drift), K partials whose
amplitude ``a_k`` and instantaneous frequency ``φ_k'(t)/2π`` vary over time,
and a residual "motion texture" (Perlin).

How the partials are found (measured against synthetic signals of known
partials in ``tests/motioncore/test_harmonics.py``):

1. A coarse fundamental period per group of channels: the cycle detector
   ``motioncore.cycles.detect_cycles`` when it is installed, otherwise a local
   windowed autocorrelation (paper §5.1.2, "the window computation").
2. The fundamental ridge f0(t), on a time × frequency picture chosen by
   ``method``:
   ``"stft"`` — the windowed Fourier transform (Delprat et al. 1992), computed
   with ``scipy.signal.ShortTimeFFT`` and a Gaussian window of std 0.75 cycle
   (at most a sixth of the clip, so it always fits);
   ``"gabor"`` — Gabor (Morlet) wavelets (Mallat), constant-Q, computed by FFT.
   The ridge is read off a harmonic-sum salience Σ_k |S(t, k·f)|² (so a channel
   whose energy sits at 2·f0 still votes for f0), restricted to a band around
   the coarse estimate, by dynamic programming with a penalty on frequency
   jumps (the forward–backward habit of ``tfridge``/ssqueezepy). The ridge can
   therefore not jump between components, and the partials are then *defined*
   at k·Φ(t), so they cannot jump either. On a clip of fewer than three cycles
   no window short enough to fit can separate f0 from the trend, and the
   coarse period is used as a constant start instead.
3. Local least squares: at grid frames every 1/8 cycle, the model
   trend + slope + Σ_k A_k cos kΦ + B_k sin kΦ is fitted jointly under a
   smooth window about three cycles long (a one-period boxcar cubed, computed
   with running sums, so O(N) per channel), giving the complex envelopes
   c_k(t) = a_k(t) e^{iθ_k(t)} and the trend; within a period of either end,
   where a window would hold too little of the clip, one window per end with
   envelope slopes is extrapolated. The envelopes' common phase drift is
   folded back into Φ (one refinement round, fitted on each group's
   principal components), and φ_k(t) = k·Φ(t) + θ_k(t).

The residual is *defined* as ``data − trend − Σ partials`` so that
``synthesize`` returns the (rotation-unwrapped) input to rounding error.

Group mode: the channels of one group share Φ(t) and keep their own a_k, θ_k;
the phase relation between groups (lag in cycles, coherence, frequency ratio)
is reported — the paper's strong and weak dependencies (§6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import fft as sp_fft
from scipy import signal as sp_signal
from scipy.interpolate import CubicSpline

from ._checks import as_frames, positive_number
from .cycles import detect_cycles
from .errors import ParameterError
from .rotations import rotation_rows

__all__ = [
    "HarmonicDecomposition",
    "PhaseRelation",
    "decompose_harmonics",
    "synthesize",
    "retime_harmonic",
    "channel_index",
    "partial_sum",
    "read_input",
    "unwrap_rotation_channels",
    "fundamental_period_frames",
]

_METHODS = ("stft", "gabor")
# Motion lives between 0.3 and 10 Hz (walks ~1 Hz, tremor up to ~10 Hz).
_F0_MIN_HZ = 0.3
_F0_MAX_HZ = 10.0
# Ridge search band around the coarse estimate: wide enough for a chirp of
# ±30 %, narrow enough to exclude the octaves (0.5·f0 and 2·f0).
_BAND_LO, _BAND_HI = 0.62, 1.6
_N_SALIENCE_HARMONICS = 3
# Partials closer than this to Nyquist alias; they are left to the residual.
_NYQUIST_GUARD = 0.9


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class PhaseRelation:
    """How group ``other`` moves against group ``reference`` (paper §6).

    ``frequency_ratio`` is the median f0(other)/f0(reference); ``multiple`` is
    that ratio rounded to an integer (≥ 1). ``lag_cycles`` in (−0.5, 0.5] is
    the circular mean of ψ_other − multiple·ψ_reference over time, in cycles of
    ``other`` (ψ = the group's fundamental phase, Φ plus the phase of the
    summed fundamental phasor of its channels). ``coherence`` in [0, 1] is the
    length of that circular mean: 1 when the lag never changes. ``strength``
    is ``"strong"`` (coherence ≥ 0.8 — a common periodic behaviour with phases
    locked to multiples of one fundamental) or ``"weak"``.
    """

    reference: str
    other: str
    lag_cycles: float
    coherence: float
    frequency_ratio: float
    multiple: int
    strength: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "reference": self.reference,
            "other": self.other,
            "lag_cycles": float(self.lag_cycles),
            "coherence": float(self.coherence),
            "frequency_ratio": float(self.frequency_ratio),
            "multiple": int(self.multiple),
            "strength": self.strength,
        }


@dataclass(frozen=True, eq=False)
class HarmonicDecomposition:
    """The harmonic decomposition of some channels (eq. (2)).

    Shapes (C = n_channels, K = n_partials, N = n_frames):

    amplitudes : (C, K, N) — a_k(t), in the channel's unit, ≥ 0
    frequencies_hz : (C, K, N) — instantaneous frequency φ_k'(t)/2π in Hz
        (a property, computed on first access)
    phases : (C, K, N) — φ_k(t) in radians, unwrapped along time
    trend : (C, N) — the mean/trend term
    residual : (C, N) — the noise ("motion texture"): data − trend − Σ partials
    explained_variance : (C,) — 1 − ‖residual‖²/‖data − trend‖², the share of
        the detrended variance the K partials explain (1.0 for a channel with
        nothing to explain)
    fundamental_hz : (G, N) — f0(t) of each group
    fundamental_phase : (G, N) — Φ(t) of each group, radians, Φ(0) = 0
    phase_offsets : (C, K) — amplitude-weighted circular mean of
        θ_k = φ_k − k·Φ_group, radians in (−π, π]
    channel_group : (C,) int — index of each channel's group
    groups : tuple of (name, channel indices into ``channels``)
    phase_relations : the relations between named groups (group mode only)
    channels : names of the C channels; ``source_channels`` their indices in
        the input
    fps : frames per second; ``method``: "stft" or "gabor";
    period_source : "cycles" (motioncore.cycles), "local" (autocorrelation
        here) or "given" (fundamental_hz)
    """

    amplitudes: np.ndarray
    phases: np.ndarray
    trend: np.ndarray
    residual: np.ndarray
    explained_variance: np.ndarray
    fundamental_hz: np.ndarray
    fundamental_phase: np.ndarray
    phase_offsets: np.ndarray
    channel_group: np.ndarray
    groups: tuple[tuple[str, tuple[int, ...]], ...]
    phase_relations: tuple[PhaseRelation, ...]
    channels: tuple[str, ...]
    source_channels: tuple[int, ...]
    fps: float
    method: str
    period_source: str
    # The grid (frames) and the envelope phases θ_k on it, from which the
    # instantaneous frequencies are computed on first use.
    _grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    _theta_grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0, 0)))
    _amp_grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0, 0)))
    # (G, 2): first and last frame of each group's well-centred fit windows.
    _span_frames: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))

    @cached_property
    def frequencies_hz(self) -> np.ndarray:
        """(C, K, N): instantaneous frequency φ_k'(t)/2π = k·f0(t) + θ_k'(t)/2π, Hz.

        Computed on first access (it is as large as ``amplitudes``) from the
        envelope phases θ_k on the fit's grid (a cubic spline's derivative).
        """
        n = self.n_frames
        frames = np.arange(n, dtype=np.float64)
        ks = np.arange(1, self.n_partials + 1)[None, :, None]
        if self._grid.size >= 4:
            dtheta = CubicSpline(self._grid, self._theta_grid, axis=-1)(frames, 1)
        elif self._grid.size >= 2:
            dtheta = np.gradient(_interp_frames(self._grid, self._theta_grid, frames), axis=-1)
        else:
            dtheta = np.zeros(self.amplitudes.shape)
        out = dtheta * (self.fps / (2 * math.pi))
        out += ks * self.fundamental_hz[self.channel_group][:, None, :]
        out.setflags(write=False)
        return out

    @property
    def n_channels(self) -> int:
        return self.amplitudes.shape[0]

    @property
    def n_partials(self) -> int:
        return self.amplitudes.shape[1]

    @property
    def n_frames(self) -> int:
        return self.amplitudes.shape[2]

    @property
    def partials(self) -> np.ndarray:
        """(C, K, N): each partial a_k(t)·cos φ_k(t)."""
        return self.amplitudes * np.cos(self.phases)

    def to_dict(
        self,
        *,
        max_frames: int | None = None,
        max_partials: int | None = None,
        channels: Sequence[str | int] | None = None,
        include_series: bool = True,
    ) -> dict[str, Any]:
        """A plain JSON-able form (lists of floats) for the service.

        ``max_frames`` decimates every time series by an integer stride so at
        most that many frames are returned (``times_s`` says which);
        ``max_partials`` keeps the first partials; ``channels`` keeps some
        channels (names or indices); ``include_series=False`` returns the
        summary only (no per-frame arrays).
        """
        if max_frames is not None and (not isinstance(max_frames, int) or max_frames < 1):
            raise ParameterError(f"max_frames must be an int ≥ 1, got {max_frames!r}", parameter="max_frames")
        if max_partials is not None and (not isinstance(max_partials, int) or max_partials < 1):
            raise ParameterError(
                f"max_partials must be an int ≥ 1, got {max_partials!r}", parameter="max_partials"
            )
        rows = list(range(self.n_channels))
        if channels is not None:
            rows = [_channel_index(c, self.channels) for c in channels]
        n_k = self.n_partials if max_partials is None else min(max_partials, self.n_partials)
        stride = 1 if max_frames is None else max(1, math.ceil(self.n_frames / max_frames))
        frames = np.arange(0, self.n_frames, stride)

        def series(a: np.ndarray) -> list:
            return np.round(a, 9).tolist()

        out: dict[str, Any] = {
            "fps": float(self.fps),
            "method": self.method,
            "period_source": self.period_source,
            "n_frames": int(self.n_frames),
            "n_partials": int(n_k),
            "channels": [self.channels[r] for r in rows],
            "explained_variance": [float(self.explained_variance[r]) for r in rows],
            "phase_offsets": series(self.phase_offsets[rows, :n_k]),
            "groups": [
                {"name": name, "channels": [self.channels[i] for i in idx]} for name, idx in self.groups
            ],
            "channel_group": [int(self.channel_group[r]) for r in rows],
            "mean_fundamental_hz": [float(np.mean(f)) for f in self.fundamental_hz],
            "phase_relations": [r.to_dict() for r in self.phase_relations],
        }
        if include_series:
            out.update(
                {
                    "frame_stride": int(stride),
                    "times_s": series(frames / self.fps),
                    "fundamental_hz": series(self.fundamental_hz[:, frames]),
                    "amplitudes": series(self.amplitudes[rows][:, :n_k][:, :, frames]),
                    "frequencies_hz": series(self.frequencies_hz[rows][:, :n_k][:, :, frames]),
                    "phases": series(self.phases[rows][:, :n_k][:, :, frames]),
                    "trend": series(self.trend[rows][:, frames]),
                    "residual": series(self.residual[rows][:, frames]),
                }
            )
        return out


def synthesize(
    decomposition: HarmonicDecomposition,
    *,
    partials: bool | Iterable[int] = True,
    trend: bool = True,
    residual: bool = True,
) -> np.ndarray:
    """Rebuild a signal (C, N) from a decomposition (eq. (2)).

    ``partials`` is True (all), False (none) or an iterable of 1-based partial
    numbers. All three parts together give back the decomposed (unwrapped)
    input to rounding error; the partials alone give the clean periodic motion.
    """
    d = decomposition
    out = np.zeros(d.residual.shape, dtype=np.float64)
    if partials is True:
        out += _partial_sum(d.amplitudes, d.phases)
    elif partials is not False:
        ks = sorted({int(k) for k in partials})
        for k in ks:
            if not 1 <= k <= d.n_partials:
                raise ParameterError(
                    f"partial numbers run from 1 to {d.n_partials}, got {k}", parameter="partials"
                )
        if ks:
            idx = [k - 1 for k in ks]
            out += _partial_sum(d.amplitudes[:, idx], d.phases[:, idx])
    if trend:
        out += d.trend
    if residual:
        out += d.residual
    return out


def partial_sum(amplitudes: np.ndarray, phases: np.ndarray) -> np.ndarray:
    # One fixed summation order, shared by analysis and synthesis, so that
    # partials + trend + residual reproduces the input to the last bits.
    return np.einsum("ckn,ckn->cn", amplitudes, np.cos(phases))


# --------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------

def channel_index(c: str | int, names: Sequence[str]) -> int:
    """The row of channel ``c`` (a name in ``names`` or an index); ParameterError otherwise."""
    if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
        i = int(c)
        if not 0 <= i < len(names):
            raise ParameterError(f"channel index {i} out of range 0..{len(names) - 1}", parameter="channels")
        return i
    if isinstance(c, str):
        try:
            return list(names).index(c)
        except ValueError:
            raise ParameterError(f"no channel named {c!r}", parameter="channels") from None
    raise ParameterError(f"a channel is a name or an index, got {c!r}", parameter="channels")


def read_input(data_or_motion: object, fps: float | None) -> tuple[np.ndarray, float, tuple[str, ...]]:
    """(data (C, N) float64 copy, fps, channel names) from a Motion or an array."""
    motion_data = getattr(data_or_motion, "data", None)
    if motion_data is not None and hasattr(data_or_motion, "frame_time"):
        data = np.array(motion_data, dtype=np.float64)
        names = tuple(getattr(data_or_motion, "channels"))
        motion_fps = 1.0 / float(getattr(data_or_motion, "frame_time"))
        if fps is not None and not math.isclose(float(fps), motion_fps, rel_tol=1e-6):
            raise ParameterError(
                f"fps={fps!r} contradicts the motion's frame time ({motion_fps:g} fps)", parameter="fps"
            )
        fps = motion_fps
    else:
        # Copied, as in the Motion branch: the analysis owns its input.
        data = np.array(as_frames(data_or_motion, error=ParameterError), copy=True)
        names = tuple(f"channel_{i}" for i in range(data.shape[0]))
    fps = _check_fps(fps)
    if data.shape[0] == 0:
        raise ParameterError("data has no channels", parameter="data")
    if not np.isfinite(data).all():
        raise ParameterError("data holds non-finite values", parameter="data")
    return data, fps, names


_channel_index, _read_input, _partial_sum = channel_index, read_input, partial_sum


def _check_fps(fps: object) -> float:
    if fps is None:
        raise ParameterError("fps is required for an array input", parameter="fps")
    return positive_number(fps, "fps")


def unwrap_rotation_channels(data: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Rotation channels (degrees, names ending in "rotation") made continuous
    (np.unwrap, period 360°). data [shape=(n_channels, n_frames)] → a new array,
    or ``data`` itself when it has no rotation channel."""
    rot = rotation_rows(tuple(names))
    if not rot.size:
        return data
    out = data.copy()
    out[rot] = np.unwrap(data[rot], period=360.0, axis=-1)
    return out


_unwrap_rotations = unwrap_rotation_channels


def _resolve_groups(
    groups: object, selected: list[int], names: Sequence[str]
) -> list[tuple[str, list[int]]]:
    """Groups as (name, positions into ``selected``); ungrouped channels alone."""
    pos = {src: i for i, src in enumerate(selected)}
    if groups is None or (isinstance(groups, str) and groups == "all"):
        return [("all", list(range(len(selected))))]
    if isinstance(groups, str):
        if groups != "each":
            raise ParameterError(
                f"groups must be None, 'all', 'each', a mapping or a list of channel lists, got {groups!r}",
                parameter="groups",
            )
        return [(names[src], [i]) for i, src in enumerate(selected)]
    if isinstance(groups, Mapping):
        items = [(str(k), v) for k, v in groups.items()]
    else:
        items = [(f"group_{i}", v) for i, v in enumerate(groups)]  # type: ignore[arg-type]
    out: list[tuple[str, list[int]]] = []
    used: set[int] = set()
    for gname, members in items:
        if isinstance(members, (str, int)):
            members = [members]
        idx = []
        for m in members:
            src = _channel_index(m, names)
            if src not in pos:
                raise ParameterError(
                    f"group {gname!r} names channel {names[src]!r}, which is not selected",
                    parameter="groups",
                )
            if pos[src] in used:
                raise ParameterError(
                    f"channel {names[src]!r} is in two groups", parameter="groups"
                )
            used.add(pos[src])
            idx.append(pos[src])
        if not idx:
            raise ParameterError(f"group {gname!r} is empty", parameter="groups")
        out.append((gname, idx))
    for i, src in enumerate(selected):
        if i not in used:
            out.append((names[src], [i]))
    return out


# --------------------------------------------------------------------------
# coarse period
# --------------------------------------------------------------------------
def _detrend_linear(x: np.ndarray) -> np.ndarray:
    n = x.shape[-1]
    t = np.arange(n) - (n - 1) / 2.0
    slope = (x @ t) / max(float(t @ t), 1e-300)
    return x - x.mean(axis=-1, keepdims=True) - slope[..., None] * t


def _normalize_rows(x: np.ndarray) -> np.ndarray:
    std = x.std(axis=-1, keepdims=True)
    return x / np.where(std > 1e-12, std, 1.0)


def _local_period_frames(x: np.ndarray, fps: float) -> float:
    """Fundamental period (frames) of the rows of ``x`` taken together.

    The paper's window computation (§5.1.2): a windowed circular
    autocorrelation, summed over the rows; the period is the lag of its
    dominant maximum, preferring a sub-multiple that is nearly as high (so the
    fundamental, not a multiple of it, is picked). Parabolic interpolation.
    """
    n = x.shape[-1]
    y = _normalize_rows(_detrend_linear(x)) * np.hanning(n)
    nfft = sp_fft.next_fast_len(2 * n)
    spec = sp_fft.rfft(y, nfft, axis=-1)
    ac = sp_fft.irfft((spec * spec.conj()).real.sum(axis=0), nfft)[:n]
    # Undo the triangular bias of the finite window so the maxima at
    # multiples of the period are comparable.
    w = np.hanning(n)
    wac = sp_fft.irfft(np.abs(sp_fft.rfft(w, nfft)) ** 2, nfft)[:n]
    ac = ac / np.maximum(wac, wac[0] * 1e-3)
    lo = max(2, int(math.floor(fps / _F0_MAX_HZ)))
    hi = min(int(math.ceil(fps / _F0_MIN_HZ)), int(0.75 * n))
    if hi <= lo + 2:
        return float(max(lo, n / 2))
    seg = ac[lo:hi]
    peaks, _ = sp_signal.find_peaks(seg)
    if peaks.size == 0:
        return float(lo + int(np.argmax(seg)))
    best = peaks[np.argmax(seg[peaks])]
    for div in (3, 2):
        target = (best + lo) / div - lo
        near = peaks[np.abs(peaks - target) <= max(2.0, 0.08 * (best + lo) / div)]
        if near.size and seg[near].max() >= 0.85 * seg[best]:
            best = near[np.argmax(seg[near])]
            break
    i = best + lo
    if 1 <= i < n - 1:
        y0, y1, y2 = ac[i - 1], ac[i], ac[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            return float(i + 0.5 * (y0 - y2) / den)
    return float(i)


def _cycles_period_frames(x: np.ndarray, fps: float) -> float | None:
    """The whole-clip period of :func:`motioncore.detect_cycles` (frames), or
    None when it finds none. Its errors propagate."""
    period = float(detect_cycles(x, fps=fps, track=False, per_channel=False).period_frames)
    return period if math.isfinite(period) and period > 0 else None


def fundamental_period_frames(x: np.ndarray, fps: float) -> float:
    """One fundamental cycle of the rows of x [shape=(n_channels, n_frames)] taken
    together (frames): :func:`motioncore.detect_cycles`' period, or, when it
    finds none, the ridge's coarse estimate (:func:`_local_period_frames`)."""
    p = _cycles_period_frames(x, fps)
    return _local_period_frames(x, fps) if p is None else p


# --------------------------------------------------------------------------
# time × frequency analyses and the fundamental ridge
# --------------------------------------------------------------------------
def _analysis_signals(x: np.ndarray) -> np.ndarray:
    """At most 3 rows carrying the group's oscillation (normalised, detrended).

    The summed power of all channels equals that of all their principal
    components; the first three carry nearly all of it.
    """
    y = _normalize_rows(_detrend_linear(x))
    if y.shape[0] <= 3:
        return y
    # Principal components through the small (C, C) covariance, not an SVD of
    # the (C, N) data: the same top components at a fraction of the cost.
    evals, evecs = np.linalg.eigh(y @ y.T)
    return evecs[:, -3:].T @ y


def _window_sigma_frames(period_frames: float, n_frames: int) -> float:
    # ~0.75 cycle std (≈ 4.5 cycles of support at ±3σ would exceed short clips):
    # keep the window inside the clip so a few-cycle clip still has a centre.
    return float(min(0.75 * period_frames, n_frames / 6.0))


def _salience_grid(f_c: float, fps: float) -> np.ndarray:
    ratios = np.exp(np.linspace(math.log(_BAND_LO), math.log(_BAND_HI), 49))
    return f_c * ratios


def _stft_salience(
    y: np.ndarray, fps: float, period: float, hop: int, n_steps: int, cand: np.ndarray
) -> np.ndarray:
    """Harmonic-sum power (n_cand, n_steps) on the windowed Fourier transform."""
    n = y.shape[-1]
    sigma = _window_sigma_frames(period, n)
    half = int(math.ceil(3 * sigma))
    win = sp_signal.windows.gaussian(2 * half + 1, sigma)
    mfft = int(2 ** math.ceil(math.log2(max(2 * half + 1, 16 * period))))
    # The slices of scipy.signal.ShortTimeFFT(win, hop, mfft).stft(y, p0=0,
    # p1=n_steps) (slice p centred at frame p·hop, zero outside the clip),
    # all in one batched FFT: ShortTimeFFT transforms slice by slice in a
    # Python loop, which with one fundamental per channel was a third of the
    # decomposition. Only |S|² is used, so its phase convention (the window
    # rolled to its centre) does not matter.
    width = 2 * half + 1
    padded = np.pad(y, ((0, 0), (half, half + hop)))
    slices = np.lib.stride_tricks.sliding_window_view(padded, width, axis=-1)[:, : (n_steps - 1) * hop + 1 : hop]
    spec = sp_fft.rfft(slices * win, n=mfft, axis=-1)  # (S, T, F)
    power = np.einsum("stf,stf->ft", spec.real, spec.real) + np.einsum("stf,stf->ft", spec.imag, spec.imag)
    df = fps / mfft
    sal = np.zeros((cand.size, n_steps))
    for k in range(1, _N_SALIENCE_HARMONICS + 1):
        fk = k * cand
        ok = fk < 0.5 * fps
        pos = fk[ok] / df
        i0 = np.floor(pos).astype(int)
        frac = (pos - i0)[:, None]
        i1 = np.minimum(i0 + 1, power.shape[0] - 1)
        sal[ok] += (1 - frac) * power[i0] + frac * power[i1]
    return sal


def _gabor_salience(
    y: np.ndarray, fps: float, period: float, hop: int, n_steps: int, cand: np.ndarray
) -> np.ndarray:
    """Harmonic-sum power (n_cand, n_steps) on a Gabor (Morlet) wavelet transform.

    Analytic Morlet wavelets, defined in the frequency domain as Gaussians of
    constant relative bandwidth (constant Q): at frequency f the time std is
    ``q/f`` seconds with ``q`` cycles (0.75, less for very short clips). The
    transform is evaluated only every ``hop`` frames by folding the spectrum
    (exact aliasing identity of the DFT), which keeps it cheap.
    """
    n = y.shape[-1]
    q = _window_sigma_frames(period, n) / period  # cycles
    sigma_max = q * fps / (cand[0])  # frames, at the lowest frequency
    m = int(math.ceil((n + 6 * sigma_max) / hop))
    m = sp_fft.next_fast_len(max(m, n_steps))
    nfft = m * hop
    spec = sp_fft.fft(y, nfft, axis=-1)  # (S, nfft)
    nu = sp_fft.fftfreq(nfft, d=1.0 / fps)
    sal = np.zeros((cand.size, n_steps))
    for k in range(1, _N_SALIENCE_HARMONICS + 1):
        fk = k * cand
        ok = np.nonzero(fk < 0.5 * fps)[0]
        for j in ok:
            f = fk[j]
            sig_f = f / (2 * math.pi * q)
            band = np.nonzero((nu > 0) & (np.abs(nu - f) < 5 * sig_f))[0]
            psi = np.exp(-0.5 * ((nu[band] - f) / sig_f) ** 2)
            folded = np.zeros((y.shape[0], m), dtype=np.complex128)
            np.add.at(folded, (slice(None), band % m), spec[:, band] * psi)
            w = sp_fft.ifft(folded, axis=-1)[:, :n_steps]
            sal[j] += (np.abs(w) ** 2).sum(axis=0)
    return sal


def _ridge(sal: np.ndarray, penalty: float) -> np.ndarray:
    """Fractional index (n_steps,) of the best continuous ridge through ``sal``.

    Dynamic programming over time: cost = −log(normalised salience) + penalty ·
    (Δ index)², jumps limited to ±3 candidate bins per step; then a parabolic
    refinement of the log-salience around the ridge.
    """
    n_c, n_t = sal.shape
    e = sal / max(float(sal.sum()), 1e-300)
    cost = -np.log(e + 1e-12)
    max_jump = 3
    shifts = np.arange(-max_jump, max_jump + 1)
    back = np.zeros((n_c, n_t), dtype=np.int64)
    idx = np.arange(n_c)
    # src[i, s] = i − shift_s: the predecessor bins, as indices into acc
    # padded with +inf on both sides (so out-of-range moves never win).
    src = idx[:, None] - shifts[None, :]
    src_pad = src + max_jump
    jump_cost = penalty * shifts.astype(np.float64) ** 2
    acc_pad = np.full(n_c + 2 * max_jump, np.inf)
    acc_pad[max_jump : max_jump + n_c] = cost[:, 0]
    rows = np.arange(n_c)
    for t in range(1, n_t):
        cand = acc_pad[src_pad] + jump_cost  # (n_c, 2·max_jump+1)
        best = np.argmin(cand, axis=1)
        back[:, t] = src[rows, best]
        acc_pad[max_jump : max_jump + n_c] = cand[rows, best] + cost[:, t]
    acc = acc_pad[max_jump : max_jump + n_c]
    path = np.zeros(n_t, dtype=np.int64)
    path[-1] = int(np.argmin(acc))
    for t in range(n_t - 1, 0, -1):
        path[t - 1] = back[path[t], t]
    frac = path.astype(np.float64)
    inner = (path > 0) & (path < n_c - 1)
    tt = np.nonzero(inner)[0]
    if tt.size:
        ls = np.log(sal[:, tt] + 1e-300)
        y0 = ls[path[tt] - 1, np.arange(tt.size)]
        y1 = ls[path[tt], np.arange(tt.size)]
        y2 = ls[path[tt] + 1, np.arange(tt.size)]
        den = y0 - 2 * y1 + y2
        ok = den < 0
        off = np.where(ok, 0.5 * (y0 - y2) / np.where(ok, den, -1.0), 0.0)
        frac[tt] += np.clip(off, -0.5, 0.5)
    return frac


def _fundamental_track(
    y: np.ndarray, fps: float, period: float, method: str
) -> np.ndarray:
    """f0(t) in Hz at every frame (N,) along the fundamental ridge."""
    n = y.shape[-1]
    hop = max(1, int(round(period / 4)))  # a quarter cycle per ridge step
    n_steps = int(math.ceil((n - 1) / hop)) + 1
    f_c = fps / period
    cand = _salience_grid(f_c, fps)
    if method == "stft":
        sal = _stft_salience(y, fps, period, hop, n_steps, cand)
    else:
        sal = _gabor_salience(y, fps, period, hop, n_steps, cand)
    # Penalty per candidate bin² and step, relative to the curvature of the
    # log-power peak (a Gaussian of std sigma_bins): the ridge may drift a bin
    # per step at little cost, and cannot hop to another component, which
    # would take many penalised steps across a valley of low salience.
    sigma_t = _window_sigma_frames(period, n)
    sigma_f = fps / (2 * math.pi * sigma_t)  # Hz, at f_c (both analyses)
    bin_hz = f_c * (math.log(_BAND_HI) - math.log(_BAND_LO)) / (cand.size - 1)
    sigma_bins = sigma_f / bin_hz
    frac = _ridge(sal, penalty=0.25 / sigma_bins**2)
    log_ratio = np.interp(frac, np.arange(cand.size), np.log(cand))
    # A ripple of the ridge at the cycle rate would become a phase modulation
    # the envelopes cannot follow: smooth the track over a cycle (4 steps),
    # twice, with local lines (Savitzky–Golay, order 1) so the ends and a
    # chirp's slope are kept.
    width = 5
    if log_ratio.size > width:
        for _ in range(2):
            log_ratio = sp_signal.savgol_filter(log_ratio, width, 1, mode="interp")
    t_steps = np.arange(n_steps) * hop
    return np.exp(np.interp(np.arange(n), t_steps, log_ratio))


# --------------------------------------------------------------------------
# demodulation
# --------------------------------------------------------------------------
def _window_sums(y: np.ndarray, half: np.ndarray, hop: int, n_grid: int) -> np.ndarray:
    """Σ_τ w_j(τ)·y(τ) at the grid frames t_j = j·hop, j < n_grid; y (R, ..., N).

    The window w_j (one per row r, with half[r]) is a boxcar of one period
    (2·half+1 frames), sampled every ``hop`` frames and smoothed by two more
    boxcars of about one period on that grid: ≈ a cubed boxcar, support ≈ 3
    periods, σ ≈ P/2, positive, cut (not renormalised) at the clip's ends. The
    first boxcar of one period has exact zeros at the harmonic spacing, so
    neighbouring partials barely leak into each other's estimate. Running sums
    make the cost one cumulative sum of ``y`` whatever the period.
    """
    n = y.shape[-1]
    out = np.empty(y.shape[:-1] + (n_grid,), dtype=y.dtype)
    for h in np.unique(half):
        rows = np.nonzero(half == h)[0]
        h = int(h)
        h2 = max(1, int(round(h / hop)))
        sub = y[rows] if rows.size != half.size else y
        s = np.empty(sub.shape[:-1] + (n + 1,), dtype=np.result_type(sub.dtype, np.float64))
        s[..., 0] = 0.0
        np.cumsum(sub, axis=-1, out=s[..., 1:])
        # First pass at the grid positions, extended by 2·h2 samples either
        # side so the two grid passes see the zero padding correctly.
        j = np.arange(-2 * h2, n_grid + 2 * h2)
        pos = j * hop
        b = s[..., np.clip(pos + h + 1, 0, n)] - s[..., np.clip(pos - h, 0, n)]
        for _ in range(2):
            zero = np.zeros(b.shape[:-1] + (1,), dtype=b.dtype)
            c = np.concatenate([zero, np.cumsum(b, axis=-1)], axis=-1)
            m = b.shape[-1]
            k = np.arange(m)
            b = c[..., np.minimum(k + h2 + 1, m)] - c[..., np.maximum(k - h2, 0)]
        out[rows] = b[..., 2 * h2 : 2 * h2 + n_grid]
    return out


def _basis(n_k: int, slopes: bool) -> np.ndarray:
    """Rows (power of (τ−t), is_sine, harmonic) of the local model's columns."""
    rows = [(0, 0, 0), (1, 0, 0)]
    rows += [(0, s, k) for k in range(1, n_k + 1) for s in (0, 1)]
    if slopes:
        rows += [(1, s, k) for k in range(1, n_k + 1) for s in (0, 1)]
    return np.array(rows, dtype=np.int64)


def _phasors(phase: np.ndarray, m_max: int) -> np.ndarray:
    """e^{imΦ} for m = 0..m_max, (..., m_max+1, N), by repeated products
    (one complex exponential instead of m_max+1)."""
    e1 = np.exp(1j * phase)
    out = np.empty(phase.shape[:-1] + (m_max + 1, phase.shape[-1]), dtype=np.complex128)
    out[..., 0, :] = 1.0
    for m in range(1, m_max + 1):
        np.multiply(out[..., m - 1, :], e1, out=out[..., m, :])
    return out


def _window_weights(half: int, hop: int, j: int, n: int) -> np.ndarray:
    """The weights w_j(τ), τ = 0..n−1, that :func:`_window_sums` applies at t_j."""
    h2 = max(1, int(round(half / hop)))
    box2 = np.ones(2 * h2 + 1)
    c2 = np.convolve(box2, box2)  # offsets −2h2..2h2 on the grid
    w = np.zeros(n)
    for i, c in enumerate(c2):
        centre = (j + i - 2 * h2) * hop
        lo, hi = max(centre - half, 0), min(centre + half + 1, n)
        if lo < hi:
            w[lo:hi] += c
    return w


def _fit_span(half_g: np.ndarray, hop: int, n: int, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Per group, the first and last grid index whose window is centred a
    period or more inside the clip (beyond them the fit is extrapolated)."""
    period_g = 2.0 * half_g.astype(np.float64) + 1.0
    j_lo = np.minimum(np.ceil(np.minimum(period_g, 0.5 * (n - 1)) / hop).astype(np.int64), n_grid - 1)
    j_hi = np.maximum(np.floor(np.maximum(n - 1 - period_g, 0.5 * (n - 1)) / hop).astype(np.int64), j_lo)
    return j_lo, j_hi


def _local_fit(
    x: np.ndarray,
    phase: np.ndarray,
    channel_group: np.ndarray,
    half_g: np.ndarray,
    valid: np.ndarray,
    hop: int,
    n_grid: int,
    tscale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local least squares at the grid frames t_j = j·hop.

    At each t_j, fit with the window of :func:`_window_sums` the model ::

        β0 + β1·(τ−t) + Σ_k A_k cos kΦ(τ) + B_k sin kΦ(τ)

    to x(τ): the trend's value and slope, and each partial's complex envelope
    c_k = A_k − i·B_k (partial_k = Re(c_k e^{ikΦ})). Fitting the whole model
    jointly (rather than heterodyning each partial alone) keeps trend, cosines
    and sines apart wherever the window is not symmetric. The normal equations
    come from window sums of (τ−t)^p·e^{imΦ} (p ≤ 2, m ≤ 2K; shared by a
    group) and of x·e^{ikΦ}, (τ−t)·x (per channel).

    Within a period of either end a window holds too little of the clip for
    its unknowns, so the windows stop one period in; there the envelopes are
    fitted with slopes as well (A_k + A'_k·(τ−t), ...; explicit weights, two
    windows per group) and extrapolated along those lines, which removes the
    first-order bias of a chirp or a decay at the ends.

    x (C, N), phase (G, N), valid (G, K, J) 0/1. Returns trend (C, J),
    envelopes c (C, K, J) and their rates ċ (C, K, J) per frame, complex.
    """
    n_ch, n = x.shape
    n_groups = phase.shape[0]
    n_k = valid.shape[1]
    tau = (np.arange(n, dtype=np.float64) - 0.5 * (n - 1)) / tscale
    # Per group: the grid frames whose window centre is at least a period
    # from either end (the others are extrapolated from the end windows).
    j_lo_g, j_hi_g = _fit_span(half_g, hop, n, n_grid)
    inner = np.arange(int(j_lo_g.min()), int(j_hi_g.max()) + 1)
    t_all = (np.arange(n_grid) * hop - 0.5 * (n - 1)) / tscale
    t = t_all[inner]
    basis = _basis(n_k, False)
    m = basis.shape[0]
    ms = np.arange(0, 2 * n_k + 1)
    p = basis[:, 0][:, None] + basis[:, 0][None, :]
    ki, kj = basis[:, 2][:, None], basis[:, 2][None, :]
    si, sj = basis[:, 1][:, None], basis[:, 1][None, :]
    d, a = np.abs(ki - kj), ki + kj
    sg = np.sign(ki - kj)
    # gram = Re S[p,|i−j|]·A + Re S[p,i+j]·B + Im S[p,i+j]·Cs + Im S[p,|i−j|]·D:
    # cos·cos = ½[cos(i−j) + cos(i+j)], sin·sin = ½[cos(i−j) − cos(i+j)],
    # cos(iΦ)·sin(jΦ) = ½[sin(i+j) − sin(i−j)], sin(iΦ)·cos(jΦ) = ½[sin(i+j) + sin(i−j)].
    coef_a = np.where(si == sj, 0.5, 0.0)
    coef_b = np.where(si == sj, np.where(si == 0, 0.5, -0.5), 0.0)
    coef_c = np.where(si != sj, 0.5, 0.0)
    coef_d = np.where(si != sj, np.where(si == 0, -0.5, 0.5) * sg, 0.0)
    # The same combination as one matrix product: gram (g·J, M·M) = the
    # sums' real and imaginary parts (g·J, 3·(2K+1)·2) @ coef_mat — one BLAS
    # call instead of two complex gathers and seven passes over (g, J, M, M)
    # (half of the decomposition's time with one fundamental per channel).
    n_s = ms.size
    coef_mat = np.zeros((3 * n_s * 2, m * m))
    flat_ij = np.arange(m * m).reshape(m, m)
    for coef, idx, part in ((coef_a, d, 0), (coef_b, a, 0), (coef_c, a, 1), (coef_d, d, 1)):
        np.add.at(coef_mat, ((p * n_s + idx) * 2 + part, flat_ij), coef)
    col_k = basis[:, 2]
    harm = col_k > 0
    eye = np.eye(m)
    trivial = n_groups == n_ch and np.array_equal(channel_group, np.arange(n_ch))

    # Right-hand sides, per channel: window sums of x·e^{ikΦ} and τ·x.
    half_c = half_g[channel_group]
    r0 = np.empty((n_ch, n_k + 1, inner.size), dtype=np.complex128)
    # Channels in small chunks: the (chunk, K+1, N) products stay in cache,
    # which on a busy machine is most of the cost.
    chunk = max(1, int(2e6 // ((n_k + 1) * n * 16)))
    shared = _phasors(phase[:1], n_k) if n_groups == 1 else None  # (1, K+1, N)
    for c0 in range(0, n_ch, chunk):
        rows = np.arange(c0, min(n_ch, c0 + chunk))
        ek = shared if shared is not None else _phasors(phase[channel_group[rows]], n_k)
        prod = ek * x[rows, None, :]
        r0[rows] = _window_sums(prod, half_c[rows], hop, n_grid)[..., inner]
    r1 = _window_sums(x * tau, half_c, hop, n_grid)[..., inner] - t * r0[:, 0].real
    rhs = np.empty((n_ch, inner.size, m))
    rhs[:, :, 0] = r0[:, 0].real
    rhs[:, :, 1] = r1
    rhs[:, :, 2::2] = np.moveaxis(r0[:, 1:].real, 1, -1)
    rhs[:, :, 3::2] = np.moveaxis(r0[:, 1:].imag, 1, -1)

    # Normal matrices, per group, in chunks of groups (each is (J, M, M); in
    # the one-fundamental-per-channel mode they would not fit all at once).
    sol = np.empty((n_ch, inner.size, m))
    g_chunk = max(1, int(1e6 // (inner.size * m * m)))
    for g0 in range(0, n_groups, g_chunk):
        gs = np.arange(g0, min(n_groups, g0 + g_chunk))
        e = _phasors(phase[gs], 2 * n_k)  # (g, 2K+1, N)
        w0 = _window_sums(e, half_g[gs], hop, n_grid)[..., inner]
        w1 = _window_sums(e[:, : n_k + 1] * tau, half_g[gs], hop, n_grid)[..., inner]
        tau_sums = _window_sums(
            np.broadcast_to(np.stack([tau, tau * tau]), (gs.size, 2, n)).copy(), half_g[gs], hop, n_grid
        )[..., inner]
        sm = np.zeros((gs.size, 3, ms.size, inner.size), dtype=np.complex128)
        sm[:, 0] = w0
        sm[:, 1, : n_k + 1] = w1 - t * w0[:, : n_k + 1]
        sm[:, 2, 0] = tau_sums[:, 1] - 2 * t * tau_sums[:, 0] + t * t * w0[:, 0]
        sm = np.ascontiguousarray(np.moveaxis(sm, -1, 1))  # (g, J, 3, 2K+1)
        gram = (sm.view(np.float64).reshape(gs.size * inner.size, -1) @ coef_mat).reshape(gs.size, inner.size, m, m)
        # Partials at or above the Nyquist guard are left out of the model
        # (valid is per group: it depends on the group's f0 only).
        off = np.zeros((gs.size, inner.size, m), dtype=bool)
        off[:, :, harm] = np.moveaxis(valid[gs][:, :, inner], 1, -1)[:, :, col_k[harm] - 1] < 0.5
        if off.any():
            gram = np.where(off[..., :, None] | off[..., None, :], 0.0, gram)
            gram = gram + off[..., :, None] * eye
        # the ridge on the diagonal, in place (gram is this chunk's own array)
        diag_idx = np.arange(m)
        gram[..., diag_idx, diag_idx] += (1e-10 / m) * np.einsum("gjii->gj", gram)[..., None]
        if trivial:
            b = np.where(off, 0.0, rhs[gs])
            sol[gs] = np.linalg.solve(gram, b[..., None])[..., 0]
            continue
        for li, g_i in enumerate(gs):
            idx = np.nonzero(channel_group == g_i)[0]
            # One factorisation per grid frame serves all the group's channels.
            b = np.where(off[li][None], 0.0, rhs[idx])
            sol[idx] = np.moveaxis(np.linalg.solve(gram[li], np.moveaxis(b, 0, -1)), -1, 0)

    trend = np.empty((n_ch, n_grid))
    env = np.empty((n_ch, n_k, n_grid), dtype=np.complex128)
    denv = np.empty((n_ch, n_k, n_grid), dtype=np.complex128)
    trend[:, inner] = sol[:, :, 0]
    env[:, :, inner] = np.moveaxis(sol[:, :, 2::2] - 1j * sol[:, :, 3::2], -1, 1)
    if inner.size > 1:
        denv[:, :, inner] = np.gradient(env[:, :, inner], hop, axis=-1)
    else:
        denv[:, :, inner] = 0.0

    # The ends: one window per end and group, with envelope slopes.
    full = _basis(n_k, True)
    for g_i in range(n_groups):
        j_lo, j_hi = int(j_lo_g[g_i]), int(j_hi_g[g_i])
        for j_c, js in ((j_lo, np.arange(0, j_lo)), (j_hi, np.arange(j_hi + 1, n_grid))):
            if js.size == 0:
                continue
            t_c = t_all[j_c]
            idx = np.nonzero(channel_group == g_i)[0]
            w = _window_weights(int(half_g[g_i]), hop, j_c, n)
            sel = np.nonzero(w > 0)[0]
            lag = tau[sel] - t_c
            ph = phase[g_i, sel]
            cols = [np.ones(sel.size), lag]
            for pw, sn, k in full[2:]:
                trig = np.sin(k * ph) if sn else np.cos(k * ph)
                cols.append(trig * lag if pw else trig)
            bmat = np.stack(cols, axis=1)  # (L, M2)
            keep = np.ones(full.shape[0], dtype=bool)
            ok_k = valid[g_i, :, j_c] > 0.5
            keep[2:] = ok_k[full[2:, 2] - 1]
            bk = bmat[:, keep]
            gram_e = bk.T @ (bk * w[sel][:, None])
            # A mild prior that envelopes and trend change slowly: on a clip
            # of two or three cycles the slope columns are nearly collinear
            # with the others (normal matrix conditioned ~1e9) and would
            # extrapolate wildly; 1e-3 of the window's weight shrinks a
            # well-determined slope by well under 1 %.
            slope_cols = np.nonzero(full[keep][:, 0] == 1)[0]
            ridge = np.full(bk.shape[1], 1e-10 * np.trace(gram_e) / bk.shape[1])
            ridge[slope_cols] += 1e-3 * float(w[sel].sum())
            gram_e = gram_e + np.diag(ridge)
            coef = np.linalg.solve(gram_e, bk.T @ (x[idx][:, sel] * w[sel]).T)
            full_coef = np.zeros((full.shape[0], idx.size))
            full_coef[keep] = coef
            lever = (t_all[js] - t_c) * tscale  # frames
            beta0, beta1 = full_coef[0], full_coef[1] / tscale
            trend[np.ix_(idx, js)] = beta0[:, None] + beta1[:, None] * lever[None, :]
            cos0 = [i for i, (pw, sn, k) in enumerate(full) if pw == 0 and sn == 0 and k > 0]
            sin0 = [i for i, (pw, sn, k) in enumerate(full) if pw == 0 and sn == 1 and k > 0]
            cos1 = [i for i, (pw, sn, k) in enumerate(full) if pw == 1 and sn == 0 and k > 0]
            sin1 = [i for i, (pw, sn, k) in enumerate(full) if pw == 1 and sn == 1 and k > 0]
            c_val = (full_coef[cos0] - 1j * full_coef[sin0]).T  # (c, K)
            c_rate = (full_coef[cos1] - 1j * full_coef[sin1]).T / tscale
            env[np.ix_(idx, np.arange(n_k), js)] = c_val[:, :, None] + c_rate[:, :, None] * lever
            denv[np.ix_(idx, np.arange(n_k), js)] = np.broadcast_to(c_rate[:, :, None], (idx.size, n_k, js.size))
    return trend, env, denv


def _phase_correction(env: np.ndarray, denv: np.ndarray, channel_group: np.ndarray, n_groups: int) -> np.ndarray:
    """Common phase-rate error (G, J) in rad/frame from the envelopes' drift.

    δω = Σ k·Im(c̄_k ċ_k) / Σ k²|c_k|² over a group's channels and partials:
    the Fisher-weighted mean of θ̇_k / k.
    """
    n_k = env.shape[1]
    ks = np.arange(1, n_k + 1)[None, :, None]
    num = (ks * (env.conj() * denv).imag).sum(axis=1)
    den = (ks**2 * np.abs(env) ** 2).sum(axis=1)
    g_num = np.zeros((n_groups, env.shape[-1]))
    g_den = np.zeros((n_groups, env.shape[-1]))
    np.add.at(g_num, channel_group, num)
    np.add.at(g_den, channel_group, den)
    floor = 1e-6 * g_den.max(axis=-1, keepdims=True) + 1e-300
    return g_num / np.maximum(g_den, floor)


# --------------------------------------------------------------------------
# the decomposition
# --------------------------------------------------------------------------
def decompose_harmonics(
    data_or_motion: object,
    *,
    fps: float | None = None,
    method: str = "stft",
    n_partials: int = 6,
    fundamental_hz: float | None = None,
    channels: Sequence[str | int] | None = None,
    groups: object = None,
    unwrap: bool = True,
    refine: bool = True,
) -> HarmonicDecomposition:
    """Decompose motion paths into partials, trend and texture (eq. (2)).

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)]
    fps : frames per second (required for an array; checked against a motion)
    method : ``"stft"`` (windowed Fourier ridges) or ``"gabor"`` (Morlet
        wavelet ridges) — the picture the fundamental ridge is read from
    n_partials : K ≥ 1, partials per channel (those above 0.9·Nyquist stay 0)
    fundamental_hz : a starting f0 in Hz (0.3–10 typical); else estimated
    channels : names or indices to decompose (default: all)
    groups : None or ``"all"`` — one fundamental phase Φ(t) shared by all
        the channels (the motion's cycle, as the paper's cycle detection and
        the LCT use it; partial k is then the k-th harmonic of the gait for
        every channel); ``"each"`` — every channel has its own fundamental; a
        mapping name → channels, or a list of channel lists — each group
        shares its own Φ(t) (ungrouped channels stand alone) and the phase
        relations between the named groups are reported
    unwrap : make rotation channels (names ending in "rotation") continuous
        first; the decomposition, and its synthesis, are of the unwrapped data
    refine : fold the envelopes' common phase drift back into Φ (two rounds);
        False keeps the raw ridge

    Returns
    -------
    HarmonicDecomposition (arrays (C, K, N) and (C, N); see its docstring)
    """
    data, fps, names = _read_input(data_or_motion, fps)
    if method not in _METHODS:
        raise ParameterError(f"method must be one of {_METHODS}, got {method!r}", parameter="method")
    if isinstance(n_partials, bool) or not isinstance(n_partials, (int, np.integer)) or not 1 <= n_partials <= 64:
        raise ParameterError(f"n_partials must be an int in 1..64, got {n_partials!r}", parameter="n_partials")
    n_partials = int(n_partials)
    n = data.shape[1]
    if n < 16:
        raise ParameterError(f"need at least 16 frames to decompose, got {n}", parameter="data")
    if fundamental_hz is not None:
        try:
            f_given = float(fundamental_hz)
        except (TypeError, ValueError):
            raise ParameterError(
                f"fundamental_hz must be a number, got {fundamental_hz!r}", parameter="fundamental_hz"
            ) from None
        if not math.isfinite(f_given) or not (0 < f_given < 0.5 * fps):
            raise ParameterError(
                f"fundamental_hz must be in (0, {0.5 * fps:g}) Hz, got {fundamental_hz!r}",
                parameter="fundamental_hz",
            )
        if fps / f_given > n:
            raise ParameterError(
                f"fundamental_hz={f_given:g} gives a period longer than the clip ({n} frames)",
                parameter="fundamental_hz",
            )
    selected = list(range(data.shape[0])) if channels is None else [_channel_index(c, names) for c in channels]
    if not selected:
        raise ParameterError("channels selects nothing", parameter="channels")
    if len(set(selected)) != len(selected):
        raise ParameterError(f"channels lists a channel twice: {channels!r}", parameter="channels")
    group_list = _resolve_groups(groups, selected, names)

    x = data[selected]
    if unwrap:
        x = _unwrap_rotations(x, [names[i] for i in selected])
    n_ch = x.shape[0]
    n_groups = len(group_list)
    channel_group = np.zeros(n_ch, dtype=np.int64)
    for g, (_, idx) in enumerate(group_list):
        channel_group[idx] = g

    # 1-2: coarse period and fundamental ridge per group.
    periods = np.zeros(n_groups)
    f0 = np.zeros((n_groups, n))
    source = "given" if fundamental_hz is not None else "local"
    sources = set()
    pcs: list[np.ndarray] = []  # each group's (≤ 3) principal components
    pc_group: list[int] = []
    for g, (_, idx) in enumerate(group_list):
        block = x[idx]
        if fundamental_hz is not None:
            p = fps / float(fundamental_hz)
        else:
            p = _cycles_period_frames(block, fps)
            if p is None:
                p = _local_period_frames(block, fps)
                sources.add("local")
            else:
                sources.add("cycles")
        # Motion lives between 0.3 and 10 Hz; a detector's answer outside
        # (a near-static group's jitter) is brought back into that band.
        p = float(np.clip(p, max(4.0, fps / _F0_MAX_HZ), max(4.0, min(float(n), fps / _F0_MIN_HZ))))
        periods[g] = p
        y = _analysis_signals(block)
        pcs.append(y)
        pc_group.extend([g] * y.shape[0])
        if not np.any(y) or _window_sigma_frames(p, n) < 0.5 * p:
            # Nothing oscillates, or the clip is under three cycles: a window
            # short enough to fit cannot tell f0 from the trend, and the
            # whole-clip autocorrelation is the better estimate (f0 constant;
            # the refinement below may still bend it).
            f0[g] = fps / p
        else:
            f0[g] = _fundamental_track(y, fps, p, method)
    if fundamental_hz is None:
        source = "cycles" if sources == {"cycles"} else "local" if sources == {"local"} else "cycles+local"

    # 3: local least squares on a grid of 1/8 cycle, with phase refinement.
    phase = 2 * math.pi * _cumtrapz(f0) / fps  # (G, N), Φ(0) = 0
    half_g = np.maximum(1, np.round((periods - 1) / 2)).astype(np.int64)
    # One grid for all groups, fine enough for the shortest period, except
    # a period under half the median (a near-flat channel's jitter, in the
    # one-fundamental-per-channel mode), which would put every group on a
    # grid several times finer than it needs (the fit's cost is linear in it).
    hop = max(1, int(round(max(float(periods.min()), 0.5 * float(np.median(periods))) / 8)))
    n_grid = int(math.ceil((n - 1) / hop)) + 1
    grid = np.arange(n_grid) * hop  # the last grid frame is ≥ n − 1
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, n_partials + 1)[None, :, None]
    tscale = float(np.mean(periods))
    rounds = 2 if refine else 1
    # The refinement rounds fit the groups' principal components only (they
    # carry each group's oscillation, and there are at most three per group);
    # the last round fits every channel.
    pc_rows = np.concatenate(pcs, axis=0)
    pc_of = np.asarray(pc_group, dtype=np.int64)
    for r in range(rounds):
        f0_grid = _extend(f0, grid)
        valid = (ks * f0_grid[:, None, :] < _NYQUIST_GUARD * 0.5 * fps).astype(np.float64)  # (G, K, J)
        if r < rounds - 1:
            _, env_p, denv_p = _local_fit(pc_rows, phase, pc_of, half_g, valid, hop, n_grid, tscale)
            correction = _phase_correction(env_p, denv_p, pc_of, n_groups)
        else:
            trend_g, env_g, denv_g = _local_fit(x, phase, channel_group, half_g, valid, hop, n_grid, tscale)
            break
        domega = _interp_frames(grid, correction, frames)
        # Where a group barely oscillates its envelopes' drift is noise: keep
        # each correction small and f0 inside the ridge's search band, so the
        # refinement can sharpen the ridge but never leave it.
        f_c = (fps / periods)[:, None]
        step = np.clip(domega * fps / (2 * math.pi), -0.1 * f_c, 0.1 * f_c)
        f0 = np.clip(f0 + step, _BAND_LO * f_c, _BAND_HI * f_c)
        phase = 2 * math.pi * _cumtrapz(f0) / fps

    trend = _interp_frames(grid, trend_g, frames)
    amp_g = np.abs(env_g)
    theta_g = np.unwrap(np.angle(env_g), axis=-1)
    valid_frames = ks * f0[:, None, :] < _NYQUIST_GUARD * 0.5 * fps  # (G, K, N)
    amplitudes = np.empty((n_ch, n_partials, n))
    phases = np.empty((n_ch, n_partials, n))
    partial_sum = np.empty((n_ch, n))
    # Channels in chunks: the (C, K, N) arrays are the largest here, and
    # building each chunk's amplitudes, phases and partial sum while it is in
    # cache is most of the speed on a busy machine.
    chunk = max(1, int(4e5 // (n_partials * n)))
    for c0 in range(0, n_ch, chunk):
        rows = slice(c0, min(n_ch, c0 + chunk))
        if n_grid >= 4:
            amp = CubicSpline(grid, amp_g[rows], axis=-1)(frames)
            theta = CubicSpline(grid, theta_g[rows], axis=-1)(frames)
        else:
            amp = _interp_frames(grid, amp_g[rows], frames)
            theta = _interp_frames(grid, theta_g[rows], frames)
        np.maximum(amp, 0.0, out=amp)
        amp *= valid_frames[0] if n_groups == 1 else valid_frames[channel_group[rows]]
        # φ_k = k·Φ + θ_k, built in place in the θ array
        theta += ks * (phase[None, 0] if n_groups == 1 else phase[channel_group[rows]])[:, None, :]
        amplitudes[rows] = amp
        phases[rows] = theta
        partial_sum[rows] = _partial_sum(amp, theta)
    env = env_g  # grid envelopes, for the summaries below

    residual = x - trend - partial_sum
    detr = x - trend
    den = np.einsum("cn,cn->c", detr, detr)
    num = np.einsum("cn,cn->c", residual, residual)
    tiny = 1e-20 * np.maximum(np.einsum("cn,cn->c", x, x), 1e-300)
    explained = np.where(den > tiny, 1.0 - num / np.where(den > tiny, den, 1.0), 1.0)

    offsets = np.angle((env * np.abs(env)).sum(axis=-1))
    on_grid = np.minimum(grid, n - 1)
    relations = _phase_relations(group_list, groups, env, phase[:, on_grid], f0[:, on_grid], x, channel_group)

    for arr in (amplitudes, phases, trend, residual, explained, f0, phase, offsets, channel_group, grid, theta_g, amp_g):
        arr.setflags(write=False)
    return HarmonicDecomposition(
        amplitudes=amplitudes,
        _grid=grid,
        _theta_grid=theta_g,
        _amp_grid=amp_g,
        _span_frames=np.stack(_fit_span(half_g, hop, n, n_grid), axis=-1) * hop,
        phases=phases,
        trend=trend,
        residual=residual,
        explained_variance=explained,
        fundamental_hz=f0,
        fundamental_phase=phase,
        phase_offsets=offsets,
        channel_group=channel_group,
        groups=tuple((name, tuple(idx)) for name, idx in group_list),
        phase_relations=relations,
        channels=tuple(names[i] for i in selected),
        source_channels=tuple(selected),
        fps=fps,
        method=method,
        period_source=source,
    )


def _interp_frames(grid: np.ndarray, values: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Cubic interpolation along the last axis from the grid to every frame."""
    if grid.size < 4:
        flat = values.reshape(-1, grid.size)
        out = np.stack([np.interp(frames, grid, row) for row in flat])
        return out.reshape(values.shape[:-1] + (frames.size,))
    return CubicSpline(grid, values, axis=-1)(frames)


def _extend(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """values (..., N) at integer frames ``at``, held constant past the end."""
    return values[..., np.minimum(at, values.shape[-1] - 1)]


def _cumtrapz(y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[..., 1:] = np.cumsum(0.5 * (y[..., 1:] + y[..., :-1]), axis=-1)
    return out


def _phase_relations(
    group_list: list[tuple[str, list[int]]],
    groups: object,
    env: np.ndarray,
    phase: np.ndarray,
    f0: np.ndarray,
    x: np.ndarray,
    channel_group: np.ndarray,
) -> tuple[PhaseRelation, ...]:
    # Only the groups the caller named: singletons of the default mode would
    # give a quadratic number of pairs nobody asked for.
    if groups is None or isinstance(groups, str):
        return ()
    named = len(groups) if not isinstance(groups, str) else 0  # type: ignore[arg-type]
    if named < 2:
        return ()
    scale = x.std(axis=-1)
    scale = np.where(scale > 1e-12, scale, 1.0)
    psi = []
    weight = []
    for g in range(named):
        idx = group_list[g][1]
        phasor = (env[idx, 0, :] / scale[idx, None]).sum(axis=0)
        psi.append(phase[g] + np.angle(phasor))
        weight.append(np.abs(phasor))
    out = []
    for a in range(named):
        for b in range(a + 1, named):
            ratio = float(np.median(f0[b] / f0[a]))
            mult = max(1, int(round(ratio)))
            w = np.minimum(weight[a], weight[b])
            if not np.any(w > 0):
                w = np.ones_like(w)
            z = np.sum(w * np.exp(1j * (psi[b] - mult * psi[a]))) / np.sum(w)
            lag = float(np.angle(z) / (2 * math.pi))
            if lag <= -0.5:
                lag += 1.0
            coh = float(np.abs(z))
            out.append(
                PhaseRelation(
                    reference=group_list[a][0],
                    other=group_list[b][0],
                    lag_cycles=lag,
                    coherence=coh,
                    frequency_ratio=ratio,
                    multiple=mult,
                    strength="strong" if coh >= 0.8 else "weak",
                )
            )
    return tuple(out)


# --------------------------------------------------------------------------
# harmonic retiming, eq. (3)
# --------------------------------------------------------------------------
def retime_harmonic(
    data: object,
    *,
    fps: float,
    n_frames_out: int,
    period_frames: float | None = None,
    loop: bool = False,
    carry_drift: bool = True,
) -> np.ndarray:
    """Change the duration of motion paths by eq. (3).

    g(t) = Σ_k a_k(αt) cos(φ_k(αt)/α), α = n_frames / n_frames_out: every
    partial keeps its amplitude envelope (stretched to the new duration) and
    its instantaneous frequency (output frame j advances the phase at φ' of
    input frame u = α·j). All channels share one fundamental phase (group
    "all") so their phase coupling is kept.

    How eq. (3) is applied (each choice measured by ``bench/retime_quality.py``;
    the reasons in the comments below):

    - The phase. φ_k = k·Φ_eff + θ̃_k: Φ_eff is the group's fundamental phase,
      Φ plus the common drift of the envelopes' phases (the Fisher-weighted
      mean of θ_k'/k over channels and partials). Only Φ_eff is integrated at
      the input's instantaneous frequency (ψ(j) = Σ Φ_eff'(α·j)); the relative
      phases θ̃_k (the waveform's shape, the coupling between channels) are
      stretched with the amplitudes. Dividing them by α too, as eq. (3) does
      literally, or keeping each partial's own mean drift rate, makes the
      harmonics slide against each other and the waveform leave the input's
      range.
    - The envelopes. Within a period of either end the decomposition's
      envelopes are one-sided extrapolations; here they are held at the edge
      of the well-centred span, and the texture is the residual against that
      same model (``x − trend − partials``), so that wherever the output shows
      an input frame in phase with it, model + texture give back that frame.
    - The texture keeps its own frequencies: output frame j plays the residual
      at the two input frames s, one cycle apart, around u = α·j whose phase
      is the output's (Φ_eff(s) ≡ ψ(j)), mixed linearly by how far u lies
      between them (see :func:`_texture_by_cycles`): cycles of texture are
      repeated or skipped like the LCT's blocks, at their own speed. The
      linear mix also makes the trend and envelope change between the two
      frames cancel to first order, so the output stays in the input's range.
    - The ends. Where one of the two frames would fall outside the clip (the
      first and last quarter cycle of input phase), the output is the mix of
      the input's own frames at those s (the same weights), faded in over a
      quarter cycle: the first output frame is the first input frame exactly,
      and no extrapolated envelope is played.
    - The trend is stretched over the new duration (it stays in the range the
      input covered), except a steady drift that dominates its channel (the
      trend within 10 % of a straight line, drifting more than twice the
      oscillation's range: travelling, turning), which continues at the
      input's velocity, so a walker keeps walking at the same speed.
    - The period: the caller's ``period_frames`` is checked against twice its
      value (a detector that returns a step of a run, not its stride: the
      clip then correlates negatively at one period and strongly at two), and
      the stride is used when it is clearly the better period.

    Loop mode (:func:`_retime_loop`): the same model; the fundamental
    advances a whole number of cycles over the output, amplitudes and
    relative phases are brought back to their start over the last two
    cycles, the trend's drift is dropped (the rest stretched and closed), and
    the texture is resynthesised from the residual's spectrum at the same Hz
    with random phases shared by all channels (circular; fixed seed); the
    frame after the last equals the first.

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)] (or a Motion)
    fps : frames per second
    n_frames_out : output length in frames (≥ 2)
    period_frames : the fundamental period in frames, when known
    loop : make a seamless loop
    carry_drift : continue a steady drift at the input's velocity (raw root
        positions and yaw); False for signals without drift by construction
        (:mod:`motioncore.pose_signals`: the root's rates, the tilt), whose slow
        trend is then stretched like any other (a lean that eases off over the
        clip must not be carried on past its range)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames_out)]
    """
    fps = _check_fps(fps)
    if isinstance(n_frames_out, bool) or not isinstance(n_frames_out, (int, np.integer)) or n_frames_out < 2:
        raise ParameterError(f"n_frames_out must be an int ≥ 2, got {n_frames_out!r}", parameter="n_frames_out")
    n_out = int(n_frames_out)
    x, fps, names = _read_input(data, fps)
    n = x.shape[1]
    fundamental = None
    if period_frames is not None:
        try:
            p = float(period_frames)
        except (TypeError, ValueError):
            raise ParameterError(f"period_frames must be a number, got {period_frames!r}", parameter="period_frames") from None
        if not math.isfinite(p) or not 2 < p <= n:
            raise ParameterError(
                f"period_frames must be in (2, {n}] frames, got {period_frames!r}", parameter="period_frames"
            )
        fundamental = fps / _stride_or_step(x, p)
    # Rotations are retimed as given: a retime must return the caller's
    # channels, and unwrapping would shift them by multiples of 360°.
    d = decompose_harmonics(x, fps=fps, groups="all", fundamental_hz=fundamental, unwrap=False)
    if loop:
        return _retime_loop(d, x, fps, n_out, carry_drift=carry_drift)
    return _retime_open(d, x, fps, n_out, carry_drift=carry_drift)


def _lag_correlation(x: np.ndarray, lag: int) -> float:
    """Mean over the rows of x (R, N) of the correlation of x(t) with x(t + lag)."""
    a, b = x[:, :-lag], x[:, lag:]
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    den = np.sqrt(np.einsum("rn,rn->r", a, a) * np.einsum("rn,rn->r", b, b))
    ok = den > 0
    return float(np.mean(np.einsum("rn,rn->r", a, b)[ok] / den[ok])) if ok.any() else 0.0


def _stride_or_step(x: np.ndarray, period_frames: float) -> float:
    """``period_frames`` or twice it, whichever the clip repeats at (frames).

    A cycle detector may return a step of a run for its stride (the two steps
    look alike); with that f0 the harmonic model cannot hold what differs
    between left and right steps, which then goes to the texture and is
    shuffled cycle by cycle. The windows (six periods, half overlapping) test
    the correlation at one and two periods; two wins only when the clip
    repeats clearly better (by 0.25) at two than at one, and either well at
    two (> 0.5) or not at all at one (< 0: anticorrelated, no period).
    Conservative: on the corpus it changes the two xia runs (−0.4 and −0.2
    at one period, +0.5 and +0.7 at two) and no walk (CMU 0.70 / 0.57).
    """
    n = x.shape[1]
    p = float(period_frames)
    if 2 * p > 0.8 * n:
        return p
    rows = np.ptp(x, axis=-1) > 1e-9
    if not rows.any():
        return p
    xs = x[rows]
    win = int(min(n, 6 * p))
    lag1, lag2 = int(round(p)), int(round(2 * p))
    c1 = c2 = 0.0
    count = 0
    # at most 8 windows, evenly spread: enough for a verdict on a long clip
    starts = np.unique(np.linspace(0, n - win, min(8, max(1, (n - win) // max(1, win // 2) + 1))).astype(int))
    for s in starts:
        seg = xs[:, s : s + win]
        if seg.shape[1] < lag2 + 8:
            continue
        c1 += _lag_correlation(seg, lag1)
        c2 += _lag_correlation(seg, lag2)
        count += 1
    if count == 0:
        return p
    c1, c2 = c1 / count, c2 / count
    return 2 * p if (c2 > c1 + 0.25 and (c2 > 0.5 or c1 < 0.0)) else p


def _held_model(d: HarmonicDecomposition, x: np.ndarray, fps: float):
    """The model eq. (3) retimes, from a decomposition of x (C, N).

    Returns (omega, phi_eff, envelopes, residual): omega (N,) the effective
    fundamental's rate in rad/frame, Φ_eff' = Φ' + the envelopes' common
    phase drift; phi_eff (N,) its phase, Φ_eff(0) = 0; envelopes(pos) →
    (a_k, θ̃_k), each (C, K, len(pos)), the amplitudes and the phases relative
    to k·Φ_eff at fractional frames pos, held at the edge of the well-centred
    span outside it (the one-sided end fits are extrapolations); and the
    residual (C, N) against exactly that model, x − trend − Σ a_k cos(kΦ_eff + θ̃_k).
    """
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    grid = d._grid.astype(np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    amp_g, theta_g = d._amp_grid, d._theta_grid
    cubic = grid.size >= 4
    theta_spline = CubicSpline(grid, theta_g, axis=-1) if cubic else None
    amp_spline = CubicSpline(grid, amp_g, axis=-1) if cubic else None
    span_lo, span_hi = (float(v) for v in d._span_frames[0])
    span_hi = min(span_hi, n - 1.0)
    if span_hi < span_lo:
        span_lo = span_hi = 0.5 * (span_lo + span_hi)

    # The common phase drift (rad/frame) of the envelopes, each channel
    # weighted by its own harmonic energy (positions in cm and angles in
    # degrees count alike): δω = Σ k·a_k²·θ_k' / Σ k²·a_k².
    dtheta = theta_spline(grid, 1) if cubic else np.gradient(theta_g, grid, axis=-1)
    weight = amp_g**2
    norm = weight.sum(axis=1).mean(axis=-1)
    weight = weight / np.where(norm > 0, norm, 1.0)[:, None, None]
    drift_rate = (weight * ks * dtheta).sum(axis=(0, 1)) / np.maximum((weight * ks**2).sum(axis=(0, 1)), 1e-300)
    held = np.clip(frames, span_lo, span_hi)
    omega = 2 * math.pi * d.fundamental_hz[0] / fps + np.interp(held, grid, drift_rate)  # rad/frame
    phi_eff = _cumtrapz(omega[None, :])[0]  # Φ_eff(0) = 0
    phi_minus_eff = d.fundamental_phase[0] - phi_eff

    def envelopes(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # a_k and θ̃_k = θ_k + k·(Φ − Φ_eff) at frames pos, held outside the span
        p = np.clip(pos, span_lo, span_hi)
        if cubic:
            amp, theta = amp_spline(p), theta_spline(p)
        else:
            amp, theta = _interp_frames(grid, amp_g, p), _interp_frames(grid, theta_g, p)
        np.maximum(amp, 0.0, out=amp)
        amp *= ks * np.interp(p, frames, d.fundamental_hz[0])[None, None, :] < _NYQUIST_GUARD * 0.5 * fps
        theta += ks * np.interp(p, frames, phi_minus_eff)[None, None, :]
        return amp, theta

    amp_in, rel_in = envelopes(frames)
    rel_in += ks * phi_eff[None, None, :]
    residual = x - d.trend - _partial_sum(amp_in, rel_in)
    return omega, phi_eff, envelopes, residual


def _output_clock(omega: np.ndarray, n_out: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3)'s clock for ``n_out`` output frames of an input whose fundamental
    is ``omega`` [shape=(N,)] (rad per frame).

    Returns the output frames ``j``, the input instant ``u = j·α`` each plays
    (``α = N / n_out``), the fundamental there, and the output phase ``ψ``:
    that frequency integrated per *output* frame (trapezoids, ``ψ(0) = 0``),
    so the cycles keep the input's length in frames.
    """
    n = omega.size
    j = np.arange(n_out, dtype=np.float64)
    u = j * (n / n_out)
    om_u = np.interp(u, np.arange(n, dtype=np.float64), omega)
    psi = np.zeros(n_out)
    psi[1:] = np.cumsum(0.5 * (om_u[1:] + om_u[:-1]))
    return j, u, om_u, psi


def _retime_open(d: HarmonicDecomposition, x: np.ndarray, fps: float, n_out: int, *,
                 carry_drift: bool = True) -> np.ndarray:
    """Eq. (3), not looped: see :func:`retime_harmonic`. x (C, N) → (C, n_out)."""
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    omega, phi_eff, envelopes, residual = _held_model(d, x, fps)
    j, u, om_u, psi = _output_clock(omega, n_out)
    amp_u, rel_u = envelopes(u)
    rel_u += ks * psi[None, None, :]
    out = _partial_sum(amp_u, rel_u)

    trend = d.trend
    velocity = _steady_velocity(d, x) if carry_drift else np.zeros(x.shape[0])
    trend_out = _at_frames(trend, u) + velocity[:, None] * (j - u)[None, :]
    period = float(2 * math.pi / np.median(omega))
    texture, own, own_weight, own_at = _texture_by_cycles(residual, x, phi_eff, psi, u, period)
    out += trend_out
    out += texture
    # The ends: the input's own frames, carried along a steady drift from
    # where they were (frame own_at) to where they are shown (frame j).
    own += velocity[:, None] * (j - own_at)[None, :]
    out += own_weight[None, :] * (own - out)
    return out


def _steady_velocity(d: HarmonicDecomposition, x: np.ndarray) -> np.ndarray:
    """(C,) units/frame of a steady drift that dominates its channel, else 0
    (x (C, N): the decomposed data).

    Steady: the trend within 10 % (of its variance) of a straight line, and
    drifting more than twice the oscillation's range (travel, a turn); a joint
    angle's slow posture change is bounded and must not be carried on.
    """
    trend = d.trend
    n = trend.shape[1]
    grid = np.arange(n, dtype=np.float64)
    if n <= 2:
        return np.zeros(trend.shape[0])
    slope, icpt = np.polyfit(grid, trend.T, 1)
    line = icpt[:, None] + slope[:, None] * grid[None, :]
    var_t = trend.var(axis=-1)
    steady = (1.0 - (trend - line).var(axis=-1) / np.where(var_t > 0, var_t, 1.0) >= 0.9) & (var_t > 0)
    # the partials' sum is x − trend − residual by the residual's definition
    swing = np.ptp(x - trend - d.residual, axis=-1)
    steady &= np.abs(slope) * (n - 1) > 2.0 * swing
    return np.where(steady, (trend[:, -1] - trend[:, 0]) / max(n - 1, 1), 0.0)


def _at_frames(arr: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """arr (C, N) linearly interpolated at fractional frames pos (clipped to the clip)."""
    n = arr.shape[-1]
    inside = np.clip(pos, 0, n - 1)
    i0 = np.minimum(np.floor(inside).astype(np.int64), n - 2)
    fr = inside - i0
    return arr[:, i0] * (1 - fr) + arr[:, i0 + 1] * fr


def _texture_by_cycles(
    residual: np.ndarray, x: np.ndarray, phase: np.ndarray, psi: np.ndarray, u: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Texture (C, n_out) from the residual by whole cycles; the input's own
    frames (C, n_out) at the same instants; where to use those instead
    (n_out,), 0..1; and the weighted input frame they come from (n_out,).

    Output frame j (output phase ψ(j), input instant u(j)) reads the input at
    the frames s_m whose phase matches, Φ(s_m) = ψ(j) − 2πm (one per cycle
    offset m, a "track"): the two around u, s_a ≥ u ≥ s_b one cycle apart,
    weighted linearly by where u lies between them (1 − g and g). Within a
    cycle a track plays at the input's own speed (the texture keeps its
    frequencies, no slow wobble); a retime by α moves from track to track,
    repeating or skipping cycles, as the LCT repeats or drops blocks; and
    because (1 − g)·s_a + g·s_b ≈ u, the trend and envelopes at u equal the
    mix of those at s_a and s_b to first order, so model + texture stays in
    the input's range. Near the clip's ends one of the two frames may not
    exist (before frame 0 or after the last): its weight goes to the other
    one, and there the output is to be the input's own frames (the first
    result is then no longer centred on u). Both the weights and that switch
    are smoothed over a quarter cycle of output (each track's weight on its
    own, after shrinking each track's valid stretch by the smoothing's
    reach, so no weight leaks onto a missing frame): no step anywhere. At
    j = 0 the only frame is s = 0: the first pose. A linear mix of two frames
    that do not correlate loses up to 1/√2 of the texture's std mid-way; a
    power-preserving mix would restore it but also lift what the cycles share
    past the input's range. Measured on bench/retime_quality.py's clips (std
    ratio median, overshoot p90): linear 0.959, 0.005; a gain by the cycles'
    correlation 0.964, 0.019; a raised-cosine switch 0.960, 0.008; a switch
    over 0.3 of the way 0.970, 0.035.
    """
    n = residual.shape[-1]
    n_out = u.size
    frames = np.arange(n, dtype=np.float64)
    two_pi = 2 * math.pi
    lag = (psi - np.interp(u, frames, phase)) / two_pi  # output ahead of the input, in cycles
    m_ahead = np.floor(lag)
    g = lag - m_ahead
    m_lo, m_hi = int(m_ahead.min()), int(m_ahead.max()) + 1
    tracks = np.arange(m_lo, m_hi + 1)
    n_tr = tracks.size
    # natural weights, track by track
    weight = np.zeros((n_tr, n_out))
    cols = np.arange(n_out)
    ia = (m_ahead - m_lo).astype(np.int64)
    weight[ia, cols] = 1.0 - g
    weight[ia + 1, cols] += g
    natural = weight.copy()
    target = psi[None, :] - two_pi * tracks[:, None].astype(np.float64)
    valid = (target >= phase[0]) & (target <= phase[-1])
    # the smoothing's reach, in output frames: a quarter cycle in all
    step = float(np.median(np.diff(psi))) if n_out > 1 else two_pi / max(period, 1.0)
    half = max(1, int(round(0.125 * two_pi / max(step, 1e-12))))
    if half * 2 + 1 > n_out:
        half = max(0, (n_out - 1) // 2)
    if half > 0:
        # a track counts as valid at j only if it is valid over [j − half, j + half]
        bad = (~valid).astype(np.float64)
        padded = np.pad(bad, ((0, 0), (half, half)), mode="edge")
        c = np.concatenate([np.zeros((n_tr, 1)), np.cumsum(padded, axis=1)], axis=1)
        valid = (c[:, 2 * half + 1 :] - c[:, : n_out]) < 0.5
    # a missing frame's weight goes to its partner (or, if both are missing,
    # to the nearest track that exists)
    lost_a = ~valid[ia, cols]
    lost_b = ~valid[ia + 1, cols]
    move = lost_a & ~lost_b
    weight[ia[move] + 1, cols[move]] += weight[ia[move], cols[move]]
    weight[ia[move], cols[move]] = 0.0
    move = lost_b & ~lost_a
    weight[ia[move], cols[move]] += weight[ia[move] + 1, cols[move]]
    weight[ia[move] + 1, cols[move]] = 0.0
    both = np.nonzero(lost_a & lost_b)[0]
    if both.size:
        weight[:, both] = 0.0
        anyv = valid[:, both]
        # nearest valid track to the pair, else the pair's ahead track
        dist = np.abs(np.arange(n_tr)[:, None] - ia[both][None, :]) + np.where(anyv, 0, 10 * n_tr)
        weight[np.argmin(dist, axis=0), both] = 1.0
    forced = np.abs(weight - natural).sum(axis=0) > 1e-12
    own_weight = forced.astype(np.float64)
    if half > 0:
        # Two running means, each of half-width min(half/2, j): the width
        # shrinks to 0 at frame 0, so frame 0 keeps its own weights (the
        # first pose, exactly) and nothing is read from before it.
        reach = np.minimum(max(1, half // 2), cols)
        for _ in range(2):
            weight = _running_mean(weight, reach)
            own_weight = _running_mean(own_weight[None, :], reach)[0]
        np.clip(own_weight, 0.0, 1.0, out=own_weight)
    texture = np.zeros((residual.shape[0], n_out))
    own = np.zeros_like(texture)
    own_at = np.zeros(n_out)
    for t in range(n_tr):
        on = np.nonzero(weight[t] > 1e-12)[0]
        if on.size == 0:
            continue
        s = np.interp(np.clip(target[t, on], phase[0], phase[-1]), phase, frames)
        w = weight[t, on]
        i0 = np.minimum(np.floor(s).astype(np.int64), n - 2)
        fr = s - i0
        texture[:, on] += w * (residual[:, i0] * (1 - fr) + residual[:, i0 + 1] * fr)
        own[:, on] += w * (x[:, i0] * (1 - fr) + x[:, i0 + 1] * fr)
        own_at[on] += w * s
    return texture, own, own_weight, own_at


def _running_mean(a: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Mean of a (R, N) over frames [j − reach_j, j + reach_j], clipped to the array."""
    n = a.shape[-1]
    c = np.concatenate([np.zeros(a.shape[:-1] + (1,)), np.cumsum(a, axis=-1)], axis=-1)
    j = np.arange(n)
    lo = np.maximum(j - reach, 0)
    hi = np.minimum(j + reach, n - 1)
    return (c[..., hi + 1] - c[..., lo]) / (hi - lo + 1)


def _retime_loop(d: HarmonicDecomposition, x: np.ndarray, fps: float, n_out: int, *,
                 carry_drift: bool = True) -> np.ndarray:
    """Eq. (3) as a seamless loop (see :func:`retime_harmonic`). x (C, N) → (C, n_out).

    The same model as the open retime (:func:`_held_model`: the common
    phase drift integrated, relative phases and amplitudes stretched and held
    outside the well-centred span), with the output phase scaled by β so the
    frame after the last has a whole number of cycles, and the envelopes
    brought back over the last two cycles so that frame meets frame 0
    (relative phases by the shortest way round, so a drift of whole turns is
    not undone). Frame 0 is the model's frame 0 plus the residual's: the
    first pose.
    """
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    omega, phi_eff, envelopes, residual = _held_model(d, x, fps)
    j, u, om_u, psi = _output_clock(omega, n_out)
    advance = psi[-1] + om_u[-1]  # the phase of the frame after the last
    cycles = max(1, int(round(advance / (2 * math.pi))))
    psi *= 2 * math.pi * cycles / advance if advance > 0 else 1.0
    amp_u, rel_u = envelopes(u)
    amp_end, rel_end = envelopes(np.array([float(n)]))
    # Closed over the loop's last two cycles (a raised cosine), not ramped
    # across all of it: the held envelopes at the two ends differ by what
    # they change over a period, and a ramp over the whole loop would carry
    # half of that into every cycle (+17 % std on a ±20 % swell).
    width = min(float(n_out), 2 * 2 * math.pi / max(float(np.median(om_u)), 1e-12))
    ramp = (0.5 * (1 - np.cos(math.pi * np.clip((j - (n_out - width)) / width, 0.0, 1.0))))[None, None, :]
    amp_u += ramp * (amp_u[..., :1] - amp_end)
    np.maximum(amp_u, 0.0, out=amp_u)
    rel_u += ramp * np.angle(np.exp(1j * (rel_u[..., :1] - rel_end)))
    rel_u += ks * psi[None, None, :]
    out = _partial_sum(amp_u, rel_u)
    # The trend: its drift dropped (a loop comes back), the rest stretched
    # and closed.
    trend = d.trend
    velocity = _steady_velocity(d, x) if carry_drift else np.zeros(x.shape[0])
    deviation = trend - trend[:, :1] - velocity[:, None] * frames[None, :]
    out += trend[:, :1] + _at_frames(deviation, u) - (j / n_out)[None, :] * deviation[:, -1:]
    period = float(2 * math.pi / np.median(omega))
    # The texture's spectrum from the decomposition's residual: the held
    # model's residual also holds what the held envelopes miss near the
    # ends, at the partials' own frequencies, which resynthesised with random
    # phases all over the loop would change its amplitudes. Frame 0 is pinned
    # to the held model's residual, so frame 0 is the input's.
    out += _retime_texture(d.residual, n_out, fps, period, True, first=residual[:, :1])
    return out


def _retime_texture(
    residual: np.ndarray, n_out: int, fps: float, period: float, loop: bool, first: np.ndarray | None = None
) -> np.ndarray:
    """Texture (C, n_out) with the residual's (C, N) spectrum at the same Hz;
    frame 0 (and, in a loop, the frame after the last) pinned to ``first``
    (C, 1), by default the residual's frame 0."""
    n_ch, n = residual.shape
    # A Tukey taper keeps the clip's edge errors from leaking across the spectrum.
    taper = sp_signal.windows.tukey(n, alpha=min(1.0, 2 * period / n))
    gain = math.sqrt(n / np.sum(taper**2))
    spec = sp_fft.rfft(residual * taper * gain, axis=-1)  # bins at m·fps/n
    f_in = np.arange(spec.shape[-1]) * fps / n
    f_out = np.arange(n_out // 2 + 1) * fps / n_out
    mag = np.abs(spec)
    mag_out = np.stack([np.interp(f_out, f_in, row) for row in mag]) * math.sqrt(n_out / n)
    nearest = np.clip(np.round(f_out * n / fps).astype(np.int64), 0, spec.shape[-1] - 1)
    unit = spec[:, nearest] / np.where(mag[:, nearest] > 0, mag[:, nearest], 1.0)
    rng = np.random.default_rng(0)
    common = np.exp(2j * math.pi * rng.random(f_out.size))
    common[0] = 1.0
    if n_out % 2 == 0:
        common[-1] = 1.0
    out_spec = mag_out * unit * common[None, :]
    out_spec[:, 0] = 0.0  # the trend owns the mean
    tex = sp_fft.irfft(out_spec, n_out, axis=-1)
    # Pin frame 0 to the input's residual (and, in a loop, the frame after
    # the last) with a raised-cosine blend that has zero slope at the seam.
    width = max(2, int(round(period / 4)))
    j = np.arange(n_out)
    bump = np.where(j < width, 0.5 * (1 + np.cos(math.pi * j / width)), 0.0)
    if loop:
        back = n_out - j
        bump = bump + np.where(back < width, 0.5 * (1 + np.cos(math.pi * back / width)), 0.0)
    first = residual[:, :1] if first is None else first
    return tex + (first - tex[:, :1]) * bump[None, :]
