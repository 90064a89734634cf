"""Retiming: change how long a motion lasts without changing what it is (paper §5.1).

:func:`retime` stretches or compresses a motion to an exact length. For a
cyclic motion it uses the paper's *cyclification* by LCT dilation (§5.1.2):

1. **continuous signals** — Euler channels are unwrapped (no ±360° jumps);
   the ROOT position channels are split into a straight-line trend and a
   residual (:func:`motioncore.split_root_translation`); only the residual is
   retimed, the trend is extended at the same velocity, so a walker keeps
   walking forward at its speed;
2. **the fundamental cycle** ``P`` (frames, non-integer) of the whole skeleton
   (:func:`motioncore.detect_cycles`, group ``"all"``): one block length and
   one dilation pattern for every channel, so phase relations between
   channels (left/right, arm/leg) stay as they were;
3. **a time axis on which one cycle is an integer** ``N`` samples (the
   smallest 11-smooth length ≥ ``P``, so the DCT-IV stays fast): the residual
   is resampled by ``r = N / P`` (cubic convolution, ``u = r·t``). Without
   this, a 97.3-frame cycle cut into 97-frame blocks slips 0.3 frame per
   replicated block. A long open clip (≥ 6 cycles) whose whole-clip cycle
   confidence is below 0.95 (its pace may change) gets a *variable-rate*
   warp instead, when :func:`motioncore.detect_cycles`' period track spreads
   by ≥ 4%: ``u(t) = ∫ N / P(t) dt`` gives every local cycle ``N`` samples,
   the dilation below runs on ``u`` as before, and output frame ``i`` is
   read at ``v_i = q + s·u(i/s)``, so each output cycle has the local period
   of the source time it shows;
4. **the LCT** (:class:`motioncore.LappedCosineTransform`, blocks of ``N``)
   with the block grid shifted by ``q`` samples (mirror padding inside block
   0) so that the last *interior* block ends exactly on the clip's last
   sample. Interior blocks (1 or 2 … ``J``) are the ones whose folds see only
   real samples (not the mirror padding); they are the "harmonic content
   packets" that may be replicated;
5. **dilation of the time axis of the coefficient image** (Fig. 5): output
   block ``j`` takes the coefficients at source block position ``p_j`` — the
   block whose centre is at the source time of output block ``j``'s centre,
   ``t_src = t_out / s`` — interpolated linearly between the two nearest
   interior blocks (so an envelope, like the pendulum's decay in Fig. 10, is
   stretched smoothly rather than in steps). Output block 0 is source block
   0, so the start pose stays at the start. When stretching (``s ≥ 1``),
   output block 1 is source block 1 too, so the first ``2N − N/2`` samples
   are reproduced exactly (a transient shorter than that — a T-pose dropping
   into a walk — is kept as it was, not stretched; positions before the first
   interior block are held on it). When compressing, the grid is shifted so
   that the first frame lies in block 0's unfaded part, and output block 1
   already takes the source block the dilation points at;
6. **inverse LCT** (time-domain alias cancellation across the folds makes
   consecutive packets join smoothly), then sampling at ``v_i = q + r·i`` for
   output frame ``i`` (the inverse of step 3: the period is ``P`` frames again).
   For an open clip the inverse is evaluated in the time domain without the
   fold aliases that cancel only between blocks that were neighbours in the
   source (:func:`_overlap_add_chunk`): each output block is its source block
   weighted by the squared bell, overlap-added; identical to the LCT inverse
   where the image is not dilated, and a convex mix of input samples
   everywhere, so the output cannot leave the input's range (a block next to
   a copy of itself otherwise adds a mirrored bit of another cycle);
7. **back to a motion** — trend added back, Euler channels wrapped into
   (−180°, 180°].

Loop mode (``loop=True``): the output holds ``K = round(n_out / P)`` whole
cycles (at least one); its ``K`` blocks are inverted *circularly* (the last
block folds into the first), and the ``n_out`` frames sample the circle
uniformly, so the frame after the last is the first, with a continuous
velocity. The exact length is kept; the price is a period of ``n_out / K``
frames instead of ``P`` (at most half a cycle spread over ``K`` cycles), which
the report states. The root trend is not looped: it keeps its velocity (a
game applies the root motion), and the report gives the velocity.

Methods: ``"lct"`` (above), ``"reparam"`` (smooth spline time scaling, ref.
[6], :mod:`motioncore.reparam`: frequencies scale, for motion that has no
cycle), ``"resample"`` (the naive baseline: linear time scaling),
``"harmonic"`` (eq. (3), :func:`motioncore.harmonics.retime_harmonic`) and
``"auto"``: LCT dilation when the clip is cyclic (confidence ≥ 0.5) and holds
at least 1.5 cycles (the LCT needs one interior block), else reparametrization;
the report says which and why.

Every call measures the output (:class:`RetimeQuality`); see that class for
what is measured by default (cheap, O(n) or one FFT per channel) and what is
not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import sparse

from . import quality as _q
from ._checks import as_frames, check_finite_frames
from .cycles import CycleAnalysis, detect_cycles, loop_cycle
from .errors import MotionValidationError, ParameterError
from .lct import LappedCosineTransform, fast_block_length
from .motion import Motion
from .reparam import close_loop, reparametrize, resample_linear
from .root_motion import split_root_translation
from .rotations import rotation_rows

__all__ = [
    "METHODS",
    "FACTOR_RANGE",
    "RetimeQuality",
    "RetimeReport",
    "RetimeResult",
    "retime",
    "lct_dilate",
]

METHODS = ("auto", "lct", "reparam", "resample", "harmonic")
#: Time-scale factors accepted (output length / input length).
FACTOR_RANGE = (0.25, 8.0)
# "auto" needs this confidence from detect_cycles to call a clip cyclic.
_CYCLIC_CONFIDENCE = 0.5
# Channels processed together: bounds the temporaries of a long clip
# (the benchmark's 96 × 7200 clip) to a fraction of the input's size.
_CHUNK_CHANNELS = 8
# Cycle detection decimates clips longer than twice this (see _detect).
_DETECT_FRAMES = 1024
# Pace warp (see _pace_warp): tried on open clips of at least this many cycles
# whose whole-clip cycle confidence is below this (a steady clip scores 0.99+,
# a 40 → 60-frame pace change 0.92).
_PACE_CYCLES = 6.0
_PACE_MAX_CONFIDENCE = 0.95
# The report measures about this many output samples at most (see _measure).
_MEASURE_SAMPLES = 250_000
# Report: YIN period check on at most this many channels (the most energetic).
_PERIOD_CHECK_CHANNELS = 6


def _json(v: float | None) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _stats(values: np.ndarray) -> dict[str, float | None]:
    s = _q.summarize(values)
    return {"median": _json(s["median"]), "p90": _json(s["p90"]), "max": _json(s["max"]),
            "n": int(s["n"])}


@dataclass(frozen=True)
class RetimeQuality:
    """The output measured against the input (GUIDE.md "Measuring retiming quality").

    Every figure is computed per channel on the retimed signals (rotations
    unwrapped, the ROOT trend removed from both, so a translating root is
    measured on its bounce and sway) and summarized over channels as
    ``{"median", "p90", "max", "n"}`` (``n`` channels with a defined value).

    Measured on every call (cheap: a few passes over the output plus one
    Welch estimate of at most 32 segments and at most six FFT-based YIN
    estimates). When the output is longer than about 250 000 samples
    (channels × frames), an evenly spread subset of the channels (at least 8)
    is measured; each figure's ``n`` says how many channels it covers:

    - ``period_change`` — YIN period of the output over that of the input,
      minus 1, on the (at most six) most energetic channels, over a centred
      window of the same length in both (at least 1024 frames or six cycles);
    - ``jump_ratio`` / ``acceleration_ratio`` — ``max|Δy| / max|Δx|`` and
      ``max|Δ²y| / max|Δ²x|`` over the whole output; ``*_at_borders`` — the
      same restricted to the frames within 2 of an LCT block border (``None``
      for other methods);
    - ``seam_step_ratio`` / ``seam_velocity_change_ratio`` — loop mode only:
      the wrap from the last frame to the first against the largest ordinary
      step / velocity change of the output;
    - ``overshoot`` — how far the output leaves the input's range, over the range;
    - ``spectral_distance`` — 1 − cosine similarity of Welch amplitude spectra;
    - ``npss`` — normalized power spectrum similarity (LAFAN1), one number.

    Not measured here (the benchmark ``bench/retime_quality.py`` does):
    the envelope error and the phase coupling between named channels, which
    need a cycle-long sliding window and a choice of channel pairs.
    """

    period_change: dict[str, Any]
    jump_ratio: dict[str, Any]
    acceleration_ratio: dict[str, Any]
    jump_ratio_at_borders: dict[str, Any] | None
    acceleration_ratio_at_borders: dict[str, Any] | None
    seam_step_ratio: dict[str, Any] | None
    seam_velocity_change_ratio: dict[str, Any] | None
    overshoot: dict[str, Any]
    spectral_distance: dict[str, Any]
    npss: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "period_change": dict(self.period_change),
            "jump_ratio": dict(self.jump_ratio),
            "acceleration_ratio": dict(self.acceleration_ratio),
            "jump_ratio_at_borders": None if self.jump_ratio_at_borders is None
            else dict(self.jump_ratio_at_borders),
            "acceleration_ratio_at_borders": None if self.acceleration_ratio_at_borders is None
            else dict(self.acceleration_ratio_at_borders),
            "seam_step_ratio": None if self.seam_step_ratio is None else dict(self.seam_step_ratio),
            "seam_velocity_change_ratio": None if self.seam_velocity_change_ratio is None
            else dict(self.seam_velocity_change_ratio),
            "overshoot": dict(self.overshoot),
            "spectral_distance": dict(self.spectral_distance),
            "npss": _json(self.npss),
        }


@dataclass(frozen=True)
class RetimeReport:
    """What :func:`retime` did and how well (all units in the names).

    method : str, the method that ran (``"lct"``, ``"reparam"``, ``"resample"``, ``"harmonic"``)
    method_requested : str, what the caller asked for (``"auto"`` …)
    reason : str, why this method (for ``"auto"``: the cycle test)
    fps : float
    n_frames_in, n_frames_out : int
    factor : float, ``n_frames_out / n_frames_in``
    duration_in_s, duration_out_s : float
    period_frames, period_s : float or None, the detected fundamental (group ``"all"``)
    cycle_confidence : float, in [0, 1]
    is_cyclic : bool
    cycles_in : float or None, input length in cycles
    block_length : int or None, LCT block length ``N`` (samples of the warped axis)
    warp_ratio : float or None, ``N / P`` (samples of the warped axis per frame)
    n_blocks_in, n_blocks_out : int or None, LCT blocks (source image, dilated image)
    interior_blocks : int or None, source blocks that may be replicated
    loop : bool
    loop_cycles : int or None, whole cycles in the loop (loop mode)
    loop_period_frames : float or None, the loop's period, ``n_frames_out / loop_cycles``
    root_velocity_per_s : dict channel → velocity (units/s) of the ROOT trends kept
    group_cycles : dict group name → {"period_frames", "confidence"}: the groups
        passed to :func:`retime` (and ``"all"``), as :func:`detect_cycles` saw them
    quality : RetimeQuality, or None when ``retime(..., measure=False)``
    notes : tuple of str, anything worth knowing (a clamp, a fallback)
    """

    method: str
    method_requested: str
    reason: str
    fps: float
    n_frames_in: int
    n_frames_out: int
    factor: float
    duration_in_s: float
    duration_out_s: float
    period_frames: float | None
    period_s: float | None
    cycle_confidence: float
    is_cyclic: bool
    cycles_in: float | None
    block_length: int | None
    warp_ratio: float | None
    n_blocks_in: int | None
    n_blocks_out: int | None
    interior_blocks: int | None
    loop: bool
    loop_cycles: int | None
    loop_period_frames: float | None
    root_velocity_per_s: dict[str, float]
    quality: RetimeQuality | None
    notes: tuple[str, ...] = field(default=())
    group_cycles: dict[str, dict[str, float | None]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able python (no NaN: undefined values are None)."""
        return {
            "method": self.method,
            "method_requested": self.method_requested,
            "reason": self.reason,
            "fps": float(self.fps),
            "n_frames_in": int(self.n_frames_in),
            "n_frames_out": int(self.n_frames_out),
            "factor": float(self.factor),
            "duration_in_s": float(self.duration_in_s),
            "duration_out_s": float(self.duration_out_s),
            "cycle": {
                "period_frames": _json(self.period_frames),
                "period_s": _json(self.period_s),
                "confidence": float(self.cycle_confidence),
                "is_cyclic": bool(self.is_cyclic),
                "cycles_in": _json(self.cycles_in),
            },
            "lct": {
                "block_length": self.block_length,
                "warp_ratio": _json(self.warp_ratio),
                "n_blocks_in": self.n_blocks_in,
                "n_blocks_out": self.n_blocks_out,
                "interior_blocks": self.interior_blocks,
            },
            "loop": bool(self.loop),
            "loop_cycles": self.loop_cycles,
            "loop_period_frames": _json(self.loop_period_frames),
            "root_velocity_per_s": {k: float(v) for k, v in self.root_velocity_per_s.items()},
            "quality": None if self.quality is None else self.quality.to_dict(),
            "notes": list(self.notes),
            "group_cycles": {k: dict(v) for k, v in self.group_cycles.items()},
        }


