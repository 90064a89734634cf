"""Retiming: change how long a motion lasts without changing what it is (paper §5.1).

:func:`retime` stretches or compresses a motion to an exact length. For a
cyclic motion, or a walker, it runs the paper's *cyclification* (§5.1.2); the
design, step by step, is in ``docs/retime.md``. The stages, one function each:

1. ``_continuous_signals`` — joint log maps about their mean rotation, the
   root as heading-frame velocity, height, tilt and turning rate
   (:mod:`motioncore.pose_signals`), other rows as scalars;
2. ``_decide`` — the whole-skeleton cycle ``P`` (:func:`detect_cycles`), stride
   marks where the pace changes (:mod:`motioncore.pace`), and the path;
3. one ``_run_<path>`` per path (:data:`PATHS`): ``overlap-add`` (one-cycle
   blocks on an axis where a cycle is ``N`` samples, dilated as Fig. 5 and
   overlap-added with the squared bell: the LCT inverse without its fold
   aliases), ``lct-coefficients`` (forward LCT, dilated coefficient image,
   inverse LCT), ``tile``, ``cycle-splice``, ``harmonic`` (eq. 3), ``reparam``,
   ``resample``; loop mode holds ``K = round(n_out / P)`` whole cycles on a circle;
4. ``_restore`` — heading and path integrated, Euler on the input's branch;
   then ``plant_feet`` (:mod:`motioncore.foot_contact`) for a skeleton;
5. ``_measure`` and ``_report`` — :class:`RetimeQuality`, and ``report.path``
   (what ran), ``reason`` (why), ``cadence`` (whether steps keep their duration).

factor 1 (open) returns the input. End segments that are not the motion (a
bind pose frame 0, a pose held after a jump: :mod:`motioncore.clip_ends`) are
kept as they were around the retimed motion (open), or left out (loop).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Callable, Collection, Iterator, Mapping, Sequence

import numpy as np
from scipy import ndimage, sparse

from . import quality as _q
from ._checks import motion_input
from .cycles import CycleAnalysis, default_joint_groups, detect_cycles, loop_cycle
from .cycle_seam import CYCLE_CLOSURE, cycle_closure, cycle_closures
from .foot_contact import FeetInput, analyse_feet, plant_feet
from .kinematics import Kinematics, chain_positions, find_feet, heading, hip_joints
from .errors import ParameterError
from .lct import LappedCosineTransform, fast_block_length
from .motion import Motion
from .reparam import fold_loop, loop_blend_frames, reparametrize, resample_linear
from .pace import seam_cost, seam_costs, seam_features, stride_marks, warp_from_marks
from . import phrase as _phrase
from .pose_signals import (PoseSignals, from_pose_signals, from_pose_signals_and_rotations, loop_on_first_branch,
                           root_path_end, to_pose_signals)
from .clip_ends import (ClipEnds, find_clip_ends, held_frames, best_splice, join_features, join_window,
                        placed_segment, signals_between)

__all__ = [
    "METHODS",
    "FACTOR_RANGE",
    "RetimeQuality",
    "RetimeReport",
    "RetimeResult",
    "PATHS",
    "RetimePlan",
    "prepare_retime",
    "retime",
    "has_cycle",
    "check_loop_length",
    "cycle_splice",
]

METHODS = ("auto", "lct", "lct-coefficients", "reparam", "resample", "harmonic")
#: Time-scale factors accepted (output length / input length).
FACTOR_RANGE = (0.25, 8.0)
# "auto" needs this confidence from detect_cycles to call a clip cyclic.
_CYCLIC_CONFIDENCE = 0.5
# Channels processed together: bounds the temporaries of a long clip
# (the benchmark's 96 × 7200 clip) to a fraction of the input's size.
_CHUNK_CHANNELS = 8
# Cycle detection decimates clips longer than twice this (see _detection_step),
_DETECT_FRAMES = 1024
# but never below this many samples a stride of the shortest gait, 0.4 s (a
# 40-Hz floor: what a plain subsample then aliases lies above 20 Hz, above
# human motion; a 40 000-frame walk at 4.6 samples a stride read no cycle).
_SHORTEST_STRIDE_S = 0.4
_STRIDE_SAMPLES = 16
# Pace warp (see _paced_plan): tried on open clips of at least this many cycles
# whose whole-clip cycle confidence is below this (a steady clip scores 0.99+,
# a 40 → 60-frame pace change 0.92).
_PACE_CYCLES = 6.0
_PACE_MAX_CONFIDENCE = 0.95
# The report measures about this many output samples at most (see _measure).
_MEASURE_SAMPLES = 250_000
# Report: YIN period check on at most this many channels (the most energetic),
# over a centred window of at least this many frames (or six cycles).
_PERIOD_CHECK_CHANNELS = 6
_PERIOD_WINDOW = 1024
# Report: Welch estimates over at most this many segments.
_WELCH_SEGMENTS = 32


def _json(v: float | None) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _plain(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _plain(v) if isinstance(v, Mapping) else
            (_json(v) if isinstance(v, float) else v) for k, v in d.items()}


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
    loop_source_frames : (first, last) or None, the input frames a loop plays
        (inclusive, the input's numbering; the whole clip where it plays it all);
        None open
    root_velocity_per_s : dict channel → velocity (units/s) of the ROOT trends kept
    group_cycles : dict group name → {"period_frames", "confidence"}: the groups
        passed to :func:`retime` (and ``"all"``), as :func:`detect_cycles` saw them
    quality : RetimeQuality, or None when ``retime(..., measure=False)``
    notes : tuple of str, anything worth knowing (a clamp, a fallback)
    path : str, the path that ran (:data:`PATHS`): ``"identity"`` (factor 1),
        ``"tile"`` (a one-cycle clip laid end to end), ``"overlap-add"`` (LCT
        dilation in the time domain, open or on a loop's circle),
        ``"lct-coefficients"`` (forward LCT, dilated image, inverse LCT),
        ``"cycle-splice"`` (a clip of
        1.05 cycles too short for one interior LCT block, up to about 1.6), ``"harmonic"``, ``"reparam"``, ``"resample"``; the
        ``block_length`` … ``interior_blocks`` geometry is given only for the
        two LCT paths
    cadence : str, whether the steps keep their duration, in a game developer's words
    root_motion : dict or None: the root joint, its mean forward / sideways
        speed (units/s, heading frame) and turning rate (deg/s) in the output,
        and ``per_cycle`` travel (forward, sideways, turn_deg) over one cycle
        (the loop's, in loop mode)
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
    path: str = ""
    cadence: str = ""
    root_motion: dict[str, Any] | None = None
    loop_source_frames: tuple[int, int] | None = None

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
            "path": self.path,
            "cadence": self.cadence,
            "root_motion": None if self.root_motion is None else _plain(self.root_motion),
            "loop_source_frames": None if self.loop_source_frames is None else list(self.loop_source_frames),
        }


@dataclass(frozen=True, eq=False)
class RetimeResult:
    """The retimed signal and how it was made.

    data : np.ndarray [shape=(n_channels, n_frames_out)], float64, read-only;
        Euler channels on the branch that follows the input's first frame
        (continuous: no 360° jumps) when channel names were known
    report : RetimeReport
    motion : Motion or None; for a Motion input, the same skeleton, channels
        and frame time with the new data
    ends : where ``data`` holds the clip's end segments, kept as the retime
        kept them (:class:`~motioncore.clip_ends.ClipEnds` over the output's
        frames: an open retime between them); None where it holds none (the
        clip has none, a loop leaves them out, bare rows are not scanned);
        ``"find"`` where the retime did not look (factor 1) or retimed them
        with the clip (the fallback). A frame-rate change of the output takes
        it as is (:func:`motioncore.frame_rate.plan_frame_rate`'s ``ends``).
    """

    data: np.ndarray
    report: RetimeReport
    motion: Motion | None = None
    ends: ClipEnds | None | str = "find"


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
    n_frames: int, fps: float, factor: object, frames: object, duration_s: object,
    *, loop: bool = False,
) -> int:
    """The output length in frames. Open, its factor must lie in FACTOR_RANGE;
    a loop is built of whole cycles, not of the clip, so only the upper bound
    holds for it (a 3 s stride loop of a 20 s take): whether its cycles fit
    at their own pace is checked once they are known (:func:`_check_short_loop`)."""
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
        if not (f <= hi and (f > 0 if loop else f >= lo)):
            raise ParameterError(f"factor must be in {f'(0, {hi}] for a loop' if loop else [lo, hi]}, "
                                 f"got {factor!r}", parameter="factor")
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
    if name != "factor" and not ((loop or lo - 1e-9 <= n_out / n_frames) and n_out / n_frames <= hi + 1e-9):
        raise ParameterError(
            f"{name}={shown!r} gives {n_out} frames for {n_frames}, a factor of "
            f"{n_out / n_frames:.4g}, outside [{lo}, {hi}]",
            parameter=name,
        )
    if loop and n_out < 2:
        raise ParameterError(f"{name}={shown!r} gives a loop of {n_out} frame (need ≥ 2)", parameter=name)
    return n_out


# A loop shorter than FACTOR_RANGE's lower bound of its clip is taken when its
# whole cycles play within this of the input's pace (the GUIDE's loop pace bar).
SHORT_LOOP_PACE = (0.8, 1.25)


class _ShortLoop(ParameterError):
    """:func:`_check_short_loop`'s refusal (``parameter="loop"``), kept in its
    parts so that a retime of the motion between a clip's end segments can
    tell it in the whole clip's frames (:meth:`told_in`)."""

    def __init__(self, n_out: int, fps: float, n: int, why: str,
                 ends: ClipEnds | None = None) -> None:
        self.parts, self.ends = (n_out, fps, n, why), ends
        looped = f"the {n} frames of motion it loops"
        if ends is not None:
            looped += (f" (frames {ends.first}…{ends.stop - 1} of the clip's {ends.n_frames}, "
                       f"where a loop leaves out the end segments: {'; '.join(ends.segments())})")
        super().__init__(f"a loop of {n_out} frames ({n_out / fps:.3g} s) is shorter than "
                         f"{FACTOR_RANGE[0]:g}× {looped}, which a loop may be when its whole "
                         f"cycles keep the input's pace; {why}", parameter="loop")

    def told_in(self, ends: ClipEnds) -> "_ShortLoop":
        """The same refusal, its frames those between ``ends`` of the whole clip."""
        return _ShortLoop(*self.parts, ends=ends)

    def __reduce__(self) -> tuple[Any, ...]:  # a worker process's refusal, unpickled whole
        return (_ShortLoop, (*self.parts, self.ends))


def _check_short_loop(d: "_Decision", n: int, n_out: int, fps: float) -> None:
    """Refuse a loop below FACTOR_RANGE whose cycles would not keep the input's
    cadence: a cadence-changing method, no cycle, or a pace (whole cycles ×
    period / n_out, :func:`_rate_scale`) outside SHORT_LOOP_PACE (:class:`_ShortLoop`)."""
    if d.path in _CADENCE_CHANGING or not math.isfinite(d.period) or d.period <= 0:
        raise _ShortLoop(n_out, fps, n, f"here the {d.path} path changes the cadence (no cycle "
                         f"to loop: {d.reason})")
    if d.path == "harmonic" and d.harmonic_layout is None and d.source is not None:
        d = replace(d, harmonic_layout=_harmonic_loop_layout(d, n_out, fps))
    pace = _rate_scale(d, n, n_out, True)
    p_lo, p_hi = SHORT_LOOP_PACE
    if not p_lo <= pace <= p_hi:
        period = float(d.seam_period) if d.seam_period is not None else d.period
        period = _played_period(d, True) or period
        fits = ", ".join(f"{k * period / fps:.3g} s" for k in range(1, 4))
        k = 0 if d.stride is None or d.plan is None else int(d.plan.positions.size)
        cycle = (f"the {k} cycles it would play (of the stretch it loops) last {period:.1f} frames "
                 f"({period / fps:.3g} s) on average" if k > 1 else
                 f"its cycle is {period:.1f} frames ({period / fps:.3g} s)")
        raise _ShortLoop(n_out, fps, n, (
            f"{cycle}, so it would play its "
            f"steps at {pace:.2f}× the input's pace, outside [{p_lo:g}, {p_hi:g}]: ask for about a "
            f"whole number of cycles ({fits}, …)"))


def _coerce(
    data_or_motion: object, fps: object, channels: Sequence[str] | None
) -> tuple[np.ndarray, float, tuple[str, ...] | None, Motion | None]:
    """:func:`motioncore._checks.motion_input`, and the Motion itself (or None):
    its skeleton and frame time go back on the result."""
    raw, fps_v, names = motion_input(data_or_motion, fps, channels)
    return raw, fps_v, names, data_or_motion if isinstance(data_or_motion, Motion) else None


# ---------------------------------------------------------------------------
# LCT dilation
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """The geometry of one LCT dilation (docs/retime.md, steps 3-6)."""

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
    # whose pace changes: stride marks, see _paced_plan); None: u = warp_ratio · t.
    warp_frames: np.ndarray | None = None
    # Open blocks each at its own cadence (_open_plan_own_cadence): where two
    # blocks that were not neighbours meet, the fade is short (_JUMP_FADE).
    short_jumps: bool = False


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
    weights, taps = _cubic_taps(n, positions, circular=circular)
    cols = np.repeat(np.arange(positions.size), 4)
    # Duplicate (row, col) pairs at the clamped edges are summed by the conversion.
    return sparse.csr_matrix((weights.ravel(), (taps.ravel(), cols)), shape=(n, positions.size))


def _cubic_taps(n: int, positions: np.ndarray, *, circular: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_cubic_matrix`'s weights and input frames, four per position
    [shape=(m, 4)] each, the frames ascending within a row except across a
    circular wrap."""
    if circular:
        base = np.floor(positions).astype(np.intp)
    else:
        positions = np.clip(positions, 0.0, n - 1.0)
        base = np.minimum(np.floor(positions).astype(np.intp), max(n - 2, 0))
    weights = np.stack(_keys_weights(positions - base), axis=1)  # (m, 4)
    taps = base[:, None] + np.arange(-1, 3)[None, :]
    return weights, taps % n if circular else np.clip(taps, 0, n - 1)


def _cubic_rows(n: int, positions: np.ndarray) -> sparse.csr_matrix:
    """``_cubic_matrix(n, positions).T`` (not circular), frames first: ``M @ x``
    samples x [shape=(n, c)] at ``positions``. Built as CSR directly (four
    entries a row, no conversion: 0.1 ms less a matrix on a warm retime), the
    same products bit for bit: each row's frames ascend, as the transpose's
    do, and where a tap is clamped onto its neighbour (a position in the first
    or last frame interval) its weight is added to the neighbour's and a zero
    left in its place, the sum the conversion makes."""
    if n < 2:
        return sparse.csr_matrix(_cubic_matrix(n, positions).T)
    weights, taps = _cubic_taps(n, positions)
    low, high = taps[:, 0] == taps[:, 1], taps[:, 3] == taps[:, 2]
    weights[low, 1] += weights[low, 0]
    weights[low, 0] = 0.0
    weights[high, 2] += weights[high, 3]
    weights[high, 3] = 0.0
    return sparse.csr_matrix((weights.ravel(), taps.ravel(), np.arange(0, taps.size + 1, 4)),
                             shape=(positions.size, n))


def _plan(n_frames: int, n_out: int, period_frames: float, *, loop: bool,
          marks: np.ndarray | None = None, nearest: bool = False,
          compression: "_Compression | None" = None) -> _Plan | None:
    """Block geometry, or None when the clip is too short for one interior block.

    ``marks``: the frames where successive cycles start at the same phase
    (:func:`motioncore.pace.stride_marks`), for a variable-rate warp that
    gives every cycle ``N`` samples, ``u(marks[k]) = u(marks[0]) + k·N``
    (docs/retime.md, step 3): every block border falls at the same phase.
    ``nearest``: each output block takes the nearest source block instead of
    a linear mix of the two nearest (a skeleton's poses). ``compression``:
    what a compression's choice of blocks is judged by (the root's speed and
    turning, the feet across a fade: :func:`_compression_choices`).

    The steps: the warped axis (:func:`_warped_axis`), the grid's offset
    (:func:`_grid_offset`), the interior blocks, then the output blocks of a
    loop (:func:`_loop_plan`) or of an open clip (:func:`_open_plan`).
    """
    if not math.isfinite(period_frames) or period_frames < 2:
        return None
    n_block, r, warp_frames, n_warped = _warped_axis(n_frames, period_frames, marks)
    half = n_block // 2
    q = _grid_offset(n_warped, n_block, loop=loop, compressing=n_out < n_frames)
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
    geometry = _Plan(n_block, r, q, n_warped, n_blocks_in, interior, np.zeros(0), loop,
                     np.zeros(0), warp_frames)
    if loop:
        return _loop_plan(geometry, n_frames, n_out, period_frames, first, nearest)
    return _open_plan(geometry, n_frames, n_out, first, nearest, compression)


def _warped_axis(n_frames: int, period_frames: float, marks: np.ndarray | None
                 ) -> tuple[int, float, np.ndarray | None, int]:
    """(N, r, u at each frame or None for u = r·t, warped samples of the clip)."""
    longest = period_frames if marks is None else float(np.diff(marks).max())
    # An 11-smooth block length: scipy's DCT-IV of a length with a large prime
    # factor (97, 151...) runs an O(N²) pass; the warp absorbs the difference.
    n_block = fast_block_length(int(math.ceil(longest - 1e-9)))
    r = n_block / period_frames
    if marks is None:
        return n_block, r, None, int(math.floor((n_frames - 1) * r + 1e-9)) + 1
    warp_frames = warp_from_marks(marks, n_frames, n_block)
    return n_block, r, warp_frames, int(math.floor(warp_frames[-1] + 1e-9)) + 1


def _grid_offset(n_warped: int, n_block: int, *, loop: bool, compressing: bool) -> int:
    """q, the warped samples of mirror padding in front of the first frame."""
    half = n_block // 2
    if loop:
        # The loop's first frame sits mid-block, where the folds give the
        # neighbouring block (the loop's end) no weight: it shows the start
        # phase of the first interior block (the start pose, one cycle on).
        return half
    # Shift the grid so the last interior block's fold ends on the last sample.
    q = (half - n_warped) % n_block
    if compressing and q >= n_block - half:
        # A compression reaches the clip's end anyway; what matters is that
        # the first frame sits in block 0's unfaded part, so output block 1
        # may already take a later source block (see _open_plan).
        q -= n_block - half
    return q


def _loop_plan(g: _Plan, n_frames: int, n_out: int, period_frames: float, first: int,
               nearest: bool) -> _Plan:
    """K = round(n_out / P) blocks on a circle, each the source block at its
    share of the clip; the n_out frames sample the circle uniformly."""
    n_block, q = g.block_length, g.offset
    k_cycles = max(1, int(round(n_out / period_frames)))
    j = np.arange(k_cycles, dtype=np.float64)
    span = k_cycles * n_block
    # Output frame i sits at v = q + i·span/n_out on the circle; it shows the
    # source time i/s, i.e. source sample u = q + (i/s)·r.
    length = n_frames * g.warp_ratio if g.warp_frames is None else float(g.warp_frames[-1])
    u_centre = q + ((j + 0.5) * n_block - q) * length / span
    positions = np.clip(u_centre / n_block - 0.5, first, g.interior)
    if nearest:  # (pose novelty of the loops: circle walk x2 1.11 → 0.58, PFNN walk 0.61 → 0.12)
        positions = np.round(positions)
    sample_at = (q + np.arange(n_out) * (span / n_out)) % span
    return replace(g, positions=positions, circular=True, sample_at=sample_at)


def _open_plan(g: _Plan, n_frames: int, n_out: int, first: int, nearest: bool,
               compression: "_Compression | None" = None) -> _Plan:
    """The output frames' warped coordinates and each output block's source block."""
    n_block, q, r, warp_frames = g.block_length, g.offset, g.warp_ratio, g.warp_frames
    if warp_frames is not None and nearest:
        return _open_plan_own_cadence(g, n_frames, n_out, first, compression)
    half = n_block // 2
    s = n_out / n_frames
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
    positions = np.clip(raw, first, g.interior)
    if nearest:
        # Whole blocks only: a mix of two cycles at one phase is a pose the input
        # never had (pose novelty 0.45 → 0.05 on the PFNN walk ×2), though it
        # stretches an envelope in steps of a cycle rather than smoothly.
        positions = np.round(positions)
    positions[0] = 0.0
    # Output block 1 is source block 1 (consecutive to block 0: exact) unless a
    # compression (s < 1) already points it further on and the first frame
    # (sample q) lies before block 0's fade-out — then it takes that block, so
    # the start is not held back by a block (open clips are overlap-added
    # without fold aliases, any block may follow block 0).
    if raw[1] <= 1.0 or q >= n_block - half:
        positions[1] = 1.0
    return replace(g, positions=positions, circular=False, sample_at=sample_at)


# A pace warp is built only when the track's periods spread at least this much
# (relative), and each track point needs this confidence to count.
_PACE_SPREAD = 0.04
_PACE_CONFIDENCE = 0.5


def _pace_warp(analysis: CycleAnalysis, n_frames: int, period_frames: float
               ) -> np.ndarray | None:
    """The local period at each frame from the period track, or None (steady pace):
    the walks test's "a period track that holds" (the warp is built from
    stride marks, :mod:`motioncore.pace`).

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
    resample_in: sparse.csr_matrix, resample_out: sparse.csr_matrix,
) -> np.ndarray:
    """LCT dilation of x [shape=(c, n_frames)] → [shape=(n_out, c)] (frames first) by ``plan``.

    ``resample_in`` (frames first, see :func:`_run_lct`) gives the padded warped
    axis; the LCT takes it from its mirror padding on (sample ``M`` on)."""
    n_block, m = plan.block_length, lct.half_overlap
    # Mirror padding (about the first frame) in front: it lives in block 0,
    # whose left border the LCT does not fold, and is cut away at the end.
    warped = (resample_in @ np.ascontiguousarray(x.T))[m : m + plan.offset + plan.n_warped]
    coeffs = lct.forward(warped.T)  # (c, n_blocks_in, N)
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
    return resample_out @ np.ascontiguousarray(signal.T)


@dataclass(frozen=True, eq=False)
class _OverlapWeights:
    """What :func:`_overlap_add_chunk` reads of the plan, the same for every
    chunk of channels (built once per dilation): output block j takes source
    blocks ``k0[j]`` and ``k1[j]`` weighted by ``w0[j]`` and ``w1[j]``
    [shape=(n_blocks, N + 2M)] (None: no block is mixed)."""

    half_overlap: int
    k0: np.ndarray
    k1: np.ndarray
    w0: np.ndarray
    w1: np.ndarray | None


def _overlap_weights(plan: _Plan, bell: np.ndarray) -> _OverlapWeights:
    """The squared bell's rise and fall on every extended block (block 0 not
    faded in, the last not faded out), times each block's mixing fraction."""
    n_block = plan.block_length
    m = bell.size // 2
    p = plan.positions
    k0 = np.floor(p).astype(np.intp)
    frac = p - k0
    k1 = np.where(frac > 0, np.minimum(k0 + 1, plan.interior), k0)
    ext = n_block + 2 * m
    weight = np.ones((p.size, ext))
    rise, fall = bell * bell, bell[::-1] * bell[::-1]
    weight[1:, : 2 * m] = rise
    weight[:-1, ext - 2 * m :] = fall
    weight[0, :m] = 0.0  # before the clip's first sample
    if plan.short_jumps:
        _short_jump_fades(weight, p, n_block, m)
    w0 = weight * (1.0 - frac)[:, None]
    w1 = weight * frac[:, None] if np.any(frac > 0) else None
    return _OverlapWeights(m, k0, k1, w0, w1)


def _overlap_add_chunk(
    x: np.ndarray, plan: _Plan, weights: _OverlapWeights,
    resample_in: sparse.csr_matrix, resample_out: sparse.csr_matrix,
) -> np.ndarray:
    """The dilated image's inverse, with the folds' aliasing made to cancel (open clips).

    x [shape=(c, n_frames)] → [shape=(n_out, c)] (frames first). The LCT inverse of a block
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

    Frames first (time on the first axis, channels last): scipy's sparse
    products then read and write C-contiguous arrays without copies, and a
    block of every channel is one contiguous slice.
    """
    n_block = plan.block_length
    m = weights.half_overlap
    # z[k·N … k·N + N + 2M) is the extended block k (M samples in front of the
    # mirror padding, so block 0's unused left ramp has something to read).
    z = resample_in @ np.ascontiguousarray(x.T)  # (n_padded, c)
    c = z.shape[1]
    zb = z[: z.shape[0] // n_block * n_block].reshape(-1, n_block, c)
    k0, k1, w0, w1 = weights.k0, weights.k1, weights.w0, weights.w1
    n_b = k0.size
    mixed = w1 is not None
    # Overlap-add: block j's first N samples land on output block j, its last 2M
    # on the first 2M of block j + 1 (the output is shifted M left). The block
    # indices are in range (mode="clip" only spares np.take a buffer for ``out``).
    out = np.empty((n_b + 1, n_block, c))
    out[n_b] = 0.0
    head = out[:n_b]
    np.take(zb, k0, axis=0, out=head, mode="clip")
    head *= w0[:, :n_block, None]
    if mixed:
        head += np.take(zb, k1, axis=0) * w1[:, :n_block, None]
    tail = np.take(zb[:, : 2 * m], k0 + 1, axis=0)
    tail *= w0[:, n_block:, None]
    if mixed:
        tail += np.take(zb[:, : 2 * m], k1 + 1, axis=0) * w1[:, n_block:, None]
    del z, zb  # (peak memory: the warped chunk is read)
    out[1:, : 2 * m] += tail
    del tail
    # out[i] is warped-axis sample i − M; the output grid is 0 … n_b·N − 1.
    return resample_out @ out.reshape(-1, c)[m : m + n_b * n_block]


# Where two blocks that were not neighbours in the source meet (a pace warp's
# picks and repeats), the cross-fade spans this share of the bell's overlap,
# about the block border: a long fade plays a skipped cycle's end and the next
# one's start over each other (root speed −3% at ×2 on the PFNN run).
_JUMP_FADE = 0.75


def _short_jump_fades(weight: np.ndarray, positions: np.ndarray, n_block: int, m: int) -> None:
    """Shorten (in place) the fades of ``weight`` [shape=(n_blocks, N + 2M)]
    where output blocks ``j`` and ``j + 1`` show source blocks that are not
    consecutive: a squared-sine ramp over ``2·_JUMP_FADE·M`` samples about the
    border, the two weights still summing to one."""
    jumps = np.flatnonzero(np.diff(positions) != 1.0)
    half = max(1, int(round(_JUMP_FADE * m)))
    if jumps.size == 0 or half >= m:
        return
    t = np.arange(2 * m, dtype=np.float64)
    ramp = np.clip((t - (m - half) + 0.5) / (2 * half), 0.0, 1.0)
    rise = np.sin(0.5 * np.pi * ramp) ** 2
    weight[jumps, n_block:] = 1.0 - rise
    weight[jumps + 1, : 2 * m] = rise


def _run_lct(x: np.ndarray, plan: _Plan, *, coefficients: bool = False) -> np.ndarray:
    """The dilation by ``plan``: open clips by overlap-add (no fold aliases), or,
    with ``coefficients`` (and always for a loop), forward LCT → dilated image →
    inverse LCT (the paper's Fig. 5)."""
    lct = LappedCosineTransform(plan.block_length, window="sine")
    n_block, q, m = plan.block_length, plan.offset, lct.half_overlap
    if plan.warp_frames is None:
        at = np.arange(plan.n_warped) / plan.warp_ratio
    else:
        at = np.interp(np.arange(plan.n_warped, dtype=np.float64), plan.warp_frames,
                       np.arange(x.shape[1], dtype=np.float64))
    # The warped axis padded in front: M copies of its first sample, then its
    # mirror about the first sample (q of them), and behind up to whole blocks
    # past the last one read (the edge repeated; no weight reaches it).
    n_padded = (-(-(m + q + plan.n_warped) // n_block) + 2) * n_block
    behind = np.full(n_padded - (m + q + plan.n_warped), at[-1])
    # Frames first: (n_out, n) matrices times (n, c) chunks, C-contiguous both.
    resample_in = _cubic_rows(x.shape[1], np.concatenate([np.full(m, at[0]), at[q:0:-1], at, behind]))
    n_out = plan.sample_at.size
    if plan.circular:
        n_k = plan.positions.size
        span = n_k * n_block
        at_out = 2 * n_block + plan.offset + np.arange(n_out) * (span / n_out)
        resample_out = _cubic_rows((n_k + 4) * n_block, at_out)
    else:
        n_blocks_out = plan.positions.size
        resample_out = _cubic_rows(n_blocks_out * n_block, plan.sample_at)
    # A row that is 0 throughout (a still joint's log map) dilates to 0 exactly
    # (every output sample is a sum of products with its samples, into a +0):
    # only the others are computed (the CMU walk: 74 of 96 rows).
    live = np.flatnonzero(x.any(axis=1))
    rows = None if live.size == x.shape[0] else live
    out = np.empty((x.shape[0], n_out)) if rows is None else np.zeros((x.shape[0], n_out))
    chunk = _chunk_channels(max(n_out, x.shape[1]))
    weights = None if plan.circular or coefficients else _overlap_weights(plan, lct.bell)
    for start in range(0, live.size, chunk):
        stop = min(start + chunk, live.size)
        sel = slice(start, stop) if rows is None else rows[start:stop]
        if plan.circular or coefficients:
            part = _dilate_chunk(x[sel], plan, lct, resample_in, resample_out)
        else:
            part = _overlap_add_chunk(x[sel], plan, weights, resample_in, resample_out)
        _copy_transposed(out, sel, part)
    return out


# Frames per slice of a transposed copy: a (frames, channels) slice of about
# 128 kB, which the copy reads as often as there are channels, stays in the
# L2 cache (the whole chunk, 1.8 MB at 14 400 frames × 16 channels, does not).
_TRANSPOSE_FRAMES = 1024


def _copy_transposed(out: np.ndarray, rows: slice | np.ndarray, part: np.ndarray) -> None:
    """``out[rows] = part.T`` (part [shape=(n_frames, c)], frames first), a slice of
    frames at a time: the same values, written 2-3 times faster on long outputs
    (the plain copy reads a whole frames-first chunk once per channel)."""
    for lo in range(0, part.shape[0], _TRANSPOSE_FRAMES):
        out[rows, lo : lo + _TRANSPOSE_FRAMES] = part[lo : lo + _TRANSPOSE_FRAMES].T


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
@dataclass(frozen=True, eq=False)
class _InputFigures:
    """The input side of the quality report: everything :func:`_measure` takes
    from the input's signals ``x`` [shape=(n_channels, n_frames)] whatever the
    output is. A :class:`RetimePlan` keeps it (issue 14), so a request measures
    only its output. Per-channel arrays are over all channels; ``energy`` and
    ``spectra`` are over ``rows``."""

    x: np.ndarray
    lo: np.ndarray  # the range of each channel
    hi: np.ndarray
    floor: np.ndarray  # the flat threshold of every ratio: _FLAT · (max |x| + 1)
    moving: np.ndarray  # bool: the range is above the floor
    rows: np.ndarray  # the channels measured: the moving ones (all, when none moves)
    step: np.ndarray  # max |Δx| of each channel (0 off rows)
    acc: np.ndarray  # max |Δ²x| of each channel (0 off rows)
    energy: np.ndarray  # the variance of each of rows
    seg: int  # the Welch segment length of spectra: min(n_frames, 256)
    spectra: np.ndarray | None  # Welch power of x[rows] (None: fewer than 4 frames)
    # YIN periods of the most energetic rows over the whole clip (the window an
    # output at least as long uses, up to 1024 frames), or None.
    top: np.ndarray | None
    periods: np.ndarray | None


def _measure_input(x: np.ndarray, max_rows: int | None = None) -> _InputFigures:
    """The input side of :func:`_measure` (see :class:`_InputFigures`), over
    chunks of channels (the temporaries stay a fraction of ``x``); of at most
    ``max_rows`` of the rows measured, evenly spread, when given (a single
    long retime: :func:`_measure` measures no more)."""
    lo, hi = x.min(axis=1), x.max(axis=1)
    floor = _q._FLAT * (np.maximum(np.abs(lo), np.abs(hi)) + 1.0)
    moving = (hi - lo) > floor
    rows = np.flatnonzero(moving) if moving.any() else np.arange(x.shape[0])
    if max_rows is not None and rows.size > max_rows:
        rows = rows[_spread(rows.size, max_rows)]
    n = x.shape[1]
    seg = min(n, 256)
    step, acc = np.zeros(x.shape[0]), np.zeros(x.shape[0])
    energy = np.empty(rows.size)
    spectra = np.empty((rows.size, seg // 2 + 1)) if n >= 4 else None
    chunk = _chunk_channels(n)
    for c in range(0, rows.size, chunk):
        sel = rows[c : c + chunk]
        xs = x[sel]
        d1 = np.diff(xs, axis=1)
        step[sel] = _row_max(np.abs(d1))
        acc[sel] = _row_max(np.abs(np.diff(d1, axis=1)))
        energy[c : c + chunk] = xs.var(axis=1)
        if spectra is not None:
            spectra[c : c + chunk] = _q._welch(xs, seg, _WELCH_SEGMENTS)
    top = periods = None
    if 8 <= n <= _PERIOD_WINDOW:
        top = _most_energetic(rows, energy)
        periods = _q.yin_period(x[top], max_period=n / 2.0).period_frames
    return _InputFigures(x=x, lo=lo, hi=hi, floor=floor, moving=moving, rows=rows, step=step,
                         acc=acc, energy=energy, seg=seg, spectra=spectra, top=top, periods=periods)


def _spread(n: int, k: int) -> np.ndarray:
    """``k`` of the indices ``0 … n − 1``, evenly spread, first and last included."""
    return np.round(np.linspace(0, n - 1, k)).astype(np.intp)


def _most_energetic(rows: np.ndarray, energy: np.ndarray) -> np.ndarray:
    """The (at most six) rows of the largest variance, largest first."""
    return rows[np.argsort(energy)[::-1][:_PERIOD_CHECK_CHANNELS]]


def _measure(x: np.ndarray, y: np.ndarray, plan: _Plan | None, loop: bool,
             y_period: int | None = None, reference: _InputFigures | None = None) -> RetimeQuality:
    """The output side of the quality report: the figures of ``y`` against
    the input's (``reference``, from the RetimePlan; measured here from ``x``
    when not given), computed over channel chunks (bounded memory).

    ``y_period``: the output is exactly periodic with this many frames
    (``y[:, t + P] == y[:, t]``: a one-cycle clip laid end to end). Its steps,
    second differences and range then repeat with the same period, so their
    maxima are taken over its first ``P + 2`` frames (the same values), and
    Welch transforms each distinct segment once. Checked here (one comparison
    of the output with itself shifted by P): an output that is not periodic
    after all is measured plainly.
    """
    n_x, n_y = x.shape[1], y.shape[1]
    # A long output: an evenly spread subset of the channels (the report runs
    # on every call); the figures' "n" says how many were measured.
    budget = max(8, _MEASURE_SAMPLES // max(n_y, 1))
    ref = reference if reference is not None else _measure_input(x, budget)
    if y_period is not None and (y_period < 1 or (n_y > y_period and not np.array_equal(
            y[:, y_period:], y[:, : n_y - y_period]))):
        y_period = None
    rows, pick = ref.rows, slice(None)
    if rows.size > budget:  # a plan's figures cover every row
        pick = _spread(rows.size, budget)
        rows = rows[pick]
    borders = _border_frames(plan, n_y) if plan is not None and n_y > 2 else None
    seg = min(n_x, n_y, 256)
    spectra = None
    if seg >= 4:
        spectra = ref.spectra[pick] if seg == ref.seg else _q._welch(x[rows], seg, _WELCH_SEGMENTS)
    figures = _output_figures(ref, y, rows, spectra, seg, borders, loop, y_period)
    return RetimeQuality(
        period_change=_stats(_period_change(ref, y, rows, ref.energy[pick], plan)),
        jump_ratio=_stats(figures["jump"]),
        acceleration_ratio=_stats(figures["acc"]),
        jump_ratio_at_borders=None if borders is None else _stats(figures["jump_b"]),
        acceleration_ratio_at_borders=None if borders is None else _stats(figures["acc_b"]),
        seam_step_ratio=_stats(figures["seam_step"]) if loop else None,
        seam_velocity_change_ratio=_stats(figures["seam_vel"]) if loop else None,
        overshoot=_stats(figures["over"]),
        spectral_distance=_stats(figures["dist"]),
        npss=(float("nan") if spectra is None
              else _q._npss_from_power(spectra, figures["power_y"])),
    )


def _output_figures(ref: _InputFigures, y: np.ndarray, rows: np.ndarray, spectra: np.ndarray | None,
                    seg: int, borders: np.ndarray | None, loop: bool, y_period: int | None
                    ) -> dict[str, np.ndarray]:
    """The per-channel figures of ``y``'s ``rows`` (steps, kinks, range,
    spectrum, seam), over chunks of channels; an empty figure is one NaN."""
    n_y = y.shape[1]
    parts: dict[str, list[np.ndarray]] = {}
    chunk = _chunk_channels(n_y)
    for c in range(0, rows.size, chunk):
        sel = rows[c : c + chunk]
        ys = y[sel]
        # The frames whose steps, second differences and range are the whole output's.
        yc = ys[:, : y_period + 2] if y_period and borders is None and n_y >= y_period + 2 else ys
        d1 = np.diff(yc, axis=1)
        d2 = np.abs(np.diff(d1, axis=1))
        d1 = np.abs(d1)
        step, acc, floor = ref.step[sel], ref.acc[sel], ref.floor[sel]
        figures = {"jump": _q._ratio_over(_row_max(d1), step, floor),
                   "acc": _q._ratio_over(_row_max(d2), acc, floor),
                   "over": _q._overshoot_of_range(ref.lo[sel], ref.hi[sel], yc, floor)}
        if borders is not None:
            figures["jump_b"] = _q._ratio_over(_row_max(d1[:, borders[borders < d1.shape[1]]]), step, floor)
            figures["acc_b"] = _q._ratio_over(_row_max(d2[:, borders[borders < d2.shape[1]]]), acc, floor)
        if spectra is not None:
            py = _q._welch(ys, seg, _WELCH_SEGMENTS, y_period)
            figures["power_y"] = py
            figures["dist"] = _q._distance_from_power(spectra[c : c + chunk], py, ref.moving[sel])
        if loop and n_y >= 3:
            seam = _q.loop_seam(ys)
            figures["seam_step"], figures["seam_vel"] = seam.step_ratio, seam.velocity_change_ratio
        for key, value in figures.items():
            parts.setdefault(key, []).append(value)
    out = {key: np.concatenate(values) for key, values in parts.items()}
    for key in ("jump", "acc", "over", "dist", "jump_b", "acc_b", "seam_step", "seam_vel"):
        out.setdefault(key, np.full(1, np.nan))
    return out


def _period_change(ref: _InputFigures, y: np.ndarray, rows: np.ndarray, energy: np.ndarray,
                   plan: _Plan | None) -> np.ndarray:
    """YIN period of the output over the input's, minus 1, on the most
    energetic of ``rows``, over a centred window of the same length in both
    (at least 1024 frames, or six cycles: the estimate needs a few cycles, not
    all of a long clip, and the centre of the output is retimed content, not
    the verbatim start); one NaN for a clip under 8 frames."""
    x = ref.x
    n_x, n_y = x.shape[1], y.shape[1]
    if n_x < 8 or n_y < 8:
        return np.full(1, np.nan)
    top = _most_energetic(rows, energy)
    width = min(n_x, n_y)
    if plan is not None:
        width = min(width, max(_PERIOD_WINDOW, int(6 * plan.block_length / plan.warp_ratio)))
    ax, ay = (n_x - width) // 2, (n_y - width) // 2
    if width == n_x and ref.periods is not None and np.array_equal(top, ref.top):
        px = ref.periods  # the plan's: the same window of the same rows
    else:
        px = _q.yin_period(x[top, ax : ax + width], max_period=width / 2.0).period_frames
    py = _q.yin_period(y[top, ay : ay + width], max_period=width / 2.0).period_frames
    return py / px - 1.0


def _row_max(a: np.ndarray) -> np.ndarray:
    """The largest value of each row (0 for rows without values: no step, no jump)."""
    return a.max(axis=1) if a.shape[1] else np.zeros(a.shape[0])


# ---------------------------------------------------------------------------
# the entry point
# ---------------------------------------------------------------------------
def _detection_step(n_frames: int, fps: float) -> int:
    """The decimation step of cycle detection: a long clip is analysed at a
    lower frame rate (the refinement over many cycles keeps the period
    sub-frame, and the autocorrelation's FFTs and memory shrink by the same
    step), a power of two, and no further than a 0.4-s stride keeps
    :data:`_STRIDE_SAMPLES` samples (``fps`` in frames per second): the step
    depends on the clip's length, its bound on the clip's frame rate."""
    max_step = fps * _SHORTEST_STRIDE_S / _STRIDE_SAMPLES
    step = 1
    while n_frames // (2 * step) >= _DETECT_FRAMES and 2 * step <= max_step:
        step *= 2
    return step


def _detect_at_rate(x: np.ndarray, fps: float, names: tuple[str, ...] | None,
                    **options: Any) -> CycleAnalysis:
    """:func:`detect_cycles` on ``x`` at the detection rate, its periods, groups
    and track given back in frames of ``x``; ``options`` as for detect_cycles
    (``track_window_frames`` in frames of ``x``)."""
    n = x.shape[1]
    step = _detection_step(n, fps)
    if options.get("track_window_frames") is not None:
        options["track_window_frames"] = max(8, int(round(options["track_window_frames"] / step)))
    analysis = detect_cycles(x[:, ::step] if step > 1 else x, fps=fps / step, channels=names,
                             per_channel=False, **options)
    if step == 1:
        return analysis
    return replace(
        analysis, period_frames=analysis.period_frames * step, fps=fps, n_frames=n,
        groups={name: replace(g, period_frames=g.period_frames * step)
                for name, g in analysis.groups.items()},
        track=tuple(replace(p, frame=p.frame * step, period_frames=p.period_frames * step)
                    for p in analysis.track))


def _has_period(period_frames: float) -> bool:
    """A cycle the LCT methods can be built on (at least two frames long)."""
    return math.isfinite(period_frames) and period_frames >= 2


def has_cycle(data_or_motion: object, *, fps: float | None = None,
              groups: Mapping[str, Sequence[str]] | None = None,
              channels: Sequence[str] | None = None) -> bool:
    """Whether :func:`retime` finds the cycle its ``"lct"`` methods need in this
    motion: the analysis retime runs (its continuous signals, the whole
    skeleton, the detection rate), without retiming. Parameters as for
    :func:`retime`."""
    raw, fps_v, names, _ = _coerce(data_or_motion, fps, channels)
    analysis = _detect(_continuous_signals(raw, names, fps_v).x, fps_v, names, groups)
    return analysis is not None and _has_period(float(analysis.period_frames))


def _checked_plan(plan: "RetimePlan | None", raw: np.ndarray, fps: float, method: str,
                  groups: Any, motion: Motion | None) -> "RetimePlan | None":
    """``plan`` if it was prepared for this data, frame time, method and groups
    (else a ParameterError), or None when it was made for the same data on
    another rig: what the plan posed by FK (a compression's facts, the feet)
    is that rig's, so the answer is made without it."""
    if plan is None:
        return None
    if (plan.method != method or plan.groups != groups or plan.fps != fps
            or (plan.raw is not raw and not np.array_equal(plan.raw, raw))):
        raise ParameterError("plan was prepared for another motion, method or groups "
                             "(prepare_retime(motion, method=..., groups=...))", parameter="plan")
    return plan if plan.skeleton == (None if motion is None else motion.skeleton) else None


def check_loop_length(data_or_motion: object, *, n_out: int, fps: float | None = None,
                      method: str = "auto", groups: Mapping[str, Sequence[str]] | None = None,
                      channels: Sequence[str] | None = None, plan: "RetimePlan | None" = None) -> None:
    """Raise the ``ParameterError`` :func:`retime` raises for a loop of
    ``n_out`` frames shorter than FACTOR_RANGE allows an open retime, whose
    whole cycles would not keep the input's pace (SHORT_LOOP_PACE), without
    retiming (the analysis only: a service's check before it queues a job).
    ``plan``: this motion's :func:`prepare_retime` plan, whose analysis is then
    read instead of made (a service's cached plan: one analysis serves the
    check and later retimes); a plan of other data, method or groups is a
    ``ParameterError``, as in :func:`retime`. Other parameters as for :func:`retime`."""
    raw, fps_v, names, motion = _coerce(data_or_motion, fps, channels)
    n = raw.shape[1]
    if n_out >= FACTOR_RANGE[0] * n:
        return
    plan = _checked_plan(plan, raw, fps_v, method, groups, motion)
    if plan is None:
        plan = _prepare(raw, fps_v, names, method, groups, motion=motion)
    n_loop = plan.ends.n_motion if plan.ends is not None else n  # a loop leaves the ends out
    if n_out < FACTOR_RANGE[0] * n_loop:
        with _short_loop_words(plan.ends):
            _check_short_loop(_decide(plan.analysis, method=method, loop=True, n_out=n_out), n_loop, n_out, fps_v)


@contextmanager
def _short_loop_words(ends: ClipEnds | None) -> Iterator[None]:
    """A short loop's refusal (:class:`_ShortLoop`) inside, told in the whole
    clip's frames: which it loops of how many, and the end segments it leaves out."""
    try:
        yield
    except _ShortLoop as exc:
        if ends is None:
            raise
        raise exc.told_in(ends) from None


def _detect(x: np.ndarray, fps: float, names: tuple[str, ...] | None,
            groups: Mapping[str, Sequence[str]] | None) -> CycleAnalysis | None:
    if x.shape[1] < 8:
        return None
    return _detect_at_rate(x, fps, names, groups=groups, track=False)


def _detect_pace(x: np.ndarray, fps: float, names: tuple[str, ...] | None,
                 period_frames: float) -> np.ndarray | None:
    """Local periods [shape=(n_frames,)] from detect_cycles' period track, or None."""
    n = x.shape[1]
    analysis = _detect_at_rate(x, fps, names, track=True,
                               track_window_frames=3.5 * period_frames)
    return _pace_warp(analysis, n, period_frames)


def _detect_marks(sig: "_Signals", fps: float, names: tuple[str, ...] | None
                  ) -> np.ndarray | None:
    """Stride marks (:func:`motioncore.pace.stride_marks`) guided by the
    adaptive period track of :func:`detect_cycles`, or None."""
    x = sig.x
    n = x.shape[1]
    analysis = _detect_at_rate(x, fps, names, track=True)
    pts = [(p.frame, p.period_frames) for p in analysis.track
           if math.isfinite(p.period_frames) and p.period_frames > 0]
    period_at = None
    if len(pts) >= 2:
        frames, periods = (np.array(v, dtype=np.float64) for v in zip(*pts))
        period_at = np.interp(np.arange(n, dtype=np.float64), frames, periods)
    return stride_marks(x, fps, rows=_rotation_rows(sig), period_at=period_at)


# ---------------------------------------------------------------------------
# the pipeline: continuous signals → decision → one method → restore → report
# ---------------------------------------------------------------------------
#: The paths :func:`retime` may take (``report.path``).
PATHS = ("identity", "tile", "overlap-add", "lct-coefficients", "cycle-splice", "harmonic",
         "reparam", "resample")
# Paths that change the cadence (steps slow down or speed up with the clip).
_CADENCE_CHANGING = ("reparam", "resample")
# A clip whose root travels at least this many hip heights per second walks
# (a slow walk: about 0.7; a jump or a punch in place: under 0.3).
_LOCOMOTION_SPEED = 0.45


@dataclass(frozen=True)
class _Signals:
    """Stage 1: the continuous signals the methods process, and their undo."""

    x: np.ndarray  # (n_channels, n_frames)
    pose: PoseSignals | None  # None: bare rows (no channel names), returned as processed


@dataclass(frozen=True)
class _Decision:
    """Stage 2: which path runs, why, and the cycle it is built on."""

    path: str
    method: str  # report.method: "lct", "harmonic", "reparam", "resample", "identity"
    reason: str
    analysis: CycleAnalysis | None
    period: float
    confidence: float
    cyclic: bool
    cycles_in: float | None
    plan: _Plan | None = None
    seam_period: int | None = None  # tile: the clip is one loopable cycle of this many frames
    # tile of a clip too short for LCT blocks: the cycle starts at this frame,
    # and its rows are made periodic (the pose it ends on is bent onto its start)
    loop_start: int | None = None
    # tile of a clip that repeats itself (a phrase of seam_period frames): the
    # input is played to this frame, then jumps back a phrase (and on, open)
    repeat_end: int | None = None
    # open tile holding part of a cycle: the phase the cycles are laid from
    # (_likest_start); a compression of a clip that repeats itself: the first
    # frame of the window it plays (_likest_window)
    first: int = 0
    notes: tuple[str, ...] = ()
    rate_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    turn_row: int = -1  # the root's turning-rate row (deg/s), or -1
    # a paced loop (a stretch of a walker whose pace changes, _paced_plan): the
    # clip's median stride (frames), which its cadence is told against; its
    # root turning is shifted to the clip's mean (_keep_loop_turning)
    stride: float | None = None
    # harmonic: what the retime played (the frame it starts on, a loop's span and
    # cycles), set by its runner (_run_harmonic)
    harmonic_layout: Any = None
    # harmonic: the clip's analysis its runner reads (stride marks; the kept
    # harmonic analysis, :meth:`_Analysis.harmonic_clock`)
    source: Any = field(default=None, repr=False, compare=False)


def _continuous_signals(raw: np.ndarray, names: tuple[str, ...] | None, fps: float) -> _Signals:
    """Rotations on the rotation group, the root as a game engine sees it
    (:mod:`motioncore.pose_signals`); bare rows as they are."""
    if names is None:
        return _Signals(raw, None)
    x, pose = to_pose_signals(raw, names, fps=fps)
    return _Signals(x, pose)


def _restore(y: np.ndarray, sig: _Signals) -> np.ndarray:
    """Stage 4: back to the motion's own channels (Euler on the input's branch,
    the root's heading and path integrated)."""
    return _restore_posed(y, sig, ())[0]


def _restore_posed(y: np.ndarray, sig: _Signals, joints: Collection[str]
                   ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """:func:`_restore`, and the local rotations it made of ``joints``
    (quaternions by name, :func:`from_pose_signals_and_rotations`): the feet
    stage poses those joints without converting their angles back."""
    if sig.pose is None:
        return y, {}
    return from_pose_signals_and_rotations(y, sig.pose, joints, out=y)


# Upper-leg joint names, left and right, by priority (lower case, substrings).
_LEG_PAIRS = (("leftupleg", "rightupleg"), ("leftthigh", "rightthigh"), ("lthigh", "rthigh"),
              ("upperleg_l", "upperleg_r"), ("lefthip", "righthip"), ("l_hip", "r_hip"))


def _travel(sig: _Signals, fps: float) -> tuple[float | None, float]:
    """The root's mean horizontal speed in hip heights per second, and the share
    of frames where it travels (speed over half a second ≥ 0.3 hip heights/s)."""
    pose = sig.pose
    if pose is None or pose.root is None or sig.x.shape[1] < 2:
        return None, 0.0
    px, py, pz = pose.root.pos_rows
    height = abs(float(np.median(sig.x[py]))) if py >= 0 else 0.0
    if height <= 0 or px < 0 or pz < 0:
        return None, 0.0
    speed = np.hypot(sig.x[px], sig.x[pz]) / height
    k = max(1, int(fps / 2))
    smooth = np.convolve(speed, np.ones(k) / k, mode="same")
    return float(speed.mean()), float(np.mean(smooth >= 0.3))


def _thigh_swing(sig: _Signals, names: tuple[str, ...] | None, fps: float
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """The left and right thighs' most moving log-map component, its slow part
    (under about 1.25 Hz) removed; None without named thighs."""
    if names is None or sig.pose is None:
        return None
    joints = {jr.joint: jr for jr in sig.pose.logmap}
    lower = {j.lower(): j for j in joints}
    for left_key, right_key in _LEG_PAIRS:
        left = next((j for k, j in lower.items() if left_key in k), None)
        right = next((j for k, j in lower.items() if right_key in k), None)
        if left is None or right is None:
            continue
        w = max(3, int(0.8 * fps))
        kernel = np.ones(w) / w
        a, b = (sig.x[list(joints[j].rows)] for j in (left, right))
        a, b = (r - np.array([np.convolve(np.pad(v, w, mode="edge"), kernel, "same")[w:-w]
                              for v in r]) for r in (a, b))
        k = int(np.argmax(a.var(axis=1) + b.var(axis=1)))
        if a[k].std() == 0 or b[k].std() == 0:
            return None
        return a[k], b[k]
    return None


def _stride(sig: _Signals, names: tuple[str, ...] | None, fps: float, period: float) -> float:
    """The period, doubled when it is one step of a gait (a thigh then swings
    against itself one period later: the step of a run, not its stride)."""
    swing = _thigh_swing(sig, names, fps)
    lag = int(round(period))
    if swing is None or not 2 <= lag < swing[0].size - 2:
        return period
    a = swing[0]
    return 2.0 * period if np.corrcoef(a[:-lag], a[lag:])[0, 1] < 0 else period


def _legs_alternate(sig: _Signals, names: tuple[str, ...] | None, fps: float) -> bool:
    """True when the thighs swing in anti-phase (a walk or a run, not a jump)."""
    swing = _thigh_swing(sig, names, fps)
    return swing is not None and bool(np.corrcoef(*swing)[0, 1] < -0.3)


class _Analysis:
    """Stage 2a, what does not depend on the output's length: the cycle (the
    stride where the detector saw a step), the seam of a one-cycle clip, and
    whether the clip walks; the pace track on first use (then kept)."""

    def __init__(self, sig: _Signals, *, method: str, fps: float,
                 names: tuple[str, ...] | None, groups: Mapping[str, Sequence[str]] | None):
        x = sig.x
        n = x.shape[1]
        self.sig, self.fps, self.names, self.method = sig, fps, names, method
        self.analysis = analysis = _detect(x, fps, names, groups)
        self.period = float(analysis.period_frames) if analysis is not None else float("nan")
        self.confidence = float(analysis.confidence) if analysis is not None else 0.0
        self.cyclic = bool(analysis is not None and analysis.is_cyclic
                           and math.isfinite(self.period))
        self.cycles_in = n / self.period if math.isfinite(self.period) and self.period > 0 else None
        self.seam: int | None = None
        self.repeat: int | None = None  # the clip repeats itself after this many frames
        self.repeat_end: int | None = None  # ... and an open output jumps back after this frame
        if (self.cyclic and method in _LCT_METHODS and analysis.period_source == "seam"
                and analysis.seam is not None):
            self.seam = n - 1 if analysis.seam.convention == "first_equals_last" else n
        self.has_period = _has_period(self.period)
        self.speed, travelling = _travel(sig, fps)
        self.walks = False
        self._local: np.ndarray | None | bool = False  # False: not computed yet
        self._marks: np.ndarray | None | bool = False
        self._short: dict[float, tuple[int, int]] = {}
        self._seam_features: np.ndarray | None = None
        self._closure_rows: tuple[tuple[int, ...], tuple[float, ...] | None] | None = None
        self._best_closure: dict[int, tuple[float, int]] = {}
        self._closed: dict[float, tuple[float, int, int] | None] = {}
        self._compression: _Compression | None | bool = False  # False: not made yet
        if self.seam is not None or method not in _LCT_METHODS or not self.has_period:
            return
        stride = _stride(sig, names, fps, self.period)
        if stride != self.period:
            self.period, self.cycles_in = stride, n / stride
        rows = _rotation_rows(sig)
        self.repeat = None if rows is None else _phrase.repeat_lag(
            sig.x[rows], self.period, step=_detection_step(n, fps))
        if self.repeat is not None:
            self.seam = self.repeat
            self.repeat_end = _phrase.repeat_end(sig.x[rows], self.repeat, self.period)
            return
        if not self.cyclic and travelling >= 0.6:
            # A walker whose pace changes scores low on the whole-clip cycle: the
            # legs in anti-phase, or (a long clip) a period track that holds.
            self.walks = _legs_alternate(sig, names, fps)
            if not self.walks and self.cycles_in >= _PACE_CYCLES:
                self.walks = self.local_periods is not None

    @property
    def local_periods(self) -> np.ndarray | None:
        """The period at each input frame from a fixed-window period track, or
        None (steady, or no track): the walks test's evidence."""
        if self._local is False:
            self._local = _detect_pace(self.sig.x, self.fps, self.names, self.period)
        return self._local  # type: ignore[return-value]

    @property
    def stride_marks(self) -> np.ndarray | None:
        """Frames where successive cycles start at the same phase, or None."""
        if self._marks is False:
            self._marks = _detect_marks(self.sig, self.fps, self.names)
        return self._marks  # type: ignore[return-value]

    @property
    def seam_features(self) -> np.ndarray:
        """The rows the seam tests compare (:func:`motioncore.pace.seam_features`
        of the joint rotations), made on first use, then kept."""
        if self._seam_features is None:
            self._seam_features = seam_features(self.sig.x, _rotation_rows(self.sig))
        return self._seam_features

    def closure_frames(self, first: int, stop: int) -> np.ndarray:
        """Frames ``first … stop − 1`` of the rows the cycle-closure test
        compares (:func:`_closure_rows`), a new array."""
        rows, scale = self._closure_selection()
        f = self.sig.x[rows, first:stop]
        return f if scale is None else f * scale

    def _closure_selection(self) -> tuple[np.ndarray, np.ndarray | None]:
        """(row indices [shape=(rows,)], scale [shape=(rows, 1)] or None) of
        :func:`_closure_rows`, made once (kept as plain numbers)."""
        if self._closure_rows is None:
            self._closure_rows = _closure_rows(self.sig)
        rows, scale = self._closure_rows
        return np.array(rows, dtype=np.intp), None if scale is None else np.array(scale)[:, None]

    @property
    def closure_features(self) -> np.ndarray:
        """:meth:`closure_frames` of the whole clip (a short clip's cycle
        searches read it), made on each use: what a kept plan holds of the
        closure test (its rows, its results) is plain numbers, so a plan does
        not grow on first use (the service's cache counts arrays)."""
        return self.closure_frames(0, self.sig.x.shape[1])

    def best_closure(self, period: int) -> tuple[float, int]:
        """(closure, start): the smallest single-frame :func:`cycle_closure`
        of the ``period``-frame cycles from 64 evenly spaced starts, made once
        per period: whether the pose comes back after ``period`` frames
        anywhere in the clip (a walker whose pace changes does where it walks
        at that period). Each start reads only its own frames (a long clip's
        closure rows are never copied whole)."""
        if period not in self._best_closure:
            n = self.sig.x.shape[1]
            starts = np.unique(np.linspace(0, max(0, n - 1 - period), 64).astype(np.intp))
            closures = (self._closures(starts, period) if n - 1 - period >= 0 else
                        [cycle_closure(self.closure_frames(int(s), int(s) + period + 1), 0, period)
                         for s in starts])
            i = int(np.argmin(closures))
            self._best_closure[period] = (float(closures[i]), int(starts[i]))
        return self._best_closure[period]

    def _closures(self, starts: np.ndarray, period: int) -> list[float]:
        """:func:`cycle_closure` ``(closure_frames(s, s + period + 1), 0, period)``
        for each of ``starts`` (each ``s + period`` a frame of the clip), the
        same values: a few starts' frames gathered at once [shape=(k, rows,
        period + 1)] (the rows and scale :meth:`closure_frames` takes) for
        :func:`cycle_closures` (a cold retime spent a tenth of its server CPU
        in the 64 calls, 2.6 ms of a CMU walk)."""
        rows, scale = self._closure_selection()
        windows = np.lib.stride_tricks.sliding_window_view(self.sig.x, period + 1, axis=1)  # (a view)
        out: list[float] = []
        for lo in range(0, starts.size, 16):
            f = windows[rows[None, :], starts[lo : lo + 16, None]]
            if scale is not None:
                f = f * scale
            out += cycle_closures(f, 0, period).tolist()
        return out

    def closed_cycle(self, period: float) -> tuple[float, int, int] | None:
        """:func:`_closed_cycle` of these signals, searched once per period."""
        if period not in self._closed:
            self._closed[period] = _closed_cycle(self, period)
        return self._closed[period]

    def compression(self) -> "_Compression | None":
        """:func:`_compression` of this clip, made on first use, then kept (it
        depends only on the motion)."""
        if self._compression is False:
            self._compression = _compression(self)
        return self._compression  # type: ignore[return-value]

    def harmonic_clock(self, period: float | None, carry_drift: bool) -> Any:
        """The harmonic analysis ``method="harmonic"`` retimes on
        (:func:`motioncore.harmonics.harmonic_clock`: its phase, drift, phrase),
        made on first use, then kept per (period, carry_drift): a warm retime
        would otherwise decompose the clip again (262 ms of a 422-ms request on
        the circle walk). Kept in an attribute added on first use."""
        kept = self.__dict__.setdefault("_harmonic_clocks", {})
        key = (period, bool(carry_drift))
        if key not in kept:
            kept[key] = _harmonic_clock(self.sig.x, self.fps, period, carry_drift)
        return kept[key]

    def harmonic_loop_read(self, clock: Any, rates: np.ndarray) -> np.ndarray:
        """:func:`motioncore.harmonic_retime.loop_read` of these signals on
        ``clock`` (one of :meth:`harmonic_clock`'s, its phrase kept or dropped),
        made on first use, then kept: it depends only on the clip and its clock,
        and the service's loop check and the run each made it. Kept as the
        frames it changes (a plan grows by those, not by a copy of the clip)."""
        from .harmonic_retime import loop_read

        kept = self.__dict__.setdefault("_harmonic_loop_reads", {})
        key = (id(clock.phase), clock.repeat_frames, tuple(np.asarray(rates).tolist()))
        x = self.sig.x
        if key not in kept:
            read = loop_read(x, clock, rates)
            if clock.velocity is not None:
                return read  # a drift taken off changes every frame: nothing to keep small
            cols = np.nonzero((read != x).any(axis=0))[0]
            kept[key] = (clock.phase, cols, read[:, cols])  # the phase keeps its id the key's
        cols, frames = kept[key][1:]
        if not cols.size:
            return x
        read = x.copy()
        read[:, cols] = frames
        return read

    def harmonic_loop_sections(self, clock: Any) -> tuple[tuple[int, int], ...] | None:
        """:func:`_harmonic_gait_sections` of these signals on ``clock`` (as
        :meth:`harmonic_loop_read`), made on first use, then kept: the loop
        check and the run read them (2-3 ms each on the PFNN clips)."""
        kept = self.__dict__.setdefault("_harmonic_loop_sections", {})
        key = (id(clock.phase), clock.repeat_frames)
        if key not in kept:
            kept[key] = (clock.phase, _harmonic_gait_sections(self, clock))
        return kept[key][1]

    def auto_analysis(self) -> "_Analysis":
        """``auto``'s analysis of these signals (``method="harmonic"``'s skips
        the stride and walker tests), for a harmonic loop counted as ``auto``'s
        (:func:`_harmonic_loop_cycles`): made on first use, then kept, so the
        loop check and the run, and a warm request, do not analyse the clip
        again. Kept in an attribute added on first use."""
        if "_auto_analysis" not in self.__dict__:
            self.__dict__["_auto_analysis"] = _Analysis(self.sig, method="auto", fps=self.fps,
                                                        names=self.names, groups=None)
        return self.__dict__["_auto_analysis"]

    def short_cycle(self, period: float) -> tuple[int, int]:
        """:func:`_short_cycle` of these signals, searched once per period (a
        warm retime of a short clip would otherwise redo its seam search)."""
        if period not in self._short:
            self._short[period] = _short_cycle(self, period)
        return self._short[period]

    def base(self) -> dict[str, Any]:
        pose = self.sig.pose
        rows = pose.rate_rows if pose is not None else np.zeros(0, np.intp)
        turn = pose.root.rot_row("Y") if pose is not None and pose.root is not None \
            and pose.root.rot is not None else -1
        return dict(analysis=self.analysis, period=self.period, confidence=self.confidence,
                    cyclic=self.cyclic, cycles_in=self.cycles_in, rate_rows=rows, turn_row=turn)


_LCT_METHODS = ("auto", "lct", "lct-coefficients")

# Bare joint names (lower case) of a pelvis, which default_joint_groups'
# "*Hip is a thigh" would take for a leg where it is not the root (Bandai's
# Hips under a static joint_Root).
_PELVIS_NAMES = ("hips", "hip", "pelvis")
# Name parts of a thigh: a rig that names its thighs so has hip bones above
# them where it names a joint *Hip (CMU's LHipJoint > LeftUpLeg).
_THIGH_WORDS = ("upleg", "thigh")
# The seam window of the closure test of a cycle cut from a short clip
# (seconds each side: the pose and its motion, as motioncore.pace's seam tests).
_CLOSURE_WINDOW_S = 0.1
# The longest stride a cycle cut from a short clip is looked for at (seconds:
# a slow walk's is 1.6 s; motioncore.pace reads strides up to 2.5 s).
_SLOWEST_STRIDE_S = 2.5


def _closure_rows(sig: _Signals) -> tuple[tuple[int, ...], tuple[float, ...] | None]:
    """The rows the cycle-closure test compares, and their scales: the legs'
    joint rotations as they are (every joint rotation when no joint is named
    as a leg); bare rows, those that move (as :func:`motioncore.pace.seam_features`
    picks them), each over its spread. (The closure is unchanged by a row's
    mean, which is not removed.)"""
    rows = _rotation_rows(sig)
    if rows is not None:
        assert sig.pose is not None
        leg_joints = _leg_joints(sig.pose)
        legs = {r for jr in sig.pose.logmap if jr.joint in leg_joints for r in jr.rows}
        picked = tuple(int(r) for r in rows if r in legs)
        return (picked or tuple(int(r) for r in rows)), None
    spread = np.array([float(np.std(row)) for row in sig.x])
    moving = np.flatnonzero(spread > 0.1 * max(float(np.median(spread)), 1e-12))
    return tuple(int(r) for r in moving), tuple(float(v) for v in 1.0 / spread[moving])


def _leg_joints(pose: PoseSignals) -> set[str]:
    """The joints the cycle-closure test reads: the legs of
    :func:`motioncore.cycles.default_joint_groups`, not the pelvis, and a
    joint named ``*Hip`` only where it is the thigh (a rig without
    ``*UpLeg``/``*Thigh`` joints: ``LeftHip > LeftKnee``; CMU's ``LHipJoint``
    is the hip bone above ``LeftUpLeg``). The legs repeat stride to stride
    where the arms often do not (a PFNN walker's forearm ends a stride
    farther from where it began than its poses within the stride are apart)."""
    bare = {j: j.split(":")[-1].lower()
            for j in default_joint_groups(pose.channels).get("legs", ())}
    legs = {j for j, b in bare.items() if b not in _PELVIS_NAMES
            and (pose.root is None or j != pose.root.joint)}
    if any(w in bare[j] for j in legs for w in _THIGH_WORDS):
        legs = {j for j in legs if "hip" not in bare[j] or any(w in bare[j] for w in _THIGH_WORDS)}
    return legs


def _unclosed_cycle(an: _Analysis, start: int, period: int, *, window: bool) -> str | None:
    """Why frames ``start … start + period − 1`` are no cycle (a part of a
    stride: :data:`motioncore.cycle_seam.CYCLE_CLOSURE`), in words; None when
    they come back to their start. ``window``: the seam read over the
    closure window (a cycle cut from within the clip), else at one frame."""
    if window:
        w = max(2, int(round(_CLOSURE_WINDOW_S * an.fps)))
        closure = cycle_closure(an.closure_features, start, period, window=w)
    else:  # only the cycle's own frames (a long phrase's clip is not copied whole)
        stop = min(start + period + 1, an.sig.x.shape[1])
        closure = cycle_closure(an.closure_frames(start, stop), 0, period)
    if closure <= CYCLE_CLOSURE:
        return None
    return (f"the clip holds under one stride: its {period}-frame cycle (frames {start}…"
            f"{start + period - 1}) does not come back to its start, its end "
            f"{_closure_words(closure)}")


def _closure_words(closure: float) -> str:
    return (f"{closure:.2f} times as far (squared) from its start as two of its poses are apart "
            f"on average (a cycle comes back within {CYCLE_CLOSURE:.2f})")


def _closed_cycle(an: _Analysis, period: float) -> tuple[float, int, int] | None:
    """(closure, first frame, length) of the cycle cut from a short clip that
    comes back to its start best relative to its spread (the closure of
    :func:`motioncore.cycle_seam.cycle_closure` over the closure window),
    lengths from ``_SHORT_CYCLE_SLACK`` under ``period`` to what a splice
    repeats (the clip a little over one cycle; at most the slowest stride,
    2.5 s), starting a fade into the clip; None when none comes back
    (closure over CYCLE_CLOSURE) or none fits. Where the seam search's
    cycle is a part of a stride (its absolute seam cost favours short lags),
    the stride itself: NewCaptures10's 1.3-stride excerpt from frame 1000,
    131 frames where the seam search took 109 (0.84 strides)."""
    f = an.closure_features
    n = f.shape[1]
    w = max(2, int(round(_CLOSURE_WINDOW_S * an.fps)))
    lo = max(2, int(math.ceil((1.0 - _SHORT_CYCLE_SLACK) * period)))
    hi = min(n - 2, int((n - 1) / 1.05), int(_SLOWEST_STRIDE_S * an.fps))
    s1 = np.concatenate([np.zeros((f.shape[0], 1)), np.cumsum(f, axis=1)], axis=1)
    s2 = np.concatenate([np.zeros((f.shape[0], 1)), np.cumsum(f * f, axis=1)], axis=1)
    best: tuple[float, int, int] | None = None
    for length in range(lo, hi + 1):
        first, stop = max(w, _short_fade(length, n)), n - length - w
        if stop <= first:
            continue
        starts = np.arange(first, stop)
        # Summed variance of each window of `length` frames, from running sums
        # (the starts are consecutive: slices, not gathers).
        ends = slice(first + length, stop + length)
        mean = (s1[:, ends] - s1[:, first:stop]) / length
        spread = 2.0 * ((s2[:, ends] - s2[:, first:stop]) / length - mean * mean).sum(axis=0)
        seam = seam_costs(f, starts, length, an.fps, features=f) * f.shape[0]
        closure = np.where(spread > 0, seam / np.where(spread > 0, spread, 1.0), np.inf)
        i = int(np.nanargmin(closure))
        if best is None or closure[i] < best[0]:
            best = (float(closure[i]), int(starts[i]), length)
    return best if best is not None and best[0] <= CYCLE_CLOSURE else None


def _blocks_closure(an: _Analysis, period: float
                    ) -> tuple[str | None, tuple[float, int, int] | None, str]:
    """LCT blocks of ``period`` frames need the pose to come back after it
    somewhere in the clip: (why not, in words, or None; the short clip's
    cycle that does come back, to splice instead, or None; a note on it)."""
    p = int(round(period))
    closure, start = an.best_closure(p)
    if closure <= CYCLE_CLOSURE:
        return None, None, ""
    # A part of a stride taken for the cycle: a clip that holds a whole one is
    # spliced on it (the circle walk's 1.2 strides, whose 44-frame period is
    # 0.58 of its stride).
    closed = an.closed_cycle(period)
    if closed is None:
        return (f"no stride repeats in the clip: nowhere does its pose come back after the "
                f"{p}-frame cycle; at best (from frame {start}) its end is "
                f"{_closure_words(closure)}"), None, ""
    return None, closed, (f"the {p}-frame cycle does not come back to its start anywhere (at "
                          f"best {closure:.2f}): {_closed_words(closed)}")


def _short_closure(an: _Analysis, start: int, seam: int, period: float
                   ) -> tuple[str | None, tuple[float, int, int] | None, str]:
    """The cycle cut from a short clip (frames ``start … start + seam − 1``,
    the seam search's) must come back to its start: (why not, in words, or
    None; the cycle that does, to splice instead, or None; a note on it)."""
    unclosed = _unclosed_cycle(an, start, seam, window=True)
    if unclosed is None:
        return None, None, ""
    closed = an.closed_cycle(period)
    if closed is None:
        return unclosed, None, ""
    return None, closed, (f"the {seam}-frame cycle whose end meets its start best does not "
                          f"come back to it: {_closed_words(closed)}")


def _closed_words(closed: tuple[float, int, int]) -> str:
    closure, start, length = closed
    return (f"the {length}-frame cycle from frame {start} does (closure {closure:.2f} ≤ "
            f"{CYCLE_CLOSURE:.2f}), the one it repeats")


def _not_a_cycle(an: _Analysis, base: dict[str, Any], words: str, why: str) -> _Decision:
    """``auto``'s decision for a cycle candidate that does not come back
    (``words``): motion with no cycle, reparametrized; ``why``: what the
    detection said."""
    travel = "" if an.speed is None else f", the root travels {an.speed:.2f} hip heights/s"
    return _Decision("reparam", "reparam", f"{words}; taken for no cycle ({why}){travel}: "
                     "smooth spline time reparametrization (ref. [6])", **dict(base, cyclic=False))


_PHRASE_LOOP_RATE = 0.10  # a loop of whole phrases may change the cadence this much


def _phrase_loop_keeps_cadence(n_out: int, phrase: int, k: int, stride: float) -> bool:
    """Whether a loop of ``k`` whole phrases in ``n_out`` frames keeps the
    cadence within :data:`_PHRASE_LOOP_RATE`, or at least as well as whole
    strides of ``stride`` frames would (a phrase loop also closes the path)."""
    change = abs(k * phrase / n_out - 1.0)
    if change <= _PHRASE_LOOP_RATE or not (math.isfinite(stride) and stride > 2):
        return True
    strides = max(1, round(n_out / stride))
    return change <= abs(strides * stride / n_out - 1.0)


def _phrase_loop_plays_the_pace(n_out: int, phrase: int, k: int, stride: float) -> bool:
    """Whether an LCT loop of ``k`` whole phrases in ``n_out`` frames is the
    loop: it plays them within ``SHORT_LOOP_PACE`` of their captured pace (the
    loop pace bar), or keeps the cadence as :func:`_phrase_loop_keeps_cadence`
    asks (within 10%, or as well as whole strides).

    A clip repeats a phrase where its poses match as no two strides do, so a
    loop of its strides joins strides that differ: the Mixamo circle walk's
    stride loops read pose novelty p99 1.60–2.00 at every length
    bench/loop_lengths.py tries (3.1–14.2 s), its phrase loops 0.78–0.82.
    Within 10% only, its 5.19, 7.5, 11.06, 11.2 and 14.24-s loops were
    strides (p99 1.60–1.95); in the band they are one or two phrases played
    0.83–1.20× as long as captured, the root's travel per cycle kept."""
    return (SHORT_LOOP_PACE[0] <= n_out / (k * phrase) <= SHORT_LOOP_PACE[1]
            or _phrase_loop_keeps_cadence(n_out, phrase, k, stride))


def _phrase_loop_trade(n_out: int, phrase: int, k: int, stride: float) -> str:
    """The words a phrase loop's reason adds where whole strides would have kept
    the cadence (:func:`_phrase_loop_keeps_cadence` says no): what the loop gave up for phrases (the circle walk
    looped to 7.5 s: 6 strides of 75.0 would keep it; one phrase plays 1.20×
    as long as captured)."""
    if _phrase_loop_keeps_cadence(n_out, phrase, k, stride):
        return ""
    strides = max(1, round(n_out / stride))
    return (f", played {n_out / (k * phrase):.2f}× as long as captured; whole strides "
            f"({strides} of {stride:.1f} frames) would keep the cadence closer but join "
            "strides that differ")


def _decide(an: _Analysis, *, method: str, loop: bool, n_out: int) -> _Decision:
    """Stage 2b: the path. ``auto`` never gives a clip that walks (a cycle, or a
    root that travels with its legs in anti-phase) to a path that changes its cadence."""
    n = an.sig.x.shape[1]
    base = an.base()
    unclosed = (_unclosed_cycle(an, 0, an.seam, window=False)
                if an.seam is not None and method == "auto" else None)
    if unclosed is not None:
        return _not_a_cycle(an, base, unclosed, f"the whole-clip seam gave a period of {an.seam} "
                            f"frames, confidence {an.confidence:.2f}")
    if an.seam is not None:
        seam, k = an.seam, max(1, int(round(n_out / an.seam)))
        base.update(period=float(seam), cycles_in=n / seam)
        what = (f"one loopable cycle: the clip's end meets its start (period {seam} frames from "
                f"the whole-clip seam, confidence {an.confidence:.2f}): ")
        if an.repeat is None and loop:
            return _Decision("tile", "lct", what + f"{k} whole cycles on a circle",
                             seam_period=seam, **base)
        if an.repeat is None:
            # Fewer frames than the cycle: a stretch of it, no step across its
            # seam (open, the seam is the asset's own; Bandai's: accel p90 1.7).
            first = _likest_start(an.sig, seam, n_out, circular=n_out > seam)
            how = ("whole cycles laid end to end" if n_out >= seam else
                   f"{n_out} of its {seam} frames, fewer than one cycle")
            return _Decision("tile", "lct", what + how + (
                f", from the cycle's frame {first} (the phase whose part cycle leaves the "
                "output's amplitude and speed the input's)" if first else ""),
                seam_period=seam, first=first, **base)
        what = (f"the clip repeats itself every {seam} frames ({seam / an.period:.2f} strides "
                f"of {an.period:.2f}, its poses matching there as no two strides do): that "
                "phrase of strides is the cycle, ")
        if loop and _phrase_loop_plays_the_pace(n_out, seam, k, an.period):
            return _Decision("tile", "lct", what + f"{k} whole phrases on a circle"
                             + _phrase_loop_trade(n_out, seam, k, an.period),
                             seam_period=seam, **base)
        if loop:
            # Whole phrases would change the cadence more than whole strides
            # (the circle walk looped to 3.7 s: one 376-frame phrase in 222
            # frames, steps 69% quicker): the strides are looped as any walk's.
            # Its strides differ (they bend differently), so the loop is the
            # stretch of consecutive strides that closes best, as a walker's.
            base.update(period=an.period, cycles_in=an.cycles_in, cyclic=False)
            return _cyclification(an, method=method, loop=loop, n_out=n_out, base=base, why=(
                f"a clip that repeats itself every {seam} frames ({seam / an.period:.2f} strides "
                f"of {an.period:.2f}); {n_out} frames hold no whole number of phrases played "
                f"{SHORT_LOOP_PACE[0]:g}–{SHORT_LOOP_PACE[1]:g}× as fast as captured, so its strides "
                "are looped"))
        end = an.repeat_end
        if n_out <= end + 1:
            # Compressing: any window of the clip before its jump back is the
            # input's own frames; the one that moves most like the clip.
            first = _likest_window(an, n_out, end)
            return _Decision("tile", "lct", what + (
                f"its frames {first}…{first + n_out - 1} played (of the windows of {n_out} "
                f"frames up to frame {end}, the one whose pelvis speed and turning over each "
                f"second are farthest inside {_WINDOW_BARS[0]:.0%} and {_WINDOW_BARS[1]:.0%} of "
                "the clip's)"), seam_period=seam, repeat_end=end,
                first=first, **base)
        return _Decision("tile", "lct", what + f"the clip played to frame {end}, then its last "
                         "phrase again and again", seam_period=seam, repeat_end=end, **base)
    if method in ("reparam", "resample", "harmonic"):
        return _Decision(method, method, "requested", source=an if method == "harmonic" else None,
                         **base)
    if method == "auto" and not an.cyclic and not (an.walks and an.has_period):
        why = ("no cycle found" if not an.has_period else
               f"no reliable cycle (confidence {an.confidence:.2f} < {_CYCLIC_CONFIDENCE})")
        travel = "" if an.speed is None else f", the root travels {an.speed:.2f} hip heights/s"
        return _Decision("reparam", "reparam",
                         f"{why}{travel}: smooth spline time reparametrization (ref. [6])", **base)
    if not an.has_period:
        raise ParameterError(f"method={method!r} needs a cycle, and none was found in this clip",
                             parameter="method")
    # A cycle (or a walker whose pace changes): cyclification, the cadence kept.
    period, confidence = an.period, an.confidence
    if an.cyclic:
        why = f"cyclic: period {period:.2f} frames, confidence {confidence:.2f}, {an.cycles_in:.2f} cycles"
    elif an.walks:
        why = (f"a walker (the root travels {an.speed:.2f} hip heights/s, legs in anti-phase or "
               f"a period track that holds) with a period of {period:.2f} frames whose "
               f"whole-clip confidence is {confidence:.2f}: the pace may change")
    else:
        why = f"the cycle is unreliable (confidence {confidence:.2f})"
    if method != "auto":
        why = "requested; " + why
    return _cyclification(an, method=method, loop=loop, n_out=n_out, base=base, why=why)


def _cyclification(an: _Analysis, *, method: str, loop: bool, n_out: int,
                   base: dict[str, Any], why: str) -> _Decision:
    """Stage 2b, a clip with a cycle: LCT blocks (a pace warp where the pace
    changes), or, too short for them, a cycle splice (a loop: its first cycle)."""
    n = an.sig.x.shape[1]
    period, cycles_in = base["period"], base["cycles_in"]
    cyclic, confidence = base["cyclic"], base["confidence"]
    notes: list[str] = []
    nearest = an.sig.pose is not None
    plan = _plan(n, n_out, period, loop=loop, nearest=nearest)
    stride = stretch = None  # a paced loop's: the clip's median stride, its stretch
    # A loop of a cyclic clip samples the whole clip on a uniform warp; a loop
    # of a walker whose pace changes repeats its best stretch (_paced_plan).
    if plan is not None and cycles_in is not None and (not cyclic or not loop and (
            cycles_in >= _PACE_CYCLES and confidence < _PACE_MAX_CONFIDENCE)):
        paced = _paced_plan(an, n_out, loop=loop, nearest=nearest)
        if paced is not None:
            plan, cycle, note, stretch = paced
            # The stride the marks found, not the whole-clip period (on PFNN
            # Flat09 two run strides, 231 frames): a one-block loop closes a stride.
            period, cycles_in = cycle, n / cycle
            base.update(period=period, cycles_in=cycles_in)
            notes.append(note)
            why += f"; its cycles found pose to pose (stride marks, blocks of {cycle:.2f} frames)"
            if loop:
                stride = float(np.median(np.diff(an.stride_marks)))
    # A loop whose blocks are all one source block would fade that cycle's end
    # into its start over a whole cycle (every frame a mix of two cycles: pose
    # novelty median 0.51 on a 2.3-cycle CMU walk): its best cycle, closed.
    one_block = plan is not None and loop and bool(np.ptp(plan.positions) == 0)
    closed = None
    if method == "auto" and plan is not None and not one_block:
        unclosed, closed, note = _blocks_closure(an, period)
        if unclosed is not None:
            return _not_a_cycle(an, base, unclosed, why)
        if closed is not None:
            plan, cycles_in = None, n / closed[2]
            notes.append(note)
    if plan is None or one_block:
        if n - 1 <= 1.05 * period:
            if method != "auto":
                raise ParameterError(
                    f"method={method!r}: the clip holds {cycles_in:.2f} cycles of {period:.2f} "
                    "frames; cyclification needs a little more than one", parameter="method")
            return _Decision("reparam", "reparam", why + f"; only {cycles_in:.2f} cycles, too "
                             "few to repeat one: smooth spline time reparametrization (ref. [6])",
                             **base)
        if one_block and stretch is not None:  # a paced loop: a cycle of its gait (_gait_cycle)
            closed, (start, seam), notes[-1] = _gait_cycle(an, stretch, n_out)
        else:
            start, seam = an.short_cycle(period) if closed is None else closed[1:]
        if method == "auto" and closed is None:
            unclosed, closed, note = _short_closure(an, start, seam, period)
            if unclosed is not None:
                return _not_a_cycle(an, base, unclosed, why)
            if closed is not None:
                start, seam = closed[1:]
                notes.append(note)
        if closed is None and seam != int(round(period)):
            notes.append(f"the cycle of {period:.2f} frames is taken as {seam}: the lag at which "
                         "the pose and its motion come back closest")
        if loop:
            base.update(period=float(seam), cycles_in=n / seam)
            short = ("one LCT block" if one_block else "too short for LCT blocks")
            return _Decision("tile", "lct", why + f"; {cycles_in:.2f} cycles, {short}: the "
                             f"{seam}-frame cycle from frame {start} whose end meets "
                             "its start best, closed into a loop", seam_period=seam,
                             loop_start=start, notes=tuple(notes), **base)
        base.update(period=float(seam), cycles_in=n / seam)
        how = (f"its middle {n_out} frames at its own rate (fewer frames than the clip holds)"
               if n_out <= n else "whole cycles repeated, cross-faded at the same phase")
        return _Decision("cycle-splice", "lct", why + f"; {cycles_in:.2f} cycles, too short for "
                         f"LCT blocks: {how}", notes=tuple(notes), **base)
    path = "lct-coefficients" if method == "lct-coefficients" else "overlap-add"
    how = ("forward LCT, the coefficient image's time axis dilated (Fig. 5), inverse LCT"
           if path == "lct-coefficients" else
           "one-cycle blocks overlap-added (the LCT dilation's time-domain form)")
    if loop:
        how += ", on a circle"
    return _Decision(path, "lct", f"{why}: {how}", plan=plan, notes=tuple(notes), stride=stride,
                     **base)


def _open_plan_own_cadence(g: _Plan, n_frames: int, n_out: int, first: int,
                           compression: "_Compression | None" = None) -> _Plan:
    """Whole source blocks on a variable-rate warp, each played at its own
    cadence: output block ``j`` shows source block ``p_j`` for as many frames
    as that block lasted in the source (frame for frame on the source's own
    time map), and ``p_j`` is the block that starts nearest the source time
    the output block's start stands for, ``t_out / s``. Compressing, the
    blocks are chosen (:func:`_compression_choices`): of the choices that
    keep each stretch's share of time, the one whose root speed and turning,
    as the yardstick reads them, are nearest the clip's (:func:`_rate_error`),
    then changed a block at a time while that error falls and every join
    stays one the choices may take (:func:`_refined_picks`). Stretching
    (with root rates), every block is shown in order, repeated by the same
    time share at ``s`` and judged by the same error, plus how far the time
    map and the root's route stray from the input's (:func:`_stretched`).
    Where two blocks that were not neighbours meet, the fade is short
    (``short_jumps``). (Timing the output by the source time instead would
    play a 78-frame stride over the 107 frames of the stride beside it.)"""
    n_block, q, warp = g.block_length, g.offset, g.warp_frames
    assert warp is not None
    frames = np.arange(n_frames, dtype=np.float64)
    s = n_out / n_frames
    lo_rate, hi_rate = warp[1] - warp[0], warp[-1] - warp[-2]

    def time_at(z: np.ndarray) -> np.ndarray:  # source frame time of warped sample z (u = z − q)
        u = np.asarray(z, dtype=np.float64) - q
        t = np.interp(u, warp, frames)
        return t + np.minimum(u, 0.0) / lo_rate + np.maximum(u - warp[-1], 0.0) / hi_rate

    def sample_of(t: np.ndarray) -> np.ndarray:  # warped sample z of source frame time t
        u = np.interp(t, frames, warp)
        u += np.minimum(t, 0.0) * lo_rate + np.maximum(t - (n_frames - 1), 0.0) * hi_rate
        return u + q

    starts = time_at(np.arange(g.n_blocks_in + 1, dtype=np.float64) * n_block)
    stretching = s >= 1 and compression is not None
    # Block 1 follows block 0 (the first frame may lie in block 0's fade-out);
    # a stretch may then repeat it, when it is a clean interior block.
    head = [0] if (s < 1 and q < n_block - n_block // 2) or (stretching and first <= 1) else [0, 1]
    end = float(starts[len(head)])
    lo = max(first, head[-1] + 1)
    joins = None  # compressing with a _Compression: the joins its choices may take
    if s >= 1:
        choices: list[np.ndarray | None] = [None]
    elif compression is None:
        choices = [_even_picks(starts, first, g.interior, head[-1], end, n_out)]
    else:
        choices, joins = _compression_choices(starts, first, g.interior, head[-1], end, n_out,
                                              compression)
    step = float(np.median(np.diff(starts)[lo : g.interior + 1])) if lo <= g.interior else 1.0

    def placed(picks: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _placed_blocks(starts, head, picks, first, g.interior, n_out, s)

    if stretching and lo <= g.interior:
        errors = partial(_stretch_errors, placed, compression, s, step)
        shown, j, source = placed(_stretched(errors, starts, lo, g.interior, end, n_out, s, step))
    else:
        shown, j, source = _best_picks(placed, choices, joins, compression, head[-1], lo, g.interior)
    sample_at = j * n_block + (sample_of(source) - shown[j] * n_block)
    return replace(g, positions=shown.astype(np.float64), circular=False, sample_at=sample_at,
                   short_jumps=True)


def _placed_blocks(starts: np.ndarray, head: list[int], picks: np.ndarray | None, first: int,
                   last: int, n_out: int, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The output's blocks (:func:`_own_cadence_blocks`) as (the source block of
    each output block, the output block of each frame, the source time each
    frame shows) [shapes=(n_blocks,), (n_out,), (n_out,)]."""
    shown, begin = _own_cadence_blocks(starts, head, picks, first, last, n_out, s)
    # The output block of each frame, the last that begins at or before
    # it (frame i >= begin ⇔ i >= ceil(begin); -1 before the first),
    # then the source time each frame shows.
    i = np.arange(n_out, dtype=np.float64)
    edges = np.clip(np.ceil(begin), 0, n_out).astype(np.intp)
    counts = np.diff(edges, prepend=0, append=n_out)
    j = np.repeat(np.arange(-1, shown.size), counts)
    return shown, j, np.repeat(starts[shown[[-1, *range(shown.size)]]], counts) + (
        i - np.repeat(begin[[-1, *range(begin.size)]], counts))


def _stretch_errors(placed: Callable[[np.ndarray | None], tuple[np.ndarray, np.ndarray, np.ndarray]],
                    compression: "_Compression", s: float, step: float, picks: list[np.ndarray]
                    ) -> list[float]:
    """Stretching: the rate error of each choice of blocks (laid out by
    ``placed``: :func:`_placed_blocks`), plus its time map's (mean |source
    time − t / s| in blocks of ``step`` frames) and route's (the period track
    and the envelope compare the output at t with t / s)."""
    sources = np.stack([placed(p)[2] for p in picks])
    i = np.arange(sources.shape[1], dtype=np.float64)
    shown = _shown_frames(sources, compression.rates.shape[1])
    rate = _rate_errors(compression.rates, shown, compression.clip)
    lag = (np.abs(sources - i / s).mean(axis=1)).tolist()
    if compression.route is None:
        route = [0.0] * len(picks)
    else:
        n_route = compression.route.heading.size - 1
        route = _route_errors(compression.route, shown if n_route == compression.rates.shape[1]
                              else _shown_frames(sources, n_route))
    return [e + _STRETCH_MAP_WEIGHT * m / step + (_STRETCH_ROUTE_WEIGHT * r if compression.route
                                                  is not None else 0.0)
            for e, m, r in zip(rate, lag, route)]


def _best_picks(placed: Callable[[np.ndarray | None], tuple[np.ndarray, np.ndarray, np.ndarray]],
                choices: list[np.ndarray | None], joins: np.ndarray | None,
                compression: "_Compression | None", shown: int, lo: int, last: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of the ``choices`` of blocks (each laid out by ``placed``: :func:`_placed_blocks`),
    the one whose root rates are nearest the clip's (:func:`_rate_error`), then
    changed a block at a time while that error falls and every join (from the
    last block ``shown`` before them) stays one ``joins`` allows
    (:func:`_refined_picks`); one choice is taken as it is."""

    def shows(picks: np.ndarray | None) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        blocks, j, source = placed(picks)
        if len(choices) == 1:
            return 0.0, blocks, j, source
        return _rate_error(compression.rates, source, compression.clip), blocks, j, source

    best, best_picks = None, None
    for picks in choices:
        got = shows(picks)
        if best is None or got[0] < best[0] - 1e-12:
            best, best_picks = got, picks
    if best_picks is not None and joins is not None and len(choices) > 1:

        def error_of(p: np.ndarray) -> float:
            return shows(p)[0] if joins[[shown, *p[:-1]], p].all() else math.inf

        best = shows(_refined_picks(best_picks, error_of, lo, last))
    assert best is not None
    return best[1], best[2], best[3]


def _own_cadence_blocks(starts: np.ndarray, head: list[int], picks: np.ndarray | None,
                        first: int, last: int, n_out: int, s: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(the source block of each output block, the output frame it begins at):
    ``head``, then ``picks``, then, until the last frame (and two more) lies
    left of the last block's middle, the block that starts nearest the source
    time the output block starts at."""
    lasts = np.diff(starts)
    positions, begins = list(head), [float(v) for v in starts[: len(head)]]
    end = float(starts[len(head)])
    if picks is not None and picks.size:  # (a running sum, as one cumsum: the same floats)
        ends = np.cumsum(np.concatenate([[end], lasts[picks]]))
        positions += picks.tolist()
        begins += ends[:-1].tolist()
        end = float(ends[-1])
    while begins[-1] + 0.5 * lasts[positions[-1]] <= n_out + 1.0:
        b = int(np.clip(np.argmin(np.abs(starts[:-1] - end / s)), first, last))
        if b == positions[-1] == last and last + 1 < lasts.size and (
                end + 0.5 * lasts[last + 1] > n_out + 1.0):
            b = last + 1  # the output ends on the clip's own last frames, not on its last cycle again
        positions.append(b)
        begins.append(end)
        end += lasts[b]
    return np.array(positions, dtype=np.intp), np.array(begins)


def _even_picks(starts: np.ndarray, first: int, last: int, shown: int, end: float,
                n_out: int, lead: float = 0.0) -> np.ndarray | None:
    """Compressing: source blocks after ``shown`` (each once, in order, from
    ``first … last``; block ``b`` lasts ``starts[b + 1] − starts[b]``) that carry
    the output from frame ``end`` past ``n_out`` (its last frame, and two more,
    left of the last block's middle) while keeping each stretch's share of
    time: a block is kept when keeping it brings the output's end nearer to
    ``ρ`` times the source time where the block ends, plus ``lead`` blocks
    (:func:`_time_share`), with the smallest ``ρ`` that reaches ``n_out``;
    None when even all of them fall short. (Every k-th block by count, on
    cycles of 39–222 frames, played a run section 2.7× too long at ×0.5; a
    rule by source time alone showed the clip's slow last cycle twice.)"""
    lo = max(first, shown + 1)
    if lo > last:
        return None
    lasts = np.diff(starts)
    step = float(np.median(lasts[lo : last + 1]))

    def covers(picks: np.ndarray) -> bool:
        return picks.size > 0 and bool(
            end + lasts[picks[:-1]].sum() + 0.5 * lasts[picks[-1]] > n_out + 1.0)

    def share(rho: float) -> np.ndarray:
        return _time_share(starts, lo, last, end, rho, lead * step)

    if not covers(share(1.0)):
        everything = np.arange(lo, last + 1)
        return everything if covers(everything) else None
    rho_lo, rho_hi = 0.0, 1.0
    for _ in range(30):  # bisection: the fewest blocks that reach n_out
        mid = 0.5 * (rho_lo + rho_hi)
        rho_lo, rho_hi = (rho_lo, mid) if covers(share(mid)) else (mid, rho_hi)
    return share(rho_hi)


@dataclass(frozen=True, eq=False)
class _Compression:
    """What a compression of a pace-varying clip judges its choice of blocks by
    (:func:`_compression_choices`): the root's rates (:func:`_root_rates`),
    and, with a skeleton, how far the fade between two source frames takes a
    foot below the lowest the input reaches (:func:`_fade_dips`; None: not
    judged); a stretch, by the rates and the root's route (:func:`_stretched`)."""

    rates: np.ndarray
    dips: "Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None" = None
    route: "_Route | None" = None  # the input's path on the ground (a stretch's route term)
    clip: _ClipRates = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "clip", _clip_rates(self.rates))


# Compressing: the running-sum search keeps this many partial choices of
# blocks (:func:`_running_sum_picks`), and this many of its finished ones are
# judged beside the time-share leads.
_PICK_BEAM = 64
_PICK_FINISHED = 32
# A choice skips at most this many blocks in a row, and takes no join whose
# fade takes a foot lower than the input's lowest by more than this share of
# the foot's height range (Flat09 ×0.5: blocks 4 → 7 put the toes 0.9 of it
# through the floor).
_PICK_GAP = 4
_FOOT_DIP = 0.3
# ... and keeps its time map within this many typical blocks of the source's
# (the period track compares the output at t with the input at t / s).
_PICK_LAG = 1.0
# Stretching: the time map's error (mean |source time − t / s| in typical
# blocks) weighs this much beside the rate error (0.2: the envelope error of
# the PFNN stretches at or under the nearest-start rule's, but PFNN
# NewCaptures10 x2 0.170 against 0.164); a repeat is changed only where the
# error falls by this much (each change is one block played once more or less).
_STRETCH_MAP_WEIGHT = 0.2
_STRETCH_GAIN = 0.005
# ... and the route's (:func:`_route_error`) this much, beside speed and
# turning (0.03: whole-file PFNN Flat04 ×2 44 units out of its input's box,
# was 154; 0.1 took it to 28 but traded speed for route where the feet stage
# then leaves 1–3% less than the rate error reads: Flat04 ×3.3, 0.968).
_STRETCH_ROUTE_WEIGHT = 0.03


def _compression_choices(starts: np.ndarray, first: int, last: int, shown: int, end: float,
                         n_out: int, compression: _Compression
                         ) -> tuple[list[np.ndarray | None], np.ndarray]:
    """Compressing: the time-share picks started a little early or late
    (:func:`_even_picks`, ``_PICK_LEADS``) and the running-sum picks
    (:func:`_running_sum_picks`), without those that join two blocks across a
    fade that takes a foot through the floor (all of them when every one
    does); and the joins ``a → b`` that may be played (``joins[a, b]``)."""
    lasts = np.diff(starts)
    pairs = [(a, b) for a in range(shown, last + 1)
             for b in range(a + 2, min(a + _PICK_GAP + 1, last + 1))]
    joins = np.zeros((last + 1, last + 1), dtype=bool)  # joins[a, b]: a → b may be played
    joins[np.arange(last), np.arange(1, last + 1)] = True
    if pairs:
        a, b = np.array(pairs).T
        joins[a, b] = True if compression.dips is None else (
            compression.dips(starts[a + 1], starts[b], 0.5 * (lasts[a] + lasts[b])) <= _FOOT_DIP)
    choices = [_even_picks(starts, first, last, shown, end, n_out, lead) for lead in _PICK_LEADS]
    choices += _running_sum_picks(starts, first, last, shown, end, n_out, compression.rates, joins)
    unique = list({() if p is None else tuple(p.tolist()): p for p in choices}.values())
    clean = [p for p in unique if p is not None and joins[[shown, *p[:-1]], p].all()]
    return clean or unique, joins


def _running_sum_picks(starts: np.ndarray, first: int, last: int, shown: int, end: float,
                       n_out: int, rates: np.ndarray, joins: np.ndarray) -> list[np.ndarray]:
    """Compressing: choices of blocks after ``shown`` (each once, in order, from
    ``first … last``, each join ``a → b`` one that ``joins[a, b]`` allows) that
    carry the output from frame ``end`` past ``n_out`` (as :func:`_even_picks`)
    while the output's running sums of time, heading change and root travel
    stay near ``ρ`` times the source's at each block border (ρ maps the
    source from ``end`` to the last block's middle onto the output's frames;
    time within ``_PICK_LAG`` blocks): a beam search over keep/skip, cost Σ
    squared tracking errors in typical blocks. The
    ``_PICK_FINISHED`` cheapest, cheapest first; [] when none reaches
    ``n_out``. (Time maps that only start earlier or later gave Flat09 ×0.5
    a choice between turning 1.21 or 0.92 times the input's.)"""
    lo = max(first, shown + 1)
    if lo > last:
        return []
    lasts = np.diff(starts)
    fps = float(rates[2, 0])
    frames = np.arange(rates.shape[1], dtype=np.float64)
    # Time, heading (deg) and travel at each block border, from block lo on.
    sums = np.stack([starts, *(np.interp(starts, frames, np.cumsum(r) / fps)
                               for r in (rates[1], rates[0]))])
    sums = sums[:, lo:] - sums[:, lo : lo + 1]
    mid = starts[:-1] + 0.5 * lasts
    rho = (n_out + 1.0 - end) / max(float(mid[last] - starts[lo]), 1e-9)
    step = float(np.median(lasts[lo : last + 1]))
    scale = np.array([step, max(float(np.median(np.abs(np.diff(sums[1])))), 5.0 * step / fps),
                      max(float(np.median(np.diff(sums[2]))), 1e-9)])
    # The beam: cost, running sums and last block kept of each partial choice.
    cost, got, kept_last = np.zeros(1), np.zeros((1, 3)), np.array([shown])
    picks: list[tuple[int, ...]] = [()]
    finished: list[tuple[float, tuple[int, ...]]] = []
    for k, b in enumerate(range(lo, last + 1)):
        block = sums[:, k + 1] - sums[:, k]
        block[0] = lasts[b]
        target = rho * sums[:, k + 1]
        can = joins[kept_last, b]
        done = can & (end + got[:, 0] + 0.5 * lasts[b] > n_out + 1.0)
        # It reaches the output's end; the source time left unshown counts,
        # in blocks of the output.
        left = rho * float(mid[last] - mid[b]) / step
        finished += [(float(cost[i]) + left * left, picks[i] + (b,)) for i in np.flatnonzero(done)]
        # Each partial choice skips b, or keeps it (interleaved: skip, keep).
        grow = np.repeat(~done, 2) & np.tile([True, False], done.size)
        grow[1::2] = can & ~done
        origin = np.repeat(np.arange(done.size), 2)[grow]
        keeps = np.tile([False, True], done.size)[grow]
        now = got[origin] + keeps[:, None] * block
        err = (now - target) / scale
        total = cost[origin] + np.einsum("ij,ij->i", err, err)
        near = np.abs(now[:, 0] - target[0]) <= _PICK_LAG * step
        order = np.flatnonzero(near)[np.argsort(total[near], kind="stable")][:_PICK_BEAM]
        cost, got = total[order], now[order]
        kept_last = np.where(keeps[order], b, kept_last[origin[order]])
        picks = [picks[origin[i]] + ((b,) if keeps[i] else ()) for i in order]
    finished.sort(key=lambda t: t[0])
    return [np.array(p, dtype=np.intp) for _, p in finished[:_PICK_FINISHED]]


def _refined_picks(picks: np.ndarray, error_of, lo: int, last: int) -> np.ndarray:
    """Compressing: ``picks`` (increasing blocks of ``lo … last``) changed one
    block at a time while that lowers ``error_of(picks)`` (:func:`_rate_error`):
    a pick moved to the block before or after it, dropped, or a block added.
    Whole strides differ in the root's speed (PFNN Flat09's run strides: 13–35
    file units/s), so a time share alone is off by up to a third in speed
    (Flat09 ×0.5, the root rows' reading: 0.94–1.34 over the five time maps;
    refined: 0.98 in pose space)."""
    current = [int(b) for b in picks]
    error = error_of(np.array(current, dtype=np.intp))
    for _ in range(2 * (last - lo + 1)):
        options = [current[:k] + current[k + 1 :] for k in range(len(current))]
        options += [sorted(current + [b]) for b in range(lo, last + 1) if b not in current]
        for k, b in enumerate(current):
            for moved in (b - 1, b + 1):
                if lo <= moved <= last and moved not in current:
                    options.append(sorted(current[:k] + [moved] + current[k + 1 :]))
        scored = [(error_of(np.array(o, dtype=np.intp)), o) for o in options if o]
        e, o = min(scored, key=lambda v: v[0]) if scored else (math.inf, current)
        if e >= error - 1e-9:
            break
        current, error = o, e
    return np.array(current, dtype=np.intp)



def _stretched(errors, starts: np.ndarray, lo: int, last: int, end: float, n_out: int, s: float,
               step: float) -> np.ndarray:
    """Stretching: the blocks played from output frame ``end`` on. The
    time-share picks started a little early or late (:func:`_stretch_picks`,
    ``_PICK_LEADS``) are judged by ``errors`` (a list of choices → their
    errors, scored ``_STRETCH_BATCH`` at a time), the best then changed a
    repeat at a time while that error falls (:func:`_refined_repeats`). Each choice is ended by the
    block after the last interior one, in whose first half the output ends:
    the clip's own last frames (its second half lies past them), and
    :func:`_ended` repeats ``last`` as often as that takes. (Without it the
    output ended a block and a half short of the clip's end, and a held pose
    kept after the clip (clip_ends) was met by another jump: whole-file
    PFNN Flat04 ×2, jump p90 1.81.)"""
    lasts = np.diff(starts)
    tail = [last + 1] if last + 1 < lasts.size else []

    known: dict[tuple[int, ...], float] = {}  # (options that end alike are judged once)

    def errors_of(bodies: list[np.ndarray]) -> list[float]:
        keys = [tuple(_ended(b, lasts, end, n_out, tail).tolist()) for b in bodies]
        fresh = list(dict.fromkeys(k for k in keys if k not in known))
        for at in range(0, len(fresh), _STRETCH_BATCH):
            batch = fresh[at : at + _STRETCH_BATCH]
            known.update(zip(batch, errors([np.array(k, dtype=np.intp) for k in batch])))
        return [known[k] for k in keys]

    choices = list({tuple(p.tolist()): p for p in (_stretch_picks(starts, lo, last, end, n_out, s,
                                                                  lead * step)
                                                   for lead in _PICK_LEADS)}.values())
    scored = errors_of(choices)
    body = choices[scored.index(min(scored))]
    return _ended(_refined_repeats(body, errors_of, lo, last), lasts, end, n_out, tail)


# A stretch scores this many choices in one pass (rows of ~n_out source times).
_STRETCH_BATCH = 32


def _ended(body: np.ndarray, lasts: np.ndarray, end: float, n_out: int, tail: list[int]
           ) -> np.ndarray:
    """``body`` (blocks played from output frame ``end`` on; block ``b`` lasts
    ``lasts[b]``) then ``tail``, with the body's last block repeated, or
    its repeats dropped, until the output's end (its last frame, and two
    more) lies left of the last block's middle, and would not without it."""
    picks = body.tolist()

    def reach(p: list[int]) -> float:  # the middle of the last block, in output frames
        p = p + tail
        return float(end + lasts[p[:-1]].sum() + 0.5 * lasts[p[-1]])

    while reach(picks) <= n_out + 1.0:
        picks.append(picks[-1])
    while len(picks) > 1 and picks[-1] == picks[-2] and reach(picks[:-1]) > n_out + 1.0:
        picks.pop()
    return np.array(picks + tail, dtype=np.intp)


def _stretch_picks(starts: np.ndarray, lo: int, last: int, end: float, n_out: int, s: float,
                   lead: float = 0.0) -> np.ndarray:
    """Stretching: every source block of ``lo … last`` in order, each played
    as many times in a row as keeps the output's end after it nearest ``s``
    times the source time where it ends, plus ``lead`` frames
    (:func:`_time_share` with repeats). (The block that starts nearest
    ``t_out / s`` alone showed PFNN Flat09's last walk block 7 times at ×3.3:
    root speed 0.956.)"""
    return _time_share(starts, lo, last, end, s, lead, repeats=True)


def _refined_repeats(picks: np.ndarray, errors_of, lo: int, last: int) -> np.ndarray:
    """Stretching: ``picks`` (blocks of ``lo … last`` in order, each repeated)
    changed one repeat at a time while that lowers its error (``errors_of``:
    a list of choices → their errors, each round's options at once) by
    ``_STRETCH_GAIN`` or more (:func:`_rate_error` and the time map): a
    repeat moved to the block before or after it, dropped, or added. Every
    block is kept at least once: the clip's turns in their order. (Whole
    strides differ in speed, and the time share repeats whichever ends
    nearest its mark: Flat09 ×2, root speed 1.056.)"""
    blocks = np.arange(lo, last + 1)
    counts = np.bincount(picks - lo, minlength=blocks.size)
    error = errors_of([picks])[0]
    for _ in range(2 * int(counts.sum())):
        options = []
        for a in range(blocks.size):
            for b in (a - 1, a + 1, None) if counts[a] > 1 else ():
                if b is None or 0 <= b < blocks.size:  # None: a's repeat dropped
                    moved = counts.copy()
                    moved[a] -= 1
                    if b is not None:
                        moved[b] += 1
                    options.append(moved)
            added = counts.copy()
            added[a] += 1
            options.append(added)
        scored = errors_of([np.repeat(blocks, c) for c in options])
        e = min(scored)
        k = scored.index(e)  # (the first of equals)
        if e > error - _STRETCH_GAIN:
            break
        counts, error = options[k], e
    return np.repeat(blocks, counts)

# The time-share picks are tried started this share of a block early … late.
_PICK_LEADS = (0.0, -0.25, 0.25, -0.5, 0.5)


@dataclass(frozen=True)
class _ClipRates:
    """The clip's own side of :func:`_rate_error`: its mean speed, its turning
    (:func:`_turning` of its heading), its net heading change per frame."""

    speed: float
    turning: float
    route: float


def _clip_rates(rates: np.ndarray) -> _ClipRates:
    fps = float(rates[2, 0])
    heading_in = np.cumsum(rates[1]) / fps + rates[3]
    return _ClipRates(speed=rates[0].mean(), turning=_turning(heading_in, fps),
                      route=(heading_in[-1] - heading_in[0]) / (rates.shape[1] - 1))


def _rate_error(rates: np.ndarray, source: np.ndarray, clip: _ClipRates | None = None) -> float:
    """How far an output showing the source frame times ``source`` is from the
    clip in the root's mean speed and in its turning as the yardstick reads
    it (the hips' heading over a second, :func:`_turning`): Σ |log ratio|,
    plus ``_ROUTE_WEIGHT`` times how far the heading it ends on, per frame, is
    from the clip's, in the clip's turning. ``rates`` [shape=(4, n_frames)]:
    :func:`_root_rates`; ``clip``: :func:`_clip_rates` of them (made here when
    not given). (The root's turning row alone, without the hips' own
    swing, misread Flat09 ×0.5 by up to 8%.)"""
    return _rate_errors(rates, _shown_frames(source[None], rates.shape[1]), clip)[0]


def _shown_frames(sources: np.ndarray, n_frames: int) -> np.ndarray:
    """The source frame nearest each source time, within the clip's ``n_frames``."""
    return np.clip(np.round(sources).astype(np.intp), 0, n_frames - 1)


def _rate_errors(rates: np.ndarray, shown: np.ndarray, clip: _ClipRates | None = None
                 ) -> list[float]:
    """:func:`_rate_error` of each row of ``shown`` [shape=(n_options,
    n_out)] (:func:`_shown_frames` of the source times), the same floats as
    one call per row (row-wise reductions, then :func:`_rate_scores`), in one
    pass of NumPy calls (a stretch scores 100–400 choices of ~8000 frames)."""
    clip = _clip_rates(rates) if clip is None else clip
    fps = float(rates[2, 0])
    # The output's heading: the root's turning integrated over what it shows,
    # plus the hips' heading about the root's at each frame shown.
    heading = np.cumsum(rates[1][shown], axis=1) / fps + rates[3][shown]
    speeds, turnings = rates[0][shown].mean(axis=1), _turning(heading, fps)
    nets = (heading[:, -1] - heading[:, 0]) / max(heading.shape[1] - 1, 1)
    return _rate_scores(speeds, turnings, nets if heading.shape[1] > 1 else None, clip).tolist()


def _rate_scores(speeds: np.ndarray, turnings: np.ndarray | float, nets: np.ndarray | float | None,
                 clip: _ClipRates) -> np.ndarray:
    """The rate error of each option [shape=speeds.shape] from its mean speed,
    its turning (:func:`_turning`) and its net heading change per frame
    (None: not scored): Σ |log ratio| against the clip's speed and turning
    (a rate at or under 1e-9 on either side scores 0), plus
    ``_ROUTE_WEIGHT`` times how far the net is from the clip's, in the
    clip's turning. The one scoring of :func:`_rate_errors` (an open
    stretch's or compression's blocks) and :func:`_loop_rate_error` (a paced
    loop); a compression's window is scored by the bars
    (:func:`_window_rate_errors`)."""
    speeds = np.asarray(speeds, dtype=np.float64)
    error = np.zeros(speeds.shape)
    for got, want in ((speeds, clip.speed), (np.broadcast_to(turnings, speeds.shape), clip.turning)):
        if want > 1e-9:
            error += np.where(got > 1e-9, np.abs(np.log(np.maximum(got, 1e-300) / want)), 0.0)
    if clip.turning > 1e-9 and nets is not None:
        # The route: a walker that turns left and right as much as the clip
        # can still end facing elsewhere (whole-file Flat04 ×0.5 turned 509°
        # where the clip's 727° at ×0.48 is 348°, and its kept tail then
        # jumped 153°).
        error += _ROUTE_WEIGHT * np.abs(nets - clip.route) / clip.turning
    return error


# ... weighed this much beside speed and turning (0.3 chose Flat09 ×0.5 blocks
# whose feet slide 4.1 times the input's; 0.1 keeps the bench's choices).
_ROUTE_WEIGHT = 0.1


def _turning(heading: np.ndarray, fps: float) -> float:
    """Mean size of the heading's change over a second (its mean over the
    whole seconds that fit, per frame); of each row, along the last axis, of
    a 2-D ``heading`` (each row's figure as its own 1-D call's)."""
    k = min(max(1, int(fps)), heading.shape[-1] - 1)
    if k < 1:
        return 0.0 if heading.ndim == 1 else np.zeros(heading.shape[:-1])
    mean = np.abs(heading[..., k:] - heading[..., :-k]).mean(axis=-1) / k
    return float(mean) if heading.ndim == 1 else mean


def _compression(an: _Analysis) -> _Compression | None:
    """What a compression of ``an``'s clip judges its blocks by, or None (no root rates)."""
    rates = _root_rates(an)
    if rates is None:
        return None
    facts = _posed_facts(an)
    dips = None if facts is None or not facts.points else partial(_fade_dips, an)
    return _Compression(rates, dips, _route(an.sig, an.fps))


@dataclass(frozen=True, eq=False)
class _Route:
    """The input root's path on the ground, for a stretch's route term
    (:func:`_route_error`): its heading and path in its own frame (heading 0
    at frame 0), from its heading-frame velocity and turning as
    :func:`motioncore.pose_signals.from_pose_signals` lays them."""

    heading: np.ndarray  # (n_frames + 1,) radians turned before each frame
    path: np.ndarray  # (n_frames + 1, 2) x, z before each frame's step
    start_heading: float  # radians
    scale: float  # the world path's RMS distance from its centroid (units)
    corner: np.ndarray  # (2,) world x, z of the distance grid's first cell
    cell: float  # the grid's cell size (units)
    distance: np.ndarray  # each cell's distance to the world path (units)


# The route term reads every this many frames of an output's path, on a grid
# of distances to the input's path with this many cells to the path's RMS
# radius, reaching that radius past the path on every side (at most
# _ROUTE_GRID cells a side).
_ROUTE_STEP = 10
_ROUTE_CELLS = 48
_ROUTE_GRID = 1024


def _route(sig: _Signals, fps: float) -> _Route | None:
    """:class:`_Route` of the input's root, or None (no root travel)."""
    root = None if sig.pose is None else sig.pose.root
    if root is None:
        return None
    px, _, pz = root.pos_rows
    zero = np.zeros(sig.x.shape[1])
    side, fwd = (sig.x[r] / fps if r >= 0 else zero for r in (px, pz))
    turn = np.radians(sig.x[root.rot_row("Y")]) / fps if root.rot is not None else zero
    return _route_of(side, fwd, turn, root.start_heading if root.rot is not None else 0.0)


def _route_of(side: np.ndarray, fwd: np.ndarray, turn: np.ndarray, start_heading: float
              ) -> _Route | None:
    """:class:`_Route` of a root's heading-frame steps (units per frame) and
    turning (radians per frame) from ``start_heading``; None: it stays put."""
    heading = np.concatenate([[0.0], np.cumsum(turn)])
    mid = heading[:-1] + 0.5 * turn
    c, s = np.cos(mid), np.sin(mid)
    path = np.concatenate([np.zeros((1, 2)), np.cumsum(np.stack([c * side + s * fwd,
                                                                 c * fwd - s * side], axis=1), axis=0)])
    world = _turned(path[1:], np.full(len(path) - 1, start_heading))
    scale = float(np.sqrt(((world - world.mean(axis=0)) ** 2).sum(axis=1).mean()))
    if not scale > 1e-9:
        return None
    corner = world.min(axis=0) - scale
    span = np.ptp(world, axis=0) + 2.0 * scale
    cell = max(scale / _ROUTE_CELLS, float(span.max()) / (_ROUTE_GRID - 1))
    on_path = np.ones(tuple(np.ceil(span / cell).astype(int) + 1), dtype=bool)
    on_path[tuple(np.round((world - corner) / cell).astype(np.intp).T)] = False
    return _Route(heading, path, start_heading, scale, corner, cell,
                  ndimage.distance_transform_edt(on_path) * cell)


def _turned(xz: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Ground vectors ``xz`` [shape=(n, 2)] turned by ``angle`` (radians, per
    row) as a heading turns the root's heading-frame steps."""
    return _turned_by(xz, np.cos(angle), np.sin(angle))


def _turned_by(xz: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """:func:`_turned`, given the angles' cosines ``c`` and sines ``s``."""
    return np.stack([c * xz[:, 0] + s * xz[:, 1], c * xz[:, 1] - s * xz[:, 0]], axis=1)


def _route_error(route: _Route, source: np.ndarray) -> float:
    """How far an output showing the source frame times ``source`` walks from
    the input's path: the mean distance of its root, every ``_ROUTE_STEP``
    frames, to the nearest point of the input's, in the input path's RMS
    radius. Each run of consecutive source frames is a piece of the input's
    own path, turned by the heading the output has reached and moved to
    where it has walked (a sum over runs, not over frames). (A stretch
    repeats every stride's turn: whole-file PFNN Flat04 ×2 jogged 175 units
    out of the 30 × 60 box its input keeps to.)"""
    return _route_errors(route, _shown_frames(source[None], route.heading.size - 1))[0]


def _route_errors(route: _Route, shown: np.ndarray) -> list[float]:
    """:func:`_route_error` of each row of ``shown`` [shape=(n_options,
    n_out)] (:func:`_shown_frames` of the source times), the same floats as
    one call per row: the runs of every row in
    one flat list (row-major), each row's running sums over its runs taken
    along a zero-padded 2-D array (a running sum never reads the padding
    after it)."""
    n_rows, n_out = shown.shape
    row, begin = np.nonzero(np.diff(shown, axis=1, prepend=shown[:, :1] - 2) != 1)
    first = shown[row, begin]
    last_of_row = np.append(row[1:] != row[:-1], True)  # each row's last run
    ends = np.where(last_of_row, n_out, np.append(begin[1:], n_out))  # each run's end (exclusive)
    after = shown[row, ends - 1] + 1
    # Where each row's runs sit in the padded (n_rows, most runs) layout.
    count = np.bincount(row, minlength=n_rows)
    slot = np.arange(row.size) - np.repeat(np.cumsum(count) - count, count)

    def running(v: np.ndarray, shift: int = 0) -> np.ndarray:
        """Each row's running sum of ``v`` over its runs, up to each run
        (``shift`` 0) or to the run before it (1; 0 before the first)."""
        padded = np.zeros((n_rows, int(count.max()) + 1) + v.shape[1:])
        padded[row, slot + 1] = v
        return np.cumsum(padded, axis=1)[row, slot + 1 - shift]

    turned = route.heading[after] - route.heading[first]
    angle = route.start_heading + running(turned) - turned - route.heading[first]
    c, s = np.cos(angle), np.sin(angle)  # (once a run, not once a frame read)
    moved = _turned_by(route.path[after] - route.path[first], c, s)
    at = running(moved, shift=1)  # where each run begins
    i = np.arange(0, n_out, _ROUTE_STEP)
    # The run each frame read lies in (every row's first run begins at its frame 0).
    flat = np.searchsorted(row * n_out + begin, (np.arange(n_rows)[:, None] * n_out + i).ravel(),
                           side="right") - 1
    frame = shown[:, ::_ROUTE_STEP].ravel()
    where = at[flat] + _turned_by(route.path[frame + 1] - route.path[first[flat]], c[flat], s[flat])
    # Bilinear on the grid; off it, the grid's edge and the way there.
    grid = (where - route.corner) / route.cell
    inside = np.clip(grid, 0.0, np.array(route.distance.shape) - 1.0)
    distance = ndimage.map_coordinates(route.distance, inside.T, order=1)
    distance += np.hypot(*(grid - inside).T) * route.cell
    return [float(m) / route.scale for m in distance.reshape(n_rows, i.size).mean(axis=1)]



def _root_rates(an: _Analysis) -> np.ndarray | None:
    """The root's horizontal speed (units/s) and turning rate (deg/s) per
    frame, the frame rate, and the hips' heading about the root's integrated
    turning (deg; 0 without a skeleton) [shape=(4, n_frames)]
    (:func:`_rate_error`), or None (no root rates)."""
    sig = an.sig
    pose = sig.pose
    if pose is None or pose.root is None:
        return None
    fwd, side = (sig.x[r] if r >= 0 else None for r in (pose.root.pos_rows[0], pose.root.pos_rows[2]))
    if fwd is None and side is None:
        return None
    speed = np.hypot(fwd if fwd is not None else 0.0, side if side is not None else 0.0)
    turn = sig.x[pose.root.rot_row("Y")] if pose.root.rot is not None else np.zeros_like(speed)
    facts = _posed_facts(an)
    hips = None if facts is None else facts.hips_heading
    swing = np.zeros_like(speed) if hips is None else hips - np.cumsum(turn) / an.fps
    return np.stack([speed, turn, np.full_like(speed, an.fps), swing])


@dataclass(frozen=True, eq=False)
class _PosedFacts:
    """What a compression reads of the input's poses by forward kinematics."""

    posable: Motion  # the skeleton, as a one-frame motion (chain_positions of any channels)
    hips_heading: np.ndarray | None  # deg per frame, unwrapped; None: no hips found
    points: tuple[int, ...]  # the feet's points (kinematics.find_feet)
    lowest: np.ndarray  # each point's lowest height
    span: np.ndarray  # each point's 5–95% height range
    # the hips' midpoint's horizontal speed over each step (units/s, n_frames − 1;
    # the root's without hips): the pelvis speed the yardstick reads (_likest_window)
    pelvis_steps: np.ndarray | None = None


def _posed_facts(an: _Analysis) -> _PosedFacts | None:
    """:class:`_PosedFacts` of the input, or None (no skeleton): made on first
    use (a compression of a pace-varying clip), then kept on the analysis."""
    if "_posed_facts" not in an.__dict__:
        posed = getattr(an, "posed", None)
        an.__dict__["_posed_facts"] = None if posed is None else _pose_facts(*posed)
    return an.__dict__["_posed_facts"]


def _pose_facts(skeleton: object, channels: tuple[str, ...], frame_time: float, data: np.ndarray
                ) -> _PosedFacts:
    # The skeleton as a one-frame motion: the poser of any channels (chain_positions' data).
    posable = Motion(data=data[:, :1], channels=channels, frame_time=frame_time,
                     skeleton=skeleton)  # type: ignore[arg-type]
    joints = posable.skeleton.joints  # type: ignore[union-attr]
    kin = Kinematics(names=tuple(j.name for j in joints),
                     parents=tuple(-1 if j.parent is None else j.parent for j in joints),
                     is_end_site=np.zeros(len(joints), dtype=bool),
                     positions=chain_positions(posable, range(len(joints)), data),
                     fps=posable.fps)
    pair = hip_joints(kin)
    hips = None if pair is None else np.degrees(heading(kin))
    pelvis = kin.positions[:, 0] if pair is None else 0.5 * (kin.positions[:, pair[0]] + kin.positions[:, pair[1]])
    steps = np.hypot(*np.diff(pelvis[:, [0, 2]], axis=0).T) * posable.fps
    points = tuple(p for foot in find_feet(kin) for p in foot.points)
    if not points:
        return _PosedFacts(posable, hips, (), np.zeros(0), np.zeros(0), steps)
    height = kin.positions[:, list(points), 1]
    span = np.percentile(height, 95, axis=0) - np.percentile(height, 5, axis=0)
    return _PosedFacts(posable, hips, points, height.min(axis=0), np.maximum(span, 1e-9), steps)


def _fade_dips(an: _Analysis, ends: np.ndarray, begins: np.ndarray, cycles: np.ndarray
               ) -> np.ndarray:
    """For each join of a source block ending at frame ``ends[k]`` to one
    beginning at ``begins[k]`` (cycles of about ``cycles[k]`` frames): how far
    the short fade between them (``_JUMP_FADE`` of a half cycle each side,
    sampled every other frame) takes a foot below the lowest the input
    reaches, in the foot's height ranges (≤ 0: never below). Kept on the
    analysis: every compression of a clip meets the same joins."""
    facts = _posed_facts(an)
    assert facts is not None and an.sig.pose is not None
    known: dict[tuple[float, float, float], float] = an.__dict__.setdefault("_fade_dip_cache", {})
    keys = list(zip(ends.tolist(), begins.tolist(), cycles.tolist()))
    new = list(dict.fromkeys(k for k in keys if k not in known))
    if new:
        known.update(zip(new, _fade_dips_of(an, facts, *map(np.array, zip(*new)))))
    return np.array([known[k] for k in keys])


def _fade_dips_of(an: _Analysis, facts: _PosedFacts, ends: np.ndarray, begins: np.ndarray,
                  cycles: np.ndarray) -> list[float]:
    x = an.sig.x
    n = x.shape[1]
    segments = []
    for t1, t2, cycle in zip(ends, begins, cycles):
        half = max(1, int(round(_JUMP_FADE * 0.5 * cycle)))
        d = np.arange(-half, half + 1, 2)
        rise = np.sin(0.25 * np.pi * (d + half) / half) ** 2
        ia = np.clip(np.round(t1 + d).astype(np.intp), 0, n - 1)
        ib = np.clip(np.round(t2 + d).astype(np.intp), 0, n - 1)
        segments.append(x[:, ia] * (1.0 - rise) + x[:, ib] * rise)
    mixed = from_pose_signals(np.concatenate(segments, axis=1), an.sig.pose)
    height = chain_positions(facts.posable, facts.points, data=mixed)[:, :, 1]
    bounds = np.cumsum([seg.shape[1] for seg in segments])[:-1]
    return [float(((facts.lowest - h.min(axis=0)) / facts.span).max())
            for h in np.split(height, bounds)]


def _time_share(starts: np.ndarray, lo: int, last: int, end: float, rho: float,
                lead: float = 0.0, *, repeats: bool = False) -> np.ndarray:
    """Blocks ``lo … last`` kept in order where the output's end, after the
    block, is nearer to ``ρ · starts[b + 1] + lead`` than without it (a running
    time map from source to output, error under one block). ``repeats``
    (stretching): each block kept once, then again while that brings the end
    nearer."""
    kept = []
    for b in range(lo, last + 1):
        length, target = starts[b + 1] - starts[b], rho * starts[b + 1] + lead
        if repeats:
            kept.append(b)
            end += length
        while abs(end + length - target) < abs(end - target):
            kept.append(b)
            end += length
            if not repeats:
                break
    return np.array(kept, dtype=np.intp)


def _paced_plan(an: _Analysis, n_out: int, *, loop: bool, nearest: bool
                ) -> tuple[_Plan, float, str, "_PacedStretch | None"] | None:
    """A clip whose pace may change: blocks on the stride marks' warp (each
    cycle one block, every border at the same phase). Open: the whole clip;
    a loop: the stretch of 2–4 consecutive cycles whose end comes back
    closest to its start (:func:`_loop_stretch`), repeated around the circle.
    An open plan's blocks are judged by the root's rates (:func:`_compression`).
    Returns (plan, the period its cycles are kept at, a note, a loop's
    stretch or None), or None."""
    marks = an.stride_marks
    if marks is None:
        return None
    n = an.sig.x.shape[1]
    lags = np.diff(marks)
    stride = float(np.median(lags))
    plan = _plan(n, n_out, stride, loop=loop, marks=marks, nearest=nearest,
                 compression=an.compression() if not loop else None)
    if plan is None:
        return None
    note = (f"pace changes: variable-rate warp on {lags.size} cycles matched pose to pose "
            f"(cycles of {lags.min():.1f}–{lags.max():.1f} frames, median {stride:.1f}), each "
            "cycle one block, every block border at the same phase")
    if not loop:
        return plan, stride, note, None
    chosen = _loop_stretch(plan, an, marks, n_out, nearest)
    if chosen is None:
        return None
    stretch, (looped, period), why = chosen
    # What the loop plays: its K blocks, the stretch's first K cycles when it
    # holds more (a 1.72-s loop of Flat09's three-cycle stretch played two).
    first_block, count = stretch.first, min(stretch.count, int(looped.positions.size))
    times = _block_times(plan, n, first_block + np.arange(stretch.count + 1, dtype=np.float64))
    return looped, period, note + (
        f"; the loop repeats source cycles {first_block}–{first_block + count - 1} "
        f"({count} of {period:.1f} frames on average, each played at its own cadence), {why}"), \
        _PacedStretch(first_block, times, note)


@dataclass(frozen=True)
class _PacedStretch:
    """The stretch a paced loop repeats (:func:`_paced_plan`): its first
    block, the source frame where each of its cycles starts and where the
    last ends [shape=(count + 1,)], and the note on the clip's pace."""

    first: int
    times: np.ndarray
    note: str


def _gait_cycle(an: _Analysis, stretch: _PacedStretch, n_out: int
                ) -> tuple[tuple[float, int, int] | None, tuple[int, int], str]:
    """(the cycle (seam cost, first frame, length) or None, its (first frame,
    length), a note) of the one cycle a paced loop too short for two blocks
    repeats: cut from its stretch (:func:`_loop_stretch`: the gait), not from
    the whole clip, whose best-closing cycle may be a stand (PFNN Flat09's 1-s
    loop took 206 frames of its mid-clip stand, 1083–1288). Its length is
    within ``_SHORT_CYCLE_SLACK`` of the stretch's cycles and, where one is,
    within SHORT_LOOP_PACE of ``n_out`` (one of the cycles the loop may play
    that keeps the pace); the start and length whose end meets its start best
    (:func:`_best_seam`) of those that come back to it (:func:`_unclosed_cycle`:
    Flat09's best 66-frame one for a 0.5-s loop is a part of its 76-frame
    stride, closure 1.91). Where none comes back, the cycle is None and its
    frames the best-meeting one's (the stretch's first frame and mean cycle
    where none fits): the caller's closure test (:func:`_short_closure`, as
    for any cycle cut from a short clip) judges it."""
    times = stretch.times
    lags = np.diff(times)
    a, b = int(math.ceil(times[0])), int(math.floor(times[-1]))
    lo = max(2, int(math.ceil((1.0 - _SHORT_CYCLE_SLACK) * lags.min())))
    hi = int(math.floor((1.0 + _SHORT_CYCLE_SLACK) * lags.max()))
    fits = range(max(lo, int(math.ceil(SHORT_LOOP_PACE[0] * n_out))),
                 min(hi, int(math.floor(SHORT_LOOP_PACE[1] * n_out))) + 1)
    best = meets = None  # the best that comes back; the best, whether or not
    for lengths in (fits, range(lo, hi + 1)):
        for length in lengths:
            cost, start, _ = _best_seam(an, range(length, length + 1), 1, (math.inf, a, length),
                                        around=(a, b - length))
            if math.isfinite(cost) and (meets is None or cost < meets[0]):
                meets = (cost, start, length)
            if (math.isfinite(cost) and (best is None or cost < best[0])
                    and _unclosed_cycle(an, start, length, window=True) is None):
                best = (cost, start, length)
        if best is not None:
            break
        fits = range(0)  # none that keeps the pace comes back: the stretch's best that does
    pick = best if best is not None else meets if meets is not None else (math.inf, a, int(round(lags.mean())))
    start, length, last = pick[1], pick[2], stretch.first + lags.size - 1
    how = (f"the {length} frames from frame {start}, of its lengths"
           + (" that keep the loop's pace" if fits else "") + " the one whose end meets its start best"
           if best is not None else
           f"the {length} frames from frame {start}, " + (
               "of its lengths the one whose end meets its start best; none comes back to its start"
               if meets is not None else "its first frame and mean cycle: no cycle of its lengths fits in it"))
    return best, (start, length), stretch.note + (
        f"; the loop is one cycle of source cycles {stretch.first}–{last} (frames {a}…{b - 1}): " + how)


def _stretch_loop(an: _Analysis, marks: np.ndarray, stretch: "_LoopStretch", n_out: int,
                  nearest: bool) -> tuple[_Plan, float] | None:
    """The loop plan that repeats ``stretch``: K whole cycles of its own mean
    length (the warp is the same), each block at its own cadence, and the
    loop's mean cycle; None when no block fits."""
    n = an.sig.x.shape[1]
    plan = _plan(n, n_out, stretch.cycle, loop=True, marks=marks, nearest=nearest)
    if plan is None:
        return None
    k = plan.positions.size
    positions = stretch.first + np.arange(k, dtype=np.float64) % stretch.count
    return _own_cadence_loop(replace(plan, positions=positions), n)


def _block_times(plan: _Plan, n_frames: int, blocks: np.ndarray) -> np.ndarray:
    """The source time (frames) where each of ``blocks`` starts, on the warp."""
    return np.interp(blocks * plan.block_length - plan.offset, plan.warp_frames,
                     np.arange(n_frames, dtype=np.float64))


def _loop_clock(lengths: np.ndarray, n_out: int, start: float) -> np.ndarray:
    """Where each of a loop's ``n_out`` frames falls on its circle of K blocks
    (block units, 0 … K), each block given output frames in proportion to its
    source ``lengths`` [shape=(K,)], the first frame ``start`` blocks in."""
    k = lengths.size
    edges = n_out * np.concatenate([[0.0], np.cumsum(lengths)]) / float(lengths.sum())
    blocks = np.arange(k + 1, dtype=np.float64)
    first = float(np.interp(start, blocks, edges))
    return np.interp((first + np.arange(n_out)) % n_out, edges, blocks)


def _own_cadence_loop(plan: _Plan, n_frames: int) -> tuple[_Plan, float]:
    """A paced loop whose blocks each last as long as their cycle did in the
    source (times the loop's pace), and its mean cycle (frames).

    Sampled uniformly, every block of the circle lasts n_out / K frames
    whatever its cycle (PFNN cycles of 72–200 frames, a stretch's within
    1.4× of its mean), so a short cycle is played slower and a long one
    quicker than captured while the root keeps the captured velocity per
    frame: the root travels unlike the legs step. With the same choice of
    stretch, PFNN NewCaptures10's ×2 / ×3.3 loops read yardstick speed
    0.84 / 0.83 and novelty p99 1.42 uniformly, 0.99 / 0.98 and 1.24 so."""
    blocks = plan.positions.astype(np.intp)
    lengths = _block_times(plan, n_frames, blocks + 1) - _block_times(plan, n_frames, blocks)
    n_out, n_block = plan.sample_at.size, plan.block_length
    at = _loop_clock(lengths, n_out, plan.offset / n_block)
    span = blocks.size * n_block
    return replace(plan, sample_at=(at * n_block) % span), float(lengths.mean())


# A loop of a clip whose pace changes repeats 2 to this many consecutive
# cycles (one block faded into itself is a mix of two cycles at every frame:
# see _cyclification), from a stretch whose median frame step is within this (log) of the clip's.
_LOOP_STRETCH_MIN, _LOOP_STRETCH_MAX = 2, 4
_LOOP_PACE_SLACK = math.log(1.15)
# ... and whose cycles are each within this (log) of the stretch's mean cycle:
# a block of a stride's half or double (a stride mark missed or doubled, as
# PFNN Flat09's 44-frame block between 101- and 76-frame ones) does not meet
# its neighbours' phase across a fade, and its length would pull an
# irregular stretch's mean cycle to the clip's cadence.
_LOOP_CYCLE_SPREAD = math.log(1.4)
# ... and whose cycles are each the gait (:func:`_gait_blocks`): a block whose
# root moves under this share of the median block's mean speed (the plan's
# root rates) is a stand or a shuffle, and one whose median frame step is under
# this share of the clip's holds a pose. PFNN Flat09's block 1 (frames 51–157,
# the standing start) moves at 0.20 of its blocks' median and every loop
# repeated it; NewCaptures10's start block (frames 53–158) at 0.33 and
# Flat04's end blocks at 0.26–0.36, where the clips' gait blocks move at 0.47
# or more (Flat09's closing walk 0.48, NewCaptures10's block 2 0.56, Flat04's
# slowest jog 0.60). At 0.25 the start block was gait, and NewCaptures10's
# loops of 5.0, 7.41, 8.31 and 17.7 s repeated blocks 1–4: novelty p99
# 1.63–2.04, speed 0.80–0.89 (bench/loop_lengths.py); now blocks 2–5 or 2–4
# (1.27–1.42; 7.41 s: 1.32, speed 0.86). Every paced loop is held to it, of
# any length: Flat09's ×0.5–×3.3 loops played the stand and the jog (yardstick
# speed 0.79–0.80 of the clip, novelty p99 1.40–1.42) and now play the jog
# (0.96, 0.78; foot slide 0.89 of the frames it plays, 3.23 of the whole
# clip's, whose planted feet are mostly its stands').
_LOOP_GAIT_SPEED = 0.4
_LOOP_GAIT_STEP = 0.25


@dataclass(frozen=True)
class _LoopStretch:
    """One stretch a paced loop may repeat (:func:`_loop_stretches`): blocks
    ``first … first + count − 1``."""

    off: float  # how far its cycle or frame step is from the clip's (log; the slack counts as one)
    seam: float  # its seam cost over its own motion over a cycle
    first: int
    count: int
    cycle: float  # its mean cycle, frames


def _loop_stretches(plan: _Plan, an: _Analysis, marks: np.ndarray) -> list[_LoopStretch]:
    """The consecutive interior blocks a loop may repeat, with how well each
    closes: its end (the next block's start) against its start in pose and
    motion (:func:`motioncore.pace.seam_cost`, over the stretch's own motion),
    among the stretches that move (their median frame step at least the
    clip's, within ``_LOOP_PACE_SLACK``) and hold no block of half or twice
    their mean cycle, nor one that is not the gait (:func:`_gait_blocks`)."""
    x = an.sig.x
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    n_block, q = plan.block_length, plan.offset
    first = max(1, -(-(q + n_block // 2) // n_block))
    rows = _rotation_rows(an.sig)
    step = np.sqrt(np.square(np.diff(x[rows] if rows is not None else x, axis=1)).sum(axis=0))
    typical = float(np.median(step))
    cadence = float(np.median(np.diff(marks)))
    gait = _gait_blocks(plan, an, step, first)
    found: list[_LoopStretch] = []
    for b0 in range(first, plan.interior + 1):
        for count in range(_LOOP_STRETCH_MIN, min(_LOOP_STRETCH_MAX, plan.interior - b0 + 1) + 1):
            if not gait[b0:b0 + count].all():
                continue  # a stand, a shuffle or a held pose is not a cycle to repeat
            times = np.interp((b0 + np.arange(count + 1)) * n_block - q, plan.warp_frames, frames)
            t_a, t_b = float(times[0]), float(times[-1])
            ia, ib = int(round(t_a)), int(round(t_b))
            cost = seam_cost(x, ia, ib, an.fps, features=an.seam_features) if ib < n else None
            if cost is None or np.median(step[ia:ib]) < typical * math.exp(-_LOOP_PACE_SLACK):
                continue  # no seam to judge, or a pause rather than the gait
            cycle = (t_b - t_a) / count
            if np.abs(np.log(np.diff(times) / cycle)).max() > _LOOP_CYCLE_SPREAD:
                continue  # a block of half or twice a stride
            moves = math.log(float(np.median(step[ia:ib])) / typical)
            off = max(abs(math.log(cycle / cadence)), abs(moves), _LOOP_PACE_SLACK)
            # The seam against the stretch's own motion over a cycle.
            motion = float(np.mean(np.square(step[ia:ib]))) * cycle**2
            found.append(_LoopStretch(off, cost / max(motion, 1e-12), b0, count, cycle))
    return found


def _gait_blocks(plan: _Plan, an: _Analysis, step: np.ndarray, first: int) -> np.ndarray:
    """Whether each block [shape=(interior + 1,)] is the clip's gait: its
    root's mean speed (the plan's root rates, :func:`_root_rates`) at least
    ``_LOOP_GAIT_SPEED`` of the median interior block's, and its median frame
    step (``step`` [shape=(n_frames − 1,)]) at least ``_LOOP_GAIT_STEP`` of
    the clip's. Without root rates, by the step alone."""
    n = an.sig.x.shape[1]
    times = np.interp(np.arange(plan.interior + 2) * plan.block_length - plan.offset,
                      plan.warp_frames, np.arange(n, dtype=np.float64))
    spans = [(int(round(a)), max(int(round(b)), int(round(a)) + 1)) for a, b in
             zip(np.clip(times[:-1], 0, n - 2), np.clip(times[1:], 1, n - 1))]
    gait = np.array([np.median(step[a:b]) >= _LOOP_GAIT_STEP * np.median(step) for a, b in spans])
    compression = an.compression()
    if compression is not None:
        speed = np.array([compression.rates[0][a:b].mean() for a, b in spans])
        gait &= speed >= _LOOP_GAIT_SPEED * float(np.median(speed[first:]))
    return gait


def _loop_rate_error(an: _Analysis, compression: _Compression, plan: _Plan, period: float,
                     turn_want: float | None) -> float:
    """:func:`_rate_scores` of a paced loop ``plan`` (of mean cycle ``period``)
    as it will play: the root's forward and sideways speed, turning and the
    hips' heading about it dilated by the plan itself (4 rows: what the
    output's root will carry, blends at the block borders included; the
    source frames each block shows read Flat04's and NewCaptures10's
    turning up to 20% off), its rates at the loop's pace (:func:`_rate_scale`).

    ``turn_want``: the clip's mean turning rate (deg/s,
    :func:`_clip_turn_rate`), which the loop's turning row is shifted to before it is scored,
    as the retime will shift it (:func:`_keep_loop_turning`), the shift's size
    counted too (``_LOOP_TURN_SHIFT_WEIGHT``); the speed is the stretch's own,
    as the loop keeps it."""
    sig, rates = an.sig, compression.rates
    root = sig.pose.root  # compression rates exist only with a root
    fwd, side = (sig.x[r] if r >= 0 else np.zeros(sig.x.shape[1]) for r in
                 (root.pos_rows[0], root.pos_rows[2]))
    rows = np.stack([fwd, side, rates[1], rates[3]])
    played = _run_lct(rows, _unrolled_loop(plan))
    fps, clip = float(rates[2, 0]), compression.clip
    shift = 0.0 if turn_want is None else turn_want - float(played[2].mean())
    played[2] += shift
    scale = plan.positions.size * period / played.shape[1]
    speed = np.hypot(played[0], played[1]).mean() * scale
    heading = np.cumsum(played[2] * scale) / fps + played[3]
    net = (heading[-1] - heading[0]) / max(heading.size - 1, 1)
    error = float(_rate_scores(np.array([speed]), _turning(heading, fps), np.array([net]), clip)[0])
    if clip.turning > 1e-9:
        error += _LOOP_TURN_SHIFT_WEIGHT * abs(shift) / (clip.turning * fps)
    return error


# ... plus this much times the turning shift it needs (deg/s, over the clip's
# 1-s turning): the shift makes any stretch turn as the clip does on average,
# but a large one turns the heading against the legs, and the stretches whose
# 1-s turning comes out nearest the clip's after a large shift swayed unlike
# the clip. PFNN NewCaptures10 ×2 looped (the three near-equals at 0.47-0.49
# under 0.5): 0.5 took a stretch 20°/s off the clip's turning, speed 0.75,
# novelty p99 1.64 (bar 1.5); 0.75 the best-closing one, 5.6°/s off: novelty
# p99 0.83, foot slide 0.46. The circle walk's and Flat04's choices are the
# same at 0.5 and 0.75; at 0.25 the circle's 3.7-s loop took a stretch 15.7°/s
# off (foot slide 1.19, loop step 1.05), at 1 one 0.65 of its 1-s turning.
_LOOP_TURN_SHIFT_WEIGHT = 0.75


# A paced loop's stretch is chosen by the root's rates among those whose seam
# cost is within this many times the best one's (the circle walk's stretches
# all lie within 6.4×, Flat04's best-moving at 3.5–10×, NewCaptures10's at
# 7–12×; every loop step ratio of the pose bench stays at or under 0.82).
_LOOP_SEAM_SLACK = 12.0


def _loop_stretch(plan: _Plan, an: _Analysis, marks: np.ndarray, n_out: int,
                  nearest: bool = True
                  ) -> tuple[_LoopStretch, tuple[_Plan, float], str] | None:
    """The stretch a paced loop of ``n_out`` frames repeats
    (:func:`_loop_stretches`), its loop (:func:`_stretch_loop`: the plan and
    its mean cycle), and why: of the moving stretches nearest the clip's
    cadence and pace (within the slack all count as one) whose seam cost is
    within ``_LOOP_SEAM_SLACK`` of the best one's, the one whose root moves
    most like the clip as the loop plays it (:func:`_loop_rate_error`: speed,
    turning over each second once its mean turning is the clip's, the
    heading gained per frame; what a game applies); the best seam without
    root rates. Each candidate's loop is built once.

    A loop by seam alone of the circle walk to 3.7 s turned 47.8° per
    74-frame cycle where the clip turns 36° a stride (yardstick turn 1.47);
    PFNN Flat04's turned 87° per cycle (turn 1.41, speed 0.85)."""
    # The stretches depend on the clip alone (a loop's block grid does not
    # change with its length): kept on the analysis for the next length
    # (a quarter of a warm PFNN NewCaptures10 loop, 42 stretches' seams).
    # Keyed on the marks too, so a caller passing other marks gets its own.
    kept = an.__dict__.setdefault("_loop_stretch_cache", {})
    key = (plan.block_length, plan.offset, plan.interior, np.asarray(marks).tobytes())
    if key not in kept:
        kept[key] = _loop_stretches(plan, an, marks)
    found = kept[key]
    if not found:
        return None
    off = min(c.off for c in found)
    pool = [c for c in found if c.off == off]
    best = min(pool, key=lambda c: c.seam)
    compression = an.compression()
    if compression is None:
        looped = _stretch_loop(an, marks, best, n_out, nearest)
        return None if looped is None else (best, looped, "the stretch whose end meets its start best")
    turn_want = _clip_turn_rate(an.sig.x, an.base()["turn_row"])
    scored = []
    for c in pool:
        if c.seam <= _LOOP_SEAM_SLACK * best.seam:
            looped = _stretch_loop(an, marks, c, n_out, nearest)
            if looped is not None:
                scored.append((_loop_rate_error(an, compression, *looped, turn_want), c, looped))
    if not scored:
        return None
    _, pick, looped = min(scored, key=lambda e: e[0])  # the first of equals
    return pick, looped, (f"of the stretches whose end meets their start within "
                          f"{_LOOP_SEAM_SLACK:g}× the best one's, the one whose root speed and "
                          "turning, over each second, are nearest the clip's once its mean "
                          "turning is the clip's (the shift that takes counted too)")


def _clip_turn_rate(x: np.ndarray, turn_row: int) -> float | None:
    """The clip x's mean root turning rate (deg/s) on its ``turn_row``
    (``_Decision.turn_row``; -1: none, then None), first frame to last: what a
    paced loop's turning is shifted to (:func:`_keep_loop_turning`).

    Its total turn over its duration, so a loop cycle turns the clip's turn
    per stride on average. The mean over every whole median stride
    (:func:`_clip_mean_rates`, for a short clip's sway) weighs the clip's
    middle: the circle walk's 753 frames (two 376-frame phrases of five
    strides that turn 15–43°/s) read 30.6°/s there where the clip turns
    28.6°/s (180° a phrase), and its 3.7-s loop turned 1.08 of the clip."""
    return None if turn_row < 0 else float(x[turn_row].mean())


# A short clip's cycle is looked for within this share of the detected period.
_SHORT_CYCLE_SLACK = 0.15
# A short clip's cycle search steps cycle // this many frames (_short_cycle):
# frame by frame under twice as many.
_SHORT_CYCLE_FINE = 256


def _short_cycle(an: _Analysis, period: float) -> tuple[int, int]:
    """(first frame, length) of the whole-frame cycle of a clip too short for
    LCT blocks whose end comes back closest to its start in pose and motion
    (:func:`motioncore.pace.seam_cost`), lengths within ``_SHORT_CYCLE_SLACK``
    of ``period``, starting a fade (:func:`_short_fade`) or more into the clip;
    (0, round(period)) when no window fits.

    Every length and start is tried for a cycle under twice
    ``_SHORT_CYCLE_FINE`` frames. A longer one is searched every ``step =
    cycle // _SHORT_CYCLE_FINE`` frames of length and start first, then frame
    by frame within a step of the best: the search costs O(lengths × starts),
    and a 3700-frame cycle took a minute frame by frame (a seam moves little
    over 1/256 of a cycle)."""
    n = an.sig.x.shape[1]
    p0 = int(round(period))
    lo = max(2, int(math.ceil((1.0 - _SHORT_CYCLE_SLACK) * period)))
    hi = min(n - 2, int(math.floor((1.0 + _SHORT_CYCLE_SLACK) * period)))
    step = max(1, p0 // _SHORT_CYCLE_FINE)
    best = _best_seam(an, range(lo, hi + 1, step), step, (math.inf, 0, p0))
    if step > 1 and math.isfinite(best[0]):
        near = range(max(lo, best[2] - step), min(hi, best[2] + step) + 1)
        best = _best_seam(an, near, 1, best, around=(best[1] - step, best[1] + step))
    return best[1], best[2]


def _best_seam(an: _Analysis, lengths: range, step: int, best: tuple[float, int, int], *,
               around: tuple[int, int] | None = None) -> tuple[float, int, int]:
    """The (cost, start, length) of the best-closing cycle over ``lengths`` and
    every ``step``-th start (``around``: only starts in that range), or ``best``."""
    x, n = an.sig.x, an.sig.x.shape[1]
    for p in lengths:
        # The cycle fades into the one before it (_crossfaded_cycle): a ≥ F.
        first, stop = _short_fade(p, n), n - p
        if around is not None:
            first, stop = max(first, around[0]), min(stop, around[1] + 1)
        starts = np.arange(first, stop, step)
        cost = seam_costs(x, starts, p, an.fps, features=an.seam_features)
        if starts.size and not np.isnan(cost).all():
            i = int(np.nanargmin(cost))  # the first of equals, as a scan keeps it
            if cost[i] < best[0]:
                best = (float(cost[i]), int(starts[i]), p)
    return best


def _short_fade(period: int, n_frames: int) -> int:
    """Frames over which a cycle cut from a short clip fades into the cycle
    before it: a quarter cycle, or half the frames the clip holds beyond one
    cycle (the rest is left for the seam test's window after the cycle). A
    fixed quarter cycle would leave a cycle of 1.2 cycles' clip no room: only
    lengths at least 15% short of its stride could be tried (the Xia angry
    run's stride, 113–117 frames, was cut to 102: its steps came out 15%
    quicker)."""
    return max(1, min(period // 4, (n_frames - period) // 2))


def _crossfaded_cycle(x: np.ndarray, start: int, period: int) -> np.ndarray:
    """Frames ``start … start + P − 1`` of x [shape=(c, n)] as one periodic
    cycle: over its last F frames it fades (C¹ smoothstep) into the frames one
    cycle earlier, which lead into its first frame as the clip did. Every frame
    is an input frame or a mix of two frames one cycle apart, at one phase."""
    fade = _short_fade(period, x.shape[1])
    cycle = np.array(x[:, start : start + period], dtype=np.float64)
    t = np.arange(period - fade, period)
    f = (t - (period - fade) + 1) / (fade + 1)
    w = f * f * (3.0 - 2.0 * f)
    cycle[:, t] = cycle[:, t] * (1.0 - w) + x[:, start + t - period] * w
    return cycle


def _rotation_rows(sig: _Signals) -> np.ndarray | None:
    """A skeleton's joint-rotation rows (one unit), or None (bare rows). The
    joints referred to their minimax centre are left out: one strays that far
    where the capture flips its twist (PFNN Flat09's right arm, 150° from its
    mean for 133 frames), which moves no joint but would decide the match."""
    if sig.pose is None or not sig.pose.logmap:
        return None
    wide = {jr.joint for jr in sig.pose.wide}
    rows = sorted(r for jr in sig.pose.logmap if jr.joint not in wide for r in jr.rows)
    return np.array(rows, dtype=np.intp) if rows else None


def _likest_start(sig: _Signals, length: int, n_out: int, *, circular: bool) -> int:
    """Where an open output that holds part of what it is cut from starts:
    the start whose output is most like the whole in amplitude and speed.

    The output is frames ``s … s + n_out − 1`` of the first ``length`` frames
    of ``sig.x`` (circular: of that cycle repeated, whole cycles and a part
    one). Of each start's output are compared, against the whole's, each
    rotation row's RMS about its own mean (relative, summed over rows, so the
    joints that move most weigh most; bare rows: each over its spread) and the
    root's mean horizontal speed over the output's ``n_out − 1`` steps
    (relative). The first of equals wins, so whole cycles start at frame 0.
    A fixed start plays a fixed part of the cycle: from frame 0 the in-place
    walk ×0.5 swung its legs at 0.52 of the clip's RMS (envelope error 0.475),
    and ×3.3 its last 9 frames were the slow phase of its hip sway (root speed
    0.965)."""
    x = sig.x[:, :length]
    rows = _rotation_rows(sig)
    if rows is not None:
        amp = x[rows]
    else:
        spread = x.std(axis=1)
        amp = x[spread > 0] / spread[spread > 0][:, None]
    root = sig.pose.root if sig.pose is not None else None
    if amp.shape[0] == 0 or n_out % length == 0 and circular or n_out >= length and not circular:
        return 0
    starts = length if circular else length - n_out + 1
    mean, square = (_output_means(v, n_out, starts, circular) for v in (amp, amp * amp))
    rms_in = amp.std(axis=1)[:, None]
    rms_out = np.sqrt(np.maximum(square - mean * mean, 0.0))
    score = np.square(rms_out - rms_in).sum(axis=0) / max(float(np.square(rms_in).sum()), 1e-300)
    if root is not None and root.pos_rows[0] >= 0 and root.pos_rows[2] >= 0 and n_out > 1:
        # The root rows hold forward steps: the output's n_out − 1 steps.
        speed = np.hypot(x[root.pos_rows[0]], x[root.pos_rows[2]])[None, :]
        if speed.mean() > 0.0:
            out = _output_means(speed, n_out - 1, starts, circular)[0]
            score = score + np.square(out / speed.mean() - 1.0)
    return int(np.argmin(score))


def _likest_window(an: _Analysis, n_out: int, last: int) -> int:
    """The first frame of the window of ``n_out`` consecutive input frames,
    ending by frame ``last``, whose root speed and turning, as the yardstick
    reads them, lie farthest inside the open bars (:func:`_window_rate_errors`
    on the pelvis's speed, :attr:`_PosedFacts.pelvis_steps`; the root's speed
    rows without a skeleton), the first of equals; 0 without root rates.

    A clip that repeats a phrase of strides shows a whole phrase from any
    start, but the 1-s turning of one phrase depends on where it starts: the
    circle walk x0.5 from frame 0 read 1.059 of the clip's (0.78-1.10 over
    the starts). Shorter windows differ in speed too, by the pelvis's: at 4 s
    (240 frames, 3.2 strides) 0.92-1.07 of the clip's over the starts, where
    the root's speed rows read less. Scored on the root's rows as Σ |log
    ratio|, 4 s played frames 165…404: pelvis speed 1.038, turn 1.003; the
    bars' minimax plays 158…397 (1.030, 1.044)."""
    compression = an.compression()
    if compression is None or last + 1 <= n_out:
        return 0
    facts = _posed_facts(an)
    steps = None if facts is None else facts.pelvis_steps
    return int(np.argmin(_window_rate_errors(compression.rates, compression.clip, n_out,
                                             last + 2 - n_out, steps=steps)))


# The open bars a window is chosen by (issue 12): root speed within 3% and
# turning within 5% of the clip's; the turn bar is read only where the clip
# turns at least this many deg/s (the yardstick's floor).
_WINDOW_BARS = (0.03, 0.05)
_TURN_FLOOR = 5.0


def _window_rate_errors(rates: np.ndarray, clip: _ClipRates, length: int, starts: int, *,
                        steps: np.ndarray | None = None) -> np.ndarray:
    """How far outside the open bars showing source frames ``s … s + length − 1``
    reads, for each start s < ``starts`` [shape=(starts,)], from running sums:
    the larger of |log ratio| of its mean speed and of its turning
    (:func:`_turning`, the heading over a second) to the clip's, each over its
    bar (``_WINDOW_BARS``: 1 is on the bar); the turning only as the yardstick
    reads it, over more than a second where the clip turns ``_TURN_FLOOR``
    deg/s or more. ``steps``: the speed over each of
    the clip's steps [shape=(n_frames − 1,)], a window's its ``length − 1``
    steps (the pelvis's, as the yardstick reads it); None: the root's speed
    rows (``rates[0]``) over its frames. A sum of the two errors would trade
    the bar that is nearly met for the one that is not: at 4 s of the circle
    walk, speed 1.038 for turn 1.003."""
    fps = float(rates[2, 0])
    heading = np.cumsum(rates[1]) / fps + rates[3]
    k = max(1, int(fps))
    if steps is None or length < 2:
        speed, clip_speed = _output_means(rates[:1], length, starts, False)[0], clip.speed
    else:
        speed = _output_means(steps[None], length - 1, starts, False)[0]
        clip_speed = float(steps.mean())
    error = np.zeros(starts)
    if clip_speed > 1e-9:
        error = np.abs(np.log(np.maximum(speed, 1e-300) / clip_speed)) / _WINDOW_BARS[0]
    if length > k + 1 and clip.turning * fps >= _TURN_FLOOR:
        turn = np.abs(heading[k:] - heading[:-k])[None, :]
        turning = _output_means(turn, length - k, starts, False)[0] / k
        error = np.maximum(error, np.abs(np.log(np.maximum(turning, 1e-300) / clip.turning))
                           / _WINDOW_BARS[1])
    return error


def _output_means(v: np.ndarray, count: int, starts: int, circular: bool) -> np.ndarray:
    """Mean of each row of v [shape=(c, P)] over frames ``s … s + count − 1``
    (circular: modulo P), for each start s < ``starts`` [shape=(c, starts)]."""
    whole, tail = divmod(count, v.shape[1]) if circular else (0, count)
    ext = np.concatenate([v, v[:, :tail]], axis=1) if circular else v
    cum = np.concatenate([np.zeros((v.shape[0], 1)), np.cumsum(ext, axis=1)], axis=1)
    part = cum[:, tail : tail + starts] - cum[:, :starts]
    return (whole * v.sum(axis=1)[:, None] + part) / count


def _whole_cycle_means(v: np.ndarray, period: int) -> np.ndarray | None:
    """Each row of v [shape=(c, n)] averaged over every window of ``period``
    frames it holds, the windows' means then averaged [shape=(c,)]; None when
    no window fits. Every window is a whole cycle, so a rate that sways within
    the cycle (a runner's hips turning left and right each step) averages out
    at any phase; the plain mean (the heading's change from the first frame to
    the last) reads the sway's part cycle. (Under two cycles every window holds
    the clip's middle: :func:`_clip_mean_rates`.)"""
    n = v.shape[1]
    if period < 1 or n < period:
        return None
    cum = np.concatenate([np.zeros((v.shape[0], 1)), np.cumsum(v, axis=1)], axis=1)
    return (cum[:, period:] - cum[:, : n - period + 1]).mean(axis=1) / period


def _clip_mean_rates(v: np.ndarray, period: int) -> tuple[np.ndarray | None, str]:
    """The mean rates a repeated cycle of the clip v [shape=(c, n)] should
    carry [shape=(c,)] (None: no cycle fits), and how they were read.

    Where the clip holds two whole cycles, its mean over every whole cycle
    (:func:`_whole_cycle_means`): a sway within the cycle averages out in each
    window, and the windows' starts span a cycle. Under two cycles they span
    only part of one, so every window holds the clip's middle: the Xia angry
    run (1.24 strides) read −16.0°/s there (−10 to −19 by the window), where
    its root turns −6.6°/s from its first frame to its last and its path runs
    straight (+1.3°/s). Its mean over all its frames is then the rate: what a
    game that loops the clip itself applies, per second."""
    n = v.shape[1]
    if period < 1 or n < period:
        return None, ""
    if n >= 2 * period - 1:
        return _whole_cycle_means(v, period), f"mean over every whole {period}-frame cycle it holds"
    return v.mean(axis=1), (f"mean over all its frames, first to last (it holds under two "
                            f"{period}-frame cycles; a game looping the clip applies these)")


def _keep_root_rates(x: np.ndarray, y: np.ndarray, d: _Decision, period: int) -> list[str]:
    """Shift the root's rate rows of y [shape=(c, m)] (in place) by constants
    so that, over every whole ``period``-frame cycle, they average the clip
    x's mean rates (:func:`_clip_mean_rates`); a note saying by how much.

    A clip too short for LCT blocks (or a loop of one LCT block) repeats one
    cycle, the one whose end meets its start best, and a game applies that
    cycle's root motion again and again. Its turn per cycle need not be the clip's (the Xia angry run's
    three strides turn 9.7 to 18.8°/s by the root). A constant keeps every
    pose (they are read in the heading frame), every seam and the sway within
    the cycle; only the path's mean curvature and speed become the clip's."""
    rows = d.rate_rows
    if rows.size == 0:
        return []
    (want, how), have = _clip_mean_rates(x[rows], period), _whole_cycle_means(y[rows], period)
    if want is None or have is None:
        return []
    change = want - have
    y[rows] += change[:, None]
    turning = rows == d.turn_row
    turn = (f"turning {float(have[turning][0]):.2f} → {float(want[turning][0]):.2f}°/s, "
            if turning.any() else "")
    speed = float(np.abs(change[~turning]).max(initial=0.0))
    return [f"the output's root rates shifted by constants to the clip's {how}, so a "
            "repeated cycle moves as the clip does on average: "
            f"{turn}heading-frame velocity by at most {speed:.3g} file units/s"]


# A loop of a steady clip (an LCT circle, harmonic's) turns as the clip's mean
# where the clip turns at least this fast (deg/s, first frame to last; the
# GUIDE scores turning from 5°/s): under it the mean reads the sway's phase.
_LOOP_TURNS_DEG_S = 5.0
# ... and where the stretch it plays turns within this much of that mean
# (deg/s): its legs stride for the stretch's own turning (see _keep_loop_turning).
_LOOP_TURN_SHIFT_MAX_DEG_S = 10.0


def _keep_loop_turning(x: np.ndarray, y: np.ndarray, d: _Decision) -> list[str]:
    """A loop's root turning row of y [shape=(c, n_out)] shifted (in place) by
    a constant to the clip x's mean turning, first frame to last
    (:func:`_clip_turn_rate`); a note saying by how much, and which frames the
    loop plays where that is a stretch of the clip. Then each loop cycle
    turns, as a game applies it, as the clip's strides do on average (PFNN
    Flat04 ×0.5 looped turned 0.3° a cycle where the clip turns 29° a stride).
    A constant keeps every pose (they are read in the heading frame) and the
    sway within each cycle.

    A paced loop (``d.stride``) always: its stretch is chosen by its rates
    once shifted, the shift's size counted (:func:`_loop_rate_error`; 5.5 to
    16.5°/s on the bench's PFNN loops). An LCT circle of whole cycles
    (``d.plan.circular``) or a harmonic loop (``d.harmonic_layout``, the
    played decision) where the clip turns (``_LOOP_TURNS_DEG_S``) and the
    shift is at most ``_LOOP_TURN_SHIFT_MAX_DEG_S``: harmonic's loops of the
    Xia old run turned 0.3°/s where it turns −5.4, NewCaptures10's ×0.5–×3.3
    29.0–32.4 where it turns 23.8 (shifted: foot slide 0.55–0.61 → 0.55–0.59
    of the input's, the Xia run's within 0.011). Of a clip that does not
    turn, the mean first frame to last is its sway's phase at the last frame
    (a straight walker swaying ±6° reads 1.45°/s over 4 s, and its loop
    drifted out of the sway's range). A larger shift turns the root under
    legs that stride for the stretch's own turning, and the feet stage (which
    moves the root's path, not its heading) does not take it back: harmonic's
    PFNN loops shifted 54°/s (Flat04, ×0.5–×3.3) slid their feet 0.71–0.77 →
    1.02–1.09 times the input's, Flat09's 24 / 17 / 15°/s (×0.5 / ×2 / ×3.3)
    0.43 / 2.92 / 3.19 → 1.17 / 3.11 / 3.64, NewCaptures10's 3.7-s loop's
    12.5°/s 0.50 → 0.55, the Xia angry run's 12.3°/s 0.205 → 0.211 at ×2
    (0.437 → 0.420 at ×0.5). Those loops keep the turning
    of the frames they play, and the note says so. A tile loop's rates are
    the clip's by :func:`_keep_root_rates`, or it plays the whole clip;
    reparam and resample loops play the whole clip.

    The loop keeps the stretch's own speed: its legs stride for it. A constant
    added to its heading-frame velocity (as :func:`_keep_root_rates` adds to a
    repeated short cycle's) slid the circle walk's 3.7-s loop's feet 1.61
    times the input's where they slid 0.86, and on a loop that turns the feet
    stage takes most of it back (PFNN Flat09 ×2: speed 0.800 → 0.813)."""
    layout = d.harmonic_layout
    cycles = (d.plan is not None and d.plan.circular) or (layout is not None and bool(layout.loop_cycles))
    want = _clip_turn_rate(x, d.turn_row)
    if want is None or not (d.stride is not None or (cycles and abs(want) >= _LOOP_TURNS_DEG_S)):
        return []
    have = float(y[d.turn_row].mean())
    n = x.shape[1]
    first, last = _loop_source_frames(d, n)
    played = "" if (first, last) == (0, n - 1) else (
        f", over all {n} frames of motion it loops (the loop plays their frames {first}…{last})")
    if d.stride is None and abs(want - have) > _LOOP_TURN_SHIFT_MAX_DEG_S:
        return [f"the loop's root turning kept as the frames it plays turn ({have:.2f}°/s, before "
                f"the loop's pace), not shifted to the clip's mean, first frame to last{played} "
                f"({want:.2f}°/s): its legs stride for their own turning, and a shift over "
                f"{_LOOP_TURN_SHIFT_MAX_DEG_S:g}°/s slides its planted feet; each loop cycle turns "
                "as those frames do"]
    y[d.turn_row] += want - have
    return [f"the loop's root turning shifted by a constant to the clip's mean, first frame to "
            f"last{played} ({have:.2f} → {want:.2f}°/s, before the loop's pace), so each loop "
            "cycle turns as the clip's strides do on average; its speed is the stretch's own"]


# --- stage 3: one function per path; each maps x (c, n) → y (c, n_out) ---
def _run_tile(x: np.ndarray, d: _Decision, n_out: int, loop: bool, fps: float
              ) -> tuple[np.ndarray, list[str]]:
    """Whole cycles of a one-cycle clip laid end to end (loop: K on a circle)."""
    seam = d.seam_period
    assert seam is not None
    k = max(1, int(round(n_out / seam)))
    if d.repeat_end is not None and not loop:
        i = d.first + np.arange(n_out)
        past = i > d.repeat_end
        i[past] = d.repeat_end + 1 - seam + (i[past] - d.repeat_end - 1) % seam
        return x[:, i], []
    notes: list[str] = []
    if d.loop_start is not None:
        cycle = _crossfaded_cycle(x, d.loop_start, seam)
        notes = _keep_root_rates(x, cycle, d, seam)
    else:
        src = x[:, : seam + 1] if x.shape[1] > seam + 1 else x
        cycle = loop_cycle(src, seam, close_seam=loop)
    if loop and d.rate_rows.size and d.loop_start is None:
        # A rate's seam is a change of speed, not a jump of the path: closing it
        # would change the travel per cycle.
        cycle[d.rate_rows] = loop_cycle(src[d.rate_rows], seam)
    if loop and k * seam > n_out:
        # Fewer frames than the cycles hold: the periodic cycle resampled in
        # the Fourier domain, harmonic h to output bin h·K, those at or above
        # the output's Nyquist dropped (a cubic would alias them).
        spectrum = np.fft.rfft(cycle, axis=1)
        top = min((seam - 1) // 2, -(-n_out // (2 * k)) - 1)
        bins = np.zeros((cycle.shape[0], n_out // 2 + 1), dtype=np.complex128)
        bins[:, 0] = spectrum[:, 0]
        bins[:, k * np.arange(1, top + 1)] = spectrum[:, 1 : top + 1]
        return np.fft.irfft(bins * (n_out / seam), n=n_out, axis=1), notes + [
            f"one-cycle loop compressed: harmonics above {top} of the cycle dropped "
            f"({n_out} frames for {k} cycles of {seam})"]
    if loop:
        at = (np.arange(n_out) * (k * seam / n_out)) % seam
        return np.asarray(cycle @ _cubic_matrix(seam, at, circular=True)), notes
    return cycle[:, (d.first + np.arange(n_out)) % seam], notes


def _run_overlap_add(x, d, n_out, loop, fps):
    if d.plan.circular:
        return _run_lct(x, _unrolled_loop(d.plan), coefficients=False), []
    return _run_lct(x, d.plan, coefficients=False), _last_block_note(d.plan, x.shape[1], n_out)


def _unrolled_loop(plan: _Plan) -> _Plan:
    """A loop's K blocks as an open overlap-add: the circle unrolled with its
    last block in front and its first behind, and the n_out frames read from
    the middle K. Each block then fades into the next at the same phase
    (a convex mix of input samples: no fold alias between blocks that were
    not neighbours in the source, which left the input's range by 3%)."""
    p = plan.positions
    positions = np.concatenate([p[-1:], p, p[:1]])
    return replace(plan, positions=positions, circular=False,
                   sample_at=plan.sample_at + plan.block_length)


def _run_lct_coefficients(x, d, n_out, loop, fps):
    return _run_lct(x, d.plan, coefficients=True), _last_block_note(d.plan, x.shape[1], n_out)


def _run_cycle_splice(x, d, n_out, loop, fps):
    y = cycle_splice(x, n_frames_out=n_out, period_frames=d.period)
    # Longer than the clip: its last cycle played again and again (shorter: the
    # clip's own frames at its own rate, left as they are).
    notes = _keep_root_rates(x, y, d, int(round(d.period))) if n_out > x.shape[1] else []
    return y, notes


def _run_harmonic(x, d, n_out, loop, fps):
    """Eq. (3) (:func:`motioncore.harmonic_retime.retime_on_clock`) on the clip's
    harmonic analysis (kept on the plan: :meth:`_Analysis.harmonic_clock`); an
    open retime of a clip with root rates plays whole cycles chosen by their
    rates (:func:`_harmonic_cycles`, ``retime_on_cycles``) in place of u = α·j; a
    clip under two cycles is read from the start whose amplitude and speed are
    the whole's (``start=``), where ``retime_harmonic`` starts at frame 0; and
    the decision told what it played (``harmonic_layout``: its first frame, a
    loop's cycles)."""
    from .harmonic_retime import HarmonicLayout, retime_on_clock, retime_on_cycles

    kept = d.source is not None and d.source.sig.x is x
    clock = _harmonic_loop_clock(x, d, n_out, loop, fps)
    sig = d.source.sig if kept else _Signals(x, None)

    def start(read: np.ndarray, length: int) -> int:
        # A clip of about one cycle: the part of its circle whose amplitude and
        # speed are the whole's (the tile path's _likest_start, on eq. (3)'s read)
        return _likest_start(replace(sig, x=read), read.shape[1], length, circular=False)

    chosen = None if loop or not kept else _harmonic_cycles(d.source, clock, n_out)
    if chosen is not None:
        source, cycle_lag, words = chosen
        y = retime_on_cycles(x, clock, source, cycle_lag, rates=d.rate_rows)
        layout, notes = HarmonicLayout(), [words]
        return np.array(y, dtype=np.float64), notes, replace(d, harmonic_layout=layout)
    counted = _harmonic_loop_cycles(d, clock, n_out) if loop else None
    reads = _harmonic_loop_reads(x, d, clock) if loop else {}
    y, layout = retime_on_clock(x, clock, n_out, loop=loop, start=None if loop else start, rates=d.rate_rows,
                                loop_cycles=None if counted is None else counted[0], **reads)
    notes = []
    if layout.span is not None:
        a, b = layout.span
        k = layout.span_cycles
        how = "" if counted is None else (
            f" (the clip holds under two whole cycles: counted as auto's loop counts them, on its "
            f"{counted[1]}-frame cycle where the pose and its motion come back closest)")
        within = [(lo, hi) for lo, hi in reads.get("sections") or () if lo <= a and b <= hi]
        if within:
            how += (f", within frames {within[0][0]}…{within[0][1]}: cycles that are the clip's gait "
                    "(auto's gait rule) and move as it does, its stands left out")
        notes.append(f"harmonic: input frames {a}…{b - 1} ({k} whole cycle{'s' * (k != 1)}) read as "
                     f"a circle, from frame {a}" + (f", into {layout.loop_cycles} cycles{how}" if loop else ""))
    return np.array(y, dtype=np.float64), notes, replace(d, harmonic_layout=layout)


def _harmonic_cycles(an: _Analysis, clock: Any, n_out: int
                     ) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Which whole harmonic cycles (the clock's, between
    :func:`motioncore.harmonic_retime.cycle_starts`) an open retime of a clip
    with root rates plays, each at its own cadence (:func:`_placed_blocks`),
    by ``auto``'s rules. Compressing: of the choices that keep each stretch's
    share of time (:func:`_compression_choices`), the one whose root speed and
    turning, as the yardstick reads them, are nearest the clip's, refined a
    cycle at a time (:func:`_best_picks`). Stretching: every cycle in order,
    repeated by the time share, the repeats then moved while the rate, time-map
    and route error falls (:func:`_stretched`, :func:`_stretch_errors`).
    A clip that repeats a phrase (the Mixamo circle walk: 5 strides, twice)
    has whole phrases for cycles (tracks a phrase apart read the same poses;
    strides chosen apart mix strides that bend differently: ×0.5 novelty p99
    0.70 → 1.68, ×3.3 0.78 → 2.31); stretched, its phrases are repeated (×3.3
    turn 0.949 → 0.957, novelty p99 0.78 → 0.30); compressed, eq. (3) is kept:
    two phrases shown as one is one phrase exactly, whose turn reads 1.059
    against the clip (eq. (3): 1.047). Returns (the source time of each
    output frame, the output's cycle less the input's there, a note), or
    None: factor 1, no root rates, under three whole cycles (two phrases), or
    a phrase clip compressed."""
    from .harmonic_retime import cycle_starts, phrase_cycles

    n = an.sig.x.shape[1]
    phrased = phrase_cycles(clock) > 1
    # (a clip that repeats a phrase, compressed, keeps eq. (3): see above)
    compression = an.compression() if n_out > n or (n_out < n and not phrased) else None
    if compression is None:
        return None
    starts = cycle_starts(clock)
    last = starts.size - 2  # the last whole cycle
    if last < (1 if phrased else 2):
        return None
    s = n_out / n

    def placed(picks: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _placed_blocks(starts, [0], picks, 0, last, n_out, s)

    end = float(starts[1])
    if s > 1:
        step = float(np.median(np.diff(starts)[1 : last + 1]))
        errors = partial(_stretch_errors, placed, compression, s, step)
        shown, j, source = placed(_stretched(errors, starts, 1, last, end, n_out, s, step))
    else:
        choices, joins = _compression_choices(starts, 0, last, 0, end, n_out, compression)
        shown, j, source = _best_picks(placed, choices, joins, compression, 0, 1, last)
    cycles = "phrases" if phrased else "cycles"
    played = np.unique(j[j >= 0])  # the output blocks that get frames, and their source cycles
    seen = np.unique(shown[played]).size
    if s > 1:
        words = (f"harmonic: {seen} of the clip's {last + 1} whole {cycles} played in order, "
                 f"{played.size - seen} repeats chosen by their root speed and turning and the time "
                 "map (auto's stretch rule), each at its own cadence")
    else:
        how = ("chosen by their root speed and turning (auto's compression rule)" if len(choices) > 1
               else "the one layout auto's compression rule offers")
        words = (f"harmonic: {seen} of the clip's {last + 1} whole {cycles} shown, {how}, "
                 "each at its own cadence")
    return source, j - shown[j], words


def _harmonic_loop_cycles(d: _Decision, clock: Any, n_out: int) -> tuple[int, int] | None:
    """The whole cycles a harmonic loop of a clip holding under two whole
    harmonic cycles plays, and the cycle they are counted on; None: the
    loop's own count (its output's phase rounded). Such a clip's one span is
    its one reading of a stride, so the loop is counted as ``auto``'s loop of
    a clip too short for LCT blocks is (``auto``'s decision and
    :func:`_loop_geometry`: K = round(n_out / the cycle where the pose and
    its motion come back closest)), when ``auto`` loops it whole cycles of
    one cycle: the Xia angry run (1.24 strides) ×2 played its 108-frame span
    3 times in 280 frames, its steps 1.43× the clip's median (auto: 2 of
    113, 0.99)."""
    from .harmonic_retime import whole_cycles

    an = d.source
    if an is None or whole_cycles(clock) >= 2:
        return None
    auto_an = an.auto_analysis()
    if not auto_an.has_period:
        return None
    auto = _decide(auto_an, method="auto", loop=True, n_out=n_out)
    if auto.path != "tile" or auto.seam_period is None:
        return None
    return _loop_geometry(auto, n_out, True)[0], auto.seam_period


def _harmonic_loop_clock(x: np.ndarray, d: _Decision, n_out: int, loop: bool, fps: float) -> Any:
    """The :class:`~motioncore.harmonic_retime.HarmonicClock` ``method="harmonic"``
    retimes x on (the plan's, :meth:`_Analysis.harmonic_clock`, when x is its
    signals). A loop of a clip that repeats a phrase plays whole phrases only
    when they keep the cadence as ``auto``'s do (:func:`_phrase_loop_keeps_cadence`):
    else its phrase is dropped and whole strides (the fundamental's cycles) are
    looped (the circle walk in 3.7 s: one 376-frame phrase of 5 strides in 222
    frames, steps 69% quicker; 3 strides of 75 keep them)."""
    period = d.period if math.isfinite(d.period) and 2 < d.period <= x.shape[1] else None
    # Pose signals hold rates and tilts, no travel to carry on (d.rate_rows: a skeleton).
    carry = not d.rate_rows.size
    kept = d.source is not None and d.source.sig.x is x
    clock = d.source.harmonic_clock(period, carry) if kept else _harmonic_clock(x, fps, period, carry)
    phrase = clock.repeat_frames
    if not loop or phrase is None or clock.phase.size < 2:
        return clock
    stride = 2 * math.pi * (clock.phase.size - 1) / max(float(clock.phase[-1] - clock.phase[0]), 1e-12)
    if _phrase_loop_keeps_cadence(n_out, phrase, max(1, round(n_out / phrase)), stride):
        return clock
    return replace(clock, repeat_frames=None)


def _harmonic_loop_layout(d: _Decision, n_out: int, fps: float) -> Any:
    """What ``method="harmonic"`` will play looping the decision's clip into
    ``n_out`` frames (:func:`motioncore.harmonic_retime.loop_layout`: its span
    and cycles, so its pace), without retiming: a short loop's check."""
    from .harmonic_retime import loop_layout

    x = d.source.sig.x
    clock = _harmonic_loop_clock(x, d, n_out, True, fps)
    counted = _harmonic_loop_cycles(d, clock, n_out)
    return loop_layout(x, clock, n_out, rates=d.rate_rows, cycles=None if counted is None else counted[0],
                       **_harmonic_loop_reads(x, d, clock))


def _harmonic_loop_reads(x: np.ndarray, d: _Decision, clock: Any) -> dict[str, Any]:
    """What a harmonic loop of x on ``clock`` reads, as
    :func:`motioncore.harmonic_retime.retime_on_clock`'s keywords: the gait
    sections its span may lie in (:func:`_harmonic_gait_sections`) and the
    clip with its capture glitches drawn straight (``read``:
    :meth:`_Analysis.harmonic_loop_read`, kept on the plan when x is its signals)."""
    from .harmonic_retime import loop_read

    kept = d.source is not None and d.source.sig.x is x
    read = d.source.harmonic_loop_read(clock, d.rate_rows) if kept else loop_read(x, clock, d.rate_rows)
    return dict(sections=d.source.harmonic_loop_sections(clock) if kept else None, read=read)


def _harmonic_gait_sections(an: _Analysis, clock: Any) -> tuple[tuple[int, int], ...] | None:
    """The input frames (first, last) of each gait section of a clip that
    stands, which a harmonic loop's span must lie within (one of them): runs
    of the clock's consecutive whole cycles (:func:`_harmonic_cycle_plan`)
    that are each the gait by the rule every paced ``auto`` loop holds to
    (:func:`_gait_blocks`), and each move as the clip does (their median
    frame step within ``_LOOP_PACE_SLACK`` of the clip's, as a stretch
    ``auto`` loops). None: no cycle stands (holds a pose, under
    ``_LOOP_GAIT_STEP`` of the clip's median frame step), under two cycles,
    or no section: the span is chosen on the whole clip, as before. PFNN
    Flat09 ×2 / ×3.3 / 10 s looped its frames 122-1213 (the end of its first
    stand, the jog, run, the stand at 1005-1173 and the walk's start); its
    one section is 179-1033 (jog and run)."""
    from .harmonic_retime import cycle_starts

    x = an.sig.x
    starts = cycle_starts(clock)
    if starts.size < 3:
        return None
    plan = _harmonic_cycle_plan(clock)
    rows = _rotation_rows(an.sig)
    step = np.sqrt(np.square(np.diff(x[rows] if rows is not None else x, axis=1)).sum(axis=0))
    gait = _gait_blocks(plan, an, step, 1)
    edges = np.rint(starts).astype(np.intp)
    cycle_step = np.array([np.median(step[a : max(b, a + 1)]) for a, b in zip(edges[:-1], edges[1:])])
    typical = float(np.median(step))
    if gait.all() or not (cycle_step < _LOOP_GAIT_STEP * typical).any():
        # no stand (no cycle holds a pose): the Truebones crab dance, whose
        # root stops at frame 282 while it dances on, loops as it did
        return None
    # A cycle at a stand's edge passes the gait rule where auto's block does
    # not (PFNN Flat09: 90-179 moves at 0.38 of the median cycle, auto's 51-157
    # at 0.20), and a long span's median step the clip's with it (its 12
    # cycles held the stand at 1005-1173): every cycle looped moves as the
    # clip does.
    gait &= cycle_step >= typical * math.exp(-_LOOP_PACE_SLACK)
    runs, i = [], 0
    while i < gait.size:
        j = i
        while j < gait.size and gait[j]:
            j += 1
        if j > i:
            runs.append((math.floor(starts[i]), math.ceil(starts[j])))
        i = j + 1
    return tuple(runs) or None


def _harmonic_cycle_plan(clock: Any) -> _Plan:
    """The harmonic clock's whole cycles (:func:`motioncore.harmonic_retime.cycle_starts`)
    as a paced plan's blocks, one warped unit each (``warp_frames``: the
    phase in cycles), for ``auto``'s loop rules (:func:`_gait_blocks`,
    :func:`_loop_stretches`); it plays nothing."""
    from .harmonic_retime import cycle_starts, phrase_cycles

    cycles = cycle_starts(clock).size - 1
    phase = clock.phase
    warp = (phase - phase[0]) / (2 * math.pi * phrase_cycles(clock))
    return _Plan(block_length=1, warp_ratio=1.0, offset=0, n_warped=cycles, n_blocks_in=cycles,
                 interior=cycles - 1, positions=np.zeros(0), circular=True, sample_at=np.zeros(0),
                 warp_frames=warp)


def _played_period(d: _Decision, loop: bool) -> float | None:
    """A harmonic loop's cycle where it read it (frames: its span over the span's
    cycles), or None: the cycle its pace and ``report.cadence`` are told against
    (a clip's whole-clip period may be a step where harmonic's cycle is the
    stride: the Xia angry run's 52.3 against its span's 107)."""
    lay = d.harmonic_layout
    if not loop or lay is None or lay.span is None or not lay.span_cycles:
        return None
    return (lay.span[1] - lay.span[0]) / lay.span_cycles


def _harmonic_clock(x: np.ndarray, fps: float, period: float | None, carry_drift: bool) -> Any:
    """:func:`motioncore.harmonics.harmonic_clock` of the signals x."""
    from .harmonics import harmonic_clock

    return harmonic_clock(x, fps=fps, period_frames=period, carry_drift=carry_drift)


def _started_at(sig: _Signals, first: int) -> _Signals:
    """The signals whose root path and heading are integrated from input frame
    ``first`` (where an output that shows that frame first starts), not frame 0."""
    pose = sig.pose
    if not first or pose is None or pose.root is None:
        return sig
    root = pose.root
    heading = root.start_heading
    if root.rot is not None:
        heading += math.radians(float(sig.x[root.rot_row("Y"), :first].sum()) / pose.fps)
    start = replace(root, start_xz=root_path_end(sig.x[:, :first], pose), start_heading=heading)
    return replace(sig, pose=replace(pose, root=start))


def _run_reparam(x, d, n_out, loop, fps):
    if loop:
        b = loop_blend_frames(n_out)
        return reparametrize(x, n_frames_out=n_out, loop=True), [
            f"reparam: the clip is played over {n_out + b} frames and its ends are cross-faded "
            f"over {b} to close the loop"]
    return reparametrize(x, n_frames_out=n_out), []


def _run_resample(x, d, n_out, loop, fps):
    if loop:
        b = loop_blend_frames(n_out)
        y = fold_loop(resample_linear(x, n_frames_out=n_out + b), n_frames_out=n_out)
        return y, [f"resample: the clip is played over {n_out + b} frames and its ends are "
                   f"cross-faded over {b} to close the loop"]
    return resample_linear(x, n_frames_out=n_out), []


_RUNNERS = {"tile": _run_tile, "overlap-add": _run_overlap_add,
            "lct-coefficients": _run_lct_coefficients, "cycle-splice": _run_cycle_splice,
            "harmonic": _run_harmonic, "reparam": _run_reparam, "resample": _run_resample}


def _last_block_note(plan: _Plan | None, n: int, n_out: int) -> list[str]:
    if plan is not None and plan.positions.size and not plan.circular and n_out > n:
        if np.any(plan.positions[2:] >= plan.interior) and plan.interior < plan.n_blocks_in - 1:
            return ["the last interior block is repeated at the end (its content holds the "
                    "clip's last cycle)"]
    return []


def cycle_splice(data: object, *, n_frames_out: int, period_frames: float) -> np.ndarray:
    """Cyclification of a clip too short for one interior LCT block (1.05 to about 1.6 cycles).

    An output no longer than the clip is its middle ``n_frames_out`` frames,
    played at its own rate. A longer one plays the clip from its first frame: output
    frame ``i`` shows source frame ``u = i − k·P`` for a whole number of
    cycles ``k``. ``k`` starts at 0 and steps by one (a jump of one cycle back,
    to the same phase) when the source time ``i/s``
    the output stands for has drifted half a cycle from ``u``, or when ``u``
    would run past the clip's end; each step is a cross-fade (C¹ smoothstep)
    over ``F = min(P/4, n − 1 − P)`` frames between the two frames one cycle
    apart, so both always lie in the clip.

    data [shape=(c, n_frames)] → [shape=(c, n_frames_out)].
    """
    x = np.asarray(data, dtype=np.float64)
    n = x.shape[1]
    p = float(period_frames)
    if not (n - 1 > p >= 2):
        raise ParameterError(f"cycle_splice needs more than one cycle: {n} frames for a period "
                             f"of {p:.4g}", parameter="period_frames")
    if n_frames_out <= n:
        # Fewer frames than the clip: its middle at its own rate. Each output
        # frame stands for source time i/s; a window's phase error against it
        # is smallest (minimax) when the window's middle is the clip's middle.
        # (From frame 0, the Xia angry run ×0.5 held no stance of one foot.)
        first = (n - n_frames_out) // 2
        return np.array(x[:, first : first + n_frames_out], dtype=np.float64)
    s = n_frames_out / n
    fade = max(1, int(min(0.25 * p, n - 1 - p)))
    last = n - 1.0
    u_from = np.empty(n_frames_out)
    u_to = np.empty(n_frames_out)
    w = np.zeros(n_frames_out)
    k, target, start = 0, 0, -1  # current cycle offset; the one faded to; fade start
    for i in range(n_frames_out):
        if start >= 0 and i - start >= fade:
            k, start = target, -1
        u = i - k * p
        if start < 0:
            drift = (i - i / s) / p - k  # cycles the output is ahead (> 0) of its source time
            if (drift > 0.5 or u + fade > last) and u - p >= 0.0:
                target, start = k + 1, i
        u_from[i] = u
        u_to[i] = i - target * p if start >= 0 else u
        if start >= 0:
            f = (i - start + 1) / (fade + 1)
            w[i] = f * f * (3.0 - 2.0 * f)
    y0 = np.asarray(x @ _cubic_matrix(n, np.clip(u_from, 0.0, last)))
    y1 = np.asarray(x @ _cubic_matrix(n, np.clip(u_to, 0.0, last)))
    return y0 * (1.0 - w) + y1 * w


def _cadence_words(path: str, factor: float, *, period: float | None = None,
                   loop_cycles: int | None = None, loop_period: float | None = None,
                   stride: float | None = None) -> str:
    """``report.cadence``: whether each step takes as long as in the input, in
    words a game developer reads. A loop of ``loop_cycles`` whole cycles of
    ``loop_period`` frames, against the input's ``period``, says by how much its
    steps are quicker or slower when that is over 1%. A paced loop (a stretch
    of a clip whose pace changes, its cycles of ``period`` frames on average) is
    told against the clip's median ``stride``: its steps are the stretch's,
    which a length near a whole number of cycles does not change."""
    if path in _CADENCE_CHANGING or loop_period is None:
        pass
    elif stride is not None and stride > 0 and period is not None and period > 0 and max(
            abs(loop_period / stride - 1.0), abs(loop_period / period - 1.0)) > 0.01:
        to_stride, to_own = stride / loop_period - 1.0, period / loop_period - 1.0
        steps = ("each step lasts as long as" if abs(to_stride) <= 0.01 else
                 f"steps are {_quicker(to_stride)} than")
        return (f"fitted to the loop: {loop_cycles} whole cycle(s) of {loop_period:.1f} frames: "
                f"{steps} the clip's median stride ({stride:.1f} frames; its pace changes), "
                "and the looped cycles play "
                + ("as" if abs(to_own) <= 0.01 else f"{_quicker(to_own)} than")
                + f" captured ({period:.1f} frames on average)")
    elif (stride is None and period is not None and period > 0
          and abs(loop_period / period - 1.0) > 0.01):
        change = period / loop_period - 1.0
        return (f"fitted to the loop: {loop_cycles} whole cycle(s) of {loop_period:.1f} frames "
                f"against the input's {period:.1f}, so steps are {abs(change):.0%} "
                f"{'quicker' if change > 0 else 'slower'}; a length near a whole number of "
                "cycles keeps the cadence")
    if path in _CADENCE_CHANGING and abs(factor - 1.0) > 1e-9:
        # the output's root travels at the same changed speed, so its feet keep
        # in step with it; they slide where a game moves the character at the
        # clip's own speed (h-user11: yardstick slide 0.13 on a CMU reparam ×2)
        return ("changed: steps slow down (the whole motion plays in slow motion, x"
                f"{1 / factor:.3g} speed, the root's travel included); feet will slide "
                "where a game moves the character at the clip's own speed"
                if factor > 1 else
                f"changed: steps speed up (the whole motion plays fast, x{1 / factor:.3g} "
                "speed, the root's travel included); feet will slide where a game moves "
                "the character at the clip's own speed")
    return "kept: each step takes as long as in the input; cycles are repeated or skipped"


def _quicker(change: float) -> str:
    """A step's change of rate in words: "14% quicker", "3% slower"."""
    return f"{abs(change):.0%} {'quicker' if change > 0 else 'slower'}"


def _root_report(y_signals: np.ndarray, sig: _Signals, fps: float, cycle_frames: float | None,
                 *, loop: bool = False) -> tuple[dict[str, float], dict[str, Any] | None]:
    """The root's world velocity per position channel (units/s, over the output
    played as a loop when it is one), and its game-engine figures, from the
    output's signals [shape=(n_channels, n_frames_out)]; ``cycle_frames``: the
    cycle the ``per_cycle`` travel is given for (the loop's in loop mode).

    A loop is whole cycles, so its mean rates times the cycle are its travel per
    cycle. An open output may end in part of a cycle, whose sway (a runner's
    hips turning left and right each step) the plain mean would read: its
    ``per_cycle`` is the mean over every whole cycle it holds
    (:func:`_whole_cycle_means`), the plain mean when it holds none."""
    pose = sig.pose
    if pose is None or pose.root is None or y_signals.shape[1] < 2:
        return {}, None
    rows = pose.root.pos_rows
    n_out = y_signals.shape[1]
    velocity = {}
    beyond = root_path_end(y_signals, pose)  # where the frame after the last would be
    for r, end, start in zip((rows[0], rows[2]), beyond, pose.root.start_xz):
        if r >= 0:
            velocity[pose.channels[r]] = float((end - start) / n_out * fps)
    zero = np.zeros(n_out)
    side = y_signals[rows[0]] if rows[0] >= 0 else zero
    fwd = y_signals[rows[2]] if rows[2] >= 0 else zero
    info: dict[str, Any] = {
        "joint": pose.root.joint,
        "forward_speed_per_s": float(np.mean(fwd)),
        "sideways_speed_per_s": float(np.mean(side)),
        "turn_rate_deg_per_s": None,
    }
    if pose.root.rot is not None:
        info["turn_rate_deg_per_s"] = float(np.mean(
            y_signals[pose.root.rot_row("Y")]))
    if cycle_frames is not None:
        t = cycle_frames / fps
        rates = [fwd, side] + ([] if pose.root.rot is None else
                               [y_signals[pose.root.rot_row("Y")]])
        means = None if loop else _whole_cycle_means(np.array(rates), int(round(cycle_frames)))
        if means is None:
            means = np.array([np.mean(r) for r in rates])
        info["per_cycle"] = {
            "forward": float(means[0]) * t,
            "sideways": float(means[1]) * t,
            "turn_deg": float(means[2]) * t if len(means) > 2 else None,
        }
    return velocity, info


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
    plan: "RetimePlan | None" = None,
    progress: Callable[[float], object] | None = None,
) -> RetimeResult:
    """Change the duration of a motion, keeping its poses, feet, speed, turning and cadence.

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)] or [shape=(n_frames,)]
    fps : float > 0, frames per second; required for an array (a Motion has its own)
    factor : float in [0.25, 8], output length / input length
        → ``n_frames_out = round(factor · n_frames)``
    frames : int, the output length in frames
    duration_s : float, the output length in seconds → ``round(duration_s · fps)``
        (exactly one of ``factor``, ``frames``, ``duration_s``; the implied
        factor must lie in [0.25, 8]; a loop may be shorter when its whole
        cycles play within SHORT_LOOP_PACE, [0.8, 1.25], of the input's pace)
    method : {"auto", "lct", "lct-coefficients", "reparam", "resample", "harmonic"};
        ``"lct"`` runs the LCT dilation by overlap-add (open) and
        ``"lct-coefficients"`` the paper's own path (forward LCT, dilated
        coefficient image, inverse LCT); ``report.path`` names what ran
    loop : bool, make the output loop seamlessly (same length)
    groups : mapping name → joint/channel names, passed to :func:`detect_cycles`
    channels : sequence of str, channel names of an array input (rotations as
        rotations, the root as heading and velocity); a Motion brings its own
    measure : bool, measure the output (``report.quality``); False skips it
    plan : RetimePlan from :func:`prepare_retime` for this very motion (the same
        object), method and groups: its length-independent analysis is reused
        (a service answering many lengths of one clip); the answer is bit for
        bit the one without it
    progress : callable(fraction), called between the stages with the share of
        the work done (:data:`PROGRESS_STAGES`: after the analysis, the
        synthesis and the feet); whatever it raises stops the retime there
        (a job's cancel)

    Returns
    -------
    RetimeResult with ``.data`` [shape=(n_channels, n_frames_out)], ``.report``
    (:class:`RetimeReport`) and ``.motion`` (for a Motion input). End segments
    (:func:`motioncore.clip_ends.find_clip_ends`) are kept as the input's own
    frames at either end of an open output (the motion between them fills the
    rest of the requested length), and left out of a loop; ``report.notes[0]``
    says which frames, and ``report.quality`` is the retimed motion's.

    Raises
    ------
    ParameterError for a bad factor/frames/duration_s/method/fps, or an LCT
    method on a clip without a cycle or too short for one.
    """
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}",
                             parameter="method")
    if not isinstance(loop, (bool, np.bool_)):
        raise ParameterError(f"loop must be true or false, got {loop!r}", parameter="loop")
    loop = bool(loop)
    raw, fps_v, names, motion = _coerce(data_or_motion, fps, channels)
    n = raw.shape[1]
    n_out = _output_frames(n, fps_v, factor, frames, duration_s, loop=loop)
    plan = _checked_plan(plan, raw, fps_v, method, groups, motion)
    if n_out == n and not loop:
        return replace(_identity(raw, fps_v, motion, method, measure),
                       ends="find" if plan is None else plan.ends)
    if plan is None:
        plan = _prepare(raw, fps_v, names, method, groups, motion=motion)
    _progress(progress, "analysis")
    ends_notes: list[str] = []
    if plan.ends is not None:  # 0: end segments that are not the motion (clip_ends)
        n_inner = _frames_between_ends(plan.ends, n_out, loop)
        if n_inner is not None:
            return _retime_between_ends(raw, names, motion, plan, n_out_asked=n_out,
                                        n_inner=n_inner, loop=loop, measure=measure, progress=progress)
        e = plan.ends
        left = n_out if loop else n_out - sum(e.out_lengths(n_out))
        ends_notes = [f"{'; '.join(e.segments())}: not {'left out' if loop else 'kept'}, "
                      f"{n_out} output frames would leave {left} for the {e.n_motion} frames "
                      f"between them (a factor outside {list(FACTOR_RANGE)}); the whole clip is "
                      + ("looped" if loop else "retimed")]
        plan = _whole_clip_plan(plan, names, motion)
    sig, an = plan.signals, plan.analysis                               # 1, 2a
    d = _decide(an, method=method, loop=loop, n_out=n_out)              # 2b
    if loop and n_out < FACTOR_RANGE[0] * n:
        _check_short_loop(d, n, n_out, fps_v)
    y, notes, *played = _RUNNERS[d.path](sig.x, d, n_out, loop, fps_v)  # 3
    if played:  # harmonic: what it played (a loop's span and cycles)
        d = played[0]
    if loop:  # a loop of the clip's cycles: its root turns, per cycle, as the clip's on average
        notes = notes + _keep_loop_turning(sig.x, y, d)
    _progress(progress, "synthesis")
    if played:  # its root starts where its first frame is
        sig = _started_at(sig, d.harmonic_layout.first)
    y_period = d.seam_period if d.path == "tile" and not loop else None
    quality = _measure(sig.x, y, d.plan, loop, y_period, plan.input_figures) if measure else None
    scale = _rate_scale(d, n, n_out, loop)
    if sig.pose is not None and scale != 1.0:
        y[sig.pose.rate_rows] *= scale
    loop_cycles, loop_period = _loop_geometry(d, n_out, loop)
    velocity, root_info = _root_report(
        y, sig, fps_v, loop_period if loop else d.period if math.isfinite(d.period) else None, loop=loop)
    plants = motion is not None and motion.skeleton is not None and not (d.path == "tile" and not loop)
    # The feet stage's input side (the plan's, else made now) before the undo, so
    # the undo hands over the rotations of the joints it poses (bit for bit the
    # same answer with and without a plan).
    feet_input = None if not plants else (
        plan.feet if plan.feet is not None else analyse_feet(motion))  # type: ignore[arg-type]
    out, rotations = _restore_posed(y, sig, feet_input.chain_names if feet_input is not None  # 4
                                    and feet_input.skip is None else ())
    if out is raw or np.may_share_memory(out, raw):
        out = np.array(out, dtype=np.float64, copy=True)
    if motion is not None and motion.skeleton is not None:              # 4b
        if not plants:  # the tile path: the input's own cycle end to end, its own feet
            notes = notes + ["feet not planted: the tile path repeats the input's own cycle"]
        else:
            out, feet = plant_feet(motion, out, loop=loop, speed_scale=scale, out=out,
                                   feet_input=feet_input, rotations=rotations)
            notes = notes + [feet.note("file units")]
            velocity = _with_pass_shift(velocity, sig, feet.pass_shift, n_out, fps_v)
    if loop and sig.pose is not None:  # 4c: each joint's last frame on its first frame's Euler branch
        out, moved = loop_on_first_branch(out, sig.pose.channels, skip=(
            () if sig.pose.root is None else (sig.pose.root.joint,)))
        notes = notes + [change.words() for change in moved]
    _progress(progress, "feet")
    out.setflags(write=False)
    result = _report(raw, out, d, method=method, loop=loop, fps=fps_v, quality=quality,
                     notes=ends_notes + list(d.notes) + notes, motion=motion, velocity=velocity,
                     root_info=root_info, loop_cycles=loop_cycles, loop_period=loop_period)
    # The ends were retimed with the clip (the fallback above): whether the
    # output still shows them is for a frame-rate change to find.
    return replace(result, ends="find" if ends_notes else None)


def _with_pass_shift(velocity: dict[str, float], sig: _Signals,
                     shift: tuple[float, float] | None, n_out: int, fps: float) -> dict[str, float]:
    """The root's world velocity of a loop whose feet stage moved each pass's world
    translation by ``shift`` (x, z: :attr:`FootPlanting.pass_shift`), so that
    ``root_velocity_per_s`` is the output's, as a game moving each pass by it sees."""
    if shift is None or sig.pose is None or sig.pose.root is None:
        return velocity
    rows = sig.pose.root.pos_rows
    moved = dict(velocity)
    for r, ds in zip((rows[0], rows[2]), shift):
        name = sig.pose.channels[r] if r >= 0 else None
        if name in moved:
            moved[name] += ds / n_out * fps
    return moved


def _rate_scale(d: _Decision, n: int, n_out: int, loop: bool) -> float:
    """What the root's rates are multiplied by before the path is integrated:
    a cadence-changing method plays the path slower or faster (n / n_out); a
    loop of K cycles in n_out frames keeps the per-cycle travel and turn
    (K·P / n_out: its pace, within half a cycle over K of 1)."""
    if d.harmonic_layout is not None:  # its loop's own cycles (HarmonicLayout.pace)
        return d.harmonic_layout.pace(n_out) if loop else 1.0
    if d.path in _CADENCE_CHANGING:
        # reparam.source_times' spacing: first frame on first, last on last, over
        # n_out frames (open) or n_out + the loop's cross-fade (loop: fold_loop)
        n_scaled = n_out + loop_blend_frames(n_out) if loop else n_out
        return n / n_out if n_scaled < 2 else (n - 1) / (n_scaled - 1)
    period = float(d.seam_period) if d.seam_period is not None else d.period
    if loop and math.isfinite(period) and period > 0:
        if d.plan is not None and d.plan.circular:
            k = int(d.plan.positions.size)
        else:
            k = max(1, int(round(n_out / period)))
        return k * period / n_out
    return 1.0


#: The share of a retime's work done after each stage, as ``retime(progress=)``
#: reports it: about the mean of what cold x1.5-x2 retimes of the CMU walk,
#: PFNN Flat09 and NewCaptures10 spend (analysis 0.11-0.30 of the time, then
#: synthesis to 0.37-0.87, the quality measure and feet to 0.99).
PROGRESS_STAGES = {"analysis": 0.25, "synthesis": 0.65, "feet": 0.95}


def _progress(progress: Callable[[float], object] | None, stage: str) -> None:
    if progress is not None:
        progress(PROGRESS_STAGES[stage])


@dataclass(frozen=True, eq=False)
class RetimePlan:
    """The length-independent part of :func:`retime` for one motion (issue 14):
    its continuous signals, its cycle and whether it walks (the period track
    on first use), and the input sides of the quality report and of the
    planted-feet stage. Made by
    :func:`prepare_retime`; pass it as ``retime(..., plan=plan)`` for any
    factor, length, loop or not."""

    raw: np.ndarray
    fps: float
    method: str
    groups: Mapping[str, Sequence[str]] | None
    signals: _Signals
    analysis: _Analysis
    # The input side of the quality report, of every row (prepare_retime's);
    # None in the plan a retime without one makes for itself (it measures the
    # rows its output needs).
    input_figures: _InputFigures | None = None
    # The planted-feet stage's input side (foot_contact.analyse_feet), made for
    # ``skeleton`` (retime does not use a plan of another rig); None: made on use.
    feet: FeetInput | None = None
    # The clip's end segments (motioncore.clip_ends) and the plan of the motion
    # between them, which a retime runs (signals and analysis above are that
    # plan's); None: the clip has none.
    ends: ClipEnds | None = None
    inner: "RetimePlan | None" = None
    # Whether the input sides above were made (prepare_retime's plan), and the
    # plan of the whole clip, ends and all, made on the first retime whose
    # factor the ends would leave outside FACTOR_RANGE and kept for the next
    # ({"plan": RetimePlan}; _whole_clip_plan).
    full: bool = False
    whole: dict[str, "RetimePlan"] = field(default_factory=dict, repr=False)
    # The skeleton the plan was made for (None: a bare array, or no skeleton):
    # what a compression poses by FK and the feet stage depend on it.
    skeleton: object | None = None


def _prepare(raw: np.ndarray, fps: float, names: tuple[str, ...] | None, method: str,
             groups: Mapping[str, Sequence[str]] | None, *, motion: Motion | None = None,
             find_ends: bool = True, full: bool = False, signals: _Signals | None = None) -> RetimePlan:
    """The plan; ``full``: with the input sides of the report and the feet
    stage (prepare_retime's). End segments found: the plan of the motion
    between them, inside one that names them. ``signals``: ``raw``'s, made."""
    sig = _continuous_signals(raw, names, fps) if signals is None else signals
    ends = find_clip_ends(sig.x, sig.pose) if find_ends else None
    if ends is not None:
        assert sig.pose is not None  # find_clip_ends reads the joints' rotations
        # A view: the plan keeps no copy of the motion (a retime copies it, 0.1 ms).
        inner_raw = raw[:, ends.first : ends.stop]
        inner = _prepare(inner_raw, fps, names, method, groups,
                         motion=None if motion is None else motion.with_data(inner_raw),
                         find_ends=False, full=full,
                         signals=_Signals(*signals_between(sig.x, sig.pose, raw, ends)))
        return RetimePlan(raw=raw, fps=fps, method=method, groups=groups, signals=inner.signals,
                          analysis=inner.analysis, ends=ends, inner=inner, full=full,
                          skeleton=None if motion is None else motion.skeleton)
    an = _Analysis(sig, method=method, fps=fps, names=names, groups=groups)
    # What a compression of a pace-varying clip poses by FK on first use
    # (_posed_facts): the motion's skeleton and the channels it poses (not
    # the motion: between end segments it is a copy, and the plan keeps none).
    an.posed = (None if motion is None or motion.skeleton is None
                else (motion.skeleton, motion.channels, motion.frame_time, raw))
    plan = RetimePlan(raw=raw, fps=fps, method=method, groups=groups, signals=sig, analysis=an,
                      skeleton=None if motion is None else motion.skeleton)
    if not full:
        return plan
    skeleton = motion.skeleton if motion is not None else None
    return replace(plan, input_figures=_measure_input(sig.x),
                   feet=analyse_feet(motion) if skeleton is not None else None,
                   full=True)


def _whole_clip_plan(plan: RetimePlan, names: tuple[str, ...] | None, motion: Motion | None
                     ) -> RetimePlan:
    """The plan of the whole clip, its end segments included (a factor they
    would leave outside FACTOR_RANGE), made once per ``plan``: a stored
    motion's warm requests at such a factor reuse it, as every other warm
    request reuses ``plan``. (Kept in the plan, it adds about the size of the
    plan between the ends to it; a race makes it twice, the same.)"""
    whole = plan.whole.get("plan")
    if whole is None:
        whole = _prepare(plan.raw, plan.fps, names, plan.method, plan.groups, motion=motion,
                         find_ends=False, full=plan.full)
        plan.whole["plan"] = whole
    return whole


def _frames_between_ends(ends: ClipEnds, n_out: int, loop: bool) -> int | None:
    """Output frames of the motion between the end segments: all of them in a
    loop (it leaves them out); open, what the segments' own output lengths
    leave (:meth:`ClipEnds.out_lengths`); None where that is no retime
    (:data:`FACTOR_RANGE`)."""
    n_inner = n_out if loop else n_out - sum(ends.out_lengths(n_out))
    lo, hi = FACTOR_RANGE
    # a loop may be shorter (_output_frames): its cycles are checked in the retime of the motion
    return n_inner if n_inner >= 2 and (loop or lo <= n_inner / ends.n_motion) and n_inner / ends.n_motion <= hi \
        else None


def _kept_ends(raw: np.ndarray, inner_out: np.ndarray, ends: ClipEnds, pose: PoseSignals | None,
               head_out: int, tail_out: int) -> list[np.ndarray]:
    """The output's parts: the head segment, the retimed motion, the tail
    segment, each segment its input frames over its output length (a held pose
    held longer or shorter) and placed where the retimed motion starts or ends
    (:func:`motioncore.clip_ends.placed_segment`; the tail's joints' angles on
    the Euler branch of the motion's last frame, the input's own last frames
    put on the retimed motion's, :func:`_spliced`): a retimed walk ends
    elsewhere, facing elsewhere, than the input's, and a held pose put back
    where the input left it would add a jump across the whole stretched path
    (Flat04 x2: 210 file units, where the input's reset jumps 36)."""
    root = pose.root if pose is not None else None
    head = placed_segment(held_frames(raw[:, : ends.first], head_out),
                          raw[:, ends.first], inner_out[:, 0], root)
    tail = placed_segment(held_frames(raw[:, ends.stop :], tail_out),
                          raw[:, ends.stop - 1], inner_out[:, -1], root, pose)
    return [head, inner_out, tail]


def _join_plan(plan: RetimePlan, n_inner: int, tail_out: int) -> tuple[int, int, int]:
    """Before a held tail: frames of the motion between the ends to retime, the
    lengths the motion may take (:func:`motioncore.clip_ends.join_window`;
    ``lo == hi``, no choice) and the span searched (a cycle: its period, or a
    second). The retimed motion hands over to the input's own last frames
    (:func:`motioncore.clip_ends.best_splice`), so it ends on the input's last
    pose before the jump and the jump into the tail is the input's: a cycle's
    retime ends on a pose of its cycles, and PFNN Flat04's last second before
    its reset (a slowing stop) is none of them (its frame 2331 is 3.8-5.7 cm
    RMS from every retimed frame near the end; x2: the join 2.2x the input's
    largest step per joint coordinate)."""
    ends = plan.ends
    assert ends is not None and plan.inner is not None
    if ends.tail != "held" or n_inner < 8:
        return n_inner, n_inner, 0
    period = plan.inner.analysis.period
    span = round(period) if math.isfinite(period) and 0.4 * plan.fps <= period <= 2.0 * plan.fps \
        else round(plan.fps)
    lo, hi = join_window(n_inner, tail_out, span, int(FACTOR_RANGE[1] * ends.n_motion))
    return hi, max(lo, 2), min(span, ends.n_motion // 4)


def _spliced(raw: np.ndarray, inner_out: np.ndarray, plan: RetimePlan, motion: Motion | None,
             lo: int, span: int, prefer: int
             ) -> tuple[np.ndarray, tuple[int, int] | None]:
    """The retimed motion handed over to the input's own last frames
    (:func:`best_splice`), and where (its frames ``:j``, the input's
    ``i:stop``, placed as it faces); unchanged (None) without a window."""
    ends, n_run = plan.ends, inner_out.shape[1]
    assert ends is not None
    if lo >= n_run or span < 2:
        return inner_out, None
    j0 = max(2, lo - span)
    i0 = max(ends.first + 2, ends.stop - span)
    feats = join_features(np.concatenate([inner_out[:, j0 - 2 :], raw[:, i0 - 2 : ends.stop]], axis=1),
                          motion, plan.signals.pose)
    m = n_run - j0 + 2
    j, i = best_splice(feats[:m], j0, feats[m:], i0, ends.stop, (lo, n_run), prefer)
    root = plan.signals.pose.root if plan.signals.pose is not None else None
    own = placed_segment(raw[:, i : ends.stop], raw[:, i - 1], inner_out[:, j - 1], root,
                         plan.signals.pose)
    return np.concatenate([inner_out[:, :j], own], axis=1), (j, i)


def _retime_between_ends(raw: np.ndarray, names: tuple[str, ...] | None, motion: Motion | None,
                         plan: RetimePlan, *, n_out_asked: int, n_inner: int, loop: bool,
                         measure: bool, progress: Callable[[float], object] | None = None) -> RetimeResult:
    """The motion between the clip's end segments retimed to ``n_inner`` frames;
    open, the segments put back as they were (the input's own frames, at their
    own rate) around it, the motion ending before a held tail on the input's
    last pose (:func:`_join_plan`). The report is the inner retime's, for the
    whole clip's lengths, its notes led by what the ends are."""
    ends = plan.ends
    assert ends is not None and plan.inner is not None
    head_out, tail_out = ends.out_lengths(n_out_asked)
    n_run, lo, span = (n_inner, n_inner, 0) if loop else _join_plan(plan, n_inner, tail_out)
    # the caller's skeleton (the plan's feet are used only if it is the plan's)
    inner_input = plan.inner.raw if motion is None else motion.with_data(plan.inner.raw)
    with _short_loop_words(ends if loop else None):
        res = retime(inner_input, fps=None if motion is not None else plan.fps,
                     channels=None if motion is not None else names, frames=n_run,
                     method=plan.method, loop=loop, groups=plan.groups, measure=measure,
                     plan=plan.inner, progress=progress)
    inner_out, splice = (res.data, None) if loop else _spliced(raw, res.data, plan, motion, lo, span,
                                                               n_inner)
    join_note = _join_words(ends, splice, motion)
    tail_out = n_out_asked - head_out - inner_out.shape[1] if ends.tail is not None else tail_out
    out = inner_out if loop else np.concatenate(
        _kept_ends(raw, inner_out, ends, plan.signals.pose, head_out, tail_out), axis=1)
    out.setflags(write=False)
    placed = None if loop else replace(ends, n_frames=out.shape[1], first=head_out,
                                       stop=out.shape[1] - tail_out)
    n, n_out, fps = raw.shape[1], out.shape[1], plan.fps
    first, last = ends.first, ends.stop - 1
    report = replace(
        res.report, n_frames_in=n, n_frames_out=n_out, factor=n_out / n,
        duration_in_s=n / fps, duration_out_s=n_out / fps,
        reason=f"frames {first}…{last}, the motion between the clip's end segments: "
               + res.report.reason,
        notes=(ends.words(loop=loop, n_out=n_out_asked, tail_frames=None if loop else tail_out)
               + join_note,) + res.report.notes,
        loop_source_frames=None if res.report.loop_source_frames is None
        else tuple(first + f for f in res.report.loop_source_frames))
    return RetimeResult(data=out, report=report,
                        motion=motion.with_data(out) if motion is not None else None, ends=placed)


def _join_words(ends: ClipEnds, splice: tuple[int, int] | None, motion: Motion | None) -> str:
    """``report.notes``' words on how the retimed motion ends before a held tail."""
    if splice is None:
        return ""
    j, i = splice
    by = ("posed by FK in the root's heading frame, and each joint's rotation" if motion is not None
          and motion.skeleton is not None else "by the joints' rotations")
    last, tail = ends.stop - 1, "so the jump into the held tail is the input's"
    if i > last:
        return (f"; the retimed motion ends on its frame {j - 1}, the nearest ({by}) to input frame "
                f"{last}, the last before the jump, {tail}")
    return (f"; the retimed motion runs to its frame {j - 1}, the nearest ({by}) to input frame {i - 1}, "
            f"then plays the input's own frames {_span_words(i, last)}, the last before the jump, {tail}")


def _span_words(lo: int, hi: int) -> str:
    return f"frame {lo}" if lo == hi else f"{lo}…{hi}"


def prepare_retime(
    data_or_motion: object,
    *,
    fps: float | None = None,
    method: str = "auto",
    groups: Mapping[str, Sequence[str]] | None = None,
    channels: Sequence[str] | None = None,
) -> RetimePlan:
    """The analysis :func:`retime` does whatever the output length: continuous
    signals, the cycle, the method's evidence, the input side of the quality
    report and of the planted-feet stage. ``retime(m, factor=f, plan=plan)`` then runs only the
    length-dependent stages. Parameters as for :func:`retime`."""
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}",
                             parameter="method")
    raw, fps_v, names, motion = _coerce(data_or_motion, fps, channels)
    plan = _prepare(raw, fps_v, names, method, groups, motion=motion, full=True)
    if _reads_marks(plan.analysis):
        plan.analysis.stride_marks  # made now, kept: see _reads_marks
    return plan


def _reads_marks(an: _Analysis) -> bool:
    """Whether the retimes of this clip read its stride marks (the paced plan
    of :func:`_cyclification`), whatever their length: a clip with a period
    but no reliable whole-clip cycle (a walker whose pace may change).
    prepare_retime then makes them, as a request would on first use (0.3–0.4 s
    of a PFNN take's first loop after ``?analyse=true``:
    ``bench/loop_prepare.py``). Where only some requests read them (the open
    retimes of a long cyclic clip of low confidence, a phrase's loops of
    strides) they stay lazy, so that a plan built for one request (the
    service's cache on a miss) costs no more than that request's analysis."""
    if (an.method not in _LCT_METHODS or an.seam is not None or not an.has_period
            or an.cycles_in is None or an.cyclic or an.cycles_in < 2.0):
        return False  # (under two cycles no LCT block fits: _plan)
    return an.method != "auto" or an.walks  # auto: reparam, unless it walks


def _identity(raw, fps, motion, method, measure) -> RetimeResult:
    """factor 1, open: the input back, bit for bit (no method is run)."""
    out = np.array(raw, dtype=np.float64, copy=True)
    out.setflags(write=False)
    n = raw.shape[1]
    quality = _measure(raw, out, None, False) if measure else None
    report = RetimeReport(
        method="identity", method_requested=method,
        reason="factor 1: the input is returned as it is", fps=fps, n_frames_in=n,
        n_frames_out=n, factor=1.0, duration_in_s=n / fps, duration_out_s=n / fps,
        period_frames=None, period_s=None, cycle_confidence=0.0, is_cyclic=False,
        cycles_in=None, block_length=None, warp_ratio=None, n_blocks_in=None, n_blocks_out=None,
        interior_blocks=None, loop=False, loop_cycles=None, loop_period_frames=None,
        root_velocity_per_s={}, quality=quality, path="identity",
        cadence=_cadence_words("identity", 1.0))
    return RetimeResult(data=out, report=report,
                        motion=motion.with_data(out) if motion is not None else None)


def _loop_geometry(d: _Decision, n_out: int, loop: bool) -> tuple[int | None, float | None]:
    """Whole cycles in the loop and the loop's period (frames), or None (open)."""
    if not loop:
        return None, None
    if d.plan is not None and d.plan.circular:
        k = int(d.plan.positions.size)
    elif d.harmonic_layout is not None and d.harmonic_layout.loop_cycles:
        k = int(d.harmonic_layout.loop_cycles)
    elif d.seam_period is not None:
        k = max(1, int(round(n_out / d.seam_period)))
    elif math.isfinite(d.period) and d.period > 0:
        k = max(1, int(round(n_out / d.period)))
    else:
        return None, None
    return k, n_out / k


def _report(raw, out, d: _Decision, *, method, loop, fps, quality, notes, motion, velocity,
            root_info, loop_cycles, loop_period) -> RetimeResult:
    """Stage 5: what ran, why, and how well (:class:`RetimeReport`)."""
    n, n_out = raw.shape[1], out.shape[1]
    plan = d.plan
    finite = math.isfinite(d.period)
    report = RetimeReport(
        method=d.method,
        method_requested=method,
        reason=d.reason,
        fps=fps,
        n_frames_in=n,
        n_frames_out=n_out,
        factor=n_out / n,
        duration_in_s=n / fps,
        duration_out_s=n_out / fps,
        period_frames=d.period if finite else None,
        period_s=d.period / fps if finite else None,
        cycle_confidence=d.confidence,
        is_cyclic=d.cyclic,
        cycles_in=d.cycles_in,
        block_length=plan.block_length if plan is not None else None,
        warp_ratio=plan.warp_ratio if plan is not None else None,
        n_blocks_in=plan.n_blocks_in if plan is not None else None,
        n_blocks_out=int(plan.positions.size) if plan is not None else None,
        interior_blocks=plan.interior if plan is not None else None,
        loop=loop,
        loop_cycles=loop_cycles,
        loop_period_frames=loop_period,
        root_velocity_per_s=velocity,
        quality=quality,
        notes=tuple(notes),
        group_cycles={} if d.analysis is None else {
            name: {"period_frames": _json(g.period_frames), "confidence": float(g.confidence)}
            for name, g in d.analysis.groups.items()},
        path=d.path,
        cadence=_cadence_words(d.path, n_out / n, period=_played_period(d, loop) or (d.period if finite else None),
                               loop_cycles=loop_cycles, loop_period=loop_period,
                               stride=d.stride if loop else None),
        root_motion=root_info,
        loop_source_frames=_loop_source_frames(d, n) if loop else None,
    )
    return RetimeResult(data=out, report=report,
                        motion=motion.with_data(out) if motion is not None else None)


def _loop_source_frames(d: _Decision, n: int) -> tuple[int, int]:
    """The input frames (first, last, inclusive) a loop plays: the harmonic
    span, the source blocks of an LCT circle (fractional positions read both
    neighbours), a tile's cycle; the whole clip otherwise (reparam, resample)."""
    layout = d.harmonic_layout
    if layout is not None and layout.span is not None:
        a, b = layout.span
        return int(a), int(b) - 1
    if d.plan is not None and d.plan.circular and d.plan.positions.size:
        p, g = d.plan.positions, d.plan
        edges = np.array([math.floor(p.min()), math.ceil(p.max()) + 1], dtype=np.float64) * g.block_length - g.offset
        frames = np.arange(n, dtype=np.float64)
        u = frames * g.warp_ratio if g.warp_frames is None else g.warp_frames
        t = np.interp(edges, u, frames)
        return int(math.ceil(t[0] - 1e-9)), int(min(n - 1, math.ceil(t[1] - 1e-9) - 1))
    if d.path == "tile" and d.seam_period is not None:
        first = d.loop_start or 0
        return int(first), int(min(n - 1, first + d.seam_period - 1))
    return 0, n - 1
