"""Cycle detection by windowed circular autocorrelation (paper §5.1.2, "The window computation").

The fundamental cycle of a motion path is the distance between consecutive
maxima of its autocorrelation (paper Fig. 7). As the paper asks, the signal's
borders are tapered by a window before correlating, so the centre of the clip
weighs more and the maxima at the multiples ``k·P`` of the period decrease:
the first one stands out.

The estimator, per channel:

1. rotation channels (``*rotation``, degrees) are unwrapped (no ±360° jumps,
   :func:`motioncore.rotations.unwrap_rotations`);
   every channel then has its least-squares line removed, so root translation
   (a walker moving forward) and a steady turn do not swamp the oscillation;
2. the detrended signal is multiplied by a Hann window and its autocorrelation
   ``r_xw`` is computed through the FFT, zero-padded to twice the length (the
   circular autocorrelation of the padded signal, so no wrap-around aliasing);
   normalised, ``a[k] = r_xw[k] / r_xw[0]`` is the *windowed autocorrelation*
   (``CycleAnalysis.autocorrelation``, Fig. 7 (b));
3. the window's own autocorrelation ``r_w`` is divided out,
   ``c[k] = a[k] / (r_w[k] / r_w[0])``: the taper biases the maxima of ``a``
   towards short lags (by about 2% of the period for a clip of 3 cycles);
   ``c`` is an unbiased correlation coefficient whose maxima sit on the period;
4. candidate periods are the maxima of ``c`` between ``min_period_frames`` and
   ``max_period_frames`` (default half the clip: two cycles are needed to see
   one) with a prominence of at least 0.1; the period is the highest maximum
   of the windowed ``a`` (the paper's choice: the taper makes the multiples
   decrease; heights interpolated between lags), moved down to the first
   sub-multiple ``P/k`` whose maximum correlates about as well in ``c`` (near
   lag 0 a smooth taper hardly decreases), then doubled while a maximum near
   twice the lag correlates clearly better (a strong half cycle is not the
   fundamental);
5. the chosen maximum is refined below one frame by parabolic interpolation,
   then with the maxima found near each multiple ``k·P`` up to three quarters
   of the clip: the period is the weighted least-squares slope of the maxima's
   lags against ``k`` (weights: the window's overlap at that lag);
6. the confidence is ``c`` at the period, clipped to [0, 1] (1 for a signal
   that repeats exactly, near 0 for one that does not repeat at all), reduced
   when the maximum is much broader than the one at lag 0 (a periodic
   signal's autocorrelation is periodic: ``c(P ± δ) = c(δ)``; a drifting
   signal's chance maxima are broad).
   ``is_cyclic`` is ``confidence ≥ CYCLIC_CONFIDENCE`` (0.5).

A group of channels (the whole skeleton ``"all"``, or a named joint group) gets
one common fundamental: the weighted mean of its channels' windowed
autocorrelations ``a`` (computed with one inverse FFT of the weighted power
spectra), then steps 3–6. A channel's weight is its standard deviation, capped
at the 75th percentile of its kind (rotations, positions, other) so one
channel with Euler flips cannot dominate, normalised within the kind and
multiplied by the kind's share of the channels (centimetres and degrees do not
compete), times the channel's *periodicity* (its best ``c`` past its first
negative value, on a coarse lag grid): channels that only drift (a root
heading turning through an Euler gimbal) or stand still weigh nothing. The legs
(anti-phase at half a stride) then outweigh the hips' vertical bob (in phase
at half a stride): the group's period is the gait cycle, the full stride.

A clip that is itself one cycle (the typical game asset: "run cycle, 0.8 s,
looping") holds one period, and the autocorrelation needs two to see one: at
most it finds the half cycle (the left step looks like the right one). Such a
clip's end meets its start, so each group's estimate is followed by a
*whole-clip seam test* (:class:`SeamCycle`), on the unwrapped channels (not
detrended: a one-cycle clip's least-squares line is not its drift), each
normalised by its RMS and weighted as above without the periodicity factor
(and without channels that hardly move):

- the convention: when the skeleton's step from the last frame to the first
  is below a fifth of its median step, the last frame repeats the first and the
  loop is ``P = n_frames − 1`` frames (``"first_equals_last"``); otherwise it
  is whichever of ``P = n_frames`` (``"wraps"``: the last frame is one step
  before the first) and ``n_frames − 1`` has its seam step most like the two
  steps beside it (a wrongly dropped frame leaves a double step, a wrongly
  kept duplicate a one-frame stop; ties go to ``n_frames``);
- the root's travel (the position channels of the first joint whose position
  moves) is removed per cycle, ``D·t/P``: ``D = x[n−1] − x[0]`` for
  ``P = n − 1``, and for ``P = n`` the ``D`` that puts the seam step where the
  steps beside it lead (:func:`loop_cycle`);
- ``step_ratio``: the seam step over the 90th percentile of the ordinary steps
  (score 1 up to 1, 0 from 2); ``velocity_ratio``: the velocity change across
  the seam over the 90th percentile of the ordinary ones (score 1 up to 2, 0
  from 4: game loops often carry a slight kink); ``activity``: the motion next
  to the seam over the clip's mean (a jump or a punch rests at both ends, so
  its end resembles its start but is still: score 0 below 0.2, 1 from 0.5);
  ``harmonic_fraction``: the share of the circular spectrum in the first
  ``min(6, max(2, P // 4))`` harmonics (a cycle is a few harmonics of its
  fundamental; noise, keyframe jumps or a whole dance routine that happens to
  loop are not: score 0 below 0.6, 1 from 0.85). The seam's confidence is the
  product of the four scores;
- the whole clip is the fundamental (``period_source="seam"``, period
  ``P``, the seam's confidence) only when that confidence is at least
  ``SEAM_CONFIDENCE`` (0.8), the clip does not repeat within itself (circular
  autocorrelation below 0.8 at ``P/2``, ``P/3``, ``P/4``), and the
  autocorrelation does not already see 2.5 cycles or more (a multi-cycle clip
  keeps its autocorrelation period, whatever its seam). So a confident
  autocorrelation maximum near ``P/2`` is reported as what it is, the half
  cycle of a one-cycle clip, only against strong seam evidence.

The seam test is skipped when an explicit ``max_period_frames`` is below
``n_frames − 1`` (the caller excluded a whole-clip cycle) and for clips under
8 frames. Per-channel estimates and the track come from the autocorrelation
alone.

The period track runs the group analysis on a sliding window (default 3.5
times the clip's period when it is cyclic, at least 3 s; hop a quarter
window), one :class:`TrackPoint` per window centre, for clips whose pace
changes.

Non-cyclic inputs (a jump, a punch, a constant, a single frame) get a low
confidence and ``is_cyclic`` False. When no maximum qualifies at all the period
is NaN (``None`` in :meth:`CycleAnalysis.to_dict`), never an invented value.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import scipy.fft
import scipy.signal

from ._checks import as_frames, check_finite_frames, positive_number
from .errors import MotionValidationError, ParameterError
from .rotations import is_rotation_channel, rotation_rows

__all__ = [
    "CYCLIC_CONFIDENCE",
    "ChannelCycle",
    "GroupCycle",
    "TrackPoint",
    "CycleAnalysis",
    "SeamCycle",
    "SEAM_CONFIDENCE",
    "loop_cycle",
    "detect_cycles",
    "default_joint_groups",
    "windowed_autocorrelation",
]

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
# The top quarter of a kind's channels (by standard deviation) weigh the same.
_WEIGHT_CAP_QUANTILE = 0.75
# Below this, a channel is treated as constant (relative to the largest channel of its kind).
_FLAT_RELATIVE = 1e-10
# A channel's lag-0 correlation (float32 spectra) below this is treated as silent.
_TINY_LAG0 = 1e3 * np.finfo(np.float32).tiny


def _json_float(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class ChannelCycle:
    """The fundamental of one channel: ``period_frames`` (sub-frame), seconds, confidence."""

    name: str
    period_frames: float
    period_s: float
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
        }


@dataclass(frozen=True)
class GroupCycle:
    """The common fundamental of a group of channels (``channels`` are channel names).

    ``period_source`` (added, default ``"autocorrelation"``): where the period
    came from, ``"autocorrelation"``, ``"seam"`` (the whole clip is one
    loopable cycle, :class:`SeamCycle`) or ``"none"`` (no candidate).
    """

    name: str
    channels: tuple[str, ...]
    period_frames: float
    period_s: float
    confidence: float
    period_source: str = "autocorrelation"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "channels": list(self.channels),
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
            "period_source": self.period_source,
        }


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


@dataclass(frozen=True)
class SeamCycle:
    """The whole-clip seam test: is the clip itself one loopable cycle?

    A game asset ("run cycle, looping") holds exactly one cycle, which the
    autocorrelation cannot see (it needs two). Such a clip's end meets its
    start: the step from its last frame to its first is an ordinary step, with
    an ordinary velocity change across it. See :func:`detect_cycles`.

    Attributes
    ----------
    period_frames : int, the loop's length: ``n_frames − 1`` when the last frame
        repeats the first (``convention="first_equals_last"``), else ``n_frames``
        (``"wraps"``: the last frame is one step before the first)
    convention : str
    step_ratio : float, the skeleton's (weighted, per-channel normalised) seam
        step over the 90th percentile of its ordinary steps (≤ 1 typical)
    velocity_ratio : float, the same for the velocity change across the seam
        (second differences; a kink makes it large)
    activity : float, the motion near the seam over the clip's mean motion
        (a rest-to-rest gesture, a jump or a punch, is still at its ends: ≈ 0)
    harmonic_fraction : float in [0, 1], the share of the circular spectrum in
        its first harmonics 1 … min(6, max(2, P // 4)) (a cycle is a few
        harmonics of its fundamental; noise, keyframe jumps or a whole dance
        routine are not)
    repeat_correlation : float, the largest circular autocorrelation at a lag
        ``P / k`` (k = 2, 3, 4): near 1 when the clip holds k repeats (then the
        fundamental is ``P / k``, not the whole clip)
    confidence : float in [0, 1], how well the seam matches (the product of
        the step, velocity, activity and harmonic scores)
    accepted : bool, the seam gave the reported fundamental
    reason : str, why (or why not)
    """

    period_frames: int
    convention: str
    step_ratio: float
    velocity_ratio: float
    activity: float
    harmonic_fraction: float
    repeat_correlation: float
    confidence: float
    accepted: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "period_frames": int(self.period_frames),
            "convention": self.convention,
            "step_ratio": _json_float(self.step_ratio),
            "velocity_ratio": _json_float(self.velocity_ratio),
            "activity": _json_float(self.activity),
            "harmonic_fraction": _json_float(self.harmonic_fraction),
            "repeat_correlation": _json_float(self.repeat_correlation),
            "confidence": float(self.confidence),
            "accepted": bool(self.accepted),
            "reason": self.reason,
        }



@dataclass(frozen=True, eq=False)
class CycleAnalysis:
    """What :func:`detect_cycles` found.

    Attributes
    ----------
    period_frames : float
        The whole-skeleton (group ``"all"``) fundamental, in frames, below one
        frame; NaN when no cycle candidate exists.
    period_s : float, the same in seconds
    confidence : float in [0, 1]
    is_cyclic : bool, ``confidence ≥ CYCLIC_CONFIDENCE``
    fps : float
    n_frames : int
    per_channel : tuple of ChannelCycle, one per channel, in channel order
    groups : dict name → GroupCycle; always holds ``"all"``
    track : tuple of TrackPoint (empty when not asked for or the clip is too short)
    lags_frames : np.ndarray [shape=(n_lags,)], lags 0, 1, … in frames
    autocorrelation : np.ndarray [shape=(n_lags,)]
        The group ``"all"`` windowed autocorrelation ``a`` (1 at lag 0), as the
        paper plots it in Fig. 7 (b).
    period_source : str (added)
        ``"autocorrelation"`` (the maxima of ``autocorrelation``), ``"seam"``
        (the clip is itself one loopable cycle: ``period_frames`` is the whole
        clip, ``n_frames − 1`` or ``n_frames``, and ``confidence`` is the
        seam's, see :class:`SeamCycle`), or ``"none"`` (no candidate: NaN).
    seam : SeamCycle or None (added)
        The whole-clip seam test of group ``"all"``; None when it was not
        applicable (fewer than 8 frames, a period range that excludes the whole
        clip, or an autocorrelation that already sees 2.5 cycles or more).
    """

    period_frames: float
    period_s: float
    confidence: float
    is_cyclic: bool
    fps: float
    n_frames: int
    per_channel: tuple[ChannelCycle, ...]
    groups: dict[str, GroupCycle]
    track: tuple[TrackPoint, ...]
    lags_frames: np.ndarray
    autocorrelation: np.ndarray
    period_source: str = "autocorrelation"
    seam: SeamCycle | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able python (floats, lists, dicts); NaN periods become None."""
        return {
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
            "is_cyclic": bool(self.is_cyclic),
            "fps": float(self.fps),
            "n_frames": int(self.n_frames),
            "per_channel": [c.to_dict() for c in self.per_channel],
            "groups": {name: g.to_dict() for name, g in self.groups.items()},
            "track": [p.to_dict() for p in self.track],
            "lags_frames": [float(v) for v in self.lags_frames],
            "autocorrelation": [float(v) for v in self.autocorrelation],
            "period_source": self.period_source,
            "seam": None if self.seam is None else self.seam.to_dict(),
        }


# -- the estimator -----------------------------------------------------------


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
    # The largest |step| (np.diff's subtractions, on the flattened rows: one
    # long subtraction instead of a loop over short rows; the differences
    # across the ends of rows are no steps and are set to 0). The data is
    # finite (checked by detect_cycles), so the maximum decides exactly as
    # "any step > 180".
    n = data.shape[1]
    flat = np.ascontiguousarray(sub).reshape(-1)
    steps = flat[1:] - flat[:-1]
    steps[n - 1 :: n] = 0.0
    if not np.maximum.reduce(np.abs(steps, out=steps)) > 180.0:
        return data
    out = np.array(data, dtype=np.float64, copy=True)
    out[rot] = np.unwrap(sub, period=360.0, axis=-1)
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
    mean = np.add.reduce(work, axis=1) / n  # work.mean(axis=1), without its wrapper
    # One fresh array for the result (each new large array costs page faults).
    if n > 1:
        t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
        slope = (work @ t) / float(t @ t)
        # slope[:, None] * t: einsum's outer product makes the same single
        # products, without the broadcast loop's per-row overhead.
        out = np.einsum("i,j->ij", slope, t)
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
    total = np.add.reduce(weights)  # weights.sum(), without its wrapper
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
    lag0, height0 = _parabolic(c, chosen)
    # Refine with the maxima near each multiple k·P: the slope of lag against k.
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
    # np.sum's arithmetic (add.reduce), without its wrapper.
    period = float(np.add.reduce(w_a * ks_a * lags_a) / np.add.reduce(w_a * ks_a**2))
    confidence = min(1.0, max(0.0, height0)) * min(1.0, _peak_shape(c, lag0) / _SHAPE_FULL)
    return _Estimate(period, float(confidence))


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
    drop = top - float(np.add.reduce(side) / side.size)  # np.mean's arithmetic, without its wrapper
    return float(min(1.0, max(0.0, drop / drop0)))


# -- inputs ------------------------------------------------------------------


def _coerce_input(
    data_or_motion: object, fps: float | None, channels: Sequence[str] | None
) -> tuple[np.ndarray, float, tuple[str, ...]]:
    from .motion import Motion

    if isinstance(data_or_motion, Motion):
        data = data_or_motion.data
        fps = data_or_motion.fps if fps is None else fps
        names = data_or_motion.channels if channels is None else tuple(channels)
    else:
        data = as_frames(data_or_motion)
        if fps is None:
            raise ParameterError("fps is required when data is an array", parameter="fps")
        names = tuple(str(i) for i in range(data.shape[0])) if channels is None else tuple(channels)
    if data.shape[0] == 0 or data.shape[1] == 0:
        raise MotionValidationError(f"data is empty: shape {data.shape}", field="data")
    check_finite_frames(data)
    names = tuple(map(str, names))
    if len(names) != data.shape[0]:
        raise ParameterError(
            f"{len(names)} channel names for {data.shape[0]} channels", parameter="channels"
        )
    return data, positive_number(fps, "fps"), names


def _resolve_group(name: str, members: Sequence[str], channels: tuple[str, ...]) -> list[int]:
    if isinstance(members, str):
        members = [members]
    index = {c: i for i, c in enumerate(channels)}
    out: list[int] = []
    for member in members:
        member = str(member)
        if member in index:
            hits = [index[member]]
        else:
            prefix = member + "."
            hits = [i for i, c in enumerate(channels) if c.startswith(prefix)]
        if not hits:
            raise ParameterError(
                f"group {name!r}: {member!r} is neither a channel nor a joint of this motion",
                parameter="groups",
            )
        out.extend(h for h in hits if h not in out)
    return out


def _partitioned(v: np.ndarray, kth: int | tuple[int, ...]) -> np.ndarray:
    """``np.partition(v, kth)`` of a 1-D array: a copy partitioned in place by
    the same introselect, without the wrapper (a few of these run per call)."""
    part = v.copy()
    part.partition(kth)
    return part


def _quantile_linear(v: np.ndarray, q: float) -> float:
    """``np.quantile(v, q)`` (method "linear") of a non-empty 1-D array: the same
    arithmetic (numpy's index, gamma and two-sided lerp) on a partition, without
    the generic machinery's overhead (this runs per group on every call)."""
    n = v.size
    pos = (n - 1) * q
    k = min(max(int(math.floor(pos)), 0), n - 1)
    k1 = min(k + 1, n - 1)
    part = _partitioned(v, (k, k1) if k1 != k else k)
    a, b = float(part[k]), float(part[k1])
    t = pos - k
    diff = b - a
    return b - diff * (1.0 - t) if t >= 0.5 else a + diff * t


def _weights(
    spread: np.ndarray, channels: tuple[str, ...], energy: np.ndarray,
    periodicity: np.ndarray | None, *, static: float = 0.0,
) -> np.ndarray:
    """Per-channel weights of the group mean (see the module docstring).

    ``periodicity``: None for none (the seam test's weights); ``static``: a
    channel whose spread is below this share of its kind's largest weighs
    nothing (:func:`_seam_weights`).
    """
    weights = np.zeros(len(channels))
    has_energy = energy > 0  # once, not per kind
    for _kind_name, rows in _channel_meta(channels).kind_rows:
        s = spread[rows]
        if static > 0:
            s = np.where(s >= static * np.maximum.reduce(s), s, 0.0)
        v = np.where(has_energy[rows], s, 0.0)
        top = np.maximum.reduce(v)
        if top <= 0:
            continue
        v = np.where(v > _FLAT_RELATIVE * top, v, 0.0)
        # Capped: one channel with Euler flips (a thumb swinging ±180°) must
        # not outweigh the legs.
        v = np.minimum(v, _quantile_linear(v[v > 0], _WEIGHT_CAP_QUANTILE))
        weights[rows] = v / np.add.reduce(v) * rows.size / len(channels)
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
    best = np.maximum.reduce(np.where(allowed, c, 0.0), axis=1, initial=0.0)
    return np.minimum(best, 1.0)  # best ≥ 0 (its initial): np.clip(best, 0, 1)


# -- the whole-clip seam (a clip that is itself one cycle) ---------------------

# The seam's confidence needed for the whole clip to be the fundamental.
SEAM_CONFIDENCE = 0.8
# A circular autocorrelation this high at P/k: the clip holds k repeats.
_SEAM_REPEAT = 0.8
# Seam not considered when the autocorrelation already sees this many cycles.
_SEAM_MAX_AC_CYCLES = 2.5
# Channels moving less than this share of their kind's largest do not count in the seam test.
_SEAM_STATIC = 0.02
# A cycle is a few harmonics of its fundamental: the share of the first ones.
_SEAM_HARMONICS = 6
# Repeats k looked for within the clip (lags P/2 … P/k).
_SEAM_MAX_REPEATS = 4
# A seam step within about 10% of the steps beside it (|log ratio|): no other
# convention is tried.
_SEAM_CONTINUOUS = 0.1
# Shortest clip given a seam test.
_SEAM_MIN_FRAMES = 8
# The last frame repeats the first when the skeleton's step from it to the
# first is below this share of its median ordinary step.
_SEAM_DUPLICATE = 0.2


def _root_position_rows(data: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Position rows of the first joint (channel order) whose positions move:
    the root's travel (read-only)."""
    for i, rows in _channel_meta(tuple(names)).position_joints:
        row = data[i]
        if np.maximum.reduce(row) > np.minimum.reduce(row):  # np.ptp(row) > 0 (finite data)
            return rows
    return np.zeros(0, dtype=np.intp)


def loop_cycle(
    data: object, period_frames: int, *, travel_rows: Sequence[int] | np.ndarray = (),
    close_seam: bool = False, return_drift: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """The one cycle of a clip that is itself one loop, as a periodic signal.

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)], continuous signals
        (rotations unwrapped)
    period_frames : int, ``n_frames − 1`` (the last frame repeats the first) or
        ``n_frames`` (the frame after the last is the first):
        :attr:`SeamCycle.period_frames`
    travel_rows : rows that advance by ``D`` per cycle (the root's travel, or
        what is left of it once a trend line is removed). ``D`` is
        ``x[n−1] − x[0]`` for ``period_frames = n − 1``; for ``n`` the frame
        after the last is not in the clip, and ``D`` puts the step across the
        seam where the steps beside it lead (the cubic through two steps on
        each side). ``D·t/P`` is removed from
        those rows; other rows keep their values (a loop returns to its start
        angle). (A least-squares line through one cycle is no substitute: the
        oscillation tilts it, by about ``6A/(πP)`` per frame for a sine of
        amplitude ``A``.)
    close_seam : bool, also make the step across the seam continuous: each
        row's excess seam step ``e`` (the step from the cycle's last frame to its
        first, minus the one the steps beside it lead to: a game loop's slight
        kink) beyond what that prediction misses at ordinary frames (so a loop
        as smooth at its seam as elsewhere is hardly touched) is spread evenly over
        the cycle, ``+ e·t/P``. Frame 0 is kept; every step changes by ``e/P``,
        the last frames by up to ``e`` (about one step). Without it, a kinked
        asset repeats its kink at every cycle.
    return_drift : bool, also return ``D``

    Returns
    -------
    cycle : np.ndarray [shape=(n_channels, period_frames)], float64, a new array:
        frames 0 … P−1 of the clip, so that ``cycle[:, t % P]`` (plus ``D·t/P`` on
        the travel rows) continues the clip seamlessly past its end
    drift : np.ndarray [shape=(n_channels,)], ``D`` per cycle (0 off the travel
        rows); only with ``return_drift=True``
    """
    x = np.asarray(data, dtype=np.float64)
    if x.ndim != 2:
        raise MotionValidationError(
            f"data must have shape (n_channels, n_frames), got {x.shape}", field="data")
    n = x.shape[1]
    if isinstance(period_frames, bool) or int(period_frames) != period_frames or \
            int(period_frames) not in (n - 1, n) or int(period_frames) < 2:
        raise ParameterError(
            f"period_frames must be n_frames − 1 or n_frames ({n - 1} or {n}), got {period_frames!r}",
            parameter="period_frames")
    rows = np.asarray(travel_rows, dtype=np.intp).reshape(-1)
    if rows.size and (rows.min() < -x.shape[0] or rows.max() >= x.shape[0]):
        raise ParameterError(f"travel_rows out of range for {x.shape[0]} channels: {rows}",
                             parameter="travel_rows")
    cycle, drift = _one_cycle(x, rows, int(period_frames))
    p = int(period_frames)
    if close_seam and p >= 3:
        excess = (cycle[:, 0] - cycle[:, p - 1]) - _step_across(cycle, p)
        if p >= 8:
            # Only what exceeds the predictor's miss at ordinary frames: a loop
            # already as smooth at its seam as elsewhere is left exactly as it is.
            steps = np.diff(cycle, axis=1, append=cycle[:, :1])  # circular; [-1] is the seam
            predicted = (4.0 * (np.roll(steps, 1, axis=1) + np.roll(steps, -1, axis=1))
                         - (np.roll(steps, 2, axis=1) + np.roll(steps, -2, axis=1))) / 6.0
            miss = np.abs(steps - predicted)[:, 2 : p - 3]  # stencils clear of the seam
            excess = np.sign(excess) * np.maximum(0.0, np.abs(excess) - miss.max(axis=1))
        cycle += excess[:, None] * (np.arange(p) / p)[None, :]
    return (cycle, drift) if return_drift else cycle


def _step_across(c: np.ndarray, p: int) -> np.ndarray:
    """The step expected from frame p−1 of ``c`` to frame p (the loop's frame 0),
    from the steps beside it: the cubic through the two steps on each side
    (error of the order of the 5th difference) when there are enough frames,
    else their mean."""
    before1 = c[:, p - 1] - c[:, p - 2]
    after1 = c[:, 1] - c[:, 0]
    if p < 6 or c.shape[1] < 3:
        return 0.5 * (before1 + after1)
    before2 = c[:, p - 2] - c[:, p - 3]
    after2 = c[:, 2] - c[:, 1]
    return (4.0 * (before1 + after1) - (before2 + after2)) / 6.0


def _one_cycle(x: np.ndarray, root: np.ndarray, period: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`loop_cycle` without the checks: (cycle, drift per cycle)."""
    y = np.array(x[:, :period], dtype=np.float64)
    drift = np.zeros(x.shape[0])
    if root.size and x.shape[1] >= 2:
        n = x.shape[1]
        r = x[root]
        d = r[:, n - 1] - r[:, 0]
        if period == n:
            d = d + _step_across(r, n)
        y[root] -= d[:, None] * (np.arange(period) / period)[None, :]
        drift[root] = d
    return y, drift


def _seam_weights(spread: np.ndarray, names: tuple[str, ...], energy: np.ndarray) -> np.ndarray:
    """Channel weights of the seam test: :func:`_weights` without the periodicity
    factor (it is measured on lags a one-cycle clip cannot show), and without
    the channels that hardly move (below _SEAM_STATIC of their kind's largest
    spread: a static offset's rounding noise, a finger at rest), which would
    otherwise weigh as much as the legs once the cap at the 75th percentile
    of a kind made up mostly of them is applied."""
    return _weights(spread, names, energy, None, static=_SEAM_STATIC)


def _seam_applicable(n: int, est: _Estimate, *, min_lag: float, max_lag: float | None) -> bool:
    if n < _SEAM_MIN_FRAMES or n - 1 < min_lag or (max_lag is not None and max_lag < n - 1):
        return False
    # An autocorrelation that sees several cycles: a multi-cycle clip.
    return not (est.confidence >= CYCLIC_CONFIDENCE and math.isfinite(est.period_frames)
                and (n - 1) / est.period_frames >= _SEAM_MAX_AC_CYCLES)


def _normalised(y: np.ndarray, wy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Rows of ``y`` (a fresh array, changed in place) with their mean removed
    and scaled to RMS 1, their weights summing to 1, and which rows are kept;
    None when no row is.

    A flat or weightless row is not gathered out but set to 0 with weight 0:
    every later use is a weighted sum over rows, which it then leaves out, and
    the usual clip (every row kept) pays for no gather.
    """
    n = y.shape[1]
    y -= np.add.reduce(y, axis=1, keepdims=True) / n  # y.mean(axis=1), without its wrapper
    rms = np.sqrt(np.einsum("ij,ij->i", y, y) / n)
    # Flat: rms ≤ 1e-12·(max|y| + 1). As max|y| ≤ √n·rms, a row with
    # rms > 2e-12 is not flat whatever its maximum (for any n below 10^22):
    # max|y| (a pass over the rows) is needed only when some row is that small.
    flat = rms <= 2e-12
    if flat.any():
        flat = rms <= 1e-12 * (np.maximum.reduce(np.abs(y), axis=1) + 1.0)
    kept = ~flat & (wy > 0)
    if kept.all():  # the usual case
        y /= rms[:, None]
        return y, wy / np.add.reduce(wy), kept
    if not kept.any():
        return None
    y /= np.where(kept, rms, 1.0)[:, None]
    y[~kept] = 0.0
    wy = np.where(kept, wy, 0.0)
    return y, wy / np.add.reduce(wy), kept


class _SeamLoop(NamedTuple):
    """A candidate loop ``x[:, :period]`` (root travel removed) as the seam test reads it."""

    period: int
    u: np.ndarray  # rows normalised (:func:`_normalised`)
    wu: np.ndarray  # their weights, summing to 1 (0 off ``kept``)
    kept: np.ndarray  # bool: rows neither flat nor weightless
    dy: np.ndarray  # circular steps: dy[:, -1] is the seam step (last frame → first)
    dy2: np.ndarray  # dy ** 2


def _seam_loop(x: np.ndarray, root: np.ndarray, w: np.ndarray, period: int) -> _SeamLoop | None:
    """The loop of ``period`` frames, normalised, and its circular steps; None
    when it is too short or nothing in it moves."""
    if period < 4:
        return None
    normed = _normalised(_one_cycle(x, root, period)[0], w)
    if normed is None:
        return None
    u, wu, kept = normed
    dy = _circular_steps(u, forward=True)
    return _SeamLoop(period, u, wu, kept, dy, np.square(dy))


def _circular_steps(u: np.ndarray, *, forward: bool) -> np.ndarray:
    """Circular first differences of each row of ``u`` (2-D): forward,
    ``u[:, j+1] − u[:, j]`` with the last column wrapping to the first
    (``np.diff(u, append=u[:, :1])``), or backward, ``u[:, j] − u[:, j−1]``
    with the first wrapping to the last (``np.diff(u, prepend=u[:, -1:])``).

    The same subtractions, on the flattened rows: one long subtraction costs
    a third of a loop over short rows; the wrapped column, which that took
    across the ends of rows, is then set.
    """
    u = np.ascontiguousarray(u)
    out = np.empty(u.shape)
    flat, flat_out = u.reshape(-1), out.reshape(-1)
    if forward:
        np.subtract(flat[1:], flat[:-1], out=flat_out[:-1])
        np.subtract(u[:, 0], u[:, -1], out=out[:, -1])
    else:
        np.subtract(flat[1:], flat[:-1], out=flat_out[1:])
        np.subtract(u[:, 0], u[:, -1], out=out[:, 0])
    return out


@functools.lru_cache(maxsize=64)
def _repeat_cosines(n_harmonics: int, k: int) -> np.ndarray:
    """cos(2π·h/k) for harmonics h < n_harmonics (read-only; they depend on the sizes alone)."""
    return _readonly(np.cos(2 * np.pi * np.arange(n_harmonics) / k))


def _seam_features(
    loop: _SeamLoop, min_lag: float
) -> tuple[int, float, float, float, float, dict[int, float], float, float]:
    """The seam test of ``loop``: (period, step_ratio, velocity_ratio, activity,
    harmonic_fraction, repeats {k: correlation at P/k}, confidence,
    continuity). ``continuity`` is ``|log(seam step / mean of the two steps
    beside it)|``: 0 for a seam step like its neighbours, large for a
    one-frame stop or a double step."""
    period, u, wu = loop.period, loop.u, loop.wu
    # d2[:, 0] and d2[:, -1] are the velocity changes across the seam.
    d2 = _circular_steps(loop.dy, forward=False)
    g = np.sqrt(wu @ loop.dy2)
    g2 = np.sqrt(wu @ np.square(d2, out=d2))
    ref_step = _upper_decile(g[:-1])
    ref_acc = _upper_decile(g2[1:-1])
    step_ratio = float(g[-1] / ref_step) if ref_step > 0 else math.inf
    velocity_ratio = float(max(g2[0], g2[-1]) / ref_acc) if ref_acc > 0 else math.inf
    h = max(2, period // 8)
    near = np.concatenate([g[period - 1 - h :], g[:h]])
    g_mean = np.add.reduce(g) / g.size  # g.mean(), without its wrapper
    activity = float(np.add.reduce(near) / near.size / g_mean) if g_mean > 0 else 0.0
    power = np.abs(np.fft.rfft(u, axis=1))
    power *= power
    power[:, 1 : (period + 1) // 2] *= 2.0  # both signs of each harmonic (not DC, Nyquist)
    power /= np.maximum(np.add.reduce(power, axis=1, keepdims=True), 1e-300)
    spectrum = wu @ power  # weighted share of each harmonic, sums to 1
    k_low = min(_SEAM_HARMONICS, max(2, period // 4))
    harmonic_fraction = float(np.add.reduce(spectrum[1 : k_low + 1]))
    # The circular autocorrelation at lag P/k is Σ_h share_h·cos(2πh/k).
    # Only a few repeats: more would show in the autocorrelation (and at short
    # lags a smooth signal correlates highly without repeating).
    ks = range(2, int(min(_SEAM_MAX_REPEATS, period // max(min_lag, 2.0))) + 1)
    repeats = {k: float(spectrum @ _repeat_cosines(spectrum.size, k)) for k in ks}
    confidence = (
        _clip01(2.0 - step_ratio)
        * _clip01((4.0 - velocity_ratio) / 2.0)
        * _clip01((activity - 0.2) / 0.3)
        * _clip01((harmonic_fraction - 0.6) / 0.25)
    )
    beside = 0.5 * (g[-2] + g[0])
    tiny = 1e-9 * (float(np.maximum.reduce(g)) + 1e-300)
    continuity = abs(math.log((float(g[-1]) + tiny) / (float(beside) + tiny)))
    return (period, step_ratio, velocity_ratio, activity, harmonic_fraction, repeats, confidence,
            continuity)


def _seam_cycle(
    x: np.ndarray, names: Sequence[str], weights: np.ndarray, est: _Estimate, *,
    min_lag: float, max_lag: float | None,
) -> SeamCycle | None:
    """The whole-clip seam test (see :func:`detect_cycles`); None when not applicable.

    x: the unwrapped, not detrended channels of the group (n_channels, n_frames);
    weights: the group's channel weights (without the periodicity factor);
    est: the group's autocorrelation estimate; max_lag: an explicit longest period.
    """
    n = x.shape[1]
    if not _seam_applicable(n, est, min_lag=min_lag, max_lag=max_lag):
        return None
    active = np.flatnonzero(weights > 0)
    if active.size == 0:
        return None
    if active.size < x.shape[0]:
        x = x[active]
        w = weights[active]
        names = [names[i] for i in active]
    else:
        w = weights
    root = _root_position_rows(x, names)
    # The whole clip as a loop (P = n): the convention test below reads its
    # steps, and it is the first candidate.
    loop_n = _seam_loop(x, root, w, n)
    if loop_n is None:
        return None

    # Which convention: does the last frame repeat the first? (Root travel left
    # out: it never repeats.) A clear duplicate decides; otherwise the
    # convention whose seam step is most like its neighbours (a wrongly dropped
    # frame leaves a double step; a wrongly kept duplicate, a one-frame stop).
    # The rows other than the root's are the clip's own, normalised: their
    # steps and the step from the last frame to the first are the loop's.
    w_pose = np.where(loop_n.kept, w, 0.0)
    w_pose[root] = 0.0
    pose_total = np.add.reduce(w_pose)
    if not pose_total > 0:
        return None  # only the root's travel: nothing says whether the pose loops
    pose_steps = np.sqrt((w_pose / pose_total) @ loop_n.dy2)
    steps, wrap_step = pose_steps[:-1], float(pose_steps[-1])
    median_step = _median(steps)
    if median_step > 0 and wrap_step < _SEAM_DUPLICATE * median_step:
        candidates = [n - 1]
    else:
        candidates = [n, n - 1]
    if max_lag is not None:
        candidates = [p for p in candidates if p <= max_lag]
    features = []
    for p in candidates:
        loop = loop_n if p == n else _seam_loop(x, root, w, p)
        f = None if loop is None else _seam_features(loop, min_lag)
        if f is not None:
            features.append(f)
            if f[-1] < _SEAM_CONTINUOUS:
                break  # a seam step like its neighbours: dropping a frame cannot do better
    if not features:
        return None
    # The seam step most like the steps beside it (ties: n, no frame dropped).
    period, step_ratio, velocity_ratio, activity, harmonic_fraction, repeats, confidence, _ = min(
        features, key=lambda f: f[-1])
    convention = "first_equals_last" if period == n - 1 else "wraps"
    repeat = max(repeats.values(), default=-1.0)
    ac_half = est.confidence >= CYCLIC_CONFIDENCE and math.isfinite(est.period_frames)
    if confidence < SEAM_CONFIDENCE:
        accepted = False
        reason = (f"the seam does not match well enough (confidence {confidence:.2f} < "
                  f"{SEAM_CONFIDENCE}: step ×{step_ratio:.2f}, velocity change ×{velocity_ratio:.2f}, "
                  f"activity {activity:.2f}, low harmonics {harmonic_fraction:.2f})")
    elif repeat >= _SEAM_REPEAT:
        accepted = False
        reason = (f"the clip repeats within itself (circular correlation {repeat:.2f} at a "
                  "sub-multiple of its length): not one cycle")
    else:
        accepted = True
        reason = (f"the clip is one loopable cycle of {period} frames (seam confidence "
                  f"{confidence:.2f}, {convention.replace('_', ' ')})")
        if ac_half:
            k = int(round(period / est.period_frames))
            reason += (f"; the autocorrelation maximum at {est.period_frames:.2f} frames is a "
                       f"harmonic (1/{k} cycle; circular correlation there "
                       f"{repeats.get(k, float('nan')):.2f})")
    return SeamCycle(period, convention, step_ratio, velocity_ratio, activity,
                     harmonic_fraction, repeat, float(confidence), accepted, reason)


def _median(v: np.ndarray) -> float:
    """``np.median`` of a non-empty finite 1-D array, by its own arithmetic
    (partition; the mean of the two middle values for an even size) without
    its generic overhead."""
    half = v.size // 2
    if v.size % 2:
        return float(_partitioned(v, half)[half])
    part = _partitioned(v, (half - 1, half))
    return float((part[half - 1] + part[half]) / 2.0)


def _upper_decile(v: np.ndarray) -> float:
    """``np.quantile(v, 0.9)`` (linear) of a 1-D array, by partition: a fraction of its cost."""
    pos = 0.9 * (v.size - 1)
    k = int(pos)
    if k + 1 >= v.size:
        return float(np.max(v))
    part = _partitioned(v, (k, k + 1))
    return float(part[k] + (pos - k) * (part[k + 1] - part[k]))


def _clip01(v: float) -> float:
    return float(min(1.0, max(0.0, v)))



# -- the public entry points --------------------------------------------------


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
    if np.add.reduce(weights) <= 0:  # weights.sum(), without its wrapper
        return _NO_CYCLE, np.zeros(sp.n_frames)
    combined = _group_ac(sp, weights)
    return _estimate(combined, sp.window_ac, min_lag=min_lag, max_lag=max_lag), combined


def detect_cycles(
    data_or_motion: object,
    *,
    fps: float | None = None,
    channels: Sequence[str] | None = None,
    groups: Mapping[str, Sequence[str]] | None = None,
    track: bool = True,
    min_period_frames: float | None = None,
    max_period_frames: float | None = None,
    track_window_frames: int | None = None,
    per_channel: bool = True,
) -> CycleAnalysis:
    """Find the fundamental cycle of a motion (paper §5.1.2, Fig. 7).

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)] or [shape=(n_frames,)]
        For a Motion, ``fps`` and channel names come from it. Rotation channels
        (names ending in ``rotation``, degrees) are unwrapped; every channel is
        linearly detrended.
    fps : float > 0, frames per second (required for an array)
    channels : sequence of str, channel names for an array (default ``"0"``, ``"1"``, …)
    groups : mapping name → joint or channel names, optional
        Extra groups analysed as one (``{"legs": ["LeftUpLeg", "RightUpLeg"]}``;
        a joint name stands for all its channels). ``"all"`` (every channel) is
        always computed. :func:`default_joint_groups` proposes some.
    track : bool, compute the period track over a sliding window
    min_period_frames : float, shortest period looked for (default ``max(2, 0.1 s)``)
    max_period_frames : float, longest period looked for (default ``n_frames / 2``
        for the autocorrelation, and the whole clip for the seam test: see the
        module docstring; an explicit value below ``n_frames − 1`` turns the
        seam test off)
    track_window_frames : int, the track's window (default 3.5 periods when cyclic, ≥ 3 s)
    per_channel : bool, also estimate each channel on its own (default True;
        False skips that work and leaves ``per_channel`` empty)

    Returns
    -------
    CycleAnalysis
        ``period_frames`` is the group ``"all"`` fundamental (NaN when there is
        no candidate at all); use it only when ``is_cyclic``. A clip that is
        itself one loopable cycle (its end meets its start, module docstring)
        reports the whole clip, ``n_frames − 1`` or ``n_frames`` frames, with
        ``period_source="seam"`` and the seam test in ``seam``; otherwise the
        period is the autocorrelation's (``period_source="autocorrelation"``). For speed (a
        retime), pass ``track=False, per_channel=False``: what remains is one
        FFT pass over the channels and one inverse FFT per group.
    """
    data, fps, names = _coerce_input(data_or_motion, fps, channels)
    n_channels, n_frames = data.shape
    min_lag = max(2.0, 0.1 * fps) if min_period_frames is None else positive_number(
        min_period_frames, "min_period_frames"
    )
    max_lag = n_frames / 2.0 if max_period_frames is None else positive_number(
        max_period_frames, "max_period_frames"
    )
    if max_lag < min_lag and min_period_frames is not None and max_period_frames is not None:
        # Only a contradiction the caller wrote; a clip too short for the
        # default range simply has no cycle.
        raise ParameterError(
            f"max_period_frames ({max_lag}) is below min_period_frames ({min_lag})",
            parameter="max_period_frames",
        )
    group_indices: dict[str, list[int]] = {}
    for gname, members in (groups or {}).items():
        if str(gname) == "all":
            raise ParameterError('the group name "all" is reserved', parameter="groups")
        group_indices[str(gname)] = _resolve_group(str(gname), members, names)
    if track_window_frames is not None:
        if isinstance(track_window_frames, bool) or int(track_window_frames) != track_window_frames:
            raise ParameterError(
                f"track_window_frames must be an integer, got {track_window_frames!r}",
                parameter="track_window_frames",
            )
        if track_window_frames < 4:
            raise ParameterError(
                f"track_window_frames must be ≥ 4, got {track_window_frames}",
                parameter="track_window_frames",
            )

    # Unwrapped once (np.unwrap treats each row alone): the spectra and the
    # seam test both read it.
    unwrapped = _unwrapped(data, _channel_meta(names).rot_rows)
    sp = _spectra(unwrapped, names, np.zeros(n_channels, dtype=bool))
    periodicity = _periodicity(sp, min_lag, max_lag)
    lags_range = {"min_lag": min_lag, "max_lag": max_lag}

    # The whole-clip seam is looked at only when the period range lets a
    # cycle span the whole clip (the default does).
    seam_max = None if max_period_frames is None else max_lag

    def with_seam(rows: Sequence[int] | None, est: _Estimate) -> tuple[_Estimate, str, SeamCycle | None]:
        source = "autocorrelation" if math.isfinite(est.period_frames) else "none"
        if not _seam_applicable(n_frames, est, min_lag=min_lag, max_lag=seam_max):
            return est, source, None
        if rows is None:  # the whole skeleton: no gathers
            weights = _seam_weights(sp.spread, names, sp.energy)
            seam = _seam_cycle(unwrapped, names, weights, est, min_lag=min_lag, max_lag=seam_max)
        else:
            idx = np.asarray(rows, dtype=np.intp)
            sub = tuple(names[i] for i in idx)
            weights = _seam_weights(sp.spread[idx], sub, sp.energy[idx])
            seam = _seam_cycle(unwrapped[idx], sub, weights, est, min_lag=min_lag, max_lag=seam_max)
        if seam is not None and seam.accepted:
            return _Estimate(float(seam.period_frames), seam.confidence), "seam", seam
        return est, source, seam

    est_ac, combined = _analyse_group(sp, names, periodicity, None, **lags_range)
    est_all, source_all, seam_all = with_seam(None, est_ac)
    group_results = {"all": _group_cycle("all", names, est_all, fps, source_all)}
    for gname, idx in group_indices.items():
        est, _ = _analyse_group(sp, names, periodicity, idx, **lags_range)
        est, source, _ = with_seam(idx, est)
        group_results[gname] = _group_cycle(gname, tuple(names[i] for i in idx), est, fps, source)

    channel_results: tuple[ChannelCycle, ...] = ()
    if per_channel:
        a = _channel_ac(sp)
        items = []
        for i, name in enumerate(names):
            est = (
                _estimate(a[i], sp.window_ac, **lags_range) if sp.energy[i] > 0 else _NO_CYCLE
            )
            items.append(ChannelCycle(name, est.period_frames, est.period_frames / fps, est.confidence))
        channel_results = tuple(items)

    track_points: tuple[TrackPoint, ...] = ()
    if track:
        track_points = _track(
            # The autocorrelation's period sizes the windows (a seam period is
            # the whole clip).
            data, names, fps, est_ac.period_frames, est_ac.confidence >= CYCLIC_CONFIDENCE,
            track_window_frames, min_lag,
            None if max_period_frames is None else max_lag,
        )

    lags = np.arange(n_frames, dtype=np.float64)
    combined = np.array(combined, dtype=np.float64)
    lags.setflags(write=False)
    combined.setflags(write=False)
    return CycleAnalysis(
        period_frames=est_all.period_frames,
        period_s=est_all.period_frames / fps,
        confidence=est_all.confidence,
        is_cyclic=bool(est_all.confidence >= CYCLIC_CONFIDENCE),
        fps=fps,
        n_frames=n_frames,
        per_channel=channel_results,
        groups=group_results,
        track=track_points,
        lags_frames=lags,
        autocorrelation=combined,
        period_source=source_all,
        seam=seam_all,
    )


def _group_cycle(
    name: str, channels: tuple[str, ...], est: _Estimate, fps: float, source: str
) -> GroupCycle:
    return GroupCycle(name, channels, est.period_frames, est.period_frames / fps, est.confidence,
                      source)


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
    n_frames = data.shape[1]
    if window_frames is None:
        # A low-confidence whole-clip period (a clip whose pace changes) says
        # little about the local one: fall back to a fixed span then.
        base = 3.5 * period_frames if math.isfinite(period_frames) and cyclic else 0.0
        window_frames = int(round(max(base, 3.0 * fps)))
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


# -- joint groups ---------------------------------------------------------------

_GROUP_WORDS: dict[str, tuple[str, ...]] = {
    # Order matters: a joint goes to the first group whose words it contains.
    "hands": ("thumb", "index", "middle", "ring", "pinky", "finger", "hand", "wrist"),
    "legs": ("upleg", "thigh", "leg", "knee", "shin", "calf", "foot", "ankle", "toe", "heel"),
    "arms": ("collar", "clavicle", "shoulder", "arm", "elbow"),
    "spine": ("spine", "chest", "torso", "abdomen", "back", "waist", "neck", "head"),
}


def default_joint_groups(skeleton_or_channels: object) -> dict[str, list[str]]:
    """Propose joint groups from joint names (a heuristic; never required).

    Parameters
    ----------
    skeleton_or_channels : Skeleton, Motion, or sequence of channel/joint names

    Returns
    -------
    dict group name → joint names, only the groups that found joints, among
    ``"legs"`` (upleg/thigh/leg/knee/shin/foot/ankle/toe…), ``"arms"``
    (collar/clavicle/shoulder/arm/elbow…), ``"hands"`` (hand/wrist/fingers),
    ``"spine"`` (spine/chest/neck/head…) and ``"root"`` (the root joint(s)).
    Names are matched case-insensitively after dropping a ``prefix:``
    (``mixamorig:LeftUpLeg``); a joint named ``*Hip`` that is not a root
    counts as a leg (``LeftHip`` is a thigh). A non-humanoid skeleton (a crab)
    may get no group but ``"root"``: pass your own groups then.
    """
    from .motion import Motion, Skeleton

    roots: set[str] = set()
    if isinstance(skeleton_or_channels, Motion):
        skeleton_or_channels = (
            skeleton_or_channels.skeleton
            if skeleton_or_channels.skeleton is not None
            else skeleton_or_channels.channels
        )
    if isinstance(skeleton_or_channels, Skeleton):
        joints = [j.name for j in skeleton_or_channels.joints]
        roots = {skeleton_or_channels.joints[i].name for i in skeleton_or_channels.roots}
    else:
        joints = []
        for name in skeleton_or_channels:  # type: ignore[union-attr]
            joint = str(name).split(".")[0] if "." in str(name) else str(name)
            if joint not in joints:
                joints.append(joint)
        if joints:
            roots = {joints[0]}
    groups: dict[str, list[str]] = {}
    for joint in joints:
        if joint in roots:
            groups.setdefault("root", []).append(joint)
            continue
        bare = joint.split(":")[-1].lower()
        chosen = None
        for gname, words in _GROUP_WORDS.items():
            if any(w in bare for w in words):
                chosen = gname
                break
        if chosen is None and "hip" in bare:
            chosen = "legs"
        if chosen is not None:
            groups.setdefault(chosen, []).append(joint)
    return groups