@dataclass(frozen=True, eq=False)
class RetimeResult:
    """The retimed signal and how it was made.

    data : np.ndarray [shape=(n_channels, n_frames_out)], float64, read-only;
        Euler channels wrapped into (−180°, 180°] when channel names were known
    report : RetimeReport
    motion : Motion or None; for a Motion input, the same skeleton, channels
        and frame time with the new data
    """

    data: np.ndarray
    report: RetimeReport
    motion: Motion | None = None


# ---------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------
def _number(value: object, name: str) -> float:
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}", parameter=name)
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}", parameter=name) from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}", parameter=name)
    return v


def _output_frames(
    n_frames: int, fps: float, factor: object, frames: object, duration_s: object
) -> int:
    given = [name for name, v in (("factor", factor), ("frames", frames),
                                  ("duration_s", duration_s)) if v is not None]
    if len(given) != 1:
        raise ParameterError(
            "give exactly one of factor, frames, duration_s"
            + (f" (got {', '.join(given)})" if given else " (got none)"),
            parameter="factor",
        )
    lo, hi = FACTOR_RANGE
    if factor is not None:
        f = _number(factor, "factor")
        if not lo <= f <= hi:
            raise ParameterError(f"factor must be in [{lo}, {hi}], got {factor!r}",
                                 parameter="factor")
        n_out = int(round(f * n_frames))
        name, shown = "factor", factor
    elif frames is not None:
        v = _number(frames, "frames")
        if v != int(v):
            raise ParameterError(f"frames must be a whole number, got {frames!r}", parameter="frames")
        n_out = int(v)
        name, shown = "frames", frames
    else:
        d = _number(duration_s, "duration_s")
        if d <= 0:
            raise ParameterError(f"duration_s must be > 0, got {duration_s!r}",
                                 parameter="duration_s")
        n_out = int(round(d * fps))
        name, shown = "duration_s", duration_s
    if n_out < 1:
        raise ParameterError(f"{name}={shown!r} gives {n_out} output frames (need ≥ 1)",
                             parameter=name)
    if name != "factor" and not (lo - 1e-9 <= n_out / n_frames <= hi + 1e-9):
        raise ParameterError(
            f"{name}={shown!r} gives {n_out} frames for {n_frames}, a factor of "
            f"{n_out / n_frames:.4g}, outside [{lo}, {hi}]",
            parameter=name,
        )
    return n_out


def _coerce(
    data_or_motion: object, fps: object, channels: Sequence[str] | None
) -> tuple[np.ndarray, float, tuple[str, ...] | None, Motion | None]:
    if isinstance(data_or_motion, Motion):
        m = data_or_motion
        if fps is not None and abs(_number(fps, "fps") - m.fps) > 1e-9 * m.fps:
            raise ParameterError(f"fps={fps!r} disagrees with the motion's {m.fps} fps",
                                 parameter="fps")
        if channels is not None and tuple(channels) != m.channels:
            raise ParameterError("channels must not differ from the motion's own channel names",
                                 parameter="channels")
        return m.data, m.fps, m.channels, m
    if fps is None:
        raise ParameterError("fps is required for an array input", parameter="fps")
    fps_v = _number(fps, "fps")
    if fps_v <= 0:
        raise ParameterError(f"fps must be > 0, got {fps!r}", parameter="fps")
    arr = as_frames(data_or_motion)
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise MotionValidationError(
            f"data must have shape (n_channels, n_frames) with both ≥ 1, got {arr.shape}",
            field="data",
        )
    check_finite_frames(arr)
    names = None
    if channels is not None:
        names = tuple(str(c) for c in channels)
        if len(names) != arr.shape[0]:
            raise ParameterError(f"{len(names)} channel names for {arr.shape[0]} rows",
                                 parameter="channels")
    return arr, fps_v, names, None


# ---------------------------------------------------------------------------
# LCT dilation
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """The geometry of one LCT dilation (see the module docstring, steps 3-6)."""

    block_length: int
    warp_ratio: float
    offset: int  # q: warped samples of mirror padding before the first frame
    n_warped: int  # warped samples of the clip
    n_blocks_in: int
    interior: int  # J: interior blocks 1..J
    positions: np.ndarray  # p_j, source block position of each output block
    circular: bool
    sample_at: np.ndarray  # warped output coordinate of each output frame
    # Warped coordinate u of each input frame for a variable-rate warp (a clip
    # whose pace changes, see _pace_warp); None: uniform, u = warp_ratio · t.
    warp_frames: np.ndarray | None = None


def _keys_weights(f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Keys' cubic-convolution weights (a = −½, Catmull–Rom) for taps −1, 0, 1, 2."""
    f2 = f * f
    f3 = f2 * f
    return (
        0.5 * (-f3 + 2.0 * f2 - f),
        0.5 * (3.0 * f3 - 5.0 * f2 + 2.0),
        0.5 * (-3.0 * f3 + 4.0 * f2 + f),
        0.5 * (f3 - f2),
    )


def _cubic_matrix(n: int, positions: np.ndarray, *, circular: bool = False) -> sparse.csr_matrix:
    """Cubic-convolution resampling as a sparse matrix: ``x @ M`` samples x at ``positions``.

    x has shape (c, n) (frames on the last axis); ``M`` has shape
    (n, len(positions)) with four weights per column: Keys' interpolating
    kernel (a = −½, Catmull–Rom), C¹, third-order accurate, exact at integer
    positions (so the start pose survives the resampling). Taps past the ends
    repeat the edge frame (``circular=False``) or wrap around. One sparse
    product per channel chunk costs four multiply-adds per output sample.
    """
    m = positions.size
    if circular:
        base = np.floor(positions).astype(np.intp)
    else:
        positions = np.clip(positions, 0.0, n - 1.0)
        base = np.minimum(np.floor(positions).astype(np.intp), max(n - 2, 0))
    weights = np.stack(_keys_weights(positions - base), axis=1)  # (m, 4)
    taps = base[:, None] + np.arange(-1, 3)[None, :]
    taps = taps % n if circular else np.clip(taps, 0, n - 1)
    cols = np.repeat(np.arange(m), 4)
    # Duplicate (row, col) pairs at the clamped edges are summed by the conversion.
    return sparse.csr_matrix((weights.ravel(), (taps.ravel(), cols)), shape=(n, m))


def _plan(n_frames: int, n_out: int, period_frames: float, *, loop: bool,
          local_periods: np.ndarray | None = None) -> _Plan | None:
    """Block geometry, or None when the clip is too short for one interior block.

    ``local_periods`` [shape=(n_frames,)] (open clips only): the period at
    each input frame, for a variable-rate warp ``u(t) = ∫ N / P(t) dt`` that
    gives every local cycle ``N`` samples (module docstring, step 3).
    """
    if not math.isfinite(period_frames) or period_frames < 2:
        return None
    if loop:
        local_periods = None
    longest = period_frames if local_periods is None else float(local_periods.max())
    # An 11-smooth block length: scipy's DCT-IV of a length with a large prime
    # factor (97, 151...) runs an O(N²) pass; the warp absorbs the difference.
    n_block = fast_block_length(int(math.ceil(longest - 1e-9)))
    r = n_block / period_frames
    half = n_block // 2
    warp_frames = None
    if local_periods is None:
        n_warped = int(math.floor((n_frames - 1) * r + 1e-9)) + 1
    else:
        mid = 0.5 * (local_periods[1:] + local_periods[:-1])
        warp_frames = np.concatenate([[0.0], np.cumsum(n_block / mid)])
        n_warped = int(math.floor(warp_frames[-1] + 1e-9)) + 1
    if loop:
        # The loop's first frame sits mid-block, where the folds give the
        # neighbouring block (the loop's end) no weight: it shows the start
        # phase of the first interior block (the start pose, one cycle on).
        q = half
    else:
        # Shift the grid so the last interior block's fold ends on the last sample.
        q = (half - n_warped) % n_block
        if n_out < n_frames and q >= n_block - half:
            # A compression reaches the clip's end anyway; what matters is that
            # the first frame sits in block 0's unfaded part, so output block 1
            # may already take a later source block (see positions[1] below).
            q -= n_block - half
    if q > n_warped - 2:
        return None
    total = n_warped + q
    interior = (total - half) // n_block - 1
    # Interior blocks fold only real samples: block j reads jN − M … (j+1)N + M,
    # so with q mirror samples in front the first clean one is ceil((q + M)/N).
    first = max(1, -(-(q + half) // n_block))
    if interior < first:
        return None
    n_blocks_in = -(-total // n_block)
    s = n_out / n_frames
    if loop:
        k_cycles = max(1, int(round(n_out / period_frames)))
        j = np.arange(k_cycles, dtype=np.float64)
        span = k_cycles * n_block
        # Output frame i sits at v = q + i·span/n_out on the circle; it shows the
        # source time i/s, i.e. source sample u = q + (i/s)·r.
        u_centre = q + ((j + 0.5) * n_block - q) * (n_frames * r) / span
        positions = np.clip(u_centre / n_block - 0.5, first, interior)
        sample_at = (q + np.arange(n_out) * (span / n_out)) % span
        return _Plan(n_block, r, q, n_warped, n_blocks_in, interior, positions, True, sample_at)
    if warp_frames is None:
        sample_at = q + np.arange(n_out, dtype=np.float64) * r
    else:
        # Output frame i shows source time i/s at the source's local rate, so
        # on the warped axis the output is the source dilated by s:
        # v_i = q + s·u(i/s) (u continued linearly past the last frame).
        t_src = np.arange(n_out, dtype=np.float64) / s
        last_rate = warp_frames[-1] - warp_frames[-2] if n_frames > 1 else r
        u = np.interp(t_src, np.arange(n_frames, dtype=np.float64), warp_frames)
        u += np.maximum(t_src - (n_frames - 1), 0.0) * last_rate
        sample_at = q + s * u
    v_last = float(sample_at[-1])
    # The last output block's right half is not unfolded (its coefficients come
    # from an interior block): keep every sample we read left of that half.
    n_blocks_out = max(2, int(math.floor((v_last + 2.0 - half) / n_block)) + 2)
    j = np.arange(n_blocks_out, dtype=np.float64)
    u_centre = q + ((j + 0.5) * n_block - q) / s
    raw = u_centre / n_block - 0.5
    positions = np.clip(raw, first, interior)
    positions[0] = 0.0
    # Output block 1 is source block 1 (consecutive to block 0: exact) unless a
    # compression (s < 1) already points it further on and the first frame
    # (sample q) lies before block 0's fade-out — then it takes that block, so
    # the start is not held back by a block (open clips are overlap-added
    # without fold aliases, any block may follow block 0).
    if raw[1] <= 1.0 or q >= n_block - half:
        positions[1] = 1.0
    return _Plan(n_block, r, q, n_warped, n_blocks_in, interior, positions, False, sample_at,
                 warp_frames)


# A pace warp is built only when the track's periods spread at least this much
# (relative), and each track point needs this confidence to count.
_PACE_SPREAD = 0.04
_PACE_CONFIDENCE = 0.5


def _pace_warp(analysis: CycleAnalysis, n_frames: int, period_frames: float
               ) -> np.ndarray | None:
    """The local period at each frame from the period track, or None (steady pace).

    The track's windows sometimes lock on two strides, or on one step
    (half a cycle); each point is folded by a power of two onto the clip's
    period (the block must stay one cycle) and kept within 1/1.4 … 1.4 of it;
    points below ``_PACE_CONFIDENCE`` are dropped. Linear between the points,
    constant past the first and last.
    """
    pts = [(p.frame, p.period_frames) for p in analysis.track
           if math.isfinite(p.period_frames) and p.period_frames > 0
           and p.confidence >= _PACE_CONFIDENCE]
    if len(pts) < 3:
        return None
    frames = np.array([f for f, _ in pts], dtype=np.float64)
    periods = np.array([p for _, p in pts], dtype=np.float64)
    periods *= 2.0 ** np.round(np.log2(period_frames / periods))
    keep = np.abs(np.log(periods / period_frames)) <= math.log(1.4)
    if keep.sum() < 3:
        return None
    frames, periods = frames[keep], periods[keep]
    if np.ptp(periods) < _PACE_SPREAD * period_frames:
        return None
    return np.interp(np.arange(n_frames, dtype=np.float64), frames, periods)


def _dilate_chunk(
    x: np.ndarray, plan: _Plan, lct: LappedCosineTransform,
    warp_in: sparse.csr_matrix, warp_out: sparse.csr_matrix,
) -> np.ndarray:
    """LCT dilation of x [shape=(c, n_frames)] → [shape=(c, n_out)] by ``plan``."""
    n_block, q = plan.block_length, plan.offset
    warped = np.asarray(x @ warp_in)
    if q:
        # Mirror padding (about the first frame) in front: it lives in block 0,
        # whose left border the LCT does not fold, and is cut away at the end.
        warped = np.concatenate([warped[:, q:0:-1], warped], axis=1)
    coeffs = lct.forward(warped)  # (c, n_blocks_in, N)
    del warped
    p = plan.positions
    k0 = np.floor(p).astype(np.intp)
    frac = p - k0
    k1 = np.where(frac > 0, np.minimum(k0 + 1, plan.interior), k0)
    image = coeffs[:, k0, :]
    image *= (1.0 - frac)[None, :, None]
    mixed = coeffs[:, k1, :]
    mixed *= frac[None, :, None]
    image += mixed
    del coeffs, mixed
    if plan.circular:
        n_k = image.shape[1]
        # Two extra blocks on each side: every fold the loop reads (block K−1 into
        # block 0 included) is then a true circular fold, and frames
        # 2N − M … (K + 2)N + M of the ring are the circle, read at 2N + v.
        ring = image[:, np.arange(-2, n_k + 2) % n_k, :]
        signal = lct.inverse(ring, n_frames=(n_k + 4) * n_block)
    else:
        signal = lct.inverse(image, n_frames=image.shape[1] * n_block)
    return np.asarray(signal @ warp_out)


def _overlap_add_chunk(
    x: np.ndarray, plan: _Plan, bell: np.ndarray,
    warp_in: sparse.csr_matrix, warp_out: sparse.csr_matrix,
) -> np.ndarray:
    """The dilated image's inverse, with the folds' aliasing made to cancel (open clips).

    x [shape=(c, n_frames)] → [shape=(c, n_out)]. The LCT inverse of a block
    of coefficients is the block's extended segment ``kN − M … (k+1)N + M``
    windowed by the bell, plus a time-reversed *alias* of the signal near
    each border, which the neighbouring block's alias cancels (TDAC) only
    when the two blocks were neighbours in the source. Where the dilated
    image puts a block next to a copy of itself, or next to a block further
    on, the two aliases come from different parts of the clip and remain:
    mirrored bits of other cycles, which left the input's range by up to 45%
    of it on the corpus runs (a cycle that does not close exactly).

    This computes the same dilation without the alias terms: output block
    ``j`` is the source's extended block ``p_j`` (linearly mixed between the
    two nearest blocks, as the coefficients are) weighted by the *squared*
    bell, and consecutive blocks overlap-add. Princen–Bradley
    (``r(t)² + r(−t)² = 1``) makes every output sample a convex combination
    of input samples — it cannot leave the input's range — and where the
    source blocks are consecutive the result equals the LCT inverse (both are
    the identity). Block 0 is not faded in, the last block not faded out
    (the LCT does not fold the clip's ends either).
    """
    n_block, q = plan.block_length, plan.offset
    m = bell.size // 2
    warped = np.asarray(x @ warp_in)
    if q:
        # Mirror padding (about the first frame) in front, as the LCT path.
        warped = np.concatenate([warped[:, q:0:-1], warped], axis=1)
    c = warped.shape[0]
    # M samples in front, so block 0's (unused) left ramp has something to read.
    z = np.concatenate([np.repeat(warped[:, :1], m, axis=1), warped], axis=1)
    p = plan.positions
    n_b = p.size
    k0 = np.floor(p).astype(np.intp)
    frac = p - k0
    k1 = np.where(frac > 0, np.minimum(k0 + 1, plan.interior), k0)
    ext = n_block + 2 * m
    weight = np.ones((n_b, ext))
    rise, fall = bell * bell, bell[::-1] * bell[::-1]
    weight[1:, : 2 * m] = rise
    weight[:-1, ext - 2 * m :] = fall
    weight[0, :m] = 0.0  # before the clip's first sample
    # Extended block j: frames k·N − M … (k+1)·N + M − 1, i.e. z[k·N … k·N + ext),
    # gathered as whole slices of a sliding-window view (no index arrays).
    view = np.lib.stride_tricks.sliding_window_view(z, ext, axis=1)
    blocks = view[:, k0 * n_block, :]  # a copy, (c, n_b, ext)
    blocks *= (weight * (1.0 - frac)[:, None])[None]
    if np.any(frac > 0):
        mix = view[:, k1 * n_block, :]
        mix *= (weight * frac[:, None])[None]
        blocks += mix
        del mix
    # Overlap-add: the first N samples of each extended block tile the output
    # (shifted M left); the last 2M overlap the next block's first 2M.
    out = np.zeros((c, (n_b + 1) * n_block))
    out[:, : n_b * n_block].reshape(c, n_b, n_block)[:] = blocks[:, :, :n_block]
    out[:, n_block:].reshape(c, n_b, n_block)[:, :, : ext - n_block] += blocks[:, :, n_block:]
    del blocks
    # out[i] is warped-axis sample i − M; the output grid is 0 … n_b·N − 1.
    return np.asarray(out[:, m : m + n_b * n_block] @ warp_out)


def lct_dilate(
    data: object, *, n_frames_out: int, period_frames: float, loop: bool = False
) -> np.ndarray:
    """LCT dilation of bare signals (steps 3-6 of the module docstring).

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)], continuous signals
        (unwrapped, trend removed: see :func:`retime`)
    n_frames_out : int ≥ 1
    period_frames : float, the fundamental period shared by all channels
    loop : bool, circular output (see the module docstring)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames_out)]

    Raises
    ------
    ParameterError when the clip holds fewer than about 1.5 cycles (no
    interior block to replicate).
    """
    x = np.asarray(data, dtype=np.float64)
    if x.ndim != 2:
        raise ParameterError(f"data must have shape (n_channels, n_frames), got {x.shape}",
                             parameter="data")
    p = _number(period_frames, "period_frames")
    plan = _plan(x.shape[1], int(n_frames_out), p, loop=loop)
    if plan is None:
        raise ParameterError(
            f"a clip of {x.shape[1]} frames is too short for LCT dilation with a period of "
            f"{p:.4g} frames (needs about 1.5 cycles)", parameter="period_frames")
    return _run_lct(x, plan)


def _run_lct(x: np.ndarray, plan: _Plan) -> np.ndarray:
    lct = LappedCosineTransform(plan.block_length, window="sine")
    n_block = plan.block_length
    if plan.warp_frames is None:
        warp_in = _cubic_matrix(x.shape[1], np.arange(plan.n_warped) / plan.warp_ratio)
    else:
        warp_in = _cubic_matrix(x.shape[1], np.interp(
            np.arange(plan.n_warped, dtype=np.float64), plan.warp_frames,
            np.arange(x.shape[1], dtype=np.float64)))
    n_out = plan.sample_at.size
    if plan.circular:
        n_k = plan.positions.size
        span = n_k * n_block
        at = 2 * n_block + plan.offset + np.arange(n_out) * (span / n_out)
        warp_out = _cubic_matrix((n_k + 4) * n_block, at)
    else:
        n_blocks_out = plan.positions.size
        warp_out = _cubic_matrix(n_blocks_out * n_block, plan.sample_at)
    out = np.empty((x.shape[0], n_out))
    chunk = _chunk_channels(max(n_out, x.shape[1]))
    for start in range(0, x.shape[0], chunk):
        stop = min(start + chunk, x.shape[0])
        if plan.circular:
            out[start:stop] = _dilate_chunk(x[start:stop], plan, lct, warp_in, warp_out)
        else:
            out[start:stop] = _overlap_add_chunk(x[start:stop], plan, lct.bell, warp_in,
                                                 warp_out)
    return out


def _chunk_channels(n_frames: int) -> int:
    """Channels per chunk: a short clip in one go (few numpy calls), a long one in
    slices of about 120 000 samples (temporaries stay a fraction of the input)."""
    return max(_CHUNK_CHANNELS, 120_000 // max(n_frames, 1))


def _border_frames(plan: _Plan, n_out: int) -> np.ndarray:
    """Output frames (step indices) within 2 frames of an LCT block border."""
    n_blocks = plan.positions.size
    borders_v = np.arange(1, n_blocks + (1 if plan.circular else 0)) * plan.block_length - 0.5
    if plan.circular:
        span = n_blocks * plan.block_length
        frames = ((borders_v - plan.offset) % span) * (n_out / span)
    else:
        frames = np.interp(borders_v, plan.sample_at, np.arange(n_out, dtype=np.float64))
    idx = np.unique(np.round(frames[:, None] + np.arange(-2, 3)[None, :]).astype(np.intp))
    return idx[(idx >= 0) & (idx < n_out - 1)]


# ---------------------------------------------------------------------------
# quality
# ---------------------------------------------------------------------------
def _measure(x: np.ndarray, y: np.ndarray, plan: _Plan | None, loop: bool,
             y_period: int | None = None) -> RetimeQuality:
    """Cheap figures of the output, computed over channel chunks (bounded memory).

    ``y_period``: the output is exactly periodic with this many frames
    (``y[:, t + P] == y[:, t]``: a one-cycle clip laid end to end). Its steps,
    second differences and range then repeat with the same period, so their
    maxima are taken over its first ``P + 2`` frames (the same values), and
    Welch transforms each distinct segment once. Checked here (one comparison
    of the output with itself shifted by P): an output that is not periodic
    after all is measured plainly.
    """
    if y_period is not None and (y_period < 1 or (y.shape[1] > y_period and not np.equal(
            y[:, y_period:], y[:, : y.shape[1] - y_period]).all())):
        y_period = None
    # The input's range per channel, once: the flat test (np.ptp), the largest
    # |value| (max(|min|, |max|), the same number as np.abs(x).max) and the
    # overshoot's bounds all come from it; and so does the flat threshold of
    # every ratio below (quality._ratio's, _FLAT · (largest |value| + 1)).
    x_lo, x_hi = np.minimum.reduce(x, axis=1), np.maximum.reduce(x, axis=1)
    floor = np.maximum(np.abs(x_lo), np.abs(x_hi))
    floor += 1.0
    floor *= _q._FLAT
    moving = (x_hi - x_lo) > floor
    ok = moving.nonzero()[0]  # np.flatnonzero without its wrapper
    if ok.size == 0:
        ok = np.arange(x.shape[0])
    n_x, n_y = x.shape[1], y.shape[1]
    budget = max(8, _MEASURE_SAMPLES // max(n_y, 1))
    if ok.size > budget:
        # A long clip: an evenly spread subset of the channels (the report runs
        # on every call); the figures' "n" says how many were measured.
        ok = ok[np.round(np.linspace(0, ok.size - 1, budget)).astype(np.intp)]
    borders = _border_frames(plan, n_y) if plan is not None and n_y > 2 else None
    spectra = min(n_x, n_y) >= 4
    names = ["jump", "acc", "jump_b", "acc_b", "over", "dist", "seam_step", "seam_vel"]
    parts: dict[str, list[np.ndarray]] = {k: [] for k in names}
    power_x: list[np.ndarray] = []
    power_y: list[np.ndarray] = []
    seg = min(n_x, n_y, 256)
    chunk = _chunk_channels(max(n_x, n_y))
    for lo in range(0, ok.size, chunk):
        rows = ok[lo : lo + chunk]
        sel = _row_selector(rows)  # a view when contiguous (read only here)
        xs, ys = x[sel], y[sel]
        # The frames whose steps, second differences and range are the whole output's.
        yc = ys[:, : y_period + 2] if y_period and borders is None and n_y >= y_period + 2 else ys
        # The ratios of quality.jump_ratio / acceleration_ratio, with each
        # difference taken once (this runs on every call), as np.diff's
        # subtractions without its wrapper.
        flat_at = floor[sel]
        dx = xs[:, 1:] - xs[:, :-1]
        dy = yc[:, 1:] - yc[:, :-1]
        d2x = dx[:, 1:] - dx[:, :-1]
        d2y = dy[:, 1:] - dy[:, :-1]
        for d in (dx, dy, d2x, d2y):
            np.abs(d, out=d)
        step_x, acc_x = _row_max(dx), _row_max(d2x)
        parts["jump"].append(_q._ratio_over(_row_max(dy), step_x, flat_at))
        parts["acc"].append(_q._ratio_over(_row_max(d2y), acc_x, flat_at))
        if borders is not None:
            b1 = borders[borders < dy.shape[1]]
            b2 = borders[borders < d2y.shape[1]]
            parts["jump_b"].append(_q._ratio_over(_row_max(dy[:, b1]), step_x, flat_at))
            parts["acc_b"].append(_q._ratio_over(_row_max(d2y[:, b2]), acc_x, flat_at))
        del dx, dy, d2x, d2y
        parts["over"].append(_q._overshoot_of_range(x_lo[sel], x_hi[sel], yc, flat_at))
        if spectra:
            # At most 32 Welch segments: the report runs on every call.
            # One batched FFT over the segments of both (the same values).
            px, py = _q.welch_power_pair(xs, ys, nperseg=seg, max_segments=32, y_period=y_period)
            parts["dist"].append(_q._distance_from_power(xs, px, py, moving=moving[sel]))
            power_x.append(px)
            power_y.append(py)
        if loop and n_y >= 3:
            seam = _q.loop_seam(ys)
            parts["seam_step"].append(seam.step_ratio)
            parts["seam_vel"].append(seam.velocity_change_ratio)

    def cat(key: str) -> np.ndarray:
        return _joined(parts[key]) if parts[key] else np.full(1, np.nan)

    if n_x >= 8 and n_y >= 8:
        energy = _row_variance(x[_row_selector(ok)])
        top = ok[np.argsort(energy)[::-1][:_PERIOD_CHECK_CHANNELS]]
        # YIN on a centred window of the same length in both (at least 1024
        # frames, or six cycles): the estimate needs a few cycles, not all of a
        # long clip, and the centre of the output is retimed content, not the
        # verbatim start.
        width = min(n_x, n_y)
        if plan is not None:
            width = min(width, max(1024, int(6 * plan.block_length / plan.warp_ratio)))
        ax, ay = (n_x - width) // 2, (n_y - width) // 2
        period_change = _q.period_error(x[top, ax : ax + width], y[top, ay : ay + width])
    else:
        period_change = np.full(1, np.nan)
    npss = (_q._npss_from_power(_joined(power_x), _joined(power_y))
            if power_x else float("nan"))
    return RetimeQuality(
        period_change=_stats(period_change),
        jump_ratio=_stats(cat("jump")),
        acceleration_ratio=_stats(cat("acc")),
        jump_ratio_at_borders=None if borders is None else _stats(cat("jump_b")),
        acceleration_ratio_at_borders=None if borders is None else _stats(cat("acc_b")),
        seam_step_ratio=_stats(cat("seam_step")) if loop else None,
        seam_velocity_change_ratio=_stats(cat("seam_vel")) if loop else None,
        overshoot=_stats(cat("over")),
        spectral_distance=_stats(cat("dist")),
        npss=npss,
    )


def _row_max(a: np.ndarray) -> np.ndarray:
    """The largest value of each row (0 for rows without values: no step, no jump)."""
    return np.maximum.reduce(a, axis=1) if a.shape[1] else np.zeros(a.shape[0])


def _row_variance(a: np.ndarray) -> np.ndarray:
    """``a.var(axis=1)``, by its own arithmetic (the mean as a sum / count, the
    squared deviations summed / count) without np.var's wrapper: the same
    numbers, so the energy ranking picks the same channels."""
    n = a.shape[1]
    mean = np.add.reduce(a, axis=1, keepdims=True)
    mean /= n
    dev = a - mean
    np.multiply(dev, dev, out=dev)
    out = np.add.reduce(dev, axis=1)
    out /= n
    return out


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """The chunks' values as one array (a short clip has one chunk: no copy)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


# ---------------------------------------------------------------------------
# the entry point
# ---------------------------------------------------------------------------
def _detect(x: np.ndarray, fps: float, names: tuple[str, ...] | None,
            groups: Mapping[str, Sequence[str]] | None) -> CycleAnalysis | None:
    n = x.shape[1]
    if n < 8:
        return None
    # A long clip is analysed at a lower frame rate: a cycle still spans many
    # samples, the refinement over many cycles keeps the period sub-frame, and
    # the autocorrelation's FFTs (and memory) shrink by the same step.
    step = 1
    while n // (2 * step) >= _DETECT_FRAMES:
        step *= 2
    analysis = detect_cycles(x[:, ::step] if step > 1 else x, fps=fps / step, channels=names,
                             groups=groups, track=False, per_channel=False)
    if step == 1:
        return analysis
    groups_full = {name: replace(g, period_frames=g.period_frames * step)
                   for name, g in analysis.groups.items()}
    return replace(analysis, period_frames=analysis.period_frames * step, fps=fps, n_frames=n,
                   groups=groups_full)


def _detect_pace(x: np.ndarray, fps: float, names: tuple[str, ...] | None,
                 period_frames: float) -> np.ndarray | None:
    """Local periods [shape=(n_frames,)] from detect_cycles' period track, or None."""
    n = x.shape[1]
    step = 1
    while n // (2 * step) >= _DETECT_FRAMES:
        step *= 2
    analysis = detect_cycles(x[:, ::step] if step > 1 else x, fps=fps / step, channels=names,
                             track=True, per_channel=False,
                             track_window_frames=max(8, int(round(3.5 * period_frames / step))))
    if step > 1:
        analysis = replace(analysis, track=tuple(
            replace(p, frame=p.frame * step, period_frames=p.period_frames * step)
            for p in analysis.track))
    return _pace_warp(analysis, n, period_frames)


def _row_selector(rows: np.ndarray) -> np.ndarray | slice:
    """``rows`` (sorted indices) as a slice when they are contiguous (a view,
    no gather: a skeleton's rotation rows usually are), else as they are."""
    if rows.size and int(rows[-1]) - int(rows[0]) == rows.size - 1:
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _moving_position_joint(data: np.ndarray, names: tuple[str, ...]) -> str | None:
    for i, name in enumerate(names):
        joint, _, kind = name.rpartition(".")
        if kind.endswith("position") and np.ptp(data[i]) > 0:
            return joint
    return None


def retime(
    data_or_motion: object,
    *,
    fps: float | None = None,
    factor: float | None = None,
    frames: int | None = None,
    duration_s: float | None = None,
    method: str = "auto",
    loop: bool = False,
    groups: Mapping[str, Sequence[str]] | None = None,
    channels: Sequence[str] | None = None,
    measure: bool = True,
) -> RetimeResult:
    """Change the duration of a motion, keeping its cycle, envelope and start pose.

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)] or [shape=(n_frames,)]
    fps : float > 0, frames per second; required for an array (a Motion has its own)
    factor : float in [0.25, 8], output length / input length
        → ``n_frames_out = round(factor · n_frames)``
    frames : int, the output length in frames
    duration_s : float, the output length in seconds → ``round(duration_s · fps)``
        (exactly one of ``factor``, ``frames``, ``duration_s``; the implied
        factor must lie in [0.25, 8])
    method : {"auto", "lct", "reparam", "resample", "harmonic"} (module docstring)
    loop : bool, make the output loop seamlessly (same length)
    groups : mapping name → joint/channel names, passed to :func:`detect_cycles`
        (reported; the block length always comes from the whole skeleton)
    channels : sequence of str, channel names of an array input (enables the
        Euler unwrap/wrap on ``*rotation`` rows and the ROOT trend on the first
        joint's ``*position`` rows); a Motion brings its own
    measure : bool, measure the output (``report.quality``, see
        :class:`RetimeQuality`); False skips it (``report.quality`` is None),
        for a caller that retimes many clips and reads only the data

    Returns
    -------
    RetimeResult with ``.data`` [shape=(n_channels, n_frames_out)], ``.report``
    (:class:`RetimeReport`) and ``.motion`` (for a Motion input).

    Raises
    ------
    ParameterError for a bad factor/frames/duration_s/method/fps, or
    ``method="lct"`` on a clip without a cycle or too short for one.
    """
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}",
                             parameter="method")
    if not isinstance(loop, (bool, np.bool_)):
        raise ParameterError(f"loop must be true or false, got {loop!r}", parameter="loop")
    loop = bool(loop)
    raw, fps_v, names, motion = _coerce(data_or_motion, fps, channels)
    n_ch, n = raw.shape
    n_out = _output_frames(n, fps_v, factor, frames, duration_s)
    notes: list[str] = []

    # 1. continuous signals: unwrapped Euler, ROOT trend split off.
    rot_rows = rotation_rows(names) if names is not None else np.zeros(0, dtype=np.intp)
    rot_sel = _row_selector(rot_rows)
    x = raw
    if rot_rows.size and n > 1:
        # unwrap_rotations' values (np.unwrap, period 360°), with the rotation
        # rows found once per call (this runs on every request). Where no step
        # exceeds 180°, np.unwrap adds exactly nothing: skipped.
        sub = raw[rot_sel]
        steps = sub[:, 1:] - sub[:, :-1]  # np.diff's values, without its wrapper
        if np.abs(steps, out=steps).max() > 180.0:
            x = np.array(raw, dtype=np.float64, copy=True)
            x[rot_sel] = np.unwrap(sub, period=360.0, axis=-1)
    trend_rows = np.zeros(0, dtype=np.intp)
    trend_sel: np.ndarray | slice = trend_rows
    velocity: dict[str, float] = {}
    split = None
    if names is not None:
        split = (split_root_translation(motion) if motion is not None
                 else split_root_translation(raw, names, fps=fps_v))
        root = raw[_row_selector(split.rows)]  # a view when contiguous
        if split.rows.size == 0 or (np.maximum.reduce(root, axis=1)
                                    <= np.minimum.reduce(root, axis=1)).all():
            # A static ROOT above the moving hips (Bandai-Namco's joint_Root):
            # the trend belongs to the first joint whose position moves.
            mover = _moving_position_joint(raw, names)
            if mover is not None:
                split = (split_root_translation(motion, joints=[mover]) if motion is not None
                         else split_root_translation(raw, names, fps=fps_v, joints=[mover]))
        trend_rows = split.rows
        if trend_rows.size:
            x = x.copy() if x is raw else x
            trend_sel = _row_selector(trend_rows)  # a view when contiguous (x, y)
            x[trend_sel] -= split.trend[trend_sel]
            velocity = {names[i]: float(split.velocity_per_s[i]) for i in trend_rows}

    # 2. the fundamental cycle.
    analysis = _detect(x, fps_v, names, groups)
    period = float(analysis.period_frames) if analysis is not None else float("nan")
    confidence = float(analysis.confidence) if analysis is not None else 0.0
    cyclic = bool(analysis is not None and analysis.is_cyclic and math.isfinite(period))
    cycles_in = n / period if math.isfinite(period) and period > 0 else None
    # A clip that is itself one loopable cycle (detect_cycles' whole-clip seam,
    # a game's "run cycle, looping"): too short for an interior LCT block, and
    # none is needed: the dilation of a periodic clip replicates its one-cycle
    # packet, so whole cycles are laid end to end (loop mode: K = round(n_out/P)
    # of them on a circle sampled at n_out frames). By cycles2, for issue 3.
    seam_period = seam_cycles = None
    if (cyclic and method in ("auto", "lct") and analysis is not None
            and analysis.period_source == "seam" and analysis.seam is not None):
        # At the full frame rate (the analysis may have run decimated).
        seam_period = n - 1 if analysis.seam.convention == "first_equals_last" else n
        seam_cycles = max(1, int(round(n_out / seam_period)))
        period, plan, cycles_in = float(seam_period), None, n / seam_period
    else:
        # The LCT geometry (not needed for a cycle laid end to end: no blocks).
        plan = _plan(n, n_out, period, loop=loop) if cyclic else None

    chosen = method
    if seam_period is not None:
        chosen = "lct"
        reason = (f"one loopable cycle: the clip's end meets its start (period {seam_period} "
                  f"frames from the whole-clip seam, confidence {confidence:.2f}): "
                  + (f"{seam_cycles} whole cycles on the loop" if loop else
                     "whole cycles laid end to end (the LCT packet of a periodic clip, replicated)"))
    elif method == "auto":
        if not cyclic:
            chosen = "reparam"
            reason = (f"no reliable cycle (confidence {confidence:.2f} < {_CYCLIC_CONFIDENCE}): "
                      "smooth spline time reparametrization (ref. [6]); frequencies scale by "
                      f"1/{n_out / n:.4g}")
        elif plan is None:
            chosen = "reparam"
            reason = (f"cyclic (period {period:.2f} frames, confidence {confidence:.2f}) but the "
                      f"clip holds only {cycles_in:.2f} cycles; LCT dilation needs about 1.5: "
                      "smooth spline time reparametrization (ref. [6])")
        else:
            chosen = "lct"
            reason = (f"cyclic: period {period:.2f} frames, confidence {confidence:.2f}, "
                      f"{cycles_in:.2f} cycles: LCT dilation with one-cycle blocks")
    elif method == "lct":
        if not math.isfinite(period):
            raise ParameterError("method='lct' needs a cycle, and none was found in this clip",
                                 parameter="method")
        if plan is None:
            plan = _plan(n, n_out, period, loop=loop)
        if plan is None:
            raise ParameterError(
                f"method='lct': the clip holds {cycles_in:.2f} cycles of {period:.2f} frames; "
                "LCT dilation needs about 1.5", parameter="method")
        reason = "requested" + ("" if cyclic else
                                f" (the cycle is unreliable: confidence {confidence:.2f})")
    else:
        reason = "requested"

    # 3-6. the retime proper, on the continuous residual.
    seam_ramp = None
    if seam_period is not None:
        # A least-squares line through one cycle is tilted by the oscillation
        # (a root swaying sideways would drift away): the ROOT keeps the clip's
        # travel per cycle, D/P per frame, instead (added back after measuring).
        # Loop mode also closes the asset's own seam kink (spread over the cycle,
        # which may lift a small channel past its range by about one step); an
        # open retime plays the cycle as it is, kink and all, as a game would.
        cycle, drift = loop_cycle(x, seam_period, travel_rows=trend_rows, close_seam=loop,
                                    return_drift=True)
        if trend_rows.size:
            seam_ramp = drift[trend_rows, None] * (np.arange(n_out) / seam_period)[None, :]
            velocity = {names[i]: velocity[names[i]] + float(drift[i]) / seam_period * fps_v
                        for i in trend_rows}
        if loop and seam_cycles * seam_period > n_out:
            # Fewer frames than the cycles hold: the periodic cycle resampled in
            # the Fourier domain, harmonic h to output bin h·K, those at or above
            # the output's Nyquist dropped (a cubic would alias them).
            spectrum = np.fft.rfft(cycle, axis=1)
            top = min((seam_period - 1) // 2, -(-n_out // (2 * seam_cycles)) - 1)
            bins = np.zeros((cycle.shape[0], n_out // 2 + 1), dtype=np.complex128)
            bins[:, 0] = spectrum[:, 0]
            bins[:, seam_cycles * np.arange(1, top + 1)] = spectrum[:, 1 : top + 1]
            y = np.fft.irfft(bins * (n_out / seam_period), n=n_out, axis=1)
            notes.append(f"one-cycle loop compressed: harmonics above {top} of the cycle "
                         f"dropped ({n_out} frames for {seam_cycles} cycles of {seam_period})")
        elif loop:
            at = (np.arange(n_out) * (seam_cycles * seam_period / n_out)) % seam_period
            y = np.asarray(cycle @ _cubic_matrix(seam_period, at, circular=True))
        else:
            # cycle[:, arange(n_out) % P], by whole-cycle slices (no gather).
            y = np.empty((cycle.shape[0], n_out))
            for lo in range(0, n_out, seam_period):
                y[:, lo : lo + seam_period] = cycle[:, : min(seam_period, n_out - lo)]
    elif chosen == "lct":
        assert plan is not None
        if (not loop and cycles_in is not None and cycles_in >= _PACE_CYCLES
                and confidence < _PACE_MAX_CONFIDENCE):
            # A long clip the whole-clip period fits poorly: its pace may change.
            local = _detect_pace(x, fps_v, names, period)
            paced = _plan(n, n_out, period, loop=False, local_periods=local) \
                if local is not None else None
            if paced is not None:
                plan = paced
                notes.append(f"pace changes: variable-rate warp from the period track (local "
                             f"periods {local.min():.1f}–{local.max():.1f} frames), each local "
                             "cycle one block")
        y = _run_lct(x, plan)
    elif chosen == "reparam":
        plan = None
        y = reparametrize(x, n_frames_out=n_out, loop=loop)
    elif chosen == "resample":
        plan = None
        y = resample_linear(x, n_frames_out=n_out)
        if loop:
            y = close_loop(y)
            notes.append("resample: the loop seam is closed by bending the last quarter")
    else:  # harmonic
        plan = None
        from .harmonics import retime_harmonic

        y = np.array(retime_harmonic(
            x, fps=fps_v, n_frames_out=n_out,
            period_frames=period if math.isfinite(period) else None, loop=loop,
        ), dtype=np.float64)
    if plan is not None and plan.positions.size and not plan.circular and n_out > n:
        if np.any(plan.positions[2:] >= plan.interior) and plan.interior < plan.n_blocks_in - 1:
            notes.append("the last interior block is repeated at the end (its content holds the "
                         "clip's last cycle)")

    # An open one-cycle retime is that cycle laid end to end: exactly periodic.
    quality = _measure(x, y, plan, loop, y_period=seam_period if seam_period is not None and not loop
                       else None) if measure else None

    # 7. back to a motion.
    out = y
    if trend_rows.size and split is not None:
        out[trend_sel] += split.trend_frames(n_out)[trend_sel]
    if seam_ramp is not None:
        out[trend_sel] += seam_ramp
    if rot_rows.size:
        # wrap_rotations' formula, in place on the fresh output: into (-180, 180].
        if not out.flags.writeable or np.may_share_memory(out, raw):
            # Never wrap in place an input (a method may return it as is).
            out = np.array(out, dtype=np.float64, copy=True)
        r = out[rot_sel]  # a view when the rows are contiguous
        # The formula subtracts ±0 from values in [-179, 180] ((x − 180)/360
        # lies in (−1, 0], its ceiling is ±0): for an output already in range
        # (most: the input's angles, re-played) one pass, x + 0.0, gives the
        # same numbers (−0.0 becomes 0.0, as x − (−0.0) makes it). The margin
        # keeps clear of −180, where x − 180 may round to −360 and the formula
        # moves x to x + 360.
        if r.size and r.max() <= 180.0 and r.min() >= -179.0:
            r += 0.0
        else:
            turns = r - 180.0
            turns /= 360.0
            np.ceil(turns, out=turns)
            turns *= 360.0
            r -= turns
        out[rot_sel] = r
    out.setflags(write=False)
    loop_cycles = None
    loop_period = None
    if loop and plan is not None and plan.circular:
        loop_cycles = int(plan.positions.size)
        loop_period = n_out / loop_cycles
    elif loop and seam_cycles is not None:
        loop_cycles = seam_cycles
        loop_period = n_out / loop_cycles
    report = RetimeReport(
        method=chosen,
        method_requested=method,
        reason=reason,
        fps=fps_v,
        n_frames_in=n,
        n_frames_out=n_out,
        factor=n_out / n,
        duration_in_s=n / fps_v,
        duration_out_s=n_out / fps_v,
        period_frames=period if math.isfinite(period) else None,
        period_s=period / fps_v if math.isfinite(period) else None,
        cycle_confidence=confidence,
        is_cyclic=cyclic,
        cycles_in=cycles_in,
        block_length=plan.block_length if plan is not None else seam_period,
        warp_ratio=plan.warp_ratio if plan is not None else (
            None if seam_period is None else
            seam_cycles * seam_period / n_out if loop else 1.0),
        n_blocks_in=plan.n_blocks_in if plan is not None else (
            None if seam_period is None else 1),
        n_blocks_out=int(plan.positions.size) if plan is not None else (
            None if seam_period is None else
            seam_cycles if loop else -(-n_out // seam_period)),
        interior_blocks=plan.interior if plan is not None else (
            None if seam_period is None else 1),
        loop=loop,
        loop_cycles=loop_cycles,
        loop_period_frames=loop_period,
        root_velocity_per_s=velocity,
        quality=quality,
        notes=tuple(notes),
        group_cycles={} if analysis is None else {
            name: {"period_frames": _json(g.period_frames), "confidence": float(g.confidence)}
            for name, g in analysis.groups.items()},
    )
    new_motion = motion.with_data(out) if motion is not None else None
    return RetimeResult(data=out, report=report, motion=new_motion)
